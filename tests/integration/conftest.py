"""What the refine tests share: an untrained (identity) run and a small pairs shard."""

import pytest

from tests.fixtures.runs import save_network
from tests.fixtures.shards import write_example_shard
from trainer.config import PRESETS
from trainer.model import RefinerNetwork


@pytest.fixture(scope="module")
def identity_run(tmp_path_factory):
    return save_network(tmp_path_factory.mktemp("identity"), RefinerNetwork(PRESETS["tiny"].model), PRESETS["tiny"])


@pytest.fixture(scope="module")
def pairs_shard(tmp_path_factory):
    path = tmp_path_factory.mktemp("in") / "pairs.h5"
    write_example_shard(path, 1, num_frames=70, seed=3)
    return path
