"""Time ``focalgrid fabricate`` (all formats, default design) and draw previews.

Usage::

    .venv/bin/python scripts/bench_fabricate.py [--repeat 3] \\
        [--previews renders/fabrication]

Writes ``benchmarks/fabricate.json`` and ``benchmarks/fabricate.md`` (one line for
the README). With ``--previews DIR`` it also draws small PNG previews of the outputs
from the written files: the 1:1 pattern (rasterised PDF), a tiled page, the
laser-cut sheets (from the DXF), the assembled laser-cut box and the rig (from the
build123d solids).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def default_design():
    from focalgrid.calib.pattern import DesignParams, default_camera, design_pattern

    cam, lens, sensor = default_camera()
    return design_pattern(
        DesignParams(camera=cam, lens_mm=lens, sensor_width_mm=sensor)
    )


def bench(repeat: int) -> dict:
    import build123d  # noqa: F401  (import time is not fabrication time)

    from focalgrid.cad import fabricate

    design = default_design()
    times, cpus, stages = [], [], []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0, c0 = time.perf_counter(), time.process_time()
            files = fabricate(design, Path(tmp) / "out")
            times.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            manifest = json.loads((Path(tmp) / "out" / "fabrication.json").read_text())
            stages.append(manifest["seconds"])
            sizes = {f.name: f.stat().st_size for f in files}
    return {
        "what": "fabricate(default design, all formats: step,stl,3mf,svg,dxf,pdf)",
        "design": "35 mm lens on 36 mm sensor, 1920x1080, alpha*, beta*, "
        f"{design.lines_per_family} lines per family",
        "repeat": repeat,
        "seconds": [round(t, 2) for t in times],
        "median_s": round(statistics.median(times), 2),
        "cpu_seconds": [round(t, 2) for t in cpus],
        "median_cpu_s": round(statistics.median(cpus), 2),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "stages_s_last": stages[-1],
        "file_sizes_bytes": sizes,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores (shared), "
        f"Python {platform.python_version()}",
    }


# ------------------------------------------------------------------ previews
def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=fig.dpi)
    print(f"wrote {path} ({path.stat().st_size // 1024} KB)")


def _mesh(shape, tol=0.2):
    verts, tris = shape.tessellate(tol, 0.5)
    v = np.array([tuple(p) for p in verts])
    return v[np.array(tris)]


def _draw3d(ax, parts, light=(0.3, -0.6, 0.75), zorder=1):
    """Draw [(triangles (T, 3, 3), rgb)] as one depth-sorted collection."""
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    light = np.asarray(light, dtype=float)
    light /= np.linalg.norm(light)
    tris = np.concatenate([t for t, _ in parts])
    cols = np.concatenate(
        [np.tile(np.asarray(c, float), (len(t), 1)) for t, c in parts]
    )
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-12
    shade = 0.45 + 0.55 * np.abs(n @ light)
    rgb = np.clip(cols * shade[:, None], 0, 1)
    coll = Poly3DCollection(tris, facecolors=rgb, edgecolors="none")
    coll.set_zorder(zorder)
    ax.add_collection3d(coll)


def _axes3d(fig, lo, hi, elev=18, azim=-62):
    ax = fig.add_axes((0, 0, 1, 1), projection="3d")
    c, r = (lo + hi) / 2, (hi - lo).max() / 2
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=elev, azim=azim)
    ax.set_axis_off()
    ax.computed_zorder = False
    return ax


def previews(out_dir: Path) -> None:
    import ezdxf
    import pypdfium2 as pdfium
    from build123d import Location, Part, extrude
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    from focalgrid.cad import FabricationOptions, fabricate
    from focalgrid.cad.lightbox import build_light_box
    from focalgrid.cad.solids import _face, _location, plate_parts, printable_box

    out_dir.mkdir(parents=True, exist_ok=True)
    design = default_design()
    with tempfile.TemporaryDirectory() as tmp:
        fab = Path(tmp) / "out"
        fabricate(design, fab, FabricationOptions(formats=["svg", "dxf", "pdf"]))
        # 1. the 1:1 pattern
        page = pdfium.PdfDocument(fab / "pattern.pdf")[0]
        img = page.render(scale=72 / 72, grayscale=True).to_pil()
        img.save(out_dir / "pattern.png", optimize=True)
        print(f"wrote {out_dir / 'pattern.png'}")
        # 2. the first tile of the A4 tiling
        page = pdfium.PdfDocument(fab / "pattern_a4.pdf")[0]
        page.render(scale=60 / 72, grayscale=True).to_pil().save(
            out_dir / "pattern_a4_tile1.png", optimize=True
        )
        print(f"wrote {out_dir / 'pattern_a4_tile1.png'}")
        # 3. the cut sheets, drawn from the DXF files
        manifest = json.loads((fab / "fabrication.json").read_text())
        sw, sh = manifest["sheet_mm"]
        for i in range(1, manifest["sheets"] + 1):
            doc = ezdxf.readfile(fab / f"lightbox_sheet{i}.dxf")
            fig = Figure(figsize=(7.5, 7.5 * sh / sw), dpi=110)
            ax = fig.add_axes((0, 0, 1, 1))
            ax.set_xlim(-5, sw + 5)
            ax.set_ylim(-5, sh + 5)
            ax.set_aspect("equal")
            ax.set_axis_off()
            ax.add_patch(Rectangle((0, 0), sw, sh, fc="#f3efe6", ec="0.6", lw=0.5))
            for e in doc.modelspace():
                col = "red" if e.dxf.layer == "cut" else "blue"
                if e.dxftype() == "LINE":
                    s, t = e.dxf.start, e.dxf.end
                    ax.plot([s.x, t.x], [s.y, t.y], color=col, lw=0.5)
                elif e.dxftype() == "LWPOLYLINE":
                    pts = np.array([(q[0], q[1]) for q in e.get_points()])
                    pts = np.vstack([pts, pts[:1]]) if e.closed else pts
                    ax.plot(pts[:, 0], pts[:, 1], color=col, lw=0.5)
                elif e.dxftype() == "CIRCLE":
                    c = e.dxf.center
                    a = np.linspace(0, 2 * np.pi, 60)
                    r = e.dxf.radius
                    ax.plot(c.x + r * np.cos(a), c.y + r * np.sin(a), color=col, lw=0.5)
                else:  # engraved text outlines (splines, lines)
                    try:
                        pts = np.array(list(e.flattening(0.05)))
                        ax.plot(pts[:, 0], pts[:, 1], color=col, lw=0.4)
                    except AttributeError:
                        pass
            _save(fig, out_dir / f"lightbox_sheet{i}.png")
    # 4. the laser-cut box, assembled (panels extruded, one side left off)
    box = build_light_box(design)
    fig = Figure(figsize=(6, 5), dpi=110)
    lb = design.light_box
    lo = np.array([-lb.width_mm / 2, 0, 0])
    hi = np.array([lb.width_mm / 2, lb.depth_mm, lb.back_height_mm])
    ax = _axes3d(fig, lo, hi, elev=22, azim=-50)
    colours = {"TOP": (0.85, 0.72, 0.5), "SIDE R": (0.8, 0.66, 0.45)}
    parts = []
    for name, p in box.panels.items():
        if name == "SIDE R":
            continue  # leave one side off to show the fingers and the slot
        face = _face(p.outline)
        for hole in p.holes:
            face = face - _face(hole)
        solid = extrude(face, amount=box.material_mm)
        for c in p.circles:
            from build123d import Cylinder

            solid = solid - Cylinder(c.radius, 3 * box.material_mm).moved(
                Location((c.centre[0], c.centre[1], 0))
            )
        solid = _location(p.T_world_panel) * Part(solid.wrapped)
        parts.append((_mesh(solid), colours.get(name, (0.82, 0.69, 0.48))))
    _draw3d(ax, parts)
    _save(fig, out_dir / "lightbox_lasercut.png")
    # 5. the rig: printable box + plate with strokes, assembled
    plate, strokes = plate_parts(design)
    pbox = printable_box(design)
    loc = _location(design.T_world_plate)
    fig = Figure(figsize=(6, 5), dpi=110)
    bb = pbox.bounding_box()
    ax = _axes3d(
        fig,
        np.array(tuple(bb.min)),
        np.array(tuple(bb.max)),
        elev=20,
        azim=-70,
    )
    _draw3d(
        ax,
        [
            (_mesh(pbox, 0.3), (0.55, 0.6, 0.68)),
            (_mesh(loc * plate, 0.3), (0.96, 0.96, 0.93)),
        ],
    )
    tris = _mesh(loc * strokes, 0.3)
    n = np.asarray(design.T_world_plate)[:3, 2]
    origin = np.asarray(design.T_world_plate)[:3, 3]
    top = np.abs((tris.mean(axis=1) - origin) @ n) < 0.01
    tris = tris[top]
    tris = tris + 0.05 * n  # just above the plate, for the painter's algorithm
    _draw3d(ax, [(tris, (0.05, 0.05, 0.05))], zorder=2)
    _save(fig, out_dir / "rig_printed.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--previews", type=Path, default=None)
    ap.add_argument("--no-bench", action="store_true")
    args = ap.parse_args(argv)
    if not args.no_bench:
        res = bench(args.repeat)
        bdir = ROOT / "benchmarks"
        bdir.mkdir(exist_ok=True)
        (bdir / "fabricate.json").write_text(json.dumps(res, indent=2) + "\n")
        line = (
            "`focalgrid fabricate`, all formats (STEP, STL, 3MF, SVG, DXF, PDF) for "
            f"the default design: median {res['median_s']:.1f} s over "
            f"{res['repeat']} runs "
            f"({', '.join(f'{t:.1f}' for t in res['seconds'])} s wall; "
            f"{res['median_cpu_s']:.1f} s CPU) on {res['machine']}, load average "
            f"{res['load_average_1min']:g}; goal < 30 s."
        )
        (bdir / "fabricate.md").write_text(line + "\n")
        print(line)
    if args.previews is not None:
        previews(args.previews)
    return 0


if __name__ == "__main__":
    sys.exit(main())
