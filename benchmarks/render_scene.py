"""Scene and render figures: scene build time, render seconds per frame for each render
preset, and MediaPipe Pose's detection rate on random subjects x HDRIs x cameras.

Every render is one still of a subject mid-walk (``datagen.render.preview``). The
render time of each preset is reported with its ratio to the ``tiny`` preset measured
in the same run. Detection counts a render as detected when MediaPipe (0.10.21,
model_complexity=1, static images) finds a person whose shoulders, hips, knees and
ankles all have visibility > 0.5. A contact sheet of the detection renders is written
to --sheet for looking at (not part of the repository).

    .venv/bin/python benchmarks/render_scene.py [--renders 30] [--bank hdri_bank] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
PARTS = ("SHOULDER", "HIP", "KNEE", "ANKLE")


def detect(png: Path, pose, landmark) -> dict:
    import OpenImageIO as oiio

    image = np.ascontiguousarray(oiio.ImageBuf(str(png)).get_pixels(oiio.UINT8)[..., :3])
    result = pose.process(image)
    if result.pose_landmarks is None:
        return {"person": False, "all_visible": False}
    vis = {
        f"{s}_{p}": result.pose_landmarks.landmark[landmark[f"{s}_{p}"]].visibility
        for s in ("LEFT", "RIGHT")
        for p in PARTS
    }
    return {"person": True, "all_visible": all(v > 0.5 for v in vis.values()), "min_visibility": min(vis.values())}


def contact_sheet(pngs: list[Path], out: Path, columns: int = 6) -> None:
    import OpenImageIO as oiio

    first = oiio.ImageBuf(str(pngs[0]))
    w, h = first.spec().width, first.spec().height
    rows = (len(pngs) + columns - 1) // columns
    sheet = oiio.ImageBuf(oiio.ImageSpec(columns * w, rows * h, 3, oiio.UINT8))
    for i, png in enumerate(pngs):
        oiio.ImageBufAlgo.paste(sheet, (i % columns) * w, (i // columns) * h, 0, 0, oiio.ImageBuf(str(png)))
    sheet.write(str(out))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--renders", type=int, default=30, help="random renders for the detection rate (default 30)")
    parser.add_argument("--bank", type=Path, default=REPO / "hdri_bank", help="HDRI bank (built if missing)")
    parser.add_argument("--sheet", type=Path, default=Path(tempfile.gettempdir()) / "render_scene_sheet.png")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)

    import mediapipe as mp

    from datagen.render.preview import render_preview
    from datagen.scene.hdri import build_bank
    from datagen.scene.hdri.bank import load_bank
    from datagen.scene.render_preset import PRESETS

    build_bank(args.bank)
    bank = load_bank(args.bank)
    work = Path(tempfile.mkdtemp(prefix="render-bench-"))
    render_preview(0, bank[0], work / "warmup.png", PRESETS["tiny"])  # first-use costs (kernels, imports)

    presets = {}
    for name, preset in PRESETS.items():
        runs = [render_preview(1, bank[1], work / f"{name}-{k}.png", preset, seed=k) for k in range(2)]
        presets[name] = {
            "engine": preset.engine,
            "resolution": list(preset.resolution),
            "samples": preset.samples,
            "denoise": preset.denoise,
            "render_s": statistics.median(r.render_s for r in runs),
            "scene_build_s": statistics.median(r.build_s for r in runs),
        }
    for p in presets.values():
        p["render_vs_tiny"] = p["render_s"] / presets["tiny"]["render_s"]

    rng = np.random.default_rng(args.seed)
    landmark = mp.solutions.pose.PoseLandmark
    renders, pngs = [], []
    with mp.solutions.pose.Pose(static_image_mode=True, model_complexity=1, min_detection_confidence=0.5) as pose:
        for i in range(args.renders):
            subject = int(rng.integers(0, 10_000))
            entry = bank[int(rng.integers(len(bank)))]
            png = work / f"detect-{i:02d}.png"
            r = render_preview(
                subject,
                entry,
                png,
                PRESETS["demo"],
                seed=int(rng.integers(1 << 30)),
                kind=str(rng.choice(["walk", "jog", "idle_gesture", "sidestep"])),
            )
            renders.append(
                {
                    "subject": subject,
                    "hdri": entry.id,
                    "kind": entry.kind,
                    "render_s": r.render_s,
                    "build_s": r.build_s,
                    **detect(png, pose, landmark),
                }
            )
            pngs.append(png)
    contact_sheet(pngs, args.sheet)
    out = {
        "benchmark": "render_scene",
        "presets": presets,
        "scene_build_s": statistics.median(r["build_s"] for r in renders),
        "detection": {
            "renders": len(renders),
            "person_rate": float(np.mean([r["person"] for r in renders])),
            "all_visible_rate": float(np.mean([r["all_visible"] for r in renders])),
            "missed": [r for r in renders if not r["all_visible"]],
        },
        "contact_sheet": str(args.sheet),
    }
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    print(f"scene build (numpy body + Blender scene), median: {out['scene_build_s']:.2f} s")
    for name, p in presets.items():
        print(
            f"{name:<11} {p['engine']:<14} {p['resolution'][0]}x{p['resolution'][1]} {p['samples']:>3} spp"
            f"{' +denoise' if p['denoise'] else '':<9} {p['render_s']:6.2f} s/frame ({p['render_vs_tiny']:.1f}x tiny)"
        )
    d = out["detection"]
    print(
        f"MediaPipe over {d['renders']} random renders: person found {100 * d['person_rate']:.0f}%, "
        f"shoulders+hips+knees+ankles visible {100 * d['all_visible_rate']:.0f}%; contact sheet {args.sheet}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
