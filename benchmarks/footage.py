"""The refiner on real footage (no ground truth): jitter removed, the actor's motion kept.

    .venv/bin/python benchmarks/footage.py [CKPT] [--work build/footage] [--json] [--save]

For each video in ``../shared/footage`` the studio path as ``make refine`` runs it:
``datagen estimate --video`` (MediaPipe; cached in ``--work``), then the refiner (CKPT,
or the refiner shipped in the package). Reported per video, on the joint positions of
the clip's body: **jitter**, the mean joint acceleration magnitude (m/s², second
differences), raw and refined and their ratio (goal: at most 0.3x); the **mean joint
distance** between the raw and the refined stream (mm; goal: at most 60, the refiner
must not move the actor somewhere else), split into the pose's share (joints relative to
the pelvis) and the pelvis's (where the actor stands), and of the pose's share what is left
once each frame's whole body is turned onto the refined one about the pelvis (the
articulated distance), beside the body's lean from upright, raw and refined (the
level-camera assumption turns a camera's pitch or the estimator's depth error into a lean
the refiner was trained to remove); and the speed kept (mean joint speed relative
to the pelvis, refined over raw). The same figures for an untrained network of the same
shape and refinement steps (the identity: its output low-pass, detail gain and root low-pass)
say what the path alone does: resampling a 29 or 29.97 fps video to the training rate and
back already smooths a little. And what removing jitter costs any stream at all: the least
raw-to-refined distance of a stream whose jitter is the bar's 0.3x raw, and the refined
stream's own ratio (``least_distance_at_jitter``: a convex program solved exactly), a floor
under every refiner and filter; above 60 mm, the two footage bars cannot both be met. The same
floor for the pose alone (pelvis-relative, at 0.3x its own jitter) says what a bar on the pose's
share would face.

The footage has no truth, so the same figures are measured where there is one: on the fixed
held-out set (``--heldout``, default ``data/heldout``), per category, the raw-to-refined
distance and its split beside each stream's MPJPE against the truth, and the estimator's
lean towards or away from the camera (the body's tilt along the camera's depth, raw and
refined minus the truth's, on frames where the truth stands within 12 degrees of upright):
how far a refiner that brings the raw stream closer to the truth moves it, and whether a lean
like the footage's is the estimator's. And per video, what an estimate stage that took the lean out
before the refiner would leave (``lean_removed_first``): the raw stream stood up about the pelvis by
the held-out median estimator lean and by the video's whole lean, refined again, its raw-to-refined
distance. ``--save`` writes ``benchmarks/footage.json`` and a
side-by-side stick-figure strip per video, raw above refined and both from the side (the
camera's depth across), with the right wrist's height over every frame below (``docs/images/footage_<video>.png``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FOOTAGE = ROOT.parent / "shared" / "footage"
STRIP_FRAMES = 8
JITTER_BAR = 0.3  # issue 21's footage bars: refined jitter at most 0.3x raw, raw-to-refined distance at most 60 mm


def joint_positions(q: np.ndarray, root: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    from datagen.kinematics import forward_kinematics

    return forward_kinematics(q, offsets, root).positions


def mean_acceleration(p: np.ndarray, fps: float) -> float:
    """(T, J, 3) metres -> mean joint acceleration magnitude, m/s²."""
    return float(np.linalg.norm(np.diff(p, n=2, axis=0), axis=-1).mean() * fps**2)


def least_distance_at_jitter(p: np.ndarray, ratio: float) -> tuple[float, np.ndarray]:
    """(T, J, 3) metres -> the least mean joint distance (m) from ``p`` of any stream (T, J, 3) whose
    mean joint acceleration is at most ``ratio`` times p's, and that stream.

    Both footage measures are means of norms, so this is a convex problem (a second-order cone
    program, solved exactly by Clarabel through cvxpy): minimise sum ||x - p|| over joints and frames
    subject to sum ||second difference of x|| <= ratio times p's. A refiner's output is one such
    stream (and a skeleton's besides), so no refiner with that jitter is nearer the raw stream."""
    import cvxpy
    import scipy.sparse

    frames, joints, _ = p.shape
    if ratio >= 1.0 or frames < 3:
        return 0.0, p.copy()
    raw = p.transpose(1, 0, 2).reshape(joints * frames, 3)  # joint after joint, so that D is block diagonal
    per_joint = scipy.sparse.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(frames - 2, frames))
    second_difference = scipy.sparse.block_diag([per_joint] * joints, format="csr")
    budget = ratio * np.linalg.norm(np.diff(p, n=2, axis=0), axis=-1).sum()
    x = cvxpy.Variable(raw.shape)
    problem = cvxpy.Problem(
        cvxpy.Minimize(cvxpy.sum(cvxpy.norm(x - raw, 2, axis=1))),
        [cvxpy.sum(cvxpy.norm(second_difference @ x, 2, axis=1)) <= budget],
    )
    problem.solve(solver=cvxpy.CLARABEL)
    if problem.status != cvxpy.OPTIMAL:
        raise RuntimeError(f"least_distance_at_jitter: the solver ended {problem.status}")
    stream = x.value.reshape(joints, frames, 3).transpose(1, 0, 2)
    return float(np.linalg.norm(stream - p, axis=-1).mean()), stream


def limb_speed(p: np.ndarray) -> float:
    """(T, J, 3) -> mean joint speed relative to the pelvis, metres per frame."""
    local = p - p[:, :1]
    return float(np.linalg.norm(np.diff(local, axis=0), axis=-1).mean())


def body_axis(p: np.ndarray) -> np.ndarray:
    """(T, J, 3) -> (T, 3) the line from the ankles' midpoint to the neck: the whole body's axis."""
    from datagen.skeleton import JOINT_INDEX

    return p[:, JOINT_INDEX["neck"]] - p[:, [JOINT_INDEX["left_ankle"], JOINT_INDEX["right_ankle"]]].mean(axis=1)


def upright_cosine(p: np.ndarray) -> np.ndarray:
    """(T, J, 3) metres, Z up -> (T,) cosine of the angle between Z and the body's axis."""
    axis = body_axis(p)
    return axis[:, 2] / np.maximum(np.linalg.norm(axis, axis=-1), 1e-9)


def body_lean_deg(p: np.ndarray) -> float:
    """(T, J, 3) metres, Z up -> mean angle (degrees) between Z and the body's axis: how far the whole
    body tilts from upright."""
    return float(np.degrees(np.arccos(np.clip(upright_cosine(p), -1.0, 1.0))).mean())


def depth_lean_deg(p: np.ndarray, camera_forward: np.ndarray) -> np.ndarray:
    """(T, J, 3) metres, Z up, and (T, 2) the camera's forward direction on the floor -> (T,) degrees the
    line from the ankles' midpoint to the neck tilts along the camera's depth: positive when the top
    leans away from the camera, negative towards it."""
    axis = body_axis(p)
    along = (axis[:, :2] * camera_forward).sum(axis=-1)
    return np.degrees(np.arctan2(along, axis[:, 2]))


def articulated_distance(raw: np.ndarray, refined: np.ndarray) -> float:
    """(T, J, 3) x 2 -> mean joint distance (m) between the pelvis-relative poses once each raw frame is
    turned onto the refined one (the best rotation about the pelvis): what the refiner changed in the
    pose itself, apart from how the whole body is tilted or turned."""
    from scipy.spatial.transform import Rotation

    a, b = raw - raw[:, :1], refined - refined[:, :1]
    distances = []
    for x, y in zip(a, b):
        turn, _ = Rotation.align_vectors(y[1:], x[1:])
        distances.append(np.linalg.norm(turn.apply(x) - y, axis=-1).mean())
    return float(np.mean(distances))


def draw_strip(name: str, raw: np.ndarray, refined: np.ndarray, fps: float, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from datagen.skeleton import JOINT_INDEX, PARENTS

    T = len(raw)
    frames = np.linspace(0, T - 1, STRIP_FRAMES).round().astype(int)
    fig = plt.figure(figsize=(2.0 * STRIP_FRAMES, 9.0))
    grid = fig.add_gridspec(4, STRIP_FRAMES, height_ratios=[1, 1, 1, 0.8])
    rows = (  # (label, [(positions, colour)], horizontal axis: 0 x from the camera, 1 y its depth)
        ("raw", [(raw, "#969696")], 0),
        ("refined", [(refined, "#cb181d")], 0),
        ("side: both", [(raw, "#969696"), (refined, "#cb181d")], 1),
    )
    for row, (label, figures, across) in enumerate(rows):
        for k, t in enumerate(frames):
            ax = fig.add_subplot(grid[row, k])
            for p, colour in figures:
                centre = p[t, 0]
                for j, parent in enumerate(PARENTS):
                    if parent >= 0:
                        seg = p[t, [parent, j]] - centre
                        ax.plot(seg[:, across], seg[:, 2], color=colour, lw=1.6)
            ax.set_xlim(-1.0, 1.0)
            ax.set_ylim(-1.1, 1.0)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if row == 0:
                ax.set_title(f"frame {t + 1}", fontsize=8)
            if k == 0:
                ax.set_ylabel(label)
    ax = fig.add_subplot(grid[3, :])
    wrist = JOINT_INDEX["right_wrist"]
    time = np.arange(T) / fps
    for label, p, colour in (("raw", raw, "#969696"), ("refined", refined, "#cb181d")):
        ax.plot(time, p[:, wrist, 2] - p[:, 0, 2], color=colour, lw=1.0, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("right wrist above pelvis (m)")
    ax.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{name}: raw (MediaPipe, fitted) and refined", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def distance_split(raw: np.ndarray, refined: np.ndarray) -> dict[str, float]:
    """(T, J, 3) x 2 metres -> the raw-to-refined distance (mm): all of it, the pose's share (joints
    relative to the pelvis), the pelvis's (where the actor is) and the pose without the body's tilt."""
    return {
        "mean_distance_mm": float(1000 * np.linalg.norm(refined - raw, axis=-1).mean()),
        "pose_distance_mm": float(
            1000 * np.linalg.norm((refined - refined[:, :1]) - (raw - raw[:, :1]), axis=-1).mean()
        ),
        "pelvis_distance_mm": float(1000 * np.linalg.norm(refined[:, 0] - raw[:, 0], axis=-1).mean()),
        # the estimator's depth leans a body the refiner stands upright, which moves the feet most
        "articulated_distance_mm": 1000 * articulated_distance(raw, refined),
    }


def tilted_along_depth(q: np.ndarray, degrees: float, camera_forward: np.ndarray) -> np.ndarray:
    """(T, 24, 4) quat_wxyz local rotations -> the same with the whole body turned about the pelvis by
    ``degrees`` along the camera's depth ((T, 2) forward on the floor), in ``depth_lean_deg``'s sign
    (positive: the top away from the camera): an estimate stage that took a lean out first."""
    from scipy.spatial.transform import Rotation

    right = np.stack([camera_forward[:, 1], -camera_forward[:, 0], np.zeros(len(camera_forward))], axis=-1)
    # a turn about the camera's right axis by +a takes the top towards the camera
    turn = Rotation.from_rotvec(-np.radians(degrees) * right)
    out = q.copy()
    out[:, 0] = (turn * Rotation.from_quat(q[:, 0][:, [1, 2, 3, 0]])).as_quat()[:, [3, 0, 1, 2]]
    return out


def heldout_reference(refiner, shards: Path) -> dict[str, dict[str, float]]:
    """The footage's figures on a set with the truth: per category and "all", frame-weighted, the
    raw-to-refined distance split (``distance_split``), the MPJPE of raw and refined (mm), the body's
    lean from upright (raw, refined, truth) and the median depth lean of raw and refined minus the
    truth's on the frames where the truth stands (``depth_lean_deg``)."""
    from datagen.metrics import mpjpe
    from trainer.train.dataset import load_shards

    data = load_shards(
        [str(shards)], refusal="refusing to measure on it (`datagen shards check` lists every bad shard)"
    )
    rows: dict[str, list[tuple[dict[str, float], int]]] = {}
    lean_errors: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for clip in data.clips:
        q, root = refiner.refine(
            clip.noisy_q,
            clip.noisy_root,
            data.fps,
            clip.confidence,
            offsets=clip.rest_offsets,
            camera_forward=clip.camera_forward,
            estimator=clip.estimator,
        )  # as trainer eval runs it: foot lock on the clip's own body
        raw = joint_positions(clip.noisy_q, clip.noisy_root, clip.rest_offsets)
        refined = joint_positions(q, root, clip.rest_offsets)
        truth = joint_positions(clip.clean_q, clip.clean_root, clip.rest_offsets)
        row = distance_split(raw, refined) | {
            "raw_mpjpe_mm": mpjpe(raw, truth),
            "refined_mpjpe_mm": mpjpe(refined, truth),
            "lean_raw_deg": body_lean_deg(raw),
            "lean_refined_deg": body_lean_deg(refined),
            "lean_truth_deg": body_lean_deg(truth),
        }
        for key in (clip.category, "all"):
            rows.setdefault(key, []).append((row, clip.num_frames))
        if clip.camera_forward is not None:
            standing = np.degrees(np.arccos(np.clip(upright_cosine(truth), -1.0, 1.0))) < 12.0
            truth_lean = depth_lean_deg(truth, clip.camera_forward)
            errors = tuple((depth_lean_deg(p, clip.camera_forward) - truth_lean)[standing] for p in (raw, refined))
            for key in (clip.category, "all"):
                lean_errors.setdefault(key, []).append(errors)
    out = {}
    for key in sorted(rows, key=lambda k: (k == "all", k)):
        weights = [frames for _, frames in rows[key]]
        out[key] = {
            name: float(np.average([r[name] for r, _ in rows[key]], weights=weights)) for name in rows[key][0][0]
        }
        out[key]["clips"] = len(rows[key])
        if lean_errors.get(key):
            raw_err, refined_err = (np.concatenate(parts) for parts in zip(*lean_errors[key]))
            if len(raw_err):
                out[key]["standing_frames"] = len(raw_err)
                out[key]["depth_lean_error_raw_deg"] = float(np.median(raw_err))
                out[key]["depth_lean_error_refined_deg"] = float(np.median(refined_err))
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", nargs="?", help="a run folder or checkpoint (default: the shipped refiner)")
    parser.add_argument("--work", type=Path, default=ROOT / "build" / "footage")
    parser.add_argument("--footage", type=Path, default=FOOTAGE)
    parser.add_argument(
        "--heldout",
        type=Path,
        default=ROOT / "data" / "heldout",
        help="shards with the truth to measure the same figures on (default: data/heldout; 'none' to skip)",
    )
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--save", action="store_true", help="write benchmarks/footage.json and the strips")
    args = parser.parse_args()
    if str(args.heldout) != "none" and not args.heldout.is_dir():  # before any video is estimated
        print(f"benchmarks/footage.py: --heldout {args.heldout}: no such folder ('none' to skip it)", file=sys.stderr)
        return 2
    videos = sorted(args.footage.glob("*.mp4"))
    if not videos:
        print(f"benchmarks/footage.py: no videos in {args.footage} (../shared/footage is absent)", file=sys.stderr)
        return 2
    try:  # the floors' solver, before any video is estimated
        import cvxpy  # noqa: F401
    except ImportError:
        print(
            "benchmarks/footage.py: needs cvxpy: pip install -c constraints.txt 'mocap-refinery[test]'", file=sys.stderr
        )
        return 2
    from trainer.model import RefinerNetwork
    from trainer.refine.motion_input import load_input
    from trainer.refine.refiner import Refiner

    refiner = Refiner.load(args.checkpoint)
    identity = Refiner(RefinerNetwork(refiner.network.config), refiner.window, refiner.fps, causal=False)
    out = {"benchmark": "footage", "checkpoint": refiner.path, "videos": {}}
    if str(args.heldout) != "none":
        out["heldout_reference"] = {"shards": str(args.heldout), "categories": heldout_reference(refiner, args.heldout)}
    for video in videos:
        stream = args.work / f"{video.stem}.h5"
        if not stream.is_file():
            args.work.mkdir(parents=True, exist_ok=True)
            command = [sys.executable, "-m", "datagen", "estimate", "--video", str(video), "--out", str(stream)]
            subprocess.run(command, check=True, capture_output=True, text=True)
        (clip,) = load_input(stream)
        forward = clip.camera_forward if clip.camera_forward is not None else np.tile([0.0, 1.0], (clip.num_frames, 1))

        def refined_positions(q: np.ndarray) -> np.ndarray:
            """The refiner on the clip's stream with its rotations ``q``, as trainer refine runs it."""
            q, root = refiner.refine(
                q,
                clip.root_translation,
                clip.fps,
                clip.confidence,
                offsets=clip.offsets,
                camera_forward=clip.camera_forward,
                estimator=clip.estimator,
            )
            return joint_positions(q, root, clip.offsets)

        raw = joint_positions(clip.rotations_quat_wxyz, clip.root_translation, clip.offsets)
        refined = refined_positions(clip.rotations_quat_wxyz)
        path_only = joint_positions(
            *identity.refine(clip.rotations_quat_wxyz, clip.root_translation, clip.fps, clip.confidence), clip.offsets
        )
        row = {
            "frames": clip.num_frames,
            "fps": clip.fps,
            "detected": float((clip.confidence.max(axis=1) > 0).mean()),
            "jitter_raw_m_s2": mean_acceleration(raw, clip.fps),
            "jitter_refined_m_s2": mean_acceleration(refined, clip.fps),
            **distance_split(raw, refined),
            "lean_raw_deg": body_lean_deg(raw),
            "lean_refined_deg": body_lean_deg(refined),
            # a level camera's ground frame looks along +Y
            "depth_lean_raw_deg": float(np.median(depth_lean_deg(raw, forward))),
            "depth_lean_refined_deg": float(np.median(depth_lean_deg(refined, forward))),
            "limb_speed_ratio": limb_speed(refined) / max(limb_speed(raw), 1e-12),
        }
        row["jitter_ratio"] = row["jitter_refined_m_s2"] / max(row["jitter_raw_m_s2"], 1e-12)
        row["identity_jitter_ratio"] = mean_acceleration(path_only, clip.fps) / max(row["jitter_raw_m_s2"], 1e-12)
        row["identity_mean_distance_mm"] = float(1000 * np.linalg.norm(path_only - raw, axis=-1).mean())
        # The least distance any stream (refiner or filter, skeleton or not) can keep at the jitter bar's jitter
        # and at the refined stream's own: the part of the distance that removing the jitter costs.
        row["least_distance_at_jitter_bar_mm"] = 1000 * least_distance_at_jitter(raw, JITTER_BAR)[0]
        row["least_distance_at_refined_jitter_mm"] = 1000 * least_distance_at_jitter(raw, row["jitter_ratio"])[0]
        # the same for the pose alone (pelvis-relative, its own jitter): a bar on the pose's share would face this
        pose = raw - raw[:, :1]
        row["least_pose_distance_at_jitter_bar_mm"] = 1000 * least_distance_at_jitter(pose, JITTER_BAR)[0]
        # What an estimate stage that took the lean out first would leave: the raw stream stood up by the
        # held-out set's median estimator lean, and by the video's whole lean.
        removals = {"video's whole lean": -row["depth_lean_raw_deg"]}
        held_out = out.get("heldout_reference", {}).get("categories", {}).get("all", {})
        if "depth_lean_error_raw_deg" in held_out:
            removals["held-out median estimator lean"] = -held_out["depth_lean_error_raw_deg"]
        row["lean_removed_first"] = []
        for removed_by, degrees in sorted(removals.items(), key=lambda item: abs(item[1])):
            q = tilted_along_depth(clip.rotations_quat_wxyz, degrees, forward)
            stood = joint_positions(q, clip.root_translation, clip.offsets)
            stood_refined = refined_positions(q)
            row["lean_removed_first"].append(
                {
                    "removed": removed_by,
                    "tilt_deg": degrees,
                    "depth_lean_raw_deg": float(np.median(depth_lean_deg(stood, forward))),
                    "depth_lean_refined_deg": float(np.median(depth_lean_deg(stood_refined, forward))),
                    "mean_distance_mm": float(1000 * np.linalg.norm(stood_refined - stood, axis=-1).mean()),
                }
            )
        out["videos"][video.stem] = row
        if args.save:
            draw_strip(video.stem, raw, refined, clip.fps, ROOT / "docs" / "images" / f"footage_{video.stem}.png")
    if args.save:
        (ROOT / "benchmarks" / "footage.json").write_text(json.dumps(out, indent=1) + "\n")
    if args.json:
        print(json.dumps(out, indent=1))
    else:
        for name, row in out["videos"].items():
            print(
                f"{name}: jitter {row['jitter_raw_m_s2']:.2f} -> {row['jitter_refined_m_s2']:.2f} m/s^2 "
                f"({row['jitter_ratio']:.2f}x), raw-to-refined {row['mean_distance_mm']:.1f} mm (pose "
                f"{row['pose_distance_mm']:.1f}, pelvis {row['pelvis_distance_mm']:.1f}, the pose without the "
                f"body's tilt {row['articulated_distance_mm']:.1f}; lean {row['lean_raw_deg']:.1f} -> "
                f"{row['lean_refined_deg']:.1f} deg; along the camera's depth {row['depth_lean_raw_deg']:+.1f} -> "
                f"{row['depth_lean_refined_deg']:+.1f}), "
                f"limb speed {row['limb_speed_ratio']:.2f}x raw, {row['frames']} frames (the path alone, an "
                f"untrained network: {row['identity_jitter_ratio']:.2f}x, {row['identity_mean_distance_mm']:.1f} mm)"
            )
            print(
                f"  the least raw-to-refined distance any stream can keep: {row['least_distance_at_jitter_bar_mm']:.1f} mm "
                f"at {JITTER_BAR}x raw jitter, {row['least_distance_at_refined_jitter_mm']:.1f} mm at the refined "
                f"{row['jitter_ratio']:.2f}x; the pose alone {row['least_pose_distance_at_jitter_bar_mm']:.1f} mm at "
                f"{JITTER_BAR}x its jitter"
            )
            for removal in row["lean_removed_first"]:
                print(
                    f"  the {removal['removed']} taken out first ({removal['tilt_deg']:+.1f} deg): raw-to-refined "
                    f"{removal['mean_distance_mm']:.1f} mm, depth lean {removal['depth_lean_raw_deg']:+.1f} -> "
                    f"{removal['depth_lean_refined_deg']:+.1f}"
                )
        if "heldout_reference" in out:
            print(f"the same on {out['heldout_reference']['shards']} (the truth known; depth lean minus the truth's):")
            for name, row in out["heldout_reference"]["categories"].items():
                lean = (
                    f"; depth lean error {row['depth_lean_error_raw_deg']:+.1f} -> {row['depth_lean_error_refined_deg']:+.1f}"
                    f" deg on {row['standing_frames']} standing frames"
                    if "standing_frames" in row
                    else ""
                )
                print(
                    f"  {name} ({row['clips']} clips): raw-to-refined {row['mean_distance_mm']:.1f} mm (pose "
                    f"{row['pose_distance_mm']:.1f}, pelvis {row['pelvis_distance_mm']:.1f}, without the tilt "
                    f"{row['articulated_distance_mm']:.1f}); MPJPE raw {row['raw_mpjpe_mm']:.1f} -> refined "
                    f"{row['refined_mpjpe_mm']:.1f}; lean {row['lean_raw_deg']:.1f} -> {row['lean_refined_deg']:.1f} "
                    f"deg (truth {row['lean_truth_deg']:.1f}){lean}"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
