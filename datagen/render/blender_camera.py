"""Placing a clip's camera (``datagen.scene.camera.PinholeCamera`` or ``CameraTrack``) in a
Blender scene, and Blender's own projection of world points through it (to check the
numpy projection against).

    python -m datagen.render.blender_camera IN.json OUT.json

reads {"camera": {intrinsics, world_to_camera, image_width, image_height,
focal_length_mm, sensor_width_mm}, "points": (N, 3)} and writes {"pixels": (N, 2)} as
Blender projects them (u right, v down from the top edge, in pixels). With
"world_to_camera_per_frame": (T, 4, 4) beside the camera (frame 0 its own pose) and
"points": (T, N, 3), the camera is keyframed per frame and frame t's points are projected
on Blender's frame 1 + t: "pixels" is (T, N, 2).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from datagen.scene.camera import CameraTrack, PinholeCamera, opencv_to_blender_camera_to_world


def add_camera(scene, camera: PinholeCamera | CameraTrack, name: str = "camera", first_frame: int = 1):
    """Create a camera object matching ``camera`` (lens, sensor, resolution, pose); make it active.

    A ``CameraTrack`` that moves is keyframed on every frame from ``first_frame`` (frame t
    of the track on Blender's frame ``first_frame + t``); a fixed one is placed once.
    """
    import bpy
    from mathutils import Matrix

    track = camera if isinstance(camera, CameraTrack) else None
    pinhole = track.camera if track is not None else camera
    data = bpy.data.cameras.new(name)
    lens = pinhole.blender_lens()
    data.lens = lens["lens"]
    data.sensor_width = lens["sensor_width"]
    data.sensor_fit = lens["sensor_fit"]
    data.shift_x, data.shift_y = lens["shift_x"], lens["shift_y"]
    data.clip_start, data.clip_end = 0.05, 500.0
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    obj.matrix_world = Matrix(pinhole.camera_to_world_blender().tolist())
    if track is not None and not track.is_fixed:
        # Quaternions: no Euler wrap between neighbouring keys. Frames render at whole
        # frame numbers, where each key's pose holds exactly.
        obj.rotation_mode = "QUATERNION"
        for t, world_to_camera in enumerate(track.world_to_camera):
            obj.matrix_world = Matrix(opencv_to_blender_camera_to_world(world_to_camera).tolist())
            obj.keyframe_insert("location", frame=first_frame + t)
            obj.keyframe_insert("rotation_quaternion", frame=first_frame + t)
    scene.camera = obj
    render = scene.render
    render.resolution_x, render.resolution_y = lens["resolution_x"], lens["resolution_y"]
    render.resolution_percentage = 100
    render.pixel_aspect_x, render.pixel_aspect_y = lens["pixel_aspect_x"], lens["pixel_aspect_y"]
    return obj


def blender_project(camera: PinholeCamera | CameraTrack, points: np.ndarray) -> np.ndarray:
    """World points -> pixels by ``bpy_extras.object_utils.world_to_camera_view``.

    A ``PinholeCamera``: (N, 3) -> (N, 2). A ``CameraTrack``: (T, N, 3) -> (T, N, 2),
    frame t's points through the keyframed camera on Blender's frame 1 + t.
    """
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    obj = add_camera(scene, camera)
    points = np.asarray(points, dtype=np.float64)
    per_frame = points if isinstance(camera, CameraTrack) else points[None]
    out = []
    for t, frame_points in enumerate(per_frame):
        scene.frame_set(1 + t)
        bpy.context.view_layer.update()
        row = []
        for p in frame_points:
            ndc = world_to_camera_view(scene, obj, Vector(p.tolist()))  # x right, y up from the bottom, in [0, 1]
            row.append([ndc.x * camera.image_width, (1.0 - ndc.y) * camera.image_height])
        out.append(row)
    out = np.asarray(out)
    return out if isinstance(camera, CameraTrack) else out[0]


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[0]) as handle:
        data = json.load(handle)
    camera = PinholeCamera(**{k: (np.asarray(v) if isinstance(v, list) else v) for k, v in data["camera"].items()})
    if "world_to_camera_per_frame" in data:
        camera = CameraTrack(camera, np.asarray(data["world_to_camera_per_frame"]))
    pixels = blender_project(camera, np.asarray(data["points"]))
    with open(argv[1], "w") as handle:
        json.dump({"pixels": pixels.tolist()}, handle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
