"""``trainer refine`` and the Refiner API: identity in every format, seamless windows, resampling,
the estimator adapters, a causal stream that never reads ahead, and bad input refused clearly."""

import json
import pickle
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
import torch

from datagen.kinematics import forward_kinematics
from datagen.motion.bvh import read_bvh
from datagen.rotations import quat_wxyz_to_matrix
from datagen.shards import ShardWriter, read_shard
from datagen.shards.example import example_clip
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, canonical_rest_offsets
from tests.fixtures.runs import save_network
from tests.fixtures.shards import write_example_shard
from trainer.cli import main as trainer_main
from trainer.config import PRESETS
from trainer.model import RefinerNetwork
from trainer.refine.motion_input import InputError, load_input
from trainer.refine.refiner import CheckpointError, Refiner
from trainer.refine.smpl_layout import smpl24_to_smpl


def perturbed(config, seed=0, scale=0.05):
    """A network whose heads are not zero (so it changes its input) and whose output does not
    depend on the absolute frame index (so a seam can only come from the window cut)."""
    torch.manual_seed(seed)
    net = RefinerNetwork(config)
    with torch.no_grad():
        for head in (net.rotation_head, net.root_head):
            head.weight.normal_(0, scale)
        net.time_embedding.zero_()
    return net.eval()


def positions(q, root, offsets=None):
    return forward_kinematics(q, canonical_rest_offsets() if offsets is None else offsets, root).positions


def test_identity_checkpoint_leaves_input_unchanged_in_every_format(identity_run, pairs_shard, tmp_path):
    clip = read_shard(pairs_shard)[1][0]
    q, root = clip.noisy.rotations_quat_wxyz.astype(np.float64), clip.noisy.root_translation.astype(np.float64)
    want = positions(q, root)
    for _fmt, name in (("h5", "out.h5"), ("npz", "out.npz"), ("bvh", "out.bvh"), ("usd", "out.usda")):
        assert trainer_main(["refine", str(identity_run), str(pairs_shard), "--out", str(tmp_path / name)]) == 0
    # h5: the refined stream is the input, the clean motion kept, the estimator marked.
    header, (out,) = read_shard(tmp_path / "out.h5")
    assert header.kind == "pairs" and out.estimator_name.endswith("+refiner")
    assert np.abs(out.noisy.root_translation - root).max() < 1e-5
    assert np.abs(positions(out.noisy.rotations_quat_wxyz, out.noisy.root_translation) - want).max() < 1e-5
    np.testing.assert_array_equal(out.clean.root_translation, clip.clean.root_translation)
    # npz: AMASS layout, read back by the AMASS adapter.
    with np.load(tmp_path / "out.npz") as f:
        assert f["poses"].shape == (70, 72) and f["trans"].shape == (70, 3) and float(f["mocap_framerate"]) == 30.0
    (back,) = load_input(tmp_path / "out.npz")
    assert back.layout == "amass"
    assert np.abs(positions(back.rotations_quat_wxyz, back.root_translation) - want).max() < 1e-5
    # bvh: through the motion importer.
    (bvh,) = load_input(tmp_path / "out.bvh")
    assert bvh.fps == pytest.approx(30.0) and bvh.num_frames == 70
    assert np.abs(positions(bvh.rotations_quat_wxyz, bvh.root_translation, bvh.offsets) - want).max() < 1e-3
    # usd: compliant, 24 joints, one time sample per frame, joints where FK puts them.
    from pxr import Usd, UsdSkel

    from trainer.refine.usd_skel import validation_errors

    assert validation_errors(tmp_path / "out.usda") == []
    stage = Usd.Stage.Open(str(tmp_path / "out.usda"))
    assert stage.GetTimeCodesPerSecond() == 30.0 and UsdGeom_up(stage) == "Z"
    skeleton = UsdSkel.Skeleton(stage.GetPrimAtPath("/Refined/Skeleton"))
    query = UsdSkel.Cache().GetSkelQuery(skeleton)
    assert len(query.GetJointOrder()) == 24
    animation = UsdSkel.Animation(stage.GetPrimAtPath("/Refined/Motion"))
    assert animation.GetRotationsAttr().GetNumTimeSamples() == 70
    for t in (0, 33, 69):
        world = query.ComputeJointSkelTransforms(Usd.TimeCode(t))
        got = np.array([list(m.ExtractTranslation()) for m in world])
        assert np.abs(got - want[t]).max() < 1e-4


def UsdGeom_up(stage):
    from pxr import UsdGeom

    return UsdGeom.GetStageUpAxis(stage)


def test_blender_reads_the_refined_bvh_where_the_refiner_put_it(identity_run, pairs_shard, tmp_path):
    out = tmp_path / "refined.bvh"
    assert trainer_main(["refine", str(identity_run), str(pairs_shard), "--out", str(out)]) == 0
    seen_path = tmp_path / "blender.json"
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "datagen.render.bvh_import",
            str(out),
            "--frames",
            "0",
            "35",
            "69",
            "--out",
            str(seen_path),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    seen = json.loads(seen_path.read_text())
    clip = read_shard(pairs_shard)[1][0]
    want = positions(clip.noisy.rotations_quat_wxyz, clip.noisy.root_translation)[[0, 35, 69]]
    order = [JOINT_INDEX[n] for n in seen["joint_names"]]
    assert np.abs(np.asarray(seen["positions"]) - want[:, order]).max() < 1e-3


def seam_jump(root: np.ndarray, seams: list[int]) -> float:
    """The largest second difference of the root translation at the given frames."""
    acc = np.abs(root[2:] - 2 * root[1:-1] + root[:-2]).max(axis=-1)
    return float(max(acc[s - 2 : s + 1].max() for s in seams))


def test_foot_lock_is_on_by_default_and_no_foot_lock_leaves_the_networks_output(pairs_shard, tmp_path, capsys):
    """An identity network whose contact head calls both feet planted on every frame: by default the
    feet are pinned (the root moves in xy and the legs change, nothing else does); --no-foot-lock
    returns the input exactly."""
    network = RefinerNetwork(PRESETS["tiny"].model)
    with torch.no_grad():
        network.contact_head.bias.fill_(4.0)
    run = save_network(tmp_path / "planted", network, PRESETS["tiny"])
    outputs = {}
    for name, options in (("locked", []), ("unlocked", ["--no-foot-lock"])):
        out = tmp_path / f"{name}.npz"
        assert trainer_main(["refine", str(run), str(pairs_shard), "--out", str(out), "--json", *options]) == 0
        assert json.loads(capsys.readouterr().out)["clips"][0]["foot_lock"] is (name == "locked")
        outputs[name] = load_input(out, "amass")[0]
    clip = load_input(pairs_shard)[0]
    np.testing.assert_allclose(outputs["unlocked"].rotations_quat_wxyz, clip.rotations_quat_wxyz, atol=1e-6)
    np.testing.assert_allclose(outputs["unlocked"].root_translation, clip.root_translation, atol=1e-6)
    np.testing.assert_allclose(outputs["locked"].root_translation[:, 2], clip.root_translation[:, 2], atol=1e-6)
    locked = outputs["locked"].rotations_quat_wxyz
    legs = [JOINT_INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("hip", "knee", "ankle")]
    others = [j for j in range(len(JOINT_NAMES)) if j not in legs]
    np.testing.assert_allclose(
        np.abs(np.sum(locked[:, others] * clip.rotations_quat_wxyz[:, others], -1)), 1, atol=1e-6
    )
    toe = JOINT_INDEX["left_foot"]
    travel = lambda q, root: np.ptp(positions(q, root, clip.offsets)[:, toe, :2], axis=0).max()  # noqa: E731
    assert travel(locked, outputs["locked"].root_translation) < 0.5 * travel(
        clip.rotations_quat_wxyz, clip.root_translation
    )  # pinned as far as the root and the leg reach


def test_the_actor_stays_where_the_estimator_put_them_unless_asked(pairs_shard, tmp_path, capsys):
    """A network whose root head moves every frame 0.3 m: by default that slow correction is given
    back (the root keeps the input's placement) while the fast part of the root's refinement, the
    low-pass taking out its jitter, stays; --move-root keeps the whole correction."""
    config = replace(PRESETS["tiny"].model, output_sigma=2.0)
    network = RefinerNetwork(config)
    with torch.no_grad():
        network.root_head.bias.copy_(torch.tensor([0.3, -0.2, 0.0]))
    refiner = Refiner(network, window=16, fps=30.0, causal=False)
    clip = example_clip(1, num_frames=120, seed=3)
    q = clip.clean.rotations_quat_wxyz.astype(np.float64)
    rng = np.random.default_rng(0)
    jittery = clip.clean.root_translation + rng.normal(0, 0.02, (120, 3))
    kept = refiner.refine(q, jittery, foot_lock=False)[1]
    moved = refiner.refine(q, jittery, foot_lock=False, keep_placement=False)[1]
    acceleration = lambda r: np.abs(np.diff(r, n=2, axis=0)).mean()  # noqa: E731
    assert acceleration(kept) < 0.3 * acceleration(jittery)  # the fast part of the refinement stays
    np.testing.assert_allclose(kept.mean(axis=0), jittery.mean(axis=0), atol=0.01)  # where the actor stands
    shift = lambda root, source: np.linalg.norm((root - source)[:, :2], axis=-1).mean()  # noqa: E731
    assert shift(moved, jittery) > 0.25  # 0.36 m in each window's own (turned) frame
    run = save_network(tmp_path / "mover", network, replace(PRESETS["tiny"], model=config))
    roots = {}
    for name, options in (("kept", []), ("moved", ["--move-root"])):
        out = tmp_path / f"{name}.npz"
        assert trainer_main(["refine", str(run), str(pairs_shard), "--out", str(out), "--json", *options]) == 0
        capsys.readouterr()
        roots[name] = load_input(out, "amass")[0].root_translation
    source = load_input(pairs_shard)[0].root_translation
    assert np.abs((roots["kept"] - source).mean(axis=0)).max() < 0.02
    assert shift(roots["moved"], source) > 0.25


def test_long_clips_are_refined_without_seams():
    config = replace(PRESETS["tiny"], data=replace(PRESETS["tiny"].data, window=32))
    refiner = Refiner(perturbed(config.model), window=32, fps=30.0, causal=False)
    clip = example_clip(1, num_frames=300, seed=2)
    q, root = clip.clean.rotations_quat_wxyz.astype(np.float64), clip.clean.root_translation.astype(np.float64)
    faded = refiner.refine(q, root, overlap=0.5)[1]
    cut = refiner.refine(q, root, overlap=0.0)[1]
    whole = Refiner(refiner.network, window=300, fps=30.0, causal=False).refine(q, root)[1]
    seams = list(range(32, 288, 32))
    smooth = np.abs(whole[2:] - 2 * whole[1:-1] + whole[:-2]).max()
    assert seam_jump(cut, seams) > 3 * smooth  # the cuts are visible without the cross-fade ...
    assert seam_jump(faded, seams) < 0.5 * seam_jump(cut, seams)  # ... and gone with it
    assert np.abs(faded[2:] - 2 * faded[1:-1] + faded[:-2]).max() < 3 * smooth


def test_other_frame_rates_are_resampled_in_and_out(identity_run):
    refiner = Refiner.load(identity_run)
    clip = example_clip(2, num_frames=120, fps=60.0, seed=4)
    q, root = clip.clean.rotations_quat_wxyz.astype(np.float64), clip.clean.root_translation.astype(np.float64)
    out_q, out_root = refiner.refine(q, root, fps=60.0)
    assert out_q.shape == q.shape and out_root.shape == root.shape
    # 60 -> 30 -> 60 fps through the identity loses only what 30 fps cannot hold.
    assert np.abs(positions(out_q, out_root) - positions(q, root)).max() < 0.02


def test_causal_stream_never_reads_future_frames():
    config = replace(PRESETS["tiny"].model, causal=True)
    refiner = Refiner(perturbed(config, seed=1), window=16, fps=30.0, causal=True)
    clip = example_clip(3, num_frames=40, seed=5)
    q, root = clip.noisy.rotations_quat_wxyz.astype(np.float64), clip.noisy.root_translation.astype(np.float64)
    base_q, base_root = refiner.stream().run(q, root)
    t = 25
    q2, root2 = q.copy(), root.copy()
    q2[t + 1 :, 4] = [0.0, 1.0, 0.0, 0.0]  # a knee turned half round from frame t+1 on
    root2[t + 1 :] += [0.3, -0.2, 0.1]
    new_q, new_root = refiner.stream().run(q2, root2)
    np.testing.assert_array_equal(new_q[: t + 1], base_q[: t + 1])
    np.testing.assert_array_equal(new_root[: t + 1], base_root[: t + 1])
    assert np.abs(new_root[t + 1] - base_root[t + 1]).max() > 0.05  # frame t+1 itself does change
    # A window of history past the stream's bound is forgotten: the output is fixed-cost.
    stream = refiner.stream(history=8)
    for k in range(12):
        stream.push(q[k], root[k])
    assert len(stream.frames) == 8


def test_non_causal_checkpoints_refuse_to_stream(identity_run, pairs_shard, tmp_path, capsys):
    with pytest.raises(CheckpointError, match="not a causal model"):
        Refiner.load(identity_run).stream()
    assert (
        trainer_main(["refine", str(identity_run), str(pairs_shard), "--out", str(tmp_path / "x.bvh"), "--causal"]) == 2
    )
    assert "not a causal model" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# Estimator layouts, built from a known smpl24 motion.


@pytest.fixture(scope="module")
def known_motion():
    clip = example_clip(5, num_frames=30, seed=6)
    return clip.clean.rotations_quat_wxyz.astype(np.float64), clip.clean.root_translation.astype(np.float64)


def assert_same_motion(loaded, q, root, grounded=False):
    got = loaded.rotations_quat_wxyz
    assert np.abs(quat_wxyz_to_matrix(got) - quat_wxyz_to_matrix(q)).max() < 1e-6
    delta = loaded.root_translation - root
    if grounded:  # the camera frame knows no floor: only the height shifts, by one constant
        assert np.abs(delta[:, :2]).max() < 1e-6 and np.ptp(delta[:, 2]) < 1e-6
    else:
        assert np.abs(delta).max() < 1e-6


def to_matrices(poses):
    from datagen.rotations import axis_angle_to_matrix

    return axis_angle_to_matrix(poses.reshape(len(poses), -1, 3))


def test_amass_npz_with_smpl_and_smplh_poses(known_motion, tmp_path):
    q, root = known_motion
    poses, trans = smpl24_to_smpl(q, root, "z")
    np.savez(tmp_path / "smpl.npz", poses=poses, trans=trans, mocap_framerate=30.0)
    assert_same_motion(load_input(tmp_path / "smpl.npz")[0], q, root)
    # SMPL-H: 52 joints, fingers after the 22 body joints; the hands are left at rest.
    smplh = np.concatenate([poses[:, :66], np.full((len(poses), 90), 0.3)], axis=1)
    np.savez(tmp_path / "smplh.npz", poses=smplh, trans=trans, mocap_frame_rate=120.0)
    (clip,) = load_input(tmp_path / "smplh.npz")
    assert clip.fps == 120.0
    body = [j for j in range(24) if JOINT_NAMES[j] not in ("left_hand", "right_hand")]
    assert np.abs(quat_wxyz_to_matrix(clip.rotations_quat_wxyz)[:, body] - quat_wxyz_to_matrix(q)[:, body]).max() < 1e-6


def test_camera_and_world_frame_estimator_layouts(known_motion, tmp_path):
    q, root = known_motion
    root = root + [0.0, 5.0, 0.0]  # in front of the camera
    cam_poses, cam_trans = smpl24_to_smpl(q, root, "-y")
    world_poses, world_trans = smpl24_to_smpl(q, root, "y")
    mats = to_matrices(cam_poses)
    # HMR 2.0: rotation matrices and pred_cam_t, camera frame (Y down).
    with open(tmp_path / "hmr2.pkl", "wb") as f:
        pickle.dump({"global_orient": mats[:, :1], "body_pose": mats[:, 1:], "pred_cam_t": cam_trans}, f)
    assert_same_motion(load_input(tmp_path / "hmr2.pkl")[0], q, root, grounded=True)
    # TRAM: all 24 matrices and (T, 1, 3) translations.
    np.savez(tmp_path / "tram.npz", pred_rotmat=mats, pred_trans=cam_trans[:, None])
    assert_same_motion(load_input(tmp_path / "tram.npz")[0], q, root, grounded=True)
    # WHAM: per-track dicts with camera and world outputs.
    with open(tmp_path / "wham.pkl", "wb") as f:
        pickle.dump(
            {
                0: {
                    "pose": cam_poses,
                    "trans": cam_trans,
                    "pose_world": world_poses,
                    "trans_world": world_trans,
                    "betas": np.zeros((30, 10)),
                }
            },
            f,
        )
    (world,) = load_input(tmp_path / "wham.pkl")
    assert world.layout == "wham"
    assert_same_motion(world, q, root)
    assert_same_motion(load_input(tmp_path / "wham.pkl", frame="camera")[0], q, root, grounded=True)
    # VIBE: weak-perspective camera (s, tx, ty) with a 5000 px focal length on a 224 px crop.
    s = 2 * 5000.0 / (224.0 * cam_trans[:, 2])
    with open(tmp_path / "vibe.pkl", "wb") as f:
        pickle.dump({1: {"pose": cam_poses, "pred_cam": np.stack([s, cam_trans[:, 0], cam_trans[:, 1]], -1)}}, f)
    assert_same_motion(load_input(tmp_path / "vibe.pkl")[0], q, root, grounded=True)
    # --up overrides a layout's axes: the world-frame arrays read as HMR 2.0 with --up y.
    wmats = to_matrices(world_poses)
    np.savez(tmp_path / "world.npz", global_orient=wmats[:, 0], body_pose=wmats[:, 1:], transl=world_trans)
    assert_same_motion(load_input(tmp_path / "world.npz", up="y")[0], q, root)


def test_the_readme_refine_commands_with_every_input_flag(identity_run, known_motion, tmp_path, capsys):
    """Each estimator file through `trainer refine` with the flags the README shows; the identity
    checkpoint must hand back the motion the file holds."""
    from trainer.refine.usd_skel import validation_errors

    q, root = known_motion
    poses, trans = smpl24_to_smpl(q, root, "z")
    np.savez(tmp_path / "clip.npz", poses=poses, trans=trans)  # no frame rate in the file: --fps gives it
    assert (
        trainer_main(
            [
                "refine",
                str(identity_run),
                str(tmp_path / "clip.npz"),
                "--out",
                str(tmp_path / "clip.bvh"),
                "--fps",
                "30",
                "--overlap",
                "0",
                "--json",
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["clips"][0]["frames"] == 30 and summary["clips"][0]["fps"] == 30.0
    assert read_bvh(tmp_path / "clip.bvh").num_frames == 30
    world_poses, world_trans = smpl24_to_smpl(q, root, "y")
    wmats = to_matrices(world_poses)
    np.savez(tmp_path / "world.npz", global_orient=wmats[:, 0], body_pose=wmats[:, 1:], transl=world_trans)
    assert (
        trainer_main(
            [
                "refine",
                str(identity_run),
                str(tmp_path / "world.npz"),
                "--layout",
                "hmr2",
                "--up",
                "y",
                "--out",
                str(tmp_path / "world.npz.out.npz"),
            ]
        )
        == 0
    )
    assert_same_motion(load_input(tmp_path / "world.npz.out.npz")[0], q, root)
    cam_poses, cam_trans = smpl24_to_smpl(q, root + [0.0, 5.0, 0.0], "-y")
    with open(tmp_path / "wham.pkl", "wb") as f:
        pickle.dump(
            {
                0: {"pose": cam_poses, "trans": cam_trans, "pose_world": world_poses, "trans_world": world_trans},
                1: {"pose": cam_poses, "trans": cam_trans, "pose_world": world_poses, "trans_world": world_trans},
            },
            f,
        )
    assert (
        trainer_main(
            [
                "refine",
                str(identity_run),
                str(tmp_path / "wham.pkl"),
                "--frame",
                "camera",
                "--out",
                str(tmp_path / "tracks"),
                "--format",
                "usd",
            ]
        )
        == 0
    )
    usds = sorted((tmp_path / "tracks").glob("*.usda"))
    assert len(usds) == 2 and all(validation_errors(u) == [] for u in usds)
    assert (
        trainer_main(["refine", str(identity_run), str(tmp_path / "clip.bvh"), "--out", str(tmp_path / "take.npz")])
        == 0
    )
    (take,) = load_input(tmp_path / "take.npz")
    assert take.num_frames == 30


@pytest.mark.parametrize(
    "fields, match",
    [
        ({"poses": np.zeros((10, 72)), "trans": np.zeros((10, 2)), "mocap_framerate": 30.0}, "'trans' shape"),
        ({"poses": np.zeros((10, 30)), "trans": np.zeros((10, 3)), "mocap_framerate": 30.0}, "'poses' shape"),
        ({"poses": np.zeros((0, 72)), "trans": np.zeros((0, 3)), "mocap_framerate": 30.0}, "zero frames"),
        ({"poses": np.full((10, 72), np.nan), "trans": np.zeros((10, 3)), "mocap_framerate": 30.0}, "'poses' has NaN"),
        (
            {"poses": np.zeros((10, 72)), "trans": np.full((10, 3), np.inf), "mocap_framerate": 30.0},
            "'trans' has NaN or inf",
        ),
        (
            {"poses": np.zeros((10, 72)), "trans": np.zeros((12, 3)), "mocap_framerate": 30.0},
            "disagree on the frame count",
        ),
        ({"poses": np.zeros((10, 72)), "trans": np.zeros((10, 3))}, "mocap_framerate"),
        ({"joints": np.zeros((10, 24, 3))}, "cannot tell the layout"),
        (
            {
                "global_orient": np.tile(np.eye(3), (10, 1, 1)),
                "body_pose": np.tile(np.eye(3), (10, 10, 1, 1)),
                "transl": np.zeros((10, 3)),
            },
            "'body_pose' has 10 joints, expected 21 or 23",
        ),
    ],
)
def test_bad_input_names_the_field(tmp_path, fields, match, identity_run, capsys):
    path = tmp_path / "bad.npz"
    np.savez(path, **fields)
    with pytest.raises(InputError, match=match):
        load_input(path)
    assert trainer_main(["refine", str(identity_run), str(path), "--out", str(tmp_path / "o.bvh")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "Traceback" not in err


def test_unknown_inputs_and_outputs_are_refused(identity_run, pairs_shard, tmp_path):
    (tmp_path / "clip.txt").write_text("not motion")
    with pytest.raises(InputError, match="unknown input type"):
        load_input(tmp_path / "clip.txt")
    with pytest.raises(InputError, match="no such file"):
        load_input(tmp_path / "missing.npz")
    assert trainer_main(["refine", str(identity_run), str(pairs_shard), "--out", str(tmp_path / "o.fbx")]) == 2


def test_incompatible_checkpoints_are_refused(tmp_path, pairs_shard):
    other = save_network(
        tmp_path / "other", RefinerNetwork(PRESETS["tiny"].model, num_joints=24), PRESETS["tiny"], skeleton="h36m17"
    )
    with pytest.raises(CheckpointError, match="skeleton 'h36m17'"):
        Refiner.load(other)
    wrong = save_network(
        tmp_path / "wrong", RefinerNetwork(replace(PRESETS["tiny"].model, d_model=64, feedforward=64)), PRESETS["tiny"]
    )
    with pytest.raises(CheckpointError, match="weights do not fit"):
        Refiner.load(wrong)
    (tmp_path / "junk.pt").write_bytes(b"\x00" * 64)
    with pytest.raises(ValueError, match="not a readable checkpoint"):
        Refiner.load(tmp_path / "junk.pt")


def test_several_clips_go_to_a_folder_or_one_shard(identity_run, tmp_path, capsys):
    path = tmp_path / "two.h5"
    with ShardWriter(path, fps=30.0, kind="stream") as writer:
        for i in range(2):
            c = example_clip(i, num_frames=20, seed=7)
            writer.add_clip(replace(c, clean=None))
    assert (
        trainer_main(["refine", str(identity_run), str(path), "--out", str(tmp_path / "bvhs"), "--format", "bvh"]) == 0
    )
    assert sorted(p.name for p in (tmp_path / "bvhs").iterdir()) == ["example-0000.bvh", "example-0001.bvh"]
    assert trainer_main(["refine", str(identity_run), str(path), "--out", str(tmp_path / "both.h5")]) == 0
    header, clips = read_shard(tmp_path / "both.h5")
    assert header.kind == "stream" and [c.clip_id for c in clips] == ["example-0000", "example-0001"]
    assert trainer_main(["refine", str(identity_run), str(path), "--out", str(tmp_path / "one.bvh")]) == 2
    # --clip picks one clip of the shard; an id the shard lacks is named with the ones it has.
    assert (
        trainer_main(
            ["refine", str(identity_run), str(path), "--clip", "example-0001", "--out", str(tmp_path / "one.bvh")]
        )
        == 0
    )
    assert read_bvh(tmp_path / "one.bvh").num_frames == 20
    assert (
        trainer_main(["refine", str(identity_run), str(path), "--clip", "nope", "--out", str(tmp_path / "x.bvh")]) == 2
    )
    assert "--clip nope: not in" in capsys.readouterr().err


def test_a_causal_run_streams_from_the_cli_and_is_scored_as_it_streams(tmp_path, pairs_shard):
    from trainer.evaluate.evaluation import evaluate_run
    from trainer.train.fit import fit

    shards = tmp_path / "shards"
    write_example_shard(shards / "s.h5", 12, num_frames=48, seed=8)
    tiny = PRESETS["tiny"]
    fit([shards], tmp_path / "run", replace(tiny, model=replace(tiny.model, causal=True)), max_steps=5)
    out = tmp_path / "streamed.npz"
    assert trainer_main(["refine", str(tmp_path / "run"), str(pairs_shard), "--out", str(out), "--causal"]) == 0
    (clip,) = load_input(out)
    (source,) = load_input(pairs_shard)
    assert clip.num_frames == source.num_frames
    # The file holds exactly what the stream gives frame by frame.
    q, root = (
        Refiner.load(tmp_path / "run")
        .stream()
        .run(source.rotations_quat_wxyz, source.root_translation, source.confidence)
    )
    assert np.abs(clip.root_translation - root).max() < 1e-5
    result = evaluate_run(tmp_path / "run", [shards], tmp_path / "report", "test", smoothnet_steps=2)
    assert result["refiner_mode"] == "causal stream"
    assert np.isfinite(result["metrics"]["refiner"]["all"]["mpjpe_mm"])


def test_trainer_ship_writes_a_checkpoint_and_card_that_load_and_match(identity_run, pairs_shard, tmp_path, capsys):
    from datagen.atomic_file import file_sha256
    from trainer.shipped_model import read_card

    notes = tmp_path / "notes.json"
    notes.write_text(json.dumps({"limits": ["an identity network: refines nothing"], "selection": "step 0"}))
    out = tmp_path / "shipped"
    args = ["ship", str(identity_run), "--corpus", str(pairs_shard.parent), "--notes", str(notes), "--out", str(out)]
    assert trainer_main([*args, "--json"]) == 0
    card = json.loads(capsys.readouterr().out)
    assert card == read_card(out) and card["sha256"] == file_sha256(out / "refiner.pt")
    assert card["corpus"]["categories"]["all"] == {"clips": 1, "frames": 70} and card["step"] == 0
    text = (out / "MODEL_CARD.md").read_text()
    assert card["sha256"] in text and "an identity network: refines nothing" in text
    state = torch.load(out / "refiner.pt", weights_only=False)
    assert "optimizer" not in state and "model" in state  # slimmed to what refining needs
    q = example_clip(0, num_frames=40, seed=3).noisy
    rotations, _ = Refiner.load(out / "refiner.pt").refine(q.rotations_quat_wxyz, q.root_translation)
    np.testing.assert_allclose(rotations, q.rotations_quat_wxyz, atol=1e-6)


def test_trainer_ship_refuses_a_report_of_another_split_as_the_cards_heldout_table(
    identity_run, pairs_shard, tmp_path, capsys
):
    report = tmp_path / "report"
    report.mkdir()
    (report / "metrics.json").write_text(json.dumps({"split": "test", "methods": [], "metrics": {}}))
    out = tmp_path / "shipped"
    args = ["ship", str(identity_run), "--corpus", str(pairs_shard.parent), "--heldout-report", str(report)]
    assert trainer_main([*args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--heldout-report {report}: a report on the 'test' split" in err and "--split heldout" in err
    assert not out.exists()  # refused before anything is written


def test_refine_without_a_checkpoint_uses_the_shipped_refiner(pairs_shard, tmp_path, capsys):
    """`trainer refine INPUT --out OUT` refines with the package's model; an install without one says so."""
    from trainer.shipped_model import SHIPPED_DIR

    code = trainer_main(["refine", str(pairs_shard), "--out", str(tmp_path / "out.bvh"), "--json"])
    captured = capsys.readouterr()
    if not (SHIPPED_DIR / "refiner.pt").is_file():
        assert code == 2 and "ships no trained refiner" in captured.err and "make model" in captured.err
        return
    assert code == 0 and json.loads(captured.out)["checkpoint"] == str(SHIPPED_DIR / "refiner.pt")
    assert (tmp_path / "out.bvh").is_file()


def test_refine_detail_gain_trades_smoothness_for_limb_speed(pairs_shard, tmp_path, capsys):
    """--detail-gain overrides the gain validation chose: the default is the model's own gain, a higher one
    keeps more limb motion (pelvis-relative joint speed up), 1 gives the network's output; the JSON and the
    h5 output record the gain and the model's root low-pass; a gain a config would refuse is refused,
    naming the allowed range."""
    from trainer.evaluate.evaluation import mean_joint_speed
    from trainer.shipped_model import SHIPPED_DIR

    if not (SHIPPED_DIR / "refiner.pt").is_file():
        pytest.skip("this install ships no trained refiner (make model)")
    model = Refiner.load().network.config
    model_gain = model.detail_gain
    clip = load_input(pairs_shard)[0]
    speeds = {}
    for name, options in (("model", []), ("same", ["--detail-gain", str(model_gain)]), ("one", ["--detail-gain", "1"]),
                          ("four", ["--detail-gain", "4", "--detail-sigma", "6"])):  # fmt: skip
        out = tmp_path / f"{name}.npz"
        code = trainer_main(["refine", str(pairs_shard), "--out", str(out), "--no-foot-lock", "--json", *options])
        assert code == 0
        detail = json.loads(capsys.readouterr().out)["detail"]
        refined = load_input(out, "amass")[0]
        speeds[name] = mean_joint_speed(refined.rotations_quat_wxyz, refined.root_translation, clip.offsets)
        if name == "four":
            assert detail == {"gain": 4.0, "sigma": 6.0, "root_sigma": model.root_sigma}
    assert speeds["same"] == pytest.approx(speeds["model"], rel=1e-6)
    assert speeds["one"] < speeds["model"] < speeds["four"]
    assert speeds["four"] > 1.1 * speeds["one"]
    out = tmp_path / "gain.h5"
    assert trainer_main(["refine", str(pairs_shard), "--out", str(out), "--detail-gain", "2"]) == 0
    capsys.readouterr()
    recorded = read_shard(out)[0].job["refine"]
    assert recorded["detail_gain"] == 2.0 and recorded["root_sigma"] == model.root_sigma
    assert trainer_main(["refine", str(pairs_shard), "--out", str(tmp_path / "x.bvh"), "--detail-gain", "5"]) == 2
    err = capsys.readouterr().err
    assert "[model] detail_gain = 5.0: allowed above 0 up to 4" in err and "--detail-gain" in err
    assert not (tmp_path / "x.bvh").exists()
