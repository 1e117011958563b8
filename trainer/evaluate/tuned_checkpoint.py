"""What ``trainer tune-detail`` and ``trainer tune-heading`` share: a trained refiner and its run's shards
loaded for a tuning step, and the checkpoint written back with that step's result set."""

from __future__ import annotations

from pathlib import Path


def load_for_tuning(checkpoint: str | Path, shards: list, step: str):
    """``checkpoint`` (a file or run folder) and ``shards`` -> (state, Refiner, LoadedShards); a ValueError
    naming the checkpoint when it is a causal model, which streams frame by frame and so has no ``step``
    (e.g. "its detail cannot be tuned") to tune."""
    from trainer.checkpoint import load_checkpoint
    from trainer.refine.refiner import Refiner
    from trainer.train.dataset import load_shards

    state = load_checkpoint(checkpoint)
    refiner = Refiner.from_state(state)
    if refiner.causal:
        raise ValueError(f"{state['path']}: a causal model streams frame by frame; {step}")
    refusal = "refusing to tune on it (`datagen shards check` lists every bad shard; give --shards without it)"
    return state, refiner, load_shards(shards, refusal=refusal)


def write_tuned(state: dict, out: str | Path, **fields) -> None:
    """Write ``state`` (a loaded checkpoint) to ``out`` with ``fields`` (e.g. ``config``, ``detail_tuning``) set."""
    from trainer.checkpoint import save_state_atomic

    save_state_atomic({k: v for k, v in state.items() if k != "path"} | fields, Path(out))
