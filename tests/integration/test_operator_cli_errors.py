"""What a render-farm operator is told when an option or a job is wrong: the option or field by
name, its value and what is allowed, before any work starts (`datagen render`, `datagen motions
generate`, `datagen estimate`, `datagen shards report`, run in process through `datagen.cli.main`)."""

import json
from dataclasses import replace

import pytest

from datagen.cli import main
from datagen.farm.job import job_for_preset, job_toml, load_job


def datagen(capsys, *argv):
    """(exit code, stdout, stderr) of ``datagen ARGV``."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "option, value, field",
    [
        ("--clips", "0", "[motion] clips = 0: allowed 1 to 1000000"),
        ("--frames", "0", "[motion] clip_frames = 0: allowed 1 to 100000"),
        ("--samples", "0", "[render] samples = 0: allowed 1 to 4096"),
        ("--subjects", "0", "[subjects] count = 0: allowed 1 to 1000000"),
        ("--name", "", "name = '': allowed a folder name"),
        ("--motion-seed", "-1", "[motion] procedural_seed = -1: allowed 0 or more"),
        ("--out", "", "output_root = '': allowed a folder path"),
    ],
)
def test_render_init_refuses_a_zero_or_empty_option_instead_of_taking_the_presets(
    capsys, tmp_path, option, value, field
):
    """0 and "" used to be replaced by the preset's value without a word (`args.clips or ...`)."""
    job = tmp_path / "job.toml"
    code, _, err = datagen(capsys, "render", "init", option, value, job)
    assert code == 2 and f"{option}: {field}" in err and f"{job} not written" in err, err
    assert not job.exists()


def test_render_init_into_a_folder_says_so(capsys, tmp_path):
    code, _, err = datagen(capsys, "render", "init", "--force", tmp_path)
    assert code == 2 and f"{tmp_path}: is a folder; give the job file to write" in err


def test_render_check_json_reports_a_valid_and_an_invalid_job(capsys, tmp_path):
    job = tmp_path / "job.toml"
    assert datagen(capsys, "render", "init", job)[0] == 0
    code, out, _ = datagen(capsys, "render", "check", "--json", job)
    report = json.loads(out)
    assert code == 0 and report["valid"] and report["job"]["render"]["preset"] == "tiny"
    job.write_text(job.read_text().replace("[render]\n", "[render]\nsampels = 4\n"))
    code, out, _ = datagen(capsys, "render", "check", "--json", job)
    report = json.loads(out)
    assert code == 2 and not report["valid"] and "unknown field [render] sampels" in report["error"]


def test_render_status_refuses_a_job_edited_after_its_tasks_were_rendered(capsys, tmp_path):
    """`render run` refuses to mix two jobs' outputs; status used to count those tasks as done."""
    path = tmp_path / "job.toml"
    job = replace(job_for_preset("tiny", str(tmp_path / "renders")), name="j")
    path.write_text(job_toml(job))
    folder = tmp_path / "renders" / "j" / "j-000000"
    folder.mkdir(parents=True)
    resolved = load_job(path).resolved()
    (folder / "task.json").write_text(json.dumps({"job": resolved, "timings": {"total_s": 1.0}}))
    (folder / "done.json").write_text("{}")
    code, out, _ = datagen(capsys, "render", "status", "--json", path)
    assert code == 0 and json.loads(out)["done"] == 1
    path.write_text(job_toml(replace(job, render=replace(job.render, samples=job.render.samples + 1))))
    code, _, err = datagen(capsys, "render", "status", path)
    assert code == 2 and "rendered from a different job ([render] samples differs" in err, err


def test_motions_generate_names_a_bad_fps_or_seed(capsys, tmp_path):
    code, _, err = datagen(capsys, "motions", "generate", "--out", tmp_path / "lib", "--count", "2", "--fps", "0")
    assert code == 2 and "--fps 0.0: expected a positive number" in err, err
    code, _, err = datagen(capsys, "motions", "generate", "--out", tmp_path / "lib", "--count", "2", "--seed", "-1")
    assert code == 2 and "--seed -1: expected 0 or more" in err, err


def test_motions_generate_counts_only_new_clips_and_never_replaces_one(capsys, tmp_path):
    lib = tmp_path / "lib"
    args = ("motions", "generate", "--out", lib, "--count", "2", "--seed", "3", "--json")
    first = json.loads(datagen(capsys, *args)[1])
    assert (first["generated"], first["already_present"]) == (2, 0) and first["frames"] > 0
    again = json.loads(datagen(capsys, *args)[1])
    assert (again["generated"], again["already_present"], again["frames"]) == (0, 2, 0)  # was: the 2 clips' frames
    before = (lib / "library.json").read_text()
    code, _, err = datagen(capsys, *args, "--fps", "60")
    assert code == 2 and "already holds proc-3-00000" in err and "at 30 fps" in err, err
    assert (lib / "library.json").read_text() == before  # the 30 fps clips are kept


def test_estimate_names_its_own_options(capsys, tmp_path):
    root = tmp_path / "renders"
    root.mkdir()
    code, _, err = datagen(capsys, "estimate", root, "--out", tmp_path / "shards", "--workers", "-1")
    assert code == 2 and "--workers -1: allowed 0 (this process) to 1024" in err and "--estimate-workers" not in err
    code, _, err = datagen(capsys, "estimate", root, "--out", tmp_path / "shards", "--ops-per-variant", "0")
    assert code == 2 and "--ops-per-variant 0: allowed 1 or more" in err, err


def test_estimate_video_refuses_an_unwritable_out_before_decoding(capsys, tmp_path):
    """The stream file's place was made only after the whole video was decoded and estimated."""
    video = tmp_path / "clip.mp4"
    video.write_bytes(b"not a video")  # never opened: the --out refusals come first
    (tmp_path / "notes.txt").write_text("")
    code, _, err = datagen(capsys, "estimate", "--video", video, "--out", tmp_path / "notes.txt" / "clip.h5")
    assert code == 2 and f"notes.txt is a file, so {tmp_path}/notes.txt/clip.h5 cannot be written" in err, err
    (tmp_path / "taken.h5").mkdir()
    code, _, err = datagen(capsys, "estimate", "--video", video, "--out", tmp_path / "taken.h5")
    assert code == 2 and "taken.h5: is a folder; give the stream file to write" in err, err
    out = tmp_path / "new" / "deeper" / "clip.h5"
    code, _, err = datagen(capsys, "estimate", "--video", video, "--out", out)
    assert code == 2 and "OpenCV cannot open this video" in err and out.parent.is_dir()


def test_shards_report_checks_its_options_and_makes_the_out_folder(capsys, tmp_path):
    shard = tmp_path / "example.h5"
    assert datagen(capsys, "shards", "example", shard, "--clips", "1", "--frames", "16")[0] == 0
    code, _, err = datagen(capsys, "shards", "report", shard, "--tolerance", "-1")
    assert code == 2 and "--tolerance -1.0: expected a fraction >= 0" in err, err
    out = tmp_path / "reports" / "new" / "report.json"
    code, _, err = datagen(capsys, "shards", "report", shard, "--out", out)
    assert code == 0, err
    assert json.loads(out.read_text())["posed_on"]
    code, _, err = datagen(capsys, "shards", "report", shard, "--out", tmp_path)
    assert code == 2 and "is a folder; give the report file to write" in err
