"""Read a BVH file with Blender's own importer and report its joint positions.

Checks that the BVH files this project writes open in animation tools as intended:

    python -m datagen.render.bvh_import FILE.bvh --frames 0 10 20 --out positions.json

writes {"joint_names": [...], "frames": [...], "positions": (F, J, 3) metres, Z up,
"fps": ...} as Blender sees them (default axes: the file's Y up becomes Blender's Z up).
"""

from __future__ import annotations

import argparse
import json
import sys


def blender_joint_positions(path: str, frames: list[int]) -> dict:
    import bpy  # only here: this module runs in a Blender-enabled process

    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_anim.bvh(
        filepath=path,
        axis_forward="-Z",
        axis_up="Y",
        global_scale=1.0,
        frame_start=1,
        use_fps_scale=False,
        update_scene_fps=True,
        rotate_mode="NATIVE",
    )
    armature = next(o for o in bpy.context.scene.objects if o.type == "ARMATURE")
    names = [b.name for b in armature.pose.bones]
    scene = bpy.context.scene
    positions = []
    for f in frames:
        scene.frame_set(f + 1)  # the importer starts the clip at frame 1
        positions.append([list(armature.matrix_world @ armature.pose.bones[n].head) for n in names])
    action = armature.animation_data.action
    return {
        "joint_names": names,
        "frames": frames,
        "positions": positions,
        "fps": scene.render.fps / scene.render.fps_base,
        "frame_range": list(action.frame_range),
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("bvh")
    parser.add_argument("--frames", type=int, nargs="+", default=[0])
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    result = blender_joint_positions(args.bvh, args.frames)
    with open(args.out, "w") as handle:
        json.dump(result, handle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
