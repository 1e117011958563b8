"""Property-based checks of the entry points that read user files: the job-file parser, the
BVH reader and the refine input loader. Whatever they are given, they return a valid result
or raise the project's own error naming the file; never a traceback from inside a library."""

from __future__ import annotations

import json
import math
import pickle
import tomllib
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from datagen.farm.job import EXECUTORS, RENDER_PASSES, JobError, JobSpec, job_for_preset, job_toml, parse_job
from datagen.motion.bvh import ALLOWED_CHANNELS, BvhError, BvhMotion, parse_bvh
from datagen.scene.render_preset import ENGINES, PRESETS
from datagen.skeleton import JOINT_NAMES, NUM_JOINTS
from tests.fixtures.bvh import bvh_text_for_skeleton, walk_clip

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
VALID_SPEC = job_for_preset("tiny", "build/renders")
VALID_JOB = job_toml(VALID_SPEC)
_rotations, _root, _offsets = walk_clip(6)
VALID_BVH = bvh_text_for_skeleton(_rotations, _root, _offsets, 30.0, {n: n for n in JOINT_NAMES})[0]

toml_scalars = st.one_of(
    st.integers(-(10**12), 10**12),
    st.floats(allow_nan=True),
    st.booleans(),
    st.text(max_size=12),
    st.lists(st.integers(-5, 5000), max_size=4),
    st.lists(st.floats(-1e6, 1e6), max_size=3),
)


def _values_like(default) -> st.SearchStrategy:
    """Values of a field's own kind, in and around its allowed range, so the success path is taken too."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, int):
        return st.integers(-2, 5000)
    if isinstance(default, float):
        return st.one_of(st.integers(-2, 300), st.floats(-2.0, 2e6), st.just(float("nan")))
    if isinstance(default, str):
        return st.one_of(st.text(max_size=12), st.sampled_from([*PRESETS, *ENGINES, *EXECUTORS, "procedural"]))
    if not default:  # an empty list by default: hdri ids ([lighting] environments) or weights
        return st.one_of(st.lists(st.text(max_size=8), max_size=3), st.lists(st.floats(-1.0, 5.0), max_size=11))
    if isinstance(default[0], str):
        return st.lists(st.sampled_from(RENDER_PASSES), min_size=1, max_size=5, unique=True)
    if isinstance(default[0], int):
        return st.lists(st.integers(8, 600), min_size=2, max_size=2)
    return st.lists(st.floats(-1.0, 120.0), min_size=2, max_size=2).map(sorted)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if v != v else ("inf" if v == float("inf") else "-inf" if v == float("-inf") else repr(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return str(v)


def _lines(text: str) -> list[str]:
    return text.splitlines(keepends=True)


def _same(parsed, written) -> bool:
    """Whether a parsed field holds what the TOML said (ints read into float fields, lists into tuples)."""
    if isinstance(parsed, tuple):
        return isinstance(written, list) and len(parsed) == len(written) and all(map(_same, parsed, written))
    if isinstance(parsed, float):
        return type(written) in (int, float) and (parsed == written or math.isnan(parsed) and math.isnan(written))
    return type(parsed) is type(written) and parsed == written


def _assert_parsed_job(job: JobSpec, text: str) -> None:
    """A job that parsed: each field the file sets holds its value, every other field its default,
    every field is in its documented range, and ``job_toml`` writes it back to the same job."""
    data = tomllib.loads(text)
    defaults = json.loads(json.dumps(JobSpec().resolved()))  # tuples as lists, as TOML writes them
    resolved = job.resolved()
    for key, default in defaults.items():
        if isinstance(default, dict):
            for name, value in default.items():
                want = data.get(key, {}).get(name, value)
                assert _same(resolved[key][name], want), (key, name, resolved[key][name], want)
        else:
            want = data.get(key, default)
            assert _same(resolved[key], want), (key, resolved[key], want)
    m, s, c, light, r, e = job.motion, job.subjects, job.camera, job.lighting, job.render, job.executor
    assert 1 <= m.clips <= 1_000_000 and 1 <= m.clip_frames <= 100_000 and 1.0 <= m.fps <= 240.0
    assert m.library == "procedural"  # no string drawn here names a motion library folder
    assert 1 <= s.count <= 1_000_000 and s.first_id >= 0
    assert 0.5 <= c.distance_m[0] <= c.distance_m[1] <= 100.0 and 0.0 <= c.height_m[0] <= c.height_m[1] <= 20.0
    assert 5.0 <= c.focal_length_mm[0] <= c.focal_length_mm[1] <= 600.0 and 1.0 <= c.sensor_width_mm <= 100.0
    assert 0.01 <= light.intensity[0] <= light.intensity[1] <= 100.0
    assert r.preset in PRESETS and r.engine in ENGINES and 1 <= r.samples <= 4096
    assert r.image_sizes and all(16 <= v <= 8192 for size in r.image_sizes for v in size)
    assert "combined" in r.passes and set(r.passes) <= set(RENDER_PASSES)
    assert "object_index" not in r.passes or r.engine == "CYCLES"
    assert e.kind in EXECUTORS and 1 <= e.workers <= 4096 and 0 <= e.threads_per_worker <= 1024
    assert 1 <= e.attempts <= 100 and 1.0 <= e.task_timeout_s <= 7 * 86400
    assert parse_job(job_toml(job), "rewritten.toml") == job


def parsed_or_refused(parse, error: type[Exception], name: str, at_start: bool = False):
    """What ``parse()`` returns, or None when it raised the project's ``error`` naming ``name``
    (first, with ``at_start``); any other exception fails the test. Callers check the result."""
    try:
        return parse()
    except error as exc:
        assert str(exc).startswith(name) if at_start else name in str(exc), exc
        return None


@SETTINGS
@given(line=st.integers(0, 200), data=st.data())
def test_any_field_value_in_a_job_file_parses_or_gives_a_job_error_naming_the_file(line, data):
    lines = _lines(VALID_JOB)
    assignments = [i for i, text in enumerate(lines) if " = " in text and not text.startswith("#")]
    i = assignments[line % len(assignments)]
    key = lines[i].split(" = ")[0]
    table = next((t[1:-2] for t in reversed(lines[:i]) if t.startswith("[")), None)
    default = getattr(getattr(VALID_SPEC, table) if table else VALID_SPEC, key)
    value = data.draw(_values_like(default) if data.draw(st.booleans(), label="own kind") else toml_scalars)
    lines[i] = f"{key} = {_toml_value(value)}\n"
    text = "".join(lines)
    job = parsed_or_refused(lambda: parse_job(text, "job.toml"), JobError, "job.toml", at_start=True)
    if job is not None:
        _assert_parsed_job(job, text)


@SETTINGS
@given(text=st.text(max_size=400))
def test_arbitrary_text_as_a_job_file_parses_or_gives_a_job_error(text):
    job = parsed_or_refused(lambda: parse_job(text, "job.toml"), JobError, "job.toml")
    if job is not None:
        _assert_parsed_job(job, text)


def test_the_job_checks_see_a_changed_field_and_an_out_of_range_one():
    """The success-path checks above are not vacuous: a parsed job they must reject fails them."""
    text = VALID_JOB.replace("\nsamples = 8\n", "\nsamples = 3\n", 1)
    assert text != VALID_JOB
    _assert_parsed_job(parse_job(text), text)
    with pytest.raises(AssertionError):
        _assert_parsed_job(parse_job(VALID_JOB), text)  # the file says 3 samples, the job has 8
    job = parse_job(VALID_JOB)
    bad = replace(job, render=replace(job.render, samples=0))
    with pytest.raises(AssertionError):
        _assert_parsed_job(bad, job_toml(bad))  # the file and the job agree, but 0 samples is out of range


def _mutate(text: str, data) -> str:
    """Cut, duplicate, delete or replace a slice of ``text``: the damage real files arrive with."""
    n = len(text)
    a = data.draw(st.integers(0, n))
    b = data.draw(st.integers(a, min(n, a + 200)))
    kind = data.draw(st.sampled_from(["truncate", "delete", "replace", "duplicate"]))
    if kind == "truncate":
        return text[:a]
    if kind == "delete":
        return text[:a] + text[b:]
    if kind == "duplicate":
        return text[:b] + text[a:b] + text[b:]
    return (
        text[:a]
        + data.draw(st.text(alphabet="0123456789.-+eE naNifINF{}\n\tROOTJOINTEndSiteOFFSETCHANNELS", max_size=40))
        + text[b:]
    )


def _assert_parsed_bvh(motion: BvhMotion, text: str) -> None:
    """A BVH that parsed: the frame count its MOTION section declares, one finite value per channel
    per frame (the numbers of the file's first frame lines), a positive frame time, a hierarchy
    whose parents come before their children, and finite transforms."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    at = next(i for i, line in enumerate(lines) if line.strip().upper() == "MOTION")
    declared = int(lines[at + 1].split(":", 1)[1])
    assert motion.num_frames == declared >= 1
    channels = sum(len(j.channels) for j in motion.joints)
    assert motion.channel_values.shape == (declared, channels)
    rows = [line.split() for line in lines[at + 3 :] if line.strip()][:declared]
    np.testing.assert_array_equal(motion.channel_values, np.array(rows, dtype=np.float64))
    assert np.isfinite(motion.channel_values).all()
    assert math.isfinite(motion.frame_time) and motion.frame_time > 0
    joints = motion.joints
    assert joints and joints[0].parent == -1 and all(0 <= j.parent < k for k, j in enumerate(joints) if k)
    assert len(set(motion.joint_names)) == len(joints)
    assert all(np.isfinite(j.offset).all() and set(j.channels) <= set(ALLOWED_CHANNELS) for j in joints)
    rotations, positions = motion.global_transforms()
    assert rotations.shape == (declared, len(joints), 3, 3) and positions.shape == (declared, len(joints), 3)
    assert np.isfinite(rotations).all() and np.isfinite(positions).all()


VALID_MOTION = parse_bvh(VALID_BVH, "take.bvh")


@SETTINGS
@given(data=st.data())
def test_a_damaged_bvh_parses_or_names_the_file_and_line(data):
    text = _mutate(VALID_BVH, data)
    motion = parsed_or_refused(lambda: parse_bvh(text, "take.bvh"), BvhError, "take.bvh", at_start=True)
    if motion is None:
        return
    _assert_parsed_bvh(motion, text)
    if text == VALID_BVH:  # an empty slice deleted or duplicated: the file is unchanged
        np.testing.assert_array_equal(motion.channel_values, VALID_MOTION.channel_values)
        assert motion.joint_names == VALID_MOTION.joint_names and motion.frame_time == VALID_MOTION.frame_time


@SETTINGS
@given(text=st.text(max_size=300))
def test_arbitrary_text_as_bvh_parses_or_gives_a_bvh_error(text):
    motion = parsed_or_refused(lambda: parse_bvh(text, "take.bvh"), BvhError, "take.bvh", at_start=True)
    if motion is not None:
        _assert_parsed_bvh(motion, text)


def test_the_valid_bvh_passes_the_checks_and_a_wrong_frame_count_fails_them():
    _assert_parsed_bvh(VALID_MOTION, VALID_BVH)
    assert VALID_MOTION.num_frames == 6 and len(VALID_MOTION.joints) == NUM_JOINTS
    extra = VALID_BVH.replace("Frames: 6", "Frames: 5")  # a declared count below the frame lines present
    assert extra != VALID_BVH
    with pytest.raises(AssertionError):
        _assert_parsed_bvh(VALID_MOTION, extra)


# Field names every estimator layout reads, so arbitrary arrays reach the layout code paths.
FIELDS = (
    "poses",
    "trans",
    "mocap_framerate",
    "global_orient",
    "body_pose",
    "transl",
    "pred_cam_t",
    "pred_cam",
    "pose",
    "pred_rotmat",
    "pred_trans",
    "pose_world",
    "trans_world",
    "rotations",
    "root",
)
shapes = st.lists(st.integers(0, 80), min_size=0, max_size=4).map(tuple)
arrays = st.tuples(shapes, st.sampled_from(["float64", "float32", "int64", "bool"]), st.integers(0, 2**31)).map(
    lambda t: (np.random.default_rng(t[2]).normal(size=t[0]) * 2).astype(t[1])
)
special = st.sampled_from([np.nan, np.inf, 0.0, 1e30])


@SETTINGS
@given(
    fields=st.dictionaries(st.sampled_from(FIELDS), arrays, min_size=1, max_size=4),
    poison=st.none() | special,
    container=st.sampled_from(["npz", "pkl", "pkl-tracks"]),
)
@pytest.mark.slow
def test_any_estimator_file_loads_or_gives_an_input_error_naming_the_file(tmp_path_factory, fields, poison, container):
    from trainer.refine.motion_input import InputError, load_input

    if poison is not None:
        first = next(iter(fields))
        if fields[first].size and fields[first].dtype.kind == "f":
            fields[first].flat[0] = poison
    folder = tmp_path_factory.mktemp("prop")
    if container == "npz":
        path = folder / "clip.npz"
        np.savez(path, **fields)
    else:
        path = folder / "clip.pkl"
        path.write_bytes(pickle.dumps(fields if container == "pkl" else {0: fields}))
    clips = parsed_or_refused(lambda: load_input(path), InputError, str(path))
    if clips is not None:
        _assert_loaded_clips(clips, fields)


def _assert_loaded_clips(clips, fields: dict) -> None:
    """Clips an estimator file loaded to: smpl24 unit quaternions, a finite root and body, confidence
    in [0, 1], a frame count one of the file's fields has, an allowed frame rate, distinct ids."""
    from trainer.refine.motion_input import LAYOUTS

    assert clips and len({c.clip_id for c in clips}) == len(clips)
    lengths = {len(a) for a in fields.values() if np.ndim(a) >= 1}
    for clip in clips:
        T = clip.num_frames
        assert T >= 1 and T in lengths, (T, lengths)
        assert clip.rotations_quat_wxyz.shape == (T, NUM_JOINTS, 4) and np.isfinite(clip.rotations_quat_wxyz).all()
        np.testing.assert_allclose(np.linalg.norm(clip.rotations_quat_wxyz, axis=-1), 1.0, atol=1e-6)
        assert clip.root_translation.shape == (T, 3) and np.isfinite(clip.root_translation).all()
        assert clip.confidence.shape == (T, NUM_JOINTS) and ((clip.confidence >= 0) & (clip.confidence <= 1)).all()
        assert clip.offsets.shape == (NUM_JOINTS, 3) and np.isfinite(clip.offsets).all()
        assert math.isfinite(clip.fps) and 0 < clip.fps <= 1000
        assert clip.layout in LAYOUTS[1:]


def _layout_fields(layout: str, frames: int, seed: int, rate: float) -> dict:
    """Fields of one estimator layout with the shapes it documents and random content: axis-angle
    of a few radians, random rotation matrices, translations of a few metres."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    aa = lambda joints: rng.normal(size=(frames, 3 * joints)) * 1.5
    rotmats = lambda joints: (
        Rotation.random(frames * joints, random_state=seed).as_matrix().reshape(frames, joints, 3, 3)
    )
    trans = lambda: rng.normal(size=(frames, 3)) * 2
    if layout == "amass":
        return {"poses": aa(int(rng.choice([24, 52, 55]))), "trans": trans(), "mocap_framerate": np.array(rate)}
    if layout == "hmr2":
        return {"global_orient": rotmats(1), "body_pose": rotmats(int(rng.choice([21, 23]))), "pred_cam_t": trans()}
    if layout == "vibe":
        return {"pose": aa(24), "pred_cam": np.abs(rng.normal(size=(frames, 3)))}
    if layout == "wham":
        return {"pose": aa(24), "trans": trans(), "pose_world": aa(24), "trans_world": trans()}
    return {"pred_rotmat": rotmats(24), "pred_trans": trans()}


@SETTINGS
@given(
    layout=st.sampled_from(["amass", "hmr2", "vibe", "wham", "tram"]),
    frames=st.integers(1, 40),
    seed=st.integers(0, 2**31),
    rate=st.sampled_from([0.0, -30.0, 24.0, 30.0, 120.0, 1e5]),
    damage=st.sampled_from([None, "poison", "length", "drop"]),
    poison=special,
    container=st.sampled_from(["npz", "pkl", "pkl-tracks"]),
)
def test_an_estimator_file_of_each_layout_loads_to_valid_clips_or_names_the_file(
    tmp_path_factory, layout, frames, seed, rate, damage, poison, container
):
    """Files shaped like each layout (so loading mostly succeeds), some with one field poisoned,
    one a frame longer than the others, or one field missing."""
    from trainer.refine.motion_input import InputError, load_input

    fields = _layout_fields(layout, frames, seed, rate)
    name = sorted(k for k in fields if k != "mocap_framerate")[seed % (len(fields) - (layout == "amass"))]
    if damage == "poison":
        fields[name].flat[seed % fields[name].size] = poison
    elif damage == "length":
        fields[name] = np.concatenate([fields[name], fields[name][-1:]])
    elif damage == "drop":
        del fields[name]
    folder = tmp_path_factory.mktemp("layout")
    path = folder / ("clip.npz" if container == "npz" else "clip.pkl")
    if container == "npz":
        np.savez(path, **fields)
    else:
        path.write_bytes(pickle.dumps(fields if container == "pkl" else {"track": fields}))
    clips = parsed_or_refused(lambda: load_input(path), InputError, str(path))
    if clips is None:
        return
    _assert_loaded_clips(clips, fields)
    assert {c.layout for c in clips} == {layout}
    if layout == "amass":
        assert clips[0].fps == rate


@SETTINGS
@given(blob=st.binary(max_size=300), suffix=st.sampled_from([".npz", ".pkl", ".h5", ".bvh", ".npy"]))
def test_arbitrary_bytes_under_any_suffix_give_an_input_error(tmp_path_factory, blob, suffix):
    from trainer.refine.motion_input import InputError, load_input

    path = tmp_path_factory.mktemp("blob") / f"clip{suffix}"
    path.write_bytes(blob)
    with pytest.raises(InputError) as err:
        load_input(path)
    assert str(path) in str(err.value)


@pytest.mark.slow
@pytest.mark.reliability
def test_the_bad_input_survey_finds_no_unclear_error_and_no_silent_garbage():
    """benchmarks/bad_inputs.py, small: damaged copies of a valid file for every entry point that
    reads user files (the README's table is its full run)."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[2] / "benchmarks" / "bad_inputs.py"
    result = subprocess.run(
        [sys.executable, str(script), "--count", "30", "--seed", "7", "--json"],
        capture_output=True,
        text=True,
        timeout=600,
    )
    figures = json.loads(result.stdout)
    problems = {name: r["examples"] for name, r in figures["entry_points"].items() if r["unclear"] or r["garbage"]}
    assert result.returncode == 0 and not problems, problems
    assert len(figures["entry_points"]) == 13
    for name, r in figures["entry_points"].items():
        assert r["tried"] == 30 and r["clear"] + r["loaded"] == 30 and r["clear"] >= 10, (name, r)
