"""A SmoothNet-style baseline (Zeng et al. 2022): a temporal MLP applied to each channel alone.

Every motion channel (each joint's 6D rotation components and the root translation) is
refined from a window of ``WINDOW`` frames of itself only: a linear embedding of the
window, residual blocks of linear + LeakyReLU, and a linear decoder back to the window,
added to the input. Trained with L1 on FK positions plus L1 on acceleration, on the same
training windows as the refiner, for the same number of steps. It has the refiner's
``forward(noisy_rot6d, confidence, noisy_root)`` signature, so clips are refined the
same way (``trainer.refine.refiner.refine_windows``).
"""

from __future__ import annotations

import torch
from torch import nn

WINDOW = 32
HIDDEN = 256
BLOCKS = 3


class SmoothNetBaseline(nn.Module):
    def __init__(self, window: int = WINDOW, hidden: int = HIDDEN, blocks: int = BLOCKS, dropout: float = 0.1):
        super().__init__()
        self.window = window
        self.encode = nn.Linear(window, hidden)
        self.blocks = nn.ModuleList(
            nn.Sequential(
                nn.Linear(hidden, hidden),
                nn.LeakyReLU(0.1),
                nn.Dropout(dropout),
                nn.Linear(hidden, hidden),
                nn.LeakyReLU(0.1),
            )
            for _ in range(blocks)
        )
        self.decode = nn.Linear(hidden, window)
        nn.init.zeros_(self.decode.weight)  # starts as the identity, like the refiner
        nn.init.zeros_(self.decode.bias)

    def forward(
        self, noisy_rot6d: torch.Tensor, confidence: torch.Tensor, noisy_root: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        B, T, J, _ = noisy_rot6d.shape
        x = torch.cat([noisy_rot6d.reshape(B, T, J * 6), noisy_root], dim=-1).transpose(1, 2)  # (B, C, T)
        if T < self.window:  # a clip shorter than the window: pad with its last frame
            x = torch.cat([x, x[..., -1:].expand(B, x.shape[1], self.window - T)], dim=-1)
        h = self.encode(x)
        for block in self.blocks:
            h = h + block(h)
        y = (x + self.decode(h))[..., :T].transpose(1, 2)
        return y[..., : J * 6].reshape(B, T, J, 6), y[..., J * 6 :]


def train_smoothnet(
    train_dataset, parents, steps: int, batch_size: int, learning_rate: float = 1e-3, seed: int = 0
) -> SmoothNetBaseline:
    """Train on ``train_dataset`` (windows of ``WINDOW`` frames) for ``steps`` steps."""
    from trainer.torch_rotations import forward_kinematics, rot6d_to_matrix
    from trainer.train.dataset import collate

    torch.manual_seed(seed)
    model = SmoothNetBaseline()
    optimizer = torch.optim.AdamW(model.parameters(), lr=learning_rate, weight_decay=0.01)
    generator = torch.Generator().manual_seed(seed)
    model.train()
    for _step in range(steps):
        idx = torch.randint(len(train_dataset), (batch_size,), generator=generator).tolist()
        batch = collate([train_dataset[i] for i in idx])
        rot, root = model(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"])
        fk = lambda r6, tr: forward_kinematics(rot6d_to_matrix(r6), batch["rest_offsets"], tr, parents)  # noqa: E731
        pred, clean = fk(rot, root), fk(batch["clean_rot6d"], batch["clean_root"])
        loss = (pred - clean).abs().mean() + (pred.diff(n=2, dim=1) - clean.diff(n=2, dim=1)).abs().mean()
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
        optimizer.step()
    return model.eval()
