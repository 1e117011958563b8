"""Render job files: written commented and valid, read back, and every bad field named."""

import re
import subprocess
import sys
from dataclasses import replace

import pytest

from datagen.farm.job import JobError, JobSpec, job_for_preset, job_toml, load_job, parse_job
from datagen.scene.render_preset import PRESETS, RenderPreset


@pytest.mark.parametrize("preset", list(PRESETS))
def test_each_preset_writes_a_commented_file_that_reads_back_identically(preset):
    job = job_for_preset(preset, "out/renders")
    text = job_toml(job)
    assert text.count("\n# ") > 20  # every field has its comment
    assert parse_job(text) == job
    assert job.render.image_sizes == (PRESETS[preset].resolutions or (PRESETS[preset].resolution,))
    assert job.output_root == "out/renders"


def test_corpus_presets_mix_aspect_ratios_and_film_like_footage_while_test_presets_stay_fixed():
    for preset in ("demo", "production"):
        job = job_for_preset(preset)
        ratios = sorted(round(w / h, 3) for w, h in job.render.image_sizes)
        assert ratios == [1.0, 1.333, 1.778], preset
        square = PRESETS[preset].resolution[0] * PRESETS[preset].resolution[1]
        assert all(square <= w * h <= 1.3 * square for w, h in job.render.image_sizes)  # about its pixel budget
        assert job.camera.partly_out > 0 and job.camera.handheld > 0 and job.camera.person_height == (0.3, 0.95)
    assert job_for_preset("demo").render.resolution == ((384, 216), (320, 240), (256, 256))
    for preset in ("tiny", "preview"):
        job = job_for_preset(preset)
        assert len(job.render.image_sizes) == 1 and job.camera.partly_out == 0 and job.camera.handheld == 0
    assert JobSpec().camera.partly_out == 0 and JobSpec().camera.handheld == 0  # the default: one fixed camera
    with pytest.raises(ValueError, match="resolution"):
        RenderPreset("bad", resolutions=((8, 8),))


def test_resolution_takes_one_size_or_a_list_and_writes_either_back():
    one = parse_job("[render]\nresolution = [320, 240]\n")
    assert one.render.resolution == (320, 240) and one.render.image_sizes == ((320, 240),)
    many = parse_job("[render]\nresolution = [[384, 216], [320, 240], [256, 256]]\n")
    assert many.render.image_sizes == ((384, 216), (320, 240), (256, 256))
    assert "resolution = [[384, 216], [320, 240], [256, 256]]" in job_toml(many)
    assert parse_job(job_toml(many)) == many and parse_job(job_toml(one)) == one
    assert parse_job("[render]\nresolution = [[256, 256]]\n") == parse_job("[render]\nresolution = [256, 256]\n")


def test_a_job_file_from_before_the_camera_fields_still_loads():
    old = "[camera]\ndistance_m = [3.0, 8.0]\nheight_m = [0.5, 2.2]\nfocal_length_mm = [24.0, 85.0]\n"
    job = parse_job(old + '[render]\npreset = "tiny"\nresolution = [128, 128]\n')
    assert job.camera.distance_m == (3.0, 8.0) and job.render.image_sizes == ((128, 128),)
    assert job.camera.partly_out == 0 and job.camera.handheld == 0  # one fixed camera, the whole body


def test_empty_file_gives_the_defaults_and_resolved_is_plain_data():
    job = parse_job("")
    assert job == JobSpec()
    resolved = job.resolved()
    assert resolved["render"]["samples"] == 4 and resolved["motion"]["library"] == "procedural"


BAD = {
    "samples": ("[render]\nsamples = 0\n", "job.toml: [render] samples = 0: allowed 1 to 4096"),
    "typo": ("[render]\nsampels = 4\n", "job.toml: unknown field [render] sampels; allowed: preset, engine"),
    "top_typo": ("sed = 4\n", "job.toml: unknown field sed; allowed: name, seed"),
    "range_order": ("[camera]\ndistance_m = [9, 3]\n", "[camera] distance_m = [9.0, 3.0]: allowed [low, high]"),
    "type": ('seed = "x"\n', "job.toml: seed = 'x': allowed a whole number"),
    "executor": ('[executor]\nkind = "slurm"\n', "[executor] kind = 'slurm': allowed local, ray"),
    "engine": ('[render]\nengine = "OCTANE"\n', "[render] engine = 'OCTANE': allowed CYCLES, BLENDER_EEVEE"),
    "pass": (
        '[render]\npasses = ["combined", "albedo"]\n',
        "[render] passes = ['combined', 'albedo']: allowed a list from",
    ),
    "object_index": ('[render]\nengine = "BLENDER_EEVEE"\n', "object_index only with engine CYCLES"),
    "resolution": (
        "[render]\nresolution = [8, 128]\n",
        "[render] resolution = [8, 128]: allowed [width, height], 16 to 8192",
    ),
    "resolution_list": (
        "[render]\nresolution = [[384, 216], [8, 8]]\n",
        "[render] resolution = [[384, 216], [8, 8]]: allowed [width, height], 16 to 8192 each, or a list",
    ),
    "resolution_shape": (
        "[render]\nresolution = [[384, 216, 3]]\n",
        "[render] resolution = [[384, 216, 3]]: allowed [width, height], 16 to 8192 each, or a list",
    ),
    "resolution_repeat": (
        "[render]\nresolution = [[256, 256], [256, 256]]\n",
        "[render] resolution = [[256, 256], [256, 256]]: allowed [width, height], 16 to 8192 each, or a list of "
        "different such sizes",
    ),
    "person_height": (
        "[camera]\nperson_height = [0.3, 1.2]\n",
        "[camera] person_height = [0.3, 1.2]: allowed [low, high] fractions of the frame height",
    ),
    "partly_out": ("[camera]\npartly_out = 1.5\n", "[camera] partly_out = 1.5: allowed 0 to 1 (a probability)"),
    "handheld": ("[camera]\nhandheld = -0.1\n", "[camera] handheld = -0.1: allowed 0 to 1 (a probability)"),
    "handheld_deg": ("[camera]\nhandheld_deg = 20\n", "[camera] handheld_deg = 20.0: allowed 0 to 10 degrees"),
    "library": (
        '[motion]\nlibrary = "/nonexistent/lib"\n',
        "[motion] library = '/nonexistent/lib': allowed \"procedural\" or a motion library",
    ),
    "not_toml": ("[render\n", "job.toml: not valid TOML"),
    "timeout": ("[executor]\ntask_timeout_s = 0\n", "[executor] task_timeout_s = 0.0: allowed 1 to 604800 seconds"),
}


@pytest.mark.parametrize("case", BAD, ids=list(BAD))
def test_invalid_fields_fail_with_name_value_and_allowed_values(case):
    text, message = BAD[case]
    with pytest.raises(JobError) as err:
        parse_job(text, "job.toml")
    assert message in str(err.value)


@pytest.mark.parametrize(
    "text", ['"two\\nlines"', '"tab\\there"', '"del\\u007fhere"', '"quote \\" and \\\\"', '"naïve ünïcode"']
)
def test_a_string_with_escapes_is_written_back_to_the_same_job(text):
    job = parse_job(f"output_root = {text}\n", "job.toml")
    assert parse_job(job_toml(job)) == job


@pytest.mark.parametrize("name", ["", ".", "..", "a/b", "a\\\\b", "two\\nlines"])
def test_a_job_name_that_is_not_a_folder_name_is_refused(name):
    with pytest.raises(JobError, match=r"job.toml: name = .*allowed a folder name"):
        parse_job(f'name = "{name}"\n', "job.toml")


def test_render_init_and_check_commands(tmp_path):
    job_file = tmp_path / "jobs" / "tiny.toml"
    run = lambda *a: subprocess.run(
        [sys.executable, "-m", "datagen", "render", *a], capture_output=True, text=True, timeout=120
    )
    result = run("init", "--preset", "demo", "--out", str(tmp_path / "renders"), str(job_file))
    assert result.returncode == 0, result.stderr
    job = load_job(job_file)
    assert job.render.preset == "demo" and job.output_root == str(tmp_path / "renders")
    again = run("init", str(job_file))
    assert again.returncode == 2 and "exists; pass --force" in again.stderr
    assert run("check", str(job_file)).returncode == 0
    job_file.write_text(job_file.read_text().replace("samples = 16", "samples = -1"))
    bad = run("check", str(job_file))
    assert bad.returncode == 2 and f"{job_file}: [render] samples = -1: allowed 1 to 4096" in bad.stderr
    with pytest.raises(JobError, match="cannot read the job file"):
        load_job(tmp_path / "missing.toml")
    # A held-out job: its own name (clip ids), bodies and procedural performers.
    heldout = tmp_path / "heldout.toml"
    assert (
        run("init", "--name", "heldout", "--first-subject", "900", "--motion-seed", "9", str(heldout)).returncode == 0
    )
    job = load_job(heldout)
    assert (job.name, job.subjects.first_id, job.motion.procedural_seed, job.motion.library) == (
        "heldout",
        900,
        9,
        "procedural",
    )
    missing = run("init", "--library", str(tmp_path / "nolib"), str(tmp_path / "lib.toml"))
    assert missing.returncode == 2 and "nolib" in missing.stderr and not (tmp_path / "lib.toml").exists()


def test_motion_order_environments_and_estimate_tables_are_checked():
    from datagen.farm.job import JobError, parse_job

    job = parse_job(
        '[motion]\norder = "balanced"\n[lighting]\nenvironments = ["hdri:00", "photo:city"]\n'
        '[estimate]\nvariants = 8\nvariant_kinds = ["flip", "h264"]\nvariant_weights = [1, 3]\nops_per_variant = 2\n'
    )
    assert job.motion.order == "balanced" and job.lighting.environments == ("hdri:00", "photo:city")
    assert (job.estimate.variants, job.estimate.variant_weights) == (8, (1.0, 3.0))
    for text, where in (
        ('[motion]\norder = "random"', "[motion] order = 'random': allowed sorted, balanced"),
        ('[lighting]\nenvironments = ["a", "a"]', "[lighting] environments"),
        ("[estimate]\nvariants = 0", "[estimate] variants = 0: allowed 1 to 64"),
        (
            '[estimate]\nvariant_kinds = ["blur"]',
            "[estimate] variant_kinds = ['blur']: allowed a list of different kinds",
        ),
        (
            "[estimate]\nvariant_weights = [1.0]",
            "[estimate] variant_weights = [1.0]: allowed empty (equal weights) or 11",
        ),
        ('[estimate]\nvariant_kinds = ["flip"]\nops_per_variant = 2', "[estimate] ops_per_variant = 2: allowed 1 to 1"),
    ):
        with pytest.raises(JobError, match=re.escape(where)):
            parse_job(text, "j.toml")


def test_a_job_draws_only_from_its_environments(tmp_path):
    from datagen.farm.job import JobSpec, LightingSettings
    from datagen.farm.sources import job_hdri_bank
    from datagen.scene.hdri import build_bank

    build_bank(tmp_path / "bank", count=4, width=32)
    every = job_hdri_bank(JobSpec(lighting=LightingSettings(hdri_bank=str(tmp_path / "bank"))))
    chosen = (every[1].id, every[3].id)
    some = job_hdri_bank(JobSpec(lighting=LightingSettings(hdri_bank=str(tmp_path / "bank"), environments=chosen)))
    assert tuple(e.id for e in some) == chosen
    with pytest.raises(ValueError, match=r"'hdri:99' is not in the bank at .*; its environments: "):
        job_hdri_bank(JobSpec(lighting=LightingSettings(hdri_bank=str(tmp_path / "bank"), environments=("hdri:99",))))


def test_a_task_rendered_before_a_job_field_existed_matches_the_fields_default(tmp_path):
    """Upgrading keeps a job's finished renders: a field its tasks' records lack had its default."""
    import json

    from datagen.farm.executor import check_done_tasks_match
    from datagen.farm.tasks import RenderTask, task_folder

    job = replace(job_for_preset("tiny", str(tmp_path)), name="j")
    task = RenderTask("j-000000", 0, 1, "c", "idle", "p", "s", 0, 4, 0)
    folder = task_folder(job, task)
    folder.mkdir(parents=True)
    (folder / "done.json").write_text("{}")
    old = job.resolved()
    del old["motion"]["order"], old["render"]["denoise_quality"], old["lighting"]["environments"]
    (folder / "task.json").write_text(json.dumps({"job": old}))
    check_done_tasks_match(job, [task])  # the defaults: the same job
    balanced = replace(job, motion=replace(job.motion, order="balanced"))
    with pytest.raises(ValueError, match=r"\[motion\] order differs: 'sorted' then, 'balanced' now"):
        check_done_tasks_match(balanced, [task])


@pytest.mark.parametrize(
    "text, message",
    [
        ("seed = -1\n", "job.toml: seed = -1: allowed 0 or more (line 1)"),
        ("[motion]\nprocedural_seed = -2\n", "job.toml: [motion] procedural_seed = -2: allowed 0 or more (line 2)"),
        ('output_root = ""\n', "job.toml: output_root = '': allowed a folder path, not empty (line 1)"),
        ('[lighting]\nhdri_bank = ""\n', "job.toml: [lighting] hdri_bank = '': allowed a folder path, not empty"),
        ("[rendr]\nsamples = 4\n", "job.toml: unknown table [rendr]; allowed: name, seed"),
        ('[camera]\ndistance_m = [1.0, "far"]\n', "[camera] distance_m[1] = 'far': allowed a number (line 2)"),
        ('[lighting]\nenvironments = "hdri:00"\n', "[lighting] environments = 'hdri:00': allowed a list of hdri ids"),
        ("render = 5\n", "job.toml: render = 5: allowed a table [render] (line 1)"),
        ("[render.extra]\nx = 1\n", "unknown field [render] extra; allowed: preset"),
    ],
)
def test_more_invalid_fields_are_named_with_their_line(text, message):
    """Negative seeds used to pass `render check` and fail later as numpy's bare `expected
    non-negative integer`; an empty output root rendered into the working folder."""
    with pytest.raises(JobError) as err:
        parse_job(text, "job.toml")
    assert message in str(err.value)


def test_an_error_names_the_line_of_the_field_in_a_full_job_file():
    text = job_toml(job_for_preset("demo"))
    lines = text.splitlines()
    bad = next(i for i, line in enumerate(lines) if line.startswith("samples = "))
    lines[bad] = "samples = 0"
    with pytest.raises(JobError) as err:
        parse_job("\n".join(lines) + "\n", "jobs/demo.toml")
    assert str(err.value).endswith(f"[render] samples = 0: allowed 1 to 4096 (line {bad + 1})")
    with pytest.raises(JobError, match=r"\[render\] samples = 0: allowed 1 to 4096 \(line 2\)$"):  # a dotted key
        parse_job('name = "x"\nrender.samples = 0\n', "j.toml")


def test_a_missing_library_says_why_and_how_to_make_one(tmp_path):
    with pytest.raises(JobError) as err:
        parse_job(f'[motion]\nlibrary = "{tmp_path / "nolib"}"\n', "job.toml")
    assert f"{tmp_path / 'nolib'} is not a folder" in str(err.value) and "datagen motions import" in str(err.value)
    assert str(err.value).endswith("(line 2)")
    with pytest.raises(JobError, match=f"{re.escape(str(tmp_path))} holds no library.json"):
        parse_job(f'[motion]\nlibrary = "{tmp_path}"\n', "job.toml")
