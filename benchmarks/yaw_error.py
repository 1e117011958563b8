"""The estimator's yaw (heading) error against where the body faces relative to the camera.

    .venv/bin/python benchmarks/yaw_error.py [SHARDS ...] [--json]

For every frame of every paired clip in the shards (default: ``build/corpus/shards`` and
``data/heldout``, those present): the clean body's heading relative to the camera (0 = facing it, ±180 =
its back to it; the camera's forward direction from the clip's per-frame extrinsics) and
the noisy root's yaw minus the clean one's. Per 30-degree bin: the mean and median signed
error and the mean absolute error, degrees. A mean that changes sign with the heading is a
bias a refiner can only learn to remove if it sees the heading relative to the camera
(``[data] heading = "camera"``); a first-frame yaw turn hides it.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
BIN_DEGREES = 30


def clip_headings(clip) -> tuple[np.ndarray, np.ndarray]:
    """(T,) clean heading relative to the camera and (T,) noisy-minus-clean yaw, radians."""
    from datagen.yaw import camera_forward_on_floor, heading_relative_to_camera, wrap_angle, yaw_from_root_quat_wxyz

    relative = heading_relative_to_camera(
        clip.clean.rotations_quat_wxyz[:, 0], camera_forward_on_floor(clip.camera.extrinsics_world_to_camera)
    )
    clean_yaw = yaw_from_root_quat_wxyz(clip.clean.rotations_quat_wxyz[:, 0]).astype(np.float64)
    noisy_yaw = yaw_from_root_quat_wxyz(clip.noisy.rotations_quat_wxyz[:, 0]).astype(np.float64)
    return relative, wrap_angle(noisy_yaw - clean_yaw)


def yaw_error_table(shard_folders: list[Path]) -> dict:
    from datagen.shards import read_shard
    from datagen.shards.validator import find_shard_files

    relative, error, clips = [], [], 0
    for folder in shard_folders:
        for path in find_shard_files([folder]):
            _, pairs = read_shard(path)
            for clip in pairs:
                if clip.camera is None:
                    continue
                r, e = clip_headings(clip)
                relative.append(r)
                error.append(e)
                clips += 1
    if not clips:
        raise SystemExit(f"no paired clip with a camera under {', '.join(map(str, shard_folders))}")
    rel, err = np.degrees(np.concatenate(relative)), np.degrees(np.concatenate(error))
    bins = []
    for low in range(-180, 180, BIN_DEGREES):
        k = (rel >= low) & (rel < low + BIN_DEGREES)
        if k.any():
            bins.append(
                {
                    "relative_heading_deg": [low, low + BIN_DEGREES],
                    "frames": int(k.sum()),
                    "mean_error_deg": float(err[k].mean()),
                    "median_error_deg": float(np.median(err[k])),
                    "mean_abs_error_deg": float(np.abs(err[k]).mean()),
                }
            )
    return {
        "shards": [str(f) for f in shard_folders],
        "clips": clips,
        "frames": int(len(rel)),
        "mean_abs_error_deg": float(np.abs(err).mean()),
        "bins": bins,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "shards", nargs="*", type=Path, help="shard folders (default: the corpus and data/heldout, those present)"
    )
    parser.add_argument("--json", action="store_true", help="print the tables as one JSON object")
    args = parser.parse_args(argv)
    folders = args.shards or [f for f in (ROOT / "build/corpus/shards", ROOT / "data/heldout") if f.is_dir()]
    tables = [yaw_error_table([folder]) for folder in folders]
    if args.json:
        print(json.dumps({"benchmark": "yaw_error", "tables": tables}))
        return 0
    for table in tables:
        print(
            f"{table['shards'][0]}: {table['clips']} clips, {table['frames']} frames, "
            f"mean |yaw error| {table['mean_abs_error_deg']:.1f} deg"
        )
        print("  heading vs camera   frames   mean err  median err  mean |err|")
        for b in table["bins"]:
            low, high = b["relative_heading_deg"]
            print(
                f"  {low:5d} .. {high:4d}    {b['frames']:7d}  {b['mean_error_deg']:8.1f}  {b['median_error_deg']:10.1f}"
                f"  {b['mean_abs_error_deg']:10.1f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
