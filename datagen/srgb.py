"""The sRGB transfer curve (IEC 61966-2-1) between linear light and display-encoded values.

Both directions clip to [0, 1] first and keep a float input's dtype (float32 stays
float32; integers and lists give float64). Primaries are untouched: linear sRGB is
linear Rec.709.
"""

from __future__ import annotations

import numpy as np

# Where the curve's linear toe meets its power segment, on each side of the encoding.
LINEAR_BREAK = 0.0031308
ENCODED_BREAK = 0.04045


def _clipped_float(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x)
    if not np.issubdtype(x.dtype, np.floating):
        x = x.astype(np.float64)
    return np.clip(x, 0.0, 1.0)


def linear_to_srgb(linear: np.ndarray) -> np.ndarray:
    """(...) linear RGB -> (...) display sRGB, both in [0, 1]."""
    c = _clipped_float(linear)
    return np.where(c <= LINEAR_BREAK, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def srgb_to_linear(srgb: np.ndarray) -> np.ndarray:
    """(...) display sRGB -> (...) linear RGB, both in [0, 1]."""
    c = _clipped_float(srgb)
    return np.where(c <= ENCODED_BREAK, c / 12.92, np.power((c + 0.055) / 1.055, 2.4))
