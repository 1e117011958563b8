"""Checkpoints: ``RUN/checkpoints/step-NNNNNNNN.pt``, the previous one kept, ``latest`` naming the newest,
and ``best.pt``, the one with the lowest validation MPJPE so far (selected on the validation split only).

A checkpoint holds the model, optimiser and scheduler states, the step, the resolved
config, the skeleton, the split, the RNG state and the code version; it is written to a
temporary name and renamed, then ``latest`` is rewritten, so a killed run never leaves
a half-written checkpoint that looks finished. Every trainer command takes a run folder
(its latest checkpoint), a folder ``trainer ship`` wrote (its ``refiner.pt``, as in
``trainer/shipped_model``) or a checkpoint file. Resuming falls back to the kept previous
checkpoint when the latest one cannot be read (a disk fault after the rename), saying so.
Each checkpoint carries a SHA-256 of its whole contents (``sha256``): torch does not check
stored tensor bytes, so without it a flipped byte would load as silently different weights.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import torch

from datagen.atomic_file import temporary_sibling, write_text_atomic
from trainer.shipped_model import CHECKPOINT_NAME as SHIPPED_NAME  # refiner.pt, what `trainer ship` writes

KEEP = 2  # the newest and the one before it


def checkpoint_dir(run: Path) -> Path:
    return Path(run) / "checkpoints"


def contents_digest(state) -> str:
    """SHA-256 over every tensor's bytes and every other value of a checkpoint's state, in order."""
    h = hashlib.sha256()

    def walk(obj) -> None:
        if isinstance(obj, torch.Tensor):
            t = obj.detach().cpu().contiguous()
            h.update(f"T{t.dtype}{tuple(t.shape)}".encode())
            h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())
        elif isinstance(obj, np.ndarray):
            h.update(f"A{obj.dtype.str}{obj.shape}".encode())
            h.update(np.ascontiguousarray(obj).tobytes())
        elif isinstance(obj, dict):
            h.update(b"{")
            for key, value in obj.items():
                walk(key)
                walk(value)
        elif isinstance(obj, (list, tuple)):
            h.update(b"[")
            for value in obj:
                walk(value)
        else:
            h.update(repr(obj).encode())

    walk(state)
    return h.hexdigest()


def save_state_atomic(state: dict, path: Path) -> Path:
    """``torch.save`` of ``state`` with its SHA-256 (:func:`contents_digest`) added, to a hidden
    temporary name renamed to ``path`` when complete."""
    state = {**state, "sha256": contents_digest(state)}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_sibling(path)
    try:
        torch.save(state, tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def save_checkpoint(run: Path, step: int, state: dict) -> Path:
    folder = checkpoint_dir(run)
    path = folder / f"step-{step:08d}.pt"
    try:
        save_state_atomic(state, path)
    except (OSError, RuntimeError) as exc:  # torch reports a full disk as RuntimeError from its zip writer
        latest = folder / "latest"
        kept = latest.read_text().strip() if latest.is_file() else None
        raise OSError(
            f"{path}: could not write the step-{step} checkpoint ({exc}); "
            + (f"{kept} is intact and `latest` still names it" if kept else "no earlier checkpoint")
        ) from None
    write_text_atomic(folder / "latest", path.name + "\n")
    for old in sorted(folder.glob("step-*.pt"))[:-KEEP]:
        old.unlink()
    return path


BEST = "best.pt"


def save_best_checkpoint(run: Path, state: dict) -> Path:
    """``RUN/checkpoints/best.pt``: written to a temporary name and renamed, like every checkpoint."""
    return save_state_atomic(state, checkpoint_dir(run) / BEST)


def resolve_checkpoint(path: str | Path) -> Path:
    """A checkpoint file, a run folder's latest checkpoint, or the ``refiner.pt`` of a folder ``trainer ship``
    wrote (``trainer/shipped_model``); a clear error otherwise."""
    path = Path(path)
    if path.is_file():
        return path
    if path.is_dir():
        latest = checkpoint_dir(path) / "latest"
        if not latest.is_file() and (path / SHIPPED_NAME).is_file():  # a shipped model's folder (trainer ship)
            return path / SHIPPED_NAME
        if not latest.is_file():
            raise FileNotFoundError(
                f"{path}: a folder with neither checkpoints/latest (a training run's) nor {SHIPPED_NAME} (a shipped "
                f"model's): not a run, or a run that never saved a checkpoint"
            )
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
    if not isinstance(state, dict):
        raise ValueError(f"{file}: not a refiner checkpoint (holds a {type(state).__name__})")
    digest = state.pop("sha256", None)  # checkpoints from before the checksum have none
    if digest is not None and digest != contents_digest(state):
        raise ValueError(f"{file}: damaged: its contents do not match the SHA-256 written with it")
    missing = [k for k in ("config", "step", "skeleton") if k not in state]
    if "model" not in state and "members" not in state:  # one run's weights, or an ensemble's (trainer.ensemble)
        missing.insert(0, "model")
    if missing:
        raise ValueError(f"{file}: not a refiner checkpoint (missing {', '.join(missing)})")
    state["path"] = str(file)
    return state


def load_resumable(run: str | Path, warn) -> dict:
    """The run's latest readable checkpoint, newest first; ``warn(message)`` for each one skipped."""
    run = Path(run)
    try:
        return load_checkpoint(run)
    except (ValueError, FileNotFoundError) as exc:
        try:
            failed = resolve_checkpoint(run)
        except FileNotFoundError:  # `latest` missing or naming a missing file
            failed = None
        older = [p for p in sorted(checkpoint_dir(run).glob("step-*.pt"), reverse=True) if p != failed]
        if not older:
            raise
        first_error = exc
    for path in older:
        try:
            state = load_checkpoint(path)
        except ValueError as exc:
            warn(f"{exc}; trying the one before it")
            continue
        warn(f"{first_error}; resuming from {path.name} instead")
        return state
    raise ValueError(f"{run}: no readable checkpoint to resume from ({first_error})")
