"""``fabricate`` end to end: round trips of every format for the default design."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest
from stlfile import stl_triangles

from focalgrid.cad import FabricationOptions, Format, fabricate
from focalgrid.cad.options import Page
from focalgrid.cad.poly import point_in_polygon, polygons_meet
from focalgrid.cad.printable import layout, tiling
from focalgrid.calib.camera.model import Camera
from focalgrid.calib.pattern.design import DesignParams, design_pattern

build123d = pytest.importorskip("build123d")


@pytest.fixture(scope="module")
def design():
    return design_pattern(
        DesignParams(
            camera=Camera(1866.67, 1920, 1080), lens_mm=35.0, sensor_width_mm=36.0
        )
    )


@pytest.fixture(scope="module")
def run(design, tmp_path_factory):
    out = tmp_path_factory.mktemp("fab") / "out"
    calls = []
    files = fabricate(design, out, progress=lambda f, m: calls.append((f, m)))
    return out, files, calls


@pytest.mark.slow
def test_every_format_is_written_with_progress(run):
    out, files, calls = run
    names = {f.name for f in files}
    for n in [
        "plate.step",
        "plate_body.stl",
        "plate_strokes.stl",
        "plate.3mf",
        "pattern.svg",
        "pattern.pdf",
        "pattern_a4.pdf",
        "lightbox_sheet1.svg",
        "lightbox_sheet1.dxf",
        "lightbox_diffuser.svg",
        "lightbox_diffuser.dxf",
        "lightbox_printed.step",
        "lightbox_printed.stl",
        "rig.step",
        "fabrication.json",
    ]:
        assert n in names
    assert all(f.parent == out and f.stat().st_size > 0 for f in files)
    assert sorted(p.name for p in out.iterdir()) == sorted(names)
    assert not list(out.parent.glob(".focalgrid-fabricate-*")), "temp dir left"
    fr = [f for f, _ in calls]
    assert fr == sorted(fr) and fr[0] == 0.0 and fr[-1] == 1.0


# ------------------------------------------------------------------ the plate
@pytest.fixture(scope="module")
def plate_step(run):
    return build123d.import_step(run[0] / "plate.step")


def _union_contains(polys, pts):
    inside = np.zeros(len(pts), dtype=bool)
    for p in polys:
        inside |= point_in_polygon(pts, p)
    return inside


@pytest.mark.slow
def test_plate_step_volumes_and_bounding_boxes(run, plate_step, design):
    kids = {c.label: c for c in plate_step.children}
    assert set(kids) == {"plate", "strokes"}
    # black strokes in a white plate
    assert tuple(kids["strokes"].color)[:3] == pytest.approx((0, 0, 0))
    assert min(tuple(kids["plate"].color)[:3]) > 0.9
    pl = design.plate
    bb = kids["plate"].bounding_box()
    assert bb.min.X == pytest.approx(pl.x_min_mm, abs=1e-3)
    assert bb.max.X == pytest.approx(pl.x_max_mm, abs=1e-3)
    assert bb.min.Y == pytest.approx(pl.y_min_mm, abs=1e-3)
    assert bb.max.Y == pytest.approx(pl.y_max_mm, abs=1e-3)
    assert bb.min.Z == pytest.approx(-pl.thickness_mm, abs=1e-3)
    assert bb.max.Z == pytest.approx(0.0, abs=1e-3)
    manifest = json.loads((run[0] / "fabrication.json").read_text())
    depth = manifest["plate"]["stroke_depth_mm"]
    widths = [
        w
        for f in design.families
        for s in f.strokes
        for w in (s.width0_mm, s.width1_mm)
    ]
    assert manifest["plate"]["narrowest_stroke_mm"] == min(widths)
    assert 0 < depth < pl.thickness_mm
    sb = kids["strokes"].bounding_box()
    assert sb.min.Z == pytest.approx(-depth, abs=1e-3)
    assert sb.max.Z == pytest.approx(0.0, abs=1e-3)
    # plate + strokes fill the rectangle exactly
    total = pl.width_mm * pl.length_mm * pl.thickness_mm
    assert kids["plate"].volume + kids["strokes"].volume == pytest.approx(
        total, rel=1e-6
    )
    # strokes volume = union area × depth; Monte Carlo area of the design's union
    rng = np.random.default_rng(3)
    polys = [p for fam in design.stroke_polygons() for p in fam]
    pts = np.column_stack(
        [
            rng.uniform(pl.x_min_mm, pl.x_max_mm, 400_000),
            rng.uniform(pl.y_min_mm, pl.y_max_mm, 400_000),
        ]
    )
    frac = _union_contains(polys, pts).mean()
    area_mc = frac * pl.width_mm * pl.length_mm
    sigma = math.sqrt(frac * (1 - frac) / len(pts)) * pl.width_mm * pl.length_mm
    assert kids["strokes"].volume / depth == pytest.approx(area_mc, abs=4 * sigma)


@pytest.mark.slow
def test_plate_strokes_coincide_with_the_design(plate_step, design):
    """The strokes' top face (z = 0) has the design's outline to 0.01 mm: its
    vertices lie on the design's stroke edges, and points are inside it exactly
    when they are inside a design stroke (away from the boundary)."""
    strokes = next(c for c in plate_step.children if c.label == "strokes")
    top = [f for f in strokes.faces() if abs(f.center().Z) < 1e-6]
    assert top
    edges = []
    for f in top:
        for e in f.edges():
            a, b = e.start_point(), e.end_point()
            edges.append(((a.X, a.Y), (b.X, b.Y)))
    edges = np.array(edges)  # (E, 2, 2)
    polys = [p for fam in design.stroke_polygons() for p in fam]
    segs = np.array(
        [(p[i], p[(i + 1) % 4]) for p in polys for i in range(4)]
    )  # (S, 2, 2)

    def dist_to_segs(pts):
        a, b = segs[:, 0], segs[:, 1]
        ab = b - a
        t = np.clip(
            np.einsum("psk,sk->ps", pts[:, None, :] - a[None], ab)
            / np.einsum("sk,sk->s", ab, ab),
            0,
            1,
        )
        proj = a[None] + t[..., None] * ab[None]
        return np.linalg.norm(pts[:, None, :] - proj, axis=2).min(axis=1)

    verts = edges.reshape(-1, 2)
    assert dist_to_segs(verts).max() <= 0.01
    # even-odd test against the face's (unordered) edges
    rng = np.random.default_rng(5)
    pl = design.plate
    pts = np.column_stack(
        [
            rng.uniform(pl.x_min_mm, pl.x_max_mm, 30_000),
            rng.uniform(pl.y_min_mm, pl.y_max_mm, 30_000),
        ]
    )
    x, y = pts[:, :1], pts[:, 1:]
    x0, y0 = edges[None, :, 0, 0], edges[None, :, 0, 1]
    x1, y1 = edges[None, :, 1, 0], edges[None, :, 1, 1]
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    in_step = (np.count_nonzero(crosses & (x < xi), axis=1) % 2) == 1
    in_design = _union_contains(polys, pts)
    far = dist_to_segs(pts) > 0.01
    assert in_design[far].sum() > 500  # the test sees strokes at all
    assert np.array_equal(in_step[far], in_design[far])


@pytest.mark.parametrize(
    "name", ["plate_body.stl", "plate_strokes.stl", "lightbox_printed.stl"]
)
def test_stl_is_watertight_and_has_the_step_volume(run, plate_step, name):
    tri = stl_triangles(run[0] / name)
    assert len(tri) > 12
    v, idx = np.unique(np.round(tri.reshape(-1, 3), 5), axis=0, return_inverse=True)
    f = idx.reshape(-1, 3)
    assert np.all((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 0] != f[:, 2]))
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    _, d_count = np.unique(directed, axis=0, return_counts=True)
    assert d_count.max() == 1, "an edge is used twice in the same direction"
    und = np.sort(directed, axis=1)
    _, u_count = np.unique(und, axis=0, return_counts=True)
    assert np.all(u_count == 2), "open or non-manifold edges"
    vol = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    if name == "lightbox_printed.stl":
        ref = build123d.import_step(run[0] / "lightbox_printed.step").volume
    else:
        key = "plate" if name == "plate_body.stl" else "strokes"
        ref = next(c for c in plate_step.children if c.label == key).volume
    assert vol == pytest.approx(ref, rel=2e-4)


def test_3mf_holds_both_bodies(run, plate_step):
    path = run[0] / "plate.3mf"
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("3D/3dmodel.model"))
    ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
    assert root.get("unit") == "millimeter"
    colours = [b.get("displaycolor") for b in root.iter(f"{{{ns['m']}}}base")]
    assert "#000000FF" in colours and len(colours) == 2  # black strokes, white plate
    meshes = {}
    for obj in root.iter(f"{{{ns['m']}}}object"):
        mesh = obj.find("m:mesh", ns)
        if mesh is not None:
            meshes[obj.get("id")] = mesh
    named = {}
    for obj in root.iter(f"{{{ns['m']}}}object"):
        if obj.get("name") is None:
            continue
        comps = obj.findall("m:components/m:component", ns)
        ids = [obj.get("id")] if obj.get("id") in meshes else []
        ids += [c.get("objectid") for c in comps]
        named[obj.get("name")] = ids
    assert sorted(named) == ["plate", "strokes"]
    items = [i.get("objectid") for i in root.iter(f"{{{ns['m']}}}item")]
    assert len(items) == 2  # both bodies are on the build plate
    ref = {c.label: c.volume for c in plate_step.children}
    for name, ids in named.items():
        vol = 0.0
        for i in ids:
            mesh = meshes[i]
            v = np.array(
                [[float(p.get(k)) for k in "xyz"] for p in mesh.find("m:vertices", ns)]
            )
            f = np.array(
                [
                    [int(t.get(k)) for k in ("v1", "v2", "v3")]
                    for t in mesh.find("m:triangles", ns)
                ]
            )
            vol += (
                np.einsum(
                    "ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])
                ).sum()
                / 6
            )
        assert vol == pytest.approx(ref[name], rel=2e-4), name


# --------------------------------------------------------- printable light box
@pytest.mark.slow
def test_printable_box_and_rig(run, design):
    box = build123d.import_step(run[0] / "lightbox_printed.step")
    assert box.volume > 0 and box.is_valid
    # the pocket floor (where the diffuser and the plate rest) is inclined at β
    # to the front face
    n_plate = np.asarray(design.T_world_plate)[:3, 2]
    beta = design.beta_deg
    angles = []
    for f in box.faces():
        if f.geom_type != build123d.GeomType.PLANE:
            continue
        n = np.array(tuple(f.normal_at()))
        if abs(n @ n_plate) > 0.999:
            angles.append(math.degrees(math.acos(abs(n @ np.array([0.0, 1.0, 0.0])))))
    assert angles
    assert all(a == pytest.approx(beta, abs=0.01) for a in angles)
    bb = box.bounding_box()
    assert bb.min.Z == pytest.approx(0.0, abs=1e-6)  # stands on the table
    # light gets through: along the plate normal under the grid region's centre,
    # from the pocket floor down into the cavity, there is no material; but the
    # wall beside the plate is solid
    T = np.asarray(design.T_world_plate)
    c = np.mean(design.region_mm, axis=0)
    thk = design.plate.thickness_mm
    for z in np.linspace(-thk - 2.5, -thk - 15.0, 12):
        p = T[:3, :3] @ [c[0], c[1], z] + T[:3, 3]
        assert not box.is_inside(build123d.Vector(*p)), z
    p = T[:3, :3] @ [design.plate.x_max_mm + 1.6, c[1], -thk / 2] + T[:3, 3]
    assert box.is_inside(build123d.Vector(*p))
    from focalgrid.cad.solids import POCKET_CLEARANCE_MM, WALL_MM

    grow = WALL_MM + POCKET_CLEARANCE_MM  # walls around the plate pocket
    assert bb.max.X - bb.min.X == pytest.approx(design.plate.width_mm + 2 * grow)
    assert (bb.min.X + bb.max.X) / 2 == pytest.approx(0.0, abs=1e-6)
    rig = build123d.import_step(run[0] / "rig.step")
    kids = {c.label: c for c in rig.children}
    assert set(kids) == {"light_box", "diffuser", "plate", "strokes"}
    # the plate is in its assembled pose: corners at T_world_plate @ plate corners
    pl = design.plate
    T = np.asarray(design.T_world_plate)
    c = np.array(
        [
            [x, y, z, 1.0]
            for x in (pl.x_min_mm, pl.x_max_mm)
            for y in (pl.y_min_mm, pl.y_max_mm)
            for z in (-pl.thickness_mm, 0.0)
        ]
    )
    w = (c @ T.T)[:, :3]
    pb = kids["plate"].bounding_box()
    assert np.allclose([pb.min.X, pb.min.Y, pb.min.Z], w.min(axis=0), atol=1e-3)
    assert np.allclose([pb.max.X, pb.max.Y, pb.max.Z], w.max(axis=0), atol=1e-3)
    # no part intersects the box
    assert _overlap(kids["light_box"], kids["diffuser"]) < 1e-3
    slab = build123d.Box(pl.width_mm, pl.length_mm, pl.thickness_mm).moved(
        build123d.Location(
            (
                (pl.x_min_mm + pl.x_max_mm) / 2,
                (pl.y_min_mm + pl.y_max_mm) / 2,
                -pl.thickness_mm / 2,
            )
        )
    )
    from focalgrid.cad.solids import _location

    assert _overlap(kids["light_box"], _location(T) * slab) < 1e-3


def _overlap(a, b) -> float:
    inter = a & b
    return 0.0 if inter is None else inter.volume


# ---------------------------------------------------------- printable pattern
def _svg_mm(value: str) -> float:
    assert value.endswith("mm")
    return float(value[:-2])


def test_pattern_svg_is_1to1(run, design):
    root = ET.parse(run[0] / "pattern.svg").getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    W, H = _svg_mm(root.get("width")), _svg_mm(root.get("height"))
    assert [float(v) for v in root.get("viewBox").split()] == [0, 0, W, H]
    pl = design.plate
    assert W >= pl.width_mm + 20 and H >= pl.length_mm + 20
    bar = root.find(".//s:rect[@id='scale-bar']", ns)
    assert float(bar.get("width")) == pytest.approx(100.0)
    sq = root.find(".//s:rect[@id='check-square']", ns)
    assert float(sq.get("width")) == float(sq.get("height")) == pytest.approx(20.0)
    polys = root.findall(".//s:g[@id='strokes']/s:polygon", ns)
    design_polys = [p for fam in design.stroke_polygons() for p in fam]
    assert len(polys) == len(design_polys)
    d = layout(design)
    # the strokes are the design's, shifted into the document (y flipped)
    shift = d.fills[0][1][0] - design_polys[0][0]
    for el, ref in zip(polys, design_polys, strict=True):
        pts = np.array(
            [[float(v) for v in q.split(",")] for q in el.get("points").split()]
        )
        pts[:, 1] = H - pts[:, 1]
        assert np.allclose(pts, ref + shift, atol=1e-3)
        assert el.get("fill") in (None, "#000000")
    text = "".join(root.itertext())
    assert f"{design.alpha_deg:.4f}" in text and f"{design.beta_deg:.4f}" in text


def _black_runs(row: np.ndarray) -> list[int]:
    dark = np.concatenate([[False], row < 128, [False]])
    edges = np.flatnonzero(np.diff(dark.astype(int)))
    return list(edges[1::2] - edges[::2])


def test_pattern_pdf_page_size_and_scale_bar(run, design):
    pdfium = pytest.importorskip("pypdfium2")
    d = layout(design)
    dpi = 254.0  # 10 px per mm
    doc = pdfium.PdfDocument(run[0] / "pattern.pdf")
    assert len(doc) == 1
    w_pt, h_pt = doc[0].get_size()
    assert w_pt == pytest.approx(d.width * 72 / 25.4, abs=0.01)
    assert h_pt == pytest.approx(d.height * 72 / 25.4, abs=0.01)
    img = np.asarray(doc[0].render(scale=dpi / 72, grayscale=True).to_pil())
    if img.ndim == 3:
        img = img[..., 0]
    px_per_mm = dpi / 25.4
    x, y, w, h = d.rects["scale-bar"]
    row = img[round((d.height - (y + h / 2)) * px_per_mm)]
    assert max(_black_runs(row)) / px_per_mm == pytest.approx(100.0, abs=0.25)
    x, y, w, h = d.rects["check-square"]
    col = img[:, round((x + w / 2) * px_per_mm)]
    assert max(_black_runs(col)) / px_per_mm == pytest.approx(20.0, abs=0.25)
    row = img[round((d.height - (y + h / 2)) * px_per_mm)]
    runs = _black_runs(row[int(x * px_per_mm) - 5 : int((x + w) * px_per_mm) + 5])
    assert max(runs) / px_per_mm == pytest.approx(20.0, abs=0.25)


def test_tiled_pdf_pages_are_a4_with_a_scale_bar(run, design):
    pdfium = pytest.importorskip("pypdfium2")
    d = layout(design)
    t = tiling(d, Page.A4)
    doc = pdfium.PdfDocument(run[0] / "pattern_a4.pdf")
    assert len(doc) == t.rows * t.columns >= 2  # the default pattern needs tiles
    for i in range(len(doc)):
        w_pt, h_pt = doc[i].get_size()
        assert sorted((w_pt, h_pt)) == pytest.approx(
            [210 * 72 / 25.4, 297 * 72 / 25.4], abs=0.01
        )
    img = np.asarray(doc[0].render(scale=254 / 72, grayscale=True).to_pil())
    if img.ndim == 3:
        img = img[..., 0]
    # the footer's scale bar: 2..5 mm above the bottom page margin
    y_mm = t.page_mm[1] - (10.0 + 2.0 + 1.5)
    row = img[round(y_mm * 10)]
    assert max(_black_runs(row)) / 10 == pytest.approx(100.0, abs=0.25)


# ---------------------------------------------------------------- cut sheets
def _loops(msp) -> list[np.ndarray]:
    """The cut layer's closed polylines, as (N, 2) arrays."""
    out = []
    for e in msp:
        if e.dxf.layer == "cut" and e.dxftype() == "LWPOLYLINE":
            assert e.closed, "an open cut outline"
            out.append(np.array([(p[0], p[1]) for p in e.get_points()]))
    return out


def test_cut_sheets_have_layers_closed_outlines_on_the_sheet(run):
    ezdxf = pytest.importorskip("ezdxf")
    manifest = json.loads((run[0] / "fabrication.json").read_text())
    n_sheets = manifest["sheets"]
    assert n_sheets == len(list(run[0].glob("lightbox_sheet*.dxf")))
    # the diffuser, cut from its own sheet: one rectangle of the manifest's size
    # (drawn kerf/2 larger all round)
    doc = ezdxf.readfile(run[0] / "lightbox_diffuser.dxf")
    polys = _loops(doc.modelspace())
    assert len(polys) == 1 and len(polys[0]) == 4
    size = np.ptp(polys[0], axis=0)
    kerf = manifest["light_box"]["kerf_mm"]
    assert size == pytest.approx(np.array(manifest["diffuser_sheet_mm"]) + kerf)
    sw, sh = manifest["sheet_mm"]
    loops = outlines = 0
    for i in range(1, n_sheets + 1):
        doc = ezdxf.readfile(run[0] / f"lightbox_sheet{i}.dxf")
        assert doc.header.get("$INSUNITS") == 4  # millimetres
        layers = {layer.dxf.name for layer in doc.layers}
        assert {"cut", "engrave"} <= layers
        msp = doc.modelspace()
        cut = [e for e in msp if e.dxf.layer == "cut"]
        assert cut and {e.dxftype() for e in cut} <= {"LWPOLYLINE", "CIRCLE"}
        assert any(e.dxf.layer == "engrave" for e in msp)  # the labels
        polys = _loops(msp)
        loops += len(polys) + sum(e.dxftype() == "CIRCLE" for e in cut)
        for p in polys:
            assert p.min() >= -1e-6
            assert p[:, 0].max() <= sw + 1e-6 and p[:, 1].max() <= sh + 1e-6
        boxes = [(p.min(axis=0), p.max(axis=0)) for p in polys]

        def inside(i, j, boxes=boxes):  # bbox of i within bbox of j
            return np.all(boxes[i][0] >= boxes[j][0]) and np.all(
                boxes[i][1] <= boxes[j][1]
            )

        outer = [
            i
            for i in range(len(polys))
            if not any(inside(i, j) for j in range(len(polys)) if j != i)
        ]
        for a in outer:  # parts do not overlap: their boxes are apart
            for b in outer:
                if a < b:
                    apart = np.any(boxes[a][1] < boxes[b][0]) or np.any(
                        boxes[b][1] < boxes[a][0]
                    )
                    assert apart, "two parts overlap on the sheet"
        for h in set(range(len(polys))) - set(outer):  # holes sit in their part
            host = [j for j in outer if inside(h, j)]
            assert len(host) == 1
            assert np.all(point_in_polygon(polys[h], polys[host[0]]))
            assert not polygons_meet(polys[h], polys[host[0]])
        outlines += len(outer)
        svg = ET.parse(run[0] / f"lightbox_sheet{i}.svg").getroot()
        assert _svg_mm(svg.get("width")) == pytest.approx(sw)
        assert _svg_mm(svg.get("height")) == pytest.approx(sh)
        cut_g = svg.find(".//{http://www.w3.org/2000/svg}g[@id='cut']")
        assert float(cut_g.get("stroke-width")) <= 0.01
    # 7 outlines + top window + 2 diffuser slots + cable hole
    assert loops == 11
    assert outlines == 7


def test_only_the_requested_formats(design, tmp_path):
    files = fabricate(
        design, tmp_path / "o", FabricationOptions(formats=["svg"], sheet_mm="800x600")
    )
    names = sorted(f.name for f in files)
    assert names == sorted(
        ["pattern.svg", "fabrication.json", "lightbox_diffuser.svg"]
        + [f"lightbox_sheet{i}.svg" for i in range(1, len(names) - 2)]
    )
    assert Format("3mf") is Format.THREE_MF
