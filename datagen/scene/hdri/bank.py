"""The HDRI bank: a folder of equirectangular EXR maps plus ``manifest.json``.

``build_bank`` writes the procedural environments (``procedural``) as
``hdri_NN_<kind>.exr`` and the manifest, both atomically (temporary name + rename),
after every environment, so an interrupted build resumes where it stopped and a
rebuild skips the maps that are already there and valid (same seed, index, size and
generator version in the file's header, and pixels that read back).

Any other ``.exr`` or ``.hdr`` file a user puts in the folder joins the bank as kind
``"user"`` (id ``"user:<file stem>"``), its luminance computed when loaded. Such a
map must be equirectangular (width = 2 x height) in the layout ``equirect`` states.
Maps the bank generated but no longer lists (left over from a larger ``count``) are
recognised by their header and ignored, never deleted.

Manifest (JSON)::

    {"schema": "mocap-refinery/hdri-bank", "schema_version": 1, "generator_version": 1,
     "seed": 0, "count": 30, "luminance": "...", "equirect": "...", "kinds": {kind: {range, description}},
     "environments": [{"id": "hdri:07", "index": 7, "kind": "dusk_night",
        "file": "hdri_07_dusk_night.exr", "resolution": [512, 256], "mean_luminance": 0.04,
        "luminance_range": [0.003, 0.3], "max_luminance": 812.0, "suggested_exposure_ev": 4.6,
        "params": {...}}, ...]}
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from datagen.atomic_file import write_text_atomic
from datagen.scene.hdri.equirect import luminance, mean_luminance
from datagen.scene.hdri.image_files import HdriReadError, read_hdri, read_provenance, write_exr
from datagen.scene.hdri.procedural import (
    GENERATOR_VERSION,
    KIND_DESCRIPTIONS,
    KIND_LUMINANCE_RANGES,
    generate_environment,
    kind_for_index,
)

MANIFEST_NAME = "manifest.json"
MANIFEST_SCHEMA = "mocap-refinery/hdri-bank"
MANIFEST_SCHEMA_VERSION = 1
DEFAULT_BANK_DIR = Path(__file__).resolve().parents[3] / "hdri_bank"
USER_SUFFIXES = (".exr", ".hdr")
# Mean luminance a suggested exposure brings an environment to (a mid-grey world).
EXPOSURE_KEY_LUMINANCE = 1.0


@dataclass(frozen=True)
class HdriEntry:
    """One environment of the bank.

    ``mean_luminance``: Rec.709 luminance, solid-angle weighted mean over the sphere,
    scene units. ``luminance_range``: the stated range of its kind (None for user maps).
    """

    id: str
    kind: str
    path: Path
    width: int
    height: int
    mean_luminance: float
    luminance_range: tuple[float, float] | None = None
    source: str = "procedural"  # procedural | user
    params: dict[str, Any] = field(default_factory=dict, compare=False, hash=False)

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


def _manifest_record(index: int, file_name: str, image: np.ndarray, params: dict[str, Any]) -> dict[str, Any]:
    kind = kind_for_index(index)
    mean = mean_luminance(image)
    return {
        "id": environment_id(index),
        "index": index,
        "kind": kind,
        "file": file_name,
        "resolution": [int(image.shape[1]), int(image.shape[0])],
        "mean_luminance": mean,
        "luminance_range": list(KIND_LUMINANCE_RANGES[kind]),
        "max_luminance": float(np.max(luminance(image))),
        "suggested_exposure_ev": float(np.log2(EXPOSURE_KEY_LUMINANCE / max(mean, 1e-9))),
        "params": params,
    }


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
    folder: str | Path = DEFAULT_BANK_DIR, count: int = 30, seed: int = 0, width: int = 512
) -> dict[str, Any]:
    """Generate (or complete) the procedural bank in ``folder``; returns the manifest.

    Environments 0..count-1, ``width`` x ``width/2`` pixels. A map already present and
    valid is not rewritten (its file is left untouched); the manifest is rewritten
    after every map so an interrupted build loses at most the map in progress.
    """
    if count < 1:
        raise ValueError(f"build_bank: count must be >= 1, got {count}")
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
        "environments": [],
    }
    for index in range(count):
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
    return manifest


def _provenance_matches(provenance: dict[str, Any] | None) -> bool:
    return provenance is not None and "index" in provenance and "seed" in provenance


def load_bank(folder: str | Path = DEFAULT_BANK_DIR) -> list[HdriEntry]:
    """Every environment of the bank: the manifest's, in index order, then the user's by name.

    User maps (other ``.exr``/``.hdr`` files) are read with OpenImageIO to compute their
    mean luminance; an unreadable or non-equirectangular one raises ``HdriReadError``
    naming it. A manifest entry whose file is missing raises ``FileNotFoundError``.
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
        listed.add(rec["file"])
        width, height = rec["resolution"]
        entries.append(
            HdriEntry(
                id=rec["id"],
                kind=rec["kind"],
                path=path,
                width=int(width),
                height=int(height),
                mean_luminance=float(rec["mean_luminance"]),
                luminance_range=tuple(rec["luminance_range"]),
                source="procedural",
                params=dict(rec.get("params", {})),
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
        if path.suffix.lower() == ".exr" and _provenance_matches(read_provenance(path)):
            continue  # generated by a build of this bank that no longer lists it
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
