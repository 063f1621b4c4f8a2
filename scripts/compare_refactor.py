"""Before/after proof for the refactoring of ``fabricate``, ``build_light_box`` and
``fuse_views`` (behaviour unchanged): every file, number, line and exit code.

Same three steps as ``scripts/compare_outputs.py`` (whose ``compare`` it reuses at
tolerance 0), each through the ``focalgrid`` command next to the Python that runs
this script (run it with the old tree's ``.venv/bin/python`` for the "before"
capture, with the new tree's for the "after" one):

    python scripts/compare_refactor.py inputs  --inputs DIR   # designs, views, once
    python scripts/compare_refactor.py capture --inputs DIR --out before.json
    ... change the code ...
    python scripts/compare_refactor.py capture --inputs DIR --out after.json
    python scripts/compare_refactor.py compare before.json after.json --out result.md

``capture`` runs ``focalgrid fabricate`` (:data:`FABRICATE_CASES`: four designs, every
format, ``--process``, ``--adapt``, ``--bed``, ``--svg-tiles``, ``--assembly``,
``--overwrite`` and refused input) and records its exit code, stdout, stderr and
every file written: its SHA-256 as written and with the fields that differ run to
run masked (:data:`MASKS`, plus the order of the STEP colour blocks and of the DXF
CLASSES records, which change run to run; tracebacks by their last line). It
runs multi-view ``focalgrid calibrate --json`` (:func:`calibrate_cases`: synthetic
shifted views with a fixed and an estimated principal point, refusals, frames with
``--per-frame``, the real photos) and records the JSON. ``--only fabricate`` or
``--only calibrate`` captures one half.
"""

from __future__ import annotations

import hashlib
import io
import json
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_outputs import (
    REF_DISTORTION,
    REF_PP,
    _walk,
    run,
    step_parser,
    write_result,
)

ROOT = Path(__file__).resolve().parents[1]
PHOTOS = ROOT.parent / "shared" / "data" / "opencv-left"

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
    # 3MF: a zip (fixed member dates) whose model gives every object a random UUID;
    # masked inside the unpacked members (see :func:`mask_bytes`)
    ".3mf": [(rb'(UUID=")[0-9a-fA-F-]+(")', rb"\1<id>\2")],
}

#: stderr lines that are timings or the machine's font set-up, not behaviour.
STDERR_MASKS = [
    (re.compile(r"done in [0-9.]+ s"), "done in <t> s"),
]
STDERR_DROP = re.compile(r"^Fontconfig ")
#: A traceback is compared by its last line (the exception): its frames name the
#: tree's files and line numbers, which a refactoring moves.
TRACEBACK = "Traceback (most recent call last):"


# --- inputs ---

DESIGNS = {
    "default": [],
    "18mm_4k": ["--lens", "18", "--resolution", "3840x2160"],
    "distance": ["--distance-mm", "400", "--lines", "11"],
    "alpha_beta": ["--alpha", "90", "--beta", "45"],
}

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


def make_inputs(folder: Path) -> None:
    """The design files, the shifted views and a camera file (``focalgrid lens``
    on the real photos) both captures read; files already there are kept."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, extra in DESIGNS.items():
        path = folder / f"design_{name}.json"
        if (
            not path.exists()
            and _run(["design", *extra, "--out", str(path)])["returncode"]
        ):
            raise SystemExit(f"design {name} failed")
    for name, (rolls, seed) in VIEW_SETS.items():
        if not list(folder.glob(f"{name}_*.png")):
            args = [str(ROOT / "tests"), str(folder / name), rolls, str(seed)]
            subprocess.run([sys.executable, "-c", SHIFTED, *args], check=True)
    camera = folder / "camera.json"
    if not camera.exists():
        photos = sorted(map(str, PHOTOS.glob("left*.jpg")))
        r = _run(["lens", *photos, "--board", "9x6", "-o", str(camera)])
        if r["returncode"]:
            raise SystemExit(f"lens failed: {r}")
    print(f"inputs written to {folder}", file=sys.stderr)


# --- running the command ---


def _run(args: list[str], *, cwd: Path | None = None) -> dict:
    """``focalgrid ARGS``: exit code, stdout (JSON if it is) and stderr (masked)."""
    out = run(args, cwd=cwd, stderr=_mask_stderr)
    if "stdout" in out:  # not JSON: line by line
        out["stdout"] = out["stdout"].splitlines()
    return out


def _mask_stderr(text: str) -> list[str]:
    lines = []
    head, tb, rest = text.partition(TRACEBACK)
    if tb:
        text = head + tb + " ...\n" + rest.strip().splitlines()[-1]
    for line in text.splitlines():
        if STDERR_DROP.match(line):
            continue
        for pat, rep in STDERR_MASKS:
            line = pat.sub(rep, line)
        lines.append(line)
    return lines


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
        r = _run([*FABRICATE, *extra.split()], cwd=Path(tmp))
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
        runs = [_run(a, cwd=Path(tmp)) for a in (args, args, [*args, "--overwrite"])]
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


def capture_calibrate(inputs: Path) -> dict:
    data = {}
    for name, args in calibrate_cases(inputs).items():
        print(f"calibrate {name}", file=sys.stderr)
        data[name] = _run(["calibrate", *args, "--json"])
    rolled = sorted(map(str, inputs.glob("rolled_*.png")))
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "frames.csv"
        frames = {"frames": [], "frames_constant": ["--constant-focal"]}
        for name, extra in frames.items():
            print(f"calibrate {name}", file=sys.stderr)
            args = ["calibrate", *rolled, "--per-frame", csv.name, *extra, "--json"]
            r = _run(args, cwd=Path(tmp))
            r["per_frame_csv"] = csv.read_text().splitlines() if csv.exists() else None
            data[name] = r
    return data


def capture(inputs: Path, out: Path, only: str | None) -> None:
    data: dict = {}
    if only in (None, "calibrate"):
        data["calibrate_views"] = capture_calibrate(inputs)
    if only in (None, "fabricate"):
        data["fabricate"] = capture_fabricate(inputs)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"captured to {out}", file=sys.stderr)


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


def main(argv=None) -> int:
    p, cap, _ = step_parser(__doc__.split("\n\n")[0], "write the designs, views, once")
    cap.add_argument(
        "--only",
        choices=("fabricate", "calibrate"),
        default=None,
        help="capture one half (default both)",
    )
    cap.add_argument("--keep", type=Path, default=None, help="copy the files here too")
    args = p.parse_args(argv)
    if args.step == "inputs":
        make_inputs(args.inputs)
        return 0
    if args.step == "capture":
        KEEP[:] = [args.keep] if args.keep else []
        capture(args.inputs, args.out, args.only)
        return 0
    before = json.loads(args.before.read_text())
    after = json.loads(args.after.read_text())
    n, diffs = compare(before, after)
    files, masked = count_files(before)
    raw = raw_differences(before, after)
    lines = [
        f"compared {n} numbers, every string, flag and exit code, and {files} files "
        f"({masked} of them with run-to-run fields masked) of {args.before.name} and "
        f"{args.after.name} (tolerance 0)",
        f"differences: {len(diffs)}",
        *diffs,
        f"files whose bytes differ as written (masked fields only): {len(raw)}",
    ]
    return write_result(lines, args.out, bool(diffs))


if __name__ == "__main__":
    sys.exit(main())
