"""The rendered body: the Anny parametric human, one per subject id.

- :mod:`anny_model`: the only module that imports ``anny``/``torch``; a phenotype's rest body.
- :mod:`phenotype`: a subject id -> its Anny phenotype (documented distribution), subject keys.
- :mod:`anny_rig`: smpl24 on Anny's 104-bone rig: bone owners, joint points, the T-pose.
- :mod:`hands`: finger poses (relaxed, open, fist, pointing) varying over a clip.
- :mod:`appearance` / :mod:`regions` / :mod:`texture`: skin, hair and clothes, painted on Anny's UVs.
- :mod:`subject`: :class:`SubjectBody`, all of it for one id, and the cheap rest offsets.

Import the modules themselves (``from datagen.scene.body.subject import subject_body``):
this package's ``__init__`` imports nothing, so reading a skeleton never loads Anny.
"""
