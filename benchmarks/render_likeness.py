"""Renders old against new: what MediaPipe makes of them, what they cost, and how they compare
with real footage.

    .venv/bin/python benchmarks/render_likeness.py [--json] [--work build/bench-likeness]
        [--old-ref 7f9aec2] [--frames 32] [--samples 8] [--skip-presets]

The same 12 procedural clips (3 per category, among them jumping jacks, the nearest to a
lateral raise, and a run) are rendered twice each (two cameras, two bodies) by each side:
``old`` is the code at ``--old-ref`` (the SDF mannequin on a checker floor under
procedural skies, square 256 px frames), checked out into a git worktree and run with
this virtual environment; ``new`` is this checkout (Anny bodies, photographic and
procedural worlds, real-footage framing). Each side runs its own ``datagen render run``
and ``datagen estimate``; this checkout's metrics then read both sides' shards, so every
number has one definition:

- detection rate: frames where MediaPipe found a person;
- all key joints visible: frames whose ground truth sees both shoulders, elbows, wrists,
  hips, knees and ankles;
- raw MPJPE, acceleration error, per-joint error (``datagen.metrics.clip_metrics``, posed
  on the subject's body);
- render seconds per frame (the tasks' own timings), and per preset on a short task;
- likeness to real footage, on the two videos in ``../shared/footage`` and on the
  renders of jumping jacks and the run: MediaPipe's per-landmark visibility
  distribution and its 2D landmark jitter (mean |second difference| of the detected
  landmarks, px/frame^2, over the person's box height).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
FOOTAGE = ROOT.parent / "shared" / "footage"
KINDS = (
    "idle_breathe", "idle_gesture", "idle_look_around",
    "walk", "run", "sidestep",
    "jumping_jacks", "punches", "jump_forward",
    "crouch", "kneel", "fall_forward",
)  # fmt: skip
# Both shoulders, elbows, wrists, hips, knees and ankles: smpl24 joints and BlazePose landmarks by the same names.
KEY_JOINTS = tuple(
    f"{s}_{j}" for s in ("left", "right") for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
)
KEY_LANDMARKS = KEY_JOINTS


def run(argv: list, cwd: Path, code_root: Path, log: Path) -> dict:
    """``python -m datagen ARGV --json`` with ``code_root`` first on the path; the JSON it prints."""
    env = dict(os.environ, PYTHONPATH=str(code_root))
    with open(log, "a") as f:
        f.write(f"$ datagen {' '.join(map(str, argv))}\n")
        result = subprocess.run(
            [sys.executable, "-m", "datagen", *map(str, argv), "--json"],
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=f,
            text=True,
        )
    if result.returncode != 0:
        raise RuntimeError(f"datagen {' '.join(map(str, argv))} failed (see {log})")
    return json.loads(result.stdout)


def write_library(folder: Path, fps: float = 30.0) -> None:
    """The 12 clips, one per kind, on the canonical skeleton."""
    from datagen.motion.cli import _quality
    from datagen.motion.library import MotionLibrary
    from datagen.motion.procedural import generate_clip

    library = MotionLibrary(folder, create=True)
    if len(library.fingerprints()) == len(KINDS):
        return
    for i, kind in enumerate(KINDS):
        clip = generate_clip(None, seed=19, index=i, kind=kind, fps=fps)
        library.add(clip, f"likeness:{kind}", _quality(clip), save_index=False)
    library.save()


def job_text(code_root: Path, work: Path, library: Path, frames: int, samples: int, preset: str, clips: int) -> str:
    """That side's own ``demo``-preset job file, resized for this benchmark."""
    code = (
        "import sys; from datagen.farm.job import job_for_preset, job_toml; "
        f"sys.stdout.write(job_toml(job_for_preset({preset!r}, {str(work / 'renders')!r})))"
    )
    text = subprocess.run(
        [sys.executable, "-c", code],
        cwd=code_root,  # '' on sys.path is the working folder: that side's code
        env=dict(os.environ, PYTHONPATH=str(code_root)),
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    lines = []
    table = ""
    for line in text.splitlines():
        key = line.split("=")[0].strip()
        if line.startswith("["):
            table = line.strip("[] ")
        if (table, key) == ("", "name"):
            line = f'name = "likeness-{preset}"'
        elif (table, key) == ("motion", "library"):
            line = f'library = "{library}"'
        elif (table, key) == ("motion", "clips"):
            line = f"clips = {clips}"
        elif (table, key) == ("motion", "clip_frames"):
            line = f"clip_frames = {frames}"
        elif (table, key) == ("subjects", "count"):
            line = "count = 8"
        elif (table, key) == ("lighting", "hdri_bank"):
            line = f'hdri_bank = "{work / "hdri_bank"}"'
        elif (table, key) == ("render", "samples") and samples:
            line = f"samples = {samples}"
        lines.append(line)
    return "\n".join(lines) + "\n"


def render_side(side: str, code_root: Path, work: Path, library: Path, args) -> dict:
    work.mkdir(parents=True, exist_ok=True)
    log = work / "log.txt"
    job = work / "job.toml"
    job.write_text(job_text(code_root, work, library, args.frames, args.samples, "demo", 2 * len(KINDS)))
    start = time.perf_counter()
    if not (work / "hdri_bank" / "manifest.json").is_file():
        run(["assets", "--out", work], work, code_root, log)
    run(["render", "run", job], work, code_root, log)
    render_s = time.perf_counter() - start
    if not (work / "shards" / "manifest.json").is_file():
        try:
            run(["estimate", work / "renders", "--out", work / "shards"], work, code_root, log)
        except RuntimeError:
            # A clip MediaPipe never finds fails its task: a measured miss, counted as undetected frames.
            if not (work / "shards" / "manifest.json").is_file():
                raise
    return {"side": side, "code": str(code_root), "wall_s": round(render_s, 1)}


def landmark_stats(landmarks: np.ndarray, truth_2d: np.ndarray | None = None) -> dict:
    """MediaPipe's visibility and 2D jitter of one clip's (T, 33, 6) landmarks (u, v, x, y, z, visibility).

    With ``truth_2d`` (T, 24, 2), the rendered joints' true pixels, also the jitter of the
    landmarks' error (landmark minus truth): the estimator's own shake, whatever the motion.
    """
    from datagen.estimate.blazepose import LANDMARK_INDEX

    vis = landmarks[..., 5]
    detected = vis.max(axis=1) > 0
    key = [LANDMARK_INDEX[n] for n in KEY_LANDMARKS]
    uv = landmarks[..., :2]
    box_h = np.ptp(uv[detected][:, key, 1], axis=1) if detected.any() else np.array([np.nan])
    run3 = detected[2:] & detected[1:-1] & detected[:-2]
    second = lambda x: np.linalg.norm(x[2:] - 2 * x[1:-1] + x[:-2], axis=-1)[run3]  # noqa: E731
    accel = second(uv[:, key])
    out = {
        "frames": int(len(vis)),
        "detected": int(detected.sum()),
        "visibility": vis[detected][:, key].ravel().tolist(),
        "jitter_per_box": float(np.mean(accel) / np.median(box_h)) if len(accel) else float("nan"),
    }
    if truth_2d is not None:
        from datagen.skeleton import JOINT_INDEX

        error = uv[:, key] - truth_2d[:, [JOINT_INDEX[n] for n in KEY_JOINTS]]
        out["error_jitter_per_box"] = float(np.mean(second(error)) / np.median(box_h)) if run3.any() else float("nan")
    return out


def raw_clip_errors(clip, fps: float) -> tuple[dict, np.ndarray, np.ndarray, np.ndarray]:
    """A pair's raw error: ``clip_metrics``, the (T, 24, 3) estimated and true positions on the
    subject's body, and the (24,) per-joint pelvis-relative error in mm."""
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import clip_metrics

    noisy, clean = clip.noisy, clip.clean
    m = clip_metrics(
        noisy.rotations_quat_wxyz, noisy.root_translation, clean.rotations_quat_wxyz, clean.root_translation,
        clip.rest_offsets, fps,
    )  # fmt: skip
    pred = forward_kinematics(noisy.rotations_quat_wxyz, clip.rest_offsets, noisy.root_translation).positions
    true = forward_kinematics(clean.rotations_quat_wxyz, clip.rest_offsets, clean.root_translation).positions
    per_joint = 1000 * np.linalg.norm((pred - pred[:, :1]) - (true - true[:, :1]), axis=-1).mean(axis=0)
    return m, pred, true, per_joint


def summarise_side(work: Path) -> dict:
    """This checkout's metrics over one side's shards and task folders."""
    from datagen.shards.reader import read_shard
    from datagen.shards.validator import find_shard_files
    from datagen.skeleton import JOINT_INDEX, JOINT_NAMES

    rows, per_joint, lands = [], [], {}
    key = [JOINT_INDEX[j] for j in KEY_JOINTS]
    for path in find_shard_files([work / "shards"]):
        header, clips = read_shard(path)
        for c in clips:
            m, _, _, joint_mm = raw_clip_errors(c, header.fps)
            per_joint.append(joint_mm)
            stats = landmark_stats(c.landmarks, c.ground_truth_2d)
            gt_vis = c.ground_truth_2d_visibility
            kind = c.motion_source.split(":")[-1]  # "procedural:run"
            lands.setdefault(kind, []).append(stats)
            rows.append(
                {
                    "clip": c.clip_id,
                    "kind": kind,
                    "category": c.category,
                    "frames": stats["frames"],
                    "detected": stats["detected"],
                    "all_key_visible": int((gt_vis[:, key] > 0.5).all(axis=1).sum()) if gt_vis is not None else None,
                    **{k: m[k] for k in ("mpjpe_mm", "acceleration_error_mm", "pa_mpjpe_mm")},
                }
            )
    # Tasks the estimator failed (no detection in any frame): every frame a miss.
    manifest = json.loads((work / "shards" / "manifest.json").read_text())
    for task_id in manifest.get("failed", {}):
        folder = next((work / "renders").glob(f"*/{task_id}"))
        gt = np.load(folder / "ground_truth.npz")
        info = json.loads((folder / "task.json").read_text())
        frames = len(gt["visibility"])
        rows.append(
            {
                "clip": task_id,
                "kind": info["task"]["clip_id"].rsplit("-", 1)[-1],
                "category": info["task"]["category"],
                "frames": frames,
                "detected": 0,
                "all_key_visible": int((gt["visibility"][:, key] > 0.5).all(axis=1).sum()),
                "mpjpe_mm": float("nan"),
                "acceleration_error_mm": float("nan"),
                "pa_mpjpe_mm": float("nan"),
            }
        )
    timings = [
        json.loads(p.read_text())["timings"]["render_s_per_frame"] for p in (work / "renders").glob("*/*/task.json")
    ]
    frames = sum(r["frames"] for r in rows)
    out = {
        "clips": len(rows),
        "frames": frames,
        "detection_rate": sum(r["detected"] for r in rows) / max(frames, 1),
        "all_key_joints_visible": sum(r["all_key_visible"] or 0 for r in rows) / max(frames, 1),
        "render_s_per_frame": float(np.median(timings)) if timings else None,
        "categories": {},
        "per_joint_mm": dict(zip(JOINT_NAMES, np.round(np.mean(per_joint, axis=0), 1).tolist())),
        "likeness": {k: _pool(v) for k, v in sorted(lands.items())},
        "likeness_all": _pool([x for v in lands.values() for x in v]),
    }
    for category in ("idle", "locomotion", "dynamic", "edge-case", "all"):
        sel = [r for r in rows if category in ("all", r["category"])]
        scored = [r for r in sel if np.isfinite(r["mpjpe_mm"])]  # errors over the estimated clips
        w = np.array([r["frames"] for r in scored], dtype=float)
        out["categories"][category] = {
            k: float(np.sum([r[k] * n for r, n in zip(scored, w)]) / w.sum())
            for k in ("mpjpe_mm", "acceleration_error_mm", "pa_mpjpe_mm")
        } | {
            "clips": len(sel),
            "detection_rate": sum(r["detected"] for r in sel) / max(sum(r["frames"] for r in sel), 1),
        }
    return out


def _pool(stats: list[dict]) -> dict:
    vis = np.concatenate([s["visibility"] for s in stats]) if stats else np.array([])
    return {
        "detection_rate": sum(s["detected"] for s in stats) / max(sum(s["frames"] for s in stats), 1),
        "visibility_quartiles": np.round(np.percentile(vis, [10, 25, 50, 75, 90]), 3).tolist() if len(vis) else [],
        "jitter_per_box": float(np.nanmean([s["jitter_per_box"] for s in stats])),
        **(
            {"error_jitter_per_box": float(np.nanmean([s["error_jitter_per_box"] for s in stats]))}
            if stats and "error_jitter_per_box" in stats[0]
            else {}
        ),
    }


def footage_stats(work: Path) -> dict:
    """MediaPipe on the real videos (tracking mode, as on renders)."""
    from datagen.estimate.mediapipe_pose import MediaPipePose
    from datagen.estimate.video_stream import estimate_video
    from datagen.shards.reader import read_shard

    out = {}
    for video in sorted(FOOTAGE.glob("*.mp4")):
        shard = work / "footage" / f"{video.stem}.h5"
        shard.parent.mkdir(parents=True, exist_ok=True)
        if not shard.is_file():
            estimate_video(video, shard, MediaPipePose())
        _, clips = read_shard(shard)
        out[video.stem] = _pool([landmark_stats(clips[0].landmarks)])
    return out


def preset_timings(code_root: Path, work: Path, library: Path, presets: tuple[str, ...]) -> dict:
    """Render seconds per frame of one 4-frame task per preset."""
    out = {}
    for preset in presets:
        folder = work / f"preset-{preset}"
        folder.mkdir(parents=True, exist_ok=True)
        if not (folder / "hdri_bank").exists():
            (folder / "hdri_bank").symlink_to(work / "hdri_bank")
        job = folder / "job.toml"
        text = job_text(code_root, folder, library, 4, 0, preset, 1)
        job.write_text(text)
        run(["render", "run", job], folder, code_root, folder / "log.txt")
        timings = [json.loads(p.read_text())["timings"] for p in (folder / "renders").glob("*/*/task.json")]
        out[preset] = round(float(np.median([t["render_s_per_frame"] for t in timings])), 3)
    return out


def random_frames_sheet(work: Path, out_png: Path, count: int = 30, seed: int = 0, cell: int = 192) -> Path:
    """``count`` frames drawn at random from one side's renders (tasks taken in turn), each fitted into a
    ``cell`` px square."""
    import OpenImageIO as oiio

    from datagen.atomic_file import write_image_atomic
    from datagen.render.rendered_task import display_srgb, read_pass

    rng = np.random.default_rng(seed)
    tasks = [sorted(t.glob("frames/frame_*.exr")) for t in sorted((work / "renders").glob("*/*/")) if t.is_dir()]
    tasks = [t for t in tasks if t]
    # Tasks in turn (a random order), a random frame of each: as many tasks as the sheet can show.
    order = rng.permutation(len(tasks))
    frames = [tasks[order[k % len(tasks)]][int(rng.integers(len(tasks[order[k % len(tasks)]])))] for k in range(count)]
    frames = list(dict.fromkeys(frames))
    picks = range(len(frames))
    columns = 6
    rows = -(-len(picks) // columns)
    sheet = np.full((rows * cell, columns * cell, 3), 0.1, dtype=np.float32)
    for k, i in enumerate(picks):
        image = display_srgb(read_pass(frames[i], "Combined")[..., :3], "Standard")
        h, w = image.shape[:2]
        step = max(h, w) / cell  # nearest-neighbour fit: what the estimator's input looks like
        rows_i = np.minimum((np.arange(int(h / step)) * step).astype(int), h - 1)
        cols_i = np.minimum((np.arange(int(w / step)) * step).astype(int), w - 1)
        small = image[rows_i][:, cols_i]
        r, c = divmod(k, columns)
        y, x = r * cell + (cell - small.shape[0]) // 2, c * cell + (cell - small.shape[1]) // 2
        sheet[y : y + small.shape[0], x : x + small.shape[1]] = small
    buf = oiio.ImageBuf(oiio.ImageSpec(sheet.shape[1], sheet.shape[0], 3, oiio.FLOAT))
    buf.set_pixels(oiio.ROI(0, sheet.shape[1], 0, sheet.shape[0], 0, 1, 0, 3), sheet)
    return write_image_atomic(buf, out_png, oiio.UINT8)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--work", type=Path, default=ROOT / "build" / "bench-likeness")
    parser.add_argument("--old-ref", default="7f9aec2", help="the commit rendered as 'old' (default 7f9aec2)")
    parser.add_argument("--frames", type=int, default=32)
    parser.add_argument("--samples", type=int, default=8, help="Cycles samples of both sides' demo jobs (0: preset's)")
    parser.add_argument("--sides", default="old,new", help="which sides to render (default old,new)")
    parser.add_argument("--skip-presets", action="store_true", help="no per-preset timing tasks")
    args = parser.parse_args()

    work = args.work.resolve()
    work.mkdir(parents=True, exist_ok=True)
    library = work / "library"
    write_library(library)
    old_root = work / "old-code"
    if not old_root.exists():
        subprocess.run(["git", "worktree", "add", "--detach", str(old_root), args.old_ref], cwd=ROOT, check=True)
    roots = {"old": old_root, "new": ROOT}
    result = {"benchmark": "render_likeness", "old_ref": args.old_ref, "sides": {}}
    for side in args.sides.split(","):
        info = render_side(side, roots[side], work / side, library, args)
        info |= summarise_side(work / side)
        info["random_frames"] = str(random_frames_sheet(work / side, work / side / "random_frames.png"))
        if not args.skip_presets:
            info["preset_s_per_frame"] = preset_timings(
                roots[side], work / side, library, ("tiny", "demo", "production")
            )
        result["sides"][side] = info
    if FOOTAGE.is_dir():
        result["footage"] = footage_stats(work)
    (work / "result.json").write_text(json.dumps(result, indent=1) + "\n")
    if args.json:
        print(json.dumps(result, indent=2))
        return 0
    for side, info in result["sides"].items():
        print(
            f"{side}: detection {info['detection_rate']:.3f}, all key joints visible {info['all_key_joints_visible']:.3f}, "
            f"render {info['render_s_per_frame']} s/frame, presets {info.get('preset_s_per_frame')}"
        )
        for category, row in info["categories"].items():
            print(f"  {category:<10} MPJPE {row['mpjpe_mm']:6.1f}  accel {row['acceleration_error_mm']:6.1f}")
        for kind, like in info["likeness"].items():
            print(
                f"  {kind:<14} visibility p10-p90 {like['visibility_quartiles']} jitter/box {like['jitter_per_box']:.4f}"
            )
    for video, like in result.get("footage", {}).items():
        print(
            f"footage {video}: visibility p10-p90 {like['visibility_quartiles']} jitter/box {like['jitter_per_box']:.4f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
