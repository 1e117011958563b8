"""``trainer tune-detail``: how much of the refined motion's detail to give back, picked on validation.

The five-term loss's velocity and acceleration terms cost a fast limb whose timing the network
is unsure of more when it moves than when it holds still, so a trained refiner undershoots fast
motion (on the held-out set's fastest clips the shipped network kept 0.42x the true limb speed
before its detail gain, where its output low-pass alone lets 0.81x through). Whole-clip refinement can scale the refined joint
rotations' detail, their deviation from a Gaussian trend, back up
(:func:`trainer.refine.refiner.restore_detail`, ``[model] detail_gain`` and ``detail_sigma``).
This module tries a grid of both on the run's validation clips, as ``trainer eval`` tunes the
filter baselines, keeps the lowest mean MPJPE (with ``min_speed_ratio``, among the grid points
whose limb speed on the fastest quarter of the clips is at least that fraction of the truth: less
damping bought with some MPJPE and acceleration error; the lowest overall when none reaches it) and
writes a checkpoint that refines with it. The whole grid (MPJPE, acceleration error, the speed
ratio) goes into the checkpoint (``detail_tuning``) and the model card, so the trade is on record.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

GAINS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0)
SIGMAS = (3.0, 6.0, 10.0)  # frames


def tune_detail(
    network, clips, window: int, fps: float, min_speed_ratio: float = 0.0, gains=GAINS, sigmas=SIGMAS
) -> dict:
    """The (gain, sigma) of ``network`` over ``clips`` (each refined whole as ``refine_windows`` does; placement
    and foot lock, which the root-aligned MPJPE and the pelvis-relative speed do not see, left out) with
    the lowest mean MPJPE among those whose speed ratio is at least ``min_speed_ratio`` (the lowest
    overall when none is). Returns ``{"best": {"gain", "sigma"}, "grid": [...], "rule": ..., "tuned_on_clips": n}``."""
    from datagen.rotations import rot6d_to_quat_wxyz
    from trainer.evaluate.evaluation import mean_joint_speed, over_smoothing, scored_against_clean
    from trainer.refine.refiner import crossfaded_windows, restore_detail

    if not clips:
        raise ValueError("no validation clip to tune the detail gain on")
    clean_speeds = [mean_joint_speed(c.clean_q, c.clean_root, c.rest_offsets) for c in clips]
    # The network runs once per clip: only the detail step differs between grid points.
    outputs = [crossfaded_windows(network, c.noisy_q, c.noisy_root, c.confidence, window)[:2] for c in clips]
    grid = []
    for sigma in sigmas:
        for gain in gains:
            if gain == 1.0 and sigma != sigmas[0]:
                continue  # a gain of 1 is the network's own output whatever the trend
            scores, speeds = [], []
            for clip, (rot6d, root) in zip(clips, outputs):
                q = rot6d_to_quat_wxyz(restore_detail(rot6d, gain, sigma))
                scores.append(scored_against_clean(q, root, clip, fps, ("mpjpe_mm", "acceleration_error_mm")))
                speeds.append(mean_joint_speed(q, root, clip.rest_offsets))
            grid.append(
                {
                    "gain": gain,
                    "sigma": sigma,
                    "mpjpe_mm": float(np.mean([s["mpjpe_mm"] for s in scores])),
                    "acceleration_error_mm": float(np.mean([s["acceleration_error_mm"] for s in scores])),
                    "speed_ratio": over_smoothing(clean_speeds, speeds)["speed_ratio"],
                }
            )
    passing = [row for row in grid if row["speed_ratio"] >= min_speed_ratio]
    best = min(passing or grid, key=lambda row: row["mpjpe_mm"])
    if not min_speed_ratio:
        rule = "the lowest mean MPJPE"
    elif passing:
        rule = (
            f"the lowest mean MPJPE among the {len(passing)} of {len(grid)} grid points whose speed ratio is at "
            f"least {min_speed_ratio:g}"
        )
    else:
        rule = f"the lowest mean MPJPE (no grid point reached a speed ratio of {min_speed_ratio:g})"
    return {
        "best": {"gain": best["gain"], "sigma": best["sigma"]},
        "grid": grid,
        "rule": rule,
        "tuned_on_clips": len(clips),
    }


def tune_checkpoint(
    checkpoint: str | Path,
    shards: list,
    out: str | Path,
    min_speed_ratio: float = 0.0,
    on_progress: Callable[[str], None] | None = None,
) -> dict:
    """Tune ``checkpoint``'s detail gain on its validation clips in ``shards`` (:func:`tune_detail`) and
    write it, with ``[model] detail_gain`` / ``detail_sigma`` set and the tuning recorded, to ``out``.
    Returns the tuning."""
    from trainer.checkpoint import load_checkpoint, save_state_atomic
    from trainer.refine.refiner import Refiner
    from trainer.train.dataset import clips_of_split, load_shards

    say = on_progress or (lambda _: None)
    state = load_checkpoint(checkpoint)
    refiner = Refiner.from_state(state)
    if refiner.causal:
        raise ValueError(f"{state['path']}: a causal model streams frame by frame; its detail cannot be tuned")
    data = load_shards(shards)
    val = clips_of_split(state, data, "val", shards)
    points = 1 + (len(GAINS) - 1) * len(SIGMAS)  # gain 1 once: the network's own output whatever the trend
    say(f"tuning the detail gain on {len(val)} validation clips ({points} gain and trend pairs)")
    tuning = tune_detail(refiner.network, val, refiner.window, data.fps, min_speed_ratio)
    # the checkpoint validation chose: a checkpoint tuned before keeps naming the one it was tuned from
    tuning["tuned_from"] = (state.get("detail_tuning") or {}).get("tuned_from", str(state["path"]))
    config = {**state["config"], "model": {**state["config"]["model"], **{
        "detail_gain": tuning["best"]["gain"], "detail_sigma": tuning["best"]["sigma"]}}}  # fmt: skip
    state = {k: v for k, v in state.items() if k != "path"} | {"config": config, "detail_tuning": tuning}
    save_state_atomic(state, Path(out))
    return tuning
