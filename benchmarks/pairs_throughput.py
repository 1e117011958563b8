"""Training pairs per hour, end to end: ``demo`` renders estimated once against the corpus preset's
renders estimated K times, and what each image-space variant kind adds.

    .venv/bin/python benchmarks/pairs_throughput.py [--json] [--work build/bench-pairs]
        [--clips 6] [--frames 16] [--k K] [--per-kind 2] [--corpus-preset corpus]
        [--kinds flip,crop,...] [--workers N]

One small job (``--clips`` clips of ``--frames`` frames from the 12-clip library of
``render_likeness.write_library``, 3 bodies) is made two ways; the two jobs keep the same
name, seed, library, bodies and cameras (the ``demo`` job's), so they render the same
tasks, and differ only in their ``[render]`` table and ``[estimate] variants``:

- ``demo``: the ``job_for_preset("demo")`` job, rendered, then ``datagen estimate
  --variants 1`` (one pair per render);
- ``corpus``: the same job with the ``--corpus-preset`` preset's ``[render]`` table and
  K = ``--k`` (default: the corpus preset's job's K) pairs per render, rendered, then
  ``datagen estimate --variants K``.

For each: the wall seconds of ``datagen render run`` and of ``datagen estimate`` (measured
around the subprocesses, Blender and MediaPipe start-up included), the pair-frames made
(the sum of ``num_frames`` over every clip of the shards it produced: a dropped-frame
variant counts its kept frames; a variant MediaPipe never found the person in makes no
pair and is counted as undetected), pair-frames per hour (pair-frames over render +
estimate wall seconds) and the ratio corpus / demo of that rate (the goal: at least 10x);
also the renders' own seconds per frame (the tasks' ``task.json`` timings, Blender start-up
excluded).

Then, per variant kind (``VARIANT_KINDS`` or ``--kinds``), the corpus renders are estimated
again into a shards folder of that kind's own with ``--variants 1+N --variant-kinds KIND
--ops-per-variant 1`` (N = ``--per-kind``), and for that kind's variant clips:

- raw error: MPJPE and acceleration error (``datagen.metrics.clip_metrics`` on the clip's
  body, frame-weighted over the clips), next to the unvaried estimates' of the same run;
- error correlation with the unvaried estimate of the same render: per joint j,
  e_j(t) = |(pred_j(t) - pred_pelvis(t)) - (true_j(t) - true_pelvis(t))| (forward
  kinematics on the clip's rest offsets); the variant's joint j and frame t are matched to
  the unvaried clip's joint ``MIRROR_INDICES[j]`` for a flip (else j) and source frame
  (0, k, 2k, ... for a ``frame_drop`` of k, from the op's params); Pearson's r over time
  per joint (joints whose error is constant in either clip, the pelvis among them, are
  left out), averaged over joints, then over clips. Lower: the variant's error is less
  like the one already paired, so the pair adds more.

Every frame counts, detected or not (as in ``clip_metrics``). Timings are of this machine
under whatever else it runs. Reruns reuse what is done: finished renders are skipped by
``datagen render run`` and an estimate folder that holds every render is not rerun; the
wall seconds measured when the work was done are kept beside it (``*.timing.json``).
Results: ``<work>/result.json`` and, for a full-size run (the defaults), also
``benchmarks/pairs_throughput.json``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from render_likeness import KINDS, run, write_library

ROOT = Path(__file__).resolve().parent.parent
RESULT = ROOT / "benchmarks" / "pairs_throughput.json"
JOB_NAME = "pairs"  # one name for both jobs: the same task ids (and seeds)
SUBJECTS = 3
FULL_SIZE = {"clips": 6, "frames": 16, "per_kind": 2, "corpus_preset": "corpus"}
GOAL_RATIO = 10.0
FLAT_M = 1e-6  # an error series whose standard deviation is under a micrometre is constant


def job_text(render_preset: str, folder: Path, library: Path, hdri_bank: Path, clips: int, frames: int, k: int) -> str:
    """The ``demo`` job resized for this benchmark, with ``render_preset``'s [render] table and K = ``k``."""
    from dataclasses import replace

    from datagen.farm.job import LightingSettings, MotionSettings, SubjectSettings, job_for_preset, job_toml

    demo = job_for_preset("demo", str(folder / "renders"))
    job = replace(
        demo,
        name=JOB_NAME,
        motion=MotionSettings(library=str(library), clips=clips, clip_frames=frames),
        subjects=SubjectSettings(count=SUBJECTS),
        lighting=LightingSettings(hdri_bank=str(hdri_bank)),
        estimate=replace(demo.estimate, variants=k),
    )
    if render_preset != "demo":
        job = replace(job, render=job_for_preset(render_preset).render)
    return job_toml(job)


def _load(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}


def _save(path: Path, data: dict) -> None:
    path.write_text(json.dumps(data, indent=1) + "\n")


def _failure(exc: Exception, log: Path) -> str:
    """The error and the last line the subprocess logged."""
    try:
        tail = [line for line in log.read_text().splitlines() if line.strip()][-1:]
    except OSError:
        tail = []
    return f"{exc}" + (f": {tail[0].strip()}" if tail else "")


def estimate_flags() -> set[str]:
    """The flags this checkout's ``datagen estimate`` takes, of those this benchmark may pass."""
    text = subprocess.run(
        [sys.executable, "-m", "datagen", "estimate", "--help"], cwd=ROOT, capture_output=True, text=True
    ).stdout
    return {f for f in ("--variants", "--variant-kinds", "--ops-per-variant", "--workers") if f in text}


def render_stage(folder: Path, text: str) -> dict:
    """Render the job (finished tasks are skipped); wall seconds of the runs that rendered its tasks."""
    folder.mkdir(parents=True, exist_ok=True)
    job, log, record_path = folder / "job.toml", folder / "log.txt", folder / "render.timing.json"
    job.write_text(text)
    record = _load(record_path)
    before = run(["render", "status", job], folder, ROOT, log)
    if before["pending"] == 0 and record:
        return record | {"reused": True}
    error = None
    start = time.perf_counter()
    try:
        run(["render", "run", job], folder, ROOT, log)
    except RuntimeError as exc:  # failed tasks are recorded by the job; the rest are measured
        error = _failure(exc, log)
    wall = time.perf_counter() - start
    after = run(["render", "status", job], folder, ROOT, log)
    previous = record if before["done"] else {}
    record = {
        "wall_s": round(previous.get("wall_s", 0.0) + wall, 2),
        "tasks": after["tasks"],
        "done": after["done"],
        "failed": after["failed"],
        # tasks rendered by the measured runs: fewer than done when some were rendered elsewhere
        "measured_tasks": previous.get("measured_tasks", 0) + after["done"] - before["done"],
        **({"error": error, "failures": after["failures"]} if error or after["failed"] else {}),
    }
    record["wall_covers_all"] = record["measured_tasks"] >= record["done"]
    _save(record_path, record)
    return record


def task_timings(job_folder: Path) -> dict:
    """The rendered tasks' own timings (``task.json``): mean render seconds per frame, total seconds."""
    timings = [_load(p).get("timings", {}) for p in sorted(job_folder.glob("*/task.json"))]
    timings = [t for t in timings if "render_s_per_frame" in t]
    return {
        "task_render_s_per_frame": round(float(np.mean([t["render_s_per_frame"] for t in timings])), 3)
        if timings
        else None,
        "task_total_s": round(float(sum(t["total_s"] for t in timings)), 1),
    }


def _task_ids(job_folder: Path) -> set[str]:
    from datagen.estimate.estimate_run import find_rendered_tasks

    if not job_folder.is_dir():
        return set()
    return {_load(t / "task.json")["task"]["task_id"] for t in find_rendered_tasks(job_folder)}


def _estimated_ids(shards: Path) -> tuple[set[str], set[str]]:
    """Task ids in the folder's shards, and those it failed."""
    manifest = _load(shards / "manifest.json")
    return {t for ids in manifest.get("shards", {}).values() for t in ids}, set(manifest.get("failed", {}))


def estimate_stage(job_folder: Path, shards: Path, flags: list, log: Path) -> dict:
    """``datagen estimate`` of the job's renders into ``shards`` unless every render is already there."""
    record_path = shards.parent / f"{shards.name}.timing.json"
    record = _load(record_path)
    renders = _task_ids(job_folder)
    done_before, failed_before = _estimated_ids(shards)
    pending = list((shards / ".pending").glob("*.h5"))
    if renders and renders <= done_before | failed_before and not pending and record:
        return record | {"reused": True}
    error, summary = None, {}
    start = time.perf_counter()
    try:
        summary = run(["estimate", job_folder, "--out", shards, *flags], shards.parent, ROOT, log)
    except RuntimeError as exc:
        error = _failure(exc, log)
    wall = time.perf_counter() - start
    done, failed = _estimated_ids(shards)
    previous = record if done_before else {}
    record = {
        "wall_s": round(previous.get("wall_s", 0.0) + wall, 2),
        "renders": len(renders),
        "estimated": len(done),
        # renders never detected: the estimate fails their task (a measured miss, the rest are paired)
        "failed": sorted(failed - done),
        "measured_renders": previous.get("measured_renders", 0) + len(done - done_before),
        "flags": [str(f) for f in flags],
        **{k: summary[k] for k in ("estimator_frames_per_s", "fit_frames_per_s") if summary.get(k)},
    }
    record["wall_covers_all"] = record["measured_renders"] >= record["estimated"]
    if error and not (renders and renders <= done | failed):  # more than a render never detected
        record["error"] = error
    _save(record_path, record)
    return record


def read_pairs(shards: Path) -> list[dict]:
    """Every clip of the folder's shards: ids, variant ops, frames, raw error and per-joint error series."""
    from datagen.estimate.rendered_pair import task_id_of_clip
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import clip_metrics
    from datagen.shards.reader import read_shard
    from datagen.shards.validator import find_shard_files

    rows = []
    if not shards.is_dir():
        return rows
    for path in find_shard_files([shards]):
        header, clips = read_shard(path)
        for c in clips:
            m = clip_metrics(
                c.noisy.rotations_quat_wxyz, c.noisy.root_translation, c.clean.rotations_quat_wxyz,
                c.clean.root_translation, c.rest_offsets, header.fps, ("mpjpe_mm", "acceleration_error_mm"),
            )  # fmt: skip
            pred = forward_kinematics(c.noisy.rotations_quat_wxyz, c.rest_offsets, c.noisy.root_translation).positions
            true = forward_kinematics(c.clean.rotations_quat_wxyz, c.rest_offsets, c.clean.root_translation).positions
            variant = c.variant or {"index": 0, "ops": []}
            rows.append(
                {
                    "clip": c.clip_id,
                    "task": task_id_of_clip(c.clip_id),
                    "index": int(variant.get("index", 0)),
                    "ops": list(variant.get("ops", [])),
                    "frames": c.num_frames,
                    "fps": header.fps,
                    "detected": int((c.noisy_confidence.max(axis=1) > 0).sum()),
                    "mpjpe_mm": m["mpjpe_mm"],
                    "acceleration_error_mm": m["acceleration_error_mm"],
                    # (T, 24) pelvis-relative joint error, metres
                    "error": np.linalg.norm((pred - pred[:, :1]) - (true - true[:, :1]), axis=-1),
                }
            )
    return rows


def raw_error(rows: list[dict]) -> dict:
    """Frame-weighted MPJPE and acceleration error over ``rows`` (clips too short for one left out of it)."""
    out = {"clips": len(rows), "pair_frames": sum(r["frames"] for r in rows)}
    out["detection_rate"] = round(sum(r["detected"] for r in rows) / out["pair_frames"], 4) if rows else None
    for key in ("mpjpe_mm", "acceleration_error_mm"):
        scored = [r for r in rows if np.isfinite(r[key])]
        w = np.array([r["frames"] for r in scored], float)
        out[key] = round(float(np.dot([r[key] for r in scored], w) / w.sum()), 2) if scored else None
    return out


def aligned_reference(reference: np.ndarray, ops: list[dict]) -> np.ndarray:
    """The unvaried clip's (T, 24) error series at the variant's frames and joints (ops in canonical order)."""
    from datagen.skeleton import MIRROR_INDICES

    frames, joints = np.arange(len(reference)), np.arange(reference.shape[1])
    for op in ops:
        if op["kind"] == "frame_drop":
            frames = frames[:: int(op["k"])]
        elif op["kind"] == "flip":  # variant joint j is the (so far matched) joint of MIRROR_INDICES[j]
            joints = joints[list(MIRROR_INDICES)]
    return reference[frames][:, joints]


def error_correlation(variant: np.ndarray, reference: np.ndarray) -> float:
    """Pearson's r over time per joint of two (T, 24) error series, averaged over the joints that vary."""
    if variant.shape != reference.shape or len(variant) < 3:
        return float("nan")
    a, b = variant - variant.mean(axis=0), reference - reference.mean(axis=0)
    sa, sb = a.std(axis=0), b.std(axis=0)
    ok = (sa > FLAT_M) & (sb > FLAT_M)
    if not ok.any():
        return float("nan")
    return float(np.mean((a * b).mean(axis=0)[ok] / (sa * sb)[ok]))


def kind_figures(kind: str, rows: list[dict], fallback_refs: dict[str, dict], expected: int) -> dict:
    """Raw error of the kind's variant clips and of the unvaried ones; their error correlation.
    ``expected``: the variant clips asked for (renders estimated x N)."""
    refs = {**fallback_refs, **{r["task"]: r for r in rows if r["index"] == 0}}
    variants = [r for r in rows if r["index"] > 0 and [op["kind"] for op in r["ops"]] == [kind]]
    correlations, unmatched = [], []
    for r in variants:
        ref = refs.get(r["task"])
        aligned = aligned_reference(ref["error"], r["ops"]) if ref is not None else None
        if aligned is None or aligned.shape != r["error"].shape:
            unmatched.append(r["clip"])
            continue
        rho = error_correlation(r["error"], aligned)
        if np.isfinite(rho):
            correlations.append(rho)
    return {
        "variant": raw_error(variants),
        "unvaried": raw_error([r for r in rows if r["index"] == 0]),
        # variants MediaPipe never found the person in make no pair
        "undetected_variants": expected - len(variants),
        "error_correlation": round(float(np.mean(correlations)), 4) if correlations else None,
        "correlated_clips": len(correlations),
        **({"unmatched_clips": unmatched} if unmatched else {}),
        **({"other_variant_clips": n} if (n := sum(1 for r in rows if r["index"] > 0) - len(variants)) else {}),
    }


def throughput_leg(folder: Path, text: str, k: int, extra: list) -> tuple[dict, list[dict]]:
    """Render and estimate one way; its timings and pair-frames, and the pairs it made."""
    render = render_stage(folder, text)
    job_folder = folder / "renders" / JOB_NAME
    shards = folder / f"shards-k{k}"
    estimate = estimate_stage(job_folder, shards, ["--variants", k, *extra], folder / "log.txt")
    rows = read_pairs(shards)
    pair_frames = sum(r["frames"] for r in rows)
    wall = render["wall_s"] + estimate["wall_s"]
    leg = {
        "k": k,
        "render": render | task_timings(job_folder),
        "estimate": estimate,
        "rendered_frames": sum(r["frames"] for r in rows if r["index"] == 0),
        "pairs": len(rows),
        "undetected_variants": estimate["estimated"] * k - len(rows),  # no detection in any frame: no pair
        "pair_frames": pair_frames,
        "wall_s": round(wall, 1),
        "pair_frames_per_hour": round(3600 * pair_frames / wall, 1) if wall else None,
        "wall_covers_all": render.get("wall_covers_all", False) and estimate.get("wall_covers_all", False),
        "raw_error": raw_error(rows),
    }
    return leg, rows


def main() -> int:
    from datagen.estimate.image_variants import VARIANT_KINDS
    from datagen.farm.job import job_for_preset
    from datagen.scene.render_preset import PRESETS

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--work", type=Path, default=ROOT / "build" / "bench-pairs")
    parser.add_argument("--clips", type=int, default=FULL_SIZE["clips"], help="clips in the job (default 6)")
    parser.add_argument("--frames", type=int, default=FULL_SIZE["frames"], help="frames per clip (default 16)")
    parser.add_argument("--k", type=int, help="pairs per corpus render (default: the corpus preset's job's K)")
    parser.add_argument(
        "--per-kind",
        type=int,
        default=FULL_SIZE["per_kind"],
        metavar="N",
        help="variants per kind (default 2; 0: no per-kind runs)",
    )
    parser.add_argument(
        "--corpus-preset", default=FULL_SIZE["corpus_preset"], help="the corpus render preset (default corpus)"
    )
    parser.add_argument("--kinds", default=",".join(VARIANT_KINDS), help="comma-separated variant kinds (default: all)")
    parser.add_argument("--workers", type=int, metavar="N", help="datagen estimate --workers (default: its own)")
    args = parser.parse_args()
    kinds = [k for k in args.kinds.split(",") if k]
    unknown = [k for k in kinds if k not in VARIANT_KINDS]
    if unknown:
        parser.error(f"--kinds: allowed {', '.join(VARIANT_KINDS)}; got {', '.join(unknown)}")
    if args.corpus_preset not in PRESETS:
        parser.error(
            f"--corpus-preset {args.corpus_preset!r}: no such render preset in datagen/scene/render_preset.py "
            f"(presets: {', '.join(PRESETS)}); pass one of them"
        )
    if not 1 <= args.clips <= len(KINDS) or args.frames < 3:
        parser.error(f"--clips 1 to {len(KINDS)} (the library's clips), --frames 3 or more")
    k = args.k or job_for_preset(args.corpus_preset).estimate.variants
    flags = estimate_flags()
    extra = []
    if args.workers is not None:
        if "--workers" in flags:
            extra = ["--workers", args.workers]
        else:
            print("datagen estimate has no --workers yet: its default is used", file=sys.stderr)

    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    library = work / "library"
    write_library(library)
    if not (work / "hdri_bank" / "manifest.json").is_file():
        run(["assets", "--out", work], work, ROOT, work / "log.txt")
    size = work / f"{args.clips}x{args.frames}"
    legs = {"demo": ("demo", 1), "corpus": (args.corpus_preset, k)}
    result = {
        "benchmark": "pairs_throughput",
        "clips": args.clips,
        "frames_per_clip": args.frames,
        "subjects": SUBJECTS,
        "corpus_preset": args.corpus_preset,
        "k": k,
        "estimate_workers": args.workers if extra else None,
        "legs": {},
    }
    rows_by_leg = {}
    for name, (preset, variants) in legs.items():
        folder = size / (name if name == "demo" else f"corpus-{preset}")
        text = job_text(preset, folder, library, work / "hdri_bank", args.clips, args.frames, variants)
        try:
            result["legs"][name], rows_by_leg[name] = throughput_leg(folder, text, variants, extra)
        except Exception as exc:  # reported, the rest still measured
            result["legs"][name] = {"error": f"{type(exc).__name__}: {exc}"}
        print(f"{name}: {json.dumps(result['legs'][name].get('error', 'done'))}", file=sys.stderr)
    rates = [result["legs"][n].get("pair_frames_per_hour") for n in ("demo", "corpus")]
    if all(rates):
        result["ratio_corpus_over_demo"] = round(rates[1] / rates[0], 2)
        result["goal_ratio"] = GOAL_RATIO
        result["goal_met"] = rates[1] / rates[0] >= GOAL_RATIO

    result["per_kind"] = {}
    corpus_folder = size / f"corpus-{args.corpus_preset}"
    fallback_refs = {r["task"]: r for r in rows_by_leg.get("corpus", []) if r["index"] == 0}
    missing = sorted({"--variants", "--variant-kinds", "--ops-per-variant"} - flags)
    for kind in kinds if args.per_kind > 0 else []:
        if missing:
            result["per_kind"][kind] = {"error": f"datagen estimate has no {', '.join(missing)} yet"}
            continue
        if "error" in result["legs"]["corpus"]:
            result["per_kind"][kind] = {"error": "no corpus renders"}
            continue
        shards = corpus_folder / f"kinds-n{args.per_kind}" / kind
        shards.parent.mkdir(parents=True, exist_ok=True)
        try:
            estimate = estimate_stage(
                corpus_folder / "renders" / JOB_NAME,
                shards,
                ["--variants", 1 + args.per_kind, "--variant-kinds", kind, "--ops-per-variant", 1, *extra],
                shards.parent / "log.txt",
            )
            expected = estimate["estimated"] * args.per_kind
            result["per_kind"][kind] = kind_figures(kind, read_pairs(shards), fallback_refs, expected) | {
                "estimate_wall_s": estimate["wall_s"],
                **({"error": estimate["error"]} if "error" in estimate else {}),
            }
        except Exception as exc:
            result["per_kind"][kind] = {"error": f"{type(exc).__name__}: {exc}"}
        print(f"kind {kind}: {json.dumps(result['per_kind'][kind].get('error', 'done'))}", file=sys.stderr)

    text = json.dumps(result, indent=1) + "\n"
    (work / "result.json").write_text(text)
    full = all(getattr(args, key) == value for key, value in FULL_SIZE.items()) and kinds == list(VARIANT_KINDS)
    if full and args.k is None:
        RESULT.write_text(text)
    if args.json:
        print(text)
        return 0
    print_table(result)
    return 0


def print_table(result: dict) -> None:
    fmt = lambda v, spec: "-" if v is None else format(v, spec)  # noqa: E731
    print(
        f"{result['clips']} clips x {result['frames_per_clip']} frames, {result['subjects']} bodies; "
        f"demo (K=1) against {result['corpus_preset']} (K={result['k']})"
    )
    print(
        f"{'way':<7} {'render s':>9} {'estim. s':>9} {'s/frame':>8} {'pairs':>6} {'undet':>5} {'pair-frames':>12} "
        f"{'per hour':>10} {'MPJPE':>6} {'accel':>6}"
    )
    for name, leg in result["legs"].items():
        if "error" in leg:
            print(f"{name:<7} failed: {leg['error']}")
            continue
        r, e = leg["render"], leg["estimate"]
        print(
            f"{name:<7} {r['wall_s']:9.1f} {e['wall_s']:9.1f} {fmt(r['task_render_s_per_frame'], '8.2f')} "
            f"{leg['pairs']:6d} {leg['undetected_variants']:5d} {leg['pair_frames']:12d} "
            f"{fmt(leg['pair_frames_per_hour'], '10.0f')} "
            f"{fmt(leg['raw_error']['mpjpe_mm'], '6.1f')} {fmt(leg['raw_error']['acceleration_error_mm'], '6.1f')}"
        )
        for stage in ("render", "estimate"):
            note = leg[stage].get("error") or leg[stage].get("failures") or leg[stage].get("failed")
            if note:
                print(f"        {stage}: {note}")
        if not leg["wall_covers_all"]:
            print(
                "        (some of its renders or estimates were made outside the measured runs: the rate is too high)"
            )
    if "ratio_corpus_over_demo" in result:
        print(
            f"corpus / demo pair-frames per hour: {result['ratio_corpus_over_demo']:.1f}x "
            f"(goal >= {result['goal_ratio']:g}x: {'met' if result['goal_met'] else 'not met'})"
        )
    if not result["per_kind"]:
        return
    print(
        f"\n{'kind':<13} {'pairs':>5} {'undet':>5} {'frames':>6} {'det':>5} {'MPJPE':>6} {'(unv.)':>6} "
        f"{'accel':>6} {'(unv.)':>6} {'err corr':>8} {'est. s':>7}"
    )
    for kind, row in result["per_kind"].items():
        if "variant" not in row:
            print(f"{kind:<13} failed: {row['error']}")
            continue
        v, u = row["variant"], row["unvaried"]
        print(
            f"{kind:<13} {v['clips']:5d} {row['undetected_variants']:5d} {v['pair_frames']:6d} "
            f"{fmt(v['detection_rate'], '5.2f')} "
            f"{fmt(v['mpjpe_mm'], '6.1f')} {fmt(u['mpjpe_mm'], '6.1f')} "
            f"{fmt(v['acceleration_error_mm'], '6.1f')} {fmt(u['acceleration_error_mm'], '6.1f')} "
            f"{fmt(row['error_correlation'], '8.3f')} {row['estimate_wall_s']:7.1f}"
            + (f"  ({row['error']})" if "error" in row else "")
        )


if __name__ == "__main__":
    sys.exit(main())
