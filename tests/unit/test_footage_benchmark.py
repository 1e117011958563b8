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
