"""`make corpus` at a test size: its jobs rendered and estimated at once, and a run killed
with SIGKILL resumes without redoing finished tasks or leaving half-written output."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.reliability
def test_make_corpus_resumes_after_sigkill_without_redoing_finished_tasks(tmp_path):
    from datagen.farm.job import job_for_preset, job_toml
    from datagen.scene.hdri import build_bank

    venv = Path(sys.prefix)
    if not (venv / ".installed-all").exists():
        pytest.skip(f"make corpus runs in a venv made by `make setup`; {venv} is not one")
    build_bank(tmp_path / "bank", count=4, width=64)
    corpus = tmp_path / "corpus"
    base = job_for_preset("tiny", str(tmp_path / "renders"))
    job = replace(
        base,
        name="corpus-test",
        motion=replace(
            base.motion, library=str(corpus / "procedural-library"), clips=3, clip_frames=4, order="balanced"
        ),
        lighting=replace(base.lighting, hdri_bank=str(tmp_path / "bank")),
        render=replace(base.render, resolution=(192, 192)),
    )
    (tmp_path / "jobs").mkdir()
    (tmp_path / "jobs" / "procedural.toml").write_text(job_toml(job))
    command = [
        "make",
        "-C",
        str(REPO),
        "corpus",
        f"VENV={venv}",
        f"CORPUS={corpus}",
        f"CORPUS_JOBS={tmp_path / 'jobs'}",
    ]
    command += ["CMU=", "CORPUS_PROCEDURAL=3"]
    tasks = tmp_path / "renders" / "corpus-test"
    with open(tmp_path / "first.log", "w") as log:
        first = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and first.poll() is None and not list(tasks.glob("*/done.json")):
            time.sleep(0.2)
        os.killpg(first.pid, signal.SIGKILL)  # make, the renderer, the estimate worker: all of them
        first.wait()
    done_first = {p.parent.name: p.stat().st_mtime_ns for p in tasks.glob("*/done.json")}
    assert 1 <= len(done_first) < 3, (tmp_path / "first.log").read_text()[-3000:]
    second = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert second.returncode == 0, second.stdout[-3000:] + second.stderr[-3000:]
    for task_id, mtime in done_first.items():
        assert (tasks / task_id / "done.json").stat().st_mtime_ns == mtime, f"{task_id} was rendered again"
    assert sorted(p.parent.name for p in tasks.glob("*/done.json")) == [f"corpus-test-{i:06d}" for i in range(3)]
    assert not [p for p in tasks.iterdir() if p.name.startswith(".")]  # no partial task folder left
    shards = corpus / "shards"
    manifest = json.loads((shards / "manifest.json").read_text())
    estimated = {t for ids in manifest["shards"].values() for t in ids}
    assert estimated | set(manifest["failed"]) == set(done_first) | {f"corpus-test-{i:06d}" for i in range(3)}
    assert estimated and list((shards / ".pending").iterdir()) == []
    files = sorted(shards.glob("shard-*.h5"))
    check = subprocess.run([sys.executable, "-m", "datagen", "shards", "check", *map(str, files)], capture_output=True)
    assert check.returncode == 0, check.stdout.decode()[-2000:]
    assert re.search(r"pair-frames in \d+ s: \d+ pairs, \d+ pair-frames per hour", second.stdout), second.stdout[-2000:]
    assert "mediapipe-blazepose-full:" in second.stdout  # the shards report of the corpus


def corpus_jobs(folder: Path, **libraries: str) -> Path:
    """A CORPUS_JOBS folder: a tiny job per name, reading the given library folder."""
    from datagen.farm.job import job_for_preset, job_toml

    folder.mkdir()
    for name, library in libraries.items():
        base = job_for_preset("tiny", str(folder.parent / "renders"))
        (folder / f"{name}.toml").write_text(
            job_toml(replace(base, name=name, motion=replace(base.motion, library=library)))
        )
    return folder


def make_corpus(*args) -> subprocess.CompletedProcess:
    command = ["make", "-C", str(REPO), "corpus", f"VENV={Path(sys.prefix)}", "CMU=", "CORPUS_PROCEDURAL=1", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=120)


def test_make_corpus_refuses_jobs_reading_their_libraries_outside_corpus(tmp_path):
    # CORPUS=elsewhere made the libraries there while the jobs read build/corpus's
    jobs = corpus_jobs(tmp_path / "jobs", procedural=str(tmp_path / "other" / "procedural-library"))
    result = make_corpus(f"CORPUS={tmp_path / 'corpus'}", f"CORPUS_JOBS={jobs}")
    assert result.returncode == 2, result.stdout[-2000:]
    assert (
        f"reads {tmp_path}/other/procedural-library, not the library made in CORPUS={tmp_path}/corpus" in result.stderr
    )
    assert not (tmp_path / "corpus").exists()  # refused before any library is made


def test_make_corpus_with_cmu_empty_skips_the_cmu_job_even_when_its_library_is_there(tmp_path):
    corpus = tmp_path / "corpus"
    (corpus / "cmu-library").mkdir(parents=True)
    (corpus / "cmu-library" / "library.json").write_text("{}")  # an earlier run's import (never read here)
    jobs = corpus_jobs(tmp_path / "jobs", cmu=str(corpus / "cmu-library"))
    result = make_corpus(f"CORPUS={corpus}", f"CORPUS_JOBS={jobs}")
    assert f"== {jobs}/cmu.toml: skipped (CMU= empty" in result.stdout, result.stdout[-2000:] + result.stderr[-2000:]
    assert "render run" not in result.stdout


def test_make_heldout_refuses_a_job_reading_its_library_outside_heldout_work(tmp_path):
    # HELDOUT_WORK=elsewhere made the library there while configs/heldout/heldout.toml read build/heldout's
    work = tmp_path / "heldout"
    command = [
        "make",
        "-C",
        str(REPO),
        "heldout",
        f"VENV={Path(sys.prefix)}",
        f"CMU={tmp_path}/cmu",
        f"HELDOUT_WORK={work}",
    ]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and f"reads build/heldout/library, not {work}/library" in result.stderr, result.stderr
    assert not work.exists()
