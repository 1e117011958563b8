"""The trainer's one torch FK (trainer.torch_rotations, under the loss, validation and the
SmoothNet baseline) and datagen's numpy FK give the same joint positions."""

import numpy as np
import pytest
import torch

from datagen.kinematics import forward_kinematics as numpy_fk
from datagen.rotations import quat_wxyz_to_matrix, quat_wxyz_to_rot6d
from datagen.skeleton import PARENTS, canonical_rest_offsets
from tests.fixtures import random_quat_wxyz
from trainer.torch_rotations import forward_kinematics as torch_fk
from trainer.torch_rotations import quat_wxyz_to_matrix as torch_quat_wxyz_to_matrix
from trainer.torch_rotations import rot6d_to_matrix

TOLERANCE_M = 1e-5


def random_poses(rng, dtype, batch=3, frames=7):
    """Random local rotations (B, T, 24, 4), root translations (B, T, 3) and rest offsets (B, 24, 3)."""
    q = random_quat_wxyz(rng, (batch, frames, 24)).astype(dtype)
    root = rng.normal(0.0, 2.0, (batch, frames, 3)).astype(dtype)
    offsets = canonical_rest_offsets() * rng.uniform(0.5, 1.5, (batch, 24, 1)) + rng.normal(0, 0.05, (batch, 24, 3))
    return q, root, offsets.astype(dtype)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_torch_and_numpy_fk_agree_on_random_poses_roots_and_bodies(rng, dtype):
    q, root, offsets = random_poses(rng, dtype)
    expected = numpy_fk(q.astype(np.float64), offsets.astype(np.float64), root.astype(np.float64)).positions
    same_dtype = numpy_fk(q, offsets, root).positions
    assert same_dtype.dtype == dtype
    # Local rotations as matrices from numpy, from torch's own quaternion conversion, and through 6D.
    for matrices in (
        torch.from_numpy(quat_wxyz_to_matrix(q)),
        torch_quat_wxyz_to_matrix(torch.from_numpy(q)),
        rot6d_to_matrix(torch.from_numpy(quat_wxyz_to_rot6d(q))),
    ):
        got = torch_fk(matrices, torch.from_numpy(offsets), torch.from_numpy(root), PARENTS)
        assert got.dtype == torch.from_numpy(q).dtype and got.shape == expected.shape
        np.testing.assert_allclose(got.numpy(), expected, atol=TOLERANCE_M, rtol=0)
        np.testing.assert_allclose(got.numpy(), same_dtype, atol=TOLERANCE_M, rtol=0)


def test_one_body_for_every_clip_broadcasts_like_numpy(rng):
    q, root, _ = random_poses(rng, np.float64, batch=2)
    offsets = canonical_rest_offsets() * 1.1  # (24, 3): shared by both clips
    expected = numpy_fk(q, offsets, root).positions
    got = torch_fk(torch.from_numpy(quat_wxyz_to_matrix(q)), torch.from_numpy(offsets), torch.from_numpy(root), PARENTS)
    np.testing.assert_allclose(got.numpy(), expected, atol=1e-12, rtol=0)


def test_matches_the_golden_file(golden_fk):
    offsets = torch.tensor(golden_fk["offsets"], dtype=torch.float64)
    for name, pose in golden_fk["poses"].items():
        matrices = torch_quat_wxyz_to_matrix(torch.tensor(pose["local_quat_wxyz"], dtype=torch.float64))[None]
        got = torch_fk(matrices, offsets, torch.tensor(pose["root_translation"], dtype=torch.float64)[None], PARENTS)
        np.testing.assert_allclose(got[0].numpy(), pose["positions"], atol=1e-9, err_msg=name)
