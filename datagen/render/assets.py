"""The rig assets under ``blender_assets/``: a ``.blend`` template of the canonical subject
(armature, skinned mesh, materials) and its USD export (UsdSkel: Skeleton + skinned Mesh).

    python -m datagen.render.assets OUT_DIR

Rebuilt by ``make assets`` (``datagen assets``); nothing here is committed.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

from datagen.scene.body.appearance import Appearance
from datagen.scene.body.phenotype import Phenotype
from datagen.scene.body.subject import build_subject_body

TEMPLATE_SUBJECT = "Anny's default phenotype"  # the template's body; renders build each subject's own
TEMPLATE_NAME = "subject_template.blend"
USD_NAME = "subject_template.usdc"


def build_rig_assets(out_dir: str | os.PathLike) -> dict:
    """Write the template .blend and its USD export into ``out_dir``; returns what was written."""
    import bpy

    from datagen.render.rig import build_subject
    from datagen.render.scene_builder import reset_scene

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    body = build_subject_body(Phenotype.default(), Appearance.default())
    scene = reset_scene()
    build_subject(scene, body, name="subject")
    blend = out / TEMPLATE_NAME
    tmp_blend = out / f".{TEMPLATE_NAME}.{os.getpid()}.tmp.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_blend), copy=True, compress=True)
    os.replace(tmp_blend, blend)
    usd = out / USD_NAME
    tmp_usd = out / f".{USD_NAME}.{os.getpid()}.tmp.usdc"
    bpy.ops.wm.usd_export(
        filepath=str(tmp_usd),
        selected_objects_only=False,
        export_animation=False,
        export_armatures=True,
        export_materials=True,
    )
    os.replace(tmp_usd, usd)
    info = {
        "blend": str(blend),
        "usd": str(usd),
        "subject": TEMPLATE_SUBJECT,
        "vertices": int(len(body.rig.rest.vertices)),
        "faces": int(len(body.rig.rest.faces)),
        "bones": body.rig.rest.num_bones,
        "seconds": round(time.perf_counter() - start, 2),
    }
    (out / "assets.json").write_text(json.dumps(info, indent=1) + "\n")
    return info


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    out = argv[0] if argv else "blender_assets"
    print(json.dumps(build_rig_assets(out)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
