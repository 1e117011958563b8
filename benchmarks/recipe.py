"""Learning-rate and loss-weight sweep: short training runs, validation error against the raw input.

    .venv/bin/python benchmarks/recipe.py [--json] [--shards DIR ...] [--preset tiny] [--steps 300]
        [--lrs 1e-4 3e-4 1e-3 3e-3] [--acceleration-weights 1.0 0.25]

Each run trains ``--preset`` for ``--steps`` steps with one setting changed and reports
the last validation row of its ``metrics.jsonl``: refined and raw root-aligned MPJPE (mm)
and each loss term. Defaults use the estimate benchmark's shards (real renders and their
simulation, ``benchmarks/estimate.py``). On a CPU this sizes the recipe for ``tiny``
only; ``small`` wants the same sweep on a GPU.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--shards",
        nargs="+",
        default=[str(ROOT / "build/bench-estimate/shards"), str(ROOT / "build/bench-estimate/sim")],
    )
    parser.add_argument("--preset", default="tiny")
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--lrs", type=float, nargs="+", default=[1e-4, 3e-4, 1e-3, 3e-3])
    parser.add_argument("--acceleration-weights", type=float, nargs="+", default=[1.0, 0.25])
    args = parser.parse_args()
    from trainer.config import PRESETS
    from trainer.train.fit import fit

    base = PRESETS[args.preset]
    base = replace(base, optim=replace(base.optim, val_every=args.steps, checkpoint_every=args.steps, log_every=50))
    runs = [("lr", lr, replace(base, optim=replace(base.optim, learning_rate=lr))) for lr in args.lrs]
    best_lr = None
    results = []
    work = Path(tempfile.mkdtemp(prefix="recipe-"))
    for kind, value, config in runs:
        summary = fit(args.shards, work / f"{kind}-{value:g}", config, max_steps=args.steps)
        rows = [json.loads(x) for x in (work / f"{kind}-{value:g}" / "metrics.jsonl").read_text().splitlines()]
        val = [r for r in rows if r.get("split") == "val"][-1]
        results.append(
            {
                "setting": kind,
                "value": value,
                **{k: val[k] for k in val if k not in ("split", "step")},
                "samples_per_s": summary["samples_per_s"],
            }
        )
    best_lr = min((r for r in results if r["setting"] == "lr"), key=lambda r: r["mpjpe_mm"])["value"]
    for weight in args.acceleration_weights:
        config = replace(
            base, optim=replace(base.optim, learning_rate=best_lr), loss=replace(base.loss, acceleration=weight)
        )
        fit(args.shards, work / f"acc-{weight:g}", config, max_steps=args.steps)
        rows = [json.loads(x) for x in (work / f"acc-{weight:g}" / "metrics.jsonl").read_text().splitlines()]
        val = [r for r in rows if r.get("split") == "val"][-1]
        results.append(
            {
                "setting": "acceleration_weight",
                "value": weight,
                "learning_rate": best_lr,
                **{k: val[k] for k in val if k not in ("split", "step")},
            }
        )
    out = {
        "benchmark": "recipe",
        "preset": args.preset,
        "steps": args.steps,
        "shards": args.shards,
        "best_learning_rate": best_lr,
        "runs": results,
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for r in results:
        print(
            f"{r['setting']:<20} {r['value']:<8g} val MPJPE {r['mpjpe_mm']:6.1f} mm (raw {r['raw_mpjpe_mm']:6.1f}); "
            f"acceleration term {r['acceleration']:.5f}, position {r['position']:.4f}"
        )
    print(f"best learning rate for {args.preset} after {args.steps} steps: {best_lr:g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
