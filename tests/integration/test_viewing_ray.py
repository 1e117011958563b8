"""The estimate stage's fit from a shard's stored landmarks, and the viewing-ray turn benchmarks/viewing_ray.py
measures."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from datagen.estimate.ground_frame import turned_onto_viewing_ray
from datagen.estimate.landmark_track import LandmarkTrack
from datagen.estimate.rendered_pair import fit_track, refit_clip
from datagen.shards.reader import read_shard

REPO = Path(__file__).resolve().parents[2]
HELDOUT_SHARD = REPO / "data" / "heldout" / "shard-000000.h5"


def vertical_line(frames: int = 3) -> np.ndarray:
    """(T, 5, 3) hip-centred points along the camera's y axis (down), 0.4 m apart."""
    line = np.stack([np.zeros(5), np.linspace(-0.8, 0.8, 5), np.zeros(5)], -1)
    return np.tile(line, (frames, 1, 1))


def test_a_person_on_the_optical_axis_is_not_turned():
    world = vertical_line()
    np.testing.assert_allclose(turned_onto_viewing_ray(world, np.tile([0.0, 0.0, 4.0], (3, 1))), world, atol=1e-12)


def test_the_turn_takes_the_optical_axis_onto_the_ray_about_the_axis_square_to_both():
    root = np.tile([1.0, 2.0, 4.0], (3, 1))  # right of and below the image centre
    ray = root / np.linalg.norm(root, axis=-1, keepdims=True)
    hinge = np.cross([0.0, 0.0, 1.0], ray)
    points = np.stack([np.tile([0.0, 0.0, 1.0], (3, 1)), hinge], axis=1)  # (T, 2, 3)
    turned = turned_onto_viewing_ray(points, root)
    np.testing.assert_allclose(turned[:, 0], ray, atol=1e-12)
    np.testing.assert_allclose(turned[:, 1], hinge, atol=1e-12)  # the least turn: its axis stays put
    world = vertical_line()
    np.testing.assert_allclose(
        np.linalg.norm(turned_onto_viewing_ray(world, root), axis=-1), np.linalg.norm(world, axis=-1), atol=1e-12
    )
    with pytest.raises(ValueError, match="allowed both, yaw, pitch"):
        turned_onto_viewing_ray(world, root, "roll")


@pytest.mark.parametrize("angles", ["pitch", "yaw"])
def test_one_of_the_rays_angles_turns_about_one_camera_axis(angles):
    world = vertical_line()
    root = np.tile([1.0, 2.0, 4.0], (3, 1))
    turned = turned_onto_viewing_ray(world, root, angles)
    top_to_bottom = turned[:, -1] - turned[:, 0]
    if angles == "pitch":  # about the camera's x axis, by the ray's angle below the centre: the lower end comes closer
        assert np.allclose(top_to_bottom[:, 0], 0.0, atol=1e-12)
        tilt = np.degrees(np.arctan2(-top_to_bottom[:, 2], top_to_bottom[:, 1]))
        np.testing.assert_allclose(tilt, np.degrees(np.arctan2(2.0, 4.0)), atol=1e-9)
    else:  # about the camera's y axis: a line along it stays where it is
        np.testing.assert_allclose(turned, world, atol=1e-12)
        axis = turned_onto_viewing_ray(np.array([[[0.0, 0.0, 1.0]]] * 3), root, angles)[:, 0]
        np.testing.assert_allclose(axis, np.tile(np.array([1.0, 0.0, 4.0]) / np.hypot(1.0, 4.0), (3, 1)), atol=1e-12)


@pytest.fixture(scope="module")
def heldout_clips():
    _, clips = read_shard(HELDOUT_SHARD)
    return clips[:6]


def test_refitting_a_shards_stored_landmarks_gives_its_noisy_stream(heldout_clips):
    for clip in heldout_clips:
        fit = refit_clip(clip)
        np.testing.assert_allclose(fit.root_translation, clip.noisy.root_translation, atol=1e-4)
        dots = np.abs(np.sum(fit.rotations_quat_wxyz * clip.noisy.rotations_quat_wxyz, axis=-1))
        assert dots.min() > 1 - 1e-6, clip.clip_id
        np.testing.assert_allclose(fit.confidence, clip.noisy_confidence, atol=1e-6)
        turned = refit_clip(clip, view="ray")
        assert np.abs(turned.root_translation - fit.root_translation).max() > 1e-3  # the turn changes the fit
    track = LandmarkTrack.from_array(clip.landmarks, clip.noisy_confidence.max(axis=1) > 0)
    with pytest.raises(ValueError, match="allowed camera, ray, ray-yaw, ray-pitch"):
        fit_track(track, clip.camera.intrinsics, clip.gravity_mode, view="sideways")


def test_the_benchmark_reports_each_view_and_the_camera_view_is_the_shards_own_stream(tmp_path):
    command = [sys.executable, str(REPO / "benchmarks" / "viewing_ray.py"), str(HELDOUT_SHARD), "--json"]
    result = subprocess.run([*command, "--views", "camera,ray-yaw"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert set(report["mpjpe_mm"]) == {"camera", "ray-yaw"}
    header, clips = read_shard(HELDOUT_SHARD)
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import mpjpe

    def positions(motion, offsets):
        return forward_kinematics(motion.rotations_quat_wxyz, offsets, motion.root_translation).positions

    stored = np.average(
        [mpjpe(positions(c.noisy, c.rest_offsets), positions(c.clean, c.rest_offsets)) for c in clips],
        weights=[c.num_frames for c in clips],
    )
    assert report["mpjpe_mm"]["camera"]["all"]["raw"] == pytest.approx(stored, abs=0.01)
    assert report["mpjpe_mm"]["ray-yaw"]["all"]["raw"] != pytest.approx(stored, abs=0.01)
    assert report["mpjpe_mm"]["camera"]["all"]["refined"] < stored
    bad = subprocess.run([*command, "--views", "camera,sideways"], capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "--views sideways: allowed camera, ray, ray-yaw, ray-pitch" in bad.stderr
