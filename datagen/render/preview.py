"""One still of a subject in a pose under an HDRI, for eyeballing (``datagen preview``).

The subject's body and appearance come from its id, the pose is a frame of a procedural
walk on that body, the camera is sampled like a clip's (every joint in view), the floor
and the HDRI's turn and intensity come from ``seed``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.motion.clip import MotionClip
from datagen.motion.procedural import generate_clip
from datagen.scene.body.subject import subject_body
from datagen.scene.camera import CameraRanges, PinholeCamera, sample_camera
from datagen.scene.hdri.bank import HdriEntry
from datagen.scene.render_preset import RenderPreset


@dataclass(frozen=True)
class PreviewResult:
    path: Path
    camera: PinholeCamera
    joints: np.ndarray  # (J, 3) world joint positions of the posed frame
    build_s: float  # numpy body + Blender scene
    render_s: float


def preview_pose(offsets: np.ndarray, seed: int, kind: str = "walk") -> tuple[MotionClip, int]:
    """A procedural clip on this body and the frame to show (mid-clip)."""
    clip = generate_clip(None, seed=seed, index=0, offsets=offsets, kind=kind)
    return clip, clip.num_frames // 2


def render_preview(
    subject_id: int,
    hdri: HdriEntry,
    out_png: str | Path,
    preset: RenderPreset,
    seed: int = 0,
    kind: str = "walk",
    person_height: tuple[float, float] = (0.6, 0.9),
) -> PreviewResult:
    """Render one still to ``out_png``; returns the camera and joints for checking.

    ``person_height``: the range the person's share of the image height is drawn from (a
    still is for looking at the body: bigger than a clip's 0.3-0.95 by default).
    """
    from datagen.render.blender_camera import add_camera
    from datagen.render.rig import build_subject, keyframe_motion
    from datagen.render.scene_builder import (
        add_ground,
        apply_render_preset,
        render_still,
        reset_scene,
        set_world_hdri,
    )
    from datagen.scene.floor import GroundLook

    start = time.perf_counter()
    rng = np.random.default_rng([seed, subject_id])
    body = subject_body(subject_id)
    clip, frame = preview_pose(body.offsets, seed, kind)
    q, root = clip.rotations_quat_wxyz[frame : frame + 1], clip.root_translation[frame : frame + 1]
    fk = forward_kinematics(q, body.offsets, root)
    joints = fk.positions  # (1, J, 3)
    w, h = preset.resolution
    ranges = CameraRanges(
        image_width=w, image_height=h, head_top_m=body.head_top_m, person_height_fraction=person_height
    )
    camera = sample_camera(rng, ranges, joints)

    scene = reset_scene()
    apply_render_preset(scene, preset)
    arm, _ = build_subject(scene, body)
    keyframe_motion(arm, body, body.bone_rotations(fk.rotations, rng, clip.fps), root)
    scene.frame_set(1)
    add_ground(scene, GroundLook.sample(rng, hdri.source))
    rotation, intensity = rng.uniform(0, 2 * np.pi), float(np.exp(rng.uniform(np.log(0.6), np.log(1.6))))
    set_world_hdri(scene, str(hdri.path), rotation, intensity * 2.0**hdri.suggested_exposure_ev)
    add_camera(scene, camera)
    built = time.perf_counter()
    Path(out_png).parent.mkdir(parents=True, exist_ok=True)
    render_still(scene, str(Path(out_png).resolve()))
    done = time.perf_counter()
    return PreviewResult(Path(out_png), camera, joints[0], built - start, done - built)


def render_preview_sheet(
    subject_ids: list[int],
    hdris: list[HdriEntry],
    out_png: str | Path,
    preset: RenderPreset,
    seed: int = 0,
    kind: str = "walk",
    columns: int = 6,
) -> Path:
    """One still per subject (environments taken in turn), tiled ``columns`` wide into ``out_png``.

    The person fills 75-90% of each still's height, so bodies and clothes can be compared.
    """
    import tempfile

    import OpenImageIO as oiio

    from datagen.atomic_file import write_image_atomic

    if not subject_ids or not hdris:
        raise ValueError("a preview sheet needs at least one subject and one environment")
    w, h = preset.resolution
    rows = -(-len(subject_ids) // columns)
    sheet = np.zeros((rows * h, min(columns, len(subject_ids)) * w, 3), dtype=np.float32)
    with tempfile.TemporaryDirectory() as tmp:
        for k, subject in enumerate(subject_ids):
            still = Path(tmp) / f"{k}.png"
            render_preview(
                subject, hdris[k % len(hdris)], still, preset, seed=seed, kind=kind, person_height=(0.75, 0.9)
            )
            pixels = oiio.ImageBuf(str(still)).get_pixels(oiio.FLOAT)[..., :3]
            r, c = divmod(k, columns)
            sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = pixels
    image = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 3, oiio.FLOAT))
    image.set_pixels(oiio.ROI(0, sheet.shape[1], 0, sheet.shape[0], 0, 1, 0, 3), sheet)
    out_png = Path(out_png)
    out_png.parent.mkdir(parents=True, exist_ok=True)
    write_image_atomic(image, out_png, oiio.UINT8)
    return out_png
