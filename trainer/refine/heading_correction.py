"""The estimator's view-dependent heading bias, fitted on training pairs and taken out of the refined body.

MediaPipe's depth is compressed, so a body turned side-on to the camera comes out turned back
towards facing it (or its back to it): on its training clips the shipped ensemble's refined heading is
15 to 17 degrees off the truth on average with a side towards the camera and about 4 off facing it.
The refiner cannot learn this: every window is turned to a canonical heading, which hides where the
camera is (and feeding the camera's direction to the network, ``[model] view_input``, cost more than
it gained on this data). A few Fourier coefficients of the refined heading relative to the camera
can: fitted on the refined training clips against their clean headings, they give the mean yaw
error at each heading, and the refined pelvis is turned back by it, frame by frame, before foot
lock. It applies where the camera is known (a shard's or a video stream's record) and the input
comes from the estimator it was fitted on; ``trainer tune-heading`` fits it and picks its order
on validation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.rotations import quat_wxyz_about_z, quat_wxyz_multiply
from datagen.yaw import heading_relative_to_camera, wrap_angle, yaw_from_root_quat_wxyz

# A yaw error beyond this is a front/back flip (about 180 degrees) or a lying body, not the bias: left out of the fit.
MAX_FIT_ERROR_DEG = 60.0
ORDERS = (0, 1, 2, 3)  # Fourier orders tried; 0: a constant offset


def fourier_basis(heading: np.ndarray, order: int) -> np.ndarray:
    """(T,) radians -> (T, 1 + 2 order): 1, cos h, sin h, cos 2h, sin 2h, ..."""
    heading = np.asarray(heading, dtype=np.float64)
    columns = [np.ones_like(heading)]
    for k in range(1, order + 1):
        columns += [np.cos(k * heading), np.sin(k * heading)]
    return np.stack(columns, axis=-1)


@dataclass(frozen=True)
class HeadingCorrection:
    """The refined-minus-true yaw as a Fourier series of the refined heading relative to the camera.

    coefficients: radians, in :func:`fourier_basis` order; estimator: the name of the pose estimator
    whose output it was fitted on (shards record it), the only one it applies to."""

    coefficients: tuple[float, ...]
    estimator: str

    @property
    def order(self) -> int:
        return (len(self.coefficients) - 1) // 2

    def offset(self, heading: np.ndarray) -> np.ndarray:
        """(T,) heading relative to the camera, radians -> (T,) the expected yaw error there, radians."""
        return fourier_basis(heading, self.order) @ np.asarray(self.coefficients, dtype=np.float64)

    def apply(self, rotations_quat_wxyz: np.ndarray, camera_forward: np.ndarray) -> np.ndarray:
        """(T, J, 4) local rotations and (T, 2) the camera's forward direction on the floor -> the rotations
        with the pelvis turned about +Z by minus the expected error at its heading. Only the pelvis's
        rotation changes: the body turns about its pelvis, which stays where it is."""
        q = np.array(rotations_quat_wxyz, dtype=np.float64, copy=True)
        turn = -self.offset(heading_relative_to_camera(q[:, 0], camera_forward))
        q[:, 0] = quat_wxyz_multiply(quat_wxyz_about_z(turn), q[:, 0])
        return q

    def to_dict(self) -> dict:
        return {"coefficients": [float(c) for c in self.coefficients], "estimator": self.estimator}

    @classmethod
    def from_dict(cls, data: dict) -> HeadingCorrection:
        coefficients = tuple(float(c) for c in data["coefficients"])
        if len(coefficients) % 2 != 1:
            raise ValueError(f"heading correction: {len(coefficients)} coefficients, expected 1 + 2 x order")
        return cls(coefficients, str(data["estimator"]))


def yaw_error(refined_quat_wxyz: np.ndarray, clean_quat_wxyz: np.ndarray) -> np.ndarray:
    """(T, J, 4) x 2 -> (T,) refined-minus-clean pelvis yaw, radians in [-pi, pi)."""
    refined = yaw_from_root_quat_wxyz(refined_quat_wxyz[:, 0]).astype(np.float64)
    clean = yaw_from_root_quat_wxyz(clean_quat_wxyz[:, 0]).astype(np.float64)
    return wrap_angle(refined - clean)


def fit_heading_correction(heading: np.ndarray, error: np.ndarray, order: int, estimator: str) -> HeadingCorrection:
    """Least squares of ``error`` (N,) on :func:`fourier_basis` of ``heading`` (N,), both radians, over the
    frames whose error is under MAX_FIT_ERROR_DEG (flips are not a bias)."""
    if order not in ORDERS:
        raise ValueError(f"heading correction order {order}: allowed {', '.join(map(str, ORDERS))}")
    kept = np.abs(error) < np.radians(MAX_FIT_ERROR_DEG)
    if kept.sum() < 4 * (1 + 2 * order):
        raise ValueError(
            f"{int(kept.sum())} frames with a yaw error under {MAX_FIT_ERROR_DEG:g} degrees: too few to fit "
            f"{1 + 2 * order} coefficients"
        )
    coefficients, *_ = np.linalg.lstsq(fourier_basis(heading[kept], order), error[kept], rcond=None)
    return HeadingCorrection(tuple(float(c) for c in coefficients), estimator)
