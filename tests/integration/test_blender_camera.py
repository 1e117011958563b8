"""The numpy projection agrees with Blender's own camera (real bpy, in a subprocess)."""

import json
import subprocess
import sys

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.scene.camera import CameraRanges, PinholeCamera, project_points, sample_camera
from datagen.shards.example import example_motion
from datagen.skeleton import canonical_rest_offsets


def blender_pixels(tmp_path, camera: PinholeCamera, points: np.ndarray) -> np.ndarray:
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
