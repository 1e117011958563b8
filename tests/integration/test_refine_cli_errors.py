"""``trainer refine`` as a new user meets it: ``--out`` a folder or a name without a suffix, ``--format``
against the suffix (refused before any refining), clear input errors naming the file and what is allowed,
warnings for options an input overrides, the usage line, a shipped model's folder as CKPT, swapped paths."""

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest

from datagen.motion.bvh import read_bvh
from datagen.shards import ShardWriter, read_shard
from datagen.shards.example import example_clip
from tests.fixtures.shards import write_example_shard
from trainer.checkpoint import resolve_checkpoint
from trainer.cli import main as trainer_main
from trainer.refine.motion_input import InputError, load_input
from trainer.refine.refiner import Refiner
from trainer.shipped_model import SHIPPED_DIR

HELDOUT = "data/heldout/shard-000000.h5"


@pytest.fixture(scope="module")
def pairs_shard(tmp_path_factory):
    """A shorter pairs shard than the shared one (40 frames)."""
    path = tmp_path_factory.mktemp("in") / "pairs.h5"
    write_example_shard(path, 1, num_frames=40, seed=3)
    return path


@pytest.fixture(scope="module")
def two_clips(tmp_path_factory):
    path = tmp_path_factory.mktemp("in2") / "two.h5"
    with ShardWriter(path, fps=30.0, kind="stream") as writer:
        for i in range(2):
            writer.add_clip(replace(example_clip(i, num_frames=20, seed=7), clean=None))
    return path


@pytest.fixture
def no_refining(monkeypatch):
    """Any refining fails the test: what is refused must be refused before the work."""

    def refuse(*args, **kwargs):
        pytest.fail("refined before refusing the output")

    monkeypatch.setattr(Refiner, "refine_with_contacts", refuse)


def refine(*args) -> int:
    return trainer_main(["refine", *map(str, args)])


def test_out_a_folder_or_a_name_without_suffix_gets_one_file_per_clip_with_the_formats_suffix(
    identity_run, pairs_shard, two_clips, tmp_path, capsys
):
    from trainer.refine.usd_skel import validation_errors

    # A name without a suffix: the format's suffix is added (it used to write a file called `ref`).
    assert refine(identity_run, pairs_shard, "--out", tmp_path / "ref", "--format", "bvh") == 0
    assert not (tmp_path / "ref").exists() and read_bvh(tmp_path / "ref.bvh").num_frames == 40
    assert str(tmp_path / "ref.bvh") in capsys.readouterr().out
    # `--out refined/ --format usd` (the README's): a folder, created, OUT/<clip id>.usda (it used to crash in pxr).
    assert refine(identity_run, pairs_shard, "--out", f"{tmp_path / 'refined'}/", "--format", "usd", "--json") == 0
    usda = tmp_path / "refined" / "example-0000.usda"
    assert json.loads(capsys.readouterr().out)["clips"][0]["out"] == str(usda)
    assert validation_errors(usda) == []
    # An existing folder without the slash (it used to be `[Errno 21] Is a directory`).
    (tmp_path / "existing").mkdir()
    assert refine(identity_run, pairs_shard, "--out", tmp_path / "existing", "--format", "npz") == 0
    assert load_input(tmp_path / "existing" / "example-0000.npz")[0].num_frames == 40
    # h5 into a folder: one shard named after the input.
    assert refine(identity_run, two_clips, "--out", tmp_path / "existing", "--format", "h5") == 0
    assert [c.clip_id for c in read_shard(tmp_path / "existing" / "two.h5")[1]] == ["example-0000", "example-0001"]
    # Several clips into an existing folder: one file per clip; a non-shard input is named by its stem.
    assert refine(identity_run, two_clips, "--out", tmp_path / "existing", "--format", "bvh") == 0
    assert sorted(p.name for p in (tmp_path / "existing").glob("*.bvh")) == ["example-0000.bvh", "example-0001.bvh"]
    assert refine(identity_run, tmp_path / "ref.bvh", "--out", f"{tmp_path / 'again'}/", "--format", "npz") == 0
    assert (tmp_path / "again" / "ref.npz").is_file()
    capsys.readouterr()


def test_output_contradictions_are_refused_before_refining(
    identity_run, pairs_shard, two_clips, tmp_path, capsys, no_refining
):
    cases = [
        (["--out", tmp_path / "y.bvh", "--format", "npz"], "'.bvh' is a bvh file's suffix; --format npz writes .npz"),
        (["--out", tmp_path / "y.npz", "--format", "usd"], "--format usd writes .usda, .usd, .usdc"),
        (["--out", tmp_path / "y.txt", "--format", "bvh"], "'.txt' is not an output suffix"),
        (["--out", tmp_path], "a folder, which does not tell the output format; give --format"),
        (["--out", f"{tmp_path / 'new'}/"], "give --format (bvh, usd, npz, h5)"),
    ]
    for options, message in cases:
        assert refine(identity_run, pairs_shard, *options) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, err
    assert not (tmp_path / "y.bvh").exists() and not (tmp_path / "new").exists()
    assert refine(identity_run, two_clips, "--out", tmp_path / "one.bvh") == 2
    assert "holds 2 clips: give --out a folder" in capsys.readouterr().err
    (tmp_path / "file.txt").write_text("a file")
    assert refine(identity_run, pairs_shard, "--out", tmp_path / "file.txt" / "x.bvh") == 2
    assert "file.txt is a file" in capsys.readouterr().err
    (tmp_path / "taken" / "example-0000.bvh").mkdir(parents=True)
    assert refine(identity_run, pairs_shard, "--out", tmp_path / "taken", "--format", "bvh") == 2
    assert "example-0000.bvh is a folder" in capsys.readouterr().err


def test_input_errors_name_the_file_and_what_is_allowed(identity_run, pairs_shard, tmp_path, capsys):
    (tmp_path / "text.npz").write_text("not an archive")
    (tmp_path / "text.bvh").write_text("not a bvh\n")
    cases = [
        ((tmp_path,), f"{tmp_path}: a folder; INPUT is one file: .h5/.hdf5 (shards), .npz/.npy/.pkl/.pickle"),
        ((tmp_path / "text.npz",), f"{tmp_path / 'text.npz'}: not a readable .npz archive"),
        ((tmp_path / "text.bvh",), f"{tmp_path / 'text.bvh'}: no MOTION section"),
        (
            (pairs_shard, "amass"),
            f"{pairs_shard}: --layout amass reads .npz/.npy/.pkl/.pickle, and this file is a shard (.h5): "
            "use --layout shard or leave --layout out",
        ),
        ((tmp_path / "text.npz", "shard"), "--layout shard reads .h5/.hdf5, not .npz"),
        ((tmp_path / "text.bvh", "wham"), "this file is a BVH file (.bvh): use --layout bvh"),
    ]
    for (path, *layout), message in cases:
        with pytest.raises(InputError) as info:
            load_input(path, *layout)
        assert message in str(info.value)
        assert str(info.value).count(str(path)) == 1, info.value  # the path once, not "x.bvh: x.bvh: ..."
        options = ["--layout", layout[0]] if layout else []
        assert refine(identity_run, path, "--out", tmp_path / "o.bvh", *options) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err and "allow_pickle" not in err


def test_options_an_input_carries_itself_are_warned_about(identity_run, pairs_shard, tmp_path, capsys):
    args = [identity_run, pairs_shard, "--out", tmp_path / "o.npz", "--json"]
    assert refine(*args, "--fps", "25", "--up", "y", "--frame", "camera") == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["clips"][0]["fps"] == 30.0  # the shard's own rate refined
    for note in (
        "warning: --fps 25 ignored: a shard carries its own frame rate",
        "warning: --up y ignored: a shard carries its own axes",
        "warning: --frame camera ignored: only WHAM output",
    ):
        assert note in captured.err
    assert refine(*args) == 0 and "warning" not in capsys.readouterr().err
    # An npz uses --fps (no warning) but has no camera/world frame to pick.
    assert refine(identity_run, tmp_path / "o.npz", "--out", tmp_path / "p.npz", "--fps", "30", "--frame", "world") == 0
    err = capsys.readouterr().err
    assert "--frame world ignored" in err and "--fps" not in err


def test_usage_says_ckpt_input_once_and_fps_help_says_what_happens(capsys):
    with pytest.raises(SystemExit):
        trainer_main(["refine", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "[CKPT] INPUT" in text and "[[CKPT] INPUT" not in text and "INPUT ...]" not in text
    assert "(default 30)" not in text and "mocap_framerate and is needed where it has none (refused without)" in text
    assert refine("a.pt", "b.h5", "c.h5", "--out", "o.bvh") == 2
    assert "give [CKPT] INPUT: 3 paths given" in capsys.readouterr().err


def test_a_shipped_models_folder_is_a_checkpoint_folder(identity_run, pairs_shard, tmp_path, capsys):
    """A folder `trainer ship` writes (refiner.pt beside its card) is taken like a run folder; a run folder's
    checkpoints/latest still wins; a folder with neither says what it lacks."""
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(resolve_checkpoint(identity_run), shipped / "refiner.pt")
    (shipped / "model_card.json").write_text("{}")
    assert resolve_checkpoint(shipped) == shipped / "refiner.pt"
    assert refine(shipped, pairs_shard, "--out", tmp_path / "o.bvh", "--json") == 0
    assert json.loads(capsys.readouterr().out)["checkpoint"] == str(shipped / "refiner.pt")
    shutil.copy(shipped / "refiner.pt", identity_run / "refiner.pt")
    try:
        assert resolve_checkpoint(identity_run).parent.name == "checkpoints"
    finally:
        (identity_run / "refiner.pt").unlink()
    with pytest.raises(FileNotFoundError, match="neither checkpoints/latest .* nor refiner.pt"):
        resolve_checkpoint(tmp_path)
    if not (SHIPPED_DIR / "refiner.pt").is_file():
        pytest.skip("this install ships no trained refiner (make model)")
    assert resolve_checkpoint(SHIPPED_DIR) == SHIPPED_DIR / "refiner.pt"
    clip = read_shard(HELDOUT)[1][0].clip_id
    assert refine(SHIPPED_DIR, HELDOUT, "--clip", clip, "--out", tmp_path / "shipped.bvh") == 0
    assert read_bvh(tmp_path / "shipped.bvh").num_frames > 0


def test_swapped_paths_hint_which_is_the_checkpoint(identity_run, pairs_shard, tmp_path, capsys):
    assert refine(pairs_shard, identity_run, "--out", tmp_path / "o.bvh") == 2
    err = capsys.readouterr().err
    assert f"{pairs_shard}: not a readable checkpoint" in err
    assert "the first is CKPT" in err and "swapped?" in err and f"trainer refine {identity_run} {pairs_shard}" in err
    (tmp_path / "junk.pt").write_bytes(np.zeros(64, np.uint8).tobytes())
    assert refine(tmp_path / "junk.pt", pairs_shard, "--out", tmp_path / "o.bvh") == 2
    err = capsys.readouterr().err
    assert "not a readable checkpoint" in err and "swapped?" not in err
