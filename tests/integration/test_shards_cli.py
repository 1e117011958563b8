import json
import subprocess
import sys

import h5py
import numpy as np
import pytest

from datagen.cli import main
from datagen.shards import write_shard
from tests.fixtures.shards import full_clip


def datagen(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "datagen", *argv], capture_output=True, text=True, timeout=120)


@pytest.fixture
def shard_dir(tmp_path, rng):
    d = tmp_path / "shards"
    write_shard(d / "a.h5", [full_clip(rng, "a0"), full_clip(rng, "a1", 60, "idle", subject="body:0002")], fps=30.0)
    write_shard(d / "sub" / "b.h5", [full_clip(rng, "b0", 25, "dynamic")], fps=30.0)
    return d


def test_check_exits_0_on_valid_shards_including_directories(shard_dir):
    result = datagen("shards", "check", str(shard_dir))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "2 of 2 shards valid" in result.stdout and "a.h5: 2 clips, 100 frames" in result.stdout


def test_check_exits_1_and_names_file_clip_and_fault(shard_dir, tmp_path):
    bad = shard_dir / "a.h5"
    with h5py.File(bad, "a") as f:
        f["clips/a1/noisy/rotations_quat_wxyz"][10, 5] = [0.0, 0.0, 0.0, 0.0]
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"\x00" * 100)
    result = datagen("shards", "check", str(shard_dir), str(junk))
    assert result.returncode == 1
    assert f"{bad}: clip a1: noisy/rotations_quat_wxyz: 1 non-unit quaternions" in result.stdout
    assert "worst at frame 10 joint 5: norm 0.000000" in result.stdout
    assert f"{junk}: not an HDF5 file" in result.stdout
    assert "1 of 3 shards valid" in result.stdout

    report = json.loads(datagen("shards", "check", "--json", str(shard_dir)).stdout)
    assert report["ok"] is False
    (a,) = [s for s in report["shards"] if s["path"] == str(bad)]
    assert a["first_bad_clip"] == "a1" and a["problems"][0]["clip"] == "a1"


def test_check_and_info_give_a_clear_error_for_missing_paths(shard_dir, tmp_path, capsys):
    # check goes on past a missing path or an empty folder: each is a bad entry, the rest are checked
    (tmp_path / "empty").mkdir()
    missing, empty = tmp_path / "nope.h5", tmp_path / "empty"
    assert main(["shards", "check", str(missing), str(shard_dir), str(empty)]) == 1
    out = capsys.readouterr().out
    assert f"BAD  {missing}: 1 problem\n" in out and f"{missing}: no such file or directory" in out
    assert f"{empty}: directory holds no *.h5 shard files" in out and "2 of 4 shards valid" in out
    assert main(["shards", "check", "--json", str(missing)]) == 1
    assert json.loads(capsys.readouterr().out)["shards"][0]["ok"] is False
    assert main(["shards", "info", str(tmp_path / "empty")]) == 2
    assert "holds no *.h5 shard files" in capsys.readouterr().err


def test_info_counts_clips_frames_subjects_and_categories(shard_dir):
    result = datagen("shards", "info", "--json", str(shard_dir))
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    total = info["total"]
    assert (total["shards"], total["clips"], total["frames"], total["subjects"]) == (2, 3, 125, 2)
    assert total["categories"] == {"dynamic": 1, "idle": 1, "locomotion": 1}
    assert total["fps"] == [30.0] and total["schema_versions"] == [1]
    a = next(s for s in info["shards"] if s["path"].endswith("a.h5"))
    assert a["estimators"] == {"mediapipe-blazepose 0.10.21": 2}
    text = datagen("shards", "info", str(shard_dir)).stdout
    assert "clips 2, frames 100" in text and "total: 2 shards, 3 clips, 125 frames" in text


def test_example_writes_a_valid_shard(tmp_path):
    out = tmp_path / "ex.h5"
    result = datagen("shards", "example", str(out), "--clips", "3", "--frames", "45", "--compression", "gzip")
    assert result.returncode == 0, result.stderr
    assert datagen("shards", "check", str(out)).returncode == 0
    info = json.loads(datagen("shards", "info", "--json", str(out)).stdout)["shards"][0]
    assert info["clips"] == 3 and info["frames"] == 135


def test_skeleton_command_prints_the_table_and_json():
    result = datagen("skeleton", "--json")
    data = json.loads(result.stdout)
    assert data["joint_names"][18] == "left_elbow" and data["parents"][18] == 16
    assert np.allclose(np.asarray(data["canonical_rest_offsets_m"])[0], 0)
    assert "left_elbow" in datagen("skeleton").stdout
