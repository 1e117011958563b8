"""A contact sheet per rendered clip: a few frames with the ground-truth skeleton drawn on.

Frames are evenly spaced over the clip, shown as the viewer sees them (the task's view
transform), enlarged to at least ``MIN_CELL_HEIGHT`` pixels so tiny renders stay legible;
cells keep the render's aspect ratio (16:9, 4:3, square). Each cell's skeleton is drawn
clipped to the cell, so joints out of the frame (a partly-out clip's feet or hands) do
not spill into the next one.
Bones are yellow, visible joints green and joints the depth pass marks hidden red, so an
operator sees at a glance whether the body, the camera and the ground truth agree.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_image_atomic
from datagen.skeleton import PARENTS

MIN_CELL_HEIGHT = 256
PAD = 4
LABEL_HEIGHT = 16
BONE = (1.0, 0.85, 0.1)
VISIBLE = (0.1, 1.0, 0.2)
HIDDEN = (1.0, 0.15, 0.1)


def sheet_frames(num_frames: int, count: int = 4) -> list[int]:
    """Indices of up to ``count`` frames spread evenly over ``num_frames``, first and last included."""
    if num_frames <= count:
        return list(range(num_frames))
    return sorted({int(round(x)) for x in np.linspace(0, num_frames - 1, count)})


def write_task_contact_sheet(
    frames_srgb: list[np.ndarray],
    frame_numbers: list[int],
    joints_2d: np.ndarray,
    visibility: np.ndarray,
    out_png: str | Path,
    title: str = "",
) -> Path:
    """Write the sheet to ``out_png`` atomically.

    frames_srgb: display images (H, W, 3) in [0, 1]; joints_2d (N, J, 2) pixels and
    visibility (N, J) of those frames; frame_numbers label the cells.
    """
    import OpenImageIO as oiio

    h, w = frames_srgb[0].shape[:2]
    zoom = max(1, -(-MIN_CELL_HEIGHT // h))
    cw, ch = w * zoom, h * zoom
    n = len(frames_srgb)
    sheet = oiio.ImageBuf(oiio.ImageSpec(PAD + n * (cw + PAD), LABEL_HEIGHT + ch + PAD, 3, oiio.FLOAT))
    oiio.ImageBufAlgo.fill(sheet, (0.1, 0.1, 0.1))
    labels = True
    for k, (image, number) in enumerate(zip(frames_srgb, frame_numbers)):
        x0, y0 = PAD + k * (cw + PAD), LABEL_HEIGHT
        big = np.repeat(np.repeat(image[..., :3], zoom, axis=0), zoom, axis=1).astype(np.float32)
        cell = oiio.ImageBuf(oiio.ImageSpec(cw, ch, 3, oiio.FLOAT))  # drawing is clipped to its bounds
        cell.set_pixels(oiio.ROI(0, cw, 0, ch, 0, 1, 0, 3), big)
        # Far off-frame points are pulled in (still outside the cell) so pixel coordinates stay small ints.
        pts = np.clip(np.nan_to_num(joints_2d[k] * zoom, nan=-10.0), -4 * max(cw, ch), 5 * max(cw, ch))
        for j, p in enumerate(PARENTS):
            if p >= 0:
                oiio.ImageBufAlgo.render_line(
                    cell, int(pts[p, 0]), int(pts[p, 1]), int(pts[j, 0]), int(pts[j, 1]), BONE, skip_first_point=False
                )
        for (u, v), seen in zip(pts, visibility[k]):
            oiio.ImageBufAlgo.render_box(
                cell, int(u) - 2, int(v) - 2, int(u) + 2, int(v) + 2, VISIBLE if seen else HIDDEN, fill=True
            )
        oiio.ImageBufAlgo.paste(sheet, x0, y0, 0, 0, cell)
        if labels:
            text = f"frame {number + 1}" + (f"  {title}" if k == 0 and title else "")
            if not oiio.ImageBufAlgo.render_text(
                sheet, x0 + 2, LABEL_HEIGHT - 4, text, fontsize=12, textcolor=(0.95, 0.95, 0.95)
            ):
                labels = False
                warnings.warn(
                    f"contact sheet without labels: OpenImageIO text rendering failed "
                    f"({sheet.geterror() or 'no font'})",
                    stacklevel=2,
                )
    out_png = Path(out_png)
    write_image_atomic(sheet, out_png, oiio.UINT8)
    return out_png
