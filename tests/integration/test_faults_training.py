"""Faults injected into real training and shard writing: a SIGKILLed `trainer fit`, a corrupted
latest checkpoint, and a full disk (a small tmpfs in a private mount namespace) under shard and
checkpoint writes. Nothing finished is lost and nothing half-written passes for finished."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from tests.fixtures.commands import trainer_fit_command
from tests.fixtures.shards import write_example_shard

pytestmark = pytest.mark.reliability
CONFIG = "[optim]\ncheckpoint_every = 5\nlog_every = 1\nval_every = 1000\nwarmup_steps = 2\n"
can_mount = pytest.mark.skipif(
    os.geteuid() != 0 or not shutil.which("unshare"),
    reason="a full disk is a small tmpfs mounted in a private namespace (needs root, unshare)",
)


@pytest.fixture(scope="module")
def shard_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shards")
    write_example_shard(folder / "shard-000000.h5", 8, num_frames=40, seed=2)
    return folder


def fit_command(shard_dir: Path, run: Path, config: Path, *extra: str) -> list[str]:
    return trainer_fit_command(shard_dir, run, "--config", str(config), *extra)


def weights(path: Path) -> dict:
    return torch.load(path, map_location="cpu", weights_only=False)["model"]


@pytest.mark.slow
def test_a_sigkilled_run_resumes_to_the_uninterrupted_result(shard_dir, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    straight = subprocess.run(
        fit_command(shard_dir, tmp_path / "straight", config, "--max-steps", "60"),
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert straight.returncode == 0, straight.stderr[-2000:]
    run = tmp_path / "killed"
    proc = subprocess.Popen(
        fit_command(shard_dir, run, config, "--max-steps", "60"),
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    latest = run / "checkpoints" / "latest"
    deadline = time.time() + 300
    while time.time() < deadline and not (latest.is_file() and latest.read_text().strip() >= "step-00000010.pt"):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kept = sorted(p.name for p in (run / "checkpoints").glob("step-*.pt"))
    assert kept and "step-00000060.pt" not in kept, kept  # killed well before the end
    for name in kept:  # whatever is there under a finished name loads
        assert weights(run / "checkpoints" / name)
    resumed = subprocess.run(
        [sys.executable, "-m", "trainer", "fit", "--shards", str(shard_dir), "--out", str(run), "--resume"],
        env=env,
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    a = weights(tmp_path / "straight" / "checkpoints" / "step-00000060.pt")
    b = weights(run / "checkpoints" / "step-00000060.pt")
    for k in a:
        torch.testing.assert_close(b[k], a[k], rtol=1e-5, atol=1e-6)
    rows = [json.loads(r) for r in (run / "metrics.jsonl").read_text().splitlines()]
    steps = [r["step"] for r in rows if "split" not in r]
    assert steps == list(range(1, 61))  # every step logged once: the rows past the checkpoint were redone, not doubled


@pytest.mark.slow
def test_a_corrupted_latest_checkpoint_falls_back_to_the_previous_one(shard_dir, tmp_path):
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    run = tmp_path / "run"
    first = subprocess.run(
        fit_command(shard_dir, run, config, "--max-steps", "10"), capture_output=True, text=True, timeout=600
    )
    assert first.returncode == 0, first.stderr[-2000:]
    before = weights(run / "checkpoints" / "step-00000005.pt")
    latest = run / "checkpoints" / "step-00000010.pt"
    data = bytearray(latest.read_bytes())
    data[len(data) // 3 : len(data) // 3 + 64] = b"\xff" * 64  # a disk fault inside the finished file
    latest.write_bytes(bytes(data[: len(data) // 2]))
    resumed = subprocess.run(
        [sys.executable, "-m", "trainer", "fit", "--shards", str(shard_dir), "--out", str(run), "--resume", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    assert "step-00000010.pt: not a readable checkpoint" in resumed.stderr
    assert "resuming from step-00000005.pt instead" in resumed.stderr
    redone = torch.load(latest, map_location="cpu", weights_only=False)
    assert redone["step"] == 10 and set(redone["model"]) == set(before)
    # With no readable checkpoint at all the run is refused, naming the problem.
    for path in (run / "checkpoints").glob("step-*.pt"):
        path.write_bytes(b"\x00" * 100)
    none_left = subprocess.run(
        [sys.executable, "-m", "trainer", "fit", "--shards", str(shard_dir), "--out", str(run), "--resume"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert none_left.returncode == 2 and "no readable checkpoint to resume from" in none_left.stderr


def in_small_disk(size: str, script: str, mount: Path) -> subprocess.CompletedProcess:
    mount.mkdir(parents=True, exist_ok=True)
    return subprocess.run(
        ["unshare", "-m", "bash", "-c", f"mount -t tmpfs -o size={size} tmpfs {mount} && {script}"],
        capture_output=True,
        text=True,
        timeout=600,
    )


@can_mount
def test_a_full_disk_under_shard_writing_keeps_the_previous_shard(tmp_path):
    disk = tmp_path / "disk"
    py = sys.executable
    script = (
        f"{py} -m datagen shards example {disk}/a.h5 --clips 2 --frames 30 && "
        f"cp {disk}/a.h5 {disk}/a.copy && "
        f"{py} -m datagen shards example {disk}/a.h5 --clips 200 --frames 600 --compression none; "
        f"echo rc=$?; {py} -m datagen shards check {disk}/a.h5 && cmp {disk}/a.h5 {disk}/a.copy && "
        f"echo SAME; ls -a {disk}"
    )
    result = in_small_disk("2m", script, disk)
    out = result.stdout + result.stderr
    assert "rc=1" in out or "rc=2" in out, out[-2000:]
    assert "no space left on the disk for clip" in result.stderr, out[-2000:]
    assert "SAME" in result.stdout, out[-2000:]  # the earlier complete shard is untouched and still checks
    assert ".tmp" not in result.stdout.split("SAME")[-1]  # no temporary file left behind
    assert "Traceback" not in result.stderr


@pytest.mark.slow
@can_mount
def test_a_full_disk_under_checkpoint_writing_keeps_the_previous_checkpoint(shard_dir, tmp_path):
    disk = tmp_path / "disk"
    config = tmp_path / "c.toml"
    config.write_text(CONFIG)
    run = disk / "run"
    # The first checkpoint (~0.5 MB with the optimiser state) fits; writing the second one fills the disk.
    script = (
        " ".join(fit_command(shard_dir, run, config, "--max-steps", "20"))
        + f"; echo rc=$?; cat {run}/checkpoints/latest; "
        f"{sys.executable} -c \"import torch; s = torch.load('{run}/checkpoints/step-00000005.pt', "
        f"weights_only=False); print('LOADED', s['step'])\"; ls -a {run}/checkpoints"
    )
    result = in_small_disk("800k", script, disk)
    out = result.stdout + result.stderr
    assert "rc=2" in result.stdout, out[-3000:]
    assert "could not write the step-10 checkpoint" in result.stderr and "step-00000005.pt is intact" in result.stderr
    assert "step-00000005.pt" in result.stdout and "LOADED 5" in result.stdout
    assert ".tmp" not in result.stdout and "Traceback" not in result.stderr


def test_a_checkpoint_whose_weights_changed_after_writing_is_refused(tmp_path):
    """torch does not check stored tensor bytes: the checkpoint's own SHA-256 must."""
    from datagen.skeleton import PARENTS
    from trainer.checkpoint import load_checkpoint, save_checkpoint
    from trainer.config import PRESETS
    from trainer.model import RefinerNetwork

    network = RefinerNetwork(PRESETS["tiny"].model)
    path = save_checkpoint(
        tmp_path / "run",
        0,
        {
            "model": network.state_dict(),
            "config": PRESETS["tiny"].to_dict(),
            "step": 0,
            "skeleton": {"name": "smpl24", "parents": list(PARENTS)},
        },
    )
    assert load_checkpoint(path)["step"] == 0
    state = torch.load(path, weights_only=False)
    name = next(iter(state["model"]))
    state["model"][name].view(-1)[0] += 1.0  # as a flipped byte in the stored tensor would
    torch.save(state, path)
    with pytest.raises(ValueError, match=f"{path.name}: damaged: its contents do not match the SHA-256"):
        load_checkpoint(path)
