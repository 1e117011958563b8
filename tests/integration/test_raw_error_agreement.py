"""`datagen shards report` and `trainer eval` give the same raw (noisy-vs-clean) error for the
same clips: both score them with datagen.metrics.clip_metrics on the subject's own body."""

import json
from dataclasses import replace

import pytest

from datagen.cli import main as datagen_main
from datagen.metrics import POSED_ON
from datagen.shards.example import example_clip
from datagen.shards.writer import ShardWriter
from tests.fixtures.shards import write_example_shard
from trainer.cli import main as trainer_main
from trainer.config import PRESETS
from trainer.train.fit import fit


@pytest.fixture(scope="module")
def run_and_new_shard(tmp_path_factory):
    """An untrained run, and a shard of subjects and performers it never saw (all its clips are `heldout`)."""
    folder = tmp_path_factory.mktemp("agreement")
    write_example_shard(folder / "train" / "s.h5", 12, num_frames=40, seed=8)
    fit([folder / "train"], folder / "run", PRESETS["tiny"], max_steps=0)
    with ShardWriter(folder / "new" / "n.h5", fps=30.0) as writer:
        for i in range(3):  # example bodies are 0.9-1.1x the canonical one: the body choice shows
            clip = example_clip(30 + i, num_frames=37 + 5 * i, seed=9)
            writer.add_clip(replace(clip, clip_id=f"new-{i}", subject_id=f"body:80{i}", performer_id=f"new:{i}"))
    return folder


def test_shards_report_and_trainer_eval_give_the_same_raw_error(run_and_new_shard, capsys):
    folder = run_and_new_shard
    assert datagen_main(["shards", "report", "--json", str(folder / "new")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["posed_on"] == POSED_ON
    shards_raw = report["estimators"]["gaussian-jitter"]["all"]

    argv = ["eval", str(folder / "run"), "--shards", str(folder / "train"), str(folder / "new")]
    argv += ["--out", str(folder / "report"), "--split", "heldout", "--smoothnet-steps", "1"]
    assert trainer_main(argv) == 0
    assert f"posed on: {POSED_ON}" in capsys.readouterr().out
    metrics = json.loads((folder / "report" / "metrics.json").read_text())
    assert metrics["posed_on"] == POSED_ON and sorted(metrics["clips"]) == ["new-0", "new-1", "new-2"]
    eval_raw = metrics["metrics"]["raw"]["all"]

    assert shards_raw["clips"] == eval_raw["clips"] == 3 and shards_raw["frames"] == eval_raw["frames"]
    for name in ("mpjpe_mm", "pa_mpjpe_mm", "acceleration_error_mm", "foot_skating_mm_per_frame"):
        assert shards_raw[name] == pytest.approx(eval_raw[name], abs=1e-6), name
    assert shards_raw["mpjpe_mm"] > 1.0
