"""Which source BVH joint drives which smpl24 joint: built-in schemes and user mapping files.

Built in: the CMU/cgspeed skeleton (``cmu``), Mixamo (``mixamo``, with or without the
``mixamorig:`` prefix), Daz/Poser (``daz``: hip/abdomen/chest/...), and BVH written by
this project (``smpl24``). Each smpl24 joint lists candidate source names; the first
one present in the file wins (names compare case-insensitively, ignoring any
``namespace:`` prefix). A user mapping file (TOML or JSON) gives the same fields::

    name = "my-rig"
    scale = 0.01              # metres per file unit; omit to infer from the stature
    up = "y"                  # the file's up axis: y (most tools) or z
    reference = "rest"        # pose matching the smpl24 T-pose: rest | first-frame
    drop_first_frame = false  # true when frame 0 is an added calibration pose
    [joints]
    pelvis = "Root"
    left_hip = "L_Thigh"
    ...

Joints left out fall back as documented in ``retarget.py``; only the core joints
(``CORE_JOINTS``) must be mapped.
"""

from __future__ import annotations

import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from datagen.skeleton import JOINT_NAMES

CORE_JOINTS = (
    "pelvis", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "head",
)  # fmt: skip

UP_AXES = ("y", "z")
REFERENCES = ("rest", "first-frame")


@dataclass(frozen=True)
class BvhMapping:
    """smpl24 joint name -> candidate source joint names, plus units, axes and reference pose."""

    name: str
    joints: dict[str, tuple[str, ...]]
    scale: float | None = None  # metres per file unit; None: infer from the stature
    up: str = "y"
    reference: str = "rest"
    drop_first_frame: bool = False
    signature: tuple[str, ...] = field(default=())  # names whose presence identifies the scheme

    def resolve(self, source_names: tuple[str, ...]) -> dict[str, int | None]:
        """smpl24 joint -> index of the source joint that drives it (None when unmapped)."""
        index = {normalize_joint_name(n): i for i, n in enumerate(source_names)}
        out: dict[str, int | None] = {}
        for joint in JOINT_NAMES:
            out[joint] = next(
                (
                    index[normalize_joint_name(c)]
                    for c in self.joints.get(joint, ())
                    if normalize_joint_name(c) in index
                ),
                None,
            )
        return out


def normalize_joint_name(name: str) -> str:
    return name.rsplit(":", 1)[-1].lower()


def _sided(left: dict[str, tuple[str, ...]], swap: tuple[str, str]) -> dict[str, tuple[str, ...]]:
    """Add the right side of each left_* entry by replacing the side marker."""
    out = dict(left)
    for joint, names in left.items():
        if joint.startswith("left_"):
            out["right_" + joint[5:]] = tuple(n.replace(swap[0], swap[1], 1) for n in names)
    return out


_HIPS_STYLE = _sided(
    {
        "pelvis": ("Hips",),
        "spine1": ("Spine",),
        "spine2": ("Spine1",),
        "spine3": ("Spine2",),
        "neck": ("Neck1", "Neck"),
        "head": ("Head",),
        "left_hip": ("LeftUpLeg",),
        "left_knee": ("LeftLeg",),
        "left_ankle": ("LeftFoot",),
        "left_foot": ("LeftToeBase", "LeftToe"),
        "left_collar": ("LeftShoulder",),
        "left_shoulder": ("LeftArm",),
        "left_elbow": ("LeftForeArm",),
        "left_wrist": ("LeftHand",),
        "left_hand": ("LeftHandMiddle1", "LeftHandIndex1", "LeftFingerBase"),
    },
    ("Left", "Right"),
)

CMU = BvhMapping(
    name="cmu",
    joints=_HIPS_STYLE,
    scale=0.056444,  # the cgspeed conversion's unit, in metres
    up="y",
    reference="first-frame",  # frame 0 is an added T-pose
    drop_first_frame=True,
    signature=("LHipJoint", "LowerBack", "Neck1"),
)

MIXAMO = BvhMapping(
    name="mixamo", joints=_HIPS_STYLE, up="y", reference="rest", signature=("Spine2", "LeftHandMiddle1")
)

DAZ = BvhMapping(
    name="daz",
    joints=_sided(
        {
            "pelvis": ("hip",),
            "spine1": ("abdomen", "abdomenLower"),
            "spine2": ("abdomen2", "abdomenUpper"),
            "spine3": ("chest", "chestLower"),
            "neck": ("neck", "neckLower"),
            "head": ("head",),
            "left_hip": ("lThigh", "lThighBend"),
            "left_knee": ("lShin",),
            "left_ankle": ("lFoot",),
            "left_foot": ("lToe", "lMetatarsals"),
            "left_collar": ("lCollar",),
            "left_shoulder": ("lShldr", "lShldrBend"),
            "left_elbow": ("lForeArm", "lForearmBend"),
            "left_wrist": ("lHand",),
            "left_hand": ("lMid1", "lIndex1"),
        },
        ("l", "r"),
    ),
    up="y",
    reference="rest",
    signature=("hip", "abdomen", "chest", "lThigh", "lShin", "lShldr"),
)

SMPL24_BVH = BvhMapping(
    name="smpl24",
    joints={name: (name,) for name in JOINT_NAMES},
    up="y",
    reference="rest",
    signature=("pelvis", "left_hip", "spine3", "left_collar"),
)

SCHEMES: dict[str, BvhMapping] = {m.name: m for m in (CMU, MIXAMO, DAZ, SMPL24_BVH)}


def detect_mapping(source_names: tuple[str, ...]) -> BvhMapping:
    """The built-in scheme that maps the most core joints, the signature breaking ties."""
    normalized = {normalize_joint_name(n) for n in source_names}

    def score(m: BvhMapping) -> tuple[int, int]:
        mapped = sum(v is not None for k, v in m.resolve(source_names).items() if k in CORE_JOINTS)
        signature = sum(normalize_joint_name(s) in normalized for s in m.signature)
        return mapped, signature

    return max(SCHEMES.values(), key=score)


def load_mapping_file(path: str | os.PathLike) -> BvhMapping:
    """A user mapping from TOML or JSON (fields as in the module docstring)."""
    path = Path(path)
    try:
        text = path.read_text()
        data = json.loads(text) if path.suffix.lower() == ".json" else tomllib.loads(text)
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: cannot read the mapping: {exc}") from None
    joints = data.get("joints")
    if not isinstance(joints, dict) or not joints:
        raise ValueError(f"{path}: a mapping needs a [joints] table of smpl24 joint = source joint name")
    unknown = sorted(set(joints) - set(JOINT_NAMES))
    if unknown:
        raise ValueError(f"{path}: unknown smpl24 joints {unknown}; allowed: {', '.join(JOINT_NAMES)}")
    up = data.get("up", "y")
    reference = data.get("reference", "rest")
    if up not in UP_AXES:
        raise ValueError(f"{path}: up = {up!r}, allowed: {', '.join(UP_AXES)}")
    if reference not in REFERENCES:
        raise ValueError(f"{path}: reference = {reference!r}, allowed: {', '.join(REFERENCES)}")
    scale = data.get("scale")
    if scale is not None and not (isinstance(scale, (int, float)) and scale > 0):
        raise ValueError(f"{path}: scale = {scale!r}, expected a positive number of metres per unit")
    return BvhMapping(
        name=str(data.get("name", path.stem)),
        joints={k: (v,) if isinstance(v, str) else tuple(v) for k, v in joints.items()},
        scale=None if scale is None else float(scale),
        up=up,
        reference=reference,
        drop_first_frame=bool(data.get("drop_first_frame", False)),
    )
