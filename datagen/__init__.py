"""mocap-refinery's data factory: motion, bodies, rendering, estimation, paired shards.

Importing this package (and its skeleton, rotation, kinematics and shard modules) loads
neither Blender, MediaPipe nor Ray; those live behind ``datagen.render``,
``datagen.estimate`` and the farm executors and are imported only where used.
"""

from datagen.version import package_version

__version__ = package_version()
