"""The refiner: a transformer over (frame, joint) tokens with residual heads.

Each frame has J joint tokens (the noisy 6D rotation and its confidence, plus a
learned joint embedding) and one translation token (the noisy root translation, plus
its own learned query embedding); every token adds a learned embedding of its frame's
position in the window. A pre-norm encoder attends over all T*(J+1) tokens at once
(``attention = "full"``; ``scaled_dot_product_attention``) or, with ``attention =
"factorized"``, within each frame and then along each token's track over time, far
cheaper for long windows; with ``causal`` a token sees only its own and earlier frames,
for online refinement over a sliding history. With ``view_input``
every token also gets the camera's forward direction in the window's canonical frame, so
the network knows where the body faces relative to the camera. Two heads output a 6D
delta per joint and a translation delta per frame, added to the noisy input; both are
zero-initialised, so the untrained model returns its input exactly. With
``rotation_residual = "composed-root"`` (or ``"composed"``) the pelvis's (or every joint's)
6D output is instead a rotation (the zero output the identity) composed onto the noisy one in
that joint's own frame: an added 6D delta moves a rotation by an amount that depends on the
rotation itself, so one learned on upright bodies facing the window's first heading pulls a
spinning or lying body towards that pose. With
``contact_head`` a third head reads each foot's token (``*_foot``) and gives a logit per
foot and frame that the foot is planted (trained on the clean motion's contacts; the
refiner's foot lock pins the feet it calls planted). With
``output_sigma`` > 0 the refined stream then passes a fixed Gaussian low-pass over time
(the same kernel and edge handling as the Gaussian baseline), inside the network so
training learns residuals that survive it: the heads correct pose, the low-pass keeps
the estimator's frame-to-frame jitter out (measured in the README's evaluation). With
``output_gate`` a fourth head gives each token a gate per frame between the low-passed and
the unfiltered stream (sigmoid; it starts mostly low-passed), so fast limbs can keep their
speed where the fixed low-pass would damp them with the jitter.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from datagen.metrics import FOOT_JOINTS
from trainer.config import ModelConfig
from trainer.torch_rotations import matrix_to_rot6d, rot6d_to_matrix

IDENTITY_ROT6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)  # the first two columns of the identity


class EncoderLayer(nn.Module):
    def __init__(self, d: int, heads: int, feedforward: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.norm1, self.norm2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.qkv, self.out = nn.Linear(d, 3 * d), nn.Linear(d, d)
        self.ff = nn.Sequential(nn.Linear(d, feedforward), nn.GELU(), nn.Dropout(dropout), nn.Linear(feedforward, d))
        self.dropout = nn.Dropout(dropout)  # on the residual branches; none on the attention weights

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        x = x + self.dropout(attend(self.norm1(x), self.qkv, self.out, self.heads, mask))
        return x + self.dropout(self.ff(self.norm2(x)))


def attend(x: torch.Tensor, qkv: nn.Linear, out: nn.Linear, heads: int, mask: torch.Tensor | None) -> torch.Tensor:
    """Multi-head self-attention of (B, N, D) normalised tokens -> (B, N, D)."""
    B, N, D = x.shape
    q, k, v = qkv(x).view(B, N, 3, heads, D // heads).permute(2, 0, 3, 1, 4)
    # Dropout on the attention weights sends CPU attention down its slow math path (6x slower here).
    attended = F.scaled_dot_product_attention(q, k, v, attn_mask=mask)
    return out(attended.transpose(1, 2).reshape(B, N, D))


class SelfAttention(nn.Module):
    """Pre-norm multi-head self-attention over the second-to-last axis of (..., N, D), residual."""

    def __init__(self, d: int, heads: int, dropout: float):
        super().__init__()
        self.heads = heads
        self.norm, self.qkv, self.out = nn.LayerNorm(d), nn.Linear(d, 3 * d), nn.Linear(d, d)
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        return x + self.dropout(attend(self.norm(x), self.qkv, self.out, self.heads, mask))


class FactorizedEncoderLayer(nn.Module):
    """Attention within each frame (a frame's J + 1 tokens), then within each token's track over
    the window's frames (causal when asked), then the feed-forward: per layer T (J+1)^2 + (J+1) T^2
    attention weights instead of full attention's (T (J+1))^2, the same tokens and heads."""

    def __init__(self, d: int, heads: int, feedforward: int, dropout: float):
        super().__init__()
        self.within_frame, self.over_time = SelfAttention(d, heads, dropout), SelfAttention(d, heads, dropout)
        self.norm = nn.LayerNorm(d)
        self.ff = nn.Sequential(nn.Linear(d, feedforward), nn.GELU(), nn.Dropout(dropout), nn.Linear(feedforward, d))
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor, time_mask: torch.Tensor | None) -> torch.Tensor:
        """(B, T, K, D) tokens, ``time_mask`` (T, T) bool or None -> (B, T, K, D)."""
        B, T, K, D = x.shape
        x = self.within_frame(x.reshape(B * T, K, D)).view(B, T, K, D)
        tracks = self.over_time(x.transpose(1, 2).reshape(B * K, T, D), time_mask)
        x = tracks.view(B, K, T, D).transpose(1, 2)
        return x + self.dropout(self.ff(self.norm(x)))


class RefinerNetwork(nn.Module):
    def __init__(self, config: ModelConfig, num_joints: int = 24):
        super().__init__()
        self.config, self.num_joints = config, num_joints
        d = config.d_model
        self.joint_input = nn.Linear(6 + 1, d)
        self.root_input = nn.Linear(3, d)
        self.view_input = nn.Linear(2, d) if config.view_input else None
        self.joint_embedding = nn.Parameter(torch.randn(num_joints, d) * 0.02)
        self.root_query = nn.Parameter(torch.randn(d) * 0.02)
        self.time_embedding = nn.Parameter(torch.randn(config.max_frames, d) * 0.02)
        layer = FactorizedEncoderLayer if config.attention == "factorized" else EncoderLayer
        self.layers = nn.ModuleList(
            layer(d, config.heads, config.feedforward, config.dropout) for _ in range(config.layers)
        )
        self.norm = nn.LayerNorm(d)
        self.rotation_head, self.root_head = nn.Linear(d, 6), nn.Linear(d, 3)
        for head in (self.rotation_head, self.root_head):  # the untrained model is the identity
            nn.init.zeros_(head.weight)
            nn.init.zeros_(head.bias)
        self.contact_head = nn.Linear(d, 1) if config.contact_head else None
        if self.contact_head is not None:  # the untrained model calls no foot planted, so locks nothing
            nn.init.zeros_(self.contact_head.weight)
            nn.init.constant_(self.contact_head.bias, -4.0)
        self.gate_head = nn.Linear(d, 1) if config.output_gate else None
        if self.gate_head is not None:  # starts mostly low-passed (sigmoid(-2) = 0.12 unfiltered)
            nn.init.zeros_(self.gate_head.weight)
            nn.init.constant_(self.gate_head.bias, -2.0)
        # Not saved: the taps follow from the config, so checkpoints keep their keys.
        taps = gaussian_taps(config.output_sigma) if config.output_sigma > 0 else torch.ones(1)
        self.register_buffer("low_pass_taps", taps, persistent=False)

    def frame_mask(self, T: int, device) -> torch.Tensor | None:
        """(N, N) bool, True where attention is allowed: own and earlier frames (causal) or None."""
        if not self.config.causal:
            return None
        frame = torch.arange(T, device=device).repeat_interleave(self.num_joints + 1)
        return frame[None, :] <= frame[:, None]

    def time_mask(self, T: int, device) -> torch.Tensor | None:
        """(T, T) bool for attention over frames: own and earlier frames (causal) or None."""
        if not self.config.causal:
            return None
        frame = torch.arange(T, device=device)
        return frame[None, :] <= frame[:, None]

    def forward(
        self,
        noisy_rot6d: torch.Tensor,
        confidence: torch.Tensor,
        noisy_root: torch.Tensor,
        with_contacts: bool = False,
        view: torch.Tensor | None = None,
    ):
        """(B, T, J, 6), (B, T, J), (B, T, 3) -> refined (B, T, J, 6) and (B, T, 3); with ``with_contacts``
        also the (B, T, 2) contact logits [left, right] (None without a contact head). ``view`` (B, 2):
        the camera's forward direction (x, y) in each window's canonical frame, which a model with
        ``view_input`` needs and others ignore."""
        B, T, J, _ = noisy_rot6d.shape
        if T > self.config.max_frames:
            raise ValueError(f"window of {T} frames: this model's time embedding covers {self.config.max_frames}")
        time = self.time_embedding[:T]
        joints = (
            self.joint_input(torch.cat([noisy_rot6d, confidence[..., None]], -1)) + self.joint_embedding + time[:, None]
        )
        root = self.root_input(noisy_root) + self.root_query + time
        x = torch.cat([joints, root[:, :, None]], dim=2)  # (B, T, J + 1, D)
        if self.view_input is not None:
            if view is None:
                raise ValueError("this model has [model] view_input: give each window's camera direction (view)")
            x = x + self.view_input(view)[:, None, None, :]
        if self.config.attention == "factorized":
            time_mask = self.time_mask(T, x.device)
            for layer in self.layers:
                x = layer(x, time_mask)
        else:
            x, mask = x.reshape(B, T * (J + 1), -1), self.frame_mask(T, x.device)  # frame-major tokens
            for layer in self.layers:
                x = layer(x, mask)
        x = self.norm(x).view(B, T, J + 1, -1)
        rot6d = refined_rotations(noisy_rot6d, self.rotation_head(x[:, :, :J]), self.config.rotation_residual)
        root = noisy_root + self.root_head(x[:, :, J])
        if self.config.output_sigma > 0:
            stream = torch.cat([rot6d.reshape(B, T, J * 6), root], -1)
            smoothed = low_pass_over_time(stream, self.low_pass_taps)
            if self.gate_head is not None:  # (B, T, J + 1, 1) -> one gate per channel of its token
                gate = torch.sigmoid(self.gate_head(x))
                gate = torch.cat(
                    [gate[:, :, :J].expand(B, T, J, 6).reshape(B, T, J * 6), gate[:, :, J].expand(B, T, 3)], -1
                )
                smoothed = smoothed + gate * (stream - smoothed)
            rot6d, root = smoothed[..., : J * 6].reshape(B, T, J, 6), smoothed[..., J * 6 :]
        if not with_contacts:
            return rot6d, root
        contacts = None if self.contact_head is None else self.contact_head(x[:, :, list(FOOT_JOINTS)])[..., 0]
        return rot6d, root, contacts


def refined_rotations(noisy_rot6d: torch.Tensor, delta: torch.Tensor, residual: str) -> torch.Tensor:
    """(B, T, J, 6) noisy 6D and head outputs -> (B, T, J, 6) refined, as ``[model] rotation_residual`` says."""
    if residual == "additive":
        return noisy_rot6d + delta
    composed = slice(None) if residual == "composed" else slice(0, 1)
    identity = torch.tensor(IDENTITY_ROT6D, dtype=delta.dtype, device=delta.device)
    turned = rot6d_to_matrix(noisy_rot6d[:, :, composed].float()) @ rot6d_to_matrix(
        (delta[:, :, composed] + identity).float()
    )
    turned = matrix_to_rot6d(turned).to(noisy_rot6d.dtype)
    if residual == "composed":
        return turned
    return torch.cat([turned, noisy_rot6d[:, :, 1:] + delta[:, :, 1:]], dim=2)


def gaussian_taps(sigma: float) -> torch.Tensor:
    """(2r+1,) normalised Gaussian taps, r = round(4 sigma) as ``scipy.ndimage.gaussian_filter1d``."""
    radius = int(4.0 * sigma + 0.5)
    t = torch.arange(-radius, radius + 1, dtype=torch.float64)
    taps = torch.exp(-0.5 * (t / sigma) ** 2)
    return (taps / taps.sum()).float()


def low_pass_over_time(x: torch.Tensor, taps: torch.Tensor) -> torch.Tensor:
    """(B, T, C) -> (B, T, C) convolved over T with ``taps``, edges repeated (scipy's ``nearest``)."""
    B, T, C = x.shape
    r = (len(taps) - 1) // 2
    channels = F.pad(x.transpose(1, 2), (r, r), mode="replicate")  # (B, C, T + 2r)
    kernel = taps.to(x.dtype).expand(C, 1, -1)
    return F.conv1d(channels, kernel, groups=C).transpose(1, 2)


def parameter_count(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
