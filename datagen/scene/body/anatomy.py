"""Where the body's solids go: the SDF recipe of a person, built along the smpl24 bones.

:func:`body_solids` turns a :class:`BodyShape` (and a hair style) into an ordered list
of :class:`~datagen.scene.body.sdf.Solid` records: trunk ellipsoids (pelvis, abdomen, chest,
breasts/pectorals, buttocks, belly), a neck, a head with cranium, jaw, chin, brow,
eye sockets and eyeballs, nose, lips, ears and brows, hair, and per side a shoulder,
upper arm, forearm, mitten hand with thumb, thigh, knee, calf, shin, ankle and a
shoe-shaped foot. Every size is a canonical size (metres, 1.75 m body) times the
segment scale and the girth that applies to it. Left-side solids are built once and
mirrored, so the field is exactly symmetric.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal

import numpy as np

from datagen.scene.body.proportions import rest_positions, segment_scales
from datagen.scene.body.sdf import Ellipsoid, RoundCone, RoundedBox, Solid
from datagen.scene.body.shape import BodyShape
from datagen.skeleton import JOINT_INDEX

HairStyle = Literal["short", "long", "none"]
HAIR_STYLES: tuple[str, ...] = ("short", "long", "none")


def frame_along(direction: np.ndarray, hint: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal columns [u, v, w]: u along ``direction``, v as close to ``hint`` as possible."""
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    v = np.asarray(hint, dtype=float) - (np.asarray(hint, dtype=float) @ u) * u
    v = v / np.linalg.norm(v)
    return np.stack([u, v, np.cross(u, v)], axis=1)


def _rot_x(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _sphere(center: np.ndarray, r: float) -> Ellipsoid:
    return Ellipsoid(np.asarray(center, dtype=float), np.array([r, r, r]))


def body_solids(shape: BodyShape, hair_style: HairStyle = "short") -> list[Solid]:
    """The ordered solids of ``shape`` in the rest T-pose world frame (metres, soles at z = 0)."""
    if hair_style not in HAIR_STYLES:
        raise ValueError(f"hair_style must be one of {HAIR_STYLES}, got {hair_style!r}")
    solids: list[Solid] = []
    solids += _trunk(shape)
    solids += _head(shape, hair_style)
    solids += _with_mirror(_arm(shape))
    solids += _with_mirror(_leg(shape))
    return solids


def _with_mirror(left: list[Solid]) -> list[Solid]:
    return left + [s.mirrored() for s in left]


def _joints(shape: BodyShape) -> dict[str, np.ndarray]:
    pos = rest_positions(shape)
    return {name: pos[i] for name, i in JOINT_INDEX.items()}


def _trunk(shape: BodyShape) -> list[Solid]:
    j = _joints(shape)
    k = segment_scales(shape)
    s, t, gt, f = k.stature, k.trunk, shape.torso_girth, shape.sex_blend
    sh_half = j["left_shoulder"][0]
    hip_half = j["left_hip"][0]
    pelvis, sp1, sp2, sp3 = j["pelvis"], j["spine1"], j["spine2"], j["spine3"]
    shoulder_z = j["left_shoulder"][2]
    e = np.array
    out: list[Solid] = []
    # Pelvis: centred a little above the hip joints; breadth from the hip joints plus
    # soft tissue (more in female bodies). The hips' outline continues in the thighs.
    hip_z = j["left_hip"][2]
    out.append(
        Solid(
            Ellipsoid(
                e([0, pelvis[1] + 0.01 * t, hip_z + 0.035 * t]),
                e([hip_half + (0.06 + 0.018 * f) * s * gt, (0.1 + 0.008 * f) * s * gt, 0.11 * t]),
            ),
            "pelvis",
        )
    )
    out.append(
        Solid(
            Ellipsoid(e([0, sp1[1] - 0.004 * t, sp1[2]]), e([(0.152 - 0.03 * f) * s * gt, 0.094 * s * gt, 0.13 * t])),
            "abdomen",
            blend=0.05,
        )
    )
    chest_z = 0.5 * (sp2[2] + sp3[2]) + 0.045 * t
    chest_y = sp3[1] - 0.004 * t
    chest_depth = (0.102 - 0.004 * f) * s * gt
    out.append(
        Solid(
            Ellipsoid(e([0, chest_y, chest_z]), e([0.88 * sh_half * gt**0.5, chest_depth, 0.165 * t])),
            "chest",
            blend=0.05,
        )
    )
    # Shoulder girdle: a bar between the shoulders sets the shoulder line.
    out.append(
        Solid(
            RoundCone(
                e([-0.8 * sh_half, chest_y + 0.01 * t, shoulder_z + 0.004 * t]),
                e([0.8 * sh_half, chest_y + 0.01 * t, shoulder_z + 0.004 * t]),
                0.05 * s * gt**0.5,
                0.05 * s * gt**0.5,
            ),
            "chest",
            blend=0.04,
        )
    )
    neck_z = j["neck"][2]
    left: list[Solid] = []
    # Trapezius: slopes from the neck to the shoulder.
    left.append(
        Solid(
            RoundCone(
                e([0.02 * s, j["neck"][1] + 0.01 * t, neck_z - 0.015 * t]),
                e([0.72 * sh_half, chest_y + 0.015 * t, shoulder_z + 0.018 * t]),
                0.042 * s * gt**0.5,
                0.036 * s * gt**0.5,
            ),
            "left_trapezius",
            blend=0.04,
        )
    )
    # Pectorals (f = 0) grow into breasts (f = 1): ``lift`` is how far they stand proud of the chest.
    lift = 0.003 + 0.032 * f**2 + 0.0009 * max(shape.bmi - 22.0, 0.0) * (0.2 + f)
    semi_y = 0.024 + 0.45 * lift
    left.append(
        Solid(
            Ellipsoid(
                e(
                    [
                        (0.064 - 0.006 * f) * s * gt**0.5,
                        chest_y - chest_depth + semi_y - lift,
                        chest_z + (0.02 - 0.035 * f) * t,
                    ]
                ),
                e([(0.074 - 0.016 * f) * s, semi_y, (0.046 + 0.004 * f) * s]),
            ),
            "left_breast",
            blend=0.045 - 0.01 * f,
        )
    )
    # Latissimus: a male-typical V taper from under the armpit to the waist.
    lat = 1.0 - 0.7 * f
    left.append(
        Solid(
            Ellipsoid(
                e([0.6 * sh_half, chest_y + 0.02 * t, chest_z - 0.05 * t]), e([0.06 * lat, 0.075, 0.11]) * s * gt**0.5
            ),
            "left_lat",
            blend=0.05,
        )
    )
    # Buttocks.
    hip = j["left_hip"]
    left.append(
        Solid(
            Ellipsoid(
                e([0.062 * s, hip[1] + 0.055 * s * gt, hip[2] - 0.01 * t]),
                e([0.074, 0.062 + 0.008 * f, 0.088]) * s * gt,
            ),
            "left_buttock",
            blend=0.04,
        )
    )
    out += _with_mirror(left)
    # Belly: grows with BMI.
    belly_depth = 0.034 + 0.0055 * max(shape.bmi - 21.0, 0.0)
    out.append(
        Solid(
            Ellipsoid(e([0, sp1[1] - 0.05 * s, sp1[2] - 0.025 * t]), e([0.11 * gt, belly_depth, 0.11]) * s),
            "abdomen",
            blend=0.05,
        )
    )
    # Neck: thicker in male bodies and with the torso girth.
    r_neck = (0.055 - 0.007 * f) * s * gt**0.5
    out.append(
        Solid(
            RoundCone(
                e([0, j["neck"][1] + 0.02 * t, neck_z - 0.07 * t]),
                e([0, j["head"][1] + 0.022 * k.head, j["head"][2] + 0.01 * k.head]),
                r_neck,
                0.88 * r_neck,
            ),
            "neck",
            blend=0.03,
        )
    )
    return out


def _head(shape: BodyShape, hair_style: HairStyle) -> list[Solid]:
    j = _joints(shape)
    hs = segment_scales(shape).head
    head = j["head"]
    e = np.array

    def hp(dx: float, dy: float, dz: float) -> np.ndarray:  # a point in head units
        return head + hs * e([dx, dy, dz])

    out: list[Solid] = []
    cranium_c, cranium_r = hp(0, 0.03, 0.08), hs * e([0.076, 0.097, 0.11])
    out.append(Solid(Ellipsoid(cranium_c, cranium_r), "cranium", blend=0.02))
    # Face: upper face, jaw and chin; a soft brow with eye sockets carved under it.
    out.append(Solid(Ellipsoid(hp(0, -0.008, 0.048), hs * e([0.066, 0.06, 0.06])), "jaw", blend=0.03))
    out.append(Solid(Ellipsoid(hp(0, -0.004, -0.004), hs * e([0.05, 0.062, 0.047])), "jaw", blend=0.025))
    out.append(Solid(_sphere(hp(0, -0.047, -0.038), 0.017 * hs), "chin", blend=0.02))
    cheek = Solid(Ellipsoid(hp(0.04, -0.04, 0.035), hs * e([0.028, 0.025, 0.025])), "left_cheek", blend=0.02)
    out += [cheek, cheek.mirrored()]
    out.append(
        Solid(
            RoundCone(hp(-0.034, -0.058, 0.095), hp(0.034, -0.058, 0.095), 0.009 * hs, 0.009 * hs), "brow", blend=0.02
        )
    )
    ear = Solid(
        Ellipsoid(hp(0.078, 0.022, 0.055), hs * e([0.010, 0.021, 0.031]), _rot_x(-0.25)), "left_ear", blend=0.006
    )
    out += [ear, ear.mirrored()]
    socket = Solid(_sphere(hp(0.032, -0.066, 0.07), 0.016 * hs), "left_eye_socket", op="subtract", blend=0.012)
    out += [socket, socket.mirrored()]
    eye = Solid(_sphere(hp(0.032, -0.047, 0.07), 0.0125 * hs), "left_eye", blend=0.003)
    iris = Solid(_sphere(hp(0.032, -0.0555, 0.07), 0.0062 * hs), "left_iris", blend=0.002)  # a slight cornea bulge
    out += [eye, eye.mirrored(), iris, iris.mirrored()]
    out.append(Solid(RoundCone(hp(0, -0.064, 0.075), hp(0, -0.08, 0.027), 0.008 * hs, 0.012 * hs), "nose", blend=0.008))
    nostril = Solid(_sphere(hp(0.013, -0.071, 0.026), 0.0095 * hs), "nose", blend=0.007)
    out += [nostril, nostril.mirrored()]
    out.append(Solid(Ellipsoid(hp(0, -0.0645, -0.002), hs * e([0.02, 0.0062, 0.006])), "lips", blend=0.007))
    brow_hair = Solid(
        RoundCone(hp(0.014, -0.066, 0.09), hp(0.048, -0.056, 0.093), 0.0055 * hs, 0.0045 * hs),
        "left_eyebrow",
        blend=0.004,
    )
    out += [brow_hair, brow_hair.mirrored()]
    out += _hair(hp, cranium_c, cranium_r, hs, hair_style)
    return out


def _hair(
    hp: Callable[[float, float, float], np.ndarray],
    cranium_c: np.ndarray,
    cranium_r: np.ndarray,
    hs: float,
    hair_style: HairStyle,
) -> list[Solid]:
    """Hair solids: a cap a few mm proud of the scalp above the hairline; "long" adds a bob."""
    if hair_style == "none":
        return []
    e = np.array
    # The hairline: a plane through the front hairline (above the brow) and the nape, so
    # the hair comes lower at the back; the cap keeps the crown's side of it.
    front, nape = hp(0, -0.06, 0.135), hp(0, 0.095, 0.012)
    toward_crown = np.cross(e([1.0, 0, 0]), nape - front)  # in the mid-plane, up and back
    toward_crown /= np.linalg.norm(toward_crown)
    cap = Solid(
        Ellipsoid(cranium_c + hs * e([0, 0.004, 0.003]), cranium_r + 0.0075 * hs),
        "hair",
        blend=0.004,
        clip=((-toward_crown, float(-toward_crown @ front)),),
    )
    if hair_style == "short":
        return [cap]
    # Longer hair: a bob down to the jaw line, behind the face and over the ears.
    keep_behind_face = (e([0, -1.0, 0]), float(-hp(0, -0.02, 0)[1]))
    keep_above_jaw = (e([0, 0, -1.0]), float(-hp(0, 0, -0.035)[2]))
    back = Solid(
        Ellipsoid(cranium_c + hs * e([0, 0.014, -0.03]), cranium_r + hs * e([0.016, 0.016, 0.032])),
        "hair",
        blend=0.006,
        clip=(keep_behind_face, keep_above_jaw),
    )
    return [cap, back]


def _arm(shape: BodyShape) -> list[Solid]:
    """Left arm solids (shoulder to fingertips); the caller mirrors them."""
    j = _joints(shape)
    k = segment_scales(shape)
    rg = k.stature * shape.limb_girth
    sh, el, wr, hd = j["left_shoulder"], j["left_elbow"], j["left_wrist"], j["left_hand"]
    e = np.array
    up_axis = frame_along(el - sh, e([0, 1.0, 0]))
    fo_axis = frame_along(wr - el, e([0, 1.0, 0]))
    hand = frame_along(hd - wr, e([0, 1.0, 0]))  # columns: along, width (toward +Y), thickness
    u, v, w = hand[:, 0], hand[:, 1], hand[:, 2]
    hscale = k.arm * shape.limb_girth**0.25  # hands hardly get fat
    out = [
        Solid(
            Ellipsoid(sh + e([0.012, 0.0, 0.006]) * k.stature, e([0.064, 0.052, 0.056]) * rg),
            "left_shoulder",
            blend=0.025,
        ),
        Solid(RoundCone(sh, el, 0.047 * rg, 0.036 * rg), "left_upper_arm", blend=0.02),
        Solid(Ellipsoid(sh + 0.45 * (el - sh), e([0.09, 0.044, 0.043]) * rg, up_axis), "left_upper_arm", blend=0.02),
        Solid(RoundCone(el, wr, 0.036 * rg, 0.025 * rg), "left_forearm", blend=0.018),
        Solid(Ellipsoid(el + 0.3 * (wr - el), e([0.085, 0.041, 0.036]) * rg, fo_axis), "left_forearm", blend=0.02),
        Solid(
            RoundedBox(
                wr + u * 0.046 * hscale - w * 0.002 * hscale, e([0.05, 0.041, 0.0155]) * hscale, 0.012 * hscale, hand
            ),
            "left_hand",
            blend=0.015,
        ),
        # Mitten fingers: a flat ellipsoid, so the tip is round, and a box for the knuckles.
        Solid(
            Ellipsoid(hd + u * 0.036 * hscale - w * 0.003 * hscale, e([0.056, 0.04, 0.0125]) * hscale, hand),
            "left_fingers",
            blend=0.012,
        ),
        Solid(
            RoundedBox(
                hd + u * 0.012 * hscale - w * 0.002 * hscale, e([0.02, 0.04, 0.0125]) * hscale, 0.011 * hscale, hand
            ),
            "left_fingers",
            blend=0.01,
        ),
        # Thumb: from the front (-Y) edge of the palm, angled forward (palm faces down).
        Solid(
            RoundCone(
                wr + (u * 0.022 - v * 0.027 - w * 0.006) * hscale,
                wr + (u * 0.084 - v * 0.066 - w * 0.011) * hscale,
                0.0135 * hscale,
                0.0105 * hscale,
            ),
            "left_thumb",
            blend=0.008,
        ),
    ]
    return out


def _leg(shape: BodyShape) -> list[Solid]:
    """Left leg solids (thigh to toes); the caller mirrors them."""
    j = _joints(shape)
    k = segment_scales(shape)
    s = k.stature
    rl = s * shape.limb_girth
    hip, knee, ankle, toe = j["left_hip"], j["left_knee"], j["left_ankle"], j["left_foot"]
    e = np.array
    thigh_axis = frame_along(knee - hip, e([1.0, 0, 0]))
    shin_axis = frame_along(ankle - knee, e([1.0, 0, 0]))
    hip_half = hip[0]
    # Keep a gap between the thighs below the crotch so the legs stay separate surfaces.
    r_thigh = min(0.079 * rl, hip_half - 0.011 * s)
    flesh_x = hip_half + 0.02 * s * shape.torso_girth
    flesh_r = min(0.06 * rl * (1.0 + 0.22 * shape.sex_blend), flesh_x - 0.013 * s)
    out = [
        Solid(RoundCone(hip + e([0, 0, 0.03 * k.trunk]), knee, r_thigh, 0.051 * rl), "left_thigh", blend=0.025),
        # The outer thigh below the hip joint carries the hips' breadth.
        Solid(
            Ellipsoid(e([flesh_x, hip[1], hip[2] - 0.07 * k.leg]), e([0.15 * k.leg, flesh_r, 0.079 * rl]), thigh_axis),
            "left_thigh",
            blend=0.035,
        ),
        Solid(
            Ellipsoid(
                hip + 0.55 * (knee - hip) + e([0, -0.006, 0]) * s, e([0.13 * k.leg, 0.066 * rl, 0.07 * rl]), thigh_axis
            ),
            "left_thigh",
            blend=0.03,
        ),
        Solid(Ellipsoid(knee + e([0, -0.006, 0]) * s, e([0.05, 0.05, 0.055]) * rl), "left_knee", blend=0.02),
        Solid(RoundCone(knee, ankle, 0.046 * rl, 0.03 * rl), "left_shin", blend=0.02),
        Solid(
            Ellipsoid(
                knee + 0.32 * (ankle - knee) + e([0, 0.018, 0]) * s, e([0.11 * k.leg, 0.046 * rl, 0.05 * rl]), shin_axis
            ),
            "left_calf",
            blend=0.03,
        ),
    ]
    # Foot (shoe-shaped): a sole slab from heel to toe tip, an instep and a heel.
    f = k.foot
    rf = f * shape.limb_girth**0.3
    heel_back = e([ankle[0], ankle[1] + 0.058 * f, 0.0])
    toe_tip = e([toe[0] + 0.004 * f, toe[1] - 0.07 * f, 0.0])
    fwd = toe_tip - heel_back
    length = float(np.linalg.norm(fwd))
    fwd_unit = fwd / length
    foot = np.stack([np.cross(fwd_unit, e([0, 0, 1.0])), fwd_unit, e([0, 0, 1.0])], axis=1)  # side, forward, up
    mid = 0.5 * (heel_back + toe_tip)
    out += [
        Solid(Ellipsoid(ankle, e([0.036, 0.037, 0.032]) * rf), "left_ankle", blend=0.015),
        Solid(
            RoundedBox(mid + e([0, 0, 0.024 * f]), e([0.047 * rf, 0.5 * length, 0.028 * f]), 0.021 * f, foot),
            "left_foot",
            blend=0.015,
        ),
        Solid(
            Ellipsoid(ankle + e([0, -0.05, -0.035]) * f, e([0.041 * rf, 0.09 * f, 0.036 * f]), foot),
            "left_foot",
            blend=0.03,
        ),
        Solid(
            Ellipsoid(ankle + e([0, 0.028, -0.04]) * f, e([0.035 * rf, 0.038 * f, 0.042 * f])), "left_heel", blend=0.02
        ),
    ]
    return out
