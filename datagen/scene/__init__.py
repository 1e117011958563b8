"""The scene stage: everything the camera sees, numpy (the Anny body model runs on torch). The
body (:mod:`~datagen.scene.body`: an Anny phenotype, rig, clothes and skin per subject), the
camera sampler (:mod:`~datagen.scene.camera`), the HDRI bank (:mod:`~datagen.scene.hdri`)
and the render presets (:mod:`~datagen.scene.render_preset`). The render stage turns these
into a Blender scene; nothing here imports ``bpy``."""
