"""Property-based checks of the entry points that read user files: the job-file parser, the
BVH reader and the refine input loader. Whatever they are given, they return a valid result
or raise the project's own error naming the file; never a traceback from inside a library."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from tests.fixtures.bvh import bvh_text_for_skeleton, walk_clip
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from datagen.farm.job import JobError, job_for_preset, job_toml, parse_job
from datagen.motion.bvh import BvhError, parse_bvh
from datagen.skeleton import JOINT_NAMES

SETTINGS = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
VALID_JOB = job_toml(job_for_preset("tiny", "build/renders"))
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


@SETTINGS
@given(line=st.integers(0, 200), value=toml_scalars)
def test_any_field_value_in_a_job_file_parses_or_gives_a_job_error_naming_the_file(line, value):
    lines = _lines(VALID_JOB)
    assignments = [i for i, text in enumerate(lines) if " = " in text and not text.startswith("#")]
    i = assignments[line % len(assignments)]
    key = lines[i].split(" = ")[0]
    lines[i] = f"{key} = {_toml_value(value)}\n"
    try:
        parse_job("".join(lines), "job.toml")
    except JobError as exc:
        assert str(exc).startswith("job.toml")


@SETTINGS
@given(text=st.text(max_size=400))
def test_arbitrary_text_as_a_job_file_gives_a_job_error(text):
    try:
        parse_job(text, "job.toml")
    except JobError as exc:
        assert "job.toml" in str(exc)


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


@SETTINGS
@given(data=st.data())
def test_a_damaged_bvh_parses_or_names_the_file_and_line(data):
    text = _mutate(VALID_BVH, data)
    try:
        motion = parse_bvh(text, "take.bvh")
    except BvhError as exc:
        assert str(exc).startswith("take.bvh")
        return
    assert np.isfinite(motion.channel_values).all() and motion.frame_time > 0 and motion.joints


@SETTINGS
@given(text=st.text(max_size=300))
def test_arbitrary_text_as_bvh_gives_a_bvh_error(text):
    try:
        parse_bvh(text, "take.bvh")
    except BvhError as exc:
        assert str(exc).startswith("take.bvh")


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
    try:
        clips = load_input(path)
    except InputError as exc:
        assert str(path) in str(exc)
        return
    for clip in clips:
        assert np.isfinite(clip.rotations_quat_wxyz).all() and np.isfinite(clip.root_translation).all()
        assert clip.num_frames >= 1 and clip.fps > 0


@SETTINGS
@given(blob=st.binary(max_size=300), suffix=st.sampled_from([".npz", ".pkl", ".h5", ".bvh", ".npy"]))
def test_arbitrary_bytes_under_any_suffix_give_an_input_error(tmp_path_factory, blob, suffix):
    from trainer.refine.motion_input import InputError, load_input

    path = tmp_path_factory.mktemp("blob") / f"clip{suffix}"
    path.write_bytes(blob)
    with pytest.raises(InputError) as err:
        load_input(path)
    assert str(path) in str(err.value)


@pytest.mark.reliability
def test_the_bad_input_survey_finds_no_unclear_error_and_no_silent_garbage():
    """benchmarks/bad_inputs.py, small: damaged copies of a valid file for every entry point that
    reads user files (the README's table is its full run)."""
    import json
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
