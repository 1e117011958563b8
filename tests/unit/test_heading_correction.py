"""The heading correction: the camera-relative heading, the fit of a known bias, and turning the body back."""

import numpy as np
import pytest

from datagen.rotations import quat_wxyz_about_z, quat_wxyz_multiply
from datagen.yaw import camera_forward_on_floor, heading_relative_to_camera, wrap_angle, yaw_from_root_quat_wxyz
from tests.fixtures import random_quat_wxyz
from trainer.refine.heading_correction import (
    HeadingCorrection,
    fit_heading_correction,
    fourier_basis,
    yaw_error,
)


def test_heading_relative_to_camera_is_zero_facing_it_and_follows_the_camera():
    yaw = np.radians([0.0, 90.0, 180.0, -90.0])
    # a level camera of the ground frame looks along +Y; a body at rest faces -Y, so it faces the camera
    along_y = np.tile([0.0, 1.0], (4, 1))
    np.testing.assert_allclose(
        np.degrees(heading_relative_to_camera(quat_wxyz_about_z(yaw), along_y)), [0, 90, -180, -90], atol=1e-9
    )
    # the camera panned by 30 degrees: the same body is 30 degrees less turned relative to it
    panned = np.tile([-np.sin(np.radians(30)), np.cos(np.radians(30))], (4, 1))
    np.testing.assert_allclose(
        np.degrees(wrap_angle(heading_relative_to_camera(quat_wxyz_about_z(yaw), panned) + np.radians(30))),
        [0, 90, -180, -90],
        atol=1e-9,
    )
    # OpenCV extrinsics of a level camera looking along world +Y: camera +Z is world +Y
    world_to_camera = np.eye(4)
    world_to_camera[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    np.testing.assert_allclose(camera_forward_on_floor(world_to_camera[None]), [[0.0, 1.0]], atol=1e-12)


def test_the_fit_recovers_a_known_bias_and_ignores_flips(rng):
    heading = rng.uniform(-np.pi, np.pi, 5000)
    bias = np.radians(-2.0) + np.radians(-15.0) * np.sin(heading) + np.radians(4.0) * np.cos(2 * heading)
    error = bias + rng.normal(0, np.radians(5.0), heading.shape)
    flipped = rng.uniform(size=heading.shape) < 0.05
    error = wrap_angle(np.where(flipped, error + np.pi, error))  # front/back flips: about 180 degrees off
    fitted = fit_heading_correction(heading, error, 2, "est")
    assert fitted.order == 2 and fitted.estimator == "est"
    np.testing.assert_allclose(np.degrees(fitted.coefficients), [-2.0, 0.0, -15.0, 4.0, 0.0], atol=0.6)
    np.testing.assert_allclose(fitted.offset(heading), bias, atol=np.radians(1.0))
    assert fourier_basis(heading[:3], 2).shape == (3, 5)
    with pytest.raises(ValueError, match="allowed 0, 1, 2, 3"):
        fit_heading_correction(heading, error, 5, "est")
    with pytest.raises(ValueError, match="too few"):
        fit_heading_correction(heading[:4], error[:4], 3, "est")


def test_apply_turns_only_the_pelvis_back_by_the_bias(rng):
    T = 50
    clean = random_quat_wxyz(rng, (T, 24), np.float64)
    forward = np.tile([0.0, 1.0], (T, 1))
    correction = HeadingCorrection((np.radians(12.0),), "est")  # order 0: a constant 12 degrees too far left
    biased = clean.copy()
    biased[:, 0] = quat_wxyz_multiply(quat_wxyz_about_z(np.full(T, np.radians(12.0))), clean[:, 0])
    fixed = correction.apply(biased, forward)
    np.testing.assert_allclose(np.abs(np.sum(fixed[:, 0] * clean[:, 0], -1)), 1.0, atol=1e-9)
    np.testing.assert_array_equal(fixed[:, 1:], biased[:, 1:])
    assert np.degrees(np.abs(yaw_error(biased, clean))).mean() == pytest.approx(12.0, abs=1e-6)
    assert np.abs(yaw_error(fixed, clean)).max() < 1e-6
    # the turn depends on the heading: a sine bias turns a side-on body and leaves a facing one alone
    sine = HeadingCorrection((0.0, 0.0, np.radians(20.0)), "est")
    facing, side = quat_wxyz_about_z(np.zeros(1)), quat_wxyz_about_z(np.radians([90.0]))
    body = np.tile(np.array([1.0, 0, 0, 0]), (1, 24, 1))
    for root, turned in ((facing, 0.0), (side, -20.0)):
        body[:, 0] = root
        out = sine.apply(body, forward[:1])
        change = np.degrees(wrap_angle(yaw_from_root_quat_wxyz(out[:, 0]) - yaw_from_root_quat_wxyz(root)))
        assert change[0] == pytest.approx(turned, abs=1e-9)


def test_a_saved_correction_round_trips_and_a_bad_one_is_refused():
    correction = HeadingCorrection((0.1, 0.2, -0.3), "mediapipe-blazepose-full")
    assert HeadingCorrection.from_dict(correction.to_dict()) == correction
    with pytest.raises(ValueError, match="expected 1 \\+ 2 x order"):
        HeadingCorrection.from_dict({"coefficients": [0.1, 0.2], "estimator": "x"})
