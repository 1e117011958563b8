"""A PNG preview of the whole bank: tone-mapped thumbnails in a grid, each labelled.

Thumbnails are box-filtered in linear light with OpenImageIO, exposed per map (its
log-average luminance to mid-grey, so dark and bright maps are both legible; the label
gives the real mean luminance), compressed with extended Reinhard on luminance and
encoded to sRGB. Labels (id, kind, mean luminance; photographic maps in amber, user maps
in blue) use OpenImageIO's text rendering and its bundled font; if that fails (no font),
the sheet is written without labels and ``labelled`` says so.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_image_atomic
from datagen.scene.hdri.bank import HdriEntry, load_bank
from datagen.scene.hdri.equirect import luminance, pixel_solid_angles
from datagen.scene.hdri.image_files import read_hdri
from datagen.srgb import linear_to_srgb

PAD = 6  # pixels between and around the cells
LABEL_HEIGHT = 18
BACKGROUND = (0.12, 0.12, 0.12)
# Label colour by source, so photographic and user maps stand out from generated ones.
LABEL_COLOURS = {"procedural": (0.95, 0.95, 0.95), "photographic": (1.0, 0.85, 0.35), "user": (0.55, 0.85, 1.0)}


@dataclass(frozen=True)
class ContactSheet:
    path: Path
    width: int
    height: int
    labelled: bool


def sheet_size(num_maps: int, columns: int = 6, thumb_width: int = 256) -> tuple[int, int]:
    """(width, height) in pixels of the sheet for ``num_maps`` thumbnails."""
    rows = max(1, -(-num_maps // columns))
    cols = min(columns, max(num_maps, 1))
    return cols * (thumb_width + PAD) + PAD, rows * (thumb_width // 2 + LABEL_HEIGHT + PAD) + PAD


def tone_map(image: np.ndarray, exposure: float | None = None) -> np.ndarray:
    """(H, W, 3) scene-linear -> (H, W, 3) display sRGB in [0, 1].

    ``exposure`` multiplies the radiance; None picks it so the solid-angle weighted
    log-average luminance maps to 0.18. Extended Reinhard with white point 4 (after
    exposure) on luminance, keeping hue; then the sRGB transfer curve.
    """
    lum = luminance(image)
    if exposure is None:
        weights = np.broadcast_to(pixel_solid_angles(*image.shape[:2]), lum.shape)
        log_avg = np.exp(np.sum(weights * np.log(lum + 1e-6)) / weights.sum())
        exposure = 0.18 / max(log_avg, 1e-9)
    scaled = lum * exposure
    white = 4.0
    mapped = scaled * (1.0 + scaled / white**2) / (1.0 + scaled)
    rgb = image * (exposure * mapped / np.maximum(scaled, 1e-12))[..., None]
    return linear_to_srgb(rgb)


def _thumbnail(entry: HdriEntry, thumb_width: int) -> np.ndarray:
    import OpenImageIO as oiio

    image = read_hdri(entry.path)
    src = oiio.ImageBuf(oiio.ImageSpec(image.shape[1], image.shape[0], 3, oiio.FLOAT))
    src.set_pixels(oiio.ROI(0, image.shape[1], 0, image.shape[0], 0, 1, 0, 3), image)
    # Box filter: a sharp filter rings around the sun into negative values.
    small = oiio.ImageBufAlgo.resize(
        src, filtername="box", roi=oiio.ROI(0, thumb_width, 0, thumb_width // 2, 0, 1, 0, 3)
    )
    pixels = np.asarray(small.get_pixels(oiio.FLOAT), dtype=np.float64).reshape(thumb_width // 2, thumb_width, 3)
    return tone_map(np.maximum(pixels, 0.0))


def write_contact_sheet(
    bank_folder: str | Path, out_png: str | Path, columns: int = 6, thumb_width: int = 256
) -> ContactSheet:
    """Write a preview PNG of every map ``load_bank(bank_folder)`` lists; atomically."""
    import OpenImageIO as oiio

    entries = load_bank(bank_folder)
    if not entries:
        raise ValueError(f"write_contact_sheet: the HDRI bank {bank_folder} is empty")
    if thumb_width < 16 or thumb_width % 2:
        raise ValueError(f"thumb_width must be an even number >= 16, got {thumb_width}")
    width, height = sheet_size(len(entries), columns, thumb_width)
    sheet = oiio.ImageBuf(oiio.ImageSpec(width, height, 3, oiio.FLOAT))
    oiio.ImageBufAlgo.fill(sheet, BACKGROUND)
    labelled = True
    cell_h = thumb_width // 2 + LABEL_HEIGHT + PAD
    for i, entry in enumerate(entries):
        x = PAD + (i % columns) * (thumb_width + PAD)
        y = PAD + (i // columns) * cell_h
        thumb = _thumbnail(entry, thumb_width)
        sheet.set_pixels(oiio.ROI(x, x + thumb_width, y, y + thumb_width // 2, 0, 1, 0, 3), thumb.astype(np.float32))
        if labelled:
            # Photographic ids name the map ("photo:city"): the kind would only repeat it.
            kind = "" if entry.source == "photographic" else f" {entry.kind}"
            text = f"{entry.id}{kind}  L={entry.mean_luminance:.3g}"
            ok = oiio.ImageBufAlgo.render_text(
                sheet, x + 2, y + thumb_width // 2 + LABEL_HEIGHT - 5, text, fontsize=12,
                textcolor=LABEL_COLOURS.get(entry.source, LABEL_COLOURS["procedural"]),
            )  # fmt: skip
            if not ok:
                labelled = False
                warnings.warn(
                    f"contact sheet without labels: OpenImageIO text rendering failed "
                    f"({sheet.geterror() or 'no font'})",
                    stacklevel=2,
                )
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    write_image_atomic(sheet, out_png, oiio.UINT8)
    return ContactSheet(out_png, width, height, labelled)
