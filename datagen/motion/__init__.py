"""The motion stage: the library of clean smpl24 clips every later stage draws from.

It owns the clip (:mod:`~datagen.motion.clip`), the library on disk
(:mod:`~datagen.motion.library`), BVH reading, retargeting, import and export
(:mod:`~datagen.motion.bvh`, :mod:`~datagen.motion.retarget`, :mod:`~datagen.motion.importer`,
:mod:`~datagen.motion.bvh_export`), resampling, categories, the procedural generator
(:mod:`~datagen.motion.procedural`) and putting a clip on a subject's body
(:mod:`~datagen.motion.subject_motion`), behind ``datagen motions``.
"""
