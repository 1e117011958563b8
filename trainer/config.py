"""The training configuration: every choice of a run, saved inside each checkpoint.

Presets ``tiny`` (tests, CPU demos), ``small`` (~4.8 M parameters) and ``scaled``
(~4-5x small) share the seed's recipe: batch 32 windows of 96 frames, 80 epochs,
AdamW (weight decay 0.01), cosine schedule after a 1k-step linear warm-up, gradient
clipping at 1.0, bf16 autocast on CUDA. A TOML file overrides any field
(``[model]``, ``[data]``, ``[optim]``, ``[loss]`` tables).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path


class ConfigError(ValueError):
    """An invalid config field; the message names the file, the field, its value and what is allowed."""


BAD_SHARDS = ("refuse", "skip")  # what training does with a shard that fails its checks
# Where the position term measures joints: "world" (the root translation's error in every joint) or
# "pelvis" (each frame's joints relative to its pelvis, as MPJPE scores them; the root term keeps
# the translation)
POSITION_FRAMES = ("world", "pelvis")
ATTENTION = ("full", "factorized")  # how the refiner's tokens attend (trainer/model.py)
# How a joint's 6D head output refines its noisy rotation (trainer/model.py): "additive" (added to
# the noisy 6D, every joint), "composed-root" (the pelvis's output is a rotation composed onto the
# noisy pelvis in the pelvis's own frame, so a correction does not depend on where in the window's
# canonical frame the body faces or whether it stands; the other joints additive) or "composed"
# (every joint composed in its own frame)
ROTATION_RESIDUALS = ("additive", "composed-root", "composed")


@dataclass(frozen=True)
class ModelConfig:
    d_model: int = 256
    layers: int = 6
    heads: int = 8
    feedforward: int = 1024
    dropout: float = 0.1
    max_frames: int = 512  # the longest window the time embedding covers
    causal: bool = False  # no token sees later frames (online refinement)
    output_sigma: float = (
        0.0  # frames; > 0 low-passes the refined stream inside the network (Gaussian), trained through
    )
    contact_head: bool = True  # a per-foot, per-frame contact logit from the feet's tokens (foot lock uses it)
    attention: str = "full"  # "full": every token attends to every token; "factorized": within frames, then over time
    # The camera's forward direction in the window's canonical frame (x, y) added to every token by a
    # learned linear map: the estimator's yaw error depends on where the body faces relative to the
    # camera, which the canonical turn (docs/conventions.md) otherwise hides
    view_input: bool = False
    rotation_residual: str = "additive"  # one of ROTATION_RESIDUALS
    # A learned per-token, per-frame gate between the low-passed and the unfiltered refined stream
    # (needs output_sigma > 0): the fixed low-pass damps fast limbs as much as jitter
    output_gate: bool = False
    # Whole-clip refinement scales the refined joint rotations' detail (their deviation from a Gaussian
    # trend of detail_sigma frames, every joint but the pelvis) by detail_gain: the velocity and
    # acceleration terms make the network undershoot fast motion it is unsure of. 1 leaves the output as
    # the network gives it; `trainer tune-detail` picks both on the validation split after training.
    detail_gain: float = 1.0
    detail_sigma: float = 6.0
    # Whole-clip refinement passes the refined root translation through a Gaussian low-pass of root_sigma
    # frames (0: off): between frames the network's root moves faster than the truth's, and that fast part
    # is mostly the estimator's depth jitter left in it. `trainer tune-detail` picks it on validation.
    root_sigma: float = 0.0


@dataclass(frozen=True)
class DataConfig:
    window: int = 96
    stride: int = 48
    mirror_probability: float = 0.5
    split: tuple[float, float, float] = (0.8, 0.1, 0.1)  # train, val, test share of subject/performer groups
    split_seed: int = 0
    bad_shards: str = "refuse"  # a shard failing its checks: "refuse" (stop, naming it) or "skip" (warn, leave it out)
    # Error transplant (trainer/train/error_transplant.py): motion library folders whose clips get the
    # real training pairs' errors laid over them, and how many such windows an epoch adds per real one
    clean_motion: tuple[str, ...] = ()
    transplant_ratio: float = 0.0


@dataclass(frozen=True)
class OptimConfig:
    batch_size: int = 32
    epochs: int = 80
    max_steps: int = 0  # > 0 stops there (and shortens the warm-up proportionally)
    max_minutes: float = 0.0  # > 0: a new run measures its pace and trains only the steps that fit this long
    learning_rate: float = 3e-4  # tiny: 3e-3 (benchmarks/recipe.py); small/scaled: to measure on a GPU
    weight_decay: float = 0.01
    warmup_steps: int = 1000
    grad_clip: float = 1.0
    seed: int = 0
    log_every: int = 10
    val_every: int = 500
    checkpoint_every: int = 1000
    # validations in a row without a lower validation MPJPE before the run stops (0: it never stops early);
    # the best one is kept as RUN/checkpoints/best.pt either way
    early_stop_patience: int = 0
    # > 0: validation, the best checkpoint and every checkpoint's "model" use an exponential moving
    # average of the weights (this decay a step; torch.optim.swa_utils); measured worse on the corpus
    # (docs/model-selection.md), hence off by default
    ema_decay: float = 0.0


@dataclass(frozen=True)
class LossConfig:
    rotation: float = 1.0  # L1 on 6D rotation
    root: float = 1.0  # L1 on root translation, metres
    position: float = 1.0  # L1 on FK joint positions, metres
    velocity: float = 1.0  # L1 on joint velocity, metres per frame
    acceleration: float = 1.0  # L1 on joint acceleration, metres per frame^2
    # > 0: L1 on each joint's speed relative to the pelvis (metres per frame, the magnitude only):
    # the velocity term is least when a limb whose phase is uncertain is damped, this one is not
    speed: float = 0.0
    contact: float = 0.05  # binary cross-entropy of the contact head against the clean motion's foot contacts
    position_frame: str = "world"  # one of POSITION_FRAMES


@dataclass(frozen=True)
class TrainConfig:
    preset: str = "small"
    model: ModelConfig = field(default_factory=ModelConfig)
    data: DataConfig = field(default_factory=DataConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    loss: LossConfig = field(default_factory=LossConfig)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict, where: str = "<config>") -> TrainConfig:
        """A saved config (a checkpoint's, config.json); fields older runs saved and this code no
        longer has (:data:`RETIRED_FIELDS`) are dropped: they never changed what a run did."""
        tables = {
            name: {k: v for k, v in table.items() if k not in RETIRED_FIELDS.get(name, {})}
            for name, table in data.items()
            if isinstance(table, dict)
        }
        return _build(data | tables, where)


PRESETS: dict[str, TrainConfig] = {
    "tiny": TrainConfig(
        preset="tiny",
        model=ModelConfig(d_model=32, layers=2, heads=4, feedforward=64, dropout=0.0),
        data=DataConfig(window=16, stride=8),
        optim=OptimConfig(
            batch_size=8, epochs=2, learning_rate=3e-3, warmup_steps=20, log_every=5, val_every=50, checkpoint_every=100
        ),
    ),
    "small": TrainConfig(preset="small"),
    "scaled": TrainConfig(preset="scaled", model=ModelConfig(d_model=512, layers=7, heads=8, feedforward=2048)),
}
EVERY_STEPS = ("log_every", "val_every", "checkpoint_every")  # [optim] fields counting steps between two events
TABLES = {"model": ModelConfig, "data": DataConfig, "optim": OptimConfig, "loss": LossConfig}
# Fields a config may no longer set, and why; a TOML file that sets one is refused with this.
RETIRED_FIELDS = {
    "data": {
        "in_memory": "it was never read: shards are always loaded into memory (benchmarks/loader.py "
        "measured lazy per-window h5py reads at about 0.12x the in-memory rate)"
    },
}


def _coerce(where: str, value, default):
    """``value`` as the type of the field's ``default``; a clear error naming the type, in TOML's words."""
    number = lambda v: isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if isinstance(default, bool):
        ok, expected = isinstance(value, bool), "true or false"
    elif isinstance(default, int):
        ok, expected = isinstance(value, int) and not isinstance(value, bool), f"a whole number like {default}"
    elif isinstance(default, float):
        ok, expected = number(value), f"a finite number like {default}"
        value = float(value) if ok else value
    elif isinstance(default, tuple) and all(isinstance(v, str) for v in default):  # a list of paths
        ok = isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value)
        expected = 'a list of folder paths (strings) like ["build/corpus/cmu-library"]'
        value = tuple(value) if ok else value
    elif isinstance(default, tuple):
        ok = isinstance(value, (list, tuple)) and len(value) == len(default) and all(number(v) for v in value)
        expected = f"a list of {len(default)} finite numbers like {list(default)}"
        value = tuple(float(v) for v in value) if ok else value
    else:
        ok, expected = isinstance(value, str), f'a string like "{default}"'
    if not ok:
        raise ConfigError(f"{where} = {value!r}: expected {expected}")
    return value


def _build(data: dict, where: str, base: TrainConfig | None = None) -> TrainConfig:
    preset = data.get("preset", base.preset if base else "small")
    if preset not in PRESETS:
        raise ConfigError(f"{where}: preset = {preset!r}: allowed {', '.join(PRESETS)}")
    config = base if base is not None and "preset" not in data else PRESETS[preset]
    unknown = sorted(set(data) - set(TABLES) - {"preset"})
    if unknown:
        raise ConfigError(
            f"{where}: unknown field {unknown[0]}; allowed: preset, {', '.join(f'[{t}]' for t in TABLES)}"
        )
    values = {}
    for name, cls in TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: {name} must be a table [{name}]")
        known = {f.name for f in fields(cls)}
        bad = sorted(set(table) - known)
        if bad:
            retired = RETIRED_FIELDS.get(name, {}).get(bad[0])
            what = (
                f"[{name}] {bad[0]} is no longer a field ({retired})" if retired else f"unknown field [{name}] {bad[0]}"
            )
            raise ConfigError(f"{where}: {what}; allowed: {', '.join(sorted(known))}")
        current = getattr(config, name)
        values[name] = replace(
            current, **{k: _coerce(f"{where}: [{name}] {k}", v, getattr(current, k)) for k, v in table.items()}
        )
    out = replace(config, preset=preset, **values)
    validate(out, where)
    return out


def validate(config: TrainConfig, where: str = "<config>") -> None:
    m, d, o = config.model, config.data, config.optim
    checks = [
        (m.max_frames >= 1, "[model] max_frames", m.max_frames, "1 or more"),
        (m.heads >= 1, "[model] heads", m.heads, "1 or more"),
        (
            m.d_model >= 1 and m.d_model % max(m.heads, 1) == 0,
            "[model] d_model",
            m.d_model,
            f"a positive multiple of [model] heads ({m.heads})",
        ),
        (m.layers >= 1, "[model] layers", m.layers, "1 or more"),
        (m.feedforward >= 1, "[model] feedforward", m.feedforward, "1 or more"),
        (0 <= m.dropout < 1, "[model] dropout", m.dropout, "0 to below 1"),
        (
            0 <= m.output_sigma <= m.max_frames,
            "[model] output_sigma",
            m.output_sigma,
            f"0 (off) up to [model] max_frames ({m.max_frames}) frames",
        ),
        (
            not (m.causal and m.output_sigma > 0),
            "[model] output_sigma",
            m.output_sigma,
            "0 with [model] causal = true (a centred Gaussian needs later frames)",
        ),
        (m.attention in ATTENTION, "[model] attention", m.attention, " or ".join(f'"{a}"' for a in ATTENTION)),
        (
            not (m.output_gate and m.output_sigma == 0),
            "[model] output_gate",
            m.output_gate,
            "false unless [model] output_sigma > 0 (it gates the low-pass)",
        ),
        (0 < m.detail_gain <= 4, "[model] detail_gain", m.detail_gain, "above 0 up to 4 (1: off)"),
        (
            not (m.causal and m.detail_gain != 1),
            "[model] detail_gain",
            m.detail_gain,
            "1 with [model] causal = true (the trend is a centred Gaussian)",
        ),
        (
            0 < m.detail_sigma <= m.max_frames,
            "[model] detail_sigma",
            m.detail_sigma,
            f"above 0 up to [model] max_frames ({m.max_frames}) frames",
        ),
        (
            0 <= m.root_sigma <= m.max_frames,
            "[model] root_sigma",
            m.root_sigma,
            f"0 (off) up to [model] max_frames ({m.max_frames}) frames",
        ),
        (
            not (m.causal and m.root_sigma != 0),
            "[model] root_sigma",
            m.root_sigma,
            "0 with [model] causal = true (a centred Gaussian needs later frames)",
        ),
        (
            m.rotation_residual in ROTATION_RESIDUALS,
            "[model] rotation_residual",
            m.rotation_residual,
            " or ".join(f'"{r}"' for r in ROTATION_RESIDUALS),
        ),
        (d.window >= 3, "[data] window", d.window, "3 frames or more (acceleration needs 3)"),
        (d.window <= m.max_frames, "[data] window", d.window, f"at most [model] max_frames ({m.max_frames})"),
        (d.stride >= 1, "[data] stride", d.stride, "1 or more"),
        (d.bad_shards in BAD_SHARDS, "[data] bad_shards", d.bad_shards, " or ".join(f'"{b}"' for b in BAD_SHARDS)),
        (0 <= d.mirror_probability <= 1, "[data] mirror_probability", d.mirror_probability, "0 to 1"),
        (d.transplant_ratio >= 0, "[data] transplant_ratio", d.transplant_ratio, "0 (off) or more"),
        (
            d.transplant_ratio == 0 or d.clean_motion,
            "[data] transplant_ratio",
            d.transplant_ratio,
            "0 unless [data] clean_motion names motion library folders",
        ),
        (
            abs(sum(d.split) - 1) < 1e-6 and min(d.split) >= 0,
            "[data] split",
            list(d.split),
            "three shares (train, val, test) summing to 1",
        ),
        (
            config.loss.position_frame in POSITION_FRAMES,
            "[loss] position_frame",
            config.loss.position_frame,
            " or ".join(f'"{f}"' for f in POSITION_FRAMES),
        ),
        (d.split_seed >= 0, "[data] split_seed", d.split_seed, "0 or more"),
        (o.batch_size >= 1, "[optim] batch_size", o.batch_size, "1 or more"),
        (o.epochs >= 1, "[optim] epochs", o.epochs, "1 or more (--max-steps 0 writes the untrained model)"),
        (o.weight_decay >= 0, "[optim] weight_decay", o.weight_decay, "0 or more"),
        (o.warmup_steps >= 0, "[optim] warmup_steps", o.warmup_steps, "0 or more"),
        (o.seed >= 0, "[optim] seed", o.seed, "0 or more"),
        *((getattr(o, k) >= 1, f"[optim] {k}", getattr(o, k), "1 or more (steps)") for k in EVERY_STEPS),
        (o.learning_rate > 0, "[optim] learning_rate", o.learning_rate, "above 0"),
        (o.max_steps >= 0, "[optim] max_steps", o.max_steps, "0 (epochs decide) or more"),
        (o.max_minutes >= 0, "[optim] max_minutes", o.max_minutes, "0 (no time limit) or more"),
        (o.grad_clip > 0, "[optim] grad_clip", o.grad_clip, "above 0"),
        (o.early_stop_patience >= 0, "[optim] early_stop_patience", o.early_stop_patience, "0 (never) or more"),
        (0 <= o.ema_decay < 1, "[optim] ema_decay", o.ema_decay, "0 (off) to below 1, e.g. 0.995"),
    ]
    checks += [
        (getattr(config.loss, f.name) >= 0, f"[loss] {f.name}", getattr(config.loss, f.name), "0 or more")
        for f in fields(LossConfig)
        if f.name != "position_frame"  # the weights; position_frame is checked above
    ]
    for ok, name, value, allowed in checks:
        if not ok:
            raise ConfigError(f"{where}: {name} = {value!r}: allowed {allowed}")


def config_differences(a: TrainConfig, b: TrainConfig) -> list[str]:
    """Each field where ``a`` and ``b`` differ, as ``[table] field = A, not B``."""
    da, db = a.to_dict(), b.to_dict()
    out = [f"preset = {a.preset!r}, not {b.preset!r}"] if a.preset != b.preset else []
    for name in TABLES:
        out += [f"[{name}] {k} = {v!r}, not {db[name][k]!r}" for k, v in da[name].items() if v != db[name][k]]
    return out


def load_config(preset: str = "small", path: str | Path | None = None) -> TrainConfig:
    """The preset, overridden by the TOML file at ``path`` when given."""
    if preset not in PRESETS:
        raise ConfigError(f"--preset {preset!r}: allowed {', '.join(PRESETS)}")
    if path is None:
        return PRESETS[preset]
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the config: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text file (byte {exc.start} is not UTF-8); a config is TOML text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return _build(data, str(path), base=PRESETS[preset])
