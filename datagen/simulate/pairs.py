"""``datagen simulate``: paired shards straight from a motion library, noise from a calibrated model.

For scale beyond what CPUs can render. Clip ``i`` (deterministic in (seed, i)) takes a
window of ``frames`` frames from a library clip (cycled through in id order), puts it on
its own sampled body subject (``datagen.motion.subject_motion``: scaled root, re-grounded,
feet locked), and draws the noisy stream from the noise model (estimator name
``simulated:<source>``, gravity mode ``none``: no camera was involved; the model's root
depth error lies along the world's +Y, as if a camera looked that way). Shard ``k``
holds clips ``k*n .. k*n+n-1``; a rerun keeps the shards already complete.

The library clips drawn can be restricted to some categories (``categories``), e.g. to
those where the simulator was found faithful (:func:`faithful_categories`, from the JSON
of ``datagen shards report``). Whether it is faithful is measured on the real clips
themselves: :func:`run_simulate_like` makes one simulated pair per real pair, on that
clip's own clean motion and body, so the report compares the two errors on the same clips.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from datagen.categories import CATEGORIES
from datagen.scene.body.phenotype import body_subject_key
from datagen.scene.body.subject import REST_OFFSETS_CACHE_SIZE, subject_rest_offsets
from datagen.simulate.noise_model import NoiseModel, sample_noisy

DEFAULT_NOISE_MODEL = Path(__file__).with_name("default_noise.json")


def load_library_clips(library: str, fps: float) -> list:
    """The clips of a motion library folder, or of the procedural library, at ``fps``, in id order."""
    from datagen.motion.resample import resample_motion

    if library == "procedural":
        from datagen.motion.procedural import generate_library

        clips = generate_library(16, 0, fps=fps)
    else:
        from datagen.motion.library import MotionLibrary

        lib = MotionLibrary(library)
        clips = [lib.load(e.clip_id) for e in lib.entries()]
    out = []
    for clip in sorted(clips, key=lambda c: c.clip_id):
        if abs(clip.fps - fps) > 1e-6:
            q, root = resample_motion(clip.rotations_quat_wxyz, clip.root_translation, clip.fps, fps)
            from dataclasses import replace

            clip = replace(clip, rotations_quat_wxyz=q, root_translation=root, fps=fps)
        out.append(clip)
    if not out:
        raise ValueError(f"{library}: the motion library has no clips")
    return out


# Simulated clips are posed on these subjects' Anny bodies (ids 0..N-1): a pool the
# rest-offset cache holds whole, so a set of any size builds each body once.
SIMULATED_SUBJECTS = REST_OFFSETS_CACHE_SIZE


@dataclass
class SimulateReport:
    """What a run did: shard file names written and kept, stale ones removed, clips in the set,
    the categories drawn (None: all), when it made nothing, why (``reason``), and the real
    clips ``--like`` left out."""

    shards: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)
    removed: list[str] = field(default_factory=list)
    clips: int = 0
    categories: list[str] | None = None
    reason: str | None = None
    skipped: dict[str, int] = field(default_factory=dict)  # --like: real clips not simulated, by why


def parse_categories(text: str) -> list[str]:
    """``"idle,dynamic"`` -> ["dynamic", "idle"] (sorted, unique); ValueError naming the allowed ones."""
    names = sorted({name.strip() for name in text.split(",") if name.strip()})
    unknown = [n for n in names if n not in CATEGORIES]
    if not names or unknown:
        raise ValueError(
            f"--categories {text!r}: "
            + (f"unknown category {', '.join(map(repr, unknown))}" if unknown else "no category named")
            + f"; allowed: {', '.join(CATEGORIES)}"
        )
    return names


def restrict_categories(library_clips: list, categories: list[str], library: str, strict: bool) -> list:
    """The library clips of ``categories``.

    ``strict`` (categories the user named): ValueError unless every one is an allowed
    category the library has clips of, naming the allowed categories and the library's. Not
    strict (the faithful ones): the library's clips of those it has, possibly none.
    """
    have = sorted({c.category for c in library_clips})
    unknown = [c for c in categories if c not in CATEGORIES]
    missing = [c for c in categories if c in CATEGORIES and c not in have]
    if strict and (unknown or missing):
        what = (
            f"unknown category {', '.join(map(repr, unknown))}"
            if unknown
            else f"the library has no {', '.join(map(repr, missing))} clips"
        )
        raise ValueError(f"--categories: {what}; allowed: {', '.join(CATEGORIES)}; {library} has: {', '.join(have)}")
    return [c for c in library_clips if c.category in categories]


def faithful_categories(report_path: str | Path, estimator: str) -> list[str]:
    """``comparison[estimator]["faithful_categories"]`` of a ``datagen shards report --json`` file.

    The report must compare real shards with simulated ones of this noise model
    (``estimator``: ``simulated:<model source>``), ideally ``datagen simulate --like`` shards
    of the same clips. ValueError naming the file and the missing or malformed field.
    """
    path = Path(report_path)
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"--faithful-only {path}: cannot read the report: {exc}") from None
    hint = "expected the JSON of `datagen shards report REAL SIMULATED --json`"
    if not isinstance(data, dict) or not isinstance(data.get("comparison"), dict):
        raise ValueError(f"--faithful-only {path}: no field 'comparison' (real against simulated shards); {hint}")
    comparison = data["comparison"]
    if estimator not in comparison:
        others = ", ".join(comparison) or "none"
        raise ValueError(
            f"--faithful-only {path}: no field comparison[{estimator!r}] (the noise model's simulated estimator); "
            f"the report compares: {others}"
        )
    entry = comparison[estimator]
    listed = entry.get("faithful_categories") if isinstance(entry, dict) else None
    if not isinstance(listed, list) or not all(isinstance(c, str) for c in listed):
        raise ValueError(
            f"--faithful-only {path}: comparison[{estimator!r}] has no field 'faithful_categories' (a list of "
            f"category names); {hint} (the per-category comparison)"
        )
    unknown = [c for c in listed if c not in CATEGORIES]
    if unknown:
        raise ValueError(
            f"--faithful-only {path}: faithful_categories lists {', '.join(map(repr, unknown))}; "
            f"allowed: {', '.join(CATEGORIES)}"
        )
    return sorted(set(listed))


def calibration_turns(model: NoiseModel, category: str, seed: int) -> list[int]:
    """The calibration clips a simulated clip of ``category`` takes its noise from, in turn.

    Those of the same category (every calibration clip when the calibration has none of it),
    in an order seeded by ``seed``: taken in turn, each is used as often, so a set's
    statistics follow the calibration's without the spread of random draws.
    """
    candidates = [k for k, c in enumerate(model.clip_categories) if c == category] or list(
        range(len(model.clip_frames))
    )
    return [candidates[k] for k in np.random.default_rng([seed, len(candidates)]).permutation(len(candidates))]


def simulated_clip(index: int, seed: int, library_clips: list, model: NoiseModel, frames: int):
    """Clip ``index`` of a simulated set (a schema ``Clip``)."""
    from datagen.motion.subject_motion import motion_on_subject
    from datagen.shards.schema import Clip, Motion
    from datagen.skeleton import canonical_rest_offsets

    rng = np.random.default_rng([seed, index])
    usable = [c for c in library_clips if c.num_frames >= min(frames, 16)]
    if not usable:
        raise ValueError(f"no library clip has the {min(frames, 16)} frames a simulated clip needs at least")
    source = usable[index % len(usable)]
    length = min(frames, source.num_frames)
    start = int(rng.integers(0, source.num_frames - length + 1))
    subject = int(rng.integers(0, SIMULATED_SUBJECTS))
    offsets = subject_rest_offsets(subject)
    window = slice(start, start + length)
    q, root = motion_on_subject(
        source.rotations_quat_wxyz[window], source.root_translation[window], source.offsets, offsets, source.fps
    )
    order = calibration_turns(model, source.category, seed)
    turn = index // len(usable)  # clips of one library clip come round once per pass over the library
    noisy_q, noisy_root, confidence = sample_noisy(model, q, root, rng, like=int(order[turn % len(order)]))
    return Clip(
        clip_id=f"sim-{seed}-{index:06d}",
        subject_id=body_subject_key(subject),
        performer_id=source.performer_id,
        category=source.category,
        motion_source=source.source,
        seed=int(np.random.SeedSequence([seed, index]).generate_state(1, np.uint32)[0]),
        estimator_name=f"simulated:{model.source}",
        estimator_version=f"noise-model-v1-{model.clips}clips",
        gravity_mode="none",
        hdri_id="none",
        rest_offsets=offsets.astype(np.float32),
        canonical_offsets=canonical_rest_offsets().astype(np.float32),
        noisy=Motion(noisy_q, noisy_root),
        noisy_confidence=confidence,
        clean=Motion(q.astype(np.float32), root.astype(np.float32)),
    )


def run_simulate(
    library: str,
    noise: str | Path | None,
    out_dir: str | Path,
    clips: int,
    seed: int,
    frames: int = 120,
    clips_per_shard: int = 64,
    on_clip: Callable[[str], None] | None = None,
    categories: list[str] | None = None,
    faithful_only: str | Path | None = None,
) -> SimulateReport:
    """``clips`` simulated pairs from ``library`` into ``out_dir`` (shards ``sim-<seed>-<k>.h5``).

    ``categories``: draw only library clips of these (ValueError unless each is a category the
    library has). ``faithful_only``: a ``datagen shards report --json`` file; draw only the
    categories it lists as faithful for this noise model's simulated estimator (and of
    ``categories``, when given too). When that leaves no library clip, nothing is made: the
    report says why (``reason``) and an earlier run's ``sim-<seed>-*`` shards in ``out_dir``
    are removed, so no unfaithful pair is left behind.
    """
    if not 1 <= clips <= 10_000_000:
        raise ValueError(f"--clips {clips}: allowed 1 to 10000000")
    if not 8 <= frames <= 100_000:
        raise ValueError(f"--frames {frames}: allowed 8 to 100000")
    if not 1 <= clips_per_shard <= 100_000:
        raise ValueError(f"--clips-per-shard {clips_per_shard}: allowed 1 to 100000")
    model = NoiseModel.load(noise or DEFAULT_NOISE_MODEL)
    estimator = f"simulated:{model.source}"
    # a malformed report is refused before the library is loaded
    faithful = None if faithful_only is None else faithful_categories(faithful_only, estimator)
    library_clips = load_library_clips(library, model.fps)
    drawn = None
    if categories is not None:
        library_clips = restrict_categories(library_clips, categories, library, strict=True)
        drawn = sorted(set(categories))
    if faithful is not None:
        wanted = [c for c in (drawn or faithful) if c in faithful]
        have = sorted({c.category for c in library_clips})
        library_clips = restrict_categories(library_clips, wanted, library, strict=False)
        drawn = sorted({c.category for c in library_clips})
        if not library_clips:
            if not faithful:
                why = f"{faithful_only}: no category is faithful ({estimator} against the real estimator)"
            elif not wanted:
                why = f"none of --categories {', '.join(categories)} is faithful (faithful: {', '.join(faithful)})"
            else:
                why = (
                    f"{library} has no clips of the faithful categories {', '.join(wanted)} (it has {', '.join(have)})"
                )
            out = Path(out_dir)
            return SimulateReport(
                categories=[], reason=why, removed=_remove_stale(out, re.escape(f"sim-{seed}"), set())
            )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = SimulateReport(clips=clips, categories=drawn)
    noise_path = Path(noise or DEFAULT_NOISE_MODEL)
    job = {
        "simulate": {
            "library": library,
            "noise": str(noise_path),
            "clips": clips,
            "seed": seed,
            "frames": frames,
            "clips_per_shard": clips_per_shard,
            # a recalibrated model at the same path makes other pairs: kept shards must match it
            "noise_sha256": hashlib.sha256(noise_path.read_bytes()).hexdigest(),
        }
    }
    if drawn is not None:  # absent when unrestricted, so shards made before restriction existed are kept
        job["simulate"]["categories"] = drawn
    if faithful_only is not None:
        job["simulate"]["faithful_only"] = str(faithful_only)
    shards = [range(first, min(first + clips_per_shard, clips)) for first in range(0, clips, clips_per_shard)]
    _write_shards(
        out,
        f"sim-{seed}",
        job,
        model.fps,
        [[f"sim-{seed}-{i:06d}" for i in indices] for indices in shards],
        lambda k: (simulated_clip(i, seed, library_clips, model, frames) for i in shards[k]),
        on_clip,
        report,
        re.escape(f"sim-{seed}"),
    )
    return report


def _write_shards(
    out: Path,
    prefix: str,
    job: dict,
    fps: float,
    clip_ids: list[list[str]],
    make_clips: Callable[[int], object],
    on_clip: Callable[[str], None] | None,
    report: SimulateReport,
    stale: str,
) -> None:
    """Shard ``k`` (``<prefix>-<k>.h5``) holds the clips ``make_clips(k)`` makes, ids
    ``clip_ids[k]``; one already there with the same job and clip ids is kept, and the other
    shards an earlier simulate run left whose name matches ``<stale>-NNNNNN.h5`` are removed
    (:func:`_remove_stale`: a smaller set than before)."""
    from datagen.shards.reader import ShardReader
    from datagen.shards.writer import ShardWriter

    names = set()
    for k, ids in enumerate(clip_ids):
        path = out / f"{prefix}-{k:06d}.h5"
        names.add(path.name)
        if path.is_file():
            try:
                with ShardReader(path) as reader:
                    same_job = reader.header.job.get("simulate") == job["simulate"]
                    if same_job and sorted(c.clip_id for c in reader) == sorted(ids):
                        report.kept.append(path.name)
                        if on_clip:
                            for clip_id in ids:
                                on_clip(clip_id)
                        continue
            except Exception:  # unreadable or different: made again
                pass
        with ShardWriter(path, fps=fps, job=job) as writer:
            for clip in make_clips(k):
                writer.add_clip(clip)
                if on_clip:
                    on_clip(clip.clip_id)
        report.shards.append(path.name)
    report.removed = _remove_stale(out, stale, names)


def _remove_stale(out: Path, prefix: str, keep: set[str]) -> list[str]:
    """Remove the shards ``<prefix>-NNNNNN.h5`` in ``out`` that a simulate run wrote (their job
    says so) and ``keep`` does not name; their names. Unreadable files are left alone.

    ``prefix`` is a regular expression: ``sim-<seed>`` for a library set (other seeds' sets
    are other pairs, kept), ``like-<any seed>`` like real shards (one simulated pair per real
    clip: an earlier run's, of any seed, would count twice in a report)."""
    from datagen.shards.reader import ShardReader

    pattern = re.compile(rf"^{prefix}-\d{{6}}\.h5$")
    removed = []
    for path in sorted(out.glob("*.h5")) if out.is_dir() else []:
        if path.name in keep or not pattern.match(path.name):
            continue
        try:
            with ShardReader(path) as reader:
                ours = "simulate" in reader.header.job
        except Exception:
            continue
        if ours:
            path.unlink()
            removed.append(path.name)
    return removed


def _clip_words(clip_id: str) -> list[int]:
    """Four 32-bit words of a clip id's SHA-256: seeds a clip's draws by its id, whatever its place."""
    return np.frombuffer(hashlib.sha256(clip_id.encode()).digest()[:16], dtype=np.uint32).tolist()


def like_clip(real, seed: int, model: NoiseModel, like: int):
    """The simulated pair of a real pair clip (a schema ``Clip`` with clean motion): the real
    clip's clean motion (T, J, 4) and (T, 3), rest offsets, category, subject, performer and
    motion source, id ``<real id>:sim``, a noisy stream drawn from ``model`` with calibration
    clip ``like``'s offset, drift, size and occlusion. Deterministic in (seed, real clip id)."""
    from datagen.shards.schema import CLIP_ID_PATTERN, Clip, Motion

    clip_id = f"{real.clip_id}:sim"
    if not CLIP_ID_PATTERN.match(clip_id):
        raise ValueError(f"clip {real.clip_id!r}: its simulated id {clip_id!r} is past the 128 characters allowed")
    words = _clip_words(real.clip_id)
    rng = np.random.default_rng([seed, *words])
    noisy_q, noisy_root, confidence = sample_noisy(
        model, real.clean.rotations_quat_wxyz, real.clean.root_translation, rng, like=like
    )
    return Clip(
        clip_id=clip_id,
        subject_id=real.subject_id,
        performer_id=real.performer_id,
        category=real.category,
        motion_source=real.motion_source,
        seed=int(np.random.SeedSequence([seed, *words]).generate_state(1, np.uint32)[0]),
        estimator_name=f"simulated:{model.source}",
        estimator_version=f"noise-model-v1-{model.clips}clips",
        gravity_mode="none",
        hdri_id="none",
        rest_offsets=real.rest_offsets,
        canonical_offsets=real.canonical_offsets,
        noisy=Motion(noisy_q, noisy_root),
        noisy_confidence=confidence,
        clean=real.clean,
    )


def run_simulate_like(
    like: list[str | Path],
    noise: str | Path | None,
    out_dir: str | Path,
    seed: int,
    clips_per_shard: int = 64,
    on_clip: Callable[[str], None] | None = None,
) -> SimulateReport:
    """One simulated pair per real pair clip of the shards ``like`` (files or folders), into
    ``out_dir`` (shards ``like-<seed>-<k>.h5``, the real clips' order, ``clips_per_shard`` each).

    So that ``datagen shards report REAL OUT`` compares the real and simulated error on the
    same clips (:func:`like_clip`; the report compares a real clip only where its simulated
    pair is there). Stream clips, clips already simulated and clips at another frame rate
    than the noise model's are skipped (``skipped`` counts them). The k-th real clip of a category (in clip id
    order) takes its noise from that category's calibration clips in turn
    (:func:`calibration_turns`), as a library set does.
    """
    from dataclasses import replace

    from datagen.shards.reader import ShardReader
    from datagen.shards.validator import find_shard_files

    if not 1 <= clips_per_shard <= 100_000:
        raise ValueError(f"--clips-per-shard {clips_per_shard}: allowed 1 to 100000")
    noise_path = Path(noise or DEFAULT_NOISE_MODEL)
    model = NoiseModel.load(noise_path)
    real, found_in = [], {}
    skipped = {"stream": 0, "simulated": 0, "other_fps": 0}
    for path in find_shard_files(like):
        with ShardReader(path) as reader:
            fps = reader.header.fps
            for clip in reader:
                if clip.clean is None:
                    skipped["stream"] += 1
                    continue
                if clip.estimator_name.startswith("simulated:"):
                    skipped["simulated"] += 1
                    continue
                # the model's temporal statistics are those of its frame rate (dropped-frame variants
                # have another): the report compares the clips simulated, so the rest are left out
                if abs(fps - model.fps) > 1e-6:
                    skipped["other_fps"] += 1
                    continue
                if clip.clip_id in found_in:
                    raise ValueError(f"clip {clip.clip_id!r} is in both {found_in[clip.clip_id]} and {path}")
                found_in[clip.clip_id] = path
                # the clean motion and the metadata are all a simulated pair takes
                real.append(replace(clip, landmarks=None, camera=None, ground_truth_2d=None))
    if not real:
        raise ValueError(
            f"{' '.join(map(str, like))}: no real paired clips at the noise model's {model.fps:g} fps to simulate"
            f" ({skipped['stream']} stream clips, {skipped['simulated']} simulated ones and "
            f"{skipped['other_fps']} at other frame rates skipped)"
        )
    turns = {}
    for category in sorted({c.category for c in real}):
        order = calibration_turns(model, category, seed)
        ids = sorted(c.clip_id for c in real if c.category == category)
        turns.update({clip_id: order[k % len(order)] for k, clip_id in enumerate(ids)})
    fingerprint = hashlib.sha256()
    for clip in real:
        fingerprint.update("\0".join((clip.clip_id, clip.subject_id, clip.category, clip.performer_id)).encode())
        for array in (clip.rest_offsets, clip.clean.rotations_quat_wxyz, clip.clean.root_translation):
            fingerprint.update(np.ascontiguousarray(array, dtype=np.float32).tobytes())
    job = {
        "simulate": {
            "like": [str(p) for p in like],
            # other real clips (re-estimated, more renders) at the same paths make other pairs
            "like_sha256": fingerprint.hexdigest(),
            "noise": str(noise_path),
            "noise_sha256": hashlib.sha256(noise_path.read_bytes()).hexdigest(),
            "clips": len(real),
            "seed": seed,
            "clips_per_shard": clips_per_shard,
        }
    }
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = SimulateReport(clips=len(real), skipped=skipped)
    shards = [real[first : first + clips_per_shard] for first in range(0, len(real), clips_per_shard)]
    _write_shards(
        out,
        f"like-{seed}",
        job,
        model.fps,
        [[f"{c.clip_id}:sim" for c in group] for group in shards],
        lambda k: (like_clip(c, seed, model, turns[c.clip_id]) for c in shards[k]),
        on_clip,
        report,
        r"like--?\d+",
    )
    return report
