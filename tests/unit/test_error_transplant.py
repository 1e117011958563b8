"""Error transplant: real training pairs' errors laid over clean library motion, the root's error
carried to the new heading, validation and test performers' motion kept out."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from datagen.motion.library import MotionLibrary
from datagen.motion.procedural import generate_library
from datagen.rotations import matrix_about_z, rot6d_to_matrix
from tests.fixtures.shards import write_example_shard
from trainer.config import PRESETS, ConfigError, load_config
from trainer.train.dataset import WindowDataset, load_shards
from trainer.train.error_transplant import load_clean_motion, transplant_error
from trainer.train.fit import fit

WINDOW = 16


def random_rotations(rng, shape) -> np.ndarray:
    return Rotation.random(int(np.prod(shape)), random_state=rng).as_matrix().reshape(*shape, 3, 3)


def test_no_error_gives_the_clean_window_and_the_donors_own_motion_gives_its_noisy_one():
    rng = np.random.default_rng(0)
    donor_clean, donor_noisy, clean = (random_rotations(rng, (8, 24)) for _ in range(3))
    donor_clean_root, donor_noisy_root, clean_root = (rng.normal(size=(8, 3)) for _ in range(3))
    same, same_root = transplant_error(donor_clean, donor_clean, donor_clean_root, donor_clean_root, clean, clean_root)
    np.testing.assert_allclose(same, clean, atol=1e-12)
    np.testing.assert_allclose(same_root, clean_root, atol=1e-12)
    own, own_root = transplant_error(
        donor_noisy, donor_clean, donor_noisy_root, donor_clean_root, donor_clean, donor_clean_root
    )
    np.testing.assert_allclose(own, donor_noisy, atol=1e-12)
    np.testing.assert_allclose(own_root, donor_noisy_root, atol=1e-12)


def test_the_roots_error_turns_with_the_heading_and_joint_errors_stay_local():
    rng = np.random.default_rng(1)
    donor_clean = random_rotations(rng, (4, 24))
    donor_clean[:, 0] = np.eye(3)  # the donor faces yaw 0
    tilt = Rotation.from_euler("x", 10, degrees=True).as_matrix()
    elbow = Rotation.from_euler("y", 25, degrees=True).as_matrix()
    donor_noisy = donor_clean.copy()
    donor_noisy[:, 0] = tilt @ donor_clean[:, 0]
    donor_noisy[:, 18] = elbow @ donor_clean[:, 18]
    donor_clean_root = np.zeros((4, 3))
    donor_noisy_root = donor_clean_root + [0.0, 1.0, 0.0]  # 1 m along +Y
    clean = random_rotations(rng, (4, 24))
    quarter = matrix_about_z(np.array(np.pi / 2))
    clean[:, 0] = quarter  # this window faces yaw +90 degrees
    noisy, noisy_root = transplant_error(
        donor_noisy, donor_clean, donor_noisy_root, donor_clean_root, clean, np.zeros((4, 3))
    )
    np.testing.assert_allclose(noisy_root, [[-1.0, 0.0, 0.0]] * 4, atol=1e-9)  # +Y turned by 90 degrees
    np.testing.assert_allclose(noisy[:, 0], quarter @ tilt @ quarter.T @ clean[:, 0], atol=1e-9)
    np.testing.assert_allclose(noisy[:, 18], elbow @ clean[:, 18], atol=1e-12)
    untouched = [j for j in range(1, 24) if j != 18]
    np.testing.assert_allclose(noisy[:, untouched], clean[:, untouched], atol=1e-12)


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """Example pairs (the donors) and a procedural motion library of 8 clips, 8 performers."""
    root = tmp_path_factory.mktemp("transplant")
    write_example_shard(root / "shards" / "shard-000000.h5", 12, num_frames=24, seed=4)
    library = MotionLibrary(root / "library", create=True)
    for clip in generate_library(8, seed=11, fps=30.0):
        library.add(clip, fingerprint=clip.clip_id, quality={}, save_index=False)
    library._save_index()
    return root


def local_angles(rot6d: np.ndarray, reference6d: np.ndarray) -> np.ndarray:
    """(T, J-1) angles, radians, between two windows' non-root local rotations."""
    a, b = rot6d_to_matrix(rot6d[:, 1:]), rot6d_to_matrix(reference6d[:, 1:])
    cos = (np.trace(np.swapaxes(a, -1, -2) @ b, axis1=-2, axis2=-1) - 1) / 2
    return np.arccos(np.clip(cos, -1, 1))


def test_transplanted_windows_carry_a_real_donors_error_over_library_motion(corpus):
    data = load_shards([corpus / "shards"])
    ids = [c.clip_id for c in data.clips]
    motion = load_clean_motion([corpus / "library"], data.fps, WINDOW, exclude_performers={"proc:11-3"})
    assert motion.left_out_performers == ["proc:11-3"] and len(motion.clips) == 7
    assert all(c.performer_id != "proc:11-3" for c in motion.clips)
    dataset = WindowDataset(data, ids, WINDOW, 8, 0.0, seed=5, clean_motion=motion, transplant_ratio=1.5)
    real = len(dataset.index)
    assert len(dataset) == real + round(1.5 * real) and dataset.transplants > 0
    donor_errors = [local_angles(dataset[i]["noisy_rot6d"].numpy(), dataset[i]["clean_rot6d"].numpy()) for i in range(real)]  # fmt: skip
    library_windows = [
        (c, s) for c in motion.clips for s in range(len(c.matrices) - WINDOW + 1)
    ]  # every start, whatever the stride
    for i in range(real, len(dataset), 3):
        item = {k: v.numpy() for k, v in dataset[i].items()}
        error = local_angles(item["noisy_rot6d"], item["clean_rot6d"])
        assert min(np.abs(error - d).max() for d in donor_errors) < 1e-3  # some real window's error, exactly
        clean_local = rot6d_to_matrix(item["clean_rot6d"][:, 1:])
        matches = [c for c, s in library_windows if np.abs(c.matrices[s : s + WINDOW, 1:] - clean_local).max() < 1e-5]
        assert matches, f"transplanted window {i}: its clean motion is no library window"
        np.testing.assert_allclose(item["rest_offsets"], matches[0].offsets, atol=1e-6)
        np.testing.assert_allclose(item["noisy_root"][0, :2], 0.0, atol=1e-5)  # canonical like a real window
    # A fresh draw every epoch, the same draw for the same epoch (a resumed run repeats it).
    first = dataset[real]["clean_rot6d"]
    dataset.epoch = 1
    assert not np.array_equal(first, dataset[real]["clean_rot6d"])
    dataset.epoch = 0
    assert np.array_equal(first, dataset[real]["clean_rot6d"])


def test_a_library_window_faces_the_camera_as_its_donor_did(corpus):
    from datagen.rotations import matrix_to_quat_wxyz
    from datagen.yaw import yaw_from_root_quat_wxyz

    data = load_shards([corpus / "shards"])
    ids = [c.clip_id for c in data.clips]
    motion = load_clean_motion([corpus / "library"], data.fps, WINDOW, exclude_performers=set())
    dataset = WindowDataset(data, ids, WINDOW, 8, 0.0, seed=5, clean_motion=motion, transplant_ratio=1.0)
    donor_yaws = {round(float(yaw_from_root_quat_wxyz(dataset.clips[k].clean_q[s, 0])), 6) for k, s in dataset.index}
    for i in range(len(dataset.index), len(dataset), 2):
        parts = dataset._transplanted_window(i)
        clean_yaw = float(yaw_from_root_quat_wxyz(matrix_to_quat_wxyz(parts["clean_root_rot"][0])))
        assert min(abs(np.angle(np.exp(1j * (clean_yaw - d)))) for d in donor_yaws) < 1e-5
        # Only the heading was turned: the pelvis's tilt (its up axis's height) is a library window's.
        tilt = parts["clean_root_rot"][:, 2, 2]
        assert any(
            np.abs(c.matrices[s : s + WINDOW, 0, 2, 2] - tilt).max() < 1e-9
            for c in motion.clips
            for s in range(len(c.matrices) - WINDOW + 1)
        )


def test_a_run_trains_with_transplanted_windows_and_bad_settings_are_named(corpus, tmp_path):
    base = PRESETS["tiny"]
    config = replace(
        base,
        data=replace(base.data, clean_motion=(str(corpus / "library"),), transplant_ratio=1.0),
        optim=replace(base.optim, max_steps=3, val_every=3),
    )
    summary = fit([corpus / "shards"], tmp_path / "run", config)
    assert summary["steps"] == 3
    (tmp_path / "bad.toml").write_text("[data]\ntransplant_ratio = 1.0\n")
    with pytest.raises(ConfigError, match=r"\[data\] transplant_ratio = 1.0: allowed 0 unless \[data\] clean_motion"):
        load_config("tiny", tmp_path / "bad.toml")
    (tmp_path / "nolib.toml").write_text(f'[data]\nclean_motion = ["{tmp_path}"]\ntransplant_ratio = 1.0\n')
    with pytest.raises(ValueError, match=rf"\[data\] clean_motion: {tmp_path}: not a motion library"):
        fit([corpus / "shards"], tmp_path / "run2", load_config("tiny", tmp_path / "nolib.toml"))
