"""Refine throughput against real time, and the causal stream's per-frame latency.

    .venv/bin/python benchmarks/refine.py [--json] [--presets tiny small] [--seconds 30]
    .venv/bin/python benchmarks/refine.py --shipped [--presets tiny]   # the package's refiner too

Refines one clip of ``--seconds`` at 30 fps with each preset's network (weights do not
change the cost) through ``Refiner.refine`` - windows of the preset's training length,
canonicalised, batched, cross-faded - at the default overlap (0.5) and at zero
overlap, and reports frames per second and the multiple of real time (30 fps). The
causal variant of each preset streams frames one at a time from a history of one
window and of 16 frames; its latency is the median (and 95th percentile) time per
pushed frame after the history has filled. On CUDA the same runs use the GPU.
``--shipped`` (or ``--checkpoint CKPT``) also times a trained refiner as ``trainer refine``
runs it: with foot lock (its default; the contact head's calls, two-bone IK) and without.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace

import numpy as np

REAL_TIME_FPS = 30.0
SHORT_HISTORY = 16  # a causal stream may keep less history than it was trained on: fewer tokens per frame


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--presets", nargs="+", default=["tiny", "small"])
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--stream-frames", type=int, default=60, help="frames timed after the causal history fills")
    parser.add_argument("--shipped", action="store_true", help="also time the refiner shipped in the package")
    parser.add_argument("--checkpoint", help="also time this run folder or checkpoint")
    args = parser.parse_args()
    import torch

    from datagen.shards.example import example_clip
    from trainer.config import PRESETS
    from trainer.model import RefinerNetwork
    from trainer.refine.refiner import Refiner

    device = "cuda" if torch.cuda.is_available() else "cpu"
    frames = int(args.seconds * REAL_TIME_FPS)
    clip = example_clip(0, num_frames=frames, seed=1)
    q, root = clip.noisy.rotations_quat_wxyz.astype(np.float64), clip.noisy.root_translation.astype(np.float64)
    out = {
        "benchmark": "refine",
        "device": torch.cuda.get_device_name() if device == "cuda" else "cpu",
        "threads": torch.get_num_threads(),
        "clip_frames": frames,
        "real_time_fps": REAL_TIME_FPS,
        "presets": {},
    }
    for name in args.presets:
        config = PRESETS[name]
        window = config.data.window
        refiner = Refiner(RefinerNetwork(config.model).to(device), window, REAL_TIME_FPS, causal=False)
        refiner.refine(q[: window * 2], root[: window * 2])  # warm-up
        row = {"window": window}
        for label, overlap in (("overlap_0.5", 0.5), ("overlap_0", 0.0)):
            start = time.perf_counter()
            refiner.refine(q, root, overlap=overlap)
            seconds = time.perf_counter() - start
            row[label] = {"frames_per_s": frames / seconds, "x_real_time": frames / seconds / REAL_TIME_FPS}
        causal = Refiner(
            RefinerNetwork(replace(config.model, causal=True)).to(device), window, REAL_TIME_FPS, causal=True
        )
        row["causal"] = {}
        for history in sorted({window, min(window, SHORT_HISTORY)}, reverse=True):
            stream = causal.stream(history)
            latencies = []
            for t in range(history + args.stream_frames):
                start = time.perf_counter()
                stream.push(q[t % frames], root[t % frames])
                if t >= history:
                    latencies.append(time.perf_counter() - start)
            row["causal"][f"history_{history}"] = {
                "latency_ms_median": 1e3 * float(np.median(latencies)),
                "latency_ms_p95": 1e3 * float(np.percentile(latencies, 95)),
                "x_real_time": 1.0 / float(np.median(latencies)) / REAL_TIME_FPS,
            }
        out["presets"][name] = row
        if not args.json:
            causal_text = ", ".join(
                f"{k.split('_')[1]} frames of history {v['latency_ms_median']:.1f} ms/frame median "
                f"({v['latency_ms_p95']:.1f} p95)"
                for k, v in row["causal"].items()
            )
            print(
                f"{name}: window {window}; overlap 0.5 {row['overlap_0.5']['frames_per_s']:.0f} frames/s "
                f"({row['overlap_0.5']['x_real_time']:.1f}x real time), overlap 0 {row['overlap_0']['frames_per_s']:.0f} "
                f"({row['overlap_0']['x_real_time']:.1f}x); causal: {causal_text}",
                file=sys.stderr,
            )
    trained = {"shipped": None} if args.shipped else {}
    if args.checkpoint:
        trained[args.checkpoint] = args.checkpoint
    for name, checkpoint in trained.items():
        refiner = Refiner.load(checkpoint, device)
        refiner.refine(q[: refiner.window * 2], root[: refiner.window * 2])  # warm-up
        row = {"window": refiner.window, "parameters": sum(p.numel() for p in refiner.network.parameters())}
        for label, foot_lock in (("default", True), ("no_foot_lock", False)):
            start = time.perf_counter()
            refiner.refine(q, root, foot_lock=foot_lock)
            seconds = time.perf_counter() - start
            row[label] = {"frames_per_s": frames / seconds, "x_real_time": frames / seconds / REAL_TIME_FPS}
        out.setdefault("trained", {})[name] = row
        if not args.json:
            print(
                f"{name}: {row['parameters']:,} parameters, window {row['window']}; as trainer refine runs it "
                f"{row['default']['frames_per_s']:.0f} frames/s ({row['default']['x_real_time']:.1f}x real time), "
                f"without foot lock {row['no_foot_lock']['frames_per_s']:.0f} ({row['no_foot_lock']['x_real_time']:.1f}x)",
                file=sys.stderr,
            )
    if args.json:
        print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
