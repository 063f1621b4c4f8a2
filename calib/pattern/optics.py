"""A real lens in front of the pattern: depth of field, diffraction and whether the
strokes stay apart in the image (issue 14; not in the paper).

Thin-lens optics with distances measured along the optical axis from the lens
(the camera centre of the pinhole model). For a lens of focal length f focused at
distance s with f-number N (aperture diameter A = f / N), a point at depth d images
to a blur circle of diameter on the sensor

    c(d) = A · f · |d − s| / (d · (s − f)),

zero at d = s. The focus that makes the near and far edges of the pattern equally
blurred is the harmonic mean s = 2 d_n d_f / (d_n + d_f). Diffraction spreads a
point into an Airy disc whose first dark ring has diameter 2.44 λ N_w, with the
working f-number N_w = N (1 + m) and magnification m = f / (s − f). The two are
combined in quadrature as a size of the blur spot (a rule of thumb: the defocus
disc and the Airy disc are not Gaussian).

"Resolvable" here means: the clear gap between neighbouring strokes in the image is
at least :data:`RESOLVABLE_GAP_FACTOR` times the combined spread at the worst
(near or far) edge, which is where the calibrator fits the strokes over (about)
their whole length. The factor is measured (``scripts/bench_defocus.py``,
docs/optics.md); below it the calibrator keeps to the sharper part of each stroke,
f stays unbiased and inside its interval down to a gap of about 0.3 spreads, but
σ_f grows.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import asdict, dataclass

import numpy as np

from ..core import InputError
from ..grid import profile_variances

#: Default wavelength (nm): the middle of the visible band (green).
WAVELENGTH_NM = 550.0

#: Clear gap between strokes, in units of the combined spread, from which the
#: calibrator fits 90 % of the strokes' length or more: measured on a calibrated
#: model of depth-of-field renders (benchmarks/defocus.md: gap/spread 1.0 with
#: 31 lines, 1.6 with 21).
RESOLVABLE_GAP_FACTOR = 1.5

#: The f-numbers searched for the resolvable range.
F_NUMBER_RANGE = (1.0, 64.0)


@dataclass(frozen=True)
class OpticsParams:
    """The lens set-up in front of the pattern.

    Args:
        f_number (float): the aperture's f-number N.
        focus_distance_mm (float | None): focus distance from the lens along the
            optical axis. Defaults to the one that balances the near and far blur.
        pixel_pitch_um (float | None): the sensor's pixel pitch. Defaults to the
            sensor width over the frame width.
        wavelength_nm (float): light wavelength for diffraction. Defaults to 550.
    """

    f_number: float
    focus_distance_mm: float | None = None
    pixel_pitch_um: float | None = None
    wavelength_nm: float = WAVELENGTH_NM

    def check(self) -> OpticsParams:
        """Raises InputError on a value no lens has; returns self."""
        if not (math.isfinite(self.f_number) and self.f_number > 0):
            raise InputError(f"f-number must be positive, got {self.f_number:g}")
        for name in ("focus_distance_mm", "pixel_pitch_um"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise InputError(f"{name.replace('_', ' ')} must be positive, got {v}")
        if not 200.0 <= self.wavelength_nm <= 2000.0:
            raise InputError(
                f"wavelength must be 200-2000 nm, got {self.wavelength_nm:g}"
            )
        return self


@dataclass(frozen=True)
class OpticsReport:
    """Blur, diffraction and resolvability of one design through one lens set-up.

    Spreads are diameters in pixels. ``resolvable_f_numbers`` is the (lo, hi) range
    of f-numbers over which the strokes stay resolvable at the focus distance
    used, or None when none does.
    """

    f_number: float
    focus_distance_mm: float
    focal_length_mm: float
    pixel_pitch_um: float
    wavelength_nm: float
    near_mm: float
    far_mm: float
    blur_px_near: float
    blur_px_far: float
    diffraction_px: float
    spread_px: float
    clear_gap_px: float
    resolvable: bool
    resolvable_f_numbers: tuple[float, float] | None
    advice: tuple[str, ...]

    def to_dict(self) -> dict:
        """The design JSON's ``optics`` block."""
        d = asdict(self)
        d["advice"] = list(self.advice)
        if self.resolvable_f_numbers is not None:
            d["resolvable_f_numbers"] = list(self.resolvable_f_numbers)
        d["resolvable_gap_factor"] = RESOLVABLE_GAP_FACTOR
        return d


def blur_circle_mm(
    focal_length_mm: float, f_number: float, focus_mm: float, depth_mm
) -> np.ndarray:
    """Defocus blur circle diameter on the sensor (mm) of points at ``depth_mm``.

    Args:
        focal_length_mm (float): f.
        f_number (float): N.
        focus_mm (float): focus distance s (> f).
        depth_mm (float | ndarray): depth d along the optical axis (> 0).

    Returns:
        ndarray: A f |d − s| / (d (s − f)), A = f / N.
    """
    f, s = float(focal_length_mm), float(focus_mm)
    if s <= f:
        raise InputError(f"focus distance {s:g} mm is inside the focal length {f:g} mm")
    d = np.asarray(depth_mm, dtype=float)
    return (f / f_number) * f * np.abs(d - s) / (d * (s - f))


def balanced_focus_mm(near_mm: float, far_mm: float) -> float:
    """The focus distance at which the near and far depths blur equally: their
    harmonic mean 2 d_n d_f / (d_n + d_f)."""
    return 2.0 * near_mm * far_mm / (near_mm + far_mm)


def airy_diameter_mm(
    f_number: float, wavelength_nm: float, *, magnification: float = 0.0
) -> float:
    """Diameter (mm) of the Airy disc's first dark ring, 2.44 λ N (1 + m)."""
    return 2.44 * wavelength_nm * 1e-6 * f_number * (1.0 + magnification)


def pattern_depths_mm(design) -> tuple[float, float]:
    """Nearest and farthest depth (mm, along the optical axis) of the grid region's
    corners (:attr:`calib.design.Design.region_mm`)."""
    pts = np.asarray(design.region_mm, dtype=float)
    T = np.asarray(design.T_cam_plate, dtype=float)
    z = T[2, 0] * pts[:, 0] + T[2, 1] * pts[:, 1] + T[2, 3]
    return float(z.min()), float(z.max())


def clear_gap_px(design) -> float:
    """The narrowest clear gap (px) between neighbouring strokes of one family in
    the image: the distance between their centre lines at the nearer stroke's
    midpoint, less the stroke width."""
    gaps = []
    for seg in design.image_segments_px():
        for a, b in itertools.pairwise(seg):
            mid = 0.5 * (a[0] + a[1])
            d = b[1] - b[0]
            n = np.array([-d[1], d[0]]) / np.hypot(*d)
            gaps.append(abs(float(np.dot(mid - b[0], n))))
    if not gaps:
        raise InputError("the design has fewer than two strokes in a family")
    return min(gaps) - float(design.stroke_width_px)


def _focal_length_mm(design, pitch_mm: float) -> float:
    if design.lens_mm:
        return float(design.lens_mm)
    return float(design.camera.focal_length_px) * pitch_mm


def _pitch_mm(design, params: OpticsParams) -> float:
    if params.pixel_pitch_um is not None:
        return params.pixel_pitch_um * 1e-3
    if design.sensor_width_mm:
        return float(design.sensor_width_mm) / float(design.camera.width_px)
    raise InputError(
        "the pixel pitch is unknown: give --pixel-pitch-um or --sensor-width"
    )


def _spread_px(f_mm, pitch_mm, n, s, near, far, wavelength_nm):
    blur = blur_circle_mm(f_mm, n, s, [near, far]) / pitch_mm
    airy = airy_diameter_mm(n, wavelength_nm, magnification=f_mm / (s - f_mm))
    airy_px = airy / pitch_mm
    return blur, airy_px, float(np.hypot(blur, airy_px).max())


def resolvable_f_numbers(
    design, params: OpticsParams, *, focus_mm: float | None = None
) -> tuple[float, float] | None:
    """The f-numbers (lo, hi) over which the combined spread at the pattern's worst
    edge stays within the clear gap / :data:`RESOLVABLE_GAP_FACTOR` (defocus falls
    and diffraction grows with N, so the set is one interval), or None."""
    pitch = _pitch_mm(design, params)
    f_mm = _focal_length_mm(design, pitch)
    near, far = pattern_depths_mm(design)
    s = focus_mm or params.focus_distance_mm or balanced_focus_mm(near, far)
    limit = clear_gap_px(design) / RESOLVABLE_GAP_FACTOR

    def ok(n: float) -> bool:
        return (
            _spread_px(f_mm, pitch, n, s, near, far, params.wavelength_nm)[2] <= limit
        )

    grid = np.geomspace(*F_NUMBER_RANGE, 241)
    good = [n for n in grid if ok(n)]
    if not good:
        return None

    def edge(inside: float, outside: float) -> float:
        for _ in range(50):
            mid = math.sqrt(inside * outside)
            inside, outside = (mid, outside) if ok(mid) else (inside, mid)
        return inside

    i0 = int(np.searchsorted(grid, good[0]))
    i1 = int(np.searchsorted(grid, good[-1]))
    lo = good[0] if i0 == 0 else edge(good[0], grid[i0 - 1])
    hi = good[-1] if i1 == len(grid) - 1 else edge(good[-1], grid[i1 + 1])
    return (float(lo), float(hi))


def optics_report(design, params: OpticsParams) -> OpticsReport:
    """Blur at the near and far edges, diffraction, the combined spread and the
    resolvable f-number range of ``design`` through the lens set-up ``params``,
    with what to change when it is out of range.

    Args:
        design (Design): the pattern (its camera, pose and strokes).
        params (OpticsParams): the lens set-up.

    Returns:
        OpticsReport: the numbers, in px on the sensor.
    """
    params.check()
    pitch = _pitch_mm(design, params)
    f_mm = _focal_length_mm(design, pitch)
    near, far = pattern_depths_mm(design)
    s = params.focus_distance_mm or balanced_focus_mm(near, far)
    n = float(params.f_number)
    blur, airy_px, spread = _spread_px(
        f_mm, pitch, n, s, near, far, params.wavelength_nm
    )
    gap = clear_gap_px(design)
    ok = spread * RESOLVABLE_GAP_FACTOR <= gap
    rng = resolvable_f_numbers(design, params, focus_mm=s)
    advice: list[str] = []
    if rng is None:
        advice.append(
            "no f-number keeps the strokes apart at this distance: move back with a "
            "larger plate (--plate-width-mm), use fewer lines (--lines) or wider "
            "strokes (--stroke-width-px)"
        )
    elif n < rng[0]:
        advice.append(
            f"stop down to f/{rng[0]:.1f} or beyond (depth of field), move back "
            "with a larger plate, or use fewer lines and wider strokes "
            "(--optimize-for-optics)"
        )
    elif n > rng[1]:
        advice.append(
            f"open up to f/{rng[1]:.1f} or wider (diffraction), or use fewer lines "
            "or wider strokes"
        )
    return OpticsReport(
        f_number=n,
        focus_distance_mm=float(s),
        focal_length_mm=f_mm,
        pixel_pitch_um=pitch * 1e3,
        wavelength_nm=float(params.wavelength_nm),
        near_mm=near,
        far_mm=far,
        blur_px_near=float(blur[0]),
        blur_px_far=float(blur[1]),
        diffraction_px=float(airy_px),
        spread_px=spread,
        clear_gap_px=gap,
        resolvable=bool(ok),
        resolvable_f_numbers=rng,
        advice=tuple(advice),
    )


def summary_lines(report: OpticsReport) -> list[str]:
    """The design summary's optics lines."""
    r = report
    lines = [
        f"optics      f/{r.f_number:g}, focus {r.focus_distance_mm:.1f} mm "
        f"(pattern {r.near_mm:.1f}-{r.far_mm:.1f} mm), pixel {r.pixel_pitch_um:.2f} µm:"
        f" blur {r.blur_px_near:.1f} px near, {r.blur_px_far:.1f} px far, "
        f"diffraction {r.diffraction_px:.1f} px ({r.wavelength_nm:g} nm)",
        f"            combined spread {r.spread_px:.1f} px against a clear gap of "
        f"{r.clear_gap_px:.1f} px between strokes: "
        + ("resolvable" if r.resolvable else "NOT resolvable"),
    ]
    if r.resolvable_f_numbers is not None:
        lo, hi = r.resolvable_f_numbers
        top = "" if hi < F_NUMBER_RANGE[1] else " and beyond"
        lines.append(
            f"            resolvable from f/{lo:.1f} to f/{hi:.1f}{top} at this focus"
            f" (gap ≥ {RESOLVABLE_GAP_FACTOR:g}× spread: the strokes fitted along"
            " their whole length)"
        )
    lines += [f"            {a}" for a in r.advice]
    return lines


def _image_point_depth_mm(design, px: np.ndarray) -> float:
    """Depth (mm) of the plate point seen at image point ``px``: the viewing ray
    (x − cx, y − cy, f) met with the plate's plane."""
    T = np.asarray(design.T_cam_plate, dtype=float)
    cam = design.camera
    ray = np.array(
        [
            (px[0] - cam.cx) / cam.focal_length_px,
            (px[1] - cam.cy) / cam.focal_length_px,
            1.0,
        ]
    )
    normal, origin = T[:3, 2], T[:3, 3]
    return float(normal @ origin / (normal @ ray))


def measure_defocus_px(
    blurred: np.ndarray, sharp: np.ndarray, design, *, report: OpticsReport
) -> list[dict]:
    """Defocus blur measured on a render with depth of field against a pinhole
    render of the same design, at the midpoints between crossings of every stroke
    (away from the other family), next to the thin-lens prediction there.

    Args:
        blurred (ndarray (H, W)): grey render through the lens, in linear light
            (:func:`.imageio.srgb_to_linear` of a PNG render).
        sharp (ndarray (H, W)): pinhole render of the same scene, likewise.
        design (Design): the design rendered.
        report (OpticsReport): the lens set-up (focus, f-number, pitch).

    Returns:
        list[dict]: ``depth_mm``, ``predicted_px`` (defocus only; Cycles renders no
        diffraction), ``measured_px`` and ``contained`` (whether the blurred
        profile fits in its window, so that the measurement holds) per sampled
        point.
    """
    segs = design.image_segments_px()
    out = []
    for k in (0, 1):
        others = segs[1 - k]
        for a, b in segs[k]:
            ts = sorted(t for t in _crossings(a, b, others) if 0.0 < t < 1.0)
            for t0, t1 in itertools.pairwise(ts):
                t = 0.5 * (t0 + t1)
                c = a + t * (b - a)
                half = 0.45 * (t1 - t0) * float(np.hypot(*(b - a)))
                (v1, ink1), (v0, ink0) = (
                    profile_variances(
                        img,
                        c[None],
                        (b - a)[None],
                        np.array([half]),
                        with_ink=True,
                    )
                    for img in (blurred, sharp)
                )
                v1, v0, ink1, ink0 = (float(v[0]) for v in (v1, v0, ink1, ink0))
                if not (np.isfinite(v1) and np.isfinite(v0)):
                    continue
                depth = _image_point_depth_mm(design, c)
                pred = blur_circle_mm(
                    report.focal_length_mm,
                    report.f_number,
                    report.focus_distance_mm,
                    depth,
                ) / (report.pixel_pitch_um * 1e-3)
                out.append(
                    {
                        "depth_mm": depth,
                        "predicted_px": float(pred),
                        "measured_px": 4.0 * math.sqrt(max(v1 - v0, 0.0)),
                        # blur adds light, not ink: the window holds the blurred
                        # stroke when it holds (about) all of the sharp one's ink;
                        # else the blur is wider than the gap to the next stroke
                        # and cannot be measured there
                        "contained": bool(ink1 >= 0.95 * ink0),
                    }
                )
    return out


def _crossings(a: np.ndarray, b: np.ndarray, others: np.ndarray) -> list[float]:
    """Parameters t along a→b where it meets the lines through ``others`` (n, 2, 2)."""
    d = b - a
    ts = []
    for p, q in others:
        e = q - p
        den = d[0] * e[1] - d[1] * e[0]
        if abs(den) > 1e-12:
            w = p - a
            ts.append(float((w[0] * e[1] - w[1] * e[0]) / den))
    return ts


def optimize_for_optics(params, optics: OpticsParams):
    """The design of ``params`` with its number of lines and stroke width chosen
    for the lens: strokes widened to the combined spread (when it is wider than
    ``params.stroke_width_px``), then the most lines (odd, at most as many as the
    design would have without the optics, or ``params.lines_per_family``) whose
    clear gap stays at least :data:`RESOLVABLE_GAP_FACTOR` times the spread at the
    worst edge. The depths, and so the spread, do not depend on either.

    Args:
        params (DesignParams): the camera and wishes (``lines_per_family``: an
            upper bound, or None).
        optics (OpticsParams): the lens set-up.

    Returns:
        Design: with ``extra["optics_optimization"]``: ``spread_px``,
        ``stroke_width_px`` and ``lines_per_family`` before and after,
        ``clear_gap_px`` after, ``changed`` (list of what changed).

    Raises:
        InputError: when not even 3 lines keep the strokes apart (with what to
            change).
    """
    from dataclasses import replace

    from .design import design_pattern

    optics.check()
    base = design_pattern(params)
    spread = optics_report(base, optics).spread_px
    width = max(float(params.stroke_width_px), round(spread, 1))
    need = RESOLVABLE_GAP_FACTOR * spread
    best = None
    for n in range(3, base.lines_per_family + 1, 2):
        try:
            d = design_pattern(
                replace(params, lines_per_family=n, stroke_width_px=width)
            )
        except InputError:
            break
        if clear_gap_px(d) < need:
            break
        best = d
    if best is None:
        rng = resolvable_f_numbers(base, optics)
        hint = (
            f"stop down to f/{rng[0]:.1f}, " if rng and optics.f_number < rng[0] else ""
        )
        raise InputError(
            f"even 3 lines of {width:g} px would merge at f/{optics.f_number:g} "
            f"(spread {spread:.1f} px): {hint}move back with a larger plate "
            "(--plate-width-mm) or use a longer frame"
        )
    changed = [
        name
        for name, a, b in (
            ("lines_per_family", base.lines_per_family, best.lines_per_family),
            ("stroke_width_px", base.stroke_width_px, best.stroke_width_px),
        )
        if a != b
    ]
    record = {
        "f_number": float(optics.f_number),
        "spread_px": float(spread),
        "resolvable_gap_factor": RESOLVABLE_GAP_FACTOR,
        "lines_per_family_before": int(base.lines_per_family),
        "stroke_width_px_before": float(base.stroke_width_px),
        "lines_per_family": int(best.lines_per_family),
        "stroke_width_px": float(best.stroke_width_px),
        "clear_gap_px": float(clear_gap_px(best)),
        "changed": changed,
    }
    return replace(best, extra={**best.extra, "optics_optimization": record})


def optimization_lines(design) -> list[str]:
    """The design summary's line on what ``--optimize-for-optics`` changed."""
    r = design.extra.get("optics_optimization")
    if not r:
        return []
    if not r["changed"]:
        return [
            f"optimized   for f/{r['f_number']:g}: nothing to change ("
            f"{r['lines_per_family']} lines of {r['stroke_width_px']:g} px keep a "
            f"{r['clear_gap_px']:.1f} px gap ≥ {r['resolvable_gap_factor']:g}× the "
            f"{r['spread_px']:.1f} px spread)"
        ]
    what = []
    if "lines_per_family" in r["changed"]:
        what.append(f"lines {r['lines_per_family_before']} -> {r['lines_per_family']}")
    if "stroke_width_px" in r["changed"]:
        what.append(
            f"stroke width {r['stroke_width_px_before']:g} -> "
            f"{r['stroke_width_px']:g} px"
        )
    return [
        f"optimized   for f/{r['f_number']:g} (spread {r['spread_px']:.1f} px): "
        f"{', '.join(what)}; clear gap {r['clear_gap_px']:.1f} px ≥ "
        f"{r['resolvable_gap_factor']:g}× the spread"
    ]
