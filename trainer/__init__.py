"""mocap-refinery's trainer: everything that consumes shards.

Core modules at the top (``config``, ``model``, ``checkpoint``, ``torch_rotations``), then one
subpackage per stage: ``train`` (``trainer fit``), ``evaluate`` (``trainer eval``,
``headline``, ``ablate``) and ``refine`` (``trainer refine``). It uses datagen's core, motion
and shards modules only; importing it never loads Blender, MediaPipe or Ray, and it never
reaches datagen's scene, render, farm or estimate stages (an import-linter contract).
"""

from datagen.version import package_version

__version__ = package_version()
