"""Blender's deformation of a subject posed by a clip, for checking against numpy skinning.

    python -m datagen.render.skinning_check SUBJECT_ID OUT.npz [--frames N]

Builds the subject's mesh and rig, keyframes N frames of a procedural walk on its body
and writes the clip and the vertices as Blender deforms them: rotations (T, J, 4),
root (T, 3), vertices (T, V, 3).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from datagen.motion.procedural import generate_clip
from datagen.scene.body import build_body_mesh, sample_appearance, sample_body_shape


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("subject", type=int)
    parser.add_argument("out")
    parser.add_argument("--frames", type=int, default=3)
    args = parser.parse_args(argv)

    from datagen.render.rig import build_subject, deformed_vertices, keyframe_motion
    from datagen.render.scene_builder import reset_scene

    shape = sample_body_shape(args.subject)
    appearance = sample_appearance(args.subject, shape)
    mesh = build_body_mesh(shape, appearance)
    clip = generate_clip(None, seed=args.subject, index=0, offsets=mesh.offsets, kind="walk")
    pick = np.linspace(0, clip.num_frames - 1, args.frames).astype(int)
    q, root = clip.rotations_quat_wxyz[pick], clip.root_translation[pick]
    scene = reset_scene()
    arm, mesh_obj = build_subject(scene, mesh, appearance)
    keyframe_motion(arm, q, root, mesh.joint_positions[0])
    vertices = np.stack([deformed_vertices(scene, mesh_obj, 1 + t) for t in range(len(pick))])
    np.savez(args.out, rotations_quat_wxyz=q, root_translation=root, vertices=vertices)
    return 0


if __name__ == "__main__":
    sys.exit(main())
