"""Windows of paired clips from shards, canonicalised and augmented, as torch tensors.

Shards are read once into memory (numpy; the loader benchmark, ``benchmarks/loader.py``,
measured lazy per-window h5py reads against it). A clip yields windows of ``window``
frames every ``stride`` frames (the last one flush with the clip's end); clips shorter
than a window are skipped and counted. Each window is turned about +Z so the *noisy*
stream's frame 0 has zero yaw and moved so its frame-0 root is over the origin; the
clean stream gets the same turn and shift, so the pair stays aligned and the target is
in the input's frame (what refinement can use on real footage, where only the noisy
stream exists). The camera's forward direction in that frame (``camera_view``) goes with
it, for a model with ``[model] view_input``. Each window also carries the clean motion's foot contacts
(:func:`datagen.metrics.foot_contacts` on its own body, at the shards' rate), the contact
head's target. Training windows are mirrored left/right with ``mirror_probability``
(clean, noisy, confidences and both bodies together).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from datagen.kinematics import forward_kinematics
from datagen.metrics import foot_contacts
from datagen.mirror import mirror_joint_values, mirror_joint_vectors, mirror_local_rot6d, mirror_vectors
from datagen.rotations import matrix_to_quat_wxyz, matrix_to_rot6d, quat_wxyz_to_matrix, quat_wxyz_to_rot6d
from datagen.yaw import camera_forward_on_floor, yaw_removing_matrix
from trainer.config import BAD_SHARDS
from trainer.train.error_transplant import CleanMotionSet, transplant_error


@dataclass
class ClipArrays:
    clip_id: str
    subject_id: str
    performer_id: str
    category: str
    noisy_q: np.ndarray  # (T, J, 4)
    noisy_root: np.ndarray  # (T, 3)
    confidence: np.ndarray  # (T, J)
    clean_q: np.ndarray
    clean_root: np.ndarray
    rest_offsets: np.ndarray  # (J, 3)
    canonical_offsets: np.ndarray  # (J, 3)
    # (T, 2) the camera's forward direction on the floor per frame (None: the shard records no camera),
    # and the pose estimator the noisy stream came from: what a heading correction needs
    camera_forward: np.ndarray | None = None
    estimator: str = ""

    @property
    def num_frames(self) -> int:
        return len(self.noisy_q)


@dataclass
class LoadedShards:
    clips: list[ClipArrays]
    fps: float
    skeleton: str
    parents: tuple[int, ...]
    mirror_indices: tuple[int, ...]
    streams_skipped: int = 0
    shards: list[str] = field(default_factory=list)
    bad_shards: dict[str, str] = field(default_factory=dict)  # skipped file -> why
    other_rates: dict[float, int] = field(default_factory=dict)  # fps -> clips left out at that rate


TRAINING_REFUSAL = (
    "refusing to train on it (`datagen shards check` lists every bad shard; "
    '`trainer fit --bad-shards skip`, or [data] bad_shards = "skip", leaves bad shards out with a warning)'
)


def load_shards(
    paths: list[str | Path],
    bad_shards: str = "refuse",
    warn: Callable[[str], None] | None = None,
    refusal: str = TRAINING_REFUSAL,
) -> LoadedShards:
    """Every paired clip of the shards under ``paths`` (files or folders), in memory.

    A shard that fails its checks (cut off, a flipped byte, a newer schema) stops the load
    with ``bad_shards="refuse"`` (ValueError naming it, then ``refusal``: what the caller refuses
    and the way out) or, with ``"skip"``, is left out
    whole, each one said through ``warn`` and listed in ``LoadedShards.bad_shards``: a
    shard is read completely before any of its clips is kept, so none of a bad one is used.
    The clips are those of the frame rate most clips have (``LoadedShards.fps``); shards at
    another rate (dropped-frame image variants) are left out, said through ``warn`` and
    counted in ``LoadedShards.other_rates``."""
    from datagen.shards.reader import ShardReader
    from datagen.shards.schema import ShardError
    from datagen.shards.validator import find_shard_files

    if bad_shards not in BAD_SHARDS:
        raise ValueError(f"bad_shards {bad_shards!r}: allowed {', '.join(BAD_SHARDS)}")
    try:
        files = find_shard_files(paths)
    except ShardError as exc:  # e.g. a folder with no shards: the trainer's own error, one line
        raise ValueError(str(exc)) from None
    read, streams, bad = [], 0, {}
    for path in files:
        try:
            with ShardReader(path) as reader:
                read.append((path, reader.header, list(reader)))
        except ShardError as exc:
            if bad_shards == "refuse":
                raise ValueError(f"{exc}: {refusal}") from None
            bad[str(path)] = str(exc)
            if warn:
                warn(f"skipping {path}: {exc}")
    header0 = read[0][1] if read else None
    for path, header, _ in read:
        if header.skeleton != header0.skeleton:
            raise ValueError(
                f"{path}: skeleton {header.skeleton}; the other shards are {header0.skeleton}: train on one skeleton"
            )
    # One frame rate: the one most clips have. Dropped-frame variants (15 or 10 fps pairs of
    # 30 fps renders) sit in shards of their own rate and are left out, said through warn.
    by_rate: dict[float, int] = {}
    for _, header, shard_clips in read:
        by_rate[header.fps] = by_rate.get(header.fps, 0) + len(shard_clips)
    fps = max(by_rate, key=lambda r: (by_rate[r], r)) if by_rate else None
    other_rates = {rate: n for rate, n in by_rate.items() if rate != fps}
    if other_rates and warn:
        left = ", ".join(f"{n} at {rate:g} fps" for rate, n in sorted(other_rates.items()))
        warn(f"training at {fps:g} fps (the rate most clips have): leaving out {left}")
    clips = []
    for _, header, shard_clips in read:
        if header.fps != fps:
            continue
        for clip in shard_clips:
            if clip.clean is None:
                streams += 1
                continue
            clips.append(
                ClipArrays(
                    clip.clip_id,
                    clip.subject_id,
                    clip.performer_id,
                    clip.category,
                    clip.noisy.rotations_quat_wxyz.astype(np.float64),
                    clip.noisy.root_translation.astype(np.float64),
                    clip.noisy_confidence.astype(np.float32),
                    clip.clean.rotations_quat_wxyz.astype(np.float64),
                    clip.clean.root_translation.astype(np.float64),
                    clip.rest_offsets.astype(np.float64),
                    clip.canonical_offsets.astype(np.float64),
                    None if clip.camera is None else camera_forward_on_floor(clip.camera.extrinsics_world_to_camera),
                    clip.estimator_name,
                )
            )
    if not clips:
        raise ValueError(
            f"no paired clips in {len(files)} shard file(s)"
            + (f" ({streams} stream clips)" if streams else "")
            + (f"; {len(bad)} skipped as bad" if bad else "")
        )
    ids = [c.clip_id for c in clips]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ValueError(f"clip id {dup} appears in more than one shard: train on each clip once")
    return LoadedShards(
        clips,
        float(fps),
        header0.skeleton,
        tuple(header0.parents),
        tuple(header0.mirror_indices),
        streams,
        [str(path) for path, header, _ in read if header.fps == fps],
        bad,
        other_rates,
    )


def clips_of_split(state: dict, data: LoadedShards, name: str, shards) -> list[ClipArrays]:
    """The clips of a loaded checkpoint's ``name`` split (``state["split"]``) that ``data`` holds, in the split's
    order; a ValueError naming the checkpoint and ``shards`` when it holds none of them."""
    by_id = {c.clip_id: c for c in data.clips}
    clips = [by_id[i] for i in state["split"][name] if i in by_id]
    if not clips:
        raise ValueError(
            f"none of {state['path']}'s {len(state['split'][name])} {name} clips is in "
            f"{', '.join(map(str, shards))}: give the shards the run was trained from"
        )
    return clips


def canonical_turn(noisy_root_quat_wxyz: np.ndarray) -> np.ndarray:
    """(3, 3) turn about +Z that gives the window's first noisy root rotation (4,) zero yaw."""
    return yaw_removing_matrix(noisy_root_quat_wxyz)


def camera_view(turn: np.ndarray) -> np.ndarray:
    """(2,) the camera's forward direction along the floor (+Y of the input's ground frame) in a
    window's canonical frame, (x, y), for the turn (3, 3) that made the frame."""
    return turn[:2, 1].copy()


def canonical_shift(turned_root: np.ndarray) -> np.ndarray:
    """(3,) the floor offset that puts a turned window's (T, 3) root over the origin at its frame 0."""
    return np.array([turned_root[0, 0], turned_root[0, 1], 0.0])


def turned_stream(
    rot6d: np.ndarray, root_rotation: np.ndarray, root: np.ndarray, turn: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """A stream's window turned: (T, J, 6) with the root joint's 6D replaced by ``turn @ root_rotation``
    (T, 3, 3), and the root translation (T, 3) turned."""
    rot6d = rot6d.copy()
    rot6d[:, 0] = matrix_to_rot6d(turn @ root_rotation)
    return rot6d, root @ turn.T


def collate(items: list[dict[str, torch.Tensor]]) -> dict[str, torch.Tensor]:
    """Window items (dicts of tensors) stacked into one batch, key by key."""
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


class WindowDataset(torch.utils.data.Dataset):
    """Windows of the clips in ``clip_ids``; items are dicts of float32 tensors::

        noisy_rot6d (T, J, 6), noisy_root (T, 3), confidence (T, J),
        clean_rot6d (T, J, 6), clean_root (T, 3), rest_offsets (J, 3), canonical_offsets (J, 3),
        clean_contact (T, 2) (1 where the clean motion's left / right foot is planted),
        camera_view (2,) (the camera's forward direction in the window's frame, :func:`camera_view`)

    Every clip's 6D rotations are made once; a window only turns its root joint and
    translation (and, mirrored, flips signs and swaps joints), so loading stays cheap.
    """

    def __init__(
        self,
        data: LoadedShards,
        clip_ids: list[str],
        window: int,
        stride: int,
        mirror_probability: float = 0.0,
        seed: int = 0,
        clean_motion: CleanMotionSet | None = None,
        transplant_ratio: float = 0.0,
    ):
        wanted = set(clip_ids)
        self.clips = [c for c in data.clips if c.clip_id in wanted]
        self.window, self.mirror_probability = window, mirror_probability
        self.mirror_indices = list(data.mirror_indices)
        self.skipped_short = [c.clip_id for c in self.clips if c.num_frames < window]
        self.index: list[tuple[int, int]] = []
        self.arrays = []
        for k, clip in enumerate(self.clips):
            if clip.num_frames < window:
                self.arrays.append(None)
                continue
            starts = list(range(0, clip.num_frames - window + 1, stride))
            if starts[-1] != clip.num_frames - window:
                starts.append(clip.num_frames - window)
            self.index += [(k, s) for s in starts]
            self.arrays.append(
                {
                    "noisy6d": quat_wxyz_to_rot6d(clip.noisy_q).astype(np.float32),
                    "clean6d": quat_wxyz_to_rot6d(clip.clean_q).astype(np.float32),
                    "noisy_root_rot": quat_wxyz_to_matrix(clip.noisy_q[:, 0]),
                    "clean_root_rot": quat_wxyz_to_matrix(clip.clean_q[:, 0]),
                    "contact": foot_contacts(
                        forward_kinematics(clip.clean_q, clip.rest_offsets, clip.clean_root).positions, data.fps
                    ).astype(np.float32),
                }
            )
        self.seed = seed
        self.epoch = 0  # set by the training loop so mirroring differs per epoch, reproducibly
        # Transplanted windows follow the real ones in the index: as many per epoch as the ratio
        # asks, each a fresh draw (library window and donor) from (seed, epoch, index).
        self.clean_motion = clean_motion
        self.transplants = round(transplant_ratio * len(self.index)) if clean_motion is not None else 0
        if self.transplants:
            self._prepare_transplants(clean_motion)

    def __len__(self) -> int:
        return len(self.index) + self.transplants

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        if i >= len(self.index):
            return self._item(self._transplanted_window(i), i)
        k, start = self.index[i]
        clip, arrays = self.clips[k], self.arrays[k]
        w = slice(start, start + self.window)
        parts = {
            "noisy6d": arrays["noisy6d"][w],
            "noisy_root_rot": arrays["noisy_root_rot"][w],
            "noisy_root": clip.noisy_root[w],
            "clean6d": arrays["clean6d"][w],
            "clean_root_rot": arrays["clean_root_rot"][w],
            "clean_root": clip.clean_root[w],
            "confidence": clip.confidence[w],
            "rest_offsets": clip.rest_offsets,
            "canonical_offsets": clip.canonical_offsets,
            "contact": arrays["contact"][w],
            "turn": canonical_turn(clip.noisy_q[start, 0]),
        }
        return self._item(parts, i)

    def _prepare_transplants(self, clean_motion: CleanMotionSet) -> None:
        """Window starts per category of the clean motion, and the donor windows per category."""
        self.library_windows: dict[str, list[tuple[int, int]]] = {}
        for k, motion in enumerate(clean_motion.clips):
            starts = range(0, len(motion.matrices) - self.window + 1, max(1, self.window // 4))
            self.library_windows.setdefault(motion.category, []).extend((k, s) for s in starts)
        self.donors: dict[str, list[int]] = {}
        for n, (k, _) in enumerate(self.index):
            self.donors.setdefault(self.clips[k].category, []).append(n)
        self.transplant_categories = sorted(self.library_windows)

    def _transplanted_window(self, i: int) -> dict[str, np.ndarray]:
        """A library window with a real training window's error laid over it (the categories take
        turns, so each gets an equal share), in world axes like a real window's parts."""
        rng = np.random.default_rng([self.seed, self.epoch, i, 1])
        category = self.transplant_categories[rng.integers(len(self.transplant_categories))]
        windows = self.library_windows[category]
        k, start = windows[rng.integers(len(windows))]
        donors = self.donors.get(category) or range(len(self.index))
        donor_clip, donor_start = self.index[donors[rng.integers(len(donors))]]
        donor = self.clips[donor_clip]
        motion = self.clean_motion.clips[k]
        w, d = slice(start, start + self.window), slice(donor_start, donor_start + self.window)
        donor_clean = quat_wxyz_to_matrix(donor.clean_q[d])
        clean, clean_root = motion.matrices[w], motion.root[w]
        # The library window is turned to face the donor's camera as the donor did: the estimator's
        # error depends on that heading, and the window's camera_view must be the donor's.
        place = yaw_removing_matrix(donor.clean_q[donor_start, 0]).T @ yaw_removing_matrix(
            matrix_to_quat_wxyz(clean[0, 0])
        )
        clean = clean.copy()
        clean[:, 0] = place @ clean[:, 0]
        clean_root = clean_root @ place.T
        noisy, noisy_root = transplant_error(
            quat_wxyz_to_matrix(donor.noisy_q[d]),
            donor_clean,
            donor.noisy_root[d],
            donor.clean_root[d],
            clean,
            clean_root,
        )
        return {
            "noisy6d": matrix_to_rot6d(noisy).astype(np.float32),
            "noisy_root_rot": noisy[:, 0],
            "noisy_root": noisy_root,
            "clean6d": matrix_to_rot6d(clean).astype(np.float32),
            "clean_root_rot": clean[:, 0],
            "clean_root": clean_root,
            "confidence": donor.confidence[d],
            "rest_offsets": motion.offsets,
            "canonical_offsets": donor.canonical_offsets,
            "contact": motion.contact[w],
            "turn": canonical_turn(matrix_to_quat_wxyz(noisy[0, 0])),
        }

    def _item(self, parts: dict[str, np.ndarray], i: int) -> dict[str, torch.Tensor]:
        """A window's parts (world axes) turned and shifted into its canonical frame, maybe mirrored."""
        # The noisy stream's frame 0 sets the turn and the shift, for both streams.
        turn = parts["turn"]
        out = {}
        for stream in ("noisy", "clean"):
            out[f"{stream}_rot6d"], out[f"{stream}_root"] = turned_stream(
                parts[f"{stream}6d"], parts[f"{stream}_root_rot"], parts[f"{stream}_root"], turn
            )
        shift = canonical_shift(out["noisy_root"])
        out["noisy_root"], out["clean_root"] = out["noisy_root"] - shift, out["clean_root"] - shift
        for name in ("confidence", "rest_offsets", "canonical_offsets"):
            out[name] = parts[name]
        out["clean_contact"] = parts["contact"]
        out["camera_view"] = camera_view(turn)
        if self.mirror_probability > 0:
            rng = np.random.default_rng([self.seed, self.epoch, i])
            if rng.random() < self.mirror_probability:
                m = self.mirror_indices
                for stream in ("noisy", "clean"):
                    out[f"{stream}_rot6d"] = mirror_local_rot6d(out[f"{stream}_rot6d"], m)
                    out[f"{stream}_root"] = mirror_vectors(out[f"{stream}_root"])
                out["confidence"] = mirror_joint_values(out["confidence"], m)
                out["clean_contact"] = out["clean_contact"][:, ::-1]  # the left foot becomes the right
                out["camera_view"] = mirror_vectors(np.append(out["camera_view"], 0.0))[:2]
                for name in ("rest_offsets", "canonical_offsets"):
                    out[name] = mirror_joint_vectors(out[name], m)
        return {k: torch.as_tensor(np.ascontiguousarray(v), dtype=torch.float32) for k, v in out.items()}
