"""Before/after comparison of focalgrid's outputs, for behaviour-preserving changes.

Three steps, each through the installed ``focalgrid`` command (so it sees the product
the way a user does, whatever the package's inside looks like):

    python scripts/compare_outputs.py inputs  --inputs DIR   # renders, once
    python scripts/compare_outputs.py capture --inputs DIR --out before.json
    ... change the code ...
    python scripts/compare_outputs.py capture --inputs DIR --out after.json
    python scripts/compare_outputs.py compare before.json after.json --out result.md

``capture`` records ``focalgrid calibrate --json`` on the default render, a
checkerboard render and every photo of ``../shared/data/opencv-left`` in each
distortion mode, ``focalgrid lens --json``, ``focalgrid design --json`` for several
cameras, ``focalgrid theory --json`` and ``focalgrid study --quick`` (its
report.json, fresh cache). ``compare`` walks the two files and lists every number
whose relative difference is over the tolerance (default 1e-9) and every other
difference; timing, date and provenance fields are left out by name.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT.parent / "shared" / "data" / "opencv-left"
REF_DISTORTION = "-0.2659,-0.0414,0.0020,-0.0003,0.2419"
REF_PP = "342.05,235.98"

#: Keys whose values are timings, dates, paths or provenance: not behaviour.
VOLATILE = {
    "seconds",
    "stage_seconds",
    "render_seconds",
    "time_s",
    "cpu_s",
    "wall_s",
    "date_utc",
    "git_commit",
    "machine",
    "stage_runs",
    "calibrator_fingerprint",
    "figures",
    "render",
    "path",
    "image",
    "out",
    "cache",
    "out_dir",
    "elapsed_s",
    "calibrate_seconds",
    "opencv_seconds",
    "focalgrid_seconds",
    "time_ratio",
    "cpu_seconds",
    "seconds_per_image",
}


def focalgrid() -> str:
    exe = Path(sys.executable).with_name("focalgrid")
    return str(exe) if exe.exists() else "focalgrid"


def run(args: list[str], *, cwd: Path | None = None, stderr=None) -> dict:
    """Run ``focalgrid ARGS``; returns exit code, JSON (if any) and stderr (its
    last line on failure; or ``stderr(text)`` of every run when given)."""
    t0 = time.perf_counter()
    p = subprocess.run(
        [focalgrid(), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, "PYTHONUTF8": "1"},
    )
    out: dict = {"args": args, "returncode": p.returncode}
    try:
        out["json"] = json.loads(p.stdout) if p.stdout.strip() else None
    except json.JSONDecodeError:
        out["stdout"] = p.stdout
    if stderr is not None:
        out["stderr"] = stderr(p.stderr)
    elif p.returncode != 0:
        out["stderr"] = p.stderr.strip().splitlines()[-1:] if p.stderr else []
    print(
        f"  [{time.perf_counter() - t0:5.1f} s] rc={p.returncode} "
        f"focalgrid {' '.join(args)[:110]}",
        file=sys.stderr,
    )
    return out


# --- inputs: the renders (made once, then shared by both captures) ---


CHESSBOARD_SCRIPT = """
import sys
from focalgrid.addon import chessboard as cb, render as rnd, scene as rig
from focalgrid.addon.verify import VerifyParams, setup_scene
out = sys.argv[1]
sc = setup_scene(VerifyParams(lens_mm=35.0, sensor_width_mm=36.0,
                              resolution=(1920, 1080)))
truth = rig.scene_intrinsics(sc).camera()
cb.build_chessboard(sc, truth, cb.ChessboardParams(width_mm=300.0, tilt_deg=45.0))
rnd.configure_render(sc, rnd.RenderParams(samples=32))
rnd.render_to_file(sc, out)
print(truth.focal_length_px)
"""


def make_inputs(folder: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        r = run(["verify", "--out", tmp, "--json"])
        if r["returncode"] not in (0, 1):
            raise SystemExit(f"verify failed: {r}")
        shutil.copy(Path(tmp) / "render.png", folder / "grid_default.png")
    p = subprocess.run(
        [sys.executable, "-c", CHESSBOARD_SCRIPT, str(folder / "chessboard_45.png")],
        capture_output=True,
        text=True,
    )
    if p.returncode:
        raise SystemExit(p.stderr)
    # The builder tilts the board about its rows (rows horizontal in the image, a
    # pose the two-family method refuses); turned 30 degrees about the image centre,
    # the principal point stays where it was.
    import cv2

    img = cv2.imread(str(folder / "chessboard_45.png"), cv2.IMREAD_UNCHANGED)
    h, w = img.shape[:2]
    rot = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), 30.0, 1.0)
    turned = cv2.warpAffine(img, rot, (w, h), flags=cv2.INTER_CUBIC)
    cv2.imwrite(str(folder / "chessboard_45_turned30.png"), turned)
    make_synthetic_board(folder / "chessboard_synthetic_yaw30.png")
    print(f"inputs written to {folder}", file=sys.stderr)


SYNTHETIC_BOARD = """
import sys, cv2, numpy as np
from focalgrid.calib import synthetic as sy
from focalgrid.calib.camera import Camera
sc = sy.render_checkerboard(Camera(900.0, 960, 720), rows=7, cols=9, square_mm=25.0,
    distance_mm=450.0, noise=0.02, blur_px=0.5, rng=np.random.default_rng(1),
    angle_deg=90.0, beta_deg=45.0, board_yaw_deg=30.0, roll_deg=0.0)
img = np.clip(np.asarray(sc.image, float) * (255 if sc.image.max() <= 1 else 1), 0, 255)
cv2.imwrite(sys.argv[1], img.astype(np.uint8))
"""


def make_synthetic_board(path: Path) -> None:
    """A checkerboard drawn by exact projection (calib.synthetic), yawed 30 degrees
    so that both families' vanishing points are finite."""
    subprocess.run([sys.executable, "-c", SYNTHETIC_BOARD, str(path)], check=True)


# --- capture ---


def photo_modes(camera_file: Path) -> dict[str, list[str]]:
    board = ["--board", "9x6", "--angle", "90"]
    pp = ["--principal-point", REF_PP]
    return {
        "reference": [*board, *pp, f"--distortion={REF_DISTORTION}"],
        "k1": [*board, *pp, "--estimate-distortion", "k1"],
        "k1k2": [*board, *pp, "--estimate-distortion", "k1k2"],
        "division": [*board, *pp, "--estimate-distortion", "division"],
        "pinhole": [*board, *pp, "--no-estimate-distortion"],
        "camera_file": [*board, "--camera-file", str(camera_file)],
        "no_board_reference": [
            "--target",
            "checkerboard",
            "--angle",
            "90",
            *pp,
            f"--distortion={REF_DISTORTION}",
        ],
    }


def capture(inputs: Path, out: Path, *, study: bool) -> None:
    data: dict = {"calibrate": {}, "design": {}, "lens": None, "theory": None}
    grid = inputs / "grid_default.png"
    board = inputs / "chessboard_45.png"
    print("renders", file=sys.stderr)
    data["calibrate"]["grid_default"] = run(["calibrate", str(grid), "--json"])
    data["calibrate"]["grid_default_residual"] = run(
        ["calibrate", str(grid), "--json", "--kappa", "residual"]
    )
    data["calibrate"]["chessboard_45"] = run(
        ["calibrate", str(board), "--target", "checkerboard", "--angle", "90", "--json"]
    )
    data["calibrate"]["chessboard_45_board"] = run(
        ["calibrate", str(board), "--board", "9x6", "--angle", "90", "--json"]
    )
    turned = inputs / "chessboard_45_turned30.png"
    for name, extra in {
        "edges": ["--target", "checkerboard"],
        "board": ["--board", "9x6"],
    }.items():
        data["calibrate"][f"chessboard_turned30_{name}"] = run(
            ["calibrate", str(turned), *extra, "--angle", "90", "--json"]
        )
    synth = inputs / "chessboard_synthetic_yaw30.png"
    for name, extra in {
        "edges": ["--target", "checkerboard"],
        "board": ["--board", "8x6"],
    }.items():
        data["calibrate"][f"chessboard_synthetic_{name}"] = run(
            ["calibrate", str(synth), *extra, "--angle", "90", "--json"]
        )
    # the text output too, as a user reads it
    data["calibrate_text"] = {
        "grid_default": run(["calibrate", str(grid), "--sensor-width", "36"]),
        "left05_reference": run(
            [
                "calibrate",
                str(PHOTOS / "left05.jpg"),
                *photo_modes(Path("unused"))["reference"],
            ]
        ),
        "left05_k1": run(
            ["calibrate", str(PHOTOS / "left05.jpg"), *photo_modes(Path("x"))["k1"]]
        ),
    }
    photos = sorted(PHOTOS.glob("left*.jpg"))
    with tempfile.TemporaryDirectory() as tmp:
        cam = Path(tmp) / "camera.json"
        print("lens", file=sys.stderr)
        data["lens"] = run(
            ["lens", *map(str, photos), "--board", "9x6", "-o", str(cam), "--json"]
        )
        data["lens_file"] = json.loads(cam.read_text()) if cam.exists() else None
        print("photos", file=sys.stderr)
        for name, mode in photo_modes(cam).items():
            for photo in photos:
                key = f"{photo.stem}/{name}"
                data["calibrate"][key] = run(["calibrate", str(photo), *mode, "--json"])
    print("design", file=sys.stderr)
    cameras = {
        "default": [],
        "18mm_4k": ["--lens", "18", "--resolution", "3840x2160"],
        "50mm_apsc": [
            "--lens",
            "50",
            "--sensor-width",
            "23.5",
            "--resolution",
            "6000x4000",
        ],
        "portrait": [
            "--lens",
            "26",
            "--sensor-width",
            "7.6",
            "--resolution",
            "3024x4032",
        ],
        "distance": ["--distance-mm", "400", "--lines", "11"],
        "alpha_beta": ["--alpha", "90", "--beta", "45"],
    }
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in cameras.items():
            path = Path(tmp) / f"{name}.json"
            r = run(["design", *extra, "--out", str(path), "--json"])
            r["file"] = json.loads(path.read_text()) if path.exists() else None
            data["design"][name] = r
    data["theory"] = run(["theory", "--json"])
    if study:
        print("study --quick", file=sys.stderr)
        with tempfile.TemporaryDirectory() as tmp:
            r = run(["study", "--quick", "--out", tmp])
            rep = Path(tmp) / "report.json"
            r["report"] = json.loads(rep.read_text()) if rep.exists() else None
            md = Path(tmp) / "report.md"
            r["report_md_lines"] = md.read_text().count("\n") if md.exists() else None
            data["study_quick"] = r
    out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"captured to {out}", file=sys.stderr)


# --- compare ---


def _walk(a, b, path: str, rtol: float, diffs: list[str]) -> int:
    """Compare recursively; returns the number of numbers compared."""
    if isinstance(a, dict) and isinstance(b, dict):
        n = 0
        for k in sorted(set(a) | set(b)):
            if k in VOLATILE:
                continue
            if k not in a or k not in b:
                diffs.append(f"{path}/{k}: only in {'after' if k in b else 'before'}")
                continue
            n += _walk(a[k], b[k], f"{path}/{k}", rtol, diffs)
        return n
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            diffs.append(f"{path}: length {len(a)} -> {len(b)}")
            return 0
        return sum(
            _walk(x, y, f"{path}[{i}]", rtol, diffs)
            for i, (x, y) in enumerate(zip(a, b, strict=True))
        )
    num = (int, float)
    if isinstance(a, num) and isinstance(b, num) and not isinstance(a, bool):
        if a == b or (math.isnan(a) and math.isnan(b)):
            return 1
        rel = abs(a - b) / max(abs(a), abs(b))
        if rel > rtol:
            diffs.append(f"{path}: {a!r} -> {b!r} (rel {rel:.2e})")
        return 1
    if a != b:
        if (
            isinstance(a, str)
            and isinstance(b, str)
            and (a.startswith(("/tmp", tempfile.gettempdir())) or "/tmp" in a)
        ):
            return 0  # temporary paths differ run to run
        diffs.append(f"{path}: {a!r:.80} -> {b!r:.80}")
    return 0


def compare(before: Path, after: Path, rtol: float) -> tuple[int, list[str]]:
    a = json.loads(before.read_text())
    b = json.loads(after.read_text())
    diffs: list[str] = []
    n = _walk(a, b, "", rtol, diffs)
    return n, diffs


def step_parser(description: str, inputs_help: str):
    """The parser of the three steps, and its capture and compare sub-parsers (for
    a script's own flags)."""
    p = argparse.ArgumentParser(description=description)
    sub = p.add_subparsers(dest="step", required=True)
    folder = "folder of the inputs"
    s = sub.add_parser("inputs", help=inputs_help)
    s.add_argument("--inputs", type=Path, required=True, help=folder)
    cap = sub.add_parser("capture", help="record the outputs")
    cap.add_argument("--inputs", type=Path, required=True, help=folder)
    cap.add_argument("--out", type=Path, required=True, help="the capture (JSON)")
    cmp = sub.add_parser("compare", help="compare two captures")
    cmp.add_argument("before", type=Path, help="capture of the old code")
    cmp.add_argument("after", type=Path, help="capture of the new code")
    cmp.add_argument("--out", type=Path, default=None, help="write the result here")
    return p, cap, cmp


def main(argv=None) -> int:
    p, cap, cmp = step_parser(__doc__.split("\n\n")[0], "render the inputs once")
    cap.add_argument("--no-study", action="store_true", help="leave out study --quick")
    cmp.add_argument(
        "--rtol", type=float, default=1e-9, help="relative tolerance (default 1e-9)"
    )
    args = p.parse_args(argv)
    if args.step == "inputs":
        make_inputs(args.inputs)
        return 0
    if args.step == "capture":
        capture(args.inputs, args.out, study=not args.no_study)
        return 0
    n, diffs = compare(args.before, args.after, args.rtol)
    lines = [
        f"compared {n} numbers and every string/flag of {args.before.name} and "
        f"{args.after.name} (relative tolerance {args.rtol:g}; timings, dates, "
        f"paths and provenance left out by key)",
        f"differences: {len(diffs)}",
        *diffs,
    ]
    return write_result(lines, args.out, bool(diffs))


def write_result(lines: list[str], out: Path | None, failed: bool) -> int:
    """Print the result (and write it to ``out``); the exit code."""
    text = "\n".join(lines) + "\n"
    if out:
        out.write_text(text)
    print(text, end="")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
