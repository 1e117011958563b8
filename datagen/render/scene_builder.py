"""Building a render scene in Blender: HDRI world, ground plane, camera, render settings.

Every random choice (ground material, HDRI rotation and intensity) is made by the
caller from an explicit ``numpy.random.Generator`` and passed in; this module only
applies them, so a scene is reproducible from its seed.
"""

from __future__ import annotations

from datagen.scene.floor import GroundLook
from datagen.scene.render_preset import RenderPreset


def reset_scene():
    """An empty scene (factory settings, nothing in it). Returns the scene."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    return bpy.context.scene


def set_world_hdri(scene, path: str, rotation_z: float, strength: float) -> None:
    """Light the scene with an equirectangular map turned by ``rotation_z`` radians about +Z."""
    import bpy

    world = bpy.data.worlds.new("world")
    scene.world = world
    world.use_nodes = True
    nodes, links = world.node_tree.nodes, world.node_tree.links
    nodes.clear()
    coords = nodes.new("ShaderNodeTexCoord")
    mapping = nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0.0, 0.0, -rotation_z)  # turning the map turns the light
    env = nodes.new("ShaderNodeTexEnvironment")
    env.image = bpy.data.images.load(path, check_existing=True)
    if tuple(env.image.size) == (0, 0):  # Blender loads a corrupt file as an empty image, not an error
        raise OSError(f"HDRI {path}: Blender cannot read it (empty or corrupt image)")
    background = nodes.new("ShaderNodeBackground")
    background.inputs["Strength"].default_value = strength
    output = nodes.new("ShaderNodeOutputWorld")
    links.new(coords.outputs["Generated"], mapping.inputs["Vector"])
    links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    links.new(env.outputs["Color"], background.inputs["Color"])
    links.new(background.outputs["Background"], output.inputs["Surface"])


def add_ground(scene, look: GroundLook, size_m: float = 40.0):
    """A floor at z = 0 so the feet have something to stand on and cast a shadow onto."""
    import bpy

    me = bpy.data.meshes.new("ground")
    h = size_m / 2
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new("ground", me)
    scene.collection.objects.link(obj)
    mat = bpy.data.materials.new("ground")
    mat.diffuse_color = (*look.rgb, 1.0)
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Roughness"].default_value = look.roughness
    if look.tile_m > 0:
        checker = mat.node_tree.nodes.new("ShaderNodeTexChecker")
        checker.inputs["Scale"].default_value = size_m / look.tile_m / 2  # generated coords span the plane
        checker.inputs["Color1"].default_value = (*look.rgb, 1.0)
        checker.inputs["Color2"].default_value = (*(0.8 * c for c in look.rgb), 1.0)
        mat.node_tree.links.new(checker.outputs["Color"], bsdf.inputs["Base Color"])
    else:
        bsdf.inputs["Base Color"].default_value = (*look.rgb, 1.0)
    me.materials.append(mat)
    return obj


def apply_render_preset(scene, preset: RenderPreset) -> None:
    """Engine, resolution, samples, denoising, colour management and threads."""
    render = scene.render
    render.engine = preset.engine
    render.resolution_x, render.resolution_y = preset.resolution
    render.resolution_percentage = 100
    render.film_transparent = False
    if preset.threads:
        render.threads_mode, render.threads = "FIXED", preset.threads
    scene.view_settings.view_transform = preset.view_transform
    scene.view_settings.look = "None"
    if preset.engine == "CYCLES":
        cycles = scene.cycles
        cycles.device = "CPU"
        cycles.samples = preset.samples
        cycles.use_adaptive_sampling = False
        cycles.use_denoising = preset.denoise
        cycles.max_bounces = preset.max_bounces
        cycles.seed = 0
    elif preset.engine == "BLENDER_EEVEE":
        scene.eevee.taa_render_samples = preset.samples
    elif preset.engine == "BLENDER_WORKBENCH":
        shading = scene.display.shading
        shading.light, shading.color_type = "STUDIO", "MATERIAL"
        shading.show_shadows = True
        scene.display.render_aa = "8" if preset.samples > 1 else "OFF"


def render_still(scene, path: str) -> None:
    """Render the current frame to a PNG at ``path``."""
    import bpy

    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
