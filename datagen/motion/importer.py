"""Importing BVH files into a motion library: find, read, retarget, categorise, store.

Categories and performers come from an ``index.tsv`` beside the files when there is one
(columns ``clip``, ``subject``, ``description``, ``category``, optional ``fps``: the true
capture rate, which beats the header's Frame Time); otherwise the category is inferred
(``categorize.py``) and the performer is the file name's prefix before ``_``.
A malformed file is reported with its path and line and skipped; the rest go on.
"""

from __future__ import annotations

import csv
import hashlib
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from datagen.categories import CATEGORIES
from datagen.motion.bvh import read_bvh
from datagen.motion.bvh_mapping import BvhMapping, detect_mapping
from datagen.motion.categorize import infer_category
from datagen.motion.clip import MotionClip
from datagen.motion.retarget import RetargetError, retarget_bvh

INDEX_FILE = "index.tsv"


@dataclass
class ImportReport:
    imported: list[str] = field(default_factory=list)
    already_present: list[str] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)  # (path, reason)
    frames: int = 0
    seconds: float = 0.0  # wall time spent reading and retargeting


def find_bvh_files(sources: list[str | os.PathLike]) -> list[Path]:
    """BVH files named, plus every ``*.bvh`` (any case) under named folders, sorted."""
    found: list[Path] = []
    for raw in sources:
        p = Path(raw)
        if p.is_dir():
            found += sorted(q for q in p.rglob("*") if q.suffix.lower() == ".bvh" and q.is_file())
        elif p.is_file():
            found.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such file or folder")
    return found


def read_index(folder: Path) -> dict[str, dict[str, str]]:
    """Rows of ``folder/index.tsv`` keyed by clip (file stem); empty when there is none."""
    path = folder / INDEX_FILE
    if not path.is_file():
        return {}
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle, delimiter="\t"))
    if rows and "clip" not in rows[0]:
        raise ValueError(f"{path}: needs a 'clip' column (has {', '.join(rows[0])})")
    for n, row in enumerate(rows, 2):
        category = (row.get("category") or "").strip()
        if category and category not in CATEGORIES:
            raise ValueError(f"{path}:{n}: category {category!r}, allowed: {', '.join(CATEGORIES)}")
    return {row["clip"].strip(): row for row in rows}


def fingerprint(path: Path, settings: str) -> str:
    """Identifies an import: the file's bytes plus the settings it was imported with."""
    digest = hashlib.sha1(path.read_bytes())
    digest.update(settings.encode())
    return digest.hexdigest()


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "-", text).strip("-") or "clip"


def import_bvh(
    path: Path,
    index_row: dict[str, str] | None,
    mapping: BvhMapping | None = None,
    target_fps: float = 30.0,
    scale: float | None = None,
    up: str | None = None,
) -> tuple[MotionClip, float]:
    """One BVH file -> (MotionClip, bone-direction error in degrees). Raises BvhError/RetargetError."""
    bvh = read_bvh(path)
    mapping = mapping or detect_mapping(bvh.joint_names)
    fps_text = (index_row or {}).get("fps", "").strip()
    source_fps = float(fps_text) if fps_text else None
    result = retarget_bvh(bvh, mapping, target_fps=target_fps, source_fps=source_fps, scale=scale, up=up)
    if not all(np.isfinite(a).all() for a in (result.rotations_quat_wxyz, result.root_translation, result.offsets)):
        raise RetargetError(f"{path}: retargeting gave NaN or inf (values in the file too large to compute with)")
    namespace = "cmu" if mapping.name == "cmu" else "bvh"
    subject = ((index_row or {}).get("subject") or "").strip() or path.stem.split("_")[0]
    if subject.isdigit():
        subject = f"{int(subject):02d}"
    category = ((index_row or {}).get("category") or "").strip()
    if not category:
        category = infer_category(result.rotations_quat_wxyz, result.root_translation, result.offsets, target_fps)
    clip = MotionClip(
        clip_id=_slug(f"{namespace}-{path.stem}"),
        rotations_quat_wxyz=result.rotations_quat_wxyz,
        root_translation=result.root_translation,
        offsets=result.offsets,
        fps=target_fps,
        category=category,
        source=f"{path.parent.name}/{path.name}",
        performer_id=f"{namespace}:{subject}",
        description=((index_row or {}).get("description") or "").strip(),
    )
    return clip, result.bone_direction_error_deg
