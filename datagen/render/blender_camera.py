"""Placing a ``datagen.scene.camera.PinholeCamera`` in a Blender scene, and Blender's own
projection of world points through it (to check the numpy projection against).

    python -m datagen.render.blender_camera IN.json OUT.json

reads {"camera": {intrinsics, world_to_camera, image_width, image_height,
focal_length_mm, sensor_width_mm}, "points": (N, 3)} and writes {"pixels": (N, 2)} as
Blender projects them (u right, v down from the top edge, in pixels).
"""

from __future__ import annotations

import json
import sys

import numpy as np

from datagen.scene.camera import PinholeCamera


def add_camera(scene, camera: PinholeCamera, name: str = "camera"):
    """Create a camera object matching ``camera`` (lens, sensor, resolution, pose); make it active."""
    import bpy
    from mathutils import Matrix

    data = bpy.data.cameras.new(name)
    lens = camera.blender_lens()
    data.lens = lens["lens"]
    data.sensor_width = lens["sensor_width"]
    data.sensor_fit = lens["sensor_fit"]
    data.shift_x, data.shift_y = lens["shift_x"], lens["shift_y"]
    data.clip_start, data.clip_end = 0.05, 500.0
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    obj.matrix_world = Matrix(camera.camera_to_world_blender().tolist())
    scene.camera = obj
    render = scene.render
    render.resolution_x, render.resolution_y = lens["resolution_x"], lens["resolution_y"]
    render.resolution_percentage = 100
    render.pixel_aspect_x, render.pixel_aspect_y = lens["pixel_aspect_x"], lens["pixel_aspect_y"]
    return obj


def blender_project(camera: PinholeCamera, points: np.ndarray) -> np.ndarray:
    """(N, 3) world points -> (N, 2) pixels by ``bpy_extras.object_utils.world_to_camera_view``."""
    import bpy
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    obj = add_camera(scene, camera)
    bpy.context.view_layer.update()
    out = []
    for p in np.asarray(points, dtype=np.float64):
        ndc = world_to_camera_view(scene, obj, Vector(p.tolist()))  # x right, y up from the bottom, in [0, 1]
        out.append([ndc.x * camera.image_width, (1.0 - ndc.y) * camera.image_height])
    return np.asarray(out)


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[0]) as handle:
        data = json.load(handle)
    camera = PinholeCamera(**{k: (np.asarray(v) if isinstance(v, list) else v) for k, v in data["camera"].items()})
    pixels = blender_project(camera, np.asarray(data["points"]))
    with open(argv[1], "w") as handle:
        json.dump({"pixels": pixels.tolist()}, handle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
