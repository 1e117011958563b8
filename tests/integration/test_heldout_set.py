"""The committed held-out set (``make heldout``): valid shards, 24 renders, 6 per category,
and no body, performer or environment that a corpus job uses."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from tests.fixtures import CORPUS_JOB_FILES

REPO = Path(__file__).resolve().parents[2]
HELDOUT = REPO / "data" / "heldout"

pytestmark = pytest.mark.skipif(
    not (HELDOUT / "manifest.json").is_file(), reason=f"no committed held-out set in {HELDOUT} (make heldout)"
)


def test_the_committed_heldout_set_is_valid_and_shares_nothing_with_the_corpus():
    from datagen.estimate.rendered_pair import task_id_of_clip
    from datagen.shards.reader import read_shard

    files = sorted(HELDOUT.glob("shard-*.h5"))
    check = subprocess.run([sys.executable, "-m", "datagen", "shards", "check", *map(str, files)], capture_output=True)
    assert check.returncode == 0, check.stdout.decode()[-2000:]
    assert sum(f.stat().st_size for f in files) < 20 * 2**20  # small enough to commit
    clips = [clip for path in files for clip in read_shard(path)[1]]
    renders = {task_id_of_clip(c.clip_id): c for c in clips}
    assert len(renders) == 24
    assert (
        sorted(sum(c.category == k for c in renders.values()) for k in ("idle", "locomotion", "dynamic", "edge-case"))
        == [6] * 4
    )
    assert (HELDOUT / "job.toml").read_text() == (REPO / "configs" / "heldout" / "heldout.toml").read_text()
    assert (HELDOUT / "code_version.txt").read_text().strip()
    corpus = [tomllib.loads(p.read_text()) for p in CORPUS_JOB_FILES]
    bodies = {
        i
        for job in corpus
        for i in range(job["subjects"]["first_id"], job["subjects"]["first_id"] + job["subjects"]["count"])
    }
    environments = {e for job in corpus for e in job["lighting"]["environments"]}
    assert not {int(c.subject_id.split(":")[1]) for c in clips} & bodies
    assert not {c.hdri_id for c in clips} & environments
    # CMU subject 2 is the held-out set's (make corpus imports every other subject); the
    # procedural performers are seeds 9001-9004 (the corpus library is seed 1400).
    performers = {c.performer_id for c in clips}
    assert {p for p in performers if p.startswith("cmu:")} == {"cmu:02"}
    assert all(
        p.split(":")[1].split("-")[0] in {"9001", "9002", "9003", "9004"} for p in performers if p.startswith("proc:")
    )


@pytest.mark.needs_shared
def test_make_corpus_imports_every_cmu_subject_but_the_held_out_one(shared_dir):
    """The corpus's import line (make -n): every CMU clip of ../shared except subject 2's."""
    cmu = shared_dir / "motions" / "cmu"
    dry = subprocess.run(["make", "-C", str(REPO), "-n", "corpus", f"CMU={cmu}"], capture_output=True, text=True)
    (line,) = [x for x in dry.stdout.splitlines() if "motions import" in x]
    imported = {Path(w).name for w in line.split() if w.endswith(".bvh")}
    every = {p.name for p in cmu.glob("*.bvh")}
    assert imported == {n for n in every if not n.startswith("02_")} and len(imported) < len(every)
