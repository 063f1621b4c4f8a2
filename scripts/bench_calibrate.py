"""Benchmark (not a test): time ``calibrate`` on a 1920x1080 image of the pattern,
side by side with OpenCV's findChessboardCornersSB + calibrateCamera on a same-size
chessboard image, and write the numbers to benchmarks/calibrate.{json,md}.

Usage: .venv/bin/python scripts/bench_calibrate.py [--repeats N] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import time
from pathlib import Path

import numpy as np


def _time(fn, repeats: int) -> tuple[float, float, object]:
    out = fn()  # warm-up
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return statistics.median(wall), statistics.median(cpu), out


def main() -> None:
    import cv2

    from focalgrid.calib import synthetic as sy
    from focalgrid.calib.calibrate import calibrate
    from focalgrid.calib.design import DesignParams, default_camera, design_pattern

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument(
        "--out", default=str(Path(__file__).resolve().parent.parent / "benchmarks")
    )
    args = ap.parse_args()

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

    t_ours, c_ours, cal = _time(lambda: calibrate(grid), args.repeats)

    pattern = (9, 6)  # inner corners of a 10 x 7 board
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * 30.0
    flags = (
        cv2.CALIB_FIX_PRINCIPAL_POINT
        | cv2.CALIB_FIX_ASPECT_RATIO
        | cv2.CALIB_ZERO_TANGENT_DIST
        | cv2.CALIB_FIX_K1
        | cv2.CALIB_FIX_K2
        | cv2.CALIB_FIX_K3
    )

    def opencv():
        ok, corners = cv2.findChessboardCornersSB(board, pattern)
        if not ok:
            raise RuntimeError("OpenCV did not find the chessboard")
        K0 = np.array(
            [
                [1500.0, 0, (cam.width_px - 1) / 2],
                [0, 1500.0, (cam.height_px - 1) / 2],
                [0, 0, 1],
            ]
        )
        _, K, *_ = cv2.calibrateCamera(
            [obj],
            [corners],
            (cam.width_px, cam.height_px),
            K0,
            np.zeros(5),
            flags=flags | cv2.CALIB_USE_INTRINSIC_GUESS,
        )
        return float(K[0, 0])

    t_cv, c_cv, f_cv = _time(opencv, max(3, args.repeats // 3))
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
        "opencv_chessboard_sb_calibrate_camera": {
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
        f"load average {os.getloadavg()[0]:.1f} while measuring.",
        "",
        "| pipeline | median wall (s) | median CPU (s) | f (px) |",
        "| --- | --- | --- | --- |",
        f"| focalgrid calibrate (grid) | {t_ours:.3f} | {c_ours:.3f} | "
        f"{cal.focal_length_px:.3f} +- {1.96 * cal.std_px:.3f} |",
        f"| OpenCV findChessboardCornersSB + calibrateCamera | {t_cv:.3f} | "
        f"{c_cv:.3f} | {f_cv:.3f} |",
        "",
        f"Ratio OpenCV / focalgrid: {t_cv / t_ours:.1f}x (wall), "
        f"{c_cv / c_ours:.1f}x (CPU).",
        "",
    ]
    (out / "calibrate.md").write_text("\n".join(md))
    print("\n".join(md))


if __name__ == "__main__":
    main()
