"""Bad-input survey: damaged copies of a valid file fed to every entry point that reads user files.

    .venv/bin/python benchmarks/bad_inputs.py [--json] [--count 500] [--seed 0] [--only NAME ...]

For each entry point a valid file is made, then ``--count`` damaged copies of it, the damage
real files arrive with: cut short, bytes flipped, a span deleted, duplicated or overwritten
with noise, emptied, and (text formats) a number replaced by nan/inf/huge/negative/words.
Each copy goes through the function the command calls, and the outcome is one of:

- ``clear``: the project's own error (what the command prints as one line), naming the file;
- ``loaded``: it read a valid result (an edit that kept the file valid, or damage in slack);
- ``garbage``: it read a result that differs from the original where the format promises
  integrity (shards and checkpoints): damage that passed silently;
- ``unclear``: any other exception (a traceback from inside a library) or an error that does
  not name the file.

The run fails (exit 1) when any copy is ``unclear`` or ``garbage``; the first few of each are
printed so they can be reproduced (entry point, damage, seed).
"""

from __future__ import annotations

import argparse
import json
import logging
import pickle
import re
import sys
import tempfile
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

TEXT_NUMBER_REPLACEMENTS = ("nan", "inf", "-inf", "1e308", "-1", "0", "99999999999999999999", "", "abc", "1.5.2")


@dataclass
class EntryPoint:
    name: str
    command: str  # the command a user runs that reads this file
    make: Callable[[Path], Path]  # writes the valid file into a folder, returns its path
    read: Callable[[Path], object]  # what the command calls on the file
    errors: tuple[type[BaseException], ...]  # the project's own errors for it
    text: bool = False
    same: Callable[[object, object], bool] | None = None  # for formats that promise integrity


# -- valid files --------------------------------------------------------------------------


def _clip(frames: int = 24):
    from datagen.motion.procedural import generate_library

    clip = generate_library(1, seed=5)[0]
    return clip.rotations_quat_wxyz[:frames], clip.root_translation[:frames], clip.offsets


def make_job(folder: Path) -> Path:
    from datagen.farm.job import job_for_preset, job_toml

    path = folder / "job.toml"
    path.write_text(job_toml(job_for_preset("tiny", str(folder / "out"))))
    return path


def make_bvh(folder: Path) -> Path:
    from datagen.motion.bvh_export import write_smpl24_bvh

    q, root, offsets = _clip()
    return write_smpl24_bvh(folder / "walk.bvh", q, root, offsets, 30.0)


def make_amass_npz(folder: Path) -> Path:
    rng = np.random.default_rng(0)
    path = folder / "estimate.npz"
    np.savez(
        path, poses=rng.normal(0, 0.2, (24, 72)), trans=rng.normal(0, 0.1, (24, 3)) + [0, 0, 0.9], mocap_framerate=30.0
    )
    return path


def make_hmr2_pkl(folder: Path) -> Path:
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(1)
    mats = Rotation.from_rotvec(rng.normal(0, 0.2, (24 * 24, 3))).as_matrix().reshape(24, 24, 3, 3)
    path = folder / "estimate.pkl"
    path.write_bytes(
        pickle.dumps(
            {
                "global_orient": mats[:, :1],
                "body_pose": mats[:, 1:],
                "pred_cam_t": rng.normal(0, 0.1, (24, 3)) + [0, 0, 5],
            }
        )
    )
    return path


def make_shard(folder: Path) -> Path:
    from datagen.shards.example import example_clip
    from datagen.shards.writer import ShardWriter

    path = folder / "pairs.h5"
    with ShardWriter(path, fps=30.0) as writer:
        writer.add_clip(example_clip(0, num_frames=24, seed=2))
    return path


def make_config(folder: Path) -> Path:
    path = folder / "config.toml"
    path.write_text((ROOT / "configs" / "cpu-tiny.toml").read_text())
    return path


def make_checkpoint(folder: Path) -> Path:
    import torch

    from datagen.skeleton import PARENTS
    from trainer.checkpoint import save_checkpoint
    from trainer.config import PRESETS
    from trainer.model import RefinerNetwork

    torch.manual_seed(0)
    config = PRESETS["tiny"]
    network = RefinerNetwork(config.model)
    return save_checkpoint(
        folder / "run",
        0,
        {
            "model": network.state_dict(),
            "config": config.to_dict(),
            "step": 0,
            "fps": 30.0,
            "split": {"train": [], "val": [], "test": []},
            "skeleton": {"name": "smpl24", "parents": list(PARENTS)},
        },
    )


def make_noise_model(folder: Path) -> Path:
    from datagen.simulate.pairs import DEFAULT_NOISE_MODEL

    path = folder / "noise.json"
    path.write_text(DEFAULT_NOISE_MODEL.read_text())
    return path


def _library(folder: Path):
    from datagen.motion.library import MotionLibrary
    from datagen.motion.procedural import generate_library

    library = MotionLibrary(folder / "lib", create=True)
    for clip in generate_library(2, seed=4):
        library.add(clip, f"survey:{clip.clip_id}", {})
    return library


def make_library_clip(folder: Path) -> Path:
    library = _library(folder)
    return library.clip_path(sorted(e.clip_id for e in library.entries())[0])


def make_library_index(folder: Path) -> Path:
    return _library(folder).index_path


def make_exr_frame(folder: Path) -> Path:
    import OpenImageIO as oiio

    rng = np.random.default_rng(3)
    path = folder / "frame_0000.exr"
    spec = oiio.ImageSpec(32, 32, 4, "half")
    spec.channelnames = ("ViewLayer.Combined.R", "ViewLayer.Combined.G", "ViewLayer.Combined.B", "ViewLayer.Combined.A")
    spec.attribute("compression", "zip")
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), spec)
    out.write_image(rng.uniform(0, 1, (32, 32, 4)).astype(np.float32))
    out.close()
    return path


def make_hdri(folder: Path) -> Path:
    from datagen.scene.hdri import build_bank
    from datagen.scene.hdri.bank import load_bank

    build_bank(folder / "bank", count=1, width=32)
    return Path(load_bank(folder / "bank")[0].path)


# -- what the commands call ----------------------------------------------------------------


def read_job(path: Path):
    from datagen.farm.job import load_job

    return load_job(path)


def read_bvh_import(path: Path):
    from datagen.motion.importer import import_bvh

    return import_bvh(path, None)[0]


def read_refine_input(path: Path):
    from trainer.refine.motion_input import load_input

    return load_input(path)


def read_shard(path: Path):
    from datagen.shards.reader import read_shard as read

    header, clips = read(path)
    return {
        c.clip_id: (
            c.clean.rotations_quat_wxyz,
            c.clean.root_translation,
            c.noisy.rotations_quat_wxyz,
            c.noisy.root_translation,
            c.noisy_confidence,
            c.rest_offsets,
        )
        for c in clips
    }


def same_shard(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(all(np.array_equal(x, y) for x, y in zip(a[k], b[k])) for k in a)


def read_config(path: Path):
    from trainer.config import load_config

    return load_config("tiny", path)


def read_checkpoint(path: Path):
    from trainer.refine.refiner import Refiner

    refiner = Refiner.load(path)
    return {k: v.detach().numpy().copy() for k, v in refiner.network.state_dict().items()}


def same_weights(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def read_noise_model(path: Path):
    from datagen.simulate.noise_model import NoiseModel, sample_noisy

    model = NoiseModel.load(path)
    q, root, _ = _clip(12)
    return sample_noisy(model, q, root, np.random.default_rng(0))


def read_library_clip(path: Path):
    from datagen.motion.library import MotionLibrary

    return MotionLibrary(path.parent.parent).load(path.stem)


def read_library_index(path: Path):
    from datagen.motion.library import MotionLibrary

    library = MotionLibrary(path.parent)
    return [library.load(e.clip_id) for e in library.entries()]


def read_exr_frame(path: Path):
    from datagen.render.rendered_task import read_pass

    return read_pass(path, "Combined")


def read_hdri_file(path: Path):
    from datagen.scene.hdri.image_files import read_hdri

    return read_hdri(path)


def entry_points() -> list[EntryPoint]:
    from datagen.farm.job import JobError
    from datagen.motion.bvh import BvhError
    from datagen.motion.library import LibraryError
    from datagen.motion.retarget import RetargetError
    from datagen.scene.hdri.image_files import HdriReadError
    from datagen.shards.schema import ShardError
    from trainer.config import ConfigError
    from trainer.refine.motion_input import InputError
    from trainer.refine.refiner import CheckpointError

    return [
        EntryPoint("job file", "datagen render check|run JOB.toml", make_job, read_job, (JobError,), text=True),
        EntryPoint(
            "BVH import",
            "datagen motions import FILE.bvh",
            make_bvh,
            read_bvh_import,
            (BvhError, RetargetError),
            text=True,
        ),
        EntryPoint(
            "motion library index",
            "datagen render run (library = LIB)",
            make_library_index,
            read_library_index,
            (LibraryError,),
            text=True,
        ),
        EntryPoint(
            "motion library clip",
            "datagen render run (library = LIB)",
            make_library_clip,
            read_library_clip,
            (LibraryError,),
        ),
        EntryPoint("HDRI map", "datagen render run (hdri_bank = BANK)", make_hdri, read_hdri_file, (HdriReadError,)),
        EntryPoint("rendered EXR frame", "datagen estimate", make_exr_frame, read_exr_frame, (OSError,)),
        EntryPoint(
            "noise model",
            "datagen simulate --noise FILE.json",
            make_noise_model,
            read_noise_model,
            (ValueError,),
            text=True,
        ),
        EntryPoint(
            "shard",
            "trainer fit --shards / trainer eval / datagen shards check",
            make_shard,
            read_shard,
            (ShardError,),
            same=same_shard,
        ),
        EntryPoint(
            "trainer config", "trainer fit --config FILE.toml", make_config, read_config, (ConfigError,), text=True
        ),
        EntryPoint(
            "checkpoint",
            "trainer refine|eval CHECKPOINT",
            make_checkpoint,
            read_checkpoint,
            (CheckpointError, ValueError, OSError),
            same=same_weights,
        ),
        EntryPoint(
            "estimator npz (AMASS)", "trainer refine FILE.npz", make_amass_npz, read_refine_input, (InputError,)
        ),
        EntryPoint(
            "estimator pkl (4D-Humans)", "trainer refine FILE.pkl", make_hmr2_pkl, read_refine_input, (InputError,)
        ),
        EntryPoint(
            "estimator BVH", "trainer refine FILE.bvh", make_bvh, read_refine_input, (InputError, BvhError), text=True
        ),
    ]


# -- damage ----------------------------------------------------------------------------------


def damage(data: bytes, rng: np.random.Generator, text: bool) -> tuple[str, bytes]:
    """One damaged copy of ``data`` and what was done to it."""
    kinds = ["truncate", "flip", "delete", "duplicate", "noise", "empty"] + (["number"] * 3 if text else [])
    kind = kinds[int(rng.integers(len(kinds)))]
    n = len(data)
    a = int(rng.integers(0, n))
    b = min(n, a + int(rng.integers(1, 256)))
    if kind == "truncate":
        return f"truncate at {a}", data[:a]
    if kind == "flip":
        out = bytearray(data)
        where = rng.integers(0, n, int(rng.integers(1, 9)))
        for i in where:
            out[i] ^= int(rng.integers(1, 256))
        return f"flip {len(where)} bytes from {int(where.min())}", bytes(out)
    if kind == "delete":
        return f"delete {a}:{b}", data[:a] + data[b:]
    if kind == "duplicate":
        return f"duplicate {a}:{b}", data[:b] + data[a:b] + data[b:]
    if kind == "noise":
        return f"noise over {a}:{b}", data[:a] + rng.integers(0, 256, b - a, dtype=np.uint8).tobytes() + data[b:]
    if kind == "empty":
        return "empty", b""
    text_data = data.decode("utf-8", errors="replace")
    numbers = list(re.finditer(r"-?\d+(\.\d+)?(e-?\d+)?", text_data))
    if not numbers:
        return "truncate at 0", b""
    m = numbers[int(rng.integers(len(numbers)))]
    value = TEXT_NUMBER_REPLACEMENTS[int(rng.integers(len(TEXT_NUMBER_REPLACEMENTS)))]
    return f"number at {m.start()} -> {value!r}", (text_data[: m.start()] + value + text_data[m.end() :]).encode()


def survey(entry: EntryPoint, count: int, seed: int, work: Path) -> dict:
    folder = work / entry.name.replace(" ", "_").replace("(", "").replace(")", "")
    folder.mkdir(parents=True)
    path = entry.make(folder)
    original = path.read_bytes()
    reference = entry.read(path)
    rng = np.random.default_rng([seed, sum(map(ord, entry.name))])
    counts = {"tried": 0, "clear": 0, "loaded": 0, "garbage": 0, "unclear": 0}
    examples: dict[str, list[str]] = {"unclear": [], "garbage": []}
    for i in range(count):
        what, data = damage(original, rng, entry.text)
        path.write_bytes(data)
        counts["tried"] += 1
        try:
            result = entry.read(path)
        except entry.errors as exc:
            named = path.name in str(exc)
            outcome = "clear" if named else "unclear"
            detail = f"{type(exc).__name__}: {exc}"
        except Exception as exc:  # noqa: BLE001 - what the survey is looking for
            outcome, detail = "unclear", f"{type(exc).__name__}: {exc}"
        else:
            outcome = "loaded" if entry.same is None or entry.same(result, reference) else "garbage"
            detail = "read without an error, with different contents"
        counts[outcome] += 1
        if outcome in examples and len(examples[outcome]) < 3:
            examples[outcome].append(f"#{i} {what}: {detail[:300]}")
    path.write_bytes(original)
    return {"command": entry.command, **counts, "examples": {k: v for k, v in examples.items() if v}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", action="store_true", help="print the figures as JSON")
    parser.add_argument("--count", type=int, default=500, help="damaged copies per entry point (default 500)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the damage (default 0)")
    parser.add_argument("--only", nargs="*", default=None, metavar="NAME", help="only these entry points")
    args = parser.parse_args(argv)
    if args.count < 1:
        parser.error(f"--count {args.count}: expected at least 1")
    entries = entry_points()
    if args.only:
        unknown = set(args.only) - {e.name for e in entries}
        if unknown:
            parser.error(f"unknown entry points {sorted(unknown)}; available: {[e.name for e in entries]}")
        entries = [e for e in entries if e.name in args.only]
    logging.disable(logging.WARNING)  # the libraries' own complaints about damaged files
    warnings.simplefilter("ignore")
    results = {}
    with tempfile.TemporaryDirectory(prefix="bad-inputs-") as work:
        for entry in entries:
            results[entry.name] = survey(entry, args.count, args.seed, Path(work))
            if not args.json:
                r = results[entry.name]
                print(
                    f"{entry.name:28s} tried {r['tried']:4d}  clear {r['clear']:4d}  loaded {r['loaded']:4d}  "
                    f"garbage {r['garbage']:3d}  unclear {r['unclear']:3d}",
                    flush=True,
                )
    total = {k: sum(r[k] for r in results.values()) for k in ("tried", "clear", "loaded", "garbage", "unclear")}
    if args.json:
        print(
            json.dumps(
                {"count_per_entry_point": args.count, "seed": args.seed, "entry_points": results, "total": total},
                indent=2,
            )
        )
    else:
        print(
            f"{'all':28s} tried {total['tried']:4d}  clear {total['clear']:4d}  loaded {total['loaded']:4d}  "
            f"garbage {total['garbage']:3d}  unclear {total['unclear']:3d}"
        )
        for name, r in results.items():
            for kind, lines in r["examples"].items():
                for line in lines:
                    print(f"  {kind} {name} {line}")
    return 1 if total["unclear"] or total["garbage"] else 0


if __name__ == "__main__":
    sys.exit(main())
