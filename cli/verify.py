"""``focalgrid verify``: render the optimal rig in Blender and check the calibration.

Runs :func:`addon.verify.run_verification` in this process (whose Python has the
``bpy`` module), or in a Blender binary given by ``--blender`` (``PATH -b -P
cli/blender_entry.py -- verify ...``), or, with ``--use-installed``, with the
installed extension's copy of the package (``bl_ext.<repo>.focalgrid``). Exit
status: 0 truth inside the interval, 1 outside, 2 error.
"""

from __future__ import annotations

import argparse
import json

from .common import (
    forward_argv,
    is_installed_copy,
    parse_resolution,
    positive_int,
    run_in_blender,
    run_installed,
)

HELP = "render the optimal rig in Blender, calibrate the render, compare with the truth"

#: ``--engine`` spellings and the add-on's engine names they stand for (the same
#: table as ``addon.render.ENGINE_ALIASES``, which the parser may not import: it
#: would load bpy). The add-on turns the name into the running Blender's id.
ENGINE_NAMES = {
    "CYCLES": "CYCLES",
    "EEVEE": "BLENDER_EEVEE",
    "BLENDER_EEVEE": "BLENDER_EEVEE",
    "BLENDER_EEVEE_NEXT": "BLENDER_EEVEE",
    "WORKBENCH": "BLENDER_WORKBENCH",
    "BLENDER_WORKBENCH": "BLENDER_WORKBENCH",
}


def engine_name(value: str) -> str:
    """``--engine``'s type: any spelling in :data:`ENGINE_NAMES`, any case."""
    name = ENGINE_NAMES.get(value.strip().upper())
    if name is None:
        raise argparse.ArgumentTypeError(
            f"{value!r} is not an engine: choose CYCLES, EEVEE or WORKBENCH (or the "
            "ids BLENDER_EEVEE, BLENDER_EEVEE_NEXT, BLENDER_WORKBENCH)"
        )
    return name


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The verification options."""
    a = parser.add_argument
    a("--lens", type=float, default=35.0, help="camera lens in mm (default 35)")
    a(
        "--sensor-width",
        type=float,
        default=36.0,
        help="sensor width in mm (default 36)",
    )
    a("--resolution", default="1920x1080", help="render size WxH (default 1920x1080)")
    a("--percentage", type=int, default=100, help="resolution percentage (default 100)")
    a("--shift-x", type=float, default=0.0, help="lens shift x (default 0)")
    a("--shift-y", type=float, default=0.0, help="lens shift y (default 0)")
    a("--samples", type=positive_int, default=32, help="Cycles samples (default 32)")
    a("--lines", type=int, default=None, help="lines per family (default: automatic)")
    a("--stroke-width", type=float, default=4.0, help="stroke width in px (default 4)")
    a("--alpha", type=float, default=None, help="angle between families, deg (α*)")
    a("--beta", type=float, default=None, help="plate inclination, deg (optimal)")
    a("--confidence", type=float, default=0.95, help="interval confidence (0.95)")
    a("--out", default="renders/verify", help="output folder (default renders/verify)")
    a(
        "--engine",
        default="CYCLES",
        type=engine_name,
        metavar="{CYCLES,EEVEE,WORKBENCH}",
        help="render engine (default CYCLES); EEVEE is looked up per Blender "
        "version (BLENDER_EEVEE_NEXT in 4.2-4.5); the ids BLENDER_EEVEE, "
        "BLENDER_EEVEE_NEXT and BLENDER_WORKBENCH are accepted too",
    )
    a("--seed", type=int, default=0, help="Cycles sampling seed (default 0)")
    a("--no-light-box", action="store_true", help="leave the light box out")
    add_optics_arguments(parser)
    a("--json", action="store_true", help="print the result JSON instead of text")
    a(
        "--use-installed",
        action="store_true",
        help="use the installed extension (bl_ext.*.focalgrid), not this checkout",
    )
    a(
        "--blender",
        default=None,
        metavar="PATH",
        help="run in this Blender binary (blender -b -P ...) instead of this Python",
    )


def add_optics_arguments(parser: argparse.ArgumentParser) -> None:
    """What the render is put through: the lens's depth of field and distortion,
    and a colour camera's pipeline."""
    a = parser.add_argument
    a(
        "--f-number",
        type=float,
        default=None,
        metavar="N",
        help="render with the depth of field of a lens at this f-number (default: "
        "pinhole-sharp)",
    )
    a(
        "--focus-mm",
        type=float,
        default=None,
        metavar="MM",
        help="focus distance with --f-number (default: balances the blur at the "
        "pattern's near and far edges)",
    )
    a(
        "--k1",
        type=float,
        default=None,
        metavar="K1",
        help="render through a radial lens with OpenCV's k1 (normalised by the "
        "camera's f; a wide supersampled pinhole render remapped through the "
        "model) and estimate k1, k2 with f (default: a pinhole)",
    )
    a(
        "--k2",
        type=float,
        default=0.0,
        metavar="K2",
        help="the lens's k2, with --k1 (default 0)",
    )
    a(
        "--lens-supersample",
        type=int,
        default=2,
        choices=[1, 2, 3, 4],
        metavar="S",
        help="wide-render pixels per output pixel side with --k1 (1-4, default 2)",
    )
    a(
        "--camera-pipeline",
        nargs="?",
        const="default",
        default=None,
        metavar="SPEC",
        help="put the render through a colour camera's pipeline before calibrating "
        "it (lateral CA, vignetting, a Bayer mosaic and OpenCV's demosaic, noise, "
        "sharpening, JPEG; docs/colour.md): a preset (default, phone, ideal) and "
        "key=value overrides, e.g. 'phone,demosaic=vng,jpeg_quality=85' (without "
        "SPEC: default); the truth is green's f",
    )
    a(
        "--camera-seed",
        type=int,
        default=0,
        metavar="N",
        help="the camera pipeline's random seed (default 0)",
    )


#: (option, dest, kind) for forwarding parsed options (to a Blender binary or the
#: installed copy).
_FORWARD = [
    ("--lens", "lens", "value"),
    ("--sensor-width", "sensor_width", "value"),
    ("--resolution", "resolution", "value"),
    ("--percentage", "percentage", "value"),
    ("--shift-x", "shift_x", "value"),
    ("--shift-y", "shift_y", "value"),
    ("--samples", "samples", "value"),
    ("--lines", "lines", "value"),
    ("--stroke-width", "stroke_width", "value"),
    ("--alpha", "alpha", "value"),
    ("--beta", "beta", "value"),
    ("--confidence", "confidence", "value"),
    ("--out", "out", "value"),
    ("--engine", "engine", "value"),
    ("--seed", "seed", "value"),
    ("--no-light-box", "no_light_box", "flag"),
    ("--f-number", "f_number", "value"),
    ("--focus-mm", "focus_mm", "value"),
    ("--k1", "k1", "value"),
    ("--k2", "k2", "value"),
    ("--lens-supersample", "lens_supersample", "value"),
    ("--camera-pipeline", "camera_pipeline", "value"),
    ("--camera-seed", "camera_seed", "value"),
    ("--json", "json", "flag"),
    ("--use-installed", "use_installed", "flag"),
]


def script_argv(args: argparse.Namespace) -> list[str]:
    """The options that reproduce ``args`` (without ``--blender``)."""
    return forward_argv(args, _FORWARD)


def command(args: argparse.Namespace) -> list[str]:
    """The ``--blender`` command line for ``args``."""
    from .common import blender_command

    parse_resolution(args.resolution)  # fail early, with the CLI's message
    return blender_command(args.blender, ["verify", *script_argv(args)])


def params_from_args(args: argparse.Namespace):
    """:class:`addon.verify.VerifyParams` from the parsed options."""
    from pathlib import Path

    from ..addon.verify import VerifyParams

    return VerifyParams(
        lens_mm=args.lens,
        sensor_width_mm=args.sensor_width,
        resolution=parse_resolution(args.resolution),
        percentage=args.percentage,
        shift_x=args.shift_x,
        shift_y=args.shift_y,
        samples=args.samples,
        lines_per_family=args.lines,
        stroke_width_px=args.stroke_width,
        alpha_deg=args.alpha,
        beta_deg=getattr(args, "beta", None),
        out_dir=Path(args.out),
        engine=args.engine,
        seed=args.seed,
        confidence=args.confidence,
        light_box=not args.no_light_box,
        f_number=args.f_number,
        focus_mm=args.focus_mm,
        k1=args.k1,
        k2=args.k2,
        lens_supersample=args.lens_supersample,
        camera_pipeline=getattr(args, "camera_pipeline", None),
        camera_seed=getattr(args, "camera_seed", 0),
    )


def format_result(result: dict) -> str:
    """A readable comparison of the truth and the calibration."""
    w, h = result["resolution_px"]
    cx, cy = result["principal_point_px"]
    lines = [
        f"camera      lens {result['lens_mm']:g} mm,"
        f" sensor {result['sensor_width_mm']:g} mm, {w}x{h} px,"
        f" principal point ({cx:.2f}, {cy:.2f})",
        f"pattern     α = {result['alpha_deg']:.4f}°, β = {result['beta_deg']:.4f}°,"
        f" {result['lines_per_family']} lines per family",
        f"render      {result['engine']}, {result['samples']} samples,"
        f" {result['render_seconds']:.1f} s -> {result['render']}",
        f"true f      {result['true_focal_length_px']:.3f} px",
    ]
    if "optics" in result:
        o = result["optics"]
        lines.insert(
            -1,
            f"optics      f/{o['f_number']:g} focused at {o['focus_distance_mm']:.1f} "
            f"mm: predicted blur {o['blur_px_near']:.1f} px near, "
            f"{o['blur_px_far']:.1f} px far, diffraction {o['diffraction_px']:.1f} px",
        )
    if "lens_distortion" in result:
        lines.insert(-1, _lens_line(result["lens_distortion"]))
    if "camera_pipeline" in result:
        cam = result["camera_pipeline"]
        lines.insert(
            -1, f"camera      {cam['label']} (seed {cam['seed']}) -> {result['render']}"
        )
    if "focal_length_px" in result:
        lo, hi = result["ci_px"]
        conf = 100 * result["confidence"]
        lines += [
            f"recovered f {result['focal_length_px']:.3f} px"
            f"  (σ = {result['std_px']:.3f} px, error {result['error_px']:+.3f} px)",
            f"{conf:g} % CI    [{lo:.3f}, {hi:.3f}] px",
            f"lens        {result['lens_mm_recovered']:.4f} mm recovered,"
            f" {result['lens_mm']:g} mm true",
            *(
                [f"colour      {result['camera_pipeline']['measured']}"]
                if (result.get("camera_pipeline") or {}).get("measured")
                else []
            ),
            "verdict     "
            + (
                "PASS: truth inside the interval"
                if result["inside"]
                else "FAIL: truth outside the interval"
            ),
        ]
    return "\n".join(lines)


def _lens_line(d: dict) -> str:
    """The lens's truth and, once calibrated, its estimate."""
    text = (
        f"lens model  k1 = {d['k1']:+.4f}, k2 = {d['k2']:+.4f} (normalised by the "
        f"true f), rendered {d['source']['resolution'][0]}x"
        f"{d['source']['resolution'][1]} and remapped ({d['supersample']}x)"
    )
    if d.get("k1_estimated") is not None:
        text += (
            f"; estimated k1 = {d['k1_estimated']:+.4f} ± {d['k1_std']:.4f}, "
            f"k2 = {d['k2_estimated']:+.4f} ± {d['k2_std']:.4f}"
        )
    return text


def run(args: argparse.Namespace) -> int:
    """Render, calibrate and compare; print the result (text or ``--json``)."""
    parse_resolution(args.resolution)  # fail early, with the CLI's message
    if args.blender:
        return run_in_blender(args.blender, ["verify", *script_argv(args)])
    if args.use_installed and not is_installed_copy():
        return run_installed(["verify", *script_argv(args)], "verify")
    if not 1 <= args.percentage <= 100:  # (before the scene and --out are touched)
        from ..calib.core import InputError

        raise InputError(f"percentage must be in 1..100, got {args.percentage}")
    from ..addon.verify import run_verification

    params = params_from_args(args)

    from .common import Progress

    shown = Progress(args)  # (a terminal or --progress)

    def report(fraction: float, message: str) -> None:
        if not args.json:
            shown.line(f"[{100 * fraction:3.0f} %] {message}")

    result = run_verification(params, progress=report)
    if args.json:
        from ..calib.core import json_default

        print(json.dumps(result, indent=2, default=json_default))
    else:
        print(format_result(result))
    return 0 if result["inside"] else 1
