"""The Anny parametric human (PyPI ``anny``, Apache-2.0, built on MakeHuman's CC0 assets).

The only module that imports ``anny`` (and, to run it, ``torch``). Everything else of the body works on
:class:`AnnyRest`, plain numpy arrays of one phenotype's rest body, and asks this module
for Anny's own skinning only to check against it.

Anny's rest pose is an A-pose in our world frame already (metres, Z up, facing -Y, the
body's left on +X); :func:`anny_rest` moves it so the root bone's head is at x = y = 0 and
the soles at z = 0. Its first forward pass compiles Warp kernels (about two minutes on two
cores, once per machine, cached under ``~/.cache/warp``; ``make assets`` warms it).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

PHENOTYPE_NAMES = ("gender", "age", "muscle", "weight", "height", "proportions")


@dataclass(frozen=True, eq=False)
class AnnyRest:
    """One phenotype's rest body (A-pose), B = 104 bones, V = 13,718 vertices, F = 27,420 triangles.

    Attributes:
        vertices: (V, 3) float64 rest positions, metres.
        faces: (F, 3) int64 triangles, counter-clockwise seen from outside.
        face_uvs: (F, 3, 2) float64 texture coordinates of each triangle's corners (v up).
        bone_names: Anny's bone labels (``root``, ``pelvis.L``, ``upperleg01.L``, ...).
        bone_parents: (B,) int64 parent index, -1 for the root.
        bone_heads: (B, 3) float64 rest head of every bone, metres.
        bone_orientations: (B, 3, 3) float64 Anny's rest bone frames (columns: bone axes).
        weight_bones: (V, K) int64 bone index of each of a vertex's K influences.
        weights: (V, K) float64 their weights; rows sum to 1 (unused slots weigh 0).
        face_parts: (F,) Anny's body-part label of each triangle ("body", "head", "hand.L", ...).
        offset: (3,) the translation applied to Anny's frame to put the soles on z = 0.
    """

    vertices: np.ndarray
    faces: np.ndarray
    face_uvs: np.ndarray
    bone_names: tuple[str, ...]
    bone_parents: np.ndarray
    bone_heads: np.ndarray
    bone_orientations: np.ndarray
    weight_bones: np.ndarray
    weights: np.ndarray
    face_parts: tuple[str, ...]
    offset: np.ndarray

    @property
    def num_bones(self) -> int:
        return len(self.bone_names)

    def bone_index(self, name: str) -> int:
        return self.bone_names.index(name)


@functools.lru_cache(maxsize=1)
def anny_model():
    """Anny's full-body model (default rig and topology), float64, on the CPU; built once per process."""
    import anny

    model = anny.Anny()
    return model.double()


def _phenotype_kwargs(phenotype: dict[str, float]) -> dict[str, float]:
    unknown = sorted(set(phenotype) - set(PHENOTYPE_NAMES))
    if unknown:
        raise ValueError(f"unknown Anny phenotype {unknown}: allowed {', '.join(PHENOTYPE_NAMES)}")
    for name, value in phenotype.items():
        if not 0.0 <= float(value) <= 1.0:
            raise ValueError(f"Anny phenotype {name} = {value}: allowed 0 to 1")
    return {name: float(value) for name, value in phenotype.items()}


@functools.lru_cache(maxsize=1)
def _face_parts() -> tuple[str, ...]:
    """(F,) Anny's body-part segmentation label of each face, read from its UV segmentation map."""
    import anny.face_segmentation as segmentation
    import yaml
    from anny.paths import get_anny_root_dir

    with open(get_anny_root_dir() / "data/segmentation/body_parts_segmentation.yaml") as f:
        colours = yaml.safe_load(f)["colors"]
    model = anny_model()
    labels = np.full(len(model.faces), "body", dtype=object)
    for name in colours:
        if name != "body":
            labels[segmentation.get_face_segmentation_mask(model, [name]).numpy()] = name
    return tuple(labels.tolist())


def anny_rest(phenotype: dict[str, float]) -> AnnyRest:
    """The rest body of ``phenotype`` (each value 0-1; missing ones take Anny's defaults)."""
    import torch

    model = anny_model()
    with torch.no_grad():
        out = model(phenotype_kwargs=_phenotype_kwargs(phenotype))
    vertices = out["rest_vertices"][0].numpy().astype(np.float64)
    heads = out["rest_bone_heads"][0].numpy().astype(np.float64)
    orientations = out["rest_bone_poses"][0, :, :3, :3].numpy().astype(np.float64)
    offset = np.array([-heads[0, 0], -heads[0, 1], -vertices[:, 2].min()])
    uv = model.texture_coordinates.numpy().astype(np.float64)
    parents = np.asarray([int(p) for p in model.bone_parents], dtype=np.int64)
    if parents[0] >= 0 or np.any(parents[1:] >= np.arange(1, len(parents))):
        raise ValueError("Anny's bones are not in parent-first order (root first, each parent before its children)")
    rest = AnnyRest(
        vertices=vertices + offset,
        faces=model.get_triangular_faces().numpy().astype(np.int64),
        face_uvs=uv[model.face_texture_coordinate_indices.numpy()],
        bone_names=tuple(model.bone_labels),
        bone_parents=parents,
        bone_heads=heads + offset,
        bone_orientations=orientations,
        weight_bones=model.vertex_bone_indices.numpy().astype(np.int64),
        weights=model.vertex_bone_weights.numpy().astype(np.float64),
        face_parts=_face_parts(),
        offset=offset,
    )
    for name in ("vertices", "faces", "face_uvs", "bone_parents", "bone_heads", "bone_orientations", "weight_bones"):
        getattr(rest, name).setflags(write=False)
    rest.weights.setflags(write=False)
    return rest


def anny_skinned_vertices(
    phenotype: dict[str, float], bone_rotations: np.ndarray, root_head: np.ndarray, rest: AnnyRest
) -> np.ndarray:
    """(T, V, 3) Anny's own skinning of ``phenotype`` posed by world bone rotations.

    Args:
        bone_rotations: (T, B, 3, 3) each bone's rotation from its rest (A-pose) frame, in
            world axes (what a bone does to the vertices it carries).
        root_head: (T, 3) the root bone's head, in the frame of ``rest`` (soles on z = 0 at rest).
        rest: ``anny_rest(phenotype)``, for its bone frames and offset.
    """
    import torch

    model = anny_model()
    # Anny's 'world-orient' deltas are posed bone frames: rotation from rest times the rest frame.
    frames = np.asarray(bone_rotations) @ rest.bone_orientations[None]
    deltas = np.tile(np.eye(4), (*frames.shape[:2], 1, 1))
    deltas[..., :3, :3] = frames
    deltas[:, 0, :3, 3] = np.asarray(root_head) - rest.offset
    with torch.no_grad():
        out = model(
            pose_parameters=torch.as_tensor(deltas, dtype=torch.float64),
            phenotype_kwargs=_phenotype_kwargs(phenotype),
            pose_parameterization="world-orient",
        )
    return out["vertices"].numpy() + rest.offset
