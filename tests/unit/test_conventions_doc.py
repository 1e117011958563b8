"""docs/conventions.md is written from the code: its skeleton table and 6D mirror mask are checked here."""

import re

import numpy as np

from datagen.kinematics import rest_positions
from datagen.mirror import mirror_local_quat_wxyz
from datagen.rotations import matrix_to_rot6d, quat_wxyz_to_matrix
from datagen.skeleton import JOINT_NAMES, MIRROR_INDICES, PARENTS, canonical_pelvis_height, canonical_rest_offsets
from tests.fixtures import REPO_ROOT, random_quat_wxyz

DOC = (REPO_ROOT / "docs" / "conventions.md").read_text()
ROW = re.compile(r"^\| (\d+) \| (\w+) \| (-?\d+) [^|]*\| (\d+) \| \((-?[\d.]+), (-?[\d.]+), (-?[\d.]+)\) \|$", re.M)


def test_the_smpl24_table_is_the_skeleton():
    rows = ROW.findall(DOC)
    assert [int(r[0]) for r in rows] == list(range(len(JOINT_NAMES)))
    assert tuple(r[1] for r in rows) == JOINT_NAMES
    assert tuple(int(r[2]) for r in rows) == PARENTS
    assert tuple(int(r[3]) for r in rows) == MIRROR_INDICES
    documented = np.array([[float(v) for v in r[4:]] for r in rows])
    positions = rest_positions(canonical_rest_offsets())
    positions[:, 2] += canonical_pelvis_height()
    np.testing.assert_allclose(documented, positions, atol=5e-4)  # the table rounds to millimetres
    listed = re.search(r"Parents as one list: `\[([-\d, ]+)\]`", DOC)
    assert listed is not None and tuple(int(p) for p in listed.group(1).split(",")) == PARENTS


def test_the_documented_6d_mirror_mask_is_the_mirror(rng):
    mask = re.search(r"the sign mask `\[([-\d, ]+)\]`", DOC)
    assert mask is not None
    signs = np.array([float(s) for s in mask.group(1).split(",")])
    q = random_quat_wxyz(rng, (5, 24))
    as_6d = lambda quats: matrix_to_rot6d(quat_wxyz_to_matrix(quats))  # noqa: E731
    # the mask on 6D is the mirror of the rotations themselves (reflection through YZ, sides swapped)
    np.testing.assert_allclose(as_6d(q)[:, list(MIRROR_INDICES)] * signs, as_6d(mirror_local_quat_wxyz(q)), atol=1e-12)
