"""One real render worker over a tiny job: EXR passes, ground truth on the body, resuming."""

import json
import re
import subprocess
import sys

import numpy as np
import pytest

from datagen.farm.job import job_for_preset, job_toml, load_job
from datagen.render.worker import RECORD_PREFIX

pytestmark = pytest.mark.slow  # every test here renders, trains or runs the demo


def run_worker(job_file, *extra):
    result = subprocess.run(
        [sys.executable, "-m", "datagen.render.worker", str(job_file), *extra],
        capture_output=True,
        text=True,
        timeout=600,
    )
    records = [
        json.loads(line[len(RECORD_PREFIX) :]) for line in result.stdout.splitlines() if line.startswith(RECORD_PREFIX)
    ]
    return result, records


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    root = tmp_path_factory.mktemp("farm")
    text = job_toml(job_for_preset("tiny", str(root / "renders")))
    text = text.replace("resolution = [128, 128]", "resolution = [96, 96]").replace("samples = 8", "samples = 2")
    text = text.replace('hdri_bank = "hdri_bank"', f'hdri_bank = "{root / "bank"}"')
    job_file = root / "job.toml"
    job_file.write_text(text)
    from datagen.scene.hdri import build_bank

    build_bank(root / "bank", count=4, width=128)
    result, records = run_worker(job_file)
    assert result.returncode == 0, result.stderr[-3000:]
    return job_file, load_job(job_file), records


def test_every_task_renders_every_frame_with_its_passes(rendered):
    import OpenImageIO as oiio

    job_file, job, records = rendered
    assert [r["status"] for r in records] == ["done", "done"]
    for record in records:
        out = job_file.parent / "renders" / job.name / record["task_id"]
        assert (out / "done.json").is_file()
        frames = sorted((out / "frames").glob("frame_*.exr"))
        assert len(frames) == job.motion.clip_frames
        image = oiio.ImageInput.open(str(frames[0]))
        parts = []
        while image.seek_subimage(len(parts), 0):
            parts.append(image.spec().channelnames)
        image.close()
        names = {c.split(".")[1] for p in parts for c in p}
        assert {"Combined", "Depth", "Normal", "Vector", "Object Index"} <= names
        info = json.loads((out / "task.json").read_text())
        assert info["format_version"] == 1 and info["view_transform"] == "Standard"
        assert info["task"]["task_id"] == record["task_id"] and info["subject_id"].startswith("body:")


def test_visible_ground_truth_joints_land_on_the_rendered_body(rendered):
    import OpenImageIO as oiio

    job_file, job, records = rendered
    for record in records:
        out = job_file.parent / "renders" / job.name / record["task_id"]
        gt = np.load(out / "ground_truth.npz")
        frames = sorted((out / "frames").glob("frame_*.exr"))
        on_body = []
        for t, frame in enumerate(frames):
            image = oiio.ImageInput.open(str(frame))
            k = 0
            while image.seek_subimage(k, 0) and "ViewLayer.Object Index.X" not in image.spec().channelnames:
                k += 1
            mask = image.read_image("float")[..., 0] > 0.5  # the subject has pass index 1
            image.close()
            for (u, v), seen in zip(gt["joints_2d"][t], gt["visibility"][t]):
                if seen:
                    r, c = int(v), int(u)
                    on_body.append(mask[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2].any())
        assert len(on_body) > 40 and np.mean(on_body) > 0.9


def test_a_rerun_skips_done_tasks_and_redoes_unfinished_ones(rendered):
    job_file, job, records = rendered
    out = job_file.parent / "renders" / job.name
    kept = out / records[0]["task_id"] / "ground_truth.npz"
    before = kept.stat().st_mtime_ns
    (out / records[1]["task_id"] / "done.json").unlink()  # as if killed before finishing
    (out / f".{records[1]['task_id']}.partial").mkdir()
    result, again = run_worker(job_file)
    assert result.returncode == 0, result.stderr[-2000:]
    assert [r["status"] for r in again] == ["skipped", "done"]
    assert kept.stat().st_mtime_ns == before
    assert not (out / f".{records[1]['task_id']}.partial").exists()


def test_render_run_and_status_commands(rendered, tmp_path):
    job_file, job, records = rendered
    text = job_file.read_text().replace(f'output_root = "{job.output_root}"', f'output_root = "{tmp_path / "out"}"')
    other = tmp_path / "job.toml"
    other.write_text(text)
    datagen = lambda *a: subprocess.run(
        [sys.executable, "-m", "datagen", "render", *a], capture_output=True, text=True, timeout=600
    )
    status = json.loads(datagen("status", "--json", str(other)).stdout)
    assert (status["done"], status["pending"], status["failed"]) == (0, 2, 0)
    result = datagen("run", "--json", str(other))
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads(result.stdout)
    assert summary["done"] == 2 and summary["failed"] == {}
    # Not a terminal: a line per finished task with the ETA instead of a bar.
    lines = re.findall(r"^(\S+): (\d)/2 tasks \((\S+) done in \d+ s\), [\d.]+ min so far, ETA [\d.]+ min$",
                       result.stderr, re.M)  # fmt: skip
    assert [(n, k) for n, k, _ in lines] == [(job.name, "1"), (job.name, "2")], result.stderr[-2000:]
    status = json.loads(datagen("status", "--json", str(other)).stdout)
    assert (status["done"], status["pending"], status["failed"]) == (2, 0, 0) and status["frames_per_second"] > 0
    again = json.loads(datagen("run", "--json", "--workers", "1", str(other)).stdout)
    assert again["done"] == 0 and again["skipped"] == 2
    # A resumed run counts the tasks already done: its one render is the job's 2nd of 2, the ETA 0.
    (tmp_path / "out" / job.name / records[1]["task_id"] / "done.json").unlink()
    resumed = datagen("run", str(other))
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert re.findall(r"^\S+: (\d)/2 tasks \(\S+ done in \d+ s\), [\d.]+ min so far, ETA ([\d.]+) min$",
                      resumed.stderr, re.M) == [("2", "0.0")], resumed.stderr[-2000:]  # fmt: skip
    assert status["output_root"] == str(tmp_path / "out")  # what `make estimate` reads
    bad = datagen("run", "--workers", "0", str(other))
    assert bad.returncode == 2 and "workers" in bad.stderr


def test_the_worker_renders_only_the_tasks_it_is_given(rendered, tmp_path):
    job_file, job, _ = rendered
    text = job_file.read_text().replace(f'output_root = "{job.output_root}"', f'output_root = "{tmp_path / "out"}"')
    other = tmp_path / "job.toml"
    other.write_text(text)
    result, records = run_worker(other, "--tasks", "1")
    assert result.returncode == 0, result.stderr[-2000:]
    assert [r["status"] for r in records] == ["done"] and records[0]["task_id"].endswith("000001")
    assert sorted(p.name for p in (tmp_path / "out" / job.name).iterdir() if not p.name.startswith(".")) == [
        records[0]["task_id"]
    ]


def test_depth_and_normal_passes_agree_with_the_camera(rendered):
    """Floor pixels: depth is where the pixel's ray meets z = 0 (along the view axis) and the normal is +Z."""
    from datagen.render.rendered_task import load_rendered_task, read_pass

    job_file, job, records = rendered
    task = load_rendered_task(job_file.parent / "renders" / job.name / records[0]["task_id"])
    K, world_to_camera = task.ground_truth["intrinsics"], task.ground_truth["extrinsics_world_to_camera"][0]
    R, t = world_to_camera[:3, :3], world_to_camera[:3, 3]
    centre = -R.T @ t
    frame = task.frame_paths[0]
    depth = read_pass(frame, "Depth")[..., 0]
    normal = read_pass(frame, "Normal")
    subject = read_pass(frame, "Object Index")[..., 0] > 0.5
    h, w = depth.shape
    rows, cols = np.mgrid[0:h, 0:w]
    rays_cam = np.stack([(cols + 0.5 - K[0, 2]) / K[0, 0], (rows + 0.5 - K[1, 2]) / K[1, 1], np.ones((h, w))], -1)
    rays_world = rays_cam @ R  # R^T d for every pixel
    with np.errstate(divide="ignore", invalid="ignore"):
        floor_depth = -centre[2] / rays_world[..., 2]  # view-axis depth, as the camera-frame ray has z = 1
    from scipy.ndimage import binary_dilation, binary_erosion

    # Passes are pixel-filtered: pixels at the body's outline mix floor and body.
    floor = (
        ~binary_dilation(subject, iterations=2) & (floor_depth > 0) & (floor_depth < 10) & (depth < 1e3)
    )  # the floor is 40 m across
    assert floor.sum() > 0.1 * h * w
    error = np.abs(depth[floor] - floor_depth[floor])
    assert (
        np.median(error) < 0.01 * np.median(floor_depth[floor])
        and np.percentile(error, 95) < 0.05 * floor_depth[floor].max()
    )
    np.testing.assert_allclose(normal[floor][:, 2], 1.0, atol=0.02)
    # The subject: unit normals, depth within the joints' depth range (plus the body's thickness).
    joint_depth = (task.ground_truth["joints_3d"][0] @ R.T + t)[:, 2]
    assert subject.sum() > 20
    assert joint_depth.min() - 0.35 < np.median(depth[subject]) < joint_depth.max() + 0.35
    # Unit normals, except where a pixel averages two surfaces (an arm across the chest).
    lengths = np.linalg.norm(normal[binary_erosion(subject, iterations=1)], axis=-1)
    assert np.mean(np.abs(lengths - 1.0) < 0.05) > 0.9 and lengths.max() < 1.02
    # A wrong camera would not match: the floor seen 20 cm higher is off by far more than the tolerance.
    with np.errstate(divide="ignore", invalid="ignore"):
        shifted = -(centre[2] - 0.2) / rays_world[..., 2]
    assert np.median(np.abs(depth[floor] - shifted[floor])) > 5 * np.median(error)


def test_each_clip_has_a_contact_sheet_with_its_skeleton_drawn(rendered):
    import OpenImageIO as oiio

    from datagen.render.rendered_task import load_rendered_task
    from datagen.render.task_contact_sheet import BONE, LABEL_HEIGHT, MIN_CELL_HEIGHT, PAD, sheet_frames

    job_file, job, records = rendered
    task = load_rendered_task(job_file.parent / "renders" / job.name / records[0]["task_id"])
    sheet = oiio.ImageBuf(str(task.folder / "contact_sheet.png"))
    assert not sheet.has_error, sheet.geterror()
    pixels = sheet.get_pixels(oiio.FLOAT)
    h, w = task.info["image_size"][1], task.info["image_size"][0]
    zoom = -(-MIN_CELL_HEIGHT // h)
    shown = sheet_frames(len(task.frame_paths))
    assert pixels.shape[:2] == (LABEL_HEIGHT + h * zoom + PAD, PAD + len(shown) * (w * zoom + PAD))
    bone = np.all(np.abs(pixels - BONE) < 0.05, axis=-1)
    # Bones are drawn between each shown frame's ground-truth joints: the shins' midpoints are yellow.
    hits = []
    for k, t in enumerate(shown):
        j2d = task.ground_truth["joints_2d"][t] * zoom + (PAD + k * (w * zoom + PAD), LABEL_HEIGHT)
        for knee, ankle in ((4, 7), (5, 8)):
            u, v = ((j2d[knee] + j2d[ankle]) / 2).astype(int)
            hits.append(bone[v - 1 : v + 2, u - 1 : u + 2].any())
    assert np.mean(hits) >= 0.75, hits
    assert 0.001 < bone.mean() < 0.2
