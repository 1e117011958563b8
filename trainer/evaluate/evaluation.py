"""``trainer eval``: the refiner against the raw stream and every baseline, per category.

Methods, on exactly the same clips of the chosen split (default ``test``, never seen in
training; ``heldout``: clips the run never split whose subject and performer it never
trained on, e.g. a render job with new subject ids and motion): ``raw`` (the estimator's stream), ``one_euro``, ``savitzky_golay`` and
``gaussian`` (each filter's parameters tuned on the validation split by MPJPE, the
tuning recorded), ``smoothnet`` (the SmoothNet-style temporal MLP trained on the run's
training split for as many steps as the run), ``refiner`` (the network's output) and,
for a model with a contact head, ``refiner_foot_lock`` (its planted feet pinned, what
``trainer refine`` gives by default); the contact head's calls are scored against the
clean motion's contacts (``contact_head`` in metrics.json: accuracy, precision, recall). Each clip's metrics are
:func:`datagen.metrics.clip_metrics`, the function ``datagen shards report`` and the
training loop's validation call: every method's motion posed on the subject's own body
(its rest offsets), as the loss does, so the numbers compare rotations and trajectories,
not bodies (``posed_on`` in metrics.json), and the raw row is the shards report's. Per
category and over all clips (frame-weighted). The over-smoothing check compares the
refined joint speed (relative to the pelvis) with the clean one on the fastest quarter of the clips and flags a
ratio under 0.85: the cue to lower the acceleration weight and fine-tune. For a model with a
fixed output low-pass (no gate) it also gives ``low_pass_ceiling``, the ratio the clean motion itself
keeps through that low-pass: the most the network's output can keep before a detail gain above 1
(``trainer tune-detail``) gives some back, since the low-pass damps real motion too.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.metrics import CLIP_METRICS, POSED_ON, clip_metrics, foot_contacts

OVER_SMOOTHING_RATIO = 0.85
METHODS = ("raw", "one_euro", "savitzky_golay", "gaussian", "smoothnet", "refiner", "refiner_foot_lock")
REFINER_METHODS = ("refiner", "refiner_foot_lock")  # the refiner's own rows; the others are what it must beat


def scored_against_clean(q: np.ndarray, root: np.ndarray, clip, fps: float, names=CLIP_METRICS) -> dict:
    """:func:`datagen.metrics.clip_metrics` of one method's output (q (T, J, 4), root (T, 3)) on ``clip``."""
    return clip_metrics(q, root, clip.clean_q, clip.clean_root, clip.rest_offsets, fps, names)


def mean_joint_speed(q, root, offsets) -> float:
    """Mean speed of the joints relative to the pelvis, metres per frame: the limbs' motion,
    which over-smoothing damps (a walk's forward speed survives any smoothing)."""
    p = forward_kinematics(q, offsets, root).positions
    p = p - p[:, :1]
    return float(np.linalg.norm(np.diff(p, axis=0), axis=-1).mean())


def over_smoothing(clean_speeds: list[float], refined_speeds: list[float]) -> dict:
    """Refined against clean mean joint speed over the fastest quarter of the clips (by clean speed)."""
    order = np.argsort(clean_speeds)[::-1][: max(1, len(clean_speeds) // 4)]
    ratio = float(np.mean([refined_speeds[k] / max(clean_speeds[k], 1e-9) for k in order]))
    return {
        "fastest": [int(k) for k in order],
        "speed_ratio": ratio,
        "threshold": OVER_SMOOTHING_RATIO,
        "flagged": ratio < OVER_SMOOTHING_RATIO,
    }


def contact_scores(predicted: dict[str, np.ndarray], clips: dict, fps: float) -> dict:
    """The contact head's (T, 2) calls per clip against the clean motion's contacts: accuracy,
    precision and recall over every (frame, foot), over all clips and per category."""
    groups = defaultdict(list)
    for clip_id, calls in predicted.items():
        clip = clips[clip_id]
        truth = foot_contacts(forward_kinematics(clip.clean_q, clip.rest_offsets, clip.clean_root).positions, fps)
        groups[clip.category].append((calls, truth))
        groups["all"].append((calls, truth))
    scores = {}
    for group, pairs in groups.items():
        calls = np.concatenate([c.ravel() for c, _ in pairs])
        truth = np.concatenate([t.ravel() for _, t in pairs])
        scores[group] = {
            "accuracy": float(np.mean(calls == truth)),
            "precision": float(np.mean(truth[calls])) if calls.any() else None,
            "recall": float(np.mean(calls[truth])) if truth.any() else None,
            "planted_share": float(np.mean(truth)),
            "foot_frames": int(calls.size),
        }
    return scores


def tune_filters(clips, fps: float) -> dict:
    """For each filter, the grid point with the lowest mean MPJPE over ``clips``; the whole grid recorded."""
    from trainer.evaluate.filters import FILTERS, filter_motion

    tuning = {}
    for spec in FILTERS:
        scores = []
        for params in spec.grid:
            errors = []
            for clip in clips:
                q, root = filter_motion(clip.noisy_q, clip.noisy_root, spec, params, fps)
                # only what the choice needs
                errors.append(scored_against_clean(q, root, clip, fps, ("mpjpe_mm",))["mpjpe_mm"])
            scores.append({"params": params, "mpjpe_mm": float(np.mean(errors)) if errors else None})
        best = min(scores, key=lambda s: s["mpjpe_mm"]) if clips else {"params": spec.grid[len(spec.grid) // 2]}
        tuning[spec.name] = {"best": best["params"], "grid": scores, "tuned_on_clips": len(clips)}
    return tuning


EVAL_REFUSAL = (
    "refusing to evaluate on it (`datagen shards check` lists every bad shard; give --shards without it, "
    "or write it again)"
)


def shown(path: Path) -> str:
    """``path`` relative to the working folder where it lies under it (as a user would type it), else whole."""
    try:
        return str(path.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(path)


def shipped_baselines() -> str:
    from trainer.shipped_model import BASELINES_NAME, SHIPPED_DIR

    return shown(SHIPPED_DIR / BASELINES_NAME)


def what_a_baselines_file_is() -> str:
    return (
        "a baselines file is the baselines.pt `trainer eval` writes into its --out folder (the filters' tuning "
        f"and the SmoothNet-style baseline), also shipped beside the refiner as {shipped_baselines()}"
    )


def load_baselines(path: str | Path):
    """An earlier evaluation's baselines.pt -> (filter tuning, SmoothNet steps, SmoothNetBaseline or None);
    a one-line error naming the file and saying what a baselines file is when it is missing, unreadable,
    damaged or something else (a refiner checkpoint, say)."""
    import torch

    from trainer.checkpoint import contents_digest
    from trainer.evaluate.filters import FILTERS
    from trainer.evaluate.smoothnet import SmoothNetBaseline

    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"--baselines {path}: no such file; {what_a_baselines_file_is()}")
    try:
        saved = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as exc:  # a text file, a truncated one, a foreign pickle
        raise ValueError(
            f"--baselines {path}: not a readable baselines file ({type(exc).__name__}: {exc}); "
            f"{what_a_baselines_file_is()}"
        ) from None
    if not isinstance(saved, dict):
        raise ValueError(
            f"--baselines {path}: not a baselines file (holds a {type(saved).__name__}); {what_a_baselines_file_is()}"
        )
    if "model" in saved or "members" in saved:
        raise ValueError(
            f"--baselines {path}: a refiner checkpoint, not a baselines file (give it as RUN); "
            f"{what_a_baselines_file_is()}"
        )
    missing = [k for k in ("filter_tuning", "smoothnet", "smoothnet_steps") if k not in saved]
    tuning = saved.get("filter_tuning")
    if not missing and (
        not isinstance(tuning, dict)
        or any(
            not isinstance(tuning.get(spec.name), dict)
            or not isinstance(tuning[spec.name].get("best"), dict)
            or set(tuning[spec.name]["best"]) != set(spec.grid[0])  # the filter's own parameters
            for spec in FILTERS
        )
    ):
        missing = ["the tuning of " + ", ".join(spec.name for spec in FILTERS)]
    if missing:
        raise ValueError(
            f"--baselines {path}: not a baselines file (missing {', '.join(missing)}); {what_a_baselines_file_is()}"
        )
    digest = saved.pop("sha256", None)
    if digest is not None and digest != contents_digest(saved):
        raise ValueError(f"--baselines {path}: damaged: its contents do not match the SHA-256 written with it")
    smoothnet = None
    if saved["smoothnet"] is not None:
        smoothnet = SmoothNetBaseline()
        try:
            smoothnet.load_state_dict(saved["smoothnet"])
        except (RuntimeError, TypeError, AttributeError) as exc:
            raise ValueError(
                f"--baselines {path}: its SmoothNet-style baseline does not fit this code's "
                f"({str(exc).splitlines()[0]}); {what_a_baselines_file_is()}"
            ) from None
        smoothnet.eval()
    return tuning, int(saved["smoothnet_steps"]), smoothnet


def refuse_missing_baseline_clips(state: dict, by_id: dict, shards: list, steps: int) -> None:
    """Without ``--baselines`` the filters are tuned on the run's validation clips and the SmoothNet-style
    baseline trained on its training clips: a ValueError naming the shards, the split they lack and both ways
    out when they hold none of the validation clips, or none of the training ones (with ``steps`` to train)."""
    needs = [("val", "to tune the filters on")] + (
        [("train", "to train the SmoothNet-style baseline on")] * (steps > 0)
    )
    lacking = [
        f"none of its {len(state['split'][name])} {name} clips ({why})"
        for name, why in needs
        if not any(i in by_id for i in state["split"][name])
    ]
    if not lacking:
        return
    given = " ".join(map(str, shards))
    beside = Path(state["path"]).parent / "baselines.pt"
    if beside.is_file():
        earlier = f"--baselines {beside} (the baselines shipped beside it)"
    else:
        earlier = (
            f"--baselines REPORT/baselines.pt (an earlier `trainer eval` of it; the shipped refiner's is "
            f"{shipped_baselines()})"
        )
    raise ValueError(
        f"{state['path']}: {given} holds {' and '.join(lacking)}, which eval needs without --baselines: "
        f"add the shards it was trained from (--shards CORPUS {given}) or give baselines already made, "
        f"{earlier}"
    )


def evaluate_run(
    run: str | Path,
    shards: list,
    out_dir: str | Path,
    split: str = "test",
    smoothnet_steps: int | None = None,
    on_progress: Callable[[str], None] | None = None,
    baselines: str | Path | None = None,
) -> dict:
    """Score the run on ``split`` into ``out_dir`` (metrics.json, report.html, and baselines.pt: the
    tuned filters and the trained SmoothNet-style baseline). ``baselines`` (a baselines.pt) reuses
    another evaluation's instead of tuning and training them here, so a shipped model is scored
    on the held-out set without its training corpus; without it, shards lacking the run's validation
    or training clips are refused before any work (:func:`refuse_missing_baseline_clips`)."""
    from trainer.checkpoint import load_checkpoint, save_state_atomic
    from trainer.config import TrainConfig
    from trainer.evaluate.filters import FILTERS, filter_motion
    from trainer.evaluate.smoothnet import WINDOW, train_smoothnet
    from trainer.refine.foot_lock import foot_lock
    from trainer.refine.refiner import Refiner, keep_input_placement, refine_windows
    from trainer.train.dataset import WindowDataset, load_shards

    say = on_progress or (lambda _: None)
    state = load_checkpoint(run)
    config = TrainConfig.from_dict(state["config"], state["path"])
    if split not in (*state["split"], "heldout"):
        raise ValueError(f"--split {split!r}: allowed {', '.join(state['split'])}, heldout")
    saved = None if baselines is None else load_baselines(baselines)  # a bad file refused before the shards load
    data = load_shards(shards, refusal=EVAL_REFUSAL)
    by_id = {c.clip_id: c for c in data.clips}
    if split == "heldout":
        # Clips the run never split, whose subject and performer it never trained on.
        known = {i for ids in state["split"].values() for i in ids}
        seen = state.get("train_identities")
        if seen is None:
            raise ValueError(
                f"{state['path']}: this checkpoint does not record its training subjects and "
                f"performers; evaluate --split test instead"
            )
        clips = [
            c
            for c in data.clips
            if c.clip_id not in known
            and c.subject_id not in seen["subjects"]
            and c.performer_id not in seen["performers"]
        ]
    else:
        clips = [by_id[i] for i in state["split"][split] if i in by_id]
    if not clips:
        raise ValueError(
            f"no {split} clip of {run} in these shards ({', '.join(map(str, shards))}): for "
            f"test/val/train give the shards the run was trained from; for shards of subjects and performers "
            f"it never trained on (data/heldout), --split heldout"
        )
    val = [by_id[i] for i in state["split"]["val"] if i in by_id]
    if saved is None:
        steps = smoothnet_steps if smoothnet_steps is not None else max(int(state["step"]), 1)
        refuse_missing_baseline_clips(state, by_id, shards, steps)
    refiner = Refiner.from_state(state)
    streaming = refiner if refiner.causal else None  # a causal model streams
    fps = data.fps
    if saved is not None:
        say(f"the filters' tuning and the SmoothNet-style baseline from {baselines}")
        tuning, steps, smoothnet = saved
    else:
        say(f"tuning {len(FILTERS)} filters on {len(val)} validation clips")
        tuning = tune_filters(val, fps)
        say(f"training the SmoothNet-style baseline for {steps} steps")
        train_windows = WindowDataset(data, state["split"]["train"], WINDOW, WINDOW // 2, mirror_probability=0.5)
        smoothnet = (
            train_smoothnet(train_windows, data.parents, steps, config.optim.batch_size) if len(train_windows) else None
        )

    outputs: dict[str, dict[str, tuple]] = defaultdict(dict)
    predicted: dict[str, np.ndarray] = {}  # clip -> (T, 2) contacts the contact head calls
    for clip in clips:
        say(f"evaluating {clip.clip_id}")
        outputs["raw"][clip.clip_id] = (clip.noisy_q, clip.noisy_root)
        for spec in FILTERS:
            outputs[spec.name][clip.clip_id] = filter_motion(
                clip.noisy_q, clip.noisy_root, spec, tuning[spec.name]["best"], fps
            )
        if smoothnet is not None:
            outputs["smoothnet"][clip.clip_id] = refine_windows(
                smoothnet, clip.noisy_q, clip.noisy_root, clip.confidence, WINDOW
            )
        if streaming is not None:  # a causal model is scored as it is used online: each frame from its past only
            outputs["refiner"][clip.clip_id] = streaming.stream().run(clip.noisy_q, clip.noisy_root, clip.confidence)
        else:
            q, root, probability = refine_windows(
                refiner.network, clip.noisy_q, clip.noisy_root, clip.confidence, config.data.window, with_contacts=True
            )
            root = keep_input_placement(clip.noisy_root, root, fps)  # as trainer refine runs it
            correction = refiner.heading_correction_for(clip.camera_forward, clip.estimator, clip.num_frames)
            if correction is not None:  # as trainer refine runs it: before foot lock
                q = correction.apply(q, clip.camera_forward)
            outputs["refiner"][clip.clip_id] = (q, root)
            if probability is not None:
                predicted[clip.clip_id] = probability > 0.5
                outputs["refiner_foot_lock"][clip.clip_id] = foot_lock(
                    q, root, clip.rest_offsets, predicted[clip.clip_id]
                )

    per_clip = {
        m: {cid: scored_against_clean(q, r, by_id[cid], fps) for cid, (q, r) in outs.items()}
        for m, outs in outputs.items()
    }
    table = {}
    for method, rows in per_clip.items():
        groups = defaultdict(list)
        for cid, row in rows.items():
            groups[by_id[cid].category].append((by_id[cid].num_frames, row))
            groups["all"].append((by_id[cid].num_frames, row))
        table[method] = {
            cat: {k: float(np.average([r[k] for _, r in e], weights=[n for n, _ in e])) for k in e[0][1]}
            | {"clips": len(e), "frames": int(sum(n for n, _ in e))}
            for cat, e in groups.items()
        }
    # Over-smoothing: the refined speed against the clean one on the fastest clips.
    clean_speeds = [mean_joint_speed(c.clean_q, c.clean_root, c.rest_offsets) for c in clips]
    speeds = {m: [mean_joint_speed(*outs[c.clip_id], c.rest_offsets) for c in clips] for m, outs in outputs.items()}
    smoothing = over_smoothing(clean_speeds, speeds["refiner"])
    # The same ratio for every method, for scale: how much each one damps the fastest clips.
    by_method = {m: over_smoothing(clean_speeds, s)["speed_ratio"] for m, s in speeds.items()}
    # The most a fixed output low-pass lets through: the clean motion itself through it (a gated one is not fixed).
    ceiling = None
    if config.model.output_sigma > 0 and not config.model.output_gate:
        low_pass = next(spec for spec in FILTERS if spec.name == "gaussian")
        passed = [
            filter_motion(c.clean_q, c.clean_root, low_pass, {"sigma": config.model.output_sigma}, fps) for c in clips
        ]
        ceiling = over_smoothing(
            clean_speeds, [mean_joint_speed(q, r, c.rest_offsets) for (q, r), c in zip(passed, clips)]
        )
    result = {
        "run": str(run),
        "checkpoint": state["path"],
        "step": int(state["step"]),
        # an ensemble's runs (trainer ensemble): where each came from and the step it was taken at
        "members": None
        if "members" not in state
        else [{"source": m.get("source"), "step": int(m["step"])} for m in state["members"]],
        "split": split,
        "fps": fps,
        "clips": [c.clip_id for c in clips],
        "methods": [m for m in METHODS if m in table],
        "posed_on": POSED_ON,
        "metrics": table,
        "per_clip": per_clip,
        "filter_tuning": tuning,
        "smoothnet_steps": steps if smoothnet else 0,
        "baselines_from": str(baselines) if baselines is not None else "tuned and trained here",
        "refiner_mode": "causal stream" if streaming is not None else "windows",
        "refine_default": "refiner_foot_lock" if "refiner_foot_lock" in table else "refiner",
        "heading_correction": None if refiner.heading_correction is None else refiner.heading_correction.to_dict(),
        "contact_head": contact_scores(predicted, {c.clip_id: c for c in clips}, fps) if predicted else None,
        "over_smoothing": {
            "fastest_clips": [clips[k].clip_id for k in smoothing["fastest"]],
            **{k: v for k, v in smoothing.items() if k != "fastest"},
            "speed_ratio_by_method": by_method,
            "low_pass_ceiling": None if ceiling is None else ceiling["speed_ratio"],
        },
    }
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    from datagen.atomic_file import write_text_atomic

    write_text_atomic(out / "metrics.json", json.dumps(result, indent=1) + "\n")
    kept = {
        "filter_tuning": tuning,
        "smoothnet": None if smoothnet is None else smoothnet.state_dict(),
        "smoothnet_steps": steps if smoothnet else 0,
    }
    save_state_atomic(kept, out / "baselines.pt")
    say("drawing the report")
    from trainer.evaluate.report import write_report

    write_report(result, outputs, {c.clip_id: c for c in clips}, Path(run), out)
    return result
