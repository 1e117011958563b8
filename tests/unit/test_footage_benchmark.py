"""benchmarks/footage.py's geometry: the depth lean, the tilt that takes a lean out, the distance split."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from datagen.skeleton import JOINT_INDEX, canonical_rest_offsets

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "footage.py"


@pytest.fixture(scope="module")
def footage():
    spec = importlib.util.spec_from_file_location("footage_benchmark", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def standing(frames: int = 5) -> tuple[np.ndarray, np.ndarray]:
    q = np.zeros((frames, 24, 4))
    q[..., 0] = 1.0
    return q, np.tile([0.0, 3.0, 0.95], (frames, 1))


@pytest.mark.parametrize("forward", [(0.0, 1.0), (1.0, 0.0), (-0.6, 0.8)])
@pytest.mark.parametrize("degrees", [-10.3, 6.4])
def test_a_tilt_along_the_depth_changes_the_depth_lean_by_its_angle_and_nothing_across(footage, forward, degrees):
    q, root = standing()
    offsets = canonical_rest_offsets()
    camera_forward = np.tile(forward, (len(q), 1))
    across = np.tile([forward[1], -forward[0]], (len(q), 1))  # the camera's right on the floor
    before = footage.joint_positions(q, root, offsets)
    after = footage.joint_positions(footage.tilted_along_depth(q, degrees, camera_forward), root, offsets)
    lean_change = footage.depth_lean_deg(after, camera_forward) - footage.depth_lean_deg(before, camera_forward)
    np.testing.assert_allclose(lean_change, degrees, atol=0.05)
    across_change = footage.depth_lean_deg(after, across) - footage.depth_lean_deg(before, across)
    np.testing.assert_allclose(across_change, 0.0, atol=0.05)
    np.testing.assert_allclose(after[:, 0], before[:, 0], atol=1e-9)  # turned about the pelvis


def test_the_distance_split_puts_a_whole_body_tilt_outside_the_articulated_distance(footage):
    q, root = standing()
    offsets = canonical_rest_offsets()
    forward = np.tile([0.0, 1.0], (len(q), 1))
    raw = footage.joint_positions(q, root, offsets)
    tilted = footage.joint_positions(footage.tilted_along_depth(q, 8.0, forward), root, offsets)
    split = footage.distance_split(raw, tilted)
    assert split["pelvis_distance_mm"] < 1e-6
    assert split["mean_distance_mm"] > 50.0  # 8 degrees about the pelvis moves the head and feet ~0.1 m
    assert split["pose_distance_mm"] == pytest.approx(split["mean_distance_mm"])
    assert split["articulated_distance_mm"] < 1e-3
    bent = q.copy()
    bent[:, JOINT_INDEX["left_elbow"]] = [np.cos(0.6), 0.0, 0.0, np.sin(0.6)]  # an elbow bent: the pose itself changed
    assert footage.distance_split(raw, footage.joint_positions(bent, root, offsets))["articulated_distance_mm"] > 5.0


def noisy_stream(frames: int = 90, joints: int = 3) -> np.ndarray:
    """(T, J, 3) metres: smooth swings plus 1 cm jitter and a 0.5 m jump over four frames."""
    rng = np.random.default_rng(3)
    t = np.arange(frames)[:, None] / 30.0
    phase = np.arange(joints)[None, :]
    smooth = np.stack([np.sin(t + phase), np.cos(2 * t + phase), 0.1 * t + 0 * phase], axis=-1)
    stream = smooth + rng.normal(0.0, 0.01, (frames, joints, 3))
    stream[40:44, :, 0] += 0.5
    return stream


def test_the_least_distance_at_a_jitter_meets_the_jitter_and_beats_any_filter_that_does(footage):
    from scipy.ndimage import gaussian_filter1d

    p = noisy_stream()
    jitter = footage.mean_acceleration(p, 30.0)
    distance, stream = footage.least_distance_at_jitter(p, 0.3)
    assert footage.mean_acceleration(stream, 30.0) <= 0.3 * jitter * 1.01
    assert distance == pytest.approx(np.linalg.norm(stream - p, axis=-1).mean())
    # a Gaussian low-pass at the same jitter is one of the streams the floor is the least over
    for sigma in np.linspace(0.5, 20.0, 400):
        smoothed = gaussian_filter1d(p, sigma, axis=0, mode="nearest")
        if footage.mean_acceleration(smoothed, 30.0) <= 0.3 * jitter:
            break
    assert distance < np.linalg.norm(smoothed - p, axis=-1).mean()
    # a looser jitter leaves the stream nearer; the raw stream's own jitter costs nothing
    assert footage.least_distance_at_jitter(p, 0.6)[0] < distance
    assert footage.least_distance_at_jitter(p, 1.0)[0] == 0.0
