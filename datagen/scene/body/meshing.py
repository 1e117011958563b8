"""From a mirror-symmetric signed distance field to a clean, symmetric triangle mesh.

Marching cubes runs on a full grid whose x axis is symmetric about 0, built by
mirroring the x >= 0 half, so every vertex has an exact mirror partner. The grid's
z samples straddle the floor (no sample at z = 0), so a field cut flat at the floor
gives soles exactly at z = 0. Then: keep the largest connected piece, orient faces
outward, Taubin-smooth lightly (soles held on the floor), re-symmetrise, and compute
area-weighted vertex normals.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from datagen.scene.body.sdf import Grid, Solid, evaluate_half_grid, evaluate_points
from datagen.scene.body.topology import signed_volume

MIRROR_X = np.array([-1.0, 1.0, 1.0])


@dataclass(frozen=True, eq=False)
class SurfaceMesh:
    """A triangle mesh with its mirror map.

    Attributes:
        vertices: (V, 3) float64 metres.
        faces: (F, 3) int64, counter-clockwise seen from outside.
        normals: (V, 3) float64 unit outward normals.
        mirror: (V,) int64; ``vertices[mirror] == vertices * (-1, 1, 1)``.
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    mirror: np.ndarray


def half_grid_for(solids: list[Solid], voxel_size: float, floor_z: float = 0.0, pad_voxels: int = 3) -> Grid:
    """A grid covering every solid for x >= 0, x starting at 0 and z samples straddling ``floor_z``."""
    lo = np.min([s.bounds()[0] for s in solids if s.op == "union"], axis=0)
    hi = np.max([s.bounds()[1] for s in solids if s.op == "union"], axis=0)
    h = float(voxel_size)
    pad = pad_voxels * h
    x_max = max(abs(lo[0]), abs(hi[0])) + pad
    z0 = floor_z - (pad_voxels - 0.5) * h  # samples at floor + (k - pad + 0.5) h: never on the floor
    y0 = lo[1] - pad
    shape = (
        int(np.ceil(x_max / h)) + 1,
        int(np.ceil((hi[1] + pad - y0) / h)) + 1,
        int(np.ceil((hi[2] + pad - z0) / h)) + 1,
    )
    return Grid(origin=np.array([0.0, y0, z0]), spacing=h, shape=shape)


def mesh_from_solids(
    solids: list[Solid], voxel_size: float, smoothing_iterations: int = 3, floor_z: float = 0.0
) -> SurfaceMesh:
    """Mesh the zero level set of the solids' field (cut flat at ``floor_z``).

    Args:
        solids: the body's solids (:func:`datagen.scene.body.anatomy.body_solids`).
        voxel_size: grid spacing, metres.
        smoothing_iterations: Taubin passes after meshing (0: raw marching cubes).
        floor_z: height of the flat soles, metres.
    """
    from skimage.measure import marching_cubes  # scikit-image is in the datagen extra, not the core install

    grid = half_grid_for(solids, voxel_size, floor_z)
    h = grid.spacing
    half = evaluate_half_grid(solids, grid, floor_z=floor_z, far=3.0 * h)
    full = np.concatenate([half[:0:-1], half], axis=0)  # x from -(nx-1) h to (nx-1) h
    # Push samples off the surface: a sample (nearly) on it puts several vertices on one
    # grid point (duplicates, slivers, an ambiguous mirror map).
    eps = 0.02 * h
    full = np.where(np.abs(full) < eps, np.where(full < 0, -eps, eps), full)
    verts, faces, _, _ = marching_cubes(full.astype(np.float32), level=0.0)  # index units
    verts = verts.astype(np.float64) - np.array([grid.shape[0] - 1, 0.0, 0.0])
    faces = mirror_half_faces(verts, faces.astype(np.int64))
    verts = verts * h + np.array([0.0, grid.origin[1], grid.origin[2]])
    verts, faces = largest_component(verts, faces)
    if signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1].copy()
    mirror = mirror_map(verts, tolerance=1e-3 * h)
    verts = symmetrize(verts, mirror)
    on_floor = np.abs(verts[:, 2] - floor_z) < 1e-6 * h
    verts = taubin_smooth(verts, faces, smoothing_iterations, pinned_z=on_floor)
    verts = symmetrize(verts, mirror)
    return SurfaceMesh(vertices=verts, faces=faces, normals=vertex_normals(verts, faces), mirror=mirror)


def mirror_half_faces(grid_verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Faces of the x >= 0 half plus their mirror images: a topologically symmetric mesh.

    Marching cubes triangulates a mirrored cube configuration with its own diagonals,
    so the raw faces are not mirror images of each other even though the vertices
    are. Every face comes from one cube and every cube lies on one side of x = 0 (the
    grid has a sample column on it), so the faces of the +x cubes and their mirrors
    tile the surface, meeting along the mid-plane in the edges both sides share.

    Args:
        grid_verts: (V, 3) vertices in grid units with x measured from the mid-plane.
        faces: (F, 3) marching-cubes faces.
    """
    x = grid_verts[:, 0]
    side = np.where(np.abs(x) < 1e-4, 0, np.sign(x)).astype(np.int64)
    fs = side[faces]
    if np.any((fs.max(axis=1) > 0) & (fs.min(axis=1) < 0)) or np.any(np.all(fs == 0, axis=1)):
        raise RuntimeError("a marching-cubes face straddles or lies in the mirror plane")
    keep = faces[fs.max(axis=1) > 0]
    mirror = mirror_map(grid_verts, tolerance=1e-3)
    return np.concatenate([keep, mirror[keep][:, ::-1]])


def largest_component(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop every piece but the largest (stray specks of a thin feature), reindexing the faces."""
    adj = vertex_adjacency(faces, len(verts))
    n, label = connected_components(adj, directed=False)
    if n == 1:
        return verts, faces
    keep = label == np.argmax(np.bincount(label))
    new_index = np.cumsum(keep) - 1
    faces = faces[keep[faces[:, 0]]]
    return verts[keep], new_index[faces]


def vertex_adjacency(faces: np.ndarray, num_vertices: int) -> sparse.csr_matrix:
    """(V, V) symmetric 0/1 adjacency of the mesh's edges."""
    i = faces[:, [0, 1, 2, 1, 2, 0]].reshape(-1)
    j = faces[:, [1, 2, 0, 0, 1, 2]].reshape(-1)
    adj = sparse.csr_matrix((np.ones(len(i)), (i, j)), shape=(num_vertices, num_vertices))
    adj.data[:] = 1.0
    return adj


def mirror_map(verts: np.ndarray, tolerance: float) -> np.ndarray:
    """(V,) index of each vertex's x-mirror partner; raises if the vertex set is not symmetric."""
    dist, idx = cKDTree(verts).query(verts * MIRROR_X)
    if dist.max() > tolerance:
        raise RuntimeError(f"mesh is not mirror-symmetric: a vertex is {dist.max():.2e} m from its mirror image")
    if not np.array_equal(idx[idx], np.arange(len(verts))):
        raise RuntimeError("mirror map is not an involution")
    return idx.astype(np.int64)


def symmetrize(verts: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """Average each vertex with its partner's mirror image: exact symmetry, x = 0 on the mid-plane."""
    out = 0.5 * (verts + verts[mirror] * MIRROR_X)
    out[mirror == np.arange(len(verts)), 0] = 0.0
    return out


def taubin_smooth(
    verts: np.ndarray,
    faces: np.ndarray,
    iterations: int,
    lam: float = 0.5,
    mu: float = -0.53,
    pinned_z: np.ndarray | None = None,
) -> np.ndarray:
    """Taubin lambda/mu smoothing with the umbrella operator: removes marching-cubes
    terracing without shrinking the body. ``pinned_z`` (V,) bool keeps those z fixed."""
    if iterations <= 0:
        return verts
    adj = vertex_adjacency(faces, len(verts))
    deg = np.asarray(adj.sum(axis=1)).ravel()
    mean_op = sparse.diags(1.0 / deg) @ adj
    v = verts.copy()
    z_fixed = verts[:, 2].copy()
    for _ in range(iterations):
        for step in (lam, mu):
            v = v + step * (mean_op @ v - v)
            if pinned_z is not None:
                v[pinned_z, 2] = z_fixed[pinned_z]
    return v


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(V, 3) unit vertex normals: the area-weighted sum of the adjacent faces' normals."""
    a, b, c = verts[faces[:, 0]], verts[faces[:, 1]], verts[faces[:, 2]]
    face_n = np.cross(b - a, c - a)  # length = 2 * area, so the sum is area-weighted
    n = np.zeros_like(verts)
    for k in range(3):
        np.add.at(n, faces[:, k], face_n)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    return n / np.maximum(norm, 1e-300)


def face_mirror_map(faces: np.ndarray, mirror: np.ndarray) -> np.ndarray:
    """(F,) index of each face's mirror image in a topologically symmetric mesh."""
    n = int(faces.max()) + 1

    def key(f: np.ndarray) -> np.ndarray:
        s = np.sort(f, axis=1)
        return (s[:, 0] * n + s[:, 1]) * n + s[:, 2]

    k = key(faces)
    order = np.argsort(k)
    mk = key(mirror[faces])
    pos = np.searchsorted(k[order], mk)
    pos = np.minimum(pos, len(order) - 1)
    if not np.array_equal(k[order][pos], mk):
        raise RuntimeError("the mesh's faces are not mirror images of each other")
    return order[pos]


def refine_faces(
    verts: np.ndarray, faces: np.ndarray, marked: np.ndarray, mirror: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Red-green refinement: marked faces split 1 -> 4 at their edge midpoints; a face
    with one split edge is bisected, one with two or more is split fully (repeated to
    a fixed point), so the result is conforming and stays watertight.

    Args:
        verts: (V, 3); faces: (F, 3); marked: (F,) bool; mirror: (V,) vertex mirror map
            (a mirror-symmetric marking gives a mirror-symmetric result).

    Returns:
        vertices (V', 3) with the edge midpoints appended, faces (F', 3) with the winding
        kept, the extended mirror map (V',), and (V',) bool marking the vertices of
        refined faces.
    """
    n = len(verts)
    marked = marked.copy()
    e = np.sort(faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    keys, eid = np.unique(e[:, 0] * n + e[:, 1], return_inverse=True)
    edges = np.stack([keys // n, keys % n], axis=1)
    eid = eid.reshape(-1, 3)  # (F, 3): edge k runs from corner k to corner k+1
    while True:
        split = np.zeros(len(edges), dtype=bool)
        split[eid[marked].ravel()] = True
        count = split[eid].sum(axis=1)
        grow = ~marked & (count >= 2)
        if not grow.any():
            break
        marked |= grow
    new_index = np.full(len(edges), -1, dtype=np.int64)
    new_index[split] = n + np.arange(split.sum())
    mids = 0.5 * (verts[edges[split, 0]] + verts[edges[split, 1]])
    # A midpoint's mirror is the midpoint of the mirrored edge.
    me = np.sort(mirror[edges[split]], axis=1)
    mirror_edge = np.searchsorted(keys, me[:, 0] * n + me[:, 1])
    new_mirror = np.concatenate([mirror, new_index[mirror_edge]])
    out = [faces[~marked & (count == 0)]]
    f, m = faces[marked], new_index[eid[marked]]  # m[:, k] = midpoint of edge k
    out += [
        np.stack(c, axis=1)
        for c in (
            (f[:, 0], m[:, 0], m[:, 2]),
            (m[:, 0], f[:, 1], m[:, 1]),
            (m[:, 2], m[:, 1], f[:, 2]),
            (m[:, 0], m[:, 1], m[:, 2]),
        )
    ]
    one = ~marked & (count == 1)
    f1, s1 = faces[one], split[eid[one]]
    k = np.argmax(s1, axis=1)  # the split edge runs from corner k to k+1
    rows = np.arange(len(f1))
    a, b, c = f1[rows, k], f1[rows, (k + 1) % 3], f1[rows, (k + 2) % 3]
    mid = new_index[eid[one][rows, k]]
    out += [np.stack([a, mid, c], axis=1), np.stack([mid, b, c], axis=1)]
    touched = np.zeros(n + len(mids), dtype=bool)
    touched[faces[marked | one].ravel()] = True
    touched[n:] = True
    return np.concatenate([verts, mids]), np.concatenate(out), new_mirror, touched


def project_to_surface(
    solids: list[Solid], points: np.ndarray, floor_z: float | None = 0.0, iterations: int = 2, step: float = 2e-4
) -> np.ndarray:
    """(N, 3) points moved onto the field's zero level set by damped Newton steps along
    the field's gradient (a tetrahedral finite-difference stencil; moves capped at 3 mm per step)."""
    p = points.copy()
    tet = np.array([[1.0, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]])  # (4, 3)
    for _ in range(iterations):
        values = evaluate_points(solids, (p[None] + step * tet[:, None]).reshape(-1, 3), floor_z).reshape(4, -1)
        d = values.mean(axis=0)
        grad = (tet.T @ values).T / (4.0 * step)  # (N, 3)
        g2 = np.maximum(np.sum(grad**2, axis=1), 1e-6)
        move = -(d / g2)[:, None] * grad
        length = np.linalg.norm(move, axis=1, keepdims=True)
        p = p + move * np.minimum(1.0, 0.003 / np.maximum(length, 1e-12))
    return p
