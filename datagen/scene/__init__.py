"""The scene stage: everything the camera sees, pure numpy. The parametric body
(:mod:`~datagen.scene.body`, shape sampled per subject, skinned mesh, appearance), the
camera sampler (:mod:`~datagen.scene.camera`), the HDRI bank (:mod:`~datagen.scene.hdri`)
and the render presets (:mod:`~datagen.scene.render_preset`). The render stage turns these
into a Blender scene; nothing here imports ``bpy``."""
