"""The noisy-vs-clean error of paired shards: the "raw estimator" row of every comparison.

Per estimator (a real one and its simulation are told apart by name) and per category:
root-aligned MPJPE (mm), PA-MPJPE (mm), acceleration error (mm/frame^2) and foot skating
(mm/frame, contacts from the clean motion), frame-weighted over clips, each clip's from
:func:`datagen.metrics.clip_metrics`: both streams posed on the subject's own body, as
``trainer eval`` poses them, so its raw row is this report's (the report says so in its
``posed_on`` field and last line). With more than one estimator, their error statistics
(per-joint rotation error mean and spread, and its autocorrelation at lags 1-5) are set
side by side, and per category (and over all clips) each simulated estimator's four metrics
are divided by the real one's: a category is *faithful* when every ratio is within
:data:`SIMULATOR_TOLERANCE` of 1 (``comparison[<simulated>]["categories"]``, ``"all"`` and
``"faithful_categories"``). The simulator is used only for faithful categories (``datagen
simulate --faithful-only``), so compare real shards with ``datagen simulate --like`` shards:
the same clips, the simulated error drawn on their clean motion. Clips estimated on
image-space variants are also summarised per variant kind (``variants``: ``none`` for the
unvaried estimates; a clip whose variant combines several kinds counts under each).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from datagen.metrics import POSED_ON, clip_metrics

MIN_COMPARED_ERROR_DEG = 1.0
METRICS = ("mpjpe_mm", "pa_mpjpe_mm", "acceleration_error_mm", "foot_skating_mm_per_frame")
# A simulated estimator is faithful in a category when each of METRICS there is within this
# fraction of the real estimator's (|simulated / real - 1| <= tolerance).
SIMULATOR_TOLERANCE = 0.10
SIMULATED_PREFIX = "simulated:"
LIKE_SUFFIX = ":sim"  # the id of a real clip's simulated pair (``datagen simulate --like``): <real id>:sim


def raw_clip_metrics(clip, fps: float) -> dict:
    """:data:`METRICS` of a paired shard clip's noisy stream against its clean motion."""
    return clip_metrics(
        clip.noisy.rotations_quat_wxyz,
        clip.noisy.root_translation,
        clip.clean.rotations_quat_wxyz,
        clip.clean.root_translation,
        clip.rest_offsets,
        fps,
        METRICS,
    )


def variant_kinds(clip) -> tuple[str, ...]:
    """The image-space variant kinds a clip's estimate ran on; ("none",) for the frames as rendered."""
    kinds = tuple(op["kind"] for op in (clip.variant or {}).get("ops", []))
    return kinds or ("none",)


def pairs_report(paths: list, tolerance: float = SIMULATOR_TOLERANCE) -> dict:
    """The raw error of the paired clips in shard files ``paths``.

    Returns {"estimators": {name: {"categories": {category: metrics + clips + frames}, "all": ...,
    "variants": {kind: ...}, "statistics": ...}}, "posed_on", "stream_clips_skipped"} and, with
    more than one estimator, "comparison": {other: the error statistics compared
    (:func:`compare_statistics`) + "reference" (the real estimator) + the per-category metric
    ratios (:func:`compare_categories`, at ``tolerance``) + "matched_clips"}. Where ``other``'s
    clips are simulated pairs of real ones (ids ``<real id>:sim``, ``datagen simulate --like``),
    the ratios compare them with those real clips only (``matched_clips`` of them; 0: with all).
    """
    from datagen.shards.pair_errors import error_statistics
    from datagen.shards.reader import ShardReader

    if not (isinstance(tolerance, (int, float)) and np.isfinite(tolerance) and tolerance >= 0):
        raise ValueError(f"tolerance {tolerance!r}: expected a fraction >= 0 (0.10: within 10%)")
    # per estimator: (category, frames, metrics, variant kinds, clip id) of each paired clip
    rows: dict[str, list[tuple[str, int, dict, tuple[str, ...], str]]] = defaultdict(list)
    clips_by_estimator: dict[str, list] = defaultdict(list)
    streams = 0
    for path in paths:
        with ShardReader(path) as reader:
            fps = reader.header.fps
            for clip in reader:
                if clip.clean is None:
                    streams += 1
                    continue
                metrics = raw_clip_metrics(clip, fps)
                rows[clip.estimator_name].append(
                    (clip.category, clip.num_frames, metrics, variant_kinds(clip), clip.clip_id)
                )
                clips_by_estimator[clip.estimator_name].append(clip)
    if not rows:
        raise ValueError(
            f"no paired clips in {len(paths)} shard(s)" + (f" ({streams} stream clips)" if streams else "")
        )

    def summarise(entries):
        frames = np.array([e[1] for e in entries], float)
        out = {"clips": len(entries), "frames": int(frames.sum())}
        for m in METRICS:
            values = np.array([e[2][m] for e in entries])
            ok = np.isfinite(values)
            out[m] = float(np.average(values[ok], weights=frames[ok])) if ok.any() else None
        return out

    def per_category(entries):
        by_category = defaultdict(list)
        for entry in entries:
            by_category[entry[0]].append(entry)
        return {c: summarise(e) for c, e in sorted(by_category.items())}

    estimators = {}
    for name, entries in sorted(rows.items()):
        by_kind = defaultdict(list)
        for entry in entries:
            for kind in entry[3]:
                by_kind[kind].append(entry)
        estimators[name] = {
            "categories": per_category(entries),
            "all": summarise(entries),
            "variants": {k: summarise(e) for k, e in sorted(by_kind.items())},
            "statistics": error_statistics(clips_by_estimator[name]),
        }
    report = {"estimators": estimators, "posed_on": POSED_ON, "stream_clips_skipped": streams}
    if len(estimators) > 1:
        names = list(estimators)
        real = next((n for n in names if not n.startswith(SIMULATED_PREFIX)), names[0])
        report["comparison"] = {}
        for other in names:
            if other == real:
                continue
            # Simulated like the real clips (``<real id>:sim``): the real side is the clips simulated
            # (one at a frame rate the noise model was not fitted at has no simulated pair).
            like = {e[4].removesuffix(LIKE_SUFFIX) for e in rows[other] if e[4].endswith(LIKE_SUFFIX)}
            matched = [e for e in rows[real] if e[4] in like]
            reference = (
                {"categories": per_category(matched), "all": summarise(matched)} if matched else estimators[real]
            )
            report["comparison"][other] = (
                compare_statistics(estimators[real]["statistics"], estimators[other]["statistics"])
                | {"reference": real, "matched_clips": len(matched)}
                | compare_categories(reference, estimators[other], tolerance)
            )
    return report


def metric_ratios(reference: dict, other: dict, tolerance: float = SIMULATOR_TOLERANCE) -> dict:
    """One category's :data:`METRICS` of ``other`` over ``reference`` (summaries as in
    ``estimators[name]["categories"][category]``, either may be None when an estimator has
    no clip there).

    Returns {"ratios": {metric: other / reference, or None where either is None or the
    reference is 0}, "clips", "reference_clips", "faithful"}: faithful when MPJPE has a ratio
    and every ratio there is within ``tolerance`` of 1 (a metric without one is skipped: a
    clip set without foot contacts has no foot skating).
    """
    ratios = {}
    for m in METRICS:
        ref = None if reference is None else reference.get(m)
        oth = None if other is None else other.get(m)
        ratios[m] = None if ref is None or oth is None or not ref > 0 else float(oth / ref)
    # the slack keeps a ratio of exactly 1 +- tolerance (110 mm over 100 mm) inside despite rounding
    within = [abs(r - 1.0) <= tolerance + 1e-12 for r in ratios.values() if r is not None]
    return {
        "ratios": ratios,
        "clips": 0 if other is None else other["clips"],
        "reference_clips": 0 if reference is None else reference["clips"],
        "faithful": ratios["mpjpe_mm"] is not None and all(within),
    }


def compare_categories(reference: dict, other: dict, tolerance: float = SIMULATOR_TOLERANCE) -> dict:
    """Per category (every category either estimator has) and over all clips, ``other``'s
    metrics over ``reference``'s (:func:`metric_ratios`): {"tolerance", "categories":
    {category: ...}, "all": ..., "faithful_categories": [category, ...]}.

    Meaningful when both estimated the same clips (``datagen simulate --like``): then a ratio
    is the simulator's error over the real one's on the same motion, bodies and lengths.
    """
    categories = sorted(set(reference["categories"]) | set(other["categories"]))
    per_category = {
        c: metric_ratios(reference["categories"].get(c), other["categories"].get(c), tolerance) for c in categories
    }
    return {
        "tolerance": float(tolerance),
        "categories": per_category,
        "all": metric_ratios(reference["all"], other["all"], tolerance),
        "faithful_categories": [c for c, row in per_category.items() if row["faithful"]],
    }


def compare_statistics(reference: dict, other: dict) -> dict:
    """Per-joint mean and spread ratios (other / reference) and autocorrelation differences."""
    ref_mean, oth_mean = np.array(reference["mean_deg"]), np.array(other["mean_deg"])
    ref_spread, oth_spread = np.array(reference["spread_deg"]), np.array(other["spread_deg"])
    # Joints the fit leaves at rest (collars, feet, hands) have next to no error: no ratio for them.
    measured = ref_mean >= MIN_COMPARED_ERROR_DEG
    mean_ratio = np.where(measured, oth_mean / np.maximum(ref_mean, 1e-9), np.nan)
    spread_ratio = np.where(measured, oth_spread / np.maximum(ref_spread, 1e-9), np.nan)
    worst = lambda r: float(r[np.nanargmax(np.abs(np.log(r)))]) if measured.any() else None  # noqa: E731
    acf_diff = np.array(other["autocorrelation"]) - np.array(reference["autocorrelation"])
    return {
        "mean_ratio": [None if np.isnan(v) else float(v) for v in mean_ratio],
        "spread_ratio": [None if np.isnan(v) else float(v) for v in spread_ratio],
        "worst_mean_ratio": worst(mean_ratio),
        "worst_spread_ratio": worst(spread_ratio),
        "joints_compared": int(measured.sum()),
        "autocorrelation_difference": acf_diff.tolist(),
        "worst_autocorrelation_difference": float(np.abs(acf_diff).max()),
    }


def format_faithfulness(name: str, comparison: dict) -> list[str]:
    """The per-category lines of one simulated estimator's comparison: each metric's ratio
    (simulated / real) and whether the category is faithful."""
    tolerance = comparison["tolerance"]
    lines = [f"  {name} / {comparison['reference']} per category (faithful: every ratio within {100 * tolerance:g}%):"]
    fmt = lambda v: "  n/a" if v is None else f"{v:5.2f}"  # noqa: E731
    for category, row in [*comparison["categories"].items(), ("all", comparison["all"])]:
        r = row["ratios"]
        lines.append(
            f"    {category:<12} clips {row['clips']:>4}/{row['reference_clips']:<4} MPJPE {fmt(r['mpjpe_mm'])}  "
            f"PA-MPJPE {fmt(r['pa_mpjpe_mm'])}  accel {fmt(r['acceleration_error_mm'])}  "
            f"skating {fmt(r['foot_skating_mm_per_frame'])}  {'faithful' if row['faithful'] else 'not faithful'}"
        )
    faithful = comparison["faithful_categories"]
    lines.append(f"    faithful categories: {', '.join(faithful) if faithful else 'none'}")
    return lines


def format_report(report: dict) -> str:
    """The report as text: a table per estimator, then each comparison with its per-category lines."""
    lines = []
    for name, est in report["estimators"].items():
        lines.append(f"{name}: {est['all']['clips']} clips, {est['all']['frames']} frames")
        lines.append(f"  {'category':<12} {'clips':>5} {'MPJPE':>7} {'PA-MPJPE':>9} {'accel':>7} {'skating':>8}")
        fmt = lambda v: "   n/a" if v is None else f"{v:7.1f}"  # noqa: E731
        for category, row in [*est["categories"].items(), ("all", est["all"])]:
            lines.append(
                f"  {category:<12} {row['clips']:>5} {fmt(row['mpjpe_mm'])} {fmt(row['pa_mpjpe_mm']):>9} "
                f"{fmt(row['acceleration_error_mm'])} {fmt(row['foot_skating_mm_per_frame']):>8}"
            )
        if set(est.get("variants", {})) - {"none"}:
            lines.append(
                f"  {'variant kind':<12} {'clips':>5} {'MPJPE':>7} {'PA-MPJPE':>9} {'accel':>7} {'skating':>8}"
            )
            for kind, row in est["variants"].items():
                lines.append(
                    f"  {kind:<12} {row['clips']:>5} {fmt(row['mpjpe_mm'])} {fmt(row['pa_mpjpe_mm']):>9} "
                    f"{fmt(row['acceleration_error_mm'])} {fmt(row['foot_skating_mm_per_frame']):>8}"
                )
        stats = est["statistics"]
        lines.append(
            f"  rotation error: mean {np.mean(stats['mean_deg']):.1f} deg over joints, spread "
            f"{np.mean(stats['spread_deg']):.1f} deg; autocorrelation lags 1-5 "
            + " ".join(f"{a:.2f}" for a in stats["autocorrelation"])
        )
    for other, cmp in report.get("comparison", {}).items():
        lines.append(
            f"{other} vs {cmp['reference']}: over {cmp['joints_compared']} joints, per-joint error mean ratio "
            f"worst {cmp['worst_mean_ratio']:.2f}, spread ratio worst {cmp['worst_spread_ratio']:.2f}, "
            f"autocorrelation (lags 1-5) differs by at "
            f"most {cmp['worst_autocorrelation_difference']:.2f}"
        )
        if "categories" in cmp:
            lines += format_faithfulness(other, cmp)
    lines.append(
        "(mm; acceleration error mm/frame^2; foot skating mm/frame over the clean motion's contacts; "
        f"posed on: {report['posed_on']})"
    )
    return "\n".join(lines)
