"""Regenerate tests/golden/fk_golden.json: a few smpl24 poses with their FK joint positions.

The positions here come from a deliberately naive implementation (one scipy Rotation
per joint, composed along the chain joint by joint) that shares no code with
datagen.kinematics, so the golden file checks the vectorised FK independently.
Run: .venv/bin/python tests/golden/make_fk_golden.py
"""

import json
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from datagen.skeleton import JOINT_NAMES, PARENTS, canonical_rest_offsets


def naive_fk(local_quat_wxyz: np.ndarray, offsets: np.ndarray, root: np.ndarray) -> np.ndarray:
    """(J, 4), (J, 3), (3,) -> (J, 3) world joint positions for one frame."""
    rotations: list[Rotation] = []
    positions: list[np.ndarray] = []
    for j, parent in enumerate(PARENTS):
        w, x, y, z = local_quat_wxyz[j]
        local = Rotation.from_quat([x, y, z, w])
        if parent < 0:
            rotations.append(local)
            positions.append(np.asarray(root, dtype=float))
        else:
            rotations.append(rotations[parent] * local)
            positions.append(positions[parent] + rotations[parent].apply(offsets[j]))
    return np.stack(positions)


def pose(**axis_angles) -> np.ndarray:
    q = np.tile([1.0, 0.0, 0.0, 0.0], (len(JOINT_NAMES), 1))
    for name, rotvec in axis_angles.items():
        x, y, z, w = Rotation.from_rotvec(rotvec).as_quat()
        q[JOINT_NAMES.index(name)] = [w, x, y, z]
    return q


def main() -> None:
    offsets = canonical_rest_offsets()
    rng = np.random.default_rng(20261213)
    poses = {
        "rest": (pose(), [0.0, 0.0, 0.95]),
        "turned_90_left_and_moved": (pose(pelvis=[0, 0, np.pi / 2]), [1.0, -2.0, 0.95]),
        "left_elbow_bent_90_forward": (pose(left_elbow=[0, 0, -np.pi / 2]), [0.0, 0.0, 0.95]),
        "arms_down_knee_bent": (
            pose(left_shoulder=[0, 1.3, 0], right_shoulder=[0, -1.3, 0], left_knee=[1.0, 0, 0], left_hip=[-0.8, 0, 0]),
            [0.2, 0.1, 0.9],
        ),
        "lying_on_back": (pose(pelvis=[np.pi / 2, 0, 0]), [0.0, 0.0, 0.15]),
        "random_a": (Rotation.random(24, random_state=1).as_quat()[:, [3, 0, 1, 2]], rng.normal(0, 1, 3).tolist()),
        "random_b": (Rotation.random(24, random_state=2).as_quat()[:, [3, 0, 1, 2]], rng.normal(0, 1, 3).tolist()),
    }
    out = {
        "description": "smpl24 poses (local quat_wxyz, root translation) and FK joint positions, metres, Z up",
        "joint_names": list(JOINT_NAMES),
        "offsets": offsets.tolist(),
        "poses": {
            name: {
                "local_quat_wxyz": np.asarray(q).tolist(),
                "root_translation": list(root),
                "positions": naive_fk(np.asarray(q), offsets, np.asarray(root)).tolist(),
            }
            for name, (q, root) in poses.items()
        },
    }
    path = Path(__file__).with_name("fk_golden.json")
    path.write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
