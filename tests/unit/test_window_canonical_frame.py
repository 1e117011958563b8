"""Training windows built on datagen.yaw / datagen.mirror / datagen.rotations are the windows the
trainer's own hand-built turn, 6D columns and 6D mirror table gave (kept here as the reference)."""

from dataclasses import replace

import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.metrics import foot_contacts
from datagen.rotations import quat_wxyz_to_matrix, quat_wxyz_to_rot6d
from datagen.shards.example import example_clip
from datagen.shards.writer import ShardWriter
from datagen.yaw import rotate_about_z, yaw_from_root_quat_wxyz
from trainer.train.dataset import WindowDataset, load_shards

REFERENCE_MIRROR_6D = np.array([1, -1, -1, -1, 1, 1], dtype=np.float32)


def reference_window(dataset: WindowDataset, i: int) -> dict[str, np.ndarray]:
    """Window ``i`` as the trainer built it by hand: its own z-rotation, 6D columns and mirror signs."""
    k, start = dataset.index[i]
    clip = dataset.clips[k]
    w = slice(start, start + dataset.window)
    angle = -float(yaw_from_root_quat_wxyz(clip.noisy_q[start, 0]))
    c, s = np.cos(angle), np.sin(angle)
    turn = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = {}
    for stream in ("noisy", "clean"):
        q = getattr(clip, f"{stream}_q")
        rot6d = quat_wxyz_to_rot6d(q).astype(np.float32)[w].copy()
        turned = turn @ quat_wxyz_to_matrix(q[:, 0])[w]
        rot6d[:, 0] = np.concatenate([turned[:, :, 0], turned[:, :, 1]], axis=-1)
        out[f"{stream}_rot6d"], out[f"{stream}_root"] = rot6d, getattr(clip, f"{stream}_root")[w] @ turn.T
    shift = np.array([out["noisy_root"][0, 0], out["noisy_root"][0, 1], 0.0])
    out["noisy_root"], out["clean_root"] = out["noisy_root"] - shift, out["clean_root"] - shift
    out["confidence"], out["rest_offsets"], out["canonical_offsets"] = (
        clip.confidence[w],
        clip.rest_offsets,
        clip.canonical_offsets,
    )
    # The contact head's target: the clean motion's foot contacts over the whole clip, windowed.
    clean_positions = forward_kinematics(clip.clean_q, clip.rest_offsets, clip.clean_root).positions
    out["clean_contact"] = foot_contacts(clean_positions, 30.0)[w].astype(np.float32)
    out["camera_view"] = np.array([-s, c])  # the turned +Y: where the camera looks, in the window's frame
    if dataset.mirror_probability > 0:
        rng = np.random.default_rng([dataset.seed, dataset.epoch, i])
        if rng.random() < dataset.mirror_probability:
            m = dataset.mirror_indices
            for stream in ("noisy", "clean"):
                out[f"{stream}_rot6d"] = out[f"{stream}_rot6d"][:, m] * REFERENCE_MIRROR_6D
                out[f"{stream}_root"] = out[f"{stream}_root"] * [-1.0, 1.0, 1.0]
            out["confidence"] = out["confidence"][:, m]
            out["clean_contact"] = out["clean_contact"][:, [1, 0]]
            out["camera_view"] = out["camera_view"] * [-1.0, 1.0]
            for name in ("rest_offsets", "canonical_offsets"):
                out[name] = out[name][m] * [-1.0, 1.0, 1.0]
    return {k: v.astype(np.float32) for k, v in out.items()}


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    """Example clips turned to many headings and moved off the origin."""
    path = tmp_path_factory.mktemp("windows") / "s.h5"
    with ShardWriter(path, fps=30.0) as writer:
        for i in range(6):
            clip = example_clip(i, num_frames=40, seed=3)
            angle, offset = 1.3 * i - 3.0, [1.5 - i, 2.0, 0.0]
            nq, nr = rotate_about_z(clip.noisy.rotations_quat_wxyz, clip.noisy.root_translation, angle)
            cq, cr = rotate_about_z(clip.clean.rotations_quat_wxyz, clip.clean.root_translation, angle)
            writer.add_clip(
                replace(
                    clip,
                    noisy=replace(clip.noisy, rotations_quat_wxyz=nq, root_translation=nr + offset),
                    clean=replace(clip.clean, rotations_quat_wxyz=cq, root_translation=cr + offset),
                )
            )
    return load_shards([path])


@pytest.mark.parametrize(
    "kwargs",
    [
        {"window": 16, "stride": 8},
        {"window": 16, "stride": 8, "mirror_probability": 1.0},
        {"window": 12, "stride": 5, "mirror_probability": 0.5, "seed": 7},
    ],
)
def test_windows_match_the_hand_built_reference(data, kwargs):
    dataset = WindowDataset(data, [c.clip_id for c in data.clips], **kwargs)
    assert len(dataset) > 10
    for epoch in (0, 3):
        dataset.epoch = epoch
        for i in range(len(dataset)):
            got, want = dataset[i], reference_window(dataset, i)
            assert set(got) == set(want)
            for name, value in want.items():
                np.testing.assert_allclose(got[name].numpy(), value, atol=1e-6, rtol=0, err_msg=f"{i} {name}")
