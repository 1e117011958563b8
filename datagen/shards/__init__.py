"""The shard stage: paired-motion HDF5 shards (schema v1), the contract between datagen and the
trainer. It owns the schema (:mod:`~datagen.shards.schema`), atomic writing, reading and
validation, what a shard holds, and the raw estimator's error on pairs
(:mod:`~datagen.shards.report`, :mod:`~datagen.shards.pair_errors`); it imports no other
stage. Behind ``datagen shards``. The contract is written out in docs/conventions.md.
"""

from datagen.categories import CATEGORIES
from datagen.shards.reader import ShardReader, read_shard
from datagen.shards.schema import (
    GRAVITY_MODES,
    SCHEMA_NAME,
    SCHEMA_VERSION,
    Camera,
    Clip,
    Motion,
    ShardError,
    ShardHeader,
)
from datagen.shards.validator import ShardProblem, ShardReport, find_shard_files, validate_shard
from datagen.shards.writer import ShardWriter, write_shard

__all__ = [
    "CATEGORIES", "GRAVITY_MODES", "SCHEMA_NAME", "SCHEMA_VERSION", "Camera", "Clip",
    "Motion", "ShardError", "ShardHeader", "ShardProblem", "ShardReader", "ShardReport",
    "ShardWriter", "find_shard_files", "read_shard", "validate_shard", "write_shard",
]  # fmt: skip
