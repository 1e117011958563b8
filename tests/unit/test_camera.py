import numpy as np
import pytest

from datagen.kinematics import forward_kinematics
from datagen.scene.camera import (
    CameraRanges,
    PinholeCamera,
    blender_camera_to_world_to_opencv,
    camera_to_world_points,
    extrinsics_per_frame,
    focal_mm_to_pixels,
    in_view_mask,
    point_depths,
    project_points,
    sample_camera,
    to_shard_camera,
    world_to_camera_points,
)
from datagen.shards.example import example_motion
from datagen.skeleton import JOINT_INDEX, canonical_rest_offsets

W, H = 640, 480


def front_camera(focal_mm: float = 50.0) -> PinholeCamera:
    """At (0, 5, 1), looking along -Y at (0, 0, 1): camera x = world -X, y = world -Z."""
    return PinholeCamera.look_at([0.0, 5.0, 1.0], [0.0, 0.0, 1.0], focal_mm, W, H)


@pytest.fixture(scope="module")
def walking_clip() -> np.ndarray:
    """(T, J, 3) joint positions of a 2 s walk that travels ~2.9 m along a turning path."""
    motion = example_motion(60, 30.0, np.random.default_rng(0))
    fk = forward_kinematics(motion.rotations_quat_wxyz, canonical_rest_offsets(), motion.root_translation)
    return fk.positions


def test_intrinsics_follow_the_horizontal_sensor_fit():
    cam = front_camera(50.0)
    f_px = 50.0 / 36.0 * W
    assert cam.f_px == pytest.approx(f_px)
    np.testing.assert_allclose(cam.intrinsics, [[f_px, 0, W / 2], [0, f_px, H / 2], [0, 0, 1]])
    assert focal_mm_to_pixels(35.0, 36.0, 512) == pytest.approx(35.0 / 36.0 * 512)


def test_point_on_the_optical_axis_projects_to_the_image_centre():
    cam = front_camera()
    np.testing.assert_allclose(project_points(cam, [0.0, -3.0, 1.0]), [W / 2, H / 2], atol=1e-9)
    assert point_depths(cam, [0.0, -3.0, 1.0]) == pytest.approx(8.0)


def test_hand_worked_off_axis_points():
    cam = front_camera()
    f_px = cam.f_px
    # 2 m in front of the camera (world y = 3), 1 m to the camera's right (world -X).
    np.testing.assert_allclose(project_points(cam, [-1.0, 3.0, 1.0]), [W / 2 + f_px / 2, H / 2], atol=1e-9)
    # 0.5 m above the axis is up in the image: v decreases.
    np.testing.assert_allclose(project_points(cam, [0.0, 3.0, 1.5]), [W / 2, H / 2 - f_px / 4], atol=1e-9)
    np.testing.assert_allclose(world_to_camera_points(cam, [-1.0, 3.0, 1.5]), [1.0, -0.5, 2.0], atol=1e-12)


def test_world_camera_round_trip_and_batch_shapes(rng):
    cam = PinholeCamera.look_at([3.0, -4.0, 1.7], [0.2, 0.1, 0.9], 35.0, W, H)
    points = rng.normal(size=(5, 7, 3))
    back = camera_to_world_points(cam, world_to_camera_points(cam, points))
    np.testing.assert_allclose(back, points, atol=1e-12)
    assert project_points(cam, points).shape == (5, 7, 2)
    assert point_depths(cam, points).shape == (5, 7)
    np.testing.assert_allclose(cam.camera_to_world() @ cam.world_to_camera, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(cam.position, [3.0, -4.0, 1.7], atol=1e-12)


def test_look_at_puts_the_target_at_the_centre_with_no_roll():
    target = np.array([0.4, -0.3, 1.1])
    cam = PinholeCamera.look_at([-2.0, 4.0, 2.0], target, 28.0, W, H)
    np.testing.assert_allclose(project_points(cam, target), [W / 2, H / 2], atol=1e-9)
    assert abs(cam.rotation[0, 2]) < 1e-12  # camera x stays horizontal
    above = project_points(cam, target + [0, 0, 0.5])
    assert above[1] < H / 2  # world up is image up


def test_blender_matrix_agrees_with_the_opencv_extrinsics(rng):
    cam = PinholeCamera.look_at([2.5, 3.0, 1.4], [0.0, 0.0, 1.0], 40.0, W, H)
    blender = cam.camera_to_world_blender()
    np.testing.assert_allclose(blender[:3, 3], cam.position, atol=1e-12)
    np.testing.assert_allclose(blender[:3, :3] @ [0, 0, -1], cam.forward, atol=1e-12)  # looks down local -Z
    assert blender[:3, :3] @ np.array([0, 1.0, 0]) @ [0, 0, 1] > 0  # local +Y is up-ish
    # A point in front of the camera has negative local z in Blender's camera frame.
    points = cam.position + cam.forward * rng.uniform(1, 5, (10, 1)) + rng.normal(0, 0.2, (10, 3))
    local = (np.linalg.inv(blender) @ np.c_[points, np.ones(10)].T).T[:, :3]
    assert np.all(local[:, 2] < 0)
    np.testing.assert_allclose(local * [1, -1, -1], world_to_camera_points(cam, points), atol=1e-12)
    np.testing.assert_allclose(blender_camera_to_world_to_opencv(blender), cam.world_to_camera, atol=1e-12)
    lens = cam.blender_lens()
    back = PinholeCamera.from_blender(blender, lens["lens"], lens["sensor_width"], W, H)
    np.testing.assert_allclose(back.intrinsics, cam.intrinsics)
    np.testing.assert_allclose(back.world_to_camera, cam.world_to_camera, atol=1e-12)


def test_extrinsics_per_frame_and_shard_record():
    cam = front_camera()
    ext = extrinsics_per_frame(cam, 4)
    assert ext.shape == (4, 4, 4)
    np.testing.assert_array_equal(ext, np.broadcast_to(cam.world_to_camera, (4, 4, 4)))
    record = to_shard_camera(cam, 4)
    assert record.extrinsics_world_to_camera.shape == (4, 4, 4)
    assert (record.image_width, record.image_height) == (W, H)


def test_in_view_mask_excludes_points_behind_and_outside():
    cam = front_camera()
    mask = in_view_mask(cam, np.array([[0.0, 0.0, 1.0], [0.0, 8.0, 1.0], [50.0, 0.0, 1.0]]))
    np.testing.assert_array_equal(mask, [True, False, False])


def _head_top(positions: np.ndarray, head_top_m: float) -> np.ndarray:
    head, neck = positions[:, JOINT_INDEX["head"]], positions[:, JOINT_INDEX["neck"]]
    up = (head - neck) / np.linalg.norm(head - neck, axis=-1, keepdims=True)
    return head + head_top_m * up


def test_sampled_cameras_keep_a_walking_clip_in_view_and_big(walking_clip):
    ranges = CameraRanges(image_width=512, image_height=384)
    travel = np.linalg.norm(walking_clip[-1, 0, :2] - walking_clip[0, 0, :2])
    assert travel > 2.0
    margin = ranges.margin_fraction
    for seed in range(40):
        cam = sample_camera(np.random.default_rng(seed), ranges, walking_clip)
        assert np.all(point_depths(cam, walking_clip) > ranges.min_depth_m)
        uv = project_points(cam, walking_clip)  # (T, J, 2)
        assert np.all(uv[..., 0] >= margin * cam.image_width) and np.all(uv[..., 0] <= (1 - margin) * cam.image_width)
        assert np.all(uv[..., 1] >= margin * cam.image_height) and np.all(uv[..., 1] <= (1 - margin) * cam.image_height)
        # Padding: a point 0.15 m around each joint stays inside the image too.
        top = project_points(cam, _head_top(walking_clip, ranges.head_top_m) + [0, 0, 0.1])
        assert np.all(top[..., 1] > 0)
        v = np.concatenate([uv[..., 1], project_points(cam, _head_top(walking_clip, ranges.head_top_m))[:, None, 1]], 1)
        assert np.max(v.max(axis=1) - v.min(axis=1)) >= ranges.min_body_height_fraction * cam.image_height - 1e-6
        lo, hi = ranges.focal_length_mm
        assert lo - 1e-9 <= cam.focal_length_mm <= hi + 1e-9
        target = 0.5 * (walking_clip.reshape(-1, 3).min(0) + walking_clip.reshape(-1, 3).max(0))
        distance = np.linalg.norm(cam.position[:2] - target[:2])
        assert ranges.distance_m[0] - 1e-6 <= distance <= ranges.distance_m[1] + 1e-6
        assert ranges.height_m[0] <= cam.position[2] <= ranges.height_m[1]


def test_sampled_camera_aims_at_the_clip_bounding_box_centre(walking_clip):
    cam = sample_camera(np.random.default_rng(3), CameraRanges(), walking_clip)
    flat = np.concatenate([walking_clip.reshape(-1, 3), _head_top(walking_clip, CameraRanges().head_top_m)])
    centre = 0.5 * (flat.min(0) + flat.max(0))
    np.testing.assert_allclose(project_points(cam, centre), [256, 256], atol=1e-6)


def test_azimuths_cover_the_circle_uniformly(walking_clip):
    clip = walking_clip[::6]  # fewer frames: the framing test is the same, just faster
    target = 0.5 * (clip.reshape(-1, 3).min(0) + clip.reshape(-1, 3).max(0))
    azimuths = []
    for seed in range(240):
        cam = sample_camera(np.random.default_rng(seed), CameraRanges(), clip)
        offset = cam.position - target
        azimuths.append(np.arctan2(offset[1], offset[0]) % (2 * np.pi))
    counts, _ = np.histogram(azimuths, bins=8, range=(0, 2 * np.pi))
    assert counts.min() >= 15, counts  # expected 30 per bin


def test_sampling_is_deterministic_for_a_seed(walking_clip):
    a = sample_camera(np.random.default_rng(11), CameraRanges(), walking_clip)
    b = sample_camera(np.random.default_rng(11), CameraRanges(), walking_clip)
    c = sample_camera(np.random.default_rng(12), CameraRanges(), walking_clip)
    np.testing.assert_array_equal(a.world_to_camera, b.world_to_camera)
    np.testing.assert_array_equal(a.intrinsics, b.intrinsics)
    assert not np.allclose(a.world_to_camera, c.world_to_camera)


def test_a_far_travelling_clip_stays_in_view_even_when_it_cannot_be_big():
    motion = example_motion(150, 30.0, np.random.default_rng(1))  # ~6 m of walking
    clip = forward_kinematics(motion.rotations_quat_wxyz, canonical_rest_offsets(), motion.root_translation).positions
    for seed in range(5):
        cam = sample_camera(np.random.default_rng(seed), CameraRanges(), clip)
        assert np.all(in_view_mask(cam, clip, margin_px=0.05 * 512))


def test_impossible_framing_raises_a_clear_error():
    clip = np.zeros((2, 24, 3))
    clip[1, :, 0] = 200.0  # 200 m apart: no lens in range frames both
    with pytest.raises(ValueError, match="keeps this clip in view"):
        sample_camera(np.random.default_rng(0), CameraRanges(max_attempts=2), clip)


def test_bad_inputs_are_rejected():
    with pytest.raises(ValueError):
        sample_camera(np.random.default_rng(0), CameraRanges(), np.zeros((24, 3)))
    with pytest.raises(ValueError):
        CameraRanges(distance_m=(5.0, 3.0))
    with pytest.raises(ValueError):
        PinholeCamera(np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]), W, H, 50.0)
