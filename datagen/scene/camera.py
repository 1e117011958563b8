"""Pinhole cameras: sampling one fixed camera per clip, projection, Blender's axes.

Conventions
-----------
World: right-handed, Z up, metres (docs/conventions.md). Camera axes are **OpenCV's**: x right,
y down, z forward (the optical axis); ``world_to_camera`` (4, 4) maps homogeneous
world points to camera points, ``p_cam = R @ p_world + t``.

Intrinsics: ``K = [[f_px, 0, cx], [0, f_px, cy], [0, 0, 1]]`` with square pixels,
``cx = W / 2``, ``cy = H / 2`` and a horizontal sensor fit,
``f_px = focal_length_mm / sensor_width_mm * W`` (Blender: ``sensor_fit='HORIZONTAL'``,
no lens shift).

Pixel coordinates are continuous: ``u`` to the right, ``v`` down from the top edge of
the image; the image spans ``[0, W] x [0, H]`` and pixel (column i, row j) covers
``[i, i+1) x [j, j+1)``, so its centre is at ``(i + 0.5, j + 0.5)``. A point on the
optical axis lands at ``(W/2, H/2)``, the corner between the four central pixels of
an even-sized image. This is Blender's convention too (Cycles samples pixel centres
at +0.5); bpy_extras' ``world_to_camera_view`` returns ``(u / W, 1 - v / H)`` because
its y runs up from the bottom.

Blender's camera object looks down its local **-Z** with local **+Y** up and +X right.
Its local axes are OpenCV's with y and z negated, so
``camera_to_world_blender = camera_to_world_opencv @ diag(1, -1, -1, 1)``; a point in
front of the camera has negative local z in Blender's frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from datagen.skeleton import JOINT_INDEX, NUM_JOINTS

if TYPE_CHECKING:
    from datagen.shards.schema import Camera as ShardCamera

WORLD_UP = np.array([0.0, 0.0, 1.0])

# OpenCV camera axes (x right, y down, z forward) -> Blender camera axes (x right, y up,
# z backward): negate y and z. Its own inverse.
OPENCV_TO_BLENDER_AXES = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass(frozen=True)
class CameraRanges:
    """Ranges a clip's camera is drawn from, and the framing rule it must satisfy.

    Distances and heights in metres, focal length and sensor width in millimetres,
    image size in pixels, angles in radians.
    """

    azimuth_rad: tuple[float, float] = (0.0, 2.0 * np.pi)  # about +Z from +X, world frame
    distance_m: tuple[float, float] = (3.0, 8.0)  # horizontal, from the clip's bbox centre
    height_m: tuple[float, float] = (0.5, 2.2)  # camera height above the floor (z)
    focal_length_mm: tuple[float, float] = (24.0, 85.0)  # drawn log-uniform
    sensor_width_mm: float = 36.0
    image_width: int = 512
    image_height: int = 512
    # Joints are points on the skeleton; the body surface and the top of the head stick
    # out by about this much, so each joint is padded by a cube of this half-size.
    body_padding_m: float = 0.15
    # The head joint sits ~0.19 m below the top of the skull: an extra point this far
    # beyond the head along neck->head (smpl24 clips only).
    head_top_m: float = 0.12
    margin_fraction: float = 0.05  # padded points stay this far (of W and H) from the edges
    min_body_height_fraction: float = 0.35  # padded body height on its tallest frame / H
    min_depth_m: float = 0.5  # every padded point at least this far in front of the lens
    max_attempts: int = 64

    def __post_init__(self) -> None:
        for name in ("distance_m", "height_m", "focal_length_mm", "azimuth_rad"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"CameraRanges.{name}: low {lo} > high {hi}")
        if self.distance_m[0] <= 0 or self.focal_length_mm[0] <= 0 or self.sensor_width_mm <= 0:
            raise ValueError("CameraRanges: distances, focal lengths and sensor width must be positive")
        if self.image_width <= 0 or self.image_height <= 0:
            raise ValueError(f"CameraRanges: bad image size {self.image_width}x{self.image_height}")
        if not 0 <= self.margin_fraction < 0.5:
            raise ValueError(f"CameraRanges.margin_fraction must be in [0, 0.5), got {self.margin_fraction}")


def focal_mm_to_pixels(focal_length_mm: float, sensor_width_mm: float, image_width: int) -> float:
    """Focal length in pixels for a horizontal sensor fit."""
    return float(focal_length_mm) / float(sensor_width_mm) * int(image_width)


def intrinsics_matrix(f_px: float, image_width: int, image_height: int) -> np.ndarray:
    """(3, 3) K with square pixels and the principal point at the image centre."""
    return np.array([[f_px, 0.0, image_width / 2.0], [0.0, f_px, image_height / 2.0], [0.0, 0.0, 1.0]])


def look_at_rotation(position: np.ndarray, target: np.ndarray, up: np.ndarray = WORLD_UP) -> np.ndarray:
    """(3, 3) world-to-camera rotation (OpenCV axes) of a camera at ``position`` aimed at ``target``.

    No roll: the camera's x axis stays horizontal (perpendicular to ``up``), so the
    image's vertical is the world's vertical; pitch follows from the aim.
    """
    forward = np.asarray(target, float) - np.asarray(position, float)
    norm = np.linalg.norm(forward)
    if norm < 1e-9:
        raise ValueError("look_at_rotation: position and target coincide")
    forward /= norm
    right = np.cross(forward, up)
    if np.linalg.norm(right) < 1e-6:
        raise ValueError("look_at_rotation: the view direction is parallel to the up vector")
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)  # completes x right, y down, z forward (right-handed)
    return np.stack([right, down, forward])  # rows: camera axes in world coordinates


def rigid_matrix(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """(3, 3) rotation and (3,) translation -> (4, 4) homogeneous transform."""
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = translation
    return m


def invert_rigid(matrix: np.ndarray) -> np.ndarray:
    """(..., 4, 4) rigid transforms -> their inverses (exact for rotation + translation)."""
    matrix = np.asarray(matrix, float)
    rot_t = np.swapaxes(matrix[..., :3, :3], -1, -2)
    out = np.zeros_like(matrix)
    out[..., :3, :3] = rot_t
    out[..., :3, 3] = -np.einsum("...ab,...b->...a", rot_t, matrix[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def opencv_to_blender_camera_to_world(world_to_camera: np.ndarray) -> np.ndarray:
    """(4, 4) world-to-camera in OpenCV axes -> (4, 4) Blender camera object's matrix_world."""
    return invert_rigid(world_to_camera) @ OPENCV_TO_BLENDER_AXES


def blender_camera_to_world_to_opencv(camera_to_world_blender: np.ndarray) -> np.ndarray:
    """(4, 4) Blender camera matrix_world (unit scale) -> (4, 4) world-to-camera in OpenCV axes."""
    return invert_rigid(np.asarray(camera_to_world_blender, float) @ OPENCV_TO_BLENDER_AXES)


@dataclass(frozen=True, eq=False)  # eq on arrays is ambiguous: compare matrices explicitly
class PinholeCamera:
    """A stationary pinhole camera.

    Attributes:
        intrinsics: (3, 3) K in pixels, principal point at the image centre.
        world_to_camera: (4, 4) world -> camera, OpenCV axes (x right, y down, z forward).
        image_width, image_height: pixels.
        focal_length_mm, sensor_width_mm: the lens in Blender's terms (horizontal fit);
            ``intrinsics[0, 0] == focal_length_mm / sensor_width_mm * image_width``.
    """

    intrinsics: np.ndarray
    world_to_camera: np.ndarray
    image_width: int
    image_height: int
    focal_length_mm: float
    sensor_width_mm: float = 36.0

    def __post_init__(self) -> None:
        k = np.array(self.intrinsics, dtype=np.float64)
        e = np.array(self.world_to_camera, dtype=np.float64)
        if k.shape != (3, 3) or e.shape != (4, 4):
            raise ValueError(
                f"PinholeCamera: intrinsics must be (3, 3) and world_to_camera (4, 4), got {k.shape} and {e.shape}"
            )
        rot = e[:3, :3]
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise ValueError("PinholeCamera: world_to_camera's rotation is not a proper rotation")
        k.setflags(write=False)
        e.setflags(write=False)
        object.__setattr__(self, "intrinsics", k)
        object.__setattr__(self, "world_to_camera", e)

    @classmethod
    def look_at(
        cls,
        position: np.ndarray,
        target: np.ndarray,
        focal_length_mm: float,
        image_width: int,
        image_height: int,
        sensor_width_mm: float = 36.0,
    ) -> PinholeCamera:
        """A camera at ``position`` (3,) metres aimed at ``target`` (3,), no roll."""
        position = np.asarray(position, float)
        rot = look_at_rotation(position, target)
        f_px = focal_mm_to_pixels(focal_length_mm, sensor_width_mm, image_width)
        return cls(
            intrinsics=intrinsics_matrix(f_px, image_width, image_height),
            world_to_camera=rigid_matrix(rot, -rot @ position),
            image_width=int(image_width),
            image_height=int(image_height),
            focal_length_mm=float(focal_length_mm),
            sensor_width_mm=float(sensor_width_mm),
        )

    @property
    def f_px(self) -> float:
        """Focal length in pixels."""
        return float(self.intrinsics[0, 0])

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) world -> camera rotation (OpenCV axes)."""
        return self.world_to_camera[:3, :3]

    @property
    def position(self) -> np.ndarray:
        """(3,) camera centre in world coordinates, metres."""
        return -self.rotation.T @ self.world_to_camera[:3, 3]

    @property
    def forward(self) -> np.ndarray:
        """(3,) unit optical axis in world coordinates."""
        return self.rotation[2].copy()

    def camera_to_world(self) -> np.ndarray:
        """(4, 4) camera (OpenCV axes) -> world."""
        return invert_rigid(self.world_to_camera)

    def camera_to_world_blender(self) -> np.ndarray:
        """(4, 4) the Blender camera object's ``matrix_world``.

        Blender's camera looks down its local -Z with +Y up, i.e. OpenCV's axes with y and
        z negated: ``camera_to_world() @ diag(1, -1, -1, 1)``.
        """
        return opencv_to_blender_camera_to_world(self.world_to_camera)

    def blender_lens(self) -> dict[str, float | int | str]:
        """The Blender camera data and render settings that reproduce these intrinsics."""
        return {
            "lens": self.focal_length_mm,
            "sensor_width": self.sensor_width_mm,
            "sensor_fit": "HORIZONTAL",
            "shift_x": 0.0,
            "shift_y": 0.0,
            "resolution_x": self.image_width,
            "resolution_y": self.image_height,
            "pixel_aspect_x": 1.0,
            "pixel_aspect_y": 1.0,
        }

    @classmethod
    def from_blender(
        cls,
        camera_to_world_blender: np.ndarray,
        lens_mm: float,
        sensor_width_mm: float,
        image_width: int,
        image_height: int,
    ) -> PinholeCamera:
        """The inverse of ``camera_to_world_blender`` + ``blender_lens`` (horizontal fit, no shift)."""
        f_px = focal_mm_to_pixels(lens_mm, sensor_width_mm, image_width)
        return cls(
            intrinsics=intrinsics_matrix(f_px, image_width, image_height),
            world_to_camera=blender_camera_to_world_to_opencv(camera_to_world_blender),
            image_width=int(image_width),
            image_height=int(image_height),
            focal_length_mm=float(lens_mm),
            sensor_width_mm=float(sensor_width_mm),
        )


def world_to_camera_points(camera: PinholeCamera, points: np.ndarray) -> np.ndarray:
    """(..., 3) world points, metres -> (..., 3) camera-frame points (OpenCV axes)."""
    points = np.asarray(points, float)
    return points @ camera.rotation.T + camera.world_to_camera[:3, 3]


def camera_to_world_points(camera: PinholeCamera, points_cam: np.ndarray) -> np.ndarray:
    """(..., 3) camera-frame points (OpenCV axes) -> (..., 3) world points, metres."""
    points_cam = np.asarray(points_cam, float)
    return (points_cam - camera.world_to_camera[:3, 3]) @ camera.rotation


def point_depths(camera: PinholeCamera, points: np.ndarray) -> np.ndarray:
    """(..., 3) world points -> (...,) depth along the optical axis (camera z), metres.

    Positive in front of the camera. This is z-depth, not the distance to the lens
    (Blender's Depth pass stores the distance along the ray, not this).
    """
    return world_to_camera_points(camera, points)[..., 2]


def project_points(camera: PinholeCamera, points: np.ndarray) -> np.ndarray:
    """(..., 3) world points, metres -> (..., 2) pixel coordinates (u right, v down).

    Continuous coordinates with pixel centres at integer + 0.5 (see the module
    docstring). Points behind the camera (depth <= 0) give non-finite or mirrored
    values: check ``point_depths`` first.
    """
    p = world_to_camera_points(camera, points)
    k = camera.intrinsics
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
    return np.stack([k[0, 0] * x + k[0, 2], k[1, 1] * y + k[1, 2]], axis=-1)


def in_view_mask(camera: PinholeCamera, points: np.ndarray, margin_px: float = 0.0) -> np.ndarray:
    """(..., 3) world points -> (...,) bool: in front of the camera and inside the image.

    Only the frustum; occlusion is not considered.
    """
    uv = project_points(camera, points)
    depth = point_depths(camera, points)
    with np.errstate(invalid="ignore"):
        return (
            (depth > 0)
            & (uv[..., 0] >= margin_px)
            & (uv[..., 0] <= camera.image_width - margin_px)
            & (uv[..., 1] >= margin_px)
            & (uv[..., 1] <= camera.image_height - margin_px)
        )


def extrinsics_per_frame(camera: PinholeCamera, num_frames: int) -> np.ndarray:
    """(T, 4, 4) world-to-camera per frame: the stationary camera's matrix repeated."""
    return np.broadcast_to(camera.world_to_camera, (int(num_frames), 4, 4)).copy()


def to_shard_camera(camera: PinholeCamera, num_frames: int) -> ShardCamera:
    """The shard's camera record (intrinsics, per-frame extrinsics, image size)."""
    from datagen.shards.schema import Camera as ShardCamera  # the shard stack (h5py) only when asked

    return ShardCamera(
        intrinsics=np.array(camera.intrinsics),
        extrinsics_world_to_camera=extrinsics_per_frame(camera, num_frames),
        image_width=camera.image_width,
        image_height=camera.image_height,
    )


# --- sampling -----------------------------------------------------------------------


def _framing_points(subject_positions: np.ndarray, head_top_m: float) -> np.ndarray:
    """(T, J, 3) joint positions -> (T, J', 3) the points the framing rule keeps in view.

    For smpl24 clips a head-top point beyond the head joint is added.
    """
    if subject_positions.shape[1] != NUM_JOINTS or head_top_m <= 0:
        return subject_positions
    head = subject_positions[:, JOINT_INDEX["head"]]
    up = head - subject_positions[:, JOINT_INDEX["neck"]]
    up /= np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-9)
    return np.concatenate([subject_positions, (head + head_top_m * up)[:, None]], axis=1)


def focal_px_interval(
    rotation: np.ndarray, position: np.ndarray, points: np.ndarray, ranges: CameraRanges
) -> tuple[float, float]:
    """The focal lengths (pixels) that satisfy the framing rule for one camera pose.

    ``points`` (T, N, 3) world. Each point is padded by a camera-aligned cube of
    half-size ``body_padding_m``; the cube's projection contains that of the sphere of
    the same radius. Returns ``(f_min, f_max)``; the pose is infeasible when
    ``f_min > f_max`` (also returned as ``(inf, 0)`` when a padded point is too close
    to or behind the camera).

    - in view with margin: every padded point's ``|u - cx| <= (1/2 - margin) W`` and
      ``|v - cy| <= (1/2 - margin) H``. ``u - cx = f x / z`` scales with f, so this is
      ``f <= f_max``.
    - not tiny: on the frame where the body (joints and head top, unpadded) is
      tallest in the image, its height ``>= min_body_height_fraction * H``, i.e.
      ``f >= f_min``.
    """
    r = ranges.body_padding_m
    p = (points - position) @ rotation.T  # (T, N, 3) camera frame
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    near = z - r
    if np.min(near) < ranges.min_depth_m:
        return np.inf, 0.0
    # Extreme normalised coordinates of each padded cube (nearest face, outer edge).
    a = (np.abs(x) + r) / near
    b = (np.abs(y) + r) / near
    half_w = (0.5 - ranges.margin_fraction) * ranges.image_width
    half_h = (0.5 - ranges.margin_fraction) * ranges.image_height
    f_max = min(half_w / np.max(a), half_h / np.max(b))
    # Size from the unpadded points (joints + head top), so "not tiny" is not flattered
    # by the padding: the image height per frame, in units of f.
    height = np.max(y / z, axis=1) - np.min(y / z, axis=1)
    f_min = ranges.min_body_height_fraction * ranges.image_height / max(float(np.max(height)), 1e-12)
    return float(f_min), float(f_max)


def _pose(target: np.ndarray, azimuth: float, distance: float, height: float) -> tuple[np.ndarray, np.ndarray]:
    position = np.array([target[0] + distance * np.cos(azimuth), target[1] + distance * np.sin(azimuth), height])
    return position, look_at_rotation(position, target)


def sample_camera(rng: np.random.Generator, ranges: CameraRanges, subject_positions: np.ndarray) -> PinholeCamera:
    """One stationary camera for a whole clip, aimed at the subject and framing it throughout.

    Args:
        rng: the only source of randomness; the same generator state gives the same camera.
        ranges: the sampling ranges and the framing rule.
        subject_positions: (T, J, 3) world joint positions of the clip, metres.

    The placement rule:

    1. target = centre of the axis-aligned bounding box of every joint over every frame.
    2. azimuth ~ uniform over ``ranges.azimuth_rad`` (the full circle by default), about
       +Z from +X in the world frame; drawn once, never resampled, so it stays uniform.
    3. Per attempt: horizontal distance ~ U(distance_m) from the target, camera height
       ~ U(height_m) above the floor, focal ~ log-uniform(focal_length_mm). The camera
       looks at the target with no roll (pitch follows from the height difference).
    4. For that pose the focal lengths meeting the framing rule form an interval
       (``focal_px_interval``: every padded joint, plus a head-top point, inside the
       image with the margin on every frame; the unpadded body's image height on its
       tallest frame at least ``min_body_height_fraction`` of H). Intersected with the lens
       range; if non-empty, the drawn focal is clamped into it and the camera is done.
    5. Otherwise draw again (up to ``max_attempts``), then scan a deterministic grid of
       distances and heights at the same azimuth. If no pose meets both rules (a clip
       that travels far), staying in view wins over size: the in-view pose and focal
       that make the body biggest. ``ValueError`` if nothing keeps the clip in view.
    """
    positions = np.asarray(subject_positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[-1] != 3 or positions.shape[0] == 0:
        raise ValueError(f"subject_positions must be (T, J, 3) with T >= 1, got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise ValueError("subject_positions contains non-finite values")
    points = _framing_points(positions, ranges.head_top_m)
    flat = points.reshape(-1, 3)
    target = 0.5 * (flat.min(axis=0) + flat.max(axis=0))

    width = ranges.image_width
    lens_lo = focal_mm_to_pixels(ranges.focal_length_mm[0], ranges.sensor_width_mm, width)
    lens_hi = focal_mm_to_pixels(ranges.focal_length_mm[1], ranges.sensor_width_mm, width)
    azimuth = float(rng.uniform(*ranges.azimuth_rad)) % (2.0 * np.pi)

    def make(position: np.ndarray, rot: np.ndarray, f_px: float) -> PinholeCamera:
        return PinholeCamera(
            intrinsics=intrinsics_matrix(f_px, width, ranges.image_height),
            world_to_camera=rigid_matrix(rot, -rot @ position),
            image_width=width,
            image_height=ranges.image_height,
            focal_length_mm=f_px / width * ranges.sensor_width_mm,
            sensor_width_mm=ranges.sensor_width_mm,
        )

    def attempt(distance: float, height: float, f_px: float) -> tuple[PinholeCamera | None, float]:
        """The camera if this pose meets both rules, else None; plus the pose's size score
        (the largest in-view focal over the smallest big-enough one; -1 if never in view)."""
        position, rot = _pose(target, azimuth, distance, height)
        f_min, f_max = focal_px_interval(rot, position, points, ranges)
        hi = min(f_max, lens_hi)
        if hi < lens_lo:
            return None, -1.0
        lo = max(f_min, lens_lo)
        if lo > hi:
            return None, hi / f_min
        return make(position, rot, float(np.clip(f_px, lo, hi))), hi / f_min

    log_lens = np.log([lens_lo, lens_hi])
    for _ in range(ranges.max_attempts):
        distance = float(rng.uniform(*ranges.distance_m))
        height = float(rng.uniform(*ranges.height_m))
        f_px = float(np.exp(rng.uniform(*log_lens)))
        camera, _ = attempt(distance, height, f_px)
        if camera is not None:
            return camera
    # The random draws kept missing a narrow feasible region (or there is none): scan
    # a grid at the same azimuth, keeping the last drawn focal as the preference.
    best: tuple[float, float, float] | None = None  # (score, distance, height)
    for distance in np.linspace(*ranges.distance_m, 24):
        for height in np.linspace(*ranges.height_m, 8):
            camera, score = attempt(float(distance), float(height), f_px)
            if camera is not None:
                return camera
            if score > 0 and (best is None or score > best[0]):
                best = (score, float(distance), float(height))
    if best is not None:
        # Too far-travelling a clip to be both in view and big: staying in view wins,
        # with the pose and the focal (the longest in view) that make the body biggest.
        position, rot = _pose(target, azimuth, best[1], best[2])
        _, f_max = focal_px_interval(rot, position, points, ranges)
        return make(position, rot, min(f_max, lens_hi))
    extent = flat.max(axis=0) - flat.min(axis=0)
    raise ValueError(
        f"sample_camera: no camera within {ranges} keeps this clip in view (bounding box "
        f"{extent[0]:.2f} x {extent[1]:.2f} x {extent[2]:.2f} m) at azimuth {np.degrees(azimuth):.1f} deg"
    )
