"""The ``datagen`` command: the data factory's stages, one subcommand each."""

from __future__ import annotations

import argparse
import sys

from datagen import __version__
from datagen.shards import cli as shards_cli
from datagen.shards.schema import ShardError
from datagen import scene_cli, skeleton_cli
from datagen.estimate import cli as estimate_cli
from datagen.farm import cli as render_cli
from datagen.motion import cli as motions_cli
from datagen.motion.library import LibraryError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="datagen",
        description=(
            "mocap-refinery data factory: motion library -> body, camera and HDRI -> Blender "
            "renders -> MediaPipe estimate -> paired HDF5 shards."
        ),
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    scene_cli.add_parsers(sub)
    render_cli.add_parser(sub)
    estimate_cli.add_parser(sub)
    estimate_cli.add_noise_parsers(sub)
    motions_cli.add_parser(sub)
    shards_cli.add_parser(sub)
    skeleton_cli.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and the like (an OSError: caught first)
        sys.stderr.close()
        return 0
    except (ShardError, LibraryError, ValueError, OSError, RuntimeError) as exc:  # OSError: e.g. a full disk
        print(f"datagen: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
