"""The subject in real Blender: skinning, assets (USD), and a Cycles render MediaPipe detects."""

import json
import subprocess
import sys

import numpy as np
import pytest

from datagen.scene.body.anny_model import anny_skinned_vertices
from datagen.scene.body.subject import subject_body

pytestmark = pytest.mark.slow  # every test here renders, trains or runs the demo


def run(*argv, timeout=600):
    result = subprocess.run([sys.executable, *argv], capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, (argv, result.stderr[-3000:])
    return result


def test_blender_deforms_the_body_exactly_like_annys_own_skinning(tmp_path):
    run("-m", "datagen.render.skinning_check", "4", str(tmp_path / "skin.npz"), "--frames", "3")
    blender = np.load(tmp_path / "skin.npz")
    body = subject_body(4)
    anny = anny_skinned_vertices(
        body.phenotype.anny_kwargs(), blender["bone_rotations"], blender["root_head"], body.rig.rest
    )
    assert anny.shape == blender["vertices"].shape
    assert np.abs(anny - blender["vertices"]).max() < 1e-3  # metres
    # The pose really moved the body away from the rest A-pose.
    assert np.abs(blender["vertices"][0] - body.rig.rest.vertices).max() > 0.2


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    out = tmp_path_factory.mktemp("assets")
    result = run("-m", "datagen", "assets", "--out", str(out), "--hdri-count", "8", "--hdri-width", "128", "--json")
    return out, json.loads(result.stdout)


def test_assets_build_a_bank_a_template_and_a_usd_skeleton(assets):
    from pxr import Usd, UsdGeom, UsdSkel

    out, summary = assets
    assert summary["environments"] == 8
    assert (out / "hdri_bank" / "contact_sheet.png").is_file()
    assert (out / "blender_assets" / "subject_template.blend").stat().st_size > 100_000
    stage = Usd.Stage.Open(str(out / "blender_assets" / "subject_template.usdc"))
    skeletons = [UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton)]
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert len(skeletons) == 1
    joints = [str(j).rsplit("/", 1)[-1] for j in skeletons[0].GetJointsAttr().Get()]
    assert len(joints) == 104 and "upperarm01_L" in joints and "root" in joints  # Anny's rig (USD names: . -> _)
    (mesh,) = meshes
    binding = UsdSkel.BindingAPI(mesh)
    assert binding.GetSkeletonRel().GetTargets() == [skeletons[0].GetPrim().GetPath()]
    assert binding.GetJointIndicesPrimvar().GetElementSize() >= 4
    assert len(UsdGeom.Mesh(mesh).GetPointsAttr().Get()) == summary["rig_vertices"]


def test_a_cycles_render_of_a_sampled_subject_is_detected_by_mediapipe(assets, tmp_path):
    import mediapipe as mp
    import OpenImageIO as oiio

    out, _ = assets
    png = tmp_path / "still.png"
    preview = lambda out_png, *more: run(  # noqa: E731
        "-m", "datagen", "preview", "--subject", "3", "--hdri", "1", "--bank", str(out / "hdri_bank"), "--out",
        str(out_png), *more,
    )  # fmt: skip
    preview(png, "--seed", "2", "--preset", "demo")
    image = oiio.ImageBuf(str(png)).get_pixels(oiio.UINT8)[..., :3]
    assert image.shape == (256, 256, 3)
    with mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, min_detection_confidence=0.5) as pose:
        result = pose.process(np.ascontiguousarray(image))
    assert result.pose_landmarks is not None, "MediaPipe found no person"
    # The quick look: the workbench preset, a pose from another motion kind.
    quick = tmp_path / "quick.png"
    preview(quick, "--preset", "preview", "--kind", "sidestep")
    assert quick.stat().st_size > 1000
    landmark = mp.solutions.pose.PoseLandmark
    visibility = {
        f"{side}_{part}": result.pose_landmarks.landmark[landmark[f"{side}_{part}"]].visibility
        for side in ("LEFT", "RIGHT")
        for part in ("SHOULDER", "HIP", "KNEE", "ANKLE")
    }
    # Mid-stride in a three-quarter view one knee may hide behind the other leg: the torso is
    # always seen, the legs well on the whole (measured: shoulders and hips 1.0, mean 0.84).
    assert all(visibility[f"{side}_{part}"] > 0.5 for side in ("LEFT", "RIGHT") for part in ("SHOULDER", "HIP"))
    assert np.mean(list(visibility.values())) > 0.7, visibility
