"""What ``trainer refine`` reads: any estimator's output -> smpl24 clips (Z up, metres, pelvis root).

Layouts (``--layout``, detected from the file when ``auto``):

- ``shard``: this project's HDF5 shards (pairs or stream, e.g. ``datagen estimate --video``);
  every clip's noisy stream, with its confidence.
- ``amass``: npz with ``poses`` (T, 72) SMPL or (T, >=66) SMPL-H/X (22 body joints) axis-angle, ``trans`` (T, 3) and
  ``mocap_framerate`` (or ``mocap_frame_rate``); Z up.
- ``hmr2``: npz/pkl with ``global_orient`` (T, [1,] 3, 3) and ``body_pose`` (T, 21|23, 3, 3)
  rotation matrices (or (T, 3) and (T, 63|69) axis-angle) and ``pred_cam_t``, ``transl`` or
  ``trans`` (T, 3); camera frame (Y down).
- ``vibe``: pkl {track: {``pose`` (T, 72), ``pred_cam`` (T, 3) weak perspective (s, tx, ty)}};
  camera frame, depth from the weak-perspective scale (focal 5000 px on a 224 px crop).
- ``wham``: pkl {track: {``pose``, ``trans``, ``pose_world``, ``trans_world``}}; ``--frame world``
  (default, Y up) or ``camera`` (Y down).
- ``tram``: npz/pkl with ``pred_rotmat`` (T, 24, 3, 3) and ``pred_trans`` (T, [1,] 3); camera frame.
- ``bvh``: any BVH the motion importer maps (CMU, smpl24, Mixamo-like names).

SMPL layouts use the neutral body's pelvis offset (see :mod:`trainer.refine.smpl_layout`) and
this project's canonical body; camera-frame input is put on the floor by its feet.
Pickles run code when loaded: read only files from tools you trust.
"""

from __future__ import annotations

import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.skeleton import JOINT_INDEX, NUM_JOINTS, canonical_rest_offsets
from trainer.refine.smpl_layout import SMPL_NEUTRAL_PELVIS, UP_AXES, axis_angle_poses_to_matrices, smpl_to_smpl24

LAYOUTS = ("auto", "shard", "amass", "hmr2", "vibe", "wham", "tram", "bvh")
FRAMES = ("world", "camera")
SHARD_SUFFIXES, BVH_SUFFIXES, MAPPING_SUFFIXES = (".h5", ".hdf5"), (".bvh",), (".npz", ".npy", ".pkl", ".pickle")
INPUT_SUFFIXES = f"{'/'.join(SHARD_SUFFIXES)} (shards), {'/'.join(MAPPING_SUFFIXES)} (SMPL layouts), .bvh"
DEFAULT_UP = {"amass": "z", "hmr2": "-y", "vibe": "-y", "tram": "-y"}
VIBE_FOCAL_PX, VIBE_CROP_PX = 5000.0, 224.0
_FOOT_JOINTS = [JOINT_INDEX[n] for n in ("left_ankle", "right_ankle", "left_foot", "right_foot")]


class InputError(ValueError):
    """Input ``trainer refine`` cannot use; the message names the file and the field."""


@dataclass
class InputClip:
    """One clip to refine.

    rotations_quat_wxyz (T, J, 4) local; root_translation (T, 3) pelvis, metres, Z up;
    confidence (T, J) in [0, 1]; offsets (J, 3) the body the rotations drive.
    ``shard_clip`` is the shard clip it came from (kept so an h5 output keeps its metadata).
    """

    clip_id: str
    rotations_quat_wxyz: np.ndarray
    root_translation: np.ndarray
    confidence: np.ndarray
    fps: float
    offsets: np.ndarray
    layout: str
    shard_clip: object | None = None

    @property
    def num_frames(self) -> int:
        return len(self.rotations_quat_wxyz)

    @property
    def camera_forward(self) -> np.ndarray | None:
        """(T, 2) the camera's forward direction on the floor per frame, where the input records its camera
        (a shard or a video's stream); None otherwise."""
        from datagen.yaw import camera_forward_on_floor

        camera = getattr(self.shard_clip, "camera", None)
        return None if camera is None else camera_forward_on_floor(camera.extrinsics_world_to_camera)

    @property
    def estimator(self) -> str | None:
        """The pose estimator the input came from, where it records it (a shard or stream)."""
        return getattr(self.shard_clip, "estimator_name", None)


def check_motion(
    where: str, rotations: np.ndarray, root: np.ndarray, confidence: np.ndarray | None = None, fps: float | None = None
) -> None:
    """Shapes, finiteness and length of a motion; an :class:`InputError` naming the field otherwise."""
    rotations, root = np.asarray(rotations), np.asarray(root)
    if rotations.ndim != 3 or rotations.shape[1:] != (NUM_JOINTS, 4):
        raise InputError(
            f"{where}: rotations shape {rotations.shape}, expected (T, {NUM_JOINTS}, 4) quat_wxyz "
            f"on the smpl24 skeleton"
        )
    T = len(rotations)
    if T == 0:
        raise InputError(f"{where}: zero frames")
    if root.shape != (T, 3):
        raise InputError(f"{where}: root translation shape {root.shape}, expected ({T}, 3)")
    for name, x in (("rotations", rotations), ("root translation", root), ("confidence", confidence)):
        if x is None:
            continue
        bad = ~np.isfinite(np.asarray(x, dtype=np.float64))
        if bad.any():
            frame = int(np.argwhere(bad)[0][0])
            raise InputError(f"{where}: {name} has NaN or inf (first at frame {frame})")
    norms = np.linalg.norm(rotations, axis=-1)
    if np.abs(norms - 1).max() > 0.01:
        frame = int(np.argwhere(np.abs(norms - 1) > 0.01)[0][0])
        raise InputError(f"{where}: rotations are not unit quaternions (frame {frame}, norm {norms[frame].max():.3f})")
    if confidence is not None and np.asarray(confidence).shape != (T, NUM_JOINTS):
        raise InputError(f"{where}: confidence shape {np.asarray(confidence).shape}, expected ({T}, {NUM_JOINTS})")
    if fps is not None and not (np.isfinite(fps) and 0 < fps <= 1000):
        raise InputError(f"{where}: fps {fps!r}, expected above 0, up to 1000")


def _array(
    where: str, data: dict, names: tuple[str, ...], dims: int | tuple[int, ...], last: tuple | None = None
) -> np.ndarray:
    """The first of ``names`` in ``data`` as float64, checked for rank, trailing shape and finiteness."""
    name = next((n for n in names if n in data), None)
    if name is None:
        raise InputError(
            f"{where}: no field {' or '.join(repr(n) for n in names)} (fields: {', '.join(map(str, data))})"
        )
    try:
        x = np.asarray(data[name], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}: field {name!r} is not numeric") from None
    dims = (dims,) if isinstance(dims, int) else dims
    if x.ndim not in dims or (last is not None and x.shape[x.ndim - len(last) :] != last):
        raise InputError(
            f"{where}: field {name!r} shape {x.shape}, expected {'/'.join(map(str, dims))} dims"
            + (f" ending in {last}" if last else "")
        )
    if len(x) == 0:
        raise InputError(f"{where}: field {name!r} has zero frames")
    if not np.isfinite(x).all():
        raise InputError(
            f"{where}: field {name!r} has NaN or inf (first at frame {int(np.argwhere(~np.isfinite(x))[0][0])})"
        )
    return x


def _same_length(where: str, **arrays: np.ndarray) -> None:
    lengths = {k: len(v) for k, v in arrays.items()}
    if len(set(lengths.values())) > 1:
        raise InputError(
            f"{where}: fields disagree on the frame count: " + ", ".join(f"{k} {n}" for k, n in lengths.items())
        )


def _rotation_matrices(where: str, data: dict, name: str, joints: tuple[int, ...]) -> np.ndarray:
    """(T, K, 3, 3) from matrices (T, [K,] 3, 3) or axis-angle (T, 3K); K must be one of ``joints``."""
    x = _array(where, data, (name,), (2, 3, 4))
    if x.ndim == 2:
        if x.shape[1] % 3 or x.shape[1] // 3 not in joints:
            raise InputError(
                f"{where}: field {name!r} shape {x.shape}, expected (T, {' or '.join(str(3 * k) for k in joints)}) "
                f"axis-angle"
            )
        return axis_angle_poses_to_matrices(x)
    if x.shape[-2:] != (3, 3):
        raise InputError(f"{where}: field {name!r} shape {x.shape}, expected rotation matrices (T, K, 3, 3)")
    x = x[:, None] if x.ndim == 3 else x
    if x.shape[1] not in joints:
        raise InputError(f"{where}: field {name!r} has {x.shape[1]} joints, expected {' or '.join(map(str, joints))}")
    # Estimators' matrices are orthonormal to float precision; anything far off is not a rotation.
    with np.errstate(all="ignore"):
        off = np.abs(np.einsum("tkji,tkjl->tkil", x, x) - np.eye(3)).max(axis=(-1, -2))
        det = np.linalg.det(x)
    bad = ~((off < 1e-2) & (det > 0))
    if bad.any():
        frame, joint = map(int, np.argwhere(bad)[0])
        raise InputError(
            f"{where}: field {name!r} frame {frame} joint {joint} is not a rotation matrix "
            f"(|R^T R - I| {off[frame, joint]:.3g}, det {det[frame, joint]:.3g})"
        )
    return x


def ground_by_feet(rotations: np.ndarray, root: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Root (T, 3) shifted in Z so the feet's low points (5th percentile) sit at their rest height."""
    positions = forward_kinematics(rotations, offsets, root).positions
    lowest = positions[:, _FOOT_JOINTS, 2].min(axis=1)
    rest = forward_kinematics(np.tile([1.0, 0, 0, 0], (1, NUM_JOINTS, 1)), offsets, np.zeros((1, 3))).positions[0]
    rest_height = rest[_FOOT_JOINTS, 2].min() - rest[:, 2].min()
    return root + np.array([0.0, 0.0, rest_height - np.percentile(lowest, 5)])


def _smpl_clip(
    where: str,
    clip_id: str,
    layout: str,
    matrices: np.ndarray,
    trans: np.ndarray,
    fps: float,
    up: str,
    trans_is_pelvis: bool = False,
) -> InputClip:
    _same_length(where, rotations=matrices, trans=trans)
    offsets = canonical_rest_offsets()
    rotations, root = smpl_to_smpl24(matrices, trans, up, trans_is_pelvis, SMPL_NEUTRAL_PELVIS)
    if up == "-y":  # a camera frame knows no floor: stand the body on its feet
        root = ground_by_feet(rotations, root, offsets)
    return InputClip(clip_id, rotations, root, np.ones((len(rotations), NUM_JOINTS)), fps, offsets, layout)


def _load_mapping(path: Path) -> dict:
    """npz/npy/pkl -> dict of fields; a clear error for anything else."""
    suffix = path.suffix.lower()
    if suffix not in MAPPING_SUFFIXES:
        raise InputError(f"{path}: unknown input type {suffix or '(no suffix)'!r}; allowed: {INPUT_SUFFIXES}")
    if suffix == ".npz" and not zipfile.is_zipfile(path):
        raise InputError(
            f"{path}: not a readable .npz archive (an npz is a zip of arrays, as numpy.savez writes; "
            f"this file is not a zip)"
        )
    try:
        if suffix == ".npz":
            with np.load(path, allow_pickle=False) as f:
                return {k: f[k] for k in f.files}
        if suffix == ".npy":
            data = np.load(path, allow_pickle=True)
            data = data.item() if data.dtype == object and data.shape == () else data
        else:
            with open(path, "rb") as f:
                data = pickle.load(f)
    except Exception as exc:  # noqa: BLE001 - unpickling and npy headers raise anything at all on damaged bytes
        if suffix == ".npz":
            raise InputError(f"{path}: not a readable .npz archive ({type(exc).__name__}: {exc})") from None
        raise InputError(f"{path}: cannot read it as {suffix or 'a pickle'}: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: holds a {type(data).__name__}, expected a dict of arrays")
    return data


def _tracks(path: Path, data: dict, keys: tuple[str, ...]) -> dict[str, dict]:
    """VIBE/WHAM pickles: {track id: {fields}}; a single track's fields directly are accepted too."""
    if any(k in data for k in keys):
        return {"0": data}
    tracks = {str(k): v for k, v in data.items() if isinstance(v, dict)}
    if not tracks:
        raise InputError(
            f"{path}: no track with fields {', '.join(keys)} (top-level keys: {', '.join(map(str, data))})"
        )
    return tracks


def detect_layout(path: Path, data: dict | None) -> str:
    suffix = path.suffix.lower()
    if suffix in SHARD_SUFFIXES:
        return "shard"
    if suffix in BVH_SUFFIXES:
        return "bvh"
    if data is None:
        raise InputError(f"{path}: unknown input type {suffix!r}; give --layout ({', '.join(LAYOUTS[1:])})")
    keys = set(map(str, data))
    inner = next((v for v in data.values() if isinstance(v, dict)), {})
    for layout, needed in (
        ("amass", {"poses", "trans"}),
        ("tram", {"pred_rotmat"}),
        ("hmr2", {"global_orient", "body_pose"}),
    ):
        if needed <= keys:
            return layout
    for layout, needed in (("wham", {"pose_world"}), ("vibe", {"pred_cam"})):
        if needed <= keys or needed <= set(map(str, inner)):
            return layout
    raise InputError(
        f"{path}: cannot tell the layout from its fields ({', '.join(sorted(keys))}); give --layout "
        f"({', '.join(LAYOUTS[1:])})"
    )


def load_input(
    path: str | os.PathLike, layout: str = "auto", up: str | None = None, frame: str = "world", fps: float | None = None
) -> list[InputClip]:
    """Read every clip of ``path`` in ``layout``; ``up`` overrides the layout's axes, ``fps`` its rate."""
    path = Path(path)
    if layout not in LAYOUTS:
        raise InputError(f"--layout {layout!r}: allowed {', '.join(LAYOUTS)}")
    if frame not in FRAMES:
        raise InputError(f"--frame {frame!r}: allowed {', '.join(FRAMES)}")
    if up is not None and up not in UP_AXES:
        raise InputError(f"--up {up!r}: allowed {', '.join(UP_AXES)}")
    if fps is not None and not (0 < fps <= 1000):
        raise InputError(f"--fps {fps}: allowed above 0, up to 1000")
    if path.is_dir():
        raise InputError(f"{path}: a folder; INPUT is one file: {INPUT_SUFFIXES}")
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    _check_layout_suffix(path, layout)
    data = None
    if layout not in ("shard", "bvh") and path.suffix.lower() not in SHARD_SUFFIXES + BVH_SUFFIXES:
        data = _load_mapping(path)
    if layout == "auto":
        layout = detect_layout(path, data)
    if layout == "shard":
        clips = _load_shard(path)
    elif layout == "bvh":
        clips = [_load_bvh(path)]
    else:
        clips = _LOADERS[layout](path, data, up, frame, fps)
    for clip in clips:
        check_motion(
            f"{path} ({clip.clip_id})", clip.rotations_quat_wxyz, clip.root_translation, clip.confidence, clip.fps
        )
    return clips


def _check_layout_suffix(path: Path, layout: str) -> None:
    """An explicit ``--layout`` that cannot read this kind of file, refused with the one that can."""
    suffix = path.suffix.lower()
    kind = "shard" if suffix in SHARD_SUFFIXES else "bvh" if suffix in BVH_SUFFIXES else None
    if layout == "auto" or layout == kind:
        return
    reads = {"shard": SHARD_SUFFIXES, "bvh": BVH_SUFFIXES}.get(layout, MAPPING_SUFFIXES)
    if kind is not None:
        what = "a shard" if kind == "shard" else "a BVH file"
        raise InputError(
            f"{path}: --layout {layout} reads {'/'.join(reads)}, and this file is {what} ({suffix}): "
            f"use --layout {kind} or leave --layout out"
        )
    if layout in ("shard", "bvh"):
        raise InputError(
            f"{path}: --layout {layout} reads {'/'.join(reads)}, not {suffix or 'a file without a suffix'}; "
            f"leave --layout out to tell the layout from the file, or name one of {', '.join(_LOADERS)}"
        )


def ignored_options(layout: str, up: str | None, frame: str | None, fps: float | None) -> list[str]:
    """Why each of ``--up``, ``--frame``, ``--fps`` given for an input of ``layout`` has no effect, one line each."""
    carries = {"shard": "a shard", "bvh": "a BVH file"}.get(layout)
    notes = []
    if carries is not None and fps is not None:
        notes.append(f"--fps {fps:g} ignored: {carries} carries its own frame rate")
    if carries is not None and up is not None:
        notes.append(f"--up {up} ignored: {carries} carries its own axes")
    if frame is not None and layout != "wham":
        notes.append(f"--frame {frame} ignored: only WHAM output has a world and a camera frame (this is {layout})")
    return notes


def _load_shard(path: Path) -> list[InputClip]:
    from datagen.shards import ShardError, read_shard

    try:
        header, clips = read_shard(path)
    except ShardError as exc:
        raise InputError(str(exc)) from None
    if header.skeleton != "smpl24":
        raise InputError(f"{path}: skeleton {header.skeleton!r}; this refiner works on smpl24")
    if not clips:
        raise InputError(f"{path}: a shard with no clips")
    return [
        InputClip(
            c.clip_id,
            c.noisy.rotations_quat_wxyz.astype(np.float64),
            c.noisy.root_translation.astype(np.float64),
            c.noisy_confidence.astype(np.float64),
            header.fps,
            c.canonical_offsets.astype(np.float64),
            "shard",
            c,
        )
        for c in clips
    ]


def _load_bvh(path: Path) -> InputClip:
    """A BVH through the motion importer's retargeting, where it stands (not re-grounded), at its own rate."""
    from datagen.motion.bvh import BvhError, read_bvh
    from datagen.motion.bvh_mapping import detect_mapping
    from datagen.motion.retarget import RetargetError, retarget_bvh

    try:
        bvh = read_bvh(path)
        source_fps = 1.0 / bvh.frame_time
        result = retarget_bvh(bvh, detect_mapping(bvh.joint_names), target_fps=source_fps, ground=False)
    except (BvhError, RetargetError) as exc:  # their messages start with the file's path already
        message = str(exc)
        raise InputError(message if message.startswith(str(path)) else f"{path}: {message}") from None
    rotations = result.rotations_quat_wxyz
    return InputClip(
        path.stem,
        rotations,
        result.root_translation,
        np.ones((len(rotations), NUM_JOINTS)),
        source_fps,
        result.offsets,
        "bvh",
    )


def _load_amass(path, data, up, frame, fps):
    where = str(path)
    poses = _array(where, data, ("poses",), 2)
    if poses.shape[1] < 66:
        raise InputError(f"{where}: field 'poses' shape {poses.shape}, expected (T, 72) or (T, >=66) axis-angle")
    trans = _array(where, data, ("trans",), 2, (3,))
    rate = fps or float(np.asarray(data.get("mocap_framerate", data.get("mocap_frame_rate", 0))).item() or 0) or None
    if rate is None:
        raise InputError(f"{where}: no field 'mocap_framerate'; give --fps")
    joints = 24 if poses.shape[1] == 72 else 22  # SMPL-H/X (156, 165) carry fingers after the 22 body joints
    matrices = axis_angle_poses_to_matrices(poses[:, : 3 * joints])
    return [_smpl_clip(where, path.stem, "amass", matrices, trans, rate, up or "z")]


def _load_hmr2(path, data, up, frame, fps):
    where = str(path)
    root = _rotation_matrices(where, data, "global_orient", (1,))
    body = _rotation_matrices(where, data, "body_pose", (21, 23))
    trans = _array(where, data, ("pred_cam_t", "transl", "trans"), (2, 3), (3,)).reshape(-1, 3)
    _same_length(where, global_orient=root, body_pose=body)
    return [_smpl_clip(where, path.stem, "hmr2", np.concatenate([root, body], 1), trans, fps or 30.0, up or "-y")]


def _load_vibe(path, data, up, frame, fps):
    clips = []
    for track, fields in _tracks(path, data, ("pose", "pred_cam")).items():
        where = f"{path} track {track}"
        poses = _array(where, fields, ("pose",), 2, (72,))
        cam = _array(where, fields, ("pred_cam",), 2, (3,))
        _same_length(where, pose=poses, pred_cam=cam)
        s = np.maximum(cam[:, 0], 1e-6)
        trans = np.stack([cam[:, 1], cam[:, 2], 2 * VIBE_FOCAL_PX / (VIBE_CROP_PX * s)], axis=-1)
        clips.append(
            _smpl_clip(
                where,
                f"{path.stem}-{track}",
                "vibe",
                axis_angle_poses_to_matrices(poses),
                trans,
                fps or 30.0,
                up or "-y",
            )
        )
    return clips


def _load_wham(path, data, up, frame, fps):
    clips = []
    pose_key, trans_key = ("pose_world", "trans_world") if frame == "world" else ("pose", "trans")
    for track, fields in _tracks(path, data, ("pose", "pose_world")).items():
        where = f"{path} track {track}"
        poses = _array(where, fields, (pose_key,), 2, (72,))
        trans = _array(where, fields, (trans_key,), 2, (3,))
        clips.append(
            _smpl_clip(
                where,
                f"{path.stem}-{track}",
                "wham",
                axis_angle_poses_to_matrices(poses),
                trans,
                fps or 30.0,
                up or ("y" if frame == "world" else "-y"),
            )
        )
    return clips


def _load_tram(path, data, up, frame, fps):
    where = str(path)
    matrices = _rotation_matrices(where, data, "pred_rotmat", (24,))
    trans = _array(where, data, ("pred_trans",), (2, 3), (3,)).reshape(-1, 3)
    return [_smpl_clip(where, path.stem, "tram", matrices, trans, fps or 30.0, up or "-y")]


_LOADERS = {"amass": _load_amass, "hmr2": _load_hmr2, "vibe": _load_vibe, "wham": _load_wham, "tram": _load_tram}
