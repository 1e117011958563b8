"""`trainer tune-heading` on clips whose noisy heading carries a known camera-relative bias, and
`trainer refine` / `trainer eval` applying the correction it writes."""

import json
from dataclasses import replace

import numpy as np
import pytest

from datagen.rotations import quat_wxyz_about_z, quat_wxyz_multiply
from datagen.shards import Camera, Motion, ShardWriter
from datagen.shards.example import example_clip
from datagen.yaw import camera_forward_on_floor, heading_relative_to_camera, rotate_about_z

BIAS_DEG = 25.0  # the noisy pelvis turned by BIAS_DEG * sin(heading relative to the camera)
ESTIMATOR = "biased-estimator"


def biased_clip(index: int, num_frames: int = 72):
    """An example clip turned to a heading of its own, seen by a level camera looking along +Y, its noisy
    pelvis turned by the bias at the clean body's heading relative to that camera."""
    clip = example_clip(index, num_frames=num_frames, seed=11)
    angle = np.radians(360.0 * index / 13.0)
    clean_q, clean_root = rotate_about_z(clip.clean.rotations_quat_wxyz, clip.clean.root_translation, angle)
    noisy_q, noisy_root = rotate_about_z(clip.noisy.rotations_quat_wxyz, clip.noisy.root_translation, angle)
    extrinsics = np.tile(np.eye(4), (num_frames, 1, 1))
    extrinsics[:, :3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # OpenCV axes, the optical axis along world +Y
    heading = heading_relative_to_camera(clean_q[:, 0], camera_forward_on_floor(extrinsics))
    noisy_q = noisy_q.copy()
    noisy_q[:, 0] = quat_wxyz_multiply(quat_wxyz_about_z(np.radians(BIAS_DEG) * np.sin(heading)), noisy_q[:, 0])
    K = np.array([[500.0, 0, 128], [0, 500.0, 128], [0, 0, 1]])
    return replace(
        clip,
        estimator_name=ESTIMATOR,
        clean=Motion(clean_q.astype(np.float32), clean_root.astype(np.float32)),
        noisy=Motion(noisy_q.astype(np.float32), noisy_root.astype(np.float32)),
        camera=Camera(K, extrinsics, 256, 256),
    )


@pytest.fixture(scope="module")
def biased_run(tmp_path_factory):
    from trainer.config import PRESETS
    from trainer.train.fit import fit

    folder = tmp_path_factory.mktemp("heading")
    (folder / "shards").mkdir()
    with ShardWriter(folder / "shards" / "s.h5", fps=30.0) as writer:
        for i in range(24):
            writer.add_clip(biased_clip(i))
    fit([folder / "shards"], folder / "run", PRESETS["tiny"], max_steps=20)
    return folder


@pytest.mark.slow
def test_tune_heading_finds_the_bias_and_refine_and_eval_take_it_out(biased_run, tmp_path, capsys):
    from trainer.checkpoint import load_checkpoint
    from trainer.cli import main as trainer_main
    from trainer.refine.heading_correction import ORDERS, yaw_error
    from trainer.refine.refiner import Refiner
    from trainer.train.dataset import load_shards

    tuned = tmp_path / "tuned.pt"
    args = ["tune-heading", str(biased_run / "run"), "--shards", str(biased_run / "shards"), "--out", str(tuned)]
    assert trainer_main([*args, "--json"]) == 0
    tuning = json.loads(capsys.readouterr().out)
    assert [row["order"] for row in tuning["grid"]] == [None, *ORDERS]
    best = min(tuning["grid"], key=lambda row: row["mpjpe_mm"])
    none = tuning["grid"][0]
    # the fitted sine term has the injected bias's sign and most of its size; it lowers MPJPE and yaw error
    assert tuning["order"] == best["order"] and tuning["order"] is not None and tuning["estimator"] == ESTIMATOR
    assert 0.5 * BIAS_DEG < best["coefficients_deg"][2] < 1.5 * BIAS_DEG  # the refined pelvis keeps the bias
    # the recorded table: where a side faces the camera (sin of the bin's centre near +-1) the error has its sign
    sides = [
        (np.sin(np.radians(np.mean(row["heading_deg"]))), row["mean_error_deg"]) for row in tuning["bias_by_heading"]
    ]
    assert {np.sign(s) for s, _ in sides if abs(s) > 0.7} == {-1.0, 1.0}
    assert all(error * s > 0.3 * BIAS_DEG for s, error in sides if abs(s) > 0.7), sides
    assert best["mpjpe_mm"] < none["mpjpe_mm"] and best["yaw_error_deg"] < 0.7 * none["yaw_error_deg"]
    state = load_checkpoint(tuned)
    assert state["heading_tuning"] == tuning and state["split"] == load_checkpoint(biased_run / "run")["split"]
    # Refiner: corrected only with the camera and the estimator the correction was fitted on.
    refiner = Refiner.load(tuned)
    clip = next(c for c in load_shards([biased_run / "shards"]).clips if c.clip_id in state["split"]["val"])
    run = lambda **kw: refiner.refine(clip.noisy_q, clip.noisy_root, 30.0, clip.confidence, **kw)[0]  # noqa: E731
    plain, corrected = run(), run(camera_forward=clip.camera_forward, estimator=ESTIMATOR)
    other = run(camera_forward=clip.camera_forward, estimator="another-estimator")
    np.testing.assert_array_equal(other, plain)
    assert np.abs(yaw_error(corrected, clip.clean_q)).mean() < 0.7 * np.abs(yaw_error(plain, clip.clean_q)).mean()
    with pytest.raises(ValueError, match="camera_forward: shape"):
        run(camera_forward=clip.camera_forward[:5], estimator=ESTIMATOR)
    # trainer refine on the shard applies it (the shard records the camera), unless told not to.
    for flag, applied in (([], True), (["--no-heading-correction"], False)):
        out = tmp_path / f"refined{len(flag)}.h5"
        code = trainer_main(
            ["refine", str(tuned), str(biased_run / "shards" / "s.h5"), "--out", str(out), *flag, "--json"]
        )
        assert code == 0
        rows = json.loads(capsys.readouterr().out)["clips"]
        assert all(row["heading_correction"] is applied for row in rows)
    # trainer eval scores the corrected refiner and records the correction.
    report = tmp_path / "eval"
    assert trainer_main(["eval", str(tuned), "--shards", str(biased_run / "shards"), "--out", str(report),
                         "--smoothnet-steps", "5", "--split", "val"]) == 0  # fmt: skip
    metrics = json.loads((report / "metrics.json").read_text())
    assert metrics["heading_correction"] == tuning["correction"]
    assert metrics["metrics"]["refiner"]["all"]["mpjpe_mm"] == pytest.approx(best["mpjpe_mm"], rel=1e-4)
    # A run with no training clip in the shards given is refused, naming the split.
    other_shards = tmp_path / "other"
    other_shards.mkdir()
    with ShardWriter(other_shards / "o.h5", fps=30.0) as writer:
        writer.add_clip(replace(biased_clip(40), clip_id="stranger"))
    capsys.readouterr()
    code = trainer_main(["tune-heading", str(tuned), "--shards", str(other_shards), "--out", str(tmp_path / "x.pt")])
    assert code == 2
    assert "train clips is in" in capsys.readouterr().err
    # The run's own clips without their camera: nothing to fit on, and what to do instead.
    blind = tmp_path / "blind"
    blind.mkdir()
    with ShardWriter(blind / "b.h5", fps=30.0) as writer:
        for i in range(24):
            writer.add_clip(replace(biased_clip(i), camera=None))
    code = trainer_main(["tune-heading", str(tuned), "--shards", str(blind), "--out", str(tmp_path / "y.pt")])
    assert code == 2
    err = capsys.readouterr().err
    assert "record no camera" in err and "trainer refine --no-heading-correction" in err
