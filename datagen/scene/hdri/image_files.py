"""HDR image files: EXR out with the OpenEXR bindings, any HDR format in with OpenImageIO.

Files are written to a temporary name in the target folder and renamed into place,
so a bank folder never holds a half-written map under its final name.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

# Header attribute of the EXR files the bank generates: JSON of their provenance.
PROVENANCE_ATTRIBUTE = "mocap_refinery_hdri"


class HdriReadError(ValueError):
    """An HDRI file that cannot be read, or is not a usable environment map."""


def temporary_path(path: Path) -> Path:
    """A hidden sibling of ``path`` for writing before the rename (ends in '.tmp')."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def write_exr(path: str | Path, image: np.ndarray, provenance: dict[str, Any] | None = None) -> Path:
    """Write an (H, W, 3) scene-linear RGB image as a float32 ZIP-compressed EXR, atomically.

    ``provenance`` (JSON-serialisable) goes into the header as ``PROVENANCE_ATTRIBUTE``.
    """
    import OpenEXR

    path = Path(path)
    image = np.ascontiguousarray(image, dtype=np.float32)
    if image.ndim != 3 or image.shape[-1] != 3:
        raise ValueError(f"write_exr: expected (H, W, 3) RGB, got {image.shape}")
    header: dict[str, Any] = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    if provenance is not None:
        header[PROVENANCE_ATTRIBUTE] = json.dumps(provenance, sort_keys=True)
    tmp = temporary_path(path)
    try:
        with OpenEXR.File(header, {"RGB": image}) as exr:
            exr.write(str(tmp))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def read_provenance(path: str | Path) -> dict[str, Any] | None:
    """The generator's provenance stored in an EXR header, or None (not ours, or unreadable)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        oiio.geterror()  # clear OIIO's pending error message
        return None
    try:
        value = inp.spec().getattribute(PROVENANCE_ATTRIBUTE)
    finally:
        inp.close()
    if not isinstance(value, str):
        return None
    try:
        return json.loads(value)
    except json.JSONDecodeError:
        return None


def read_hdri(path: str | Path) -> np.ndarray:
    """Read an environment map (EXR, Radiance .hdr, or any format OpenImageIO reads).

    Returns (H, W, 3) float32 scene-linear RGB: one channel is repeated to grey, extra
    channels (alpha) are dropped, negative values (which some tools leave behind) are
    clipped to 0. Raises ``HdriReadError`` naming the file if it cannot be read or holds
    non-finite values.
    """
    import OpenImageIO as oiio

    path = Path(path)
    if not path.is_file():
        raise HdriReadError(f"HDRI file {path} does not exist")
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise HdriReadError(f"cannot read HDRI file {path}: {oiio.geterror() or 'unknown format'}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
        error = inp.geterror()
    finally:
        inp.close()
    if pixels is None or error:
        raise HdriReadError(f"cannot read the pixels of HDRI file {path}: {error or oiio.geterror() or 'truncated?'}")
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    if spec.nchannels == 1:
        pixels = np.repeat(pixels, 3, axis=-1)
    elif spec.nchannels == 2:
        raise HdriReadError(f"HDRI file {path} has 2 channels; expected grey or RGB")
    rgb = np.ascontiguousarray(pixels[..., :3])
    if not np.all(np.isfinite(rgb)):
        raise HdriReadError(f"HDRI file {path} contains NaN or infinite pixels")
    return np.maximum(rgb, 0.0)
