"""Shared fixtures: seeded RNG, random rotations, the golden FK file, ../shared."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_DIR = REPO_ROOT.parent / "shared"
GOLDEN_FK = Path(__file__).with_name("golden") / "fk_golden.json"


def random_quat_wxyz(rng: np.random.Generator, shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """(*shape, 4) uniformly random unit quat_wxyz."""
    n = int(np.prod(shape)) if shape else 1
    xyzw = Rotation.random(n, random_state=int(rng.integers(2**31))).as_quat()
    return xyzw[:, [3, 0, 1, 2]].reshape(*shape, 4).astype(dtype)


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def golden_fk() -> dict:
    return json.loads(GOLDEN_FK.read_text())


@pytest.fixture(scope="session")
def shared_dir() -> Path:
    if not SHARED_DIR.is_dir():
        pytest.skip(f"{SHARED_DIR} is absent (a fresh clone has no ../shared); CI provides it")
    return SHARED_DIR
