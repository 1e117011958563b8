"""The trainer on real shards and real torch: identity at start, overfitting, yaw and mirror
handling, finite FK gradients, exact resume, grouped splits and a 2-process DDP run."""

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from datagen.shards.example import example_clip
from datagen.shards.writer import ShardWriter
from tests.fixtures.commands import trainer_fit_command
from tests.fixtures.shards import write_example_shard
from trainer.config import PRESETS, ConfigError, load_config
from trainer.model import RefinerNetwork
from trainer.train.dataset import WindowDataset, load_shards
from trainer.train.losses import refiner_loss
from trainer.train.split import SplitError, split_clips


@pytest.fixture(scope="module")
def shard_dir(tmp_path_factory):
    folder = tmp_path_factory.mktemp("shards")
    write_example_shard(folder / "shard-000000.h5", 12, num_frames=48, seed=1)
    return folder


def tiny(**optim):
    c = PRESETS["tiny"]
    return replace(c, optim=replace(c.optim, **optim))


def test_the_untrained_model_is_the_identity_and_max_steps_0_writes_it(shard_dir, tmp_path):
    x, conf, root = torch.randn(2, 16, 24, 6), torch.rand(2, 16, 24), torch.randn(2, 16, 3)
    factorized = RefinerNetwork(replace(PRESETS["tiny"].model, attention="factorized"))
    assert all(torch.equal(a, b) for a, b in zip(factorized(x, conf, root), (x, root)))
    model = RefinerNetwork(PRESETS["tiny"].model)
    rot, out_root = model(x, conf, root)
    assert torch.equal(rot, x) and torch.equal(out_root, root)
    contacts = model(x, conf, root, True)[2]  # and calls no foot planted, so foot lock leaves it alone
    assert contacts.shape == (2, 16, 2) and bool((torch.sigmoid(contacts) < 0.05).all())
    command = trainer_fit_command(shard_dir, tmp_path / "run", "--max-steps", "0", "--json")
    result = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    from trainer.checkpoint import load_checkpoint

    state = load_checkpoint(tmp_path / "run")
    assert state["step"] == 0 and state["config"]["preset"] == "tiny" and state["skeleton"]["name"] == "smpl24"
    loaded = RefinerNetwork(PRESETS["tiny"].model)
    loaded.load_state_dict(state["model"])
    assert torch.equal(loaded(x, conf, root)[0], x)
    assert set(state["split"]) == {"train", "val", "test"}


@pytest.mark.slow
def test_training_overfits_a_few_windows(shard_dir, tmp_path):
    from trainer.train.fit import fit

    config = tiny(learning_rate=3e-3, warmup_steps=10, log_every=1, val_every=10_000, batch_size=4)
    config = replace(config, data=replace(config.data, mirror_probability=0.0, stride=32, split=(1.0, 0.0, 0.0)))
    fit([shard_dir], tmp_path / "run", config, max_steps=150)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    losses = [r["loss"] for r in rows if "split" not in r]
    assert np.mean(losses[-10:]) < 0.5 * np.mean(losses[:5]), (losses[:5], losses[-10:])
    assert all(
        set(r) >= {"step", "loss", "rotation", "root", "position", "velocity", "acceleration", "contact", "lr"}
        for r in rows
        if "split" not in r
    )
    contact = [r["contact"] for r in rows if "split" not in r]  # the contact head learns the planted feet too
    assert np.mean(contact[-10:]) < 0.75 * np.mean(contact[:5]), (contact[:5], contact[-10:])
    # What `tensorboard --logdir RUN/tensorboard` shows: every logged step of the loss and its terms.
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    events = EventAccumulator(str(tmp_path / "run" / "tensorboard"))
    events.Reload()
    assert {"train/loss", "train/rotation", "train/acceleration", "train/lr"} <= set(events.Tags()["scalars"])
    assert [e.step for e in events.Scalars("train/loss")] == [r["step"] for r in rows if "split" not in r]


def _rotated_shard(folder: Path, angle: float) -> Path:
    """The example clips turned about +Z by ``angle`` (clean and noisy alike)."""
    from datagen.yaw import rotate_about_z

    with ShardWriter(folder / "turned.h5", fps=30.0) as writer:
        for i in range(3):
            clip = example_clip(i, num_frames=48, seed=1)
            nq, nr = rotate_about_z(clip.noisy.rotations_quat_wxyz, clip.noisy.root_translation, angle)
            cq, cr = rotate_about_z(clip.clean.rotations_quat_wxyz, clip.clean.root_translation, angle)
            writer.add_clip(
                replace(
                    clip,
                    noisy=replace(
                        clip.noisy,
                        rotations_quat_wxyz=nq.astype(np.float32),
                        root_translation=(nr + [3.0, -2.0, 0]).astype(np.float32),
                    ),
                    clean=replace(
                        clip.clean,
                        rotations_quat_wxyz=cq.astype(np.float32),
                        root_translation=(cr + [3.0, -2.0, 0]).astype(np.float32),
                    ),
                )
            )
    return folder / "turned.h5"


def test_the_best_validation_checkpoint_is_kept_and_patience_stops_the_run(shard_dir, tmp_path):
    from trainer.checkpoint import load_checkpoint
    from trainer.train.dataset import load_shards
    from trainer.train.fit import fit, keep_if_best, split_by_identity, start_training

    config = tiny(val_every=5, checkpoint_every=1000, early_stop_patience=2)
    # The rule, on a real run's state: a new lowest MPJPE is kept as best.pt; 2 validations without one stop.
    data = load_shards([shard_dir])
    t = start_training(tmp_path / "rule", config, data, split_by_identity(data, config), None, None, 50, 0, 1)
    t.step = 5
    assert (
        keep_if_best(t, 60.0) is False and load_checkpoint(tmp_path / "rule" / "checkpoints" / "best.pt")["step"] == 5
    )
    t.step = 10
    assert keep_if_best(t, 55.0) is False and t.best == {"mpjpe_mm": 55.0, "step": 10, "since": 0}
    t.step = 15
    assert keep_if_best(t, 55.0) is False  # a tie is no improvement
    t.step = 20
    assert keep_if_best(t, 58.0) is True and t.best["since"] == 2
    assert load_checkpoint(tmp_path / "rule" / "checkpoints" / "best.pt")["step"] == 10
    # A whole run: best.pt is the validation with the lowest MPJPE; an early stop finishes the run.
    summary = fit([shard_dir], tmp_path / "run", config, max_steps=60)
    rows = [json.loads(line) for line in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    val = [r for r in rows if r.get("split") == "val"]
    lowest = min(val, key=lambda r: (r["mpjpe_mm"], r["step"]))
    assert summary["best_validation"]["step"] == lowest["step"]
    assert load_checkpoint(tmp_path / "run" / "checkpoints" / "best.pt")["step"] == lowest["step"]
    latest = load_checkpoint(tmp_path / "run")
    if summary["steps"] < 60:  # stopped early: the last two validations found nothing lower
        assert all(r["mpjpe_mm"] >= lowest["mpjpe_mm"] for r in val[-2:]) and latest["total_steps"] == summary["steps"]
    assert fit([shard_dir], tmp_path / "run", config, resume=True)["steps"] == summary["steps"]


def test_a_time_budget_sizes_the_run_from_its_measured_pace(shard_dir, tmp_path):
    from trainer.checkpoint import load_checkpoint
    from trainer.train.fit import TIMING_STEPS, fit

    summary = fit([shard_dir], tmp_path / "run", tiny(val_every=10_000), max_steps=100_000, max_minutes=0.05)
    # Sized to its pace (100,000 tiny steps would take hours); no wall-clock bound here, machines vary.
    assert TIMING_STEPS <= summary["steps"] == summary["total_steps"] < 100_000
    assert load_checkpoint(tmp_path / "run")["total_steps"] == summary["steps"]


def test_yaw_canonicalisation_makes_the_loss_invariant_to_a_global_yaw(tmp_path):
    torch.manual_seed(0)
    model = RefinerNetwork(PRESETS["tiny"].model)
    for head in (model.rotation_head, model.root_head):  # a model that changes its input
        torch.nn.init.normal_(head.weight, std=0.05)
    losses = []
    for k, angle in enumerate((0.0, 1.1, -2.7)):
        (tmp_path / str(k)).mkdir()
        data = load_shards([_rotated_shard(tmp_path / str(k), angle)])
        dataset = WindowDataset(data, [c.clip_id for c in data.clips], window=16, stride=16)
        batch = {key: torch.stack([dataset[i][key] for i in range(len(dataset))]) for key in dataset[0]}
        rot, root = model(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"])
        losses.append(refiner_loss(rot, root, batch, PRESETS["tiny"].loss, data.parents)[0].item())
    assert losses[0] > 0.01
    np.testing.assert_allclose(losses, losses[0], rtol=1e-4)


@pytest.mark.parametrize("view_input", [False, True])
def test_a_refiner_turns_its_windows_as_it_was_trained(shard_dir, tmp_path, view_input):
    """Refining a turned clip is the refined clip turned, unless the model takes the camera's
    direction as an input: then where the body faces relative to the camera changes what it does.
    A checkpoint carries ``view_input`` to ``Refiner.load``."""
    from datagen.yaw import rotate_about_z
    from trainer.refine.refiner import Refiner
    from trainer.train.fit import fit

    base = tiny(max_steps=0)
    config = replace(base, model=replace(base.model, view_input=view_input), data=replace(base.data, window=16))
    fit([shard_dir], tmp_path / "run", config)
    refiner = Refiner.load(tmp_path / "run")
    assert (refiner.network.view_input is not None) == view_input
    torch.manual_seed(0)
    for head in (refiner.network.rotation_head, refiner.network.root_head):
        torch.nn.init.normal_(head.weight, std=0.05)
    clip = example_clip(0, num_frames=40, seed=3)
    q, root = clip.noisy.rotations_quat_wxyz.astype(np.float64), clip.noisy.root_translation.astype(np.float64)
    refined = refiner.refine(q, root, 30.0, foot_lock=False)
    turned_q, turned_root = rotate_about_z(q, root, 1.3)
    refined_turned = refiner.refine(turned_q, turned_root, 30.0, foot_lock=False)
    expected_q, expected_root = rotate_about_z(*refined, 1.3)
    gap = (
        np.abs(np.abs((expected_q * refined_turned[0]).sum(-1)) - 1).max()
        + np.abs(expected_root - refined_turned[1]).max()
    )
    if not view_input:
        assert gap < 1e-4
    else:
        assert gap > 1e-3


def test_windows_carry_the_cameras_direction_in_their_frame(shard_dir):
    """camera_view is the ground frame's +Y turned into the window's frame, x negated when mirrored;
    a view_input model needs it and its output depends on it."""
    from datagen.yaw import yaw_from_root_quat_wxyz

    data = load_shards([shard_dir])
    ids = [c.clip_id for c in data.clips[:2]]
    plain = WindowDataset(data, ids, window=16, stride=16)
    mirrored = WindowDataset(data, ids, window=16, stride=16, mirror_probability=1.0)
    clip = data.clips[0]
    yaw = float(yaw_from_root_quat_wxyz(clip.noisy_q[0, 0]))
    np.testing.assert_allclose(plain[0]["camera_view"].numpy(), [np.sin(yaw), np.cos(yaw)], atol=1e-6)
    np.testing.assert_allclose(mirrored[0]["camera_view"].numpy(), [-np.sin(yaw), np.cos(yaw)], atol=1e-6)
    torch.manual_seed(0)
    model = RefinerNetwork(replace(PRESETS["tiny"].model, view_input=True))
    torch.nn.init.normal_(model.rotation_head.weight, std=0.05)
    x, conf, root = torch.randn(2, 16, 24, 6), torch.rand(2, 16, 24), torch.randn(2, 16, 3)
    with pytest.raises(ValueError, match=r"view_input: give each window's camera direction"):
        model(x, conf, root)
    ahead, aside = torch.tensor([[0.0, 1.0]] * 2), torch.tensor([[1.0, 0.0]] * 2)
    assert not torch.allclose(model(x, conf, root, view=ahead)[0], model(x, conf, root, view=aside)[0])


def test_the_pelvis_relative_position_term_leaves_the_translation_to_the_root_term(shard_dir, tmp_path):
    from datagen.rotations import matrix_to_rot6d
    from trainer.torch_rotations import rot6d_to_matrix

    data = load_shards([shard_dir])
    dataset = WindowDataset(data, [c.clip_id for c in data.clips[:2]], window=16, stride=16)
    batch = {key: torch.stack([dataset[i][key] for i in range(len(dataset))]) for key in dataset[0]}
    world, pelvis = PRESETS["tiny"].loss, replace(PRESETS["tiny"].loss, position_frame="pelvis")
    shifted = batch["clean_root"] + torch.tensor([0.3, -0.2, 0.1])  # the whole body moved, posed right
    for weights, moved in ((world, True), (pelvis, False)):
        terms = refiner_loss(batch["clean_rot6d"], shifted, batch, weights, data.parents)[1]
        assert terms["root"].item() == pytest.approx(0.2, abs=1e-5)
        assert (terms["position"].item() > 0.1) == moved and terms["position"].item() < 0.21
    turned = batch["clean_rot6d"].clone()  # the pelvis tilted 30 degrees: every joint moves about it
    tilt = torch.tensor([[1.0, 0.0, 0.0], [0.0, 0.866, -0.5], [0.0, 0.5, 0.866]])
    turned[:, :, 0] = torch.as_tensor(
        matrix_to_rot6d((tilt @ rot6d_to_matrix(batch["clean_rot6d"][:, :, 0])).numpy()), dtype=torch.float32
    )
    assert refiner_loss(turned, batch["clean_root"], batch, pelvis, data.parents)[1]["position"].item() > 0.05
    (tmp_path / "bad.toml").write_text('[loss]\nposition_frame = "camera"\n')
    with pytest.raises(ConfigError, match=r'\[loss\] position_frame = .camera.: allowed "world" or "pelvis"'):
        load_config("tiny", tmp_path / "bad.toml")


def test_the_speed_term_charges_damped_limbs_and_reads_only_speed(shard_dir):
    from trainer.model import gaussian_taps, low_pass_over_time
    from trainer.train.losses import limb_speed

    data = load_shards([shard_dir])
    dataset = WindowDataset(data, [c.clip_id for c in data.clips[:2]], window=16, stride=16)
    batch = {key: torch.stack([dataset[i][key] for i in range(len(dataset))]) for key in dataset[0]}
    weights = replace(PRESETS["tiny"].loss, speed=1.0)
    exact = refiner_loss(batch["clean_rot6d"], batch["clean_root"], batch, weights, data.parents)[1]
    assert exact["speed"].item() < 1e-5
    assert (
        "speed"
        not in refiner_loss(batch["clean_rot6d"], batch["clean_root"], batch, PRESETS["tiny"].loss, data.parents)[1]
    )
    B, T, J, _ = batch["clean_rot6d"].shape
    damped = low_pass_over_time(batch["clean_rot6d"].reshape(B, T, J * 6), gaussian_taps(3.0)).reshape(B, T, J, 6)
    assert refiner_loss(damped, batch["clean_root"], batch, weights, data.parents)[1]["speed"].item() > 1e-3
    # Magnitude only: every joint reflected through the pelvis moves as fast, the other way.
    p = torch.randn(2, 8, 24, 3)
    reflected = 2 * p[:, :, :1] - p
    torch.testing.assert_close(limb_speed(reflected), limb_speed(p))
    assert limb_speed(p).shape == (2, 7, 23)


def test_mirrored_windows_are_valid_motion(shard_dir):
    from datagen.kinematics import forward_kinematics
    from datagen.mirror import mirror_vectors
    from datagen.rotations import rot6d_to_quat_wxyz
    from datagen.skeleton import MIRROR_INDICES

    data = load_shards([shard_dir])
    ids = [c.clip_id for c in data.clips[:2]]
    plain = WindowDataset(data, ids, window=16, stride=16)
    mirrored = WindowDataset(data, ids, window=16, stride=16, mirror_probability=1.0)
    for i in range(len(plain)):
        a, b = plain[i], mirrored[i]
        for stream, offsets in (("clean", "rest_offsets"), ("noisy", "canonical_offsets")):
            fk = lambda item: (
                forward_kinematics(
                    rot6d_to_quat_wxyz(item[f"{stream}_rot6d"].double().numpy()),  # noqa: E731
                    item[offsets].double().numpy(),
                    item[f"{stream}_root"].double().numpy(),
                ).positions
            )
            expected = mirror_vectors(fk(a))[:, list(MIRROR_INDICES)]
            np.testing.assert_allclose(fk(b), expected, atol=1e-4)
        np.testing.assert_array_equal(b["confidence"].numpy(), a["confidence"].numpy()[:, list(MIRROR_INDICES)])
        np.testing.assert_array_equal(b["clean_contact"].numpy(), a["clean_contact"].numpy()[:, ::-1])


def test_windows_carry_the_clean_motions_foot_contacts(shard_dir):
    from datagen.kinematics import forward_kinematics
    from datagen.metrics import foot_contacts

    data = load_shards([shard_dir])
    dataset = WindowDataset(data, [c.clip_id for c in data.clips], window=16, stride=8)
    planted = []
    for i, (k, start) in enumerate(dataset.index):
        clip = dataset.clips[k]
        truth = foot_contacts(forward_kinematics(clip.clean_q, clip.rest_offsets, clip.clean_root).positions, data.fps)
        window = dataset[i]["clean_contact"].numpy()
        np.testing.assert_array_equal(window, truth[start : start + 16].astype(np.float32))
        planted.append(window.mean())
    assert 0 < np.mean(planted) < 1  # the example walk plants and lifts its feet


def test_fk_loss_gradients_are_finite(shard_dir):
    data = load_shards([shard_dir])
    dataset = WindowDataset(data, [data.clips[0].clip_id], window=16, stride=16)
    batch = {k: torch.stack([dataset[i][k] for i in range(2)]) for k in dataset[0]}
    model = RefinerNetwork(PRESETS["tiny"].model)
    rot, root = model(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"])
    loss, terms = refiner_loss(rot, root, batch, PRESETS["tiny"].loss, data.parents)
    loss.backward()
    grads = [p.grad for p in model.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    assert any(g.abs().sum() > 0 for g in grads) and terms["position"] > 0


@pytest.mark.parametrize("ema_decay", [0.0, 0.9])
def test_a_resumed_run_matches_an_uninterrupted_one(shard_dir, tmp_path, ema_decay):
    from trainer.train.fit import fit

    config = tiny(checkpoint_every=6, log_every=1, val_every=6, warmup_steps=4, ema_decay=ema_decay)
    fit([shard_dir], tmp_path / "straight", config, max_steps=12)
    # A run killed right after its step-6 checkpoint: that checkpoint is all it left.
    straight6 = tmp_path / "straight" / "checkpoints" / "step-00000006.pt"
    (tmp_path / "resumed" / "checkpoints").mkdir(parents=True)
    shutil.copy(straight6, tmp_path / "resumed" / "checkpoints")
    (tmp_path / "resumed" / "checkpoints" / "latest").write_text("step-00000006.pt\n")
    from trainer.cli import main as trainer_main  # as the README runs it: `trainer fit ... --resume`

    assert trainer_main(["fit", "--shards", str(shard_dir), "--out", str(tmp_path / "resumed"), "--resume"]) == 0
    a = torch.load(tmp_path / "straight" / "checkpoints" / "step-00000012.pt", weights_only=False)
    b = torch.load(tmp_path / "resumed" / "checkpoints" / "step-00000012.pt", weights_only=False)
    for weights in ("model", *(("trained_model",) if ema_decay else ())):
        for k in a[weights]:
            torch.testing.assert_close(b[weights][k], a[weights][k], rtol=1e-5, atol=1e-6)
    rows = [json.loads(r) for r in (tmp_path / "resumed" / "metrics.jsonl").read_text().splitlines()]
    assert [r["step"] for r in rows if "split" not in r] == list(range(7, 13))
    if ema_decay:  # "model" (what eval and refine load) is the average, not the last step's weights
        assert "ema" in a
        gap = sum(float((a["model"][k] - a["trained_model"][k]).abs().sum()) for k in a["model"])
        assert gap > 0
        best = torch.load(tmp_path / "straight" / "checkpoints" / "best.pt", weights_only=False)
        from trainer.refine.refiner import Refiner

        refiner = Refiner.load(tmp_path / "straight" / "checkpoints" / "step-00000012.pt")
        served = refiner.network.state_dict()
        assert all(torch.equal(served[k], a["model"][k]) for k in served) and "model" in best
    else:
        assert "trained_model" not in a and "ema" not in a


def _logged_steps(run: Path) -> tuple[list[int], list[int]]:
    """The training steps metrics.jsonl and TensorBoard (as TensorBoard reads them) hold for the loss."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    rows = [json.loads(r) for r in (run / "metrics.jsonl").read_text().splitlines()]
    events = EventAccumulator(str(run / "tensorboard"))
    events.Reload()
    return [r["step"] for r in rows if "split" not in r], [e.step for e in events.Scalars("train/loss")]


def test_a_resumed_run_logs_each_step_once_in_metrics_and_tensorboard(shard_dir, tmp_path):
    from trainer.train.fit import fit

    config = tiny(checkpoint_every=6, log_every=1, val_every=6, warmup_steps=4)
    fit([shard_dir], tmp_path / "run", config, max_steps=12)
    # Killed just before its step-12 checkpoint: steps 7-12 logged, the step-6 checkpoint the latest.
    checkpoints = tmp_path / "run" / "checkpoints"
    (checkpoints / "step-00000012.pt").unlink()
    (checkpoints / "latest").write_text("step-00000006.pt\n")
    fit([shard_dir], tmp_path / "run", config, resume=True)
    assert _logged_steps(tmp_path / "run") == (list(range(1, 13)), list(range(1, 13)))


def test_a_new_run_where_an_earlier_start_left_no_checkpoint_replaces_its_logs(shard_dir, tmp_path, capsys):
    from trainer.train.fit import fit

    run = tmp_path / "run"
    fit([shard_dir], run, tiny(log_every=1, val_every=2), max_steps=6)
    # Killed before its first checkpoint (with another config): its logs and best.pt stay behind.
    for checkpoint in (run / "checkpoints").glob("step-*.pt"):
        checkpoint.unlink()
    (run / "checkpoints" / "latest").unlink()
    capsys.readouterr()
    fit([shard_dir], run, tiny(log_every=1, val_every=100), max_steps=3)
    assert "an earlier start stopped before its first checkpoint" in capsys.readouterr().err
    assert _logged_steps(run) == ([1, 2, 3], [1, 2, 3])
    assert torch.load(run / "checkpoints" / "best.pt", weights_only=False)["step"] == 3  # not the earlier start's


def test_resume_takes_the_same_command_again_and_refuses_another_recipe_or_other_shards(shard_dir, tmp_path, capsys):
    from trainer.cli import main as trainer_main

    recipe = tmp_path / "recipe.toml"
    recipe.write_text("[optim]\nlog_every = 2\n")
    command = ["fit", "--shards", str(shard_dir), "--out", str(tmp_path / "run"), "--preset", "tiny"]
    command += ["--config", str(recipe), "--max-steps", "4"]
    assert trainer_main(command) == 0
    capsys.readouterr()
    assert trainer_main([*command, "--resume"]) == 0  # a killed run: the same command with --resume
    assert trainer_main([*command[:-1], "8", "--resume"]) == 0
    assert "--max-steps 8 ignored: a resumed run keeps its length (4 steps)" in capsys.readouterr().err
    assert trainer_main([*command[:5], "--preset", "small", "--resume"]) == 2  # it was silently ignored
    assert "--preset/--config make another (the run's preset = 'tiny', not 'small'" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    write_example_shard(other / "shard.h5", 12, num_frames=48, seed=1, first=100)
    assert trainer_main(["fit", "--shards", str(other), "--out", str(tmp_path / "run"), "--resume"]) == 2
    assert "these shards lack" in capsys.readouterr().err  # not "no training windows"


@pytest.mark.parametrize(
    ("command", "out", "message"),
    [
        (["eval", "RUN", "--shards", "SHARDS"], "FILE", "a file, where this command writes a folder"),
        (["eval", "RUN", "--shards", "SHARDS"], "FILE/report", "FILE is a file, so FILE/report cannot be written"),
        (["tune-detail", "RUN", "--shards", "SHARDS"], "DIR", "a folder, where this command writes a file"),
        (["tune-heading", "RUN", "--shards", "SHARDS"], "DIR", "a folder, where this command writes a file"),
        (["ensemble", "RUN", "RUN"], "DIR", "a folder, where this command writes a file"),
        (["fit", "--shards", "SHARDS", "--preset", "tiny"], "FILE", "a file, where this command writes a folder"),
        (["eval", "RUN", "--shards", "SHARDS", "--smoothnet-steps", "-1"], "DIR/r", "--smoothnet-steps -1: allowed 0"),
    ],
)
def test_an_out_that_cannot_be_written_is_refused_before_the_work(shard_dir, tmp_path, capsys, command, out, message):
    # eval and tune-detail used to do all their work, then fail on the write with "[Errno 17] File exists"
    from trainer.cli import main as trainer_main
    from trainer.train.fit import fit

    fit([shard_dir], tmp_path / "run", tiny(), max_steps=0)
    (tmp_path / "file").write_text("not a folder\n")
    names = {"RUN": str(tmp_path / "run"), "SHARDS": str(shard_dir), "FILE": str(tmp_path / "file")}
    names["DIR"] = str(tmp_path)
    fill = lambda text: re.sub(r"\b(RUN|SHARDS|FILE|DIR)\b", lambda m: names[m[1]], text)
    assert trainer_main([*map(fill, command), "--out", fill(out)]) == 2
    err = capsys.readouterr().err
    assert fill(message) in err and "evaluating" not in err and "tuning" not in err, err


def test_eval_help_says_which_clips_train_the_baseline_and_where_the_validation_chosen_checkpoint_is():
    from trainer.cli import build_parser

    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    text = " ".join(sub.choices["eval"].format_help().split())
    # it said "trained on the same split and budget", which reads as the split being scored
    assert "trained on the run's training split" in text and "best.pt is the one validation chose" in text
    assert "baselines.pt" in text and "with --split heldout the held-out shards too" in text


def test_splits_keep_subjects_and_performers_apart():
    ids = [f"c{i}" for i in range(9)]
    subjects = ["s0", "s0", "s1", "s2", "s3", "s4", "s5", "s6", "s6"]
    performers = ["p0", "p1", "p1", "p2", "p3", "p4", "p5", "p6", "p7"]  # c0-c2 chained through s0 and p1
    split = split_clips(ids, subjects, performers, [100] * 9, (0.6, 0.2, 0.2), seed=0)
    assert sorted(sum(split.values(), [])) == ids and all(split.values())
    where = {c: s for s, cs in split.items() for c in cs}
    assert where["c0"] == where["c1"] == where["c2"] and where["c7"] == where["c8"]
    assert split == split_clips(ids, subjects, performers, [100] * 9, (0.6, 0.2, 0.2), seed=0)
    with pytest.raises(SplitError, match="2 independent subject/performer group"):
        split_clips(ids[:3] + ["x"], subjects[:3] + ["s9"], performers[:3] + ["p9"], [1] * 4, (0.8, 0.1, 0.1), 0)


def test_config_errors_name_the_field(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[optim]\nlearning_rate = -1\n")
    with pytest.raises(ConfigError, match=r"\[optim\] learning_rate = -1.0: allowed above 0"):
        load_config("tiny", bad)
    bad.write_text("[loss]\nacceleraton = 0.5\n")
    with pytest.raises(ConfigError, match=r"unknown field \[loss\] acceleraton; allowed: acceleration"):
        load_config("tiny", bad)
    good = tmp_path / "good.toml"
    good.write_text("[loss]\nacceleration = 0.25\n")
    assert load_config("tiny", good).loss.acceleration == 0.25 and load_config("tiny", good).model.d_model == 32


@pytest.mark.parametrize(
    ("toml", "message"),
    [
        ("[model]\nheads = 0", r"\[model\] heads = 0: allowed 1 or more"),
        ("[model]\nd_model = 0\nheads = 1", r"\[model\] d_model = 0: allowed a positive multiple"),
        ("[model]\nfeedforward = 0", r"\[model\] feedforward = 0: allowed 1 or more"),
        ("[model]\nmax_frames = 0", r"\[model\] max_frames = 0: allowed 1 or more"),
        ("[optim]\nlog_every = 0", r"\[optim\] log_every = 0: allowed 1 or more"),
        ("[optim]\nval_every = 0", r"\[optim\] val_every = 0: allowed 1 or more"),
        ("[optim]\ncheckpoint_every = 0", r"\[optim\] checkpoint_every = 0: allowed 1 or more"),
        ("[optim]\nepochs = 0", r"\[optim\] epochs = 0: allowed 1 or more"),
        ("[optim]\nwarmup_steps = -5", r"\[optim\] warmup_steps = -5: allowed 0 or more"),
        ("[optim]\nweight_decay = -1", r"\[optim\] weight_decay = -1.0: allowed 0 or more"),
        ("[optim]\nseed = -1", r"\[optim\] seed = -1: allowed 0 or more"),
        ("[data]\nsplit_seed = -1", r"\[data\] split_seed = -1: allowed 0 or more"),
        ("[optim]\nlearning_rate = inf", r"\[optim\] learning_rate = inf: expected a finite number"),
        ('[data]\nsplit = ["a", 0.5, 0.5]', r"\[data\] split = .*: expected a list of 3 finite numbers"),
        ('[data]\nclean_motion = "lib"', r"\[data\] clean_motion = 'lib': expected a list of folder paths"),
        ("[model]\ncausal = 1", r"\[model\] causal = 1: expected true or false"),
    ],
)
def test_config_values_that_would_fail_mid_run_are_refused_naming_file_and_field(tmp_path, toml, message):
    # each of these used to crash with a traceback (division by zero at the first logged step, torch's
    # own message), train a degenerate model or go through unnoticed
    bad = tmp_path / "bad.toml"
    bad.write_text(toml + "\n")
    with pytest.raises(ConfigError, match=rf"^{bad}: {message}"):
        load_config("tiny", bad)


def test_in_memory_is_refused_in_a_config_and_dropped_from_a_saved_one(tmp_path):
    from trainer.config import TrainConfig

    bad = tmp_path / "lazy.toml"
    bad.write_text("[data]\nin_memory = false\n")
    with pytest.raises(
        ConfigError,
        match=r"\[data\] in_memory is no longer a field \(it was never read: shards are always loaded into memory.*"
        r"; allowed: bad_shards, clean_motion, mirror_probability, split, split_seed, stride, transplant_ratio, window$",
    ):
        load_config("tiny", bad)
    # A run saved before the field was removed still loads (resume, eval, refine), as the same config.
    saved = PRESETS["tiny"].to_dict()
    assert "in_memory" not in saved["data"]
    saved["data"]["in_memory"] = True
    assert TrainConfig.from_dict(saved, "old run") == PRESETS["tiny"]


def test_fine_tuning_from_a_checkpoint_with_new_loss_weights(shard_dir, tmp_path):
    from trainer.cli import main as trainer_main
    from trainer.train.fit import fit

    fit([shard_dir], tmp_path / "base", tiny(), max_steps=4)
    low_accel = tmp_path / "low_accel.toml"
    low_accel.write_text("[loss]\nacceleration = 0.1\n")
    # The README's fine-tuning command: `trainer fit ... --init RUN --config low_accel.toml --max-steps N`.
    assert (
        trainer_main(
            [
                "fit",
                "--shards",
                str(shard_dir),
                "--out",
                str(tmp_path / "tuned"),
                "--preset",
                "tiny",
                "--init",
                str(tmp_path / "base"),
                "--config",
                str(low_accel),
                "--max-steps",
                "3",
            ]
        )
        == 0
    )
    state = torch.load(tmp_path / "tuned" / "checkpoints" / "step-00000003.pt", weights_only=False)
    assert state["config"]["loss"]["acceleration"] == 0.1
    base = torch.load(tmp_path / "base" / "checkpoints" / "step-00000004.pt", weights_only=False)
    fresh = RefinerNetwork(PRESETS["tiny"].model).state_dict()
    # Started from the base weights, not from scratch: after 3 small steps it is nearer the base than a fresh model.
    near = lambda a, b: sum(float((a[k] - b[k]).abs().sum()) for k in a)  # noqa: E731
    assert near(state["model"], base["model"]) < near(state["model"], fresh)


@pytest.mark.skipif(
    os.geteuid() != 0 or not shutil.which("unshare"),
    reason="the DDP test runs gloo in a loopback-only network namespace (needs root and unshare)",
)
@pytest.mark.slow
def test_a_two_process_gloo_ddp_run_trains(shard_dir, tmp_path):
    torchrun = Path(sys.executable).parent / "torchrun"
    script = (
        f"ip link set lo up && GLOO_SOCKET_IFNAME=lo OMP_NUM_THREADS=1 {torchrun} --nnodes 1 --nproc_per_node 2 "
        f"--master_addr 127.0.0.1 --master_port 29533 -m trainer fit --shards {shard_dir} "
        f"--out {tmp_path / 'ddp'} --preset tiny --max-steps 6 --json"
    )
    result = subprocess.run(["unshare", "-n", "bash", "-c", script], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-3000:]
    state = torch.load(tmp_path / "ddp" / "checkpoints" / "step-00000006.pt", weights_only=False)
    assert state["step"] == 6
    rows = [json.loads(r) for r in (tmp_path / "ddp" / "metrics.jsonl").read_text().splitlines()]
    assert rows and all(np.isfinite(r["loss"]) for r in rows if "loss" in r)


@pytest.mark.parametrize("attention", ["full", "factorized"])
def test_a_causal_model_does_not_see_later_frames(attention):
    config = replace(PRESETS["tiny"].model, causal=True, attention=attention)
    torch.manual_seed(0)
    model = RefinerNetwork(config).eval()
    for head in (model.rotation_head, model.root_head):
        torch.nn.init.normal_(head.weight, std=0.1)
    x, conf, root = torch.randn(1, 12, 24, 6), torch.rand(1, 12, 24), torch.randn(1, 12, 3)
    changed = x.clone()
    changed[:, 8:] += 1.0  # only frames 8 and later differ
    a, b = model(x, conf, root)[0], model(changed, conf, root)[0]
    torch.testing.assert_close(a[:, :8], b[:, :8])
    assert not torch.allclose(a[:, 8:], b[:, 8:])
    changed_joint = x.clone()
    changed_joint[:, :, 3] += 1.0  # one joint on every frame: the others hear of it (attention within frames)
    c = model(changed_joint, conf, root)[0]
    assert not torch.allclose(a[:, :, 4], c[:, :, 4])
    bidirectional = RefinerNetwork(replace(PRESETS["tiny"].model, attention=attention)).eval()
    bidirectional.load_state_dict(model.state_dict())
    assert not torch.allclose(bidirectional(x, conf, root)[0][:, :8], bidirectional(changed, conf, root)[0][:, :8])


def test_the_output_low_pass_is_the_gaussian_baseline_and_trains_through(tmp_path):
    from trainer.evaluate.filters import gaussian

    config = replace(PRESETS["tiny"].model, output_sigma=3.0)
    model = RefinerNetwork(config)
    x, conf, root = torch.randn(2, 20, 24, 6), torch.rand(2, 20, 24), torch.randn(2, 20, 3)
    rot, out_root = model(x, conf, root)  # untrained: the heads add nothing, so this is the low-pass alone
    np.testing.assert_allclose(
        rot[1].detach().numpy(), gaussian(x[1].reshape(20, -1).numpy(), 3.0).reshape(20, 24, 6), atol=1e-5
    )
    np.testing.assert_allclose(out_root[0].detach().numpy(), gaussian(root[0].numpy(), 3.0), atol=1e-5)
    # The heads are trained through the low-pass, and checkpoints keep the unsmoothed model's keys.
    (rot.square().sum() + out_root.square().sum()).backward()
    assert model.rotation_head.weight.grad.abs().sum() > 0
    assert set(model.state_dict()) == set(RefinerNetwork(PRESETS["tiny"].model).state_dict())
    bad = tmp_path / "causal.toml"
    bad.write_text("[model]\ncausal = true\noutput_sigma = 2.0\n")
    with pytest.raises(ConfigError, match=r"\[model\] output_sigma = 2.0: allowed 0 with \[model\] causal = true"):
        load_config("tiny", bad)


@pytest.mark.parametrize("residual", ["composed-root", "composed"])
def test_a_composed_rotation_residual_turns_with_the_body(tmp_path, residual):
    """A composed pelvis correction is the same in the pelvis's own frame wherever the body faces
    (an added 6D one is not); the untrained model is still the identity; a bad value is named."""
    from scipy.spatial.transform import Rotation

    from trainer.model import refined_rotations
    from trainer.torch_rotations import matrix_to_rot6d, rot6d_to_matrix

    torch.manual_seed(0)
    pose = torch.as_tensor(Rotation.random(2 * 4 * 24, random_state=1).as_matrix(), dtype=torch.float32)
    noisy = matrix_to_rot6d(pose.view(2, 4, 24, 3, 3))
    turn = torch.as_tensor(Rotation.from_euler("z", 2.5).as_matrix(), dtype=torch.float32)
    turned = noisy.clone()
    turned[:, :, 0] = matrix_to_rot6d(turn @ rot6d_to_matrix(noisy[:, :, 0]))
    delta = 0.3 * torch.randn(2, 4, 24, 6)
    for kind, equivariant in (("additive", False), (residual, True)):
        out = rot6d_to_matrix(refined_rotations(noisy, delta, kind)[:, :, 0])
        out_turned = rot6d_to_matrix(refined_rotations(turned, delta, kind)[:, :, 0])
        assert torch.allclose(turn @ out, out_turned, atol=1e-5) == equivariant, kind
    others = refined_rotations(noisy, delta, residual)[:, :, 1:]
    assert torch.allclose(others, noisy[:, :, 1:] + delta[:, :, 1:]) == (residual == "composed-root")
    model = RefinerNetwork(replace(PRESETS["tiny"].model, rotation_residual=residual))
    rot, _ = model(noisy, torch.rand(2, 4, 24), torch.randn(2, 4, 3))
    torch.testing.assert_close(rot, noisy, atol=1e-5, rtol=0)
    bad = tmp_path / "bad.toml"
    bad.write_text('[model]\nrotation_residual = "multiplied"\n')
    with pytest.raises(
        ConfigError, match=r"rotation_residual = 'multiplied': allowed \"additive\" or \"composed-root\""
    ):
        load_config("tiny", bad)


def test_the_output_gate_lets_tokens_through_the_low_pass_and_trains(tmp_path):
    """A gated model's refined stream sits between the low-passed and the unfiltered one, per token
    and frame; it starts mostly low-passed, its gate learns, and it needs a low-pass to gate."""
    from trainer.evaluate.filters import gaussian

    torch.manual_seed(0)
    model = RefinerNetwork(replace(PRESETS["tiny"].model, output_sigma=2.0, output_gate=True))
    x, conf, root = torch.randn(2, 20, 24, 6), torch.rand(2, 20, 24), torch.randn(2, 20, 3)
    rot, out_root = model(x, conf, root)  # untrained: no deltas, every gate sigmoid(-2)
    open_share = torch.sigmoid(torch.tensor(-2.0)).item()
    smoothed = gaussian(x[0].reshape(20, -1).numpy(), 2.0).reshape(20, 24, 6)
    np.testing.assert_allclose(rot[0].detach().numpy(), smoothed + open_share * (x[0].numpy() - smoothed), atol=1e-5)
    assert np.abs(rot[0].detach().numpy() - smoothed).max() > 0.01  # not the low-pass alone
    (rot.square().sum() + out_root.square().sum()).backward()
    assert model.gate_head.weight.grad.abs().sum() > 0
    bad = tmp_path / "gate.toml"
    bad.write_text("[model]\noutput_sigma = 0.0\noutput_gate = true\n")
    with pytest.raises(
        ConfigError, match=r"\[model\] output_gate = True: allowed false unless \[model\] output_sigma > 0"
    ):
        load_config("tiny", bad)


def test_shards_at_another_frame_rate_are_left_out_and_said(tmp_path):
    """Dropped-frame variants sit in shards of their own rate: the load keeps the rate most
    clips have and names what it left out; another skeleton is still refused."""
    write_example_shard(tmp_path / "shard-000000.h5", 5, num_frames=40, seed=1)
    write_example_shard(tmp_path / "shard-000001.h5", 2, num_frames=20, seed=2, first=5, fps=15.0)
    said = []
    data = load_shards([tmp_path], warn=said.append)
    assert data.fps == 30.0 and len(data.clips) == 5 and data.other_rates == {15.0: 2}
    assert data.shards == [str(tmp_path / "shard-000000.h5")]
    assert said == ["training at 30 fps (the rate most clips have): leaving out 2 at 15 fps"]
    write_example_shard(tmp_path / "shard-000002.h5", 6, num_frames=20, seed=3, first=7, fps=15.0)
    assert load_shards([tmp_path]).fps == 15.0  # now most clips are at 15 fps


def test_restore_detail_scales_each_joints_deviation_from_its_trend_but_not_the_pelvis(tmp_path):
    from scipy.ndimage import gaussian_filter1d

    from trainer.refine.refiner import restore_detail

    t = np.arange(90)
    slow, fast = t / 90, 0.1 * np.sin(2 * np.pi * t / 8)  # a steady turn and a fast wiggle on it
    rot6d = np.tile((slow + fast)[:, None, None], (1, 24, 6))
    assert restore_detail(rot6d, 1.0, 6.0) is rot6d  # gain 1: the network's output as it is
    out = restore_detail(rot6d, 2.0, 6.0)
    trend = gaussian_filter1d(rot6d, 6.0, axis=0, mode="nearest")
    np.testing.assert_allclose(out[:, 1:] - trend[:, 1:], 2.0 * (rot6d[:, 1:] - trend[:, 1:]))
    np.testing.assert_array_equal(out[:, 0], rot6d[:, 0])  # the pelvis turns the whole body: left alone
    # Away from the ends the steady turn is its own trend and the wiggle comes out twice as large.
    middle = slice(25, 65)
    assert 1.9 < np.ptp(out[middle, 5, 0] - slow[middle]) / np.ptp(fast[middle]) < 2.1
    still = np.ones((30, 24, 6))
    np.testing.assert_allclose(restore_detail(still, 3.0, 6.0), still)
    for text, message in (
        ("[model]\ndetail_gain = 0.0\n", r"\[model\] detail_gain = 0.0: allowed above 0 up to 4"),
        ("[model]\ncausal = true\ndetail_gain = 1.5\n", r"detail_gain = 1.5: allowed 1 with \[model\] causal"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_config("tiny", bad)


def test_the_root_low_pass_takes_out_jitter_and_its_tuning_keeps_the_bob(tmp_path, rng):
    """`smooth_root` low-passes the refined root; `tune_root` picks the sigma that lowers the acceleration
    error most while the root's own fast motion (a walk's bob) keeps 0.9 of the truth's speed, and none
    when the refined root has no jitter to take out."""
    from datagen.skeleton import canonical_rest_offsets
    from trainer.evaluate.detail_tuning import ROOT_SPEED_FLOOR, root_fast_speed, tune_root
    from trainer.refine.refiner import smooth_root
    from trainer.train.dataset import ClipArrays

    T, fps = 240, 30.0
    t = np.arange(T)
    # a walk forward at 1.2 m/s with a 3 cm bob twice a stride (every 16 frames)
    clean_root = np.stack([np.zeros(T), 1.2 * t / fps, 0.9 + 0.03 * np.sin(2 * np.pi * t / 16)], -1)
    identity = np.tile([1.0, 0.0, 0.0, 0.0], (T, 24, 1))
    rest = canonical_rest_offsets()
    clip = ClipArrays("walk", "body:1", "gen:1", "locomotion", identity, clean_root + [0.0, 0.3, 0.0],
                      np.ones((T, 24)), identity, clean_root, rest, rest)  # fmt: skip
    rot6d = np.tile([1.0, 0.0, 0.0, 0.0, 1.0, 0.0], (T, 24, 1))
    jittery = clean_root + rng.normal(0.0, 0.015, (T, 3))

    assert smooth_root(jittery, 0.0) is jittery
    smoothed = smooth_root(jittery, 3.0)
    assert np.abs(np.diff(smoothed, 2, axis=0)).mean() < 0.2 * np.abs(np.diff(jittery, 2, axis=0)).mean()

    # a steady walk passes unchanged, ends included (a constant pad would pull the root back there)
    walk = clean_root * [1.0, 1.0, 0.0] + [0.0, 0.0, 0.9]
    np.testing.assert_allclose(smooth_root(walk, 6.0), walk, atol=1e-9)

    tuning = tune_root([clip], [(rot6d, jittery)], 1.0, 6.0, fps)
    grid = {row["root_sigma"]: row for row in tuning["grid"]}
    best = grid[tuning["best"]]
    assert tuning["best"] > 0 and best["acceleration_error_mm"] < 0.5 * grid[0.0]["acceleration_error_mm"]
    assert best["root_speed_ratio"] >= ROOT_SPEED_FLOOR  # the bob kept
    lowest = min(tuning["grid"], key=lambda row: row["acceleration_error_mm"])
    assert lowest["root_sigma"] > tuning["best"]  # the floor binds: the lowest error flattens the bob
    damping = [row for row in tuning["grid"] if row["root_speed_ratio"] < ROOT_SPEED_FLOOR]
    assert damping and all(row["root_sigma"] > tuning["best"] for row in damping)  # heavier ones flatten it
    assert grid[0.0]["root_speed_ratio"] > 1.5  # jitter adds speed
    assert root_fast_speed(clean_root, fps) > 0.003  # the bob is fast motion; the walk's travel is not
    # The truth itself refined: nothing to take out, so no low-pass.
    assert tune_root([clip], [(rot6d, clean_root.copy())], 1.0, 6.0, fps)["best"] == 0.0
    for text, message in (
        ("[model]\nroot_sigma = -1.0\n", r"\[model\] root_sigma = -1.0: allowed 0 \(off\) up to"),
        ("[model]\ncausal = true\nroot_sigma = 4.0\n", r"root_sigma = 4.0: allowed 0 with \[model\] causal"),
    ):
        bad = tmp_path / "bad.toml"
        bad.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_config("tiny", bad)


def test_the_speed_floor_can_be_checked_on_one_categorys_clips():
    """`tune_detail(speed_category=...)` measures the speed ratio on the fastest quarter of that category's
    clips only: here the dynamic clips keep their speed and the locomotion ones lose half of it."""
    from datagen.rotations import axis_angle_to_quat_wxyz
    from datagen.skeleton import canonical_rest_offsets
    from trainer.evaluate.detail_tuning import tune_detail
    from trainer.train.dataset import ClipArrays

    T, rest = 48, canonical_rest_offsets()
    swing = np.sin(2 * np.pi * np.arange(T) / 16)[:, None, None] * np.array([1.0, 0.0, 0.0])  # (T, 1, 3)

    def clip(k, category, amplitude, kept):
        def pose(a):
            q = axis_angle_to_quat_wxyz(np.broadcast_to(a * swing, (T, 24, 3)).copy())
            q[:, 0] = [1.0, 0.0, 0.0, 0.0]
            return q

        root = np.tile([0.0, 0.0, 0.9], (T, 1))
        return ClipArrays(f"c{k}", f"body:{k}", f"gen:{k}", category, pose(kept * amplitude), root,
                          np.ones((T, 24)), pose(amplitude), root, rest, rest)  # fmt: skip

    clips = [clip(0, "dynamic", 1.2, 1.0), clip(1, "dynamic", 1.1, 1.0)]
    clips += [clip(2 + k, "locomotion", 0.8 - 0.05 * k, 0.5) for k in range(4)]
    clips += [clip(6, "idle", 0.05, 1.0), clip(7, "idle", 0.04, 1.0)]
    network = RefinerNetwork(PRESETS["tiny"].model)  # untrained: the identity, so refined = noisy
    everywhere = tune_detail(network, clips, 16, 30.0, gains=(1.0, 2.0), sigmas=(6.0,))
    walking = tune_detail(network, clips, 16, 30.0, 0.9, gains=(1.0, 2.0), sigmas=(6.0,), speed_category="locomotion")
    plain = lambda tuning: next(r for r in tuning["grid"] if r["gain"] == 1.0)  # noqa: E731
    assert everywhere["speed_checked_on_clips"] == 8 and walking["speed_checked_on_clips"] == 4
    assert plain(everywhere)["speed_ratio"] == pytest.approx(1.0, abs=0.02)  # the fastest quarter: both dynamic
    assert plain(walking)["speed_ratio"] == pytest.approx(0.5, abs=0.05)  # the fastest locomotion clip, halved
    assert walking["best"]["gain"] == 2.0 and "on the locomotion clips is at least 0.9" in walking["rule"]
    with pytest.raises(ValueError, match="speed category 'edge-case': no validation clip of it"):
        tune_detail(network, clips, 16, 30.0, speed_category="edge-case")


def test_an_undefined_contact_share_prints_as_not_available():
    from trainer.evaluate.cli import percent

    # a precision with no foot ever called planted printed as 0.0%
    assert percent(None) == "n/a" and percent(0.0) == "0.0%" and percent(0.6667) == "66.7%"


def test_init_from_a_network_of_another_shape_names_the_model_fields_that_differ(shard_dir, tmp_path):
    from trainer.train.fit import fit

    fit([shard_dir], tmp_path / "small", tiny(), max_steps=0)
    wider = replace(PRESETS["tiny"], model=replace(PRESETS["tiny"].model, d_model=48))
    with pytest.raises(ValueError) as err:  # it was torch's tensor-by-tensor size mismatch
        fit([shard_dir], tmp_path / "wide", wider, init=tmp_path / "small", max_steps=1)
    message = str(err.value)
    assert "--init" in message and "[model] d_model = 32, not 48" in message, message
    assert "size mismatch" not in message and "give a config with its [model] shape" in message
