"""The pattern as made: the print's in-plane shape from four readings of its
reference square, or the process's default tolerance when nothing is measured,
and what that shape does to the angle between the families (or to a
checkerboard's cells). The derivation is in ``docs/as-built.md``.

**The model.** A print maps the designed plate point p to A p, an affine map (a
printer's two axes scaled differently, or not quite square). Angles and the
cell's shape depend on A only through its metric G = A^T A (the print's rotation
is absorbed by the pose), written

    G = k [[1 + d, s], [s, 1 - d]]

with k the common scale (squared; no angle depends on it), d ~= eps_x - eps_y the
mismatch of the x and y scales and s ~= the skew in radians (s > 0: the printed
angle at the lower-left corner A, between AB along plate x and AD along plate y,
is acute). A bow of the plate is not affine: neither the readings nor this model
see it (``docs/as-built.md``: keep the plate flat).

**The readings.** The reference square (a nominal NX x NY rectangle along the
plate's axes: x along the tilt axis, y up the plate) is measured as the camera
sees it, A lower-left, B lower-right, C upper-right, D upper-left: X = AB, Y = AD,
D1 = AC, D2 = BD. Then X^2 = NX^2 G11, Y^2 = NY^2 G22, D1^2 = NX^2 G11 +
2 NX NY G12 + NY^2 G22 and D2^2 the same with -2 NX NY G12: four readings of
three numbers, solved by weighted least squares on the lengths (Gauss-Newton
from the linear solution of the squares). The one degree of freedom left is the
parallelogram law D1^2 + D2^2 = 2 (X^2 + Y^2); a set beyond 3 sigma of it is
refused (a misread length, a keystone, a square across taped tiles).

Each reading's standard deviation is S_eff = sqrt(S^2 + q^2 / 12): S the rule's
accuracy (``--as-built-sigma``) and q the resolution the reading was typed to
(185.3 -> q = 0.1 mm), the variance of rounding to q. Without the q^2 / 12 the
interval under-covers (91 % instead of 95 % for S = 0.05 mm and readings to
0.1 mm) and the 3-sigma test refuses three times too often.

**The mirror.** A print seen from behind (a film lying ink-side down) is the
mirror image: G12 (the skew) changes sign, X and Y do not, D1 and D2 swap. For the
default design, whose families are mirror images about plate y, the angle is
exactly unchanged, so reading from the wrong side costs nothing; for an
asymmetric design or a checkerboard it matters (:meth:`PrintShape.mirrored`).

**The default** (nothing measured): d ~ N(0, tau^2) and s ~ N(0, tau_s^2) about
the design (:data:`PROCESS_TOLERANCES`). tau = 0.30 % is derived from the
interval's two requirements, not measured on any printer: a print whose x and y
scales differ by 0.5 % must lie inside the 95 % interval (1.96 tau >= 0.5 %, so
tau >= 0.255 % at every tilt, both sides scaling as 1 / sin^2 beta), and at the
designed pose the pattern's part of sigma must stay within 0.7 % of f
(tau / sin^2 beta* <= 0.7 %, so tau <= 0.40 %). It is an assumption that the
reference square's readings replace.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from ..core import InputError

__all__ = [
    "DEFAULT_READING_SIGMA_MM",
    "MAX_READINGS_Z",
    "PROCESS_TOLERANCES",
    "PatternSource",
    "PrintShape",
    "ProcessTolerance",
    "Readings",
    "angle_from_metric",
    "cell_matrix",
    "parse_as_built",
    "readings_from_metric",
    "solve_readings",
    "symmetric_directions_deg",
]

#: One reading's standard deviation by default (mm): a steel rule read by eye.
DEFAULT_READING_SIGMA_MM = 0.2
#: Readings whose parallelogram residual is beyond this many standard deviations
#: are refused (chi^2 on one degree of freedom above 9: 0.27 % false refusals).
MAX_READINGS_Z = 3.0
#: A reading this far from its nominal length (relative) is taken for a typing or
#: unit error, not a print: nothing printed at 100 % is 20 % off.
MAX_READING_DEVIATION = 0.2


class PatternSource(StrEnum):
    """Where the print's shape comes from."""

    #: the geometry is trusted: a render, a glass or metrology target
    EXACT = "exact"
    #: the reference square's four readings
    READINGS = "readings"
    #: nothing measured: the process's default tolerance
    DEFAULT = "default"


@dataclass(frozen=True)
class ProcessTolerance:
    """A process's default tolerance on the print's shape (1 sigma).

    Attributes:
        mismatch (float): of the x/y scale mismatch d = eps_x - eps_y (a
            fraction: 0.003 is 0.3 %).
        skew_deg (float): of the skew (degrees).
        source (str): where the number comes from (for the report).
    """

    mismatch: float
    skew_deg: float
    source: str


_DERIVED = (
    "derived from the interval's requirements (a 0.5 % x/y mismatch inside the 95 % "
    "interval, the pattern's part at most 0.7 % of f at the designed pose), not "
    "measured: measure the reference square to replace it"
)
#: The processes' default tolerances (``docs/as-built.md``). The mismatch is the
#: same for all three: the window the interval's requirements leave (0.255 % to
#: 0.40 %) is narrower than anything published about printers, laser gantries or
#: FDM belts tells apart. The skew only matters to asymmetric designs and
#: checkerboards; FDM's is larger (a bed-slinger's belts are trammed by hand).
PROCESS_TOLERANCES = {
    "print": ProcessTolerance(0.0030, 0.10, _DERIVED),
    "laser": ProcessTolerance(0.0030, 0.10, _DERIVED),
    "fdm": ProcessTolerance(0.0030, 0.20, _DERIVED),
}


# ------------------------------------------------------------------- geometry
def symmetric_directions_deg(angle_deg: float) -> tuple[float, float]:
    """The default design's family directions on the plate (degrees from plate
    x): symmetric about plate y, ``angle_deg`` apart (56.79 and 123.21 for
    alpha*)."""
    a = float(angle_deg)
    return (90.0 - a / 2.0, 90.0 + a / 2.0)


def _unit(direction_deg: float) -> np.ndarray:
    t = math.radians(float(direction_deg))
    return np.array([math.cos(t), math.sin(t)])


def angle_from_metric(G: np.ndarray, directions_deg) -> float:
    """The printed angle (radians) between two designed plate directions:
    cos = a1^T G a2 / sqrt(a1^T G a1 a2^T G a2), exactly."""
    a1, a2 = (_unit(t) for t in directions_deg)
    G = np.asarray(G, dtype=float)
    c = float(a1 @ G @ a2) / math.sqrt(float(a1 @ G @ a1) * float(a2 @ G @ a2))
    return math.acos(max(-1.0, min(1.0, c)))


def metric(mismatch: float, skew: float, scale: float = 1.0) -> np.ndarray:
    """G = k [[1 + d, s], [s, 1 - d]] (2, 2)."""
    return float(scale) * np.array(
        [[1.0 + mismatch, skew], [skew, 1.0 - mismatch]], dtype=float
    )


def cell_matrix(
    mismatch: float, skew: float, cell: tuple[float, float] = (1.0, 1.0)
) -> np.ndarray:
    """A checkerboard's printed cell as the upper-triangular C (2, 2) with
    C^T C = diag(w, h) G diag(w, h) (G of unit scale; the rotation is absorbed by
    the pose): corner (j, i) of the board at C (j, i).

    Args:
        mismatch (float): d.
        skew (float): s (radians).
        cell (tuple[float, float]): the nominal cell (width along a row of
            corners, height along a column). Defaults to square.
    """
    w, h = (float(v) for v in cell)
    M = np.diag([w, h]) @ metric(mismatch, skew) @ np.diag([w, h])
    c11 = math.sqrt(M[0, 0])
    c12 = M[0, 1] / c11
    return np.array([[c11, c12], [0.0, math.sqrt(M[1, 1] - c12 * c12)]])


# ------------------------------------------------------------------- readings
def _rows(nominal: tuple[float, float]) -> np.ndarray:
    """c_i with L_i^2 = c_i . (G11, G12, G22) for X, Y, D1, D2."""
    nx, ny = nominal
    return np.array(
        [
            [nx * nx, 0.0, 0.0],
            [0.0, 0.0, ny * ny],
            [nx * nx, 2 * nx * ny, ny * ny],
            [nx * nx, -2 * nx * ny, ny * ny],
        ]
    )


def readings_from_metric(G: np.ndarray, nominal: tuple[float, float]) -> np.ndarray:
    """The exact X, Y, D1, D2 (mm) of the printed nominal rectangle."""
    G = np.asarray(G, dtype=float)
    return np.sqrt(_rows(nominal) @ np.array([G[0, 0], G[0, 1], G[1, 1]]))


@dataclass(frozen=True)
class Readings:
    """Four readings of the reference square and their solution.

    Attributes:
        lengths_mm (tuple): X, Y, D1, D2 as read (mm).
        nominal_mm (tuple[float, float]): NX, NY.
        sigma_mm (float): S, one reading's accuracy (the rule's).
        resolution_mm (tuple): q of each reading (from its typed decimals).
        metric (ndarray (2, 2)): G, the print's metric.
        metric_cov (ndarray (3, 3)): the covariance of (G11, G12, G22).
        residuals_mm (tuple): the readings less the fitted lengths.
        chi2 (float): sum of the squared standardised residuals (1 dof).
        z (float): its signed root (the sign of D1^2 + D2^2 - 2 (X^2 + Y^2)).
    """

    lengths_mm: tuple[float, float, float, float]
    nominal_mm: tuple[float, float]
    sigma_mm: float
    resolution_mm: tuple[float, float, float, float]
    metric: np.ndarray = field(repr=False)
    metric_cov: np.ndarray = field(repr=False)
    residuals_mm: tuple[float, float, float, float]
    chi2: float
    z: float

    @property
    def effective_sigma_mm(self) -> np.ndarray:
        """S_eff = sqrt(S^2 + q^2 / 12) of each reading."""
        q = np.asarray(self.resolution_mm, dtype=float)
        return np.sqrt(self.sigma_mm**2 + q * q / 12.0)

    def to_dict(self) -> dict:
        return {
            "lengths_mm": [float(v) for v in self.lengths_mm],
            "nominal_mm": [float(v) for v in self.nominal_mm],
            "sigma_mm": float(self.sigma_mm),
            "resolution_mm": [float(v) for v in self.resolution_mm],
            "effective_sigma_mm": [float(v) for v in self.effective_sigma_mm],
            "residuals_mm": [float(v) for v in self.residuals_mm],
            "chi2": float(self.chi2),
            "z": float(self.z),
        }


def solve_readings(
    lengths_mm,
    nominal_mm: tuple[float, float],
    sigma_mm: float = DEFAULT_READING_SIGMA_MM,
    resolution_mm=(0.0, 0.0, 0.0, 0.0),
) -> Readings:
    """The print's metric G from four readings, by weighted least squares.

    Args:
        lengths_mm: X, Y, D1, D2 (mm).
        nominal_mm (tuple[float, float]): the rectangle's nominal sides NX, NY.
        sigma_mm (float): S, one reading's standard deviation. Defaults to
            :data:`DEFAULT_READING_SIGMA_MM`.
        resolution_mm: each reading's resolution q (0: exact). Defaults to 0.

    Returns:
        Readings: G, its covariance, the residual (chi^2 on 1 dof) and its sign.

    Raises:
        InputError: readings that are not four positive lengths, or no
            positive uncertainty.
    """
    L = np.asarray(lengths_mm, dtype=float)
    q = np.asarray(resolution_mm, dtype=float)
    if L.shape != (4,) or not np.all(np.isfinite(L)) or np.any(L <= 0):
        raise InputError(f"the readings must be four positive lengths, got {L}")
    s = np.sqrt(float(sigma_mm) ** 2 + q * q / 12.0)
    if not np.all(s > 0):
        raise InputError("the readings need a positive uncertainty (--as-built-sigma)")
    C = _rows(nominal_mm)
    w = 1.0 / (2.0 * L * s) ** 2
    g = np.linalg.solve(C.T @ (w[:, None] * C), C.T @ (w * L * L))
    wl = 1.0 / (s * s)
    for _ in range(50):
        pred = np.sqrt(np.clip(C @ g, 1e-300, None))
        J = C / (2.0 * pred[:, None])
        step = np.linalg.solve(J.T @ (wl[:, None] * J), J.T @ (wl * (L - pred)))
        g = g + step
        if np.max(np.abs(step)) < 1e-15 * max(1.0, float(np.max(np.abs(g)))):
            break
    pred = np.sqrt(C @ g)
    J = C / (2.0 * pred[:, None])
    r = L - pred
    cov = np.linalg.inv(J.T @ (wl[:, None] * J))
    chi2 = float(np.sum(r * r * wl))
    e = L[2] ** 2 + L[3] ** 2 - 2 * L[0] ** 2 - 2 * L[1] ** 2
    z = math.copysign(math.sqrt(chi2), e)
    return Readings(
        lengths_mm=tuple(float(v) for v in L),
        nominal_mm=tuple(float(v) for v in nominal_mm),
        sigma_mm=float(sigma_mm),
        resolution_mm=tuple(float(v) for v in q),
        metric=np.array([[g[0], g[1]], [g[1], g[2]]]),
        metric_cov=cov,
        residuals_mm=tuple(float(v) for v in r),
        chi2=chi2,
        z=z,
    )


# ------------------------------------------------------------------ the shape
@dataclass(frozen=True)
class PrintShape:
    """The print's in-plane shape, G = k [[1 + d, s], [s, 1 - d]], and its
    uncertainty.

    Attributes:
        mismatch (float): d, the x/y scale mismatch (eps_x - eps_y to first
            order; a fraction). Defaults to 0.
        skew_rad (float): s, the skew (radians; > 0: acute at the lower-left
            corner A). Defaults to 0.
        cov (ndarray (2, 2)): covariance of (d, s). Defaults to 0 (exact).
        scale (float): k, the common scale squared (no angle depends on it).
            Defaults to 1.
        source (PatternSource): exact, readings or default. Defaults to exact.
        process (str | None): the process whose default tolerance this is.
        readings (Readings | None): the readings it was solved from.
    """

    mismatch: float = 0.0
    skew_rad: float = 0.0
    cov: np.ndarray = field(default_factory=lambda: np.zeros((2, 2)), repr=False)
    scale: float = 1.0
    source: PatternSource = PatternSource.EXACT
    process: str | None = None
    readings: Readings | None = field(default=None, repr=False, compare=False)

    # ------------------------------------------------------------ the sources
    @classmethod
    def exact(cls) -> PrintShape:
        """A target whose geometry is trusted (renders, glass)."""
        return cls()

    @classmethod
    def process_default(cls, process: str = "print") -> PrintShape:
        """Nothing measured: the process's default tolerance
        (:data:`PROCESS_TOLERANCES`) about the design.

        Raises:
            InputError: an unknown process.
        """
        key = str(process).lower()
        if key not in PROCESS_TOLERANCES:
            raise InputError(
                f"unknown process {process!r} (use {', '.join(PROCESS_TOLERANCES)})"
            )
        tol = PROCESS_TOLERANCES[key]
        cov = np.diag([tol.mismatch**2, math.radians(tol.skew_deg) ** 2])
        return cls(cov=cov, source=PatternSource.DEFAULT, process=key)

    @classmethod
    def from_readings(cls, readings: Readings) -> PrintShape:
        """The shape the readings give, (d, s) with their covariance."""
        G = readings.metric
        g11, g12, g22 = float(G[0, 0]), float(G[0, 1]), float(G[1, 1])
        t = g11 + g22
        # (d, s) = ((G11 - G22) / t, 2 G12 / t): their Jacobian in (G11, G12, G22)
        jac = np.array(
            [
                [2 * g22 / t**2, 0.0, -2 * g11 / t**2],
                [-2 * g12 / t**2, 2 / t, -2 * g12 / t**2],
            ]
        )
        return cls(
            mismatch=(g11 - g22) / t,
            skew_rad=2 * g12 / t,
            cov=jac @ readings.metric_cov @ jac.T,
            scale=t / 2,
            source=PatternSource.READINGS,
            readings=readings,
        )

    # ------------------------------------------------------------ derived
    @property
    def is_exact(self) -> bool:
        """No uncertainty and no deviation from the design."""
        return (
            not np.any(np.asarray(self.cov))
            and self.mismatch == 0
            and self.skew_rad == 0
        )

    @property
    def metric(self) -> np.ndarray:
        """G (2, 2)."""
        return metric(self.mismatch, self.skew_rad, self.scale)

    @property
    def scale_x(self) -> float:
        """|A e_x|: the print's scale along plate x."""
        return math.sqrt(self.scale * (1 + self.mismatch))

    @property
    def scale_y(self) -> float:
        """|A e_y|: the print's scale along plate y."""
        return math.sqrt(self.scale * (1 - self.mismatch))

    @property
    def skew_deg(self) -> float:
        """The skew asin(G12 / sqrt(G11 G22)) in degrees."""
        d, s = self.mismatch, self.skew_rad
        return math.degrees(math.asin(max(-1.0, min(1.0, s / math.sqrt(1 - d * d)))))

    def mirrored(self) -> PrintShape:
        """The same print seen from behind (plate x flipped): the skew's sign
        changes, the scales do not (the readings' D1 and D2 swap)."""
        flip = np.diag([1.0, -1.0])
        return replace(self, skew_rad=-self.skew_rad, cov=flip @ self.cov @ flip)

    def angle_rad(self, directions_deg) -> float:
        """The printed angle between two designed directions (radians)."""
        return angle_from_metric(self.metric, directions_deg)

    def angle_gradient(self, directions_deg, h: float = 1e-6) -> np.ndarray:
        """d(angle)/d(d, s) (radians per unit), by central differences."""
        out = np.zeros(2)
        for k in range(2):
            e = np.zeros(2)
            e[k] = h
            hi = angle_from_metric(metric(*(np.array(self._ds()) + e)), directions_deg)
            lo = angle_from_metric(metric(*(np.array(self._ds()) - e)), directions_deg)
            out[k] = (hi - lo) / (2 * h)
        return out

    def angle_std_rad(self, directions_deg) -> float:
        """The printed angle's standard deviation (radians), first order."""
        if not np.any(np.asarray(self.cov)):
            return 0.0
        g = self.angle_gradient(directions_deg)
        return math.sqrt(max(float(g @ np.asarray(self.cov) @ g), 0.0))

    def _ds(self) -> tuple[float, float]:
        return (float(self.mismatch), float(self.skew_rad))

    def describe(self) -> str:
        """One line for the report."""
        if self.source is PatternSource.EXACT:
            return "exact (the geometry is trusted: a render, glass or metrology)"
        if self.source is PatternSource.DEFAULT:
            tol = PROCESS_TOLERANCES[self.process]
            return (
                f"default tolerance for --process {self.process}: x/y scale mismatch "
                f"{100 * tol.mismatch:.2f} %, skew {tol.skew_deg:g} deg (1 sigma; an "
                "assumption, not a measurement: measure the reference square with "
                "--as-built)"
            )
        r = self.readings
        sd = np.sqrt(np.diag(self.cov))
        typed = ", ".join(
            f"{v:.{max(0, round(-math.log10(q))) if q > 0 else 3}f}"
            for v, q in zip(r.lengths_mm, r.resolution_mm, strict=True)
        )
        nx, ny = r.nominal_mm
        what = "square" if nx == ny else "rectangle"
        return (
            f"readings {typed} mm of a {nx:g} x {ny:g} mm {what}: x/y mismatch "
            f"{100 * self.mismatch:+.3f} +- {100 * sd[0]:.3f} %, skew "
            f"{self.skew_deg:+.3f} +- {math.degrees(sd[1]):.3f} deg, scale "
            f"{self.scale_x:.4f} x {self.scale_y:.4f} (residual z = {r.z:+.2f})"
        )

    def to_dict(self) -> dict:
        sd = np.sqrt(np.clip(np.diag(np.asarray(self.cov)), 0, None))
        out = {
            "source": str(self.source),
            "process": self.process,
            "mismatch": float(self.mismatch),
            "mismatch_std": float(sd[0]),
            "skew_deg": float(self.skew_deg),
            "skew_std_deg": float(math.degrees(sd[1])),
            "scale_x": float(self.scale_x),
            "scale_y": float(self.scale_y),
        }
        if self.readings is not None:
            out["readings"] = self.readings.to_dict()
        return out


# -------------------------------------------------------------------- parsing
_NUMBER = re.compile(r"^[+]?(\d+)(?:\.(\d*))?$|^[+]?\.(\d+)$")


def _reading(text: str, what: str) -> tuple[float, float]:
    """A length and the resolution its decimals give (185.3 -> 0.1)."""
    t = text.strip()
    m = _NUMBER.match(t)
    if not m:
        raise InputError(f"--as-built: {what} must be a length in mm, got {text!r}")
    decimals = m.group(2) if m.group(1) is not None else m.group(3)
    value = float(t)
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"--as-built: {what} must be a positive length, got {text!r}")
    return value, 10.0 ** (-len(decimals or ""))


def parse_as_built(text: str, sigma_mm: float = DEFAULT_READING_SIGMA_MM) -> PrintShape:
    """``X,Y,D1,D2@N``, ``X,Y,D1,D2@NX,NY`` or ``exact`` as a print's shape.

    Each reading's resolution is taken from the decimals typed (185 -> 1 mm,
    185.0 -> 0.1 mm), and its standard deviation is sqrt(S^2 + q^2 / 12).

    Args:
        text (str): the readings (mm) and the nominal side(s), or "exact".
        sigma_mm (float): S, one reading's accuracy (mm). Defaults to 0.2.

    Returns:
        PrintShape: exact, or the readings' shape.

    Raises:
        InputError: malformed text, a length far from its nominal, or readings
            inconsistent beyond :data:`MAX_READINGS_Z` sigma.
    """
    t = str(text).strip().lower()
    if t == "exact":
        return PrintShape.exact()
    if not (math.isfinite(float(sigma_mm)) and float(sigma_mm) >= 0):
        raise InputError(f"--as-built-sigma must be >= 0 mm, got {sigma_mm}")
    if t.count("@") != 1:
        raise InputError(
            f"--as-built must be X,Y,D1,D2@N (mm; N the square's nominal side, or "
            f"@NX,NY) or 'exact', got {text!r}"
        )
    left, right = t.split("@")
    parts = left.split(",")
    if len(parts) != 4:
        raise InputError(
            f"--as-built needs four readings X,Y,D1,D2 before the @, got {left!r}"
        )
    names = ("X", "Y", "D1", "D2")
    values = [_reading(p, n) for p, n in zip(parts, names, strict=True)]
    nominal = [_reading(p, "the nominal side")[0] for p in right.split(",")]
    if len(nominal) == 1:
        nominal = nominal * 2
    if len(nominal) != 2:
        raise InputError(
            f"--as-built: the nominal after @ is N or NX,NY, got {right!r}"
        )
    lengths = [v for v, _ in values]
    _check_nominal(lengths, nominal)
    r = solve_readings(lengths, tuple(nominal), sigma_mm, [q for _, q in values])
    if r.chi2 > MAX_READINGS_Z**2:
        s_eff = float(np.max(r.effective_sigma_mm))
        raise InputError(
            f"--as-built: the four readings are inconsistent (the diagonals disagree "
            f"with the sides by z = {r.z:+.1f} sigma, beyond {MAX_READINGS_Z:g}, at "
            f"{s_eff:.3g} mm a reading; residuals "
            f"{', '.join(f'{v:+.2f}' for v in r.residuals_mm)} mm): re-measure "
            "(a misread length, a square across taped tiles, or a print that is not "
            "a parallelogram), or give the rule's accuracy with --as-built-sigma"
        )
    return PrintShape.from_readings(r)


def _check_nominal(lengths, nominal) -> None:
    """Refuse a reading far from its nominal length (a typing or unit error)."""
    nx, ny = nominal
    expect = (nx, ny, math.hypot(nx, ny), math.hypot(nx, ny))
    for name, v, e in zip(("X", "Y", "D1", "D2"), lengths, expect, strict=True):
        if abs(v / e - 1) > MAX_READING_DEVIATION:
            raise InputError(
                f"--as-built: {name} = {v:g} mm is {100 * (v / e - 1):+.0f} % off "
                f"its nominal {e:.1f} mm (the square's nominal side is {nx:g} x "
                f"{ny:g} mm): check the order X,Y,D1,D2, the units (mm) and the @N"
            )
