"""Pytest fixtures for every tier: a seeded RNG, the golden FK file, ../shared (skipped when absent)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests.fixtures import GOLDEN_FK, SHARED_DIR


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


def pytest_collection_modifyitems(config, items):
    """A test that reads ../shared must say so (``needs_shared``), so that it can be deselected."""
    unmarked = [item.nodeid for item in items if "shared_dir" in getattr(item, "fixturenames", ()) and
                item.get_closest_marker("needs_shared") is None]  # fmt: skip
    if unmarked:
        raise pytest.UsageError(f"tests use shared_dir without @pytest.mark.needs_shared: {', '.join(unmarked)}")
