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
import shutil
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TextIO

import torch

from datagen.atomic_file import write_text_atomic
from datagen.metrics import clip_metrics
from datagen.rotations import rot6d_to_quat_wxyz
from datagen.version import code_version
from trainer.checkpoint import (
    BEST,
    checkpoint_dir,
    load_checkpoint,
    load_resumable,
    save_best_checkpoint,
    save_checkpoint,
)
from trainer.config import TrainConfig, config_differences
from trainer.model import RefinerNetwork, parameter_count
from trainer.shipped_model import machine_description
from trainer.train.dataset import LoadedShards, WindowDataset, collate, load_shards
from trainer.train.error_transplant import load_clean_motion
from trainer.train.losses import CONTACT_TERM, SPEED_TERM, TERMS, refiner_loss
from trainer.train.split import split_clips

if TYPE_CHECKING:
    from torch.utils.tensorboard import SummaryWriter


def fit(
    shards: list,
    run: str | Path,
    config: TrainConfig,
    resume: bool = False,
    init: str | Path | None = None,
    max_steps: int | None = None,
    on_step: Callable[[int, int, dict], None] | None = None,
    bad_shards: str | None = None,
    max_minutes: float | None = None,
    resume_recipe_given: bool = False,
) -> dict:
    """Train a refiner on ``shards`` into ``run``; returns a summary.

    ``max_steps`` (``--max-steps``) overrides the run length; 0 writes the untrained
    (identity) checkpoint. A resumed run keeps the length it started with. ``bad_shards``
    ("refuse" or "skip") overrides ``[data] bad_shards``, a resumed run's too. ``max_minutes``
    (``--max-minutes``, or ``[optim] max_minutes``) sizes a new run by time: after its first
    steps it shortens the run to the steps that fit, the schedule following the new length.
    A resume keeps the run's config; with ``resume_recipe_given`` (``--preset``/``--config`` on the
    command line) ``config`` must be that config, else it is refused naming what differs.
    """
    run = Path(run)
    rank, world = join_process_group()
    warn = lambda message: tell(rank, f"warning: {message}")
    state = resume_or_start(run, resume, warn)
    if state is not None:
        resumed = TrainConfig.from_dict(state["config"], f"{state['path']} (config)")
        if resume_recipe_given and resumed != config:
            differences = config_differences(resumed, config)
            raise ValueError(
                f"{run}: --resume continues the run with its own config, and --preset/--config make another "
                f"(the run's {'; '.join(differences[:3])}{'; ...' if len(differences) > 3 else ''}): drop them to "
                f"resume, or give another --out for a new run (--init {run} starts it from these weights, for the same "
                f"[model] shape)"
            )
        config = resumed
    data = load_shards(shards, bad_shards or config.data.bad_shards, warn=warn)
    split = state["split"] if state is not None else split_by_identity(data, config)
    if state is not None:
        check_resumed_clips(run, data, split, warn)
    t = start_training(run, config, data, split, state, init, max_steps, rank, world)
    if state is not None and max_steps is not None and max_steps != t.total:
        warn(f"--max-steps {max_steps} ignored: a resumed run keeps its length ({t.total} steps); to train "
             f"further, start a new run from its weights (--init {run})")  # fmt: skip
    if state is not None and max_minutes is not None:
        warn(f"--max-minutes {max_minutes:g} ignored: a resumed run keeps the length its first start set "
             f"({t.total} steps)")  # fmt: skip
    o = config.optim
    with open_run_folder(t, resumed_at=None if state is None else t.step) as log:
        started, samples = time.perf_counter(), 0
        if t.total == 0:
            write_checkpoint(t)
        t.model.train()
        trained_before = t.train_seconds
        budget_s = 60.0 * (max_minutes if max_minutes is not None else o.max_minutes)
        for epoch, windows in training_batches(t):
            row = train_step(t, windows, epoch)
            t.train_seconds = trained_before + time.perf_counter() - started
            if budget_s > 0 and state is None and t.step == TIMING_STEPS:
                fit_to_time(t, budget_s)
            samples += len(windows) * world
            if due(t, o.log_every):
                log.log_step(row)
            stop = False
            if len(t.val) and due(t, o.val_every):
                scores = validate(t)
                log.log_step({"step": t.step, "split": "val", **scores})
                stop = keep_if_best(t, scores["mpjpe_mm"])
            if stop:
                t.total = t.step  # the run is finished here: a resume has nothing left to do
            if due(t, o.checkpoint_every) or stop:
                write_checkpoint(t)
            if on_step and rank == 0:
                on_step(t.step, t.total, row)
            if stop:
                tell(rank, f"stopping early at step {t.step}: no lower validation MPJPE in {o.early_stop_patience} "
                     f"validations (best {t.best['mpjpe_mm']:.2f} mm at step {t.best['step']}, RUN/checkpoints/best.pt)")  # fmt: skip
                break
        seconds = time.perf_counter() - started
    return summary(t, samples, seconds)


# ---------------------------------------------------------------------------------------
# Setting up


@dataclass
class Training:
    """One run while it trains: its data, model, optimiser and where it stands."""

    run: Path
    config: TrainConfig
    data: LoadedShards
    split: dict[str, list[str]]
    train_identities: dict[str, list[str]]  # subjects and performers of the training clips
    train: WindowDataset
    val: WindowDataset
    model: RefinerNetwork
    wrapped: torch.nn.Module  # the model, DistributedDataParallel under torchrun
    ema: torch.optim.swa_utils.AveragedModel | None  # the weights' moving average ([optim] ema_decay)
    optimizer: torch.optim.Optimizer
    scheduler: torch.optim.lr_scheduler.LambdaLR
    warmup: int
    total: int  # steps of the whole run
    step: int  # steps done
    steps_per_epoch: int
    windows_per_step: int  # over all processes
    rank: int
    world: int
    device: torch.device
    # the lowest validation MPJPE so far: {"mpjpe_mm", "step", "since"} (validations since it)
    best: dict = field(default_factory=lambda: {"mpjpe_mm": None, "step": None, "since": 0})
    train_seconds: float = 0.0  # wall time spent training, over every resume


def join_process_group() -> tuple[int, int]:
    """(rank, world size): under torchrun (``WORLD_SIZE`` > 1) this process joins the group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world > 1 and not torch.distributed.is_initialized():
        torch.distributed.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    rank = torch.distributed.get_rank() if world > 1 else 0
    return rank, world


def tell(rank: int, message: str) -> None:
    """``message`` on stderr, said once: by the first process."""
    if rank == 0:
        print(f"trainer: {message}", file=sys.stderr)


def resume_or_start(run: Path, resume: bool, warn: Callable[[str], None]) -> dict | None:
    """The checkpoint to resume from, or None for a new run (refused where a run already is; said where
    an earlier start stopped before its first checkpoint, whose logs the new run replaces)."""
    if resume:
        return load_resumable(run, warn)
    folder = run / "checkpoints"
    if (folder / "latest").exists() or any(folder.glob("step-*.pt")):
        raise ValueError(f"{run}: already holds a training run; pass --resume to continue it or choose another --out")
    left = [name for name in ("metrics.jsonl", "tensorboard", f"checkpoints/{BEST}") if (run / name).exists()]
    if left:
        warn(f"{run}: an earlier start stopped before its first checkpoint; training starts over, replacing its "
             f"{', '.join(left)}")  # fmt: skip
    return None


def check_resumed_clips(run: Path, data: LoadedShards, split: dict, warn: Callable[[str], None]) -> None:
    """A resumed run needs every training and validation clip it was split with (else it would go on
    silently on fewer, or say it has no windows); clips its split never saw are said and left out."""
    loaded = {c.clip_id for c in data.clips}
    needed = [c for c in (*split["train"], *split["val"]) if c not in loaded]
    if needed:
        raise ValueError(
            f"{run}: these shards lack {len(needed)} of the run's {len(split['train']) + len(split['val'])} "
            f"training and validation clips (e.g. {needed[0]}): resume with the shards it was trained from "
            f"({run / 'split.json'} lists its clips)"
        )
    unsplit = len(loaded - {c for part in split.values() for c in part})
    if unsplit:
        warn(f"{unsplit} clips of these shards are not in the run's split (it was made without them) and are "
             f"left out: new data needs a new run")  # fmt: skip


def split_by_identity(data: LoadedShards, config: TrainConfig) -> dict[str, list[str]]:
    """train/val/test clip ids, no subject or performer in two of them."""
    clips = data.clips
    return split_clips(
        [c.clip_id for c in clips],
        [c.subject_id for c in clips],
        [c.performer_id for c in clips],
        [c.num_frames for c in clips],
        config.data.split,
        config.data.split_seed,
    )


def window_datasets(
    data: LoadedShards, split: dict, config: TrainConfig, rank: int
) -> tuple[WindowDataset, WindowDataset]:
    """The training windows (mirrored, in a per-epoch order) and the validation windows; clips too
    short for a window are said at the start, not only in the summary."""
    d, o = config.data, config.optim
    clean_motion = None
    if d.transplant_ratio > 0:
        held_back = set(split["val"]) | set(split["test"])
        clean_motion = load_clean_motion(
            d.clean_motion,
            data.fps,
            d.window,
            {c.performer_id for c in data.clips if c.clip_id in held_back},
            warn=lambda message: tell(rank, f"warning: {message}"),
        )
    train = WindowDataset(
        data, split["train"], d.window, d.stride, d.mirror_probability, o.seed, clean_motion, d.transplant_ratio
    )
    if clean_motion is not None:
        tell(
            rank,
            f"error transplant: {train.transplants} windows an epoch over {len(clean_motion.clips)} library clips "
            f"({clean_motion.frames} frames; the clips of {len(clean_motion.left_out_performers)} validation/test "
            f"performers left out)",
        )
    val = WindowDataset(data, split["val"], d.window, d.stride)
    for name, dataset in (("training", train), ("validation", val)):
        if dataset.skipped_short:
            tell(
                rank,
                f"{len(dataset.skipped_short)} {name} clips are shorter than the {d.window}-frame window "
                f"and are skipped ([data] window)",
            )
    if len(val) == 0 and split["val"]:
        tell(rank, "no validation windows: validation is skipped")
    if len(train) == 0:
        raise ValueError(
            f"no training windows: {len(split['train'])} training clips, {len(train.skipped_short)} of "
            f"them shorter than the {d.window}-frame window ([data] window)"
        )
    return train, val


TIMING_STEPS = 10  # steps a time-budgeted run measures before it sizes itself


def fit_to_time(t: Training, budget_s: float) -> None:
    """Shorten the run to the steps its measured pace fits in ``budget_s`` seconds of training."""
    per_step = t.train_seconds / max(t.step, 1)
    fits = t.step + int(max(0.0, budget_s - t.train_seconds) / per_step)
    if fits < t.total:
        t.total = max(t.step, fits)
        t.scheduler.lr_lambdas = [lambda s: lr_factor(s, t.warmup, t.total)]


def warmup_for(config: TrainConfig, total_steps: int) -> int:
    return max(1, min(config.optim.warmup_steps, total_steps // 10))


def lr_factor(step: int, warmup: int, total: int) -> float:
    if step < warmup:
        return (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))


def start_training(
    run: Path,
    config: TrainConfig,
    data: LoadedShards,
    split: dict,
    state: dict | None,
    init: str | Path | None,
    max_steps: int | None,
    rank: int,
    world: int,
) -> Training:
    """Model, optimiser and schedule, fresh (seeded; from ``init``'s weights when given) or as ``state`` left them."""
    device = (
        torch.device("cuda", int(os.environ.get("LOCAL_RANK", 0))) if torch.cuda.is_available() else torch.device("cpu")
    )
    train, val = window_datasets(data, split, config, rank)
    train_ids = set(split["train"])
    identities = {
        "subjects": sorted({c.subject_id for c in data.clips if c.clip_id in train_ids}),
        "performers": sorted({c.performer_id for c in data.clips if c.clip_id in train_ids}),
    }
    o = config.optim
    torch.manual_seed(o.seed)
    model = RefinerNetwork(config.model, num_joints=len(data.parents)).to(device)
    if init is not None and state is None:
        start = load_checkpoint(init)
        if "model" not in start:
            raise ValueError(f"--init {init}: an ensemble (trainer ensemble); give one of its members' checkpoints")
        weights = start["model"]
        if model.contact_head is not None and not any(k.startswith("contact_head.") for k in weights):
            weights = weights | {f"contact_head.{k}": v for k, v in model.contact_head.state_dict().items()}
        try:
            model.load_state_dict(weights)  # a checkpoint from before the contact head: the head starts fresh
        except RuntimeError as exc:  # torch lists every tensor; the configs say why in one line
            theirs = TrainConfig.from_dict(start["config"], f"{init} (config)") if "config" in start else None
            differs = [d for d in config_differences(theirs, config) if d.startswith("[model]")] if theirs else []
            raise ValueError(
                f"--init {init}: its network does not fit this run's "
                f"({'; '.join(differs[:4]) or str(exc).splitlines()[0]}): give a config with its [model] shape"
            ) from None
    optimizer = torch.optim.AdamW(model.parameters(), lr=o.learning_rate, weight_decay=o.weight_decay)
    windows_per_step = o.batch_size * world
    steps_per_epoch = math.ceil(len(train) / windows_per_step)
    total = max_steps if max_steps is not None else (o.max_steps if o.max_steps > 0 else o.epochs * steps_per_epoch)
    if state is not None:
        total = int(state.get("total_steps", total))
    warmup = warmup_for(config, total)
    scheduler = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: lr_factor(s, warmup, total))
    ema = None
    if o.ema_decay > 0:
        multi_avg_fn = torch.optim.swa_utils.get_ema_multi_avg_fn(o.ema_decay)
        ema = torch.optim.swa_utils.AveragedModel(model, multi_avg_fn=multi_avg_fn, use_buffers=True)
    step = 0
    if state is not None:
        # With a moving average, "model" is the average (what eval and refine load) and the
        # trained weights are kept beside it for the resume.
        model.load_state_dict(state.get("trained_model", state["model"]))
        if ema is not None:
            ema.load_state_dict(state["ema"])
        optimizer.load_state_dict(state["optimizer"])
        scheduler.load_state_dict(state["scheduler"])
        step = int(state["step"])
        torch.set_rng_state(state["rng"]["torch"])
    return Training(
        run=run,
        config=config,
        data=data,
        split=split,
        train_identities=identities,
        train=train,
        val=val,
        model=model,
        wrapped=torch.nn.parallel.DistributedDataParallel(model) if world > 1 else model,
        ema=ema,
        optimizer=optimizer,
        scheduler=scheduler,
        warmup=warmup,
        total=total,
        step=step,
        steps_per_epoch=steps_per_epoch,
        windows_per_step=windows_per_step,
        rank=rank,
        world=world,
        device=device,
        **({"best": dict(state["best_validation"])} if state is not None and "best_validation" in state else {}),
        train_seconds=float(state.get("train_seconds", 0.0)) if state is not None else 0.0,
    )


# ---------------------------------------------------------------------------------------
# The run folder


@dataclass
class StepLog:
    """Where logged rows go: a line of metrics.jsonl and a TensorBoard scalar per number (on rank 0;
    other ranks log nothing)."""

    metrics: TextIO | None = None
    tensorboard: SummaryWriter | None = None

    def log_step(self, row: dict) -> None:
        if self.metrics is None:
            return
        self.metrics.write(json.dumps(row) + "\n")
        self.metrics.flush()
        for key, value in row.items():
            if isinstance(value, (int, float)) and key != "step":
                self.tensorboard.add_scalar(f"{row.get('split', 'train')}/{key}", value, row["step"])


@contextmanager
def open_run_folder(t: Training, resumed_at: int | None) -> Iterator[StepLog]:
    """Rank 0 writes config.json and split.json and opens metrics.jsonl and TensorBoard; a resumed
    run's rows past its checkpoint (``resumed_at``) are dropped from both, to be redone, and a new
    run starts both afresh."""
    if t.rank != 0:
        yield StepLog()
        return
    t.run.mkdir(parents=True, exist_ok=True)
    write_text_atomic(t.run / "config.json", json.dumps(t.config.to_dict(), indent=1) + "\n")
    write_text_atomic(t.run / "split.json", json.dumps(t.split, indent=1) + "\n")
    metrics_path = t.run / "metrics.jsonl"
    if resumed_at is None:  # a new run: nothing an earlier start without a checkpoint logged is kept
        metrics_path.unlink(missing_ok=True)
        (checkpoint_dir(t.run) / BEST).unlink(missing_ok=True)
        shutil.rmtree(t.run / "tensorboard", ignore_errors=True)
    elif metrics_path.is_file():
        rows = metrics_path.read_text().splitlines()
        kept = [line for line in rows if line and json.loads(line)["step"] <= resumed_at]
        write_text_atomic(metrics_path, "".join(line + "\n" for line in kept))
    from torch.utils.tensorboard import SummaryWriter

    with open(metrics_path, "a") as metrics:
        # A resumed run's purge_step makes TensorBoard drop what the interrupted one logged past the
        # checkpoint, as metrics.jsonl drops those rows: those steps are done again.
        purge = None if resumed_at is None else resumed_at + 1
        tensorboard = SummaryWriter(str(t.run / "tensorboard"), purge_step=purge)
        yield StepLog(metrics, tensorboard)
        # Closed after a finished run only: after a failure (a full disk) its flush could fail too and hide why.
        tensorboard.close()


def keep_if_best(t: Training, mpjpe_mm: float) -> bool:
    """Record a validation; a new lowest MPJPE becomes RUN/checkpoints/best.pt. True when the run
    should stop: ``early_stop_patience`` validations in a row without a new best."""
    if t.best["mpjpe_mm"] is None or mpjpe_mm < t.best["mpjpe_mm"]:
        t.best = {"mpjpe_mm": float(mpjpe_mm), "step": t.step, "since": 0}
        if t.rank == 0:
            save_best_checkpoint(t.run, checkpoint_state(t))
        return False
    t.best = {**t.best, "since": t.best["since"] + 1}
    patience = t.config.optim.early_stop_patience
    return patience > 0 and t.best["since"] >= patience


def write_checkpoint(t: Training) -> None:
    """The checkpoint of step ``t.step`` (rank 0): everything a resume, ``trainer eval`` or ``trainer refine`` needs."""
    if t.rank != 0:
        return
    save_checkpoint(t.run, t.step, checkpoint_state(t))


def served_model(t: Training) -> RefinerNetwork:
    """The weights validation scores and checkpoints serve: the moving average when there is one."""
    return t.model if t.ema is None else t.ema.module


def checkpoint_state(t: Training) -> dict:
    averaged = {} if t.ema is None else {"trained_model": t.model.state_dict(), "ema": t.ema.state_dict()}
    return {
        "model": served_model(t).state_dict(),
        **averaged,
        "optimizer": t.optimizer.state_dict(),
        "scheduler": t.scheduler.state_dict(),
        "step": t.step,
        "config": t.config.to_dict(),
        "split": t.split,
        "fps": t.data.fps,
        "code_version": code_version(),
        "skeleton": {
            "name": t.data.skeleton,
            "parents": list(t.data.parents),
            "mirror_indices": list(t.data.mirror_indices),
        },
        "rng": {"torch": torch.get_rng_state()},
        "parameters": parameter_count(t.model),
        "total_steps": t.total,
        "train_identities": t.train_identities,
        "best_validation": t.best,
        "train_seconds": t.train_seconds,
        "machine": machine_description(),
    }


# ---------------------------------------------------------------------------------------
# Training and validating


def training_batches(t: Training) -> Iterator[tuple[int, list[int]]]:
    """(epoch, this process's window indices) for each step still to do. Each epoch's order comes
    from (seed, epoch) alone, so a resumed run takes the batches the interrupted one would have."""
    seed = t.config.optim.seed
    order: list[int] = []
    start = step = t.step
    while step < t.total:  # t.total, not a range fixed up front: a time budget may shorten the run
        epoch, index = divmod(step, t.steps_per_epoch)
        if step == start or index == 0:
            t.train.epoch = epoch  # mirroring differs per epoch, reproducibly
            order = torch.randperm(
                len(t.train), generator=torch.Generator().manual_seed(seed * 100_003 + epoch)
            ).tolist()
        first = index * t.windows_per_step
        yield epoch, order[first : first + t.windows_per_step][t.rank :: t.world]
        step += 1


def train_step(t: Training, windows: list[int], epoch: int) -> dict:
    """One optimiser step on these training windows; returns the row metrics.jsonl logs."""
    batch = {k: v.to(t.device) for k, v in collate([t.train[i] for i in windows]).items()}
    # bf16 on CUDA; fp32 on CPU
    autocast = (
        torch.autocast("cuda", dtype=torch.bfloat16)
        if t.device.type == "cuda"
        else torch.autocast("cpu", enabled=False)
    )
    with autocast:
        rot, root, contacts = t.wrapped(
            batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"], True, batch["camera_view"]
        )
    loss, terms = refiner_loss(rot, root, batch, t.config.loss, t.data.parents, contacts)
    t.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    grad_norm = torch.nn.utils.clip_grad_norm_(t.model.parameters(), t.config.optim.grad_clip)
    t.optimizer.step()
    t.scheduler.step()
    if t.ema is not None:
        t.ema.update_parameters(t.model)
    t.step += 1
    return {
        "step": t.step,
        "epoch": epoch,
        "loss": loss.item(),
        **{k: v.item() for k, v in terms.items()},
        "lr": t.optimizer.param_groups[0]["lr"],
        "grad_norm": float(grad_norm),
    }


def due(t: Training, every: int) -> bool:
    """Whether a thing done every ``every`` steps is due now (always at the last step)."""
    return t.step % every == 0 or t.step == t.total


@torch.no_grad()
def validate(t: Training) -> dict:
    """Loss terms and root-aligned MPJPE (mm) of the refined and of the raw noisy stream, over the
    validation windows; with a contact head, the share of (frame, foot) contacts it calls right."""
    model = served_model(t)
    model.eval()
    names = (*TERMS, *((SPEED_TERM,) if t.config.loss.speed > 0 else ()))
    names = (*names, *((CONTACT_TERM, "contact_accuracy") if model.contact_head is not None else ()))
    sums, count = {name: 0.0 for name in (*names, "loss", "mpjpe_mm", "raw_mpjpe_mm")}, 0
    size = t.config.optim.batch_size
    for start in range(0, len(t.val), size):
        batch = collate([t.val[i] for i in range(start, min(start + size, len(t.val)))])
        batch = {k: v.to(t.device) for k, v in batch.items()}
        rot, root, contacts = model(
            batch["noisy_rot6d"], batch["confidence"], batch["noisy_root"], True, batch["camera_view"]
        )
        total, terms = refiner_loss(rot, root, batch, t.config.loss, t.data.parents, contacts)
        sums["mpjpe_mm"] += window_mpjpe(rot, root, batch, t.data.fps) * len(rot)
        sums["raw_mpjpe_mm"] += window_mpjpe(batch["noisy_rot6d"], batch["noisy_root"], batch, t.data.fps) * len(rot)
        if contacts is not None:
            right = ((contacts > 0) == (batch["clean_contact"] > 0.5)).float().mean()
            sums["contact_accuracy"] += right.item() * len(rot)
        for name, value in terms.items():
            sums[name] += value.item() * len(rot)
        sums["loss"] += total.item() * len(rot)
        count += len(rot)
    model.train()
    return {k: v / max(count, 1) for k, v in sums.items()}


def window_mpjpe(rot6d: torch.Tensor, root: torch.Tensor, batch: dict, fps: float) -> float:
    """MPJPE (mm) of windows (B, T, J, 6) and (B, T, 3) against the batch's clean windows, by
    :func:`datagen.metrics.clip_metrics` (the error ``trainer eval`` and ``datagen shards report`` give)."""
    as_numpy = lambda x: x.detach().double().cpu().numpy()
    return clip_metrics(
        rot6d_to_quat_wxyz(as_numpy(rot6d)),
        as_numpy(root),
        rot6d_to_quat_wxyz(as_numpy(batch["clean_rot6d"])),
        as_numpy(batch["clean_root"]),
        as_numpy(batch["rest_offsets"]),
        fps,
        ("mpjpe_mm",),
    )["mpjpe_mm"]


def summary(t: Training, samples: int, seconds: float) -> dict:
    return {
        "run": str(t.run),
        "steps": t.step,
        "total_steps": t.total,
        "train_windows": len(t.train),
        "transplanted_windows": t.train.transplants,  # of train_windows, an epoch ([data] transplant_ratio)
        "val_windows": len(t.val),
        "train_clips": len(t.split["train"]),
        "val_clips": len(t.split["val"]),
        "test_clips": len(t.split["test"]),
        "skipped_short_clips": len(t.train.skipped_short),
        "parameters": parameter_count(t.model),
        "samples_per_s": samples / seconds if seconds > 0 and samples else None,
        "seconds": seconds,
        "warmup_steps": t.warmup,
        "best_validation": t.best,
        "bad_shards_skipped": t.data.bad_shards,
    }
