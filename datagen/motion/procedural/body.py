"""Body measurements the generator needs, derived from a performer's rest offsets.

All lengths are metres. Everything procedural (step length, jump height, IK) reads its
sizes from here so a tall or short body gets motion fitted to its own bones.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from datagen.kinematics import rest_positions
from datagen.skeleton import JOINT_INDEX, canonical_rest_offsets

J = JOINT_INDEX

# Height of the toe-base joint centre above the floor when the foot is flat, for the
# canonical body (its rest pose stands on z = 0 with the toe joint at 2.5 cm).
_CANONICAL_TOE_HEIGHT = 0.025

# How far the centre of each joint stays above the floor when that body part rests on
# it (soft tissue between the joint centre and the skin), canonical body, metres.
_CANONICAL_FLOOR_CLEARANCE = {
    "pelvis": 0.10, "left_hip": 0.08, "right_hip": 0.08, "spine1": 0.09, "spine2": 0.09,
    "spine3": 0.09, "neck": 0.07, "head": 0.09, "left_collar": 0.06, "right_collar": 0.06,
    "left_shoulder": 0.05, "right_shoulder": 0.05, "left_elbow": 0.035, "right_elbow": 0.035,
    "left_wrist": 0.03, "right_wrist": 0.03, "left_hand": 0.015, "right_hand": 0.015,
    "left_knee": 0.045, "right_knee": 0.045, "left_ankle": 0.035, "right_ankle": 0.035,
    "left_foot": 0.015, "right_foot": 0.015,
}  # fmt: skip

SIDES = ("left", "right")


@dataclass(frozen=True)
class LegDimensions:
    """One leg: offsets in the parent's rest frame (3,) and derived lengths."""

    hip: np.ndarray  # pelvis -> hip
    thigh: np.ndarray  # hip -> knee
    shin: np.ndarray  # knee -> ankle
    foot: np.ndarray  # ankle -> toe base
    reach: float  # hip -> ankle distance with the knee as straight as at rest

    @property
    def thigh_length(self) -> float:
        return float(np.linalg.norm(self.thigh))

    @property
    def shin_length(self) -> float:
        return float(np.linalg.norm(self.shin))


@dataclass(frozen=True)
class ArmDimensions:
    """One arm: offsets in the parent's rest frame (3,) and derived lengths."""

    collar: np.ndarray  # spine3 -> collar
    shoulder: np.ndarray  # collar -> shoulder
    upper: np.ndarray  # shoulder -> elbow
    fore: np.ndarray  # elbow -> wrist
    hand: np.ndarray  # wrist -> hand
    reach: float  # shoulder -> wrist with the elbow as straight as at rest


@dataclass(frozen=True)
class BodyDimensions:
    """Sizes of one performer, from its (J, 3) rest offsets."""

    offsets: np.ndarray  # (J, 3)
    rest_positions: np.ndarray  # (J, 3) rest pose with the pelvis at the origin
    legs: dict[str, LegDimensions]
    arms: dict[str, ArmDimensions]
    scale: float  # leg length relative to the canonical body
    toe_height: float  # toe-base joint height above the floor, foot flat
    standing_pelvis_height: float  # pelvis height in the rest pose with feet on the floor
    floor_clearance: np.ndarray  # (J,) joint-centre height when that part rests on the floor

    @classmethod
    def from_offsets(cls, offsets: np.ndarray | None = None) -> BodyDimensions:
        """Measure a body; ``None`` means the canonical one."""
        offsets = canonical_rest_offsets() if offsets is None else np.asarray(offsets, dtype=np.float64)
        if offsets.shape != (len(J), 3):
            raise ValueError(f"offsets must be ({len(J)}, 3), got {offsets.shape}")
        rest = rest_positions(offsets)
        canonical = canonical_rest_offsets()
        legs, arms = {}, {}
        for side in SIDES:
            thigh, shin = offsets[J[f"{side}_knee"]], offsets[J[f"{side}_ankle"]]
            legs[side] = LegDimensions(
                hip=offsets[J[f"{side}_hip"]].copy(), thigh=thigh.copy(), shin=shin.copy(),
                foot=offsets[J[f"{side}_foot"]].copy(), reach=float(np.linalg.norm(thigh + shin)),
            )  # fmt: skip
            upper, fore = offsets[J[f"{side}_elbow"]], offsets[J[f"{side}_wrist"]]
            arms[side] = ArmDimensions(
                collar=offsets[J[f"{side}_collar"]].copy(), shoulder=offsets[J[f"{side}_shoulder"]].copy(),
                upper=upper.copy(), fore=fore.copy(), hand=offsets[J[f"{side}_hand"]].copy(),
                reach=float(np.linalg.norm(upper + fore)),
            )  # fmt: skip
        canon_leg = np.linalg.norm(canonical[J["left_knee"]] + canonical[J["left_ankle"]])
        scale = float(np.mean([legs[s].reach for s in SIDES]) / canon_leg)
        foot_scale = float(
            np.mean([np.linalg.norm(legs[s].foot) for s in SIDES]) / np.linalg.norm(canonical[J["left_foot"]])
        )
        toe_height = _CANONICAL_TOE_HEIGHT * foot_scale
        # Rest pose: the pelvis stands where both toe joints (on average) sit at toe_height.
        toe_z = np.mean([rest[J[f"{s}_foot"], 2] for s in SIDES])
        clearance = np.zeros(len(J))
        for name, value in _CANONICAL_FLOOR_CLEARANCE.items():
            clearance[J[name]] = value * scale
        return cls(
            offsets=offsets, rest_positions=rest, legs=legs, arms=arms, scale=scale,
            toe_height=toe_height, standing_pelvis_height=float(toe_height - toe_z),
            floor_clearance=clearance,
        )  # fmt: skip

    def rest_toe(self, side: str) -> np.ndarray:
        """(3,) rest-pose toe-base position relative to the pelvis, body frame."""
        return self.rest_positions[J[f"{side}_foot"]].copy()

    @property
    def leg_reach(self) -> float:
        """The shorter leg's straight-knee hip -> ankle distance."""
        return min(self.legs[s].reach for s in SIDES)

    def heel_pitch_for_ankle_height(self, height: float) -> float:
        """Smallest heel-up pitch (rad, pivoting about the toe-base joint) that lifts both ankles to ``height`` metres."""
        pitches = np.deg2rad(np.linspace(0.0, 90.0, 181))
        c, s = np.cos(pitches), np.sin(pitches)
        lowest = np.min(
            [self.toe_height - (s * self.legs[k].foot[1] + c * self.legs[k].foot[2]) for k in SIDES], axis=0
        )
        above = np.flatnonzero(lowest >= height)
        return float(pitches[above[0]] if above.size else pitches[-1])
