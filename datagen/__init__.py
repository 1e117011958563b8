"""mocap-refinery's data factory: motion, bodies, rendering, estimation, paired shards.

Core modules at the top (``skeleton``, ``rotations``, ``kinematics``, ``mirror``, ``yaw``,
``joint_limits``, ``metrics``, ``srgb``, ``categories``, ``atomic_file``, ``version``) are pure numpy and
import no stage; one subpackage per stage follows, in the order data flows: ``motion``,
``scene``, ``render``, ``farm``, ``estimate``, ``simulate``, ``shards``. Importing this
package, its core or its shards loads neither Blender, MediaPipe nor Ray: those are
imported by ``datagen.render``, ``datagen.estimate`` and ``datagen.farm`` alone, where used
(import-linter contracts in pyproject.toml). Conventions: docs/conventions.md.
"""

from datagen.version import package_version

__version__ = package_version()
