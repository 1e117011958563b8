"""The occlusion ramp of the noise model: a centred moving average over time, edges held."""

import numpy as np
import pytest

from datagen.simulate.noise_model import OCCLUSION_RAMP_FRAMES, _occlusion_scale_per_frame


def per_joint_convolution(low: np.ndarray, occluded_scale: np.ndarray) -> np.ndarray:
    """The ramp as a box kernel convolved joint by joint over the edge-padded track."""
    scale = np.where(low, occluded_scale, 1.0)
    if len(scale) < OCCLUSION_RAMP_FRAMES:
        return scale
    kernel = np.ones(OCCLUSION_RAMP_FRAMES) / OCCLUSION_RAMP_FRAMES
    padded = np.pad(scale, ((OCCLUSION_RAMP_FRAMES // 2,) * 2, (0, 0)), mode="edge")
    return np.stack([np.convolve(padded[:, j], kernel, mode="valid") for j in range(scale.shape[1])], 1)


@pytest.mark.parametrize("frames", [1, 4, 5, 6, 31, 400])
def test_equals_the_per_joint_convolution_on_random_occlusion(rng, frames):
    for rate in (0.05, 0.3, 0.8):
        low = rng.random((frames, 24)) < rate
        occluded_scale = rng.uniform(1.0, 6.0, 24)
        got = _occlusion_scale_per_frame(low, occluded_scale)
        assert got.shape == (frames, 24)
        np.testing.assert_allclose(got, per_joint_convolution(low, occluded_scale), rtol=0, atol=1e-12)


def test_a_lone_occluded_frame_ramps_over_the_window():
    low = np.zeros((11, 1), bool)
    low[5] = True
    got = _occlusion_scale_per_frame(low, np.array([6.0]))[:, 0]
    ramp = np.ones(11)
    ramp[3:8] = 1.0 + 5.0 / OCCLUSION_RAMP_FRAMES  # 5 extra spread evenly over the 5 frames around it
    np.testing.assert_allclose(got, ramp, atol=1e-12)


def test_short_clips_keep_their_steps():
    low = np.array([[True], [False], [True]])
    np.testing.assert_array_equal(_occlusion_scale_per_frame(low, np.array([3.0]))[:, 0], [3.0, 1.0, 3.0])
