"""Writing a file so that it appears complete or not at all: a hidden temporary sibling,
renamed over the final name once written (a rename within a folder is atomic); and a
file's SHA-256, the digest that records and model cards keep of what they wrote."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path


def temporary_sibling(path: Path) -> Path:
    """Hidden name next to ``path`` used while it is written; never matches a ``*.ext`` glob."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def refuse_a_file_in_the_way(target: Path, named: str) -> None:
    """Refuse, before any work, a ``target`` whose folder is a file (``named``: how it was given)."""
    blocker = next((p for p in target.parents if p.exists() and not p.is_dir()), None)
    if blocker is not None:
        raise ValueError(f"{named}: {blocker} is a file, so {target} cannot be written")


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    path = Path(path)
    tmp = temporary_sibling(path)
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_image_atomic(image, path: str | os.PathLike, data_format) -> Path:
    """Write an OpenImageIO ``ImageBuf`` to ``path`` through a temporary sibling that keeps
    the extension (OpenImageIO picks the file format from it)."""
    path = Path(path)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    try:
        if not image.write(str(tmp), data_format):
            raise OSError(f"cannot write {path}: {image.geterror()}")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
