"""``python -m datagen.scene.hdri``: build (or complete) the HDRI bank and write its contact sheet."""

from __future__ import annotations

import argparse
from pathlib import Path

from datagen.scene.hdri.bank import DEFAULT_BANK_DIR, build_bank, load_bank
from datagen.scene.hdri.bank_contact_sheet import write_contact_sheet
from datagen.scene.hdri.photographic import PhotographicMapsNotFound


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m datagen.scene.hdri", description=__doc__)
    parser.add_argument("--folder", type=Path, default=DEFAULT_BANK_DIR, help="bank folder (default: %(default)s)")
    parser.add_argument("--count", type=int, default=30, help="environments in all (default %(default)s)")
    parser.add_argument(
        "--photographic",
        type=int,
        default=None,
        help="how many of them are Blender's photographic maps, 0-8 (default: 8 of 30, in proportion; "
        "0 builds a procedural-only bank where bpy is not installed)",
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--width", type=int, default=512, help="map width in pixels (height = width / 2)")
    parser.add_argument("--sheet", type=Path, default=None, help="also write a contact-sheet PNG here")
    args = parser.parse_args(argv)
    try:
        build_bank(args.folder, count=args.count, seed=args.seed, width=args.width, photographic=args.photographic)
    except (PhotographicMapsNotFound, ValueError) as exc:
        parser.exit(2, f"{parser.prog}: {exc}\n")
    entries = load_bank(args.folder)
    counts = {s: sum(e.source == s for e in entries) for s in ("procedural", "photographic", "user")}
    print(f"{args.folder}: " + " + ".join(f"{n} {s}" for s, n in counts.items()) + " environments")
    for e in entries:
        print(
            f"  {e.id:16s} {e.kind:14s} {e.source:12s} {e.width}x{e.height}  mean luminance {e.mean_luminance:.4g}"
            f"  exposure {e.suggested_exposure_ev:+.2f} EV"
        )
    if args.sheet is not None:
        sheet = write_contact_sheet(args.folder, args.sheet)
        print(f"contact sheet {sheet.path} ({sheet.width}x{sheet.height}{'' if sheet.labelled else ', no labels'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
