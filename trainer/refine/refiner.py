"""The refiner as a product: load a checkpoint, refine any clip, or stream frame by frame.

>>> refiner = Refiner.load()                         # the shipped refiner
>>> refiner = Refiner.load("runs/small")             # or a run folder or a checkpoint file
>>> rotations, root = refiner.refine(q, root, fps=25)  # (T, 24, 4) quat_wxyz, (T, 3) m, Z up

Whole clips are cut into windows of the model's training length, overlapping by
``overlap`` of a window; each window is turned and shifted into its own canonical frame
(as in training), refined, moved back, and cross-faded with its neighbours (Hann
weights), so the output sits where the input was and seams do not jump. Input at
another frame rate is resampled to the training rate and the output back to the
input's frames. A ``causal`` model streams: :meth:`Refiner.stream` refines each new
frame from a bounded history of past frames only, at a fixed cost per frame. A model
with a contact head also says which foot is planted on each frame, and whole-clip
refinement pins those feet in place (foot lock, on by default). Whole-clip refinement
also keeps the actor where the estimator put them (``keep_placement``, on by default):
the slow part of the refiner's root correction (a Gaussian low-pass over
``PLACEMENT_SECONDS``) is given back, so it changes the root's fast motion (jitter) and
not where the actor stands; the depth correction it learned on renders whose cameras it
knew does not carry over to a video whose camera it does not (README: real footage).
"""

from __future__ import annotations

from collections import deque
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from datagen.motion.resample import interpolate_motion
from datagen.rotations import quat_wxyz_to_matrix, quat_wxyz_to_rot6d, rot6d_to_quat_wxyz
from datagen.skeleton import NUM_JOINTS, PARENTS, SKELETON_NAME, canonical_rest_offsets
from trainer.refine.foot_lock import foot_lock as lock_feet
from trainer.refine.heading_correction import HeadingCorrection
from trainer.refine.motion_input import check_motion
from trainer.train.dataset import camera_view, canonical_shift, canonical_turn, turned_stream

DEFAULT_OVERLAP = 0.5
# Seconds (the low-pass's sigma): root corrections slower than this are given back by keep_placement;
# on the held-out set 0.5 s kept MPJPE (root-aligned) and skating as they were and took the lateral
# raise video's raw-to-refined distance from 274 to 67 mm (README: the shipped refiner).
PLACEMENT_SECONDS = 0.5


def keep_input_placement(noisy_root: np.ndarray, refined_root: np.ndarray, fps: float) -> np.ndarray:
    """(T, 3) noisy and refined root translations, metres -> (T, 3) the refined root with the slow
    part of its correction (Gaussian low-pass, sigma ``PLACEMENT_SECONDS``) undone."""
    correction = np.asarray(refined_root, dtype=np.float64) - noisy_root
    return refined_root - gaussian_filter1d(correction, PLACEMENT_SECONDS * fps, axis=0, mode="nearest")


def restore_detail(rot6d: np.ndarray, gain: float, sigma: float) -> np.ndarray:
    """(T, J, 6) refined 6D rotations -> (T, J, 6) with every joint's but the pelvis's deviation from its
    Gaussian trend (sigma frames) scaled by ``gain`` (``[model] detail_gain``; 1 returns the input)."""
    if gain == 1.0 or len(rot6d) < 2:
        return rot6d
    trend = gaussian_filter1d(rot6d, sigma, axis=0, mode="nearest")
    out = trend + gain * (rot6d - trend)
    out[:, 0] = rot6d[:, 0]  # the pelvis turns the whole body: its detail is the estimator's yaw and lean error
    return out


def smooth_root(root: np.ndarray, sigma: float) -> np.ndarray:
    """(T, 3) refined root translation, metres -> (T, 3) through a Gaussian low-pass of ``sigma`` frames
    (``[model] root_sigma``; 0 returns the input): the part it removes is mostly the estimator's depth jitter.

    Each end is padded by point reflection about its first (last) frame, so a root moving at a steady
    speed passes unchanged up to the clip's ends (a constant pad would pull a walking root back there)."""
    if sigma <= 0 or len(root) < 2:
        return root
    root = np.asarray(root, dtype=np.float64)
    pad = min(len(root) - 1, int(np.ceil(4.0 * sigma)))  # the filter's reach (scipy truncates at 4 sigma)
    padded = np.concatenate([2 * root[:1] - root[pad:0:-1], root, 2 * root[-1:] - root[-2 : -pad - 2 : -1]])
    return gaussian_filter1d(padded, sigma, axis=0, mode="nearest")[pad : pad + len(root)]


def window_starts(T: int, window: int, overlap: float = DEFAULT_OVERLAP) -> list[int]:
    """First frames of the windows covering T frames, ``overlap`` (0 <= overlap < 1) of a window shared."""
    if T <= window:
        return [0]
    stride = max(1, int(round(window * (1.0 - overlap))))
    starts = list(range(0, T - window + 1, stride))
    if starts[-1] != T - window:
        starts.append(T - window)
    return starts


def _canonical_window(rot6d, root_rot, root, confidence, s, w, first_q):
    """One window turned and shifted by its noisy first frame -> (inputs, turn, shift)."""
    turn = canonical_turn(first_q)
    r6, turned_root = turned_stream(rot6d[s : s + w], root_rot[s : s + w], root[s : s + w], turn)
    shift = canonical_shift(turned_root)
    return (r6, turned_root - shift, confidence[s : s + w]), turn, shift


def _back_to_world(r6: np.ndarray, root: np.ndarray, turn: np.ndarray, shift: np.ndarray):
    """Undo a window's turn on the root joint's rotation (both 6D columns) and on the translation."""
    back = turn.T
    r6 = r6.astype(np.float64)
    r6[:, 0, :3], r6[:, 0, 3:] = r6[:, 0, :3] @ back.T, r6[:, 0, 3:] @ back.T
    return r6, (root + shift) @ back.T


@torch.no_grad()
def crossfaded_windows(
    model,
    noisy_q: np.ndarray,
    noisy_root: np.ndarray,
    confidence: np.ndarray,
    window: int,
    overlap: float = DEFAULT_OVERLAP,
    batch_size: int = 16,
):
    """noisy (T, J, 4) quat_wxyz, (T, 3), confidence (T, J) -> the model's windows cross-faded in the input
    frame: (T, J, 6) 6D rotations (not yet orthonormal), (T, 3) root and the (T, 2) probability that each
    foot is planted (None: no contact head)."""
    if not 0 <= overlap < 1:
        raise ValueError(f"overlap {overlap}: allowed 0 (no overlap) up to below 1")
    model.eval()
    T = len(noisy_q)
    w = min(window, T)
    rot6d = quat_wxyz_to_rot6d(noisy_q).astype(np.float32)
    root_rot = quat_wxyz_to_matrix(noisy_q[:, 0])
    device = next(model.parameters()).device
    starts = window_starts(T, w, overlap)
    out_rot, out_root, weight = np.zeros((T, noisy_q.shape[1], 6)), np.zeros((T, 3)), np.zeros(T)
    out_contact = np.zeros((T, 2)) if getattr(model, "contact_head", None) is not None else None
    taper = np.hanning(w + 2)[1:-1] if len(starts) > 1 else np.ones(w)
    for k in range(0, len(starts), batch_size):
        chunk = starts[k : k + batch_size]
        windows = [_canonical_window(rot6d, root_rot, noisy_root, confidence, s, w, noisy_q[s, 0]) for s in chunk]
        tensor = lambda i: torch.as_tensor(np.stack([x[0][i] for x in windows]), dtype=torch.float32, device=device)  # noqa: E731
        # the camera's direction per window, for a model that takes it (the SmoothNet baseline does not)
        view = {}
        if getattr(model, "view_input", None) is not None:
            view["view"] = torch.as_tensor(
                np.stack([camera_view(x[1]) for x in windows]), dtype=torch.float32, device=device
            )
        if out_contact is None:
            pred_rot, pred_root = model(tensor(0), tensor(2), tensor(1), **view)
            pred_contact = [None] * len(chunk)
        else:
            pred_rot, pred_root, logits = model(tensor(0), tensor(2), tensor(1), True, **view)
            pred_contact = torch.sigmoid(logits.float()).cpu().numpy()
        pred_rot, pred_root = pred_rot.float().cpu().numpy(), pred_root.float().cpu().numpy()
        for s, (_, turn, shift), r6, rt, contact in zip(chunk, windows, pred_rot, pred_root, pred_contact):
            r6, rt = _back_to_world(r6, rt, turn, shift)
            out_rot[s : s + w] += taper[:, None, None] * r6
            out_root[s : s + w] += taper[:, None] * rt
            weight[s : s + w] += taper
            if contact is not None:
                out_contact[s : s + w] += taper[:, None] * contact
    weight = np.maximum(weight, 1e-9)
    contact = None if out_contact is None else out_contact / weight[:, None]
    return out_rot / weight[:, None, None], out_root / weight[:, None], contact


def refine_windows(
    model,
    noisy_q: np.ndarray,
    noisy_root: np.ndarray,
    confidence: np.ndarray,
    window: int,
    overlap: float = DEFAULT_OVERLAP,
    batch_size: int = 16,
    with_contacts: bool = False,
):
    """noisy (T, J, 4) quat_wxyz, (T, 3), confidence (T, J) -> refined (T, J, 4) quat_wxyz and (T, 3), input frame;
    with ``with_contacts`` also the (T, 2) probability that each foot is planted (None: no contact head).

    The windows' 6D outputs (and contact probabilities) are cross-faded (:func:`crossfaded_windows`),
    their detail scaled by the model's ``detail_gain`` (:func:`restore_detail`), then made rotations
    (Gram-Schmidt) once; the root passes the model's ``root_sigma`` low-pass (:func:`smooth_root`)."""
    rot6d, root, contact = crossfaded_windows(model, noisy_q, noisy_root, confidence, window, overlap, batch_size)
    config = getattr(model, "config", None)  # a refiner network's ModelConfig; the SmoothNet baseline has none
    if hasattr(config, "detail_gain"):
        rot6d = restore_detail(rot6d, config.detail_gain, config.detail_sigma)
        root = smooth_root(root, config.root_sigma)
    refined = rot6d_to_quat_wxyz(rot6d), root
    if not with_contacts:
        return refined
    return *refined, contact


class CheckpointError(ValueError):
    """A checkpoint this code cannot use; the message names the file and why."""


def _train_config(config: dict, where: str):
    """A checkpoint's config dict -> TrainConfig; a CheckpointError naming ``where`` when this code cannot take it."""
    from trainer.config import ConfigError, TrainConfig

    try:
        parsed = TrainConfig.from_dict(config, where)
    except ConfigError as exc:
        raise CheckpointError(f"{where}: its config does not match this code: {exc}") from None
    if "contact_head" not in config.get("model", {}):  # saved before models had one
        parsed = replace(parsed, model=replace(parsed.model, contact_head=False))
    return parsed


def _network(config, weights: dict, where: str):
    """A RefinerNetwork of ``config`` (TrainConfig) holding ``weights``; a CheckpointError naming ``where``."""
    from trainer.model import RefinerNetwork

    network = RefinerNetwork(config.model, num_joints=NUM_JOINTS)
    try:
        network.load_state_dict(weights)
    except RuntimeError as exc:
        raise CheckpointError(
            f"{where}: its weights do not fit this code's model: {str(exc).splitlines()[0]}"
        ) from None
    return network


class Refiner:
    """A trained refiner ready for use (see the module docstring)."""

    def __init__(
        self,
        network,
        window: int,
        fps: float,
        causal: bool,
        path: str = "<memory>",
        heading_correction: HeadingCorrection | None = None,
    ):
        self.network, self.window, self.fps, self.causal, self.path = network.eval(), window, fps, causal, path
        # the estimator's view-dependent heading bias (trainer tune-heading), taken out where the camera is known
        self.heading_correction = heading_correction

    @classmethod
    def load(cls, checkpoint: str | Path | None = None, device: str = "cpu") -> Refiner:
        """A run folder (its latest checkpoint) or a checkpoint file; None: the refiner shipped in the
        package (:mod:`trainer.shipped_model`). Refuses other schemas and skeletons."""
        from trainer.checkpoint import load_checkpoint
        from trainer.shipped_model import shipped_checkpoint

        return cls.from_state(load_checkpoint(shipped_checkpoint() if checkpoint is None else checkpoint), device)

    @classmethod
    def from_state(cls, state: dict, device: str = "cpu") -> Refiner:
        """The refiner of a loaded checkpoint (``trainer.checkpoint.load_checkpoint``), one run's or an
        ensemble's (``members``: :mod:`trainer.ensemble`); refuses other skeletons, and configs or weights
        this code's model does not take."""
        from trainer.ensemble import RefinerEnsemble

        path = state["path"]
        skeleton = state["skeleton"] if isinstance(state["skeleton"], dict) else {"name": state["skeleton"]}
        if skeleton.get("name") != SKELETON_NAME or tuple(skeleton.get("parents", PARENTS)) != PARENTS:
            raise CheckpointError(
                f"{path}: trained on skeleton {skeleton.get('name')!r} with {len(skeleton.get('parents', []))} "
                f"joints; this code refines {SKELETON_NAME} ({NUM_JOINTS} joints)"
            )
        config = _train_config(state["config"], path)
        if "members" in state:
            members = [
                _network(_train_config(m["config"], f"{path}, member {k} ({m.get('source')})"), m["model"],
                         f"{path}, member {k} ({m.get('source')})")
                for k, m in enumerate(state["members"])
            ]  # fmt: skip
            network = RefinerEnsemble(members, config.model)
        else:
            network = _network(config, state["model"], path)
        correction = (state.get("heading_tuning") or {}).get("correction")
        return cls(
            network.to(device),
            config.data.window,
            float(state.get("fps", 30.0)),
            config.model.causal,
            path,
            None if correction is None else HeadingCorrection.from_dict(correction),
        )

    def with_detail_gain(self, gain: float | None = None, sigma: float | None = None) -> Refiner:
        """This refiner with its detail gain (``[model] detail_gain``, :func:`restore_detail`) set to
        ``gain`` over a trend of ``sigma`` frames (either None: the model's own): a user's trade of more limb
        motion for more jitter and error than the gain validation chose (``trainer refine --detail-gain``).
        Refuses what a config would (``trainer.config.validate``: a gain up to 4, none on a causal model)."""
        from trainer.config import TrainConfig, validate

        config = self.network.config
        config = replace(
            config,
            detail_gain=float(config.detail_gain if gain is None else gain),
            detail_sigma=float(config.detail_sigma if sigma is None else sigma),
        )
        validate(replace(TrainConfig(), model=config), f"--detail-gain / --detail-sigma for {self.path}")
        self.network.config = config
        return self

    def refine(
        self,
        rotations_quat_wxyz: np.ndarray,
        root_translation: np.ndarray,
        fps: float | None = None,
        confidence: np.ndarray | None = None,
        overlap: float = DEFAULT_OVERLAP,
        causal: bool = False,
        foot_lock: bool = True,
        offsets: np.ndarray | None = None,
        keep_placement: bool = True,
        camera_forward: np.ndarray | None = None,
        estimator: str | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(T, J, 4) local quat_wxyz and (T, 3) pelvis, metres, Z up -> refined, same shapes and frames.

        ``causal`` pushes the clip through :meth:`stream` frame by frame (what an online user gets).
        ``foot_lock`` pins the feet the contact head calls planted (:mod:`trainer.refine.foot_lock`)
        on the body of ``offsets`` (J, 3) (default: the canonical body); a model without a contact
        head, or a causal stream, refines without it. ``keep_placement`` gives back the slow part of
        the root's correction (:func:`keep_input_placement`; not for a causal stream). ``camera_forward``
        (T, 2), the camera's forward direction on the floor per frame, and ``estimator``, the name of the
        pose estimator the input came from (both in a shard's record), let the model's heading correction
        (:mod:`trainer.refine.heading_correction`) turn the body back by the estimator's bias at its heading;
        it applies only with both, and only to the estimator it was fitted on (not to a causal stream)."""
        return self.refine_with_contacts(
            rotations_quat_wxyz, root_translation, fps, confidence, overlap, causal, foot_lock, offsets,
            keep_placement, camera_forward, estimator,
        )[:2]  # fmt: skip

    def refine_with_contacts(
        self,
        rotations_quat_wxyz: np.ndarray,
        root_translation: np.ndarray,
        fps: float | None = None,
        confidence: np.ndarray | None = None,
        overlap: float = DEFAULT_OVERLAP,
        causal: bool = False,
        foot_lock: bool = True,
        offsets: np.ndarray | None = None,
        keep_placement: bool = True,
        camera_forward: np.ndarray | None = None,
        estimator: str | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """:meth:`refine`, and the (T, 2) bool contacts [left, right] the contact head predicts on the
        input's frames (None for a model without one, or a causal stream)."""
        q = np.asarray(rotations_quat_wxyz, dtype=np.float64)
        root = np.asarray(root_translation, dtype=np.float64)
        fps = self.fps if fps is None else float(fps)
        check_motion("input", q, root, confidence, fps)
        T = len(q)
        conf = np.ones((T, NUM_JOINTS)) if confidence is None else np.asarray(confidence, dtype=np.float64)
        correction = self.heading_correction_for(camera_forward, estimator, T)
        resample = abs(fps - self.fps) > 1e-6 * self.fps and T > 1
        if resample:  # to the training rate, covering the whole clip (the last step is shorter, to end on frame T-1)
            inner = np.minimum(np.arange(int(np.ceil((T - 1) * self.fps / fps - 1e-6)) + 1) * (fps / self.fps), T - 1)
            q, root = interpolate_motion(q, root, inner)
            nearest = np.minimum(np.round(inner).astype(int), T - 1)  # each resampled frame's input frame
            conf = conf[nearest]
            if correction is not None:
                camera_forward = np.asarray(camera_forward)[nearest]
        contacts = None
        if causal:
            out_q, out_root = self.stream().run(q, root, conf)
        else:
            out_q, out_root, probability = refine_windows(
                self.network, q, root, conf.astype(np.float32), self.window, overlap, with_contacts=True
            )
            if keep_placement:
                out_root = keep_input_placement(root, out_root, self.fps)
            if correction is not None:  # before foot lock, which pins the feet where the turned body puts them
                out_q = correction.apply(out_q, camera_forward)
            if probability is not None:
                contacts = probability > 0.5
                if foot_lock:
                    body = canonical_rest_offsets() if offsets is None else np.asarray(offsets, dtype=np.float64)
                    out_q, out_root = lock_feet(out_q, out_root, body, contacts)
        if resample:  # back onto the input's own frames
            at = np.interp(np.arange(T), inner, np.arange(len(inner)))
            out_q, out_root = interpolate_motion(out_q, out_root, at)
            contacts = None if contacts is None else contacts[np.round(at).astype(int)]
        return out_q, out_root, contacts

    def heading_correction_for(
        self, camera_forward: np.ndarray | None, estimator: str | None, frames: int
    ) -> HeadingCorrection | None:
        """The heading correction to apply to an input of ``frames`` frames: the model's, when it has one,
        the camera is known and the input comes from the estimator it was fitted on; else None."""
        correction = self.heading_correction
        if correction is None or camera_forward is None or estimator != correction.estimator:
            return None
        if np.shape(camera_forward) != (frames, 2):
            raise ValueError(f"camera_forward: shape {np.shape(camera_forward)}, expected ({frames}, 2)")
        return correction

    def stream(self, history: int | None = None) -> CausalStream:
        """Frame-by-frame refinement; the checkpoint must come from a ``causal`` run."""
        if not self.causal:
            raise CheckpointError(f"{self.path}: not a causal model (train with [model] causal = true to stream)")
        return CausalStream(self, history or self.window)


class CausalStream:
    """Refines frame t from frames t-history+1..t only: one forward pass of at most ``history`` frames per frame.

    Frames must arrive at the refiner's training rate.
    """

    def __init__(self, refiner: Refiner, history: int):
        if not 1 <= history <= refiner.network.config.max_frames:
            raise ValueError(f"history {history}: allowed 1 to {refiner.network.config.max_frames}")
        self.refiner, self.history = refiner, history
        self.frames: deque = deque(maxlen=history)

    @torch.no_grad()
    def push(
        self, rotation_quat_wxyz: np.ndarray, root_translation: np.ndarray, confidence: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """One new frame (J, 4), (3,), (J,) -> its refined (J, 4) quat_wxyz and (3,) translation."""
        q = np.asarray(rotation_quat_wxyz, dtype=np.float64)
        root = np.asarray(root_translation, dtype=np.float64)
        conf = np.ones(NUM_JOINTS) if confidence is None else np.asarray(confidence, dtype=np.float64)
        check_motion(f"frame {len(self.frames)}", q[None], root[None], conf[None])
        self.frames.append((q, root, conf))
        qs = np.stack([f[0] for f in self.frames])
        roots = np.stack([f[1] for f in self.frames])
        confs = np.stack([f[2] for f in self.frames]).astype(np.float32)
        inputs, turn, shift = _canonical_window(
            quat_wxyz_to_rot6d(qs).astype(np.float32), quat_wxyz_to_matrix(qs[:, 0]), roots, confs, 0, len(qs), qs[0, 0]
        )
        as_tensor = lambda x: torch.as_tensor(x[None], dtype=torch.float32)  # noqa: E731
        view = as_tensor(camera_view(turn))
        pred_rot, pred_root = self.refiner.network(
            as_tensor(inputs[0]), as_tensor(inputs[2]), as_tensor(inputs[1]), view=view
        )
        r6, rt = _back_to_world(pred_rot[0, -1:].numpy(), pred_root[0, -1:].numpy(), turn, shift)
        return rot6d_to_quat_wxyz(r6)[0], rt[0]

    def run(
        self, rotations_quat_wxyz: np.ndarray, root_translation: np.ndarray, confidence: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """A whole clip pushed frame by frame: (T, J, 4), (T, 3) -> refined, same shapes."""
        outs = [
            self.push(q, r, None if confidence is None else confidence[t])
            for t, (q, r) in enumerate(zip(rotations_quat_wxyz, root_translation))
        ]
        return np.stack([o[0] for o in outs]), np.stack([o[1] for o in outs])
