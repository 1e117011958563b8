"""Pinhole cameras: a clip's camera (one lens, a pose per frame), projection, Blender's axes,
and the sampler that frames a clip like real footage.

Conventions
-----------
World: right-handed, Z up, metres (docs/conventions.md). Camera axes are **OpenCV's**: x right,
y down, z forward (the optical axis); ``world_to_camera`` (4, 4) maps homogeneous
world points to camera points, ``p_cam = R @ p_world + t``.

Intrinsics: ``K = [[f_px, 0, cx], [0, f_px, cy], [0, 0, 1]]`` with square pixels,
``cx = W / 2``, ``cy = H / 2`` and a horizontal sensor fit,
``f_px = focal_length_mm / sensor_width_mm * W`` (Blender: ``sensor_fit='HORIZONTAL'``,
no lens shift). Lenses are **full-frame equivalent by the horizontal field of view**:
the image width spans the 36 mm width of a full-frame sensor whatever the aspect ratio,
so a 16:9 frame is a full-frame camera's video crop (36 x 20.25 mm), and a 4:3 or square
frame of the same focal length sees the same width and more height.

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

A clip's camera is a ``CameraTrack``: one lens and image size, and a world-to-camera
matrix per frame. A fixed camera repeats frame 0's matrix; a handheld one
(``datagen.scene.handheld``) turns slowly about its centre.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from datagen.scene.handheld import drift_angles, drift_rotations
from datagen.skeleton import JOINT_INDEX, NUM_JOINTS

if TYPE_CHECKING:
    from datagen.shards.schema import Camera as ShardCamera

WORLD_UP = np.array([0.0, 0.0, 1.0])

# OpenCV camera axes (x right, y down, z forward) -> Blender camera axes (x right, y up,
# z backward): negate y and z. Its own inverse.
OPENCV_TO_BLENDER_AXES = np.diag([1.0, -1.0, -1.0, 1.0])

# The body parts a partly-out clip lets leave the frame, and what must stay in view then.
OUT_OF_FRAME_PARTS = {
    "feet": ("left_ankle", "right_ankle", "left_foot", "right_foot"),
    "hands": ("left_wrist", "right_wrist", "left_hand", "right_hand"),
}
CORE_JOINTS = ("pelvis", "left_hip", "right_hip", "spine1", "spine2", "spine3", "neck", "head")


@dataclass(frozen=True)
class CameraRanges:
    """Ranges a clip's camera is drawn from, and the framing rule it must satisfy.

    Distances and heights in metres, focal length and sensor width in millimetres,
    image size in pixels, angles in radians, fractions of the image height. The defaults
    give **one fixed camera with the whole body in view**: ``partly_out_probability`` and
    ``handheld_probability`` are 0.
    """

    azimuth_rad: tuple[float, float] = (0.0, 2.0 * np.pi)  # about +Z from +X, world frame
    # Bounds on the horizontal distance from the clip's bbox centre: the distance itself
    # follows from the drawn lens and person size.
    distance_m: tuple[float, float] = (1.0, 40.0)
    height_m: tuple[float, float] = (0.3, 2.5)  # camera height above the floor (z)
    focal_length_mm: tuple[float, float] = (18.0, 85.0)  # drawn log-uniform, full-frame equivalent (horizontal)
    sensor_width_mm: float = 36.0
    image_width: int = 512
    image_height: int = 512
    # Sizes a clip's image is drawn from, uniformly per clip; empty: (image_width, image_height).
    image_sizes: tuple[tuple[int, int], ...] = ()
    # The person's image height (the padded body on its tallest frame) over the image
    # height, drawn uniformly per clip.
    person_height_fraction: tuple[float, float] = (0.3, 0.95)
    # The chance a clip is framed with its feet or hands leaving the image, and how far
    # (of the image height) the part's outermost joint goes past the edge.
    partly_out_probability: float = 0.0
    partly_out_fraction: tuple[float, float] = (0.02, 0.2)
    # The chance a clip's camera is handheld (a slow drift about its centre), and the
    # drift's largest tilt and pan (roll: half of it).
    handheld_probability: float = 0.0
    handheld_amplitude_rad: float = np.radians(1.0)
    # Joints are points on the skeleton; the body surface (skull, heels, fingertips,
    # shoulders) sticks out by about this much, so each joint is padded by a cube of this
    # half-size: the padded body is roughly what the image shows.
    body_padding_m: float = 0.10
    # The head joint sits ~0.19 m below the top of the skull: an extra point this far
    # beyond the head along neck->head (smpl24 clips only), padded like the joints.
    head_top_m: float = 0.12
    margin_fraction: float = 0.02  # padded points kept in view stay this far (of W and H) from the edges
    min_depth_m: float = 0.5  # every padded point at least this far in front of the lens
    max_attempts: int = 32

    def __post_init__(self) -> None:
        for name in ("distance_m", "height_m", "focal_length_mm", "azimuth_rad", "person_height_fraction"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ValueError(f"CameraRanges.{name}: low {lo} > high {hi}")
        if self.distance_m[0] <= 0 or self.focal_length_mm[0] <= 0 or self.sensor_width_mm <= 0:
            raise ValueError("CameraRanges: distances, focal lengths and sensor width must be positive")
        for w, h in self.sizes:
            if w <= 0 or h <= 0:
                raise ValueError(f"CameraRanges: bad image size {w}x{h}")
        if not 0 <= self.margin_fraction < 0.5:
            raise ValueError(f"CameraRanges.margin_fraction must be in [0, 0.5), got {self.margin_fraction}")
        lo, hi = self.person_height_fraction
        if not (0 < lo and hi <= 1 - 2 * self.margin_fraction):
            raise ValueError(
                f"CameraRanges.person_height_fraction {self.person_height_fraction}: allowed within "
                f"(0, {1 - 2 * self.margin_fraction:g}] (the image height less the margins)"
            )
        for name in ("partly_out_probability", "handheld_probability"):
            if not 0 <= getattr(self, name) <= 1:
                raise ValueError(f"CameraRanges.{name} must be in [0, 1], got {getattr(self, name)}")
        lo, hi = self.partly_out_fraction
        if not 0 < lo <= hi:
            raise ValueError(f"CameraRanges.partly_out_fraction {self.partly_out_fraction}: allowed 0 < low <= high")
        if not 0 <= self.handheld_amplitude_rad <= 0.2:
            raise ValueError(
                f"CameraRanges.handheld_amplitude_rad must be in [0, 0.2], got {self.handheld_amplitude_rad}"
            )

    @property
    def sizes(self) -> tuple[tuple[int, int], ...]:
        """The image sizes (width, height) a clip is drawn from."""
        return tuple(tuple(s) for s in self.image_sizes) or ((self.image_width, self.image_height),)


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


@dataclass(frozen=True, eq=False)  # eq on arrays is ambiguous: compare matrices explicitly
class CameraTrack:
    """A clip's camera: one lens and image size, and a pose per frame.

    Attributes:
        camera: the lens, the image size and frame 0's pose.
        world_to_camera: (T, 4, 4) world -> camera per frame, OpenCV axes; frame 0 is
            ``camera.world_to_camera``, and every frame is for a fixed camera.
        out_of_frame: which part the framing lets leave the image: "" (none: the whole
            padded body is in view on every frame), "feet" or "hands".
        person_height_fraction: the padded body's image height on its tallest frame over
            the image height (``person_height_px``), NaN when not recorded.
    """

    camera: PinholeCamera
    world_to_camera: np.ndarray
    out_of_frame: str = ""
    person_height_fraction: float = float("nan")

    def __post_init__(self) -> None:
        e = np.array(self.world_to_camera, dtype=np.float64)
        if e.ndim != 3 or e.shape[1:] != (4, 4) or len(e) == 0:
            raise ValueError(f"CameraTrack: world_to_camera must be (T, 4, 4) with T >= 1, got {e.shape}")
        rot = e[:, :3, :3]
        if not np.allclose(rot @ np.swapaxes(rot, 1, 2), np.eye(3), atol=1e-6) or np.any(np.linalg.det(rot) < 0):
            raise ValueError("CameraTrack: a frame's world_to_camera rotation is not a proper rotation")
        if not np.allclose(e[0], self.camera.world_to_camera, atol=1e-9):
            raise ValueError("CameraTrack: frame 0 must be the camera's own pose (camera.world_to_camera)")
        if self.out_of_frame not in ("", *OUT_OF_FRAME_PARTS):
            raise ValueError(
                f"CameraTrack.out_of_frame {self.out_of_frame!r}: allowed '', {', '.join(OUT_OF_FRAME_PARTS)}"
            )
        e.setflags(write=False)
        object.__setattr__(self, "world_to_camera", e)

    @classmethod
    def fixed(cls, camera: PinholeCamera, num_frames: int, **framing) -> CameraTrack:
        """A camera that does not move over ``num_frames`` frames."""
        return cls(camera, extrinsics_per_frame(camera, num_frames), **framing)

    @property
    def num_frames(self) -> int:
        return len(self.world_to_camera)

    @property
    def intrinsics(self) -> np.ndarray:
        return self.camera.intrinsics

    @property
    def image_width(self) -> int:
        return self.camera.image_width

    @property
    def image_height(self) -> int:
        return self.camera.image_height

    @property
    def is_fixed(self) -> bool:
        """Whether every frame has frame 0's pose."""
        return bool(np.all(self.world_to_camera == self.world_to_camera[0]))

    def frame(self, t: int) -> PinholeCamera:
        """The camera as it is on frame ``t``."""
        return replace(self.camera, world_to_camera=self.world_to_camera[t])

    def camera_points(self, points: np.ndarray) -> np.ndarray:
        """(T, ..., 3) world points per frame -> (T, ..., 3) camera-frame points (OpenCV axes) of each frame."""
        points = np.asarray(points, dtype=np.float64)
        if len(points) != self.num_frames:
            raise ValueError(f"CameraTrack: {len(points)} frames of points for a {self.num_frames}-frame camera")
        e = self.world_to_camera
        shape = (self.num_frames,) + (1,) * (points.ndim - 2) + (3,)
        return np.einsum("tab,t...b->t...a", e[:, :3, :3], points) + e[:, :3, 3].reshape(shape)

    def depths(self, points: np.ndarray) -> np.ndarray:
        """(T, ..., 3) world points -> (T, ...) z-depth along each frame's optical axis, metres."""
        return self.camera_points(points)[..., 2]

    def project(self, points: np.ndarray) -> np.ndarray:
        """(T, ..., 3) world points -> (T, ..., 2) pixels, frame t through frame t's pose.

        As ``project_points``: check the depths first for points that may be behind the camera.
        """
        p = self.camera_points(points)
        k = self.intrinsics
        with np.errstate(divide="ignore", invalid="ignore"):
            x, y = p[..., 0] / p[..., 2], p[..., 1] / p[..., 2]
        return np.stack([k[0, 0] * x + k[0, 2], k[1, 1] * y + k[1, 2]], axis=-1)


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


def extrinsics_per_frame(camera: PinholeCamera | CameraTrack, num_frames: int) -> np.ndarray:
    """(T, 4, 4) world-to-camera per frame: a stationary camera's matrix repeated, a track's own."""
    if isinstance(camera, CameraTrack):
        if camera.num_frames != int(num_frames):
            raise ValueError(f"extrinsics_per_frame: a {camera.num_frames}-frame camera asked for {num_frames} frames")
        return np.array(camera.world_to_camera)
    return np.broadcast_to(camera.world_to_camera, (int(num_frames), 4, 4)).copy()


def to_shard_camera(camera: PinholeCamera | CameraTrack, num_frames: int | None = None) -> ShardCamera:
    """The shard's camera record (intrinsics, per-frame extrinsics, image size).

    A ``PinholeCamera`` needs ``num_frames``; a ``CameraTrack`` brings its own frames.
    """
    from datagen.shards.schema import Camera as ShardCamera  # the shard stack (h5py) only when asked

    if num_frames is None:
        if not isinstance(camera, CameraTrack):
            raise ValueError("to_shard_camera: a PinholeCamera needs num_frames")
        num_frames = camera.num_frames
    return ShardCamera(
        intrinsics=np.array(camera.intrinsics),
        extrinsics_world_to_camera=extrinsics_per_frame(camera, num_frames),
        image_width=camera.image_width,
        image_height=camera.image_height,
    )


# --- sampling -----------------------------------------------------------------------


def _framing_points(subject_positions: np.ndarray, head_top_m: float) -> np.ndarray:
    """(T, J, 3) joint positions -> (T, J', 3) the points the framing rule keeps in view.

    For smpl24 clips a head-top point beyond the head joint is added (the last point).
    """
    if subject_positions.shape[1] != NUM_JOINTS or head_top_m <= 0:
        return subject_positions
    head = subject_positions[:, JOINT_INDEX["head"]]
    up = head - subject_positions[:, JOINT_INDEX["neck"]]
    up /= np.maximum(np.linalg.norm(up, axis=-1, keepdims=True), 1e-9)
    return np.concatenate([subject_positions, (head + head_top_m * up)[:, None]], axis=1)


def padded_boxes(
    rotations: np.ndarray, centres: np.ndarray, points: np.ndarray, pad: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each padded point's image box in normalised image coordinates, and its nearest depth.

    rotations (T, 3, 3) world -> camera per frame (OpenCV axes), centres (T, 3) or (3,)
    the camera centre, points (T, N, 3) world, pad the half-size of the camera-aligned
    cube around each point, metres. Returns ``lo`` and ``hi`` (T, N, 2): the smallest and
    largest ``(x / z, y / z)`` over the cube's corners (the bounding box of its
    projection; pixels are ``f * that + (cx, cy)``), and ``near`` (T, N): the cube's
    nearest depth. Boxes are meaningful only where ``near > 0``.
    """
    centres = np.asarray(centres, dtype=np.float64).reshape(-1, 1, 3)
    p = (points - centres) @ np.swapaxes(rotations, -1, -2)  # (T, N, 3) camera frame
    near = p[..., 2] - pad
    xy, z = p[..., :2], p[..., 2:]
    # Over the cube, a / z is largest at a + pad over the nearest face when a + pad >= 0,
    # else over the farthest one; the smallest likewise with a - pad.
    with np.errstate(divide="ignore", invalid="ignore"):
        hi = (xy + pad) / np.where(xy + pad >= 0, z - pad, z + pad)
        lo = (xy - pad) / np.where(xy - pad <= 0, z - pad, z + pad)
    return lo, hi, near


def _height_norm(lo: np.ndarray, hi: np.ndarray) -> float:
    """The padded body's image height on its tallest frame, in units of the focal length."""
    return float(np.max(hi[..., 1].max(axis=1) - lo[..., 1].min(axis=1)))


def _in_view_focal(lo: np.ndarray, hi: np.ndarray, width: int, height: int, margin: float) -> float:
    """The longest focal (pixels) that keeps every box inside the image with the margin."""
    x = max(float(np.max(np.abs(lo[..., 0]))), float(np.max(np.abs(hi[..., 0]))), 1e-12)
    y = max(float(np.max(np.abs(lo[..., 1]))), float(np.max(np.abs(hi[..., 1]))), 1e-12)
    return min((0.5 - margin) * width / x, (0.5 - margin) * height / y)


def person_height_px(track: CameraTrack, subject_positions: np.ndarray, ranges: CameraRanges) -> float:
    """The person's image height in pixels: the padded body (joints and head top, each grown
    by ``ranges.body_padding_m``) on its tallest frame, through each frame's pose.

    subject_positions (T, J, 3) world joints, metres; the vertical extent of the box
    around each padded point's projection, over the frame's points.
    """
    points = _framing_points(np.asarray(subject_positions, dtype=np.float64), ranges.head_top_m)
    e = track.world_to_camera
    rotations = e[:, :3, :3]
    centres = -np.einsum("tba,tb->ta", rotations, e[:, :3, 3])
    lo, hi, _ = padded_boxes(rotations, centres, points, ranges.body_padding_m)
    return track.camera.f_px * _height_norm(lo, hi)


_EDGES = ("left", "right", "top", "bottom")


def _edge_extent(uv: np.ndarray, edge: str) -> float:
    """How far (normalised) the farthest of ``uv`` (..., 2) reaches towards ``edge`` from the centre."""
    axis, sign = {"left": (0, -1.0), "right": (0, 1.0), "top": (1, -1.0), "bottom": (1, 1.0)}[edge]
    return float(np.max(sign * uv[..., axis]))


def _aimed(rotation: np.ndarray, edge: str, angle: float) -> np.ndarray:
    """(3, 3) ``rotation`` turned by ``angle`` so the image content moves towards ``edge``.

    Tilting turns about the camera's x axis (horizontal: no roll); panning about the
    world's vertical (no roll either).
    """
    if edge in ("top", "bottom"):
        a = angle if edge == "top" else -angle
        tilt = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(a), -np.sin(a)], [0.0, np.sin(a), np.cos(a)]])
        return tilt @ rotation
    a = -angle if edge == "right" else angle
    c, s = np.cos(a), np.sin(a)
    pan = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])  # world turn about +Z
    return rotation @ pan


class _Framer:
    """One clip's framing problem: its points, target, azimuth, drift and image size."""

    def __init__(
        self,
        ranges: CameraRanges,
        points: np.ndarray,
        target: np.ndarray,
        azimuth: float,
        drift: np.ndarray,
        size: tuple[int, int],
    ):
        self.ranges, self.points, self.target, self.azimuth, self.drift = ranges, points, target, azimuth, drift
        self.width, self.height = size
        smpl = points.shape[1] == NUM_JOINTS + 1
        self.core = [JOINT_INDEX[n] for n in CORE_JOINTS] + [NUM_JOINTS] if smpl else []
        self.parts = {k: [JOINT_INDEX[n] for n in names] for k, names in OUT_OF_FRAME_PARTS.items()} if smpl else {}
        flat = points.reshape(-1, 3)
        self.body_height_m = float(flat[:, 2].max() - flat[:, 2].min()) + 2 * ranges.body_padding_m

    def pose(self, distance: float, height: float) -> tuple[np.ndarray, np.ndarray]:
        """(3,) camera centre and (3, 3) rotation aimed at the target from ``distance``, ``height``."""
        t = self.target
        centre = np.array([t[0] + distance * np.cos(self.azimuth), t[1] + distance * np.sin(self.azimuth), height])
        return centre, look_at_rotation(centre, t)

    def boxes(self, rotation: np.ndarray, centre: np.ndarray):
        """``padded_boxes`` of every point through ``drift @ rotation`` per frame."""
        return padded_boxes(self.drift @ rotation, centre, self.points, self.ranges.body_padding_m)

    def distance_for(self, height: float, fraction: float, f_px: float) -> float:
        """The distance (within range) at which the person is ``fraction`` of the image height with ``f_px``.

        The image height falls roughly as 1 / distance: a few fixed-point steps.
        """
        lo_d, hi_d = self.ranges.distance_m
        want = fraction * self.height / f_px  # the height in units of the focal length
        distance = float(np.clip(self.body_height_m / want, lo_d, hi_d))
        for _ in range(8):
            centre, rotation = self.pose(distance, height)
            lo, hi, near = self.boxes(rotation, centre)
            if np.min(near) < self.ranges.min_depth_m:
                step = min(distance * 1.5, hi_d)
            else:
                step = float(np.clip(distance * _height_norm(lo, hi) / want, lo_d, hi_d))
            if abs(step - distance) <= 1e-3 * distance:
                return step
            distance = step
        return distance

    def camera(self, rotation: np.ndarray, centre: np.ndarray, f_px: float, part: str, fraction: float) -> CameraTrack:
        rotations = self.drift @ rotation
        tracks = np.zeros((len(rotations), 4, 4))
        tracks[:, :3, :3] = rotations
        tracks[:, :3, 3] = -rotations @ centre
        tracks[:, 3, 3] = 1.0
        sensor = self.ranges.sensor_width_mm
        camera = PinholeCamera(
            intrinsics=intrinsics_matrix(f_px, self.width, self.height),
            world_to_camera=tracks[0],
            image_width=self.width,
            image_height=self.height,
            focal_length_mm=f_px / self.width * sensor,
            sensor_width_mm=sensor,
        )
        return CameraTrack(camera, tracks, out_of_frame=part, person_height_fraction=fraction)

    def whole(
        self, height: float, fraction: float, f_pref: float, lens: tuple[float, float]
    ) -> tuple[CameraTrack | None, CameraTrack | None]:
        """The whole padded body in view on every frame at ``fraction`` of the image height, or None;
        and, when the body cannot be that big here, the in-view camera with the biggest body
        this pose allows (None when none is in view), for a clip that fits no attempt."""
        distance = self.distance_for(height, fraction, f_pref)
        centre, rotation = self.pose(distance, height)
        lo, hi, near = self.boxes(rotation, centre)
        if np.min(near) < self.ranges.min_depth_m:
            return None, None
        norm = _height_norm(lo, hi)
        f_px = fraction * self.height / norm
        in_view = _in_view_focal(lo, hi, self.width, self.height, self.ranges.margin_fraction)
        if lens[0] * (1 - 1e-9) <= f_px <= lens[1] * (1 + 1e-9) and f_px <= in_view:
            return self.camera(rotation, centre, f_px, "", fraction), None
        f_px = min(f_px, in_view, lens[1])
        if f_px < lens[0]:
            return None, None
        return None, self.camera(rotation, centre, f_px, "", f_px * norm / self.height)

    def partly_out(
        self, height: float, fraction: float, f_pref: float, lens: tuple[float, float], part: str, overflow: float
    ) -> CameraTrack | None:
        """The body at ``fraction`` of the image height with ``part``'s outermost joint ``overflow``
        (of the image height) past an edge on some frame, the core (head and torso) in view; or None."""
        if not self.parts:
            return None
        distance = self.distance_for(height, fraction, f_pref)
        centre, base = self.pose(distance, height)
        lo, hi, near = self.boxes(base, centre)
        if np.min(near) < self.ranges.min_depth_m:
            return None
        f_px = fraction * self.height / _height_norm(lo, hi)
        want_px = overflow * self.height
        joints = self.parts[part]

        def part_uv(rotation: np.ndarray) -> np.ndarray:
            p = np.einsum("tab,tnb->tna", self.drift @ rotation, self.points[:, joints] - centre)
            return p[..., :2] / p[..., 2:]

        half = {"left": self.width / 2, "right": self.width / 2, "top": self.height / 2, "bottom": self.height / 2}
        if part == "feet":
            edge = "bottom"
        else:
            # The edge the hands lead the core towards the most: pushing them out there keeps the core in.
            uv = part_uv(base)
            leads = {e: _edge_extent(uv, e) - max(_edge_extent(lo[:, self.core], e), _edge_extent(hi[:, self.core], e))
                     for e in ("left", "right", "top")}  # fmt: skip
            edge = max(leads, key=leads.get)
            across = self.height if edge == "top" else self.width  # the margin is a fraction of that side
            room = leads[edge] * f_px - self.ranges.margin_fraction * across - 1.0
            want_px = min(want_px, room)
            if want_px < 1.0:
                return None

        def overflow_px(angle: float, f: float) -> float:
            return f * _edge_extent(part_uv(_aimed(base, edge, angle)), edge) - half[edge]

        lo_a, hi_a = 0.0, 0.7
        if overflow_px(hi_a, f_px) < want_px:
            return None
        for _ in range(30):
            mid = 0.5 * (lo_a + hi_a)
            lo_a, hi_a = (mid, hi_a) if overflow_px(mid, f_px) < want_px else (lo_a, mid)
        rotation = _aimed(base, edge, hi_a)
        lo, hi, near = self.boxes(rotation, centre)
        if np.min(near) < self.ranges.min_depth_m:
            return None
        # The turn changes the body's image height a little: the focal is set for the size again.
        f_px = fraction * self.height / _height_norm(lo, hi)
        if not lens[0] * (1 - 1e-9) <= f_px <= lens[1] * (1 + 1e-9):
            return None
        core_f = _in_view_focal(
            lo[:, self.core], hi[:, self.core], self.width, self.height, self.ranges.margin_fraction
        )
        if f_px > core_f or overflow_px(hi_a, f_px) < 1.0:
            return None
        return self.camera(rotation, centre, f_px, part, fraction)

    def biggest_in_view(self, fraction: float, lens: tuple[float, float]) -> CameraTrack | None:
        """On a grid of distances and heights, the whole-body camera with the biggest person up to ``fraction``."""
        best = None
        for distance in np.linspace(*self.ranges.distance_m, 24):
            for height in np.linspace(*self.ranges.height_m, 8):
                centre, rotation = self.pose(float(distance), float(height))
                lo, hi, near = self.boxes(rotation, centre)
                if np.min(near) < self.ranges.min_depth_m:
                    continue
                norm = _height_norm(lo, hi)
                in_view = _in_view_focal(lo, hi, self.width, self.height, self.ranges.margin_fraction)
                f_px = min(in_view, lens[1], fraction * self.height / norm)
                if f_px >= lens[0] and (best is None or f_px * norm > best[0]):
                    best = (f_px * norm, rotation, centre, f_px)
        if best is None:
            return None
        score, rotation, centre, f_px = best
        return self.camera(rotation, centre, f_px, "", score / self.height)


def sample_camera_track(
    rng: np.random.Generator, ranges: CameraRanges, subject_positions: np.ndarray, fps: float = 30.0
) -> CameraTrack:
    """A clip's camera, framed like real footage: an image size, a lens, a place and, for some
    clips, a slow handheld drift and a part of the body out of the frame.

    Args:
        rng: the only source of randomness; the same generator state gives the same camera.
        ranges: the sampling ranges and the framing rule.
        subject_positions: (T, J, 3) world joint positions of the clip, metres.
        fps: the clip's frame rate (the drift's speed is in hertz).

    The draws, always all of them and in this order (so changing a probability changes
    no other draw): the image size (uniform over ``ranges.sizes``), the azimuth (uniform
    over ``azimuth_rad``, about +Z from +X), the person's height fraction (uniform over
    ``person_height_fraction``), whether the clip is partly out, which part (feet or
    hands) and how far, whether it is handheld and its drift (``datagen.scene.handheld``);
    then per attempt the camera height (uniform over ``height_m``) and a focal length
    (log-uniform over ``focal_length_mm``, full-frame equivalent by the horizontal field
    of view).

    The placement rule, per attempt:

    1. The camera stands at the azimuth and drawn height, aimed with no roll at the centre
       of the bounding box of every joint and a head-top point over every frame; its
       horizontal distance (within ``distance_m``) is the one at which the drawn lens makes
       the padded body (each point grown by ``body_padding_m``) the drawn fraction of the
       image height on its tallest frame. The focal is then set to hit that fraction
       exactly; it must stay within the lens range.
    2. Whole-body clips: every padded point inside the image with ``margin_fraction`` on
       every frame, through each frame's drifted pose.
    3. Partly-out clips: the camera tilts (feet: out at the bottom) or pans or tilts (hands:
       towards the edge they lead the torso the most) until the part's outermost joint is
       the drawn fraction of the image height past the edge on some frame; the core (head,
       neck, spine, pelvis, hips, each padded) stays inside with the margin. Hands that
       cannot leave without the torso leaving too make the attempt fail.
    4. A failed attempt draws again (up to ``max_attempts``); a partly-out clip that never
       fits is framed whole instead. If no attempt fits, a deterministic grid of distances
       and heights gives the in-view whole-body camera with the biggest person (a clip
       that travels far stays in view at the cost of its size). ``ValueError`` if nothing
       keeps the clip in view.

    A handheld camera's drift turns the view about the camera centre from frame 0, the
    aimed pose, and the framing rule holds on every frame of it.
    """
    positions = np.asarray(subject_positions, dtype=np.float64)
    if positions.ndim != 3 or positions.shape[-1] != 3 or positions.shape[0] == 0:
        raise ValueError(f"subject_positions must be (T, J, 3) with T >= 1, got {positions.shape}")
    if not np.all(np.isfinite(positions)):
        raise ValueError("subject_positions contains non-finite values")
    num_frames = len(positions)
    points = _framing_points(positions, ranges.head_top_m)
    flat = points.reshape(-1, 3)
    target = 0.5 * (flat.min(axis=0) + flat.max(axis=0))

    sizes = ranges.sizes
    size = sizes[int(rng.integers(len(sizes)))]
    azimuth = float(rng.uniform(*ranges.azimuth_rad)) % (2.0 * np.pi)
    fraction = float(rng.uniform(*ranges.person_height_fraction))
    out_draw, part_draw = float(rng.uniform()), int(rng.integers(len(OUT_OF_FRAME_PARTS)))
    overflow = float(rng.uniform(*ranges.partly_out_fraction))
    handheld_draw = float(rng.uniform())
    angles = drift_angles(rng, num_frames, fps, ranges.handheld_amplitude_rad)
    if handheld_draw < ranges.handheld_probability and ranges.handheld_amplitude_rad > 0:
        drift = drift_rotations(angles)
    else:
        drift = np.broadcast_to(np.eye(3), (num_frames, 3, 3))
    part = list(OUT_OF_FRAME_PARTS)[part_draw] if out_draw < ranges.partly_out_probability else ""

    framer = _Framer(ranges, points, target, azimuth, drift, size)
    width = size[0]
    lens = tuple(focal_mm_to_pixels(f, ranges.sensor_width_mm, width) for f in ranges.focal_length_mm)
    log_lens = np.log(lens)
    # Hands that cannot leave without the torso are a property of the clip more than of the
    # attempt: a quarter of the attempts each, then the feet, then the whole body.
    kinds = {"hands": ("hands", "feet", ""), "feet": ("feet", ""), "": ("",)}[part]
    biggest = None  # the whole-body fallback: the biggest in-view body the attempts saw
    for kind in kinds:
        for _ in range(ranges.max_attempts if kind == "" else max(1, ranges.max_attempts // 4)):
            height = float(rng.uniform(*ranges.height_m))
            f_pref = float(np.exp(rng.uniform(*log_lens)))
            if kind:
                track = framer.partly_out(height, fraction, f_pref, lens, kind, overflow)
            else:
                track, smaller = framer.whole(height, fraction, f_pref, lens)
                if smaller is not None and (
                    biggest is None or smaller.person_height_fraction > biggest.person_height_fraction
                ):
                    biggest = smaller
            if track is not None:
                return track
    if biggest is not None:
        # Too far-travelling a clip to be both in view and that big: staying in view wins.
        return biggest
    track = framer.biggest_in_view(fraction, lens)
    if track is not None:
        return track
    extent = flat.max(axis=0) - flat.min(axis=0)
    raise ValueError(
        f"sample_camera: no camera within {ranges} keeps this clip in view (bounding box "
        f"{extent[0]:.2f} x {extent[1]:.2f} x {extent[2]:.2f} m) at azimuth {np.degrees(azimuth):.1f} deg"
    )


def sample_camera(rng: np.random.Generator, ranges: CameraRanges, subject_positions: np.ndarray) -> PinholeCamera:
    """One fixed camera for a whole clip: ``sample_camera_track(...).camera`` without handheld drift."""
    if ranges.handheld_probability > 0:
        raise ValueError("sample_camera gives a fixed camera: use sample_camera_track for handheld_probability > 0")
    return sample_camera_track(rng, ranges, subject_positions).camera
