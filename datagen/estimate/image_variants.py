"""Image-space variants of a rendered clip: more (estimate, ground truth) pairs per Cycles frame.

A render costs seconds per frame; MediaPipe on it costs ~40x less. So the estimator runs K
times per rendered clip: once on the unvaried frames (variant 0) and K-1 times on **image
variants**, each a short list of :class:`VariantOp` (flip, crop, blur, noise, codecs, ...)
drawn by :func:`sample_variant` from a numpy Generator and applied by :func:`apply_variant`.
Each variant is its own paired clip: the estimate comes from the varied images, the ground
truth is the clean motion seen through the varied geometry. Nothing is added to the
estimated stream itself: a variant only changes the images (and, where it must, the camera
intrinsics, the image size, which frames are kept and the ground-truth 2D joints).

Ops run in one canonical order, whatever order they were listed in (:data:`CANONICAL_ORDER`):

1. geometry: ``frame_drop`` (keep every k-th frame), ``flip`` (horizontal mirror),
   ``crop`` (crop / zoom / shift, possibly cutting off part of the person), ``rescale``
   (down to a phone/webcam resolution and back up);
2. optics: ``defocus`` (disk or Gaussian blur), ``motion_blur`` (a linear kernel);
3. ``occluder`` (a bar, box, passer-by blob or polygon crossing the frame over the clip);
4. sensor: ``sensor_noise`` (Gaussian + signal-dependent), ``color`` (exposure, gamma and
   white balance in linear light);
5. codecs: ``jpeg`` (per frame), ``h264`` (the whole clip through a real encoder and decoder).

Every parameter a variant needs (including an integer ``seed`` for pixel noise and occluder
texture) is in its ops' ``params``, so ``apply_variant(ImageVariant.from_dict(v.to_dict()),
...)`` is bit-identical to ``apply_variant(v, ...)``.

Conventions: frames are (H, W, 3) uint8 **RGB**; pixel centres are at (i + 0.5, j + 0.5);
intrinsics are K = [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in those continuous pixel
coordinates, and joints_2d (T, J, 2) are (u, v) in them too. A flip returns
K' = [[fx, -s, W - cx], ...] with a positive focal length: it is the camera that sees the
scene mirrored through the camera's own x = 0 plane, so the caller mirrors the clean motion
left/right (smpl24 joints swap through ``MIRROR_INDICES``) and joint j's 2D becomes the
reflected 2D of source joint ``mirror_indices[j]``.

Video codec: PyAV (the ``av`` package, FFmpeg) is needed for ``h264`` only; its PyPI wheels
(18.1.1 here) bundle **libx264**, which :func:`sample_variant` records in the op's ``codec``
param. Where a PyAV build has no libx264 it falls back to libopenh264, then to ``mpeg4``
(MPEG-4 part 2, still a real lossy block codec) and records that. The encoder runs with one
thread, which makes x264's output a function of its input and options only (deterministic).
OpenCV (installed with MediaPipe) does the filtering, warping and JPEG; both are imported
lazily, so this module imports with numpy alone.

Cost per frame at 384x216 (a 120-frame clip, one core of a loaded 2-core machine; MediaPipe
takes ~15-30 ms a frame): frame_drop ~0, flip 0.2 ms, crop 0.6 ms, rescale 0.8 ms,
defocus 0.4-1.8 ms, motion_blur 0.9 ms, occluder 0.3-1 ms, sensor_noise 4 ms, color 0.5 ms,
jpeg 0.8 ms, h264 1.7-2.5 ms (libx264 veryfast encode + decode).
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from datagen.skeleton import MIRROR_INDICES
from datagen.srgb import linear_to_srgb, srgb_to_linear

VARIANT_KINDS: tuple[str, ...] = (
    "flip", "crop", "rescale", "defocus", "motion_blur", "sensor_noise",
    "color", "jpeg", "h264", "frame_drop", "occluder",
)  # fmt: skip

# The order ops are applied in: geometry, optics, occluder, sensor, codecs.
CANONICAL_ORDER: tuple[str, ...] = (
    "frame_drop", "flip", "crop", "rescale", "defocus", "motion_blur", "occluder",
    "sensor_noise", "color", "jpeg", "h264",
)  # fmt: skip
_ORDER = {kind: i for i, kind in enumerate(CANONICAL_ORDER)}

# Video encoders tried in turn for "h264" (the first PyAV offers wins), and the decoder of each.
VIDEO_ENCODERS: tuple[str, ...] = ("libx264", "libopenh264", "mpeg4")
_VIDEO_DECODERS = {"libx264": "h264", "libopenh264": "h264", "mpeg4": "mpeg4"}

# Sizes in pixels below are for a 216-pixel short side and scale with the image.
_REFERENCE_SHORT_SIDE = 216.0
# h264 bitrate levels (bits/s) for 384x216 at 30 fps, scaled by pixel count and frame rate.
_BITRATE_LEVELS = (150_000, 300_000, 600_000, 1_200_000, 2_000_000)
_REFERENCE_PIXEL_RATE = 384 * 216 * 30.0
_CUT_SIDES = ("bottom", "top", "left", "right")
_OCCLUDER_SHAPES = ("bar", "box", "blob", "polygon")


# --------------------------------------------------------------------------- params checks
# Each checker returns None when the value is fine, else what was expected (for the message).


def _is_num(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x)


def _num(lo: float = -math.inf, hi: float = math.inf, lo_open: bool = False) -> Callable:
    def check(x):
        ok = _is_num(x) and (x > lo if lo_open else x >= lo) and x <= hi
        return None if ok else f"a number in {'(' if lo_open else '['}{lo:g}, {hi:g}]"

    return check


def _int(lo: int, hi: int | None = None) -> Callable:
    def check(x):
        ok = isinstance(x, int) and not isinstance(x, bool) and x >= lo and (hi is None or x <= hi)
        return None if ok else f"an integer in [{lo}, {'inf' if hi is None else hi}]"

    return check


def _choice(*allowed: str) -> Callable:
    return lambda x: None if x in allowed else f"one of {', '.join(allowed)}"


def _vector(n: int, element: Callable) -> Callable:
    def check(x):
        ok = isinstance(x, list) and len(x) == n and all(element(e) is None for e in x)
        return None if ok else f"a list of {n} values, each {element(None)}"

    return check


def _polygons(x):
    def point_ok(p):
        return isinstance(p, list) and len(p) == 2 and all(_is_num(c) for c in p)

    ok = (
        isinstance(x, list)
        and len(x) > 0
        and all(isinstance(poly, list) and len(poly) >= 3 and all(point_ok(p) for p in poly) for poly in x)
    )
    return None if ok else "a non-empty list of polygons, each a list of >= 3 [x, y] number pairs"


_SEED = _int(0, 2**63 - 1)
_PARAM_SPECS: dict[str, dict[str, Callable]] = {
    "frame_drop": {"k": _int(1)},
    "flip": {},
    "crop": {
        "x0": _num(),
        "y0": _num(),
        "width": _num(0, lo_open=True),
        "height": _num(0, lo_open=True),
        "out_width": _int(1),
        "out_height": _int(1),
        "pad": _choice("edge", "black"),
        "aim": _choice("frame", *_CUT_SIDES),
    },
    "rescale": {"scale": _num(0, 1, lo_open=True)},
    "defocus": {"shape": _choice("disk", "gaussian"), "radius": _num(0, 64, lo_open=True)},
    "motion_blur": {"length": _num(1, 128), "angle_deg": _num(-360, 360)},
    "occluder": {
        "shape": _choice(*_OCCLUDER_SHAPES),
        "polygons": _polygons,
        "start": _vector(2, _num()),
        "end": _vector(2, _num()),
        "color": _vector(3, _int(0, 255)),
        "texture": _choice("flat", "noisy"),
        "noise_sigma": _num(0, 255),
        "seed": _SEED,
    },
    "sensor_noise": {"sigma": _num(0, 255), "shot_fraction": _num(0, 1), "seed": _SEED},
    "color": {
        "exposure": _num(0, 100, lo_open=True),
        "gamma": _num(0, 10, lo_open=True),
        "wb": _vector(3, _num(0, 10, lo_open=True)),
    },
    "jpeg": {"quality": _int(1, 100)},
    "h264": {
        "codec": _choice(*VIDEO_ENCODERS),
        "bitrate": _int(1),
        "gop": _int(1),
        "preset": _choice(
            "ultrafast", "superfast", "veryfast", "faster", "fast", "medium", "slow", "slower", "veryslow"
        ),
    },
}


def _check_kind(kind, where: str) -> None:
    if kind not in VARIANT_KINDS:
        raise ValueError(f"{where}: unknown kind {kind!r}; allowed kinds: {', '.join(VARIANT_KINDS)}")


# --------------------------------------------------------------------------- the records


@dataclass(frozen=True)
class VariantOp:
    """One image operation: ``kind`` (one of :data:`VARIANT_KINDS`) and its JSON-ready ``params``.

    The params are checked on construction (names, types, ranges): a ValueError names the
    bad field and what it allows.
    """

    kind: str
    params: dict

    def __post_init__(self) -> None:
        _check_kind(self.kind, "VariantOp")
        if not isinstance(self.params, dict):
            raise ValueError(f"VariantOp({self.kind}): params must be a dict, got {type(self.params).__name__}")
        spec = _PARAM_SPECS[self.kind]
        fields = ", ".join(spec) or "(none)"
        unknown = sorted(set(self.params) - set(spec))
        if unknown:
            raise ValueError(f"VariantOp({self.kind}): unknown field(s) {', '.join(unknown)}; allowed fields: {fields}")
        missing = [name for name in spec if name not in self.params]
        if missing:
            raise ValueError(f"VariantOp({self.kind}): missing field(s) {', '.join(missing)}; fields: {fields}")
        for name, check in spec.items():
            expected = check(self.params[name])
            if expected is not None:
                raise ValueError(f"VariantOp({self.kind}): field {name!r} = {self.params[name]!r}; expected {expected}")


@dataclass(frozen=True)
class ImageVariant:
    """A clip's k-th image variant: ``index`` (0: the unvaried frames, no ops) and its ops.

    The ops are kept in :data:`CANONICAL_ORDER` (re-sorted on construction), one per kind.
    """

    index: int
    ops: tuple[VariantOp, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.index, int) or isinstance(self.index, bool) or self.index < 0:
            raise ValueError(f"ImageVariant: index must be an integer >= 0, got {self.index!r}")
        ops = tuple(self.ops)
        for op in ops:
            if not isinstance(op, VariantOp):
                raise ValueError(f"ImageVariant: ops must be VariantOp records, got {type(op).__name__}")
        kinds = [op.kind for op in ops]
        repeated = sorted({k for k in kinds if kinds.count(k) > 1})
        if repeated:
            raise ValueError(f"ImageVariant: kind(s) {', '.join(repeated)} listed more than once")
        if self.index == 0 and ops:
            raise ValueError(f"ImageVariant: index 0 is the unvaried variant and has no ops, got {', '.join(kinds)}")
        object.__setattr__(self, "ops", tuple(sorted(ops, key=lambda op: _ORDER[op.kind])))

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(op.kind for op in self.ops)

    @property
    def label(self) -> str:
        """Short name: "none" for the unvaried variant, else the kinds joined by "+" ("flip+h264")."""
        return "+".join(self.kinds) or "none"

    def op(self, kind: str) -> VariantOp | None:
        """The op of this kind, or None."""
        return next((op for op in self.ops if op.kind == kind), None)

    def to_dict(self) -> dict:
        """{"index": k, "ops": [{"kind": ..., **params}, ...]}, JSON-ready (a deep copy)."""
        return {"index": self.index, "ops": [{"kind": op.kind, **copy.deepcopy(op.params)} for op in self.ops]}

    @classmethod
    def from_dict(cls, data: dict) -> ImageVariant:
        """Inverse of :meth:`to_dict`; a ValueError names the bad field and the allowed values."""
        if not isinstance(data, dict):
            raise ValueError(f"ImageVariant.from_dict: expected a dict, got {type(data).__name__}")
        extra = sorted(set(data) - {"index", "ops"})
        if extra or "index" not in data:
            raise ValueError(f"ImageVariant.from_dict: fields are index, ops; got {', '.join(sorted(data)) or 'none'}")
        ops_data = data.get("ops", [])
        if not isinstance(ops_data, list):
            raise ValueError(f"ImageVariant.from_dict: 'ops' must be a list, got {type(ops_data).__name__}")
        ops = []
        for i, entry in enumerate(ops_data):
            if not isinstance(entry, dict) or "kind" not in entry:
                raise ValueError(f"ImageVariant.from_dict: ops[{i}] must be a dict with a 'kind' field, got {entry!r}")
            _check_kind(entry["kind"], f"ImageVariant.from_dict: ops[{i}]")
            params = {k: copy.deepcopy(v) for k, v in entry.items() if k != "kind"}
            try:
                ops.append(VariantOp(entry["kind"], params))
            except ValueError as e:
                raise ValueError(f"ImageVariant.from_dict: ops[{i}]: {e}") from None
        return cls(data["index"], tuple(ops))


@dataclass(frozen=True)
class VariedFrames:
    """The frames of one variant and the geometry that goes with them.

    Attributes:
        frames: T' frames, (H', W', 3) uint8 RGB each.
        frame_indices: (T',) int64, the source frames kept (all but for ``frame_drop``).
        fps: the source fps, divided by k for ``frame_drop``.
        intrinsics: (3, 3) float64 K of the varied image.
        image_size: (W', H').
        flipped: a flip was applied: the caller mirrors the clean motion left/right.
        joints_2d: (T', J, 2) float64 ground-truth 2D joints in varied pixels (joint order of
            the mirrored motion when ``flipped``).
        visibility: (T', J) ground-truth visibility (the input's dtype), 0 where a joint left
            the frame or is under an occluder.
    """

    frames: list[np.ndarray]
    frame_indices: np.ndarray
    fps: float
    intrinsics: np.ndarray
    image_size: tuple[int, int]
    flipped: bool
    joints_2d: np.ndarray
    visibility: np.ndarray


# --------------------------------------------------------------------------- sampling


def _r(x: float, digits: int = 4) -> float:
    """A Python float, rounded so params read well in JSON (exactness does not depend on it)."""
    return round(float(x), digits)


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**31 - 1))


@functools.cache
def video_encoder() -> str:
    """The first of :data:`VIDEO_ENCODERS` this PyAV build offers (libx264 in PyAV's wheels)."""
    import av

    available = av.codec.codecs_available
    for name in VIDEO_ENCODERS:
        if name in available:
            try:
                av.codec.Codec(name, "w")
            except Exception:  # listed but not an encoder in this build
                continue
            return name
    raise RuntimeError(f"PyAV {av.__version__} offers none of the video encoders {', '.join(VIDEO_ENCODERS)}")


def _person_box(joints_2d, image_size) -> tuple[float, float, float, float]:
    """(u0, v0, u1, v1) bbox of the finite in-image joints of (T, J, 2) joints_2d, or a central default."""
    w, h = image_size
    if joints_2d is not None:
        uv = np.asarray(joints_2d, dtype=np.float64).reshape(-1, 2)
        inside = np.isfinite(uv).all(1) & (uv[:, 0] >= 0) & (uv[:, 0] < w) & (uv[:, 1] >= 0) & (uv[:, 1] < h)
        if inside.sum() >= 2:
            lo, hi = uv[inside].min(0), uv[inside].max(0)
            if hi[0] > lo[0] and hi[1] > lo[1]:
                return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
    # renders frame the person about the centre, 30-95% of the image height
    return 0.4 * w, 0.15 * h, 0.6 * w, 0.85 * h


def _sample_crop(rng, image_size, box) -> dict:
    """A crop of zoom 1.0-1.6 with the centre shifted up to 20% of the size; a third cut the person.

    The "cut" crops put one side of the crop inside the person's box (10-35% of its extent
    past the edge: feet at the bottom most often, then hands at the sides, the head at the
    top), zooming in further where the shift limit needs it.
    """
    w, h = image_size
    size = np.array([w, h], dtype=np.float64)
    lo, hi = np.array(box[:2]), np.array(box[2:])
    if rng.random() < 1 / 3:
        aim = str(rng.choice(_CUT_SIDES, p=[0.4, 0.15, 0.225, 0.225]))
        zoom = rng.uniform(1.15, 1.6)
        cut = rng.uniform(0.1, 0.35)
        axis = 1 if aim in ("bottom", "top") else 0
        s, extent = size[axis], hi[axis] - lo[axis]
        far = aim in ("bottom", "right")  # the crop's far edge (larger coordinate) cuts the person
        edge = hi[axis] - cut * extent if far else lo[axis] + cut * extent
        # the centre edge -/+ s / (2 zoom) must stay within 0.2 s of the image centre
        room = edge - 0.3 * s if far else 0.7 * s - edge
        if room > 0:
            zoom = min(max(zoom, s / (2 * room)), 1.6)
        centre = np.empty(2)
        centre[axis] = edge - s / (2 * zoom) if far else edge + s / (2 * zoom)
        other = 1 - axis
        centre[other] = 0.5 * (lo[other] + hi[other]) + rng.uniform(-0.05, 0.05) * size[other]
        centre = np.clip(centre, 0.3 * size, 0.7 * size)
    else:
        aim = "frame"
        zoom = rng.uniform(1.0, 1.45)
        # mostly inside the image: at most 5% of the size of padding
        limit = np.minimum(0.2 * size, 0.5 * (size - size / zoom) + 0.05 * size)
        centre = 0.5 * size + rng.uniform(-1.0, 1.0, 2) * limit
    crop = size / zoom
    x0, y0 = centre - 0.5 * crop
    return {
        "x0": _r(x0),
        "y0": _r(y0),
        # unrounded: width / height keep the source's aspect, so fx' / fy' = fx / fy exactly enough
        "width": float(crop[0]),
        "height": float(crop[1]),
        "out_width": int(w),
        "out_height": int(h),
        "pad": str(rng.choice(["edge", "black"])),
        "aim": aim,
    }


def _ellipse(cx, cy, rx, ry, n=24) -> np.ndarray:
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    return np.stack([cx + rx * np.cos(a), cy + ry * np.sin(a)], -1)


def _rect(cx, cy, w, h) -> np.ndarray:
    return np.array(
        [[cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2], [cx + w / 2, cy + h / 2], [cx - w / 2, cy + h / 2]]
    )


def _rotate(points: np.ndarray, angle_deg: float) -> np.ndarray:
    a = np.radians(angle_deg)
    r = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return points @ r.T


def _sample_occluder(rng, image_size, box) -> dict:
    """An occluder's outline (polygons about its centre) and a linear path across the person's box."""
    w, h = image_size
    shape = str(rng.choice(_OCCLUDER_SHAPES, p=[0.25, 0.25, 0.3, 0.2]))
    if shape == "bar":  # a pole or door edge: spans the frame's height, tilted a little
        polys = [_rotate(_rect(0, 0, rng.uniform(0.04, 0.12) * w, 1.6 * h), rng.uniform(-20, 20))]
    elif shape == "box":  # a sign, a bag, a car door
        polys = [_rotate(_rect(0, 0, rng.uniform(0.12, 0.3) * w, rng.uniform(0.15, 0.45) * h), rng.uniform(-15, 15))]
    elif shape == "blob":  # a passer-by: head, torso and legs
        hp = rng.uniform(0.5, 1.1) * h
        polys = [
            _ellipse(0, -0.41 * hp, 0.075 * hp, 0.09 * hp),
            _ellipse(0, -0.1 * hp, 0.15 * hp, 0.24 * hp),
            _rect(0, 0.27 * hp, 0.2 * hp, 0.46 * hp),
        ]
    else:  # a star-shaped random polygon: foliage, a shadow, a hand in front of the lens
        n = int(rng.integers(5, 10))
        angles = np.sort(rng.uniform(0, 2 * np.pi, n))
        radii = rng.uniform(0.5, 1.0, n) * rng.uniform(0.1, 0.25) * h
        polys = [np.stack([radii * np.cos(angles), radii * np.sin(angles)], -1)]
    (u0, v0, u1, v1) = box
    cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    # crosses the person's centre: from one side to the other, in either direction
    xs = [cu - rng.uniform(0.3, 0.7) * w, cu + rng.uniform(0.3, 0.7) * w]
    if rng.random() < 0.5:
        xs.reverse()
    if shape == "blob":  # walks level
        ys = [cv + rng.uniform(-0.15, 0.15) * h] * 2
    else:
        ys = list(cv + rng.uniform(-0.5, 0.5, 2) * (v1 - v0))
    noisy = bool(rng.random() < 0.5)
    return {
        "shape": shape,
        "polygons": [[[_r(x, 2), _r(y, 2)] for x, y in poly] for poly in polys],
        "start": [_r(xs[0], 2), _r(ys[0], 2)],
        "end": [_r(xs[1], 2), _r(ys[1], 2)],
        "color": [int(c) for c in rng.integers(0, 256, 3)],
        "texture": "noisy" if noisy else "flat",
        "noise_sigma": _r(rng.uniform(5, 25), 2) if noisy else 0.0,
        "seed": _seed(rng),
    }


def sample_variant(
    rng: np.random.Generator,
    index: int,
    kinds: Sequence[str],
    weights: Sequence[float] | None,
    ops_per_variant: int,
    image_size: tuple[int, int],
    fps: float,
    *,
    joints_2d: np.ndarray | None = None,
) -> ImageVariant:
    """Draw the ``index``-th variant of a clip of ``image_size`` (W, H) at ``fps``.

    ``index`` 0 is the unvaried variant (no ops; ``rng`` is not used). Otherwise draws
    ``ops_per_variant`` distinct kinds from ``kinds`` (with ``weights``, none: equal; without
    replacement) and then each kind's params, in canonical order. ``joints_2d`` (T, J, 2),
    optional, are the clip's ground-truth 2D joints in source pixels: with them the cutting
    crops and the occluder's path aim at the person's box, without them at a central box
    (renders frame the person about the centre).
    """
    if not isinstance(index, int | np.integer) or index < 0:
        raise ValueError(f"sample_variant: index must be an integer >= 0, got {index!r}")
    kinds = tuple(kinds)
    for kind in kinds:
        _check_kind(kind, "sample_variant: kinds")
    if len(set(kinds)) != len(kinds):
        raise ValueError(f"sample_variant: kinds has repeats: {', '.join(kinds)}")
    if weights is None:
        w = np.ones(len(kinds))
    else:
        w = np.asarray(weights, dtype=np.float64)
        if w.shape != (len(kinds),) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(
                f"sample_variant: weights must be {len(kinds)} finite numbers >= 0 (one per kind), got {list(weights)}"
            )
    if len(image_size) != 2 or min(image_size) < 1:
        raise ValueError(f"sample_variant: image_size must be (W, H) >= 1, got {image_size!r}")
    if not fps > 0:
        raise ValueError(f"sample_variant: fps must be > 0, got {fps!r}")
    if index == 0:
        return ImageVariant(0, ())
    drawable = int(np.count_nonzero(w))
    if not isinstance(ops_per_variant, int | np.integer) or not 1 <= ops_per_variant <= drawable:
        raise ValueError(
            f"sample_variant: ops_per_variant must be in [1, {drawable}] (the kinds with weight > 0), got {ops_per_variant!r}"
        )
    picked = rng.choice(len(kinds), size=int(ops_per_variant), replace=False, p=w / w.sum())
    chosen = sorted((kinds[i] for i in picked), key=_ORDER.__getitem__)

    width, height = int(image_size[0]), int(image_size[1])
    px = min(width, height) / _REFERENCE_SHORT_SIDE
    box = _person_box(joints_2d, (width, height))
    fps_eff = float(fps)
    ops = []
    for kind in chosen:
        if kind == "frame_drop":
            k = int(rng.choice([2, 3]))
            fps_eff = fps / k
            params = {"k": k}
        elif kind == "flip":
            params = {}
            box = (width - box[2], box[1], width - box[0], box[3])
        elif kind == "crop":
            params = _sample_crop(rng, (width, height), box)
            sx, sy = params["out_width"] / params["width"], params["out_height"] / params["height"]
            box = ((box[0] - params["x0"]) * sx, (box[1] - params["y0"]) * sy,
                   (box[2] - params["x0"]) * sx, (box[3] - params["y0"]) * sy)  # fmt: skip
        elif kind == "rescale":
            params = {"scale": _r(rng.uniform(0.35, 0.75))}
        elif kind == "defocus":
            params = {
                "shape": str(rng.choice(["disk", "gaussian"])),
                "radius": _r(max(1.0, rng.uniform(1.0, 4.0) * px), 3),
            }
        elif kind == "motion_blur":
            params = {"length": _r(max(1.0, rng.uniform(3.0, 9.0) * px), 3), "angle_deg": _r(rng.uniform(0, 180), 2)}
        elif kind == "occluder":
            params = _sample_occluder(rng, (width, height), box)
        elif kind == "sensor_noise":
            params = {
                "sigma": _r(rng.uniform(2, 10), 3),
                "shot_fraction": _r(rng.uniform(0.3, 0.9), 3),
                "seed": _seed(rng),
            }
        elif kind == "color":
            params = {
                "exposure": _r(np.exp(rng.uniform(np.log(0.5), np.log(1.6)))),
                "gamma": _r(np.exp(rng.uniform(np.log(0.8), np.log(1.25)))),
                "wb": [_r(g) for g in rng.uniform(0.85, 1.15, 3)],
            }
        elif kind == "jpeg":
            params = {"quality": int(rng.integers(15, 71))}
        else:  # h264
            level = _BITRATE_LEVELS[int(rng.integers(len(_BITRATE_LEVELS)))]
            rate = width * height * fps_eff / _REFERENCE_PIXEL_RATE
            params = {
                "codec": video_encoder(),
                "bitrate": max(10_000, int(round(level * rate, -3))),
                "gop": max(1, int(round(fps_eff * float(rng.choice([1.0, 2.0, 4.0]))))),
                "preset": "veryfast",  # what a phone or webcam encoder affords in real time
            }
        ops.append(VariantOp(kind, params))
    return ImageVariant(int(index), tuple(ops))


# --------------------------------------------------------------------------- applying


def _check_inputs(frames, intrinsics, joints_2d, visibility, fps):
    if isinstance(frames, np.ndarray) and frames.ndim == 4:
        frames = list(frames)
    frames = list(frames)
    if not frames:
        raise ValueError("apply_variant: frames is empty; expected T >= 1 frames of shape (H, W, 3) uint8")
    for i, f in enumerate(frames):
        if not isinstance(f, np.ndarray) or f.ndim != 3 or f.shape[2] != 3 or f.dtype != np.uint8:
            found = f"{f.shape} {f.dtype}" if isinstance(f, np.ndarray) else type(f).__name__
            raise ValueError(f"apply_variant: frames[{i}] is {found}; expected shape (H, W, 3) uint8")
        if f.shape != frames[0].shape:
            raise ValueError(
                f"apply_variant: frames[{i}] has shape {f.shape}; expected {frames[0].shape} like frames[0]"
            )
    t = len(frames)
    k = np.asarray(intrinsics, dtype=np.float64)
    if k.shape != (3, 3) or not np.all(np.isfinite(k)):
        raise ValueError(f"apply_variant: intrinsics has shape {k.shape}; expected (3, 3) finite")
    j2 = np.asarray(joints_2d, dtype=np.float64)
    if j2.ndim != 3 or j2.shape[0] != t or j2.shape[2] != 2:
        raise ValueError(f"apply_variant: joints_2d has shape {j2.shape}; expected ({t}, J, 2) for {t} frames")
    vis = np.asarray(visibility)
    if vis.shape != j2.shape[:2]:
        raise ValueError(f"apply_variant: visibility has shape {vis.shape}; expected {j2.shape[:2]} (T, J)")
    if not fps > 0:
        raise ValueError(f"apply_variant: fps must be > 0, got {fps!r}")
    return frames, k, j2, vis


def apply_variant(
    variant: ImageVariant,
    frames: Sequence[np.ndarray],
    intrinsics: np.ndarray,
    joints_2d: np.ndarray,
    visibility: np.ndarray,
    fps: float,
    mirror_indices: Sequence[int] = MIRROR_INDICES,
) -> VariedFrames:
    """Apply ``variant`` to a clip and carry its geometry along.

    Args:
        frames: T frames, (H, W, 3) uint8 RGB, all the same size (a (T, H, W, 3) array works).
        intrinsics: (3, 3) K of the source frames.
        joints_2d: (T, J, 2) ground-truth 2D joints (u, v) in source pixels.
        visibility: (T, J) ground-truth visibility (bool or float).
        fps: the source frame rate.
        mirror_indices: (J,) each joint's left/right counterpart, used by a flip.

    Returns the :class:`VariedFrames`. The unvaried variant returns the same frame objects and
    the same geometry. Deterministic: the same variant and inputs give bit-identical frames.
    """
    frames, k, j2, vis = _check_inputs(frames, intrinsics, joints_2d, visibility, fps)
    h, w = frames[0].shape[:2]
    indices = np.arange(len(frames), dtype=np.int64)
    fps = float(fps)
    flipped = False
    if not variant.ops:
        return VariedFrames(frames, indices, fps, k.copy(), (w, h), False, j2.copy(), vis.copy())
    j2, vis, k = j2.copy(), vis.copy(), k.copy()
    for op in variant.ops:  # already in canonical order
        p = op.params
        if op.kind == "frame_drop":
            keep = np.arange(0, len(frames), p["k"])
            frames = [frames[i] for i in keep]
            indices, j2, vis, fps = indices[keep], j2[keep], vis[keep], fps / p["k"]
        elif op.kind == "flip":
            frames, k, j2, vis = _flip(frames, k, j2, vis, mirror_indices)
            flipped = True
        elif op.kind == "crop":
            frames, k, j2, vis = _crop(frames, k, j2, vis, p)
            h, w = frames[0].shape[:2]
        elif op.kind == "rescale":
            frames = _rescale(frames, p["scale"])
        elif op.kind == "defocus":
            frames = _defocus(frames, p["shape"], p["radius"])
        elif op.kind == "motion_blur":
            frames = _motion_blur(frames, p["length"], p["angle_deg"])
        elif op.kind == "occluder":
            frames, vis = _occlude(frames, j2, vis, p)
        elif op.kind == "sensor_noise":
            frames = _sensor_noise(frames, p["sigma"], p["shot_fraction"], p["seed"])
        elif op.kind == "color":
            frames = _color(frames, p["exposure"], p["gamma"], p["wb"])
        elif op.kind == "jpeg":
            frames = _jpeg(frames, p["quality"])
        else:  # h264
            frames = video_round_trip(frames, fps, p["codec"], p["bitrate"], p["gop"], p["preset"])
    return VariedFrames(frames, indices, fps, k, (w, h), flipped, j2, vis)


def _inside(j2: np.ndarray, w: int, h: int) -> np.ndarray:
    """(T, J) bool: the joint lies in [0, w) x [0, h) (NaN: outside)."""
    u, v = j2[..., 0], j2[..., 1]
    return (u >= 0) & (u < w) & (v >= 0) & (v < h)


def _flip(frames, k, j2, vis, mirror_indices):
    """Horizontal mirror; joint j takes source joint mirror_indices[j]'s reflected 2D (u' = W - u)."""
    import cv2

    w = frames[0].shape[1]
    m = np.asarray(mirror_indices, dtype=np.int64)
    if m.shape != (j2.shape[1],) or sorted(m.tolist()) != list(range(j2.shape[1])):
        raise ValueError(
            f"apply_variant: mirror_indices must be a permutation of the {j2.shape[1]} joints, got {list(mirror_indices)}"
        )
    j2 = j2[:, m]
    j2[..., 0] = w - j2[..., 0]
    # the mirrored scene seen by a camera with a positive focal length: u' = W - u
    k = k.copy()
    k[0, 1], k[0, 2] = -k[0, 1], w - k[0, 2]
    return [cv2.flip(f, 1) for f in frames], k, j2, vis[:, m]


def _crop(frames, k, j2, vis, p):
    """Crop (x0, y0, width, height) of the source, resized to (out_width, out_height); K and joints follow."""
    import cv2

    h, w = frames[0].shape[:2]
    ow, oh = p["out_width"], p["out_height"]
    sx, sy = ow / p["width"], oh / p["height"]
    x0, y0 = p["x0"], p["y0"]
    # u' = (u - x0) sx in continuous coordinates; OpenCV's pixel i sits at continuous i + 0.5
    m = np.array([[sx, 0.0, (0.5 - x0) * sx - 0.5], [0.0, sy, (0.5 - y0) * sy - 0.5]])
    border = cv2.BORDER_REPLICATE if p["pad"] == "edge" else cv2.BORDER_CONSTANT
    out = [cv2.warpAffine(f, m, (ow, oh), flags=cv2.INTER_LINEAR, borderMode=border, borderValue=0) for f in frames]
    a = np.array([[sx, 0.0, -x0 * sx], [0.0, sy, -y0 * sy], [0.0, 0.0, 1.0]])
    was_inside = _inside(j2, w, h)  # a joint in the padding was not in the source image either
    j2 = np.stack([(j2[..., 0] - x0) * sx, (j2[..., 1] - y0) * sy], -1)
    vis = vis.copy()
    vis[~(was_inside & _inside(j2, ow, oh))] = 0
    return out, a @ k, j2, vis


def _rescale(frames, scale):
    """Down to ``scale`` of the size (area average, as a small sensor or stream would) and back up (bilinear)."""
    import cv2

    h, w = frames[0].shape[:2]
    small = (max(1, round(w * scale)), max(1, round(h * scale)))
    return [
        cv2.resize(cv2.resize(f, small, interpolation=cv2.INTER_AREA), (w, h), interpolation=cv2.INTER_LINEAR)
        for f in frames
    ]


def _disk_kernel(radius: float, supersample: int = 4) -> np.ndarray:
    """(n, n) float32 anti-aliased disk of ``radius`` pixels (each tap's covered area), summing to 1."""
    half = int(math.ceil(radius - 0.5)) if radius > 0.5 else 0
    n = 2 * half + 1
    offsets = (np.arange(n * supersample) + 0.5) / supersample - n / 2
    cover = (offsets[:, None] ** 2 + offsets[None, :] ** 2 <= radius**2).astype(np.float64)
    kernel = cover.reshape(n, supersample, n, supersample).mean((1, 3))
    return (kernel / kernel.sum()).astype(np.float32)


def _defocus(frames, shape, radius):
    """Disk (a lens's aperture) or Gaussian blur; the Gaussian's sigma is radius / 2 (the disk's second moment)."""
    import cv2

    if shape == "gaussian":
        return [cv2.GaussianBlur(f, (0, 0), sigmaX=radius / 2, borderType=cv2.BORDER_REFLECT_101) for f in frames]
    kernel = _disk_kernel(radius)
    return [cv2.filter2D(f, -1, kernel, borderType=cv2.BORDER_REFLECT_101) for f in frames]


def _line_kernel(length: float, angle_deg: float) -> np.ndarray:
    """(n, n) float32 kernel of a centred segment of ``length`` pixels at ``angle_deg`` (image axes), summing to 1."""
    half = int(math.ceil(length / 2))
    n = 2 * half + 1
    s = np.linspace(-length / 2, length / 2, 8 * int(math.ceil(length)) + 1)
    a = np.radians(angle_deg)
    x, y = half + s * np.cos(a), half + s * np.sin(a)
    # bilinear splat of the samples: the segment is anti-aliased
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = x - x0, y - y0
    kernel = np.zeros((n + 1, n + 1))
    for dx, dy, wt in ((0, 0, (1 - fx) * (1 - fy)), (1, 0, fx * (1 - fy)), (0, 1, (1 - fx) * fy), (1, 1, fx * fy)):
        np.add.at(kernel, (y0 + dy, x0 + dx), wt)
    kernel = kernel[:n, :n]
    return (kernel / kernel.sum()).astype(np.float32)


def _motion_blur(frames, length, angle_deg):
    import cv2

    kernel = _line_kernel(length, angle_deg)
    return [cv2.filter2D(f, -1, kernel, borderType=cv2.BORDER_REFLECT_101) for f in frames]


def _frame_rng(seed: int, i: int) -> np.random.Generator:
    """Frame i's generator of an op: independent streams, the same for the same (seed, i)."""
    return np.random.default_rng(np.random.SeedSequence([seed, i]))


def _occluder_mask(polygons: list[np.ndarray], centre: np.ndarray, w: int, h: int) -> np.ndarray:
    import cv2

    mask = np.zeros((h, w), np.uint8)
    for poly in polygons:
        # 4 fractional bits; OpenCV's pixel i is at continuous i + 0.5
        pts = np.round((poly + centre - 0.5) * 16).astype(np.int32)
        cv2.fillPoly(mask, [pts], 1, lineType=cv2.LINE_8, shift=4)
    return mask.view(bool)


def _occlude(frames, j2, vis, p):
    """Draw the occluder at its place on each frame (linear from start to end); joints under it get visibility 0."""
    h, w = frames[0].shape[:2]
    t = len(frames)
    polygons = [np.asarray(poly, dtype=np.float64) for poly in p["polygons"]]
    start, end = np.asarray(p["start"], np.float64), np.asarray(p["end"], np.float64)
    color = np.asarray(p["color"], np.float32)
    vis = vis.copy()
    ui = np.floor(np.nan_to_num(j2[..., 0], nan=-1.0)).astype(np.int64)
    vi = np.floor(np.nan_to_num(j2[..., 1], nan=-1.0)).astype(np.int64)
    inside = _inside(j2, w, h)
    out = []
    for i, frame in enumerate(frames):
        frac = i / (t - 1) if t > 1 else 0.5
        mask = _occluder_mask(polygons, start + frac * (end - start), w, h)
        frame = frame.copy()
        count = int(mask.sum())
        if count:
            if p["texture"] == "noisy":
                noise = _frame_rng(p["seed"], i).standard_normal((count, 3), dtype=np.float32) * p["noise_sigma"]
                frame[mask] = np.clip(np.rint(color + noise), 0, 255).astype(np.uint8)
            else:
                frame[mask] = color.astype(np.uint8)
            covered = inside[i] & mask[np.clip(vi[i], 0, h - 1), np.clip(ui[i], 0, w - 1)]
            vis[i, covered] = 0
        out.append(frame)
    return out, vis


def _sensor_noise(frames, sigma, shot_fraction, seed):
    """Read noise + shot noise: variance sigma^2 ((1 - f) + f x / 128) at level x (sigma is the std at mid-grey)."""
    out = []
    read_var, shot_gain = sigma**2 * (1.0 - shot_fraction), sigma**2 * shot_fraction / 128.0
    for i, f in enumerate(frames):
        x = f.astype(np.float32)
        std = np.sqrt(read_var + shot_gain * x)
        x += std * _frame_rng(seed, i).standard_normal(f.shape, dtype=np.float32)
        out.append(np.clip(np.rint(x), 0, 255).astype(np.uint8))
    return out


def _color(frames, exposure, gamma, wb):
    """Exposure and white balance (gains) in linear light, then a gamma on it; one 256-level LUT per channel."""
    import cv2

    levels = srgb_to_linear(np.arange(256) / 255.0)
    gains = exposure * np.asarray(wb, dtype=np.float64)
    linear = np.clip(levels[:, None] * gains[None, :], 0.0, 1.0) ** gamma  # (256, 3)
    lut = np.clip(np.rint(linear_to_srgb(linear) * 255.0), 0, 255).astype(np.uint8).reshape(1, 256, 3)
    return [cv2.LUT(f, lut) for f in frames]


def _jpeg(frames, quality):
    import cv2

    out = []
    for f in frames:
        # OpenCV's JPEG takes BGR: the luma/chroma split is right only in its channel order
        ok, data = cv2.imencode(".jpg", cv2.cvtColor(f, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
        if not ok:
            raise RuntimeError(f"OpenCV could not JPEG-encode a {f.shape} frame")
        out.append(cv2.cvtColor(cv2.imdecode(data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB))
    return out


def video_round_trip(
    frames: Sequence[np.ndarray], fps: float, codec: str, bitrate: int, gop: int, preset: str = "veryfast"
) -> list[np.ndarray]:
    """T frames (H, W, 3) uint8 RGB -> T frames encoded with ``codec`` at ``bitrate`` bits/s and decoded.

    yuv420p needs an even size: odd frames are edge-padded and cropped back. One encoder
    thread, so the output depends on the input and the options only. In memory.
    """
    import av

    if codec not in av.codec.codecs_available:
        raise RuntimeError(f"PyAV {av.__version__} has no {codec!r} encoder; this build offers: {video_encoder()}")
    h, w = frames[0].shape[:2]
    ph, pw = h % 2, w % 2
    rate = Fraction(fps).limit_denominator(1001)
    encoder = av.CodecContext.create(codec, "w")
    encoder.width, encoder.height = w + pw, h + ph
    encoder.pix_fmt = "yuv420p"
    encoder.framerate, encoder.time_base = rate, 1 / rate
    encoder.bit_rate = int(bitrate)
    encoder.gop_size = int(gop)
    encoder.thread_count = 1
    if codec == "libx264":
        encoder.options = {"preset": preset}
    packets = []
    for i, f in enumerate(frames):
        if ph or pw:
            f = np.pad(f, ((0, ph), (0, pw), (0, 0)), mode="edge")
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(f), format="rgb24")
        frame.pts = i
        packets.extend(encoder.encode(frame))
    packets.extend(encoder.encode(None))  # flush: every frame out
    decoder = av.CodecContext.create(_VIDEO_DECODERS[codec], "r")
    decoder.thread_count = 1
    decoded = []
    for packet in [*packets, None]:
        decoded.extend(f.to_ndarray(format="rgb24")[:h, :w] for f in decoder.decode(packet))
    if len(decoded) != len(frames):
        raise RuntimeError(f"{codec} round trip gave {len(decoded)} frames for {len(frames)}")
    return [np.ascontiguousarray(f) for f in decoded]
