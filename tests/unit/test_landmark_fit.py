"""The landmark fit, the root solve and the ground frame on synthesised landmarks (no estimator)."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from datagen.estimate.blazepose import LANDMARK_INDEX, LANDMARK_NAMES, landmarks_from_pose
from datagen.estimate.ground_frame import (
    ground_from_world,
    landmarks_in_ground_frame,
    root_in_camera,
)
from datagen.estimate.landmark_fit import fit_landmarks, joint_confidence
from datagen.estimate.landmark_track import LandmarkTrack, fill_missing
from datagen.estimate.rendered_pair import clean_in_ground_frame
from datagen.kinematics import forward_kinematics
from datagen.motion.procedural import generate_library
from datagen.scene.camera import PinholeCamera, project_points
from datagen.skeleton import JOINT_INDEX, canonical_rest_offsets

UNDETERMINED = ("left_collar", "right_collar", "left_foot", "right_foot", "left_hand", "right_hand")


def hinged(q: np.ndarray, joint: str, axis: int) -> None:
    """Keep only the rotation of ``joint`` about its local ``axis`` (swing-twist), in place."""
    k = JOINT_INDEX[joint]
    angle = 2 * np.arctan2(q[:, k, 1 + axis], q[:, k, 0])
    q[:, k] = 0.0
    q[:, k, 0], q[:, k, 1 + axis] = np.cos(angle / 2), np.sin(angle / 2)


@pytest.fixture(scope="module")
def poses():
    """Procedural clips of every category on the canonical body: knees and elbows pure hinges
    (about the rest pose's left and up axes), undetermined joints at rest."""
    out = []
    for clip in generate_library(8, 3, fps=30.0):
        q = clip.rotations_quat_wxyz[::2].astype(np.float64).copy()
        q[:, [JOINT_INDEX[n] for n in UNDETERMINED]] = [1.0, 0.0, 0.0, 0.0]
        for side in ("left", "right"):
            hinged(q, f"{side}_knee", 0)
            hinged(q, f"{side}_elbow", 2)
        out.append((clip.category, q, clip.root_translation[::2].astype(np.float64)))
    return out


def global_angle_error_deg(a, b):
    rel = np.swapaxes(a, -1, -2) @ b
    return np.degrees(np.linalg.norm(Rotation.from_matrix(rel.reshape(-1, 3, 3)).as_rotvec(), axis=-1)).reshape(
        a.shape[:-2]
    )


def test_the_landmark_model_names_all_33_points_and_mirrors():
    offsets = canonical_rest_offsets()
    rest = landmarks_from_pose(np.tile([1.0, 0, 0, 0], (1, 24, 1)), offsets, np.zeros((1, 3)))[0]
    assert rest.shape == (33, 3) and len(LANDMARK_NAMES) == 33
    for name in LANDMARK_NAMES:
        if name.startswith("left_") or name == "mouth_left":
            other = name.replace("left", "right")
            np.testing.assert_allclose(rest[LANDMARK_INDEX[other]] * [-1, 1, 1], rest[LANDMARK_INDEX[name]], atol=1e-9)
    assert rest[LANDMARK_INDEX["nose"], 1] < rest[LANDMARK_INDEX["left_ear"], 1]  # the face looks along -Y


def test_fit_recovers_the_pose_from_exact_landmarks(poses):
    offsets = canonical_rest_offsets()
    limb_bones = [
        ("left_hip", "left_knee"),
        ("left_knee", "left_ankle"),
        ("right_hip", "right_knee"),
        ("right_knee", "right_ankle"),
        ("left_shoulder", "left_elbow"),
        ("left_elbow", "left_wrist"),
        ("right_shoulder", "right_elbow"),
        ("right_elbow", "right_wrist"),
    ]
    for category, q, root in poses:
        points = landmarks_from_pose(q, offsets, root)
        fit = fit_landmarks(points, np.ones(points.shape[:2]), offsets)
        truth = forward_kinematics(q, offsets, root)
        got = forward_kinematics(fit.rotations_quat_wxyz, offsets, fit.root_translation)
        error = global_angle_error_deg(truth.rotations, got.rotations)
        for side in ("left", "right"):  # a bent knee's plane fixes the leg's twist; a straight one's does not
            thigh = truth.positions[:, JOINT_INDEX[f"{side}_knee"]] - truth.positions[:, JOINT_INDEX[f"{side}_hip"]]
            shin = truth.positions[:, JOINT_INDEX[f"{side}_ankle"]] - truth.positions[:, JOINT_INDEX[f"{side}_knee"]]
            cos = np.sum(thigh * shin, -1) / np.linalg.norm(thigh, axis=-1) / np.linalg.norm(shin, axis=-1)
            bent = np.degrees(np.arccos(np.clip(cos, -1, 1))) > 25
            for joint in ("hip", "knee"):
                if bent.any():
                    assert np.percentile(error[bent, JOINT_INDEX[f"{side}_{joint}"]], 95) < 2.0, (category, side, joint)
        rigid = [JOINT_INDEX[n] for n in ("head", "left_wrist", "right_wrist")]  # landmarks on those bodies alone
        assert error[:, rigid].max() < 0.5, category
        for a, b in limb_bones:
            d_true = truth.positions[:, JOINT_INDEX[b]] - truth.positions[:, JOINT_INDEX[a]]
            d_got = got.positions[:, JOINT_INDEX[b]] - got.positions[:, JOINT_INDEX[a]]
            cos = np.sum(d_true * d_got, -1) / np.linalg.norm(d_true, axis=-1) / np.linalg.norm(d_got, axis=-1)
            assert np.percentile(np.degrees(np.arccos(np.clip(cos, -1, 1))), 95) < 2.0, (category, a, b)
        mpjpe = np.linalg.norm(truth.positions - got.positions, axis=-1).mean()
        assert mpjpe < 0.01, (category, mpjpe)


def test_fit_confidence_is_the_lowest_visibility_of_the_landmarks_used():
    visibility = np.ones((2, 33))
    visibility[1, LANDMARK_INDEX["left_ankle"]] = 0.2
    conf = joint_confidence(visibility)
    assert conf.shape == (2, 24)
    assert conf[1, JOINT_INDEX["left_knee"]] == pytest.approx(0.2)
    assert conf[1, JOINT_INDEX["left_hip"]] == pytest.approx(0.2)
    assert conf[1, JOINT_INDEX["right_knee"]] == 1.0 and conf[0].min() == 1.0


def test_root_solve_places_hip_centred_landmarks_where_the_camera_sees_them(poses, rng):
    _, q, root = poses[1]
    points = landmarks_from_pose(q, canonical_rest_offsets(), root)
    camera = PinholeCamera.look_at(np.array([0.5, -5.0, 1.4]), root.mean(0), 50.0, 320, 240)
    R, t = camera.world_to_camera[:3, :3], camera.world_to_camera[:3, 3]
    camera_points = points @ R.T + t
    hips = (camera_points[:, LANDMARK_INDEX["left_hip"]] + camera_points[:, LANDMARK_INDEX["right_hip"]]) / 2
    hip_centred = camera_points - hips[:, None]
    pixels = project_points(camera, points)
    solved = root_in_camera(hip_centred, pixels, np.ones(points.shape[:2]), camera.intrinsics)
    np.testing.assert_allclose(solved, hips, atol=1e-6)
    # Pixel noise of 1 px moves the hip centre by a small fraction of its depth (3.4 to 12.7 m here).
    noisy = root_in_camera(
        hip_centred, pixels + rng.normal(0, 1.0, pixels.shape), np.ones(points.shape[:2]), camera.intrinsics
    )
    assert np.all(np.linalg.norm(noisy - hips, axis=-1) < 0.03 * hips[:, 2])


def test_ground_frames_agree_for_a_level_camera_and_differ_by_the_pitch_otherwise(poses):
    _, q, root = poses[0]
    offsets = canonical_rest_offsets()
    points = landmarks_from_pose(q, offsets, root)
    for height, pitch_target_z in ((1.0, 1.0), (2.0, 0.5)):
        camera = PinholeCamera.look_at(
            np.array([1.0, -4.0, height]), np.array([0.0, 0.0, pitch_target_z]), 50.0, 320, 240
        )
        wc = camera.world_to_camera
        camera_points = points @ wc[:3, :3].T + wc[:3, 3]
        hips = (camera_points[:, LANDMARK_INDEX["left_hip"]] + camera_points[:, LANDMARK_INDEX["right_hip"]]) / 2
        vis = np.ones(points.shape[:2])
        known = landmarks_in_ground_frame(camera_points - hips[:, None], hips, vis, "known", wc)
        truth = points @ ground_from_world(wc)[:3, :3].T + ground_from_world(wc)[:3, 3]
        np.testing.assert_allclose(known, truth, atol=1e-9)
        level = landmarks_in_ground_frame(camera_points - hips[:, None], hips, vis, "level")
        if height == pitch_target_z:  # a level camera: the assumption holds, only the height is estimated
            assert np.abs(level - truth).max() < 0.03
        else:  # pitched down ~17 degrees: the level assumption tilts the scene
            assert np.abs(level - truth).max() > 0.2
    # The clean motion moved into the ground frame keeps its shape and lands where the landmarks do.
    clean = clean_in_ground_frame(q, root, ground_from_world(wc))
    moved = forward_kinematics(clean.rotations_quat_wxyz.astype(np.float64), offsets, clean.root_translation)
    original = forward_kinematics(q, offsets, root).positions
    g = ground_from_world(wc)
    np.testing.assert_allclose(moved.positions, original @ g[:3, :3].T + g[:3, 3], atol=1e-4)


def test_missing_detections_keep_every_frame_and_get_no_confidence():
    T = 6
    pixels = np.arange(T, dtype=float)[:, None, None] * np.ones((T, 33, 2))
    track = LandmarkTrack(
        pixels, np.zeros((T, 33, 3)), np.full((T, 33), 0.9), np.array([False, True, False, False, True, False])
    )
    filled = fill_missing(track)
    assert filled.num_frames == T
    np.testing.assert_allclose(filled.pixels[:, 0, 0], [1, 1, 2, 3, 4, 4])  # interpolated, held at the ends
    np.testing.assert_array_equal(filled.visibility[:, 0], [0, 0.9, 0, 0, 0.9, 0])
    assert filled.as_array().shape == (T, 33, 6)
    with pytest.raises(ValueError, match="no detection in any of the 6 frames"):
        fill_missing(LandmarkTrack(pixels, np.zeros((T, 33, 3)), np.zeros((T, 33)), np.zeros(T, bool)))
