"""smpl24 motion as USD (usd-core's UsdSkel): a SkelRoot with a Skeleton and its SkelAnimation.

The stage is Z up in metres with one time sample per frame at the clip's rate
(``timeCodesPerSecond`` = fps, frames 0..T-1). Joints are named by their path in the
hierarchy (``pelvis/left_hip/left_knee``); rest and bind transforms put the body in
its T-pose; the animation holds per-joint local translations (the rest offsets, the
root's translation per frame), rotations and unit scales.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from datagen.kinematics import forward_kinematics
from datagen.skeleton import JOINT_NAMES, PARENTS


def joint_paths() -> list[str]:
    paths: list[str] = []
    for j, parent in enumerate(PARENTS):
        paths.append(JOINT_NAMES[j] if parent < 0 else f"{paths[parent]}/{JOINT_NAMES[j]}")
    return paths


def _matrix(translation):
    from pxr import Gf

    m = Gf.Matrix4d(1.0)
    m.SetTranslateOnly(Gf.Vec3d(*map(float, translation)))
    return m


def write_usd_skel(
    path: str | os.PathLike,
    rotations_quat_wxyz: np.ndarray,
    root_translation: np.ndarray,
    offsets: np.ndarray,
    fps: float,
    name: str = "Refined",
) -> Path:
    """Write (T, J, 4) local quat_wxyz, (T, 3) root and (J, 3) offsets to ``path`` (.usda/.usd/.usdc) atomically."""
    from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")
    T = len(rotations_quat_wxyz)
    stage = Usd.Stage.CreateNew(str(tmp))
    try:
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(stage, 1.0)
        stage.SetTimeCodesPerSecond(fps)
        stage.SetFramesPerSecond(fps)
        stage.SetStartTimeCode(0)
        stage.SetEndTimeCode(max(T - 1, 0))
        root = UsdSkel.Root.Define(stage, Sdf.Path(f"/{name}"))
        stage.SetDefaultPrim(root.GetPrim())
        skeleton = UsdSkel.Skeleton.Define(stage, root.GetPath().AppendChild("Skeleton"))
        joints = Vt.TokenArray(joint_paths())
        rest_world = forward_kinematics(
            np.tile([1.0, 0, 0, 0], (1, len(PARENTS), 1)), offsets, np.zeros((1, 3))
        ).positions[0]
        skeleton.CreateJointsAttr(joints)
        skeleton.CreateBindTransformsAttr(Vt.Matrix4dArray([_matrix(p) for p in rest_world]))
        skeleton.CreateRestTransformsAttr(Vt.Matrix4dArray([_matrix(o) for o in offsets]))
        animation = UsdSkel.Animation.Define(stage, root.GetPath().AppendChild("Motion"))
        animation.CreateJointsAttr(joints)
        translations = animation.CreateTranslationsAttr()
        rotations = animation.CreateRotationsAttr()
        animation.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * len(PARENTS)))
        local = np.repeat(np.asarray(offsets, dtype=np.float64)[None], T, axis=0)
        local[:, 0] = root_translation
        q = np.asarray(rotations_quat_wxyz, dtype=np.float64)
        for t in range(T):
            translations.Set(Vt.Vec3fArray([Gf.Vec3f(*map(float, v)) for v in local[t]]), Usd.TimeCode(t))
            rotations.Set(
                Vt.QuatfArray([Gf.Quatf(float(w), float(x), float(y), float(z)) for w, x, y, z in q[t]]),
                Usd.TimeCode(t),
            )
        binding = UsdSkel.BindingAPI.Apply(skeleton.GetPrim())
        binding.CreateAnimationSourceRel().SetTargets([animation.GetPath()])
        stage.GetRootLayer().Save()
        del stage
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def validation_errors(path: str | os.PathLike) -> list[str]:
    """Every problem usd-core's validators (UsdValidation, the successor of the compliance checker) find."""
    from pxr import Usd, UsdValidation

    stage = Usd.Stage.Open(str(path))
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors]
