"""The estimate stage's landmarks turned onto the viewing ray: raw and refined MPJPE against the truth.

    .venv/bin/python benchmarks/viewing_ray.py [SHARDS...] [--refiner CKPT] [--split val] [--views ...] [--json]

MediaPipe predicts a person's 3D landmarks from a crop around them, as if looking straight at
them; the estimate stage puts those landmarks in the camera's axes as they are (``fit_track``'s
``view="camera"``). This script refits each clip of SHARDS from the landmarks its shard stores
(no MediaPipe run: the same fit as the estimate stage, from the same estimator output) with each
``view`` of ``datagen.estimate.ground_frame.VIEW_CHOICES``: as given, turned onto the ray from
the camera through the hips, or by only the ray's yaw or pitch. For each it reports, per category
and over all clips (frame-weighted), the raw stream's MPJPE (mm, on the subject's own body) and
the refiner's (CKPT, or the refiner shipped in the package, run as ``trainer eval`` runs it, on
a stream it was not trained on when ``view`` is not "camera"). ``--split val`` keeps the clips of
the refiner's validation split (its checkpoint's split): where an estimate-stage change is chosen.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from datagen.estimate.ground_frame import VIEW_CHOICES as VIEWS

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "shards",
        nargs="*",
        type=Path,
        default=[ROOT / "data" / "heldout"],
        help="shard files or folders with their landmarks (default: data/heldout)",
    )
    parser.add_argument("--refiner", help="a run folder or checkpoint (default: the shipped refiner)")
    parser.add_argument(
        "--split", choices=("train", "val", "test"), help="only the clips of this split of the refiner's run"
    )
    parser.add_argument("--views", default=",".join(VIEWS), help=f"comma-separated, of {', '.join(VIEWS)}")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    views = args.views.split(",")
    if unknown := [v for v in views if v not in VIEWS]:
        print(f"benchmarks/viewing_ray.py: --views {','.join(unknown)}: allowed {', '.join(VIEWS)}", file=sys.stderr)
        return 2
    paths = [p for s in args.shards for p in (sorted(s.glob("shard-*.h5")) if s.is_dir() else [s])]
    missing = [str(p) for p in paths if not p.is_file()] if paths else [str(s) for s in args.shards]
    if missing:
        print(f"benchmarks/viewing_ray.py: no shards at {', '.join(missing)}", file=sys.stderr)
        return 2
    from datagen.estimate.rendered_pair import refit_clip
    from datagen.metrics import mpjpe
    from datagen.shards.reader import read_shard
    from datagen.yaw import camera_forward_on_floor
    from trainer.checkpoint import load_checkpoint
    from trainer.refine.refiner import Refiner

    refiner = Refiner.load(args.refiner)
    keep = None
    if args.split:
        keep = set((load_checkpoint(refiner.path).get("split") or {}).get(args.split, ()))
    sums: dict[str, dict[str, dict[str, list]]] = {}  # view -> category -> stream -> [(mm, frames)]
    clips_used = 0
    for path in paths:
        header, clips = read_shard(path)
        for clip in clips:
            if keep is not None and clip.clip_id not in keep:
                continue
            if clip.landmarks is None:
                print(f"benchmarks/viewing_ray.py: {path}: clip {clip.clip_id} stores no landmarks", file=sys.stderr)
                return 2
            clips_used += 1
            offsets = clip.rest_offsets
            truth = forward_positions(clip.clean.rotations_quat_wxyz, clip.clean.root_translation, offsets)
            for view in views:
                fit = refit_clip(clip, view)
                q, root = fit.rotations_quat_wxyz.astype(np.float32), fit.root_translation.astype(np.float32)
                refined = refiner.refine(
                    q,
                    root,
                    header.fps,
                    fit.confidence.astype(np.float32),
                    offsets=offsets,
                    camera_forward=camera_forward_on_floor(clip.camera.extrinsics_world_to_camera),
                    estimator=clip.estimator_name,
                )  # as trainer eval runs it
                for stream, (sq, sr) in (("raw", (q, root)), ("refined", refined)):
                    error = mpjpe(forward_positions(sq, sr, offsets), truth)
                    for key in (clip.category, "all"):
                        sums.setdefault(view, {}).setdefault(key, {}).setdefault(stream, []).append(
                            (error, clip.num_frames)
                        )
    if not clips_used:
        print("benchmarks/viewing_ray.py: no clips (of that split) in the shards", file=sys.stderr)
        return 2
    out = {
        "benchmark": "viewing_ray",
        "refiner": refiner.path,
        "split": args.split,
        "clips": clips_used,
        "mpjpe_mm": {
            view: {
                key: {s: float(np.average([e for e, _ in r], weights=[n for _, n in r])) for s, r in streams.items()}
                for key, streams in sorted(categories.items(), key=lambda kv: (kv[0] == "all", kv[0]))
            }
            for view, categories in sums.items()
        },
    }
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        print(f"{clips_used} clips{f' of the {args.split} split' if args.split else ''}; MPJPE raw -> refined (mm)")
        for view, categories in out["mpjpe_mm"].items():
            cells = ", ".join(f"{k} {v['raw']:.1f} -> {v['refined']:.1f}" for k, v in categories.items())
            print(f"  {view:10s} {cells}")
    return 0


def forward_positions(q: np.ndarray, root: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """(T, 24, 4) quat_wxyz, (T, 3), (24, 3) -> (T, 24, 3) joint positions (m)."""
    from datagen.kinematics import forward_kinematics

    return forward_kinematics(q, offsets, root).positions


if __name__ == "__main__":
    sys.exit(main())
