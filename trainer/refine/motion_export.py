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
import os
import re
from pathlib import Path

import numpy as np

from datagen.atomic_file import refuse_a_file_in_the_way, write_bytes_atomic
from trainer.refine.motion_input import InputClip
from trainer.refine.smpl_layout import smpl24_to_smpl

FORMATS = ("bvh", "usd", "npz", "h5")
SUFFIXES = {".bvh": "bvh", ".usd": "usd", ".usda": "usd", ".usdc": "usd", ".npz": "npz", ".h5": "h5", ".hdf5": "h5"}
DEFAULT_SUFFIX = {"bvh": ".bvh", "usd": ".usda", "npz": ".npz", "h5": ".h5"}


def format_suffixes(fmt: str) -> tuple[str, ...]:
    """The file name suffixes of ``fmt`` (``.usda``, ``.usd``, ``.usdc`` for usd), the default first."""
    return (DEFAULT_SUFFIX[fmt], *(s for s, f in SUFFIXES.items() if f == fmt and s != DEFAULT_SUFFIX[fmt]))


def names_folder(out: str | os.PathLike) -> bool:
    """Whether ``--out`` names a folder: one that exists, or a path written with a trailing slash."""
    text = os.fspath(out)
    return text.endswith(("/", os.sep)) or Path(text).is_dir()


def format_of(out: str | os.PathLike, fmt: str | None) -> str:
    """The output format: ``fmt`` when given, else from OUTPUT's suffix; refused (before any work) where
    they contradict, where a folder leaves the format unsaid, or where neither tells it."""
    path = Path(out)
    suffix = path.suffix.lower()
    folder = names_folder(out)
    if fmt is not None:
        if fmt not in FORMATS:
            raise ValueError(f"--format {fmt!r}: allowed {', '.join(FORMATS)}")
        if not folder and suffix and suffix not in format_suffixes(fmt):
            what = f"a {SUFFIXES[suffix]} file's suffix" if suffix in SUFFIXES else "not an output suffix"
            raise ValueError(
                f"--out {out} --format {fmt}: {path.suffix!r} is {what}; --format {fmt} writes "
                f"{', '.join(format_suffixes(fmt))} (or leave the suffix out and it is added)"
            )
        return fmt
    if folder:
        raise ValueError(
            f"--out {out}: a folder, which does not tell the output format; give --format ({', '.join(FORMATS)})"
        )
    if suffix in SUFFIXES:
        return SUFFIXES[suffix]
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


def _file_name(name: str) -> str:
    return re.sub(r"[:/\\]", "_", name)


def _with_suffix(path: Path, fmt: str) -> Path:
    return path if path.suffix else path.with_name(path.name + DEFAULT_SUFFIX[fmt])


def output_paths(out: str | os.PathLike, fmt: str, clips: list[InputClip], input_path: Path) -> list[Path]:
    """Where each clip goes, checked before any refining (``fmt`` from :func:`format_of`).

    A folder (one that exists, or ``OUT/``): ``OUT/<clip id><suffix>`` per clip, one
    ``OUT/<input stem>.h5`` for h5. A file: one clip (or an h5 of all) there, the format's
    suffix added where the name has none. Several clips in bvh/usd/npz and a name without a
    suffix: that folder, created. A clip id's ``:`` and slashes become ``_``.
    """
    path = Path(out)
    suffix = DEFAULT_SUFFIX[fmt]
    several = len(clips) > 1 and fmt != "h5"
    if names_folder(out) or (several and not path.suffix and not path.exists()):
        if fmt == "h5":
            paths = [path / f"{_file_name(input_path.stem)}{suffix}"]
        else:
            paths = [path / f"{_file_name(c.clip_id)}{suffix}" for c in clips]
    elif several:
        raise ValueError(
            f"{input_path} holds {len(clips)} clips: give --out a folder (one file per clip; an existing one or "
            f"a path ending in /) or a .h5 file"
        )
    else:
        paths = [_with_suffix(path, fmt)]
    if len(set(paths)) < len(paths):
        dupes = sorted({p.name for p in paths if paths.count(p) > 1})
        raise ValueError(f"{input_path}: clips share the output name {', '.join(dupes)}; pick them apart with --clip")
    for target in paths:
        if target.is_dir():
            raise ValueError(f"--out {out}: {target} is a folder; name a file or a folder to write into")
        refuse_a_file_in_the_way(target, f"--out {out}")
    return paths
