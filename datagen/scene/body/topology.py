"""Checks of a closed triangle mesh: watertightness, orientation, components, inside tests.

These are what the tests (and later the Blender import check) assert about a body mesh.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components


def edge_use_counts(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges (E, 2) (sorted pairs) and how many faces use each (E,)."""
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    edges, counts = np.unique(e, axis=0, return_counts=True)
    return edges, counts


def is_watertight(faces: np.ndarray) -> bool:
    """True when every edge is shared by exactly two faces."""
    _, counts = edge_use_counts(faces)
    return bool(np.all(counts == 2))


def is_consistently_oriented(faces: np.ndarray) -> bool:
    """True when every directed edge occurs once: neighbouring faces wind the same way."""
    directed = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    _, counts = np.unique(directed, axis=0, return_counts=True)
    return bool(np.all(counts == 1))


def signed_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume, m^3; positive when faces wind counter-clockwise seen from outside."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def surface_area(verts: np.ndarray, faces: np.ndarray) -> float:
    """Total area, m^2."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def num_components(faces: np.ndarray, num_vertices: int) -> int:
    """Number of edge-connected pieces."""
    i = faces[:, [0, 1, 2]].reshape(-1)
    j = faces[:, [1, 2, 0]].reshape(-1)
    adj = sparse.csr_matrix((np.ones(len(i)), (i, j)), shape=(num_vertices, num_vertices))
    return int(connected_components(adj, directed=False)[0])


def winding_numbers(verts: np.ndarray, faces: np.ndarray, points: np.ndarray, chunk: int = 8) -> np.ndarray:
    """(P,) generalised winding number of each point (P, 3): ~1 inside a closed outward mesh, ~0 outside.

    The sum of the solid angles of all faces seen from the point (Van Oosterom &
    Strackee), so it does not depend on any ray direction.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty(len(points))
    tri = verts[faces]  # (F, 3, 3)
    for s in range(0, len(points), chunk):
        p = points[s : s + chunk]
        r = tri[None] - p[:, None, None, :]  # (P, F, 3, 3)
        a, b, c = r[..., 0, :], r[..., 1, :], r[..., 2, :]
        la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
        num = np.einsum("pfi,pfi->pf", a, np.cross(b, c))
        den = (
            la * lb * lc
            + np.einsum("pfi,pfi->pf", a, b) * lc
            + np.einsum("pfi,pfi->pf", b, c) * la
            + np.einsum("pfi,pfi->pf", c, a) * lb
        )
        out[s : s + chunk] = 2.0 * np.arctan2(num, den).sum(axis=1) / (4.0 * np.pi)
    return out


def face_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) unit face normals from the winding (right-hand rule)."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    n = np.cross(b - a, c - a)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
