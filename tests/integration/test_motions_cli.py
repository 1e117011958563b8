"""`datagen motions import | list | export` end to end on real files."""

import json
import subprocess
import sys

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.motion.bvh_export import write_smpl24_bvh
from datagen.motion.library import LibraryError, MotionLibrary
from tests.fixtures.bvh import walk_clip


def datagen(*argv):
    return subprocess.run([sys.executable, "-m", "datagen", *argv], capture_output=True, text=True, timeout=300)


@pytest.fixture
def bvh_folder(tmp_path):
    folder = tmp_path / "mocap"
    for i, frames in enumerate((60, 45)):
        rotations, root, offsets = walk_clip(frames, seed=i)
        write_smpl24_bvh(folder / f"{i + 10}_0{i + 1}.bvh", rotations, root, offsets, 60.0)
    (folder / "index.tsv").write_text("clip\tsubject\tdescription\tcategory\tfps\n10_01\t10\twalk\tlocomotion\t60\n")
    (folder / "broken.bvh").write_text((folder / "10_01.bvh").read_text().rsplit("\n", 5)[0] + "\n")
    lines = (folder / "11_02.bvh").read_text().splitlines(keepends=True)
    lines[-3] = " ".join(["nan"] + lines[-3].split()[1:]) + "\n"  # a NaN in the third-last frame's first channel
    (folder / "nan.bvh").write_text("".join(lines))
    return folder


@pytest.mark.reliability  # a truncated and a NaN BVH among good ones
def test_import_list_export_and_resume(bvh_folder, tmp_path):
    lib = tmp_path / "lib"
    result = datagen("motions", "import", str(bvh_folder), "--out", str(lib), "--fps", "30", "--json")
    assert result.returncode == 1  # two files were skipped, each with its reason; the rest imported
    summary = json.loads(result.stdout)
    assert summary["imported"] == 2 and summary["clips_in_library"] == 2
    skipped, nan = sorted(summary["skipped"], key=lambda s: s["path"])
    assert (
        skipped["path"].endswith("broken.bvh")
        and "truncated" in skipped["reason"]
        and "broken.bvh:" in skipped["reason"]
    )
    assert nan["path"].endswith("nan.bvh") and "nan.bvh:" in nan["reason"] and "not finite" in nan["reason"]

    entries = {e["clip_id"]: e for e in json.loads(datagen("motions", "list", str(lib), "--json").stdout)}
    walk = entries["bvh-10_01"]
    assert walk["category"] == "locomotion" and walk["performer_id"] == "bvh:10" and walk["description"] == "walk"
    assert walk["fps"] == 30.0 and walk["frames"] == 30  # 60 frames at 60 fps -> 1 s at 30 fps
    other = entries["bvh-11_02"]
    assert other["category"] == "locomotion"  # no index row: inferred from the motion
    assert other["quality"]["floor_penetration_mm"] < 1.0
    assert set(walk["quality"]) >= {
        "foot_skating_mm_per_frame",
        "joint_limit_violation_fraction",
        "bone_direction_error_deg",
    }
    table = datagen("motions", "list", str(lib)).stdout
    assert "bvh-10_01" in table and "2 clips: locomotion 2" in table

    # A second import does no work again.
    again = json.loads(datagen("motions", "import", str(bvh_folder), "--out", str(lib), "--json").stdout)
    assert again["imported"] == 0 and again["already_present"] == 2

    out = tmp_path / "export.bvh"
    assert datagen("motions", "export", str(lib), "bvh-10_01", "--out", str(out), "--units", "cm").returncode == 0
    reimported = tmp_path / "lib2"
    datagen("motions", "import", str(out), "--out", str(reimported))
    clip = MotionLibrary(lib).load("bvh-10_01")
    back = MotionLibrary(reimported).load("bvh-export")
    a = forward_kinematics(clip.rotations_quat_wxyz, clip.offsets, clip.root_translation).positions
    b = forward_kinematics(back.rotations_quat_wxyz, back.offsets, back.root_translation).positions
    assert np.abs(a - b).max() < 1e-3  # stored as float32


def test_errors_name_what_is_wrong(tmp_path):
    missing = datagen("motions", "list", str(tmp_path / "nolib"))
    assert missing.returncode == 2 and "not a motion library" in missing.stderr
    lib = tmp_path / "lib"
    MotionLibrary(lib, create=True)
    bad = datagen("motions", "export", str(lib), "nope", "--out", str(tmp_path / "x.bvh"))
    assert bad.returncode == 2 and "no clip 'nope'" in bad.stderr
    nofiles = datagen("motions", "import", str(tmp_path / "nothing-here"), "--out", str(lib))
    assert nofiles.returncode == 2 and "no such file or folder" in nofiles.stderr
    with pytest.raises(LibraryError, match="no clip"):
        MotionLibrary(lib).load("nope")
    a_file = tmp_path / "notes.txt"
    a_file.write_text("x\n")
    onto_a_file = datagen("motions", "generate", "--out", str(a_file), "--count", "1")
    assert onto_a_file.returncode == 2 and f"{a_file}: a file, not a folder" in onto_a_file.stderr
    assert "Errno" not in onto_a_file.stderr and a_file.read_text() == "x\n"
    empty = datagen("motions", "list", str(lib), "--category", "idle")
    assert empty.returncode == 0 and empty.stdout.strip().endswith("0 clips of category idle")


def test_a_clip_file_that_no_longer_matches_its_index_entry_is_refused(tmp_path):
    from datagen.motion.procedural import generate_library

    library = MotionLibrary(tmp_path / "lib", create=True)
    long, short = generate_library(2, seed=1)
    library.add(long, "a", {})
    library.add(short, "b", {})
    library.clip_path(long.clip_id).write_bytes(library.clip_path(short.clip_id).read_bytes())  # a stale copy
    assert long.num_frames != short.num_frames, "the test needs clips of different lengths"
    with pytest.raises(LibraryError, match=f"{long.clip_id}.npz: {short.num_frames} frames, the index"):
        MotionLibrary(tmp_path / "lib").load(long.clip_id)
    library.clip_path(short.clip_id).write_bytes(b"PK\x03\x04 not a whole zip")
    with pytest.raises(LibraryError, match=f"{short.clip_id}.npz: unreadable clip"):
        MotionLibrary(tmp_path / "lib").load(short.clip_id)


@pytest.mark.needs_shared
def test_import_of_the_cmu_folder_uses_its_index(shared_dir, tmp_path):
    lib = tmp_path / "cmu-lib"
    cmu = shared_dir / "motions" / "cmu"
    result = datagen("motions", "import", str(cmu / "02_01.bvh"), str(cmu / "02_05.bvh"), "--out", str(lib), "--json")
    assert result.returncode == 0, result.stderr
    entries = {e["clip_id"]: e for e in json.loads(datagen("motions", "list", str(lib), "--json").stdout)}
    assert entries["cmu-02_01"]["category"] == "locomotion" and entries["cmu-02_05"]["category"] == "dynamic"
    assert entries["cmu-02_01"]["performer_id"] == "cmu:02"
    assert entries["cmu-02_01"]["frames"] == 86  # 343 motion frames at 120 fps, resampled to 30
    assert entries["cmu-02_01"]["quality"]["bone_direction_error_deg"] < 3.0


@pytest.mark.slow
def test_generate_fills_every_category_reproducibly(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    for lib in (a, b):
        result = datagen("motions", "generate", "--out", str(lib), "--count", "4", "--seed", "11", "--json")
        assert result.returncode == 0, result.stderr
        assert json.loads(result.stdout)["generated"] == 4
    entries = json.loads(datagen("motions", "list", str(a), "--json").stdout)
    assert sorted(e["category"] for e in entries) == ["dynamic", "edge-case", "idle", "locomotion"]
    assert all(e["performer_id"].startswith("proc:11-") for e in entries)
    dynamic = json.loads(datagen("motions", "list", str(a), "--category", "dynamic", "--json").stdout)
    assert [e["category"] for e in dynamic] == ["dynamic"]
    for e in entries:
        assert e["quality"]["foot_skating_mm_per_frame"] < 2.0 and e["quality"]["floor_penetration_mm"] < 10.0
        x, y = MotionLibrary(a).load(e["clip_id"]), MotionLibrary(b).load(e["clip_id"])
        assert x.rotations_quat_wxyz.tobytes() == y.rotations_quat_wxyz.tobytes()
    # Generating the same clips again adds nothing; another category adds only that one.
    again = json.loads(datagen("motions", "generate", "--out", str(a), "--count", "4", "--seed", "11", "--json").stdout)
    assert again["generated"] == 0 and again["clips_in_library"] == 4
    more = json.loads(
        datagen(
            "motions", "generate", "--out", str(a), "--count", "2", "--seed", "12", "--category", "dynamic", "--json"
        ).stdout
    )
    assert more["generated"] == 2 and more["clips_in_library"] == 6
