"""The skinned body mesh of one subject, built from its shape and appearance.

:func:`build_body_mesh` places the solids of :mod:`datagen.scene.body.anatomy` along the
subject's rest skeleton, meshes the field with marching cubes
(:mod:`datagen.scene.body.meshing`), skins it (:mod:`datagen.scene.body.skinning`) and labels
material regions (:mod:`datagen.scene.body.regions`). The mesh is in the rest T-pose
world frame: metres, Z up, facing -Y, the body's left on +X, soles at z = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.scene.body.anatomy import HairStyle, body_solids
from datagen.scene.body.appearance import Appearance
from datagen.scene.body.meshing import (
    SurfaceMesh,
    face_mirror_map,
    mesh_from_solids,
    project_to_surface,
    refine_faces,
    symmetrize,
    vertex_normals,
)
from datagen.scene.body.proportions import rest_offsets, rest_positions, segment_scales
from datagen.scene.body.regions import REGION_INDEX, REGION_NAMES, dominant_parts, label_regions
from datagen.scene.body.sdf import Solid, evaluate_points
from datagen.scene.body.shape import BodyShape
from datagen.scene.body.skinning import MAX_INFLUENCES, skinning_weights
from datagen.skeleton import JOINT_INDEX

DEFAULT_VOXEL_SIZE_M = 0.008  # for the canonical body (1.75 m, 70 kg); see default_voxel_size
DETAIL_LEVELS = 2
# Solids whose surroundings are refined (small facial features need finer triangles than the voxel).
DETAIL_PARTS = ("eye", "iris", "eye_socket", "eyebrow", "nose", "lips", "ear", "brow", "chin")


@dataclass(frozen=True, eq=False)
class BodyMesh:
    """A closed, outward-oriented, mirror-symmetric skinned triangle mesh in the rest T-pose.

    Attributes:
        vertices: (V, 3) float64 rest positions, metres.
        faces: (F, 3) int64 vertex indices, counter-clockwise seen from outside.
        normals: (V, 3) float64 unit outward vertex normals.
        weights: (V, 24) float64 smpl24 skinning weights; rows sum to 1, <= 4 non-zero.
        regions: (V,) uint8 index into ``region_names``, per vertex.
        face_regions: (F,) uint8 region per face, decided at the face centroid (what a
            renderer assigns materials by; cleaner borders than a vertex vote).
        region_names: the material regions ("skin", "hair", "eyes" (iris), "eye_whites",
            "lips", "shirt", "legwear", "shoes").
        parts: (V,) anatomical part that dominates each vertex ("left_forearm", "nose", ...).
        mirror: (V,) index of each vertex's x-mirror partner.
        joint_positions: (24, 3) rest world joint positions the mesh is bound to.
        offsets: (24, 3) the matching smpl24 rest offsets (``offsets[0] == 0``).
        shape: the body shape it was built from.
        voxel_size: marching-cubes voxel edge, metres.
        solids: the signed-distance recipe the surface was meshed from (see ``signed_distance``).
    """

    vertices: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    weights: np.ndarray
    regions: np.ndarray
    face_regions: np.ndarray
    region_names: tuple[str, ...]
    parts: tuple[str, ...]
    mirror: np.ndarray
    joint_positions: np.ndarray
    offsets: np.ndarray
    shape: BodyShape
    voxel_size: float
    solids: tuple[Solid, ...] = ()

    @property
    def num_vertices(self) -> int:
        return len(self.vertices)

    def region_mask(self, name: str) -> np.ndarray:
        """(V,) bool: the vertices of region ``name``."""
        return self.regions == REGION_INDEX[name]

    def top_influences(self) -> tuple[np.ndarray, np.ndarray]:
        """(V, 4) joint indices and (V, 4) weights, largest first (unused slots weigh 0)."""
        idx = np.argsort(-self.weights, axis=1)[:, :MAX_INFLUENCES]
        return idx, np.take_along_axis(self.weights, idx, axis=1)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """(N,) signed distance of points (N, 3) to the body's defining field, metres (negative inside)."""
        return evaluate_points(list(self.solids), points)


def default_voxel_size(shape: BodyShape) -> float:
    """8 mm scaled with the square root of the body's surface area (Du Bois formula), metres.

    So every body gets about the same vertex count: a large body a coarser grid,
    a small one a finer grid.
    """

    def du_bois_m2(mass_kg: float, stature_m: float) -> float:
        return 0.007184 * mass_kg**0.425 * (100.0 * stature_m) ** 0.725

    canonical = BodyShape.canonical()
    ratio = du_bois_m2(shape.body_mass_kg, shape.stature_m) / du_bois_m2(canonical.body_mass_kg, canonical.stature_m)
    return DEFAULT_VOXEL_SIZE_M * float(np.sqrt(ratio))


def build_body_mesh(
    shape: BodyShape,
    appearance: Appearance | None = None,
    voxel_size: float | None = None,
    smoothing_iterations: int = 3,
    detail_levels: int = DETAIL_LEVELS,
) -> BodyMesh:
    """Build the skinned rest-pose mesh of ``shape``.

    Args:
        shape: the body.
        appearance: decides the hair geometry and the garment regions; None uses
            :meth:`Appearance.default` (short hair, short sleeves, trousers).
        voxel_size: marching-cubes voxel edge, metres; None uses
            :func:`default_voxel_size` (~8 mm, about 40-55k vertices for any body).
        smoothing_iterations: Taubin smoothing passes after meshing.
        detail_levels: red-green refinement passes (each halves the edge length) around
            the facial features and along region borders, new vertices projected onto
            the field; 0 keeps the plain marching-cubes mesh.
    """
    if voxel_size is None:
        voxel_size = default_voxel_size(shape)
    if not 0.003 <= voxel_size <= 0.03:
        raise ValueError(f"voxel_size should be 3-30 mm, got {voxel_size} m")
    appearance = Appearance.default() if appearance is None else appearance
    hair: HairStyle = appearance.hair_style
    solids = body_solids(shape, hair)
    surface = mesh_from_solids(solids, voxel_size, smoothing_iterations=smoothing_iterations)
    joints = rest_positions(shape)
    for _ in range(detail_levels):
        surface = _refine_details(surface, solids, joints, appearance, voxel_size)
    weights = skinning_weights(surface.vertices, surface.faces, surface.mirror, joints, _leaf_segments(shape, joints))
    parts = dominant_parts(solids, surface.vertices)
    regions = label_regions(surface.vertices, parts, joints, appearance.sleeves, appearance.legwear)
    centroids = surface.vertices[surface.faces].mean(axis=1)
    face_labels = label_regions(
        centroids, dominant_parts(solids, centroids), joints, appearance.sleeves, appearance.legwear
    )
    return BodyMesh(
        vertices=surface.vertices,
        faces=surface.faces,
        normals=surface.normals,
        weights=weights,
        regions=regions,
        face_regions=face_labels,
        region_names=REGION_NAMES,
        parts=tuple(parts),
        mirror=surface.mirror,
        joint_positions=joints,
        offsets=rest_offsets(shape),
        shape=shape,
        voxel_size=float(voxel_size),
        solids=tuple(solids),
    )


def _leaf_segments(shape: BodyShape, joints: np.ndarray) -> dict[str, list[np.ndarray]]:
    """Extra bone segments for the skinning: through the skull, to the fingertips, toe tips, heels."""
    k = segment_scales(shape)
    head = joints[JOINT_INDEX["head"]]
    out: dict[str, list[np.ndarray]] = {
        # Head bones into the jaw, the face and the crown, so the face follows the head, not the neck.
        "head": [
            head + k.head * np.array(end) for end in ((0.0, -0.045, -0.03), (0.0, -0.05, 0.06), (0.0, 0.03, 0.12))
        ],
    }
    for side, sx in (("left", 1.0), ("right", -1.0)):
        wrist, hand = joints[JOINT_INDEX[f"{side}_wrist"]], joints[JOINT_INDEX[f"{side}_hand"]]
        along = (hand - wrist) / np.linalg.norm(hand - wrist)
        out[f"{side}_hand"] = [hand + along * 0.08 * k.arm]
        ankle, toe = joints[JOINT_INDEX[f"{side}_ankle"]], joints[JOINT_INDEX[f"{side}_foot"]]
        out[f"{side}_foot"] = [np.array([toe[0] + sx * 0.004 * k.foot, toe[1] - 0.06 * k.foot, toe[2]])]
        out[f"{side}_ankle"] = [np.array([ankle[0], ankle[1] + 0.035 * k.foot, ankle[2] - 0.045 * k.foot])]
    return out


def _refine_details(
    surface: SurfaceMesh, solids: list[Solid], joints: np.ndarray, appearance: Appearance, voxel_size: float
) -> SurfaceMesh:
    """One refinement pass near the facial features and across region borders (kept symmetric)."""
    verts, faces = surface.vertices, surface.faces
    centroids = verts[faces].mean(axis=1)
    detail = [s for s in solids if any(s.part == p or s.part.endswith("_" + p) for p in DETAIL_PARTS)]
    near = np.min(np.stack([np.abs(s.distance(centroids)) for s in detail]), axis=0) < 0.75 * voxel_size
    labels = label_regions(verts, dominant_parts(solids, verts), joints, appearance.sleeves, appearance.legwear)
    lf = labels[faces]
    border = (lf[:, 0] != lf[:, 1]) | (lf[:, 1] != lf[:, 2])
    marked = near | border
    marked |= marked[face_mirror_map(faces, surface.mirror)]
    verts, faces, mirror, touched = refine_faces(verts, faces, marked, surface.mirror)
    verts[touched] = project_to_surface(solids, verts[touched])
    verts = symmetrize(verts, mirror)
    return SurfaceMesh(vertices=verts, faces=faces, normals=vertex_normals(verts, faces), mirror=mirror)
