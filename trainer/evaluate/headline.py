"""An eval report's headline: raw against refined on the few metrics that matter, with the best
baseline on each (what ``trainer headline`` prints)."""

from __future__ import annotations

import json
from pathlib import Path

HEADLINE_METRICS = (
    ("mpjpe_mm", "MPJPE", "mm"),
    ("acceleration_error_mm", "acceleration error", "mm/frame^2"),
    ("foot_skating_mm_per_frame", "foot skating", "mm/frame"),
)


def headline(result: dict) -> dict:
    """Raw, refined (what ``trainer refine`` gives by default: with foot lock where the model has a
    contact head), their ratio and the best baseline, for each headline metric over all clips."""
    from trainer.evaluate.evaluation import REFINER_METHODS

    table = {m: result["metrics"][m]["all"] for m in result["methods"]}
    refined = result.get("refine_default", "refiner")
    baselines = [m for m in table if m != "raw" and m not in REFINER_METHODS]
    rows = {}
    for key, _, _ in HEADLINE_METRICS:
        best = min(baselines, key=lambda m: table[m][key]) if baselines else None
        rows[key] = {
            "raw": table["raw"][key],
            "refiner": table[refined][key],
            "ratio": table[refined][key] / max(table["raw"][key], 1e-12),
            "best_baseline": best,
            "best_baseline_value": table[best][key] if best else None,
        }
    first = next(iter(table.values()))
    return {
        "split": result["split"],
        "clips": first["clips"],
        "frames": first["frames"],
        "step": result["step"],
        # an ensemble's runs' steps (metrics.json's members); None for one run, or a report from before they were kept
        "member_steps": None if not result.get("members") else [int(m["step"]) for m in result["members"]],
        "refined": refined,
        "metrics": rows,
    }


def refiner_words(summary: dict) -> str:
    """How the headline names the refiner: "refiner at step N", or "refiner: an ensemble of K runs (steps ...)"."""
    steps = summary.get("member_steps")
    if not steps:
        return f"refiner at step {summary['step']}"
    return f"refiner: an ensemble of {len(steps)} runs (steps {', '.join(map(str, steps))})"


def read_headline(report_dir: Path) -> dict:
    """The headline of ``report_dir/metrics.json``; a clear error when it is missing or not an eval's."""
    path = report_dir / "metrics.json"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no metrics.json (run `trainer eval RUN --out {report_dir}` first)")
    try:
        return headline(json.loads(path.read_text()))
    except (json.JSONDecodeError, KeyError, TypeError, StopIteration) as exc:
        raise ValueError(f"{path}: not a `trainer eval` metrics.json ({exc!r})") from None
