"""The HDRI bank: a folder of equirectangular EXR maps plus ``manifest.json``.

A bank of ``count`` environments holds two sources side by side:

- **photographic**: Blender's eight CC0 Poly Haven maps (``photographic``), copied
  byte-for-byte from the installed bpy package as ``photo_<name>.exr`` (1024 x 512,
  whatever ``width`` says), ids ``"photo:<name>"``, kind ``"photographic"``, with the
  licence note copied beside them as ``photographic_license.txt``;
- **procedural**: the generated environments (``procedural``), ``width`` x ``width/2``,
  as ``hdri_NN_<kind>.exr``, ids ``"hdri:NN"``.

How ``count`` splits: ``photographic`` maps (default ``None``: the default bank's share,
``round(count * 8 / 30)``, so 30 -> 8, 8 -> 2, 4 -> 1, 1 -> 0) and ``count - photographic``
procedural ones (indices 0.., so the default bank is 22 procedural + 8 photographic).
A bank smaller than eight photographic maps takes them in ``PHOTOGRAPHIC_NAMES`` order
(daylight first). ``photographic=0`` builds a procedural-only bank.

When photographic maps are asked for and Blender's are not installed where bpy keeps
them, ``build_bank`` raises ``PhotographicMapsNotFound`` naming the folders it looked in,
before writing anything: a render farm must not silently train on a different mix of
environments. Pass ``photographic=0`` (``--photographic 0``) to build without them.

Every map and the manifest are written atomically (temporary name + rename), the
manifest after every environment, so an interrupted build resumes where it stopped and
a rebuild skips the maps that are already there and valid: a procedural map with the
same seed, index, size and generator version in its header and pixels that read back;
a photographic copy with the source's SHA-256 and pixels that read back.

Any other ``.exr`` or ``.hdr`` file a user puts in the folder joins the bank as kind
``"user"`` (id ``"user:<file stem>"``), its luminance computed when loaded. Such a
map must be equirectangular (width = 2 x height) in the layout ``equirect`` states.
Maps the bank made but no longer lists (left over from a larger ``count``: generated
ones recognised by their header, photographic copies by their reserved ``photo_<name>.exr``
name) are ignored, never deleted.

Manifest (JSON, schema version 2; version 1 had procedural entries only, without
``source``)::

    {"schema": "mocap-refinery/hdri-bank", "schema_version": 2, "generator_version": 1,
     "seed": 0, "count": 30, "luminance": "...", "equirect": "...", "kinds": {kind: {range, description}},
     "sources": {"procedural": {"count": 22, "description": ...},
                 "photographic": {"count": 8, "licence": "CC0, Poly Haven, via Blender's studio lights",
                                  "licence_file": "photographic_license.txt", "origin_folder": "..."}},
     "environments": [
       {"id": "hdri:07", "index": 7, "kind": "dusk_night", "source": "procedural",
        "file": "hdri_07_dusk_night.exr", "resolution": [512, 256], "mean_luminance": 0.04,
        "luminance_range": [0.003, 0.3], "max_luminance": 812.0, "suggested_exposure_ev": 4.6,
        "params": {...}}, ...,
       {"id": "photo:courtyard", "index": 22, "kind": "photographic", "source": "photographic",
        "file": "photo_courtyard.exr", "origin": ".../bpy/5.0/datafiles/studiolights/world/courtyard.exr",
        "original_url": "https://polyhaven.com/a/courtyard", "licence": "CC0, Poly Haven, via ...",
        "licence_file": "photographic_license.txt", "sha256": "...", "resolution": [1024, 512],
        "mean_luminance": 0.77, "luminance_range": null, "max_luminance": 51.8,
        "suggested_exposure_ev": 0.39, "params": {"name": "courtyard"}}, ...]}
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from datagen.atomic_file import file_sha256, write_text_atomic
from datagen.scene.hdri.equirect import luminance, mean_luminance
from datagen.scene.hdri.image_files import HdriReadError, read_hdri, read_provenance, write_exr
from datagen.scene.hdri.photographic import (
    LICENCE_BANK_FILE,
    LICENCE_NAME,
    PHOTOGRAPHIC_NAMES,
    PhotographicMap,
    copy_photographic_map,
    find_photographic_maps,
    is_bank_copy_name,
    licence_text,
)
from datagen.scene.hdri.procedural import (
    GENERATOR_VERSION,
    KIND_DESCRIPTIONS,
    KIND_LUMINANCE_RANGES,
    generate_environment,
    kind_for_index,
)

MANIFEST_NAME = "manifest.json"
MANIFEST_SCHEMA = "mocap-refinery/hdri-bank"
MANIFEST_SCHEMA_VERSION = 2
DEFAULT_COUNT = 30
SOURCES = ("procedural", "photographic", "user")
DEFAULT_BANK_DIR = Path(__file__).resolve().parents[3] / "hdri_bank"
USER_SUFFIXES = (".exr", ".hdr")
# Mean luminance a suggested exposure brings an environment to (a mid-grey world).
EXPOSURE_KEY_LUMINANCE = 1.0


@dataclass(frozen=True)
class HdriEntry:
    """One environment of the bank.

    ``mean_luminance``: Rec.709 luminance, solid-angle weighted mean over the sphere,
    scene units. ``luminance_range``: the stated range of its kind (None for photographic
    and user maps). ``source``: one of ``SOURCES``; a photographic entry's ``origin`` is
    the file it was copied from and ``licence`` its licence (None otherwise).
    """

    id: str
    kind: str
    path: Path
    width: int
    height: int
    mean_luminance: float
    luminance_range: tuple[float, float] | None = None
    source: str = "procedural"  # procedural | photographic | user
    params: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)
    origin: str | None = None
    licence: str | None = None

    @property
    def suggested_exposure_ev(self) -> float:
        """Exposure (stops) that brings this map's mean luminance to ``EXPOSURE_KEY_LUMINANCE``."""
        return float(np.log2(EXPOSURE_KEY_LUMINANCE / max(self.mean_luminance, 1e-9)))


def environment_id(index: int) -> str:
    return f"hdri:{index:02d}"


def environment_file_name(index: int) -> str:
    return f"hdri_{index:02d}_{kind_for_index(index)}.exr"


def _provenance(seed: int, index: int, width: int) -> dict[str, Any]:
    return {
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "index": int(index),
        "kind": kind_for_index(index),
        "width": int(width),
        "height": int(width) // 2,
    }


def _exposure_ev(mean: float) -> float:
    return float(np.log2(EXPOSURE_KEY_LUMINANCE / max(mean, 1e-9)))


def _manifest_record(index: int, file_name: str, image: np.ndarray, params: dict[str, Any]) -> dict[str, Any]:
    kind = kind_for_index(index)
    mean = mean_luminance(image)
    return {
        "id": environment_id(index),
        "index": index,
        "kind": kind,
        "source": "procedural",
        "file": file_name,
        "resolution": [int(image.shape[1]), int(image.shape[0])],
        "mean_luminance": mean,
        "luminance_range": list(KIND_LUMINANCE_RANGES[kind]),
        "max_luminance": float(np.max(luminance(image))),
        "suggested_exposure_ev": _exposure_ev(mean),
        "params": params,
    }


def _photographic_record(index: int, source: PhotographicMap, path: Path, image: np.ndarray) -> dict[str, Any]:
    mean = mean_luminance(image)
    return {
        "id": source.id,
        "index": index,
        "kind": "photographic",
        "source": "photographic",
        "file": path.name,
        "origin": str(source.origin),
        "original_url": source.original_url,
        "licence": LICENCE_NAME,
        "licence_file": LICENCE_BANK_FILE,
        "sha256": file_sha256(path),
        "resolution": [int(image.shape[1]), int(image.shape[0])],
        "mean_luminance": mean,
        "luminance_range": None,
        "max_luminance": float(np.max(luminance(image))),
        "suggested_exposure_ev": _exposure_ev(mean),
        "params": {"name": source.name},
    }


def photographic_count(count: int, photographic: int | None = None) -> int:
    """How many of a ``count``-environment bank are photographic (see the module docstring)."""
    if count < 1:
        raise ValueError(f"build_bank: count must be >= 1, got {count}")
    available = len(PHOTOGRAPHIC_NAMES)
    if photographic is None:
        return min(available, int(round(count * available / DEFAULT_COUNT)))
    if not 0 <= photographic <= min(available, count):
        raise ValueError(
            f"build_bank: photographic must be between 0 and {min(available, count)} "
            f"(Blender ships {available} maps; count is {count}), got {photographic}"
        )
    return int(photographic)


def _write_json_atomic(path: Path, payload: dict[str, Any]) -> None:
    write_text_atomic(path, json.dumps(payload, indent=1, sort_keys=False) + "\n")


def _existing_image(path: Path, expected: dict[str, Any]) -> np.ndarray | None:
    """The pixels of an already generated map if it matches ``expected`` provenance, else None."""
    provenance = read_provenance(path) if path.is_file() else None
    if provenance is None or {k: provenance.get(k) for k in expected} != expected:
        return None
    try:
        image = read_hdri(path)
    except HdriReadError:
        return None
    return image if image.shape == (expected["height"], expected["width"], 3) else None


def read_manifest(folder: str | Path) -> dict[str, Any] | None:
    """The bank's manifest, or None if the folder has none. Raises on a malformed one."""
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"HDRI bank manifest {path} is not valid JSON: {exc}") from None
    if manifest.get("schema") != MANIFEST_SCHEMA:
        raise ValueError(f"{path} is not an HDRI bank manifest (schema {manifest.get('schema')!r})")
    return manifest


def build_bank(
    folder: str | Path = DEFAULT_BANK_DIR,
    count: int = DEFAULT_COUNT,
    seed: int = 0,
    width: int = 512,
    photographic: int | None = None,
) -> dict[str, Any]:
    """Build (or complete) the bank in ``folder``; returns the manifest.

    ``count`` environments in all: ``photographic_count(count, photographic)`` of Blender's
    maps and the rest procedural, ``width`` x ``width/2`` pixels (photographic maps keep
    their own 1024 x 512). A map already present and valid is not rewritten (its file is
    left untouched); the manifest is rewritten after every map so an interrupted build
    loses at most the map in progress. Raises ``PhotographicMapsNotFound`` (before writing
    anything) when photographic maps are asked for and bpy's are missing.
    """
    num_photo = photographic_count(count, photographic)
    num_procedural = count - num_photo
    photos = find_photographic_maps()[:num_photo] if num_photo else []
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest: dict[str, Any] = {
        "schema": MANIFEST_SCHEMA,
        "schema_version": MANIFEST_SCHEMA_VERSION,
        "generator_version": GENERATOR_VERSION,
        "seed": int(seed),
        "count": int(count),
        "luminance": "Rec.709 Y of linear RGB, solid-angle weighted mean over the sphere, scene units",
        "equirect": "rows top-down from the zenith; middle column looks along world +X, "
        "left quarter +Y, right quarter -Y (Blender's Environment Texture, no mapping)",
        "kinds": {
            k: {"luminance_range": list(r), "description": KIND_DESCRIPTIONS[k]}
            for k, r in KIND_LUMINANCE_RANGES.items()
        },
        "sources": {
            "procedural": {"count": num_procedural, "description": "generated by datagen.scene.hdri.procedural"},
            "photographic": {
                "count": num_photo,
                "description": "Blender's bundled studio-light worlds (Poly Haven, 1K), copied unchanged",
                "licence": LICENCE_NAME,
                "licence_file": LICENCE_BANK_FILE if photos else None,
                "origin_folder": str(photos[0].origin.parent) if photos else None,
            },
        },
        "environments": [],
    }
    licence = folder / LICENCE_BANK_FILE
    if photos and (not licence.is_file() or licence.read_text() != licence_text(photos)):
        write_text_atomic(licence, licence_text(photos))  # first: no copy is ever in the bank without it
    for index in range(num_procedural):
        name = environment_file_name(index)
        path = folder / name
        expected = _provenance(seed, index, width)
        image = _existing_image(path, expected)
        if image is not None:  # keep the file; its record is recomputed (deterministic)
            record = _manifest_record(index, name, image, (read_provenance(path) or {}).get("params", {}))
        else:
            env = generate_environment(seed, index, width)
            write_exr(path, env.image, {**expected, "params": env.params})
            record = _manifest_record(index, name, env.image, env.params)
        manifest["environments"].append(record)
        _write_json_atomic(folder / MANIFEST_NAME, manifest)
    for k, source in enumerate(photos):
        path, _ = copy_photographic_map(source, folder)  # skipped when a valid copy is there
        image = read_hdri(path)
        if abs(image.shape[1] - 2 * image.shape[0]) > 1:
            raise HdriReadError(f"photographic HDRI {source.origin} is not 2:1 ({image.shape[1]}x{image.shape[0]})")
        manifest["environments"].append(_photographic_record(num_procedural + k, source, path, image))
        _write_json_atomic(folder / MANIFEST_NAME, manifest)
    return manifest


def _provenance_matches(provenance: dict[str, Any] | None) -> bool:
    return provenance is not None and "index" in provenance and "seed" in provenance


def load_bank(folder: str | Path = DEFAULT_BANK_DIR) -> list[HdriEntry]:
    """Every environment of the bank: the manifest's, in index order (procedural, then
    photographic), then the user's by name.

    User maps (other ``.exr``/``.hdr`` files) are read with OpenImageIO to compute their
    mean luminance; an unreadable or non-equirectangular one raises ``HdriReadError``
    naming it. A manifest entry whose file is missing raises ``FileNotFoundError``.
    Reads only the bank folder: a built bank needs no bpy.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"HDRI bank folder {folder} does not exist (build it with build_bank)")
    manifest = read_manifest(folder)
    entries: list[HdriEntry] = []
    listed: set[str] = set()
    for rec in (manifest or {}).get("environments", []):
        path = folder / rec["file"]
        if not path.is_file():
            raise FileNotFoundError(
                f"HDRI bank {folder}: manifest lists {rec['file']}, which is missing (rerun build_bank to restore it)"
            )
        source = rec.get("source", "procedural")  # schema version 1 listed procedural maps only
        if source not in SOURCES[:2]:
            raise ValueError(
                f"HDRI bank {folder / MANIFEST_NAME}: entry {rec.get('id')!r} has source {source!r}, "
                f"allowed: {', '.join(SOURCES[:2])}"
            )
        listed.add(rec["file"])
        width, height = rec["resolution"]
        lum_range = rec.get("luminance_range")
        entries.append(
            HdriEntry(
                id=rec["id"],
                kind=rec["kind"],
                path=path,
                width=int(width),
                height=int(height),
                mean_luminance=float(rec["mean_luminance"]),
                luminance_range=tuple(lum_range) if lum_range is not None else None,
                source=source,
                params=dict(rec.get("params", {})),
                origin=rec.get("origin"),
                licence=rec.get("licence"),
            )
        )
    for path in sorted(folder.iterdir()):
        if (
            path.name in listed
            or path.name.startswith(".")
            or path.suffix.lower() not in USER_SUFFIXES
            or not path.is_file()
        ):
            continue
        if path.suffix.lower() == ".exr" and (
            is_bank_copy_name(path.name) or _provenance_matches(read_provenance(path))
        ):
            continue  # made by a build of this bank that no longer lists it
        image = read_hdri(path)
        height, width = image.shape[:2]
        if abs(width - 2 * height) > 1:
            raise HdriReadError(f"HDRI file {path} is {width}x{height}: an equirectangular map must be 2:1")
        entries.append(
            HdriEntry(
                id=f"user:{path.stem}",
                kind="user",
                path=path,
                width=width,
                height=height,
                mean_luminance=mean_luminance(image),
                luminance_range=None,
                source="user",
            )
        )
    return entries
