"""The subject in Blender: armature, skinned mesh and materials from a ``BodyMesh``.

Bones carry smpl24 joint names; a bone's head is its joint's rest position. smpl24 local
rotations are parent-relative in frames that are world-aligned at rest, while a Blender
pose bone rotates in its own rest frame B (bone Y along the bone), so a local rotation
L becomes ``B^T L B`` on the pose bone, and the root's translation is given in the root
bone's frame relative to its rest position.
"""

from __future__ import annotations

import numpy as np

from datagen.rotations import matrix_to_quat_wxyz, quat_wxyz_to_matrix
from datagen.scene.body.appearance import Appearance
from datagen.scene.body.mesh import BodyMesh
from datagen.skeleton import JOINT_NAMES, PARENTS

# Where a bone's tail points: its main child, or (for leaves) along its parent's bone.
_TAIL_CHILD = {
    "pelvis": "spine1", "spine1": "spine2", "spine2": "spine3", "spine3": "neck", "neck": "head",
    "left_hip": "left_knee", "left_knee": "left_ankle", "left_ankle": "left_foot",
    "right_hip": "right_knee", "right_knee": "right_ankle", "right_ankle": "right_foot",
    "left_collar": "left_shoulder", "left_shoulder": "left_elbow", "left_elbow": "left_wrist", "left_wrist": "left_hand",
    "right_collar": "right_shoulder", "right_shoulder": "right_elbow", "right_elbow": "right_wrist",
    "right_wrist": "right_hand",
}  # fmt: skip
_LEAF_TAIL = {
    "head": (0.0, 0.0, 0.15),
    "left_foot": (0.0, -0.06, 0.0),
    "right_foot": (0.0, -0.06, 0.0),
    "left_hand": (0.08, 0.0, 0.0),
    "right_hand": (-0.08, 0.0, 0.0),
}


def bone_tails(joint_positions: np.ndarray) -> np.ndarray:
    """(J, 3) tail position of each bone for (J, 3) rest joint positions."""
    tails = np.empty_like(joint_positions)
    index = {n: i for i, n in enumerate(JOINT_NAMES)}
    for j, name in enumerate(JOINT_NAMES):
        if name in _TAIL_CHILD:
            tails[j] = joint_positions[index[_TAIL_CHILD[name]]]
        else:
            tails[j] = joint_positions[j] + np.asarray(_LEAF_TAIL[name])
    return tails


def _material(name: str, rgb, roughness: float, sheen: float = 0.0, subsurface: float = 0.0):
    import bpy

    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*rgb, 1.0)  # what Workbench and the viewport show
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    if sheen:
        bsdf.inputs["Sheen Weight"].default_value = sheen
    if subsurface:
        bsdf.inputs["Subsurface Weight"].default_value = subsurface
        bsdf.inputs["Subsurface Radius"].default_value = (0.01, 0.004, 0.002)
    return mat


def _shirt_material(appearance: Appearance):
    """Solid, horizontally striped or checked cloth, in object coordinates (moves with the body)."""
    mat = _material("shirt", appearance.shirt_rgb, 0.8, sheen=0.3)
    if appearance.shirt_pattern == "solid":
        return mat
    nodes, links = mat.node_tree.nodes, mat.node_tree.links
    bsdf = nodes["Principled BSDF"]
    coords = nodes.new("ShaderNodeTexCoord")
    if appearance.shirt_pattern == "checks":
        pattern = nodes.new("ShaderNodeTexChecker")
        pattern.inputs["Scale"].default_value = 1.0 / appearance.shirt_pattern_scale_m
        pattern.inputs["Color1"].default_value = (*appearance.shirt_rgb, 1.0)
        pattern.inputs["Color2"].default_value = (*appearance.shirt_pattern_rgb, 1.0)
        links.new(coords.outputs["Object"], pattern.inputs["Vector"])
        links.new(pattern.outputs["Color"], bsdf.inputs["Base Color"])
        return mat
    # Stripes: fract(height / period) through a two-step ramp, a square wave in height.
    xyz = nodes.new("ShaderNodeSeparateXYZ")
    scaled = nodes.new("ShaderNodeMath")
    scaled.operation = "MULTIPLY"
    scaled.inputs[1].default_value = 1.0 / appearance.shirt_pattern_scale_m
    fract = nodes.new("ShaderNodeMath")
    fract.operation = "FRACT"
    ramp = nodes.new("ShaderNodeValToRGB")
    ramp.color_ramp.interpolation = "CONSTANT"
    ramp.color_ramp.elements[0].color = (*appearance.shirt_rgb, 1.0)
    ramp.color_ramp.elements[1].position = 0.5
    ramp.color_ramp.elements[1].color = (*appearance.shirt_pattern_rgb, 1.0)
    links.new(coords.outputs["Object"], xyz.inputs["Vector"])
    links.new(xyz.outputs["Z"], scaled.inputs[0])
    links.new(scaled.outputs["Value"], fract.inputs[0])
    links.new(fract.outputs["Value"], ramp.inputs["Fac"])
    links.new(ramp.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def region_materials(appearance: Appearance) -> dict[str, object]:
    """One material per mesh region."""
    return {
        "skin": _material("skin", appearance.skin_rgb, 0.5, subsurface=0.1),
        "hair": _material("hair", appearance.hair_rgb, 0.45),
        "eyes": _material("iris", appearance.eye_rgb, 0.15),
        "eye_whites": _material("eye_white", appearance.eye_white_rgb, 0.15),
        "lips": _material("lips", appearance.lip_rgb, 0.4, subsurface=0.1),
        "shirt": _shirt_material(appearance),
        "legwear": _material("legwear", appearance.legwear_rgb, 0.85, sheen=0.3),
        "shoes": _material("shoes", appearance.shoes_rgb, 0.35),
    }


def build_subject(scene, mesh: BodyMesh, appearance: Appearance, name: str = "subject"):
    """Armature + skinned mesh + materials in ``scene``. Returns (armature_obj, mesh_obj)."""
    import bpy

    # -- armature in edit mode: bones from the rest joints -----------------------------
    arm_data = bpy.data.armatures.new(f"{name}_armature")
    arm_obj = bpy.data.objects.new(f"{name}_armature", arm_data)
    scene.collection.objects.link(arm_obj)
    bpy.context.view_layer.objects.active = arm_obj
    bpy.ops.object.mode_set(mode="EDIT")
    tails = bone_tails(mesh.joint_positions)
    for j, joint in enumerate(JOINT_NAMES):
        bone = arm_data.edit_bones.new(joint)
        bone.head = mesh.joint_positions[j].tolist()
        bone.tail = tails[j].tolist()
        bone.roll = 0.0
        if PARENTS[j] >= 0:
            bone.parent = arm_data.edit_bones[JOINT_NAMES[PARENTS[j]]]
            bone.use_connect = False
    bpy.ops.object.mode_set(mode="OBJECT")
    for pose_bone in arm_obj.pose.bones:
        pose_bone.rotation_mode = "QUATERNION"

    # -- the skinned mesh ------------------------------------------------------------
    me = bpy.data.meshes.new(f"{name}_mesh")
    me.from_pydata(mesh.vertices.tolist(), [], mesh.faces.tolist())
    me.update()
    materials = region_materials(appearance)
    for region in mesh.region_names:
        me.materials.append(materials[region])
    me.polygons.foreach_set("material_index", mesh.face_regions.astype(np.int32))
    me.polygons.foreach_set("use_smooth", np.ones(len(mesh.faces), dtype=bool))
    mesh_obj = bpy.data.objects.new(f"{name}_mesh", me)
    scene.collection.objects.link(mesh_obj)
    mesh_obj.pass_index = 1  # Object Index pass: the subject's mask
    mesh_obj.parent = arm_obj
    joints, weights = mesh.top_influences()
    groups = [mesh_obj.vertex_groups.new(name=joint) for joint in JOINT_NAMES]
    for j in range(len(JOINT_NAMES)):
        rows, cols = np.nonzero((joints == j) & (weights > 0))
        for w, idx in _weight_batches(weights[rows, cols], rows):
            groups[j].add(idx, w, "REPLACE")
    modifier = mesh_obj.modifiers.new("armature", "ARMATURE")
    modifier.object = arm_obj
    modifier.use_vertex_groups = True
    return arm_obj, mesh_obj


def _weight_batches(values: np.ndarray, rows: np.ndarray):
    """Group vertices sharing a weight (rounded to 1e-4), since VertexGroup.add takes one weight."""
    rounded = np.round(values, 4)
    for w in np.unique(rounded):
        yield float(w), rows[rounded == w].tolist()


def bone_rest_rotations(arm_obj) -> np.ndarray:
    """(J, 3, 3) each bone's rest orientation in armature space (bone Y along the bone)."""
    return np.array([np.array(arm_obj.data.bones[n].matrix_local.to_3x3()) for n in JOINT_NAMES])


def pose_quaternions(local_quat_wxyz: np.ndarray, bone_rest: np.ndarray) -> np.ndarray:
    """(T, J, 4) smpl24 local rotations -> (T, J, 4) pose-bone quaternions (w, x, y, z): B^T L B."""
    L = quat_wxyz_to_matrix(np.asarray(local_quat_wxyz, dtype=np.float64))  # (T, J, 3, 3)
    B = bone_rest[None]
    return matrix_to_quat_wxyz(np.swapaxes(B, -1, -2) @ L @ B)


def keyframe_motion(
    arm_obj, local_quat_wxyz: np.ndarray, root_translation: np.ndarray, rest_pelvis: np.ndarray, frame_start: int = 1
) -> None:
    """Keyframe every frame of a clip: (T, J, 4) local quat_wxyz, (T, 3) pelvis positions."""
    bone_rest = bone_rest_rotations(arm_obj)
    quats = pose_quaternions(local_quat_wxyz, bone_rest)
    root_local = (np.asarray(root_translation, dtype=np.float64) - rest_pelvis) @ bone_rest[0]  # B^T (t - rest)
    pose = arm_obj.pose.bones
    for t in range(quats.shape[0]):
        frame = frame_start + t
        for j, joint in enumerate(JOINT_NAMES):
            pose[joint].rotation_quaternion = quats[t, j].tolist()
            pose[joint].keyframe_insert("rotation_quaternion", frame=frame)
        pose["pelvis"].location = root_local[t].tolist()
        pose["pelvis"].keyframe_insert("location", frame=frame)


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
