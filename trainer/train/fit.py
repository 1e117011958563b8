"""The training loop: ``trainer fit``.

AdamW, a linear warm-up of ``[optim] warmup_steps`` (at most a tenth of a short run) then
cosine decay to 0, gradient clipping, bf16 autocast on CUDA (fp32 on CPU). Each epoch
visits the training windows in an order drawn from (seed, epoch), so a resumed run
continues exactly where the interrupted one was. ``RUN/`` gets ``config.json``,
``split.json``, ``metrics.jsonl`` (one JSON object per logged step: ``step``, ``loss``,
each term, ``lr``, ``grad_norm``; validation rows carry ``"split": "val"``),
``tensorboard/`` and ``checkpoints/``. Under ``torchrun`` (``WORLD_SIZE`` > 1) it trains
data-parallel (gloo on CPU, nccl on GPU); rank 0 writes.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch

from datagen.atomic_file import write_text_atomic
from datagen.version import code_version
from trainer.checkpoint import load_checkpoint, load_resumable, save_checkpoint
from trainer.config import TrainConfig
from trainer.model import RefinerNetwork, parameter_count
from trainer.train.dataset import WindowDataset, load_shards
from trainer.train.losses import TERMS, refiner_loss
from trainer.train.split import split_clips


def warmup_for(config: TrainConfig, total_steps: int) -> int:
    return max(1, min(config.optim.warmup_steps, total_steps // 10))


def lr_factor(step: int, warmup: int, total: int) -> float:
    if step < warmup:
        return (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def _collate(items: list[dict]) -> dict:
    return {k: torch.stack([it[k] for it in items]) for k in items[0]}


def _distributed() -> tuple[int, int]:
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    rank = torch.distributed.get_rank() if world > 1 else 0
    return rank, world


def window_mpjpe(rot6d: torch.Tensor, root: torch.Tensor, batch: dict, fps: float) -> float:
    """MPJPE (mm) of windows (B, T, J, 6) and (B, T, 3) against the batch's clean windows, by
    :func:`datagen.metrics.clip_metrics` (the error ``trainer eval`` and ``datagen shards report`` give)."""
    from datagen.metrics import clip_metrics
    from datagen.rotations import rot6d_to_quat_wxyz

    as_numpy = lambda t: t.detach().double().cpu().numpy()  # noqa: E731
    return clip_metrics(
        rot6d_to_quat_wxyz(as_numpy(rot6d)),
        as_numpy(root),
        rot6d_to_quat_wxyz(as_numpy(batch["clean_rot6d"])),
        as_numpy(batch["clean_root"]),
        as_numpy(batch["rest_offsets"]),
        fps,
        ("mpjpe_mm",),
    )["mpjpe_mm"]


@torch.no_grad()
def evaluate(model, dataset: WindowDataset, parents, weights, batch_size: int, device, fps: float) -> dict:
    """Loss terms and root-aligned MPJPE (mm) of the refined and of the raw noisy stream."""
    model.eval()
    sums, count = {t: 0.0 for t in (*TERMS, "loss", "mpjpe_mm", "raw_mpjpe_mm")}, 0
    for start in range(0, len(dataset), batch_size):
        batch = _collate([dataset[i] for i in range(start, min(start + batch_size, len(dataset)))])
        batch = {k: v.to(device) for k, v in batch.items()}
        rot, root = model(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"])
        total, terms = refiner_loss(rot, root, batch, weights, parents)
        sums["mpjpe_mm"] += window_mpjpe(rot, root, batch, fps) * len(rot)
        sums["raw_mpjpe_mm"] += window_mpjpe(batch["noisy_rot6d"], batch["noisy_root"], batch, fps) * len(rot)
        for name, value in terms.items():
            sums[name] += value.item() * len(rot)
        sums["loss"] += total.item() * len(rot)
        count += len(rot)
    model.train()
    return {k: v / max(count, 1) for k, v in sums.items()}


def fit(
    shards: list,
    run: str | Path,
    config: TrainConfig,
    resume: bool = False,
    init: str | Path | None = None,
    max_steps: int | None = None,
    on_step: Callable[[int, int, dict], None] | None = None,
    bad_shards: str | None = None,
) -> dict:
    """Train a refiner on ``shards`` into ``run``; returns a summary.

    ``max_steps`` (``--max-steps``) overrides the run length; 0 writes the untrained
    (identity) checkpoint. A resumed run keeps the length it started with. ``bad_shards``
    ("refuse" or "skip") overrides ``[data] bad_shards``, a resumed run's too.
    """
    run = Path(run)
    rank, world = _distributed()
    device = (
        torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0))) if torch.cuda.is_available() else torch.device("cpu")
    )

    def warn(message: str) -> None:  # said once, by the first process
        if rank == 0:
            print(f"trainer: warning: {message}", file=sys.stderr)

    state = None
    if resume:
        state = load_resumable(run, warn)
        config = TrainConfig.from_dict(state["config"], f"{state['path']} (config)")
    elif (run / "checkpoints" / "latest").exists():
        raise ValueError(f"{run}: already holds a training run; pass --resume to continue it or choose another --out")
    data = load_shards(shards, bad_shards or config.data.bad_shards, warn=warn)
    if state is not None:
        split = state["split"]
    else:
        split = split_clips(
            [c.clip_id for c in data.clips],
            [c.subject_id for c in data.clips],
            [c.performer_id for c in data.clips],
            [c.num_frames for c in data.clips],
            config.data.split,
            config.data.split_seed,
        )
    train_ids = set(split["train"])
    train_identities = {
        "subjects": sorted({c.subject_id for c in data.clips if c.clip_id in train_ids}),
        "performers": sorted({c.performer_id for c in data.clips if c.clip_id in train_ids}),
    }
    d, o = config.data, config.optim
    train = WindowDataset(data, split["train"], d.window, d.stride, d.mirror_probability, seed=o.seed)
    val = WindowDataset(data, split["val"], d.window, d.stride)
    for name, dataset in (("training", train), ("validation", val)):
        if dataset.skipped_short and rank == 0:  # said at the start, not only in the summary
            print(
                f"trainer: {len(dataset.skipped_short)} {name} clips are shorter than the {d.window}-frame window "
                f"and are skipped ([data] window)",
                file=sys.stderr,
            )
    if len(val) == 0 and split["val"] and rank == 0:
        print("trainer: no validation windows: validation is skipped", file=sys.stderr)
    if len(train) == 0:
        raise ValueError(
            f"no training windows: {len(split['train'])} training clips, {len(train.skipped_short)} of "
            f"them shorter than the {d.window}-frame window ([data] window)"
        )
    torch.manual_seed(o.seed)
    model = RefinerNetwork(config.model, num_joints=len(data.parents)).to(device)
    if init is not None and state is None:
        model.load_state_dict(load_checkpoint(init)["model"])
    optimizer = torch.optim.AdamW(model.parameters(), lr=o.learning_rate, weight_decay=o.weight_decay)
    per_step = o.batch_size * world
    steps_per_epoch = math.ceil(len(train) / per_step)
    total = max_steps if max_steps is not None else (o.max_steps if o.max_steps > 0 else o.epochs * steps_per_epoch)
    if state is not None:
        total = int(state.get("total_steps", total))
    warmup = warmup_for(config, total)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: lr_factor(s, warmup, total))
    step = 0
    if state is not None:
        model.load_state_dict(state["model"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        step = int(state["step"])
        torch.set_rng_state(state["rng"]["torch"])
    wrapped = torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model
    parents = data.parents
    writer = None
    if rank == 0:
        run.mkdir(parents=True, exist_ok=True)
        write_text_atomic(run / "config.json", json.dumps(config.to_dict(), indent=1) + "\n")
        write_text_atomic(run / "split.json", json.dumps(split, indent=1) + "\n")
        metrics_path = run / "metrics.jsonl"
        if state is not None and metrics_path.is_file():  # rows past the checkpoint are redone
            kept = [line for line in metrics_path.read_text().splitlines() if line and json.loads(line)["step"] <= step]
            write_text_atomic(metrics_path, "".join(line + "\n" for line in kept))
        metrics = open(metrics_path, "a")
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(run / "tensorboard"))

    def checkpoint(at: int) -> None:
        if rank != 0:
            return
        save_checkpoint(
            run,
            at,
            {
                "model": model.state_dict(),
                "optimizer": optimizer.state_dict(),
                "scheduler": scheduler.state_dict(),
                "step": at,
                "config": config.to_dict(),
                "split": split,
                "fps": data.fps,
                "code_version": code_version(),
                "skeleton": {
                    "name": data.skeleton,
                    "parents": list(parents),
                    "mirror_indices": list(data.mirror_indices),
                },
                "rng": {"torch": torch.get_rng_state()},
                "parameters": parameter_count(model),
                "total_steps": total,
                "train_identities": train_identities,
            },
        )

    def log(row: dict) -> None:
        if rank != 0:
            return
        metrics.write(json.dumps(row) + "\n")
        metrics.flush()
        for key, value in row.items():
            if isinstance(value, (int, float)) and key != "step":
                writer.add_scalar(f"{row.get('split', 'train')}/{key}", value, row["step"])

    autocast = (
        torch.autocast("cuda", dtype=torch.bfloat16) if device.type == "cuda" else torch.autocast("cpu", enabled=False)
    )
    started, samples = time.perf_counter(), 0
    if total == 0:
        checkpoint(0)
    model.train()
    while step < total:
        epoch, position = divmod(step, steps_per_epoch)
        train.epoch = epoch
        order = torch.randperm(len(train), generator=torch.Generator().manual_seed(o.seed * 100_003 + epoch)).tolist()
        for index in range(position, steps_per_epoch):
            if step >= total:
                break
            chunk = order[index * per_step : (index + 1) * per_step][rank::world]
            batch = {k: v.to(device) for k, v in _collate([train[i] for i in chunk]).items()}
            with autocast:
                rot, root = wrapped(batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"])
            loss, terms = refiner_loss(rot, root, batch, config.loss, parents)
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(model.parameters(), o.grad_clip)
            optimizer.step()
            scheduler.step()
            step += 1
            samples += len(chunk) * world
            row = {
                "step": step,
                "epoch": epoch,
                "loss": loss.item(),
                **{k: v.item() for k, v in terms.items()},
                "lr": optimizer.param_groups[0]["lr"],
                "grad_norm": float(grad_norm),
            }
            if step % o.log_every == 0 or step == total:
                log(row)
            if len(val) and (step % o.val_every == 0 or step == total):
                log(
                    {
                        "step": step,
                        "split": "val",
                        **evaluate(model, val, parents, config.loss, o.batch_size, device, data.fps),
                    }
                )
            if step % o.checkpoint_every == 0 or step == total:
                checkpoint(step)
            if on_step and rank == 0:
                on_step(step, total, row)
    seconds = time.perf_counter() - started
    if rank == 0:
        metrics.close()
        writer.close()
    return {
        "run": str(run),
        "steps": step,
        "total_steps": total,
        "train_windows": len(train),
        "val_windows": len(val),
        "train_clips": len(split["train"]),
        "val_clips": len(split["val"]),
        "test_clips": len(split["test"]),
        "skipped_short_clips": len(train.skipped_short),
        "parameters": parameter_count(model),
        "samples_per_s": samples / seconds if seconds > 0 and samples else None,
        "seconds": seconds,
        "warmup_steps": warmup,
        "bad_shards_skipped": data.bad_shards,
    }
