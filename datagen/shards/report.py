"""The noisy-vs-clean error of paired shards: the "raw estimator" row of every comparison.

Per estimator (a real one and its simulation are told apart by name) and per category:
root-aligned MPJPE (mm), PA-MPJPE (mm), acceleration error (mm/frame^2) and foot skating
(mm/frame, contacts from the clean motion), frame-weighted over clips, each clip's from
:func:`datagen.metrics.clip_metrics`: both streams posed on the subject's own body, as
``trainer eval`` poses them, so its raw row is this report's (the report says so in its
``posed_on`` field and last line). With more than one estimator, their error statistics
(per-joint rotation error mean and spread, and its autocorrelation at lags 1-5) are set
side by side. Clips estimated on image-space variants are also summarised per variant kind
(``variants``: ``none`` for the unvaried estimates; a clip whose variant combines several
kinds counts under each).
"""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from datagen.metrics import POSED_ON, clip_metrics

MIN_COMPARED_ERROR_DEG = 1.0
METRICS = ("mpjpe_mm", "pa_mpjpe_mm", "acceleration_error_mm", "foot_skating_mm_per_frame")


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


def pairs_report(paths: list) -> dict:
    """{"estimators": {name: {"categories": {category: metrics + clips + frames}, "all": ...,
    "variants": {kind: ...}}}, "posed_on", "stream_clips_skipped", "comparison"}."""
    from datagen.shards.pair_errors import error_statistics
    from datagen.shards.reader import ShardReader

    rows: dict[str, list[tuple[str, int, dict, tuple[str, ...]]]] = defaultdict(list)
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
                rows[clip.estimator_name].append((clip.category, clip.num_frames, metrics, variant_kinds(clip)))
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

    estimators = {}
    for name, entries in sorted(rows.items()):
        by_category = defaultdict(list)
        for entry in entries:
            by_category[entry[0]].append(entry)
        by_kind = defaultdict(list)
        for entry in entries:
            for kind in entry[3]:
                by_kind[kind].append(entry)
        estimators[name] = {
            "categories": {c: summarise(e) for c, e in sorted(by_category.items())},
            "all": summarise(entries),
            "variants": {k: summarise(e) for k, e in sorted(by_kind.items())},
            "statistics": error_statistics(clips_by_estimator[name]),
        }
    report = {"estimators": estimators, "posed_on": POSED_ON, "stream_clips_skipped": streams}
    if len(estimators) > 1:
        names = list(estimators)
        real = next((n for n in names if not n.startswith("simulated:")), names[0])
        report["comparison"] = {
            other: compare_statistics(estimators[real]["statistics"], estimators[other]["statistics"])
            | {"reference": real}
            for other in names
            if other != real
        }
    return report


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


def format_report(report: dict) -> str:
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
    lines.append(
        "(mm; acceleration error mm/frame^2; foot skating mm/frame over the clean motion's contacts; "
        f"posed on: {report['posed_on']})"
    )
    return "\n".join(lines)
