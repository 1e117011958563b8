"""Checks of one in-memory clip against schema v1: used before writing and when validating."""

from __future__ import annotations

import numpy as np

from datagen.categories import CATEGORIES
from datagen.rotations import UNIT_NORM_TOLERANCE, quat_norm_error
from datagen.shards.schema import (
    CLIP_ID_PATTERN,
    GRAVITY_MODES,
    KIND_PAIRS,
    Clip,
)


def _shape_problem(name: str, array, expected: tuple) -> str | None:
    """None when ``array`` matches ``expected`` (ints fixed, None free), else a message."""
    shape = np.shape(array)
    ok = len(shape) == len(expected) and all(e is None or e == s for e, s in zip(expected, shape))
    if ok:
        return None
    pretty = (
        "("
        + ", ".join("T" if e is None and i == 0 else ("*" if e is None else str(e)) for i, e in enumerate(expected))
        + ")"
    )
    return f"{name}: shape {tuple(shape)}, expected {pretty}"


def _finite_problem(name: str, array) -> str | None:
    a = np.asarray(array)
    if not np.issubdtype(a.dtype, np.number):
        return f"{name}: dtype {a.dtype}, expected a numeric array"
    bad = ~np.isfinite(a)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        return f"{name}: {int(bad.sum())} non-finite values (NaN/inf), first at index {first}"
    return None


def _unit_quat_problem(name: str, quat_wxyz) -> str | None:
    err = quat_norm_error(quat_wxyz)
    if err.size and err.max() > UNIT_NORM_TOLERANCE:
        frame, joint = np.unravel_index(int(np.argmax(err)), err.shape)
        norm = float(np.linalg.norm(np.asarray(quat_wxyz, dtype=np.float64)[frame, joint]))
        count = int((err > UNIT_NORM_TOLERANCE).sum())
        return (
            f"{name}: {count} non-unit quaternions (|norm - 1| > {UNIT_NORM_TOLERANCE}), "
            f"worst at frame {frame} joint {joint}: norm {norm:.6f}"
        )
    return None


def _range_problem(name: str, array, low: float, high: float) -> str | None:
    a = np.asarray(array)
    bad = (a < low) | (a > high)
    if bad.any():
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        return f"{name}: {int(bad.sum())} values outside [{low}, {high}], first {float(a[first]):.4g} at index {first}"
    return None


def clip_problems(clip: Clip, kind: str, num_joints: int) -> list[str]:
    """Everything wrong with ``clip`` for a shard of ``kind`` with ``num_joints`` joints (empty: valid)."""
    problems: list[str] = []
    add = lambda p: p and problems.append(p)  # noqa: E731  (collect non-None messages)
    J = num_joints

    if not isinstance(clip.clip_id, str) or not CLIP_ID_PATTERN.match(clip.clip_id):
        add(f"clip_id {clip.clip_id!r}: must match {CLIP_ID_PATTERN.pattern} (letters, digits, _ . : + -)")
    for attr in ("subject_id", "performer_id", "motion_source", "estimator_name", "estimator_version", "hdri_id"):
        value = getattr(clip, attr)
        if not isinstance(value, str) or not value:
            add(f"{attr}: {value!r}, expected a non-empty string")
    if clip.category not in CATEGORIES:
        add(f"category: {clip.category!r}, allowed: {', '.join(CATEGORIES)}")
    if clip.gravity_mode not in GRAVITY_MODES:
        add(f"gravity_mode: {clip.gravity_mode!r}, allowed: {', '.join(GRAVITY_MODES)}")
    if isinstance(clip.seed, bool) or not isinstance(clip.seed, (int, np.integer)):
        add(f"seed: {clip.seed!r}, expected an integer")

    # Shapes first: value checks only run on arrays of the right shape.
    T = int(np.shape(clip.noisy.rotations_quat_wxyz)[0]) if np.ndim(clip.noisy.rotations_quat_wxyz) >= 1 else 0
    if T < 1:
        add("noisy/rotations_quat_wxyz: no frames")
    arrays: dict[str, tuple[object, tuple]] = {
        "rest_offsets": (clip.rest_offsets, (J, 3)),
        "canonical_offsets": (clip.canonical_offsets, (J, 3)),
        "noisy/rotations_quat_wxyz": (clip.noisy.rotations_quat_wxyz, (None, J, 4)),
        "noisy/root_translation": (clip.noisy.root_translation, (T, 3)),
        "noisy/confidence": (clip.noisy_confidence, (T, J)),
    }
    if kind == KIND_PAIRS:
        if clip.clean is None:
            add("clean: missing; a pairs shard needs the clean motion of every clip")
        else:
            clean_T = np.shape(clip.clean.rotations_quat_wxyz)[:1]
            if clean_T and clean_T[0] != T:
                add(f"clean/noisy length mismatch: clean has {clean_T[0]} frames, noisy has {T}")
            arrays["clean/rotations_quat_wxyz"] = (clip.clean.rotations_quat_wxyz, (T, J, 4))
            arrays["clean/root_translation"] = (clip.clean.root_translation, (T, 3))
    elif clip.clean is not None:
        add("clean: present, but a stream shard holds no clean motion")
    if clip.camera is not None:
        arrays["camera/intrinsics"] = (clip.camera.intrinsics, (3, 3))
        arrays["camera/extrinsics_world_to_camera"] = (clip.camera.extrinsics_world_to_camera, (T, 4, 4))
        for attr in ("image_width", "image_height"):
            value = getattr(clip.camera, attr)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                add(f"camera/{attr}: {value!r}, expected a positive integer")
    if clip.landmarks is not None:
        arrays["landmarks"] = (clip.landmarks, (T, None, None))
    if clip.ground_truth_2d is not None:
        arrays["ground_truth_2d"] = (clip.ground_truth_2d, (T, J, 2))
    if clip.ground_truth_2d_visibility is not None:
        if clip.ground_truth_2d is None:
            add("ground_truth_2d_visibility: present without ground_truth_2d")
        arrays["ground_truth_2d_visibility"] = (clip.ground_truth_2d_visibility, (T, J))

    shaped_ok = {}
    for name, (array, expected) in arrays.items():
        problem = _shape_problem(name, array, expected)
        add(problem)
        if problem is None:
            problem = _finite_problem(name, array)
            add(problem)
        shaped_ok[name] = problem is None

    for name in ("noisy/rotations_quat_wxyz", "clean/rotations_quat_wxyz"):
        if shaped_ok.get(name):
            add(_unit_quat_problem(name, arrays[name][0]))
    for name in ("noisy/confidence", "ground_truth_2d_visibility"):
        if shaped_ok.get(name):
            add(_range_problem(name, arrays[name][0], 0.0, 1.0))
    for name in ("rest_offsets", "canonical_offsets"):
        if shaped_ok.get(name) and np.abs(np.asarray(arrays[name][0])[0]).max() > 1e-6:
            add(f"{name}: the root offset must be zero (the root translation is the root's position)")
    if shaped_ok.get("camera/extrinsics_world_to_camera"):
        last_row = np.asarray(clip.camera.extrinsics_world_to_camera)[:, 3, :]
        if np.abs(last_row - np.array([0, 0, 0, 1])).max() > 1e-6:
            add("camera/extrinsics_world_to_camera: last row must be [0, 0, 0, 1]")
    return problems
