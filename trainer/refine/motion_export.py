"""What ``trainer refine`` writes: BVH, USD, SMPL-layout npz or this project's HDF5, each atomically.

- ``bvh``: smpl24 BVH (Y up in the file, metres; Blender's importer reads it Z up).
- ``usd``: UsdSkel Skeleton + SkelAnimation (:mod:`trainer.refine.usd_skel`), ``.usda`` or ``.usd``.
- ``npz``: the AMASS layout (``poses`` (T, 72) axis-angle, ``trans`` (T, 3) the SMPL origin
  with the neutral body's pelvis offset, ``mocap_framerate``, Z up); ``trainer refine``
  reads it back (``--layout amass``).
- ``h5``: a shard whose noisy stream is the refined motion (estimator name + ``+refiner``);
  a pairs input keeps its clean motion, so the output can be scored like any shard.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from datagen.atomic_file import write_bytes_atomic
from trainer.refine.motion_input import InputClip
from trainer.refine.smpl_layout import smpl24_to_smpl

FORMATS = ("bvh", "usd", "npz", "h5")
SUFFIXES = {".bvh": "bvh", ".usd": "usd", ".usda": "usd", ".usdc": "usd", ".npz": "npz", ".h5": "h5", ".hdf5": "h5"}
DEFAULT_SUFFIX = {"bvh": ".bvh", "usd": ".usda", "npz": ".npz", "h5": ".h5"}


def format_of(path: Path, fmt: str | None) -> str:
    """The output format: ``fmt`` when given, else from the suffix; a clear error otherwise."""
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"--format {fmt!r}: allowed {', '.join(FORMATS)}")
        return fmt
    if path.suffix.lower() in SUFFIXES:
        return SUFFIXES[path.suffix.lower()]
    raise ValueError(
        f"{path}: cannot tell the output format from {path.suffix or 'no suffix'!r}; give --format "
        f"({', '.join(FORMATS)}) or a name ending in {', '.join(SUFFIXES)}"
    )


def write_npz(path: Path, rotations: np.ndarray, root: np.ndarray, fps: float) -> Path:
    import io

    poses, trans = smpl24_to_smpl(rotations, root, "z")
    buffer = io.BytesIO()
    np.savez(
        buffer,
        poses=poses.astype(np.float64),
        trans=trans.astype(np.float64),
        mocap_framerate=np.float64(fps),
        gender=np.str_("neutral"),
    )
    return write_bytes_atomic(path, buffer.getvalue())


def _shard_clip(clip: InputClip, rotations: np.ndarray, root: np.ndarray):
    from datagen.shards import Clip, Motion

    refined = Motion(rotations.astype(np.float32), root.astype(np.float32))
    if clip.shard_clip is not None:
        source = clip.shard_clip
        return dataclasses.replace(source, noisy=refined, estimator_name=f"{source.estimator_name}+refiner")
    offsets = clip.offsets.astype(np.float32)
    return Clip(
        clip_id=clip.clip_id,
        subject_id=f"input:{clip.clip_id}",
        performer_id="unknown:input",
        category="unknown",
        motion_source=clip.layout,
        seed=0,
        estimator_name=f"{clip.layout}+refiner",
        estimator_version="",
        gravity_mode="none",
        hdri_id="none",
        rest_offsets=offsets,
        canonical_offsets=offsets,
        noisy=refined,
        noisy_confidence=clip.confidence.astype(np.float32),
    )


def write_h5(path: Path, clips: list[InputClip], results: list[tuple[np.ndarray, np.ndarray]], job: dict) -> Path:
    from datagen.shards import ShardWriter

    kind = "pairs" if all(c.shard_clip is not None and c.shard_clip.clean is not None for c in clips) else "stream"
    with ShardWriter(path, fps=clips[0].fps, kind=kind, job={"refine": job}) as writer:
        for clip, (q, r) in zip(clips, results):
            writer.add_clip(_shard_clip(clip, q, r))
    return path


def write_clip(path: Path, fmt: str, clip: InputClip, rotations: np.ndarray, root: np.ndarray) -> Path:
    """One refined clip in ``fmt`` (bvh | usd | npz) at ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "bvh":
        from datagen.motion.bvh_export import write_smpl24_bvh

        return write_smpl24_bvh(path, rotations, root, clip.offsets, clip.fps)
    if fmt == "usd":
        from trainer.refine.usd_skel import write_usd_skel

        return write_usd_skel(path, rotations, root, clip.offsets, clip.fps)
    if fmt == "npz":
        return write_npz(path, rotations, root, clip.fps)
    raise ValueError(f"format {fmt!r}: one clip is written as {', '.join(f for f in FORMATS if f != 'h5')}")


def output_paths(out: Path, fmt: str, clips: list[InputClip]) -> list[Path]:
    """One file for one clip (``out`` itself), else ``out/<clip_id><suffix>`` per clip; h5 is always one file."""
    if fmt == "h5" or len(clips) == 1:
        return [out]
    return [out / f"{c.clip_id.replace(':', '_')}{DEFAULT_SUFFIX[fmt]}" for c in clips]
