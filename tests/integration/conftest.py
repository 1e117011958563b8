"""What the refine tests share: an untrained (identity) run and a small pairs shard."""

import pytest

from datagen.shards import ShardWriter
from datagen.shards.example import example_clip
from tests.fixtures.runs import save_network
from trainer.config import PRESETS
from trainer.model import RefinerNetwork


@pytest.fixture(scope="module")
def identity_run(tmp_path_factory):
    return save_network(tmp_path_factory.mktemp("identity"), RefinerNetwork(PRESETS["tiny"].model), PRESETS["tiny"])


@pytest.fixture(scope="module")
def pairs_shard(tmp_path_factory):
    path = tmp_path_factory.mktemp("in") / "pairs.h5"
    with ShardWriter(path, fps=30.0) as writer:
        writer.add_clip(example_clip(0, num_frames=70, seed=3))
    return path
