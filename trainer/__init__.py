"""mocap-refinery's trainer: everything that consumes shards.

It uses only datagen's pure-numpy modules (skeleton, rotations, kinematics, shards,
motion); importing it never loads Blender, MediaPipe or Ray.
"""

from datagen.version import package_version

__version__ = package_version()
