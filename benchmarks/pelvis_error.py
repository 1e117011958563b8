"""How much of a refiner's error is the pelvis's orientation.

    .venv/bin/python benchmarks/pelvis_error.py [CKPT] [--shards DIR ...] [--json]

For every paired clip of the shards (default ``data/heldout``), the raw stream and the
refiner's output (CKPT, or the refiner shipped in the package; foot lock off), both posed
on the subject's own body: MPJPE (root-aligned, mm), the same with the true pelvis
(root joint) rotation put in place of the stream's, and the mean angle between the
stream's pelvis rotation and the truth's (degrees). Frame-weighted per category and over
all clips. A refiner whose MPJPE with the true pelvis is far below its MPJPE is losing
to the pelvis orientation, not to the limbs.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def clip_rows(refiner, clip, fps: float) -> dict[str, dict[str, float]]:
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import mpjpe, rotation_geodesic_error

    truth_q, truth_root = clip.clean.rotations_quat_wxyz, clip.clean.root_translation
    pose = lambda q, root: forward_kinematics(q, clip.rest_offsets, root).positions  # noqa: E731
    truth = pose(truth_q, truth_root)
    noisy_q, noisy_root = clip.noisy.rotations_quat_wxyz, clip.noisy.root_translation
    from datagen.yaw import camera_forward_on_floor

    forward = None if clip.camera is None else camera_forward_on_floor(clip.camera.extrinsics_world_to_camera)
    refined_q, refined_root = refiner.refine(
        noisy_q,
        noisy_root,
        fps,
        clip.noisy_confidence,
        foot_lock=False,
        offsets=clip.rest_offsets,
        camera_forward=forward,
        estimator=clip.estimator_name,
    )  # with the model's heading correction, as trainer refine runs it
    out = {}
    for name, (q, root) in (("raw", (noisy_q, noisy_root)), ("refiner", (refined_q, refined_root))):
        true_pelvis = np.array(q, dtype=np.float64, copy=True)
        true_pelvis[:, 0] = truth_q[:, 0]
        out[name] = {
            "mpjpe_mm": mpjpe(pose(q, root), truth),
            "mpjpe_true_pelvis_mm": mpjpe(pose(true_pelvis, root), truth),
            "pelvis_angle_deg": rotation_geodesic_error(q[:, :1], truth_q[:, :1]),  # the root joint alone
        }
    return out


def pelvis_table(checkpoint: str | None, shard_folders: list[Path]) -> dict:
    from datagen.shards import read_shard
    from datagen.shards.validator import find_shard_files
    from trainer.refine.refiner import Refiner

    refiner = Refiner.load(checkpoint)
    sums: dict = defaultdict(lambda: defaultdict(lambda: defaultdict(float)))
    frames: dict = defaultdict(int)
    for path in find_shard_files(shard_folders):
        header, clips = read_shard(path)
        for clip in clips:
            rows = clip_rows(refiner, clip, header.fps)
            for category in (clip.category, "all"):
                frames[category] += clip.num_frames
                for method, values in rows.items():
                    for key, value in values.items():
                        sums[category][method][key] += value * clip.num_frames
    table = {
        category: {m: {k: v / frames[category] for k, v in values.items()} for m, values in methods.items()}
        for category, methods in sums.items()
    }
    return {
        "checkpoint": refiner.path,
        "shards": [str(f) for f in shard_folders],
        "frames": dict(frames),
        "table": table,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", nargs="?", help="a run folder or checkpoint (default: the shipped refiner)")
    parser.add_argument("--shards", nargs="+", type=Path, default=[ROOT / "data/heldout"])
    parser.add_argument("--json", action="store_true", help="print the table as JSON")
    args = parser.parse_args(argv)
    result = pelvis_table(args.checkpoint, args.shards)
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"{result['checkpoint']} on {', '.join(result['shards'])}")
    print(f"{'category':12s} {'method':8s} {'MPJPE':>8s} {'true pelvis':>12s} {'pelvis deg':>11s}")
    for category in sorted(result["table"], key=lambda c: (c == "all", c)):
        for method, v in result["table"][category].items():
            print(
                f"{category:12s} {method:8s} {v['mpjpe_mm']:8.1f} {v['mpjpe_true_pelvis_mm']:12.1f} {v['pelvis_angle_deg']:11.1f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
