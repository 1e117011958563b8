"""From the camera's view to a gravity-aligned frame, with only what real footage offers.

The *ground frame* of a clip: Z up, the origin on the floor below the camera, +Y the
camera's forward direction along the floor, +X its right. Both streams of a pair live
in it: the clean motion is moved there with the true camera; the estimate gets there
with what the gravity mode allows:

- ``level``: the camera is assumed level (no pitch, no roll) and its height unknown; the
  height is taken from the feet (the lowest foot landmarks rest on the floor). A real
  pitch becomes an error the refiner learns to remove.
- ``known``: the camera's rotation and height come from calibration (for renders, the
  true ones).

The estimator's hip-centred 3D landmarks are placed in the camera frame by the
translation that best reprojects them onto its 2D landmarks (linear least squares).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from datagen.estimate.blazepose import LANDMARK_INDEX, landmark_rest_positions
from datagen.skeleton import canonical_pelvis_height, canonical_rest_offsets

GRAVITY_CHOICES = ("level", "known")
# OpenCV camera axes (x right, y down, z forward) -> ground frame of a level camera.
LEVEL_GROUND_FROM_CAMERA = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
FOOT_LANDMARKS = tuple(LANDMARK_INDEX[n] for n in ("left_heel", "right_heel", "left_foot_index", "right_foot_index"))


def ground_from_world(world_to_camera: np.ndarray) -> np.ndarray:
    """(4, 4) rigid transform from world coordinates to the clip's ground frame (true camera)."""
    camera_to_world = np.linalg.inv(world_to_camera)
    forward = camera_to_world[:3, :3] @ np.array([0.0, 0.0, 1.0])
    yaw = np.arctan2(forward[0], forward[1])  # turns forward onto +Y
    c, s = np.cos(yaw), np.sin(yaw)
    out = np.eye(4)
    out[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
    centre = camera_to_world[:3, 3]
    out[:3, 3] = -out[:3, :3] @ np.array([centre[0], centre[1], 0.0])
    return out


def root_in_camera(
    world: np.ndarray, pixels: np.ndarray, visibility: np.ndarray, intrinsics: np.ndarray, iterations: int = 4
) -> np.ndarray:
    """(T, 3) camera-frame position of the landmarks' origin (the hip centre).

    world (T, L, 3) hip-centred landmarks in camera axes, pixels (T, L, 2), visibility (T, L)
    as weights, intrinsics (3, 3). ``u = fx (X + tx) / (Z + tz) + cx`` (and v) is linear
    in t once multiplied out; its residual is the reprojection error times the depth, so
    each row is reweighted by 1 / depth from the previous solve (starting from the depth
    the body's 2D size implies), which makes it the reprojection error.
    """
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    du, dv = pixels[..., 0] - cx, pixels[..., 1] - cy
    X, Y, Z = world[..., 0], world[..., 1], world[..., 2]
    zeros, ones = np.zeros_like(du), np.ones_like(du)
    # rows: [fx, 0, -du] t = du Z - fx X ;  [0, fy, -dv] t = dv Z - fy Y
    A = np.concatenate([np.stack([fx * ones, zeros, -du], -1), np.stack([zeros, fy * ones, -dv], -1)], axis=1)
    b = np.concatenate([du * Z - fx * X, dv * Z - fy * Y], axis=1)
    weight = np.concatenate([visibility, visibility], axis=1) + 1e-3  # (T, 2L)
    spread_3d = np.linalg.norm(world[..., :2] - world[..., :2].mean(1, keepdims=True), axis=-1).mean(1)
    spread_2d = np.linalg.norm(pixels - pixels.mean(1, keepdims=True), axis=-1).mean(1)
    depth = (0.5 * (fx + fy) * spread_3d / np.maximum(spread_2d, 1e-6))[:, None] + np.zeros_like(Z)  # (T, L)
    out = np.empty((len(world), 3))
    for _ in range(iterations):
        w = np.sqrt(weight) / np.maximum(np.concatenate([depth, depth], axis=1), 0.05)
        for t in range(len(world)):
            out[t] = np.linalg.lstsq(A[t] * w[t, :, None], b[t] * w[t], rcond=None)[0]
        depth = Z + out[:, 2:3]
    return out


# How the estimator's hip-centred landmarks are oriented in the camera frame (``fit_track``'s ``view``):
# as MediaPipe gives them (its camera axes), or turned onto the viewing ray through the hips, both ways
# or only one of its two angles (``turned_onto_viewing_ray``). The estimate stage uses "camera";
# benchmarks/viewing_ray.py measures the others.
VIEW_CHOICES = ("camera", "ray", "ray-yaw", "ray-pitch")


def turned_onto_viewing_ray(world: np.ndarray, root_camera: np.ndarray, angles: str = "both") -> np.ndarray:
    """(T, L, 3) hip-centred camera-axes landmarks turned by the rotation taking the optical axis onto
    the ray from the camera through the hips, ``root_camera`` (T, 3): the estimator sees a crop around
    the person as if looking straight at them, so its pose may be relative to that ray. ``angles``:
    "both", or only the ray's "yaw" (left-right) or "pitch" (up-down) angle."""
    if angles not in ("both", "yaw", "pitch"):
        raise ValueError(f"angles {angles!r}: allowed both, yaw, pitch")
    ray = root_camera / np.linalg.norm(root_camera, axis=-1, keepdims=True)
    if angles != "both":
        ray = ray * ([1.0, 0.0, 1.0] if angles == "yaw" else [0.0, 1.0, 1.0])
        ray /= np.linalg.norm(ray, axis=-1, keepdims=True)
    axis = np.cross([0.0, 0.0, 1.0], ray)  # (T, 3), |axis| = sin of the angle
    turn = Rotation.from_rotvec(
        axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12) * np.arccos(np.clip(ray[:, 2:], -1, 1))
    )
    return np.einsum("tij,tlj->tli", turn.as_matrix(), world)


def foot_landmark_floor_height() -> float:
    """Height above the floor of the lowest foot landmark of the canonical body standing at rest."""
    rest = landmark_rest_positions(canonical_rest_offsets())
    return float(rest[list(FOOT_LANDMARKS), 2].min() + canonical_pelvis_height())


def ground_from_camera(
    world: np.ndarray,
    root_camera: np.ndarray,
    visibility: np.ndarray,
    gravity: str,
    world_to_camera: np.ndarray | None = None,
) -> np.ndarray:
    """(4, 4) rigid transform from the camera frame to the ground frame, as ``gravity`` allows.

    world (T, L, 3) hip-centred camera-axes landmarks and root_camera (T, 3) from
    ``root_in_camera`` (``level`` finds the camera height from the feet); ``world_to_camera``
    (4, 4) is needed for ``known``.
    """
    out = np.eye(4)
    if gravity == "level":
        out[:3, :3] = LEVEL_GROUND_FROM_CAMERA
        points = (world + root_camera[:, None, :]) @ LEVEL_GROUND_FROM_CAMERA.T
        # The camera height: the clip's lowest well-seen foot landmarks rest on the floor.
        feet = points[:, FOOT_LANDMARKS, 2]
        seen = visibility[:, FOOT_LANDMARKS] > 0.5
        lowest = np.where(seen, feet, np.inf).min(axis=1)
        lowest = lowest[np.isfinite(lowest)] if np.isfinite(lowest).any() else feet.min(axis=1)
        out[2, 3] = foot_landmark_floor_height() - np.percentile(lowest, 10)
        return out
    if gravity == "known":
        if world_to_camera is None:
            raise ValueError("gravity 'known' needs the camera's extrinsics")
        return ground_from_world(world_to_camera) @ np.linalg.inv(world_to_camera)
    raise ValueError(f"gravity {gravity!r}: allowed {', '.join(GRAVITY_CHOICES)}")


def landmarks_in_ground_frame(
    world: np.ndarray,
    root_camera: np.ndarray,
    visibility: np.ndarray,
    gravity: str,
    world_to_camera: np.ndarray | None = None,
) -> np.ndarray:
    """(T, L, 3) landmark positions in the ground frame (see ``ground_from_camera``)."""
    transform = ground_from_camera(world, root_camera, visibility, gravity, world_to_camera)
    return (world + root_camera[:, None, :]) @ transform[:3, :3].T + transform[:3, 3]
