"""Reading and writing BVH files (hierarchy, offsets, channel orders, frame time; LF or CRLF).

A BVH file holds a joint hierarchy with per-joint rest offsets and channel lists, and a
block of per-frame channel values. Rotation channels are Euler angles in degrees applied
in the listed order as *intrinsic* rotations (``Zrotation Yrotation Xrotation`` means
R = Rz @ Ry @ Rx), which is how every common exporter writes them.

Reading keeps the file's own axes and units; retargeting to smpl24 (``retarget.py``)
converts them. Errors name the file and line.
"""

from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from datagen.kinematics import forward_kinematics_matrices

POSITION_CHANNELS = ("Xposition", "Yposition", "Zposition")
ROTATION_CHANNELS = ("Xrotation", "Yrotation", "Zrotation")
ALLOWED_CHANNELS = POSITION_CHANNELS + ROTATION_CHANNELS


class BvhError(ValueError):
    """A BVH file that cannot be read; the message names the file and the line."""


@dataclass(frozen=True)
class BvhJoint:
    """One joint: ``offset`` (3,) from its parent in file units; ``end_site`` (3,) or None."""

    name: str
    parent: int
    offset: np.ndarray
    channels: tuple[str, ...]
    end_site: np.ndarray | None = None


@dataclass(frozen=True)
class BvhMotion:
    """A parsed BVH file. ``channel_values`` (F, C) in file order: positions in file units,
    rotations in degrees."""

    path: str
    joints: tuple[BvhJoint, ...]
    frame_time: float
    channel_values: np.ndarray

    @property
    def num_frames(self) -> int:
        return int(self.channel_values.shape[0])

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def parents(self) -> tuple[int, ...]:
        return tuple(j.parent for j in self.joints)

    def _channel_columns(self) -> list[dict[str, int]]:
        columns, c = [], 0
        for joint in self.joints:
            columns.append({name: c + k for k, name in enumerate(joint.channels)})
            c += len(joint.channels)
        return columns

    def local_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-frame local rotations (F, J, 3, 3) and translations (F, J, 3), file axes/units.

        A joint's translation is its offset unless it has position channels, which then
        replace it (the root's usually do).
        """
        F, J = self.num_frames, len(self.joints)
        rotations = np.broadcast_to(np.eye(3), (F, J, 3, 3)).copy()
        translations = np.empty((F, J, 3))
        for j, (joint, cols) in enumerate(zip(self.joints, self._channel_columns())):
            translations[:, j] = joint.offset
            for axis, name in enumerate(POSITION_CHANNELS):
                if name in cols:
                    translations[:, j, axis] = self.channel_values[:, cols[name]]
            order = [name for name in joint.channels if name in ROTATION_CHANNELS]
            if order:
                seq = "".join(name[0] for name in order)  # e.g. "ZYX", intrinsic
                angles = self.channel_values[:, [cols[name] for name in order]]
                rotations[:, j] = Rotation.from_euler(seq, angles, degrees=True).as_matrix()
        return rotations, translations

    def global_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Global rotations (F, J, 3, 3) and joint positions (F, J, 3), file axes and units."""
        local_r, local_t = self.local_transforms()
        # each frame a batch of one: BVH joints may carry per-frame translations, so the
        # per-frame local translations are that frame's offsets (the root's is its position)
        parents = [joint.parent for joint in self.joints]
        fk = forward_kinematics_matrices(local_r[:, None], local_t, local_t[:, None, 0], parents)
        return fk.rotations[:, 0], fk.positions[:, 0]


class _Tokens:
    """Whitespace tokens with their line numbers, for the hierarchy section."""

    def __init__(self, lines: list[str], path: str):
        self.items = [(tok, n) for n, line in enumerate(lines, 1) for tok in line.split()]
        self.pos = 0
        self.path = path

    def error(self, message: str, line: int | None = None) -> BvhError:
        if line is None:
            line = self.items[min(self.pos, len(self.items) - 1)][1] if self.items else 1
        return BvhError(f"{self.path}:{line}: {message}")

    def next(self, what: str) -> tuple[str, int]:
        if self.pos >= len(self.items):
            raise self.error(f"file ends where {what} was expected (truncated?)")
        tok = self.items[self.pos]
        self.pos += 1
        return tok

    def expect(self, value: str) -> int:
        tok, line = self.next(repr(value))
        if tok != value:
            raise self.error(f"expected {value!r}, found {tok!r}", line)
        return line

    def number(self, what: str) -> float:
        tok, line = self.next(what)
        try:
            value = float(tok)
        except ValueError:
            raise self.error(f"expected a number for {what}, found {tok!r}", line) from None
        if not math.isfinite(value):
            raise self.error(f"{what} is {tok}, expected a finite number", line)
        return value


def _parse_hierarchy(tokens: _Tokens) -> list[BvhJoint]:
    joints: list[BvhJoint] = []
    tok, line = tokens.next("HIERARCHY")
    if tok != "HIERARCHY":
        raise tokens.error(f"not a BVH file: expected 'HIERARCHY', found {tok!r}", line)
    tok, line = tokens.next("ROOT")
    if tok != "ROOT":
        raise tokens.error(f"expected 'ROOT', found {tok!r}", line)

    def parse_joint(parent: int) -> None:
        name, _ = tokens.next("a joint name")
        tokens.expect("{")
        tokens.expect("OFFSET")
        offset = np.array([tokens.number(f"{name} OFFSET") for _ in range(3)])
        tok, line = tokens.next("CHANNELS")
        if tok != "CHANNELS":
            raise tokens.error(f"joint {name!r}: expected 'CHANNELS', found {tok!r}", line)
        count_tok, line = tokens.next("a channel count")
        if not count_tok.isdigit():
            raise tokens.error(f"joint {name!r}: channel count {count_tok!r} is not a whole number", line)
        channels = []
        for _ in range(int(count_tok)):
            ch, line = tokens.next("a channel name")
            if ch not in ALLOWED_CHANNELS:
                raise tokens.error(
                    f"joint {name!r}: unknown channel {ch!r}; allowed: {', '.join(ALLOWED_CHANNELS)}", line
                )
            channels.append(ch)
        index = len(joints)
        joints.append(BvhJoint(name, parent, offset, tuple(channels)))
        while True:
            tok, line = tokens.next("'JOINT', 'End Site' or '}'")
            if tok == "JOINT":
                parse_joint(index)
            elif tok == "End":
                tokens.expect("Site")
                tokens.expect("{")
                tokens.expect("OFFSET")
                end = np.array([tokens.number(f"{name} End Site OFFSET") for _ in range(3)])
                tokens.expect("}")
                joints[index] = BvhJoint(name, parent, offset, tuple(channels), end)
            elif tok == "}":
                return
            else:
                raise tokens.error(f"joint {name!r}: unexpected {tok!r}", line)

    parse_joint(-1)
    names = [j.name for j in joints]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise tokens.error(f"duplicate joint names: {', '.join(dupes)}")
    return joints


def parse_bvh(text: str, path: str = "<string>") -> BvhMotion:
    """Parse BVH text. Raises BvhError naming ``path`` and the line of the first problem."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    try:
        motion_line = next(i for i, line in enumerate(lines) if line.strip().upper() == "MOTION")
    except StopIteration:
        raise BvhError(f"{path}: no MOTION section (truncated, or not a BVH file)") from None
    tokens = _Tokens(lines[:motion_line], path)
    joints = _parse_hierarchy(tokens)
    num_channels = sum(len(j.channels) for j in joints)

    def header(i: int, key: str) -> str:
        if i >= len(lines) or not lines[i].strip().startswith(key):
            raise BvhError(f"{path}:{i + 1}: expected '{key} ...' after MOTION")
        return lines[i].split(":", 1)[1].strip()

    frames_text = header(motion_line + 1, "Frames:")
    time_text = header(motion_line + 2, "Frame Time:")
    try:
        declared = int(frames_text)
        frame_time = float(time_text)
    except ValueError:
        raise BvhError(
            f"{path}:{motion_line + 2}: bad Frames/Frame Time values {frames_text!r}, {time_text!r}"
        ) from None
    if declared < 1:
        raise BvhError(f"{path}:{motion_line + 2}: the file has no frames (Frames: {declared})")
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise BvhError(f"{path}:{motion_line + 3}: Frame Time {time_text!r}, expected a positive number")

    first = motion_line + 3
    data = [(n, line) for n, line in enumerate(lines[first:], first + 1) if line.strip()]
    if len(data) < declared:
        last = data[-1][0] if data else first
        raise BvhError(f"{path}:{last}: truncated: {len(data)} frames of the {declared} declared")
    values = []
    for n, line in data[:declared]:
        row = line.split()
        if len(row) != num_channels:
            raise BvhError(f"{path}:{n}: {len(row)} values, expected {num_channels} (one per channel)")
        values.append(row)
    try:
        array = np.array(values, dtype=np.float64)
    except ValueError:
        for n, row in ((n, line.split()) for n, line in data[:declared]):
            for tok in row:
                try:
                    float(tok)
                except ValueError:
                    raise BvhError(f"{path}:{n}: {tok!r} is not a number") from None
        raise
    bad = ~np.isfinite(array)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise BvhError(f"{path}:{data[row][0]}: value {array[row, col]} in channel {col + 1} is not finite (NaN/inf)")
    return BvhMotion(str(path), tuple(joints), frame_time, array)


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Read a BVH file (UTF-8 or Latin-1; LF or CRLF line ends)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise BvhError(f"{path}: cannot read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        text = raw.decode("latin-1")
    return parse_bvh(text, str(path))


def format_bvh(
    joint_names: tuple[str, ...],
    parents: tuple[int, ...],
    offsets: np.ndarray,
    end_sites: dict[int, np.ndarray],
    local_rotations: np.ndarray,
    root_positions: np.ndarray,
    frame_time: float,
    rotation_order: str = "ZYX",
) -> str:
    """BVH text from file-axis data.

    Args:
        offsets: (J, 3) rest offsets in file units; parents precede children.
        end_sites: joint index -> (3,) End Site offset, for leaf joints.
        local_rotations: (F, J, 3, 3) local rotation matrices in file axes.
        root_positions: (F, 3) root position in file units.
        rotation_order: intrinsic Euler order of the rotation channels.
    """
    F, J = local_rotations.shape[:2]
    children = {j: [c for c in range(J) if parents[c] == j] for j in range(J)}
    rot_channels = " ".join(f"{axis}rotation" for axis in rotation_order)
    out = ["HIERARCHY"]

    def emit(j: int, depth: int) -> None:
        pad = "\t" * depth
        kind = "ROOT" if parents[j] < 0 else "JOINT"
        out.append(f"{pad}{kind} {joint_names[j]}")
        out.append(f"{pad}{{")
        out.append(f"{pad}\tOFFSET {offsets[j][0]:.6f} {offsets[j][1]:.6f} {offsets[j][2]:.6f}")
        if parents[j] < 0:
            out.append(f"{pad}\tCHANNELS 6 Xposition Yposition Zposition {rot_channels}")
        else:
            out.append(f"{pad}\tCHANNELS 3 {rot_channels}")
        for c in children[j]:
            emit(c, depth + 1)
        if not children[j]:
            end = end_sites.get(j, np.zeros(3))
            out.extend(
                [
                    f"{pad}\tEnd Site",
                    f"{pad}\t{{",
                    f"{pad}\t\tOFFSET {end[0]:.6f} {end[1]:.6f} {end[2]:.6f}",
                    f"{pad}\t}}",
                ]
            )
        out.append(f"{pad}}}")

    emit(0, 0)
    # Channel values follow the hierarchy's depth-first order, which emit() walked.
    order = []

    def walk(j: int) -> None:
        order.append(j)
        for c in children[j]:
            walk(c)

    walk(0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # gimbal lock is fine: the matrix is still exact
        euler = Rotation.from_matrix(local_rotations.reshape(-1, 3, 3)).as_euler(rotation_order, degrees=True)
    euler = euler.reshape(F, J, 3)[:, order]  # (F, J, 3)
    values = np.concatenate([root_positions, euler.reshape(F, -1)], axis=1)
    out += ["MOTION", f"Frames: {F}", f"Frame Time: {frame_time:.10f}"]
    out += [" ".join(f"{v:.6f}" for v in row) for row in values]
    return "\n".join(out) + "\n"
