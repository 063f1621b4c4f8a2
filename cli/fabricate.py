"""``focalgrid fabricate``: the files to build the pattern plate and its light box."""

from __future__ import annotations

import argparse

from ..cad.options import ALL_FORMATS, Page
from .common import Progress, add_process_arguments, limits_from_args

HELP = "write the plate (STEP/STL/3MF), printable pattern (SVG/PDF) and light box"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    parser.add_argument("--design", required=True, help="design JSON file")
    parser.add_argument("--out", required=True, help="output directory")
    parser.add_argument(
        "--formats",
        default=",".join(f.value for f in ALL_FORMATS),
        help="comma-separated subset of step,stl,3mf,svg,dxf,pdf (default: all)",
    )
    parser.add_argument(
        "--material-mm",
        type=float,
        default=3.0,
        help="laser-cut sheet thickness in mm (default 3)",
    )
    parser.add_argument(
        "--kerf-mm",
        type=float,
        default=0.15,
        help="laser kerf in mm; outlines move by half of it, and with --process "
        "laser it is the smallest stroke (default 0.15)",
    )
    parser.add_argument(
        "--sheet", default="600x400", help="laser sheet WIDTHxHEIGHT in mm"
    )
    parser.add_argument(
        "--page",
        default=Page.A4.value,
        choices=[p.value for p in Page],
        help="paper for the tiled PDF (default a4)",
    )
    parser.add_argument(
        "--bed",
        nargs="?",
        const="220x220",
        metavar="WxH",
        help="split the printed light box into parts that fit this print bed "
        "(mm, default 220x220; implied by --process fdm), with dovetails",
    )
    parser.add_argument(
        "--svg-tiles",
        action="store_true",
        help="also tile the 1:1 SVG onto --page pages (implied by --process print)",
    )
    parser.add_argument(
        "--assembly",
        action="store_true",
        help="write assembly.pdf: parts, order of assembly, camera position "
        "(implied by --process)",
    )
    add_process_arguments(parser, kerf=False)
    parser.add_argument(
        "--overwrite", action="store_true", help="replace existing files"
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing")


def run(args: argparse.Namespace) -> int:
    """Load the design, fabricate, list the files."""
    from ..cad import FabricationOptions, fabricate
    from ..cad.options import parse_formats, parse_sheet
    from ..calib.pattern import Design

    formats = parse_formats(args.formats)
    sheet = parse_sheet(args.sheet)
    limits = limits_from_args(args)
    bed = args.bed
    if bed is None and limits is not None and limits.process.value == "fdm":
        bed = "220x220"
    design = Design.load(args.design)

    shown = Progress(args)  # (a terminal or --progress; never --quiet)

    def progress(fraction: float, message: str) -> None:
        shown.line(f"[{fraction * 100:3.0f}%] {message}")

    options = FabricationOptions(
        formats=formats,
        material_mm=args.material_mm,
        kerf_mm=args.kerf_mm,
        sheet_mm=sheet,
        page=args.page,
        limits=limits,
        adapt=args.adapt,
        bed_mm=bed,
        svg_tiles=args.svg_tiles
        or (limits is not None and limits.process.value == "print"),
        assembly=args.assembly or limits is not None,
        overwrite=args.overwrite,
    )
    files = fabricate(design, args.out, options, progress=progress)
    if not args.quiet:
        for f in files:
            print(f)
    return 0
