"""Material regions of the Anny body: which triangles are skin, hair, eyes, lips, shirt, legwear, shoes.

A point's region follows from three things: Anny's body-part segmentation of its
triangle (``AnnyRest.face_parts``: body, head, hands, feet, eyes, mouth), the bone group
that dominates the triangle's skinning weights (torso, upper arm, thigh, ...), and its
rest (A-pose) position measured against landmarks of the subject's own skeleton and head:

- eyes: the eyeballs' fronts (cornea and iris, painted by the texture) are ``eyes``, their
  backs ``eye_whites``; eye sockets, mouth cavity and tongue are ``mouth``.
- feet: ``shoes`` (Anny's foot segment ends just above the ankle).
- head: ``hair`` above the hairline of the hair style (a height profile around the skull
  starting at the eyes), ``lips`` inside a lip outline around the mouth opening, else skin.
- body: the shirt covers the trunk from its hem up to its neckline (crew, v or scoop),
  the shoulders, and the arm down to its sleeve end (along the shoulder-elbow-wrist axis;
  a tank top leaves the arms and an armhole bare); below the hem, legwear down to the
  feet (trousers) or to a hem along the hip-knee axis (shorts); hands are skin.

Every rule uses ``|x|`` and landmarks averaged over both sides, so the labels are
left/right symmetric wherever the mesh is. :func:`point_regions` labels any rest points
(the texture labels its texels with it, so hems, hairline and lips are smooth in the
image); :func:`face_regions` labels each triangle by its centroid (the materials).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.scene.body.anny_model import AnnyRest
from datagen.scene.body.appearance import Appearance

REGION_NAMES: tuple[str, ...] = ("skin", "hair", "eyes", "eye_whites", "lips", "mouth", "shirt", "legwear", "shoes")
REGION_INDEX: dict[str, int] = {name: i for i, name in enumerate(REGION_NAMES)}


@dataclass(frozen=True)
class RegionMaterial:
    """How a region reflects light; its colour comes from the texture. Principled-BSDF values, 0-1."""

    roughness: float
    sheen: float = 0.0
    subsurface: float = 0.0


REGION_MATERIALS: dict[str, RegionMaterial] = {
    "skin": RegionMaterial(0.5, subsurface=0.1),
    "hair": RegionMaterial(0.45, sheen=0.2),
    "eyes": RegionMaterial(0.05),  # wet cornea over the iris
    "eye_whites": RegionMaterial(0.15),
    "lips": RegionMaterial(0.35, subsurface=0.1),
    "mouth": RegionMaterial(0.4, subsurface=0.1),
    "shirt": RegionMaterial(0.85, sheen=0.3),
    "legwear": RegionMaterial(0.85, sheen=0.3),
    "shoes": RegionMaterial(0.45),
}

# Anny's segmentation labels without their side (index order of FaceLabels.part).
PART_NAMES: tuple[str, ...] = (
    "body",
    "head",
    "hand",
    "foot",
    "eye_front",
    "eye_back",
    "eye_cavity",
    "mouth_cavity",
    "tongue",
)
PART_INDEX: dict[str, int] = {name: i for i, name in enumerate(PART_NAMES)}

# What each Anny bone is, for the garments (index order of FaceLabels.group).
BONE_GROUPS: tuple[str, ...] = (
    "torso",
    "neck",
    "head",
    "shoulder",
    "upper_arm",
    "forearm",
    "hand",
    "thigh",
    "shin",
    "foot",
)
GROUP_INDEX: dict[str, int] = {name: i for i, name in enumerate(BONE_GROUPS)}
_GROUP_PREFIXES: tuple[tuple[str, str], ...] = (
    ("root", "torso"),
    ("spine", "torso"),
    ("pelvis", "torso"),
    ("neck", "neck"),
    ("head", "head"),
    ("eye", "head"),
    ("clavicle", "shoulder"),
    ("shoulder", "shoulder"),
    ("upperarm", "upper_arm"),
    ("lowerarm", "forearm"),
    ("wrist", "hand"),
    ("metacarpal", "hand"),
    ("finger", "hand"),
    ("upperleg", "thigh"),
    ("lowerleg", "shin"),
    ("foot", "foot"),
    ("toe", "foot"),
)

# Hairline heights above the eye centres, in head heights (eyes to scalp top), at azimuths
# around the skull (0 deg: the face, 90 deg: above the ear, 180 deg: the nape).
_HAIRLINE_AZIMUTH_DEG = np.array([0.0, 30.0, 55.0, 70.0, 80.0, 90.0, 105.0, 120.0, 145.0, 180.0])
_HAIRLINES: dict[str, np.ndarray] = {
    "short": np.array([0.56, 0.55, 0.43, 0.24, 0.04, 0.10, 0.12, 0.02, -0.35, -0.55]),
    "buzz": np.array([0.58, 0.57, 0.46, 0.28, 0.10, 0.14, 0.14, 0.04, -0.30, -0.50]),
    "long": np.array([0.56, 0.55, 0.43, 0.20, -0.25, -0.70, -0.80, -0.82, -0.85, -0.85]),
}
_HAIRLINES["balding"] = _HAIRLINES["short"]
NECKLINE_DEPTH_M = {"crew": 0.0, "v": 0.11, "scoop": 0.075}  # extra drop at the front centre
SOLE_HEIGHT_M = 0.018  # shoes: the sole's band above the floor (texture)


@dataclass(frozen=True, eq=False)
class BodyLandmarks:
    """Rest-pose points of one body that the garment and head rules measure from, metres.

    Sided points are the body's left (+x), averaged with the mirrored right.

    Attributes:
        root: (3,) the root bone head (pelvis). neck_front, neck_back: (3,) the lowest
            front and highest back points where Anny's head segment meets the trunk.
        shoulder, elbow, wrist, hip, knee, ankle: (3,) bone heads of upperarm01,
            lowerarm01, wrist, upperleg01, lowerleg01, foot.
        eye: (3,) the left eyeball's centre (eye.L head); eye_front_y: its cornea's front.
        head_back_y: the y about which hairline azimuths are measured (head bone head).
        scalp_z: the top of the head; head_height: scalp_z - eye z.
        mouth: (3,) centre of the mouth opening; mouth_half_width: half its width.
        trunk_height: neck_front z - root z (a size for the shirt's cuts).
    """

    root: np.ndarray
    neck_front: np.ndarray
    neck_back: np.ndarray
    shoulder: np.ndarray
    elbow: np.ndarray
    wrist: np.ndarray
    hip: np.ndarray
    knee: np.ndarray
    ankle: np.ndarray
    eye: np.ndarray
    eye_front_y: float
    head_back_y: float
    scalp_z: float
    head_height: float
    mouth: np.ndarray
    mouth_half_width: float
    trunk_height: float


@dataclass(frozen=True, eq=False)
class FaceLabels:
    """Per triangle: part (F,) int index into PART_NAMES; group (F,) int index into BONE_GROUPS;
    centroid (F, 3) rest position, metres."""

    part: np.ndarray
    group: np.ndarray
    centroid: np.ndarray


def bone_group(bone_name: str) -> str:
    """'upperarm02.L' -> 'upper_arm'."""
    for prefix, group in _GROUP_PREFIXES:
        if bone_name.startswith(prefix):
            return group
    raise ValueError(f"no bone group for Anny bone {bone_name!r}")


def _part_name(label: str) -> str:
    """'hand.L' -> 'hand', 'eye_front.R' -> 'eye_front'."""
    base = label.split(".")[0]
    if base not in PART_INDEX:
        raise ValueError(f"unknown Anny body part {label!r}: known {', '.join(PART_NAMES)}")
    return base


def face_labels(rest: AnnyRest) -> FaceLabels:
    """Each triangle's part, dominant bone group (largest summed weight over its corners) and centroid."""
    num_vertices = len(rest.vertices)
    dense = np.zeros((num_vertices, rest.num_bones))
    rows = np.repeat(np.arange(num_vertices), rest.weight_bones.shape[1])
    np.add.at(dense, (rows, rest.weight_bones.ravel()), rest.weights.ravel())
    groups = np.array([GROUP_INDEX[bone_group(n)] for n in rest.bone_names])
    group_weight = np.zeros((num_vertices, len(BONE_GROUPS)))
    for g in range(len(BONE_GROUPS)):
        group_weight[:, g] = dense[:, groups == g].sum(axis=1)
    # Group (not bone) weights: a forearm face split between two twist bones is still forearm.
    dominant = group_weight[rest.faces].sum(axis=1).argmax(axis=1)
    labels = sorted(set(rest.face_parts))
    codes = np.array([PART_INDEX[_part_name(label)] for label in labels])
    part = codes[np.searchsorted(labels, np.asarray(rest.face_parts, dtype=object))]
    return FaceLabels(part=part, group=dominant, centroid=rest.vertices[rest.faces].mean(axis=1))


def _sided(rest: AnnyRest, bone: str) -> np.ndarray:
    """(3,) a left bone's head averaged with its mirrored right twin."""
    left = rest.bone_heads[rest.bone_index(f"{bone}.L")]
    right = rest.bone_heads[rest.bone_index(f"{bone}.R")] * np.array([-1.0, 1.0, 1.0])
    return 0.5 * (left + right)


def _boundary_vertices(rest: AnnyRest, parts_a: set[str], parts_b: set[str]) -> np.ndarray:
    """(N, 3) rest vertices shared by a triangle of ``parts_a`` and one of ``parts_b``."""
    labels = np.asarray(rest.face_parts, dtype=object)
    a = np.unique(rest.faces[np.isin(labels, list(parts_a))])
    b = np.unique(rest.faces[np.isin(labels, list(parts_b))])
    shared = np.intersect1d(a, b)
    if not len(shared):
        raise ValueError(f"Anny mesh: no vertices between parts {sorted(parts_a)} and {sorted(parts_b)}")
    return rest.vertices[shared]


def body_landmarks(rest: AnnyRest) -> BodyLandmarks:
    """The landmarks of one rest body (A-pose, soles on z = 0)."""
    neck_ring = _boundary_vertices(rest, {"head"}, {"body"})
    front = neck_ring[np.argmin(neck_ring[:, 1])]
    back = neck_ring[np.argmax(neck_ring[:, 1])]
    mouth_ring = _boundary_vertices(rest, {"head"}, {"mouth_cavity"})
    eye = _sided(rest, "eye")
    labels = np.asarray(rest.face_parts, dtype=object)
    cornea = rest.vertices[np.unique(rest.faces[np.isin(labels, ["eye_front.L", "eye_front.R"])])]
    root = rest.bone_heads[rest.bone_index("root")]
    scalp_z = float(rest.vertices[:, 2].max())
    return BodyLandmarks(
        root=root,
        neck_front=np.array([0.0, front[1], front[2]]),
        neck_back=np.array([0.0, back[1], back[2]]),
        shoulder=_sided(rest, "upperarm01"),
        elbow=_sided(rest, "lowerarm01"),
        wrist=_sided(rest, "wrist"),
        hip=_sided(rest, "upperleg01"),
        knee=_sided(rest, "lowerleg01"),
        ankle=_sided(rest, "foot"),
        eye=eye,
        eye_front_y=float(cornea[:, 1].min()),
        head_back_y=float(rest.bone_heads[rest.bone_index("head"), 1]),
        scalp_z=scalp_z,
        head_height=scalp_z - float(eye[2]),
        mouth=np.array([0.0, mouth_ring[:, 1].min(), mouth_ring[:, 2].mean()]),
        mouth_half_width=float(np.abs(mouth_ring[:, 0]).max()),
        trunk_height=float(front[2] - root[2]),
    )


def _along(points: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(N,) position of (N, 3) points along the segment start->end (0 at start, 1 at end), |x| folded."""
    p = np.column_stack([np.abs(points[:, 0]), points[:, 1:]])
    axis = end - start
    return (p - start) @ axis / float(axis @ axis)


def hair_depth(points: np.ndarray, lm: BodyLandmarks, appearance: Appearance) -> np.ndarray:
    """(N,) metres above the hair style's hairline of (N, 3) head points (> 0: under hair).

    The hairline is a height profile over the azimuth around the skull's vertical axis;
    the front part rises by ``appearance.hairline_m``. A balding head is also bare above
    a fringe round the back and sides; a bald one has no hair (-1 everywhere).
    """
    style = appearance.hair_style
    if style == "bald":
        return np.full(len(points), -1.0)
    ax = np.abs(points[:, 0])
    azimuth = np.degrees(np.arctan2(ax, -(points[:, 1] - lm.head_back_y)))
    profile = np.interp(azimuth, _HAIRLINE_AZIMUTH_DEG, _HAIRLINES[style])
    front = np.clip(1.0 - azimuth / 70.0, 0.0, 1.0)  # a receding hairline moves the front and temples only
    line_z = lm.eye[2] + profile * lm.head_height + front * appearance.hairline_m
    depth = points[:, 2] - line_z
    if style == "balding":
        fringe = np.interp(azimuth, [0.0, 75.0, 100.0, 180.0], [-1.0, 0.0, 0.3, 0.6])
        fringe_top = lm.eye[2] + fringe * lm.head_height
        depth = np.minimum(depth, fringe_top - points[:, 2])
    return depth


def lips_depth(points: np.ndarray, lm: BodyLandmarks) -> np.ndarray:
    """(N,) metres inside the lip outline of (N, 3) head points (> 0: lips).

    The outline is an ellipse-like curve round the mouth opening (seen from the front),
    taller below than above, with a small dip at the upper lip's centre; only points at
    most 2 cm behind the mouth's front count (not the cheeks round the side).
    """
    ax = np.abs(points[:, 0])
    half_width = 1.15 * lm.mouth_half_width
    r = np.clip(ax / half_width, 0.0, 1.0)
    arch = np.sqrt(1.0 - r**2)
    scale = lm.head_height / 0.11  # lip heights of a head 11 cm from eyes to scalp
    upper = lm.mouth[2] + 0.0085 * scale * arch * (1.0 - 0.3 * np.exp(-((ax / 0.004) ** 2)))
    lower = lm.mouth[2] - 0.0105 * scale * arch
    dz = points[:, 2]
    depth = np.minimum(upper - dz, dz - lower)
    depth = np.minimum(depth, half_width - ax)
    return np.where(points[:, 1] < lm.mouth[1] + 0.02 * scale, depth, -1.0)


def _neck_bare(points: np.ndarray, lm: BodyLandmarks, neckline: str) -> np.ndarray:
    """(N,) True where a trunk point is above the shirt's neckline (bare)."""
    ax, y, z = np.abs(points[:, 0]), points[:, 1], points[:, 2]
    size = lm.trunk_height / 0.51  # cut sizes of a trunk 51 cm from pelvis to neck
    # A crew neck: the plane through points 1.5 cm under the neck's front and 0.5 cm under its back.
    fy, fz = lm.neck_front[1], lm.neck_front[2] - 0.015 * size
    by, bz = lm.neck_back[1], lm.neck_back[2] - 0.005 * size
    line_z = fz + (y - fy) * (bz - fz) / (by - fy)
    frontness = np.clip((0.5 * (fy + by) - y) / (0.04 * size), 0.0, 1.0)
    depth = NECKLINE_DEPTH_M[neckline] * size
    if neckline == "v":
        line_z = line_z - depth * np.clip(1.0 - ax / (0.065 * size), 0.0, 1.0) * frontness
    elif neckline == "scoop":
        line_z = line_z - depth * np.sqrt(np.clip(1.0 - (ax / (0.085 * size)) ** 2, 0.0, 1.0)) * frontness
    near_neck = np.hypot(ax, y - 0.5 * (fy + by)) < 0.11 * size
    return near_neck & (z > line_z)


def _armhole(points: np.ndarray, lm: BodyLandmarks) -> np.ndarray:
    """(N,) True inside a tank top's armhole: an ellipse (side view from the front) round the shoulder."""
    ax, z = np.abs(points[:, 0]), points[:, 2]
    size = lm.trunk_height / 0.51
    cx, cz = lm.shoulder[0] + 0.01 * size, lm.shoulder[2] - 0.02 * size
    return ((ax - cx) / (0.07 * size)) ** 2 + ((z - cz) / (0.115 * size)) ** 2 < 1.0


def point_regions(
    points: np.ndarray, part: np.ndarray, group: np.ndarray, lm: BodyLandmarks, appearance: Appearance
) -> np.ndarray:
    """(N,) uint8 region index (into REGION_NAMES) of rest points.

    Args:
        points: (N, 3) rest (A-pose) positions, metres.
        part: (N,) index into PART_NAMES of the triangle each point lies on.
        group: (N,) index into BONE_GROUPS of that triangle's dominant bones.
        lm: the body's landmarks (:func:`body_landmarks`).
        appearance: the garments and hair style.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    part, group = np.asarray(part), np.asarray(group)
    if not len(points) == len(part) == len(group):
        raise ValueError(f"points {len(points)}, part {len(part)} and group {len(group)} must have one row each")
    out = np.full(len(points), REGION_INDEX["skin"], dtype=np.uint8)
    z = points[:, 2]

    def is_part(*names: str) -> np.ndarray:
        return np.isin(part, [PART_INDEX[n] for n in names])

    def is_group(*names: str) -> np.ndarray:
        return np.isin(group, [GROUP_INDEX[n] for n in names])

    body = is_part("body")
    # Trunk (and the thigh's top round the hip): shirt above the hem, legwear below.
    hem_z = lm.root[2] + appearance.shirt_hem * lm.trunk_height
    trunk = body & is_group("torso", "neck", "shoulder", "thigh")
    shirt = trunk & (z >= hem_z) & ~_neck_bare(points, lm, appearance.neckline)
    if appearance.shirt == "tank_top":
        shirt &= ~_armhole(points, lm)
    elif appearance.shirt == "tshirt":
        shirt |= body & is_group("upper_arm") & (_along(points, lm.shoulder, lm.elbow) < appearance.sleeve_length)
    elif appearance.shirt == "long_sleeve":
        # The cuff is where Anny's hand segment starts, at the wrist (wrist-bone triangles
        # outside that segment are the forearm's end).
        shirt |= body & is_group("upper_arm", "forearm", "hand")
    else:
        raise ValueError(f"unknown shirt cut {appearance.shirt!r}")
    out[shirt] = REGION_INDEX["shirt"]

    legs = body & is_group("torso", "thigh", "shin", "foot") & (z < hem_z)
    if appearance.legwear == "trousers":
        legwear = legs
    elif appearance.legwear == "shorts":
        on_thigh = _along(points, lm.hip, lm.knee) < appearance.shorts_length
        legwear = legs & (is_group("torso") | (is_group("thigh") & on_thigh))
    else:
        raise ValueError(f"unknown legwear {appearance.legwear!r}")
    out[legwear] = REGION_INDEX["legwear"]

    out[is_part("foot")] = REGION_INDEX["shoes"]
    head = is_part("head")
    out[head & (hair_depth(points, lm, appearance) > 0.0)] = REGION_INDEX["hair"]
    out[head & (lips_depth(points, lm) > 0.0)] = REGION_INDEX["lips"]
    out[is_part("eye_front")] = REGION_INDEX["eyes"]
    out[is_part("eye_back")] = REGION_INDEX["eye_whites"]
    out[is_part("eye_cavity", "mouth_cavity", "tongue")] = REGION_INDEX["mouth"]
    return out


def face_regions(rest: AnnyRest, appearance: Appearance) -> np.ndarray:
    """(F,) uint8 region index (into REGION_NAMES) of each triangle, decided at its centroid."""
    labels = face_labels(rest)
    return point_regions(labels.centroid, labels.part, labels.group, body_landmarks(rest), appearance)
