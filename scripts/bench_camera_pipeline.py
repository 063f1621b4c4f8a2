"""Benchmark (not a test): colour photos from a camera's pipeline, each effect
alone and all together, on several lenses and seeds; the calibrator on green
(the default), on luma (a colour photo's grey before issue 24) and on green with
the clipped ridge weights (the default's before it took signed ones for photos
that were never a JPEG); random cameras the calibrator was not tuned to, per noise
level; and OpenCV's one view of a checkerboard through the same pipelines.
Writes benchmarks/camera_pipeline.{json,md}.

The scenes are exact (calib.synth.design_radiance: each channel rendered through
its own camera, f (1 + a) about the principal point, so the truth is green's f
and red's and blue's are f (1 + a_r), f (1 + a_b)), the optimal design for each
lens on a 36 mm sensor, a random roll in ±2° per (lens, seed). The camera is
calib/synth/camera.py's, seeded per trial; every condition carries the Poisson
noise of a 20 000 e- full well and 3 e- of read noise. OpenCV: the study's board
(study/checkerboard.py: 9×6 inner corners, 300 mm, tilt 55°, filling the frame),
rendered the same way per channel, cvtColor(BGR2GRAY) as a user would (and its
green plane), findChessboardCornersSB (NORMALIZE_IMAGE | ACCURACY) and
calibrateCameraExtended with the principal point fixed, aspect 1, no distortion;
its σ_f from stdDeviationsIntrinsics.

    .venv/bin/python scripts/bench_camera_pipeline.py --seeds 16 --accept 96 \\
        --board-seeds 8 --out benchmarks/camera_pipeline.json
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import math
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import benchlib
import numpy as np

BASE = {"full_well_e": 20000.0, "read_noise_e": 3.0}
CA = {"ca_red": 0.0015, "ca_blue": 0.0010}
CA_MIXED = {"ca_red": 0.0015, "ca_blue": -0.0012}

#: (name, recipe): CameraPipeline fields on top of BASE; "bayer": "random" draws
#: the order per trial; "random" draws a whole camera.
CONDITIONS = [
    ("noise alone", {}),
    ("lateral CA (+0.15 %, +0.10 %)", CA),
    ("lateral CA (+0.15 %, -0.12 %)", CA_MIXED),
    ("vignetting cos^4", {"vignetting": "cos4"}),
    ("vignetting poly -0.3", {"vignetting": "poly"}),
    ("backlight tint", {"backlight_rgb": (1.0, 0.92, 0.75)}),
    ("Bayer + bilinear", {"bayer": "random", "demosaic": "bilinear"}),
    ("Bayer + edge-aware", {"bayer": "random", "demosaic": "ea"}),
    ("Bayer + VNG", {"bayer": "random", "demosaic": "vng"}),
    ("CA + Bayer + VNG", {**CA, "bayer": "random", "demosaic": "vng"}),
    ("sharpening (USM 1.25, 0.75)", {"sharpen_sigma": 1.25, "sharpen_amount": 0.75}),
    (
        "CA + sharpening on luma",
        {**CA, "sharpen_sigma": 1.25, "sharpen_amount": 0.75, "sharpen_on": "luma"},
    ),
    ("JPEG 90 (4:2:0)", {"jpeg_quality": 90}),
    ("CA + JPEG 90 (4:2:0)", {**CA, "jpeg_quality": 90}),
    ("CA + JPEG 95 (4:4:4)", {**CA, "jpeg_quality": 95, "jpeg_sampling": "444"}),
    (
        "CA + colour matrix",
        {**CA, "ccm": ((1.6, -0.45, -0.15), (-0.2, 1.45, -0.25), (0.05, -0.5, 1.45))},
    ),
    ("all (a random camera per trial)", {"random": True}),
    # (after the others, so that their trials' seeds stay where they were)
    ("rolling shutter (tilt 10°/s, 30 ms)", {"rolling": ((10.0, 0.0, 0.0), 0.03)}),
    ("rolling shutter (pan 10°/s, 30 ms)", {"rolling": ((0.0, 10.0, 0.0), 0.03)}),
]
METHODS = {
    "green": {},
    "luma": {"channel": "luma"},
    "green, clipped weights": {"ridge_weights": "clipped"},
}
BOARD_CONDITIONS = [
    "noise alone",
    "lateral CA (+0.15 %, +0.10 %)",
    "Bayer + edge-aware",
    "CA + JPEG 90 (4:2:0)",
    "all (a random camera per trial)",
]


@functools.cache
def _design(lens: float, w: int, h: int):
    from focalgrid.calib.camera import blender_intrinsics
    from focalgrid.calib.pattern import DesignParams, design_pattern

    cam = blender_intrinsics(lens, 36.0, w, h).camera()
    return design_pattern(DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=36.0))


@functools.lru_cache(maxsize=8)
def _radiance(lens, w, h, a_r, a_b, roll):
    from focalgrid.calib.synth import design_radiance

    return design_radiance(_design(lens, w, h), ca_red=a_r, ca_blue=a_b, roll_deg=roll)


def _camera(recipe: dict, rng):
    from focalgrid.calib.synth import BAYER_ORDERS, CameraPipeline, random_camera

    if recipe.get("random"):
        return random_camera(rng)
    kw = {**BASE, **recipe}
    if "rolling" in kw:  # ((deg/s about x, y, z), readout s): a turning camera
        from focalgrid.calib.synth import RollingShutter

        omega, readout = kw["rolling"]
        kw["rolling"] = RollingShutter(readout, tuple(map(math.radians, omega)))
    if kw.get("bayer") == "random":
        kw["bayer"] = str(rng.choice(BAYER_ORDERS))
    return CameraPipeline(**kw)


def _calibrate(bgr, design, image: dict) -> dict:
    from focalgrid.calib import CalibrationOptions, ImageOptions, calibrate
    from focalgrid.calib.core import FocalgridError

    f = design.camera.focal_length_px
    t0 = time.process_time()
    try:
        cal = calibrate(
            bgr,
            CalibrationOptions(
                angle_deg=design.alpha_deg,
                principal_point=design.camera.principal_point_px,
                image=ImageOptions(**image),
            ),
        )
    except FocalgridError as exc:
        return {"error": str(exc)}
    lo, hi = cal.ci95_px
    rec = {
        "f": cal.focal_length_px,
        "std": cal.std_px,
        "z": (cal.focal_length_px - f) / cal.std_px,
        "rel": (cal.focal_length_px - f) / f,
        "inside": lo <= f <= hi,
        "cpu_s": time.process_time() - t0,
    }
    if cal.colour is not None:
        rec["ca"] = {
            c: None if m is None else [m.scale, m.std]
            for c, m in cal.colour.lateral_ca.items()
        }
        rec["sites"] = cal.colour.green_sites.get("used")
        rec["chroma_std"] = cal.colour.chroma_std
    return rec


def _photo(lens, w, h, seed, recipe, k, written=False):
    """One trial's photo: its camera (seeded per lens, seed and condition) and BGR
    (``written``: before a JPEG camera's JPEG, for :func:`_as_written`)."""

    d = _design(lens, w, h)
    roll = float(np.random.default_rng([int(lens), seed, 999]).uniform(-2, 2))
    rng = np.random.default_rng([int(lens), seed, 100 + k])
    cam = _camera(recipe, rng)
    rgb = _radiance(lens, w, h, cam.ca_red, cam.ca_blue, roll)
    # (the lateral CA is in the light already, rendered exactly)
    return d, cam, sensor_image(rgb, cam, rng, d, written=written)


def sensor_image(rgb, cam, rng, design, *, written=False):
    """The camera's BGR image of the radiance ``rgb``, whose lateral CA is in the
    light already (rendered exactly), so the camera adds none; ``written``:
    before a JPEG camera's JPEG (for :func:`_as_written` or
    ``calib.synth.jpeg_bytes``)."""
    from focalgrid.calib.synth import camera_image

    kw = {"jpeg_quality": None} if written else {}
    return camera_image(
        rgb,
        replace(cam, ca_red=0.0, ca_blue=0.0, **kw),
        rng,
        pp=design.camera.principal_point_px,
        f_px=design.camera.focal_length_px,
    )


def run_conditions(args, w, h) -> list[dict]:
    out = []
    t0 = time.perf_counter()
    for lens in args.lenses:
        for seed in range(args.seeds):
            for k, (name, recipe) in enumerate(CONDITIONS):
                if args.conditions and name not in args.conditions:
                    continue
                d, cam, bgr = _photo(lens, w, h, seed, recipe, k, written=True)
                rec = {
                    "condition": name,
                    "lens": lens,
                    "seed": seed,
                    "camera": cam.label(),
                    "ca_true": [cam.ca_red, cam.ca_blue],
                }
                with _as_written(bgr, cam) as photo:
                    for m, image in METHODS.items():
                        rec[m] = _calibrate(photo, d, image)
                out.append(rec)
            print(
                f"conditions: {lens:g} mm seed {seed} "
                f"({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return out


#: The acceptance draws' noise bands (full well, electrons): the issue asks for
#: 1000-50000 e-; JPEG or lossless as random_camera draws them.
BANDS = [(1000.0, 4000.0), (4000.0, 15000.0), (15000.0, 50000.0)]


@contextlib.contextmanager
def _as_written(bgr, cam):
    """The photo as the camera writes it: the array itself, or for a JPEG camera
    the path of its JPEG file (calib.synth.jpeg_bytes) in a temporary folder."""
    if cam.jpeg_quality is None:
        yield bgr
        return
    from focalgrid.calib.synth import jpeg_bytes

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "photo.jpg"
        path.write_bytes(jpeg_bytes(bgr, cam))
        yield str(path)


def run_acceptance(args, w, h) -> list[dict]:
    """Random cameras (``args.accept_seed``: 2412 by default, a seed no condition
    used; 7001 drew cameras none of the calibrator's work had seen), a random lens of
    ``args.lenses`` and noise band per trial."""
    from focalgrid.calib.synth import CameraRanges, random_camera

    rng0 = np.random.default_rng(args.accept_seed)
    out = []
    t0 = time.perf_counter()
    for k in range(args.accept):
        lens = float(rng0.choice(args.lenses))
        band = BANDS[k % len(BANDS)]
        seed = int(rng0.integers(1 << 30))
        rng = np.random.default_rng([seed, k])
        cam = random_camera(rng, CameraRanges(full_well_e=band))
        d = _design(lens, w, h)
        roll = float(rng.uniform(-2, 2))
        rgb = _radiance(lens, w, h, cam.ca_red, cam.ca_blue, roll)
        # (a JPEG camera's photo is read from its file, as a user's is: the
        # header says how its chroma was stored)
        bgr = sensor_image(rgb, cam, rng, d, written=True)
        rec = {"trial": k, "lens": lens, "band": list(band), "camera": cam.to_dict()}
        with _as_written(bgr, cam) as photo:
            for m in ("green", "luma"):
                rec[m] = _calibrate(photo, d, METHODS[m])
        out.append(rec)
        if k % 12 == 11:
            print(
                f"acceptance {k + 1}/{args.accept} ({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return out


def _board_rgb(cam, a_r, a_b, roll):
    from focalgrid.calib.camera import Camera
    from focalgrid.calib.synth.synthetic import render_polygons
    from focalgrid.study.checkerboard import (
        CheckerboardParams,
        board_geometry,
        object_points,
        square_polygons,
    )

    params = CheckerboardParams(width_mm=300.0, tilt_deg=55.0)
    geo = board_geometry(cam, params)
    squares = square_polygons(params, geo.square_mm)
    chans = []
    for a in (a_r, 0.0, a_b):
        ci = Camera(
            cam.focal_length_px * (1 + a),
            cam.width_px,
            cam.height_px,
            cam.principal_point_px,
        )
        im = render_polygons(
            ci,
            geo.T_cam_board,
            [],
            roll_rad=math.radians(roll),
            background=0.05,
            analytic=[(0.9, [geo.outer_mm]), (0.0, squares)],
            bit_depth=16,
        )
        chans.append(im.astype(np.float32) / 65535.0)
    return np.stack(chans, -1), params, object_points(params, geo.square_mm)


def _opencv_one_view(grey, params, obj, pp, size) -> dict:
    import cv2

    cols, rows = params.inner_corners
    t0 = time.process_time()
    found, corners = cv2.findChessboardCornersSB(
        grey, (cols, rows), flags=cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_ACCURACY
    )
    if not found or corners is None or len(corners) != cols * rows:
        return {"error": "not found"}
    from focalgrid.study.checkerboard import one_view_calibration

    out = one_view_calibration(obj, corners, size, max(size), pp, with_std=True)
    std = out[5].ravel()
    return {
        "f": float(out[1][0, 0]),
        "std": float(max(std[0], std[1])),
        "cpu_s": time.process_time() - t0,
    }


def run_boards(args, w, h) -> list[dict]:
    import cv2

    from focalgrid.calib import CalibrationOptions, DetectionOptions, calibrate
    from focalgrid.calib.core import FocalgridError
    from focalgrid.calib.synth import camera_image

    recipes = dict(CONDITIONS)
    out = []
    t0 = time.perf_counter()
    for lens in args.lenses:
        cam0 = _design(lens, w, h).camera
        f = cam0.focal_length_px
        for seed in range(args.board_seeds):
            roll = float(np.random.default_rng([int(lens), seed, 999]).uniform(-2, 2))
            for k, name in enumerate(BOARD_CONDITIONS):
                rng = np.random.default_rng([int(lens), seed, 300 + k])
                cam = _camera(recipes[name], rng)
                rgb, params, obj = _board_rgb(cam0, cam.ca_red, cam.ca_blue, roll)
                bgr = camera_image(
                    rgb,
                    replace(cam, ca_red=0.0, ca_blue=0.0),
                    rng,
                    pp=cam0.principal_point_px,
                    f_px=f,
                )
                g8 = bgr if bgr.dtype == np.uint8 else (bgr >> 8).astype(np.uint8)
                rec = {"condition": name, "lens": lens, "seed": seed}
                for who, img in (
                    ("opencv grey", cv2.cvtColor(g8, cv2.COLOR_BGR2GRAY)),
                    ("opencv green", np.ascontiguousarray(g8[..., 1])),
                ):
                    r = _opencv_one_view(
                        img, params, obj, cam0.principal_point_px, (w, h)
                    )
                    if "f" in r:
                        r.update(
                            z=(r["f"] - f) / r["std"],
                            rel=(r["f"] - f) / f,
                            inside=abs(r["f"] - f) <= 1.96 * r["std"],
                        )
                    rec[who] = r
                try:
                    c = calibrate(
                        bgr,
                        CalibrationOptions(
                            angle_deg=90.0,
                            principal_point=cam0.principal_point_px,
                            detection=DetectionOptions(board=(9, 6)),
                        ),
                    )
                    lo, hi = c.ci95_px
                    rec["focalgrid board, green"] = {
                        "f": c.focal_length_px,
                        "std": c.std_px,
                        "z": (c.focal_length_px - f) / c.std_px,
                        "rel": (c.focal_length_px - f) / f,
                        "inside": lo <= f <= hi,
                    }
                except FocalgridError as exc:
                    rec["focalgrid board, green"] = {"error": str(exc)}
                out.append(rec)
            print(
                f"boards: {lens:g} mm seed {seed} ({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
                flush=True,
            )
    return out


def wilson(k: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """The Wilson 95 % interval of a binomial share k/n."""
    p = k / n
    c = (p + z * z / (2 * n)) / (1 + z * z / n)
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return c - h, c + h


def stats(recs: list[dict]) -> dict:
    ok = [r for r in recs if "z" in r]
    n = len(ok)
    if not n:
        return {"n": 0, "failed": len(recs)}
    z = np.array([r["z"] for r in ok])
    rel = np.array([r["rel"] for r in ok])
    k = int(sum(r["inside"] for r in ok))
    from scipy.stats import beta as B

    lo = float(B.ppf(0.025, k, n - k + 1)) if k > 0 else 0.0
    hi = float(B.ppf(0.975, k + 1, n - k)) if k < n else 1.0
    wl, wh = wilson(k, n)
    std = np.array([r["std"] / r["f"] for r in ok])
    return {
        "n": n,
        "failed": len(recs) - n,
        "mean_z": float(z.mean()),
        "se_z": float(z.std(ddof=1) / math.sqrt(n)) if n > 1 else None,
        "sd_z": float(z.std(ddof=1)) if n > 1 else None,
        "max_abs_z": float(np.abs(z).max()),
        "coverage": k / n,
        "coverage_ci": [lo, hi],
        "coverage_wilson": [wl, wh],
        "bias_rel": float(rel.mean()),
        "bias_rel_se": float(rel.std(ddof=1) / math.sqrt(n)) if n > 1 else None,
        "mean_std_rel": float(std.mean()),
    }


def _cell(s: dict) -> str:
    if not s.get("n"):
        return "– | – | – | –"
    se = f" ± {s['se_z']:.2f}" if s.get("se_z") is not None else ""
    lo, hi = s["coverage_ci"]
    return (
        f"{1e5 * s['bias_rel']:+.2f} | {s['mean_z']:+.2f}{se} | {s['max_abs_z']:.1f} | "
        f"{s['coverage']:.2f} [{lo:.2f}, {hi:.2f}]"
    )


def _tolerance(n: int) -> str:
    """What n trials can tell: the Wilson interval a true 90 % and 95 %
    coverage would show, and the standard error of the mean of a unit z."""
    lo90, hi90 = wilson(round(0.90 * n), n)
    lo95, hi95 = wilson(round(0.95 * n), n)
    return (
        f"Tolerance from the {n} trials: a coverage seen as 0.90 is the Wilson "
        f"interval [{lo90:.3f}, {hi90:.3f}], one seen as 0.95 [{lo95:.3f}, "
        f"{hi95:.3f}]; a mean of n unit z has standard error 1/√n = "
        f"{1 / math.sqrt(n):.3f} (the column gives the measured one); the largest "
        f"|z| of {n} standard normals exceeds 4 with probability "
        f"{1 - (1 - 6.334e-5) ** n:.3f}. Intervals in the table: Clopper-Pearson; "
        "Wilson in the JSON (coverage_wilson)."
    )


def tables(report: dict) -> list[str]:
    L = [
        "# Colour photos from a camera's pipeline (scripts/bench_camera_pipeline.py)",
        "",
        f"{report['resolution']}, lenses "
        f"{', '.join(f'{v:g}' for v in report['lenses'])} "
        f"mm (36 mm sensor), {report['seeds']} seeds per lens and condition; every "
        "condition carries the noise of a 20 000 e- full well and 3 e- read noise. "
        "Bias in 1e-5 of f (truth: green's f); mean z ± its standard error; "
        "coverage of the 95 % interval [Clopper-Pearson 95 %]. green: the default; "
        "luma: a colour photo's grey (0.299 R + 0.587 G + 0.114 B) as before; green, "
        "clipped weights: ImageOptions(ridge_weights='clipped'), the weights before "
        "the default took signed ones for photos that were never a JPEG. A JPEG "
        "camera's photo is read from its JPEG file.",
        "",
        "## Each effect alone, and all together (lenses pooled)",
        "",
        "| condition | method | bias (1e-5) | mean z | max abs z | coverage |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    if report.get("merged_from"):
        L[2:2] = [
            "Merged (--merge) from runs made side by side: "
            + "; ".join(
                f"--seeds {r['seeds']} --accept {r['accept']} ({r['boards']} board "
                f"trials, {r['seconds']:.0f} s)"
                for r in report["merged_from"]
            )
            + ".",
            "",
        ]
    recs = report["conditions"]
    for name, _ in CONDITIONS:
        for m in METHODS:
            s = stats([r[m] for r in recs if r["condition"] == name])
            report.setdefault("condition_stats", {}).setdefault(name, {})[m] = s
            L.append(f"| {name} | {m} | {_cell(s)} |")
    L += [
        "",
        "## Per lens (green)",
        "",
        "| condition | "
        + " | ".join(
            f"{v:g} mm: bias, mean z, max abs z, coverage" for v in report["lenses"]
        )
        + " |",
        "| --- |" + " --- |" * len(report["lenses"]),
    ]
    for name, _ in CONDITIONS:
        cells = []
        for lens in report["lenses"]:
            s = stats(
                [
                    r["green"]
                    for r in recs
                    if r["condition"] == name and r["lens"] == lens
                ]
            )
            cells.append(_cell(s).replace(" | ", ", "))
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    L += [
        "",
        "## Lateral CA measured on green's lines (lenses pooled)",
        "",
        "| condition | red: measured − true (1e-5) | sd | mean σ | blue: measured "
        "− true "
        "(1e-5) | sd | mean σ |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, _ in CONDITIONS:
        rows = [r for r in recs if r["condition"] == name and r["green"].get("ca")]
        if not rows:
            continue
        cells = []
        for i, c in enumerate(("r", "b")):
            v = [
                (r["green"]["ca"][c][0] - r["ca_true"][i], r["green"]["ca"][c][1])
                for r in rows
                if r["green"]["ca"].get(c)
            ]
            e = np.array([x[0] for x in v])
            cells.append(
                f"{1e5 * e.mean():+.2f} | {1e5 * e.std(ddof=1):.2f} | "
                f"{1e5 * np.mean([x[1] for x in v]):.2f}"
            )
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    acc = report.get("acceptance") or []
    if acc:
        L += [
            "",
            "## Random cameras (acceptance: parameters, orders and demosaics drawn "
            f"at random, seed {report.get('accept_seed', 2412)})",
            "",
            "Each trial a random lens, a random camera (calib.synth.random_camera: CA "
            "0.05-0.2 % of either sign per channel, cos^4 or polynomial vignetting, a "
            "tinted backlight, any Bayer order, bilinear/EA/VNG, read noise 1-5 e-, "
            "sharpening half the time (σ 0.5-1.5, amount 0.3-1), JPEG 80-97 (4:2:0) "
            "60 % of the time, else PNG 8/16 bit), its full well drawn log-uniformly "
            "in the band. Goal: coverage ≥ 0.90, |mean z| ≤ 0.7, no |z| > 4.",
            "",
            _tolerance(len(acc)),
            "",
            "| full well (e-) | method | n | bias (1e-5) | mean z | max abs z | "
            "coverage | mean σ/f (1e-5) | goal met |",
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
        ]
        groups = [
            (f"{lo:g}-{hi:g}", [r for r in acc if r["band"] == [lo, hi]])
            for lo, hi in BANDS
        ] + [("all", acc)]
        for label, rs in groups:
            for m in ("green", "luma"):
                s = stats([r[m] for r in rs])
                report.setdefault("acceptance_stats", {}).setdefault(label, {})[m] = s
                met = (
                    s.get("n")
                    and s["coverage"] >= 0.9
                    and abs(s["mean_z"]) <= 0.7
                    and s["max_abs_z"] <= 4
                )
                L.append(
                    f"| {label} | {m} | {s.get('n', 0)} | {_cell(s)} | "
                    f"{1e5 * s.get('mean_std_rel', math.nan):.2f} | "
                    f"{'yes' if met else 'no'} |"
                )
        for kind, sel in (
            ("JPEG", lambda r: r["camera"]["jpeg_quality"] is not None),
            ("lossless", lambda r: r["camera"]["jpeg_quality"] is None),
            ("VNG", lambda r: r["camera"]["demosaic"] == "vng"),
            ("sharpened", lambda r: r["camera"]["sharpen_amount"] > 0),
        ):
            s = stats([r["green"] for r in acc if sel(r)])
            L.append(
                f"| all, {kind} only | green | {s.get('n', 0)} | {_cell(s)} | "
                f"{1e5 * s.get('mean_std_rel', math.nan):.2f} | |"
            )
    boards = report.get("boards") or []
    if boards:
        L += [
            "",
            "## OpenCV's one view of a checkerboard through the same pipelines",
            "",
            "The study's board; OpenCV on cvtColor(BGR2GRAY) and on the green plane "
            "(σ from calibrateCameraExtended; inside: |error| ≤ 1.96 σ), and "
            "focalgrid's board fit (--board 9x6) on the same photo (green by default).",
            "",
            "| condition | who | bias (1e-5) | mean z | max abs z | coverage | mean "
            "σ/f (1e-5) |",
            "| --- | --- | --- | --- | --- | --- | --- |",
        ]
        for name in BOARD_CONDITIONS:
            for who in ("opencv grey", "opencv green", "focalgrid board, green"):
                s = stats([r[who] for r in boards if r["condition"] == name])
                L.append(
                    f"| {name} | {who} | {_cell(s)} | "
                    f"{1e5 * s.get('mean_std_rel', math.nan):.1f} |"
                )
    L.append(f"\n{report['seconds']:.0f} s in all.")
    return L


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--lenses", default="18,35,85")
    p.add_argument("--resolution", default="1280x720")
    p.add_argument("--seeds", type=int, default=16)
    p.add_argument("--accept", type=int, default=96)
    p.add_argument("--board-seeds", type=int, default=8)
    p.add_argument(
        "--accept-seed",
        type=int,
        default=2412,
        help="the random cameras' seed (2412: the one the work was measured on)",
    )
    p.add_argument("--out", type=Path, default=Path("benchmarks/camera_pipeline.json"))
    p.add_argument(
        "--conditions",
        type=lambda v: [c.strip() for c in v.split(";") if c.strip()],
        default=[],
        help="run only these conditions (names as in the table, ';' between)",
    )
    p.add_argument(
        "--merge",
        type=Path,
        nargs="+",
        default=None,
        help="write --out from these runs' JSON (conditions, acceptance and boards "
        "run as separate processes) instead of running",
    )
    args = p.parse_args(argv)
    if args.merge:
        return merge(args.merge, args.out)
    args.lenses = [float(v) for v in args.lenses.split(",")]
    w, h = (int(v) for v in args.resolution.split("x"))
    t0 = time.perf_counter()
    report = {
        "schema": "focalgrid.bench_camera_pipeline/1",
        "resolution": args.resolution,
        "lenses": args.lenses,
        "seeds": args.seeds,
        "accept_seed": args.accept_seed,
    }
    report["conditions"] = run_conditions(args, w, h) if args.seeds else []
    report["acceptance"] = run_acceptance(args, w, h) if args.accept else []
    report["boards"] = run_boards(args, w, h) if args.board_seeds else []
    report["seconds"] = time.perf_counter() - t0
    md = tables(report)
    benchlib.write_report(args.out, report, md)
    return 0


def merge(paths: list[Path], out: Path) -> int:
    """One report from runs of the same code made side by side (say one with
    ``--accept 0`` and one with ``--seeds 0``): their trials concatenated, the
    seconds the longest run's (they ran at the same time)."""
    runs = [json.loads(p.read_text()) for p in paths]
    first = next((r for r in runs if r["conditions"]), runs[0])
    report = {
        "schema": first["schema"],
        "resolution": first["resolution"],
        "lenses": first["lenses"],
        "seeds": first["seeds"],
        "accept_seed": next(
            (r.get("accept_seed", 2412) for r in runs if r["acceptance"]), 2412
        ),
        "merged_from": [
            {k: r[k] for k in ("seeds", "lenses", "seconds")}
            | {"accept": len(r["acceptance"]), "boards": len(r["boards"])}
            for r in runs
        ],
    }
    for key in ("conditions", "acceptance", "boards"):
        report[key] = [x for r in runs for x in r[key]]
    report["seconds"] = max(r["seconds"] for r in runs)
    md = tables(report)
    benchlib.write_report(out, report, md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
