"""``datagen simulate``: paired shards straight from a motion library, noise from a calibrated model.

For scale beyond what CPUs can render. Clip ``i`` (deterministic in (seed, i)) takes a
window of ``frames`` frames from a library clip (cycled through in id order), puts it on
its own sampled body subject (``datagen.motion.subject_motion``: scaled root, re-grounded,
feet locked), and draws the noisy stream from the noise model (estimator name
``simulated:<source>``, gravity mode ``none``: no camera was involved; the model's root
depth error lies along the world's +Y, as if a camera looked that way). Shard ``k``
holds clips ``k*n .. k*n+n-1``; a rerun keeps the shards already complete.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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
    shards: list[str] = field(default_factory=list)
    kept: list[str] = field(default_factory=list)
    clips: int = 0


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
    # Calibration clips of the same category are taken in turn (in a seeded order): every one
    # as often, so the set's statistics follow the calibration's without the spread of random draws.
    candidates = [k for k, c in enumerate(model.clip_categories) if c == source.category] or list(
        range(len(model.clip_frames))
    )
    order = [candidates[k] for k in np.random.default_rng([seed, len(candidates)]).permutation(len(candidates))]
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
) -> SimulateReport:
    from datagen.shards.reader import ShardReader
    from datagen.shards.writer import ShardWriter

    if not 1 <= clips <= 10_000_000:
        raise ValueError(f"--clips {clips}: allowed 1 to 10000000")
    if not 8 <= frames <= 100_000:
        raise ValueError(f"--frames {frames}: allowed 8 to 100000")
    if not 1 <= clips_per_shard <= 100_000:
        raise ValueError(f"--clips-per-shard {clips_per_shard}: allowed 1 to 100000")
    model = NoiseModel.load(noise or DEFAULT_NOISE_MODEL)
    library_clips = load_library_clips(library, model.fps)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    report = SimulateReport(clips=clips)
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
    for k, first in enumerate(range(0, clips, clips_per_shard)):
        indices = range(first, min(first + clips_per_shard, clips))
        path = out / f"sim-{seed}-{k:06d}.h5"
        if path.is_file():
            try:
                with ShardReader(path) as reader:
                    same_job = reader.header.job.get("simulate") == job["simulate"]
                    if same_job and sorted(c.clip_id for c in reader) == [f"sim-{seed}-{i:06d}" for i in indices]:
                        report.kept.append(path.name)
                        if on_clip:
                            for i in indices:
                                on_clip(f"sim-{seed}-{i:06d}")
                        continue
            except Exception:  # unreadable or different: made again
                pass
        with ShardWriter(path, fps=model.fps, job=job) as writer:
            for i in indices:
                clip = simulated_clip(i, seed, library_clips, model, frames)
                writer.add_clip(clip)
                if on_clip:
                    on_clip(clip.clip_id)
        report.shards.append(path.name)
    return report
