"""Run every benchmark script in benchmarks/ with --json and write one results file.

    .venv/bin/python benchmarks/run_all.py [--out benchmarks/results.json] [--only NAME ...]

Each entry records the script's figures, the exact command, when it ran and how long it
took (``--only`` reruns some scripts and keeps the other entries); the file also records the machine (CPU, cores, memory, Python, key package versions).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent


# Run on their own, not by `make bench`: the first three render for an hour or more on 2 cores
# (render_likeness two versions of the code, and needs git history and ../shared/footage;
# render_presets seven presets of the same clips; pairs_throughput two presets and eleven
# variant kinds); footage needs ../shared/footage and a trained refiner.
BY_HAND = ("render_likeness", "render_presets", "pairs_throughput", "footage")


def machine() -> dict:
    from datagen.version import cpu_model

    cpu = cpu_model()
    mem_gb = None
    try:
        mem_gb = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError):
        pass
    packages = {}
    for name in ("numpy", "scipy", "h5py", "torch", "bpy", "mediapipe", "ray"):
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_gb": round(mem_gb, 1) if mem_gb else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "packages": packages,
    }


def last_json_object(stdout: str) -> dict | None:
    """The JSON object a script printed last: Blender and other libraries may print log lines to stdout first."""
    try:
        return json.loads(stdout)
    except json.JSONDecodeError:
        pass
    lines = stdout.splitlines()
    for k in range(len(lines) - 1, -1, -1):
        if lines[k].startswith("{"):
            try:
                return json.loads("\n".join(lines[k:]))
            except json.JSONDecodeError:
                continue
    return None


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", default=str(HERE / "results.json"), help="results file (default benchmarks/results.json)"
    )
    parser.add_argument(
        "--only",
        nargs="*",
        default=None,
        metavar="NAME",
        help="run only these scripts (stem names); the file keeps the other scripts' entries",
    )
    args = parser.parse_args(argv)

    scripts = sorted(
        p
        for p in HERE.glob("*.py")
        if p.name != Path(__file__).name and not p.name.startswith("_") and p.stem not in BY_HAND
    )
    if args.only:
        unknown = set(args.only) - {p.stem for p in scripts}
        if unknown:
            parser.error(f"unknown benchmarks {sorted(unknown)}; available: {[p.stem for p in scripts]}")
        scripts = [p for p in scripts if p.stem in args.only]
    results, failed = {}, []
    if args.only and Path(args.out).is_file():  # rerunning some scripts keeps the others' last figures
        results = json.loads(Path(args.out).read_text()).get("results", {})

    def write() -> None:  # after every script: a failure or a kill later keeps what finished
        out = {"generated": datetime.now(UTC).isoformat(timespec="seconds"), "machine": machine(), "results": results}
        tmp = Path(args.out).with_suffix(".json.tmp")
        tmp.write_text(json.dumps(out, indent=2) + "\n")
        tmp.replace(args.out)

    for script in scripts:
        command = [sys.executable, str(script.relative_to(HERE.parent)), "--json"]
        print(f"running {' '.join(command[1:])} ...", flush=True)
        start = time.perf_counter()
        proc = subprocess.run(command, capture_output=True, text=True, cwd=HERE.parent)
        seconds = time.perf_counter() - start
        measured = datetime.now(UTC).isoformat(timespec="seconds")
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            failed.append(script.stem)
            results[script.stem] = {
                "command": " ".join(command[1:]),
                "error": proc.stderr[-2000:],
                "seconds": seconds,
                "measured": measured,
            }
            continue
        figures = last_json_object(proc.stdout)
        if figures is None:
            failed.append(script.stem)
            results[script.stem] = {
                "command": " ".join(command[1:]),
                "seconds": round(seconds, 1),
                "measured": measured,
                "error": "no JSON object in its output: " + proc.stdout[-500:],
            }
        else:
            results[script.stem] = {
                "command": " ".join(command[1:]),
                "seconds": round(seconds, 1),
                "measured": measured,
                "figures": figures,
            }
        write()
    write()
    print(f"wrote {args.out} ({len(scripts) - len(failed)} of {len(scripts)} benchmarks run ok)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
