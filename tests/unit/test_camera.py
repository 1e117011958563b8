import numpy as np
import pytest

from datagen.kinematics import forward_kinematics, rest_positions
from datagen.rotations import matrix_to_axis_angle
from datagen.scene.camera import (
    CORE_JOINTS,
    OUT_OF_FRAME_PARTS,
    CameraRanges,
    CameraTrack,
    PinholeCamera,
    blender_camera_to_world_to_opencv,
    camera_to_world_points,
    extrinsics_per_frame,
    focal_mm_to_pixels,
    in_view_mask,
    person_height_px,
    point_depths,
    project_points,
    sample_camera,
    sample_camera_track,
    to_shard_camera,
    world_to_camera_points,
)
from datagen.scene.handheld import drift_angles, drift_rotations
from datagen.shards.example import example_motion
from datagen.skeleton import JOINT_INDEX, canonical_pelvis_height, canonical_rest_offsets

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


SIZES = ((96, 54), (80, 60), (64, 64))  # 16:9, 4:3, square


def _head_top(positions: np.ndarray, head_top_m: float) -> np.ndarray:
    head, neck = positions[:, JOINT_INDEX["head"]], positions[:, JOINT_INDEX["neck"]]
    up = (head - neck) / np.linalg.norm(head - neck, axis=-1, keepdims=True)
    return head + head_top_m * up


def _padded_corner_pixels(track: CameraTrack, points: np.ndarray, pad: float) -> np.ndarray:
    """(T, N, 8, 2) pixels of the 8 corners of the camera-aligned cube around each point, frame by frame."""
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float) * pad  # camera axes
    rotations = track.world_to_camera[:, :3, :3]
    corners = points[:, :, None, :] + np.einsum("tba,kb->tka", rotations, signs)[:, None]  # world
    return track.project(corners)


def _framing(positions: np.ndarray, ranges: CameraRanges) -> np.ndarray:
    return np.concatenate([positions, _head_top(positions, ranges.head_top_m)[:, None]], axis=1)


def test_whole_body_cameras_frame_the_person_at_the_drawn_size(walking_clip):
    clip = walking_clip[::3]
    ranges = CameraRanges(image_sizes=SIZES, person_height_fraction=(0.3, 0.9))
    fractions = []
    for seed in range(30):
        track = sample_camera_track(np.random.default_rng(seed), ranges, clip)
        w, h = track.image_width, track.image_height
        assert track.is_fixed and track.out_of_frame == ""
        assert np.all(track.depths(clip) > ranges.min_depth_m)
        # Every padded point of every frame inside the image, with the margin.
        uv = _padded_corner_pixels(track, _framing(clip, ranges), ranges.body_padding_m)
        m = ranges.margin_fraction
        assert uv[..., 0].min() >= m * w - 1e-6 and uv[..., 0].max() <= (1 - m) * w + 1e-6
        assert uv[..., 1].min() >= m * h - 1e-6 and uv[..., 1].max() <= (1 - m) * h + 1e-6
        # The person's height: the padded body's vertical extent on its tallest frame.
        height = np.max(uv[..., 1].max(axis=(1, 2)) - uv[..., 1].min(axis=(1, 2))) / h
        assert height == pytest.approx(track.person_height_fraction, abs=1e-6)
        assert height == pytest.approx(person_height_px(track, clip, ranges) / h, abs=1e-9)
        fractions.append(height)
        lo, hi = ranges.focal_length_mm
        assert lo - 1e-6 <= track.camera.focal_length_mm <= hi + 1e-6
        assert ranges.height_m[0] <= track.camera.position[2] <= ranges.height_m[1]
    # The walking clip fits most drawn sizes exactly; the rest stay in view, smaller.
    assert np.mean([0.3 - 1e-6 <= f <= 0.9 + 1e-6 for f in fractions]) > 0.8
    assert max(fractions) > 0.6 and min(fractions) < 0.5  # spread over the range, not pinned at one end


def test_a_standing_subject_fills_anything_from_a_third_to_nearly_all_of_the_frame():
    standing = np.broadcast_to(canonical_rest_positions(), (4, 24, 3)).copy()
    for lo, hi in ((0.3, 0.32), (0.93, 0.95)):
        ranges = CameraRanges(image_sizes=SIZES, person_height_fraction=(lo, hi))
        for seed in range(8):
            track = sample_camera_track(np.random.default_rng(seed), ranges, standing)
            fraction = person_height_px(track, standing, ranges) / track.image_height
            assert lo - 1e-6 <= fraction <= hi + 1e-6, (seed, fraction)


def test_partly_out_clips_have_feet_or_hands_out_of_the_frame_and_the_torso_in(walking_clip):
    clip = walking_clip[::3]
    ranges = CameraRanges(image_sizes=SIZES, partly_out_probability=1.0)
    parts = []
    for seed in range(24):
        track = sample_camera_track(np.random.default_rng(seed), ranges, clip)
        parts.append(track.out_of_frame)
        if not track.out_of_frame:
            continue  # no attempt fitted: framed whole
        w, h = track.image_width, track.image_height
        uv = track.project(clip)
        outside = (uv[..., 0] < 0) | (uv[..., 0] > w) | (uv[..., 1] < 0) | (uv[..., 1] > h)
        part = [JOINT_INDEX[n] for n in OUT_OF_FRAME_PARTS[track.out_of_frame]]
        assert outside[:, part].any(), (seed, track.out_of_frame)  # a joint of the part leaves the frame
        core = [JOINT_INDEX[n] for n in CORE_JOINTS]
        corners = _padded_corner_pixels(track, clip[:, core], ranges.body_padding_m)
        assert corners[..., 0].min() >= 0 and corners[..., 0].max() <= w
        assert corners[..., 1].min() >= 0 and corners[..., 1].max() <= h
        assert np.all(track.depths(clip) > 0)
    assert parts.count("") <= 4 and "feet" in parts and "hands" in parts, parts


def test_the_image_size_is_drawn_per_clip_from_the_list_and_fixed_by_the_seed(walking_clip):
    clip = walking_clip[::6]
    ranges = CameraRanges(image_sizes=SIZES)
    drawn = [sample_camera_track(np.random.default_rng(seed), ranges, clip) for seed in range(45)]
    sizes = [(t.image_width, t.image_height) for t in drawn]
    assert {s: sizes.count(s) for s in SIZES} == {s: sizes.count(s) for s in set(sizes)}  # only listed sizes
    assert min(sizes.count(s) for s in SIZES) >= 8  # each about a third
    again = sample_camera_track(np.random.default_rng(7), ranges, clip)
    assert (again.image_width, again.image_height) == sizes[7]
    np.testing.assert_array_equal(again.world_to_camera, drawn[7].world_to_camera)
    np.testing.assert_array_equal(again.intrinsics, drawn[7].intrinsics)
    w, h = sizes[7]
    np.testing.assert_allclose(again.intrinsics[:2, 2], [w / 2, h / 2])
    assert again.camera.f_px == pytest.approx(again.camera.focal_length_mm / 36.0 * w)  # horizontal fit


def test_handheld_drift_is_small_smooth_and_recorded_per_frame(walking_clip):
    amplitude = np.radians(1.0)
    ranges = CameraRanges(handheld_probability=1.0, handheld_amplitude_rad=amplitude)
    track = sample_camera_track(np.random.default_rng(4), ranges, walking_clip, fps=30.0)
    assert not track.is_fixed and track.world_to_camera.shape == (len(walking_clip), 4, 4)
    np.testing.assert_array_equal(track.world_to_camera[0], track.camera.world_to_camera)
    rotations = track.world_to_camera[:, :3, :3]
    relative = rotations @ rotations[0].T  # the drift in camera axes
    angles = np.degrees(matrix_to_axis_angle(relative))
    assert np.abs(angles[:, :2]).max() <= 1.0 + 1e-9 and np.abs(angles[:, 2]).max() <= 0.5 + 1e-9
    assert np.abs(angles).max() > 0.05  # it does move
    # Smooth: below 0.4 Hz, a degree's drift turns at most ~2.5 degrees a second.
    steps = np.degrees(matrix_to_axis_angle(rotations[1:] @ np.swapaxes(rotations[:-1], 1, 2)))
    assert np.linalg.norm(steps, axis=-1).max() < 2.5 / 30.0
    # The camera turns about its own centre.
    for t in range(track.num_frames):
        np.testing.assert_allclose(track.frame(t).position, track.camera.position, atol=1e-9)
    # The framing holds on every drifted frame.
    uv = _padded_corner_pixels(track, _framing(walking_clip, ranges), ranges.body_padding_m)
    assert uv[..., 0].min() >= 0 and uv[..., 0].max() <= track.image_width
    assert uv[..., 1].min() >= 0 and uv[..., 1].max() <= track.image_height
    record = to_shard_camera(track)
    np.testing.assert_array_equal(record.extrinsics_world_to_camera, track.world_to_camera)
    np.testing.assert_array_equal(extrinsics_per_frame(track, track.num_frames), track.world_to_camera)


def test_drift_angles_stay_within_their_amplitude_and_start_at_zero():
    angles = drift_angles(np.random.default_rng(0), 900, 30.0, 0.02)
    assert angles.shape == (900, 3) and np.all(angles[0] == 0)
    assert np.abs(angles[:, :2]).max() <= 0.02 + 1e-12 and np.abs(angles[:, 2]).max() <= 0.01 + 1e-12
    assert np.abs(angles[:, :2]).max() > 0.005
    np.testing.assert_allclose(drift_rotations(angles[:1])[0], np.eye(3))


def test_a_track_projects_each_frame_through_its_own_pose(walking_clip):
    ranges = CameraRanges(handheld_probability=1.0, handheld_amplitude_rad=np.radians(3.0), image_sizes=((96, 54),))
    track = sample_camera_track(np.random.default_rng(2), ranges, walking_clip)
    uv, depth = track.project(walking_clip), track.depths(walking_clip)
    for t in (0, 17, len(walking_clip) - 1):
        np.testing.assert_allclose(uv[t], project_points(track.frame(t), walking_clip[t]), atol=1e-9)
        np.testing.assert_allclose(depth[t], point_depths(track.frame(t), walking_clip[t]), atol=1e-12)
    assert np.abs(uv[-1] - project_points(track.camera, walking_clip[-1])).max() > 0.1  # the drift shows


def test_the_defaults_give_one_fixed_camera_with_the_whole_body_in_view(walking_clip):
    track = sample_camera_track(np.random.default_rng(3), CameraRanges(), walking_clip[::6])
    assert track.is_fixed and track.out_of_frame == ""
    fixed = sample_camera(np.random.default_rng(3), CameraRanges(), walking_clip[::6])
    np.testing.assert_array_equal(fixed.world_to_camera, track.camera.world_to_camera)
    with pytest.raises(ValueError, match="use sample_camera_track"):
        sample_camera(np.random.default_rng(3), CameraRanges(handheld_probability=0.5), walking_clip)


def test_sampled_camera_aims_at_the_clip_bounding_box_centre(walking_clip):
    cam = sample_camera(np.random.default_rng(3), CameraRanges(), walking_clip)
    flat = np.concatenate([walking_clip.reshape(-1, 3), _head_top(walking_clip, CameraRanges().head_top_m)])
    centre = 0.5 * (flat.min(0) + flat.max(0))
    np.testing.assert_allclose(project_points(cam, centre), [256, 256], atol=1e-6)


def test_azimuths_cover_the_circle_uniformly(walking_clip):
    clip = walking_clip[::10]  # fewer frames: the framing test is the same, just faster
    target = 0.5 * (clip.reshape(-1, 3).min(0) + clip.reshape(-1, 3).max(0))
    azimuths = []
    for seed in range(160):
        cam = sample_camera(np.random.default_rng(seed), CameraRanges(), clip)
        offset = cam.position - target
        azimuths.append(np.arctan2(offset[1], offset[0]) % (2 * np.pi))
    counts, _ = np.histogram(azimuths, bins=8, range=(0, 2 * np.pi))
    assert counts.min() >= 10, counts  # expected 20 per bin


def test_sampling_is_deterministic_for_a_seed(walking_clip):
    ranges = CameraRanges(image_sizes=SIZES, partly_out_probability=0.5, handheld_probability=0.5)
    a = sample_camera_track(np.random.default_rng(11), ranges, walking_clip)
    b = sample_camera_track(np.random.default_rng(11), ranges, walking_clip)
    c = sample_camera_track(np.random.default_rng(12), ranges, walking_clip)
    np.testing.assert_array_equal(a.world_to_camera, b.world_to_camera)
    np.testing.assert_array_equal(a.intrinsics, b.intrinsics)
    assert a.out_of_frame == b.out_of_frame
    assert not np.allclose(a.world_to_camera[0], c.world_to_camera[0])


def test_a_far_travelling_clip_stays_in_view_even_when_it_cannot_be_big():
    motion = example_motion(150, 30.0, np.random.default_rng(1))  # ~6 m of walking
    clip = forward_kinematics(motion.rotations_quat_wxyz, canonical_rest_offsets(), motion.root_translation).positions
    ranges = CameraRanges(person_height_fraction=(0.9, 0.95), image_sizes=((96, 54),))
    for seed in range(3):
        track = sample_camera_track(np.random.default_rng(seed), ranges, clip)
        assert np.all(in_view_mask(track.camera, clip, margin_px=0.02 * 54))  # in view wins over size


def test_a_camera_track_checks_its_frames():
    cam = front_camera()
    moved = cam.world_to_camera.copy()
    moved[0, 3] += 1.0
    with pytest.raises(ValueError, match="frame 0 must be the camera's own pose"):
        CameraTrack(cam, np.stack([moved, moved]))
    with pytest.raises(ValueError, match=r"\(T, 4, 4\)"):
        CameraTrack(cam, cam.world_to_camera)
    with pytest.raises(ValueError, match="out_of_frame"):
        CameraTrack.fixed(cam, 2, out_of_frame="knees")
    track = CameraTrack.fixed(cam, 3)
    assert track.is_fixed and track.num_frames == 3 and not track.world_to_camera.flags.writeable
    with pytest.raises(ValueError, match="3-frame camera"):
        track.project(np.zeros((2, 5, 3)))


def canonical_rest_positions() -> np.ndarray:
    """(24, 3) the canonical body standing in its T-pose, feet on the floor."""
    return rest_positions(canonical_rest_offsets()) + [0.0, 0.0, canonical_pelvis_height()]


def test_impossible_framing_raises_a_clear_error():
    clip = np.zeros((2, 24, 3))
    clip[1, :, 2] = 200.0  # 200 m apart vertically: no lens in range frames both from 40 m
    with pytest.raises(ValueError, match="keeps this clip in view"):
        sample_camera(np.random.default_rng(0), CameraRanges(max_attempts=2), clip)


def test_bad_inputs_are_rejected():
    with pytest.raises(ValueError):
        sample_camera(np.random.default_rng(0), CameraRanges(), np.zeros((24, 3)))
    with pytest.raises(ValueError):
        CameraRanges(distance_m=(5.0, 3.0))
    with pytest.raises(ValueError):
        PinholeCamera(np.eye(3), np.diag([1.0, 1.0, -1.0, 1.0]), W, H, 50.0)
