"""The parametric, skinned body that is rendered in Blender (pure numpy/scipy/scikit-image).

- :mod:`shape`: :class:`BodyShape` and :func:`sample_body_shape` (per subject id).
- :mod:`proportions`: the subject's smpl24 rest offsets and positions.
- :mod:`anatomy` / :mod:`sdf`: the body as a smooth union of solids along the bones.
- :mod:`meshing` / :mod:`topology`: marching cubes to a watertight symmetric mesh; checks.
- :mod:`skinning`: weights over the smpl24 joints and linear blend skinning.
- :mod:`regions` / :mod:`appearance`: material regions, skin tones, hair and clothes.
- :mod:`mesh`: :class:`BodyMesh` and :func:`build_body_mesh`, tying it together.
- :mod:`mesh_preview`: quick-look PNGs of a mesh.
"""

from datagen.scene.body.appearance import Appearance, sample_appearance, shirt_pattern_mask
from datagen.scene.body.mesh import BodyMesh, build_body_mesh, default_voxel_size
from datagen.scene.body.mesh_preview import save_body_preview
from datagen.scene.body.proportions import rest_offsets, rest_positions
from datagen.scene.body.regions import REGION_NAMES
from datagen.scene.body.shape import BodyShape, body_subject_key, parse_body_subject_key, sample_body_shape
from datagen.scene.body.skinning import skin_vertices

__all__ = [
    "Appearance",
    "BodyMesh",
    "BodyShape",
    "REGION_NAMES",
    "body_subject_key",
    "build_body_mesh",
    "default_voxel_size",
    "parse_body_subject_key",
    "rest_offsets",
    "rest_positions",
    "sample_appearance",
    "sample_body_shape",
    "save_body_preview",
    "shirt_pattern_mask",
    "skin_vertices",
]
