"""Shard write and full-read throughput (frames/s) and bytes per frame, per compression.

Writes the same clips (analytic walk-like clean motion plus jittered noisy stream and
confidence: the arrays every real shard holds) with lzf, gzip and no compression, then
reads every clip back through ShardReader (which also checks each clip) and through
raw h5py. Each figure is the median of --repeats runs; ratios are against the
uncompressed baseline measured in the same run. Reads come from the page cache, so they
measure decoding, not the disk.

    .venv/bin/python benchmarks/shard_io.py [--clips 48] [--frames 600] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path

import h5py

from datagen.shards import ShardReader, ShardWriter
from datagen.shards.example import example_clip

COMPRESSIONS = ("none", "lzf", "gzip")


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def _read_raw(path: Path) -> None:
    def read(name, node):
        if isinstance(node, h5py.Dataset):
            node[()]
        # returning None keeps visititems going

    with h5py.File(path, "r") as f:
        f.visititems(read)


def measure(clips, repeats: int, workdir: Path) -> dict:
    frames = sum(c.num_frames for c in clips)
    results = {}
    for compression in COMPRESSIONS:
        path = workdir / f"bench-{compression}.h5"

        def write():
            with ShardWriter(path, fps=30.0, job={"benchmark": "shard_io"}, compression=compression) as w:
                for clip in clips:
                    w.add_clip(clip)

        def read_checked():
            with ShardReader(path) as shard:
                for _ in shard:
                    pass

        write_s = statistics.median(_timed(write) for _ in range(repeats))
        read_s = statistics.median(_timed(read_checked) for _ in range(repeats))
        raw_s = statistics.median(_timed(lambda: _read_raw(path)) for _ in range(repeats))
        size = path.stat().st_size
        results[compression] = {
            "write_frames_per_s": frames / write_s,
            "read_frames_per_s": frames / read_s,
            "raw_read_frames_per_s": frames / raw_s,
            "bytes_per_frame": size / frames,
            "file_bytes": size,
        }
    base = results["none"]
    for r in results.values():
        r["write_speed_vs_none"] = r["write_frames_per_s"] / base["write_frames_per_s"]
        r["read_speed_vs_none"] = r["read_frames_per_s"] / base["read_frames_per_s"]
        r["size_vs_none"] = r["bytes_per_frame"] / base["bytes_per_frame"]
    return {"frames": frames, "clips": len(clips), "repeats": repeats, "by_compression": results}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--clips", type=int, default=48, help="clips per shard (default 48)")
    parser.add_argument("--frames", type=int, default=600, help="frames per clip (default 600)")
    parser.add_argument("--repeats", type=int, default=3, help="runs per figure; the median is kept (default 3)")
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    args = parser.parse_args(argv)

    clips = [example_clip(i, args.frames) for i in range(args.clips)]
    with tempfile.TemporaryDirectory(prefix="shard-bench-") as tmp:
        out = measure(clips, args.repeats, Path(tmp))
    if args.json:
        print(json.dumps({"benchmark": "shard_io", **out}, indent=2))
        return 0
    print(f"shard I/O: {out['clips']} clips x {args.frames} frames = {out['frames']} frames, median of {args.repeats}")
    print(
        f"{'compression':<12}{'write fr/s':>12}{'read fr/s':>12}{'raw read fr/s':>15}{'bytes/frame':>13}"
        f"{'size vs none':>14}{'write vs none':>15}{'read vs none':>14}"
    )
    for name, r in out["by_compression"].items():
        print(
            f"{name:<12}{r['write_frames_per_s']:>12.0f}{r['read_frames_per_s']:>12.0f}{r['raw_read_frames_per_s']:>15.0f}"
            f"{r['bytes_per_frame']:>13.0f}{r['size_vs_none']:>14.2f}{r['write_speed_vs_none']:>15.2f}"
            f"{r['read_speed_vs_none']:>14.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
