"""Single-view focal length on OpenCV's real sample photos, with and without lens
distortion: the table of issue 7, through the product path.

Usage::

    .venv/bin/python scripts/real_photos.py [--data ../shared/data/opencv-left]
        [--out benchmarks/real_photos]

Writes ``<out>.md`` (the full table), ``<out>.json``, the table in
docs/real-photos.md, and ``<out>_readme.md``: focalgrid against OpenCV view by
view and the twelve-view table, for the README (which this script does not
rewrite). Every cell is one
call of :func:`focalgrid.calib.pipeline.calibrate`, the same as ``focalgrid
calibrate PHOTO --target checkerboard --angle 90 --principal-point 342.05,235.98
--board 9x6 [--distortion=... | --camera-file FILE | --estimate-distortion |
--no-estimate-distortion]`` (``--min-tilt 0`` so that the numbers of refused views
can be shown; the CLI's default refusal below 20 degrees of tilt is applied
afterwards, as the CLI does).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import benchlib

from focalgrid.calib import DetectionOptions, FocalOptions, LensOptions
from focalgrid.calib.camera import Distortion, DistortionModel
from focalgrid.calib.core import NotObservableError, PatternNotFoundError

#: The README's reference calibration (12 views, OpenCV calibrateCamera).
REFERENCE_F = 536.45
REFERENCE_PP = (342.05, 235.98)
REFERENCE_DIST = (-0.2659, -0.0414, 0.0020, -0.0003, 0.2419)
#: Board tilt per view from the README (degrees).
README_TILT = {
    "left01": 18.6,
    "left02": 40.8,
    "left03": 19.0,
    "left04": 15.1,
    "left05": 27.5,
    "left06": 25.9,
    "left07": 19.2,
    "left08": 24.4,
    "left09": 26.9,
    "left11": 34.5,
    "left12": 21.8,
    "left13": 29.2,
}
PATTERN = (9, 6)
#: Views recovered closer than this to fronto-parallel are refused (the CLI's
#: default --min-tilt when a distortion is removed).
MIN_TILT_DEG = 20.0


@dataclass
class ViewResult:
    """One view, one distortion mode."""

    name: str
    mode: str
    f: float = math.nan
    std: float = math.nan
    half: float = math.nan  # the 95 % half-interval (t sigma)
    std_lines: float = math.nan
    std_distortion: float = 0.0
    sigma_px: float = math.nan
    tilt_deg: float = math.nan
    refused: str | None = None
    distortion: dict | None = None
    seconds: float = 0.0
    extra: dict = field(default_factory=dict)

    @property
    def lo(self) -> float:
        return self.f - self.half

    @property
    def hi(self) -> float:
        return self.f + self.half

    def error_pct(self, truth: float = REFERENCE_F) -> float:
        return 100.0 * (self.f - truth) / truth

    def covers(self, truth: float = REFERENCE_F) -> bool:
        return bool(self.lo <= truth <= self.hi)


def calibrate_view(
    path: Path,
    *,
    name: str = "",
    mode: str = "",
    min_tilt_deg: float = MIN_TILT_DEG,
    board: tuple[int, int] | None = PATTERN,
    principal_point: tuple[float, float] = REFERENCE_PP,
    lens: LensOptions | None = None,
) -> ViewResult:
    """One photo through :func:`focalgrid.calib.pipeline.calibrate` (board 9x6,
    rows at 90 degrees to columns, the reference principal point).

    Args:
        path (Path): the photo.
        name (str): view name for the table.
        mode (str): column name.
        min_tilt_deg (float): views with a smaller recovered tilt are marked
            refused (the numbers are kept for the table). Defaults to the CLI's.
        board (tuple[int, int] | None): the board's inner corners (None: the
            board-size-free edge method). Defaults to :data:`PATTERN`.
        principal_point (tuple[float, float]): Defaults to the reference.
        lens (LensOptions | None): the distortion (given or estimated) and a
            camera file's covariance. Defaults to none (a pinhole).
    """
    from focalgrid.calib import CalibrationOptions, calibrate

    res = ViewResult(name=name, mode=mode)
    t0 = time.perf_counter()
    try:
        cal = calibrate(
            path,
            CalibrationOptions(
                angle_deg=90.0,
                principal_point=principal_point,
                detection=DetectionOptions(target="checkerboard", board=board),
                lens=lens or LensOptions(),
                focal=FocalOptions(min_tilt_deg=0.0),
            ),
        )
    except (NotObservableError, PatternNotFoundError) as exc:
        res.refused = str(exc)
        res.seconds = time.perf_counter() - t0
        return res
    res.seconds = time.perf_counter() - t0
    res.f = cal.focal_length_px
    res.std = cal.std_px
    res.half = (cal.ci95_px[1] - cal.ci95_px[0]) / 2
    res.std_lines = cal.std_lines_px
    res.std_distortion = cal.std_distortion_px
    res.extra["std_camera_px"] = cal.std_camera_px
    res.sigma_px = cal.epsilon_px / math.sqrt(2.0)
    res.tilt_deg = cal.tilt_deg
    res.extra["n_lines"] = list(cal.n_lines)
    fit = getattr(cal, "board_fit", None)
    if fit is not None:
        res.extra["std_formal_px"] = fit.std_formal_px
        res.extra["std_jackknife_px"] = fit.std_jackknife_px
        res.extra["sigma_which"] = fit.which
        res.sigma_px = fit.sigma_px
    if hasattr(cal.distortion, "to_dict"):
        res.distortion = cal.distortion.to_dict(cal.focal_length_px)
    if res.tilt_deg < min_tilt_deg:
        res.refused = (
            f"weakly observable: the pattern is {res.tilt_deg:.1f}° from "
            f"fronto-parallel (< {min_tilt_deg:g}°)"
        )
    return res


#: The table's columns: how the distortion is handled.
MODES = {
    "no distortion": {},
    "reference, camera file": {
        "lens": LensOptions(Distortion(*REFERENCE_DIST, reference_focal_px=REFERENCE_F))
    },
    "reference, tentative f": {"lens": LensOptions(Distortion(*REFERENCE_DIST))},
    "estimated k1": {"lens": LensOptions(estimate=DistortionModel.K1)},
    "estimated k1, k2": {"lens": LensOptions(estimate=DistortionModel.K1K2)},
    "estimated (division model)": {
        "lens": LensOptions(estimate=DistortionModel.DIVISION)
    },
    # the board-size-free edge method (no --board), for comparison
    "edges (no --board), reference": {
        "board": None,
        "lens": LensOptions(
            Distortion(*REFERENCE_DIST, reference_focal_px=REFERENCE_F)
        ),
    },
    "edges (no --board), estimated k1": {
        "board": None,
        "lens": LensOptions(estimate=DistortionModel.K1),
    },
}


#: Columns whose camera file is made by the product's lens calibration
#: (``focalgrid lens``) from the sample photos themselves, its jackknife
#: covariance propagated: from all twelve views, and from the other eleven.
LENS_ALL = "camera file with its covariance (focalgrid lens, 12 views)"
LENS_LOO = "camera file with its covariance, leave-one-out (the other 11 views)"


def camera_file_kwargs(lens) -> dict:
    """``calibrate()`` arguments from a
    :class:`~focalgrid.calib.checkerboard.LensCalibration`, as ``--camera-file``
    reads them from its JSON."""
    from focalgrid.calib.camera import CameraUncertainty

    K = lens.camera_matrix
    n = len(lens.views)
    return {
        "lens": LensOptions(
            Distortion.from_coefficients(
                lens.dist_coeffs, reference_focal_px=float(K[0, 0])
            ),
            camera_uncertainty=CameraUncertainty(
                lens.covariance, float(n - 1), f"jackknife over {n} views"
            ),
        ),
        "principal_point": (float(K[0, 2]), float(K[1, 2])),
    }


def lens_modes(data: Path) -> dict:
    """:data:`LENS_ALL` and :data:`LENS_LOO`: per view, the ``calibrate()``
    arguments (the lens calibrations run once here)."""
    from focalgrid.calib.checkerboard import calibrate_lens

    paths = sorted(data.glob("left*.jpg"))
    every = camera_file_kwargs(calibrate_lens(paths, PATTERN))
    loo = {
        p.stem: camera_file_kwargs(
            calibrate_lens([q for q in paths if q != p], PATTERN)
        )
        for p in paths
    }
    return {
        LENS_ALL: {p.stem: every for p in paths},
        LENS_LOO: loo,
    }


#: The comparison column: OpenCV on the same single view, same assumptions.
OPENCV_MODE = "OpenCV single view, reference distortion"
#: The same with the corners undistorted at the reference f first (the distortion
#: normalised by its own f, as the "reference, camera file" column).
OPENCV_AT_F = "OpenCV single view, corners undistorted (reference f)"


def opencv_view(
    path: Path,
    *,
    name: str = "",
    mode: str = OPENCV_MODE,
    undistort_at_reference: bool = False,
) -> ViewResult:
    """OpenCV's own single-view focal length under focalgrid's assumptions: the
    board's 54 corners (``findChessboardCorners`` + ``cornerSubPix``, as for the
    reference), ``calibrateCameraExtended`` with the principal point, the
    reference distortion and the aspect ratio fixed; its interval is 1.96 times
    OpenCV's standard deviation of f. For comparison only: it shows how far one
    view of this camera can be from the 12-view reference for either tool."""
    import cv2
    import numpy as np

    from focalgrid.calib.checkerboard.board import board_points

    res = ViewResult(name=name, mode=mode)
    t0 = time.perf_counter()
    grey = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    ok, corners = cv2.findChessboardCorners(grey, PATTERN)
    if not ok:
        res.refused = "board not found"
        return res
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    corners = cv2.cornerSubPix(grey, corners, (11, 11), (-1, -1), crit)
    dist = np.array(REFERENCE_DIST, dtype=float)
    if undistort_at_reference:
        Kr = np.array(
            [
                [REFERENCE_F, 0, REFERENCE_PP[0]],
                [0, REFERENCE_F, REFERENCE_PP[1]],
                [0, 0, 1],
            ]
        )
        corners = cv2.undistortPoints(corners, Kr, dist, P=Kr).astype(np.float32)
        dist = np.zeros(5)
    res.f, res.std, rms = benchlib.opencv_one_view(
        board_points(PATTERN).astype(np.float32),
        corners,
        grey.shape[::-1],
        600.0,
        REFERENCE_PP,
        dist,
        with_std=True,
    )
    res.seconds = time.perf_counter() - t0
    res.half = 1.96 * res.std  # OpenCV's sigma of fy (fx is tied to it)
    res.extra["rms_px"] = rms
    return res


def run_all(
    data: Path, modes: dict | None = None, *, opencv: bool = True, lens: bool = True
) -> dict[str, list[ViewResult]]:
    """Every view of ``data`` in every mode (default :data:`MODES`; with ``lens``
    also :func:`lens_modes`), and OpenCV's single-view estimate beside them. A
    mode's arguments are one dict, or one dict per view name."""
    modes = dict(MODES if modes is None else modes)
    if lens:
        modes.update(lens_modes(data))
    out: dict[str, list[ViewResult]] = {m: [] for m in modes}
    if opencv:
        out[OPENCV_MODE] = []
        out[OPENCV_AT_F] = []
    for path in sorted(data.glob("left*.jpg")):
        for mode, kw in modes.items():
            if path.stem in kw:
                kw = kw[path.stem]
            out[mode].append(calibrate_view(path, name=path.stem, mode=mode, **kw))
        if opencv:
            out[OPENCV_MODE].append(opencv_view(path, name=path.stem))
            out[OPENCV_AT_F].append(
                opencv_view(
                    path,
                    name=path.stem,
                    mode=OPENCV_AT_F,
                    undistort_at_reference=True,
                )
            )
    return out


def _cell(r: ViewResult) -> str:
    if not math.isfinite(r.f):
        return "refused"
    ok = "✓" if r.covers() else "✗"
    s = f"{r.f:.1f} ± {r.half:.1f} ({r.error_pct():+.1f} %, {ok})"
    if r.refused:
        s = f"*refused* ({s})"
    return s


def summarize(results: dict[str, list[ViewResult]]) -> dict[str, dict]:
    """Per mode: the issue's checks on views with README tilt >= 24° and below."""
    out = {}
    for mode, rs in results.items():
        strong = [r for r in rs if README_TILT.get(r.name, 0) >= 24]
        weak = [r for r in rs if README_TILT.get(r.name, 0) < 24]
        out[mode] = {
            "strong_views": len(strong),
            "strong_within_2pct": sum(
                1 for r in strong if not r.refused and abs(r.error_pct()) <= 2
            ),
            "strong_within_3pct": sum(
                1 for r in strong if not r.refused and abs(r.error_pct()) <= 3
            ),
            "strong_covered": sum(1 for r in strong if not r.refused and r.covers()),
            "strong_refused": sum(1 for r in strong if r.refused),
            "weak_views": len(weak),
            "weak_ok": sum(1 for r in weak if r.refused or r.covers()),
            "max_abs_error_pct_strong": max(
                (abs(r.error_pct()) for r in strong if math.isfinite(r.f)),
                default=math.nan,
            ),
            "median_abs_error_pct_strong": _median(
                [abs(r.error_pct()) for r in strong if not r.refused]
            ),
            "strong_answered": sum(1 for r in strong if not r.refused),
            "sum_z2_strong": sum(
                ((r.f - REFERENCE_F) / r.std) ** 2 for r in strong if not r.refused
            ),
        }
    return out


def _median(values: list[float]) -> float:
    import statistics

    return statistics.median(values) if values else math.nan


def _chi2_99(n: int) -> float:
    from scipy.stats import chi2

    return float(chi2.ppf(0.99, n)) if n else math.nan


def to_markdown(results: dict[str, list[ViewResult]], bench: str | None = None) -> str:
    """The README table (and, if given, a benchmark paragraph)."""
    modes = list(results)
    lines = [
        "Single-view focal length of each of OpenCV's twelve sample photos "
        "(`../shared/data/opencv-left`, 9×6 corners, rows ⟂ columns: "
        "`--angle 90`), with the principal point fixed at "
        f"{REFERENCE_PP} px — **f is conditional on it**. Cells: f ± the 95 % "
        "half-interval (t·σ, Student's t on the noise level's degrees of freedom) "
        f"in px, error against the 12-view reference "
        f"f = {REFERENCE_F} px, ✓ if the interval contains it. Each cell is one "
        "`calibrate()` call, i.e. `focalgrid calibrate leftNN.jpg --target "
        "checkerboard --angle 90 --principal-point 342.05,235.98 --board 9x6` plus "
        "`--no-estimate-distortion` / `--distortion=-0.2659,-0.0414,0.0020,-0.0003,"
        "0.2419@536.45` / the same without `@536.45` / `--estimate-distortion "
        "[k1k2]`; the `edges` columns omit `--board`; the `camera file` columns "
        "use `--camera-file` with a file written by `focalgrid lens` from all "
        "twelve photos or from the other eleven, whose jackknife covariance of "
        "f, principal point and distortion is propagated into the interval. "
        "*refused* = reported as "
        f"weakly observable: recovered tilt < {MIN_TILT_DEG:g}° (the CLI's default "
        "`--min-tilt` when a distortion is removed; numbers shown anyway) or "
        "refused by the calibrator itself (σ_f > 10 % of f, vanishing points at "
        "infinity: no numbers).",
        "",
        "| view | tilt README / ours | " + " | ".join(modes) + " |",
        "| --- | --- | " + " | ".join("---" for _ in modes) + " |",
    ]
    names = [r.name for r in results[modes[0]]]
    ref_mode = "reference, camera file"
    for i, n in enumerate(names):
        tilt = README_TILT.get(n, math.nan)
        ours = results[ref_mode][i].tilt_deg
        cells = [_cell(results[m][i]) for m in modes]
        lines.append(f"| {n} | {tilt:.1f}° / {ours:.1f}° | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Checks of issue 7 (views with README tilt ≥ 24°: "
        "left02, 05, 06, 08, 09, 11, 13):",
        "",
    ]
    lines.append(
        "| mode | within 2 % | within 3 % | interval covers | refused | "
        "weak views (< 24°) covered or refused | median \\|error\\| (≥ 24°) | "
        "max error (≥ 24°) | Σz² on the views answered (99 % point of χ²) |"
    )
    lines.append("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for m, c in summarize(results).items():
        n = c["strong_answered"]
        lines.append(
            f"| {m} | {c['strong_within_2pct']}/{c['strong_views']} | "
            f"{c['strong_within_3pct']}/{c['strong_views']} | "
            f"{c['strong_covered']}/{c['strong_views']} | {c['strong_refused']} | "
            f"{c['weak_ok']}/{c['weak_views']} | "
            f"{c['median_abs_error_pct_strong']:.2f} % | "
            f"{c['max_abs_error_pct_strong']:.2f} % | "
            + (f"{c['sum_z2_strong']:.1f} on {n} ({_chi2_99(n):.1f}) |" if n else "– |")
        )
    lines += ["", side_by_side(results)]
    if bench:
        lines += ["", bench]
    return "\n".join(lines) + "\n"


#: focalgrid's column against OpenCV's, same corners and assumptions.
SIDE_BY_SIDE = (
    ("reference, camera file", OPENCV_AT_F, "distortion normalised by its own f"),
    ("reference, tentative f", OPENCV_MODE, "distortion normalised by the f estimated"),
)


def side_by_side(results: dict[str, list[ViewResult]]) -> str:
    """The views tilted >= 24°, focalgrid against OpenCV's one-view
    ``calibrateCamera`` on the same corners (principal point, distortion and
    aspect fixed), in both distortion conventions, with z = (f - f_ref) / σ."""
    lines = [
        "focalgrid (`--board 9x6`, every corner; σ the larger of the first-order "
        "and the row/column jackknife) against OpenCV's one-view `calibrateCamera` "
        "on the same corners, views tilted ≥ 24°, reference distortion and "
        "principal point; error against f = 536.45 px, z = error / σ:",
        "",
        "| view | "
        + " | ".join(
            f"focalgrid ({how}) | z | OpenCV ({how})" for _, _, how in SIDE_BY_SIDE
        )
        + " |",
        "| --- |" + " --- | --- | --- |" * len(SIDE_BY_SIDE),
    ]
    pairs = [(a, b) for a, b, _ in SIDE_BY_SIDE if a in results and b in results]
    by = {m: {r.name: r for r in rs} for m, rs in results.items()}
    for n in sorted(README_TILT):
        if README_TILT[n] < 24 or n not in by[pairs[0][0]]:
            continue
        cells = []
        for a, b in pairs:
            ra, rb = by[a][n], by[b][n]
            z = (ra.f - REFERENCE_F) / ra.std if not ra.refused else math.nan
            cells += [_cell(ra), f"{z:+.2f}", _cell(rb)]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    summ = summarize(results)
    cells = []
    for a, b in pairs:
        ca, cb = summ[a], summ[b]
        cells += [
            f"median {ca['median_abs_error_pct_strong']:.2f} %, max "
            f"{ca['max_abs_error_pct_strong']:.2f} %",
            f"Σz² {ca['sum_z2_strong']:.1f} ({_chi2_99(ca['strong_answered']):.1f})",
            f"median {cb['median_abs_error_pct_strong']:.2f} %, max "
            f"{cb['max_abs_error_pct_strong']:.2f} %",
        ]
    lines.append("| **7 views** | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


#: The README's twelve-view table: these columns, with shorter headings.
README_COLUMNS = {
    "reference, camera file": "reference distortion, taken as exact",
    LENS_ALL: "reference + its covariance (`focalgrid lens`, 12 views)",
    LENS_LOO: "camera file from the other 11 views + covariance",
    "estimated k1": "k1 estimated (default)",
    "estimated (division model)": "division model estimated",
    OPENCV_MODE: "OpenCV single view, reference distortion",
}


def to_readme_markdown(results: dict[str, list[ViewResult]]) -> str:
    """The README's table of all twelve views (a subset of the columns)."""
    modes = [m for m in README_COLUMNS if m in results]
    lines = [
        "| view | tilt | " + " | ".join(README_COLUMNS[m] for m in modes) + " |",
        "| --- | --- | " + " | ".join("---" for _ in modes) + " |",
    ]
    names = [r.name for r in results[modes[0]]]
    for i, n in enumerate(names):
        cells = [_cell(results[m][i]) for m in modes]
        tilt = README_TILT.get(n, math.nan)
        lines.append(f"| {n} | {tilt:.1f}° | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _replace_block(path: Path, tag: str, body: str) -> None:
    """Rewrite the text between ``<!-- TAG:begin ... -->`` and ``<!-- TAG:end -->``."""
    text = path.read_text()
    a = text.find(f"<!-- {tag}:begin")
    b = text.find(f"<!-- {tag}:end -->")
    if a >= 0 and b > a:
        head = text[: text.index("\n", a) + 1]
        path.write_text(head + body + text[b:])


def main(argv: list[str] | None = None) -> int:
    """Run the table and write ``<out>.md`` and ``<out>.json``."""
    here = Path(__file__).resolve().parent.parent
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--data", type=Path, default=here.parent / "shared/data/opencv-left"
    )
    ap.add_argument("--out", type=Path, default=here / "benchmarks/real_photos")
    ap.add_argument(
        "--no-update-docs",
        dest="update_docs",
        action="store_false",
        help="do not rewrite the tables in docs/real-photos.md and README.md",
    )
    args = ap.parse_args(argv)
    results = run_all(args.data)
    bench_md = here / "benchmarks/calibrate_distortion.md"
    bench = bench_md.read_text().strip() if bench_md.is_file() else None
    md = to_markdown(results, bench)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".md").write_text(md)
    # the README's table, proposed there by hand (not rewritten by this script)
    readme_md = args.out.with_name(args.out.name + "_readme.md")
    readme_md.write_text(side_by_side(results) + "\n" + to_readme_markdown(results))
    if args.update_docs:
        for doc, tag, body in ((here / "docs/real-photos.md", "table", md),):
            if doc.is_file():
                _replace_block(doc, tag, body)
    payload = {
        "reference": {
            "f_px": REFERENCE_F,
            "principal_point_px": REFERENCE_PP,
            "distortion": REFERENCE_DIST,
        },
        "summary": summarize(results),
        "results": {
            m: [
                {
                    "view": r.name,
                    "f_px": r.f,
                    "std_px": r.std,
                    "std_lines_px": r.std_lines,
                    "std_distortion_px": r.std_distortion,
                    "std_camera_px": r.extra.get("std_camera_px"),
                    "interval_95_px": [r.lo, r.hi],
                    "error_pct": r.error_pct(),
                    "covers_reference": r.covers(),
                    "sigma_corners_px": r.sigma_px,
                    "tilt_deg": r.tilt_deg,
                    "readme_tilt_deg": README_TILT.get(r.name),
                    "refused": r.refused,
                    "distortion": r.distortion,
                    "seconds": r.seconds,
                    "corner_seconds": r.extra.get("corner_seconds"),
                }
                for r in rs
            ]
            for m, rs in results.items()
        },
    }
    args.out.with_suffix(".json").write_text(
        json.dumps(payload, indent=1, allow_nan=True) + "\n"
    )
    sys.stdout.write(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
