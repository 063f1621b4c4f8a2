"""Benchmark (not a test): time ``calibrate`` on a 1920x1080 image of the pattern,
side by side with OpenCV's findChessboardCornersSB + calibrateCamera on a same-size
checkerboard image, and write the numbers to benchmarks/calibrate.{json,md}.

Also (issue 7) the time with lens-distortion estimation off and on, side by side
in the same run, written to benchmarks/calibrate_distortion.{json,md}.

The two pipelines are timed alternately (one run of each per round), so that the
shared machine's load changes hit both alike; CPU time is process_time (all threads).

Usage: .venv/bin/python scripts/bench_calibrate.py [--repeats N] [--out DIR]
    [--distortion-only] [--skip-distortion]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

import benchlib
import numpy as np


def main() -> None:
    import cv2

    from focalgrid.calib import calibrate
    from focalgrid.calib.checkerboard.board import board_points
    from focalgrid.calib.pattern import DesignParams, default_camera, design_pattern
    from focalgrid.calib.synth import synthetic as sy

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument(
        "--out", default=str(Path(__file__).resolve().parent.parent / "benchmarks")
    )
    ap.add_argument(
        "--distortion-only",
        action="store_true",
        help="only the distortion on/off comparison",
    )
    ap.add_argument(
        "--skip-distortion",
        action="store_true",
        help="only the comparison with OpenCV",
    )
    args = ap.parse_args()
    if not args.skip_distortion:
        distortion_benchmark(args.repeats, Path(args.out))
    if args.distortion_only:
        return

    cam, _, _ = default_camera()  # 35 mm on 36 mm, 1920 x 1080
    design = design_pattern(DesignParams(camera=cam))
    grid = sy.render_design(
        design, noise=0.02, blur_px=0.7, rng=np.random.default_rng(0), clutter=6
    ).image
    board = sy.render_checkerboard(
        cam,
        rows=7,
        cols=10,
        square_mm=30.0,
        beta_deg=45.0,
        distance_mm=600.0,
        board_yaw_deg=20.0,
        noise=0.02,
        blur_px=0.7,
        rng=np.random.default_rng(0),
    ).image

    pattern = (9, 6)  # inner corners of a 10 x 7 board
    obj = board_points(pattern, (30.0, 30.0)).astype(np.float32)

    def opencv():
        ok, corners = cv2.findChessboardCornersSB(board, pattern)
        if not ok:
            raise RuntimeError("OpenCV did not find the checkerboard")
        size = (cam.width_px, cam.height_px)
        centre = ((cam.width_px - 1) / 2, (cam.height_px - 1) / 2)
        return benchlib.opencv_one_view(obj, corners, size, 1500.0, centre)[0]

    (t_ours, c_ours, cal), (t_cv, c_cv, f_cv) = benchlib.time_alternately(
        [lambda: calibrate(grid), opencv], args.repeats
    )
    res = {
        "image_size_px": [cam.width_px, cam.height_px],
        "true_focal_length_px": cam.focal_length_px,
        "focalgrid": {
            "median_wall_s": t_ours,
            "median_cpu_s": c_ours,
            "focal_length_px": cal.focal_length_px,
            "std_px": cal.std_px,
            "n_lines": list(cal.n_lines),
        },
        "opencv_checkerboard_sb_calibrate_camera": {
            "median_wall_s": t_cv,
            "median_cpu_s": c_cv,
            "focal_length_px": f_cv,
        },
        "speedup_wall": t_cv / t_ours,
        "speedup_cpu": c_cv / c_ours,
        "goal": "<= 0.1 s per image and >= 5x faster than OpenCV",
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "opencv": cv2.__version__,
            "load_average": list(os.getloadavg()),
        },
        "repeats": args.repeats,
    }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "calibrate.json").write_text(json.dumps(res, indent=2) + "\n")
    md = [
        "# calibrate benchmark (scripts/bench_calibrate.py)",
        "",
        f"1920x1080, true f = {cam.focal_length_px:.3f} px, {os.cpu_count()} CPUs, "
        f"load average {os.getloadavg()[0]:.1f} while measuring; medians of "
        f"{args.repeats} rounds, the two pipelines timed alternately.",
        "",
        "| pipeline | median wall (s) | median CPU (s) | f (px) |",
        "| --- | --- | --- | --- |",
        f"| focalgrid calibrate (grid) | {t_ours:.3f} | {c_ours:.3f} | "
        f"{cal.focal_length_px:.3f} +- "
        f"{(cal.ci95_px[1] - cal.ci95_px[0]) / 2:.3f} |",
        f"| OpenCV findChessboardCornersSB + calibrateCamera | {t_cv:.3f} | "
        f"{c_cv:.3f} | {f_cv:.3f} |",
        "",
        f"Ratio OpenCV / focalgrid: {t_cv / t_ours:.1f}x (wall), "
        f"{c_cv / c_ours:.1f}x (CPU).",
        "",
    ]
    (out / "calibrate.md").write_text("\n".join(md))
    print("\n".join(md))


def distortion_benchmark(repeats: int, out: Path) -> dict:
    """Seconds per 1920x1080 image, distortion estimation off vs on, same run."""
    import cv2

    from focalgrid.calib import CalibrationOptions, LensOptions, calibrate
    from focalgrid.calib.camera import Distortion
    from focalgrid.calib.pattern import DesignParams, default_camera, design_pattern
    from focalgrid.calib.synth import gradient_field
    from focalgrid.calib.synth import synthetic as sy

    cam, _, _ = default_camera()
    pp = cam.principal_point_px
    design = design_pattern(DesignParams(camera=cam))
    clean = sy.render_design(
        design, noise=0.02, blur_px=0.7, rng=np.random.default_rng(0), clutter=6
    ).image
    truth = Distortion(-0.2, reference_focal_px=cam.focal_length_px)
    mx, my = truth.undistort_map(cam.width_px, cam.height_px, principal_point=pp)
    rng = np.random.default_rng(1)

    def distort(img):
        img = cv2.remap(
            img.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderValue=30.0
        )
        img *= gradient_field(img.shape, 0.3, 2.2).astype(np.float32)
        img = cv2.GaussianBlur(img, (0, 0), 0.7)
        img += rng.normal(0, 2.0, img.shape).astype(np.float32)
        return np.clip(img, 0, 255).astype(np.uint8)

    grid_d = distort(sy.render_design(design, supersample=2).image)
    cases = [
        ("optimal grid, undistorted render", clean),
        ("optimal grid, k1 = -0.2, 30 % gradient", grid_d),
    ]
    # (a distorted single view of a checkerboard with --board is refused with and
    # without the estimate: one view of a 9x7 board does not pin the distortion
    # down for an honest interval, and its corners contradict a pinhole; so it is
    # not timed)
    rows = []
    estimated = CalibrationOptions(lens=LensOptions(estimate="k1"))
    for name, img in cases:
        off_w, off_c, off = benchlib.time_median(
            lambda img=img: calibrate(img, CalibrationOptions()), repeats
        )
        on_w, on_c, on = benchlib.time_median(
            lambda img=img: calibrate(img, estimated), repeats
        )
        rows.append(
            {
                "case": name,
                "off_wall_s": off_w,
                "off_cpu_s": off_c,
                "on_wall_s": on_w,
                "on_cpu_s": on_c,
                "ratio_wall": on_w / off_w,
                "ratio_cpu": on_c / off_c,
                "f_off_px": off.focal_length_px,
                "std_off_px": off.std_px,
                "half_off_px": (off.ci95_px[1] - off.ci95_px[0]) / 2,
                "f_on_px": on.focal_length_px,
                "std_on_px": on.std_px,
                "half_on_px": (on.ci95_px[1] - on.ci95_px[0]) / 2,
                "k1_on": on.distortion.with_reference_focal(cam.focal_length_px).k1,
            }
        )
    res = {
        "image_size_px": [cam.width_px, cam.height_px],
        "true_focal_length_px": cam.focal_length_px,
        "goal": "estimation on <= 3x the time without",
        "cases": rows,
        "cpus": os.cpu_count(),
        "load_average": list(os.getloadavg()),
        "repeats": repeats,
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "calibrate_distortion.json").write_text(json.dumps(res, indent=2) + "\n")
    md = [
        "Time per 1920×1080 image, `calibrate()` with lens-distortion estimation "
        'off and on (`estimate_distortion="k1"`: plumb-line k1, refit of the '
        "undistorted lines, the estimate's uncertainty propagated into σ_f), same "
        f"run, median of {repeats} (scripts/bench_calibrate.py; {os.cpu_count()} "
        f"CPUs, load average {os.getloadavg()[0]:.1f}); true f = "
        f"{cam.focal_length_px:.3f} px, true k1 = -0.2 where distorted. "
        "Goal: on ≤ 3× off. A distorted single checkerboard view with `--board` "
        "is not timed: it is refused both ways (its corners contradict a pinhole, "
        "and one view does not pin the distortion down for an honest interval).",
        "",
        "| image | off: wall / CPU (s) | on: wall / CPU (s) | on / off (wall, CPU) "
        "| f off (px) | f on (px), k1 |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        md.append(
            f"| {r['case']} | {r['off_wall_s']:.3f} / {r['off_cpu_s']:.3f} | "
            f"{r['on_wall_s']:.3f} / {r['on_cpu_s']:.3f} | "
            f"{r['ratio_wall']:.2f}×, {r['ratio_cpu']:.2f}× | "
            f"{r['f_off_px']:.2f} ± {r['half_off_px']:.2f} | "
            f"{r['f_on_px']:.2f} ± {r['half_on_px']:.2f}, {r['k1_on']:+.4f} |"
        )
    (out / "calibrate_distortion.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return res


if __name__ == "__main__":
    main()
