"""BVH reading, retargeting to smpl24, export, and what happens to bad files."""

import json
import subprocess
import sys

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.motion.bvh import BvhError, parse_bvh, read_bvh
from datagen.motion.bvh_export import write_smpl24_bvh
from datagen.motion.bvh_mapping import SCHEMES, detect_mapping, load_mapping_file
from datagen.motion.resample import resample_motion
from datagen.motion.retarget import Y_UP_TO_Z_UP, RetargetError, retarget_bvh
from datagen.skeleton import JOINT_INDEX, JOINT_NAMES, PARENTS
from tests.fixtures.bvh import DAZ_NAMES, MIXAMO_NAMES, bvh_text_for_skeleton, walk_clip

TINY = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT Chest
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 5 0
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333333
0 90 0 0 0 0 0 0 0
1 90 0 90 0 0 0 0 0
"""


def fk_positions(result):
    return forward_kinematics(result.rotations_quat_wxyz, result.offsets, result.root_translation).positions


def test_parse_hierarchy_channels_and_euler_order():
    bvh = parse_bvh(TINY, "tiny.bvh")
    assert bvh.joint_names == ("Hips", "Chest") and bvh.parents == (-1, 0)
    assert bvh.joints[0].channels[3:] == ("Zrotation", "Xrotation", "Yrotation")
    np.testing.assert_array_equal(bvh.joints[1].end_site, [0, 5, 0])
    assert bvh.num_frames == 2 and abs(bvh.frame_time - 0.0333333) < 1e-12
    rotations, positions = bvh.global_transforms()
    np.testing.assert_allclose(positions[0, 1], [0, 100, 0])
    # Frame 1: 90 degrees about Z turns the chest's +Y offset to -X.
    np.testing.assert_allclose(positions[1, 1], [1 - 10, 90, 0], atol=1e-12)
    # Same file with CRLF line ends parses identically.
    crlf = parse_bvh(TINY.replace("\n", "\r\n"), "tiny-crlf.bvh")
    np.testing.assert_array_equal(crlf.channel_values, bvh.channel_values)


MALFORMED = {
    "truncated": (TINY.rsplit("\n", 2)[0] + "\n", "tiny.bvh:19: truncated: 1 frames of the 2 declared"),
    "wrong_channel_count": (
        TINY.replace("1 90 0 90 0 0 0 0 0", "1 90 0 90 0 0 0 0"),
        "tiny.bvh:20: 8 values, expected 9",
    ),
    "nan": (TINY.replace("1 90 0 90", "1 nan 0 90"), "tiny.bvh:20: value nan in channel 2 is not finite"),
    "no_frames": (TINY.replace("Frames: 2", "Frames: 0"), "the file has no frames"),
    "no_motion": (TINY.split("MOTION")[0], "no MOTION section"),
    "not_bvh": ("clip,frame\n1,2\nMOTION\n", "tiny.bvh:1: not a BVH file: expected 'HIERARCHY'"),
    "unknown_channel": (
        TINY.replace("Zrotation Xrotation Yrotation\n  JOINT", "Zrotation Xrotation Wrotation\n  JOINT"),
        "tiny.bvh:5: joint 'Hips': unknown channel 'Wrotation'",
    ),
    "bad_offset": (
        TINY.replace("OFFSET 0 10 0", "OFFSET 0 ten 0"),
        "tiny.bvh:8: expected a number for Chest OFFSET, found 'ten'",
    ),
    "cut_in_hierarchy": (TINY[:140] + "\nMOTION\nFrames: 1\nFrame Time: 0.1\n0\n", "file ends where"),
}


@pytest.mark.parametrize("case", MALFORMED, ids=list(MALFORMED))
def test_malformed_files_name_the_file_and_line(case):
    text, message = MALFORMED[case]
    with pytest.raises(BvhError) as err:
        parse_bvh(text, "tiny.bvh")
    assert message in str(err.value)


def test_export_import_round_trip_within_a_tenth_of_a_millimetre(tmp_path):
    rotations, root, offsets = walk_clip(90)
    original = forward_kinematics(rotations, offsets, root).positions
    for units in ("m", "cm"):
        path = write_smpl24_bvh(tmp_path / f"walk-{units}.bvh", rotations, root, offsets, 30.0, units)
        bvh = read_bvh(path)
        mapping = detect_mapping(bvh.joint_names)
        assert mapping.name == "smpl24"
        result = retarget_bvh(bvh, mapping, target_fps=30.0, ground=False)
        assert result.scale == (1.0 if units == "m" else 0.01)
        assert result.rotations_quat_wxyz.shape == rotations.shape
        assert np.abs(fk_positions(result) - original).max() < 1e-4


def test_an_smpl24_file_reads_back_its_own_rotations_twist_included(tmp_path):
    """The project's own export read back: every local rotation as written, twist about the bones
    included (the bone-direction path rebuilds twist only approximately), on the file's offsets."""
    from scipy.spatial.transform import Rotation

    rotations, root, offsets = walk_clip(60)
    rng = np.random.default_rng(4)
    twist = Rotation.from_rotvec(rng.normal(0.0, 0.3, (60 * len(JOINT_NAMES), 3)))
    turned = (twist * Rotation.from_quat(rotations.reshape(-1, 4)[:, [1, 2, 3, 0]])).as_quat()[:, [3, 0, 1, 2]]
    turned = turned.reshape(rotations.shape)
    path = write_smpl24_bvh(tmp_path / "twisted.bvh", turned, root, offsets, 30.0, "cm")
    result = retarget_bvh(read_bvh(path), detect_mapping(JOINT_NAMES), target_fps=30.0, ground=False)
    assert result.scale == 0.01 and result.bone_direction_error_deg == 0.0 and not result.fallbacks
    # the same rotations (up to the quaternion's sign), the same body, the same root
    agreement = np.abs((result.rotations_quat_wxyz * turned).sum(-1))
    assert agreement.min() > 1 - 1e-9
    np.testing.assert_allclose(result.offsets, offsets, atol=1e-7)
    np.testing.assert_allclose(result.root_translation, root, atol=1e-7)


@pytest.mark.parametrize("names,scheme", [(MIXAMO_NAMES, "mixamo"), (DAZ_NAMES, "daz")], ids=["mixamo", "daz"])
def test_other_naming_schemes_are_detected_and_land_on_the_same_joints(names, scheme):
    rotations, root, offsets = walk_clip(40)
    text, written = bvh_text_for_skeleton(rotations, root, offsets, 30.0, names, unit_scale=100.0)
    bvh = parse_bvh(text, f"{scheme}.bvh")
    mapping = detect_mapping(bvh.joint_names)
    assert mapping.name == scheme
    result = retarget_bvh(bvh, mapping, target_fps=30.0, ground=False)
    assert result.scale == 0.01  # centimetres, inferred from the stature
    expected = forward_kinematics(written, offsets, root).positions
    assert np.abs(fk_positions(result) - expected).max() < 1e-4


def test_missing_spine_toes_and_collars_fall_back_and_keep_mapped_bones():
    rotations, root, offsets = walk_clip(40)
    reduced = tuple(
        n
        for n in JOINT_NAMES
        if n
        not in ("spine2", "spine3", "left_foot", "right_foot", "left_collar", "right_collar", "left_hand", "right_hand")
    )
    text, written = bvh_text_for_skeleton(rotations, root, offsets, 30.0, {}, keep=reduced)
    bvh = parse_bvh(text, "reduced.bvh")
    result = retarget_bvh(bvh, SCHEMES["smpl24"], target_fps=30.0, ground=False)
    assert result.fallbacks["spine2"].startswith("interpolated between spine1 and neck")
    assert result.fallbacks["left_foot"] == "rest orientation relative to its parent"
    expected = forward_kinematics(written, offsets, root).positions
    got = fk_positions(result)
    for name in ("pelvis", "left_knee", "right_ankle", "neck", "head", "left_wrist", "right_elbow"):
        assert np.abs(got[:, JOINT_INDEX[name]] - expected[:, JOINT_INDEX[name]]).max() < 0.02, name
    assert result.bone_direction_error_deg < 1.0


def test_missing_core_joints_are_an_error_listing_what_was_seen():
    rotations, root, offsets = walk_clip(10)
    keep = tuple(n for n in JOINT_NAMES if n not in ("left_elbow", "left_wrist", "left_hand"))
    text, _ = bvh_text_for_skeleton(rotations, root, offsets, 30.0, {}, keep=keep)
    with pytest.raises(RetargetError) as err:
        retarget_bvh(parse_bvh(text, "armless.bvh"), SCHEMES["smpl24"])
    message = str(err.value)
    assert "armless.bvh: cannot map core smpl24 joints left_elbow, left_wrist" in message
    assert "the file's joints are: pelvis, left_hip" in message


def test_user_mapping_file(tmp_path):
    rotations, root, offsets = walk_clip(20)
    names = {n: f"J_{n.upper()}" for n in JOINT_NAMES}
    text, written = bvh_text_for_skeleton(rotations, root, offsets, 30.0, names)
    (tmp_path / "rig.toml").write_text(
        'name = "studio-rig"\nscale = 1.0\nup = "y"\nreference = "rest"\n[joints]\n'
        + "".join(f'{n} = "J_{n.upper()}"\n' for n in JOINT_NAMES)
    )
    mapping = load_mapping_file(tmp_path / "rig.toml")
    result = retarget_bvh(parse_bvh(text, "rig.bvh"), mapping, target_fps=30.0, ground=False)
    assert np.abs(fk_positions(result) - forward_kinematics(written, offsets, root).positions).max() < 1e-4
    # The same through the CLI: `datagen motions import rig.bvh --out LIB --mapping rig.toml`.
    (tmp_path / "rig.bvh").write_text(text)
    imported = subprocess.run(
        [
            sys.executable,
            "-m",
            "datagen",
            "motions",
            "import",
            str(tmp_path / "rig.bvh"),
            "--out",
            str(tmp_path / "lib"),
            "--mapping",
            str(tmp_path / "rig.toml"),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert imported.returncode == 0, imported.stderr[-2000:]
    assert json.loads(imported.stdout)["imported"] == 1
    (tmp_path / "bad.toml").write_text('[joints]\nleft_elbo = "X"\n')
    with pytest.raises(ValueError, match="unknown smpl24 joints \\['left_elbo'\\]"):
        load_mapping_file(tmp_path / "bad.toml")


def test_resampling_keeps_duration_and_interpolates_on_the_sphere():
    angles = np.linspace(0, np.pi / 2, 121)  # 1 s at 120 fps, a steady turn about Z
    q = np.zeros((121, 24, 4))
    q[..., 0] = 1
    q[:, 3, 0], q[:, 3, 3] = np.cos(angles / 2), np.sin(angles / 2)
    root = np.stack([angles, 0 * angles, 0 * angles], -1)
    q30, root30 = resample_motion(q, root, 120.0, 30.0)
    assert q30.shape == (31, 24, 4)
    np.testing.assert_allclose(2 * np.arctan2(q30[:, 3, 3], q30[:, 3, 0]), np.linspace(0, np.pi / 2, 31), atol=1e-12)
    np.testing.assert_allclose(root30[:, 0], np.linspace(0, np.pi / 2, 31), atol=1e-12)
    q25, _ = resample_motion(q, root, 120.0, 25.0)
    assert q25.shape == (26, 24, 4)


def test_blender_reads_an_exported_clip_where_we_put_it(tmp_path):
    rotations, root, offsets = walk_clip(30)
    path = write_smpl24_bvh(tmp_path / "walk.bvh", rotations, root, offsets, 30.0)
    out = tmp_path / "blender.json"
    result = subprocess.run(
        [sys.executable, "-m", "datagen.render.bvh_import", str(path), "--frames", "0", "15", "29", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    seen = json.loads(out.read_text())
    assert sorted(seen["joint_names"]) == sorted(JOINT_NAMES)
    assert abs(seen["fps"] - 30.0) < 1e-3 and seen["frame_range"] == [1.0, 30.0]
    ours = forward_kinematics(rotations, offsets, root).positions[[0, 15, 29]]
    order = [JOINT_INDEX[n] for n in seen["joint_names"]]
    assert np.abs(np.asarray(seen["positions"]) - ours[:, order]).max() < 1e-4


# ---------------------------------------------------------------------------------------
# The real CMU clips (from ../shared; skipped without it).


@pytest.mark.slow
@pytest.mark.needs_shared
def test_every_cmu_clip_retargets_with_bone_directions_within_3_degrees(shared_dir):
    import csv

    cmu = shared_dir / "motions" / "cmu"
    rows = list(csv.DictReader((cmu / "index.tsv").open(), delimiter="\t"))
    assert len(rows) == 66
    per_category: dict[str, list[float]] = {}
    for row in rows:
        bvh = read_bvh(cmu / f"{row['clip']}.bvh")
        result = retarget_bvh(bvh, detect_mapping(bvh.joint_names), target_fps=30.0, source_fps=float(row["fps"]))
        assert result.fallbacks == {"spine3": "interpolated between spine2 and neck (f=0.20)"}
        # Independent check: our FK against the file's own joints, bone by bone, every 4th
        # source frame (120 -> 30 fps), after the T-pose frame 0 and any all-zero frames.
        first = 1
        while not bvh.channel_values[first].any():
            first += 1
        _, source = bvh.global_transforms()
        source = (source[first:] @ Y_UP_TO_Z_UP.T)[::4][: result.rotations_quat_wxyz.shape[0]]
        ours = fk_positions(result)[: len(source)]
        mapping = detect_mapping(bvh.joint_names).resolve(bvh.joint_names)
        errors = []
        for j, p in enumerate(PARENTS):
            sj, sp = mapping[JOINT_NAMES[j]], mapping[JOINT_NAMES[p]] if p >= 0 else None
            if p < 0 or sj is None or sp is None:
                continue
            a, b = source[:, sj] - source[:, sp], ours[:, j] - ours[:, p]
            valid = np.linalg.norm(a, axis=-1) > 1e-6
            cos = np.sum(a * b, -1)[valid] / (np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1))[valid]
            errors.append(np.degrees(np.arccos(np.clip(cos, -1, 1))).mean())
        error = float(np.mean(errors))
        assert error < 3.0, (row["clip"], error)
        per_category.setdefault(row["category"], []).append(error)
        # Grounded: the lowest toe touches the floor, nothing below it.
        assert -0.005 < ours[:, [JOINT_INDEX["left_foot"], JOINT_INDEX["right_foot"]], 2].min() < 0.06
    assert set(per_category) == {"idle", "locomotion", "dynamic", "edge-case"}
