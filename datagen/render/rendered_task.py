"""Reading a rendered task (format ``mocap-refinery/rendered-task`` v1) without Blender.

A task folder holds ``frames/frame_NNNN.exr`` (multilayer EXR, one subimage per pass,
channels named ``ViewLayer.<Pass>.<Channel>``), ``ground_truth.npz``, ``task.json`` and,
once complete, ``done.json``. Each task has its own image size (``task.json``
``image_size``, [width, height]) and a world-to-camera matrix per frame
(``extrinsics_world_to_camera`` (T, 4, 4)): a handheld camera's frames differ. The estimator stage and the contact sheets read it
through this module.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.srgb import linear_to_srgb

TASK_FORMAT = "mocap-refinery/rendered-task"
TASK_FORMAT_VERSION = 1
DONE_NAME = "done.json"
GROUND_TRUTH_FIELDS = (
    "rotations_quat_wxyz",
    "root_translation",
    "rest_offsets",
    "joints_3d",
    "joints_2d",
    "visibility",
    "intrinsics",
    "extrinsics_world_to_camera",
)
# View transforms the display conversion knows; "Standard" is the sRGB curve, no tone map.
VIEW_TRANSFORMS = ("Standard",)


def read_pass(path: str | Path, render_pass: str) -> np.ndarray:
    """(H, W, C) float32 pixels of one pass ("Combined", "Depth", "Normal", ...) of an EXR frame.

    Channels come in the file's order (Combined: R, G, B, A; Depth: Z).
    """
    import OpenImageIO as oiio

    image = oiio.ImageInput.open(str(path))
    if image is None:
        raise OSError(f"{path}: cannot open: {oiio.geterror()}")
    try:
        return _read_pass_pixels(image, path, render_pass)
    except UnicodeDecodeError as exc:  # OpenImageIO hands damaged channel names over as bytes that are not text
        raise OSError(f"{path}: damaged EXR header (channel names are not text: {exc.reason})") from None
    finally:
        image.close()


def _read_pass_pixels(image, path, render_pass: str) -> np.ndarray:
    """The pass's channels from the first subimage that has them, from an open ImageInput."""
    prefix = f"ViewLayer.{render_pass}."
    found = []
    for sub in range(64):
        if not image.seek_subimage(sub, 0):
            break
        names = image.spec().channelnames
        found += sorted({n.split(".")[1] for n in names if n.count(".") >= 2})
        if any(n.startswith(prefix) for n in names):
            pixels = image.read_image("float")
            if pixels is None:
                raise OSError(f"{path}: cannot read pass {render_pass}: {image.geterror()}")
            keep = [k for k, n in enumerate(names) if n.startswith(prefix)]
            return np.ascontiguousarray(pixels[..., keep], dtype=np.float32)
    raise OSError(f"{path}: no pass {render_pass!r}; passes present: {', '.join(sorted(set(found))) or 'none'}")


def display_srgb(linear_rgb: np.ndarray, view_transform: str) -> np.ndarray:
    """(..., 3) scene-linear Rec.709 -> (..., 3) display sRGB in [0, 1], as Blender shows it."""
    if view_transform not in VIEW_TRANSFORMS:
        raise ValueError(f"view transform {view_transform!r}: this version converts {', '.join(VIEW_TRANSFORMS)}")
    return linear_to_srgb(linear_rgb).astype(np.float32)


@dataclass(frozen=True)
class RenderedTask:
    """A finished task folder: its metadata, ground truth and frame paths."""

    folder: Path
    info: dict  # task.json
    ground_truth: dict[str, np.ndarray]  # GROUND_TRUTH_FIELDS

    @property
    def task_id(self) -> str:
        return self.info["task"]["task_id"]

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) of this task's frames: drawn per task, so jobs mix sizes."""
        width, height = self.info["image_size"]
        return int(width), int(height)

    @property
    def frame_paths(self) -> list[Path]:
        return [self.folder / "frames" / name for name in self.info["frames"]]

    def display_frame(self, t: int) -> np.ndarray:
        """(H, W, 3) display sRGB of frame ``t`` with the view transform the task recorded."""
        return display_srgb(read_pass(self.frame_paths[t], "Combined")[..., :3], self.info["view_transform"])


def is_task_done(folder: str | Path) -> bool:
    return (Path(folder) / DONE_NAME).is_file()


def load_rendered_task(folder: str | Path) -> RenderedTask:
    """A finished task; errors name the folder and what is missing or of the wrong version."""
    folder = Path(folder)
    if not is_task_done(folder):
        raise ValueError(f"{folder}: not a finished rendered task (no {DONE_NAME})")
    info = json.loads((folder / "task.json").read_text())
    if info.get("format") != TASK_FORMAT or info.get("format_version") != TASK_FORMAT_VERSION:
        raise ValueError(
            f"{folder}/task.json: format {info.get('format')!r} version {info.get('format_version')!r}; "
            f"this version reads {TASK_FORMAT!r} version {TASK_FORMAT_VERSION}"
        )
    with np.load(folder / "ground_truth.npz") as npz:
        missing = [k for k in GROUND_TRUTH_FIELDS if k not in npz.files]
        if missing:
            raise ValueError(f"{folder}/ground_truth.npz: missing {', '.join(missing)}")
        gt = {k: npz[k] for k in npz.files}
    return RenderedTask(folder, info, gt)
