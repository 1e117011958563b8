"""``datagen render``: job files for the render farm."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from datagen.render_preset import PRESETS


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    render = subparsers.add_parser(
        "render",
        help="render jobs: write and check job files",
        description="Render jobs turn motion clips x subjects x cameras x HDRIs into rendered clips with ground truth.",
    )
    sub = render.add_subparsers(dest="render_command", required=True, metavar="COMMAND")
    init = sub.add_parser(
        "init",
        help="write a commented, valid job file",
        description="Write a job file with every field, its default for the preset and a comment saying what it does.",
    )
    init.add_argument("job", type=Path, metavar="JOB.toml")
    init.add_argument("--preset", choices=tuple(PRESETS), default="tiny",
                      help="render preset and job size: tiny renders in well under a minute (default tiny)")
    init.add_argument("--out", default="build/renders", metavar="OUTPUT_ROOT", help="output root written into the job")
    init.add_argument("--force", action="store_true", help="overwrite an existing job file")
    init.set_defaults(func=run_init)

    check = sub.add_parser("check", help="validate a job file without running it",
                           description="Load and validate a job file; exit 0 when valid, 2 with the first bad field.")
    check.add_argument("job", type=Path, metavar="JOB.toml")
    check.set_defaults(func=run_check)


def run_init(args: argparse.Namespace) -> int:
    from datagen.farm.job import job_for_preset, job_toml, parse_job

    if args.job.exists() and not args.force:
        raise ValueError(f"{args.job}: exists; pass --force to overwrite it")
    text = job_toml(job_for_preset(args.preset, args.out))
    parse_job(text, str(args.job))  # what we write must load
    args.job.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.job.with_name(f".{args.job.name}.{os.getpid()}.tmp")
    tmp.write_text(text)
    os.replace(tmp, args.job)
    print(f"wrote {args.job} (preset {args.preset}, output root {args.out})")
    return 0


def run_check(args: argparse.Namespace) -> int:
    from datagen.farm.job import load_job

    job = load_job(args.job)
    r = job.render
    print(f"{args.job}: valid: {job.motion.clips} clips x {job.motion.clip_frames} frames, {job.subjects.count} subjects, "
          f"{r.engine} {r.resolution[0]}x{r.resolution[1]} {r.samples} spp, executor {job.executor.kind}")
    return 0
