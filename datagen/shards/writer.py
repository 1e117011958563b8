"""Writing schema v1 shards atomically: a temporary name, renamed when complete."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path

import h5py
import numpy as np

from datagen.shards.attributes import write_attr
from datagen.shards.clip_checks import clip_problems
from datagen.shards.schema import (
    CAMERA_EXTRINSICS,
    CAMERA_INTRINSICS,
    CLIP_VARIANT_ATTR,
    COMPRESSIONS,
    KINDS,
    MOTION_ROTATIONS,
    MOTION_TRANSLATION,
    NOISY_CONFIDENCE,
    ROTATION_FORMAT,
    SCHEMA_NAME,
    SCHEMA_VERSION,
    TIME_CHUNK,
    UNITS,
    UP_AXIS,
    Clip,
    Motion,
    ShardError,
)
from datagen.skeleton import SMPL24, Skeleton
from datagen.version import code_version

FREE_SPACE_MARGIN = 1 << 20  # bytes kept free for HDF5 metadata and the final flush

# 'latest'-format object headers carry checksums, so metadata corruption is caught too.
HDF5_LIBVER = ("v110", "latest")


def temporary_path(path: Path) -> Path:
    """Hidden sibling name used while ``path`` is being written; never matches ``*.h5``."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


class ShardWriter:
    """Write clips into one shard; the file appears under its name only when closed cleanly.

    >>> with ShardWriter("out/shard-0000.h5", fps=30.0, job=job_dict) as writer:
    ...     writer.add_clip(clip)

    Each clip is checked against the schema before anything of it is written; an error
    (or an exception in the ``with`` block) removes the temporary file and leaves any
    earlier complete file at ``path`` untouched.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        fps: float,
        job: dict | None = None,
        kind: str = "pairs",
        skeleton: Skeleton = SMPL24,
        compression: str = "lzf",
        generator_version: str | None = None,
    ):
        self.path = Path(path)
        if kind not in KINDS:
            raise ShardError(f"{self.path}: kind {kind!r}, allowed: {', '.join(KINDS)}")
        if compression not in COMPRESSIONS:
            raise ShardError(f"{self.path}: compression {compression!r}, allowed: {', '.join(COMPRESSIONS)}")
        if not (isinstance(fps, (int, float)) and np.isfinite(fps) and fps > 0):
            raise ShardError(f"{self.path}: fps {fps!r}, expected a positive number")
        try:
            job_json = json.dumps(job or {}, sort_keys=True)
        except (TypeError, ValueError) as exc:
            raise ShardError(f"{self.path}: the job is not JSON-serialisable: {exc}") from None
        self.kind = kind
        self.skeleton = skeleton
        self.compression = compression
        self._clip_ids: set[str] = set()
        self._tmp = temporary_path(self.path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = h5py.File(self._tmp, "w", libver=HDF5_LIBVER)
        f = self._file
        write_attr(f, "schema", SCHEMA_NAME)
        write_attr(f, "schema_version", SCHEMA_VERSION)
        write_attr(f, "kind", kind)
        write_attr(f, "skeleton", skeleton.name)
        write_attr(f, "up_axis", UP_AXIS)
        write_attr(f, "units", UNITS)
        write_attr(f, "fps", float(fps))
        write_attr(f, "rotation", ROTATION_FORMAT)
        write_attr(f, "generator_version", generator_version or code_version())
        write_attr(f, "job", job_json)
        write_attr(f, "num_clips", 0)
        group = f.create_group("skeleton")
        names = np.array([n.encode("ascii") for n in skeleton.joint_names])
        self._dataset(group, "joint_names", names)
        self._dataset(group, "parents", np.asarray(skeleton.parents, dtype=np.int32))
        self._dataset(group, "mirror_indices", np.asarray(skeleton.mirror_indices, dtype=np.int32))
        self._clips = f.create_group("clips", track_order=True)

    # -- writing -----------------------------------------------------------------

    def _dataset(self, group: h5py.Group, name: str, data: np.ndarray) -> None:
        data = np.asarray(data)
        chunks = (min(TIME_CHUNK, data.shape[0]), *data.shape[1:]) if data.ndim else None
        options = {}
        if self.compression != "none" and data.dtype.kind == "f":
            options = {"compression": self.compression, "shuffle": True}
            if self.compression == "gzip":
                options["compression_opts"] = 4
        group.create_dataset(name, data=data, chunks=chunks, fletcher32=True, **options)

    def _motion(self, group: h5py.Group, motion: Motion) -> None:
        self._dataset(group, MOTION_ROTATIONS, np.asarray(motion.rotations_quat_wxyz, dtype=np.float32))
        self._dataset(group, MOTION_TRANSLATION, np.asarray(motion.root_translation, dtype=np.float32))

    def add_clip(self, clip: Clip) -> None:
        """Check ``clip`` against the schema, then write it. Raises ShardError naming every problem."""
        if self._file is None:
            raise ShardError(f"{self.path}: the writer is closed")
        problems = clip_problems(clip, self.kind, self.skeleton.num_joints)
        if clip.clip_id in self._clip_ids:
            problems.append(f"clip_id {clip.clip_id!r} is already in this shard")
        if problems:
            raise ShardError(f"{self.path}: clip {clip.clip_id!r}: " + "; ".join(problems))
        self._check_free_space(clip)
        g = self._clips.create_group(clip.clip_id)
        for attr in ("clip_id", "subject_id", "performer_id", "category", "motion_source",
                     "estimator_name", "estimator_version", "gravity_mode", "hdri_id"):  # fmt: skip
            write_attr(g, attr, str(getattr(clip, attr)))
        write_attr(g, "seed", int(clip.seed))
        write_attr(g, "num_frames", clip.num_frames)
        if clip.variant is not None:
            write_attr(g, CLIP_VARIANT_ATTR, json.dumps(clip.variant, sort_keys=True))
        self._dataset(g, "rest_offsets", np.asarray(clip.rest_offsets, dtype=np.float32))
        self._dataset(g, "canonical_offsets", np.asarray(clip.canonical_offsets, dtype=np.float32))
        if clip.clean is not None:
            self._motion(g.create_group("clean"), clip.clean)
        noisy = g.create_group("noisy")
        self._motion(noisy, clip.noisy)
        self._dataset(noisy, NOISY_CONFIDENCE, np.asarray(clip.noisy_confidence, dtype=np.float32))
        if clip.camera is not None:
            cam = g.create_group("camera")
            write_attr(cam, "image_width", int(clip.camera.image_width))
            write_attr(cam, "image_height", int(clip.camera.image_height))
            write_attr(cam, "axes", "opencv: x right, y down, z forward")
            self._dataset(cam, CAMERA_INTRINSICS, np.asarray(clip.camera.intrinsics, dtype=np.float64))
            self._dataset(cam, CAMERA_EXTRINSICS, np.asarray(clip.camera.extrinsics_world_to_camera, dtype=np.float64))
        for name in ("landmarks", "ground_truth_2d", "ground_truth_2d_visibility"):
            value = getattr(clip, name)
            if value is not None:
                self._dataset(g, name, np.asarray(value, dtype=np.float32))
        self._clip_ids.add(clip.clip_id)
        self._file.flush()  # a write error surfaces here, in the caller, not inside h5py's object finalisers

    def _check_free_space(self, clip: Clip) -> None:
        """Refuse a clip the disk cannot hold. HDF5 reports a full disk only from finalisers,
        where h5py swallows the error and the library's state is left broken, so it is caught
        before writing: the clip's uncompressed size plus a margin for metadata."""
        arrays = [
            clip.rest_offsets,
            clip.canonical_offsets,
            clip.noisy_confidence,
            clip.noisy.rotations_quat_wxyz,
            clip.noisy.root_translation,
        ]
        if clip.clean is not None:
            arrays += [clip.clean.rotations_quat_wxyz, clip.clean.root_translation]
        arrays += [a for a in (clip.landmarks, clip.ground_truth_2d, clip.ground_truth_2d_visibility) if a is not None]
        if clip.camera is not None:
            arrays += [
                np.asarray(clip.camera.intrinsics, dtype=np.float64),
                np.asarray(clip.camera.extrinsics_world_to_camera, dtype=np.float64),
            ]
        need = sum(max(np.asarray(a).size * 4, np.asarray(a).nbytes) for a in arrays) + FREE_SPACE_MARGIN
        disk = os.statvfs(self._tmp.parent)
        free = disk.f_bavail * disk.f_frsize
        if free < need:
            raise OSError(
                errno.ENOSPC,
                f"{self.path}: no space left on the disk for clip {clip.clip_id!r} "
                f"({free:,} bytes free, about {need:,} needed); nothing was written to {self.path}",
            )

    # -- finishing -----------------------------------------------------------------

    def close(self) -> Path:
        """Finish the file and move it to its final name (fsynced). Returns the path."""
        if self._file is None:
            return self.path
        write_attr(self._file, "num_clips", len(self._clip_ids))
        self._file.close()
        self._file = None
        with open(self._tmp, "rb+") as handle:
            os.fsync(handle.fileno())
        os.replace(self._tmp, self.path)
        dir_fd = os.open(self.path.parent, os.O_RDONLY)
        try:
            os.fsync(dir_fd)
        finally:
            os.close(dir_fd)
        return self.path

    def abort(self) -> None:
        """Drop the temporary file; nothing appears at ``path``."""
        # Unlinked first: on a full disk closing can fail (HDF5 cannot flush), and the
        # half-written file must go whatever happens next.
        self._tmp.unlink(missing_ok=True)
        self._clips = None
        if self._file is not None:
            file, self._file = self._file, None
            try:
                file.close()
            except OSError:  # the flush of a file already deleted: nothing of it is kept
                pass

    def __enter__(self) -> ShardWriter:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            try:
                self.close()
            except BaseException:
                self.abort()
                raise
        else:
            self.abort()


def write_shard(
    path: str | os.PathLike,
    clips: list[Clip],
    fps: float,
    job: dict | None = None,
    kind: str = "pairs",
    compression: str = "lzf",
) -> Path:
    """Write ``clips`` into one shard at ``path`` in one call."""
    with ShardWriter(path, fps=fps, job=job, kind=kind, compression=compression) as writer:
        for clip in clips:
            writer.add_clip(clip)
    return Path(path)
