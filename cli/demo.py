"""``focalgrid demo``: the main job on the built-in default camera.

Design the optimal pattern for a 35 mm lens on a 36 mm sensor at 1920×1080, draw
it, then render the rig in Blender (bpy, Cycles), calibrate the render and compare
the recovered focal length with the true lens (``focalgrid verify``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "design -> render -> calibrate -> compare on the built-in default camera"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of ``focalgrid demo``."""
    p.add_argument(
        "--out",
        type=Path,
        default=Path("renders/demo"),
        metavar="DIR",
        help="output folder. Default renders/demo",
    )
    p.add_argument(
        "--samples",
        type=int,
        default=16,
        help="Cycles samples for the render. Default 16",
    )
    p.add_argument(
        "--resolution",
        default="1920x1080",
        metavar="WxH",
        help="frame size. Default 1920x1080",
    )
    p.add_argument(
        "--lens",
        type=float,
        default=35.0,
        metavar="MM",
        help="lens (mm) on a 36 mm sensor. Default 35",
    )


def run(args: argparse.Namespace) -> int:
    """Design and plot, then verify by rendering; returns verify's exit status."""
    from ..calib.camera import Camera, SensorFit, blender_intrinsics
    from ..calib.pattern import DesignParams, design_pattern, plot_design
    from .common import parse_resolution
    from .design import summary_lines

    w, h = parse_resolution(args.resolution)
    lens, sensor = float(args.lens), 36.0
    # Blender's camera with this lens and sensor, AUTO sensor fit, at w x h
    intr = blender_intrinsics(lens, sensor, w, h, sensor_fit=SensorFit.AUTO)
    cam = Camera(intr.fx, w, h)
    design = design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )
    out = Path(args.out)
    print("== 1/2 design: the optimal pattern for this camera")
    print("\n".join(summary_lines(design, kappa=0.05)))
    design.save(out / "design.json")
    plot_design(design, out / "design.png")
    print(f"wrote {out / 'design.json'} and {out / 'design.png'}")
    print("== 2/2 verify: render in Blender, calibrate the render, compare")
    from . import verify

    vp = argparse.ArgumentParser(prog="focalgrid verify")
    verify.add_arguments(vp)
    vargs = vp.parse_args(
        [
            "--lens",
            str(lens),
            "--sensor-width",
            str(sensor),
            "--resolution",
            f"{w}x{h}",
            "--samples",
            str(args.samples),
            "--out",
            str(out),
        ]
    )
    return verify.run(vargs)
