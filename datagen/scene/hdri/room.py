"""A box room seen from inside: walls, floor, ceiling, windows and area lights.

The room is an axis-aligned box ``[-half_x, half_x] x [-half_y, half_y] x [0, height]``
(metres, world axes, Z up) and the environment is what an eye at ``eye`` sees. A box
is convex, so every surface point sees every emitter unoccluded: the direct light on
the surfaces is computed per pixel from the emitters (each treated as a small
Lambertian area source), the light through sunlit windows is traced onto the
surfaces, and inter-reflection is a uniform bounce term. Radiance in scene units.
An emitter too small to cover its pixels at the map's resolution is drawn as a disk of
a few pixels carrying the same light, so no source vanishes from a small map.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from datagen.scene.hdri.noise import fractal_noise
from datagen.scene.hdri.outdoor import disk_weights

# Faces: name -> (axis, side, inward normal). Wall coordinates on a face are (tangent
# coordinate, z); floor and ceiling use (x, y).
FACES: dict[str, tuple[int, int, np.ndarray]] = {
    "+x": (0, +1, np.array([-1.0, 0.0, 0.0])),
    "-x": (0, -1, np.array([1.0, 0.0, 0.0])),
    "+y": (1, +1, np.array([0.0, -1.0, 0.0])),
    "-y": (1, -1, np.array([0.0, 1.0, 0.0])),
    "floor": (2, -1, np.array([0.0, 0.0, 1.0])),
    "ceiling": (2, +1, np.array([0.0, 0.0, -1.0])),
}
FACE_NAMES = tuple(FACES)


@dataclass(frozen=True)
class Emitter:
    """A rectangle on a face emitting ``radiance`` (3,) RGB; ``kind`` 'light' or 'window'.

    ``centre`` and ``size`` (metres) are in the face's coordinates (see ``FACES``). A
    window shows a bright sky above ``horizon`` (fraction of its height from the bottom)
    and dimmer outside ground below it, with dark mullions.
    """

    face: str
    centre: tuple[float, float]
    size: tuple[float, float]
    radiance: np.ndarray
    kind: str = "light"
    ground_radiance: np.ndarray | None = None  # windows: the view below the horizon
    horizon: float = 0.3
    mullions: int = 0


@dataclass(frozen=True)
class Room:
    """Geometry and materials. Albedos are (3,) linear RGB reflectances in [0, 1]."""

    half_x: float
    half_y: float
    height: float
    eye: np.ndarray  # (3,)
    wall_albedo: np.ndarray
    floor_albedo: np.ndarray
    ceiling_albedo: np.ndarray
    floor_pattern: str = "plain"  # plain | planks | tiles | carpet
    accent_wall: str | None = None
    accent_albedo: np.ndarray | None = None
    emitters: list[Emitter] = field(default_factory=list)
    sun_direction: np.ndarray | None = None  # (3,) towards the sun, for sunlit windows
    sun_irradiance: np.ndarray | None = None  # (3,) normal to the sun, scene units


def _face_geometry(room: Room, face: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plane point, tangent u and tangent v (world) of a face's 2D coordinates."""
    axis, side, _ = FACES[face]
    half = (room.half_x, room.half_y)
    if axis == 2:
        return np.array([0.0, 0.0, room.height if side > 0 else 0.0]), np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    origin = np.zeros(3)
    origin[axis] = side * half[axis]
    tangent = np.array([0.0, 1.0, 0.0]) if axis == 0 else np.array([1.0, 0.0, 0.0])
    return origin, tangent, np.array([0.0, 0.0, 1.0])


def intersect(room: Room, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) view directions -> hit points (..., 3) and face indices (...,) into FACE_NAMES."""
    eye = np.asarray(room.eye, float)
    bounds_hi = np.array([room.half_x, room.half_y, room.height])
    bounds_lo = np.array([-room.half_x, -room.half_y, 0.0])
    with np.errstate(divide="ignore", invalid="ignore"):
        t_hi = np.where(directions > 1e-12, (bounds_hi - eye) / directions, np.inf)
        t_lo = np.where(directions < -1e-12, (bounds_lo - eye) / directions, np.inf)
    t_all = np.concatenate([t_hi, t_lo], axis=-1)  # (..., 6): +x, +y, +z, -x, -y, -z
    best = np.argmin(t_all, axis=-1)
    t = np.take_along_axis(t_all, best[..., None], axis=-1)
    order = np.array([FACE_NAMES.index(n) for n in ("+x", "+y", "ceiling", "-x", "-y", "floor")])
    return eye + t * directions, order[best]


def _face_coords(room: Room, face: str, points: np.ndarray) -> np.ndarray:
    origin, tu, tv = _face_geometry(room, face)
    rel = points - origin
    return np.stack([rel @ tu, rel @ tv], axis=-1)


def emitter_frame(room: Room, e: Emitter) -> tuple[np.ndarray, np.ndarray, float]:
    """World centre (3,), inward normal (3,) and area (m^2) of an emitter."""
    origin, tu, tv = _face_geometry(room, e.face)
    return origin + e.centre[0] * tu + e.centre[1] * tv, FACES[e.face][2], e.size[0] * e.size[1]


def _emitter_pixels(room: Room, e: Emitter, coords: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mask (...,) of the pixels on the emitter and their radiance (..., 3)."""
    rel = (coords - np.asarray(e.centre)) / np.asarray(e.size) + 0.5  # (0, 1) inside
    inside = np.all((rel > 0.0) & (rel < 1.0), axis=-1)
    radiance = np.broadcast_to(e.radiance, coords.shape[:-1] + (3,)).copy()
    if e.kind == "window":
        below = rel[..., 1] < e.horizon
        sky_gradient = 1.0 + 0.3 * np.clip((rel[..., 1] - e.horizon) / (1 - e.horizon), 0, 1)
        radiance *= sky_gradient[..., None]
        if e.ground_radiance is not None:
            radiance[below] = e.ground_radiance
        # Frame and mullions: a dark bar at the edges and between the panes.
        bar = 0.04
        frame = (np.minimum(rel, 1 - rel) < bar / np.asarray(e.size)).any(axis=-1)
        if e.mullions > 0:
            pane = (rel[..., 0] * (e.mullions + 1)) % 1.0
            frame |= np.minimum(pane, 1 - pane) * e.size[0] / (e.mullions + 1) < bar / 2
        inside &= ~frame
    return inside, radiance


def _direct_irradiance(room: Room, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(..., 3) irradiance on surfaces from every emitter and from sun through windows."""
    e_total = np.zeros(points.shape[:-1] + (3,))
    for e in room.emitters:
        centre, n_e, area = emitter_frame(room, e)
        rel = centre - points
        d2 = np.sum(rel**2, axis=-1)
        d = np.sqrt(d2) + 1e-9
        cos_s = np.clip(np.sum(rel * normals, axis=-1) / d, 0.0, 1.0)
        cos_e = np.clip(-(rel @ n_e) / d, 0.0, 1.0)
        # A disk of radius R on axis gives L pi R^2 / (d^2 + R^2): exact there, finite at 0.
        mean_radiance = np.asarray(e.radiance) * (1.0 - 0.5 * (e.kind == "window"))  # dim lower pane
        e_total += mean_radiance * (area * cos_s * cos_e / (d2 + area / np.pi))[..., None]
        if e.kind == "window" and room.sun_direction is not None:
            e_total += _sun_through_window(room, e, points, normals)
    return e_total


def _sun_through_window(room: Room, e: Emitter, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Irradiance of direct sun arriving through window ``e`` on each surface point."""
    sun = np.asarray(room.sun_direction, float)
    axis, side, n_e = FACES[e.face]
    if sun @ n_e >= 0:  # the sun is on the room's side of this wall: no light through it
        return 0.0
    origin, tu, tv = _face_geometry(room, e.face)
    s = (origin[axis] - points[..., axis]) / sun[axis]  # along the sun ray to the wall plane
    hit = points + s[..., None] * sun
    rel = (np.stack([(hit - origin) @ tu, (hit - origin) @ tv], -1) - np.asarray(e.centre)) / np.asarray(e.size) + 0.5
    through = (s > 1e-3) & np.all((rel > 0.02) & (rel < 0.98), axis=-1)
    cos_s = np.clip(normals @ sun, 0.0, 1.0)
    return np.asarray(room.sun_irradiance) * (through * cos_s)[..., None]


def _floor_texture(rng: np.random.Generator, room: Room, points: np.ndarray) -> np.ndarray:
    """(...,) multiplicative albedo variation of the floor pattern."""
    x, y = points[..., 0], points[..., 1]
    flat = np.stack([x, y, np.full_like(x, 0.3)], -1)
    if room.floor_pattern == "planks":
        width = rng.uniform(0.12, 0.22)
        plank = np.floor(y / width)
        shade = 1.0 + 0.18 * fractal_noise(
            rng, np.stack([plank * 0.917, plank * 0.31, np.zeros_like(plank)], -1), frequency=1.0, octaves=1
        )
        grain = 1.0 + 0.08 * fractal_noise(rng, flat * np.array([1.0, 12.0, 1.0]), frequency=2.0, octaves=3)
        seam = np.where(((y / width) % 1.0) < 0.04, 0.6, 1.0)
        return shade * grain * seam
    if room.floor_pattern == "tiles":
        size = rng.uniform(0.3, 0.6)
        fx, fy = (x / size) % 1.0, (y / size) % 1.0
        grout = (np.minimum(fx, 1 - fx) < 0.015) | (np.minimum(fy, 1 - fy) < 0.015)
        return np.where(grout, 0.55, 1.0) * (1.0 + 0.05 * fractal_noise(rng, flat, frequency=3.0, octaves=2))
    if room.floor_pattern == "carpet":
        return 1.0 + 0.12 * fractal_noise(rng, flat, frequency=6.0, octaves=4)
    return 1.0 + 0.04 * fractal_noise(rng, flat, frequency=1.0, octaves=3)


def render_room(rng: np.random.Generator, room: Room, directions: np.ndarray, solid_angles: np.ndarray) -> np.ndarray:
    """(H, W, 3) float64 radiance of the room seen from ``room.eye``."""
    points, face_idx = intersect(room, directions)
    normals = np.stack([FACES[n][2] for n in FACE_NAMES])[face_idx]

    albedo = np.zeros(points.shape)
    for i, name in enumerate(FACE_NAMES):
        mask = face_idx == i
        if name == "floor":
            albedo[mask] = room.floor_albedo
        elif name == "ceiling":
            albedo[mask] = room.ceiling_albedo
        elif name == room.accent_wall and room.accent_albedo is not None:
            albedo[mask] = room.accent_albedo
        else:
            albedo[mask] = room.wall_albedo
    floor = face_idx == FACE_NAMES.index("floor")
    albedo[floor] *= np.clip(_floor_texture(rng, room, points[floor]), 0.0, None)[..., None]
    # Walls are not perfectly flat paint: a faint large-scale mottling.
    albedo *= (1.0 + 0.04 * fractal_noise(rng, points, frequency=0.8, octaves=3))[..., None]
    albedo = np.clip(albedo, 0.0, 0.95)

    direct = albedo * _direct_irradiance(room, points, normals) / np.pi
    # Inter-reflection: every surface sees, on average, the mean surface radiance M;
    # repeated bounces sum a geometric series in the mean albedo.
    weights = np.broadcast_to(solid_angles, face_idx.shape)
    mean_direct = np.einsum("hwc,hw->c", direct, weights) / weights.sum()
    mean_albedo = float(np.clip(np.einsum("hwc,hw->", albedo, weights) / (3 * weights.sum()), 0.0, 0.9))
    radiance = direct + albedo * (mean_direct / (1.0 - mean_albedo))

    eye = np.asarray(room.eye, float)
    pixel_rad = np.pi / directions.shape[0]
    for e in room.emitters:
        on_face = face_idx == FACE_NAMES.index(e.face)
        coords = _face_coords(room, e.face, points[on_face])
        inside, emitted = _emitter_pixels(room, e, coords)
        centre, n_e, area = emitter_frame(room, e)
        to_centre = centre - eye
        d2 = float(to_centre @ to_centre)
        expected = area * max(float(-(to_centre @ n_e)) / np.sqrt(d2), 0.0) / d2  # steradians
        painted = float(np.sum(np.broadcast_to(solid_angles, face_idx.shape)[on_face][inside]))
        n_pixels = int(inside.sum())
        if n_pixels >= 40 or (n_pixels > 0 and 0.5 <= painted / max(expected, 1e-12) <= 2.0):
            # A few pixels misjudge a small emitter's solid angle: scale them so it carries
            # the light it should (big emitters are drawn exactly as they are).
            scale = 1.0 if n_pixels >= 40 else expected / painted
            block = radiance[on_face]
            block[inside] = emitted[inside] * scale
            radiance[on_face] = block
        else:
            # Too small for this resolution to draw as a rectangle: a disk of at least a
            # few pixels carrying the same light (irradiance at the eye) instead.
            radius = max(np.sqrt(expected / np.pi), 1.5 * pixel_rad)
            weights = disk_weights(directions, solid_angles, to_centre / np.sqrt(d2), radius, pixel_rad)
            radiance += weights[..., None] * (np.asarray(e.radiance) * expected)
    return radiance
