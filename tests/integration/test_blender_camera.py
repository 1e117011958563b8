"""The numpy projection agrees with Blender's own camera (real bpy, in a subprocess), fixed or keyframed."""

import json
import subprocess
import sys

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.scene.camera import CameraRanges, PinholeCamera, project_points, sample_camera, sample_camera_track
from datagen.shards.example import example_motion
from datagen.skeleton import canonical_rest_offsets


def blender_pixels(tmp_path, camera: PinholeCamera, points: np.ndarray, per_frame: np.ndarray | None = None):
    """Blender's pixels of ``points`` (N, 3); with ``per_frame`` (T, 4, 4) extrinsics, of (T, N, 3) per frame."""
    request = {
        "camera": {
            "intrinsics": camera.intrinsics.tolist(),
            "world_to_camera": camera.world_to_camera.tolist(),
            "image_width": camera.image_width,
            "image_height": camera.image_height,
            "focal_length_mm": camera.focal_length_mm,
            "sensor_width_mm": camera.sensor_width_mm,
        },
        "points": points.tolist(),
    }
    if per_frame is not None:
        request["world_to_camera_per_frame"] = np.asarray(per_frame).tolist()
    (tmp_path / "in.json").write_text(json.dumps(request))
    result = subprocess.run(
        [sys.executable, "-m", "datagen.render.blender_camera", str(tmp_path / "in.json"), str(tmp_path / "out.json")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return np.asarray(json.loads((tmp_path / "out.json").read_text())["pixels"])


def test_projection_matches_blender_within_half_a_pixel(tmp_path):
    rng = np.random.default_rng(5)
    motion = example_motion(60, 30.0, rng)
    joints = forward_kinematics(motion.rotations_quat_wxyz, canonical_rest_offsets(), motion.root_translation).positions
    camera = sample_camera(rng, CameraRanges(), joints)
    points = joints[::10].reshape(-1, 3)
    ours = project_points(camera, points)
    theirs = blender_pixels(tmp_path, camera, points)
    assert np.abs(ours - theirs).max() < 0.5
    # A portrait-shaped image and a long lens too.
    camera = PinholeCamera.look_at([2.0, -6.0, 1.2], [0.0, 0.0, 1.0], 85.0, 160, 256)
    assert np.abs(project_points(camera, points) - blender_pixels(tmp_path, camera, points)).max() < 0.5


def test_a_drifting_camera_is_keyframed_so_blender_projects_each_frame_like_numpy(tmp_path):
    rng = np.random.default_rng(8)
    motion = example_motion(24, 30.0, rng)
    joints = forward_kinematics(motion.rotations_quat_wxyz, canonical_rest_offsets(), motion.root_translation).positions
    ranges = CameraRanges(image_sizes=((192, 108),), handheld_probability=1.0, handheld_amplitude_rad=np.radians(6.0))
    track = sample_camera_track(rng, ranges, joints, fps=5.0)  # a slow frame rate: large turns over 24 frames
    assert not track.is_fixed
    points = joints[:, ::4]  # (T, 6, 3)
    ours = track.project(points)
    theirs = blender_pixels(tmp_path, track.camera, points, track.world_to_camera)
    assert theirs.shape == ours.shape == (len(joints), 6, 2)
    assert np.abs(ours - theirs).max() < 0.5
    # The camera really turned: frame 0's pose puts the last frame's points elsewhere.
    assert np.abs(project_points(track.camera, points[-1]) - ours[-1]).max() > 2.0
