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

The speed check can be kept to one category's clips (``speed_category``): over the whole validation
split the fastest quarter takes in edge-case and dynamic clips, whose refined stream keeps much of
their raw jitter's speed, while the limbs a refiner damps are a run's and a walk's (``locomotion``).

The root gets its own low-pass (:func:`tune_root`, ``[model] root_sigma``): between frames the
network's root moves faster than the truth's (on the corpus's validation clips 1.6x on the fastest
quarter), and that fast part, which the root-aligned MPJPE and the pelvis-relative limb speed do not
see, is most of the acceleration error left. The lowest acceleration error is chosen among the
low-passes that leave the root's own fast motion (its deviation from a 0.5 s trend: a walk's bob and
sway) at least ``ROOT_SPEED_FLOOR`` of the truth's speed, so it takes out jitter, not the bob.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

GAINS = (1.0, 1.25, 1.5, 1.75, 2.0, 2.5, 3.0)
SIGMAS = (3.0, 6.0, 10.0)  # frames
ROOT_SIGMAS = (0.0, 1.0, 2.0, 3.0, 4.0, 6.0, 8.0, 10.0)  # frames; 0: the network's root as it is
ROOT_SPEED_FLOOR = 0.9  # the project's goal: motion within 10% of the truth's speed


def root_fast_speed(root: np.ndarray, fps: float) -> float:
    """Mean speed, metres per frame, of a (T, 3) root trajectory's deviation from its 0.5 s Gaussian trend
    (``PLACEMENT_SECONDS``): the root's own fast motion, which a root low-pass damps."""
    from scipy.ndimage import gaussian_filter1d

    from trainer.refine.refiner import PLACEMENT_SECONDS

    root = np.asarray(root, dtype=np.float64)
    fast = root - gaussian_filter1d(root, PLACEMENT_SECONDS * fps, axis=0, mode="nearest")
    return float(np.linalg.norm(np.diff(fast, axis=0), axis=-1).mean()) if len(root) > 1 else 0.0


def tune_root(clips, outputs, gain: float, sigma: float, fps: float, sigmas=ROOT_SIGMAS) -> dict:
    """The root low-pass (``[model] root_sigma``) for ``clips`` refined as ``outputs`` ((T, J, 6), (T, 3) each,
    :func:`~trainer.refine.refiner.crossfaded_windows`) at detail ``gain`` over ``sigma``, placement kept
    as ``trainer refine`` keeps it: the lowest mean acceleration error among the ``sigmas`` whose root
    fast-speed ratio on the fastest quarter of the clips (:func:`root_fast_speed`) is at least
    ``ROOT_SPEED_FLOOR`` (no low-pass when none is). Returns ``{"best": sigma, "grid": [...], "rule": ...}``."""
    from datagen.rotations import rot6d_to_quat_wxyz
    from trainer.evaluate.evaluation import over_smoothing, scored_against_clean
    from trainer.refine.refiner import keep_input_placement, restore_detail, smooth_root

    rotations = [rot6d_to_quat_wxyz(restore_detail(rot6d, gain, sigma)) for rot6d, _ in outputs]
    clean_speeds = [root_fast_speed(c.clean_root, fps) for c in clips]
    grid = []
    for root_sigma in sigmas:
        errors, speeds = [], []
        for clip, q, (_, root) in zip(clips, rotations, outputs):
            placed = keep_input_placement(clip.noisy_root, smooth_root(root, root_sigma), fps)
            errors.append(scored_against_clean(q, placed, clip, fps, ("acceleration_error_mm",)))
            speeds.append(root_fast_speed(placed, fps))
        grid.append(
            {
                "root_sigma": root_sigma,
                "acceleration_error_mm": float(np.mean([e["acceleration_error_mm"] for e in errors])),
                "root_speed_ratio": over_smoothing(clean_speeds, speeds)["speed_ratio"],
            }
        )
    passing = [row for row in grid if row["root_speed_ratio"] >= ROOT_SPEED_FLOOR]
    best = min(passing, key=lambda row: row["acceleration_error_mm"]) if passing else {"root_sigma": 0.0}
    rule = (
        f"the lowest mean acceleration error among the {len(passing)} of {len(grid)} root low-passes that keep at "
        f"least {ROOT_SPEED_FLOOR:g} of the true root's fast speed on the fastest quarter of the clips"
        if passing
        else f"none (no root low-pass kept {ROOT_SPEED_FLOOR:g} of the true root's fast speed)"
    )
    return {"best": best["root_sigma"], "grid": grid, "rule": rule}


def tune_detail(
    network,
    clips,
    window: int,
    fps: float,
    min_speed_ratio: float = 0.0,
    gains=GAINS,
    sigmas=SIGMAS,
    speed_category: str | None = None,
) -> dict:
    """The (gain, sigma) of ``network`` over ``clips`` (each refined whole as ``refine_windows`` does; placement
    and foot lock, which the root-aligned MPJPE and the pelvis-relative speed do not see, left out) with
    the lowest mean MPJPE among those whose speed ratio (over ``speed_category``'s clips; None: all) is at
    least ``min_speed_ratio`` (the lowest overall when none is), then the root low-pass for it
    (:func:`tune_root`). Returns ``{"best": {"gain", "sigma"}, "grid": [...], "rule": ..., "tuned_on_clips": n,
    "speed_category": ..., "root": {...}}``."""
    from datagen.rotations import rot6d_to_quat_wxyz
    from trainer.evaluate.evaluation import mean_joint_speed, over_smoothing, scored_against_clean
    from trainer.refine.refiner import crossfaded_windows, restore_detail

    if not clips:
        raise ValueError("no validation clip to tune the detail gain on")
    checked = [k for k, c in enumerate(clips) if speed_category in (None, c.category)]
    if not checked:
        present = ", ".join(sorted({c.category for c in clips}))
        raise ValueError(f"speed category {speed_category!r}: no validation clip of it (the clips here are {present})")
    clean_speeds = [mean_joint_speed(clips[k].clean_q, clips[k].clean_root, clips[k].rest_offsets) for k in checked]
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
                    "speed_ratio": over_smoothing(clean_speeds, [speeds[k] for k in checked])["speed_ratio"],
                }
            )
    passing = [row for row in grid if row["speed_ratio"] >= min_speed_ratio]
    best = min(passing or grid, key=lambda row: row["mpjpe_mm"])
    over = "" if speed_category is None else f" on the {speed_category} clips"
    if not min_speed_ratio:
        rule = "the lowest mean MPJPE"
    elif passing:
        rule = (
            f"the lowest mean MPJPE among the {len(passing)} of {len(grid)} grid points whose speed ratio{over} is at "
            f"least {min_speed_ratio:g}"
        )
    else:
        rule = f"the lowest mean MPJPE (no grid point reached a speed ratio{over} of {min_speed_ratio:g})"
    return {
        "best": {"gain": best["gain"], "sigma": best["sigma"]},
        "grid": grid,
        "rule": rule,
        "tuned_on_clips": len(clips),
        "speed_category": speed_category,
        "speed_checked_on_clips": len(checked),
        "root": tune_root(clips, outputs, best["gain"], best["sigma"], fps),
    }


def tune_checkpoint(
    checkpoint: str | Path,
    shards: list,
    out: str | Path,
    min_speed_ratio: float = 0.0,
    on_progress: Callable[[str], None] | None = None,
    speed_category: str | None = None,
) -> dict:
    """Tune ``checkpoint``'s detail gain and root low-pass on its validation clips in ``shards``
    (:func:`tune_detail`) and write it, with ``[model] detail_gain`` / ``detail_sigma`` / ``root_sigma``
    set and the tuning recorded, to ``out``. Returns the tuning."""
    from trainer.evaluate.tuned_checkpoint import load_for_tuning, write_tuned
    from trainer.train.dataset import clips_of_split

    say = on_progress or (lambda _: None)
    state, refiner, data = load_for_tuning(checkpoint, shards, "its detail cannot be tuned")
    val = clips_of_split(state, data, "val", shards)
    points = 1 + (len(GAINS) - 1) * len(SIGMAS)  # gain 1 once: the network's own output whatever the trend
    say(
        f"tuning the detail gain on {len(val)} validation clips ({points} gain and trend pairs), then the root "
        f"low-pass ({len(ROOT_SIGMAS)} sigmas)"
    )
    tuning = tune_detail(refiner.network, val, refiner.window, data.fps, min_speed_ratio, speed_category=speed_category)
    # the checkpoint validation chose: a checkpoint tuned before keeps naming the one it was tuned from
    tuning["tuned_from"] = (state.get("detail_tuning") or {}).get("tuned_from", str(state["path"]))
    config = {**state["config"], "model": {**state["config"]["model"], **{
        "detail_gain": tuning["best"]["gain"], "detail_sigma": tuning["best"]["sigma"],
        "root_sigma": tuning["root"]["best"]}}}  # fmt: skip
    write_tuned(state, out, config=config, detail_tuning=tuning)
    return tuning
