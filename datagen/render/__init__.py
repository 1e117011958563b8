"""The render stage, and the only code that imports ``bpy``: a render task's plan
(:mod:`~datagen.render.task_plan`, Blender-free: body, motion on the subject, camera, light,
paths, ground truth) applied in Blender (:mod:`~datagen.render.scene_builder`,
:mod:`~datagen.render.rig`, :mod:`~datagen.render.blender_camera`,
:mod:`~datagen.render.task_render`) by a render worker (:mod:`~datagen.render.worker`), and
the rendered-task format every later stage reads without Blender
(:mod:`~datagen.render.rendered_task`, :mod:`~datagen.render.task_contact_sheet`). Modules
that import bpy do it inside functions, in a Blender-enabled process (a worker or a
one-off subprocess), never in the trainer. Behind ``datagen assets`` and ``datagen preview``.
"""
