"""Small Blender scenes for the floor tests, run in a subprocess (bpy stays out of pytest):

    python -m tests.integration.floor_scene REQUEST.json

REQUEST: {"task": "shadow" | "floors", "out": folder, ...}; the renders go to ``out`` as
linear EXR (read back with ``read_hdri``) and ``out/result.json`` says what was built.

- ``shadow``: a photographic map (``hdri``, turned by ``rotation_z``), a shadow-catcher
  floor and a box standing on it, seen by ``camera``: three renders, ``background.exr``
  (no floor, no box), ``floor.exr`` (floor only) and ``box.exr`` (floor and box).
- ``floors``: one render per floor in ``floors`` (FloorMaterial fields) seen from above
  under ``hdri``, ``floor_<i>.exr``; plus, without rendering, which floor ``add_ground``
  builds for a shadow-catcher look under each engine.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from datagen.render.blender_camera import add_camera
from datagen.render.scene_builder import add_ground, apply_render_preset, reset_scene, set_world_hdri
from datagen.scene.camera import PinholeCamera
from datagen.scene.floor import FloorMaterial, GroundLook
from datagen.scene.render_preset import RenderPreset


def render_exr(scene, path: Path) -> None:
    import bpy

    settings = scene.render.image_settings
    settings.file_format = "OPEN_EXR"
    settings.color_depth = "32"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)


def new_scene(request: dict, engine: str = "CYCLES"):
    scene = reset_scene()
    preset = RenderPreset("test", engine, tuple(request["resolution"]), request["samples"], threads=2)
    apply_render_preset(scene, preset)
    set_world_hdri(scene, request["hdri"], request.get("rotation_z", 0.0), request.get("strength", 1.0))
    add_camera(scene, PinholeCamera.look_at(*request["camera"], *request["resolution"]))
    return scene


def add_box(scene, size: tuple[float, float, float]):
    import bpy

    sx, sy, sz = size
    corners = [(x * sx / 2, y * sy / 2, z * sz) for z in (0, 1) for y in (-1, 1) for x in (-1, 1)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    me = bpy.data.meshes.new("box")
    me.from_pydata(corners, [], faces)
    obj = bpy.data.objects.new("box", me)
    scene.collection.objects.link(obj)
    return obj


def shadow(request: dict, out: Path) -> dict:
    floor = GroundLook(FloorMaterial.sample(np.random.default_rng(0)), shadow_catcher=True)
    scene = new_scene(request)
    render_exr(scene, out / "background.exr")
    ground = add_ground(scene, floor)
    render_exr(scene, out / "floor.exr")
    add_box(scene, tuple(request["box"]))
    render_exr(scene, out / "box.exr")
    return {"is_shadow_catcher": bool(ground.is_shadow_catcher)}


def floors(request: dict, out: Path) -> dict:
    built = []
    for i, fields in enumerate(request["floors"]):
        material = FloorMaterial(**{k: tuple(v) if isinstance(v, list) else v for k, v in fields.items()})
        scene = new_scene(request)
        add_ground(scene, GroundLook(material))
        render_exr(scene, out / f"floor_{i}.exr")
        built.append(material.kind)
    fallback = {}
    material = FloorMaterial(**{k: tuple(v) if isinstance(v, list) else v for k, v in request["floors"][0].items()})
    for engine in ("CYCLES", "BLENDER_EEVEE", "BLENDER_WORKBENCH"):
        scene = new_scene(request, engine)
        ground = add_ground(scene, GroundLook(material, shadow_catcher=True))
        fallback[engine] = {
            "is_shadow_catcher": bool(ground.is_shadow_catcher),
            "material": ground.data.materials[0].name,
            "diffuse_color": list(ground.data.materials[0].diffuse_color)[:3],
        }
    return {"floors": built, "shadow_catcher_look": fallback}


def main(argv: list[str]) -> int:
    request = json.loads(Path(argv[0]).read_text())
    out = Path(request["out"])
    out.mkdir(parents=True, exist_ok=True)
    result = {"shadow": shadow, "floors": floors}[request["task"]](request, out)
    (out / "result.json").write_text(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
