"""Training throughput of each preset on this machine, and parameter counts.

    .venv/bin/python benchmarks/training.py [--json] [--steps 3] [--presets tiny small]
    .venv/bin/python benchmarks/training.py --configs configs/model.toml other.toml [--rounds 3]

Times full training steps (forward, the five-term loss with FK, backward, clipping,
AdamW) on windows from the trainer's dataset over analytic example shards, after one
warm-up step; bf16 autocast on CUDA, fp32 on CPU. ``tiny`` runs at its own recipe
(batch 8 x 16 frames) and at the seed's shape (batch 32 x 96 frames); ``small`` and
``scaled`` at 4 x 96 frames on CPU (a 32 x 96 step takes minutes there) and 32 x 96 on
a GPU. Samples are windows. ``--configs`` times candidate recipes (TOML files, each at its
own batch x window, contact head included) instead, in interleaved rounds so a noisy
machine slows every candidate alike; the median step is reported.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--presets", nargs="+", default=["tiny", "small"])
    parser.add_argument("--configs", nargs="+", type=Path, help="recipe TOML files to time instead of the presets")
    parser.add_argument("--rounds", type=int, default=3, help="interleaved rounds of --steps steps (--configs)")
    args = parser.parse_args()
    import torch

    from datagen.shards.example import example_clip
    from datagen.shards.writer import ShardWriter
    from trainer.config import PRESETS
    from trainer.model import RefinerNetwork, parameter_count
    from trainer.train.dataset import load_shards

    path = Path(tempfile.mkdtemp(prefix="train-bench-")) / "shard.h5"
    with ShardWriter(path, fps=30.0) as writer:
        for i in range(16):
            writer.add_clip(example_clip(i, num_frames=200, seed=3))
    data = load_shards([path])
    cuda = torch.cuda.is_available()
    device = torch.device("cuda" if cuda else "cpu")
    shapes = {
        "tiny": [(8, 16), (32, 96)],
        "small": [(32, 96)] if cuda else [(4, 96)],
        "scaled": [(32, 96)] if cuda else [(4, 96)],
    }
    if args.configs:
        return time_recipes(args, data)
    out = {
        "benchmark": "training",
        "device": torch.cuda.get_device_name() if cuda else "cpu",
        "threads": torch.get_num_threads(),
        "presets": {},
    }
    for name in args.presets:
        config = PRESETS[name]
        model = RefinerNetwork(config.model).to(device)
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.01)
        rows = []
        for batch_size, window in shapes[name]:
            batch = example_batch(data, window, batch_size, device)
            autocast = torch.autocast("cuda", dtype=torch.bfloat16) if cuda else torch.autocast("cpu", enabled=False)

            def step():
                train_step(model, optimizer, batch, config.loss, data.parents, autocast)
                if cuda:
                    torch.cuda.synchronize()

            step()
            start = time.perf_counter()
            for _ in range(args.steps):
                step()
            seconds = (time.perf_counter() - start) / args.steps
            rows.append(
                {
                    "batch": batch_size,
                    "window": window,
                    "step_s": round(seconds, 3),
                    "samples_per_s": round(batch_size / seconds, 2),
                    "frames_per_s": round(batch_size * window / seconds, 1),
                }
            )
        out["presets"][name] = {"parameters": parameter_count(model), "steps": rows}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for name, p in out["presets"].items():
        for r in p["steps"]:
            print(
                f"{name:<7} {p['parameters']:>10,} params  batch {r['batch']:>2} x {r['window']} frames: "
                f"{r['step_s']:.2f} s/step, {r['samples_per_s']:.1f} samples/s ({out['device']}, {out['threads']} threads)"
            )
    return 0


def example_batch(data, window: int, batch_size: int, device="cpu") -> dict:
    """``batch_size`` training windows of ``window`` frames from ``data`` (cycled), stacked on ``device``."""
    import torch

    from trainer.train.dataset import WindowDataset

    dataset = WindowDataset(data, [c.clip_id for c in data.clips], window, window // 2, mirror_probability=0.5)
    return {k: torch.stack([dataset[i % len(dataset)][k] for i in range(batch_size)]).to(device) for k in dataset[0]}


def train_step(model, optimizer, batch: dict, loss_weights, parents, autocast, with_contacts: bool = False) -> None:
    """One full training step: forward (the contact head's logits and term too with ``with_contacts``),
    the loss with FK, backward, clipping at 1.0, AdamW."""
    import torch

    from trainer.train.losses import refiner_loss

    with autocast:
        out = model(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"], with_contacts)
    loss, _ = refiner_loss(*out[:2], batch, loss_weights, parents, *out[2:])
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    torch.nn.utils.clip_grad_norm_(model.parameters(), 1.0)
    optimizer.step()


def time_recipes(args, data) -> int:
    """Median seconds per full training step of each recipe file, timed in interleaved rounds."""
    import statistics

    import torch

    from trainer.config import load_config
    from trainer.model import RefinerNetwork, parameter_count

    no_autocast = torch.autocast("cpu", enabled=False)
    candidates = []
    for path in args.configs:
        config = load_config(path=path)
        model = RefinerNetwork(config.model)
        optimizer = torch.optim.AdamW(model.parameters(), lr=1e-4, weight_decay=0.01)
        batch = example_batch(data, config.data.window, config.optim.batch_size)
        candidates.append((path, config, model, optimizer, batch, []))

    def step(config, model, optimizer, batch):
        train_step(model, optimizer, batch, config.loss, data.parents, no_autocast, with_contacts=True)

    for _, config, model, optimizer, batch, _ in candidates:
        step(config, model, optimizer, batch)  # warm-up
    for _ in range(args.rounds):
        for _, config, model, optimizer, batch, times in candidates:
            start = time.perf_counter()
            for _ in range(args.steps):
                step(config, model, optimizer, batch)
            times.append((time.perf_counter() - start) / args.steps)
    rows = []
    for path, config, model, _, batch, times in candidates:
        seconds = statistics.median(times)
        batch_size, window = batch["noisy_rot6d"].shape[:2]
        rows.append(
            {
                "config": str(path),
                "parameters": parameter_count(model),
                "attention": config.model.attention,
                "batch": batch_size,
                "window": window,
                "step_s": round(seconds, 3),
                "steps_per_hour": int(3600 / seconds),
                "frames_per_s": round(batch_size * window / seconds, 1),
            }
        )
    out = {"benchmark": "training-recipes", "device": "cpu", "threads": torch.get_num_threads(), "recipes": rows}
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for r in rows:
        print(
            f"{r['config']:<32} {r['parameters']:>9,} params  {r['attention']:<10} batch {r['batch']} x {r['window']}: "
            f"{r['step_s']:.2f} s/step, {r['steps_per_hour']:,} steps/h ({out['threads']} threads)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
