"""``fabricate``: every fabrication file of a design, written atomically (mm).

Files (by format):

========  ==================================================================
step      ``plate.step`` (assembly "pattern_plate": bodies "plate", "strokes",
          plate frame), ``lightbox_printed.step`` (world frame), ``rig.step``
          (assembly "rig": "light_box", "diffuser", "plate", "strokes" in the
          assembled pose, world frame)
stl       ``plate_body.stl``, ``plate_strokes.stl``, ``lightbox_printed.stl``
3mf       ``plate.3mf`` (both plate bodies, named)
svg       ``pattern.svg`` (1:1), ``lightbox_sheet<i>.svg`` (laser cut sheets),
          ``lightbox_diffuser.svg`` (the diffuser, from its own material)
dxf       ``lightbox_sheet<i>.dxf``, ``lightbox_diffuser.dxf``
pdf       ``pattern.pdf`` (1:1, one page), ``pattern_<page>.pdf`` (tiled)
always    ``fabrication.json`` (parameters, dimensions, the files)
========  ==================================================================

With the maker's options: ``lightbox_part<i>.step``/``.stl`` (``bed_mm``; as the
formats ask), ``pattern_<page>_<tile>.svg`` (``svg_tiles``), ``assembly.pdf``
(``assembly``) and ``design_adapted.json`` (``limits`` with ``adapt``, when the
design had to change). Without them the files are exactly those above.

Everything is first written into a temporary directory next to ``out_dir`` and
moved in only when all of it succeeded, so a failure leaves nothing half-done.
"""

from __future__ import annotations

import json
import locale
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from ..calib.errors import InputError
from .options import (
    ALL_FORMATS,
    Format,
    Page,
    parse_bed,
    parse_formats,
    parse_page,
    parse_sheet,
)

STL_TOLERANCE_MM = 0.005
STL_ANGULAR_TOLERANCE = 0.1


def _as_design(design):
    from ..calib.design import Design

    if isinstance(design, Design):
        return design
    if isinstance(design, dict):
        return Design.from_dict(design)
    if isinstance(design, (str, os.PathLike)):
        return Design.load(design)
    raise InputError(f"not a design: {type(design).__name__}")


def _check_design(design) -> None:
    pl = design.plate
    if not (pl.x_max_mm > pl.x_min_mm and pl.y_max_mm > pl.y_min_mm):
        raise InputError("the design's plate has no area")
    if not pl.thickness_mm > 0:
        raise InputError("the design's plate thickness must be positive")
    polys = [p for fam in design.stroke_polygons() for p in fam]
    if not polys:
        raise InputError("the design has no strokes")
    for fam in design.families:
        for s in fam.strokes:
            if not (s.width0_mm > 0 and s.width1_mm > 0):
                raise InputError("every stroke needs a positive width")
    import numpy as np

    pts = np.vstack(polys)
    if not np.all(np.isfinite(pts)):
        raise InputError("the design's strokes are not finite numbers")
    tol = 1e-6
    if (
        pts[:, 0].min() < pl.x_min_mm - tol
        or pts[:, 0].max() > pl.x_max_mm + tol
        or pts[:, 1].min() < pl.y_min_mm - tol
        or pts[:, 1].max() > pl.y_max_mm + tol
    ):
        raise InputError("the design's strokes run off its plate")


def output_names(
    formats: Iterable[Format], page: Page, n_sheets: int
) -> dict[Format, list[str]]:
    """The file names each format produces."""
    sheets = [f"lightbox_sheet{i + 1}" for i in range(n_sheets)]
    return {
        Format.STEP: ["plate.step", "lightbox_printed.step", "rig.step"],
        Format.STL: ["plate_body.stl", "plate_strokes.stl", "lightbox_printed.stl"],
        Format.THREE_MF: ["plate.3mf"],
        Format.SVG: [
            "pattern.svg",
            *(s + ".svg" for s in sheets),
            "lightbox_diffuser.svg",
        ],
        Format.DXF: [*(s + ".dxf" for s in sheets), "lightbox_diffuser.dxf"],
        Format.PDF: ["pattern.pdf", f"pattern_{page.value}.pdf"],
    }


def fabricate(
    design,
    out_dir: str | Path,
    *,
    formats: Iterable[Format | str] = ALL_FORMATS,
    material_mm: float = 3.0,
    kerf_mm: float = 0.15,
    sheet_mm: tuple[float, float] | str = (600.0, 400.0),
    page: Page | str = Page.A4,
    limits=None,
    adapt: str | None = None,
    bed_mm: tuple[float, float] | str | None = None,
    svg_tiles: bool = False,
    assembly: bool = False,
    overwrite: bool = False,
    progress: Callable[[float, str], None] | None = None,
) -> list[Path]:
    """Write the fabrication files of ``design`` into ``out_dir``.

    Args:
        design (Design): the pattern design (a dict in the JSON schema or a path to
            a design file are accepted too).
        out_dir (str | Path): output directory (created if missing).
        formats (Iterable[Format | str]): which formats to write. Defaults to all.
        material_mm (float): laser-cut sheet thickness. Defaults to 3.
        kerf_mm (float): laser kerf (width of material the beam removes); outlines
            are offset by half of it. Defaults to 0.15.
        sheet_mm (tuple[float, float] | str): laser-cutter sheet (width, height)
            or "600x400". Defaults to (600, 400).
        page (Page | str): paper for the tiled PDF (and SVG). Defaults to A4.
        limits (MakerLimits | None): the process the plate is made with: its
            narrowest stroke must be at least the smallest feature
            (:func:`focalgrid.calib.design.fit_to_limits`). Defaults to None.
        adapt (str | None): "plate" or "strokes" re-derives a design whose
            strokes are too narrow (written as ``design_adapted.json``); None
            refuses. Defaults to None.
        bed_mm (tuple[float, float] | str | None): print bed; the printed light
            box is split into parts that fit it, joined by dovetails
            (``lightbox_part<i>.step/.stl``). Defaults to None (one piece only).
        svg_tiles (bool): also write ``pattern_<page>_<tile>.svg``, one per page
            of the tiled PDF. Defaults to False.
        assembly (bool): write ``assembly.pdf``. Defaults to False.
        overwrite (bool): replace existing files. Defaults to False.
        progress (Callable[[float, str], None] | None): called with a fraction in
            [0, 1] and a message as the work goes on. Defaults to None.

    Returns:
        list[Path]: the files written (in ``out_dir``).

    Raises:
        InputError: on bad input (no file is written then).
    """
    t_start = time.perf_counter()
    fmts = parse_formats(formats)
    page = parse_page(page)
    sheet = parse_sheet(sheet_mm)
    report = progress or (lambda f, m: None)
    design = _as_design(design)
    _check_design(design)
    adapted = False
    if limits is not None:
        from ..calib.design import fit_to_limits

        fitted = fit_to_limits(design, limits, adapt)
        adapted = fitted.extra["fabrication"]["adapted"] is not None
        design = fitted
    elif adapt is not None:
        raise InputError("--adapt needs --process fdm, laser or print")
    bed = None if bed_mm is None else parse_bed(bed_mm)

    from . import printable
    from .lightbox import build_light_box, diffuser_panel, nest

    report(0.0, "laying out the light box")
    box = build_light_box(design, material_mm=material_mm, kerf_mm=kerf_mm)
    drawn = {n: p.compensated(kerf_mm) for n, p in box.panels.items()}
    placements = nest(list(drawn.values()), sheet)
    diffuser = diffuser_panel(box).compensated(kerf_mm)
    diffuser_place = nest([diffuser], sheet)
    n_sheets = 1 + max(p.sheet for p in placements)

    split = None
    if bed is not None:
        from . import bedsplit, solids

        report(0.02, f"splitting the printed light box for a {bed[0]:g}x{bed[1]:g} bed")
        one_piece = solids.printable_box(design)
        split = (one_piece, *bedsplit.split_box(one_piece, bed))
    drawing = printable.layout(design)
    tiles = printable.svg_tiles(drawing, page) if svg_tiles else []

    names = output_names(fmts, page, n_sheets)
    wanted = [n for f in fmts for n in names[f]]
    if split is not None:
        n_parts = len(split[2])
        for ext, fmt in (("step", Format.STEP), ("stl", Format.STL)):
            if fmt in fmts:
                wanted += [f"lightbox_part{i + 1}.{ext}" for i in range(n_parts)]
    wanted += [f"pattern_{page.value}_{name}.svg" for name, _ in tiles]
    if assembly:
        wanted.append("assembly.pdf")
    if adapted:
        wanted.append("design_adapted.json")
    wanted.append("fabrication.json")
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir} exists and is not a directory")
    if not overwrite:
        clash = [n for n in wanted if (out_dir / n).exists()]
        if clash:
            raise InputError(
                f"{out_dir / clash[0]} exists (use --overwrite to replace it)"
            )
    try:
        parent = out_dir.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".focalgrid-fabricate-", dir=parent))
    except OSError as exc:
        raise InputError(f"cannot write into {out_dir}: {exc}") from exc

    timings: dict[str, float] = {}
    try:

        def step(fraction: float, message: str, key: str, fn):
            report(fraction, message)
            t0 = time.perf_counter()
            fn()
            timings[key] = round(time.perf_counter() - t0, 3)

        need_solids = {Format.STEP, Format.STL, Format.THREE_MF} & set(fmts)
        parts = {}
        if need_solids:
            from . import solids

            def make_plate():
                parts["plate"], parts["strokes"] = solids.plate_parts(design)
                if Format.STEP in fmts or Format.STL in fmts:
                    parts["box"] = (
                        split[0] if split is not None else solids.printable_box(design)
                    )

            step(0.05, "building the pattern plate", "solids", make_plate)
        if Format.STEP in fmts:
            from build123d import Unit, export_step

            from . import solids

            def write_step():
                asm = solids.plate_assembly(parts["plate"], parts["strokes"])
                _ok(
                    export_step(
                        asm, tmp / "plate.step", unit=Unit.MM, write_pcurves=False
                    )
                )
                _ok(
                    export_step(
                        parts["box"], tmp / "lightbox_printed.step", unit=Unit.MM
                    )
                )
                rig = solids.rig(design, parts["plate"], parts["strokes"], parts["box"])
                _ok(
                    export_step(
                        rig, tmp / "rig.step", unit=Unit.MM, write_pcurves=False
                    )
                )

            step(0.3, "writing STEP", "step", write_step)
        if Format.STL in fmts:
            from build123d import export_stl

            def write_stl():
                for name, key in (
                    ("plate_body.stl", "plate"),
                    ("plate_strokes.stl", "strokes"),
                    ("lightbox_printed.stl", "box"),
                ):
                    _ok(
                        export_stl(
                            parts[key],
                            tmp / name,
                            tolerance=STL_TOLERANCE_MM,
                            angular_tolerance=STL_ANGULAR_TOLERANCE,
                        )
                    )

            step(0.55, "writing STL", "stl", write_stl)
        if split is not None and (Format.STEP in fmts or Format.STL in fmts):

            def write_split():
                from build123d import Unit, export_step, export_stl

                for i, part in enumerate(split[2]):
                    if Format.STEP in fmts:
                        _ok(
                            export_step(
                                part, tmp / f"lightbox_part{i + 1}.step", unit=Unit.MM
                            )
                        )
                    if Format.STL in fmts:
                        _ok(
                            export_stl(
                                part,
                                tmp / f"lightbox_part{i + 1}.stl",
                                tolerance=STL_TOLERANCE_MM,
                                angular_tolerance=STL_ANGULAR_TOLERANCE,
                            )
                        )

            step(0.6, "writing the light box's parts", "split", write_split)
        if Format.THREE_MF in fmts:
            from build123d import Mesher, Unit

            def write_3mf():
                m = Mesher(unit=Unit.MM)
                for key in ("plate", "strokes"):
                    m.add_shape(
                        parts[key],
                        linear_deflection=STL_TOLERANCE_MM,
                        angular_deflection=STL_ANGULAR_TOLERANCE,
                        part_number=key,
                    )
                # lib3mf sets the process's locale to "C" (ASCII) and leaves it:
                # put it back, or every later subprocess decodes UTF-8 as ASCII
                saved = locale.setlocale(locale.LC_ALL)
                try:
                    m.write(str(tmp / "plate.3mf"))
                finally:
                    locale.setlocale(locale.LC_ALL, saved)

            step(0.65, "writing 3MF", "3mf", write_3mf)
        if Format.SVG in fmts:
            step(
                0.8,
                "writing the printable pattern (SVG)",
                "pattern_svg",
                lambda: (tmp / "pattern.svg").write_text(
                    printable.svg_text(drawing), encoding="utf-8"
                ),
            )
        if Format.PDF in fmts:

            def write_pdf():
                printable.write_pdf_full(drawing, tmp / "pattern.pdf")
                printable.write_pdf_tiles(
                    drawing, tmp / f"pattern_{page.value}.pdf", page
                )

            step(0.85, "writing the printable pattern (PDF)", "pattern_pdf", write_pdf)
        if tiles:

            def write_svg_tiles():
                for name, text in tiles:
                    (tmp / f"pattern_{page.value}_{name}.svg").write_text(
                        text, encoding="utf-8"
                    )

            step(
                0.87, "tiling the printable pattern (SVG)", "svg_tiles", write_svg_tiles
            )
        if assembly:
            from . import assembly as assembly_sheet

            step(
                0.9,
                "drawing the assembly sheet",
                "assembly",
                lambda: assembly_sheet.write_assembly_pdf(
                    design,
                    tmp / "assembly.pdf",
                    panels=box,
                    diffuser_mm=box.diffuser_mm,
                    split=None if split is None else split[1:],
                ),
            )
        if Format.SVG in fmts or Format.DXF in fmts:
            from . import cutsheet

            def write_sheets():
                labels = {n: cutsheet.place_label(p, n) for n, p in drawn.items()}
                for i in range(n_sheets):
                    cut, eng = cutsheet.sheet_shapes(drawn, placements, labels, i)
                    if Format.SVG in fmts:
                        cutsheet.write_svg(
                            cut, eng, sheet, tmp / f"lightbox_sheet{i + 1}.svg"
                        )
                    if Format.DXF in fmts:
                        cutsheet.write_dxf(cut, eng, tmp / f"lightbox_sheet{i + 1}.dxf")
                parts = {"DIFFUSER": diffuser}
                lab = {"DIFFUSER": cutsheet.place_label(diffuser, "DIFFUSER")}
                cut, eng = cutsheet.sheet_shapes(parts, diffuser_place, lab, 0)
                if Format.SVG in fmts:
                    cutsheet.write_svg(cut, eng, sheet, tmp / "lightbox_diffuser.svg")
                if Format.DXF in fmts:
                    cutsheet.write_dxf(cut, eng, tmp / "lightbox_diffuser.dxf")

            step(0.92, "writing the laser-cut sheets", "cut_sheets", write_sheets)

        if adapted:
            design.save(tmp / "design_adapted.json")
        manifest = {
            "schema": "focalgrid.fabrication/1",
            "units": "mm",
            "formats": [f.value for f in fmts],
            "files": wanted[:-1],
            "design": {
                "alpha_deg": design.alpha_deg,
                "beta_deg": design.beta_deg,
                "lines_per_family": design.lines_per_family,
                "plate_mm": [
                    design.plate.width_mm,
                    design.plate.length_mm,
                    design.plate.thickness_mm,
                ],
            },
            "plate": {
                "stroke_depth_mm": _stroke_depth(design),
                "narrowest_stroke_mm": min(
                    min(st.width0_mm, st.width1_mm)
                    for fam in design.families
                    for st in fam.strokes
                ),
                "widest_stroke_mm": max(
                    max(st.width0_mm, st.width1_mm)
                    for fam in design.families
                    for st in fam.strokes
                ),
            },
            "light_box": box.info,
            "diffuser_sheet_mm": list(box.diffuser_mm),
            "sheet_mm": list(sheet),
            "sheets": n_sheets,
            "placements": [
                {
                    "panel": p.name,
                    "sheet": p.sheet + 1,
                    "rotated": p.rotated,
                    "offset_mm": list(p.offset),
                }
                for p in placements
            ],
            "page": page.value,
            "seconds": timings,
        }
        if limits is not None:
            manifest["process"] = design.extra["fabrication"]
        if split is not None:
            manifest["printed_parts"] = split_info(split)
        (tmp / "fabrication.json").write_text(
            json.dumps(manifest, indent=2), encoding="utf-8"
        )
        missing = [n for n in wanted if not (tmp / n).is_file()]
        if missing:  # pragma: no cover - an exporter silently wrote nothing
            raise RuntimeError(f"exporters did not write {missing}")
        report(0.98, "moving the files into place")
        out_dir.mkdir(exist_ok=True)
        written = []
        for n in wanted:
            os.replace(tmp / n, out_dir / n)
            written.append(out_dir / n)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    report(1.0, f"done in {time.perf_counter() - t_start:.1f} s")
    return written


def split_info(split) -> dict:
    """The split printed box for ``fabrication.json``."""
    from .bedsplit import JOINT_CLEARANCE_MM

    one_piece, plan, pieces = split
    out = []
    for name, part in zip(plan.names, pieces, strict=True):
        bb = part.bounding_box()
        out.append(
            {
                "name": name,
                "size_mm": [
                    round(bb.size.X, 3),
                    round(bb.size.Y, 3),
                    round(bb.size.Z, 3),
                ],
                "volume_mm3": round(part.volume, 1),
            }
        )
    return {
        "bed_mm": list(plan.bed_mm),
        "x_cuts_mm": list(plan.x_cuts),
        "y_cuts_mm": list(plan.y_cuts),
        "joint": "dovetail",
        "joint_clearance_mm": JOINT_CLEARANCE_MM,
        "one_piece_volume_mm3": round(one_piece.volume, 1),
        "parts": out,
    }


def _stroke_depth(design) -> float:
    from .solids import stroke_depth

    return stroke_depth(design)


def _ok(result) -> None:
    if result is False:
        raise RuntimeError("a build123d exporter reported failure")
