"""A render job: a frozen, fully validated description loaded from TOML.

Every field is checked before any work starts; an invalid one fails with the file,
the ``[table] field``, its value and what is allowed. ``job_toml`` writes a commented,
valid job file (what ``datagen render init`` prints), and ``JobSpec.resolved()`` is the
JSON-ready form written into every output.
"""

from __future__ import annotations

import json
import os
import re
import tomllib
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from datagen.estimate.image_variants import VARIANT_KINDS
from datagen.scene.render_preset import DENOISE_QUALITIES, ENGINES, PRESETS

RENDER_PASSES = ("combined", "depth", "normal", "vector", "object_index")
MOTION_ORDERS = ("sorted", "balanced")
EXECUTORS = ("local", "ray")


class JobError(ValueError):
    """An invalid job file; the message names the file, the field, its value and what is allowed.

    ``where`` is the field (``[render] samples``, ``seed``) when one is to blame, and ``detail`` the
    message without the file's name: what ``datagen render init`` reports against its options.
    """

    def __init__(self, message: str, where: str | None = None, detail: str | None = None):
        super().__init__(message)
        self.where, self.detail = where, detail if detail is not None else message


@dataclass(frozen=True)
class MotionSettings:
    library: str = "procedural"  # a motion library folder, or "procedural" (generated per job)
    clips: int = 2  # rendered clips in the job (library clips are cycled through)
    clip_frames: int = 4  # frames per rendered clip (a window of the library clip)
    fps: float = 30.0
    procedural_seed: int = 0  # seeds the generated library when library = "procedural"
    # sorted: task i renders clip i (mod the clips), in clip-id order; balanced: the
    # categories take turns, so each gets an equal share of the tasks whatever the library holds
    order: str = "sorted"


@dataclass(frozen=True)
class SubjectSettings:
    count: int = 2  # distinct bodies; clip i is rendered on subject (first_id + i % count)
    first_id: int = 0


@dataclass(frozen=True)
class CameraSettings:
    """How a clip's camera is drawn (``datagen.scene.camera.sample_camera_track``).

    The defaults give one fixed camera per clip with the whole body in view
    (``partly_out = 0``, ``handheld = 0``).
    """

    distance_m: tuple[float, float] = (1.0, 40.0)  # bounds: the distance follows from lens and person size
    height_m: tuple[float, float] = (0.3, 2.5)
    focal_length_mm: tuple[float, float] = (18.0, 85.0)  # full-frame equivalent by horizontal field of view
    sensor_width_mm: float = 36.0
    person_height: tuple[float, float] = (0.3, 0.95)  # of the frame height, drawn per clip
    partly_out: float = 0.0  # chance a clip has its feet or hands leave the frame
    handheld: float = 0.0  # chance a clip's camera drifts slowly, as held by hand
    handheld_deg: float = 1.0  # the drift's largest tilt and pan, degrees (roll: half)


@dataclass(frozen=True)
class LightingSettings:
    hdri_bank: str = "hdri_bank"  # folder; built on first use when missing
    intensity: tuple[float, float] = (0.6, 1.6)  # log-uniform multiplier per clip
    environments: tuple[str, ...] = ()  # the bank's environments a clip draws from (hdri ids); empty: all


ImageSize = tuple[int, int]


@dataclass(frozen=True)
class RenderSettings:
    preset: str = "tiny"
    engine: str = "CYCLES"
    # (width, height), or several sizes of which each clip draws one, uniformly
    resolution: ImageSize | tuple[ImageSize, ...] = (128, 128)
    samples: int = 4
    denoise: bool = False
    denoise_quality: str = "high"  # high | balanced | fast
    max_bounces: int = 4  # Cycles light bounces
    passes: tuple[str, ...] = RENDER_PASSES

    def __post_init__(self) -> None:
        # One form per meaning: a single size is a pair, a list of one size is that size.
        sizes = image_sizes(self.resolution)
        object.__setattr__(self, "resolution", sizes[0] if len(sizes) == 1 else sizes)

    @property
    def image_sizes(self) -> tuple[ImageSize, ...]:
        """The (width, height) sizes a clip's image is drawn from."""
        return image_sizes(self.resolution)


def image_sizes(resolution) -> tuple[ImageSize, ...]:
    """``[render] resolution`` as a tuple of (width, height): one pair, or a list of pairs."""
    if len(resolution) and all(isinstance(v, int) for v in resolution):
        return (tuple(resolution),)
    return tuple(tuple(size) for size in resolution)


@dataclass(frozen=True)
class EstimateSettings:
    """How ``datagen estimate`` turns each rendered clip into pairs (``datagen.estimate.image_variants``).

    Each render is estimated ``variants`` times from a fresh tracker: once on its frames as
    rendered, then on ``variants - 1`` image-space variants, each of ``ops_per_variant``
    kinds drawn from ``variant_kinds`` (weights ``variant_weights``, empty: equal).
    """

    variants: int = 4  # K: pairs per render, the unvaried estimate included
    variant_kinds: tuple[str, ...] = VARIANT_KINDS
    variant_weights: tuple[float, ...] = ()
    ops_per_variant: int = 2


@dataclass(frozen=True)
class ExecutorSettings:
    kind: str = "local"
    workers: int = 1  # on 2 cores one worker with 2 threads beats two workers
    threads_per_worker: int = 0  # 0: all cores
    address: str = ""  # Ray cluster address (kind = "ray"); empty: start a local one
    attempts: int = 2  # tries per task before it is recorded as failed
    task_timeout_s: float = 1800.0


@dataclass(frozen=True)
class JobSpec:
    name: str = "render-job"
    seed: int = 0
    output_root: str = "build/renders"
    motion: MotionSettings = field(default_factory=MotionSettings)
    subjects: SubjectSettings = field(default_factory=SubjectSettings)
    camera: CameraSettings = field(default_factory=CameraSettings)
    lighting: LightingSettings = field(default_factory=LightingSettings)
    render: RenderSettings = field(default_factory=RenderSettings)
    estimate: EstimateSettings = field(default_factory=EstimateSettings)
    executor: ExecutorSettings = field(default_factory=ExecutorSettings)

    def resolved(self) -> dict:
        """Every field, JSON-ready: written into each task's output."""
        return asdict(self)

    def with_absolute_paths(self, base: str | os.PathLike) -> JobSpec:
        """This job with its relative paths (output root, library, HDRI bank) made absolute
        against ``base``: what a job shipped to workers with another working folder needs."""
        absolute = lambda p: str((Path(base) / p).resolve())
        library = self.motion.library if self.motion.library == "procedural" else absolute(self.motion.library)
        return replace(
            self,
            output_root=absolute(self.output_root),
            motion=replace(self.motion, library=library),
            lighting=replace(self.lighting, hdri_bank=absolute(self.lighting.hdri_bank)),
        )


TABLES = {
    "motion": MotionSettings,
    "subjects": SubjectSettings,
    "camera": CameraSettings,
    "lighting": LightingSettings,
    "render": RenderSettings,
    "estimate": EstimateSettings,
    "executor": ExecutorSettings,
}


def _check(path: str, where: str, ok: bool, value, allowed: str) -> None:
    if not ok:
        detail = f"{where} = {value!r}: allowed {allowed}"
        raise JobError(f"{path}: {detail}", where, detail)


# The element type of list fields whose default is an empty list, and what such a list holds.
EMPTY_LIST_ELEMENTS = {"[lighting] environments": "", "[estimate] variant_weights": 0.0}
EMPTY_LIST_ALLOWED = {
    "[lighting] environments": 'a list of hdri ids of the bank, e.g. ["hdri:00", "photo:city"] (empty: all)',
    "[estimate] variant_weights": "a list of numbers, one weight per variant kind (empty: equal)",
}


def _coerce(path: str, where: str, value, default):
    """``value`` from TOML in the type of the field's ``default``."""
    if isinstance(default, bool):
        _check(path, where, isinstance(value, bool), value, "true or false")
        return value
    if isinstance(default, int):
        _check(path, where, isinstance(value, int) and not isinstance(value, bool), value, "a whole number")
        return value
    if isinstance(default, float):
        _check(path, where, isinstance(value, (int, float)) and not isinstance(value, bool), value, "a number")
        return float(value)
    if isinstance(default, str):
        _check(path, where, isinstance(value, str), value, "a string")
        return value
    if isinstance(default, tuple):
        _check(
            path,
            where,
            isinstance(value, list) and (len(value) == len(default) or not default or isinstance(default[0], str)),
            value,
            f"a list like {list(default)}" if default else EMPTY_LIST_ALLOWED[where],
        )
        element = default[0] if default else EMPTY_LIST_ELEMENTS[where]
        # an element is named by its place in the list: [camera] distance_m[1] = 'far'
        return tuple(_coerce(path, f"{where}[{i}]", v, element) for i, v in enumerate(value))
    raise TypeError(where)


RESOLUTION_ALLOWED = (
    "[width, height], 16 to 8192 each, or a list of different such sizes of which each clip "
    "draws one (e.g. [[384, 216], [320, 240], [256, 256]])"
)
MAX_IMAGE_SIZES = 16


def _coerce_resolution(path: str, where: str, value):
    """``[render] resolution``: one [width, height] or a list of them."""
    is_int = lambda v: isinstance(v, int) and not isinstance(v, bool)  # noqa: E731
    is_size = lambda v: isinstance(v, list) and len(v) == 2 and all(map(is_int, v))  # noqa: E731
    if is_size(value):
        return tuple(value)
    ok = isinstance(value, list) and 1 <= len(value) <= MAX_IMAGE_SIZES and all(map(is_size, value))
    _check(path, where, ok, value, f"{RESOLUTION_ALLOWED}, at most {MAX_IMAGE_SIZES} sizes")
    return tuple(tuple(v) for v in value)


def _table(path: str, name: str, cls, data: dict):
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(data) - set(known))
    if unknown:
        detail = f"unknown field [{name}] {unknown[0]}; allowed: {', '.join(known)}"
        raise JobError(f"{path}: {detail}", f"[{name}] {unknown[0]}", detail)
    defaults = cls()
    values = {
        k: _coerce_resolution(path, f"[{name}] {k}", v)
        if (name, k) == ("render", "resolution")
        else _coerce(path, f"[{name}] {k}", v, getattr(defaults, k))
        for k, v in data.items()
    }
    return cls(**values)


def _validate(path: str, job: JobSpec) -> None:
    m, s, c, light, r, e = job.motion, job.subjects, job.camera, job.lighting, job.render, job.executor
    # the name is the job's folder under output_root
    _check(
        path,
        "name",
        job.name not in ("", ".", "..") and not any(ch in job.name for ch in "/\\") and job.name.isprintable(),
        job.name,
        "a folder name: not empty, not . or .., no / or \\, no control characters",
    )
    _check(path, "[motion] clips", 1 <= m.clips <= 1_000_000, m.clips, "1 to 1000000")
    _check(path, "[motion] clip_frames", 1 <= m.clip_frames <= 100_000, m.clip_frames, "1 to 100000")
    _check(path, "[motion] fps", 1.0 <= m.fps <= 240.0, m.fps, "1 to 240")
    _check(path, "seed", job.seed >= 0, job.seed, "0 or more")
    for where, folder in (("output_root", job.output_root), ("[lighting] hdri_bank", light.hdri_bank)):
        _check(path, where, folder.strip() != "", folder, "a folder path, not empty")
    _check(path, "[motion] order", m.order in MOTION_ORDERS, m.order, ", ".join(MOTION_ORDERS))
    _check(path, "[motion] procedural_seed", m.procedural_seed >= 0, m.procedural_seed, "0 or more")
    if m.library != "procedural":
        lib = Path(m.library)
        if not m.library.strip():
            why = "it is empty"
        elif not lib.is_dir():
            why = f"{lib.absolute()} is not a folder"  # relative: from the folder datagen runs in
        else:
            why = f"{lib.absolute()} holds no library.json"
        _check(
            path,
            "[motion] library",
            m.library.strip() != "" and (lib / "library.json").is_file(),
            m.library,
            f'"procedural" or a motion library folder (one with library.json), but {why}; make a library '
            "with `datagen motions import SRC --out LIB` or `datagen motions generate --out LIB --count N`",
        )
    _check(path, "[subjects] count", 1 <= s.count <= 1_000_000, s.count, "1 to 1000000")
    _check(path, "[subjects] first_id", s.first_id >= 0, s.first_id, "0 or more")
    for name, lo_min, hi_max in (("distance_m", 0.5, 100.0), ("height_m", 0.0, 20.0), ("focal_length_mm", 5.0, 600.0)):
        lo, hi = getattr(c, name)
        _check(
            path,
            f"[camera] {name}",
            lo_min <= lo <= hi <= hi_max,
            [lo, hi],
            f"[low, high] with {lo_min} <= low <= high <= {hi_max}",
        )
    _check(path, "[camera] sensor_width_mm", 1.0 <= c.sensor_width_mm <= 100.0, c.sensor_width_mm, "1 to 100")
    lo, hi = c.person_height
    _check(
        path,
        "[camera] person_height",
        0.05 <= lo <= hi <= 0.96,
        [lo, hi],
        "[low, high] fractions of the frame height with 0.05 <= low <= high <= 0.96",
    )
    for name in ("partly_out", "handheld"):
        _check(path, f"[camera] {name}", 0.0 <= getattr(c, name) <= 1.0, getattr(c, name), "0 to 1 (a probability)")
    _check(path, "[camera] handheld_deg", 0.0 <= c.handheld_deg <= 10.0, c.handheld_deg, "0 to 10 degrees")
    _check(
        path,
        "[lighting] environments",
        len(set(light.environments)) == len(light.environments) and all(light.environments),
        list(light.environments),
        'empty (every environment of the bank) or different hdri ids of the bank, e.g. ["hdri:00", "photo:city"]',
    )
    lo, hi = light.intensity
    _check(
        path, "[lighting] intensity", 0.01 <= lo <= hi <= 100.0, [lo, hi], "[low, high] with 0.01 <= low <= high <= 100"
    )
    _check(path, "[render] preset", r.preset in PRESETS, r.preset, ", ".join(PRESETS))
    _check(path, "[render] engine", r.engine in ENGINES, r.engine, ", ".join(ENGINES))
    sizes = r.image_sizes
    shown = [list(size) for size in sizes] if len(sizes) > 1 else list(sizes[0])
    _check(
        path,
        "[render] resolution",
        all(16 <= w <= 8192 and 16 <= h <= 8192 for w, h in sizes) and len(set(sizes)) == len(sizes),
        shown,
        RESOLUTION_ALLOWED,
    )
    _check(path, "[render] samples", 1 <= r.samples <= 4096, r.samples, "1 to 4096")
    _check(path, "[render] max_bounces", 0 <= r.max_bounces <= 64, r.max_bounces, "0 to 64")
    _check(
        path,
        "[render] denoise_quality",
        r.denoise_quality in DENOISE_QUALITIES,
        r.denoise_quality,
        ", ".join(DENOISE_QUALITIES),
    )
    bad = [p for p in r.passes if p not in RENDER_PASSES]
    _check(
        path,
        "[render] passes",
        not bad and "combined" in r.passes,
        list(r.passes),
        f"a list from {', '.join(RENDER_PASSES)}, including combined",
    )
    _check(
        path,
        "[render] passes",
        not ("object_index" in r.passes and r.engine != "CYCLES"),
        list(r.passes),
        "object_index only with engine CYCLES (it is a Cycles pass)",
    )
    check_estimate_settings(path, job.estimate)
    _check(path, "[executor] kind", e.kind in EXECUTORS, e.kind, ", ".join(EXECUTORS))
    _check(path, "[executor] workers", 1 <= e.workers <= 4096, e.workers, "1 to 4096")
    _check(
        path,
        "[executor] threads_per_worker",
        0 <= e.threads_per_worker <= 1024,
        e.threads_per_worker,
        "0 (all cores) to 1024",
    )
    _check(path, "[executor] attempts", 1 <= e.attempts <= 100, e.attempts, "1 to 100")
    _check(
        path, "[executor] task_timeout_s", 1.0 <= e.task_timeout_s <= 7 * 86400, e.task_timeout_s, "1 to 604800 seconds"
    )


MAX_VARIANTS = 64


def check_estimate_settings(path: str, settings: EstimateSettings) -> None:
    """JobError naming the ``[estimate]`` field of ``path`` that is out of range."""
    _check(
        path, "[estimate] variants", 1 <= settings.variants <= MAX_VARIANTS, settings.variants, f"1 to {MAX_VARIANTS}"
    )
    kinds = settings.variant_kinds
    _check(
        path,
        "[estimate] variant_kinds",
        0 < len(kinds) == len(set(kinds)) and all(k in VARIANT_KINDS for k in kinds),
        list(kinds),
        f"a list of different kinds from {', '.join(VARIANT_KINDS)}",
    )
    weights = settings.variant_weights
    _check(
        path,
        "[estimate] variant_weights",
        not weights or (len(weights) == len(kinds) and min(weights) >= 0 and sum(weights) > 0),
        list(weights),
        f"empty (equal weights) or {len(kinds)} weights >= 0, one per variant kind, not all 0",
    )
    drawable = sum(1 for w in weights if w > 0) if weights else len(kinds)
    _check(
        path,
        "[estimate] ops_per_variant",
        1 <= settings.ops_per_variant <= drawable,
        settings.ops_per_variant,
        f"1 to {drawable} (the kinds that can be drawn)",
    )


def estimate_settings_from_dict(data: dict | None, path: str = "task.json [job] estimate") -> EstimateSettings:
    """The ``[estimate]`` table a task recorded (defaults for a task rendered before the table existed)."""
    settings = _table(path, "estimate", EstimateSettings, dict(data or {}))
    check_estimate_settings(path, settings)
    return settings


def parse_job(text: str, path: str = "<job>") -> JobSpec:
    """A validated JobSpec from TOML text; JobError on the first invalid field, naming the file,
    the field and, where the field is written in ``text``, its line."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise JobError(f"{path}: not valid TOML: {exc}") from None
    try:
        return _parse_data(data, path)
    except JobError as exc:
        line = field_line(text, exc.where) if exc.where else None
        if line is None:
            raise
        raise JobError(f"{exc} (line {line})", exc.where, exc.detail) from None


def _parse_data(data: dict, path: str) -> JobSpec:
    top = {f.name: f for f in fields(JobSpec) if f.name not in TABLES}
    unknown = sorted(set(data) - set(top) - set(TABLES))
    if unknown:
        allowed = ", ".join([*top, *(f"[{t}]" for t in TABLES)])
        kind = "table" if isinstance(data[unknown[0]], dict) else "field"
        shown = f"[{unknown[0]}]" if kind == "table" else unknown[0]
        detail = f"unknown {kind} {shown}; allowed: {allowed}"
        raise JobError(f"{path}: {detail}", unknown[0], detail)
    defaults = JobSpec()
    values = {k: _coerce(path, k, data[k], getattr(defaults, k)) for k in top if k in data}
    for name, cls in TABLES.items():
        table = data.get(name, {})
        if not isinstance(table, dict):
            detail = f"{name} = {table!r}: allowed a table [{name}]"
            raise JobError(f"{path}: {detail}", name, detail)
        values[name] = _table(path, name, cls, table)
    job = JobSpec(**values)
    _validate(path, job)
    return job


_HEADER = re.compile(r"^\s*\[\s*([A-Za-z0-9_\-]+(?:\s*\.\s*[A-Za-z0-9_\-]+)*)\s*\]")


def field_line(text: str, where: str) -> int | None:
    """The 1-based line of ``text`` where the field ``where`` (``[render] samples``,
    ``[camera] distance_m[1]``, ``seed``, ``[rendr]``'s ``rendr``) is written; None when it is
    not written there (a default, or a form this simple scan does not follow)."""
    match = re.fullmatch(r"(?:\[(\w+)\] )?(\w+)(?:\[\d+\])?", where)
    if match is None:
        return None
    table, key = match.groups()
    current = None
    for number, line in enumerate(text.splitlines(), 1):
        header = _HEADER.match(line)
        if header is not None:
            parts = [part.strip() for part in header.group(1).split(".")]
            current = parts[0]
            if parts == ([key] if table is None else [table, key]):  # a table where a field or none belongs
                return number
            continue
        assignment = re.match(r"^\s*([A-Za-z0-9_\-]+)\s*(?:\.\s*([A-Za-z0-9_\-]+)\s*)?=", line)
        if assignment is None:
            continue
        first, second = assignment.groups()
        if table is None and current is None and first == key:
            return number
        if table is not None and current == table and first == key:
            return number
        if table is not None and current is None and (first, second) == (table, key):  # render.samples = 4
            return number
    return None


def load_job(path: str | os.PathLike) -> JobSpec:
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise JobError(f"{path}: cannot read the job file: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise JobError(f"{path}: not a text file (byte {exc.start} is not UTF-8); a job file is TOML text") from None
    return parse_job(text, str(path))


# The camera per preset. tiny and preview (tests, smoke runs, a quick look) keep one fixed
# camera and the whole body in view, at least half the frame tall so a 128 px render still
# shows a body; demo and production film like real footage: some clips handheld, some
# with the feet or hands out of the frame, the person 30-95 % of the frame height.
PRESET_CAMERAS = {
    "tiny": CameraSettings(person_height=(0.5, 0.9)),
    "preview": CameraSettings(person_height=(0.5, 0.9)),
    "demo": CameraSettings(partly_out=0.15, handheld=0.3),
    "corpus": CameraSettings(partly_out=0.15, handheld=0.3),
    "production": CameraSettings(partly_out=0.15, handheld=0.3),
}


# K, the pairs made from each render, per preset: above 1 everywhere, so every job's
# estimate makes several pairs per clip; the small presets keep their tests' estimates short.
PRESET_VARIANTS = {"tiny": 2, "preview": 2, "demo": 4, "corpus": 8, "production": 4}


def job_for_preset(preset: str, output_root: str = "build/renders") -> JobSpec:
    """The job ``datagen render init --preset`` writes."""
    if preset not in PRESETS:
        raise JobError(f"--preset {preset!r}: allowed {', '.join(PRESETS)}")
    p = PRESETS[preset]
    sizes = {
        "tiny": (2, 4, 2),
        "demo": (8, 48, 4),
        "corpus": (240, 32, 120),
        "production": (1000, 240, 200),
        "preview": (4, 8, 4),
    }
    clips, frames, subjects = sizes.get(preset, (2, 4, 2))
    resolution = p.resolutions or p.resolution
    engine_passes = RENDER_PASSES if p.engine == "CYCLES" else tuple(x for x in RENDER_PASSES if x != "object_index")
    return JobSpec(
        name=f"{preset}-job",
        output_root=output_root,
        motion=MotionSettings(clips=clips, clip_frames=frames),
        subjects=SubjectSettings(count=subjects),
        camera=PRESET_CAMERAS.get(preset, CameraSettings()),
        render=RenderSettings(
            preset=preset,
            engine=p.engine,
            resolution=resolution,
            samples=p.samples,
            denoise=p.denoise,
            max_bounces=p.max_bounces,
            denoise_quality=p.denoise_quality,
            passes=engine_passes,
        ),
        estimate=EstimateSettings(variants=PRESET_VARIANTS.get(preset, EstimateSettings().variants)),
    )


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        # JSON's string escapes are TOML basic-string escapes; DEL is the one control
        # character TOML forbids that JSON leaves raw
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


_COMMENTS = {
    "name": "a name for the job (shown in status and logs)",
    "seed": "every random choice of every task derives from (seed, task id)",
    "output_root": "rendered clips and their ground truth go here (shared by all nodes for Ray)",
    "motion.library": '"procedural" (generated, no data needed) or a motion library folder',
    "motion.clips": "rendered clips in the job",
    "motion.clip_frames": "frames per rendered clip",
    "motion.fps": "frame rate of the rendered clips",
    "motion.procedural_seed": 'seed of the generated library (library = "procedural")',
    "motion.order": "sorted: task i renders library clip i (cycling, clip-id order); "
    "balanced: the categories take turns (an equal share of tasks each)",
    "subjects.count": "distinct bodies (shape and clothes from the subject id)",
    "subjects.first_id": "subject ids used: first_id .. first_id + count - 1",
    "camera.distance_m": "bounds on the horizontal distance to the subject, metres [low, high] "
    "(the distance follows from the lens and the person's size)",
    "camera.height_m": "camera height above the floor, metres [low, high]",
    "camera.focal_length_mm": "lens, mm, full-frame equivalent by horizontal field of view "
    "(the image width spans sensor_width_mm), drawn log-uniform [low, high]",
    "camera.sensor_width_mm": "sensor width, mm (horizontal fit; 36 = full frame)",
    "camera.person_height": "the person's image height, of the frame height, drawn per clip [low, high]",
    "camera.partly_out": "chance a clip has its feet or hands leave the frame (0 = whole body always in view)",
    "camera.handheld": "chance a clip's camera drifts slowly as if held by hand (0 = one fixed camera)",
    "camera.handheld_deg": "the handheld drift's largest tilt and pan, degrees (roll: half of it)",
    "lighting.hdri_bank": "HDRI bank folder (built on first use when missing)",
    "lighting.intensity": "per-clip light intensity multiplier, log-uniform [low, high]",
    "lighting.environments": "hdri ids a clip draws its environment from (empty: every one in the bank)",
    "render.preset": "tiny | demo | corpus | production | preview (the fields below override it)",
    "render.engine": "CYCLES | BLENDER_EEVEE | BLENDER_WORKBENCH",
    "render.resolution": "[width, height] pixels, or a list of sizes, one drawn per clip "
    "(e.g. [[384, 216], [320, 240], [256, 256]])",
    "render.samples": "samples per pixel",
    "render.denoise": "OpenImageDenoise on the Combined pass",
    "render.max_bounces": "Cycles light bounces (0 = direct light only)",
    "render.denoise_quality": "OpenImageDenoise quality: high | balanced | fast",
    "render.passes": "multilayer EXR passes: combined, depth, normal, vector, object_index (Cycles)",
    "estimate.variants": "K: pairs made from each render, the unvaried estimate included (1 = no variants)",
    "estimate.variant_kinds": "image-space variant kinds a variant draws from: " + ", ".join(VARIANT_KINDS),
    "estimate.variant_weights": "their weights, one per kind (empty: equal)",
    "estimate.ops_per_variant": "kinds combined in one variant (e.g. a crop, then H.264)",
    "executor.kind": "local (worker processes on this machine) | ray",
    "executor.workers": "worker processes (local) or actors (ray)",
    "executor.threads_per_worker": "render threads per worker; 0 = all cores",
    "executor.address": 'Ray cluster address for kind = "ray"; empty starts a local one',
    "executor.attempts": "tries per task before it is recorded as failed",
    "executor.task_timeout_s": "a task running longer is killed and retried",
}


def job_toml(job: JobSpec) -> str:
    """A commented TOML file that ``parse_job`` reads back to ``job``."""
    lines = [
        "# mocap-refinery render job. `datagen render run THIS.toml` runs it;",
        "# every field is optional (defaults shown).",
        "",
    ]
    for f in fields(JobSpec):
        if f.name not in TABLES:
            lines += [f"# {_COMMENTS[f.name]}", f"{f.name} = {_toml_value(getattr(job, f.name))}"]
    for name in TABLES:
        lines += ["", f"[{name}]"]
        table = getattr(job, name)
        for f in fields(table):
            lines += [f"# {_COMMENTS[f'{name}.{f.name}']}", f"{f.name} = {_toml_value(getattr(table, f.name))}"]
    return "\n".join(lines) + "\n"
