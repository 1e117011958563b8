"""Loader throughput: the trainer's in-memory window dataset against lazy per-window h5py
reads and an in-memory numpy ceiling, in the same run.

    .venv/bin/python benchmarks/loader.py [--json] [--clips 64] [--frames 300] [--window 96]

Writes analytic example shards (``datagen shards example`` clips), then times, per
96-frame window: (1) ``WindowDataset`` over shards loaded into memory (canonicalise,
mirror half the windows, 6D, tensors), (2) the same work with each window's arrays read
from the HDF5 file on demand (what lazy per-worker handles would do), (3) the ceiling:
slicing pre-made float32 arrays into tensors.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def rate(fn, n: int, repeats: int = 3) -> float:
    best = 0.0
    for _ in range(repeats):
        start = time.perf_counter()
        for i in range(n):
            fn(i)
        best = max(best, n / (time.perf_counter() - start))
    return best


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--clips", type=int, default=64)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--window", type=int, default=96)
    args = parser.parse_args()
    import h5py
    import torch

    from datagen.rotations import quat_wxyz_to_rot6d
    from datagen.shards.example import example_clip
    from datagen.shards.writer import ShardWriter
    from trainer.train.dataset import ClipArrays, LoadedShards, WindowDataset, load_shards

    work = Path(tempfile.mkdtemp(prefix="loader-bench-"))
    path = work / "shard.h5"
    with ShardWriter(path, fps=30.0) as writer:
        for i in range(args.clips):
            writer.add_clip(example_clip(i, num_frames=args.frames, seed=2))
    start = time.perf_counter()
    data = load_shards([path])
    load_s = time.perf_counter() - start
    ids = [c.clip_id for c in data.clips]
    memory = WindowDataset(data, ids, args.window, args.window // 2, mirror_probability=0.5)
    n = min(len(memory), 400)

    # Lazy: every window's arrays come from the file when asked for.
    handle = h5py.File(path, "r")

    def lazy(i: int):
        k, s = memory.index[i]
        c = memory.clips[k]
        g = handle["clips"][c.clip_id]
        w = slice(s, s + args.window)
        read = lambda name: g[name][w].astype(np.float64)  # noqa: E731
        clip = ClipArrays(
            c.clip_id,
            c.subject_id,
            c.performer_id,
            c.category,
            read("noisy/rotations_quat_wxyz"),
            read("noisy/root_translation"),
            g["noisy/confidence"][w],
            read("clean/rotations_quat_wxyz"),
            read("clean/root_translation"),
            c.rest_offsets,
            c.canonical_offsets,
        )
        one = WindowDataset(
            LoadedShards([clip], data.fps, data.skeleton, data.parents, data.mirror_indices),
            [c.clip_id],
            args.window,
            args.window,
            mirror_probability=0.5,
        )
        return one[0]

    # Ceiling: pre-made arrays, sliced.
    made = [
        (
            quat_wxyz_to_rot6d(c.noisy_q).astype(np.float32),
            c.noisy_root.astype(np.float32),
            c.confidence,
            quat_wxyz_to_rot6d(c.clean_q).astype(np.float32),
            c.clean_root.astype(np.float32),
        )
        for c in memory.clips
    ]

    def ceiling(i: int):
        k, s = memory.index[i]
        return [torch.from_numpy(np.ascontiguousarray(a[s : s + args.window])) for a in made[k]]

    out = {
        "benchmark": "loader",
        "clips": args.clips,
        "frames_per_clip": args.frames,
        "window": args.window,
        "windows": len(memory),
        "load_into_memory_s": round(load_s, 3),
        "in_memory_windows_per_s": rate(memory.__getitem__, n),
        "lazy_h5py_windows_per_s": rate(lazy, n),
        "numpy_ceiling_windows_per_s": rate(ceiling, n),
    }
    handle.close()
    out["in_memory_vs_ceiling"] = out["in_memory_windows_per_s"] / out["numpy_ceiling_windows_per_s"]
    out["lazy_vs_in_memory"] = out["lazy_h5py_windows_per_s"] / out["in_memory_windows_per_s"]
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"{out['windows']} windows of {args.window} frames from {args.clips} clips (loaded in {load_s:.2f} s): "
            f"in memory {out['in_memory_windows_per_s']:.0f}/s, lazy h5py {out['lazy_h5py_windows_per_s']:.0f}/s "
            f"({out['lazy_vs_in_memory']:.2f}x), numpy ceiling {out['numpy_ceiling_windows_per_s']:.0f}/s "
            f"(in memory is {out['in_memory_vs_ceiling']:.2f}x of it)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
