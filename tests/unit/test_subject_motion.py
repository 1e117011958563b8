"""A library clip put on another body keeps its feet planted and its proportions."""

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.metrics import foot_skating
from datagen.motion.bvh import read_bvh
from datagen.motion.bvh_mapping import detect_mapping
from datagen.motion.procedural import generate_clip
from datagen.motion.retarget import retarget_bvh
from datagen.motion.subject_motion import lock_weights, motion_on_subject
from datagen.skeleton import leg_length


def test_lock_weights_cover_contacts_and_fade_at_their_edges():
    contact = np.zeros(20, bool)
    contact[5:10] = True
    weight, runs = lock_weights(contact)
    assert runs == [(5, 10)]
    assert np.all(weight[5:10] == 1.0) and weight[4] == 0.75 and weight[2] == 0.25 and weight[1] == 0.0
    assert weight[10] == 0.75 and weight[13] == 0.0


@pytest.mark.parametrize("scale", [0.85, 1.15])
def test_a_procedural_walk_on_a_smaller_or_larger_body_stays_planted(scale):
    clip = generate_clip("locomotion", seed=3, index=1, kind="walk")
    offsets = clip.offsets * scale
    q, root = motion_on_subject(clip.rotations_quat_wxyz, clip.root_translation, clip.offsets, offsets, clip.fps)
    positions = forward_kinematics(q, offsets, root).positions
    assert foot_skating(positions, fps=clip.fps) < 0.5
    assert positions[..., 2].min() > -0.005  # re-grounded, nothing under the floor
    # The path scales with the legs: a longer body covers more ground with the same strides.
    travel = np.linalg.norm(root[-1, :2] - root[0, :2])
    source_travel = np.linalg.norm(clip.root_translation[-1, :2] - clip.root_translation[0, :2])
    assert travel == pytest.approx(source_travel * scale, rel=1e-6)
    assert leg_length(offsets) / leg_length(clip.offsets) == pytest.approx(scale)


@pytest.mark.needs_shared
def test_a_cmu_walk_on_another_body_skates_no_more_than_the_source(shared_dir):
    bvh = read_bvh(shared_dir / "motions" / "cmu" / "07_01.bvh")
    clip = retarget_bvh(bvh, detect_mapping(bvh.joint_names))
    source = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation).positions
    source_skating = foot_skating(source, fps=30.0)
    assert source_skating > 1.0  # real mocap does skate a little
    for scale in (0.9, 1.12):
        offsets = clip.offsets * scale
        q, root = motion_on_subject(clip.rotations_quat_wxyz, clip.root_translation, clip.offsets, offsets, 30.0)
        positions = forward_kinematics(q, offsets, root).positions
        assert foot_skating(positions, fps=30.0) <= source_skating
        # Only the legs were touched: the upper body's rotations are the source's.
        np.testing.assert_allclose(np.abs(np.sum(q[:, 12:] * clip.rotations_quat_wxyz[:, 12:], -1)), 1.0, atol=1e-6)
