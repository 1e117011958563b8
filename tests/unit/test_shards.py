import dataclasses
import json
import shutil
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest

from datagen.shards import (
    SCHEMA_VERSION,
    ShardError,
    ShardReader,
    ShardWriter,
    find_shard_files,
    read_shard,
    validate_shard,
    write_shard,
)
from datagen.shards.attributes import read_attrs
from datagen.shards.writer import temporary_path
from tests.fixtures.shards import full_clip

JOB = {"seed": 7, "clips": 2, "render": {"engine": "CYCLES", "resolution": 256}}


def assert_clips_identical(a, b):
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if dataclasses.is_dataclass(x):
            assert_clips_identical(x, y)
        elif isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and x.shape == y.shape, field.name
            assert x.tobytes() == y.tobytes(), field.name  # bit for bit
        else:
            assert x == y and type(x) is type(y), field.name


@pytest.mark.parametrize("compression", ["lzf", "gzip", "none"])
def test_round_trip_preserves_every_array_and_attribute_bit_for_bit(tmp_path, rng, compression):
    clips = [full_clip(rng, "clip-0000"), full_clip(rng, "clip-0001", 300, "idle", with_optional=False)]
    path = write_shard(tmp_path / "s.h5", clips, fps=30.0, job=JOB, compression=compression)
    header, back = read_shard(path)
    assert header.schema_version == SCHEMA_VERSION and header.kind == "pairs" and header.skeleton == "smpl24"
    assert header.fps == 30.0 and header.job == JOB and header.num_clips == 2
    assert header.generator_version.startswith("mocap-refinery ")
    assert [c.clip_id for c in back] == ["clip-0000", "clip-0001"]  # insertion order kept
    for a, b in zip(clips, back):
        assert_clips_identical(a, b)


def test_stream_shard_round_trips_without_clean(tmp_path, rng):
    clip = full_clip(rng, stream=True)
    path = write_shard(tmp_path / "stream.h5", [clip], fps=25.0, kind="stream")
    header, (back,) = read_shard(path)
    assert header.kind == "stream" and back.clean is None
    assert_clips_identical(clip, back)
    with pytest.raises(ShardError, match="a pairs shard needs the clean motion"):
        write_shard(tmp_path / "pairs.h5", [clip], fps=25.0)


def test_every_dataset_is_chunked_with_fletcher32_and_root_attrs_are_self_describing(tmp_path, rng):
    path = write_shard(tmp_path / "s.h5", [full_clip(rng, num_frames=600)], fps=30.0, job=JOB)
    datasets = []
    with h5py.File(path) as f:
        f.visititems(lambda name, node: datasets.append(node) if isinstance(node, h5py.Dataset) else None)
        assert len(datasets) >= 14
        for ds in datasets:
            assert ds.chunks is not None and ds.fletcher32, ds.name
        rot = f["clips/clip-0000/noisy/rotations_quat_wxyz"]
        assert rot.chunks[0] == 256 and rot.shape == (600, 24, 4)  # chunked along time
        a = read_attrs(f)
        assert (a["schema"], a["skeleton"], a["up_axis"], a["units"], a["rotation"]) == (
            "mocap-refinery/pairs",
            "smpl24",
            "Z",
            "m",
            "quat_wxyz",
        )
        assert json.loads(a["job"]) == JOB


def test_writer_is_atomic_and_an_error_keeps_the_previous_file(tmp_path, rng):
    path = tmp_path / "s.h5"
    write_shard(path, [full_clip(rng, "old")], fps=30.0)
    before = path.read_bytes()
    with pytest.raises(RuntimeError, match="killed"):
        with ShardWriter(path, fps=30.0) as writer:
            writer.add_clip(full_clip(rng, "new"))
            assert temporary_path(path).exists()  # work in progress lives under a hidden name
            assert path.read_bytes() == before
            raise RuntimeError("killed mid-write")
    assert not temporary_path(path).exists()
    assert path.read_bytes() == before
    with ShardReader(path) as shard:
        assert shard.clip_ids == ["old"]


def test_writer_rejects_bad_clips_before_writing_naming_every_problem(tmp_path, rng):
    good = full_clip(rng)
    nan_root = good.clean.root_translation.copy()
    nan_root[3, 1] = np.nan
    bad = dataclasses.replace(
        good, category="sprinting", clean=dataclasses.replace(good.clean, root_translation=nan_root)
    )
    with ShardWriter(tmp_path / "s.h5", fps=30.0) as writer:
        with pytest.raises(ShardError) as err:
            writer.add_clip(bad)
        message = str(err.value)
        assert "clip 'clip-0000'" in message and "s.h5" in message
        assert "category: 'sprinting', allowed: idle, locomotion, dynamic, edge-case, unknown" in message
        assert "clean/root_translation: 1 non-finite values (NaN/inf), first at index (3, 1)" in message
        writer.add_clip(good)
        with pytest.raises(ShardError, match="already in this shard"):
            writer.add_clip(good)
    with ShardReader(tmp_path / "s.h5") as shard:
        assert len(shard) == 1
    for kwargs, match in [
        ({"kind": "video"}, "kind 'video', allowed: pairs, stream"),
        ({"compression": "zstd"}, "compression 'zstd', allowed: lzf, gzip, none"),
        ({"fps": 0}, "fps 0, expected a positive number"),
    ]:
        with pytest.raises(ShardError, match=match):
            ShardWriter(tmp_path / "x.h5", **{"fps": 30.0, **kwargs})


# ---------------------------------------------------------------------------------------
# The validator: each fault made by hand in a real file, then named with its clip.


def good_shard(tmp_path, rng, name="s.h5"):
    clips = [full_clip(rng, "clip-0000"), full_clip(rng, "clip-0001", 50), full_clip(rng, "clip-0002")]
    return write_shard(tmp_path / name, clips, fps=30.0, job=JOB)


def replace_dataset(group, name, data):
    del group[name]
    group.create_dataset(name, data=data, chunks=True, fletcher32=True)


def fault_missing_attribute(f):
    del f["clips/clip-0001"].attrs["category"]
    return "clip-0001", "missing attributes: category"


def fault_wrong_shape(f):
    g = f["clips/clip-0001/noisy"]
    replace_dataset(g, "confidence", g["confidence"][:, :23])
    return "clip-0001", "noisy/confidence: shape (50, 23), expected (50, 24)"


def fault_nan(f):
    ds = f["clips/clip-0002/clean/root_translation"]
    ds[7, 2] = np.nan
    return "clip-0002", "clean/root_translation: 1 non-finite values (NaN/inf), first at index (7, 2)"


def fault_inf(f):
    ds = f["clips/clip-0000/noisy/rotations_quat_wxyz"]
    ds[1, 4, 0] = np.inf
    return "clip-0000", "noisy/rotations_quat_wxyz: 1 non-finite values"


def fault_non_unit_quaternion(f):
    ds = f["clips/clip-0000/clean/rotations_quat_wxyz"]
    ds[5, 3] = [1.0, 0.5, 0.0, 0.0]
    return "clip-0000", "1 non-unit quaternions (|norm - 1| > 0.001), worst at frame 5 joint 3: norm 1.118034"


def fault_length_mismatch(f):
    g = f["clips/clip-0001/clean"]
    replace_dataset(g, "rotations_quat_wxyz", g["rotations_quat_wxyz"][:48])
    replace_dataset(g, "root_translation", g["root_translation"][:48])
    return "clip-0001", "clean/noisy length mismatch: clean has 48 frames, noisy has 50"


def fault_bad_category(f):
    f["clips/clip-0002"].attrs["category"] = "parkour"
    return "clip-0002", "category: 'parkour', allowed: idle, locomotion, dynamic, edge-case, unknown"


def fault_missing_dataset(f):
    del f["clips/clip-0000/rest_offsets"]
    return "clip-0000", "rest_offsets: missing dataset"


def fault_confidence_out_of_range(f):
    f["clips/clip-0001/noisy/confidence"][0, 0] = 1.5
    return "clip-0001", "noisy/confidence: 1 values outside [0.0, 1.0]"


def fault_future_schema(f):
    f.attrs["schema_version"] = 2
    return None, "unknown schema version 2; this mocap-refinery reads version 1"


def fault_not_our_schema(f):
    f.attrs["schema"] = "someone-else/poses"
    return None, "not a mocap-refinery shard"


def fault_skeleton_mismatch(f):
    replace_dataset(f["skeleton"], "parents", np.arange(-1, 23, dtype=np.int32))
    return None, "skeleton/parents do not match the smpl24 parents"


def fault_clip_count(f):
    f.attrs["num_clips"] = 4
    return None, "root attribute 'num_clips' is 4 but the file holds 3 clips"


FAULTS = [
    fault_missing_attribute,
    fault_wrong_shape,
    fault_nan,
    fault_inf,
    fault_non_unit_quaternion,
    fault_length_mismatch,
    fault_bad_category,
    fault_missing_dataset,
    fault_confidence_out_of_range,
    fault_future_schema,
    fault_not_our_schema,
    fault_skeleton_mismatch,
    fault_clip_count,
]


def test_a_good_shard_validates(tmp_path, rng):
    report = validate_shard(good_shard(tmp_path, rng))
    assert report.ok and report.num_clips == 3 and report.num_frames == 130


@pytest.mark.parametrize("fault", FAULTS, ids=lambda f: f.__name__.removeprefix("fault_"))
def test_validator_names_the_clip_and_the_fault(tmp_path, rng, fault):
    path = good_shard(tmp_path, rng)
    with h5py.File(path, "a") as f:
        clip_id, message = fault(f)
    report = validate_shard(path)
    assert not report.ok
    matching = [p for p in report.problems if message in p.message]
    assert matching, f"{message!r} not in {[str(p) for p in report.problems]}"
    assert matching[0].clip_id == clip_id
    assert str(path) in str(matching[0])
    if clip_id is not None:
        assert report.first_bad_clip == clip_id
        # Only the damaged clip is reported.
        assert {p.clip_id for p in report.problems} == {clip_id}
    with pytest.raises(ShardError):  # the reader refuses it too
        read_shard(path)


@pytest.mark.parametrize("compression", ["lzf", "gzip", "none"])
def test_validator_catches_a_flipped_byte_through_the_checksum(tmp_path, rng, compression):
    clips = [full_clip(rng, "clip-0000"), full_clip(rng, "clip-0001", 50)]
    path = write_shard(tmp_path / "s.h5", clips, fps=30.0, compression=compression)
    with h5py.File(path) as f:
        ds = f["clips/clip-0001/clean/rotations_quat_wxyz"]
        chunk = ds.id.get_chunk_info(0)
        offset = chunk.byte_offset + chunk.size // 2
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x10
    path.write_bytes(bytes(data))
    report = validate_shard(path)
    assert [(p.clip_id, p.message) for p in report.problems] == [
        ("clip-0001", "clean/rotations_quat_wxyz: corrupted data: the checksum or decompression check failed")
    ]


def test_validator_reports_a_file_cut_off_half_way(tmp_path, rng):
    path = good_shard(tmp_path, rng)
    cut = tmp_path / "cut.h5"
    data = path.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    report = validate_shard(cut)
    assert len(report.problems) == 1 and report.problems[0].clip_id is None
    assert report.problems[0].message.startswith("truncated file")


def test_validator_reports_non_hdf5_and_missing_files(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_text("clip,frame\n1,2\n")
    assert validate_shard(junk).problems[0].message == "not an HDF5 file (no HDF5 signature)"
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    assert not validate_shard(empty).ok
    assert validate_shard(tmp_path / "absent.h5").problems[0].message == "no such file"


def test_validator_rejects_a_stream_that_holds_clean_motion(tmp_path, rng):
    path = write_shard(tmp_path / "stream.h5", [full_clip(rng, stream=True)], fps=30.0, kind="stream")
    src = good_shard(tmp_path, rng, "pairs.h5")
    with h5py.File(src) as s, h5py.File(path, "a") as f:
        s.copy("clips/clip-0000/clean", f["clips/clip-0000"])
    report = validate_shard(path)
    assert [p.message for p in report.problems] == ["clean: present, but a stream shard holds no clean motion"]


def test_a_copied_shard_stays_valid(tmp_path, rng):
    path = good_shard(tmp_path, rng)
    shutil.copy(path, tmp_path / "copy.h5")
    assert validate_shard(tmp_path / "copy.h5").ok


def test_a_flip_in_any_dataset_is_caught_and_no_flip_crashes_the_validator(tmp_path, rng):
    path = good_shard(tmp_path, rng)
    original = path.read_bytes()
    chunks = []
    with h5py.File(path) as f:

        def collect(name, node):
            if isinstance(node, h5py.Dataset):
                info = node.id.get_chunk_info(0)
                chunks.append((name, info.byte_offset + info.size // 2))

        f.visititems(collect)
    for name, offset in chunks:
        data = bytearray(original)
        data[offset] ^= 0xFF
        path.write_bytes(bytes(data))
        report = validate_shard(path)
        assert not report.ok, f"a flipped byte in {name} went unnoticed"
    # Bytes anywhere else (superblock, object headers, heaps, padding): never a traceback.
    for offset in np.linspace(0, len(original) - 1, 80).astype(int):
        data = bytearray(original)
        data[offset] ^= 0xFF
        path.write_bytes(bytes(data))
        validate_shard(path)


def test_a_writer_killed_mid_write_leaves_no_file_that_looks_finished(tmp_path):
    path = tmp_path / "shards" / "s.h5"
    code = f"""
from datagen.shards import ShardWriter
from datagen.shards.example import example_clip
with ShardWriter({str(path)!r}, fps=30.0) as w:
    for i in range(10_000):
        w.add_clip(example_clip(i, 30))
        print(i, flush=True)
"""
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        for _ in range(3):  # a few clips are in the temporary file
            assert proc.stdout.readline(), "the writer died before writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
    assert not path.exists()
    leftovers = list(path.parent.iterdir())
    assert len(leftovers) == 1 and leftovers[0].name.startswith(".s.h5.") and leftovers[0].suffix == ".tmp"
    with pytest.raises(ShardError, match="holds no"):
        find_shard_files([path.parent])  # the hidden temporary file is never taken for a shard
