"""``trainer ablate``: each loss term's contribution, by retraining without it.

The full five-term loss and then each term at weight 0, in turn: same preset, config,
seed, split and number of steps; each run's last validation row (refined and raw
MPJPE, every loss term measured on validation) goes into one table.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

from trainer.config import TrainConfig
from trainer.train.losses import TERMS


def run_ablation(shards: list, out: str | Path, config: TrainConfig, steps: int, on_run=None) -> dict:
    from trainer.train.fit import fit

    out = Path(out)
    settings = [("full", config)] + [
        (f"no_{term}", replace(config, loss=replace(config.loss, **{term: 0.0}))) for term in TERMS
    ]
    rows = []
    for name, cfg in settings:
        if on_run:
            on_run(name)
        cfg = replace(cfg, optim=replace(cfg.optim, val_every=steps, checkpoint_every=steps))
        run = out / name
        summary = fit(shards, run, cfg, max_steps=steps, resume=(run / "checkpoints" / "latest").is_file())
        lines = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines() if x.strip()]
        val = [r for r in lines if r.get("split") == "val"]
        if not val:
            raise ValueError(f"{run}: no validation row: the split gave no validation clips ([data] split)")
        rows.append(
            {"run": name, "steps": summary["steps"], **{k: v for k, v in val[-1].items() if k not in ("split", "step")}}
        )
    full = rows[0]
    for row in rows:
        row["mpjpe_change_mm"] = row["mpjpe_mm"] - full["mpjpe_mm"]
        row["acceleration_change"] = row["acceleration"] - full["acceleration"]
    table = {"steps": steps, "preset": config.preset, "runs": rows}
    from datagen.atomic_file import write_text_atomic

    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "ablation.json", json.dumps(table, indent=1) + "\n")
    return table
