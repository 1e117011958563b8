"""Material regions of the body mesh: skin, hair, eyes (iris), eye whites, lips, shirt, legwear, shoes.

A vertex's region follows from the solid that dominates it (the smallest signed
distance among the union solids: eyes, lips, hair, brows, limbs ...) and from cut
heights along the rest-pose skeleton that the garments decide: the waist between
shirt and legwear, the sleeve end (mid upper arm or wrist), the trouser hem (shoe
top or above the knee) and the shoe top. :func:`label_regions` labels any points:
the mesh labels its vertices and, for per-face materials, its face centroids.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from datagen.scene.body.sdf import Solid, points_near
from datagen.skeleton import JOINT_INDEX

REGION_NAMES: tuple[str, ...] = ("skin", "hair", "eyes", "eye_whites", "lips", "shirt", "legwear", "shoes")
REGION_INDEX: dict[str, int] = {n: i for i, n in enumerate(REGION_NAMES)}

_TORSO = {"pelvis", "abdomen", "chest", "breast", "lat", "buttock", "trapezius"}
_ARM = {"shoulder", "upper_arm", "forearm", "hand", "fingers", "thumb"}
_LEG = {"thigh", "knee", "shin", "calf", "ankle", "foot", "heel"}
# Everything else (cranium, jaw, cheeks, nose, ears, neck above the neckline) is skin.


def _kind(part: str) -> str:
    """'left_upper_arm' -> 'upper_arm'."""
    for side in ("left_", "right_"):
        if part.startswith(side):
            return part[len(side) :]
    return part


def dominant_parts(solids: list[Solid], vertices: np.ndarray, margin: float = 0.05) -> list[str]:
    """(V,) name of the union solid with the smallest signed distance at each surface point (V, 3).

    Solids are only evaluated within ``margin`` of their bounding box: a surface point
    is always within a blend radius of the solid that dominates it.
    """
    unions = [s for s in solids if s.op == "union"]
    best_d = np.full(len(vertices), np.inf)
    best = np.zeros(len(vertices), dtype=np.int64)
    for i, solid in enumerate(unions):
        idx = points_near(solid, vertices, margin)
        d = solid.distance(vertices[idx])
        better = d < best_d[idx]
        best_d[idx[better]] = d[better]
        best[idx[better]] = i
    names = [s.part for s in unions]
    return [names[i] for i in best]


def label_regions(
    vertices: np.ndarray, parts: Sequence[str], joint_positions: np.ndarray, sleeves: str, legwear: str
) -> np.ndarray:
    """(V,) uint8 region index (into REGION_NAMES) of each rest-pose vertex.

    Args:
        vertices: (V, 3) rest T-pose positions, metres.
        parts: (V,) dominant solid name per vertex (:func:`dominant_parts`).
        joint_positions: (24, 3) rest world joint positions.
        sleeves: "short" (to mid upper arm) or "long" (to the wrist).
        legwear: "trousers" (to the shoe top) or "shorts" (above the knee).
    """
    jp = {name: joint_positions[i] for name, i in JOINT_INDEX.items()}
    x, y, z = vertices[:, 0], vertices[:, 1], vertices[:, 2]
    ax = np.abs(x)
    names, inverse = np.unique(np.asarray(parts), return_inverse=True)
    kinds = np.array([_kind(n) for n in names])[inverse]
    out = np.full(len(vertices), REGION_INDEX["skin"], dtype=np.uint8)

    waist_z = jp["pelvis"][2] + 0.45 * (jp["spine1"][2] - jp["pelvis"][2])
    ankle_z = jp["left_ankle"][2]
    shoe_top = 1.05 * ankle_z
    if legwear == "trousers":
        hem_z = shoe_top
    elif legwear == "shorts":
        hem_z = jp["left_knee"][2] + 0.3 * (jp["left_hip"][2] - jp["left_knee"][2])
    else:
        raise ValueError(f"legwear must be 'trousers' or 'shorts', got {legwear!r}")
    sh_x, el_x, wr_x = jp["left_shoulder"][0], jp["left_elbow"][0], jp["left_wrist"][0]
    if sleeves == "short":
        sleeve_x = sh_x + 0.5 * (el_x - sh_x)
    elif sleeves == "long":
        sleeve_x = wr_x - 0.03 * (wr_x - sh_x)  # cuff just above the wrist
    else:
        raise ValueError(f"sleeves must be 'short' or 'long', got {sleeves!r}")

    torso = np.isin(kinds, list(_TORSO))
    arm = np.isin(kinds, list(_ARM))
    leg = np.isin(kinds, list(_LEG))
    # Trunk: shirt above the waist, legwear below. The neckline runs around the neck 2 cm
    # below the neck joint at the back and sides and scoops 6 cm down in front.
    neck = jp["neck"]
    size = jp["left_shoulder"][0] / 0.175
    front = np.clip((neck[1] - y) / (0.06 * size), 0.0, 1.0) * np.clip(1.0 - ax / (0.075 * size), 0.0, 1.0)
    bare = (np.hypot(x, y - neck[1]) < 0.09 * size) & (z > neck[2] - (0.02 + 0.04 * front) * size)
    shirt_trunk = (torso | (kinds == "neck")) & (z >= waist_z) & ~bare
    out[shirt_trunk] = REGION_INDEX["shirt"]
    out[torso & (z < waist_z)] = REGION_INDEX["legwear"]
    # Arms: sleeve to its cut; the hand is always bare.
    hand = np.isin(kinds, ["hand", "fingers", "thumb"])
    out[arm & ~hand & (ax < sleeve_x)] = REGION_INDEX["shirt"]
    # Legs: legwear down to the hem, shoes below the shoe top.
    out[leg & (z >= hem_z)] = REGION_INDEX["legwear"]
    out[leg & (z < shoe_top) & np.isin(kinds, ["ankle", "foot", "heel", "shin", "calf"])] = REGION_INDEX["shoes"]
    # Head details.
    out[np.isin(kinds, ["hair", "eyebrow"])] = REGION_INDEX["hair"]
    out[kinds == "eye"] = REGION_INDEX["eye_whites"]
    out[kinds == "iris"] = REGION_INDEX["eyes"]
    out[kinds == "lips"] = REGION_INDEX["lips"]
    return out
