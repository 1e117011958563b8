"""``trainer tune-heading``: fit the estimator's view-dependent heading bias on training clips, pick its order on
validation, and write a checkpoint that corrects it (:mod:`trainer.refine.heading_correction`).

The trained refiner refines its training clips (placement and foot lock left out: the root-aligned
MPJPE does not see them, and a turn about the pelvis moves no pelvis); each frame's refined heading
relative to the camera and its yaw error against the clean motion are the fit's data. Every order
of :data:`~trainer.refine.heading_correction.ORDERS` is fitted on them and scored on the validation
clips by MPJPE (frame-weighted, as ``trainer eval``), beside no correction; the lowest wins, so a
correction that does not help on validation is not kept. The grid and the fit's size go into the
checkpoint (``heading_tuning``) and the model card.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from pathlib import Path

import numpy as np

from trainer.refine.heading_correction import MAX_FIT_ERROR_DEG, ORDERS, fit_heading_correction, yaw_error

BIN_DEGREES = 30  # the recorded bias table's bins of heading


def bias_by_heading(heading: np.ndarray, error: np.ndarray) -> list[dict]:
    """Per BIN_DEGREES bin of ``heading`` (N,) radians: frames and the mean of ``error`` (N,) radians over the
    frames the fit keeps (under MAX_FIT_ERROR_DEG), degrees: where the bias is, for the model card."""
    heading, error = np.degrees(heading), np.degrees(error)
    kept = np.abs(error) < MAX_FIT_ERROR_DEG
    rows = []
    for low in range(-180, 180, BIN_DEGREES):
        inside = kept & (heading >= low) & (heading < low + BIN_DEGREES)
        if inside.any():
            rows.append({"heading_deg": [low, low + BIN_DEGREES], "frames": int(inside.sum()),
                         "mean_error_deg": float(error[inside].mean())})  # fmt: skip
    return rows


def _refined(refiner, clips, fps: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """Each clip's refined (T, J, 4) rotations and (T, 3) root, without a heading correction (no camera given)."""
    return [
        refiner.refine(c.noisy_q, c.noisy_root, fps, c.confidence, foot_lock=False, keep_placement=False) for c in clips
    ]


def tune_heading(refiner, train, val, fps: float, orders=ORDERS, say: Callable[[str], None] = lambda _: None) -> dict:
    """The heading correction of ``refiner`` (whose own correction is ignored), fitted on ``train`` clips and
    chosen on ``val`` clips (:class:`trainer.train.dataset.ClipArrays` with a camera, all from one estimator).
    Returns ``{"correction": dict or None, "order": int or None, "grid": [...], "rule", "estimator",
    "fitted_on_clips", "fitted_on_frames", "tuned_on_clips"}``."""
    from datagen.yaw import heading_relative_to_camera
    from trainer.evaluate.evaluation import scored_against_clean

    estimators = Counter(c.estimator for c in train)
    if len(estimators) != 1:
        raise ValueError(f"the training clips come from {len(estimators)} estimators ({dict(estimators)}): fit on one")
    (estimator,) = estimators
    say(f"refining {len(train)} training clips to fit the heading bias on")
    fitted = [q for q, _ in _refined(refiner, train, fps)]
    heading = np.concatenate([heading_relative_to_camera(q[:, 0], c.camera_forward) for q, c in zip(fitted, train)])
    error = np.concatenate([yaw_error(q, c.clean_q) for q, c in zip(fitted, train)])
    say(f"refining {len(val)} validation clips to choose among {len(orders)} orders and none")
    refined_val = _refined(refiner, val, fps)
    frames = np.array([c.num_frames for c in val], np.float64)

    def score(correction) -> dict:
        mpjpe, yaw = [], []
        for (q, root), c in zip(refined_val, val):
            q = q if correction is None else correction.apply(q, c.camera_forward)
            mpjpe.append(scored_against_clean(q, root, c, fps, ("mpjpe_mm",))["mpjpe_mm"])
            yaw.append(np.degrees(np.abs(yaw_error(q, c.clean_q))).mean())
        return {
            "mpjpe_mm": float(np.average(mpjpe, weights=frames)),
            "yaw_error_deg": float(np.average(yaw, weights=frames)),
        }

    grid = [{"order": None, **score(None)}]
    corrections = {None: None}
    for order in orders:
        corrections[order] = fit_heading_correction(heading, error, order, estimator)
        grid.append({"order": order, "coefficients_deg": list(np.degrees(corrections[order].coefficients)),
                     **score(corrections[order])})  # fmt: skip
    best = min(grid, key=lambda row: row["mpjpe_mm"])
    chosen = corrections[best["order"]]
    return {
        "correction": None if chosen is None else chosen.to_dict(),
        "order": best["order"],
        "grid": grid,
        "rule": "the lowest validation MPJPE among no correction and the fitted orders",
        "estimator": estimator,
        "fitted_on_clips": len(train),
        "fitted_on_frames": int(len(heading)),
        "bias_by_heading": bias_by_heading(heading, error),  # the fit's data: refined minus clean yaw
        "tuned_on_clips": len(val),
    }


def tune_heading_checkpoint(
    checkpoint: str | Path, shards: list, out: str | Path, on_progress: Callable[[str], None] | None = None
) -> dict:
    """Fit and choose ``checkpoint``'s heading correction on its training and validation clips in ``shards``
    (:func:`tune_heading`) and write it, recorded as ``heading_tuning``, to ``out``. Returns the tuning."""
    from trainer.evaluate.tuned_checkpoint import load_for_tuning, write_tuned
    from trainer.train.dataset import clips_of_split

    say = on_progress or (lambda _: None)
    state, refiner, data = load_for_tuning(checkpoint, shards, "its heading is not corrected")
    split = {name: clips_of_split(state, data, name, shards) for name in ("train", "val")}
    for name, clips in split.items():
        without = [c.clip_id for c in clips if c.camera_forward is None]
        if without:
            raise ValueError(
                f"{len(without)} {name} clips record no camera (e.g. {without[0]}): nothing to fit on (the "
                f"heading bias is relative to the camera: tune on shards `datagen estimate` made from renders, "
                f"or refine without it, `trainer refine --no-heading-correction`)"
            )
    tuning = tune_heading(refiner, split["train"], split["val"], data.fps, say=say)
    write_tuned(state, out, heading_tuning=tuning)
    return tuning
