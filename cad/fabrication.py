"""The fabrication run: every fabrication file of a design, written atomically (mm).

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
import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from ..calib.core import InputError, describe_os_error, native_messages
from .options import (
    FabricationOptions,
    Format,
    Page,
    parse_bed,
    parse_formats,
    parse_page,
    parse_sheet,
)

if TYPE_CHECKING:
    from ..calib.pattern import Design, MakerLimits
    from .lightbox import LightBoxGeometry, Panel

STEP, STL, MF3 = Format.STEP, Format.STL, Format.THREE_MF
SVG, DXF, PDF = Format.SVG, Format.DXF, Format.PDF

STL_TOLERANCE_MM = 0.005
STL_ANGULAR_TOLERANCE = 0.1


def _as_design(design):
    from ..calib.pattern import Design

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
    options: FabricationOptions | None = None,
    *,
    progress: Callable[[float, str], None] | None = None,
) -> list[Path]:
    """Write the fabrication files of ``design`` into ``out_dir``.

    Args:
        design (Design): the pattern design (a dict in the JSON schema or a path to
            a design file are accepted too).
        out_dir (str | Path): output directory (created if missing).
        options (FabricationOptions | None): the formats and the machine.
            Defaults to ``FabricationOptions()`` (every format).
        progress (Callable[[float, str], None] | None): called with a fraction in
            [0, 1] and a message as the work goes on. Defaults to None.

    Returns:
        list[Path]: the files written (in ``out_dir``).

    Raises:
        InputError: on bad input (no file is written then).
    """
    o = FabricationOptions() if options is None else options
    t_start = time.perf_counter()
    report = progress or (lambda f, m: None)
    job = _Job(
        *_checked_inputs(design, o.formats, o.page, o.sheet_mm, o.limits, o.adapt),
        material_mm=o.material_mm,
        kerf_mm=o.kerf_mm,
        bed=None if o.bed_mm is None else parse_bed(o.bed_mm),
        assembly=o.assembly,
    )
    job.lay_out(o.svg_tiles, report)
    out_dir = Path(out_dir)
    wanted = job.file_names()
    _check_out_dir(out_dir, wanted, o.overwrite)
    tmp = _staging_dir(out_dir)
    try:  # (also on Ctrl-C and, from the command line, SIGTERM)
        try:
            timings = _Writer(job, tmp).write_all(report)
            job.write_records(tmp, wanted[:-1], timings)
        except OSError as exc:
            raise InputError(
                f"cannot write the fabrication files for {out_dir}: "
                f"{describe_os_error(exc)}"
            ) from exc
        written = _move_into_place(tmp, out_dir, wanted, report)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    report(1.0, f"done in {time.perf_counter() - t_start:.1f} s")
    return written


def _checked_inputs(design, formats, page, sheet_mm, limits, adapt) -> tuple:
    """(design, formats, page, sheet, limits, adapted): the inputs parsed and
    checked, the design fitted to the process's ``limits`` (if any)."""
    fmts = parse_formats(formats)
    page = parse_page(page)
    sheet = parse_sheet(sheet_mm)
    design = _as_design(design)
    _check_design(design)
    adapted = False
    if limits is not None:
        from ..calib.pattern import fit_to_limits

        design = fit_to_limits(design, limits, adapt)
        adapted = design.extra["fabrication"]["adapted"] is not None
    elif adapt is not None:
        raise InputError("--adapt needs --process fdm, laser or print")
    return design, fmts, page, sheet, limits, adapted


@dataclass
class _Job:
    """What :func:`fabricate` makes: the checked inputs, then (:meth:`lay_out`)
    everything laid out before a file is written."""

    design: Design
    fmts: list[Format]
    page: Page
    sheet: tuple[float, float]
    limits: MakerLimits | None
    adapted: bool
    material_mm: float
    kerf_mm: float
    bed: tuple[float, float] | None
    assembly: bool
    #: set by :meth:`lay_out`
    box: LightBoxGeometry | None = None
    drawn: dict = field(default_factory=dict)
    placements: list = field(default_factory=list)
    diffuser: Panel | None = None
    diffuser_place: list = field(default_factory=list)
    n_sheets: int = 0
    split: tuple | None = None
    drawing: object = None
    tiles: list = field(default_factory=list)
    sheet_squares: list = field(default_factory=list)  # per box sheet, or None
    diffuser_square: object = None

    def wants(self, *fmts: Format) -> bool:
        """Whether any of ``fmts`` is to be written."""
        return any(f in self.fmts for f in fmts)

    def lay_out(self, svg_tiles: bool, report) -> None:
        """The laser-cut box's panels (kerf-compensated) nested on the sheets and
        the diffuser on its own, the printed box split for the bed, the printable
        pattern and its tiles."""
        from . import printable
        from .lightbox import (
            build_light_box,
            diffuser_panel,
            nest,
            occupied_boxes,
            sheet_square,
        )

        report(0.0, "laying out the light box")
        k = self.kerf_mm
        self.box = build_light_box(self.design, material_mm=self.material_mm, kerf_mm=k)
        self.drawn = {n: p.compensated(k) for n, p in self.box.panels.items()}
        self.placements = nest(list(self.drawn.values()), self.sheet)
        self.diffuser = diffuser_panel(self.box).compensated(k)
        self.diffuser_place = nest([self.diffuser], self.sheet)
        self.n_sheets = 1 + max(p.sheet for p in self.placements)
        self.sheet_squares = [
            sheet_square(occupied_boxes(self.drawn, self.placements, i), self.sheet)
            for i in range(self.n_sheets)
        ]
        self.diffuser_square = sheet_square(
            occupied_boxes({"DIFFUSER": self.diffuser}, self.diffuser_place, 0),
            self.sheet,
        )
        if self.bed is not None:
            from . import bedsplit, solids

            bed = self.bed
            report(
                0.02, f"splitting the printed light box for a {bed[0]:g}x{bed[1]:g} bed"
            )
            one_piece = solids.printable_box(self.design)
            self.split = (one_piece, *bedsplit.split_box(one_piece, bed))
        self.drawing = printable.layout(self.design)
        self.tiles = printable.svg_tiles(self.drawing, self.page) if svg_tiles else []

    def file_names(self) -> list[str]:
        """Every file to write, ``fabrication.json`` last."""
        names = output_names(self.fmts, self.page, self.n_sheets)
        wanted = [n for f in self.fmts for n in names[f]]
        if self.split is not None:
            n_parts = len(self.split[2])
            for ext, fmt in (("step", Format.STEP), ("stl", Format.STL)):
                if fmt in self.fmts:
                    wanted += [f"lightbox_part{i + 1}.{ext}" for i in range(n_parts)]
        wanted += [f"pattern_{self.page.value}_{name}.svg" for name, _ in self.tiles]
        if self.assembly:
            wanted.append("assembly.pdf")
        if self.adapted:
            wanted.append("design_adapted.json")
        wanted.append("fabrication.json")
        return wanted

    def write_records(self, tmp: Path, files: list[str], timings: dict) -> None:
        """``design_adapted.json`` (if the design changed) and
        ``fabrication.json`` listing ``files``."""
        if self.adapted:
            self.design.save(tmp / "design_adapted.json")
        (tmp / "fabrication.json").write_text(
            json.dumps(_manifest(self, files, timings), indent=2), encoding="utf-8"
        )


def _check_out_dir(out_dir: Path, wanted: list[str], overwrite: bool) -> None:
    """Refuse an ``out_dir`` that is a file, or (without ``overwrite``) one that
    holds a file to write."""
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"{out_dir} exists and is not a directory")
    if not overwrite:
        clash = [n for n in wanted if (out_dir / n).exists()]
        if clash:
            raise InputError(
                f"{out_dir / clash[0]} exists (use --overwrite to replace it)"
            )


def _staging_dir(out_dir: Path) -> Path:
    """A fresh temporary directory next to ``out_dir``."""
    try:
        parent = out_dir.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        return Path(tempfile.mkdtemp(prefix=".focalgrid-fabricate-", dir=parent))
    except OSError as exc:
        raise InputError(f"cannot write into {out_dir}: {exc}") from exc


def _move_into_place(tmp: Path, out_dir: Path, wanted: list[str], report):
    """Move every file of ``wanted`` from ``tmp`` into ``out_dir``."""
    missing = [n for n in wanted if not (tmp / n).is_file()]
    if missing:  # pragma: no cover - an exporter silently wrote nothing
        raise RuntimeError(f"exporters did not write {missing}")
    report(0.98, "moving the files into place")
    made = not out_dir.exists()
    written = []
    try:
        out_dir.mkdir(exist_ok=True)
        for n in wanted:
            os.replace(tmp / n, out_dir / n)
            written.append(out_dir / n)
    except OSError as exc:
        if made:  # a folder this run made holds nothing of a failed run
            for w in written:
                w.unlink(missing_ok=True)
            shutil.rmtree(out_dir, ignore_errors=True)
        raise InputError(
            f"cannot move the fabrication files into {out_dir}: "
            f"{describe_os_error(exc)}"
        ) from exc
    return written


class _Writer:
    """Writes a laid-out :class:`_Job`'s files into ``tmp``, one method per step
    (:meth:`write_all` runs them in order, timing each)."""

    def __init__(self, job: _Job, tmp: Path):
        self.job = job
        self.tmp = tmp
        self.parts: dict = {}

    def steps(self) -> list[tuple[bool, float, str, str, Callable[[], None]]]:
        """(wanted, progress fraction, message, timing key, method) per step."""
        job = self.job
        return [
            (job.wants(STEP, STL, MF3), 0.05, "building the pattern plate", "solids",
             self.make_solids),
            (job.wants(STEP), 0.3, "writing STEP", "step", self.write_step),
            (job.wants(STL), 0.55, "writing STL", "stl", self.write_stl),
            (job.split is not None and job.wants(STEP, STL), 0.6,
             "writing the light box's parts", "split", self.write_split),
            (job.wants(MF3), 0.65, "writing 3MF", "3mf", self.write_3mf),
            (job.wants(SVG), 0.8, "writing the printable pattern (SVG)",
             "pattern_svg", self.write_pattern_svg),
            (job.wants(PDF), 0.85, "writing the printable pattern (PDF)",
             "pattern_pdf", self.write_pattern_pdf),
            (bool(job.tiles), 0.87, "tiling the printable pattern (SVG)",
             "svg_tiles", self.write_svg_tiles),
            (job.assembly, 0.9, "drawing the assembly sheet", "assembly",
             self.write_assembly),
            (job.wants(SVG, DXF), 0.92, "writing the laser-cut sheets",
             "cut_sheets", self.write_cut_sheets),
        ]  # fmt: skip

    def write_all(self, report) -> dict[str, float]:
        """Run every wanted step; returns each one's seconds. What the native
        libraries print meanwhile (OCCT, fontconfig) is caught, not shown."""
        timings: dict[str, float] = {}
        for wanted, fraction, message, key, method in self.steps():
            if wanted:
                report(fraction, message)
                t0 = time.perf_counter()
                with native_messages():
                    method()
                timings[key] = round(time.perf_counter() - t0, 3)
        return timings

    def make_solids(self) -> None:
        from . import solids

        job, parts = self.job, self.parts
        parts["plate"], parts["strokes"] = solids.plate_parts(job.design)
        if job.wants(STEP, STL):
            parts["box"] = (
                job.split[0]
                if job.split is not None
                else solids.printable_box(job.design)
            )

    def write_step(self) -> None:
        from . import solids

        p, tmp = self.parts, self.tmp
        asm = solids.plate_assembly(p["plate"], p["strokes"])
        _export_step(asm, tmp / "plate.step", write_pcurves=False)
        _export_step(p["box"], tmp / "lightbox_printed.step")
        rig = solids.rig(self.job.design, p["plate"], p["strokes"], p["box"])
        _export_step(rig, tmp / "rig.step", write_pcurves=False)

    def write_stl(self) -> None:
        for name, key in (
            ("plate_body.stl", "plate"),
            ("plate_strokes.stl", "strokes"),
            ("lightbox_printed.stl", "box"),
        ):
            _export_stl(self.parts[key], self.tmp / name)

    def write_split(self) -> None:
        for i, part in enumerate(self.job.split[2]):
            if self.job.wants(STEP):
                _export_step(part, self.tmp / f"lightbox_part{i + 1}.step")
            if self.job.wants(STL):
                _export_stl(part, self.tmp / f"lightbox_part{i + 1}.stl")

    def write_3mf(self) -> None:
        from .mesh3mf import write_3mf

        bodies = {key: self.parts[key] for key in ("plate", "strokes")}
        write_3mf(
            bodies,
            self.tmp / "plate.3mf",
            linear=STL_TOLERANCE_MM,
            angular=STL_ANGULAR_TOLERANCE,
        )

    def write_pattern_svg(self) -> None:
        from . import printable

        text = printable.svg_text(self.job.drawing)
        (self.tmp / "pattern.svg").write_text(text, encoding="utf-8")

    def write_pattern_pdf(self) -> None:
        from . import printable

        job = self.job
        printable.write_pdf_full(job.drawing, self.tmp / "pattern.pdf")
        printable.write_pdf_tiles(
            job.drawing, self.tmp / f"pattern_{job.page.value}.pdf", job.page
        )

    def write_svg_tiles(self) -> None:
        for name, text in self.job.tiles:
            path = self.tmp / f"pattern_{self.job.page.value}_{name}.svg"
            path.write_text(text, encoding="utf-8")

    def write_assembly(self) -> None:
        from . import assembly as assembly_sheet

        job = self.job
        assembly_sheet.write_assembly_pdf(
            job.design,
            self.tmp / "assembly.pdf",
            panels=job.box,
            diffuser_mm=job.box.diffuser_mm,
            split=None if job.split is None else job.split[1:],
        )

    def write_cut_sheets(self) -> None:
        """The box's panels sheet by sheet, then the diffuser on its own."""
        from . import cutsheet

        job = self.job
        labels = {n: cutsheet.place_label(p, n) for n, p in job.drawn.items()}
        for i in range(job.n_sheets):
            cut, eng = cutsheet.sheet_shapes(job.drawn, job.placements, labels, i)
            eng += self._square(job.sheet_squares[i])
            self._write_sheet(cut, eng, f"lightbox_sheet{i + 1}")
        parts = {"DIFFUSER": job.diffuser}
        lab = {"DIFFUSER": cutsheet.place_label(job.diffuser, "DIFFUSER")}
        cut, eng = cutsheet.sheet_shapes(parts, job.diffuser_place, lab, 0)
        eng += self._square(job.diffuser_square)
        self._write_sheet(cut, eng, "lightbox_diffuser")

    @staticmethod
    def _square(square) -> list:
        from . import cutsheet

        return [] if square is None else cutsheet.square_shapes(square)

    def _write_sheet(self, cut, eng, stem: str) -> None:
        from . import cutsheet

        if self.job.wants(SVG):
            cutsheet.write_svg(cut, eng, self.job.sheet, self.tmp / f"{stem}.svg")
        if self.job.wants(DXF):
            cutsheet.write_dxf(cut, eng, self.tmp / f"{stem}.dxf")


def _export_step(shape, path: Path, **kwargs) -> None:
    from build123d import Unit, export_step

    try:
        result = export_step(shape, path, unit=Unit.MM, **kwargs)
    except RuntimeError as exc:  # build123d raises on a failed write
        if "Failed to write" not in str(exc):
            raise
        result = False
    _ok(result, path)


def _export_stl(shape, path: Path) -> None:
    from build123d import export_stl

    _ok(
        export_stl(
            shape,
            path,
            tolerance=STL_TOLERANCE_MM,
            angular_tolerance=STL_ANGULAR_TOLERANCE,
        ),
        path,
    )


def _manifest(job: _Job, files: list[str], timings: dict) -> dict:
    """``fabrication.json``: parameters, dimensions, the files."""
    design, box = job.design, job.box
    manifest = {
        "schema": "focalgrid.fabrication/1",
        "units": "mm",
        "formats": [f.value for f in job.fmts],
        "files": files,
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
        "plate": _plate_info(design),
        "light_box": box.info,
        "diffuser_sheet_mm": list(box.diffuser_mm),
        "sheet_mm": list(job.sheet),
        "sheets": job.n_sheets,
        "placements": [
            {
                "panel": p.name,
                "sheet": p.sheet + 1,
                "rotated": p.rotated,
                "offset_mm": list(p.offset),
            }
            for p in job.placements
        ],
        "page": job.page.value,
        "reference_squares": _square_info(job),
        "seconds": timings,
    }
    if job.limits is not None:
        manifest["process"] = design.extra["fabrication"]
    if job.split is not None:
        manifest["printed_parts"] = split_info(job.split)
    return manifest


def _square_info(job: _Job) -> dict:
    """Where the reference squares are: the plate's (on the 1:1 pattern and the
    printed plate, plate mm) and each cut sheet's (sheet mm, or null)."""
    sq = job.design.reference_square
    sheets = {
        f"lightbox_sheet{i + 1}": None if q is None else q.to_dict()
        for i, q in enumerate(job.sheet_squares)
    }
    sheets["lightbox_diffuser"] = (
        None if job.diffuser_square is None else job.diffuser_square.to_dict()
    )
    return {"plate": None if sq is None else sq.to_dict(), "cut_sheets": sheets}


def _plate_info(design) -> dict:
    """The plate's stroke depth and its narrowest and widest stroke (mm)."""
    strokes = [st for fam in design.families for st in fam.strokes]
    return {
        "stroke_depth_mm": _stroke_depth(design),
        "narrowest_stroke_mm": min(min(st.width0_mm, st.width1_mm) for st in strokes),
        "widest_stroke_mm": max(max(st.width0_mm, st.width1_mm) for st in strokes),
    }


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


def _ok(result, path: Path) -> None:
    """An exporter's False as the error: it fails when it cannot write (a full
    disk, a file-size limit), which is the machine's, not a bug."""
    if result is False:
        raise InputError(
            f"cannot write {path.name}: build123d's exporter failed (is the disk "
            "full, or the folder not writable?)"
        )
