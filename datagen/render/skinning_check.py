"""Blender's deformation of a subject posed by a clip, for checking against Anny's own skinning.

    python -m datagen.render.skinning_check SUBJECT_ID OUT.npz [--frames N]

Builds the subject's body and rig, keyframes N frames of a procedural walk on its body
(hands posed too) and writes the Anny bone rotations (T, B, 3, 3), the root head (T, 3)
and the vertices as Blender deforms them (T, V, 3).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.motion.procedural import generate_clip
from datagen.scene.body.subject import subject_body


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("subject", type=int)
    parser.add_argument("out")
    parser.add_argument("--frames", type=int, default=3)
    args = parser.parse_args(argv)

    from datagen.render.rig import build_subject, deformed_vertices, keyframe_motion
    from datagen.render.scene_builder import reset_scene

    body = subject_body(args.subject)
    clip = generate_clip(None, seed=args.subject, index=0, offsets=body.offsets, kind="walk")
    pick = np.linspace(0, clip.num_frames - 1, args.frames).astype(int)
    fk = forward_kinematics(clip.rotations_quat_wxyz[pick], body.offsets, clip.root_translation[pick])
    bones = body.bone_rotations(fk.rotations, np.random.default_rng(args.subject), clip.fps)
    root = fk.positions[:, 0]
    scene = reset_scene()
    arm, mesh_obj = build_subject(scene, body)
    keyframe_motion(arm, body, bones, root)
    vertices = np.stack([deformed_vertices(scene, mesh_obj, 1 + t) for t in range(len(pick))])
    np.savez(args.out, bone_rotations=bones, root_head=root, vertices=vertices, joints=fk.positions)
    return 0


if __name__ == "__main__":
    sys.exit(main())
