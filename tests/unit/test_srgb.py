"""The one sRGB transfer curve, and the stages that encode with it."""

import numpy as np
import pytest

from datagen.srgb import ENCODED_BREAK, LINEAR_BREAK, linear_to_srgb, srgb_to_linear


def test_known_values():
    np.testing.assert_allclose(linear_to_srgb(np.array([0.0, 1.0])), [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(srgb_to_linear(np.array([0.0, 1.0])), [0.0, 1.0], atol=1e-15)
    # At the break the linear toe and the power segment meet (to the standard's rounding).
    assert linear_to_srgb(np.array(LINEAR_BREAK)) == pytest.approx(12.92 * LINEAR_BREAK, abs=1e-15)
    assert 1.055 * LINEAR_BREAK ** (1 / 2.4) - 0.055 == pytest.approx(12.92 * LINEAR_BREAK, abs=1e-7)
    assert 12.92 * LINEAR_BREAK == pytest.approx(ENCODED_BREAK, abs=1e-6)
    # Mid-grey: linear 0.18 encodes to about 0.4614; encoded 0.5 is linear 0.2140.
    assert linear_to_srgb(np.array(0.18)) == pytest.approx(0.461356, abs=1e-6)
    assert srgb_to_linear(np.array(0.5)) == pytest.approx(0.214041, abs=1e-6)


def test_round_trip_monotone_and_clipped(rng):
    x = np.sort(rng.uniform(0.0, 1.0, 10_000))
    encoded = linear_to_srgb(x)
    assert np.all(np.diff(encoded) >= 0)
    np.testing.assert_allclose(srgb_to_linear(encoded), x, atol=1e-12)
    np.testing.assert_allclose(linear_to_srgb(srgb_to_linear(x)), x, atol=1e-12)
    np.testing.assert_allclose(linear_to_srgb(np.array([-0.5, 2.0])), [0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(srgb_to_linear(np.array([-0.5, 2.0])), [0.0, 1.0], atol=1e-15)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_float_dtype_kept_integers_give_float64(rng, dtype):
    x = rng.uniform(0, 1, (4, 5, 3)).astype(dtype)
    assert linear_to_srgb(x).dtype == dtype and srgb_to_linear(x).dtype == dtype
    assert linear_to_srgb(x).shape == (4, 5, 3)
    assert srgb_to_linear([0, 1]).dtype == np.float64


def test_render_display_and_hdri_tone_map_encode_with_the_curve(rng):
    from datagen.render.rendered_task import display_srgb
    from datagen.scene.hdri.bank_contact_sheet import tone_map

    linear = rng.uniform(-0.1, 1.2, (6, 8, 3)).astype(np.float32)
    shown = display_srgb(linear, "Standard")
    assert shown.dtype == np.float32
    np.testing.assert_array_equal(shown, linear_to_srgb(linear))
    hdr = rng.lognormal(0.0, 1.5, (16, 32, 3))
    mapped = tone_map(hdr, exposure=0.5)
    assert mapped.min() >= 0.0 and mapped.max() <= 1.0
    # Decoding gives back the tone-mapped linear values: Reinhard keeps each pixel's hue.
    decoded = srgb_to_linear(mapped)
    ratio = decoded / np.maximum(hdr, 1e-12)
    unclipped = decoded.max(-1) < 1.0
    np.testing.assert_allclose(
        ratio[unclipped], np.broadcast_to(ratio[unclipped][:, :1], (unclipped.sum(), 3)), rtol=1e-9
    )
