"""``datagen motions``: build, list and export the motion library."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tqdm import tqdm

from datagen.categories import CATEGORIES

LIBRARY_CATEGORIES = tuple(c for c in CATEGORIES if c != "unknown")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    motions = subparsers.add_parser(
        "motions",
        help="build, list and export the motion library (BVH import, procedural motion)",
        description="The motion library: clean smpl24 clips (Z up, metres, quat_wxyz) with a category each.",
    )
    sub = motions.add_subparsers(dest="motions_command", required=True, metavar="COMMAND")

    imp = sub.add_parser(
        "import",
        help="import BVH files or folders into a library",
        description=(
            "Read BVH files (folders are searched recursively), retarget them to smpl24 by global "
            "bone directions, resample to --fps and store them. An index.tsv beside the files gives "
            "categories, performers and true capture rates; without one the category is inferred. "
            "Malformed files are reported with path and line and skipped. Files already imported "
            "with the same settings are not redone."
        ),
    )
    imp.add_argument("sources", nargs="+", metavar="SRC", help="BVH files or folders")
    imp.add_argument("--out", required=True, metavar="LIB", help="library folder (created if needed)")
    imp.add_argument("--fps", type=float, default=30.0, help="target frame rate (default 30)")
    imp.add_argument(
        "--mapping",
        metavar="SCHEME|FILE",
        help="joint mapping: cmu, mixamo, daz, smpl24 or a TOML/JSON mapping file (default: detect)",
    )
    imp.add_argument("--scale", type=float, help="metres per file unit (default: the mapping's, or inferred)")
    imp.add_argument("--up", choices=("y", "z"), help="the files' up axis (default: the mapping's, y for most)")
    imp.add_argument("--json", action="store_true", help="print the summary as JSON")
    imp.set_defaults(func=run_import)

    gen = sub.add_parser(
        "generate",
        help="add procedurally generated clips to a library",
        description="Generate deterministic procedural clips (the same --seed gives the same clips).",
    )
    gen.add_argument("--out", required=True, metavar="LIB", help="library folder (created if needed)")
    gen.add_argument("--count", type=int, required=True, help="number of clips")
    gen.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    gen.add_argument(
        "--category", choices=LIBRARY_CATEGORIES, help="only this category (default: spread evenly over all four)"
    )
    gen.add_argument("--fps", type=float, default=30.0, help="frame rate (default 30)")
    gen.add_argument("--json", action="store_true", help="print the summary as JSON")
    gen.set_defaults(func=run_generate)

    lst = sub.add_parser(
        "list",
        help="list a library's clips with their quality",
        description="Id, source, category, frames, fps, duration and clean-motion quality "
        "(foot skating mm/frame, floor penetration mm, joint-limit violations).",
    )
    lst.add_argument("library", metavar="LIB")
    lst.add_argument("--category", choices=CATEGORIES, help="only this category")
    lst.add_argument("--json", action="store_true", help="print JSON")
    lst.set_defaults(func=run_list)

    exp = sub.add_parser(
        "export", help="write one clip as BVH", description="Write a library clip as a smpl24 BVH file."
    )
    exp.add_argument("library", metavar="LIB")
    exp.add_argument("clip_id", metavar="ID")
    exp.add_argument("--out", required=True, metavar="FILE.bvh")
    exp.add_argument("--units", choices=("m", "cm"), default="m", help="length unit in the file (default m)")
    exp.set_defaults(func=run_export)


def _quality(clip) -> dict:
    from datagen.metrics import motion_quality

    q = motion_quality(clip.rotations_quat_wxyz, clip.root_translation, clip.offsets, clip.fps)
    return {k: round(float(v), 4) for k, v in q.items()}


def _resolve_mapping(value: str | None):
    from datagen.motion.bvh_mapping import SCHEMES, load_mapping_file

    if value is None:
        return None
    if value in SCHEMES:
        return SCHEMES[value]
    if Path(value).is_file():
        return load_mapping_file(value)
    raise ValueError(f"--mapping {value!r}: not a built-in scheme ({', '.join(SCHEMES)}) nor a mapping file")


def run_import(args: argparse.Namespace) -> int:
    from datagen.motion.bvh import BvhError
    from datagen.motion.importer import ImportReport, find_bvh_files, fingerprint, import_bvh, read_index
    from datagen.motion.library import MotionLibrary
    from datagen.motion.retarget import RetargetError

    if not args.fps > 0:
        raise ValueError(f"--fps {args.fps}: expected a positive number")
    mapping = _resolve_mapping(args.mapping)
    files = find_bvh_files(args.sources)
    if not files:
        raise ValueError(f"no .bvh files in {', '.join(args.sources)}")
    library = MotionLibrary(args.out, create=True)
    settings = json.dumps({"fps": args.fps, "mapping": args.mapping, "scale": args.scale, "up": args.up})
    known = library.fingerprints()
    indexes: dict[Path, dict] = {}
    report = ImportReport()
    start = time.perf_counter()
    errors: list[str] = []
    for path in tqdm(files, desc="importing BVH", unit="file", disable=None):
        try:
            if path.parent not in indexes:
                indexes[path.parent] = read_index(path.parent)
            fp = fingerprint(path, settings)
            if fp in known:
                report.already_present.append(str(path))
                continue
            clip, error_deg = import_bvh(
                path, indexes[path.parent].get(path.stem), mapping, args.fps, args.scale, args.up
            )
            quality = _quality(clip)
            quality["bone_direction_error_deg"] = round(error_deg, 3)
            library.add(clip, fp, quality, save_index=False)
            report.imported.append(clip.clip_id)
            report.frames += clip.num_frames
        except (BvhError, RetargetError, ValueError, OSError) as exc:
            report.skipped.append((str(path), str(exc)))
            errors.append(str(exc))
        if len(report.imported) % 16 == 0:
            library.save()  # a killed import keeps what it finished
    library.save()
    report.seconds = time.perf_counter() - start
    summary = {
        "library": str(library.root),
        "imported": len(report.imported),
        "already_present": len(report.already_present),
        "skipped": [{"path": p, "reason": r} for p, r in report.skipped],
        "frames": report.frames,
        "seconds": round(report.seconds, 2),
        "clips_in_library": len(library),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        for message in errors:
            print(f"skipped: {message}", file=sys.stderr)
        rate = report.frames / report.seconds if report.seconds > 0 else 0.0
        print(
            f"imported {len(report.imported)} clips ({report.frames} frames at {args.fps:g} fps, {rate:.0f} frames/s), "
            f"{len(report.already_present)} already present, {len(report.skipped)} skipped; "
            f"{len(library)} clips in {library.root}"
        )
    return 0 if not report.skipped else 1


def run_generate(args: argparse.Namespace) -> int:
    from datagen.motion.library import MotionLibrary
    from datagen.motion.procedural import generate_library

    if args.count < 1:
        raise ValueError(f"--count {args.count}: expected at least 1")
    if not args.fps > 0:
        raise ValueError(f"--fps {args.fps}: expected a positive number")
    if args.seed < 0:
        raise ValueError(f"--seed {args.seed}: expected 0 or more")
    library = MotionLibrary(args.out, create=True)
    start = time.perf_counter()
    clips = generate_library(args.count, args.seed, category=args.category, fps=args.fps)
    known = {e.clip_id: e for e in library.entries()}
    fingerprints = {c.clip_id: f"procedural:{args.seed}:{c.clip_id}:{args.fps:g}" for c in clips}
    # A clip id names one clip: the same seed at another frame rate would silently replace clips
    # that jobs may already have rendered.
    for clip in clips:
        entry = known.get(clip.clip_id)
        if entry is not None and entry.fingerprint != fingerprints[clip.clip_id]:
            raise ValueError(
                f"{library.root}: already holds {clip.clip_id} at {entry.fps:g} fps ({entry.source}); "
                f"--seed {args.seed} at --fps {args.fps:g} makes another clip of that id: generate into "
                "another --out, or give another --seed"
            )
    new = [c for c in clips if c.clip_id not in known]
    for clip in tqdm(new, desc="storing clips", unit="clip", disable=None):
        library.add(clip, fingerprints[clip.clip_id], _quality(clip), save_index=False)
    library.save()
    seconds = time.perf_counter() - start
    added, frames = len(new), sum(c.num_frames for c in new)
    if args.json:
        print(
            json.dumps(
                {
                    "library": str(library.root),
                    "generated": added,
                    "already_present": len(clips) - added,
                    "frames": frames,
                    "seconds": round(seconds, 2),
                    "clips_in_library": len(library),
                },
                indent=2,
            )
        )
    else:
        print(
            f"generated {added} clips ({frames} frames) in {seconds:.1f} s, {len(clips) - added} already present; "
            f"{len(library)} clips in {library.root}"
        )
    return 0


def run_list(args: argparse.Namespace) -> int:
    from datagen.motion.library import MotionLibrary

    entries = sorted(MotionLibrary(args.library).entries(), key=lambda e: e.clip_id)
    if args.category:
        entries = [e for e in entries if e.category == args.category]
    if args.json:
        print(json.dumps([{**e.__dict__, "duration_s": round(e.duration_s, 3)} for e in entries], indent=2))
        return 0
    print(f"{'id':<28}{'category':<12}{'frames':>7}{'fps':>5}{'sec':>7}{'skate':>8}{'pen mm':>8}{'limits':>8}  source")
    for e in entries:
        q = e.quality
        print(
            f"{e.clip_id:<28}{e.category:<12}{e.frames:>7}{e.fps:>5.0f}{e.duration_s:>7.1f}"
            f"{q.get('foot_skating_mm_per_frame', float('nan')):>8.2f}{q.get('floor_penetration_mm', float('nan')):>8.1f}"
            f"{100 * q.get('joint_limit_violation_fraction', float('nan')):>7.1f}%  {e.source}"
        )
    by_cat = {c: sum(e.category == c for e in entries) for c in CATEGORIES}
    if not entries:
        print("0 clips" + (f" of category {args.category}" if getattr(args, "category", None) else ""))
        return 0
    print(
        f"{len(entries)} clip{'s' if len(entries) != 1 else ''}: "
        + ", ".join(f"{c} {n}" for c, n in by_cat.items() if n)
        + "  (skate: mm/frame of planted-foot travel; limits: share of joint-frames outside human limits)"
    )
    return 0


def run_export(args: argparse.Namespace) -> int:
    from datagen.motion.bvh_export import write_smpl24_bvh
    from datagen.motion.library import MotionLibrary

    clip = MotionLibrary(args.library).load(args.clip_id)
    path = write_smpl24_bvh(
        args.out, clip.rotations_quat_wxyz, clip.root_translation, clip.offsets, clip.fps, args.units
    )
    print(f"wrote {path}: {clip.num_frames} frames at {clip.fps:g} fps, units {args.units}")
    return 0
