"""Damaged shards: killed mid-write, a flipped byte, a future schema version. `datagen shards
check` names each one; the trainer refuses it or, with `[data] bad_shards = "skip"`, leaves it
out with a warning; a bad shard's clips are never trained on."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import pytest

from tests.fixtures.shards import write_example_shard
from trainer.train.dataset import load_shards

pytestmark = pytest.mark.reliability


def write(path: Path, clips: int, first: int = 0) -> Path:
    write_example_shard(path, clips, num_frames=60, seed=4, first=first)
    return path


def check(*paths: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "datagen", "shards", "check", *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=300,
    )


@pytest.fixture()
def damaged(tmp_path):
    """A good shard and three damaged ones, each as real faults leave them."""
    good = write(tmp_path / "good.h5", 6)
    flipped = write(tmp_path / "flipped.h5", 4, first=10)
    data = bytearray(flipped.read_bytes())
    data[len(data) // 2] ^= 0x04  # one bit, in the middle of the clips' data
    flipped.write_bytes(bytes(data))
    cut = write(tmp_path / "cut.h5", 4, first=20)
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size * 2 // 3])  # a copy that stopped early
    future = write(tmp_path / "future.h5", 4, first=30)
    with h5py.File(future, "r+") as f:
        f.attrs["schema_version"] = 2
    return tmp_path, good, {"flipped": flipped, "cut": cut, "future": future}


def test_shards_check_names_each_damaged_shard_and_passes_the_good_one(damaged):
    _, good, bad = damaged
    result = check(good, *bad.values())
    assert result.returncode == 1
    out = result.stdout + result.stderr
    assert "1 of 4 shards valid" in out
    assert f"{bad['flipped']}: clip example-001" in out and "corrupted data" in out
    assert "truncated file" in out and str(bad["cut"]) in out
    assert "unknown schema version 2; this mocap-refinery reads version 1" in out and str(bad["future"]) in out
    assert check(good).returncode == 0


@pytest.mark.parametrize("fault", ["flipped", "cut", "future"])
def test_the_trainer_refuses_a_damaged_shard_naming_it(damaged, fault):
    _, good, bad = damaged
    with pytest.raises(ValueError) as err:
        load_shards([good, bad[fault]])
    assert str(bad[fault]) in str(err.value) and "refusing to train on it" in str(err.value)


@pytest.mark.slow
def test_skip_leaves_the_bad_shards_out_whole_with_a_warning(damaged):
    _, good, bad = damaged
    warnings = []
    data = load_shards([good, *bad.values()], bad_shards="skip", warn=warnings.append)
    assert sorted(c.clip_id for c in data.clips) == [f"example-{i:04d}" for i in range(6)]  # only the good shard's
    assert set(data.bad_shards) == {str(p) for p in bad.values()} and len(warnings) == 3
    assert all(w.startswith("skipping ") for w in warnings)
    fit = lambda run, *extra: subprocess.run(  # noqa: E731
        [
            sys.executable,
            "-m",
            "trainer",
            "fit",
            "--shards",
            str(good),
            *map(str, bad.values()),
            "--out",
            str(damaged[0] / run),
            "--preset",
            "tiny",
            "--max-steps",
            "1",
            *extra,
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    refused = fit("refused")
    assert refused.returncode == 2 and "refusing to train on it" in refused.stderr and "Traceback" not in refused.stderr
    assert not (damaged[0] / "refused" / "checkpoints").exists()
    config = damaged[0] / "skip.toml"
    config.write_text('[data]\nbad_shards = "skip"\n')
    for run, extra in (("by-config", ("--config", str(config))), ("by-flag", ("--bad-shards", "skip"))):
        skipped = fit(run, *extra)
        assert skipped.returncode == 0, skipped.stderr[-2000:]
        assert "3 bad shards skipped" in skipped.stdout and skipped.stderr.count("trainer: warning: skipping") == 3


def test_a_shard_killed_mid_write_leaves_no_file_that_looks_finished(tmp_path):
    out = tmp_path / "big.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "datagen", "shards", "example", str(out), "--clips", "400", "--frames", "600"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp_path.glob(".big.h5.*.tmp")):
        time.sleep(0.02)
    time.sleep(0.5)  # well into writing clips
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL
    assert not out.exists()  # only the hidden temporary file, which no shard glob matches
    assert list(tmp_path.glob(".big.h5.*.tmp")) and not list(tmp_path.glob("*.h5"))
    with pytest.raises(ValueError, match=r"holds no \*\.h5 shard files"):
        load_shards([tmp_path])
