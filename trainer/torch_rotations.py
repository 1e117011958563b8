"""Rotation conversions in torch, matching ``datagen.rotations`` (quat_wxyz, 6D = first two columns)."""

from __future__ import annotations

import torch


def quat_wxyz_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """(..., 4) unit quat_wxyz -> (..., 3, 3)."""
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    w, x, y, z = q.unbind(-1)
    return torch.stack(
        [
            1 - 2 * (y * y + z * z),
            2 * (x * y - w * z),
            2 * (x * z + w * y),
            2 * (x * y + w * z),
            1 - 2 * (x * x + z * z),
            2 * (y * z - w * x),
            2 * (x * z - w * y),
            2 * (y * z + w * x),
            1 - 2 * (x * x + y * y),
        ],
        dim=-1,
    ).reshape(*q.shape[:-1], 3, 3)


def matrix_to_rot6d(m: torch.Tensor) -> torch.Tensor:
    """(..., 3, 3) -> (..., 6): first column then second column."""
    return torch.cat([m[..., :, 0], m[..., :, 1]], dim=-1)


def rot6d_to_matrix(r: torch.Tensor) -> torch.Tensor:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt."""
    a1, a2 = r[..., :3], r[..., 3:]
    b1 = a1 / a1.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    a2 = a2 - (b1 * a2).sum(-1, keepdim=True) * b1
    b2 = a2 / a2.norm(dim=-1, keepdim=True).clamp_min(1e-8)
    return torch.stack([b1, b2, torch.cross(b1, b2, dim=-1)], dim=-1)


def forward_kinematics(
    local_rotations: torch.Tensor, offsets: torch.Tensor, root_translation: torch.Tensor, parents: tuple[int, ...]
) -> torch.Tensor:
    """Joint positions (..., T, J, 3) from local rotation matrices (..., T, J, 3, 3), rest offsets
    (..., J, 3) (one per clip) and root translation (..., T, 3)."""
    offsets = offsets.unsqueeze(-3)  # (..., 1, J, 3): every frame
    globals_, positions = [], []
    for j, p in enumerate(parents):
        if p < 0:
            globals_.append(local_rotations[..., j, :, :])
            positions.append(root_translation)
        else:
            globals_.append(globals_[p] @ local_rotations[..., j, :, :])
            positions.append(positions[p] + (globals_[p] @ offsets[..., j, :, None])[..., 0])
    return torch.stack(positions, dim=-2)
