"""Full validation of shard files: structure, checksums, shapes, values, frame alignment."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from datagen.shards.clip_checks import clip_problems
from datagen.shards.reader import H5PY_ERRORS, load_clip, open_shard_file, read_header
from datagen.shards.schema import ShardError


@dataclass(frozen=True)
class ShardProblem:
    """One thing wrong with a shard; ``clip_id`` is None for file-level problems."""

    path: Path
    clip_id: str | None
    message: str

    def __str__(self) -> str:
        where = f"{self.path}: clip {self.clip_id}" if self.clip_id is not None else str(self.path)
        return f"{where}: {self.message}"


@dataclass
class ShardReport:
    path: Path
    num_clips: int = 0
    num_frames: int = 0
    problems: list[ShardProblem] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    @property
    def first_bad_clip(self) -> str | None:
        return next((p.clip_id for p in self.problems if p.clip_id is not None), None)


def validate_shard(path: str | os.PathLike) -> ShardReport:
    """Read every byte of the shard at ``path`` (so checksums are verified) and check it."""
    path = Path(path)
    report = ShardReport(path)
    try:
        f = open_shard_file(path)
    except ShardError as exc:
        report.problems.append(ShardProblem(path, None, str(exc).removeprefix(f"{path}: ")))
        return report
    with f:
        try:
            _validate_open_shard(f, report)
        except H5PY_ERRORS as exc:  # metadata corrupted past the superblock
            report.problems.append(ShardProblem(path, None, f"corrupted HDF5 metadata: {exc}"))
    return report


def _validate_open_shard(f, report: ShardReport) -> None:
    header, problems = read_header(f)
    report.problems += [ShardProblem(report.path, None, p) for p in problems]
    if header is None or "clips" not in f:
        return
    for clip_id in list(f["clips"]):
        try:
            clip, problems = load_clip(f["clips"][clip_id], header)
        except H5PY_ERRORS as exc:
            clip, problems = None, [f"corrupted HDF5 metadata: {exc}"]
        if clip is not None:
            problems += clip_problems(clip, header.kind, len(header.joint_names))
            report.num_frames += clip.num_frames
        report.num_clips += 1
        report.problems += [ShardProblem(report.path, clip_id, p) for p in problems]


def find_shard_files(paths: list[str | os.PathLike]) -> list[Path]:
    """Files named on the command line, plus every ``*.h5`` under named directories (sorted).

    Raises ShardError for a path that does not exist or a directory without shards.
    """
    found: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            # Hidden files and folders (``.pending/``, temporaries) are work in progress, not shards.
            inside = sorted(
                q
                for q in p.rglob("*.h5")
                if q.is_file() and not any(part.startswith(".") for part in q.relative_to(p).parts)
            )
            if not inside:
                raise ShardError(f"{p}: directory holds no *.h5 shard files")
            found += inside
        elif p.exists():
            found.append(p)
        else:
            raise ShardError(f"{p}: no such file or directory")
    return found
