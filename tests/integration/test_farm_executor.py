"""The executors under failure: a killed run resumes, a broken task is reported while the
others finish, a stuck task times out, and the same job runs on a real local Ray cluster."""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from datagen.farm.job import job_for_preset, job_toml
from datagen.farm.sources import JobMotion

pytestmark = pytest.mark.slow  # every test here renders, trains or runs the demo

VENV_BIN = Path(sys.executable).parent


def write_job(folder: Path, bank: Path, seed: int = 0, **executor) -> Path:
    text = job_toml(job_for_preset("tiny", str(folder / "out"))).replace("\nseed = 0\n", f"\nseed = {seed}\n", 1)
    text = text.replace("resolution = [128, 128]", "resolution = [64, 64]").replace("samples = 8", "samples = 1")
    text = text.replace('hdri_bank = "hdri_bank"', f'hdri_bank = "{bank}"')
    for key, value in executor.items():
        text = text.replace(f"\n{key} = ", f"\n{key} = {json.dumps(value)}\n# was: ", 1)
    path = folder / "job.toml"
    path.write_text(text)
    return path


def render(*args, timeout=600, **kw):
    return subprocess.run(
        [sys.executable, "-m", "datagen", "render", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        **kw,
    )


@pytest.fixture(scope="module")
def bank(tmp_path_factory):
    from datagen.scene.hdri import build_bank

    folder = tmp_path_factory.mktemp("bank")
    build_bank(folder, count=4, width=64)
    return folder


def task_folders(job_file: Path) -> list[Path]:
    return sorted((job_file.parent / "out" / "tiny-job").glob("tiny-job-*"))


@pytest.mark.reliability
def test_a_run_killed_mid_task_resumes_without_redoing_finished_work(bank, tmp_path):
    job_file = write_job(tmp_path, bank)
    out = tmp_path / "out" / "tiny-job"
    proc = subprocess.Popen(
        [sys.executable, "-m", "datagen", "render", "run", str(job_file)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    partial_frames = out / ".tiny-job-000001.partial" / "frames"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not list(partial_frames.glob("*.exr")):
        assert proc.poll() is None, "the run ended before it could be killed mid-task"
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the executor and its worker, mid-way through task 1
    proc.wait()
    assert (out / "tiny-job-000000" / "done.json").is_file()
    assert not (out / "tiny-job-000001").exists() and partial_frames.parent.is_dir()
    finished = (out / "tiny-job-000000" / "ground_truth.npz").stat().st_mtime_ns

    result = render("run", "--json", job_file)
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads(result.stdout)
    assert (summary["done"], summary["skipped"], summary["failed"]) == (1, 1, {})
    assert (out / "tiny-job-000000" / "ground_truth.npz").stat().st_mtime_ns == finished
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []  # no half-written leftovers
    for folder in task_folders(job_file):
        assert (folder / "done.json").is_file()
        assert len(list((folder / "frames").glob("*.exr"))) == 4


@pytest.mark.reliability
def test_a_worker_killed_mid_frame_is_replaced_and_its_task_retried(bank, tmp_path):
    job_file = write_job(tmp_path, bank)
    job_file.write_text(job_file.read_text().replace("\nclip_frames = 4\n", "\nclip_frames = 8\n"))
    out = tmp_path / "out" / "tiny-job"
    proc = subprocess.Popen(
        [sys.executable, "-m", "datagen", "render", "run", "--json", str(job_file)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not list(out.glob(".tiny-job-*.partial/frames/*.exr")):
        assert proc.poll() is None, "the run ended before its worker could be killed"
        time.sleep(0.05)
    # The worker process alone, not the executor: it must notice, start another and retry.
    killed = subprocess.run(["pkill", "-KILL", "-f", f"datagen.render.worker {job_file}"]).returncode
    stdout, stderr = proc.communicate(timeout=600)
    assert killed == 0, "no worker process to kill"
    assert proc.returncode == 0, stderr[-2000:]
    summary = json.loads(stdout)
    assert (summary["done"], summary["failed"]) == (2, {})
    (errors,) = summary["retried"].values()
    assert "the worker died while rendering it; exit code -9, log " in errors[0]
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []
    assert sorted(p.name for p in (out / "logs").glob("worker-0-*.log")) == ["worker-0-1.log", "worker-0-2.log"]
    assert "[worker exited with code -9]" in (out / "logs" / "worker-0-1.log").read_text()
    for folder in task_folders(job_file):
        assert len(list((folder / "frames").glob("*.exr"))) == 8 and (folder / "done.json").is_file()


@pytest.mark.reliability
def test_a_task_that_always_fails_is_reported_and_the_others_finish(bank, tmp_path):
    from datagen.farm.job import load_job
    from datagen.farm.tasks import expand_tasks
    from datagen.render.task_plan import LIGHTING_STREAM, task_rng
    from datagen.scene.hdri.bank import load_bank
    from datagen.scene.hdri.lighting import sample_lighting

    # Task 0 first renders fine and tells us its HDRI; then that file is corrupted in a copy of the bank.
    # The job seed is the first whose two tasks are lit by different maps (the lighting draw alone).
    first = tmp_path / "first"
    first.mkdir()
    for seed in range(20):
        job_file = write_job(first, bank, seed=seed)
        job = load_job(job_file)
        tasks, _ = expand_tasks(job, JobMotion(job).entries())
        lit = [sample_lighting(task_rng(t, LIGHTING_STREAM), load_bank(bank), job.lighting.intensity) for t in tasks]
        if lit[0].entry.id != lit[1].entry.id:
            break
    assert render("run", job_file).returncode == 0
    used = [json.loads((f / "task.json").read_text())["hdri_id"] for f in task_folders(job_file)]
    assert used[0] != used[1], "the test needs the two tasks lit by different HDRIs"
    broken_bank = tmp_path / "bank"
    shutil.copytree(bank, broken_bank)

    bad = next(Path(e.path) for e in load_bank(broken_bank) if e.id == used[0])
    bad.write_bytes(b"not an image" * 10)

    second = tmp_path / "second"
    second.mkdir()
    job_file = write_job(second, broken_bank, seed=seed, attempts=2)
    result = render("run", "--json", job_file)
    assert result.returncode == 1
    summary = json.loads(result.stdout)
    assert summary["done"] == 1 and list(summary["failed"]) == [tasks[0].task_id]
    assert bad.name in summary["failed"][tasks[0].task_id] and "log " in summary["failed"][tasks[0].task_id]
    folders = task_folders(job_file)
    assert [f.name for f in folders] == [tasks[1].task_id] and (folders[0] / "done.json").is_file()
    status = json.loads(render("status", "--json", job_file).stdout)
    assert (status["done"], status["failed"], status["pending"]) == (1, 1, 0)
    assert bad.name in status["failures"][tasks[0].task_id]
    logs = sorted((second / "out" / "tiny-job" / "logs").glob("*.log"))
    assert any("Traceback" in log.read_text() and bad.name in log.read_text() for log in logs)


@pytest.mark.reliability
def test_a_task_past_its_timeout_is_killed_and_reported(bank, tmp_path):
    job_file = write_job(tmp_path, bank, attempts=1, task_timeout_s=1.0)
    start = time.monotonic()
    result = render("run", "--json", job_file)
    assert result.returncode == 1, result.stderr[-2000:]
    failed = json.loads(result.stdout)["failed"]
    assert sorted(failed) == ["tiny-job-000000", "tiny-job-000001"]
    assert all("timed out after 1 s" in reason for reason in failed.values())
    assert time.monotonic() - start < 120
    out = tmp_path / "out" / "tiny-job"
    assert not any(out.glob("*/done.json"))
    # A later run with a sane timeout finishes the job over the killed tasks' leftovers.
    write_job(tmp_path, bank, attempts=1)
    result = render("run", "--json", job_file)
    assert result.returncode == 0 and json.loads(result.stdout)["done"] == 2
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []


def _can_isolate_network() -> str:
    if os.geteuid() != 0:
        return "the Ray test needs root to run Ray in a loopback-only network namespace (unshare -n)"
    if not shutil.which("unshare") or not shutil.which("ip"):
        return "the Ray test needs unshare and ip (util-linux, iproute2)"
    if not (VENV_BIN / "ray").exists():
        return "the Ray test needs ray (pip install -e '.[datagen]')"
    return ""


@pytest.mark.reliability
@pytest.mark.skipif(bool(_can_isolate_network()), reason=_can_isolate_network() or "ok")
def test_the_job_renders_on_a_local_ray_cluster_kept_on_loopback_and_survives_a_killed_actor(bank, tmp_path):
    job_file = write_job(tmp_path, bank)
    job_file.write_text(job_file.read_text().replace("\nclip_frames = 4\n", "\nclip_frames = 8\n"))
    token = tmp_path / "ray_token"
    token.write_text(os.urandom(32).hex())
    ray, python = VENV_BIN / "ray", sys.executable
    ray_temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay under 108 bytes
    partial_frames = tmp_path / "out" / "tiny-job" / ".tiny-job-*.partial" / "frames" / "*.exr"
    # Only lo exists in the namespace, so every Ray socket is on 127.0.0.1. The first run's
    # actor is SIGKILLed once a task has written its first frame: the task must be retried
    # on a fresh actor and the job still finish; the second run finds nothing left to do.
    script = f"""
set -e
ip link set lo up
export RAY_AUTH_TOKEN_PATH={token} RAY_USAGE_STATS_ENABLED=0
"{ray}" start --head --port 6399 --num-cpus 2 --include-dashboard=false --disable-usage-stats \
    --temp-dir {ray_temp} > {tmp_path / "ray_start.log"} 2>&1
trap '"{ray}" stop --force > /dev/null 2>&1' EXIT
ip -brief addr > {tmp_path / "interfaces.txt"}
"{python}" -m datagen render run --executor ray --address 127.0.0.1:6399 --json {job_file} > {tmp_path / "run1.json"} &
run=$!
for i in $(seq 3000); do ls {partial_frames} > /dev/null 2>&1 && break; sleep 0.1; done
ps -eo pid,args > {tmp_path / "ps.txt"}
pkill -KILL -f '^ray::RenderActor' && touch {tmp_path / "killed"}
set +e
wait $run
echo $? > {tmp_path / "run1.rc"}
set -e
"{python}" -m datagen render run --executor ray --address 127.0.0.1:6399 --json {job_file} \
    --estimate {tmp_path / "shards"} --variants 1 > {tmp_path / "run2.json"} || true
"""
    try:
        result = subprocess.run(
            ["unshare", "-n", "bash", "-c", script], capture_output=True, text=True, timeout=600, cwd=tmp_path
        )
    finally:
        shutil.rmtree(ray_temp, ignore_errors=True)
    assert result.returncode == 0, result.stderr[-3000:] + (tmp_path / "ray_start.log").read_text()[-2000:]
    interfaces = (tmp_path / "interfaces.txt").read_text().split()
    assert interfaces[0] == "lo" and len(interfaces) <= 4  # lo alone
    processes = (tmp_path / "ps.txt").read_text()
    assert (tmp_path / "killed").exists(), f"no Ray actor process to kill:\n{processes}"
    assert (tmp_path / "run1.rc").read_text().strip() == "0", result.stderr[-3000:]
    first, second = (json.loads((tmp_path / f"run{k}.json").read_text()) for k in (1, 2))
    assert (first["executor"], first["done"], first["failed"]) == ("ray", 2, {})
    (errors,) = first["retried"].values()  # the one task its actor died under, rendered again
    assert "the worker died while rendering it; Ray actor: " in errors[0]
    assert (second["done"], second["skipped"]) == (0, 2)
    # The second run estimated the two renders on a Ray actor (a pair each, or a recorded failure).
    estimated = second["estimate"]
    # (128 px tiny frames: MediaPipe may find nobody in them, a failure recorded by the actor)
    assert estimated["estimated"] + len(estimated["failed"]) == 2, estimated
    assert estimated["workers"] and all(w.startswith("ray actor ") for w in estimated["workers"]), estimated
    manifest = json.loads((tmp_path / "shards" / "manifest.json").read_text())
    assert {t for ids in manifest["shards"].values() for t in ids} | set(manifest["failed"]) == {
        "tiny-job-000000",
        "tiny-job-000001",
    }
    out = tmp_path / "out" / "tiny-job"
    assert [p.name for p in out.iterdir() if p.name.startswith(".")] == []  # the killed try's partial is gone
    for folder in task_folders(job_file):
        info = json.loads((folder / "task.json").read_text())
        assert (folder / "done.json").is_file() and (folder / "contact_sheet.png").is_file()
        assert len(info["frames"]) == 8 and Path(info["job"]["output_root"]).is_absolute()
    status = json.loads(render("status", "--json", job_file).stdout)
    assert (status["done"], status["pending"]) == (2, 0)


def test_a_changed_job_does_not_reuse_tasks_rendered_from_the_old_one(bank, tmp_path):
    job_file = write_job(tmp_path, bank)
    assert render("run", job_file).returncode == 0
    job_file.write_text(job_file.read_text().replace("samples = 1", "samples = 2"))
    result = render("run", job_file)
    assert result.returncode == 2
    assert "rendered from a different job ([render] samples differs: 1 then, 2 now)" in result.stderr
    # The executor settings are not part of what was rendered, and a job may grow: both are fine.
    job_file.write_text(
        job_file.read_text().replace("samples = 2", "samples = 1").replace("attempts = 2", "attempts = 3")
    )
    result = render("run", "--json", job_file)
    assert result.returncode == 0 and json.loads(result.stdout)["skipped"] == 2
    job_file.write_text(job_file.read_text().replace("\nclips = 2\n", "\nclips = 3\n"))
    result = render("run", "--json", job_file)
    assert result.returncode == 0 and (json.loads(result.stdout)["skipped"], json.loads(result.stdout)["done"]) == (
        2,
        1,
    )


def test_a_missing_hdri_bank_is_built_on_first_use(tmp_path):
    from dataclasses import replace

    from datagen.farm.job import JobSpec, LightingSettings
    from datagen.farm.sources import job_hdri_bank

    folder = tmp_path / "not-yet" / "bank"
    job = replace(JobSpec(), lighting=replace(LightingSettings(), hdri_bank=str(folder)))
    bank = job_hdri_bank(job)
    assert len(bank) == 30 and (folder / "manifest.json").is_file()
    assert all(e.path.is_file() for e in bank)
    assert [e.id for e in job_hdri_bank(job)] == [e.id for e in bank]  # the second call reuses it


@pytest.mark.reliability
def test_an_unreadable_or_nan_clip_in_the_library_fails_its_own_task_alone(bank, tmp_path):
    import numpy as np

    from datagen.farm.job import load_job
    from datagen.farm.tasks import expand_tasks
    from datagen.motion.library import MotionLibrary
    from datagen.motion.procedural import generate_library

    library = MotionLibrary(tmp_path / "lib", create=True)
    clips = generate_library(4, seed=3, fps=30.0)
    for clip in clips:
        library.add(clip, fingerprint=f"test:{clip.clip_id}", quality={})
    job_file = write_job(tmp_path, bank, attempts=1)
    job_file.write_text(
        job_file.read_text()
        .replace('library = "procedural"', f'library = "{tmp_path / "lib"}"')
        .replace("\nclips = 2\n", "\nclips = 4\n")
    )
    job = load_job(job_file)
    tasks, _ = expand_tasks(job, JobMotion(job).entries())
    cut, nan = tasks[0], tasks[2]
    cut_file, nan_file = library.clip_path(cut.clip_id), library.clip_path(nan.clip_id)
    good = {p: p.read_bytes() for p in (cut_file, nan_file)}
    cut_file.write_bytes(good[cut_file][: len(good[cut_file]) // 2])  # a copy that stopped half-way
    with np.load(nan_file) as data:
        arrays = dict(data)
    arrays["root_translation"][3, 1] = np.nan
    np.savez(nan_file, **arrays)

    result = render("run", "--json", job_file)
    assert result.returncode == 1, result.stderr[-2000:]
    summary = json.loads(result.stdout)
    assert summary["done"] == 2 and sorted(summary["failed"]) == [cut.task_id, nan.task_id]
    assert str(cut_file) in summary["failed"][cut.task_id] and "unreadable clip" in summary["failed"][cut.task_id]
    assert f"{nan.clip_id}: root_translation has NaN" in summary["failed"][nan.task_id]
    out = tmp_path / "out" / "tiny-job"
    assert sorted(p.parent.name for p in out.glob("*/done.json")) == sorted(
        {t.task_id for t in tasks} - {cut.task_id, nan.task_id}
    )
    assert not (out / cut.task_id).exists() and not (out / nan.task_id).exists()
    status = json.loads(render("status", "--json", job_file).stdout)
    assert (status["done"], status["failed"], status["pending"]) == (2, 2, 0)

    # With the clips restored, a rerun renders the two failed tasks and leaves the others be.
    for path, data in good.items():
        path.write_bytes(data)
    before = {t.task_id: (out / t.task_id / "done.json").stat().st_mtime_ns for t in (tasks[1], tasks[3])}
    result = render("run", "--json", job_file)
    assert result.returncode == 0, result.stdout + result.stderr[-2000:]
    assert (json.loads(result.stdout)["done"], json.loads(result.stdout)["skipped"]) == (2, 2)
    assert {t: (out / t / "done.json").stat().st_mtime_ns for t in before} == before
