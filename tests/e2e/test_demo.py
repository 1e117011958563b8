"""`make demo` at CI size: every stage of the closed loop runs through the Makefile, its
output exists and validates, and a second run keeps what the first one finished."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
# 3 clips, a body each: the split's train, validation and test need 3 subject groups when the
# simulator, faithful in no category, adds none.
CI_SIZE = ["DEMO_CLIPS=3", "DEMO_FRAMES=32", "DEMO_HELDOUT_CLIPS=1", "DEMO_SIM=16", "DEMO_STEPS=20"]


def make_demo(venv: Path, demo: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["make", "-C", str(REPO), "demo", f"VENV={venv}", f"DEMO_DIR={demo}", *CI_SIZE],
        capture_output=True,
        text=True,
        timeout=1200,
    )


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    venv = Path(sys.prefix)
    if not (venv / "bin" / "python").exists() or not (venv / ".installed-all").exists():
        pytest.skip(f"make demo runs in a venv made by `make setup`; {venv} is not one")
    out = tmp_path_factory.mktemp("demo")
    first = make_demo(venv, out)
    assert first.returncode == 0, first.stdout[-3000:] + first.stderr[-3000:]
    return venv, out, first.stdout


@pytest.mark.slow
def test_the_demo_ends_with_the_headline_and_where_things_are(demo):
    _, out, stdout = demo
    assert re.search(r"MPJPE +raw +[\d.]+ -> refined +[\d.]+ mm \([\d.]+x raw", stdout), stdout[-2000:]
    assert re.search(r"acceleration error +raw +[\d.]+ -> refined +[\d.]+", stdout)
    assert f"report: {out}/report/report.html" in stdout and f"refined BVH + USD: {out}/refined/" in stdout
    # The shipped refiner's headline on the same held-out clips, beside the demo-trained one's.
    from trainer.shipped_model import SHIPPED_DIR

    if (SHIPPED_DIR / "refiner.pt").is_file():
        ours, shipped = stdout.split("== the demo's refiner")[1].split("== the shipped refiner (")
        assert re.search(r"MPJPE +raw +[\d.]+ -> refined", ours) and re.search(
            r"MPJPE +raw +[\d.]+ -> refined", shipped
        )
        shipped_report = json.loads((out / "report-shipped" / "metrics.json").read_text())
        assert shipped_report["clips"] == json.loads((out / "report" / "metrics.json").read_text())["clips"]


@pytest.mark.slow
def test_each_stage_wrote_output_that_validates(demo):
    from datagen.motion.bvh import read_bvh
    from datagen.shards.reader import read_shard
    from datagen.simulate.noise_model import NoiseModel
    from trainer.checkpoint import load_checkpoint
    from trainer.refine.usd_skel import validation_errors

    venv, out, _ = demo
    python = str(venv / "bin" / "python")
    library = json.loads((out / "library" / "library.json").read_text())
    assert len(library["clips"]) == 8
    assert read_bvh(next((out / "exports").glob("*.bvh"))).num_frames > 0
    assert (out / "preview.png").stat().st_size > 1000
    for job, tasks in (("job.toml", 3), ("heldout.toml", 1)):
        status = json.loads(
            subprocess.run(
                [python, "-m", "datagen", "render", "status", str(out / job), "--json"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout
        )
        assert status["done"] == tasks and status["failed"] == 0, status
    # K = 2 pairs per tiny render (a variant the estimator finds nobody in makes none); simulated
    # pairs only in the categories where simulating the rendered clips matched them within 10%.
    check_report = json.loads((out / "simulator_check.json").read_text())
    (comparison,) = check_report["comparison"].values()
    sim_clips = (16,) if comparison["faithful_categories"] else (0,)
    for shards, clips in (("shards", (5, 6)), ("sim", sim_clips), ("heldout-shards", (1, 2))):
        files = sorted((out / shards).glob("*.h5"))
        if files:
            check = subprocess.run(
                [python, "-m", "datagen", "shards", "check", *map(str, files)], capture_output=True, text=True
            )
            assert check.returncode == 0, check.stdout + check.stderr
        assert sum(len(read_shard(f)[1]) for f in files) in clips, shards
    assert NoiseModel.load(out / "noise.json").fps == 30.0
    state = load_checkpoint(out / "run")
    assert state["step"] == 20 and state["config"]["model"]["output_sigma"] == 3.0
    metrics = json.loads((out / "report" / "metrics.json").read_text())
    assert metrics["split"] == "heldout" and metrics["clips"][0] == "heldout-000000"
    assert set(metrics["clips"]) <= {"heldout-000000", "heldout-000000:v1"}
    assert set(metrics["methods"]) == {
        "raw", "one_euro", "savitzky_golay", "gaussian", "smoothnet", "refiner", "refiner_foot_lock"
    }  # fmt: skip
    assert all(np.isfinite(metrics["metrics"][m]["all"]["mpjpe_mm"]) for m in metrics["methods"])
    html = (out / "report" / "report.html").read_text()
    images = re.findall(r'src="([^"]+\.png)"', html)
    assert images and all((out / "report" / name).stat().st_size > 1000 for name in images)
    refined_bvh = read_bvh(out / "refined" / "heldout-000000.bvh")
    assert refined_bvh.num_frames == 32
    assert validation_errors(out / "refined" / "heldout-000000.usda") == []


@pytest.mark.slow
def test_a_second_demo_run_keeps_finished_work(demo):
    venv, out, _ = demo
    checkpoint = (out / "run" / "checkpoints" / "latest").read_text()
    noise_time = (out / "noise.json").stat().st_mtime
    report_time = (out / "report" / "metrics.json").stat().st_mtime
    again = make_demo(venv, out)
    assert again.returncode == 0, again.stdout[-3000:] + again.stderr[-3000:]
    assert re.search(r"0 rendered, 3 already done", again.stdout) and re.search(
        r"0 rendered, 1 already done", again.stdout
    )
    assert re.search(r"0 renders estimated into 0 pairs.*3 already in", again.stdout)
    if list((out / "sim").glob("*.h5")):
        assert "16 simulated clips in" in again.stdout and "0 shards written, 1 kept" in again.stdout
    else:
        assert "no simulated clips: " in again.stdout
    assert "is newer than" in again.stdout and "kept" in again.stdout
    assert (out / "run" / "checkpoints" / "latest").read_text() == checkpoint
    assert (out / "report" / "metrics.json").stat().st_mtime == report_time
    assert (out / "noise.json").stat().st_mtime == noise_time and "datagen calibrate" not in again.stdout


def test_make_all_runs_the_stages_in_order_with_the_variables(tmp_path):
    venv = Path(sys.prefix)
    plan = subprocess.run(
        [
            "make",
            "-n",
            "-C",
            str(REPO),
            "all",
            f"VENV={venv}",
            f"WORK={tmp_path}",
            "SIM_CLIPS=5",
            "PRESET=small",
            "STEPS=7",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert plan.returncode == 0, plan.stderr
    order = re.findall(
        r"render init|render run|datagen estimate|datagen calibrate|datagen simulate|trainer fit|"
        r"trainer eval",
        plan.stdout,
    )
    assert list(dict.fromkeys(order)) == [
        "render init",
        "render run",
        "datagen estimate",
        "datagen calibrate",
        "datagen simulate",
        "trainer fit",
        "trainer eval",
    ]
    # Nothing simulated yet in a dry run: SIM joins the training shards once it holds some.
    assert re.search(rf"--shards {tmp_path}/shards +--out {tmp_path}/run", plan.stdout)
    assert f"--faithful-only {tmp_path}/simulator_check.json" in plan.stdout
    assert "--preset small" in plan.stdout and "--max-steps 7" in plan.stdout
    no_sim = subprocess.run(
        ["make", "-n", "-C", str(REPO), "simulate", f"VENV={venv}", f"WORK={tmp_path}"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert "SIM_CLIPS=0: no simulated pairs" in no_sim.stdout and "datagen calibrate" not in no_sim.stdout


def make_plan(*args) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["make", "-n", "-C", str(REPO), f"VENV={Path(sys.prefix)}", *args], capture_output=True, text=True, timeout=60
    )


def dry_run(*args) -> str:
    plan = make_plan(*args)
    assert plan.returncode == 0, plan.stderr
    return plan.stdout


def refused(*args) -> str:
    """make's own refusal, before any recipe runs: its message (stderr)."""
    plan = make_plan(*args)
    assert plan.returncode == 2, plan.stdout[-2000:]
    return plan.stderr


def test_make_help_lists_every_variable_a_user_can_set():
    helped = subprocess.run(["make", "-s", "-C", str(REPO), "help"], capture_output=True, text=True, timeout=60).stdout
    settable = re.findall(r"^([A-Z_]+) \?=", (REPO / "Makefile").read_text(), re.M)
    assert settable and [v for v in settable if not re.search(rf"\b{v}=", helped)] == []


def test_make_train_on_a_started_run_names_every_variable_it_ignores(tmp_path):
    (tmp_path / "run" / "checkpoints").mkdir(parents=True)
    (tmp_path / "run" / "checkpoints" / "latest").write_text("step-00000010.pt")
    plan = dry_run("train", f"RUN={tmp_path / 'run'}", "MINUTES=5")
    assert "PRESET, CONFIG, STEPS and MINUTES apply to a new RUN" in plan and "--max-minutes" not in plan


@pytest.mark.parametrize(
    "model", ["trainer/shipped_model", "trainer/shipped_model/", "trainer/shipped_model/refiner.pt"]
)
def test_make_heldout_eval_finds_the_shipped_baselines_however_the_model_is_named(model):
    # the folder once looked for trainer/baselines.pt, and without baselines eval refuses data/heldout alone
    assert "--baselines trainer/shipped_model/baselines.pt" in dry_run("heldout-eval", f"MODEL={model}")


def make_run(*args) -> subprocess.CompletedProcess:
    """A real run, for targets that stop (or skip their slow part) in their first lines."""
    return subprocess.run(
        ["make", "-C", str(REPO), f"VENV={Path(sys.prefix)}", *args], capture_output=True, text=True, timeout=120
    )


def test_make_refine_refuses_a_bad_video_or_ckpt_before_mediapipe(tmp_path):
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"not a video")  # unread: each refusal comes before the estimate
    spaced = make_run("refine", f"VIDEO={tmp_path}/my clip.mp4", f"REFINE_DIR={tmp_path}/out")
    assert spaced.returncode == 2 and "make cannot pass a path with spaces" in spaced.stderr, spaced.stderr
    missing = make_run("refine", f"VIDEO={video}", f"CKPT={tmp_path}/no-run", f"REFINE_DIR={tmp_path}/out")
    assert missing.returncode == 2 and f"CKPT={tmp_path}/no-run: no such checkpoint" in missing.stderr
    assert "datagen estimate" not in missing.stdout and not (tmp_path / "out").exists()
    motion = make_run("refine", f"VIDEO={tmp_path}/take.npz", f"REFINE_DIR={tmp_path}/out")  # once: OpenCV's refusal
    assert motion.returncode == 2 and "is motion already, not footage" in motion.stderr, motion.stderr
    assert f"trainer refine  {tmp_path}/take.npz --out {tmp_path}/out/take.bvh" in motion.stderr


def test_make_refine_keeps_the_stream_of_an_unchanged_video(tmp_path):
    video, out = tmp_path / "clip.mp4", tmp_path / "out"
    video.write_bytes(b"not a video")  # the estimate would refuse it: kept, it is not run
    out.mkdir()
    (out / "clip.h5").write_bytes(b"stream")
    os.utime(video, (video.stat().st_atime, video.stat().st_mtime - 10))  # the stream is the newer
    (out / ".clip.video").write_text(f"{video}\n")
    (tmp_path / "bad.pt").write_bytes(b"")  # trainer refine stops at once on it
    args = ("refine", f"VIDEO={video}", f"REFINE_DIR={out}", f"CKPT={tmp_path}/bad.pt")
    kept = make_run(*args)
    assert f"{out}/clip.h5 is newer than {video} and estimated from it: kept" in kept.stdout, kept.stderr
    assert "datagen estimate" not in kept.stdout and "not a readable checkpoint" in kept.stderr
    (out / ".clip.video").write_text("/elsewhere/clip.mp4\n")  # the same name, another video: estimated
    other = make_run(*args)
    assert "datagen estimate --video" in other.stdout and "OpenCV cannot open this video" in other.stderr


@pytest.mark.parametrize(
    "target,variable",
    [("refine", "REFINE_DIR"), ("demo", "DEMO_DIR"), ("corpus", "CORPUS"), ("heldout-eval", "HELDOUT_EVAL"),
     ("all", "WORK"), ("train", "RUN"), ("model", "SHIP_TO")],
)  # fmt: skip
def test_an_empty_output_path_is_refused_naming_it(target, variable):
    # empty, `$(REFINE_DIR)/clip.h5` is /clip.h5: written at the filesystem root
    message = refused(target, "VIDEO=clip.mp4", f"{variable}=")
    assert f"make {target}: {variable} is empty" in message, message


def test_the_readme_make_lines(tmp_path):
    """`make help`, `make demo LIB=...`, `make datagen RUN_ARGS=...`, `make bench` and `make setup` as the README
    shows them (dry runs: their stages are run for real by the demo, the benchmark and CI)."""
    helped = subprocess.run(["make", "-s", "-C", str(REPO), "help"], capture_output=True, text=True, timeout=60).stdout
    for target in (
        "setup",
        "test",
        "demo",
        "assets",
        "refine",
        "heldout-eval",
        "datagen",
        "estimate",
        "calibrate",
        "simulate",
        "train",
        "eval",
        "all",
        "bench",
        "clean",
    ):
        assert re.search(rf"^  make {target} ", helped, re.M), target
    assert "DEMO_STEPS=" in helped and "SIM_CLIPS=" in helped
    with_lib = dry_run("demo", "LIB=/lib/cmu", f"DEMO_DIR={tmp_path}")
    assert f"motions import /lib/cmu --out {tmp_path}/library" in with_lib and "motions generate" not in with_lib
    assert "render run build/work/job.toml --executor ray --address auto" in dry_run(
        "datagen", "RUN_ARGS=--executor ray --address auto"
    )
    assert "benchmarks/run_all.py --out benchmarks/results.json" in dry_run("bench")
    shipped = dry_run("heldout-eval")  # the shipped refiner on the committed held-out set
    assert "trainer eval trainer/shipped_model/refiner.pt --shards data/heldout" in shipped
    assert "trainer refine  build/refine/clip.h5" in dry_run("refine", "VIDEO=clip.mp4")  # no CKPT: the shipped one
    model = dry_run("model")  # the recipe: corpus prefix, a fit per config, their ensemble tuned, held-out eval, ship
    assert "corpus CORPUS_TASKS=100" in model
    members = ("model-transplant", "model-transplant-long", "model-mid", "model-transplant-long-seed2")
    fits = [
        model.index(f"trainer fit --shards build/corpus/shards --out build/model/run-{m} --config") for m in members
    ]
    ensemble = model.index(
        "trainer ensemble "
        + " ".join(f"build/model/run-{m}/checkpoints/best.pt" for m in members)
        + " --out build/model/run/ensemble.pt"
    )
    tune, ship = model.index("trainer tune-detail build/model/run/ensemble.pt"), model.index("trainer ship")
    heading = model.index("trainer tune-heading build/model/run/detail-tuned.pt")
    assert max(fits) < ensemble < tune < heading < model.index("trainer eval build/model/run/tuned.pt") < ship
    assert "trainer ship build/model/run/tuned.pt" in model and "--out trainer/shipped_model" in model
    single = dry_run("model", "MODEL_CONFIGS=configs/model-transplant.toml")  # one config: no ensemble
    assert "trainer ensemble" not in single
    assert "trainer tune-detail build/model/run-model-transplant/checkpoints/best.pt" in single
    setup = dry_run("setup", f"VENV={tmp_path / 'venv'}")
    torch_at, package_at = setup.index("torch==2.13.0"), setup.index("-e '.[all]'")
    assert torch_at < package_at and setup.count("-c constraints.txt") == 2


@pytest.mark.parametrize(
    "script,args,keys",
    [
        ("shard_io.py", ["--clips", "2", "--frames", "30", "--repeats", "1"], {"frames", "clips"}),
        ("refine.py", ["--presets", "tiny", "--seconds", "2", "--stream-frames", "4"], set()),
        ("loader.py", ["--clips", "2", "--frames", "120", "--window", "32"], set()),
        ("yaw_error.py", ["data/heldout"], {"tables"}),  # the committed held-out set
        ("pelvis_error.py", [], {"table", "frames"}),
    ],
)
def test_the_cheap_benchmarks_run_and_print_json(script, args, keys):
    result = subprocess.run(
        [sys.executable, str(REPO / "benchmarks" / script), *args, "--json"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=REPO,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    figures = json.loads(result.stdout)
    assert isinstance(figures, dict) and figures and keys <= set(figures)
    if script == "yaw_error.py":  # every frame in one heading bin
        (table,) = figures["tables"]
        assert sum(b["frames"] for b in table["bins"]) == table["frames"] > 0
    if script == "pelvis_error.py":  # the raw stream's MPJPE is the one trainer eval reports for it
        from datagen.metrics import clip_metrics
        from datagen.shards import read_shard

        errors, frames = [], []
        for path in sorted((REPO / "data" / "heldout").glob("shard-*.h5")):
            _, clips = read_shard(path)
            for c in clips:
                n, t = c.noisy, c.clean
                m = clip_metrics(n.rotations_quat_wxyz, n.root_translation, t.rotations_quat_wxyz, t.root_translation,
                                 c.rest_offsets, 30.0, ("mpjpe_mm",))  # fmt: skip
                errors.append(m["mpjpe_mm"] * c.num_frames)
                frames.append(c.num_frames)
        assert figures["table"]["all"]["raw"]["mpjpe_mm"] == pytest.approx(sum(errors) / sum(frames), rel=1e-6)


def test_make_clean_keeps_the_renders_and_distclean_removes_them(tmp_path):
    # make clean once removed build/ whole, the corpus's hours of renders with it
    build = tmp_path / "build"
    for folder in ("corpus/renders", "heldout/shards", "model/run", "demo"):
        (build / folder).mkdir(parents=True)
    (build / "corpus" / "renders" / "frame.exr").write_text("x")
    (build / "demo.log").write_text("x")

    def make(target: str) -> str:
        command = ["make", "-C", str(tmp_path), "-f", str(REPO / "Makefile"), f"VENV={Path(sys.prefix)}", target]
        result = subprocess.run(command, capture_output=True, text=True, timeout=60)
        assert result.returncode == 0, result.stderr
        return result.stdout

    cleaned = make("clean")
    assert sorted(p.name for p in build.iterdir()) == ["corpus", "heldout"]
    assert (build / "corpus" / "renders" / "frame.exr").is_file() and "kept build/corpus" in cleaned
    assert "kept build/heldout" in make("clean")  # a second clean keeps them again
    make("distclean")
    assert not build.exists()


def test_make_heldout_swaps_the_new_set_in_whole():
    # it removed data/heldout's shards before copying the new ones: an interrupted copy left none
    plan = dry_run("heldout", "CMU=/cmu")
    assert "rm -f data/heldout/shard-" not in plan
    staged = plan.index("cp build/heldout/shards/shard-*.h5 build/heldout/shards/manifest.json data/heldout.new/")
    assert staged < plan.index("mv data/heldout.new data/heldout")


def test_a_make_model_step_is_kept_while_newer_than_its_inputs_and_made_by_the_same_command(tmp_path):
    # make model redid the ensemble, both tunings, the eval and the ship on every rerun after a failure
    (tmp_path / "steps.mk").write_text("step:\n\t$(call model_step,$(OUT),$(IN),$(COMMAND))\n")
    source, out = tmp_path / "in.pt", tmp_path / "out.pt"
    source.write_text("1")

    def step(command: str) -> subprocess.CompletedProcess:
        makefiles = ["-f", str(REPO / "Makefile"), "-f", str(tmp_path / "steps.mk")]
        variables = [f"MODEL_RUN={tmp_path}", f"OUT={out}", f"IN={source}", f"COMMAND={command}"]
        return subprocess.run(["make", "-s", *makefiles, "step", *variables], capture_output=True, text=True)

    assert step(f"cp {source} {out}").returncode == 0 and out.read_text() == "1"
    kept = step(f"cp {source} {out}")
    assert f"{out} kept" in kept.stdout and f"cp {source} {out}" not in kept.stdout
    source.write_text("2")  # a newer input: made again
    later = out.stat().st_mtime + 10
    os.utime(source, (later, later))
    assert step(f"cp {source} {out}").returncode == 0 and out.read_text() == "2"
    assert f"cp -f {source} {out}" in step(f"cp -f {source} {out}").stdout  # another command: made again
    failed = step("false")
    assert failed.returncode != 0
    assert "kept" not in step("false").stdout  # a failed command is not recorded as made
