"""Upper-body joint angles -> local rotation matrices (spine, neck, head, collars, arms).

Angles are radians, tracks are (T,). Conventions (checked with FK on the rest T-pose):

- trunk: ``flex`` > 0 bends forward (head toward the facing direction), ``lateral`` > 0
  bends toward the body's left, ``twist`` > 0 turns the shoulders to the left (about +Z);
  spread over spine1/spine2/spine3.
- head: ``yaw`` > 0 looks left, ``pitch`` > 0 looks down, ``roll`` > 0 tilts left;
  spread over neck and head.
- arms are described for the left side and mirrored (R -> M R M) for the right:
  ``down`` is the rotation about +Y that lowers the arm from the T-pose (+90 deg hangs
  it, -90 deg raises it overhead), ``forward`` then swings it forward (flexion),
  ``twist`` turns it about its own length first, ``elbow`` >= 0 flexes the elbow
  (forearm forward and up for a hanging arm).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from datagen.motion.procedural.axis_rotations import mirror_rotation, rot_x, rot_y, rot_z
from datagen.skeleton import JOINT_INDEX as J

_SPINE_SHARE = {"spine1": 0.35, "spine2": 0.35, "spine3": 0.30}
_HEAD_SHARE = {"neck": 0.45, "head": 0.55}


def _zeros(n: int) -> np.ndarray:
    return np.zeros(n)


@dataclass
class ArmAngles:
    """One arm's angle tracks (T,), described as the left arm (mirrored for the right)."""

    down: np.ndarray
    forward: np.ndarray
    twist: np.ndarray
    elbow: np.ndarray
    wrist_flex: np.ndarray
    wrist_deviation: np.ndarray
    shrug: np.ndarray  # collar elevation, > 0 lifts the shoulder
    protraction: np.ndarray  # collar forward, > 0 rounds the shoulder forward

    @classmethod
    def hanging(cls, n: int, elbow_deg: float = 12.0) -> ArmAngles:
        """Relaxed arms at the sides (about 80 deg down, a slight elbow bend)."""
        return cls(
            down=np.full(n, np.deg2rad(78.0)), forward=np.full(n, np.deg2rad(4.0)), twist=_zeros(n),
            elbow=np.full(n, np.deg2rad(elbow_deg)), wrist_flex=_zeros(n), wrist_deviation=_zeros(n),
            shrug=_zeros(n), protraction=_zeros(n),
        )  # fmt: skip

    def local_rotations(self) -> dict[str, np.ndarray]:
        """Left-arm local matrices (T, 3, 3) for collar, shoulder, elbow, wrist."""
        collar = rot_y(-0.35 * self.shrug) @ rot_z(-0.35 * self.protraction)
        shoulder = (
            rot_y(-0.65 * self.shrug) @ rot_z(-0.65 * self.protraction)
            @ rot_x(-self.forward) @ rot_y(self.down) @ rot_x(self.twist)
        )  # fmt: skip
        elbow = rot_z(-self.elbow)
        wrist = rot_y(self.wrist_flex) @ rot_z(-self.wrist_deviation)
        return {"collar": collar, "shoulder": shoulder, "elbow": elbow, "wrist": wrist}


@dataclass
class UpperBody:
    """All upper-body angle tracks of a clip (T,) in radians."""

    trunk_flex: np.ndarray
    trunk_lateral: np.ndarray
    trunk_twist: np.ndarray
    head_yaw: np.ndarray
    head_pitch: np.ndarray
    head_roll: np.ndarray
    arms: dict[str, ArmAngles] = field(default_factory=dict)

    @classmethod
    def neutral(cls, n: int) -> UpperBody:
        return cls(
            _zeros(n), _zeros(n), _zeros(n), _zeros(n), _zeros(n), _zeros(n),
            {"left": ArmAngles.hanging(n), "right": ArmAngles.hanging(n)},
        )  # fmt: skip

    def local_rotations(self) -> dict[int, np.ndarray]:
        """Joint index -> (T, 3, 3) local rotation for every upper-body joint."""
        out: dict[int, np.ndarray] = {}
        for name, share in _SPINE_SHARE.items():
            out[J[name]] = (
                rot_z(share * self.trunk_twist) @ rot_x(share * self.trunk_flex) @ rot_y(share * self.trunk_lateral)
            )
        for name, share in _HEAD_SHARE.items():
            # Looking down is a forward flexion (+X here, as for the trunk).
            out[J[name]] = rot_z(share * self.head_yaw) @ rot_x(share * self.head_pitch) @ rot_y(share * self.head_roll)
        for side, arm in self.arms.items():
            for part, matrix in arm.local_rotations().items():
                out[J[f"{side}_{part}"]] = matrix if side == "left" else mirror_rotation(matrix)
        return out
