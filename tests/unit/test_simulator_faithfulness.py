"""The simulator is used only where it is faithful: ``datagen simulate --like`` simulates the
real clips themselves, ``datagen shards report`` compares the two errors per category, and
``datagen simulate --faithful-only`` / ``--categories`` draw only the categories allowed.

Shards are built in-process from the analytic example clips (``datagen.shards.example``), at
25 fps so that a frame rate taken from anywhere but the real shards shows.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from datagen.shards import ShardWriter, find_shard_files, read_shard
from datagen.shards.example import example_clip, jitter_motion
from datagen.shards.report import METRICS, SIMULATOR_TOLERANCE, format_report, metric_ratios, pairs_report

FPS = 25.0
REAL = "mediapipe-blazepose-full"
SIMULATED = f"simulated:{REAL}"


def real_clips(categories: tuple[str, ...], frames: int = 60) -> list:
    """Example pairs filed under ``categories`` (one clip each, in turn), named as the real estimator."""
    return [
        replace(example_clip(i, num_frames=frames, fps=FPS, seed=1), category=c, estimator_name=REAL)
        for i, c in enumerate(categories)
    ]


def write(path, clips, fps: float = FPS):
    with ShardWriter(path, fps=fps) as writer:
        for clip in clips:
            writer.add_clip(clip)
    return path


def paired_shards(tmp_path, scale: dict[str, float], per_category: int = 3):
    """A real shard and a simulated one of the same clips: in each category, the simulated noise
    is the real noise (the same Gaussian draws) times ``scale[category]``, so each of its
    errors is about that many times the real one."""
    real, simulated = [], []
    for i in range(per_category * len(scale)):
        category = list(scale)[i % len(scale)]
        clip = replace(example_clip(i, num_frames=60, fps=FPS, seed=1), category=category, estimator_name=REAL)
        real.append(replace(clip, noisy=jitter_motion(clip.clean, np.random.default_rng([1, i]))))
        s = scale[category]
        noisy = jitter_motion(clip.clean, np.random.default_rng([1, i]), 0.05 * s, 0.01 * s)
        simulated.append(replace(clip, clip_id=f"{clip.clip_id}:sim", estimator_name=SIMULATED, noisy=noisy))
    return write(tmp_path / "real.h5", real), write(tmp_path / "sim.h5", simulated)


@pytest.fixture
def noise(tmp_path):
    """A noise model calibrated (at 25 fps) on example pairs of three categories."""
    from datagen.simulate.noise_model import fit_noise_model

    clips = real_clips(("idle", "dynamic", "locomotion", "idle"), frames=48)
    path = tmp_path / "noise.json"
    fit_noise_model(clips, FPS).save(path)
    return path


# --------------------------------------------------------------------------------------
# The per-category comparison


def test_a_category_is_faithful_where_the_simulated_error_matches_and_not_where_it_does_not(tmp_path):
    real, sim = paired_shards(tmp_path, {"idle": 1.0, "locomotion": 1.05, "dynamic": 1.25})
    report = pairs_report([real, sim])
    comparison = report["comparison"][SIMULATED]
    assert comparison["reference"] == REAL and comparison["tolerance"] == SIMULATOR_TOLERANCE == 0.10
    rows = comparison["categories"]
    assert set(rows) == {"idle", "locomotion", "dynamic"}
    for category, scale in (("idle", 1.0), ("locomotion", 1.05), ("dynamic", 1.25)):
        ratios = rows[category]["ratios"]
        assert set(ratios) == set(METRICS) and all(r is not None for r in ratios.values()), ratios
        assert all(abs(r - scale) < 0.05 for r in ratios.values()), (category, ratios)
        assert rows[category]["clips"] == rows[category]["reference_clips"] == 3
    assert rows["idle"]["faithful"] and rows["locomotion"]["faithful"] and not rows["dynamic"]["faithful"]
    assert comparison["faithful_categories"] == ["idle", "locomotion"]
    assert comparison["all"]["faithful"] is False  # the dynamic clips pull every ratio past 1.1
    assert comparison["joints_compared"] > 0  # the overall statistics comparison is still there

    text = format_report(report)
    lines = {line.split()[0]: line for line in text.splitlines() if line.startswith("    ")}
    assert lines["idle"].endswith(" faithful") and lines["locomotion"].endswith(" faithful")
    assert lines["dynamic"].endswith("not faithful") and lines["all"].endswith("not faithful")
    assert "MPJPE  1.25" in lines["dynamic"] and "faithful categories: idle, locomotion" in text

    # A looser tolerance takes the dynamic clips in; a tighter one leaves only the exact match.
    assert pairs_report([real, sim], tolerance=0.3)["comparison"][SIMULATED]["faithful_categories"] == [
        "dynamic",
        "idle",
        "locomotion",
    ]
    assert pairs_report([real, sim], tolerance=0.01)["comparison"][SIMULATED]["faithful_categories"] == ["idle"]
    with pytest.raises(ValueError, match="tolerance -0.1"):
        pairs_report([real, sim], tolerance=-0.1)


def test_the_report_command_takes_the_tolerance_and_writes_the_json(tmp_path, capsys):
    from datagen.cli import main

    real, sim = paired_shards(tmp_path, {"idle": 1.0, "dynamic": 1.25}, per_category=1)
    out = tmp_path / "check.json"
    assert main(["shards", "report", str(real), str(sim), "--tolerance", "0.3", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "faithful categories: dynamic, idle" in printed
    saved = json.loads(out.read_text())
    assert saved["comparison"][SIMULATED]["tolerance"] == 0.3
    assert saved["comparison"][SIMULATED]["faithful_categories"] == ["dynamic", "idle"]


def test_a_metric_missing_on_either_side_is_skipped_but_mpjpe_must_be_there():
    row = lambda **m: {"clips": 2, **{k: 10.0 for k in METRICS}, **m}  # noqa: E731
    assert metric_ratios(row(), row(mpjpe_mm=11.0))["faithful"]  # 1.10: on the edge, inside
    assert not metric_ratios(row(), row(mpjpe_mm=11.2))["faithful"]
    assert not metric_ratios(row(), row(mpjpe_mm=8.8))["faithful"]  # too small counts as much as too large
    skipped = metric_ratios(row(foot_skating_mm_per_frame=None), row(foot_skating_mm_per_frame=30.0))
    assert skipped["faithful"] and skipped["ratios"]["foot_skating_mm_per_frame"] is None
    assert not metric_ratios(row(mpjpe_mm=None), row())["faithful"]  # no MPJPE: nothing to call faithful
    assert not metric_ratios(row(), None)["faithful"]  # a category the simulator has no clip of
    assert metric_ratios(row(), None)["clips"] == 0


# --------------------------------------------------------------------------------------
# simulate --like


def test_like_makes_one_simulated_pair_per_real_clip_on_its_own_motion_and_body(tmp_path, noise):
    from datagen.simulate.pairs import run_simulate_like

    first = write(tmp_path / "real" / "a.h5", real_clips(("idle", "dynamic", "locomotion")))
    second = write(
        tmp_path / "real" / "b" / "c.h5", [replace(c, clip_id=f"b-{c.clip_id}") for c in real_clips(("idle", "idle"))]
    )
    report = run_simulate_like([tmp_path / "real"], noise, tmp_path / "sim", seed=4, clips_per_shard=3)
    assert report.clips == 5 and report.shards == ["like-4-000000.h5", "like-4-000001.h5"] and not report.kept
    real = {c.clip_id: c for path in (first, second) for c in read_shard(path)[1]}
    simulated = {}
    for path in sorted((tmp_path / "sim").glob("*.h5")):
        header, clips = read_shard(path)
        assert header.fps == FPS
        simulated.update({c.clip_id: c for c in clips})
    assert sorted(simulated) == sorted(f"{clip_id}:sim" for clip_id in real)
    for clip_id, r in real.items():
        s = simulated[f"{clip_id}:sim"]
        np.testing.assert_array_equal(s.clean.rotations_quat_wxyz, r.clean.rotations_quat_wxyz)
        np.testing.assert_array_equal(s.clean.root_translation, r.clean.root_translation)
        np.testing.assert_array_equal(s.rest_offsets, r.rest_offsets)
        assert (s.category, s.subject_id, s.performer_id, s.num_frames) == (
            r.category,
            r.subject_id,
            r.performer_id,
            r.num_frames,
        )
        assert s.estimator_name == SIMULATED and s.gravity_mode == "none"
        assert np.abs(s.noisy.rotations_quat_wxyz - s.clean.rotations_quat_wxyz).max() > 1e-3  # noise was drawn

    # Deterministic for the seed; another seed draws other noise; a rerun keeps what it made.
    again = run_simulate_like([tmp_path / "real"], noise, tmp_path / "again", seed=4, clips_per_shard=3)
    other = run_simulate_like([tmp_path / "real"], noise, tmp_path / "other", seed=5, clips_per_shard=3)
    assert again.clips == other.clips == 5
    same = {c.clip_id: c for p in (tmp_path / "again").glob("*.h5") for c in read_shard(p)[1]}
    differ = {c.clip_id: c for p in (tmp_path / "other").glob("*.h5") for c in read_shard(p)[1]}
    for clip_id, s in simulated.items():
        np.testing.assert_array_equal(same[clip_id].noisy.rotations_quat_wxyz, s.noisy.rotations_quat_wxyz)
        assert not np.array_equal(differ[clip_id].noisy.rotations_quat_wxyz, s.noisy.rotations_quat_wxyz)
    kept = run_simulate_like([tmp_path / "real"], noise, tmp_path / "sim", seed=4, clips_per_shard=3)
    assert kept.shards == [] and kept.kept == ["like-4-000000.h5", "like-4-000001.h5"]
    # Another seed into the same folder replaces the set: a report would count both otherwise.
    replaced = run_simulate_like([tmp_path / "real"], noise, tmp_path / "sim", seed=6, clips_per_shard=8)
    assert replaced.shards == ["like-6-000000.h5"] and replaced.removed == ["like-4-000000.h5", "like-4-000001.h5"]
    assert sorted(p.name for p in (tmp_path / "sim").glob("*.h5")) == ["like-6-000000.h5"]

    # And the report compares the two on the same clips, per category.
    comparison = pairs_report(find_shard_files([tmp_path / "real", tmp_path / "sim"]))["comparison"][SIMULATED]
    assert {c: r["reference_clips"] for c, r in comparison["categories"].items()} == {
        "dynamic": 1,
        "idle": 3,
        "locomotion": 1,
    }
    assert all(r["clips"] == r["reference_clips"] for r in comparison["categories"].values())


def test_like_refuses_library_options(tmp_path, noise, capsys):
    from datagen.cli import main

    real = write(tmp_path / "real.h5", real_clips(("idle",)))
    for extra in (["procedural"], ["--clips", "4"], ["--frames", "30"], ["--categories", "idle"]):
        assert main(["simulate", "--like", str(real), "--noise", str(noise), "--out", str(tmp_path / "o"), *extra]) == 2
        err = capsys.readouterr().err
        assert "--like simulates each clip of the real shards" in err
        assert f"drop {extra[0].replace('procedural', 'LIB')}" in err
    assert not (tmp_path / "o").exists()
    assert main(["simulate", "--out", str(tmp_path / "o")]) == 2
    assert "give a motion library LIB and --clips N, or --like" in capsys.readouterr().err


def test_clips_at_another_frame_rate_are_left_out_of_calibration_simulation_and_comparison(tmp_path, noise, capsys):
    """Dropped-frame variants are estimated at a fraction of the rendered frame rate, in shards of their own."""
    from datagen.cli import main
    from datagen.simulate.noise_model import NoiseModel
    from datagen.simulate.pairs import run_simulate_like

    write(tmp_path / "real" / "at25.h5", real_clips(("idle", "dynamic")))
    slow = [replace(c, clip_id=f"{c.clip_id}:v1") for c in real_clips(("idle",), frames=20)]
    write(tmp_path / "real" / "at10.h5", slow, fps=10.0)
    assert main(["calibrate", str(tmp_path / "real"), "--out", str(tmp_path / "n.json"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["fps"] == FPS and summary["clips"] == 2 and summary["skipped_clips_by_fps"] == {"10": 1}
    assert NoiseModel.load(tmp_path / "n.json").fps == FPS

    report = run_simulate_like([tmp_path / "real"], noise, tmp_path / "sim", seed=0)
    assert report.clips == 2 and report.skipped["other_fps"] == 1
    assert sorted(c.clip_id for c in read_shard(tmp_path / "sim" / "like-0-000000.h5")[1]) == [
        "example-0000:sim",
        "example-0001:sim",
    ]
    # The comparison takes the real clips that were simulated: the 10 fps idle clip is left out.
    full = pairs_report(find_shard_files([tmp_path / "real", tmp_path / "sim"]))
    assert full["estimators"][REAL]["categories"]["idle"]["clips"] == 2
    comparison = full["comparison"][SIMULATED]
    assert comparison["matched_clips"] == 2 and comparison["categories"]["idle"]["reference_clips"] == 1
    assert comparison["all"]["reference_clips"] == 2

    with pytest.raises(ValueError, match=r"at10\.h5: no real paired clips at the noise model's 25 fps"):
        run_simulate_like([tmp_path / "real" / "at10.h5"], noise, tmp_path / "none", seed=0)


# --------------------------------------------------------------------------------------
# simulate --faithful-only and --categories (library clips; each clip builds one body)


def faithful_report(tmp_path, faithful: list[str] | None, name: str = "check.json"):
    """A report whose comparison lists ``faithful`` (None: without the field)."""
    entry = {"reference": REAL, "tolerance": 0.1}
    if faithful is not None:
        entry["faithful_categories"] = faithful
    path = tmp_path / name
    path.write_text(json.dumps({"estimators": {}, "comparison": {SIMULATED: entry}}))
    return path


def test_faithful_only_draws_only_the_categories_the_report_found_faithful(tmp_path, noise):
    from datagen.simulate.pairs import run_simulate

    # The report of real pairs against simulated ones that match in dynamic and not in idle.
    real, sim = paired_shards(tmp_path, {"dynamic": 1.02, "idle": 1.4}, per_category=1)
    check = tmp_path / "check.json"
    check.write_text(json.dumps(pairs_report([real, sim])))
    report = run_simulate("procedural", noise, tmp_path / "out", 4, 0, frames=16, faithful_only=check)
    assert report.categories == ["dynamic"] and report.clips == 4 and report.reason is None
    header, clips = read_shard(tmp_path / "out" / "sim-0-000000.h5")
    # unrestricted, the first four clips of the procedural library are one of each category
    assert len(clips) == 4 and {c.category for c in clips} == {"dynamic"}
    assert header.fps == FPS and header.job["simulate"]["categories"] == ["dynamic"]

    # --categories too: those of them that are faithful.
    both = run_simulate(
        "procedural", noise, tmp_path / "both", 1, 0, frames=16, categories=["dynamic", "idle"], faithful_only=check
    )
    assert both.categories == ["dynamic"]


def test_no_faithful_category_makes_no_pairs_and_removes_an_earlier_runs(tmp_path, noise, capsys):
    from datagen.cli import main
    from datagen.simulate.pairs import run_simulate

    run_simulate("procedural", noise, tmp_path / "out", 1, 0, frames=16)
    assert [p.name for p in (tmp_path / "out").glob("*.h5")] == ["sim-0-000000.h5"]
    none = faithful_report(tmp_path, [])
    args = ["simulate", "procedural", "--noise", str(noise), "--out", str(tmp_path / "out"), "--clips", "3"]
    assert main([*args, "--faithful-only", str(none), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["clips"] == 0 and summary["new_shards"] == [] and "no category is faithful" in summary["reason"]
    assert summary["removed_shards"] == ["sim-0-000000.h5"] and list((tmp_path / "out").glob("*.h5")) == []
    assert main([*args, "--faithful-only", str(none)]) == 0
    assert capsys.readouterr().out.startswith("no simulated clips: ")


def test_faithful_only_refuses_a_malformed_report_naming_the_file_and_the_field(tmp_path, noise, capsys):
    from datagen.cli import main
    from datagen.simulate.pairs import run_simulate

    missing = faithful_report(tmp_path, None, "old.json")
    with pytest.raises(
        ValueError,
        match=r"old\.json: comparison\['simulated:mediapipe-blazepose-full'\] has no field 'faithful_categories'",
    ):
        run_simulate("procedural", noise, tmp_path / "out", 2, 0, frames=16, faithful_only=missing)
    only_real = tmp_path / "real-only.json"
    only_real.write_text(json.dumps({"estimators": {REAL: {}}}))
    args = ["simulate", "procedural", "--noise", str(noise), "--out", str(tmp_path / "out"), "--clips", "2"]
    assert main([*args, "--faithful-only", str(only_real)]) == 2
    assert "real-only.json: no field 'comparison'" in capsys.readouterr().err
    other_model = tmp_path / "other.json"
    other_model.write_text(json.dumps({"comparison": {"simulated:other": {"faithful_categories": ["idle"]}}}))
    assert main([*args, "--faithful-only", str(other_model)]) == 2
    err = capsys.readouterr().err
    assert "other.json: no field comparison['simulated:mediapipe-blazepose-full']" in err and "simulated:other" in err
    assert not (tmp_path / "out").exists()


def test_categories_rejects_an_unknown_category_naming_the_allowed_ones(tmp_path, capsys):
    from datagen.cli import main
    from datagen.simulate.pairs import load_library_clips, parse_categories, restrict_categories

    args = ["simulate", "procedural", "--out", str(tmp_path / "out"), "--clips", "2"]
    assert main([*args, "--categories", "idle,jumping"]) == 2
    assert (
        "unknown category 'jumping'; allowed: idle, locomotion, dynamic, edge-case, unknown" in capsys.readouterr().err
    )
    assert not (tmp_path / "out").exists()
    assert parse_categories(" idle,dynamic,idle") == ["dynamic", "idle"]
    # A category allowed but not in the library: the message names what the library has.
    no_edge_cases = [c for c in load_library_clips("procedural", FPS) if c.category != "edge-case"]
    with pytest.raises(ValueError, match=r"no 'edge-case' clips; allowed: .*; lib has: dynamic, idle, locomotion"):
        restrict_categories(no_edge_cases, ["idle", "edge-case"], "lib", strict=True)
    assert {c.category for c in restrict_categories(no_edge_cases, ["idle"], "lib", strict=True)} == {"idle"}
