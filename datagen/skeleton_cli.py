"""``datagen skeleton``: print the smpl24 joint table (names, parents, mirrors, rest offsets)."""

from __future__ import annotations

import argparse
import json

from datagen.kinematics import rest_positions
from datagen.skeleton import SMPL24, canonical_pelvis_height, canonical_rest_offsets


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "skeleton",
        help="print the smpl24 joints, parents, mirror table and canonical rest offsets",
        description="The smpl24 skeleton (Z up, metres, T-pose facing -Y, body's left on +X).",
    )
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    offsets = canonical_rest_offsets()
    positions = rest_positions(offsets)
    positions[:, 2] += canonical_pelvis_height()
    names = SMPL24.joint_names
    if args.json:
        print(json.dumps({
            "name": SMPL24.name,
            "joint_names": list(names),
            "parents": list(SMPL24.parents),
            "mirror_indices": list(SMPL24.mirror_indices),
            "canonical_rest_offsets_m": offsets.round(6).tolist(),
            "canonical_rest_positions_m": positions.round(6).tolist(),
        }, indent=2))
        return 0
    print(f"{SMPL24.name}: {SMPL24.num_joints} joints, Z up, metres, T-pose facing -Y, left on +X")
    print(f"{'#':>2}  {'joint':<15} {'parent':<15} {'mirror':<15} {'offset x,y,z (m)':>24}  {'rest z':>6}")
    for j, name in enumerate(names):
        parent = names[SMPL24.parents[j]] if SMPL24.parents[j] >= 0 else "-"
        ox, oy, oz = offsets[j]
        print(f"{j:>2}  {name:<15} {parent:<15} {names[SMPL24.mirror_indices[j]]:<15} "
              f"{ox:>7.3f} {oy:>7.3f} {oz:>7.3f}   {positions[j, 2]:>6.3f}")
    return 0
