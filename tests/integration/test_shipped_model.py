"""The refiner that ships inside the package: it is there, matches its model card, loads with no
argument, refines a held-out clip better than the raw stream, and `trainer eval` scores its
contact head on a held-out shard."""

import json

import numpy as np

from datagen.atomic_file import file_sha256
from datagen.kinematics import forward_kinematics
from datagen.metrics import mpjpe
from datagen.shards import read_shard
from trainer.cli import main as trainer_main
from trainer.refine.refiner import Refiner
from trainer.shipped_model import SHIPPED_DIR, read_card

HELDOUT = SHIPPED_DIR.parents[1] / "data" / "heldout"
# 5 clips (idle, locomotion), 0.5 MB: the held-out set's smaller shard
HELDOUT_SHARD = HELDOUT / "shard-000001.h5"
CARD_FIELDS = {
    "sha256", "bytes", "step", "parameters", "config", "code_version", "train_seconds", "machine",
    "corpus", "heldout", "limits",
}  # fmt: skip


def test_the_package_ships_a_refiner_whose_card_matches_it():
    card = read_card()
    checkpoint = SHIPPED_DIR / card["file"]
    assert checkpoint.stat().st_size == card["bytes"] < 20 * 2**20  # package data stays small
    assert file_sha256(checkpoint) == card["sha256"]
    assert CARD_FIELDS <= set(card), sorted(CARD_FIELDS - set(card))
    assert card["corpus"]["categories"]["all"]["clips"] > 0 and card["limits"]
    text = (SHIPPED_DIR / "MODEL_CARD.md").read_text()
    assert card["sha256"] in text and f"{card['step']:,} steps" in text
    assert (SHIPPED_DIR / "baselines.pt").is_file()  # make heldout-eval scores it without the corpus


def test_refiner_load_with_no_argument_refines_the_held_out_set_better_than_raw():
    """As `trainer refine` runs it (foot lock on), over the 69 held-out clips: lower MPJPE and far
    less jitter than the raw stream (the model card's table says by how much, per category)."""
    from datagen.metrics import acceleration_error

    refiner = Refiner.load()
    assert refiner.network.contact_head is not None  # foot lock has its contacts
    errors = {"raw": [], "refined": [], "raw_accel": [], "refined_accel": []}
    for shard in sorted(HELDOUT.glob("shard-*.h5")):
        header, clips = read_shard(shard)
        for clip in clips:
            noisy = clip.noisy
            q, root = refiner.refine(
                noisy.rotations_quat_wxyz, noisy.root_translation, header.fps, clip.noisy_confidence,
                offsets=clip.rest_offsets,
            )  # fmt: skip
            assert q.shape == noisy.rotations_quat_wxyz.shape and np.isfinite(q).all()
            pose = lambda q, root: forward_kinematics(q, clip.rest_offsets, root).positions  # noqa: E731
            truth = pose(clip.clean.rotations_quat_wxyz, clip.clean.root_translation)
            before, after = pose(noisy.rotations_quat_wxyz, noisy.root_translation), pose(q, root)
            errors["raw"].append(mpjpe(before, truth))
            errors["refined"].append(mpjpe(after, truth))
            errors["raw_accel"].append(acceleration_error(before, truth))
            errors["refined_accel"].append(acceleration_error(after, truth))
    means = {k: float(np.mean(v)) for k, v in errors.items()}
    assert len(errors["raw"]) == 69
    assert means["refined"] < means["raw"] and means["refined_accel"] < 0.3 * means["raw_accel"], means


def test_trainer_eval_scores_the_shipped_refiner_and_its_contact_head_on_a_held_out_shard(tmp_path, capsys):
    code = trainer_main(
        [
            "eval", str(SHIPPED_DIR / "refiner.pt"), "--shards", str(HELDOUT_SHARD), "--split", "heldout",
            "--baselines", str(SHIPPED_DIR / "baselines.pt"), "--out", str(tmp_path / "report"), "--json",
        ]
    )  # fmt: skip
    assert code == 0, capsys.readouterr().err[-2000:]
    result = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert {"raw", "refiner", "refiner_foot_lock", "smoothnet"} <= set(result["methods"])
    contacts = result["contact_head"]["all"]
    assert 0.5 < contacts["accuracy"] <= 1.0 and result["metrics"]["refiner"]["all"]["clips"] == 5
    # Its output low-pass (sigma 2 frames) damps the clean motion too, so what it lets through is under 1;
    # the detail gain chosen for the limb-speed floor (tune-detail) keeps more speed than the tuned Gaussian.
    smoothing = result["over_smoothing"]
    assert smoothing["low_pass_ceiling"] < 1.0
    assert smoothing["speed_ratio"] > smoothing["speed_ratio_by_method"]["gaussian"], smoothing


def test_the_shipped_heading_correction_lowers_the_held_out_yaw_error_where_the_camera_is_known(tmp_path, capsys):
    """The shipped refiner carries a heading correction (trainer tune-heading) for the estimator the held-out
    set comes from; with the shards' cameras it lowers the refined pelvis's yaw error and MPJPE, and
    `trainer refine` applies it to a shard (which records its camera)."""
    from datagen.yaw import camera_forward_on_floor
    from trainer.refine.heading_correction import yaw_error

    refiner = Refiner.load()
    correction = refiner.heading_correction
    card = read_card()
    assert correction is not None and card["heading_tuning"]["correction"] == correction.to_dict()
    header, clips = read_shard(HELDOUT / "shard-000000.h5")
    plain_yaw, corrected_yaw, plain_mpjpe, corrected_mpjpe = [], [], [], []
    for clip in clips:
        assert clip.estimator_name == correction.estimator
        forward = camera_forward_on_floor(clip.camera.extrinsics_world_to_camera)
        args = (clip.noisy.rotations_quat_wxyz, clip.noisy.root_translation, header.fps, clip.noisy_confidence)
        truth = forward_kinematics(clip.clean.rotations_quat_wxyz, clip.rest_offsets, clip.clean.root_translation)
        for yaws, errors, kwargs in (
            (plain_yaw, plain_mpjpe, {}),
            (corrected_yaw, corrected_mpjpe, {"camera_forward": forward, "estimator": clip.estimator_name}),
        ):
            q, root = refiner.refine(*args, foot_lock=False, **kwargs)
            yaws.append(np.abs(yaw_error(q, clip.clean.rotations_quat_wxyz)).mean())
            errors.append(mpjpe(forward_kinematics(q, clip.rest_offsets, root).positions, truth.positions))
    assert np.mean(corrected_yaw) < 0.9 * np.mean(plain_yaw) and np.mean(corrected_mpjpe) < np.mean(plain_mpjpe)
    out = tmp_path / "refined.h5"
    assert trainer_main(["refine", str(HELDOUT_SHARD), "--out", str(out), "--json"]) == 0
    assert all(row["heading_correction"] for row in json.loads(capsys.readouterr().out)["clips"])
