"""``datagen assets`` (the HDRI bank and the rig template) and ``datagen preview`` (one still)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def add_parsers(subparsers: argparse._SubParsersAction) -> None:
    assets = subparsers.add_parser(
        "assets",
        help="build the HDRI bank and the Blender rig template (what `make assets` runs)",
        description=(
            "Write OUT/hdri_bank (30 equirectangular EXR environments: 22 procedural and Blender's 8 "
            "photographic CC0 maps; manifest.json, "
            "contact_sheet.png) and OUT/blender_assets (subject_template.blend, Anny's default body "
            "rigged and textured, and its USD export). Building the template runs Anny once, which "
            "compiles its Warp kernels into ~/.cache/warp the first time on a machine (about two "
            "minutes on two cores). Environments already built are kept. Default OUT: the repository root."
        ),
    )
    assets.add_argument("--out", type=Path, default=REPO_ROOT, metavar="DIR")
    assets.add_argument("--hdri-count", type=int, default=30, help="environments in the bank (default 30)")
    assets.add_argument("--hdri-width", type=int, default=512, help="equirectangular width in pixels (default 512)")
    assets.add_argument(
        "--hdri-photographic",
        type=int,
        default=None,
        metavar="N",
        help="how many of the environments are Blender's photographic maps, 0-8 (default: 8 of 30, "
        "in proportion to --hdri-count)",
    )
    assets.add_argument("--seed", type=int, default=0, help="bank seed (default 0)")
    assets.add_argument("--json", action="store_true", help="print what was built as JSON")
    assets.set_defaults(func=run_assets)

    preview = subparsers.add_parser(
        "preview",
        help="render one still of a subject in a pose under an HDRI (or a sheet of several)",
        description=(
            "Render a subject (body and clothes from its id) mid-walk under one bank environment. "
            "Several subjects (--subject 0-11 or 0,4,7) make a sheet: one still per subject, the "
            "environments (--hdri 3,photo:city or all) taken in turn, tiled --columns wide."
        ),
    )
    preview.add_argument("--subject", required=True, metavar="IDS", help="body subject id(s): 42, 0-11 or 0,4,7")
    preview.add_argument("--hdri", required=True, metavar="IDS", help="environment id(s), e.g. hdri:07, 7, a,b or all")
    preview.add_argument("--columns", type=int, default=6, help="stills per row of a sheet (default 6)")
    preview.add_argument("--out", type=Path, required=True, metavar="PNG")
    preview.add_argument(
        "--preset", default="demo", help="render preset: tiny, demo, corpus, production, preview (default demo)"
    )
    preview.add_argument("--kind", default="walk", help="procedural motion kind to take the pose from (default walk)")
    preview.add_argument("--seed", type=int, default=0, help="camera, floor and lighting seed (default 0)")
    preview.add_argument("--bank", type=Path, default=REPO_ROOT / "hdri_bank", metavar="DIR", help="HDRI bank folder")
    preview.set_defaults(func=run_preview)


def run_assets(args: argparse.Namespace) -> int:
    import subprocess
    import sys

    from datagen.scene.hdri import build_bank, write_contact_sheet

    bank_dir = args.out / "hdri_bank"
    manifest = build_bank(
        bank_dir, count=args.hdri_count, seed=args.seed, width=args.hdri_width, photographic=args.hdri_photographic
    )
    sheet = write_contact_sheet(bank_dir, bank_dir / "contact_sheet.png")
    # Blender in its own process: a clean scene, and bpy never loaded into this one.
    proc = subprocess.run(
        [sys.executable, "-m", "datagen.render.assets", str(args.out / "blender_assets")],
        capture_output=True,
        text=True,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"building the rig assets failed:\n{proc.stderr[-3000:]}")
    rig = json.loads(proc.stdout.strip().splitlines()[-1])
    summary = {
        "hdri_bank": str(bank_dir),
        "environments": len(manifest["environments"]),
        "contact_sheet": str(sheet.path),
        **{f"rig_{k}": v for k, v in rig.items()},
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"HDRI bank: {summary['environments']} environments in {bank_dir} (contact sheet {sheet.path})")
        print(f"rig: {rig['blend']} and {rig['usd']} ({rig['vertices']} vertices, {rig['seconds']} s)")
    return 0


def run_preview(args: argparse.Namespace) -> int:
    from datagen.render.preview import render_preview, render_preview_sheet
    from datagen.scene.hdri.bank import load_bank
    from datagen.scene.render_preset import get_preset

    bank = load_bank(args.bank)
    if not bank:
        raise ValueError(f"{args.bank}: no environments; build the bank with `datagen assets` (make assets)")
    subjects = _subject_ids(args.subject)
    if args.columns < 1:
        raise ValueError(f"--columns {args.columns}: allowed 1 or more")
    entries = bank if args.hdri == "all" else [_bank_entry(bank, wanted, args.bank) for wanted in args.hdri.split(",")]
    if len(subjects) > 1:
        sheet = render_preview_sheet(
            subjects, entries, args.out, get_preset(args.preset), seed=args.seed, kind=args.kind, columns=args.columns
        )
        print(f"wrote {sheet}: subjects {args.subject} under {', '.join(e.id for e in entries)}")
        return 0
    entry = entries[0]
    result = render_preview(subjects[0], entry, args.out, get_preset(args.preset), seed=args.seed, kind=args.kind)
    print(
        f"wrote {result.path}: subject {args.subject}, {entry.id} ({entry.kind}); "
        f"scene {result.build_s:.1f} s, render {result.render_s:.1f} s"
    )
    return 0


def _subject_ids(text: str) -> list[int]:
    """``"42"``, ``"0-11"`` or ``"0,4,7"`` -> subject ids."""
    try:
        ids = []
        for part in text.split(","):
            lo, _, hi = part.partition("-")
            ids += list(range(int(lo), int(hi) + 1)) if hi else [int(lo)]
    except ValueError:
        raise ValueError(f"--subject {text!r}: allowed an id (42), a range (0-11) or a list (0,4,7)") from None
    if not ids or min(ids) < 0:
        raise ValueError(f"--subject {text!r}: allowed ids >= 0, ranges low-high with low <= high")
    return ids


def _bank_entry(bank: list, wanted: str, folder: Path):
    """The bank entry named ``wanted`` (``hdri:07``, ``7`` or ``photo:city``)."""
    key = f"hdri:{int(wanted):02d}" if wanted.isdigit() else wanted
    entry = next((e for e in bank if e.id == key), None)
    if entry is None:
        raise ValueError(f"no environment {wanted!r} in {folder}; ids: {', '.join(e.id for e in bank)}")
    return entry
