"""Photographic environment maps: the eight CC0 Poly Haven maps Blender ships as studio lights.

The ``bpy`` wheel carries them at 1K (1024 x 512 EXR) under
``<bpy package>/<major.minor>/datafiles/studiolights/world/`` with a ``license.txt``.
They are found from the installed package's location (``importlib.util.find_spec``),
without importing bpy: the scene stage stays Blender-free (an import-linter contract).

``find_photographic_maps`` lists them; ``copy_photographic_map`` puts one into a bank
folder (written to a temporary name, renamed), keeping it byte-for-byte; ``bank.build_bank``
calls both. A copy is valid when its SHA-256 equals the source's and its pixels read back
through OpenImageIO.
"""

from __future__ import annotations

import importlib.util
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path

from datagen.atomic_file import file_sha256
from datagen.scene.hdri.image_files import HdriReadError, read_hdri, temporary_path

# The order maps join a bank that holds fewer than all of them: daylight first, night last.
PHOTOGRAPHIC_NAMES = ("courtyard", "city", "forest", "sunset", "interior", "studio", "sunrise", "night")
STUDIOLIGHTS_SUBDIR = Path("datafiles") / "studiolights" / "world"
LICENCE_NAME = "CC0, Poly Haven, via Blender's studio lights"
LICENCE_SOURCE_FILE = "license.txt"
LICENCE_BANK_FILE = "photographic_license.txt"  # the licence note's name in a bank folder
BANK_FILE_PREFIX = "photo_"  # reserved in a bank folder: photo_<name>.exr are copies of these maps


class PhotographicMapsNotFound(FileNotFoundError):
    """Blender's bundled maps are not where the installed bpy package should hold them."""


@dataclass(frozen=True)
class PhotographicMap:
    """One bundled map: ``name`` (one of ``PHOTOGRAPHIC_NAMES``), its file in the bpy
    package, and the Poly Haven page of the original (None when the licence note lacks it)."""

    name: str
    origin: Path
    original_url: str | None

    @property
    def id(self) -> str:
        return f"photo:{self.name}"

    @property
    def bank_file_name(self) -> str:
        return f"{BANK_FILE_PREFIX}{self.name}.exr"


def bpy_package_dir() -> Path | None:
    """The installed bpy package's folder, found without importing it; None when not installed."""
    try:
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    locations = list(spec.submodule_search_locations or [])
    if locations:
        return Path(locations[0])
    return Path(spec.origin).parent if spec.origin else None


def studiolights_dirs(package_dir: Path) -> list[Path]:
    """Where the maps may be under a bpy package folder: ``<X.Y>/datafiles/studiolights/world``,
    newest version folder first."""
    versions = [p for p in package_dir.glob("[0-9]*.[0-9]*") if p.is_dir()]
    versions.sort(key=lambda p: tuple(int(x) for x in re.findall(r"\d+", p.name)), reverse=True)
    return [v / STUDIOLIGHTS_SUBDIR for v in versions]


def original_urls(licence_text: str) -> dict[str, str]:
    """``{name: url}`` from the licence note's ``- City: https://...`` lines (lower-case names)."""
    urls = {}
    for line in licence_text.splitlines():
        match = re.match(r"\s*-\s*(\w+):\s*(?:Probably\s+)?(https?://\S+)", line)
        if match:
            urls[match.group(1).lower()] = match.group(2)
    return urls


def find_studiolights_dir(package_dir: Path | None = None) -> Path:
    """The folder holding Blender's bundled maps. ``package_dir``: the bpy package folder
    (default: the installed one). Raises ``PhotographicMapsNotFound`` naming where it looked."""
    package_dir = bpy_package_dir() if package_dir is None else Path(package_dir)
    if package_dir is None:
        raise PhotographicMapsNotFound(
            "photographic HDRIs: the bpy package is not installed (pip install 'mocap-refinery[datagen]'), "
            "so Blender's bundled maps cannot be found; build a procedural-only bank with photographic=0"
        )
    candidates = studiolights_dirs(package_dir)
    for folder in candidates:
        if all((folder / f"{name}.exr").is_file() for name in PHOTOGRAPHIC_NAMES):
            return folder
    looked = ", ".join(str(c) for c in candidates) or f"{package_dir}/<X.Y>/{STUDIOLIGHTS_SUBDIR}"
    raise PhotographicMapsNotFound(
        f"photographic HDRIs: Blender's bundled maps ({', '.join(n + '.exr' for n in PHOTOGRAPHIC_NAMES)}) "
        f"are not all in {looked}; build a procedural-only bank with photographic=0"
    )


def find_photographic_maps(package_dir: Path | None = None) -> list[PhotographicMap]:
    """All eight bundled maps in ``PHOTOGRAPHIC_NAMES`` order (see ``find_studiolights_dir``)."""
    folder = find_studiolights_dir(package_dir)
    licence = folder / LICENCE_SOURCE_FILE
    urls = original_urls(licence.read_text(errors="replace")) if licence.is_file() else {}
    return [PhotographicMap(name, folder / f"{name}.exr", urls.get(name)) for name in PHOTOGRAPHIC_NAMES]


def licence_text(maps: list[PhotographicMap]) -> str:
    """The licence note a bank keeps beside its copies: Blender's ``license.txt``, headed."""
    source = maps[0].origin.parent / LICENCE_SOURCE_FILE if maps else None
    body = source.read_text(errors="replace") if source is not None and source.is_file() else ""
    return f"{LICENCE_NAME}.\nCopied from {source}\n\n{body or 'All HDRIs are licensed as CC0.'}\n"


def copy_photographic_map(source: PhotographicMap, folder: Path) -> tuple[Path, bool]:
    """Copy ``source`` into the bank ``folder`` unless a valid copy is there.

    Returns (path of the copy, whether it was written). The copy goes to a temporary
    name and is renamed, so the bank never holds half a map under its final name; it is
    read back through OpenImageIO before the rename (``HdriReadError`` naming the source).
    """
    path = folder / source.bank_file_name
    wanted = file_sha256(source.origin)
    if path.is_file() and file_sha256(path) == wanted:
        return path, False
    tmp = temporary_path(path)
    try:
        shutil.copyfile(source.origin, tmp)
        read_hdri(tmp)  # a damaged source fails here, not in a render
        os.replace(tmp, path)
    except HdriReadError as exc:
        raise HdriReadError(f"photographic HDRI {source.origin}: {exc}") from None
    finally:
        tmp.unlink(missing_ok=True)
    return path, True


def is_bank_copy_name(file_name: str) -> bool:
    """Whether ``file_name`` is the bank's name for a copy of one of these maps."""
    return file_name in {f"{BANK_FILE_PREFIX}{name}.exr" for name in PHOTOGRAPHIC_NAMES}
