"""`trainer ensemble`: several runs refine as one, their window outputs averaged, through every command."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from tests.fixtures.shards import write_example_shard


@pytest.fixture(scope="module")
def two_runs(tmp_path_factory):
    """Two tiny runs on one shard and split, trained from different seeds, and one on another split."""
    from trainer.config import PRESETS
    from trainer.train.fit import fit

    folder = tmp_path_factory.mktemp("ensemble")
    write_example_shard(folder / "shards" / "s.h5", 16, num_frames=72, seed=5)
    tiny = PRESETS["tiny"]
    for name, optim_seed, split_seed in (("a", 0, 0), ("b", 1, 0), ("other_split", 0, 7)):
        config = replace(
            tiny, optim=replace(tiny.optim, seed=optim_seed), data=replace(tiny.data, split_seed=split_seed)
        )
        fit([folder / "shards"], folder / name, config, max_steps=20)
    return folder


def test_an_ensemble_refines_with_the_mean_of_its_members_outputs(two_runs, tmp_path, capsys):
    from trainer.checkpoint import load_checkpoint
    from trainer.cli import main as trainer_main
    from trainer.refine.refiner import Refiner, crossfaded_windows
    from trainer.train.dataset import load_shards

    out = tmp_path / "ensemble.pt"
    assert trainer_main(["ensemble", str(two_runs / "a"), str(two_runs / "b"), "--out", str(out), "--json"]) == 0
    said = json.loads(capsys.readouterr().out)
    members = [Refiner.load(two_runs / "a"), Refiner.load(two_runs / "b")]
    assert [m["source"] for m in said["members"]] == [
        str(load_checkpoint(two_runs / r)["path"]) for r in ("a", "b")
    ] and said["parameters"] == 2 * sum(p.numel() for p in members[0].network.parameters())
    ensemble = Refiner.load(out)
    clip = load_shards([two_runs / "shards"]).clips[0]
    args = (clip.noisy_q, clip.noisy_root, clip.confidence.astype(np.float32), ensemble.window)
    rot6d, root, contact = crossfaded_windows(ensemble.network, *args)
    outputs = [crossfaded_windows(m.network, *args) for m in members]
    # the members disagree (different seeds), and the ensemble sits at their mean
    assert np.abs(outputs[0][0] - outputs[1][0]).max() > 1e-4
    np.testing.assert_allclose(rot6d, (outputs[0][0] + outputs[1][0]) / 2, atol=1e-5)
    np.testing.assert_allclose(root, (outputs[0][1] + outputs[1][1]) / 2, atol=1e-5)
    np.testing.assert_allclose(contact, (outputs[0][2] + outputs[1][2]) / 2, atol=1e-5)
    q, r = ensemble.refine(clip.noisy_q, clip.noisy_root)
    assert q.shape == clip.noisy_q.shape and np.isfinite(q).all() and np.isfinite(r).all()
    # trainer refine takes it as a checkpoint
    refined = tmp_path / "refined.bvh"
    code = trainer_main(["refine", str(out), str(two_runs / "shards" / "s.h5"), "--clip", clip.clip_id,
                         "--out", str(refined)])  # fmt: skip
    assert code == 0 and refined.read_text().startswith("HIERARCHY")
    # A member's own detail step (a tuned run) does not carry over: the ensemble's output is tuned anew.
    from trainer.checkpoint import save_state_atomic

    state = load_checkpoint(two_runs / "a")
    tuned_member = {k: v for k, v in state.items() if k != "path"}
    tuned_member["config"] = {**state["config"], "model": {**state["config"]["model"], "detail_gain": 2.0,
                                                           "root_sigma": 6.0}}  # fmt: skip
    save_state_atomic(tuned_member, tmp_path / "a-tuned.pt")
    again = tmp_path / "again.pt"
    assert trainer_main(["ensemble", str(tmp_path / "a-tuned.pt"), str(two_runs / "b"), "--out", str(again)]) == 0
    model = load_checkpoint(again)["config"]["model"]
    assert model["detail_gain"] == 1.0 and model["root_sigma"] == 0.0


def test_an_ensemble_tunes_and_ships_with_its_members_on_the_card(two_runs, tmp_path, capsys):
    from trainer.checkpoint import load_checkpoint
    from trainer.cli import main as trainer_main
    from trainer.refine.refiner import Refiner

    out, tuned, shipped = tmp_path / "ensemble.pt", tmp_path / "tuned.pt", tmp_path / "shipped"
    assert trainer_main(["ensemble", str(two_runs / "a"), str(two_runs / "b"), "--out", str(out)]) == 0
    assert "2 members" in capsys.readouterr().out
    shards = str(two_runs / "shards")
    assert trainer_main(["tune-detail", str(out), "--shards", shards, "--out", str(tuned), "--json"]) == 0
    tuning = json.loads(capsys.readouterr().out)
    state = load_checkpoint(tuned)
    assert len(state["members"]) == 2 and state["config"]["model"]["detail_gain"] == tuning["best"]["gain"]
    assert tuning["tuned_from"] == str(load_checkpoint(out)["path"])
    assert Refiner.load(tuned).network.config.detail_gain == tuning["best"]["gain"]
    assert trainer_main(["ship", str(tuned), "--corpus", shards, "--out", str(shipped)]) == 0
    card = json.loads((shipped / "model_card.json").read_text())
    assert [m["step"] for m in card["members"]] == [20, 20]
    assert card["members"][1]["source"] == str(load_checkpoint(two_runs / "b")["path"])
    assert "An ensemble of 2 runs" in (shipped / "MODEL_CARD.md").read_text()
    assert len(load_checkpoint(shipped / "refiner.pt")["members"]) == 2  # the slimmed file keeps the members


def test_an_ensemble_refuses_members_that_do_not_fit_together(two_runs, tmp_path, capsys):
    from trainer.checkpoint import load_checkpoint
    from trainer.cli import main as trainer_main
    from trainer.config import PRESETS
    from trainer.refine.refiner import Refiner
    from trainer.train.fit import fit

    out = tmp_path / "ensemble.pt"
    assert trainer_main(["ensemble", str(two_runs / "a"), "--out", str(out)]) == 2
    assert "needs 2 or more runs" in capsys.readouterr().err
    # another split: one member's validation clips would be another's training clips
    assert trainer_main(["ensemble", str(two_runs / "a"), str(two_runs / "other_split"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "other_split" in err and "split" in err and not out.exists()
    # training clips may differ (a pair one corpus build found and another did not); validation may not leak
    from trainer.checkpoint import save_state_atomic

    b = load_checkpoint(two_runs / "b")
    fewer = {k: v for k, v in b.items() if k != "path"} | {"split": b["split"] | {"train": b["split"]["train"][1:]}}
    save_state_atomic(fewer, tmp_path / "b-fewer.pt")
    assert trainer_main(["ensemble", str(two_runs / "a"), str(tmp_path / "b-fewer.pt"), "--out", str(out)]) == 0
    assert sorted(load_checkpoint(out)["split"]["train"]) == sorted(b["split"]["train"])  # the union
    leaked = fewer | {"split": b["split"] | {"train": b["split"]["train"] + b["split"]["val"][:1]}}
    save_state_atomic(leaked, tmp_path / "b-leaked.pt")
    assert trainer_main(["ensemble", str(two_runs / "a"), str(tmp_path / "b-leaked.pt"), "--out", str(out)]) == 2
    assert "trained on 1 of" in capsys.readouterr().err
    assert trainer_main(["ensemble", str(two_runs / "a"), str(two_runs / "b"), "--out", str(out)]) == 0
    # an ensemble given as a member gives its runs: a run joins it, a run already in it is refused
    assert trainer_main(["ensemble", str(out), str(two_runs / "a"), "--out", str(tmp_path / "nested.pt")]) == 2
    assert "the same weights as" in capsys.readouterr().err and not (tmp_path / "nested.pt").exists()
    grown = tmp_path / "grown.pt"
    c = replace(PRESETS["tiny"], optim=replace(PRESETS["tiny"].optim, seed=3))
    fit([two_runs / "shards"], tmp_path / "c", c, max_steps=20)
    assert trainer_main(["ensemble", str(out), str(tmp_path / "c"), "--out", str(grown), "--json"]) == 0
    said = json.loads(capsys.readouterr().out)
    assert [m["source"] for m in said["members"]] == [m["source"] for m in torch.load(out, weights_only=False)[
        "members"]] + [str(load_checkpoint(tmp_path / "c")["path"])]  # fmt: skip
    assert len(Refiner.load(grown).network.members) == 3
    assert load_checkpoint(grown)["code_version"] == load_checkpoint(tmp_path / "c")["code_version"]  # one code, once
    # the same weights under another name (a copy, or the run folder beside its own checkpoint) are one run
    import shutil

    shutil.copy(load_checkpoint(two_runs / "a")["path"], tmp_path / "a-copy.pt")
    for twin in (tmp_path / "a-copy.pt", load_checkpoint(two_runs / "a")["path"]):
        assert trainer_main(["ensemble", str(two_runs / "a"), str(twin), "--out", str(tmp_path / "twice.pt")]) == 2
        assert "the same weights as" in capsys.readouterr().err and not (tmp_path / "twice.pt").exists()
    with pytest.raises(ValueError, match="an ensemble"):  # fine-tuning starts from one run's weights
        fit([two_runs / "shards"], tmp_path / "init", PRESETS["tiny"], init=out, max_steps=1)
    assert torch.load(out, weights_only=False)["members"][0]["step"] == 20
