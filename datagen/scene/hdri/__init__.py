"""The HDRI bank: procedural equirectangular environments (EXR), Blender's bundled
photographic maps (CC0, Poly Haven) and the user's own maps.

Modules: ``equirect`` (the map layout, solid angles, luminance, rotation), ``color``,
``noise``, ``outdoor`` and ``room`` (the pieces), ``procedural`` (the eight kinds),
``photographic`` (Blender's maps, found in the installed bpy package without importing it),
``image_files`` (EXR out, any HDR in), ``bank`` (build/load + manifest), ``lighting``
(per-clip choice) and ``bank_contact_sheet`` (a PNG preview). No bpy anywhere.

Build the bank with ``python -m datagen.scene.hdri [--folder hdri_bank] [--sheet sheet.png]``.
"""

from datagen.scene.hdri.bank import (
    DEFAULT_BANK_DIR,
    HdriEntry,
    build_bank,
    load_bank,
    photographic_count,
    read_manifest,
)
from datagen.scene.hdri.bank_contact_sheet import ContactSheet, write_contact_sheet
from datagen.scene.hdri.image_files import HdriReadError, read_hdri, write_exr
from datagen.scene.hdri.lighting import LightingSample, sample_lighting
from datagen.scene.hdri.photographic import PHOTOGRAPHIC_NAMES, PhotographicMapsNotFound, find_photographic_maps
from datagen.scene.hdri.procedural import KIND_LUMINANCE_RANGES, KINDS, generate_environment, kind_for_index

__all__ = [
    "DEFAULT_BANK_DIR", "KINDS", "KIND_LUMINANCE_RANGES", "PHOTOGRAPHIC_NAMES", "ContactSheet", "HdriEntry",
    "HdriReadError", "LightingSample", "PhotographicMapsNotFound", "build_bank", "find_photographic_maps",
    "generate_environment", "kind_for_index", "load_bank", "photographic_count", "read_hdri", "read_manifest",
    "sample_lighting", "write_contact_sheet", "write_exr",
]  # fmt: skip
