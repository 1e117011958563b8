"""Evaluation: the filter baselines and the over-smoothing check on known signals, the
SmoothNet-style baseline, and ``trainer eval`` writing a complete report."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from tests.fixtures.shards import write_example_shard
from trainer.evaluate.evaluation import (
    METHODS,
    OVER_SMOOTHING_RATIO,
    mean_joint_speed,
    over_smoothing,
    scored_against_clean,
)
from trainer.evaluate.filters import FILTERS, gaussian, one_euro, savitzky_golay


def noisy_trajectory(rng, T=240, fps=30.0):
    t = np.arange(T) / fps
    clean = np.stack([np.sin(2 * np.pi * 0.5 * t), np.cos(2 * np.pi * 0.3 * t), 0.2 * t], axis=1)
    return clean, clean + rng.normal(0, 0.03, clean.shape)


def accel(x, ref):
    return np.linalg.norm(np.diff(x, 2, axis=0) - np.diff(ref, 2, axis=0), axis=-1).mean()


def test_every_filter_reduces_acceleration_error_on_a_noisy_known_trajectory(rng):
    clean, noisy = noisy_trajectory(rng)
    raw_accel, raw_error = accel(noisy, clean), np.abs(noisy - clean).mean()
    for spec in FILTERS:
        results = [
            (accel(x, clean), np.abs(x - clean).mean())
            for x in (spec.apply(noisy, 30.0, **params) for params in spec.grid)
        ]
        # Some setting of each halves the acceleration error while staying near the truth: the
        # two-sided filters closer than the raw stream, One-Euro (causal: it pays in lag) within 2x.
        bound = 1.0 if spec.name != "one_euro" else 2.0
        assert any(a < 0.5 * raw_accel and e < bound * raw_error for a, e in results), (spec.name, results)
        # And more smoothing always means less acceleration error at the grid's strong end.
        assert min(a for a, _ in results) < 0.3 * raw_accel, spec.name


def test_filters_keep_what_they_should():
    t = np.arange(50, dtype=float)[:, None]
    np.testing.assert_allclose(one_euro(np.full((50, 2), 3.0), 30.0), 3.0)
    quadratic = 0.01 * t**2 - t
    np.testing.assert_allclose(savitzky_golay(quadratic, window=9, order=2), quadratic, atol=1e-8)
    line = 2.0 * t + 1
    np.testing.assert_allclose(gaussian(line, sigma=2.0)[10:-10], line[10:-10], atol=1e-8)
    # One-Euro lags a step more with a low cutoff than with a high one, and beta makes it catch up.
    step = (t >= 10).astype(float)
    slow, fast = one_euro(step, 30.0, min_cutoff=0.5), one_euro(step, 30.0, min_cutoff=5.0)
    assert slow[12, 0] < fast[12, 0] < 1.0
    assert one_euro(step, 30.0, min_cutoff=0.5, beta=1.0)[12, 0] > slow[12, 0]


def test_the_over_smoothing_check_flags_damped_motion_only():
    from datagen.shards.example import example_motion
    from datagen.skeleton import canonical_rest_offsets

    offsets = canonical_rest_offsets()
    speeds_clean, speeds_damped, speeds_same = [], [], []
    for k in range(8):
        m = example_motion(120, 30.0, np.random.default_rng(k))
        q, root = m.rotations_quat_wxyz, m.root_translation
        # Damping: every frame pulled towards a heavily smoothed copy (real motion lost).
        from datagen.rotations import matrix_to_quat_wxyz, quat_wxyz_to_rot6d, rot6d_to_matrix

        damped_q = matrix_to_quat_wxyz(rot6d_to_matrix(gaussian(quat_wxyz_to_rot6d(q), sigma=12.0)))
        speeds_clean.append(mean_joint_speed(q, root, offsets))
        speeds_damped.append(mean_joint_speed(damped_q, gaussian(root, sigma=12.0), offsets))
        speeds_same.append(mean_joint_speed(q, root, offsets))
    assert over_smoothing(speeds_clean, speeds_damped)["flagged"]
    assert over_smoothing(speeds_clean, speeds_damped)["speed_ratio"] < OVER_SMOOTHING_RATIO
    assert not over_smoothing(speeds_clean, speeds_same)["flagged"]
    assert len(over_smoothing(speeds_clean, speeds_same)["fastest"]) == 2


@pytest.mark.slow
def test_the_smoothnet_baseline_starts_as_the_identity_and_learns(tmp_path):
    from trainer.evaluate.smoothnet import WINDOW, SmoothNetBaseline, train_smoothnet
    from trainer.train.dataset import WindowDataset, load_shards

    model = SmoothNetBaseline()
    x, conf, root = torch.randn(2, WINDOW, 24, 6), torch.rand(2, WINDOW, 24), torch.randn(2, WINDOW, 3)
    a, b = model(x, conf, root)
    assert torch.equal(a, x) and torch.equal(b, root)
    write_example_shard(tmp_path / "s.h5", 4, num_frames=96, seed=4)
    data = load_shards([tmp_path / "s.h5"])
    windows = WindowDataset(data, [c.clip_id for c in data.clips], WINDOW, WINDOW // 2)
    trained = train_smoothnet(windows, data.parents, steps=200, batch_size=8)
    batch = {k: torch.stack([windows[i][k] for i in range(len(windows))]) for k in windows[0]}
    from trainer.torch_rotations import forward_kinematics, rot6d_to_matrix

    fk = lambda r6, tr: forward_kinematics(rot6d_to_matrix(r6), batch["rest_offsets"], tr, data.parents)  # noqa: E731
    clean = fk(batch["clean_rot6d"], batch["clean_root"])
    with torch.no_grad():
        out = fk(*trained(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"]))
    raw = fk(batch["noisy_rot6d"], batch["noisy_root"])
    acc = lambda p: (p.diff(n=2, dim=1) - clean.diff(n=2, dim=1)).abs().mean()  # noqa: E731
    assert acc(out) < 0.7 * acc(raw)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    from trainer.config import PRESETS
    from trainer.train.fit import fit

    folder = tmp_path_factory.mktemp("eval")
    write_example_shard(folder / "shards" / "s.h5", 16, num_frames=72, seed=5)
    fit([folder / "shards"], folder / "run", PRESETS["tiny"], max_steps=20)
    return folder


def trainer_eval(tiny_run, out, *options: str, more_shards=()) -> subprocess.CompletedProcess:
    """`trainer eval --json` of the tiny run on its shards (and ``more_shards``) into ``out``."""
    shards = [str(tiny_run / "shards"), *map(str, more_shards)]
    command = [sys.executable, "-m", "trainer", "eval", str(tiny_run / "run"), "--shards", *shards, "--out", str(out)]
    return subprocess.run([*command, *options, "--json"], capture_output=True, text=True, timeout=600)


@pytest.mark.slow
def test_eval_writes_complete_metrics_and_a_report(tiny_run, capsys):
    out = tiny_run / "report"
    result = trainer_eval(tiny_run, out, "--smoothnet-steps", "10")
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["methods"] == list(METHODS) and metrics["split"] == "test"
    expected = {
        "mpjpe_mm",
        "pa_mpjpe_mm",
        "global_mpjpe_mm",
        "acceleration_error_mm",
        "jitter",
        "foot_skating_mm_per_frame",
        "floor_penetration_mm",
        "joint_limit_violation_fraction",
        "rotation_error_deg",
        "root_error_mm",
    }
    for method in METHODS:
        assert set(metrics["metrics"][method]) >= {"all", "locomotion"}
        for row in metrics["metrics"][method].values():
            assert expected <= set(row) and all(np.isfinite(row[k]) for k in expected)
    # The raw method is the noisy stream itself; the untrained-ish refiner is close to it.
    assert metrics["metrics"]["raw"]["all"]["mpjpe_mm"] > 0
    assert set(metrics["filter_tuning"]) == {"one_euro", "savitzky_golay", "gaussian"}
    assert all(t["tuned_on_clips"] >= 1 for t in metrics["filter_tuning"].values())
    html = (out / "report.html").read_text()
    images = [line.split('src="')[1].split('"')[0] for line in html.splitlines() if 'src="' in line]
    assert {"mpjpe_by_category.png", "acceleration_over_time.png", "loss_curves.png"} <= set(images)
    assert any(i.startswith("sticks_") for i in images)
    for name in images:
        assert (out / name).stat().st_size > 5000, name
    summary = json.loads(result.stdout)
    assert set(summary["all"]) == set(METHODS) and "speed_ratio" in summary["over_smoothing"]
    from trainer.cli import main as trainer_main

    assert trainer_main(["headline", str(out), "--json"]) == 0
    head = json.loads(capsys.readouterr().out)
    # The headline's refined row is what `trainer refine` gives by default: foot lock on.
    assert metrics["refine_default"] == "refiner_foot_lock" and head["refined"] == "refiner_foot_lock"
    raw, refined = metrics["metrics"]["raw"]["all"], metrics["metrics"]["refiner_foot_lock"]["all"]
    assert (
        head["metrics"]["mpjpe_mm"]["raw"] == raw["mpjpe_mm"]
        and head["metrics"]["mpjpe_mm"]["refiner"] == refined["mpjpe_mm"]
    )
    assert head["metrics"]["acceleration_error_mm"]["ratio"] == pytest.approx(
        refined["acceleration_error_mm"] / raw["acceleration_error_mm"]
    )
    contact = metrics["contact_head"]
    assert set(contact) >= {"all", "locomotion"} and 0 <= contact["all"]["accuracy"] <= 1
    assert contact["all"]["foot_frames"] == 2 * metrics["metrics"]["raw"]["all"]["frames"]
    assert 0 < contact["all"]["planted_share"] < 1  # the example walk plants and lifts its feet
    by_method = summary["over_smoothing"]["speed_ratio_by_method"]
    assert set(by_method) == set(METHODS) and by_method["refiner"] == summary["over_smoothing"]["speed_ratio"]
    assert by_method["gaussian"] < by_method["raw"]  # the wide filter damps limb speed; the noisy stream does not
    assert summary["over_smoothing"]["low_pass_ceiling"] is None  # the tiny preset has no output low-pass
    # Its baselines.pt scores the run again without tuning or training anything: the same table.
    again = trainer_eval(tiny_run, tiny_run / "again", "--baselines", str(out / "baselines.pt"))
    assert again.returncode == 0, again.stderr[-3000:]
    assert "from " + str(out / "baselines.pt") in again.stderr and "training the SmoothNet" not in again.stderr
    repeated = json.loads((tiny_run / "again" / "metrics.json").read_text())
    assert repeated["metrics"] == metrics["metrics"] and repeated["filter_tuning"] == metrics["filter_tuning"]


@pytest.mark.slow
def test_eval_on_held_out_subjects_and_performers(tiny_run):
    from dataclasses import replace

    from datagen.shards.example import example_clip
    from datagen.shards.writer import ShardWriter

    held = tiny_run / "held"
    with ShardWriter(held / "h.h5", fps=30.0) as writer:
        for i in range(2):  # new bodies and performers, plus one clip of a training subject (excluded)
            writer.add_clip(
                replace(
                    example_clip(40 + i, num_frames=72, seed=6),
                    clip_id=f"held-{i}",
                    subject_id=f"body:90{i}",
                    performer_id=f"new:{i}",
                )
            )
        writer.add_clip(replace(example_clip(50, num_frames=72, seed=6), clip_id="held-seen"))
    out = tiny_run / "held-report"
    result = trainer_eval(tiny_run, out, "--split", "heldout", "--smoothnet-steps", "5", more_shards=[held])
    assert result.returncode == 0, result.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["split"] == "heldout" and sorted(metrics["clips"]) == ["held-0", "held-1"]


@pytest.mark.slow
def test_ablate_retrains_without_each_loss_term(tiny_run, tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "trainer",
            "ablate",
            "--shards",
            str(tiny_run / "shards"),
            "--out",
            str(tmp_path / "ablate"),
            "--preset",
            "tiny",
            "--max-steps",
            "4",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    table = json.loads((tmp_path / "ablate" / "ablation.json").read_text())
    assert [r["run"] for r in table["runs"]] == [
        "full",
        "no_rotation",
        "no_root",
        "no_position",
        "no_velocity",
        "no_acceleration",
    ]
    configs = [json.loads((tmp_path / "ablate" / r["run"] / "config.json").read_text())["loss"] for r in table["runs"]]
    assert configs[0]["acceleration"] == 1.0 and configs[5]["acceleration"] == 0.0 and configs[1]["rotation"] == 0.0
    assert table["runs"][0]["mpjpe_change_mm"] == 0.0 and all(np.isfinite(r["mpjpe_mm"]) for r in table["runs"])


@pytest.mark.slow
def test_tune_detail_keeps_the_best_validation_gain_that_does_not_damp_and_the_card_records_it(
    tiny_run, tmp_path, capsys
):
    """`trainer tune-detail` scores the whole grid on the run's validation clips, writes a checkpoint that
    refines with the lowest-MPJPE gain, and `trainer ship` (also from an earlier card) records it."""
    from dataclasses import replace

    from trainer.checkpoint import load_checkpoint
    from trainer.cli import main as trainer_main
    from trainer.evaluate.detail_tuning import GAINS, ROOT_SIGMAS, ROOT_SPEED_FLOOR, SIGMAS
    from trainer.refine.refiner import Refiner, refine_windows
    from trainer.train.dataset import load_shards

    tuned = tmp_path / "tuned.pt"
    args = ["tune-detail", str(tiny_run / "run"), "--shards", str(tiny_run / "shards"), "--out", str(tuned)]
    assert trainer_main([*args, "--json"]) == 0
    tuning = json.loads(capsys.readouterr().out)
    grid = tuning["grid"]
    assert len(grid) == 1 + len(SIGMAS) * (len(GAINS) - 1)  # gain 1 once: it is the output as it is
    best = min(grid, key=lambda r: r["mpjpe_mm"])
    assert (
        tuning["best"] == {"gain": best["gain"], "sigma": best["sigma"]} and tuning["rule"] == "the lowest mean MPJPE"
    )
    # With a speed floor the choice is the lowest MPJPE among the points that keep that much limb speed.
    floor = sorted(r["speed_ratio"] for r in grid)[-3]  # three points reach it
    assert trainer_main([*args[:-1], str(tmp_path / "faster.pt"), "--min-speed-ratio", str(floor), "--json"]) == 0
    faster = json.loads(capsys.readouterr().out)
    passing = [r for r in grid if r["speed_ratio"] >= floor]
    want = min(passing, key=lambda r: r["mpjpe_mm"])
    assert len(passing) >= 3 and faster["best"] == {"gain": want["gain"], "sigma": want["sigma"]}
    assert f"{len(passing)} of {len(grid)} grid points" in faster["rule"]
    assert trainer_main([*args, "--min-speed-ratio", "-1"]) == 2 and "allowed 0 or more" in capsys.readouterr().err
    state = load_checkpoint(tuned)
    assert state["config"]["model"]["detail_gain"] == best["gain"] and state["detail_tuning"] == tuning
    # The root low-pass: the whole grid scored, the chosen one in the checkpoint, kept to the root-speed floor.
    root = tuning["root"]
    assert [r["root_sigma"] for r in root["grid"]] == list(ROOT_SIGMAS)
    assert state["config"]["model"]["root_sigma"] == root["best"]
    chosen = next(r for r in root["grid"] if r["root_sigma"] == root["best"])
    keeping = [r for r in root["grid"] if r["root_speed_ratio"] >= ROOT_SPEED_FLOOR]
    assert chosen == min(keeping, key=lambda r: r["acceleration_error_mm"]) if keeping else root["best"] == 0.0
    # The speed floor checked on one category's clips: the rule says so; a category validation lacks is refused.
    val_categories = sorted(
        {c.category for c in load_shards([tiny_run / "shards"]).clips if c.clip_id in state["split"]["val"]}
    )
    category = val_categories[0]
    code = trainer_main([*args[:-1], str(tmp_path / "by_category.pt"), "--min-speed-ratio", str(floor),
                         "--speed-category", category, "--json"])  # fmt: skip
    by_category = json.loads(capsys.readouterr().out)
    assert code == 0 and by_category["speed_category"] == category and f"on the {category} clips" in by_category["rule"]
    assert 0 < by_category["speed_checked_on_clips"] < len(state["split"]["val"]) or len(val_categories) == 1
    missing = next(c for c in ("idle", "locomotion", "dynamic", "edge-case") if c not in val_categories)
    code = trainer_main([*args[:-1], str(tmp_path / "none.pt"), "--speed-category", missing])
    assert code == 2 and f"speed category '{missing}': no validation clip of it" in capsys.readouterr().err
    assert not (tmp_path / "none.pt").exists()
    # The grid's gain-1 row is the network's own output on those clips, scored as trainer eval scores it.
    data = load_shards([tiny_run / "shards"])
    val = [c for c in data.clips if c.clip_id in state["split"]["val"]]
    plain = Refiner.from_state(state).network
    plain.config = replace(plain.config, detail_gain=1.0)
    errors = []
    for clip in val:
        q, root = refine_windows(
            plain, clip.noisy_q, clip.noisy_root, clip.confidence, state["config"]["data"]["window"]
        )
        errors.append(scored_against_clean(q, root, clip, data.fps, ("mpjpe_mm",))["mpjpe_mm"])
    assert next(r for r in grid if r["gain"] == 1.0)["mpjpe_mm"] == pytest.approx(np.mean(errors))
    # A gain of 2 makes the refined limbs faster than the network's own output.
    fast = Refiner.from_state(state).network
    fast.config = replace(fast.config, detail_gain=2.0, detail_sigma=6.0)
    clip = val[0]
    window = state["config"]["data"]["window"]
    speed = lambda net: mean_joint_speed(  # noqa: E731
        *refine_windows(net, clip.noisy_q, clip.noisy_root, clip.confidence, window), clip.rest_offsets
    )
    assert speed(fast) > speed(plain)
    # Shipped, the card names the checkpoint validation chose and the tuning; shipped again from that card
    # (no corpus at hand) it carries the corpus over.
    first, second = tmp_path / "first", tmp_path / "second"
    assert trainer_main(["ship", str(tuned), "--corpus", str(tiny_run / "shards"), "--out", str(first)]) == 0
    card = json.loads((first / "model_card.json").read_text())
    assert card["detail_tuning"]["best"] == tuning["best"] and card["selected_from"] == tuning["tuned_from"]
    assert "Detail gain" in (first / "MODEL_CARD.md").read_text()
    earlier = tmp_path / "earlier_card.json"  # an earlier card naming another selected checkpoint
    earlier.write_text(json.dumps(card | {"selected_from": "runs/earlier/checkpoints/best.pt"}))
    code = trainer_main(["ship", str(first / "refiner.pt"), "--corpus-from-card", str(earlier), "--out", str(second)])
    assert code == 0
    again = json.loads((second / "model_card.json").read_text())
    assert again["corpus"] == card["corpus"] and again["selected_from"] == "runs/earlier/checkpoints/best.pt"
    # Tuning an already tuned checkpoint keeps naming the checkpoint validation chose.
    retuned = tmp_path / "retuned.pt"
    assert trainer_main(["tune-detail", str(tuned), "--shards", str(tiny_run / "shards"), "--out", str(retuned)]) == 0
    assert load_checkpoint(retuned)["detail_tuning"]["tuned_from"] == tuning["tuned_from"]
    capsys.readouterr()
    earlier.write_text(json.dumps({"corpus": card["corpus"]}))
    assert trainer_main(["ship", str(tuned), "--corpus-from-card", str(earlier), "--out", str(second)]) == 2
    assert "not a model card (no selected_from" in capsys.readouterr().err
    with pytest.raises(SystemExit) as both:  # one corpus source: argparse refuses the two together
        trainer_main(["ship", str(tuned), "--corpus", str(tiny_run / "shards"), "--corpus-from-card", str(earlier)])
    assert both.value.code == 2 and "not allowed with argument" in capsys.readouterr().err
    shipped = sorted((p.name, p.stat().st_mtime_ns) for p in (REPO / "trainer" / "shipped_model").iterdir())
    with pytest.raises(SystemExit) as bare:  # a bare ship once replaced the package's own refiner
        trainer_main(["ship", str(tuned), "--corpus", str(tiny_run / "shards")])
    assert bare.value.code == 2 and "--out" in capsys.readouterr().err
    assert sorted((p.name, p.stat().st_mtime_ns) for p in (REPO / "trainer" / "shipped_model").iterdir()) == shipped


REPO = Path(__file__).resolve().parents[2]
SHIPPED = "trainer/shipped_model/refiner.pt"  # an ensemble of runs, its held-out baselines.pt beside it
SHIPPED_BASELINES = "trainer/shipped_model/baselines.pt"


def shipped_eval(out, *options: str, shards=("data/heldout",)) -> subprocess.CompletedProcess:
    """`trainer eval` of the shipped refiner on ``shards`` (the committed held-out set), run from the repository."""
    command = [sys.executable, "-m", "trainer", "eval", SHIPPED, "--shards", *shards, "--split", "heldout"]
    return subprocess.run(
        [*command, "--out", str(out), *options], capture_output=True, text=True, timeout=600, cwd=REPO
    )


@pytest.mark.slow
def test_eval_refuses_shards_without_the_runs_own_clips_unless_given_baselines_and_names_an_ensemble(tmp_path):
    """Without --baselines the filters are tuned on the run's validation clips and SmoothNet trained on its
    training ones: on the held-out shards alone eval refuses before any work, naming both ways out; with the
    shipped baselines it scores, and metrics.json and the headline say the refiner is an ensemble of its runs."""
    from trainer.checkpoint import load_checkpoint

    refused = shipped_eval(tmp_path / "refused")
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    message = refused.stderr.strip()
    assert len(message.splitlines()) == 1 and "tuning" not in message and "training the" not in message
    state = load_checkpoint(REPO / SHIPPED)
    for part in (
        f"data/heldout holds none of its {len(state['split']['val'])} val clips",
        f"none of its {len(state['split']['train'])} train clips",
        "--shards CORPUS data/heldout",
        f"--baselines {SHIPPED_BASELINES}",
    ):
        assert part in message, message
    assert not (tmp_path / "refused").exists()

    out = tmp_path / "scored"
    scored = shipped_eval(out, "--baselines", SHIPPED_BASELINES)
    assert scored.returncode == 0, scored.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    steps = [int(m["step"]) for m in state["members"]]
    assert [m["step"] for m in metrics["members"]] == steps and len(steps) >= 2
    assert [m["source"] for m in metrics["members"]] == [m["source"] for m in state["members"]]
    assert "smoothnet" in metrics["methods"] and metrics["smoothnet_steps"] > 0
    assert all(row["mpjpe_mm"] is not None for t in metrics["filter_tuning"].values() for row in t["grid"])
    headline = subprocess.run(
        [sys.executable, "-m", "trainer", "headline", str(out)], capture_output=True, text=True, cwd=REPO
    )
    assert headline.returncode == 0, headline.stderr
    words = f"refiner: an ensemble of {len(steps)} runs (steps {', '.join(map(str, steps))})"
    assert words in headline.stdout and "refiner at step" not in headline.stdout
    from trainer.evaluate.headline import read_headline

    assert read_headline(out)["member_steps"] == steps


def test_eval_on_shards_without_the_split_names_the_run_and_the_heldout_split(tmp_path):
    command = [sys.executable, "-m", "trainer", "eval", SHIPPED, "--shards", "data/heldout", "--split", "test"]
    result = subprocess.run(
        [*command, "--baselines", SHIPPED_BASELINES, "--out", str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=REPO,
    )
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"no test clip of {SHIPPED} in these shards (data/heldout)" in result.stderr, result.stderr
    assert "--split heldout" in result.stderr


def test_eval_refuses_only_the_split_the_shards_lack():
    """Validation clips present but no training ones: the SmoothNet-style baseline's split is the one named;
    with no SmoothNet steps to train nothing is missing."""
    from trainer.checkpoint import load_checkpoint
    from trainer.evaluate.evaluation import refuse_missing_baseline_clips

    state = load_checkpoint(REPO / SHIPPED)
    only_val = {i: None for i in state["split"]["val"]}
    with pytest.raises(ValueError) as err:
        refuse_missing_baseline_clips(state, only_val, ["val-only"], steps=100)
    assert "val-only holds none of its" in str(err.value) and "train clips" in str(err.value)
    assert "val clips" not in str(err.value)
    refuse_missing_baseline_clips(state, only_val, ["val-only"], steps=0)
    refuse_missing_baseline_clips(state, {state["split"]["val"][0]: None, state["split"]["train"][0]: None}, [], 1)


@pytest.mark.slow
def test_eval_without_baselines_names_an_earlier_reports_when_none_lies_beside_the_checkpoint(tiny_run):
    out = tiny_run / "no-corpus"
    shards = str(REPO / "data" / "heldout")
    command = [sys.executable, "-m", "trainer", "eval", str(tiny_run / "run"), "--shards", shards]
    refused = subprocess.run(
        [*command, "--split", "heldout", "--out", str(out)], capture_output=True, text=True, timeout=600, cwd=REPO
    )
    assert refused.returncode == 2 and "Traceback" not in refused.stderr
    assert f"--shards CORPUS {shards}" in refused.stderr and "--baselines REPORT/baselines.pt" in refused.stderr
    assert SHIPPED_BASELINES in refused.stderr and not out.exists()


def test_eval_refuses_a_bad_baselines_file_in_one_line_before_any_work(tmp_path, capsys, monkeypatch):
    import trainer.train.dataset
    from trainer.checkpoint import save_state_atomic
    from trainer.cli import main as trainer_main

    def no_shards(*_, **__):
        raise AssertionError("the shards were loaded before the baselines file was checked")

    monkeypatch.chdir(REPO)
    monkeypatch.setattr(trainer.train.dataset, "load_shards", no_shards)
    text = tmp_path / "notes.txt"
    text.write_text("not a baselines file\n")
    other = save_state_atomic({"filter_tuning": {"gaussian": {"best": {"sigma": 1.0}}}}, tmp_path / "other.pt")
    baselines = torch.load(REPO / SHIPPED_BASELINES, map_location="cpu", weights_only=False)
    baselines["smoothnet_steps"] += 1  # no longer what its SHA-256 was written over
    torch.save(baselines, tmp_path / "tampered.pt")
    untuned = torch.load(REPO / SHIPPED_BASELINES, map_location="cpu", weights_only=False)
    untuned.pop("sha256")
    untuned["filter_tuning"]["gaussian"]["best"] = None  # tuned on no clips
    torch.save(untuned, tmp_path / "untuned.pt")
    cases = {
        tmp_path / "untuned.pt": "not a baselines file (missing the tuning of one_euro, savitzky_golay, gaussian)",
        text: "not a readable baselines file (UnpicklingError",
        REPO / SHIPPED: "a refiner checkpoint, not a baselines file",
        tmp_path / "missing.pt": "no such file",
        other: "not a baselines file (missing smoothnet, smoothnet_steps)",
        tmp_path / "tampered.pt": "damaged: its contents do not match the SHA-256",
    }
    for path, why in cases.items():
        code = trainer_main(["eval", SHIPPED, "--shards", "data/heldout", "--split", "heldout",
                             "--out", str(tmp_path / "out"), "--baselines", str(path)])  # fmt: skip
        err = capsys.readouterr().err.strip()
        assert code == 2 and len(err.splitlines()) == 1, err
        assert err.startswith(f"trainer: error: --baselines {path}: {why}"), err
        if "damaged" not in why:
            assert "the baselines.pt `trainer eval` writes into its --out folder" in err
            assert f"shipped beside the refiner as {SHIPPED_BASELINES}" in err
    assert not (tmp_path / "out").exists()


def test_eval_refuses_a_truncated_shard_with_advice_for_eval(tmp_path, capsys):
    from trainer.cli import main as trainer_main
    from trainer.train.dataset import load_shards

    whole = (REPO / "data" / "heldout" / "shard-000001.h5").read_bytes()
    cut = tmp_path / "shards" / "shard-000001.h5"
    cut.parent.mkdir()
    cut.write_bytes(whole[: len(whole) // 2])
    code = trainer_main(["eval", str(REPO / SHIPPED), "--shards", str(cut.parent), "--split", "heldout",
                         "--out", str(tmp_path / "out"), "--baselines", str(REPO / SHIPPED_BASELINES)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and str(cut) in err and "truncated file" in err
    assert "refusing to evaluate on it" in err and "give --shards without it" in err
    assert "--bad-shards" not in err and "to train" not in err
    code = trainer_main(
        ["tune-detail", str(REPO / SHIPPED), "--shards", str(cut.parent), "--out", str(tmp_path / "t.pt")]
    )
    err = capsys.readouterr().err.strip()
    assert (
        code == 2 and "refusing to tune on it" in err and "--bad-shards" not in err and not (tmp_path / "t.pt").exists()
    )
    with pytest.raises(ValueError) as fit_message:  # what training says of it is unchanged
        load_shards([cut])
    assert "refusing to train on it" in str(fit_message.value) and "trainer fit --bad-shards skip" in str(
        fit_message.value
    )
