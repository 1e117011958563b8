"""Signed distance primitives, smooth CSG and their evaluation on a voxel grid.

Distances are in metres, negative inside. The body is a sequence of :class:`Solid`
records (a primitive plus how it combines with everything before it), folded in
order by :func:`combine`: ``smooth_min(d, s, blend)`` adds a solid of distance ``s``,
``smooth_max(d, -s, blend)`` carves it out. The ellipsoid distance is Quilez's
first-order bound, exact on the surface and good near it, which is all marching
cubes reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

MIRROR_X = np.array([-1.0, 1.0, 1.0])


def smooth_min(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum of two distances with blend radius ``k`` metres (k=0: min)."""
    out = np.minimum(a, b)
    if k <= 0:
        return out
    near = np.abs(a - b) < k  # elsewhere the blend is exactly the minimum (and inf stays inf)
    an, bn = a[near], b[near]
    h = 0.5 + 0.5 * (bn - an) / k
    out[near] = bn + (an - bn) * h - k * h * (1.0 - h)
    return out


def smooth_max(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth maximum (``-smooth_min(-a, -b, k)``)."""
    return -smooth_min(-a, -b, k)


@dataclass(frozen=True, eq=False)
class RoundCone:
    """A capsule whose radius tapers linearly from ``ra`` at ``a`` to ``rb`` at ``b`` (3,) metres."""

    a: np.ndarray
    b: np.ndarray
    ra: float
    rb: float

    def distance(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) points -> (N,) signed distances (exact; Quilez's round cone)."""
        ba = self.b - self.a
        l2 = float(ba @ ba)
        rr = self.ra - self.rb
        a2 = l2 - rr * rr
        pa = p - self.a
        y = pa @ ba
        z = y - l2
        x2 = np.sum((pa * l2 - y[:, None] * ba) ** 2, axis=1)
        y2 = y * y * l2
        z2 = z * z * l2
        k = np.sign(rr) * rr * rr * x2
        d_b = np.sqrt(x2 + z2) / l2 - self.rb
        d_a = np.sqrt(x2 + y2) / l2 - self.ra
        d_side = (np.sqrt(np.maximum(x2 * a2 / l2, 0.0)) + y * rr) / l2 - self.ra
        return np.where(np.sign(z) * a2 * z2 > k, d_b, np.where(np.sign(y) * a2 * y2 < k, d_a, d_side))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        r = max(self.ra, self.rb)
        return np.minimum(self.a, self.b) - r, np.maximum(self.a, self.b) + r

    def mirrored(self) -> RoundCone:
        return RoundCone(self.a * MIRROR_X, self.b * MIRROR_X, self.ra, self.rb)


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """An ellipsoid with centre (3,), semi-axes ``radii`` (3,) along the columns of ``axes`` (3, 3)."""

    center: np.ndarray
    radii: np.ndarray
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))

    def distance(self, p: np.ndarray) -> np.ndarray:
        q = (p - self.center) @ self.axes  # (N, 3) in the ellipsoid's frame
        k0 = np.linalg.norm(q / self.radii, axis=1)
        k1 = np.linalg.norm(q / self.radii**2, axis=1)
        return np.where(k1 > 1e-12, k0 * (k0 - 1.0) / np.maximum(k1, 1e-12), -float(self.radii.min()))

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        half = np.sqrt(((self.axes * self.radii) ** 2).sum(axis=1))  # exact AABB half extents
        return self.center - half, self.center + half

    def mirrored(self) -> Ellipsoid:
        # Mirroring the frame's rows keeps (p - c) @ axes identical for mirrored points.
        return Ellipsoid(self.center * MIRROR_X, self.radii, self.axes * MIRROR_X[:, None])


@dataclass(frozen=True, eq=False)
class RoundedBox:
    """A box with centre (3,), half extents (3,) along the columns of ``axes``, edges rounded by ``rounding``."""

    center: np.ndarray
    half: np.ndarray
    rounding: float
    axes: np.ndarray = field(default_factory=lambda: np.eye(3))

    def distance(self, p: np.ndarray) -> np.ndarray:
        q = np.abs((p - self.center) @ self.axes) - (self.half - self.rounding)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0) - self.rounding

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        half = (np.abs(self.axes) * self.half).sum(axis=1)
        return self.center - half, self.center + half

    def mirrored(self) -> RoundedBox:
        return RoundedBox(self.center * MIRROR_X, self.half, self.rounding, self.axes * MIRROR_X[:, None])


Primitive = RoundCone | Ellipsoid | RoundedBox


@dataclass(frozen=True, eq=False)
class Solid:
    """A primitive placed in the body.

    Attributes:
        primitive: the shape.
        part: anatomical name ("left_forearm", "nose", "hair", ...); drives region labels.
        op: "union" adds it, "subtract" carves it out of everything before it.
        blend: smooth-CSG radius with what came before, metres.
        clip: optional half-spaces ``(normal (3,), offset)``; the solid keeps only
            ``normal . p <= offset`` (hard cut, e.g. the hairline).
    """

    primitive: Primitive
    part: str
    op: Literal["union", "subtract"] = "union"
    blend: float = 0.0
    clip: tuple[tuple[np.ndarray, float], ...] = ()

    def distance(self, p: np.ndarray) -> np.ndarray:
        """(N, 3) -> (N,) signed distance of the clipped primitive, metres."""
        d = self.primitive.distance(p)
        for normal, offset in self.clip:
            d = np.maximum(d, p @ normal - offset)
        return d

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return self.primitive.bounds()

    def mirrored(self) -> Solid:
        """The x -> -x mirror image, with left_/right_ swapped in the part name."""
        part = self.part
        if part.startswith("left_"):
            part = "right_" + part[5:]
        elif part.startswith("right_"):
            part = "left_" + part[6:]
        clip = tuple((n * MIRROR_X, off) for n, off in self.clip)
        return replace(self, primitive=self.primitive.mirrored(), part=part, clip=clip)


def combine(d: np.ndarray, solid: Solid, p: np.ndarray) -> np.ndarray:
    """Apply one solid to the running distance ``d`` (N,) at points ``p`` (N, 3)."""
    s = solid.distance(p)
    if solid.op == "union":
        return smooth_min(d, s, solid.blend)
    return smooth_max(d, -s, solid.blend)


def evaluate_points(
    solids: list[Solid], points: np.ndarray, floor_z: float | None = 0.0, far: float = 0.02
) -> np.ndarray:
    """(N, 3) points -> (N,) body signed distance, metres; the same field the grid samples.

    The field is built for x >= 0 and mirrored (the mesh is too), so points are
    evaluated at |x|. ``floor_z`` cuts the body flat there (the soles); None keeps it.
    Each solid is evaluated only within ``far`` (plus its blend) of its bounding box:
    the value is exact wherever it is below ``far`` and has the right sign everywhere.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3).copy()
    p[:, 0] = np.abs(p[:, 0])
    d = np.full(len(p), np.inf)
    for solid in solids:
        idx = points_near(solid, p, far + 2.0 * solid.blend)
        if len(idx):
            d[idx] = combine(d[idx], solid, p[idx])
    if floor_z is not None:
        d = np.maximum(d, floor_z - p[:, 2])
    return d


def points_near(solid: Solid, p: np.ndarray, margin: float) -> np.ndarray:
    """Indices of the points (N, 3) within ``margin`` of the solid's bounding box."""
    lo, hi = solid.bounds()
    idx = np.nonzero((p[:, 2] >= lo[2] - margin) & (p[:, 2] <= hi[2] + margin))[0]  # z first: most selective
    for axis in (0, 1):
        q = p[idx, axis]
        idx = idx[(q >= lo[axis] - margin) & (q <= hi[axis] + margin)]
    return idx


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid: ``origin`` (3,) is the centre of voxel (0, 0, 0), ``spacing`` metres, ``shape`` (nx, ny, nz)."""

    origin: np.ndarray
    spacing: float
    shape: tuple[int, int, int]

    def axis(self, i: int) -> np.ndarray:
        return self.origin[i] + self.spacing * np.arange(self.shape[i])


def evaluate_half_grid(solids: list[Solid], grid: Grid, floor_z: float | None, far: float) -> np.ndarray:
    """(nx, ny, nz) float64 field on a grid whose x axis starts at 0 (the mirror plane).

    Each solid is evaluated only inside its bounding box grown by ``far`` + its blend;
    everywhere else the running value is left alone, which is exact wherever the
    field is below ``far`` (all marching cubes needs) and keeps the sign elsewhere.
    """
    vol = np.full(grid.shape, np.inf)  # not `far`: a finite start would join the first blends
    axes = [grid.axis(i) for i in range(3)]
    for solid in solids:
        lo, hi = solid.bounds()
        grow = far + 2.0 * solid.blend
        sl = []
        for i in range(3):
            a = int(np.searchsorted(axes[i], lo[i] - grow))
            b = int(np.searchsorted(axes[i], hi[i] + grow, side="right"))
            sl.append(slice(a, b))
        if any(s.stop <= s.start for s in sl):
            continue
        xs, ys, zs = (axes[i][sl[i]] for i in range(3))
        p = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)
        block = vol[sl[0], sl[1], sl[2]]
        vol[sl[0], sl[1], sl[2]] = combine(block.reshape(-1), solid, p).reshape(block.shape)
    if floor_z is not None:
        vol = np.maximum(vol, floor_z - axes[2][None, None, :])
    return np.minimum(vol, far)
