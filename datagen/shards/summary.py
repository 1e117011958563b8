"""What a shard holds, for ``datagen shards info``: clips, frames, subjects, categories."""

from __future__ import annotations

import os
from collections import Counter
from pathlib import Path

from datagen.shards.attributes import read_attrs
from datagen.shards.reader import open_shard_file, read_header
from datagen.shards.schema import ShardError


def summarize_shard(path: str | os.PathLike) -> dict:
    """A JSON-ready summary from the shard's attributes (reads no motion arrays)."""
    path = Path(path)
    with open_shard_file(path) as f:
        header, problems = read_header(f)
        if header is None:
            raise ShardError(f"{path}: " + "; ".join(problems))
        categories: Counter[str] = Counter()
        estimators: Counter[str] = Counter()
        gravity: Counter[str] = Counter()
        subjects, performers = set(), set()
        frames = 0
        for _clip_id, group in f["clips"].items():
            a = read_attrs(group)
            frames += int(a.get("num_frames", 0))
            categories[str(a.get("category", "?"))] += 1
            estimators[f"{a.get('estimator_name', '?')} {a.get('estimator_version', '?')}"] += 1
            gravity[str(a.get("gravity_mode", "?"))] += 1
            subjects.add(str(a.get("subject_id", "?")))
            performers.add(str(a.get("performer_id", "?")))
        return {
            "path": str(path),
            "bytes": path.stat().st_size,
            "schema_version": header.schema_version,
            "kind": header.kind,
            "skeleton": header.skeleton,
            "fps": header.fps,
            "generator_version": header.generator_version,
            "clips": len(f["clips"]),
            "frames": frames,
            "seconds": frames / header.fps,
            "subjects": len(subjects),
            "performers": len(performers),
            "categories": dict(sorted(categories.items())),
            "estimators": dict(sorted(estimators.items())),
            "gravity_modes": dict(sorted(gravity.items())),
            "subject_ids": sorted(subjects),
            "performer_ids": sorted(performers),
        }


def combine_summaries(summaries: list[dict]) -> dict:
    """Totals over several shards (the fps and schema versions are listed, not added)."""
    categories: Counter[str] = Counter()
    estimators: Counter[str] = Counter()
    for s in summaries:
        categories.update(s["categories"])
        estimators.update(s["estimators"])
    return {
        "shards": len(summaries),
        "bytes": sum(s["bytes"] for s in summaries),
        "clips": sum(s["clips"] for s in summaries),
        "frames": sum(s["frames"] for s in summaries),
        "seconds": sum(s["seconds"] for s in summaries),
        "subjects": len({x for s in summaries for x in s["subject_ids"]}),
        "performers": len({x for s in summaries for x in s["performer_ids"]}),
        "categories": dict(sorted(categories.items())),
        "estimators": dict(sorted(estimators.items())),
        "fps": sorted({s["fps"] for s in summaries}),
        "schema_versions": sorted({s["schema_version"] for s in summaries}),
        "kinds": sorted({s["kind"] for s in summaries}),
    }
