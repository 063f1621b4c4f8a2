"""``focalgrid lens PHOTO...``: calibrate a lens's distortion and principal point from
several photos of a checkerboard and write a camera file that carries their
covariance (for ``focalgrid calibrate --camera-file``)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = (
    "calibrate lens distortion from several checkerboard photos (OpenCV) and write "
    "a camera file with its covariance, for calibrate --camera-file"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    parser.add_argument("photos", nargs="+", help="photos of one checkerboard")
    parser.add_argument(
        "--board",
        default="9x6",
        metavar="COLSxROWS",
        help="the checkerboard's inner corners (default 9x6)",
    )
    parser.add_argument(
        "-o",
        "--out",
        type=Path,
        default=None,
        metavar="CAMERA.json",
        help="write the camera file here (JSON: camera_matrix, dist_coeffs and the "
        "jackknife covariance of f, cx, cy, k1, k2, p1, p2, k3)",
    )
    parser.add_argument(
        "--json", action="store_true", help="print the camera file's JSON object"
    )
    parser.add_argument(
        "--fix-k3",
        action="store_true",
        help="hold the sixth-order radial coefficient k3 at 0 (OpenCV's "
        "CALIB_FIX_K3): the four-coefficient radtan model, which --export kalibr "
        "needs; k3 then has no variance in the camera file",
    )
    parser.add_argument(
        "--channel",
        choices=["r", "g", "b", "luma"],
        default=None,
        help="the plane of colour photos to calibrate (default: green; the others "
        "give f per channel and the lateral chromatic aberration); grey photos "
        "are calibrated as grey",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    from .exporting import add_export_argument

    add_export_argument(parser)


def _progress(args: argparse.Namespace):
    """The photos' progress bar on stderr (:class:`.common.Progress`)."""
    from .common import Progress

    bar = Progress(args)
    if not bar.on:
        return None

    def progress(done: int, total: int, what: str) -> None:
        bar.bar(f"[{done}/{total}] {what:<40}")
        if done >= total:
            bar.end()

    return progress


def run(args: argparse.Namespace) -> int:
    """Calibrate, print the summary and write the camera file."""
    from ..calib.checkerboard import calibrate_lens
    from ..calib.core import InputError, json_default
    from .common import commit_outputs

    if args.out is not None and not Path(args.out).parent.is_dir():
        raise InputError(f"the folder of {args.out} does not exist")
    exports = _check_exports(args)
    if not args.fix_k3 and any(e.format == "kalibr" for e in exports):
        raise InputError(
            "--export kalibr: Kalibr's radtan model has no k3, which focalgrid lens "
            "estimates; add --fix-k3 (k3 = 0) or export opencv, ros, colmap or json"
        )
    cal = calibrate_lens(
        args.photos,
        args.board,
        fix_k3=args.fix_k3,
        progress=_progress(args),
        channel=getattr(args, "channel", None) or "auto",
    )
    out = cal.to_dict()
    outputs, exported = _export_outputs(exports, cal)
    if args.out is not None:
        text = json.dumps(out, indent=1, default=json_default) + "\n"
        outputs.append((args.out, text))
    if args.json:
        print(json.dumps(out))
        commit_outputs(outputs)  # the camera file and the exports as one step
        return 0
    p, sj, sf = cal.parameters, cal.std(), cal.std("formal")
    n = len(cal.views)
    print(
        f"lens calibration from {n} views ({cal.board[0]}x{cal.board[1]} corners), "
        f"RMS reprojection error {cal.rms_px:.3f} px"
    )
    print(f"{'':<6}{'value':>12} {'std jackknife':>14} {'std formal':>11}")
    units = ("px", "px", "px", "", "", "", "", "")
    from ..calib.camera import PARAMETERS

    for name, v, a, b, u in zip(PARAMETERS, p, sj, sf, units, strict=True):
        fmt = ".3f" if u else ".5f"
        if name in cal.fixed:
            print(f"{name:<6}{v:>12{fmt}} {'fixed':>14} {'fixed':>11}")
            continue
        print(f"{name:<6}{v:>12{fmt}} {a:>14{fmt}} {b:>11{fmt}} {u}")
    med = float(sorted(cal.per_view_rms_px)[n // 2])
    worst = [
        f"{v} {r:.2f} px"
        for v, r in zip(cal.views, cal.per_view_rms_px, strict=True)
        if r > 3 * med
    ]
    print(
        f"per-view RMS   median {med:.3f} px"
        + (f"; above 3x the median: {', '.join(worst)}" if worst else "")
    )
    for v, why in cal.skipped:
        print(f"skipped        {v}: {why}")
    if cal.colour is not None:
        by, sd = (
            cal.colour["focal_length_px_by_channel"],
            cal.colour["std_px_by_channel"],
        )
        print(
            f"channel        {cal.colour['channel']} (f above); f by channel "
            + ", ".join(f"{c} {by[c]:.3f} ({sd[c]:.3f})" for c in ("r", "g", "b"))
            + " px"
        )
        ca = cal.colour["lateral_ca"]
        print(
            "lateral CA     vs green: "
            + ", ".join(
                f"{c} {ca[c]['percent']:+.4f} % ± {100 * ca[c]['std']:.4f}"
                for c in ("r", "b")
            )
        )
    commit_outputs(outputs)  # the camera file and the exports as one step
    if args.out is not None:
        print(
            f"wrote {args.out} (use: focalgrid calibrate PHOTO --camera-file "
            f"{args.out}; the jackknife covariance, {n - 1} degrees of freedom, is "
            "propagated into the interval)"
        )
    for line in exported:
        print(line)
    return 0


def _check_exports(args: argparse.Namespace) -> list:
    """``--export`` checked before the calibration (see :mod:`.exporting`)."""
    from .exporting import check_exports

    return check_exports(args)


def _export_outputs(exports: list, cal) -> tuple[list, list[str]]:
    """The lens calibration's camera in every ``--export`` format (not yet
    written) and the report's lines."""
    if not exports:
        return [], []
    from ..calib.camera import CameraModel
    from .exporting import export_outputs

    return export_outputs(CameraModel.from_lens(cal), exports)
