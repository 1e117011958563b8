"""The ``datagen`` command: the data factory's stages, one subcommand group each, in the
order data flows (each stage's parsers live in its own ``cli`` module), plus ``datagen
skeleton`` for the core skeleton."""

from __future__ import annotations

import argparse
import json
import sys

from datagen import __version__
from datagen.estimate import cli as estimate_cli
from datagen.farm import cli as farm_cli
from datagen.kinematics import rest_positions
from datagen.motion import cli as motion_cli
from datagen.motion.library import LibraryError
from datagen.render import cli as render_cli
from datagen.shards import cli as shards_cli
from datagen.shards.schema import ShardError
from datagen.simulate import cli as simulate_cli
from datagen.skeleton import SMPL24, canonical_pelvis_height, canonical_rest_offsets


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="datagen",
        description=(
            "mocap-refinery data factory: motion library -> body, camera and HDRI -> Blender "
            "renders -> MediaPipe estimate -> paired HDF5 shards."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    # the order `datagen --help` lists them: the data flow, then the skeleton
    motion_cli.add_parser(sub)
    render_cli.add_parsers(sub)
    farm_cli.add_parser(sub)
    estimate_cli.add_parser(sub)
    simulate_cli.add_parsers(sub)
    shards_cli.add_parser(sub)
    add_skeleton_parser(sub)
    return parser


def add_skeleton_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "skeleton",
        help="print the smpl24 joints, parents, mirror table and canonical rest offsets",
        description="The smpl24 skeleton (Z up, metres, T-pose facing -Y, body's left on +X).",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run_skeleton)


def run_skeleton(args: argparse.Namespace) -> int:
    offsets = canonical_rest_offsets()
    positions = rest_positions(offsets)
    positions[:, 2] += canonical_pelvis_height()
    names = SMPL24.joint_names
    if args.json:
        print(
            json.dumps(
                {
                    "name": SMPL24.name,
                    "joint_names": list(names),
                    "parents": list(SMPL24.parents),
                    "mirror_indices": list(SMPL24.mirror_indices),
                    "canonical_rest_offsets_m": offsets.round(6).tolist(),
                    "canonical_rest_positions_m": positions.round(6).tolist(),
                },
                indent=2,
            )
        )
        return 0
    print(f"{SMPL24.name}: {SMPL24.num_joints} joints, Z up, metres, T-pose facing -Y, left on +X")
    print(f"{'#':>2}  {'joint':<15} {'parent':<15} {'mirror':<15} {'offset x,y,z (m)':>24}  {'rest z':>6}")
    for j, name in enumerate(names):
        parent = names[SMPL24.parents[j]] if SMPL24.parents[j] >= 0 else "-"
        ox, oy, oz = offsets[j]
        print(
            f"{j:>2}  {name:<15} {parent:<15} {names[SMPL24.mirror_indices[j]]:<15} "
            f"{ox:>7.3f} {oy:>7.3f} {oz:>7.3f}   {positions[j, 2]:>6.3f}"
        )
    return 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and the like (an OSError: caught first)
        sys.stderr.close()
        return 0
    except (ShardError, LibraryError, ValueError, OSError, RuntimeError) as exc:  # OSError: e.g. a full disk
        print(f"datagen: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
