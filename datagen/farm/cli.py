"""``datagen render``: job files for the render farm."""

from __future__ import annotations

import argparse
from pathlib import Path

from datagen.scene.render_preset import PRESETS


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    render = subparsers.add_parser(
        "render",
        help="render jobs: write, check, run and report on job files",
        description="Render jobs turn motion clips x subjects x cameras x HDRIs into rendered clips with ground truth.",
    )
    sub = render.add_subparsers(dest="render_command", required=True, metavar="COMMAND")
    init = sub.add_parser(
        "init",
        help="write a commented, valid job file",
        description="Write a job file with every field, its default for the preset and a comment saying what it does.",
    )
    init.add_argument("job", type=Path, metavar="JOB.toml")
    init.add_argument(
        "--preset",
        choices=tuple(PRESETS),
        default="tiny",
        help="render preset and job size: tiny renders in well under a minute (default tiny)",
    )
    init.add_argument(
        "--out",
        default="build/renders",
        metavar="OUTPUT_ROOT",
        help="output root written into the job (default build/renders)",
    )
    init.add_argument("--force", action="store_true", help="overwrite an existing job file")
    init.add_argument("--clips", type=int, metavar="N", help="rendered clips (overrides the preset's)")
    init.add_argument("--frames", type=int, metavar="N", help="frames per clip (overrides the preset's)")
    init.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"), help="image size (overrides the preset's)")
    init.add_argument("--samples", type=int, metavar="N", help="samples per pixel (overrides the preset's)")
    init.add_argument(
        "--name",
        help="job name, which prefixes its clip ids (default: the preset's): jobs whose "
        "shards are used together need different names",
    )
    init.add_argument("--library", metavar="LIB", help='motion library folder, or "procedural" (the default)')
    init.add_argument(
        "--motion-seed",
        type=int,
        metavar="S",
        help="seed of the procedural library: another seed gives other performers (a held-out set)",
    )
    init.add_argument("--subjects", type=int, metavar="N", help="distinct bodies (overrides the preset's)")
    init.add_argument(
        "--first-subject",
        type=int,
        metavar="ID",
        help="first subject id: a range no other job used gives held-out bodies",
    )
    init.set_defaults(func=run_init)

    run = sub.add_parser(
        "run",
        help="render a job's pending tasks (local workers or a Ray cluster)",
        description="Render every task not yet done: finished tasks are skipped, unfinished ones "
        "redone from scratch, failures retried then recorded in failures.json, a task "
        "running past [executor] task_timeout_s killed and retried. The local executor "
        "runs persistent worker processes on this machine; the Ray executor runs worker "
        "actors on a cluster whose nodes all see the output root.",
    )
    run.add_argument("job", type=Path, metavar="JOB.toml")
    run.add_argument("--executor", choices=("local", "ray"), help="override [executor] kind")
    run.add_argument(
        "--address",
        metavar="ADDRESS",
        help="Ray cluster address, e.g. 10.0.0.5:6379 (overrides [executor] address; "
        "empty starts a local Ray instance)",
    )
    run.add_argument("--workers", type=int, metavar="N", help="override [executor] workers")
    run.add_argument(
        "--max-tasks",
        type=int,
        metavar="N",
        help="render only the job's first N tasks: a prefix of the full job (task i depends on "
        "the job's seed and i alone), to be grown by a later run without redoing these",
    )
    pairs = run.add_argument_group("estimate while rendering")
    pairs.add_argument(
        "--estimate",
        type=Path,
        metavar="SHARDS_DIR",
        help="estimate each render as it finishes (and those already done) into paired shards here, "
        "as `datagen estimate` would: the estimate of one task runs while the next renders",
    )
    pairs.add_argument(
        "--estimate-workers",
        type=int,
        default=1,
        metavar="N",
        help="MediaPipe processes (Ray actors with --executor ray) beside the renderers (default 1)",
    )
    pairs.add_argument("--variants", type=int, metavar="K", help="pairs per render (default: [estimate] variants)")
    run.add_argument("--json", action="store_true", help="print the summary as JSON")
    run.set_defaults(func=run_run)

    status = sub.add_parser(
        "status",
        help="done, failed and pending tasks of a job",
        description="Report a job's tasks: done, failed (with reasons), pending, frames per second.",
    )
    status.add_argument("job", type=Path, metavar="JOB.toml")
    status.add_argument("--json", action="store_true", help="print JSON")
    status.set_defaults(func=run_status)

    check = sub.add_parser(
        "check",
        help="validate a job file without running it",
        description="Load and validate a job file; exit 0 when valid, 2 with the first bad field "
        "(its file, line, value and what is allowed).",
    )
    check.add_argument("job", type=Path, metavar="JOB.toml")
    check.add_argument(
        "--json",
        action="store_true",
        help='print JSON: {"job_file", "valid": true, "job": every field resolved} or {"job_file", '
        '"valid": false, "error"} (exit 2)',
    )
    check.set_defaults(func=run_check)


# `render init`'s options and the job field each sets: a bad value is reported against the option.
INIT_OPTIONS = {
    "name": "--name",
    "output_root": "--out",
    "[motion] clips": "--clips",
    "[motion] clip_frames": "--frames",
    "[motion] library": "--library",
    "[motion] procedural_seed": "--motion-seed",
    "[subjects] count": "--subjects",
    "[subjects] first_id": "--first-subject",
    "[render] resolution": "--resolution",
    "[render] samples": "--samples",
}


def run_init(args: argparse.Namespace) -> int:
    from datagen.atomic_file import write_text_atomic
    from datagen.farm.job import JobError, job_for_preset, job_toml, parse_job

    if args.job.is_dir():
        raise ValueError(f"{args.job}: is a folder; give the job file to write, e.g. {args.job / 'job.toml'}")
    if args.job.exists() and not args.force:
        raise ValueError(f"{args.job}: exists; pass --force to overwrite it")
    from dataclasses import replace

    given = lambda value, default: default if value is None else value  # noqa: E731 (0 and "" are values too)
    job = job_for_preset(args.preset, args.out)
    job = replace(
        job,
        name=given(args.name, job.name),
        motion=replace(
            job.motion,
            clips=given(args.clips, job.motion.clips),
            clip_frames=given(args.frames, job.motion.clip_frames),
            library=given(args.library, job.motion.library),
            procedural_seed=given(args.motion_seed, job.motion.procedural_seed),
        ),
        subjects=replace(
            job.subjects,
            count=given(args.subjects, job.subjects.count),
            first_id=given(args.first_subject, job.subjects.first_id),
        ),
        render=replace(
            job.render,
            resolution=tuple(given(args.resolution, job.render.resolution)),
            samples=given(args.samples, job.render.samples),
        ),
    )
    text = job_toml(job)
    try:
        parse_job(text, str(args.job))  # what we write must load
    except JobError as exc:
        option = INIT_OPTIONS.get(exc.where or "")
        if option is None:
            raise
        raise JobError(f"{option}: {exc.detail}; {args.job} not written", exc.where, exc.detail) from None
    args.job.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.job, text)
    print(f"wrote {args.job} (preset {args.preset}, output root {args.out})")
    return 0


def run_check(args: argparse.Namespace) -> int:
    import json

    from datagen.farm.job import JobError
    from datagen.farm.tasks import split_groups_line, split_groups_summary

    try:
        job, tasks = _job_and_tasks(args.job)
    except (JobError, ValueError) as exc:
        if not args.json:
            raise
        print(json.dumps({"job_file": str(args.job), "valid": False, "error": str(exc)}, indent=2))
        return 2
    groups = split_groups_summary(tasks)
    if args.json:
        out = {"job_file": str(args.job), "valid": True, "job": job.resolved(), "split_groups": groups}
        print(json.dumps(out, indent=2))
        return 0
    r = job.render
    print(
        f"{args.job}: valid: {job.motion.clips} clips x {job.motion.clip_frames} frames, {job.subjects.count} subjects, "
        f"{r.engine} {', '.join(f'{w}x{h}' for w, h in r.image_sizes)} {r.samples} spp, executor {job.executor.kind}"
    )
    print(split_groups_line(groups))
    return 0


def _job_and_tasks(path: Path):
    from datagen.farm.job import load_job
    from datagen.farm.sources import JobMotion
    from datagen.farm.tasks import expand_tasks

    job = load_job(path)
    tasks, _ = expand_tasks(job, JobMotion(job).entries())
    return job, tasks


def run_run(args: argparse.Namespace) -> int:
    import contextlib
    import json
    import sys
    from dataclasses import replace

    from tqdm import tqdm

    from datagen.farm.job import JobError
    from datagen.farm.json_stdout import stdout_reserved_for_json
    from datagen.farm.sources import job_hdri_bank
    from datagen.farm.tasks import split_groups_line, split_groups_summary, task_folder, task_is_done

    job, tasks = _job_and_tasks(args.job)
    if args.max_tasks is not None:
        if args.max_tasks < 1:
            raise JobError(f"--max-tasks {args.max_tasks}: allowed 1 or more")
        tasks = tasks[: args.max_tasks]
    groups = split_groups_summary(tasks)
    if groups["warning"]:
        print(f"{args.job}: {split_groups_line(groups)}", file=sys.stderr)
    e = job.executor
    executor = replace(
        e,
        kind=args.executor or e.kind,
        workers=e.workers if args.workers is None else args.workers,
        address=e.address if args.address is None else args.address,
    )
    if executor.workers < 1:
        raise JobError(f"--workers {executor.workers}: allowed 1 to 4096")
    job = replace(job, executor=executor)
    with stdout_reserved_for_json() if args.json else contextlib.nullcontext(sys.stdout) as json_out:
        job_hdri_bank(job)  # built once here, not raced by the workers
        stage = _estimate_stage(args, job, tasks) if args.estimate else None
        already = sum(task_is_done(job, t) for t in tasks)  # a resumed run counts them as finished
        bar = tqdm(total=len(tasks), initial=already, desc=f"rendering {job.name}", unit="task", disable=None)
        bar.update(0)
        log_progress = progress_lines(job.name, len(tasks), already) if bar.disable else None  # a log, not a terminal

        def finished(record: dict) -> None:
            bar.update(1)
            if log_progress is not None:
                log_progress(record)
            if stage is not None and record.get("status") in ("done", "skipped"):
                stage.add(task_folder(job, tasks[record["index"]]))
                stage.poll()

        try:
            if executor.kind == "ray":
                from datagen.farm.ray_executor import run_ray

                report = run_ray(job, tasks, executor.address, on_record=finished)
            else:
                from datagen.farm.local_executor import run_local

                report = run_local(args.job, job, tasks, on_record=finished)
        finally:
            bar.close()
            estimated = stage.finish() if stage is not None else None
        summary = {
            "job": job.name,
            "executor": executor.kind,
            "done": len(report.done),
            "skipped": len(report.skipped),
            "failed": report.failed,
            "retried": report.retried,
            "seconds": round(report.seconds, 1),
        }
        if estimated is not None:
            summary["estimate"] = estimated.summary() | {"shards_dir": str(args.estimate)}
        if args.json:
            print(json.dumps(summary, indent=2), file=json_out)
    if not args.json:
        print(
            f"{job.name}: {len(report.done)} rendered, {len(report.skipped)} already done, "
            f"{len(report.failed)} failed in {report.seconds:.0f} s ({executor.kind} executor)"
        )
        for task_id, errors in report.retried.items():
            print(f"  retried {task_id} ({len(errors)}x) after: {errors[-1]}")
        for task_id, error in report.failed.items():
            print(f"  failed {task_id}: {error}")
        if estimated is not None:
            print(estimated.describe(args.estimate))
    # A render the estimator cannot pair (nobody detected) is recorded in the shards' manifest, not an error of the run.
    return 1 if report.failed else 0


def progress_lines(name: str, total: int, already: int = 0):
    """A callback printing one line per finished task to stderr, with the ETA from the pace of the
    tasks rendered so far: progress for a log file. ``already`` tasks of ``total`` were done before
    the run (a resume): they count as finished, not in the pace."""
    import sys
    import time

    start, counts = time.monotonic(), {"finished": already, "rendered": 0}

    def report(record: dict) -> None:
        counts["finished"] += 1
        counts["rendered"] += record.get("status") != "skipped"
        elapsed = time.monotonic() - start
        left = total - counts["finished"]
        eta = elapsed / counts["rendered"] * left if counts["rendered"] else 0.0
        print(
            f"{name}: {counts['finished']}/{total} tasks ({record.get('task_id')} {record.get('status')} in "
            f"{record.get('seconds', 0):.0f} s), {elapsed / 60:.1f} min so far, ETA {eta / 60:.1f} min",
            file=sys.stderr,
            flush=True,
        )

    return report


def _estimate_stage(args: argparse.Namespace, job, tasks):
    """The estimate stage beside the renderers, handed the tasks already rendered first."""
    from datagen.estimate.estimate_run import EstimateRequest, EstimateStage
    from datagen.farm.tasks import task_folder, task_is_done

    stage = EstimateStage(
        args.estimate,
        EstimateRequest(variants=args.variants),
        workers=args.estimate_workers,
        executor=job.executor.kind,
        address=job.executor.address,
        description={"render_job": str(args.job)},
    )
    for task in tasks:
        if task_is_done(job, task):
            stage.add(task_folder(job, task))
    return stage


def run_status(args: argparse.Namespace) -> int:
    import json

    from datagen.farm.executor import check_done_tasks_match, job_status

    job, tasks = _job_and_tasks(args.job)
    # What `render run` would refuse is not "done": a finished task of another job description.
    check_done_tasks_match(job, tasks)
    root = Path(job.output_root).resolve()
    # `make estimate` reads job_folder: other jobs may share the output root (a held-out job must not leak in).
    status = job_status(job, tasks) | {"output_root": str(root), "job_folder": str(root / job.name)}
    if args.json:
        print(json.dumps(status, indent=2))
    else:
        print(
            f"{job.name}: {status['done']} done, {status['failed']} failed, {status['pending']} pending of "
            f"{status['tasks']} tasks; {status['frames_per_second']:.2f} frames/s"
        )
        for task_id, error in status["failures"].items():
            print(f"  failed {task_id}: {error}")
    return 0
