"""Before/after proof that a behaviour-preserving change keeps every output of every
command: numbers, strings, exit codes and every file written.

Three steps, each through the ``focalgrid`` command next to the Python that runs
this script (run it with the old tree's ``.venv/bin/python`` for the "before"
capture and with the new tree's for the "after" one, so that each drives its own
tree whatever the package's inside looks like)::

    python scripts/compare_refactor.py inputs --inputs DIR   # renders, designs, once
    OLD/.venv/bin/python scripts/compare_refactor.py capture --inputs DIR --out b.json
    ... change the code ...
    NEW/.venv/bin/python scripts/compare_refactor.py capture --inputs DIR --out a.json
    python scripts/compare_refactor.py compare b.json a.json --out result.md

``capture`` runs (``--only SECTION,...`` picks some):

- ``design``: ``focalgrid design`` for several cameras, processes and the optics
  options, with ``--out``, ``--json``, ``--plot`` and the text output;
- ``theory``: ``--json``, the text and ``--plot`` (every figure file);
- ``calibrate``: one view at a time on the Blender renders, a synthetic board and
  every real photo in each distortion mode, in JSON and as text, with ``--overlay``
  (the PNG's bytes and decoded pixels) and ``--export`` in every format (the files'
  text);
- ``calibrate_views``: several views, the principal point, ``--per-frame`` on an
  image sequence and a video;
- ``lens``: ``focalgrid lens`` with ``-o``, ``--json`` and every ``--export``;
- ``fabricate``: :data:`FABRICATE_CASES` (four designs, every format, ``--process``,
  ``--adapt``, ``--bed``, ``--svg-tiles``, ``--assembly``, ``--overwrite``, refused
  input) and every file written: its SHA-256 as written and with the fields that
  differ run to run masked (:data:`MASKS`, plus the order of the STEP colour blocks
  and of the DXF CLASSES records; ``tests/scripts/test_compare_refactor.py`` checks
  that the masks hide nothing else);
- ``verify``: two small Blender renders through ``focalgrid verify --json``;
- ``refusals``: input every command refuses (exit code and message).

``compare`` walks the two captures and lists, at tolerance 0, every number, string,
flag, exit code and file hash that differs; timing, date and provenance fields are
left out by name (:data:`VOLATILE`) and a traceback is compared by its last line.
"""

from __future__ import annotations

import argparse
import hashlib
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import zipfile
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
    "design_seconds",
    "lens_seconds",
}

#: Per file type, the fields that change from run to run (a timestamp or an id),
#: as (regex, replacement) applied to the bytes before hashing.
MASKS: dict[str, list[tuple[bytes, bytes]]] = {
    # ISO 10303-21 header: FILE_NAME(name, time_stamp, ...)
    ".step": [(rb"(FILE_NAME\('[^']*',')[0-9T:\-]+(')", rb"\1<time>\2")],
    # PDF document information and trailer
    ".pdf": [
        (rb"/CreationDate \(D:[^)]*\)", rb"/CreationDate (<time>)"),
        (rb"/ModDate \(D:[^)]*\)", rb"/ModDate (<time>)"),
        (rb"/ID \[\s*<[0-9a-fA-F]*>\s*<[0-9a-fA-F]*>\s*\]", rb"/ID [<id>]"),
    ],
    # DXF header variables: creation/update times and the drawing's GUIDs
    ".dxf": [
        (
            rb"(\$(?:TDCREATE|TDUCREATE|TDUPDATE|TDUUPDATE|TDINDWG|TDUSRTIMER)"
            rb"\r?\n *40\r?\n)[^\r\n]*",
            rb"\1<time>",
        ),
        (rb"(\$(?:FINGERPRINTGUID|VERSIONGUID)\r?\n *2\r?\n)[^\r\n]*", rb"\1<id>"),
        # ezdxf's own metadata: "<version> @ <time written>"
        (rb"([0-9.]+ @ )[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9:.]+\+00:00", rb"\1<time>"),
    ],
    # matplotlib's SVG: the date it was written and ids from a random salt
    ".svg": [
        (rb"<dc:date>[^<]*</dc:date>", rb"<dc:date><time></dc:date>"),
        (rb"\b([mp])[0-9a-f]{10}\b", rb"\1<id>"),
    ],
    # 3MF: a zip (fixed member dates) whose model gives every object a random UUID;
    # masked inside the unpacked members (see :func:`mask_bytes`)
    ".3mf": [(rb'(UUID=")[0-9a-fA-F-]+(")', rb"\1<id>\2")],
}

#: stderr lines that are timings or the machine's font set-up, not behaviour.
STDERR_MASKS = [
    (re.compile(r"done in [0-9.]+ s"), "done in <t> s"),
    (re.compile(r"\b[0-9]+(\.[0-9]+)? s\b(?= *(\)|$|,|;))"), "<t> s"),
]
STDERR_DROP = re.compile(r"^(Fontconfig |Warning: .*EGL|EGL|libEGL|MESA)")
#: A traceback is compared by its last line (the exception): its frames name the
#: tree's files and line numbers, which a refactoring moves.
TRACEBACK = "Traceback (most recent call last):"


def focalgrid() -> str:
    """The ``focalgrid`` command of the Python that runs this script."""
    exe = Path(sys.executable).with_name("focalgrid")
    return str(exe) if exe.exists() else "focalgrid"


def run(args: list[str], *, cwd: Path | None = None) -> dict:
    """``focalgrid ARGS``: exit code, stdout (JSON if it is one object, else its
    lines) and stderr (masked, line by line)."""
    t0 = time.perf_counter()
    p = subprocess.run(
        [focalgrid(), *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env={**os.environ, "PYTHONUTF8": "1"},
    )
    out: dict = {"args": [_relative_arg(a) for a in args], "returncode": p.returncode}
    try:
        out["json"] = json.loads(p.stdout) if p.stdout.strip() else None
    except json.JSONDecodeError:
        out["stdout"] = p.stdout.splitlines()
    out["stderr"] = mask_stderr(p.stderr)
    print(
        f"  [{time.perf_counter() - t0:5.1f} s] rc={p.returncode} "
        f"focalgrid {' '.join(out['args'])[:110]}",
        file=sys.stderr,
    )
    return out


def _relative_arg(arg: str) -> str:
    """An argument with the temporary and input folders' paths cut to file names
    (they differ run to run and tree to tree)."""
    return re.sub(r"(/[^\s,=:@]+)+/", "", arg) if "/" in arg else arg


def mask_stderr(text: str) -> list[str]:
    """stderr without timings and the machine's chatter; a traceback as its last
    line."""
    head, tb, rest = text.partition(TRACEBACK)
    if tb:
        text = head + tb + " ...\n" + (rest.strip().splitlines() or [""])[-1]
    lines = []
    for line in text.splitlines():
        if STDERR_DROP.match(line):
            continue
        for pat, rep in STDERR_MASKS:
            line = pat.sub(rep, line)
        lines.append(_relative_arg(line))
    return lines


def png_record(path: Path) -> dict | None:
    """A PNG's bytes and decoded pixels, hashed."""
    if not path.is_file():
        return None
    import cv2
    import numpy as np

    data = path.read_bytes()
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    return {
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "sha256_masked": hashlib.sha256(mask_bytes(path.name, data)).hexdigest(),
        "masked_fields": False,
        "pixels_sha256": None if img is None else hashlib.sha256(img).hexdigest(),
        "shape": None if img is None else list(img.shape),
    }


def text_record(path: Path) -> list[str] | None:
    """A text file's lines (None if it was not written)."""
    return path.read_text().splitlines() if path.is_file() else None


def folder_records(folder: Path) -> dict:
    """Every file of a folder (recursively), by relative path."""
    if not folder.is_dir():
        return {}
    return {
        str(f.relative_to(folder)): file_record(f)
        for f in sorted(folder.rglob("*"))
        if f.is_file()
    }


# --- inputs (made once, with this tree; both captures read them) ---

CHECKERBOARD_RENDER = """
import sys
from focalgrid.addon import checkerboard as cb
build, Params = cb.build_checkerboard, cb.CheckerboardParams
from focalgrid.addon import render as rnd, scene as rig
from focalgrid.addon.verify import VerifyParams, setup_scene
sc = setup_scene(VerifyParams(lens_mm=35.0, sensor_width_mm=36.0,
                              resolution=(1920, 1080)))
truth = rig.scene_intrinsics(sc).camera()
build(sc, truth, Params(width_mm=300.0, tilt_deg=45.0))
rnd.configure_render(sc, rnd.RenderParams(samples=32))
rnd.render_to_file(sc, sys.argv[1])
"""

SYNTHETIC_BOARD = """
import sys, cv2, numpy as np
from focalgrid.calib.camera import Camera
from focalgrid.calib.synth import render_checkerboard
sc = render_checkerboard(Camera(900.0, 960, 720), rows=7, cols=9, square_mm=25.0,
    distance_mm=450.0, noise=0.02, blur_px=0.5, rng=np.random.default_rng(1),
    angle_deg=90.0, beta_deg=45.0, board_yaw_deg=30.0, roll_deg=0.0)
img = np.clip(np.asarray(sc.image, float) * (255 if sc.image.max() <= 1 else 1), 0, 255)
cv2.imwrite(sys.argv[1], img.astype(np.uint8))
"""

SHIFTED = """
import sys, cv2, numpy as np
sys.path.insert(0, sys.argv[1])
from shifted_views import shifted_renders
out, seed = sys.argv[2], int(sys.argv[4])
rolls = [float(r) for r in sys.argv[3].split(',')]
_, images = shifted_renders(rolls, seed=seed)
for k, (roll, img) in enumerate(zip(rolls, images)):
    img = np.clip(np.asarray(img, float) * (255 if img.max() <= 1 else 1), 0, 255)
    cv2.imwrite(f"{out}_{k}_roll{roll:g}.png", img.astype(np.uint8))
"""

#: Synthetic shifted views (tests/shifted_views.py): name -> (rolls, seed).
VIEW_SETS = {"rolled": ("0,60,120", 11), "same_roll": ("30,30,30", 21)}

#: name -> ``focalgrid design`` arguments of the designs the captures read.
DESIGNS = {
    "default": [],
    "18mm_4k": ["--lens", "18", "--resolution", "3840x2160"],
    "distance": ["--distance-mm", "400", "--lines", "11"],
    "alpha_beta": ["--alpha", "90", "--beta", "45"],
}


def make_inputs(folder: Path) -> None:
    """Renders, designs, synthetic views, a video and a camera file (``focalgrid
    lens`` on the real photos); files already there are kept."""
    import cv2

    folder.mkdir(parents=True, exist_ok=True)
    grid = folder / "grid_default.png"
    if not grid.exists():
        with tempfile.TemporaryDirectory() as tmp:
            r = run(["verify", "--out", tmp, "--json"])
            if r["returncode"] not in (0, 1):
                raise SystemExit(f"verify failed: {r}")
            shutil.copy(Path(tmp) / "render.png", grid)
    board = folder / "checkerboard_45.png"
    if not board.exists():
        subprocess.run(
            [sys.executable, "-c", CHECKERBOARD_RENDER, str(board)], check=True
        )
    turned = folder / "checkerboard_45_turned30.png"
    if not turned.exists():
        # The builder tilts the board about its rows (rows horizontal in the image,
        # a pose the two-family method refuses); turned 30 degrees about the image
        # centre, the principal point stays where it was.
        img = cv2.imread(str(board), cv2.IMREAD_UNCHANGED)
        h, w = img.shape[:2]
        rot = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), 30.0, 1.0)
        cv2.imwrite(
            str(turned), cv2.warpAffine(img, rot, (w, h), flags=cv2.INTER_CUBIC)
        )
    synth = folder / "checkerboard_synthetic_yaw30.png"
    if not synth.exists():
        subprocess.run([sys.executable, "-c", SYNTHETIC_BOARD, str(synth)], check=True)
    for name, extra in DESIGNS.items():
        path = folder / f"design_{name}.json"
        if (
            not path.exists()
            and run(["design", *extra, "--out", str(path)])["returncode"]
        ):
            raise SystemExit(f"design {name} failed")
    for name, (rolls, seed) in VIEW_SETS.items():
        if not list(folder.glob(f"{name}_*.png")):
            args = [str(ROOT / "tests"), str(folder / name), rolls, str(seed)]
            subprocess.run([sys.executable, "-c", SHIFTED, *args], check=True)
    video = folder / "rolled.avi"
    if not video.exists():
        frames = [cv2.imread(str(p)) for p in sorted(folder.glob("rolled_*.png"))]
        h, w = frames[0].shape[:2]
        vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 10, (w, h))
        for f in frames + frames[::-1]:
            vw.write(f)
        vw.release()
    camera = folder / "camera.json"
    if not camera.exists():
        photos = sorted(map(str, PHOTOS.glob("left*.jpg")))
        r = run(["lens", *photos, "--board", "9x6", "-o", str(camera), "--quiet"])
        if r["returncode"]:
            raise SystemExit(f"lens failed: {r}")
    sums = "".join(
        f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}\n"
        for p in sorted(folder.iterdir())
        if p.is_file() and p.name != "SHA256SUMS"
    )
    (folder / "SHA256SUMS").write_text(sums)
    print(f"inputs written to {folder}", file=sys.stderr)


# --- design and theory ---

#: name -> ``focalgrid design`` arguments.
DESIGN_CASES = {
    **DESIGNS,
    "50mm_apsc": [
        "--lens",
        "50",
        "--sensor-width",
        "23.5",
        "--resolution",
        "6000x4000",
    ],
    "portrait": ["--lens", "26", "--sensor-width", "7.6", "--resolution", "3024x4032"],
    "vertical_fit": ["--sensor-fit", "VERTICAL", "--sensor-height", "24"],
    "focal_px_pp": ["--focal-px", "1500", "--principal-point", "1000,500"],
    "plate_width": ["--plate-width-mm", "200", "--stroke-width-px", "3"],
    "f_number": ["--f-number", "8"],
    "f_number_wide": ["--f-number", "2.8", "--focus-mm", "220"],
    "optimize_optics": ["--f-number", "4", "--optimize-for-optics"],
    "fdm_plate": ["--process", "fdm", "--adapt", "plate"],
    "fdm_strokes": ["--process", "fdm", "--nozzle-mm", "0.6", "--adapt", "strokes"],
    "laser": ["--process", "laser", "--kerf-mm", "0.1"],
    "print_dpi": ["--process", "print", "--dpi", "600", "--kappa", "0.1"],
    "refuse_fdm": ["--process", "fdm"],
    "refuse_resolution": ["--resolution", "0x0"],
}


def capture_design(inputs: Path) -> dict:
    data = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, extra in DESIGN_CASES.items():
            out, plot = Path(tmp) / f"{name}.json", Path(tmp) / f"{name}.png"
            r = run(["design", *extra, "--out", str(out), "--plot", str(plot)])
            r["file"] = json.loads(out.read_text()) if out.exists() else None
            r["plot"] = png_record(plot)
            r["as_json"] = run(["design", *extra, "--json"]).get("json")
            data[name] = r
    return data


def capture_theory(inputs: Path) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        plot = run(["theory", "--plot", str(Path(tmp) / "fig")])
        plot["files"] = folder_records(Path(tmp) / "fig")
    return {"json": run(["theory", "--json"]), "text": run(["theory"]), "plot": plot}


# --- calibrate, one view ---


def photo_modes(camera_file: Path) -> dict[str, list[str]]:
    """name -> ``focalgrid calibrate`` arguments for the real photos."""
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
            *("--target", "checkerboard", "--angle", "90", *pp),
            f"--distortion={REF_DISTORTION}",
        ],
    }


#: ``--export`` formats (cli.exporting.FORMATS).
EXPORT_FORMATS = ("opencv", "ros", "colmap", "kalibr", "json", "blender")


def calibrate_with_files(args: list[str], *, exports: bool = True) -> dict:
    """``focalgrid calibrate ARGS --overlay o.png [--export F=…]`` with the files."""
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        extra = ["--overlay", str(t / "overlay.png")]
        if exports:
            for fmt in EXPORT_FORMATS:
                extra += ["--export", f"{fmt}={t / ('export_' + fmt)}"]
        r = run(["calibrate", *args, *extra])
        r["overlay"] = png_record(t / "overlay.png")
        r["exports"] = {f: text_record(t / f"export_{f}") for f in EXPORT_FORMATS}
    return r


def capture_calibrate(inputs: Path) -> dict:
    grid = str(inputs / "grid_default.png")
    board = str(inputs / "checkerboard_45.png")
    turned = str(inputs / "checkerboard_45_turned30.png")
    synth = str(inputs / "checkerboard_synthetic_yaw30.png")
    camera = inputs / "camera.json"
    cases: dict[str, list[str]] = {
        "grid_default": [grid],
        "grid_default_residual": [grid, "--kappa", "residual"],
        "grid_default_half_width": [grid, "--kappa", "half-width"],
        "grid_default_conf90": [grid, "--confidence", "0.9", "--sensor-width", "36"],
        "grid_estimate_k1": [grid, "--estimate-distortion", "k1"],
        "grid_distortion_at_f": [grid, "--distortion", "0.01,0,0,0,0@1866.67"],
        "grid_pp": [grid, "--principal-point", "960,540"],
        "checkerboard_45_edges": [board, "--target", "checkerboard", "--angle", "90"],
        "checkerboard_45_board": [board, "--board", "9x6", "--angle", "90"],
        "turned30_edges": [turned, "--target", "checkerboard", "--angle", "90"],
        "turned30_board": [turned, "--board", "9x6", "--angle", "90"],
        "turned30_board_cell": [turned, "--board", "9x6", "--cell", "1,1.003"],
        "synthetic_edges": [synth, "--target", "checkerboard", "--angle", "90"],
        "synthetic_board": [synth, "--board", "8x6", "--angle", "90"],
    }
    data: dict = {"json": {}, "text": {}, "files": {}}
    for name, args in cases.items():
        data["json"][name] = run(["calibrate", *args, "--json"])
        data["text"][name] = run(["calibrate", *args])
    for name in ("grid_default", "grid_estimate_k1", "turned30_board"):
        data["files"][name] = calibrate_with_files(cases[name])
    photos = sorted(PHOTOS.glob("left*.jpg"))
    for mode, args in photo_modes(camera).items():
        for photo in photos:
            key = f"{photo.stem}/{mode}"
            data["json"][key] = run(["calibrate", str(photo), *args, "--json"])
    left05 = str(PHOTOS / "left05.jpg")
    for mode in ("reference", "k1", "camera_file", "no_board_reference"):
        data["text"][f"left05/{mode}"] = run(
            ["calibrate", left05, *photo_modes(camera)[mode]]
        )
        data["files"][f"left05/{mode}"] = calibrate_with_files(
            [left05, *photo_modes(camera)[mode]]
        )
    return data


# --- lens ---


def capture_lens(inputs: Path) -> dict:
    photos = sorted(map(str, PHOTOS.glob("left*.jpg")))
    data = {}
    for name, extra in {"default": [], "fix_k3": ["--fix-k3"]}.items():
        with tempfile.TemporaryDirectory() as tmp:
            t = Path(tmp)
            exp = []
            for fmt in EXPORT_FORMATS:
                if not (fmt == "kalibr" and not extra):
                    exp += ["--export", f"{fmt}={t / ('export_' + fmt)}"]
            r = run(
                ["lens", *photos, *extra, "-o", str(t / "cam.json"), "--json", *exp]
            )
            r["file"] = text_record(t / "cam.json")
            r["exports"] = {f: text_record(t / f"export_{f}") for f in EXPORT_FORMATS}
            data[name] = r
    data["refuse_kalibr_k3"] = run(
        ["lens", *photos, "--quiet", "--export", "kalibr=/nonexistent/k.yaml"]
    )
    data["refuse_two_photos"] = run(["lens", *photos[:2], "--quiet"])
    return data


# --- verify ---

VERIFY_CASES = {
    "small": ["--resolution", "480x270", "--samples", "4"],
    "small_shift": [
        *("--resolution", "480x360", "--samples", "4", "--lens", "50"),
        *("--shift-x", "0.04", "--shift-y", "-0.02", "--seed", "3"),
    ],
}


def capture_verify(inputs: Path) -> dict:
    data = {}
    for name, extra in VERIFY_CASES.items():
        with tempfile.TemporaryDirectory() as tmp:
            r = run(["verify", *extra, "--out", tmp, "--json"])
            r["render"] = png_record(Path(tmp) / "render.png")
            data[name] = r
    return data


# --- refusals ---

REFUSALS = {
    "calibrate_missing": ["calibrate", "/nonexistent.png"],
    "calibrate_bad_angle": ["calibrate", "IN/grid_default.png", "--angle", "200"],
    "calibrate_board_bad": ["calibrate", "IN/grid_default.png", "--board", "2x"],
    "calibrate_both_distortions": [
        *("calibrate", "IN/grid_default.png", "--distortion", "0.1"),
        *("--estimate-distortion", "k1"),
    ],
    "calibrate_white": ["calibrate", "IN/white.png"],
    "design_bad_lens": ["design", "--lens", "-3"],
    "fabricate_missing_design": ["fabricate", "--design", "/nonexistent.json"],
    "lens_one_photo": ["lens", str(PHOTOS / "left01.jpg")],
    "unknown_command": ["frobnicate"],
}


def capture_refusals(inputs: Path) -> dict:
    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        import cv2

        cv2.imwrite(str(Path(tmp) / "white.png"), np.full((200, 300), 255, np.uint8))
        shutil.copy(inputs / "grid_default.png", Path(tmp) / "grid_default.png")
        data = {}
        for name, args in REFUSALS.items():
            args = [a.replace("IN/", tmp + "/") for a in args]
            data[name] = run(args)
    return data


def mask_bytes(name: str, data: bytes) -> bytes:
    """``data`` with the run-to-run fields of its file type (:data:`MASKS`) masked."""
    if name.endswith(".json"):
        doc = json.loads(data)
        if isinstance(doc, dict):
            doc.pop("seconds", None)  # fabrication.json: timings
        return json.dumps(doc, indent=1, sort_keys=True).encode()
    suffix = Path(name).suffix
    if suffix == ".step":
        return _canonical_step(_sub(suffix, data))
    if suffix == ".dxf":
        return _sorted_dxf_classes(_sub(suffix, data))
    if suffix == ".3mf":
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            members = [(i.filename, z.read(i)) for i in z.infolist()]
        return b"".join(
            n.encode() + b"\0" + _sub(suffix, d) + b"\0" for n, d in members
        )
    return _sub(suffix, data)


#: The entity that opens each colour block of a STEP file.
PRESENTATION = "MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION"


def _canonical_step(data: bytes) -> bytes:
    """The STEP file with its colour blocks in a fixed order.

    OpenCASCADE writes the presentation blocks (one per coloured body: the
    ``MECHANICAL_DESIGN_GEOMETRIC_PRESENTATION_REPRESENTATION`` and the styles
    after it) in an order that changes from run to run of the same code. Each
    block's own entity numbers are made relative to its first one, the blocks
    sorted; everything else is kept as written."""
    text = data.decode("latin-1")
    head, sep, rest = text.partition("DATA;\n")
    body, end, tail = rest.rpartition("ENDSEC;")
    entities = re.split(r"(?m)^(?=#\d+ = )", body)
    starts = [
        i
        for i, e in enumerate(entities)
        if e.split("=", 1)[-1].strip().startswith(PRESENTATION)
    ]
    if not starts:
        return data
    blocks = [
        entities[a:b] for a, b in zip(starts, [*starts[1:], len(entities)], strict=True)
    ]
    canon = sorted(_relative(block) for block in blocks)
    kept = "".join(entities[: starts[0]])
    return (head + sep + kept + "".join(canon) + end + tail).encode("latin-1")


def _relative(block: list[str]) -> str:
    """The block's text with its own entity numbers as offsets from its first."""
    ids = [int(re.match(r"#(\d+)", e).group(1)) for e in block]
    lo, hi = ids[0], ids[-1]

    def rel(m):
        k = int(m.group(1))
        return f"#@{k - lo}" if lo <= k <= hi else m.group(0)

    return re.sub(r"#(\d+)", rel, "".join(block))


def _sorted_dxf_classes(data: bytes) -> bytes:
    """The DXF file with the records of its CLASSES section sorted: ezdxf writes
    them in an order that changes from run to run (a set)."""
    m = re.search(rb"\n *2\r?\nCLASSES\r?\n(.*?)( *0\r?\nENDSEC)", data, re.S)
    if not m:
        return data
    records = re.split(rb"(?= *0\r?\nCLASS\r?\n)", m.group(1))
    return data[: m.start(1)] + b"".join(sorted(records)) + data[m.end(1) :]


def _sub(suffix: str, data: bytes) -> bytes:
    for pat, rep in MASKS.get(suffix, []):
        data = re.sub(pat, rep, data)
    return data


def file_record(path: Path) -> dict:
    data = path.read_bytes()
    masked = mask_bytes(path.name, data)
    rec = {
        "bytes": len(data),
        "sha256": hashlib.sha256(data).hexdigest(),
        "sha256_masked": hashlib.sha256(masked).hexdigest(),
        "masked_fields": masked != data,
    }
    if path.name == "fabrication.json":
        rec["json"] = json.loads(masked)
    return rec


# --- fabricate ---

#: name -> (design, arguments). Light formats where the option does not reach the
#: solids, so that the capture takes minutes, not an hour.
FABRICATE_CASES: dict[str, tuple[str, str]] = {
    "default_all": ("default", ""),
    # all formats but 3MF (its mesh is refused for this design: see alpha_beta)
    "18mm_4k_options": (
        "18mm_4k",
        "--formats step,stl,svg,dxf,pdf --material-mm 4 --kerf-mm 0.2 --sheet 800x500",
    ),
    "distance_2d_letter": ("distance", "--formats svg,dxf,pdf --page letter"),
    "alpha_beta_3mf_svg": ("alpha_beta", "--formats 3mf,svg"),
    "bed_default": ("default", "--bed --formats step,stl"),
    "bed_150": ("alpha_beta", "--bed 150x150 --formats stl"),
    "svg_tiles_letter": ("default", "--svg-tiles --page letter --formats svg"),
    "assembly": ("default", "--assembly --formats pdf"),
    "assembly_bed": ("distance", "--assembly --bed 180x180 --formats dxf"),
    "fdm_adapt_strokes": ("default", "--process fdm --adapt strokes --formats stl,pdf"),
    "fdm_adapt_plate": ("default", "--process fdm --adapt plate --formats svg"),
    "laser": ("default", "--process laser --formats svg,dxf"),
    "print_adapt_strokes": (
        "18mm_4k",
        "--process print --dpi 100 --adapt strokes --formats svg,pdf",
    ),
    "quiet_svg": ("default", "--quiet --formats svg"),
    # refused input: one line, exit 2, nothing written
    "refuse_fdm_narrow": ("default", "--process fdm --formats svg"),
    "refuse_adapt_alone": ("default", "--adapt plate --formats svg"),
    "refuse_material_thick": ("default", "--material-mm 30 --formats svg"),
    "refuse_kerf": ("default", "--kerf-mm 2 --formats svg"),
    "thin_material_wide_kerf": (
        "default",
        "--material-mm 1 --kerf-mm 0.45 --formats dxf",
    ),
    "thick_material": ("default", "--material-mm 7 --formats svg"),
    "refuse_sheet": ("default", "--sheet 100x100 --formats dxf"),
    "refuse_bed": ("default", "--bed 20x20 --formats stl"),
    "refuse_format": ("default", "--formats svg,obj"),
}


#: Where ``capture --keep DIR`` copies every case's files (None: not kept).
KEEP: list[Path] = []


def _keep(name: str, out: Path) -> None:
    if KEEP and out.is_dir():
        shutil.copytree(out, KEEP[0] / name, dirs_exist_ok=True)


FABRICATE = "fabricate --design design.json --out out".split()


def fabricate_case(inputs: Path, name: str, design: str, extra: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp) / "design.json"
        d.write_bytes((inputs / f"design_{design}.json").read_bytes())
        r = run([*FABRICATE, *extra.split()], cwd=Path(tmp))
        out = Path(tmp) / "out"
        files = sorted(out.iterdir()) if out.is_dir() else []
        r["files"] = {f.name: file_record(f) for f in files}
        _keep(name, out)
        # a temporary directory left behind would show here
        r["left_beside"] = sorted(
            p.name for p in Path(tmp).iterdir() if p.name not in ("design.json", "out")
        )
        return r


def overwrite_case(inputs: Path) -> dict:
    """Written once, then refused without ``--overwrite``, then replaced with it."""
    with tempfile.TemporaryDirectory() as tmp:
        design = (inputs / "design_default.json").read_bytes()
        (Path(tmp) / "design.json").write_bytes(design)
        args = [*FABRICATE, "--formats", "svg"]
        runs = [run(a, cwd=Path(tmp)) for a in (args, args, [*args, "--overwrite"])]
        out = Path(tmp) / "out"
        runs[-1]["files"] = {f.name: file_record(f) for f in sorted(out.iterdir())}
        return {"first": runs[0], "clash": runs[1], "overwrite": runs[2]}


def capture_fabricate(inputs: Path) -> dict:
    data = {}
    for name, (design, extra) in FABRICATE_CASES.items():
        print(f"fabricate {name}", file=sys.stderr)
        data[name] = fabricate_case(inputs, name, design, extra)
    data["overwrite"] = overwrite_case(inputs)
    return data


# --- calibrate (several views) ---


def calibrate_cases(inputs: Path) -> dict[str, list[str]]:
    """name -> arguments of ``focalgrid calibrate`` (each ends in ``--json``)."""
    rolled = sorted(map(str, inputs.glob("rolled_*.png")))
    same = sorted(map(str, inputs.glob("same_roll_*.png")))
    photos = sorted(map(str, PHOTOS.glob("left*.jpg")))
    camera = inputs / "camera.json"
    tilted = [str(PHOTOS / f"left{k}.jpg") for k in "02 05 06 08 09 11 13".split()]
    dist = f"--distortion={REF_DISTORTION}"
    board = ["--board", "9x6", "--angle", "90", dist]
    pp = ["--principal-point", REF_PP]
    estimate = ["--principal-point", "estimate"]
    return {
        "shifted_rolled": [*rolled],
        "shifted_rolled_pp": [*rolled, *estimate],
        "shifted_rolled_pp_conf90": [*rolled, *estimate, "--confidence", "0.9"],
        "shifted_rolled_pinhole": [*rolled, "--no-estimate-distortion"],
        "shifted_two_pp": [*rolled[:2], *estimate],
        "shifted_two": [*rolled[:2]],
        "shifted_same_roll": [*same],
        "shifted_same_roll_pp": [*same, *estimate],
        "shifted_all_six_pp": [*rolled, *same, *estimate],
        "photos_tilted_reference": [*tilted, *board, *pp],
        "photos_all_reference": [*photos, *board, *pp],
        "photos_tilted_pp": [*tilted, *board, *estimate],
        "photos_tilted_camera_file": [
            *tilted,
            *("--board", "9x6", "--angle", "90", "--camera-file", str(camera)),
        ],
        "photos_tilted_edges_camera_file": [
            *tilted,
            *(
                "--target",
                "checkerboard",
                "--angle",
                "90",
                "--camera-file",
                str(camera),
            ),
        ],
        "photos_tilted_edges": [
            *tilted,
            *("--target", "checkerboard", "--angle", "90", dist, *pp),
        ],
    }


def capture_calibrate_views(inputs: Path) -> dict:
    data = {}
    for name, args in calibrate_cases(inputs).items():
        print(f"calibrate {name}", file=sys.stderr)
        data[name] = run(["calibrate", *args, "--json"])
    rolled = sorted(map(str, inputs.glob("rolled_*.png")))
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "frames.csv"
        frames = {"frames": [], "frames_constant": ["--constant-focal"]}
        for name, extra in frames.items():
            print(f"calibrate {name}", file=sys.stderr)
            args = ["calibrate", *rolled, "--per-frame", csv.name, *extra, "--json"]
            r = run(args, cwd=Path(tmp))
            r["per_frame_csv"] = csv.read_text().splitlines() if csv.exists() else None
            data[name] = r
        video = str(inputs / "rolled.avi")
        for name, extra in {"video": [], "video_stream": ["--stream"]}.items():
            args = ["calibrate", video, "--per-frame", csv.name, *extra, "--json"]
            r = run(args, cwd=Path(tmp))
            r["per_frame_csv"] = csv.read_text().splitlines() if csv.exists() else None
            data[name] = r
    return data


# --- compare ---


def count_files(capture_: dict) -> tuple[int, int]:
    """(files recorded, of which with masked fields) in a capture."""
    n = masked = 0

    def walk(node):
        nonlocal n, masked
        if isinstance(node, dict):
            if "sha256_masked" in node:
                n += 1
                masked += bool(node["masked_fields"])
                return
            for v in node.values():
                walk(v)

    walk(capture_)
    return n, masked


def raw_differences(before: dict, after: dict, path: str = "") -> list[str]:
    """Files whose bytes differ as written (only the masked fields may)."""
    out = []
    if isinstance(before, dict) and isinstance(after, dict):
        if "sha256" in before and "sha256" in after:
            return [path] if before["sha256"] != after["sha256"] else []
        for k in sorted(set(before) & set(after)):
            out += raw_differences(before[k], after[k], f"{path}/{k}")
    return out


#: A file's hash and size as written (differ when a masked field does).
AS_WRITTEN = {"sha256", "bytes"}


def _without_raw_hashes(node):
    """The capture without the as-written hashes (their masked twins stay)."""
    if isinstance(node, dict):
        return {
            k: _without_raw_hashes(v) for k, v in node.items() if k not in AS_WRITTEN
        }
    if isinstance(node, list):
        return [_without_raw_hashes(v) for v in node]
    return node


def compare(before: dict, after: dict) -> tuple[int, list[str]]:
    """Numbers compared and the differences, at tolerance 0."""
    diffs: list[str] = []
    a, b = _without_raw_hashes(before), _without_raw_hashes(after)
    return _walk(a, b, "", 0.0, diffs), diffs


#: Run-to-run strings: temporary folders, and the clock Blender prints.
RUN_TO_RUN = [
    (re.compile(r"/tmp/tmp[A-Za-z0-9_]+"), "<tmp>"),
    (re.compile(r"^tmp[A-Za-z0-9_]{8}$"), "<tmp>"),
    (re.compile(r"^\d\d:\d\d\.\d+ "), "<clock> "),
]


def _normal(v: str) -> str:
    for pat, rep in RUN_TO_RUN:
        v = pat.sub(rep, v)
    return v


def _json_after_lines(lines: list[str]):
    """Text lines that end in a JSON object (a command that prints a log line
    before its ``--json``): (the lines before it, the object), or None."""
    for i, line in enumerate(lines):
        if line == "{":
            try:
                return lines[:i], json.loads("\n".join(lines[i:]))
            except json.JSONDecodeError:
                return None
    return None


def _walk(a, b, path: str, rtol: float, diffs: list[str]) -> int:
    """Compare recursively; returns the number of numbers compared."""
    if isinstance(a, list) and isinstance(b, list) and a and b:
        if all(isinstance(x, str) for x in a + b):
            ja, jb = _json_after_lines(a), _json_after_lines(b)
            if ja is not None and jb is not None:
                return _walk(list(ja), list(jb), path, rtol, diffs)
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
    if isinstance(a, str) and isinstance(b, str) and _normal(a) == _normal(b):
        return 0
    if a != b:
        diffs.append(f"{path}: {a!r:.100} -> {b!r:.100}")
    return 0


SECTIONS = {
    "design": capture_design,
    "theory": capture_theory,
    "calibrate": capture_calibrate,
    "calibrate_views": capture_calibrate_views,
    "lens": capture_lens,
    "fabricate": capture_fabricate,
    "verify": capture_verify,
    "refusals": capture_refusals,
}


def capture(inputs: Path, out: Path, only: list[str]) -> None:
    data: dict = {}
    for name in only or SECTIONS:
        print(f"== {name}", file=sys.stderr)
        data[name] = SECTIONS[name](inputs)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"captured to {out}", file=sys.stderr)


def write_result(lines: list[str], out: Path | None, failed: bool) -> int:
    """Print the result (and write it to ``out``); the exit code."""
    text = "\n".join(lines) + "\n"
    if out:
        out.write_text(text)
    print(text, end="")
    return 1 if failed else 0


def _load(path: Path) -> dict:
    """A capture, plain or gzipped (``.json.gz``, as committed)."""
    import gzip

    data = path.read_bytes()
    return json.loads(gzip.decompress(data) if path.suffix == ".gz" else data)


def _sections(text: str) -> list[str]:
    names = [s for s in text.split(",") if s]
    bad = sorted(set(names) - set(SECTIONS))
    if bad:
        raise argparse.ArgumentTypeError(
            f"unknown section {', '.join(bad)}; choose from {', '.join(SECTIONS)}"
        )
    return names


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = p.add_subparsers(dest="step", required=True)
    folder = "folder of the inputs"
    s = sub.add_parser("inputs", help="render and write the inputs, once")
    s.add_argument("--inputs", type=Path, required=True, help=folder)
    cap = sub.add_parser("capture", help="record the outputs")
    cap.add_argument("--inputs", type=Path, required=True, help=folder)
    cap.add_argument("--out", type=Path, required=True, help="the capture (JSON)")
    cap.add_argument(
        "--only",
        type=_sections,
        default=[],
        help=f"comma-separated sections (default all: {','.join(SECTIONS)})",
    )
    cap.add_argument(
        "--keep", type=Path, default=None, help="copy fabricated files here"
    )
    cmp = sub.add_parser("compare", help="compare two captures")
    cmp.add_argument("before", type=Path, help="capture of the old code")
    cmp.add_argument("after", type=Path, help="capture of the new code")
    cmp.add_argument("--out", type=Path, default=None, help="write the result here")
    args = p.parse_args(argv)
    if args.step == "inputs":
        make_inputs(args.inputs)
        return 0
    if args.step == "capture":
        KEEP[:] = [args.keep] if args.keep else []
        capture(args.inputs, args.out, args.only)
        return 0
    before, after = _load(args.before), _load(args.after)
    n, diffs = compare(before, after)
    files, masked = count_files(before)
    raw = raw_differences(before, after)
    lines = [
        f"compared {n} numbers, every string, flag and exit code, and {files} files "
        f"({masked} of them with run-to-run fields masked) of {args.before.name} and "
        f"{args.after.name} (tolerance 0; sections: {', '.join(sorted(before))})",
        f"differences: {len(diffs)}",
        *diffs,
        f"files whose bytes differ as written (masked fields only): {len(raw)}",
    ]
    return write_result(lines, args.out, bool(diffs))


if __name__ == "__main__":
    sys.exit(main())
