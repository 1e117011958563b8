"""The body's albedo texture, painted in Anny's UV layout (pure numpy/scipy).

:func:`paint_texture` rasterises every triangle's UVs into the image (vectorised: all
texel candidates of all triangles at once), interpolates each covered texel's rest
(A-pose) position and paints it by its region (:mod:`datagen.scene.body.regions`):

- on triangles crossed by a cut line (sleeve and trouser hems, neckline, hairline, lip
  outline) each texel takes the region of its own position, so those edges are smooth
  in the image rather than following triangle edges; other texels take their
  triangle's region;
- patterns are functions of the 3D rest position, so they run on across UV seams:
  horizontal stripes (height on the trunk, distance along the arm on sleeves), checks
  (height by distance round the trunk or arm, a whole number of periods round so the
  back seam closes), print (thresholded smooth value noise);
- skin has a faint mottling and flushed cheeks, hair a soft hairline and strand noise,
  eyebrows are painted over the skin, the eye fronts have sclera, iris and pupil, the
  shoes a sole band;
- finally every empty texel takes the colour of the nearest covered one, so filtering
  and mipmaps never pull in a background colour at island borders.

Rows run top-down (row 0 is v = 1), as an image file stores them. About 0.5 s at 1024 px
on two cores, plus about 0.6 s the first time in a process, which rasterises the UV layout
(:func:`uv_layout`, cached: every Anny body shares it).
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from datagen.scene.body.anny_model import AnnyRest
from datagen.scene.body.appearance import Appearance
from datagen.scene.body.regions import (
    GROUP_INDEX,
    PART_INDEX,
    REGION_INDEX,
    SOLE_HEIGHT_M,
    BodyLandmarks,
    body_landmarks,
    face_labels,
    hair_depth,
    lips_depth,
    point_regions,
)

MOUTH_RGB = (0.16, 0.035, 0.035)  # the dark red inside of the mouth
TONGUE_RGB = (0.45, 0.14, 0.13)
PUPIL_RGB = (0.008, 0.008, 0.01)
EYE_RADIUS_M = 0.0125  # eyeball radius for the iris angles
IRIS_HALF_ANGLE_DEG = 30.0  # an iris about 12 mm across
PUPIL_HALF_ANGLE_DEG = 10.0
# Independent noise streams of one appearance's seed.
_SKIN_NOISE, _HAIR_NOISE, _PRINT_NOISE, _FABRIC_NOISE, _EDGE_NOISE = 1, 2, 3, 4, 5


def rasterize(triangles: np.ndarray, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """Which triangle covers each pixel centre, and where.

    Args:
        triangles: (F, 3, 2) corner positions in pixels (x right, y down; pixel (r, c)
            has its centre at (c + 0.5, r + 0.5)).

    Returns:
        face: (height, width) int32 triangle index, -1 where none covers the centre
            (where two overlap, the later one wins).
        bary: (height, width, 3) float32 barycentric weights of the corners (0 where empty).
    """
    tri = np.asarray(triangles, dtype=np.float64)
    if tri.ndim != 3 or tri.shape[1:] != (3, 2):
        raise ValueError(f"triangles must be (F, 3, 2), got {tri.shape}")
    lo = np.maximum(np.ceil(tri.min(axis=1) - 0.5), 0).astype(np.int64)
    hi = np.floor(tri.max(axis=1) - 0.5).astype(np.int64)
    hi = np.minimum(hi, [width - 1, height - 1])
    extent = np.maximum(hi - lo + 1, 0)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    valid = np.abs(area) > 1e-12
    count = np.where(valid, extent[:, 0] * extent[:, 1], 0)
    # Each barycentric weight is affine in the pixel: w = A dx + B dy + C from the box's first centre.
    inv_area = np.where(valid, 1.0 / np.where(valid, area, 1.0), 0.0)
    origin = lo + 0.5
    coef = np.empty((len(tri), 3, 3))
    for i, (p, q) in enumerate(((b, c), (c, a), (a, b))):
        ca, cb = p[:, 1] - q[:, 1], q[:, 0] - p[:, 0]
        cc = cb * (origin[:, 1] - p[:, 1]) + ca * (origin[:, 0] - p[:, 0])
        coef[:, i] = np.stack([ca, cb, cc], axis=1) * inv_area[:, None]
    coef = coef.astype(np.float32)
    face = np.repeat(np.arange(len(tri), dtype=np.int32), count)
    start = np.repeat((np.cumsum(count) - count).astype(np.int32), count)
    dy, dx = np.divmod(np.arange(len(face), dtype=np.int32) - start, extent[face, 0].astype(np.int32))
    cf = coef[face]
    bary = cf[:, :, 0] * dx[:, None].astype(np.float32) + cf[:, :, 1] * dy[:, None].astype(np.float32) + cf[:, :, 2]
    inside = bary.min(axis=1) >= -1e-6  # a hair of slack: centres on a shared edge go to one side or the other
    face, bary, dx, dy = face[inside], bary[inside], dx[inside], dy[inside]
    out_face = np.full((height, width), -1, dtype=np.int32)
    out_bary = np.zeros((height, width, 3), dtype=np.float32)
    rows, cols = lo[face, 1] + dy, lo[face, 0] + dx
    out_face[rows, cols] = face
    out_bary[rows, cols] = bary
    return out_face, out_bary


def uv_triangles(face_uvs: np.ndarray, size: int) -> np.ndarray:
    """(F, 3, 2) pixel positions of UV corners (F, 3, 2) in a size x size image (v up -> rows down)."""
    return np.stack([face_uvs[..., 0] * size, (1.0 - face_uvs[..., 1]) * size], axis=-1)


def _hash01(ix: np.ndarray, iy: np.ndarray, iz: np.ndarray, seed: int) -> np.ndarray:
    """(N,) float32 pseudo-random values in [0, 1) of integer lattice points (a 32-bit integer hash)."""
    h = (
        ix.astype(np.uint32) * np.uint32(0x8DA6B343)
        ^ iy.astype(np.uint32) * np.uint32(0xD8163841)
        ^ iz.astype(np.uint32) * np.uint32(0xCB1AB31F)
        ^ np.uint32(seed & 0xFFFFFFFF)
    )
    h ^= h >> np.uint32(16)
    h *= np.uint32(0x7FEB352D)
    h ^= h >> np.uint32(15)
    h *= np.uint32(0x846CA68B)
    h ^= h >> np.uint32(16)
    return (h >> np.uint32(8)).astype(np.float32) / np.float32(1 << 24)


def value_noise(points: np.ndarray, scale_m: float, seed: int, octaves: int = 1) -> np.ndarray:
    """(N,) smooth noise in [0, 1] (mean 0.5) at (N, 3) points, features about ``scale_m`` across.

    Random values on a cubic lattice of spacing ``scale_m``, blended with smoothstep
    weights; each further octave halves the spacing and the amplitude.
    """
    points = np.asarray(points, dtype=np.float64)
    total = np.zeros(len(points), dtype=np.float32)
    norm = 0.0
    for octave in range(octaves):
        q = points / (scale_m / 2**octave)
        cell = np.floor(q)
        f = (q - cell).astype(np.float32)
        w = f * f * (3.0 - 2.0 * f)
        i = cell.astype(np.int64)
        value = np.zeros(len(points), dtype=np.float32)
        for corner in range(8):
            ox, oy, oz = corner & 1, (corner >> 1) & 1, (corner >> 2) & 1
            weight = (
                (w[:, 0] if ox else 1 - w[:, 0]) * (w[:, 1] if oy else 1 - w[:, 1]) * (w[:, 2] if oz else 1 - w[:, 2])
            )
            value += weight * _hash01(i[:, 0] + ox, i[:, 1] + oy, i[:, 2] + oz, seed + 7919 * octave)
        amplitude = 0.5**octave
        total += amplitude * value
        norm += amplitude
    return total / norm


def _smoothstep(lo: float, hi: float, x: np.ndarray) -> np.ndarray:
    t = np.clip((x - lo) / (hi - lo), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _mix(a: np.ndarray, b, t: np.ndarray) -> np.ndarray:
    """(N, 3) a + t (b - a) with t (N,)."""
    return a + t[:, None] * (np.asarray(b, dtype=np.float32) - a)


def _arm_coordinates(points: np.ndarray, on_forearm: np.ndarray, lm: BodyLandmarks) -> tuple[np.ndarray, np.ndarray]:
    """(N,) distance along the arm from the shoulder, metres, and (N,) angle round it, radians (|x| folded)."""
    p = np.column_stack([np.abs(points[:, 0]), points[:, 1:]])
    upper, fore = lm.elbow - lm.shoulder, lm.wrist - lm.elbow
    start = np.where(on_forearm[:, None], lm.elbow, lm.shoulder)
    axis = np.where(on_forearm[:, None], fore / np.linalg.norm(fore), upper / np.linalg.norm(upper))
    rel = p - start
    along = np.sum(rel * axis, axis=1) + np.where(on_forearm, np.linalg.norm(upper), 0.0)
    # Angle round the arm from the direction that is forward (-y) across the arm axis.
    ref = np.cross(axis, [0.0, 0.0, 1.0])
    ref /= np.maximum(np.linalg.norm(ref, axis=1, keepdims=True), 1e-9)
    side = np.cross(axis, ref)
    return along, np.arctan2(np.sum(rel * side, axis=1), np.sum(rel * ref, axis=1))


def _shirt_colours(
    points: np.ndarray, group: np.ndarray, lm: BodyLandmarks, appearance: Appearance, seed: int
) -> np.ndarray:
    """(N, 3) shirt colour at (N, 3) rest points of the shirt, by pattern."""
    base = np.asarray(appearance.shirt_rgb, dtype=np.float32)
    second = np.asarray(appearance.shirt_pattern_rgb, dtype=np.float32)
    colour = np.broadcast_to(base, (len(points), 3)).copy()
    period = appearance.shirt_pattern_scale_m
    pattern = appearance.shirt_pattern
    if pattern in ("stripes", "checks"):
        on_arm = np.isin(group, [GROUP_INDEX["upper_arm"], GROUP_INDEX["forearm"]])
        along, arm_angle = _arm_coordinates(points, group == GROUP_INDEX["forearm"], lm)
        height = np.where(on_arm, -along, points[:, 2])
        soft = 0.0015 / period  # edge width in periods: about a millimetre, so stripes are not aliased
        if pattern == "stripes":
            t = (height / period) % 1.0
            mask = _smoothstep(-soft, soft, t) * (
                1.0 - _smoothstep(appearance.shirt_pattern_duty - soft, appearance.shirt_pattern_duty + soft, t)
            )
            mask = np.maximum(mask, _smoothstep(1.0 - soft, 1.0 + soft, t))
        else:
            centre_y = 0.5 * (lm.neck_front[1] + lm.neck_back[1])
            trunk_angle = np.arctan2(points[:, 0], -(points[:, 1] - centre_y))
            radius = np.where(on_arm, 0.045, 0.15)  # round the arm, round the trunk
            periods_round = np.maximum(np.round(2 * np.pi * radius / period), 1.0)
            angle = np.where(on_arm, arm_angle, trunk_angle)
            across = angle / (2 * np.pi) * periods_round  # whole periods round: the back seam closes
            bands = [np.abs((v % 1.0) - 0.5) for v in (height / period, across)]
            stripes = [_smoothstep(0.25 - soft, 0.25 + soft, band) for band in bands]
            mask = 0.5 * (stripes[0] + stripes[1])  # gingham: where both bands cross, the full second colour
        colour = _mix(colour, second, mask)
    elif pattern == "print":
        n = value_noise(points, period, seed + _PRINT_NOISE, octaves=2)
        colour = _mix(colour, second, _smoothstep(0.56, 0.58, n))
    return colour


def _fabric(points: np.ndarray, seed: int, amount: float) -> np.ndarray:
    """(N,) multiplicative brightness of cloth: a fine grain and a faint larger mottling."""
    fine = value_noise(points, 0.004, seed + _FABRIC_NOISE)
    coarse = value_noise(points, 0.05, seed + _FABRIC_NOISE + 100)
    return 1.0 + amount * (fine - 0.5) + 0.5 * amount * (coarse - 0.5)


def _skin_colours(points: np.ndarray, part: np.ndarray, lm: BodyLandmarks, appearance: Appearance) -> np.ndarray:
    """(N, 3) skin colour: the tone, faint mottling, redder cheeks, nose and ears."""
    seed = appearance.noise_seed + _SKIN_NOISE
    mottle = 1.0 + 0.08 * (value_noise(points, 0.03, seed, octaves=2) - 0.5)
    colour = np.asarray(appearance.skin_rgb, dtype=np.float32)[None] * mottle[:, None]
    head = part == PART_INDEX["head"]
    if head.any():
        p = points[head]
        ax = np.abs(p[:, 0])
        cheek = np.exp(-(((ax - 0.035) / 0.02) ** 2 + ((p[:, 2] - lm.eye[2] + 0.03) / 0.018) ** 2))
        nose = np.exp(-((ax / 0.012) ** 2 + ((p[:, 2] - lm.eye[2] + 0.03) / 0.015) ** 2))
        ear = _smoothstep(0.065, 0.08, ax) * np.exp(-(((p[:, 2] - lm.eye[2] + 0.02) / 0.03) ** 2))
        flush = np.clip(0.5 * cheek + 0.4 * nose + 0.4 * ear, 0.0, 1.0) * (p[:, 1] < lm.eye[1] + 0.12)
        colour[head] *= 1.0 + flush[:, None] * np.array([0.04, -0.06, -0.05], dtype=np.float32)
    return colour


def _eyebrow_weight(points: np.ndarray, lm: BodyLandmarks, appearance: Appearance, noise: np.ndarray) -> np.ndarray:
    """(N,) eyebrow opacity at head points: an arch above each eye, thicker towards the nose."""
    scale = lm.head_height / 0.11
    dx = (np.abs(points[:, 0]) - lm.eye[0]) / scale  # + towards the temple
    centre_z = lm.eye[2] + scale * (0.0165 + 0.003 * (1.0 - ((dx - 0.004) / 0.022) ** 2))
    half = scale * np.interp(dx, [-0.02, -0.01, 0.01, 0.024], [0.0035, 0.0042, 0.0030, 0.0012])
    inside = half - np.abs(points[:, 2] - centre_z)
    span = _smoothstep(-0.021, -0.016, dx) * (1.0 - _smoothstep(0.02, 0.026, dx))
    front = points[:, 1] < lm.eye_front_y + 0.025 * scale
    weight = _smoothstep(-0.0008, 0.0008, inside + 0.0008 * (noise - 0.5)) * span * front
    return appearance.eyebrow_density * weight * (0.7 + 0.6 * noise)


def _eye_colours(points: np.ndarray, lm: BodyLandmarks, appearance: Appearance) -> np.ndarray:
    """(N, 3) the eye fronts: sclera, iris (darker towards its rim, a dark limbal ring) and pupil."""
    centre = np.array([lm.eye[0], lm.eye[1], lm.eye[2]])
    rel = np.column_stack([np.abs(points[:, 0]), points[:, 1:]]) - centre
    rel /= np.maximum(np.linalg.norm(rel, axis=1, keepdims=True), 1e-9)
    angle = np.degrees(np.arccos(np.clip(-rel[:, 1], -1.0, 1.0)))  # from straight ahead (-y)
    iris = np.asarray(appearance.iris_rgb, dtype=np.float32)
    radial = np.clip(angle / IRIS_HALF_ANGLE_DEG, 0.0, 1.0)
    iris_colour = iris[None] * (1.15 - 0.45 * radial[:, None] ** 2)
    sclera = np.broadcast_to(np.asarray(appearance.eye_white_rgb, np.float32), (len(points), 3))
    in_iris = 1.0 - _smoothstep(IRIS_HALF_ANGLE_DEG - 2.0, IRIS_HALF_ANGLE_DEG + 2.0, angle)
    colour = sclera + in_iris[:, None] * (iris_colour - sclera)
    in_pupil = 1.0 - _smoothstep(PUPIL_HALF_ANGLE_DEG - 1.5, PUPIL_HALF_ANGLE_DEG + 1.5, angle)
    return _mix(colour, PUPIL_RGB, in_pupil)


@dataclass(frozen=True, eq=False)
class UVLayout:
    """Where a UV layout's triangles land in a size x size image (the same for every Anny body).

    Attributes:
        rows, cols: (N,) the covered texels. face: (N,) the triangle covering each.
        bary: (N, 3) float32 barycentric weights of its corners there.
        nearest: (size * size,) flat index of the covered texel nearest to each texel
            (itself where covered), to fill the gaps between islands.
    """

    size: int
    rows: np.ndarray
    cols: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    nearest: np.ndarray


@functools.lru_cache(maxsize=4)
def _cached_layout(size: int, face_uvs_bytes: bytes, num_faces: int) -> UVLayout:
    face_uvs = np.frombuffer(face_uvs_bytes, dtype=np.float64).reshape(num_faces, 3, 2)
    face_map, bary_map = rasterize(uv_triangles(face_uvs, size), size, size)
    covered = face_map >= 0
    rows, cols = np.nonzero(covered)
    near_r, near_c = ndimage.distance_transform_edt(~covered, return_distances=False, return_indices=True)
    layout = UVLayout(size, rows, cols, face_map[covered], bary_map[covered], (near_r * size + near_c).ravel())
    for array in (layout.rows, layout.cols, layout.face, layout.bary, layout.nearest):
        array.setflags(write=False)
    return layout


def uv_layout(face_uvs: np.ndarray, size: int) -> UVLayout:
    """The rasterised layout of (F, 3, 2) UVs at ``size`` px, cached (Anny's UVs never change)."""
    data = np.ascontiguousarray(face_uvs, dtype=np.float64)
    return _cached_layout(int(size), data.tobytes(), len(data))


def paint_texture(rest: AnnyRest, face_regions: np.ndarray, appearance: Appearance, size: int = 1024) -> np.ndarray:
    """(size, size, 3) float32 linear-RGB albedo in [0, 1] on Anny's UV layout.

    Args:
        rest: the rest body whose UVs and positions are painted.
        face_regions: (F,) region index per triangle (:func:`regions.face_regions`).
        appearance: the colours, garments and patterns.
        size: image width and height, texels.
    """
    face_regions = np.asarray(face_regions)
    if face_regions.shape != (len(rest.faces),):
        raise ValueError(f"face_regions must be ({len(rest.faces)},), got {face_regions.shape}")
    if size < 16:
        raise ValueError(f"texture size must be at least 16, got {size}")
    labels = face_labels(rest)
    lm = body_landmarks(rest)
    layout = uv_layout(rest.face_uvs, size)
    fid, bary = layout.face, layout.bary
    points = np.einsum("nk,nkd->nd", bary, rest.vertices[rest.faces[fid]].astype(np.float32)).astype(np.float64)
    part, group = labels.part[fid], labels.group[fid]

    # Triangles a cut line crosses (corners of different regions) are labelled per texel.
    corners = point_regions(
        rest.vertices[rest.faces].reshape(-1, 3), np.repeat(labels.part, 3), np.repeat(labels.group, 3), lm, appearance
    ).reshape(-1, 3)
    crossed = np.any(corners != corners[:, :1], axis=1)
    region = face_regions[fid].astype(np.uint8)
    split = crossed[fid]
    region[split] = point_regions(points[split], part[split], group[split], lm, appearance)

    colour = np.zeros((len(fid), 3), dtype=np.float32)
    seed = appearance.noise_seed

    def paint(name: str, fill) -> None:
        sel = region == REGION_INDEX[name]
        if sel.any():
            colour[sel] = fill(sel) if callable(fill) else np.asarray(fill, dtype=np.float32)

    # Skin, hair and lips share the head, blended across their soft edges.
    skin_like = np.isin(region, [REGION_INDEX[n] for n in ("skin", "hair", "lips")])
    if skin_like.any():
        p = points[skin_like]
        head = part[skin_like] == PART_INDEX["head"]
        c = _skin_colours(p, part[skin_like], lm, appearance)
        if head.any():
            ph = p[head]
            edge = value_noise(ph, 0.004, seed + _EDGE_NOISE)
            strands = value_noise(ph * np.array([1.0, 1.0, 0.25]), 0.002, seed + _HAIR_NOISE)
            hair = np.asarray(appearance.hair_rgb, np.float32)[None] * (0.8 + 0.4 * strands[:, None])
            cover = 0.55 if appearance.hair_style == "buzz" else 1.0
            alpha = cover * _smoothstep(-0.003, 0.003, hair_depth(ph, lm, appearance) + 0.004 * (edge - 0.5))
            ch = c[head] + alpha[:, None] * (hair - c[head])
            brow = _eyebrow_weight(ph, lm, appearance, edge)
            ch += brow[:, None] * (np.asarray(appearance.eyebrow_rgb, np.float32) - ch)
            lips = _smoothstep(-0.0008, 0.0008, lips_depth(ph, lm))
            ch += lips[:, None] * (np.asarray(appearance.lip_rgb, np.float32) - ch)
            c[head] = ch
        colour[skin_like] = c

    paint("eyes", lambda sel: _eye_colours(points[sel], lm, appearance))
    paint("eye_whites", appearance.eye_white_rgb)
    paint("mouth", lambda sel: np.where((part[sel] == PART_INDEX["tongue"])[:, None], TONGUE_RGB, MOUTH_RGB))
    paint(
        "shirt",
        lambda sel: (
            _shirt_colours(points[sel], group[sel], lm, appearance, seed) * _fabric(points[sel], seed, 0.06)[:, None]
        ),
    )
    paint("legwear", lambda sel: np.asarray(appearance.legwear_rgb) * _fabric(points[sel], seed + 11, 0.10)[:, None])

    def shoes(sel: np.ndarray) -> np.ndarray:
        sole = _smoothstep(SOLE_HEIGHT_M + 0.001, SOLE_HEIGHT_M - 0.001, points[sel, 2])
        upper = np.asarray(appearance.shoes_rgb, np.float32) * _fabric(points[sel], seed + 23, 0.05)[:, None]
        return _mix(upper, appearance.sole_rgb, sole)

    paint("shoes", shoes)

    image = np.zeros((size * size, 3), dtype=np.float32)
    image[layout.rows * size + layout.cols] = np.clip(colour, 0.0, 1.0)
    # Empty texels copy their nearest covered texel: no seams under filtering and mipmaps.
    return image[layout.nearest].reshape(size, size, 3)


def write_texture(path: str | os.PathLike, image: np.ndarray) -> Path:
    """Write (H, W, 3) linear-RGB ``image`` as an 8-bit sRGB PNG, atomically. Returns the path."""
    import OpenImageIO as oiio

    from datagen.atomic_file import write_image_atomic
    from datagen.srgb import linear_to_srgb

    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"texture must be (H, W, 3), got {image.shape}")
    if not np.all(np.isfinite(image)):
        raise ValueError("texture has non-finite values")
    encoded = np.round(linear_to_srgb(image.astype(np.float32)) * 255.0).astype(np.uint8)
    return write_image_atomic(oiio.ImageBuf(np.ascontiguousarray(encoded)), path, oiio.UINT8)
