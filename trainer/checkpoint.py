"""Checkpoints: ``RUN/checkpoints/step-NNNNNNNN.pt``, the previous one kept, ``latest`` naming the newest.

A checkpoint holds the model, optimiser and scheduler states, the step, the resolved
config, the skeleton, the split, the RNG state and the code version; it is written to a
temporary name and renamed, then ``latest`` is rewritten, so a killed run never leaves
a half-written checkpoint that looks finished. Every trainer command takes a run folder
(its latest checkpoint) or a checkpoint file.
"""

from __future__ import annotations

import os
from pathlib import Path

import torch

from datagen.atomic_file import write_text_atomic

KEEP = 2  # the newest and the one before it


def checkpoint_dir(run: Path) -> Path:
    return Path(run) / "checkpoints"


def save_checkpoint(run: Path, step: int, state: dict) -> Path:
    folder = checkpoint_dir(run)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"step-{step:08d}.pt"
    tmp = folder / f".{path.name}.{os.getpid()}.tmp"
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    write_text_atomic(folder / "latest", path.name + "\n")
    for old in sorted(folder.glob("step-*.pt"))[:-KEEP]:
        old.unlink()
    return path


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint file, or a run folder's latest checkpoint; a clear error otherwise."""
    path = Path(path)
    if path.is_file():
        return path
    if path.is_dir():
        latest = checkpoint_dir(path) / "latest"
        if not latest.is_file():
            raise FileNotFoundError(f"{path}: a folder without checkpoints/latest (not a training run, or one that "
                                    f"never saved a checkpoint)")
        target = checkpoint_dir(path) / latest.read_text().strip()
        if not target.is_file():
            raise FileNotFoundError(f"{latest}: names {target.name}, which is missing")
        return target
    raise FileNotFoundError(f"{path}: no such checkpoint file or run folder")


def load_checkpoint(path: str | Path) -> dict:
    file = resolve_checkpoint(path)
    try:
        state = torch.load(file, map_location="cpu", weights_only=False)
    except Exception as exc:  # a truncated or foreign file
        raise ValueError(f"{file}: not a readable checkpoint ({type(exc).__name__}: {exc})") from None
    missing = [k for k in ("model", "config", "step", "skeleton") if k not in state]
    if missing:
        raise ValueError(f"{file}: not a refiner checkpoint (missing {', '.join(missing)})")
    state["path"] = str(file)
    return state
