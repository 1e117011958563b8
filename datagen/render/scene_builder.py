"""Building a render scene in Blender: HDRI world, ground plane, camera, render settings.

Every random choice (ground material, HDRI rotation and intensity) is made by the
caller from an explicit ``numpy.random.Generator`` and passed in; this module only
applies them, so a scene is reproducible from its seed.

The floor (``add_ground``) is a shadow catcher under a photographic map in Cycles, and
otherwise a material floor built from procedural texture nodes (``datagen.scene.floor``).
"""

from __future__ import annotations

from datagen.scene.floor import FloorMaterial, GroundLook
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


# The shadow catcher's own albedo: the light it bounces onto the subject from below
# (the photographed ground's colour is not known to the floor; a mid-dark neutral is).
SHADOW_CATCHER_ALBEDO = 0.2
BUMP_DISTANCE_M = 0.004  # the height a texture's 0..1 stands for in the Bump node


def add_ground(scene, look: GroundLook, size_m: float = 40.0):
    """A floor at z = 0, ``size_m`` square, so the feet stand on something and cast a shadow.

    With ``look.shadow_catcher`` and Cycles, the floor is a shadow catcher
    (``obj.is_shadow_catcher``): the camera sees the environment map's photographed
    ground through it, with the subject's shadows (and contact darkening) multiplied
    onto it; it still bounces a neutral ``SHADOW_CATCHER_ALBEDO`` light onto the body and
    hides the map's lower hemisphere from it as a real floor would. Beyond the plane's
    edge the map's ground shows unshadowed, so the horizon stays the photographed one.
    Workbench and EEVEE have no shadow catcher: there the look's material floor is built
    instead (Workbench shows its flat ``base_rgb``; EEVEE renders the nodes), so the
    subject still stands on a floor that receives its shadow.
    Returns the floor object.
    """
    import bpy

    me = bpy.data.meshes.new("ground")
    h = size_m / 2
    me.from_pydata([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], [], [(0, 1, 2, 3)])
    obj = bpy.data.objects.new("ground", me)
    scene.collection.objects.link(obj)
    catcher = look.shadow_catcher and scene.render.engine == "CYCLES"
    if catcher:
        obj.is_shadow_catcher = True
        mat = _flat_material("ground_shadow_catcher", (SHADOW_CATCHER_ALBEDO,) * 3, roughness=1.0)
    else:
        mat = floor_material(look.material)
    me.materials.append(mat)
    return obj


def _flat_material(name: str, rgb, roughness: float):
    import bpy

    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*rgb, 1.0)
    mat.roughness = roughness
    mat.use_nodes = True
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*rgb, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    return mat


def floor_material(floor: FloorMaterial):
    """A Blender material for ``floor``: texture nodes on object coordinates (metres on the
    plane, turned by ``floor.rotation_z_radians``) into a Principled BSDF's colour, and a
    height into its normal through a Bump node. ``diffuse_color`` (Workbench) is the base."""
    mat = _flat_material(f"ground_{floor.kind}", floor.base_rgb, floor.roughness)
    tree = _Nodes(mat.node_tree)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    coords = tree.new("ShaderNodeTexCoord")
    mapping = tree.new("ShaderNodeMapping", Rotation=(0.0, 0.0, floor.rotation_z_radians))
    tree.link(coords.outputs["Object"], mapping.inputs["Vector"])
    colour, height = _FLOOR_BUILDERS[floor.kind](tree, mapping.outputs["Vector"], floor)
    tree.link(colour, bsdf.inputs["Base Color"])
    bump = tree.new("ShaderNodeBump", Strength=floor.bump_strength, Distance=BUMP_DISTANCE_M)
    tree.link(height, bump.inputs["Height"])
    tree.link(bump.outputs["Normal"], bsdf.inputs["Normal"])
    return mat


class _Nodes:
    """Small helpers over a shader node tree: new nodes with inputs set, links, maths."""

    def __init__(self, node_tree):
        self.tree = node_tree

    def new(self, kind: str, **inputs):
        node = self.tree.nodes.new(kind)
        for name, value in inputs.items():
            node.inputs[name.replace("_", " ")].default_value = value
        return node

    def link(self, out_socket, in_socket) -> None:
        self.tree.links.new(out_socket, in_socket)

    def _feed(self, socket, value) -> None:
        if isinstance(value, (int, float)):
            socket.default_value = float(value)
        elif hasattr(value, "default_value") or hasattr(value, "links"):
            self.link(value, socket)
        else:
            socket.default_value = value

    def math(self, operation: str, a, b=0.0):
        """A Math node ``a <operation> b``; ``a``, ``b``: sockets or numbers. Returns its output."""
        node = self.tree.nodes.new("ShaderNodeMath")
        node.operation = operation
        self._feed(node.inputs[0], a)
        self._feed(node.inputs[1], b)
        return node.outputs[0]

    def ramp(self, factor, stops, interpolation: str = "LINEAR"):
        """A Color Ramp of ``factor``: ``stops`` [(position, rgb), ...] (two or more). Returns its colour."""
        node = self.tree.nodes.new("ShaderNodeValToRGB")
        ramp = node.color_ramp
        ramp.interpolation = interpolation
        while len(ramp.elements) < len(stops):
            ramp.elements.new(0.5)
        for element, (position, rgb) in zip(ramp.elements, sorted(stops, key=lambda s: s[0]), strict=True):
            element.position = position
            element.color = (*rgb, 1.0)
        self.link(factor, node.inputs[0])
        return node.outputs["Color"]

    def mix(self, factor, a, b, blend: str = "MIX"):
        """A colour Mix node (``blend``: MIX, MULTIPLY, ...) of sockets or RGB tuples. Returns its colour."""
        node = self.tree.nodes.new("ShaderNodeMix")
        node.data_type, node.blend_type = "RGBA", blend
        sockets = {s.identifier: s for s in node.inputs}
        self._feed(sockets["Factor_Float"], factor)
        for key, value in (("A_Color", a), ("B_Color", b)):
            self._feed(sockets[key], (*value, 1.0) if isinstance(value, tuple) else value)
        return next(s for s in node.outputs if s.identifier == "Result_Color")

    def bricks(self, vector, width_m: float, height_m: float, mortar_m: float, stagger: float, colour1, colour2,
               mortar_rgb, bias: float = 0.0):  # fmt: skip
        """A Brick texture in metres: (colour output, mortar mask output: 1 in the joints)."""
        node = self.new(
            "ShaderNodeTexBrick", Scale=1.0, Mortar_Size=mortar_m, Mortar_Smooth=0.1, Bias=bias,
            Brick_Width=width_m, Row_Height=height_m,
        )  # fmt: skip
        node.offset, node.offset_frequency = stagger, 1
        node.squash, node.squash_frequency = 1.0, 1
        self.link(vector, node.inputs["Vector"])
        for key, value in (("Color1", colour1), ("Color2", colour2), ("Mortar", mortar_rgb)):
            self._feed(node.inputs[key], (*value, 1.0) if isinstance(value, tuple) else value)
        return node.outputs["Color"], node.outputs["Factor"]

    def noise(self, vector, size_m: float, detail: float = 4.0, roughness: float = 0.55):
        """Noise texture with features about ``size_m`` across. Returns its 0..1 factor."""
        node = self.new("ShaderNodeTexNoise", Scale=1.0 / size_m, Detail=detail, Roughness=roughness)
        self.link(vector, node.inputs["Vector"])
        return node.outputs["Factor"]


def _darker(rgb, amount: float):
    return tuple(c * (1.0 - amount) for c in rgb)


def _wood(tree: _Nodes, vector, f: FloorMaterial):
    # Planks along X: a Brick texture with long bricks; grain as wavy bands across the plank.
    grain = tree.new("ShaderNodeTexWave", Scale=2.0, Distortion=6.0, Detail=3.0, Detail_Scale=1.5)
    grain.wave_type, grain.bands_direction, grain.wave_profile = "BANDS", "Y", "SIN"
    # Wave bands: period 2 pi / 20 texture units; stretch Y so the grain is a few mm apart.
    stretch = tree.new("ShaderNodeMapping", Scale=(0.2, 1.0 / 0.04, 1.0))
    tree.link(vector, stretch.inputs["Vector"])
    tree.link(stretch.outputs["Vector"], grain.inputs["Vector"])
    light = tree.ramp(grain.outputs["Factor"], [(0.2, f.accent_rgb), (0.8, f.base_rgb)])
    dark = tree.ramp(grain.outputs["Factor"], [(0.2, _darker(f.accent_rgb, f.variation)),
                                               (0.8, _darker(f.base_rgb, f.variation))])  # fmt: skip
    colour, joints = tree.bricks(vector, f.detail_m, f.scale_m, 0.003, f.stagger, light, dark,
                                 _darker(f.accent_rgb, 0.6))  # fmt: skip
    height = tree.math("SUBTRACT", 1.0, joints)
    return colour, tree.math("ADD", height, tree.math("MULTIPLY", grain.outputs["Factor"], 0.05))


def _concrete(tree: _Nodes, vector, f: FloorMaterial):
    stains = tree.ramp(tree.noise(vector, f.scale_m, detail=6.0), [(0.35, f.accent_rgb), (0.65, f.base_rgb)])
    grit = tree.noise(vector, 0.004, detail=2.0, roughness=0.7)
    speckle = tree.mix(1.0, stains, tree.ramp(grit, [(0.3, (0.85,) * 3), (0.7, (1.0,) * 3)]), "MULTIPLY")
    colour, joints = tree.bricks(vector, f.detail_m, f.detail_m, 0.008, 0.0, speckle, speckle,
                                 _darker(f.base_rgb, 0.5), bias=0.0)  # fmt: skip
    return colour, tree.math("SUBTRACT", grit, joints)


def _grass(tree: _Nodes, vector, f: FloorMaterial):
    patches = tree.ramp(tree.noise(vector, f.scale_m, detail=3.0), [(0.4, f.base_rgb), (0.75, f.accent_rgb)])
    blades = tree.noise(vector, f.detail_m, detail=2.0, roughness=0.7)
    shade = tree.ramp(blades, [(0.25, (1.0 - f.variation,) * 3), (0.75, (1.0,) * 3)])
    return tree.mix(1.0, patches, shade, "MULTIPLY"), blades


def _running_track(tree: _Nodes, vector, f: FloorMaterial):
    # Lane lines along X, one every scale_m across Y: fract(y / lane) < line / lane.
    y = tree.new("ShaderNodeSeparateXYZ")
    tree.link(vector, y.inputs["Vector"])
    lane = tree.math("FRACT", tree.math("DIVIDE", y.outputs["Y"], f.scale_m))
    line = tree.math("LESS_THAN", lane, f.detail_m / f.scale_m)
    rubber = tree.noise(vector, 0.003, detail=1.0)
    speckled = tree.ramp(rubber, [(0.3, _darker(f.base_rgb, f.variation)), (0.7, f.base_rgb)])
    return tree.mix(line, speckled, f.accent_rgb), tree.math("SUBTRACT", rubber, line)


def _carpet(tree: _Nodes, vector, f: FloorMaterial):
    pile = tree.noise(vector, f.detail_m, detail=1.0, roughness=0.8)
    base = tree.ramp(pile, [(0.3, _darker(f.base_rgb, 0.25)), (0.7, f.base_rgb)])
    accent = tree.ramp(pile, [(0.3, _darker(f.accent_rgb, 0.25)), (0.7, f.accent_rgb)])
    colour, _ = tree.bricks(vector, f.scale_m, f.scale_m, 0.001, f.stagger, base, accent, f.accent_rgb)
    return colour, pile


def _tiles(tree: _Nodes, vector, f: FloorMaterial):
    glaze = tree.ramp(tree.noise(vector, 0.5 * f.scale_m, detail=2.0), [(0.3, _darker(f.base_rgb, 0.05)),
                                                                       (0.7, f.base_rgb)])  # fmt: skip
    colour, joints = tree.bricks(vector, f.scale_m, f.scale_m, f.detail_m, f.stagger, glaze,
                                 tree.mix(1.0, glaze, (1.0 - f.variation,) * 3, "MULTIPLY"), f.accent_rgb)  # fmt: skip
    return colour, tree.math("SUBTRACT", 1.0, joints)


_FLOOR_BUILDERS = {
    "wood": _wood,
    "concrete": _concrete,
    "grass": _grass,
    "running_track": _running_track,
    "carpet": _carpet,
    "tiles": _tiles,
}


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
        cycles.denoising_quality = preset.denoise_quality.upper()
        cycles.denoising_prefilter = "FAST" if preset.denoise_quality == "fast" else "ACCURATE"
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
