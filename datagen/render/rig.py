"""The subject in Blender from Anny: armature, skinned mesh, UVs and materials of a ``SubjectBody``.

The one adapter between Anny and Blender. Bones carry Anny's names and rest heads, the
mesh is Anny's rest (A-pose) mesh with its UVs and skinning weights, so Blender's
armature deformation is Anny's own linear blend skinning. A pose is given as each Anny
bone's rotation from its rest frame in world axes (``SubjectBody.bone_rotations``); a
Blender pose bone turns in its own rest frame M (bone Y along the bone), so a bone
rotation R under a parent rotation P becomes ``M^T (P^T R) M`` on the pose bone, and the
root's head moves by its pose location in the root bone's frame.
"""

from __future__ import annotations

import numpy as np

from datagen.kinematics import global_to_local_rotations
from datagen.rotations import make_quat_continuous, matrix_to_quat_wxyz
from datagen.scene.body.regions import REGION_MATERIALS
from datagen.scene.body.subject import SubjectBody

BONE_LENGTH_M = 0.04  # leaf bones and bones whose child starts at their head


def bone_tails(heads: np.ndarray, parents: np.ndarray) -> np.ndarray:
    """(B, 3) a tail per bone: towards its first child's head, or on along its parent's direction."""
    tails = np.empty_like(heads)
    children: dict[int, list[int]] = {}
    for b, p in enumerate(parents):
        if p >= 0:
            children.setdefault(int(p), []).append(b)
    for b in range(len(heads)):
        ahead = [c for c in children.get(b, []) if np.linalg.norm(heads[c] - heads[b]) > 1e-3]
        if ahead:
            direction = heads[ahead[0]] - heads[b]
        elif parents[b] >= 0 and np.linalg.norm(heads[b] - heads[parents[b]]) > 1e-3:
            direction = heads[b] - heads[parents[b]]
        else:
            direction = np.array([0.0, 0.0, 1.0])
        tails[b] = heads[b] + BONE_LENGTH_M * direction / np.linalg.norm(direction)
    return tails


def _texture_image(name: str, texture: np.ndarray):
    """A Blender float image (scene-linear) holding ``texture`` (H, W, 3), packed into the file."""
    import bpy

    h, w = texture.shape[:2]
    image = bpy.data.images.new(name, w, h, alpha=False, float_buffer=True)
    rgba = np.ones((h, w, 4), dtype=np.float32)
    rgba[..., :3] = texture[::-1]  # Blender's rows run bottom-up (v up)
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def _material(name: str, image, roughness: float, sheen: float, subsurface: float, fallback_rgb):
    """A Principled BSDF whose base colour is the body texture through the mesh's UVs."""
    import bpy

    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*fallback_rgb, 1.0)  # what Workbench and the viewport show
    mat.use_nodes = True
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = nodes["Principled BSDF"]
    tex = nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.interpolation = "Linear"
    links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    bsdf.inputs["Roughness"].default_value = roughness
    if sheen:
        bsdf.inputs["Sheen Weight"].default_value = sheen
    if subsurface:
        bsdf.inputs["Subsurface Weight"].default_value = subsurface
        bsdf.inputs["Subsurface Radius"].default_value = (0.01, 0.004, 0.002)
    return mat


def _region_fallback_rgb(body: SubjectBody, region: int) -> tuple[float, float, float]:
    """The texture's mean colour over a region's triangles (for engines that show flat colours)."""
    rest = body.rig.rest
    uv = rest.face_uvs[body.face_regions == region].mean(axis=1)
    if not len(uv):
        return (0.5, 0.5, 0.5)
    h, w = body.texture.shape[:2]
    rows = np.clip(((1.0 - uv[:, 1]) * h).astype(int), 0, h - 1)
    cols = np.clip((uv[:, 0] * w).astype(int), 0, w - 1)
    return tuple(float(c) for c in body.texture[rows, cols].mean(axis=0))


def build_subject(scene, body: SubjectBody, name: str = "subject"):
    """Armature + skinned mesh + materials in ``scene``. Returns (armature_obj, mesh_obj)."""
    import bpy

    rest = body.rig.rest
    arm_data = bpy.data.armatures.new(f"{name}_armature")
    arm_obj = bpy.data.objects.new(f"{name}_armature", arm_data)
    scene.collection.objects.link(arm_obj)
    bpy.context.view_layer.objects.active = arm_obj
    bpy.ops.object.mode_set(mode="EDIT")
    tails = bone_tails(rest.bone_heads, rest.bone_parents)
    for b, bone_name in enumerate(rest.bone_names):
        bone = arm_data.edit_bones.new(bone_name)
        bone.head = rest.bone_heads[b].tolist()
        bone.tail = tails[b].tolist()
        bone.roll = 0.0
        if rest.bone_parents[b] >= 0:
            bone.parent = arm_data.edit_bones[rest.bone_names[rest.bone_parents[b]]]
            bone.use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in arm_obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"

    me = bpy.data.meshes.new(f"{name}_mesh")
    me.from_pydata(rest.vertices.tolist(), [], rest.faces.tolist())
    me.update()
    uv_layer = me.uv_layers.new(name="UVMap")
    uv_layer.data.foreach_set("uv", rest.face_uvs.astype(np.float32).ravel())  # loops follow face corner order
    image = _texture_image(f"{name}_texture", body.texture)
    for region, region_name in enumerate(body.region_names):
        look = REGION_MATERIALS[region_name]
        me.materials.append(
            _material(
                region_name, image, look.roughness, look.sheen, look.subsurface, _region_fallback_rgb(body, region)
            )
        )
    me.polygons.foreach_set("material_index", body.face_regions.astype(np.int32))
    me.polygons.foreach_set("use_smooth", np.ones(len(rest.faces), dtype=bool))
    mesh_obj = bpy.data.objects.new(f"{name}_mesh", me)
    scene.collection.objects.link(mesh_obj)
    mesh_obj.pass_index = 1  # Object Index pass: the subject's mask
    mesh_obj.parent = arm_obj
    groups = [mesh_obj.vertex_groups.new(name=bone_name) for bone_name in rest.bone_names]
    for b in range(rest.num_bones):
        rows, cols = np.nonzero((rest.weight_bones == b) & (rest.weights > 0))
        for w, idx in _weight_batches(rest.weights[rows, cols], rows):
            groups[b].add(idx, w, "REPLACE")
    modifier = mesh_obj.modifiers.new("armature", "ARMATURE")
    modifier.object = arm_obj
    modifier.use_vertex_groups = True
    return arm_obj, mesh_obj


def _weight_batches(values: np.ndarray, rows: np.ndarray):
    """Group vertices sharing a weight (rounded to 1e-5), since VertexGroup.add takes one weight."""
    rounded = np.round(values, 5)
    for w in np.unique(rounded):
        yield float(w), rows[rounded == w].tolist()


def bone_rest_matrices(arm_obj, names) -> np.ndarray:
    """(B, 3, 3) each named bone's rest orientation in armature space (bone Y along the bone)."""
    return np.array([np.array(arm_obj.data.bones[name].matrix_local.to_3x3()) for name in names])


def pose_quaternions(bone_rotations: np.ndarray, parents: np.ndarray, bone_rest: np.ndarray) -> np.ndarray:
    """(T, B, 4) pose-bone quaternions (w, x, y, z) for (T, B, 3, 3) world bone rotations: M^T (P^T R) M."""
    local = global_to_local_rotations(np.asarray(bone_rotations, dtype=np.float64), parents)
    return matrix_to_quat_wxyz(np.swapaxes(bone_rest, -1, -2)[None] @ local @ bone_rest[None])


def keyframe_motion(arm_obj, body: SubjectBody, bone_rotations: np.ndarray, root_head: np.ndarray, frame_start=1):
    """Keyframe every frame of a clip: (T, B, 3, 3) Anny bone rotations, (T, 3) root head (= pelvis) positions."""
    rest = body.rig.rest
    names = rest.bone_names
    bone_rest = bone_rest_matrices(arm_obj, names)
    # Continuous signs along time: Blender interpolates keyed quaternions component by component.
    quats = make_quat_continuous(pose_quaternions(bone_rotations, rest.bone_parents, bone_rest), axis=0)
    root_local = (np.asarray(root_head, dtype=np.float64) - rest.bone_heads[0]) @ bone_rest[0]  # M^T (t - rest)
    pose = arm_obj.pose.bones
    for t in range(quats.shape[0]):
        frame = frame_start + t
        for b, bone_name in enumerate(names):
            pose[bone_name].rotation_quaternion = quats[t, b].tolist()
            pose[bone_name].keyframe_insert("rotation_quaternion", frame=frame)
        pose[names[0]].location = root_local[t].tolist()
        pose[names[0]].keyframe_insert("location", frame=frame)


def deformed_vertices(scene, mesh_obj, frame: int) -> np.ndarray:
    """(V, 3) world positions of the skinned mesh's vertices at ``frame``, as Blender deforms them."""
    import bpy

    scene.frame_set(frame)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    evaluated = mesh_obj.evaluated_get(depsgraph)
    me = evaluated.to_mesh()
    try:
        coords = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", coords)
        world = np.array(evaluated.matrix_world)
        coords = coords.reshape(-1, 3) @ world[:3, :3].T + world[:3, 3]
    finally:
        evaluated.to_mesh_clear()
    return coords
