"""A noise model of the real estimator, fitted from real pairs and sampled for simulated ones.

The error of a pair is, per frame, 75 channels: each joint's local rotation error
``e = log(q_clean^-1 q_noisy)`` (axis-angle, the joint's own frame, 24 x 3) and the root
translation error ``noisy - clean`` (ground frame, metres, 3). The model keeps:

- ``bias``: the mean error; each calibration clip's mean error (``clip_means``, a
  view-dependent offset correlated across joints), its linear drift over the clip
  (``clip_drifts``) and how large its remaining within-clip error
  was per channel (``clip_scales``, relative): a simulated clip takes both from one
  calibration clip drawn in proportion to its frames, so calm and hard clips keep
  their share and the pooled statistics come out as measured; so does its share of
  low-confidence frames per joint (``clip_low_confidence``). A simulated clip of a
  category the calibration has takes a calibration clip of that category (an idle
  clip's noise from an idle clip);
- the within-clip error (each clip's mean removed, each low-confidence joint's error
  divided by its ``occluded_scale``): its ``covariance`` across channels, so errors that
  go together (a twist the fit cannot see, shared by a hip and a knee) stay together,
  and each channel's ``autocorrelation`` at lags 0..MAX_LAG. Sampling filters
  cross-correlated white innovations through one AR(5) filter per channel, fitted to
  that channel's lags 1-5 (Yule-Walker): each channel's autocorrelation comes out as
  measured at those lags, its variance exactly, and the innovations' covariance is
  chosen so the channels' covariance comes out as measured (nearest valid matrix);
- ``occluded_scale``: how much larger a joint's error is where its confidence is < 0.5;
- dropouts (frames without a detection: rate and mean burst length, a two-state
  Markov chain; the fit holds the pose through them), each joint's low-confidence rate
  and burst length, and the rate of left/right limb swaps.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import uniform_filter1d

from datagen.mirror import mirror_local_quat_wxyz
from datagen.rotations import axis_angle_to_quat_wxyz, quat_wxyz_multiply
from datagen.shards.pair_errors import CHANNELS, lagged_products, pair_errors
from datagen.skeleton import JOINT_NAMES, NUM_JOINTS

NOISE_MODEL_FORMAT = "mocap-refinery/estimator-noise"
NOISE_MODEL_VERSION = 1
MAX_LAG = 30
AR_ORDER = 5
LOW_CONFIDENCE = 0.5
MAX_ROTATION_ERROR = 0.9 * np.pi
OCCLUSION_RAMP_FRAMES = 5  # the extra error of an occluded joint fades in and out over this many frames


@dataclass(frozen=True)
class NoiseModel:
    source: str  # the estimator the model was fitted to, e.g. "mediapipe-blazepose-full"
    clips: int
    frames: int
    fps: float
    bias: list  # (C,) radians for rotations, metres for the root
    clip_means: list  # (N, C) each calibration clip's mean error
    clip_drifts: list  # (N, C) each calibration clip's linear drift of the error over the whole clip
    clip_scales: list  # (N, C) each calibration clip's within-clip error RMS over the pooled one
    clip_frames: list  # (N,)
    clip_categories: list  # (N,) motion category of each calibration clip
    clip_low_confidence: list  # (N, J) each calibration clip's share of low-confidence frames per joint
    covariance: list  # (C, C) of the within-clip error (occlusion factor taken out)
    autocorrelation: list  # (C, MAX_LAG + 1) of each channel's within-clip error, lag 0 = 1
    occluded_scale: list  # (NUM_JOINTS,)
    dropout_rate: float  # fraction of frames without a detection
    dropout_burst: float  # mean length of a run of such frames
    low_confidence_rate: list  # (NUM_JOINTS,)
    low_confidence_burst: list  # (NUM_JOINTS,)
    swap_rate: float  # fraction of frames whose left and right limbs came out swapped
    confidence_mean: list  # (NUM_JOINTS,) mean confidence where not low

    def save(self, path: str | Path) -> None:
        from datagen.atomic_file import write_text_atomic

        data = {"format": NOISE_MODEL_FORMAT, "version": NOISE_MODEL_VERSION, **asdict(self)}
        write_text_atomic(Path(path), json.dumps(data) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> NoiseModel:
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path}: cannot read the noise model: {exc}") from None
        if not isinstance(data, dict):
            raise ValueError(f"{path}: holds a JSON {type(data).__name__}, expected the noise model's object")
        if data.get("format") != NOISE_MODEL_FORMAT or data.get("version") != NOISE_MODEL_VERSION:
            raise ValueError(
                f"{path}: format {data.get('format')!r} version {data.get('version')!r}; "
                f"expected {NOISE_MODEL_FORMAT!r} version {NOISE_MODEL_VERSION}"
            )
        fields = {k: data[k] for k in cls.__dataclass_fields__ if k in data}
        missing = set(cls.__dataclass_fields__) - set(fields)
        if missing:
            raise ValueError(f"{path}: missing {', '.join(sorted(missing))}")
        _check_fields(path, fields)
        return cls(**fields)


def _check_fields(path: Path, fields: dict) -> None:
    """Every field's shape and range, so a damaged file is refused here and not deep inside sampling."""
    n = len(fields["clip_frames"]) if isinstance(fields["clip_frames"], list) else -1
    shapes = {
        "bias": (CHANNELS,),
        "clip_means": (n, CHANNELS),
        "clip_drifts": (n, CHANNELS),
        "clip_scales": (n, CHANNELS),
        "clip_frames": (n,),
        "clip_low_confidence": (n, NUM_JOINTS),
        "covariance": (CHANNELS, CHANNELS),
        "autocorrelation": (CHANNELS, MAX_LAG + 1),
        "occluded_scale": (NUM_JOINTS,),
        "low_confidence_rate": (NUM_JOINTS,),
        "low_confidence_burst": (NUM_JOINTS,),
        "confidence_mean": (NUM_JOINTS,),
    }
    for name, shape in shapes.items():
        try:
            values = np.asarray(fields[name], dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(f"{path}: field {name!r} is not an array of numbers, expected shape {shape}") from None
        limit = 1e9 if name == "clip_frames" else 1e6  # errors in radians and metres, rates, scales
        if values.shape != shape or not (np.abs(values) < limit).all():
            raise ValueError(
                f"{path}: field {name!r} has shape {values.shape}"
                + ("" if values.shape != shape else f" with NaN, inf or values past {limit:g}")
                + f", expected finite {shape}"
            )
        fields[name] = values.tolist()  # floats: an integer too big for float64 would otherwise stay a Python int
    for name in ("dropout_rate", "swap_rate"):
        if not (isinstance(fields[name], (int, float)) and 0 <= fields[name] <= 1):
            raise ValueError(f"{path}: field {name!r} is {fields[name]!r}, expected a fraction 0 to 1")
    for name, low in (("dropout_burst", 0.0), ("fps", 1e-9)):
        if not (isinstance(fields[name], (int, float)) and low <= fields[name] < 1e6):
            raise ValueError(f"{path}: field {name!r} is {fields[name]!r}, expected a number {low:g} to 1e6")
    if not (
        np.all(np.asarray(fields["low_confidence_rate"]) >= 0)
        and np.all(np.asarray(fields["low_confidence_rate"]) <= 1)
    ):
        raise ValueError(f"{path}: field 'low_confidence_rate' has values outside 0 to 1")
    categories = fields["clip_categories"]
    if n < 1 or not isinstance(categories, list) or len(categories) != n:
        raise ValueError(f"{path}: field 'clip_categories' must list one category per calibration clip ({n})")


def _runs(mask: np.ndarray) -> list[int]:
    """Lengths of the runs of True in a (T,) bool array."""
    padded = np.concatenate([[False], mask, [False]])
    edges = np.flatnonzero(np.diff(padded.astype(int)))
    return list(edges[1::2] - edges[::2])


def swapped_frames(clean_positions: np.ndarray, noisy_positions: np.ndarray) -> np.ndarray:
    """(T,) True where the noisy joints are far closer to the clean ones with left and right exchanged."""
    from datagen.skeleton import MIRROR_INDICES

    centred = lambda p: p - p[:, :1]  # noqa: E731
    c, n = centred(clean_positions), centred(noisy_positions)
    straight = np.linalg.norm(n - c, axis=-1).mean(-1)
    exchanged = np.linalg.norm(n[:, list(MIRROR_INDICES)] - c, axis=-1).mean(-1)
    return exchanged < 0.5 * straight


def _occlusion_scale_per_frame(low: np.ndarray, occluded_scale: np.ndarray) -> np.ndarray:
    """(T, J) error multiplier: ``occluded_scale`` on low-confidence frames, ramped at the edges."""
    scale = np.where(low, occluded_scale, 1.0)
    if len(scale) >= OCCLUSION_RAMP_FRAMES:  # shorter clips keep their steps
        # A centred moving average over time, the first and last frames repeated past the ends.
        scale = uniform_filter1d(scale, OCCLUSION_RAMP_FRAMES, axis=0, mode="nearest")
    return scale


def _channel_scale(joint_scale: np.ndarray) -> np.ndarray:
    """(T, J) per-joint multiplier -> (T, C) per channel (the root's channels unscaled)."""
    return np.concatenate([np.repeat(joint_scale, 3, axis=1), np.ones((len(joint_scale), 3))], axis=1)


def fit_noise_model(clips: list, fps: float) -> NoiseModel:
    """Fit the model to paired clips (schema ``Clip`` with clean motion)."""
    from datagen.kinematics import forward_kinematics

    pairs = [c for c in clips if c.clean is not None]
    if not pairs:
        raise ValueError("calibration needs paired clips (with clean motion); got streams only")
    per_clip = []  # (centred, detrended error of kept frames, low mask of kept frames)
    clip_low, spans, categories = [], [], []
    means = []
    frames = dropped_frames = swaps = 0
    drop_runs, low_runs = [], [[] for _ in range(NUM_JOINTS)]
    low_frames, conf_sum, conf_count = np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS), np.zeros(NUM_JOINTS)
    for clip in pairs:
        e = pair_errors(
            clip.clean.rotations_quat_wxyz,
            clip.clean.root_translation,
            clip.noisy.rotations_quat_wxyz,
            clip.noisy.root_translation,
        )
        conf = clip.noisy_confidence
        dropped = conf.max(axis=1) == 0
        frames += len(e)
        dropped_frames += int(dropped.sum())
        drop_runs += _runs(dropped)
        kept = ~dropped
        low = conf < LOW_CONFIDENCE
        for j in range(NUM_JOINTS):
            low_runs[j] += _runs(low[:, j] & kept)
            low_frames[j] += (low[:, j] & kept).sum()
        high = ~low & kept[:, None]
        conf_sum += np.where(high, conf, 0).sum(0)
        conf_count += high.sum(0)
        if kept.sum() < 2:
            continue
        mean = e[kept].mean(axis=0)
        means.append(mean)
        clip_low.append(low[kept].mean(axis=0))
        categories.append(clip.category)
        # A drift over the clip (depth creeping as the person walks off) is kept apart from the jitter.
        t = np.flatnonzero(kept) - np.flatnonzero(kept).mean()
        slope = (t @ (e[kept] - mean)) / max(float(t @ t), 1e-9)  # (C,) per frame
        # A trend cannot explain more than the clip's own spread (a few detections at the
        # ends of a long dropout would extrapolate wildly otherwise).
        span = slope * len(e)
        limit = np.sqrt(12.0) * np.sqrt(np.mean((e[kept] - mean) ** 2, axis=0))
        span = np.clip(span, -limit, limit)
        spans.append(span)
        per_clip.append((e[kept] - mean - t[:, None] * (span / len(e)), low[kept]))
        clean_p = forward_kinematics(
            clip.clean.rotations_quat_wxyz, clip.rest_offsets, clip.clean.root_translation
        ).positions
        noisy_p = forward_kinematics(
            clip.noisy.rotations_quat_wxyz, clip.canonical_offsets, clip.noisy.root_translation
        ).positions
        swaps += int(swapped_frames(clean_p[kept], noisy_p[kept]).sum())
    if not per_clip:
        raise ValueError("calibration needs clips with at least two detected frames")
    # How much larger an occluded joint's error is: RMS over low-confidence frames vs well-seen ones.
    occluded_sq, occluded_n, seen_sq, seen_n = (np.zeros(NUM_JOINTS) for _ in range(4))
    for centred, low in per_clip:
        magnitude = np.sum(centred[:, : NUM_JOINTS * 3].reshape(len(centred), NUM_JOINTS, 3) ** 2, axis=-1)
        occluded_sq += np.where(low, magnitude, 0).sum(0)
        occluded_n += low.sum(0)
        seen_sq += np.where(~low, magnitude, 0).sum(0)
        seen_n += (~low).sum(0)
    ratio = np.sqrt((occluded_sq / np.maximum(occluded_n, 1)) / np.maximum(seen_sq / np.maximum(seen_n, 1), 1e-12))
    occluded_scale = np.clip(np.where((occluded_n > 0) & (seen_n > 0), ratio, 1.0), 1.0, 100.0)
    # The within-clip error with the occlusion factor taken out: its covariance and components.
    normalised = [
        centred / _channel_scale(_occlusion_scale_per_frame(low, occluded_scale)) for centred, low in per_clip
    ]
    frames_per_clip = np.array([len(x) for x in normalised], float)
    rms = np.stack([np.sqrt(np.mean(x**2, axis=0)) for x in normalised])  # (N, C)
    pooled = np.sqrt(np.sum(frames_per_clip[:, None] * rms**2, axis=0) / frames_per_clip.sum())
    clip_scales = np.where(pooled > 0, rms / np.maximum(pooled, 1e-30), 1.0)
    normalised = [x / np.maximum(r, 1e-9) for x, r in zip(normalised, clip_scales)]
    stacked = np.concatenate(normalised)
    covariance = stacked.T @ stacked / max(len(stacked) - len(normalised), 1)
    sums, counts = np.zeros((MAX_LAG + 1, CHANNELS)), np.zeros(MAX_LAG + 1)
    for x in normalised:
        s, n = lagged_products(x, MAX_LAG)
        sums += s
        counts += n
    # The residual's own autocorrelation, as measured (mean and drift removed per clip): the
    # drift is simulated apart, so what is left to match is exactly this.
    autocovariance = sums / np.maximum(counts[:, None], 1)  # (MAX_LAG + 1, C)
    acf = np.where(
        autocovariance[:1] > 1e-18, autocovariance / np.maximum(autocovariance[:1], 1e-18), np.eye(MAX_LAG + 1, 1)
    )
    means = np.stack(means)
    bias = np.average(means, axis=0, weights=frames_per_clip)
    return NoiseModel(
        source=",".join(sorted({c.estimator_name for c in pairs})),
        clips=len(pairs),
        frames=frames,
        fps=float(fps),
        bias=bias.tolist(),
        clip_means=means.tolist(),
        clip_drifts=np.stack(spans).tolist(),
        clip_scales=clip_scales.tolist(),
        clip_frames=frames_per_clip.astype(int).tolist(),
        clip_categories=categories,
        clip_low_confidence=np.stack(clip_low).tolist(),
        covariance=covariance.tolist(),
        autocorrelation=acf.T.tolist(),
        occluded_scale=occluded_scale.tolist(),
        dropout_rate=dropped_frames / max(frames, 1),
        dropout_burst=float(np.mean(drop_runs)) if drop_runs else 1.0,
        low_confidence_rate=(low_frames / max(frames, 1)).tolist(),
        low_confidence_burst=[float(np.mean(r)) if r else 1.0 for r in low_runs],
        swap_rate=swaps / max(frames, 1),
        confidence_mean=np.where(conf_count > 0, conf_sum / np.maximum(conf_count, 1), 0.9).tolist(),
    )


def _markov_mask(rng: np.random.Generator, T: int, rate: float, burst: float) -> np.ndarray:
    """(T,) bool runs with stationary fraction ``rate`` and mean run length ``burst``."""
    if rate <= 0:
        return np.zeros(T, bool)
    leave = 1.0 / max(burst, 1.0)
    enter = min(1.0, leave * rate / max(1.0 - rate, 1e-9))
    state = rng.random() < rate
    out = np.empty(T, bool)
    draws = rng.random(T)
    for t in range(T):
        out[t] = state
        state = draws[t] >= leave if state else draws[t] < enter
    return out


def _interpolate_gaps(q: np.ndarray, root: np.ndarray, gap: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotations (T, J, 4) and root (T, 3) with the ``gap`` frames interpolated from their neighbours
    (normalised linear interpolation of sign-aligned quaternions; held at the ends)."""
    from datagen.rotations import make_quat_continuous

    t, kept = np.arange(len(q)), np.flatnonzero(~gap)
    q = make_quat_continuous(q, axis=0)
    flat = q.reshape(len(q), -1)
    q_out = np.stack([np.interp(t, kept, flat[kept, k]) for k in range(flat.shape[1])], 1).reshape(q.shape)
    root_out = np.stack([np.interp(t, kept, root[kept, k]) for k in range(3)], 1)
    return q_out / np.linalg.norm(q_out, axis=-1, keepdims=True), root_out


def ar_coefficients(autocorrelation: np.ndarray, order: int = AR_ORDER) -> np.ndarray:
    """AR coefficients (order,) whose process has ``autocorrelation[1..order]`` (Yule-Walker).

    Lowers the order until the Toeplitz system is positive definite (a noisy estimate may not be).
    """
    from scipy.linalg import solve_toeplitz

    for p in range(order, 0, -1):
        rho = np.asarray(autocorrelation[: p + 1], dtype=np.float64)
        toeplitz = np.array([[rho[abs(i - j)] for j in range(p)] for i in range(p)])
        if np.linalg.eigvalsh(toeplitz).min() > 1e-6:
            coefficients = solve_toeplitz(rho[:p], rho[1 : p + 1])
            if np.all(np.abs(np.roots(np.concatenate([[1.0], -coefficients]))) < 0.999):
                return coefficients
    return np.zeros(1)


IMPULSE_LENGTH = 256  # frames of each channel's AR impulse response kept for the covariance match


def _impulse_response(a: np.ndarray) -> np.ndarray:
    from scipy.signal import lfilter

    impulse = np.zeros(IMPULSE_LENGTH)
    impulse[0] = 1.0
    return lfilter([1.0], np.concatenate([[1.0], -a]), impulse)


def correlated_noise(
    rng: np.random.Generator, T: int, autocorrelation: np.ndarray, covariance: np.ndarray
) -> np.ndarray:
    """(T, C) Gaussian noise: channel c an AR(5) process with ``autocorrelation[c]`` at lags 1-5,
    the channels' covariance (nearly) ``covariance`` (C, C)."""
    from scipy.signal import lfilter

    filters = [np.concatenate([[1.0], -ar_coefficients(rho)]) for rho in np.asarray(autocorrelation)]
    h = np.stack([_impulse_response(-f[1:]) for f in filters])  # (C, L)
    gain = h @ h.T  # covariance of the filtered series per unit innovation covariance
    target = covariance / gain
    innovation = _nearest_covariance(target)
    # Making it valid moved its diagonal; scale it back so every channel's variance is exact.
    scale = np.sqrt(np.diag(target) / np.maximum(np.diag(innovation), 1e-30))
    innovation = innovation * scale[:, None] * scale[None, :]
    burn_in = IMPULSE_LENGTH
    u = rng.standard_normal((T + burn_in, len(filters))) @ _psd_sqrt(innovation).T
    return np.stack([lfilter([1.0], f, u[:, c])[burn_in:] for c, f in enumerate(filters)], axis=1)


def _nearest_covariance(matrix: np.ndarray) -> np.ndarray:
    """The symmetric matrix with ``matrix``'s eigenvectors and its negative eigenvalues set to 0."""
    values, vectors = np.linalg.eigh((matrix + matrix.T) / 2)
    return (vectors * np.clip(values, 0.0, None)) @ vectors.T


def _psd_sqrt(matrix: np.ndarray) -> np.ndarray:
    values, vectors = np.linalg.eigh(matrix)
    return vectors * np.sqrt(np.clip(values, 0.0, None))


def sample_noisy(
    model: NoiseModel, clean_q: np.ndarray, clean_root: np.ndarray, rng: np.random.Generator, like: int | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A noisy stream for a clean motion: (T, J, 4) rotations, (T, 3) root, (T, J) confidence.

    ``like``: the calibration clip whose offset, drift, size and occlusion it takes (drawn
    in proportion to the clips' frames when None; a set of clips should take them in turn).
    """
    T = len(clean_q)
    if like is None:
        weights = np.asarray(model.clip_frames, float)
        like = int(rng.choice(len(weights), p=weights / weights.sum()))
    within = correlated_noise(rng, T, np.asarray(model.autocorrelation), np.asarray(model.covariance))  # (T, C)
    within *= np.asarray(model.clip_scales)[like]
    # The drift spans the simulated clip as it spanned the calibration clip, whatever the lengths.
    offset = np.asarray(model.clip_means)[like] + np.outer(
        np.arange(T) / max(T - 1, 1) - 0.5, np.asarray(model.clip_drifts)[like]
    )
    # Occlusion follows the same calibration clip (a side view hides the far arm for most of a clip).
    low = np.stack(
        [_markov_mask(rng, T, r, b) for r, b in zip(model.clip_low_confidence[like], model.low_confidence_burst)],
        axis=1,
    )  # (T, J)
    error = within * _channel_scale(_occlusion_scale_per_frame(low, np.asarray(model.occluded_scale))) + offset
    rotation_error = error[:, : NUM_JOINTS * 3].reshape(T, NUM_JOINTS, 3)
    # Past half a turn an axis-angle error wraps round to a small one of the other sign: keep it short of that.
    norm = np.linalg.norm(rotation_error, axis=-1, keepdims=True)
    rotation_error *= np.minimum(1.0, MAX_ROTATION_ERROR / np.maximum(norm, 1e-12))
    noisy_q = quat_wxyz_multiply(clean_q.astype(np.float64), axis_angle_to_quat_wxyz(rotation_error))
    noisy_root = clean_root.astype(np.float64) + error[:, NUM_JOINTS * 3 :]
    confidence = np.where(
        low,
        rng.uniform(0.05, LOW_CONFIDENCE, (T, NUM_JOINTS)),
        np.clip(np.asarray(model.confidence_mean) + rng.normal(0, 0.03, (T, NUM_JOINTS)), LOW_CONFIDENCE, 1.0),
    )
    swapped = _markov_mask(rng, T, model.swap_rate, 3.0)
    if swapped.any():  # the limbs exchange sides; the trunk stays
        limbs = np.array([JOINT_NAMES[j].startswith(("left_", "right_")) for j in range(NUM_JOINTS)])
        exchanged = mirror_local_quat_wxyz(noisy_q)
        noisy_q = np.where((swapped[:, None] & limbs[None])[..., None], exchanged, noisy_q)
    dropped = _markov_mask(rng, T, model.dropout_rate, model.dropout_burst)
    if dropped.any() and not dropped.all():  # the estimate is interpolated between detections
        noisy_q, noisy_root = _interpolate_gaps(noisy_q, noisy_root, dropped)
        confidence[dropped] = 0.0
    norm = np.linalg.norm(noisy_q, axis=-1, keepdims=True)
    return (noisy_q / norm).astype(np.float32), noisy_root.astype(np.float32), confidence.astype(np.float32)
