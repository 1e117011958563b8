"""Reading schema v1 shards, with every structural fault turned into a message."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import h5py
import numpy as np

from datagen.shards.attributes import read_attrs
from datagen.shards.clip_checks import clip_problems
from datagen.shards.schema import (
    CAMERA_EXTRINSICS,
    CAMERA_INTRINSICS,
    CLIP_INT_ATTRS,
    CLIP_STR_ATTRS,
    CLIP_VARIANT_ATTR,
    KIND_PAIRS,
    KINDS,
    MOTION_ROTATIONS,
    MOTION_TRANSLATION,
    NOISY_CONFIDENCE,
    ROOT_ATTRS,
    ROTATION_FORMAT,
    SCHEMA_NAME,
    SUPPORTED_SCHEMA_VERSIONS,
    UNITS,
    UP_AXIS,
    Camera,
    Clip,
    Motion,
    ShardError,
    ShardHeader,
)
from datagen.skeleton import SKELETONS

# What h5py raises on corrupted metadata (object headers, heaps, B-trees), besides OSError.
H5PY_ERRORS = (OSError, RuntimeError, KeyError, ValueError, TypeError)


def _describe_os_error(exc: OSError) -> str:
    text = str(exc)
    if "truncated file" in text:
        # HDF5 says "eof = <bytes there>, ..., stored_eof = <bytes written>": say it in those terms
        sizes = dict(re.findall(r"(\w+) = (\d+)", text))
        if "eof" in sizes and "stored_eof" in sizes:
            return f"truncated file: {int(sizes['eof']):,} of its {int(sizes['stored_eof']):,} bytes are there"
        return "truncated file: cut off before its end"
    if "file signature not found" in text:
        return "not an HDF5 file (no HDF5 signature)"
    # fletcher32 runs on the raw bytes, under compression: a flipped byte fails either the
    # decompression ("filter returned failure") or the checksum itself.
    if "Fletcher32" in text or "checksum" in text.lower() or "filter returned failure" in text:
        return "corrupted data: the checksum or decompression check failed"
    return f"unreadable HDF5 data: {text}"


def open_shard_file(path: str | os.PathLike) -> h5py.File:
    """Open ``path`` read-only as HDF5; ShardError says why when it cannot be."""
    path = Path(path)
    if not path.exists():
        raise ShardError(f"{path}: no such file")
    if path.is_dir():
        raise ShardError(f"{path}: is a directory, expected a shard file")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise ShardError(f"{path}: {_describe_os_error(exc)}") from None


def _read_array(group: h5py.Group, name: str, problems: list[str], prefix: str = "") -> np.ndarray | None:
    label = f"{prefix}{name}"
    if name not in group:
        problems.append(f"{label}: missing dataset")
        return None
    node = group[name]
    if not isinstance(node, h5py.Dataset):
        problems.append(f"{label}: is a group, expected a dataset")
        return None
    try:
        return node[()]
    except OSError as exc:
        problems.append(f"{label}: {_describe_os_error(exc)}")
        return None


def read_header(f: h5py.File) -> tuple[ShardHeader | None, list[str]]:
    """The root attributes and skeleton of an open shard, and what is wrong with them."""
    problems: list[str] = []
    attrs = read_attrs(f)
    schema = attrs.get("schema")
    if schema != SCHEMA_NAME:
        return None, [f"not a mocap-refinery shard: root attribute 'schema' is {schema!r}, expected {SCHEMA_NAME!r}"]
    version = attrs.get("schema_version")
    if version is None:
        return None, ["missing root attribute 'schema_version'"]
    if int(version) not in SUPPORTED_SCHEMA_VERSIONS:
        known = ", ".join(str(v) for v in SUPPORTED_SCHEMA_VERSIONS)
        return None, [f"unknown schema version {int(version)}; this mocap-refinery reads version {known}"]
    missing = [a for a in ROOT_ATTRS if a not in attrs]
    if missing:
        problems.append("missing root attributes: " + ", ".join(missing))
        return None, problems

    expected = {"up_axis": UP_AXIS, "units": UNITS, "rotation": ROTATION_FORMAT}
    for name, value in expected.items():
        if attrs[name] != value:
            problems.append(f"root attribute {name!r} is {attrs[name]!r}, expected {value!r}")
    kind = attrs["kind"]
    if kind not in KINDS:
        problems.append(f"root attribute 'kind' is {kind!r}, allowed: {', '.join(KINDS)}")
    fps = float(attrs["fps"])
    if not (np.isfinite(fps) and fps > 0):
        problems.append(f"root attribute 'fps' is {fps!r}, expected a positive number")
    try:
        job = json.loads(attrs["job"])
    except (TypeError, ValueError) as exc:
        problems.append(f"root attribute 'job' is not valid JSON: {exc}")
        job = {}

    skeleton_name = attrs["skeleton"]
    skeleton = SKELETONS.get(skeleton_name)
    if skeleton is None:
        problems.append(f"unknown skeleton {skeleton_name!r}; known: {', '.join(SKELETONS)}")
        return None, problems
    if "skeleton" not in f:
        problems.append("skeleton: missing group")
        return None, problems
    names = _read_array(f["skeleton"], "joint_names", problems, "skeleton/")
    parents = _read_array(f["skeleton"], "parents", problems, "skeleton/")
    mirror = _read_array(f["skeleton"], "mirror_indices", problems, "skeleton/")
    if names is not None and tuple(n.decode("ascii") for n in names) != skeleton.joint_names:
        problems.append(f"skeleton/joint_names do not match the {skeleton.name} joint names")
    if parents is not None and tuple(int(p) for p in parents) != skeleton.parents:
        problems.append(f"skeleton/parents do not match the {skeleton.name} parents")
    if mirror is not None and tuple(int(m) for m in mirror) != skeleton.mirror_indices:
        problems.append(f"skeleton/mirror_indices do not match the {skeleton.name} mirror table")
    if "clips" not in f:
        problems.append("clips: missing group")
    elif len(f["clips"]) != int(attrs["num_clips"]):
        problems.append(
            f"root attribute 'num_clips' is {int(attrs['num_clips'])} but the file holds {len(f['clips'])} clips"
        )
    header = ShardHeader(
        schema_version=int(version),
        kind=str(kind),
        skeleton=skeleton.name,
        fps=fps,
        generator_version=str(attrs["generator_version"]),
        job=job if isinstance(job, dict) else {},
        joint_names=skeleton.joint_names,
        parents=skeleton.parents,
        mirror_indices=skeleton.mirror_indices,
        num_clips=int(attrs["num_clips"]),
    )
    return header, problems


def _read_motion(group: h5py.Group, name: str, problems: list[str]) -> tuple[Motion | None, h5py.Group | None]:
    if name not in group:
        problems.append(f"{name}: missing group")
        return None, None
    sub = group[name]
    rotations = _read_array(sub, MOTION_ROTATIONS, problems, f"{name}/")
    translation = _read_array(sub, MOTION_TRANSLATION, problems, f"{name}/")
    if rotations is None or translation is None:
        return None, sub
    return Motion(rotations_quat_wxyz=rotations, root_translation=translation), sub


def load_clip(group: h5py.Group, header: ShardHeader) -> tuple[Clip | None, list[str]]:
    """Read one clip group; the Clip is None when a required part is missing or unreadable."""
    problems: list[str] = []
    attrs = read_attrs(group)
    missing = [a for a in (*CLIP_STR_ATTRS, *CLIP_INT_ATTRS) if a not in attrs]
    if missing:
        problems.append("missing attributes: " + ", ".join(missing))
    meta = {a: str(attrs[a]) for a in CLIP_STR_ATTRS if a in attrs}
    rest = _read_array(group, "rest_offsets", problems)
    canonical = _read_array(group, "canonical_offsets", problems)
    noisy, noisy_group = _read_motion(group, "noisy", problems)
    confidence = _read_array(noisy_group, NOISY_CONFIDENCE, problems, "noisy/") if noisy_group is not None else None
    clean = None
    if header.kind == KIND_PAIRS:
        clean, _ = _read_motion(group, "clean", problems)
    elif "clean" in group:
        problems.append("clean: present, but a stream shard holds no clean motion")
    camera = None
    if "camera" in group:
        cam = group["camera"]
        intrinsics = _read_array(cam, CAMERA_INTRINSICS, problems, "camera/")
        extrinsics = _read_array(cam, CAMERA_EXTRINSICS, problems, "camera/")
        cam_attrs = read_attrs(cam)
        size = [cam_attrs.get(a) for a in ("image_width", "image_height")]
        if None in size:
            problems.append("camera: missing attributes image_width/image_height")
        elif intrinsics is not None and extrinsics is not None:
            camera = Camera(intrinsics, extrinsics, int(size[0]), int(size[1]))
    optional = {
        name: _read_array(group, name, problems) if name in group else None
        for name in ("landmarks", "ground_truth_2d", "ground_truth_2d_visibility")
    }
    if problems or rest is None or canonical is None or noisy is None or confidence is None:
        return None, problems
    if "num_frames" in attrs and int(attrs["num_frames"]) != noisy.num_frames:
        problems.append(f"attribute num_frames is {int(attrs['num_frames'])} but noisy has {noisy.num_frames} frames")
    if meta.get("clip_id", group.name.rsplit("/", 1)[-1]) != group.name.rsplit("/", 1)[-1]:
        problems.append(f"attribute clip_id {meta['clip_id']!r} differs from the group name")
    variant = None
    if CLIP_VARIANT_ATTR in attrs:
        try:
            variant = json.loads(str(attrs[CLIP_VARIANT_ATTR]))
        except json.JSONDecodeError as exc:
            problems.append(f"attribute {CLIP_VARIANT_ATTR} is not valid JSON ({exc})")
        else:
            if not isinstance(variant, dict):
                problems.append(f"attribute {CLIP_VARIANT_ATTR} is {variant!r}, expected a JSON object")
        if problems:
            return None, problems
    clip = Clip(
        **meta,
        seed=int(attrs["seed"]),
        variant=variant,
        rest_offsets=rest,
        canonical_offsets=canonical,
        noisy=noisy,
        noisy_confidence=confidence,
        clean=clean,
        camera=camera,
        **optional,
    )
    return clip, problems


class ShardReader:
    """Read a shard clip by clip.

    >>> with ShardReader("shard-0000.h5") as shard:
    ...     shard.header.fps, shard.clip_ids
    ...     clip = shard.read_clip(shard.clip_ids[0])

    Opening fails with ShardError on a file that is not a readable v1 shard. With
    ``check=True`` (the default) each clip read is also checked against the schema
    (shapes, finite values, unit quaternions), so garbage never passes silently.
    """

    def __init__(self, path: str | os.PathLike, check: bool = True):
        self.path = Path(path)
        self.check = check
        self._file = open_shard_file(self.path)
        try:
            header, problems = read_header(self._file)
            clip_ids = list(self._file["clips"].keys()) if header is not None and not problems else []
        except H5PY_ERRORS as exc:  # metadata corrupted past the superblock
            header, problems = None, [f"corrupted HDF5 metadata: {exc}"]
        if problems or header is None:
            self._file.close()
            raise ShardError(f"{self.path}: " + "; ".join(problems))
        self.header: ShardHeader = header
        self.clip_ids: list[str] = clip_ids

    def read_clip(self, clip_id: str) -> Clip:
        if clip_id not in self._file["clips"]:
            raise ShardError(f"{self.path}: no clip {clip_id!r}")
        try:
            clip, problems = load_clip(self._file["clips"][clip_id], self.header)
        except H5PY_ERRORS as exc:
            raise ShardError(f"{self.path}: clip {clip_id!r}: corrupted HDF5 metadata: {exc}") from None
        if clip is not None and self.check:
            problems += clip_problems(clip, self.header.kind, len(self.header.joint_names))
        if problems:
            raise ShardError(f"{self.path}: clip {clip_id!r}: " + "; ".join(problems))
        return clip

    def __iter__(self):
        for clip_id in self.clip_ids:
            yield self.read_clip(clip_id)

    def __len__(self) -> int:
        return len(self.clip_ids)

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> ShardReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_shard(path: str | os.PathLike) -> tuple[ShardHeader, list[Clip]]:
    """The header and every clip of a shard, checked."""
    with ShardReader(path) as shard:
        return shard.header, list(shard)
