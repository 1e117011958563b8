"""The estimate stage on real renders: MediaPipe detects the rendered body, the fit lands
near the ground truth, and ``datagen estimate`` writes valid shards, resumably."""

import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from datagen.farm.job import job_for_preset, job_toml

pytest.importorskip("mediapipe")


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    """Two 24-frame clips at 256 px (the size MediaPipe needs), rendered by the local executor."""
    from datagen.scene.hdri import build_bank

    root = tmp_path_factory.mktemp("estimate")
    build_bank(root / "bank", count=4, width=128)
    text = job_toml(job_for_preset("tiny", str(root / "out")))
    text = text.replace("resolution = [128, 128]", "resolution = [256, 256]").replace(
        "clip_frames = 4", "clip_frames = 24"
    )
    text = text.replace('hdri_bank = "hdri_bank"', f'hdri_bank = "{root / "bank"}"')
    (root / "job.toml").write_text(text)
    result = subprocess.run(
        [sys.executable, "-m", "datagen", "render", "run", str(root / "job.toml")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return root


def estimate(*args):
    return subprocess.run(
        [sys.executable, "-m", "datagen", "estimate", *map(str, args), "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )


@pytest.fixture(scope="module")
def shards(rendered):
    result = estimate(rendered / "out", "--out", rendered / "shards")
    assert result.returncode == 0, result.stderr[-2000:]
    return rendered / "shards", json.loads(result.stdout)


@pytest.mark.slow
def test_mediapipe_finds_the_rendered_body_where_the_ground_truth_puts_it(shards):
    from datagen.estimate.blazepose import LANDMARK_INDEX
    from datagen.shards.reader import read_shard
    from datagen.skeleton import JOINT_INDEX

    folder, summary = shards
    assert summary["estimated"] == 2 and summary["detected_frames"] >= 0.9 * summary["frames"]
    _, clips = read_shard(folder / "shard-000000.h5")
    for clip in clips:
        for name in ("left_knee", "right_knee", "left_ankle", "right_ankle", "left_elbow", "right_elbow"):
            seen = clip.ground_truth_2d_visibility[:, JOINT_INDEX[name]] > 0
            if seen.sum() < 3:
                continue
            error = np.linalg.norm(
                clip.landmarks[seen, LANDMARK_INDEX[name], :2] - clip.ground_truth_2d[seen, JOINT_INDEX[name]], axis=-1
            )
            assert np.median(error) < 8.0, (clip.clip_id, name, np.median(error))  # pixels, of 256


@pytest.mark.slow
def test_the_fitted_pose_is_near_the_ground_truth(shards):
    """Measured on these renders: 57-97 mm root-aligned MPJPE, PA-MPJPE 18-71 mm."""
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import mpjpe, pa_mpjpe
    from datagen.shards.reader import read_shard

    folder, _ = shards
    _, clips = read_shard(folder / "shard-000000.h5")
    for clip in clips:
        clean = forward_kinematics(clip.clean.rotations_quat_wxyz, clip.rest_offsets, clip.clean.root_translation)
        noisy = forward_kinematics(clip.noisy.rotations_quat_wxyz, clip.canonical_offsets, clip.noisy.root_translation)
        assert mpjpe(noisy.positions, clean.positions) < 150.0, clip.clip_id
        assert pa_mpjpe(noisy.positions, clean.positions) < 110.0, clip.clip_id
        # The ground frame puts both streams under one camera: the pelvis is within a body height.
        assert np.linalg.norm(clip.noisy.root_translation - clip.clean.root_translation, axis=-1).mean() < 1.0
        assert clip.estimator_name == "mediapipe-blazepose-full" and clip.gravity_mode == "level"
        # The stored camera sees the clean motion where the render did.
        K, E = clip.camera.intrinsics, clip.camera.extrinsics_world_to_camera
        cam = np.einsum("tij,tkj->tki", E[:, :3, :3], clean.positions) + E[:, None, :3, 3]
        pixels = cam[..., :2] / cam[..., 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]
        np.testing.assert_allclose(pixels, clip.ground_truth_2d, atol=0.05)


@pytest.mark.slow
def test_estimated_shards_pass_the_checker_and_the_manifest_lists_every_task(shards):
    from datagen.shards.reader import ShardReader

    folder, summary = shards
    files = sorted(folder.glob("shard-*.h5"))
    check = subprocess.run(
        [sys.executable, "-m", "datagen", "shards", "check", *map(str, files)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert check.returncode == 0, check.stdout + check.stderr
    manifest = json.loads((folder / "manifest.json").read_text())
    assert sorted(manifest["shards"]) == [f.name for f in files]
    assert {t for ids in manifest["shards"].values() for t in ids} == {"tiny-job-000000", "tiny-job-000001"}
    # The tiny preset makes K = 2 pairs per render, each shard of one frame rate.
    clip_ids = []
    for path in files:
        with ShardReader(path) as reader:
            clip_ids += reader.clip_ids
    assert summary["pairs"] == len(clip_ids) == 4
    assert sorted(clip_ids) == ["tiny-job-000000", "tiny-job-000000:v1", "tiny-job-000001", "tiny-job-000001:v1"]
    assert list((folder / ".pending").iterdir()) == []


@pytest.mark.slow
def test_a_rerun_adds_new_shards_for_new_tasks_only(rendered, shards, tmp_path):
    folder, _ = shards
    out = tmp_path / "out"
    shutil.copytree(rendered / "out", out)
    shards_dir = tmp_path / "shards"
    shutil.copytree(folder, shards_dir)
    first = (shards_dir / "shard-000000.h5").stat().st_mtime_ns
    again = json.loads(estimate(out, "--out", shards_dir).stdout)
    assert (again["estimated"], again["already_estimated"], again["new_shards"]) == (0, 2, [])
    # A newly finished task (a copy under a new id) is estimated into a new shard of its own.
    task = out / "tiny-job" / "tiny-job-000002"
    shutil.copytree(out / "tiny-job" / "tiny-job-000001", task)
    info = json.loads((task / "task.json").read_text())
    info["task"]["task_id"] = "tiny-job-000002"
    (task / "task.json").write_text(json.dumps(info))
    more = json.loads(estimate(out, "--out", shards_dir).stdout)
    assert (more["estimated"], more["already_estimated"], more["pairs"]) == (1, 2, 2) and more["new_shards"]
    assert (shards_dir / "shard-000000.h5").stat().st_mtime_ns == first
    manifest = json.loads((shards_dir / "manifest.json").read_text())
    assert {t for s in more["new_shards"] for t in manifest["shards"][s]} == {"tiny-job-000002"}


@pytest.mark.slow
@pytest.mark.reliability
def test_a_corrupt_or_missing_frame_fails_its_task_alone(rendered, tmp_path):
    """One task with a truncated EXR, one with a frame deleted, one intact: the intact one is
    paired, each broken one recorded with the frame that broke it, and a rerun retries them."""
    out = tmp_path / "out" / "tiny-job"
    shutil.copytree(rendered / "out" / "tiny-job", out)
    shutil.copytree(out / "tiny-job-000001", out / "tiny-job-000002")
    info = json.loads((out / "tiny-job-000002" / "task.json").read_text())
    info["task"]["task_id"] = "tiny-job-000002"
    (out / "tiny-job-000002" / "task.json").write_text(json.dumps(info))
    corrupt = out / "tiny-job-000000" / "frames" / "frame_0005.exr"
    # Cut inside the first part (Combined, what the estimator reads): later passes are not read here.
    corrupt.write_bytes(corrupt.read_bytes()[: corrupt.stat().st_size // 8])
    (out / "tiny-job-000001" / "frames" / "frame_0003.exr").unlink()
    result = estimate(tmp_path / "out", "--out", tmp_path / "shards")
    summary = json.loads(result.stdout)
    assert summary["estimated"] == 1 and set(summary["failed"]) == {"tiny-job-000000", "tiny-job-000001"}
    assert "frame_0005.exr" in summary["failed"]["tiny-job-000000"]
    assert "frame_0003.exr" in summary["failed"]["tiny-job-000001"]
    manifest = json.loads((tmp_path / "shards" / "manifest.json").read_text())
    assert manifest["shards"] == {"shard-000000.h5": ["tiny-job-000002"]} and set(manifest["failed"]) == set(
        summary["failed"]
    )
    again = json.loads(estimate(tmp_path / "out", "--out", tmp_path / "shards").stdout)
    assert again["already_estimated"] == 1 and set(again["failed"]) == set(summary["failed"])  # retried, still broken


@pytest.mark.slow
def test_a_killed_run_resumes_from_its_pending_clips_and_unrecorded_shards(shards, tmp_path):
    """A run killed after writing a shard but before the manifest, or with estimated clips
    still pending, loses none of that work."""
    from datagen.estimate.estimate_run import Manifest

    folder, _ = shards
    shards_dir = tmp_path / "shards"
    shutil.copytree(folder, shards_dir)
    recorded = json.loads((shards_dir / "manifest.json").read_text())["shards"]
    Manifest().save(shards_dir)  # as if killed before the manifest was written
    empty_root = tmp_path / "empty"
    empty_root.mkdir()
    summary = json.loads(estimate(empty_root, "--out", shards_dir).stdout)
    assert summary["estimated"] == 0
    assert json.loads((shards_dir / "manifest.json").read_text())["shards"] == recorded  # task ids, not clip ids
    # A clip estimated into .pending/ by a killed run is gathered, not estimated again.
    from datagen.shards.reader import read_shard
    from datagen.shards.writer import ShardWriter

    header, clips = read_shard(shards_dir / "shard-000000.h5")
    pending = replace(clips[0], clip_id="tiny-job-000007")
    with ShardWriter(shards_dir / ".pending" / "tiny-job-000007.h5", fps=header.fps) as writer:
        writer.add_clip(pending)
    summary = json.loads(estimate(empty_root, "--out", shards_dir).stdout)
    assert summary["estimated"] == 0 and len(summary["new_shards"]) == 1
    new = summary["new_shards"][0]
    assert new not in recorded and json.loads((shards_dir / "manifest.json").read_text())["shards"][new] == [
        "tiny-job-000007"
    ]


@pytest.mark.slow
def test_undetected_frames_stay_in_the_pair_with_no_confidence(rendered):
    from datagen.estimate.mediapipe_pose import MediaPipePose
    from datagen.estimate.rendered_pair import pair_from_track, to_uint8
    from datagen.render.rendered_task import load_rendered_task

    task = load_rendered_task(rendered / "out" / "tiny-job" / "tiny-job-000000")
    frames = [to_uint8(task.display_frame(t)) for t in range(len(task.frame_paths))]
    frames[3:6] = [np.zeros_like(f) for f in frames[3:6]]  # nobody in these frames
    estimator = MediaPipePose()
    track = estimator.track(frames)
    assert not track.detected[3:6].any() and track.detected[:3].all()
    clip = pair_from_track(task, track, estimator.name, estimator.version, "level")
    assert clip.num_frames == clip.clean.num_frames == len(frames)
    assert np.all(clip.noisy_confidence[3:6] == 0) and clip.noisy_confidence[:3].min() > 0
    assert np.isfinite(clip.noisy.rotations_quat_wxyz).all()


@pytest.mark.slow
def test_each_variant_pairs_its_estimate_with_the_ground_truth_its_images_show(rendered, tmp_path):
    """A flip, a dropped-frame and a crop variant of one render, each estimated from a fresh
    tracker: the flipped pair's clean motion is exactly the mirror of the unvaried one's, the
    dropped-frame pair's is the unvaried one's at the kept frames, every pair's stored camera
    projects its clean joints onto its 2D ground truth, and the records round-trip through a shard."""
    from datagen.estimate.image_variants import ImageVariant, VariantOp
    from datagen.estimate.mediapipe_pose import MediaPipePose
    from datagen.estimate.rendered_pair import estimate_rendered_task
    from datagen.kinematics import forward_kinematics
    from datagen.mirror import mirror_motion
    from datagen.render.rendered_task import load_rendered_task
    from datagen.shards.reader import read_shard
    from datagen.shards.writer import ShardWriter

    task = load_rendered_task(rendered / "out" / "tiny-job" / "tiny-job-000000")
    w, h = task.image_size
    crop = {"x0": 0.1 * w, "y0": 0.2 * h, "width": 0.7 * w, "height": 0.7 * h, "out_width": w, "out_height": h}
    variants = [
        ImageVariant(0),
        ImageVariant(1, (VariantOp("flip", {}),)),
        ImageVariant(2, (VariantOp("frame_drop", {"k": 2}),)),
        ImageVariant(3, (VariantOp("crop", crop | {"pad": "edge", "aim": "bottom"}),)),
    ]
    clips, timing = estimate_rendered_task(task, MediaPipePose(), "level", variants)
    plain, flipped, dropped, cropped = clips
    assert [c.clip_id for c in clips] == ["tiny-job-000000", *(f"tiny-job-000000:v{k}" for k in (1, 2, 3))]
    q, root, offsets = mirror_motion(plain.clean.rotations_quat_wxyz, plain.clean.root_translation, plain.rest_offsets)
    np.testing.assert_array_equal(flipped.clean.rotations_quat_wxyz, q)
    np.testing.assert_array_equal(flipped.clean.root_translation, root)
    np.testing.assert_array_equal(flipped.rest_offsets, offsets)
    assert [v["fps"] for v in timing["variants"]] == [30.0, 30.0, 15.0, 30.0]
    assert dropped.num_frames == dropped.clean.num_frames == 12
    np.testing.assert_array_equal(dropped.clean.rotations_quat_wxyz, plain.clean.rotations_quat_wxyz[::2])
    np.testing.assert_array_equal(dropped.ground_truth_2d, plain.ground_truth_2d[::2])
    assert not np.allclose(cropped.camera.intrinsics, plain.camera.intrinsics)
    for clip in clips:
        assert clip.noisy.num_frames == clip.clean.num_frames
        positions = forward_kinematics(clip.clean.rotations_quat_wxyz, clip.rest_offsets, clip.clean.root_translation)
        K, E = clip.camera.intrinsics, clip.camera.extrinsics_world_to_camera
        cam = np.einsum("tij,tkj->tki", E[:, :3, :3], positions.positions) + E[:, None, :3, 3]
        pixels = cam[..., :2] / cam[..., 2:] * [K[0, 0], K[1, 1]] + K[:2, 2]
        np.testing.assert_allclose(pixels, clip.ground_truth_2d, atol=0.05, err_msg=clip.clip_id)
    # The flipped images were estimated, not the mirrored estimate: its stream is its own.
    assert not np.allclose(flipped.noisy.root_translation, plain.noisy.root_translation)
    with ShardWriter(tmp_path / "v.h5", fps=30.0) as writer:
        for clip in (plain, flipped, cropped):
            writer.add_clip(clip)
    _, back = read_shard(tmp_path / "v.h5")
    for clip, variant in zip(back, (variants[0], variants[1], variants[3])):
        assert ImageVariant.from_dict(json.loads(json.dumps(clip.variant))) == variant


@pytest.mark.slow
def test_estimating_beside_the_renderers_or_in_this_process_makes_the_same_pairs(rendered, shards, tmp_path):
    """``render run --estimate`` hands the job's finished renders to two MediaPipe worker
    processes; ``estimate --workers 0`` runs in this process; the default uses one process
    per core: all three make the same pairs, bit for bit."""
    from datagen.shards.reader import read_shard
    from datagen.shards.validator import find_shard_files

    result = subprocess.run(
        [sys.executable, "-m", "datagen", "render", "run", str(rendered / "job.toml"), "--json"]
        + ["--estimate", str(tmp_path / "beside"), "--estimate-workers", "2"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    beside = json.loads(result.stdout)
    assert (beside["done"], beside["skipped"]) == (0, 2)
    assert (beside["estimate"]["estimated"], beside["estimate"]["pairs"]) == (2, 4)
    assert beside["estimate"]["workers"] and all(w.startswith("process ") for w in beside["estimate"]["workers"])
    here = estimate(rendered / "out", "--out", tmp_path / "here", "--workers", "0")
    assert here.returncode == 0, here.stderr[-2000:]
    assert len(json.loads(here.stdout)["workers"]) == 1  # this process alone

    def pairs(folder):
        return {c.clip_id: c for path in find_shard_files([folder]) for c in read_shard(path)[1]}

    reference = pairs(shards[0])
    for folder in (tmp_path / "beside", tmp_path / "here"):
        made = pairs(folder)
        assert sorted(made) == sorted(reference)
        for clip_id, clip in made.items():
            np.testing.assert_array_equal(clip.noisy.rotations_quat_wxyz, reference[clip_id].noisy.rotations_quat_wxyz)
            np.testing.assert_array_equal(clip.clean.root_translation, reference[clip_id].clean.root_translation)


def test_bad_arguments_name_what_is_allowed(tmp_path):
    result = estimate(tmp_path / "missing", "--out", tmp_path / "s")
    assert result.returncode == 2 and "no such folder" in result.stderr
    tmp_path.joinpath("r").mkdir()
    result = estimate(tmp_path / "r", "--out", tmp_path / "s", "--estimator", "openpose")
    assert result.returncode == 2 and "allowed mediapipe" in result.stderr


def _video_of_task(task, folder, mp4=False):
    import cv2

    from datagen.estimate.rendered_pair import to_uint8

    folder.mkdir()
    frames = [cv2.cvtColor(to_uint8(task.display_frame(t)), cv2.COLOR_RGB2BGR) for t in range(len(task.frame_paths))]
    if not mp4:
        for t, frame in enumerate(frames):
            assert cv2.imwrite(str(folder / f"frame_{t:04d}.png"), frame)
        return folder
    path = folder / "clip.mp4"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 30.0, frames[0].shape[1::-1])
    for frame in frames:
        writer.write(frame)
    writer.release()
    assert path.stat().st_size > 1000
    return path


@pytest.mark.slow
def test_video_footage_gives_the_stream_the_render_path_gives(rendered, shards, tmp_path):
    """PNG frames of a render (lossless) reproduce the EXR path's stream; an mp4 of them comes close."""
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import mpjpe
    from datagen.render.rendered_task import load_rendered_task
    from datagen.shards.reader import read_shard

    folder, _ = shards
    task = load_rendered_task(rendered / "out" / "tiny-job" / "tiny-job-000000")
    _, clips = read_shard(folder / "shard-000000.h5")
    reference = next(c for c in clips if c.clip_id == "tiny-job-000000")
    f_px, width = task.ground_truth["intrinsics"][0, 0], task.info["image_size"][0]
    lens = ["--focal-mm", f_px, "--sensor-mm", width]  # f_px = focal / sensor * width
    streams = {}
    for kind in ("png", "mp4"):
        source = _video_of_task(task, tmp_path / kind, mp4=kind == "mp4")
        result = estimate("--video", source, *lens, "--out", tmp_path / f"{kind}.h5")
        assert result.returncode == 0, result.stderr[-2000:]
        header, (clip,) = read_shard(tmp_path / f"{kind}.h5")
        assert header.kind == "stream" and clip.clean is None and clip.num_frames == reference.num_frames
        streams[kind] = clip
    png = streams["png"]
    np.testing.assert_allclose(png.landmarks, reference.landmarks, atol=1e-4)
    np.testing.assert_allclose(png.noisy.root_translation, reference.noisy.root_translation, atol=1e-4)
    np.testing.assert_allclose(
        np.abs(np.sum(png.noisy.rotations_quat_wxyz * reference.noisy.rotations_quat_wxyz, -1)), 1.0, atol=1e-5
    )
    # mp4 (lossy): the 2D landmarks within a couple of pixels and the pose within a few centimetres.
    mp4 = streams["mp4"]
    pixel_error = np.linalg.norm(mp4.landmarks[..., :2] - reference.landmarks[..., :2], axis=-1)
    assert np.median(pixel_error) < 2.5
    fk = lambda c: (
        forward_kinematics(c.noisy.rotations_quat_wxyz, c.canonical_offsets, c.noisy.root_translation).positions
    )
    assert mpjpe(fk(mp4), fk(reference)) < 40.0
    check = subprocess.run(
        [sys.executable, "-m", "datagen", "shards", "check", str(tmp_path / "mp4.h5")],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert check.returncode == 0, check.stdout + check.stderr
    # A frames folder with the lens as a field of view and its own frame rate.
    result = estimate("--video", tmp_path / "png", "--fov", "65", "--fps", "25", "--out", tmp_path / "fov.h5")
    assert result.returncode == 0, result.stderr[-2000:]
    header, (clip,) = read_shard(tmp_path / "fov.h5")
    assert header.fps == 25.0 and clip.num_frames == reference.num_frames


@pytest.mark.slow
def test_known_gravity_and_one_clip_per_shard(rendered, tmp_path):
    from datagen.shards.reader import read_shard

    result = estimate(
        rendered / "out", "--out", tmp_path / "known", "--gravity", "known", "--clips-per-shard", "1", "--variants", "1"
    )
    assert result.returncode == 0, result.stderr[-2000:]
    files = sorted((tmp_path / "known").glob("shard-*.h5"))
    assert len(files) == 2 == json.loads(result.stdout)["pairs"]  # --variants 1: one pair per render
    assert all(c.gravity_mode == "known" for f in files for c in read_shard(f)[1])


@pytest.mark.slow
def test_video_arguments_are_checked(tmp_path):
    result = estimate("--video", tmp_path / "none.mp4", "--out", tmp_path / "x.h5")
    assert result.returncode == 2 and "no such video file" in result.stderr
    (tmp_path / "frames").mkdir()
    result = estimate("--video", tmp_path / "frames", "--out", tmp_path / "x.h5")
    assert result.returncode == 2 and "no frames" in result.stderr
    result = estimate("--video", tmp_path / "frames", "--focal-mm", "50", "--out", tmp_path / "x.h5")
    assert result.returncode == 2 and "--sensor-mm" in result.stderr
    result = estimate(tmp_path, "--video", tmp_path / "frames", "--out", tmp_path / "x.h5")
    assert result.returncode == 2 and "one of them" in result.stderr


@pytest.mark.slow
def test_calibrate_then_simulate_reproduces_the_real_error_statistics(shards, tmp_path):
    from datagen.shards.pair_errors import error_statistics
    from datagen.shards.reader import read_shard

    folder, _ = shards
    noise = tmp_path / "noise.json"
    result = subprocess.run(
        [sys.executable, "-m", "datagen", "calibrate", str(folder), "--out", str(noise), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    # The pairs at the rendered 30 fps (dropped-frame variants, at a fraction of it, are left out).
    real = [c for header, clips in map(read_shard, sorted(folder.glob("*.h5"))) if header.fps == 30.0 for c in clips]
    calibrated = json.loads(result.stdout)
    assert calibrated["fps"] == 30.0 and calibrated["clips"] == len(real) >= 2
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "datagen",
            "simulate",
            "procedural",
            "--noise",
            str(noise),
            "--out",
            str(tmp_path / "sim"),
            "--clips",
            "60",
            "--frames",
            str(real[0].num_frames),
            "--seed",
            "3",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    _, simulated = read_shard(next((tmp_path / "sim").glob("*.h5")))
    assert len(simulated) == 60 and all(c.estimator_name == "simulated:mediapipe-blazepose-full" for c in simulated)
    want, got = error_statistics(real), error_statistics(simulated)
    measured = np.array(want["mean_deg"]) >= 1.0  # joints the fit leaves at rest have no error to match
    assert measured.sum() >= 15
    mean_ratio = np.array(got["mean_deg"])[measured] / np.array(want["mean_deg"])[measured]
    spread_ratio = np.array(got["spread_deg"])[measured] / np.array(want["spread_deg"])[measured]
    assert np.all(np.abs(mean_ratio - 1) <= 0.2), mean_ratio
    assert np.all(np.abs(spread_ratio - 1) <= 0.2), spread_ratio
    assert np.all(np.abs(np.array(got["autocorrelation"]) - want["autocorrelation"]) <= 0.1)
    report = subprocess.run(
        [sys.executable, "-m", "datagen", "shards", "report", str(folder), str(tmp_path / "sim"), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert report.returncode == 0, report.stderr[-2000:]
    comparison = json.loads(report.stdout)["comparison"]["simulated:mediapipe-blazepose-full"]
    assert comparison["reference"] == "mediapipe-blazepose-full" and comparison["joints_compared"] >= 15
    # The same clips simulated (--like), compared per category: one simulated pair per real one.
    like = subprocess.run(
        [sys.executable, "-m", "datagen", "simulate", "--like", str(folder), "--noise", str(noise)]
        + ["--out", str(tmp_path / "like"), "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert like.returncode == 0 and json.loads(like.stdout)["clips"] == len(real), like.stderr[-2000:]
    report = subprocess.run(
        [sys.executable, "-m", "datagen", "shards", "report", str(folder), str(tmp_path / "like")]
        + ["--out", str(tmp_path / "check.json")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert report.returncode == 0, report.stderr[-2000:]
    per_category = json.loads((tmp_path / "check.json").read_text())["comparison"]["simulated:mediapipe-blazepose-full"]
    assert set(per_category["categories"]) == {c.category for c in real}
    for category, row in per_category["categories"].items():
        assert row["clips"] == row["reference_clips"] == sum(c.category == category for c in real)
        ratios = [r for r in row["ratios"].values() if r is not None]
        assert row["ratios"]["mpjpe_mm"] is not None and row["faithful"] == all(abs(r - 1) <= 0.1 for r in ratios)
        verdict = "faithful" if row["faithful"] else "not faithful"
        assert re.search(rf"^    {re.escape(category)} .*MPJPE +[\d.]+ .*  {verdict}$", report.stdout, re.M)
    assert per_category["faithful_categories"] == [c for c, r in per_category["categories"].items() if r["faithful"]]


def test_simulate_without_a_noise_file_uses_the_default_model(tmp_path):
    from datagen.shards.reader import read_shard
    from datagen.simulate.pairs import DEFAULT_NOISE_MODEL

    command = [sys.executable, "-m", "datagen", "simulate", "procedural", "--out", str(tmp_path)]
    command += ["--clips", "3", "--frames", "40", "--json"]
    simulate = lambda: subprocess.run(command, capture_output=True, text=True, timeout=300)  # noqa: E731
    result = simulate()
    assert result.returncode == 0, result.stderr[-2000:]
    header, clips = read_shard(next(tmp_path.glob("*.h5")))
    assert len(clips) == 3 and all(c.num_frames == 40 and c.gravity_mode == "none" for c in clips)
    assert header.job["simulate"]["noise"] == str(DEFAULT_NOISE_MODEL)
    assert len({c.subject_id for c in clips}) == 3  # each clip on its own body
    again = json.loads(simulate().stdout)
    assert again["new_shards"] == [] and len(again["kept_shards"]) == 1


@pytest.mark.slow
def test_make_refine_takes_footage_to_bvh_and_usd(rendered, tmp_path):
    """`make refine VIDEO=... CKPT=...`: the studio's one command, on an mp4 of a render."""
    from datagen.render.rendered_task import load_rendered_task
    from datagen.skeleton import PARENTS
    from trainer.checkpoint import save_checkpoint
    from trainer.config import PRESETS
    from trainer.model import RefinerNetwork

    venv = Path(sys.prefix)
    if not (venv / "bin" / "python").exists() or not (venv / ".installed-all").exists():
        pytest.skip(f"make refine runs in a venv made by `make setup`; {venv} is not one")
    task = load_rendered_task(rendered / "out" / "tiny-job" / "tiny-job-000000")
    video = _video_of_task(task, tmp_path / "footage", mp4=True)
    save_checkpoint(
        tmp_path / "run",
        0,
        {
            "model": RefinerNetwork(PRESETS["tiny"].model).state_dict(),
            "config": PRESETS["tiny"].to_dict(),
            "step": 0,
            "fps": 30.0,
            "skeleton": {"name": "smpl24", "parents": list(PARENTS)},
        },
    )
    root = Path(__file__).resolve().parents[2]
    result = subprocess.run(
        [
            "make",
            "-s",
            "-C",
            str(root),
            "refine",
            f"VENV={venv}",
            f"VIDEO={video}",
            f"CKPT={tmp_path / 'run'}",
            f"REFINE_DIR={tmp_path / 'out'}",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    for name in ("clip.h5", "clip.bvh", "clip.usda"):
        assert (tmp_path / "out" / name).stat().st_size > 1000, name
    missing = subprocess.run(["make", "-s", "-C", str(root), "refine", f"VENV={venv}"], capture_output=True, text=True)
    assert missing.returncode != 0 and "give VIDEO=" in missing.stderr
