"""Error transplant: the corpus's real estimator errors laid over more clean motion.

A rendered pair's error is what the estimator did to that motion: per joint, the local
rotation that takes the clean rotation to the noisy one, and the root's offset. The
corpus renders few clean motions (100 renders of 32 frames are 3,200 distinct poses),
while the motion libraries they were drawn from hold some 16 times more. A transplanted
window is a library window with the error of a real training window laid over it: the
refiner sees real estimator failures (the donor's) on motion no render showed it.

The root's error is a world-frame rotation and offset (the estimator's tilt, yaw flip
and depth), and it depends on where the body faces relative to the camera: the library
window is first turned about +Z to the donor's heading (``WindowDataset``), so it faces
the donor's camera as the donor did and the error is laid on as it was made
(:func:`transplant_error` carries it between headings for windows that differ). Donors are training
windows of the library window's category when there are any (a lying body's errors go
to lying bodies). Library clips of a validation or test performer are left out, so
validation stays blind to every motion it scores.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.metrics import foot_contacts
from datagen.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from datagen.yaw import yaw_removing_matrix


@dataclass
class CleanMotion:
    """One library clip as transplant targets use it."""

    clip_id: str
    performer_id: str
    category: str
    matrices: np.ndarray  # (T, J, 3, 3) local rotations
    root: np.ndarray  # (T, 3) metres
    offsets: np.ndarray  # (J, 3) the performer's rest offsets
    contact: np.ndarray  # (T, 2) float32, 1 where the left / right foot is planted


@dataclass
class CleanMotionSet:
    clips: list[CleanMotion]
    libraries: list[str]
    left_out_performers: list[str]  # performers of validation / test clips, whose clips were not loaded
    other_rates: int = 0  # clips left out for a frame rate other than the shards'

    @property
    def frames(self) -> int:
        return sum(len(c.matrices) for c in self.clips)


def load_clean_motion(
    libraries: list[str] | tuple[str, ...],
    fps: float,
    window: int,
    exclude_performers: set[str],
    warn: Callable[[str], None] | None = None,
) -> CleanMotionSet:
    """Every clip of the motion ``libraries`` (folders made by ``datagen motions``) at ``fps`` and
    at least ``window`` frames long, except those of ``exclude_performers``."""
    from datagen.motion.library import LibraryError, MotionLibrary

    clips, other_rates, left_out = [], 0, set()
    for root in libraries:
        try:
            library = MotionLibrary(root)
        except LibraryError as exc:
            raise ValueError(f"[data] clean_motion: {exc}") from None
        for entry in sorted(library.entries(), key=lambda e: e.clip_id):
            if entry.performer_id in exclude_performers:
                left_out.add(entry.performer_id)
                continue
            if abs(entry.fps - fps) > 1e-6:
                other_rates += 1
                continue
            if entry.frames < window:
                continue
            clip = library.load(entry.clip_id)
            q = clip.rotations_quat_wxyz.astype(np.float64)
            root_translation = clip.root_translation.astype(np.float64)
            offsets = clip.offsets.astype(np.float64)
            positions = forward_kinematics(q, offsets, root_translation).positions
            clips.append(
                CleanMotion(
                    f"{Path(root).name}/{entry.clip_id}",
                    entry.performer_id,
                    entry.category,
                    quat_wxyz_to_matrix(q),
                    root_translation,
                    offsets,
                    foot_contacts(positions, fps).astype(np.float32),
                )
            )
    if other_rates and warn:
        warn(f"[data] clean_motion: {other_rates} library clip(s) not at {fps:g} fps left out")
    if not clips:
        raise ValueError(
            f"[data] clean_motion: no clip of {', '.join(map(str, libraries))} at {fps:g} fps with "
            f"{window} frames or more outside the validation and test performers"
        )
    return CleanMotionSet(clips, [str(p) for p in libraries], sorted(left_out), other_rates)


def transplant_error(
    donor_noisy: np.ndarray,
    donor_clean: np.ndarray,
    donor_noisy_root: np.ndarray,
    donor_clean_root: np.ndarray,
    clean: np.ndarray,
    clean_root: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """The donor pair's error laid over a clean window.

    Args: the donor's noisy and clean local rotations (T, J, 3, 3) and roots (T, 3), and the
    clean window's (T, J, 3, 3) and (T, 3), all in world axes.
    Returns the noisy window: (T, J, 3, 3) rotations and (T, 3) root. A donor with no error
    gives the clean window back; laid over the donor's own clean motion, the donor's noisy one.
    """
    error = donor_noisy @ np.swapaxes(donor_clean, -1, -2)  # (T, J, 3, 3): noisy = error @ clean
    # The root's error is in world axes: carried from the donor's heading (frame 0) to the window's.
    donor_turn = yaw_removing_matrix(matrix_to_quat_wxyz(donor_clean[0, 0]))
    window_turn = yaw_removing_matrix(matrix_to_quat_wxyz(clean[0, 0]))
    carry = window_turn.T @ donor_turn
    error[:, 0] = carry @ error[:, 0] @ carry.T
    noisy = error @ clean
    noisy_root = clean_root + (donor_noisy_root - donor_clean_root) @ carry.T
    return noisy, noisy_root
