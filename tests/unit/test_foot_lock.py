import numpy as np
import pytest

import trainer.refine.foot_lock as foot_lock_module
from datagen.kinematics import forward_kinematics
from datagen.metrics import FOOT_JOINTS, foot_contacts, foot_skating, mpjpe
from datagen.motion.procedural import generate_clip
from datagen.rotations import axis_angle_to_quat_wxyz, quat_wxyz_to_axis_angle
from trainer.refine.foot_lock import LEGS, ROOT_SHIFT_SIGMA, contact_runs, foot_lock, pin_offsets, two_bone_ik


def jittered_walk(rng, noise_deg: float = 1.5):
    """A procedural walk (known contacts from its clean motion) with per-frame rotation noise: skating feet."""
    clip = generate_clip("locomotion", seed=5, index=0, kind="walk", duration_s=3.0)
    axis_angle = quat_wxyz_to_axis_angle(clip.rotations_quat_wxyz)
    noisy = axis_angle_to_quat_wxyz(axis_angle + rng.normal(0, np.radians(noise_deg), axis_angle.shape))
    clean_positions = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation).positions
    return clip, noisy, foot_contacts(clean_positions, clip.fps)


def test_contact_runs_are_half_open_and_pin_offsets_fade_to_exact_zero():
    contact = np.array([0, 1, 1, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 0], dtype=bool)
    assert contact_runs(contact) == [(1, 3), (10, 13)]
    toe = np.zeros((14, 2))
    toe[:, 0] = np.arange(14) * 0.01  # a sliding toe
    offsets = pin_offsets(toe, contact, blend=2)
    np.testing.assert_allclose(toe[1:3, 0] + offsets[1:3, 0], toe[1:3, 0].mean())  # pinned at the run's mean
    np.testing.assert_allclose(toe[10:13, 0] + offsets[10:13, 0], toe[10:13, 0].mean())
    assert np.all(offsets[6] == 0) and np.all(offsets[13 + 2 :] == 0)  # beyond the blend: exactly zero
    assert 0 < abs(offsets[4, 0]) < abs(offsets[2, 0])  # fading out after the first run


def test_two_bone_ik_puts_the_ankle_on_a_reachable_target(rng):
    clip, _, _ = jittered_walk(rng)
    fk = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation)
    hip, knee, ankle, toe = LEGS[0]
    p = fk.positions
    target = p[:, ankle] + rng.normal(0, 0.03, (len(p), 3))
    leg = np.linalg.norm(clip.offsets[knee]) + np.linalg.norm(clip.offsets[ankle])
    reach = target - p[:, hip]
    far = np.linalg.norm(reach, axis=-1) > 0.98 * leg  # keep the targets within reach
    target[far] = p[far, hip] + reach[far] * (0.98 * leg / np.linalg.norm(reach[far], axis=-1))[:, None]
    hip_turn, knee_turn = two_bone_ik(p[:, hip], p[:, knee], p[:, ankle], p[:, toe], target)
    # Rebuild the leg from the turned rotations: the hip stays, the ankle reaches the target.
    g_hip = hip_turn @ fk.rotations[:, hip]
    g_knee = hip_turn @ knee_turn @ fk.rotations[:, knee]
    new_knee = p[:, hip] + np.einsum("tab,b->ta", g_hip, clip.offsets[knee])
    new_ankle = new_knee + np.einsum("tab,b->ta", g_knee, clip.offsets[ankle])
    np.testing.assert_allclose(new_ankle, target, atol=1e-6)


def test_foot_lock_pins_planted_feet_within_5_mm_and_leaves_swinging_feet_alone(rng):
    clip, noisy, contacts = jittered_walk(rng)
    assert contacts[:, 0].any() and contacts[:, 1].any() and not contacts.all()
    locked, root = foot_lock(noisy, clip.root_translation, clip.offsets, contacts, blend=4)
    before = forward_kinematics(noisy, clip.offsets, clip.root_translation).positions
    after = forward_kinematics(locked, clip.offsets, root).positions
    for side, toe in enumerate(FOOT_JOINTS):
        for start, stop in contact_runs(contacts[:, side]):
            xy = after[start:stop, toe, :2]
            assert np.linalg.norm(xy - xy.mean(axis=0), axis=-1).max() < 0.005, (side, start, stop)
        # A foot far (more than the blend) from any of its contacts: its leg's rotations are untouched.
        near = np.convolve(contacts[:, side].astype(float), np.ones(9), mode="same") > 0
        leg = list(LEGS[side][:3])
        np.testing.assert_array_equal(locked[~near][:, leg], noisy[~near][:, leg])
    np.testing.assert_array_equal(np.delete(locked, [j for leg in LEGS for j in leg[:3]], axis=1),
                                  np.delete(noisy, [j for leg in LEGS for j in leg[:3]], axis=1))  # fmt: skip
    clean = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation).positions
    assert foot_skating(after, clean, fps=clip.fps) < 0.3 * foot_skating(before, clean, fps=clip.fps)
    # The root moves in xy only, and only near contacts (the blend plus the low-pass's reach).
    np.testing.assert_array_equal(root[:, 2], clip.root_translation[:, 2])
    early = contacts.copy()
    early[40:] = False
    _, root = foot_lock(noisy, clip.root_translation, clip.offsets, early, blend=4)
    reach = 4 + int(4 * ROOT_SHIFT_SIGMA + 0.5)
    np.testing.assert_array_equal(root[40 + reach :], clip.root_translation[40 + reach :])
    assert np.abs(root[:40] - clip.root_translation[:40]).max() > 0


def test_a_wandering_root_is_fixed_by_moving_the_root_not_the_legs(rng, monkeypatch):
    """The estimator's root drifts slowly (depth) while its pose is right: foot lock pins the planted
    feet, the root taking most of the correction: the pelvis-relative pose (what MPJPE scores)
    changes clearly less than pinning with the legs alone changes it (the legs take the rest, the
    fast part the root's low-pass leaves)."""
    clip, _, contacts = jittered_walk(rng)
    t = np.arange(len(clip.root_translation)) / clip.fps
    drift = np.stack([0.08 * np.sin(2.1 * t + 0.3), 0.05 * np.sin(1.3 * t), 0 * t], axis=-1)
    wandering = clip.root_translation + drift
    locked, root = foot_lock(clip.rotations_quat_wxyz, wandering, clip.offsets, contacts, blend=4)
    before = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, wandering).positions
    after = forward_kinematics(locked, clip.offsets, root).positions
    clean = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation).positions
    assert foot_skating(after, clean, fps=clip.fps) < 0.3 * foot_skating(before, clean, fps=clip.fps)
    assert np.abs(root - wandering).max() > 0.01  # the root is what moved
    monkeypatch.setattr(foot_lock_module, "root_shift", lambda toe_xy, *args: np.zeros((len(toe_xy), 2)))
    legs_only, same_root = foot_lock(clip.rotations_quat_wxyz, wandering, clip.offsets, contacts, blend=4)
    np.testing.assert_array_equal(same_root, wandering)
    legs_only_cost = mpjpe(forward_kinematics(legs_only, clip.offsets, wandering).positions, before)
    assert mpjpe(after, before) < 0.75 * legs_only_cost, legs_only_cost


def test_foot_lock_without_contacts_is_the_identity_and_refuses_a_bad_mask(rng):
    clip, noisy, _ = jittered_walk(rng)
    locked, root = foot_lock(noisy, clip.root_translation, clip.offsets, np.zeros((len(noisy), 2)))
    np.testing.assert_array_equal(locked, noisy)
    np.testing.assert_array_equal(root, clip.root_translation)
    with pytest.raises(ValueError, match=r"contacts must be \(T, 2\)"):
        foot_lock(noisy, clip.root_translation, clip.offsets, np.zeros((len(noisy), 3)))
