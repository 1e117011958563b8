"""A real render through a drifting camera at a 16:9 size: Blender keyframes the camera, and
every frame's ground truth lands on the body the frame shows."""

import json
import subprocess
import sys

import numpy as np
import pytest

from datagen.farm.job import job_for_preset, job_toml, load_job

pytestmark = pytest.mark.slow  # renders


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """One 4-frame clip at 128 x 72 pixels, handheld with a large drift over 2 s (2 fps)."""
    from datagen.scene.hdri import build_bank

    root = tmp_path_factory.mktemp("render-camera")
    build_bank(root / "bank", count=2, width=64)
    text = job_toml(job_for_preset("tiny", str(root / "renders")))
    for old, new in (
        ("resolution = [128, 128]", "resolution = [128, 72]"),
        ("samples = 8", "samples = 2"),
        ("clips = 2", "clips = 1"),
        ("fps = 30.0", "fps = 2.0"),
        ("handheld = 0.0", "handheld = 1.0"),
        ("handheld_deg = 1.0", "handheld_deg = 8.0"),
        ("person_height = [0.5, 0.9]", "person_height = [0.75, 0.9]"),
        ('hdri_bank = "hdri_bank"', f'hdri_bank = "{root / "bank"}"'),
    ):
        assert old in text, old
        text = text.replace(old, new)
    job_file = root / "job.toml"
    job_file.write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "datagen.render.worker", str(job_file)], capture_output=True, text=True, timeout=600
    )
    assert result.returncode == 0, result.stderr[-3000:]
    job = load_job(job_file)
    (task,) = [p for p in (root / "renders" / job.name).iterdir() if not p.name.startswith(".")]
    return task


def test_a_drifting_camera_at_16_9_puts_every_frames_joints_on_the_rendered_body(rendered):
    from datagen.render.rendered_task import load_rendered_task, read_pass

    task = load_rendered_task(rendered)
    assert task.image_size == (128, 72) and task.info["camera"]["handheld"] is True
    gt = task.ground_truth
    extrinsics = gt["extrinsics_world_to_camera"]
    k = gt["intrinsics"]
    # The frames' poses differ by degrees: frame 0's pose would put the last frame's joints
    # pixels away from where the body is drawn.
    cam = np.einsum("ab,jb->ja", extrinsics[0, :3, :3], gt["joints_3d"][-1]) + extrinsics[0, :3, 3]
    frozen = cam[:, :2] / cam[:, 2:] * k[0, 0] + k[:2, 2]
    assert np.abs(frozen - gt["joints_2d"][-1]).max() > 3.0
    on_body, checked = [], 0
    for t, frame in enumerate(task.frame_paths):
        mask = read_pass(frame, "Object Index")[..., 0] > 0.5  # the subject has pass index 1
        assert mask.shape == (72, 128)
        for (u, v), seen in zip(gt["joints_2d"][t], gt["visibility"][t]):
            if seen:
                r, c = int(v), int(u)
                on_body.append(mask[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].any())
                checked += 1
    assert checked > 40 and np.mean(on_body) > 0.9, np.mean(on_body)
    info = json.loads((rendered / "task.json").read_text())
    assert info["image_size"] == [128, 72]
    assert (rendered / "contact_sheet.png").stat().st_size > 1000


def test_the_estimate_stage_pairs_a_drifting_16_9_clip_through_each_frames_camera(tmp_path_factory):
    """MediaPipe on a 320 x 180 handheld clip: found where the ground truth puts the body, and
    the shard's per-frame camera projects the clean motion onto the frames' 2D ground truth."""
    pytest.importorskip("mediapipe")
    from datagen.estimate.blazepose import LANDMARK_INDEX
    from datagen.kinematics import forward_kinematics
    from datagen.scene.hdri import build_bank
    from datagen.shards.reader import read_shard
    from datagen.skeleton import JOINT_INDEX

    root = tmp_path_factory.mktemp("estimate-camera")
    build_bank(root / "bank", count=2, width=64)
    text = job_toml(job_for_preset("tiny", str(root / "renders")))
    for old, new in (
        ("resolution = [128, 128]", "resolution = [320, 180]"),
        ("samples = 8", "samples = 4"),
        ("clips = 2", "clips = 1"),
        ("clip_frames = 4", "clip_frames = 8"),
        ("fps = 30.0", "fps = 4.0"),
        ("handheld = 0.0", "handheld = 1.0"),
        ("handheld_deg = 1.0", "handheld_deg = 4.0"),
        ('hdri_bank = "hdri_bank"', f'hdri_bank = "{root / "bank"}"'),
    ):
        assert old in text, old
        text = text.replace(old, new)
    (root / "job.toml").write_text(text)
    run = lambda *a: subprocess.run([sys.executable, "-m", "datagen", *a], capture_output=True, text=True, timeout=600)  # noqa: E731
    result = run("render", "run", str(root / "job.toml"))
    assert result.returncode == 0, result.stderr[-3000:]
    result = run("estimate", str(root / "renders"), "--out", str(root / "shards"), "--json")
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads(result.stdout)
    assert summary["estimated"] == 1 and summary["detected_frames"] >= 0.75 * summary["frames"]
    check = run("shards", "check", str(root / "shards"))
    assert check.returncode == 0, check.stdout + check.stderr
    _, (clip,) = read_shard(root / "shards" / "shard-000000.h5")
    assert (clip.camera.image_width, clip.camera.image_height) == (320, 180)
    E, K = clip.camera.extrinsics_world_to_camera, clip.camera.intrinsics
    assert E.shape == (8, 4, 4) and np.abs(E[-1] - E[0]).max() > 1e-3  # the drift reaches the shard
    clean = forward_kinematics(clip.clean.rotations_quat_wxyz, clip.rest_offsets, clip.clean.root_translation)
    cam = np.einsum("tij,tkj->tki", E[:, :3, :3], clean.positions) + E[:, None, :3, 3]
    pixels = cam[..., :2] / cam[..., 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]
    np.testing.assert_allclose(pixels, clip.ground_truth_2d, atol=0.05)
    errors = []
    for name in ("left_knee", "right_knee", "left_elbow", "right_elbow", "left_hip", "right_hip"):
        seen = (clip.ground_truth_2d_visibility[:, JOINT_INDEX[name]] > 0) & (clip.noisy_confidence[:, 0] > 0)
        errors += list(
            np.linalg.norm(
                clip.landmarks[seen, LANDMARK_INDEX[name], :2] - clip.ground_truth_2d[seen, JOINT_INDEX[name]], axis=-1
            )
        )
    assert len(errors) > 10 and np.median(errors) < 10.0, np.median(errors)  # pixels, of 320 x 180
