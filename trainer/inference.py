"""Refining whole clips with a trained model: overlapping windows, stitched.

A clip is cut into windows of the model's training length every half window (the last
flush with the end); each window is canonicalised as in training (turned and shifted by
its noisy frame 0), refined, moved back, and the windows' outputs are blended with
weights that fall towards each window's ends (a Hann taper), so seams do not jump.
Clips shorter than a window are refined in one window of their own length.
"""

from __future__ import annotations

import numpy as np
import torch

from datagen.rotations import quat_wxyz_to_matrix, quat_wxyz_to_rot6d
from trainer.dataset import canonical_turn, turned_stream


def window_starts(T: int, window: int) -> list[int]:
    if T <= window:
        return [0]
    stride = max(1, window // 2)
    starts = list(range(0, T - window + 1, stride))
    if starts[-1] != T - window:
        starts.append(T - window)
    return starts


@torch.no_grad()
def refine_clip(model, noisy_q: np.ndarray, noisy_root: np.ndarray, confidence: np.ndarray, window: int,
                batch_size: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """noisy (T, J, 4) quat_wxyz, (T, 3), confidence (T, J) -> refined (T, J, 6) 6D and (T, 3), world frame."""
    model.eval()
    T = len(noisy_q)
    w = min(window, T)
    rot6d = quat_wxyz_to_rot6d(noisy_q).astype(np.float32)
    root_rot = quat_wxyz_to_matrix(noisy_q[:, 0])
    device = next(model.parameters()).device
    starts = window_starts(T, w)
    out_rot, out_root, weight = np.zeros((T, noisy_q.shape[1], 6)), np.zeros((T, 3)), np.zeros(T)
    taper = np.hanning(w + 2)[1:-1] if len(starts) > 1 else np.ones(w)
    for k in range(0, len(starts), batch_size):
        chunk = starts[k:k + batch_size]
        turns, shifts, inputs = [], [], []
        for s in chunk:
            turn = canonical_turn(noisy_q[s, 0])
            r6, root = turned_stream(rot6d[s:s + w], root_rot[s:s + w], noisy_root[s:s + w], turn)
            shift = np.array([root[0, 0], root[0, 1], 0.0])
            turns.append(turn)
            shifts.append(shift)
            inputs.append((r6, root - shift, confidence[s:s + w]))
        tensor = lambda i: torch.as_tensor(np.stack([x[i] for x in inputs]), dtype=torch.float32, device=device)  # noqa: E731
        pred_rot, pred_root = model(tensor(0), tensor(2), tensor(1))
        pred_rot, pred_root = pred_rot.float().cpu().numpy(), pred_root.float().cpu().numpy()
        for s, turn, shift, r6, rt in zip(chunk, turns, shifts, pred_rot, pred_root):
            back = turn.T
            r6 = r6.astype(np.float64)
            # Undo the turn on the root joint's rotation (both 6D columns) and on the translation.
            r6[:, 0, :3], r6[:, 0, 3:] = r6[:, 0, :3] @ back.T, r6[:, 0, 3:] @ back.T
            out_rot[s:s + w] += taper[:, None, None] * r6
            out_root[s:s + w] += taper[:, None] * ((rt + shift) @ back.T)
            weight[s:s + w] += taper
    weight = np.maximum(weight, 1e-9)
    return out_rot / weight[:, None, None], out_root / weight[:, None]
