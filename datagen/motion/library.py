"""A motion library on disk: one ``.npz`` per clip plus ``library.json``, the index.

    LIB/
      library.json            {"version": 1, "clips": {clip_id: entry, ...}}
      clips/<clip_id>.npz     rotations_quat_wxyz (T, J, 4), root_translation (T, 3),
                              offsets (J, 3), meta (JSON: fps, category, source, ...)

Each clip file and the index are written under a temporary name and renamed, so a
killed import leaves at worst a clip file the index does not list yet; the next import
finds it by its source fingerprint and does not redo it.
"""

from __future__ import annotations

import io
import json
import os
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_bytes_atomic
from datagen.motion.clip import MotionClip

LIBRARY_VERSION = 1
INDEX_NAME = "library.json"


class LibraryError(ValueError):
    """A library that cannot be read or a clip that is not in it; names the path."""


@dataclass(frozen=True)
class LibraryEntry:
    """What the index knows of a clip without loading it."""

    clip_id: str
    source: str
    category: str
    performer_id: str
    frames: int
    fps: float
    description: str
    fingerprint: str  # identifies the source (file hash + import settings, or generator seed)
    quality: dict

    @property
    def num_frames(self) -> int:
        return self.frames

    @property
    def duration_s(self) -> float:
        return self.frames / self.fps


class MotionLibrary:
    """Open (or create) the library at ``root``."""

    def __init__(self, root: str | os.PathLike, create: bool = False):
        self.root = Path(root)
        self.index_path = self.root / INDEX_NAME
        if not self.index_path.exists():
            if not create:
                raise LibraryError(
                    f"{self.root}: not a motion library (no {INDEX_NAME}); "
                    "make one with `datagen motions import` or `datagen motions generate`"
                )
            if self.root.exists() and not self.root.is_dir():
                raise LibraryError(
                    f"{self.root}: a file, not a folder; a motion library is a folder (give a new or library folder)"
                )
            (self.root / "clips").mkdir(parents=True, exist_ok=True)
            self._entries: dict[str, LibraryEntry] = {}
            self._save_index()
            return
        try:
            data = json.loads(self.index_path.read_text())
            if data.get("version") != LIBRARY_VERSION:
                raise LibraryError(
                    f"{self.index_path}: library version {data.get('version')!r}, "
                    f"this mocap-refinery reads {LIBRARY_VERSION}"
                )
            self._entries = {k: LibraryEntry(**v) for k, v in data["clips"].items()}
            for key, entry in self._entries.items():
                if key != entry.clip_id or not isinstance(entry.frames, int) or entry.frames < 1:
                    raise LibraryError(
                        f"{self.index_path}: entry {key!r} is damaged (clip_id {entry.clip_id!r}, "
                        f"frames {entry.frames!r}); re-import the library"
                    )
        except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
            if isinstance(exc, LibraryError):
                raise
            raise LibraryError(f"{self.index_path}: unreadable index: {exc}") from None

    # -- reading ----------------------------------------------------------------

    def entries(self) -> list[LibraryEntry]:
        return list(self._entries.values())

    def __len__(self) -> int:
        return len(self._entries)

    def __contains__(self, clip_id: str) -> bool:
        return clip_id in self._entries

    def fingerprints(self) -> set[str]:
        return {e.fingerprint for e in self._entries.values()}

    def clip_path(self, clip_id: str) -> Path:
        return self.root / "clips" / f"{clip_id}.npz"

    def load(self, clip_id: str) -> MotionClip:
        if clip_id not in self._entries:
            known = ", ".join(sorted(self._entries)[:10])
            raise LibraryError(f"{self.root}: no clip {clip_id!r} (clips include: {known})")
        path = self.clip_path(clip_id)
        try:
            with np.load(path) as data:
                meta = json.loads(str(data["meta"]))
                clip = MotionClip(
                    clip_id=clip_id,
                    rotations_quat_wxyz=data["rotations_quat_wxyz"],
                    root_translation=data["root_translation"],
                    offsets=data["offsets"],
                    fps=meta["fps"],
                    category=meta["category"],
                    source=meta["source"],
                    performer_id=meta["performer_id"],
                    description=meta.get("description", ""),
                )
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
            raise LibraryError(f"{path}: unreadable clip: {exc}") from None
        if clip.num_frames != self._entries[clip_id].frames:
            raise LibraryError(
                f"{path}: {clip.num_frames} frames, the index ({self.index_path}) lists "
                f"{self._entries[clip_id].frames}; re-import the clip"
            )
        return clip

    # -- writing ----------------------------------------------------------------

    def add(self, clip: MotionClip, fingerprint: str, quality: dict, save_index: bool = True) -> LibraryEntry:
        """Store ``clip`` (replacing one with the same id) and list it in the index."""
        meta = {
            "fps": clip.fps,
            "category": clip.category,
            "source": clip.source,
            "performer_id": clip.performer_id,
            "description": clip.description,
        }
        buffer = io.BytesIO()
        np.savez_compressed(
            buffer,
            rotations_quat_wxyz=np.asarray(clip.rotations_quat_wxyz, dtype=np.float32),
            root_translation=np.asarray(clip.root_translation, dtype=np.float32),
            offsets=np.asarray(clip.offsets, dtype=np.float32),
            meta=np.array(json.dumps(meta)),
        )
        write_bytes_atomic(self.clip_path(clip.clip_id), buffer.getvalue())
        entry = LibraryEntry(
            clip.clip_id,
            clip.source,
            clip.category,
            clip.performer_id,
            clip.num_frames,
            float(clip.fps),
            clip.description,
            fingerprint,
            quality,
        )
        self._entries[clip.clip_id] = entry
        if save_index:
            self._save_index()
        return entry

    def save(self) -> None:
        self._save_index()

    def _save_index(self) -> None:
        data = {"version": LIBRARY_VERSION, "clips": {k: e.__dict__ for k, e in sorted(self._entries.items())}}
        write_bytes_atomic(self.index_path, (json.dumps(data, indent=1) + "\n").encode())
