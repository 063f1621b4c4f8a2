"""Peak memory of ``focalgrid calibrate`` against the image size (issue 25).

Usage::

    .venv/bin/python scripts/bench_memory.py [--sizes 8,24,50,100] [--before REV]

For each size (megapixels, 3:2 frames) an image of the optimal pattern is drawn
(the design for that camera, strokes 4 px wide up to a 6000 px frame and wider in
proportion beyond, a light blur and sensor noise) as
an 8-bit grey PNG (a render) and an 8-bit colour JPEG (a photo), and each is
calibrated by the command line as a user runs it (``focalgrid calibrate IMG
--json``: the plumb-line k1 estimate on, the default) in a process of its own,
whose peak resident memory is read from ``wait4``'s ``ru_maxrss``. The tree
before (``git merge-base HEAD main``, or ``--before``) and this one run
alternately on the same files. An image whose header claims 30000 x 30000 px is
run too: it is refused from its header, before anything is decoded.

Bytes per pixel are the slope of a straight line through each side's peaks
against the pixel count (the fixed part, Python and the libraries, is the
intercept). Writes ``benchmarks/memory.json`` and ``benchmarks/memory.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import struct
import subprocess
import sys
import tempfile
import time
import zlib
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

#: Draws the image of one size in a process of its own (the parent stays small).
_DRAW = r"""
import math, sys
import cv2, numpy as np
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern
mp, grey_path, colour_path = float(sys.argv[1]), sys.argv[2], sys.argv[3]
h = int(round(math.sqrt(mp * 1e6 * 2 / 3))); w = int(round(h * 1.5))
# strokes 4 px wide up to 6000 px, wider in proportion beyond (4 px strokes in
# a 100 MP frame are lost in the coarse search, which works on a reduced copy)
d = design_pattern(DesignParams(camera=Camera(35.0 / 36.0 * w, w, h),
                                stroke_width_px=max(4.0, 4.0 * w / 6000)))
img = np.full((h, w), 235, np.uint8)
for polys in d.stroke_polygons():
    for q in polys:
        p = np.round(d.to_image(q) * 16).astype(np.int32)
        cv2.fillPoly(img, [p], 25, cv2.LINE_AA, 4)
img = cv2.GaussianBlur(img, (0, 0), 0.8)
noise = np.random.default_rng(0).normal(0, 3, size=(h, w)).astype(np.int16)
img = np.clip(img.astype(np.int16) + noise, 0, 255).astype(np.uint8)
cv2.imwrite(grey_path, img)
del noise
colour = cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
colour[..., 2] = cv2.add(colour[..., 2], 8)  # not quite grey, as photos are
cv2.imwrite(colour_path, colour, [cv2.IMWRITE_JPEG_QUALITY, 92])
print(w, h)
"""


def _png_header_only(path: Path, w: int, h: int) -> None:
    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    chunk = b"IHDR" + ihdr
    crc = struct.pack(">I", zlib.crc32(chunk) & 0xFFFFFFFF)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + struct.pack(">I", 13) + chunk + crc)


def _run(tree: Path, image: Path) -> dict:
    """One ``focalgrid calibrate IMAGE --json`` with ``tree`` first on the path:
    its exit status, peak resident memory (MB), wall time and f."""
    env = {**os.environ, "PYTHONPATH": str(tree)}
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        child = subprocess.Popen(
            [sys.executable, "-m", "focalgrid.cli", "calibrate", str(image), "--json"],
            stdout=out,
            stderr=err,
            env=env,
            cwd=tree,
        )
        _, status, usage = os.wait4(child.pid, 0)
        child.returncode = os.waitstatus_to_exitcode(status)
        wall = time.perf_counter() - t0
        out.seek(0)
        err.seek(0)
        stdout, stderr = out.read().decode(), err.read().decode()
    res = {
        "status": child.returncode,
        "peak_mb": round(usage.ru_maxrss / 1024, 1),  # KiB on Linux
        "wall_s": round(wall, 2),
    }
    if child.returncode == 0:
        res["focal_length_px"] = json.loads(stdout)["focal_length_px"]
    else:
        res["error"] = stderr.strip().splitlines()[-1:]
    return res


def _slope(points: list[tuple[int, float]]) -> tuple[float, float]:
    """Least-squares (bytes per pixel, fixed MB) of peak MB against pixels."""
    x = np.array([p for p, _ in points], dtype=float)
    y = np.array([m for _, m in points], dtype=float) * 1024 * 1024
    b, a = np.polyfit(x, y, 1)
    return float(b), float(a / 1024 / 1024)


def bench(sizes: list[float], before: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = tmp / "before" / "focalgrid"
        old.mkdir(parents=True)
        archive = subprocess.run(
            ["git", "archive", before], cwd=ROOT, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        new = tmp / "after"
        new.mkdir()
        (new / "focalgrid").symlink_to(ROOT)
        trees = {"before": old.parent, "after": new}
        rows = []
        for mp in sizes:
            grey, colour = tmp / f"grid_{mp:g}mp.png", tmp / f"grid_{mp:g}mp.jpg"
            drawn = subprocess.run(
                [sys.executable, "-c", _DRAW, str(mp), str(grey), str(colour)],
                capture_output=True,
                text=True,
                check=True,
                env={**os.environ, "PYTHONPATH": str(new)},
            ).stdout.split()
            w, h = int(drawn[0]), int(drawn[1])
            for kind, path in (("grey PNG", grey), ("colour JPEG", colour)):
                row = {"megapixels": mp, "width": w, "height": h, "kind": kind}
                for side, tree in trees.items():  # alternately, on the same file
                    row[side] = _run(tree, path)
                    print(mp, kind, side, row[side], flush=True)
                rows.append(row)
            grey.unlink()
            colour.unlink()
        huge = tmp / "claims_30000x30000.png"
        _png_header_only(huge, 30000, 30000)
        refused = {side: _run(tree, huge) for side, tree in trees.items()}
    fits = {}
    for kind in ("grey PNG", "colour JPEG"):
        for side in trees:
            pts = [
                (r["width"] * r["height"], r[side]["peak_mb"])
                for r in rows
                if r["kind"] == kind and r[side]["status"] == 0
            ]
            if len(pts) >= 2:
                b, a = _slope(pts)
                fits[f"{kind}, {side}"] = {
                    "bytes_per_pixel": round(b, 2),
                    "fixed_mb": round(a, 1),
                }
    return {
        "what": "peak resident memory of `focalgrid calibrate IMAGE --json` "
        "(default options) in a process of its own, by wait4's ru_maxrss",
        "before_commit": before,
        "rows": rows,
        "fits": fits,
        "refused_30000x30000_header": refused,
        "default_max_pixels": _default_limit(),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared), "
        f"Python {platform.python_version()}",
    }


def _default_limit() -> int:
    from focalgrid.calib.core import DEFAULT_MAX_PIXELS

    return DEFAULT_MAX_PIXELS


def markdown(res: dict) -> str:
    lines = [
        "# Peak memory of `focalgrid calibrate` against the image size",
        "",
        f"{res['what']}; before = `{res['before_commit'][:10]}`, after = this tree, "
        f"run alternately on the same files. {res['machine']}, load average "
        f"{res['load_average_1min']}. Written by `scripts/bench_memory.py`.",
        "",
        "| image | kind | peak before (MB) | peak after (MB) | after / before | "
        "f true (px) | f before (px) | f after (px) | wall after (s) |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in res["rows"]:
        b, a = r["before"], r["after"]
        ratio = a["peak_mb"] / b["peak_mb"] if b["peak_mb"] else math.nan
        fb = b.get("focal_length_px")
        fa = a.get("focal_length_px")
        lines.append(
            f"| {r['megapixels']:g} MP ({r['width']}x{r['height']}) | {r['kind']} | "
            f"{b['peak_mb']:.0f} | {a['peak_mb']:.0f} | {ratio:.2f} | "
            f"{35.0 / 36.0 * r['width']:.3f} | "
            f"{'-' if fb is None else f'{fb:.3f}'} | "
            f"{'-' if fa is None else f'{fa:.3f}'} | {a['wall_s']:.1f} |"
        )
    lines += ["", "| fit | bytes per pixel | fixed (MB) |", "| --- | ---: | ---: |"]
    for name, f in res["fits"].items():
        lines.append(f"| {name} | {f['bytes_per_pixel']:.2f} | {f['fixed_mb']:.0f} |")
    ref = res["refused_30000x30000_header"]
    lines += [
        "",
        f"A PNG whose header claims 30000x30000 px (900 MP, above the default limit "
        f"of {res['default_max_pixels'] / 1e6:.0f} MP): before, status "
        f"{ref['before']['status']} and {ref['before']['peak_mb']:.0f} MB (the "
        f"file holds no pixels, so the decoder fails; a real image of that size "
        f"would be decoded); after, status {ref['after']['status']} and "
        f"{ref['after']['peak_mb']:.0f} MB, refused from the header: "
        f"{' '.join(ref['after'].get('error', []))}",
        "",
    ]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sizes", default="8,24,50,100", help="megapixels")
    ap.add_argument("--before", default=None, help="commit to compare against")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "memory"))
    args = ap.parse_args()
    sizes = [float(s) for s in args.sizes.split(",")]
    before = subprocess.run(
        ["git", "rev-parse", args.before]
        if args.before
        else ["git", "merge-base", "HEAD", "main"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    res = bench(sizes, before)
    out = Path(args.out)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    out.with_suffix(".md").write_text(markdown(res))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
