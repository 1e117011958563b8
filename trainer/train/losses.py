"""The five-term refiner loss, each term logged.

L1 on the 6D rotation (the refined rotation re-orthonormalised), on the root
translation, on the forward-kinematics joint positions (each clip's own rest offsets for
both prediction and target), on joint velocity and on joint acceleration (first and
second differences per frame). Positions are in metres, not centimetres, so they share
the rotation term's order of magnitude. A model with a contact head adds a sixth term:
binary cross-entropy of its per-foot logits against the clean motion's contacts. With
``[loss] speed`` > 0 another: L1 on each joint's speed relative to the pelvis (the length
of its per-frame step only), which a damped limb pays for even where its phase is unsure.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from trainer.config import LossConfig
from trainer.torch_rotations import forward_kinematics, matrix_to_rot6d, rot6d_to_matrix

TERMS = ("rotation", "root", "position", "velocity", "acceleration")
CONTACT_TERM = "contact"
SPEED_TERM = "speed"


def refiner_loss(
    pred_rot6d: torch.Tensor,
    pred_root: torch.Tensor,
    batch: dict,
    weights: LossConfig,
    parents: tuple[int, ...],
    contact_logits: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """(weighted total, {term: value}) for predictions (B, T, J, 6) and (B, T, 3), and the contact
    head's (B, T, 2) logits when the model has one."""
    pred_matrix = rot6d_to_matrix(pred_rot6d.float())
    clean_matrix = rot6d_to_matrix(batch["clean_rot6d"])
    pred_pos = forward_kinematics(pred_matrix, batch["rest_offsets"], pred_root.float(), parents)
    clean_pos = forward_kinematics(clean_matrix, batch["rest_offsets"], batch["clean_root"], parents)
    position_error = pred_pos - clean_pos  # (B, T, J, 3)
    if weights.position_frame == "pelvis":
        # Each frame's joints relative to its pelvis: a root translation error (the root term's) no
        # longer sets every joint's sign, so the L1 gradient reaches the pelvis rotation.
        position_error = position_error - position_error[:, :, :1]
    terms = {
        "rotation": (matrix_to_rot6d(pred_matrix) - batch["clean_rot6d"]).abs().mean(),
        "root": (pred_root.float() - batch["clean_root"]).abs().mean(),
        "position": position_error.abs().mean(),
        "velocity": (pred_pos.diff(dim=1) - clean_pos.diff(dim=1)).abs().mean(),
        "acceleration": (pred_pos.diff(n=2, dim=1) - clean_pos.diff(n=2, dim=1)).abs().mean(),
    }
    if weights.speed > 0:
        terms[SPEED_TERM] = (limb_speed(pred_pos) - limb_speed(clean_pos)).abs().mean()
    if contact_logits is not None:
        terms[CONTACT_TERM] = F.binary_cross_entropy_with_logits(contact_logits.float(), batch["clean_contact"])
    total = sum(getattr(weights, name) * value for name, value in terms.items())
    return total, terms


def limb_speed(positions: torch.Tensor) -> torch.Tensor:
    """(B, T, J, 3) joint positions -> (B, T - 1, J - 1) per-frame step length of each joint but
    the pelvis, relative to the pelvis (what ``trainer eval``'s over-smoothing check measures)."""
    local = positions[:, :, 1:] - positions[:, :, :1]
    return (local.diff(dim=1).square().sum(-1) + 1e-12).sqrt()
