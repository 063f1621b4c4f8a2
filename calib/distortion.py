"""Lens distortion: OpenCV's model, its inverse, and a plumb-line estimate.

The model is OpenCV's (Brown-Conrady) with five coefficients (k1, k2, p1, p2, k3),
about the principal point c, in normalised coordinates x = (p - c) / s::

    r2 = x^2 + y^2
    x_d = x (1 + k1 r2 + k2 r2^2 + k3 r2^3) + 2 p1 x y + p2 (r2 + 2 x^2)
    y_d = y (1 + k1 r2 + k2 r2^2 + k3 r2^3) + p1 (r2 + 2 y^2) + 2 p2 x y

and the distorted pixel is c + s (x_d, y_d). OpenCV uses s = the focal length.

**Which s.** Coefficients from a previous calibration are defined with *its* focal
length, so a :class:`Distortion` carries ``reference_focal_px``: when it is set, it is
the normaliser s and the distortion is a fixed map in pixels, whatever focal length
the calibrator is currently trying. When it is ``None`` (coefficients typed on the
command line with ``--distortion`` and no camera matrix), s is the tentative focal
length the caller passes, which is what OpenCV's definition means; the calibrator then
iterates with its current estimate of f until it settles. A plumb-line estimate
(:func:`estimate_radial_distortion`) measures the distortion in pixels, so it returns
``reference_focal_px = scale_px``; :meth:`Distortion.with_reference_focal` re-expresses
the coefficients with another normaliser (e.g. the calibrated f, to compare with
OpenCV's numbers): k_i scales as (s'/s)^(2i), p1, p2 as s'/s.

Inverse: :meth:`Distortion.undistort_points` solves the forward model by Newton's
method, vectorised, to 1e-6 px (OpenCV's ``undistortPoints`` stops after a few
fixed-point iterations, which is not accurate enough for strong distortion).

Plumb-line (:func:`estimate_radial_distortion`): points that lie on physically
straight lines (stroke centre points, rows and columns of checkerboard corners) must
lie on straight lines once undistorted. The coefficients minimise the sum of squared
distances of the undistorted points from their total-least-squares lines (the lines
are eliminated: variable projection), each distance divided by the local scale of the
undistortion map so that residuals are in *distorted-image* pixels, where the noise
is. Standard errors come from the Jacobian and the residual variance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from .errors import InputError, NotObservableError

#: Names of the five coefficients, in OpenCV's order.
COEFFICIENT_NAMES: tuple[str, ...] = ("k1", "k2", "p1", "p2", "k3")


class DistortionModel(StrEnum):
    """Which radial coefficients :func:`estimate_radial_distortion` frees."""

    K1 = "k1"
    K1K2 = "k1k2"
    DIVISION = "division"


#: Indices into (k1, k2, p1, p2, k3) freed by each model.
_FREE: dict[DistortionModel, tuple[int, ...]] = {
    DistortionModel.K1: (0,),
    DistortionModel.K1K2: (0, 1),
    DistortionModel.DIVISION: (0,),
}


def _division_undistort(
    lam: float, xd: np.ndarray, yd: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Fitzgibbon's one-parameter division model, x_u = x_d / (1 + lam r_d^2), in
    normalised coordinates. Returns x, y, the undistortion Jacobian's entries
    (a, b, d; symmetric) and where the map is valid (positive and monotonic in r:
    1 + lam r^2 > 0 and lam r^2 < 1)."""
    r2 = xd * xd + yd * yd
    den = 1.0 + lam * r2
    ok = (den > 0) & (lam * r2 < 1.0)
    g = 1.0 / np.where(ok, den, 1.0)
    x, y = xd * g, yd * g
    h = -2.0 * lam * g * g
    return x, y, g + h * xd * xd, h * xd * yd, g + h * yd * yd, ok


def _division_distort(lam: float, x: np.ndarray, y: np.ndarray):
    """The forward map of :func:`_division_undistort`: r_d = 2 r_u / (1 + sqrt(1 -
    4 lam r_u^2)); NaN where it has no solution on the valid branch."""
    r2 = x * x + y * y
    disc = 1.0 - 4.0 * lam * r2
    with np.errstate(invalid="ignore"):
        q = 2.0 / (1.0 + np.sqrt(disc))
    q = np.where(disc >= 0, q, np.nan)
    return x * q, y * q


def _pp(principal_point: Sequence[float]) -> np.ndarray:
    c = np.asarray(principal_point, dtype=float).reshape(-1)
    if c.shape != (2,) or not np.all(np.isfinite(c)):
        raise InputError(f"principal point must be two numbers, got {principal_point}")
    return c


def _points(points_px: np.ndarray) -> np.ndarray:
    p = np.asarray(points_px, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise InputError(f"points must be an (N, 2) array, got shape {p.shape}")
    return p


def _forward(
    coef: np.ndarray, x: np.ndarray, y: np.ndarray, *, jacobian: bool = False
) -> tuple[np.ndarray, ...]:
    """Forward model in normalised coordinates; optionally its 2x2 Jacobian."""
    k1, k2, p1, p2, k3 = coef
    r2 = x * x + y * y
    radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x)
    yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y
    if not jacobian:
        return xd, yd
    dr = k1 + r2 * (2.0 * k2 + 3.0 * k3 * r2)  # d radial / d r2
    a = radial + 2.0 * x * x * dr + 2.0 * p1 * y + 6.0 * p2 * x  # dxd/dx
    b = 2.0 * x * y * dr + 2.0 * p1 * x + 2.0 * p2 * y  # dxd/dy = dyd/dx
    d = radial + 2.0 * y * y * dr + 6.0 * p1 * y + 2.0 * p2 * x  # dyd/dy
    return xd, yd, a, b, d


def _undistort_normalised(
    coef: np.ndarray,
    xd: np.ndarray,
    yd: np.ndarray,
    *,
    tol: float,
    max_iter: int,
    start: tuple[np.ndarray, np.ndarray] | None = None,
) -> tuple[np.ndarray, ...]:
    """Newton's method on the forward model. Returns x, y, the Jacobian (a, b, d) of
    the forward model at the solution, and a converged mask."""
    if start is not None:
        x, y = start[0].copy(), start[1].copy()
    else:
        # Start from one fixed-point step (exact for small radial distortion).
        k1, k2, _, _, k3 = coef
        r2 = xd * xd + yd * yd
        radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3))
        start_ok = radial > 0.2
        x = np.where(start_ok, xd / np.where(start_ok, radial, 1.0), xd)
        y = np.where(start_ok, yd / np.where(start_ok, radial, 1.0), yd)
    done = np.zeros(x.shape, dtype=bool)
    for _ in range(max_iter):
        fx, fy, a, b, d = _forward(coef, x, y, jacobian=True)
        ex, ey = fx - xd, fy - yd
        det = a * d - b * b
        with np.errstate(divide="ignore", invalid="ignore"):
            dx = (d * ex - b * ey) / det
            dy = (a * ey - b * ex) / det
        bad = ~np.isfinite(dx) | ~np.isfinite(dy)
        dx[bad] = 0.0
        dy[bad] = 0.0
        x -= dx
        y -= dy
        done = (np.abs(dx) < tol) & (np.abs(dy) < tol) & ~bad
        if done.all():
            break
    fx, fy, a, b, d = _forward(coef, x, y, jacobian=True)
    err = np.hypot(fx - xd, fy - yd)
    ok = done & (err < 10 * tol) & (a * d - b * b > 0)
    return x, y, a, b, d, ok


@dataclass(frozen=True)
class Distortion:
    """OpenCV's five-coefficient lens distortion (see the module docstring).

    Args:
        k1 (float): radial, r^2. Defaults to 0.
        k2 (float): radial, r^4. Defaults to 0.
        p1 (float): tangential. Defaults to 0.
        p2 (float): tangential. Defaults to 0.
        k3 (float): radial, r^6. Defaults to 0.
        std (tuple[float, ...] | None): standard errors of (k1, k2, p1, p2, k3) when
            estimated (0 for coefficients held fixed). Defaults to None (given, exact).
        cov (tuple[tuple[float, ...], ...] | None): their (5, 5) covariance.
            Defaults to None; if only ``std`` is given it is taken as diagonal.
        reference_focal_px (float | None): the normaliser s (pixels) the coefficients
            are defined with. None: use the focal length passed to each call (the
            calibrator's tentative f). Defaults to None.
        division (bool): Fitzgibbon's one-parameter division model instead of
            OpenCV's: the undistorted point is x_d / (1 + k1 r_d^2) (r_d the
            distorted radius; k1 is the model's lambda, the other coefficients
            must be 0). One parameter describes strong barrel distortion better
            than OpenCV's k1 alone. Defaults to False.
    """

    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0
    k3: float = 0.0
    std: tuple[float, ...] | None = None
    cov: tuple[tuple[float, ...], ...] | None = None
    reference_focal_px: float | None = None
    division: bool = False

    def __post_init__(self) -> None:
        for name in COEFFICIENT_NAMES:
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise InputError(f"distortion coefficient {name} must be finite")
            object.__setattr__(self, name, v)
        if self.reference_focal_px is not None:
            s = float(self.reference_focal_px)
            if not math.isfinite(s) or s <= 0:
                raise InputError("reference focal length must be a positive number")
            object.__setattr__(self, "reference_focal_px", s)
        if self.std is not None:
            std = tuple(float(v) for v in self.std)
            if len(std) != 5:
                raise InputError("std must have five entries (k1, k2, p1, p2, k3)")
            object.__setattr__(self, "std", std)
        if self.cov is not None:
            cov = np.asarray(self.cov, dtype=float)
            if cov.shape != (5, 5):
                raise InputError("cov must be 5 x 5")
            object.__setattr__(self, "cov", tuple(tuple(r) for r in cov.tolist()))
            if self.std is None:
                std = tuple(float(v) for v in np.sqrt(np.clip(np.diag(cov), 0, None)))
                object.__setattr__(self, "std", std)
        object.__setattr__(self, "division", bool(self.division))
        if self.division and any((self.k2, self.p1, self.p2, self.k3)):
            raise InputError("the division model has one coefficient (k1 = lambda)")

    # ------------------------------------------------------------------ basics
    @property
    def coefficients(self) -> np.ndarray:
        """ndarray (5,): (k1, k2, p1, p2, k3), OpenCV's order."""
        return np.array([self.k1, self.k2, self.p1, self.p2, self.k3])

    @property
    def covariance(self) -> np.ndarray:
        """ndarray (5, 5): covariance of the coefficients (zeros if given exactly)."""
        if self.cov is not None:
            return np.array(self.cov)
        if self.std is not None:
            return np.diag(np.square(self.std))
        return np.zeros((5, 5))

    @property
    def is_identity(self) -> bool:
        """Whether every coefficient is zero."""
        return not np.any(self.coefficients)

    @property
    def estimated(self) -> bool:
        """Whether the coefficients carry an uncertainty (came from an estimate)."""
        return self.std is not None and any(v > 0 for v in self.std)

    @classmethod
    def parse(cls, text: str, *, reference_focal_px: float | None = None) -> Distortion:
        """Parse ``"k1,k2,p1,p2,k3"`` (1 to 5 numbers; missing ones are 0; commas
        or whitespace), optionally ``"...@F"``: the focal length (pixels) the
        coefficients were calibrated with (sets ``reference_focal_px``).

        Raises:
            InputError: if the text is not 1-5 numbers (and an optional @F > 0).
        """
        text = str(text)
        if "@" in text:
            text, _, ref = text.partition("@")
            try:
                reference_focal_px = float(ref)
            except ValueError as exc:
                raise InputError(
                    f"--distortion: '@F' must be a focal length in px, got {ref!r}"
                ) from exc
        parts = [t for t in text.replace(",", " ").split() if t]
        try:
            values = [float(t) for t in parts]
        except ValueError as exc:
            raise InputError(
                f"--distortion expects up to five numbers k1,k2,p1,p2,k3; got {text!r}"
            ) from exc
        if not 1 <= len(values) <= 5:
            raise InputError(
                f"--distortion expects 1 to 5 numbers k1,k2,p1,p2,k3; got {text!r}"
            )
        values += [0.0] * (5 - len(values))
        return cls(*values, reference_focal_px=reference_focal_px)

    @classmethod
    def from_coefficients(
        cls, coefficients: Sequence[float], *, reference_focal_px: float | None = None
    ) -> Distortion:
        """From an OpenCV distortion vector (4, 5 or more entries; entries past k3,
        the rational and thin-prism terms, must be zero).

        Raises:
            InputError: if the vector is too short or uses terms beyond k3.
        """
        c = np.asarray(coefficients, dtype=float).reshape(-1)
        if c.size < 4:
            raise InputError(f"a distortion vector needs >= 4 entries, got {c.size}")
        if c.size > 5 and np.any(c[5:] != 0):
            raise InputError(
                "only OpenCV's five-coefficient model (k1, k2, p1, p2, k3) is "
                "supported; this vector uses rational / thin-prism / tilt terms"
            )
        c5 = np.zeros(5)
        c5[: min(5, c.size)] = c[:5]
        return cls(*c5.tolist(), reference_focal_px=reference_focal_px)

    def scale(self, focal_length_px: float | None) -> float:
        """The normaliser s (pixels): ``reference_focal_px`` if set, else the focal
        length passed.

        Raises:
            InputError: if neither is available.
        """
        s = self.reference_focal_px if self.reference_focal_px is not None else None
        if s is None:
            if focal_length_px is None or not focal_length_px > 0:
                raise InputError(
                    "this distortion has no reference focal length; pass the "
                    "(tentative) focal length to normalise with"
                )
            s = float(focal_length_px)
        return s

    def with_reference_focal(self, focal_length_px: float) -> Distortion:
        """The same pixel map, its coefficients re-expressed with normaliser
        ``focal_length_px`` (k_i * (s'/s)^(2i), p * s'/s; std and cov likewise).
        Without a reference focal length the coefficients are just labelled with it.
        """
        if self.reference_focal_px is None:
            return replace(self, reference_focal_px=float(focal_length_px))
        q = float(focal_length_px) / self.reference_focal_px
        g = np.array([q**2, q**4, q, q, q**6])
        c = self.coefficients * g
        cov = None if self.cov is None else (np.outer(g, g) * self.covariance)
        std = None if self.std is None else tuple(np.asarray(self.std) * g)
        return Distortion(
            *c.tolist(),
            std=std,
            cov=None if cov is None else cov,
            reference_focal_px=float(focal_length_px),
            division=self.division,
        )

    # --------------------------------------------------------------- the maps
    def distort_points(
        self,
        points_px: np.ndarray,
        focal_length_px: float | None = None,
        principal_point: Sequence[float] = (0.0, 0.0),
    ) -> np.ndarray:
        """Forward model: ideal (pinhole) pixels -> distorted pixels.

        Args:
            points_px (ndarray (N, 2)): undistorted pixel coordinates.
            focal_length_px (float | None): normaliser if ``reference_focal_px`` is
                None. Defaults to None.
            principal_point (tuple[float, float]): (cx, cy) pixels.

        Returns:
            ndarray (N, 2): distorted pixel coordinates.
        """
        p = _points(points_px)
        c = _pp(principal_point)
        s = self.scale(focal_length_px)
        x = (p[:, 0] - c[0]) / s
        y = (p[:, 1] - c[1]) / s
        if self.division:
            xd, yd = _division_distort(self.k1, x, y)
        else:
            xd, yd = _forward(self.coefficients, x, y)
        return np.column_stack([xd * s + c[0], yd * s + c[1]])

    def undistort_points(
        self,
        points_px: np.ndarray,
        focal_length_px: float | None = None,
        principal_point: Sequence[float] = (0.0, 0.0),
        *,
        tol_px: float = 1e-6,
        max_iter: int = 30,
    ) -> np.ndarray:
        """Inverse model: distorted (observed) pixels -> ideal pinhole pixels.

        This is the calibrator's hook: it is applied to edge, centre-line and corner
        points before lines are fitted.

        Args:
            points_px (ndarray (N, 2)): observed pixel coordinates.
            focal_length_px (float | None): normaliser if ``reference_focal_px`` is
                None (the calibrator's tentative f). Defaults to None.
            principal_point (tuple[float, float]): (cx, cy) pixels.
            tol_px (float): Newton step tolerance in pixels. Defaults to 1e-6.
            max_iter (int): Newton iterations at most. Defaults to 30.

        Returns:
            ndarray (N, 2): undistorted pixel coordinates; NaN where the model cannot
            be inverted (beyond the radius where it folds over).
        """
        p = _points(points_px)
        c = _pp(principal_point)
        if self.is_identity:
            return p.copy()
        s = self.scale(focal_length_px)
        if self.division:
            x, y, *_, ok = _division_undistort(
                self.k1, (p[:, 0] - c[0]) / s, (p[:, 1] - c[1]) / s
            )
        else:
            x, y, *_, ok = _undistort_normalised(
                self.coefficients,
                (p[:, 0] - c[0]) / s,
                (p[:, 1] - c[1]) / s,
                tol=tol_px / s,
                max_iter=max_iter,
            )
        out = np.column_stack([x * s + c[0], y * s + c[1]])
        out[~ok] = np.nan
        return out

    def undistort_map(
        self,
        width_px: int,
        height_px: int,
        focal_length_px: float | None = None,
        principal_point: Sequence[float] | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """``cv2.remap`` maps that *apply* this distortion to an ideal image.

        For every pixel of the distorted output, where it comes from in the ideal
        (pinhole) image: the undistorted position of that pixel. ``cv2.remap(ideal,
        mx, my, cv2.INTER_LINEAR)`` then gives the image the distorting lens sees.

        Returns:
            tuple[ndarray (H, W) float32, ndarray (H, W) float32]: map_x, map_y
            (-1 where the model cannot be inverted).
        """
        if principal_point is None:
            principal_point = ((width_px - 1) / 2.0, (height_px - 1) / 2.0)
        yy, xx = np.mgrid[0:height_px, 0:width_px].astype(float)
        pts = np.column_stack([xx.ravel(), yy.ravel()])
        u = self.undistort_points(pts, focal_length_px, principal_point)
        u[~np.isfinite(u)] = -1.0
        mx = u[:, 0].reshape(height_px, width_px).astype(np.float32)
        my = u[:, 1].reshape(height_px, width_px).astype(np.float32)
        return mx, my

    def to_dict(self, focal_length_px: float | None = None) -> dict:
        """JSON-ready description (coefficients, standard errors, normaliser)."""
        d = (
            self
            if focal_length_px is None
            else self.with_reference_focal(focal_length_px)
        )
        out = {n: getattr(d, n) for n in COEFFICIENT_NAMES}
        out["reference_focal_px"] = d.reference_focal_px
        out["model"] = "division" if d.division else "opencv"
        out["std"] = (
            None if d.std is None else dict(zip(COEFFICIENT_NAMES, d.std, strict=True))
        )
        out["estimated"] = d.estimated
        return out

    def describe(self, focal_length_px: float | None = None) -> str:
        """One line for reports: coefficients (± standard errors) and normaliser."""
        d = (
            self
            if focal_length_px is None
            else self.with_reference_focal(focal_length_px)
        )
        parts = []
        for i, n in enumerate(COEFFICIENT_NAMES):
            v = getattr(d, n)
            n = "lambda (division)" if d.division and n == "k1" else n
            if d.std is not None and d.std[i] > 0:
                parts.append(f"{n} = {v:+.4f} ± {d.std[i]:.4f}")
            elif v != 0:
                parts.append(f"{n} = {v:+.4f}")
        body = ", ".join(parts) if parts else "none"
        s = d.reference_focal_px
        norm = "tentative f" if s is None else f"s = {s:.2f} px"
        return f"distortion {body} (normalised by {norm})"


# ----------------------------------------------------------------- plumb line
def _stack_sets(
    point_sets: Sequence[np.ndarray], min_points: int
) -> tuple[np.ndarray, np.ndarray, int]:
    pts, idx = [], []
    for arr in point_sets:
        a = np.asarray(arr, dtype=float).reshape(-1, 2)
        a = a[np.all(np.isfinite(a), axis=1)]
        if len(a) < min_points:
            continue
        idx.append(np.full(len(a), len(pts)))
        pts.append(a)
    if len(pts) < 2:
        raise NotObservableError(
            f"plumb-line distortion needs at least two straight lines of "
            f">= {min_points} points, got {len(pts)}"
        )
    return np.concatenate(pts), np.concatenate(idx), len(pts)


def _line_distances(
    u: np.ndarray, idx: np.ndarray, n_sets: int
) -> tuple[np.ndarray, np.ndarray]:
    """Signed distances of points from their set's total-least-squares line, and the
    unit normals (N, 2) of those lines per point."""
    cnt = np.bincount(idx, minlength=n_sets)
    mx = np.bincount(idx, u[:, 0], n_sets) / cnt
    my = np.bincount(idx, u[:, 1], n_sets) / cnt
    dx = u[:, 0] - mx[idx]
    dy = u[:, 1] - my[idx]
    sxx = np.bincount(idx, dx * dx, n_sets)
    syy = np.bincount(idx, dy * dy, n_sets)
    sxy = np.bincount(idx, dx * dy, n_sets)
    theta = 0.5 * np.arctan2(2.0 * sxy, sxx - syy)  # direction of the line
    nx, ny = -np.sin(theta), np.cos(theta)
    return dx * nx[idx] + dy * ny[idx], np.column_stack([nx[idx], ny[idx]])


def plumb_line_residuals(
    point_sets: Sequence[np.ndarray],
    distortion: Distortion,
    *,
    principal_point: Sequence[float],
    focal_length_px: float | None = None,
    min_points: int = 3,
) -> np.ndarray:
    """Distances (distorted-image pixels) of the undistorted points of each set from
    that set's best-fit straight line.

    Args:
        point_sets (list[ndarray (n_i, 2)]): observed points, one array per
            physically straight line.
        distortion (Distortion): the model to undistort with.
        principal_point (tuple[float, float]): (cx, cy) pixels.
        focal_length_px (float | None): normaliser if the distortion has no
            reference focal length. Defaults to None.
        min_points (int): sets with fewer points are ignored. Defaults to 3.

    Returns:
        ndarray (N,): signed distances, concatenated over the sets used.
    """
    pts, idx, n_sets = _stack_sets(point_sets, min_points)
    c = _pp(principal_point)
    s = distortion.scale(focal_length_px)
    return _residuals(
        distortion.coefficients, pts, idx, n_sets, c, s, division=distortion.division
    )


def _residuals(
    coef: np.ndarray,
    pts: np.ndarray,
    idx: np.ndarray,
    n_sets: int,
    c: np.ndarray,
    s: float,
    cache: dict | None = None,
    *,
    division: bool = False,
) -> np.ndarray:
    if division:
        x, y, ja, jb, jd, ok = _division_undistort(
            float(coef[0]), (pts[:, 0] - c[0]) / s, (pts[:, 1] - c[1]) / s
        )
        if not ok.all():
            return np.full(len(pts), 1e6)  # the model folds over inside the data
        dist, nrm = _line_distances(np.column_stack([x, y]) * s, idx, n_sets)
        # image noise delta moves the distance by n^T J_u delta (J_u symmetric)
        gx = ja * nrm[:, 0] + jb * nrm[:, 1]
        gy = jb * nrm[:, 0] + jd * nrm[:, 1]
        return dist / np.hypot(gx, gy)
    start = None if cache is None else cache.get("xy")
    x, y, a, b, d, ok = _undistort_normalised(
        coef,
        (pts[:, 0] - c[0]) / s,
        (pts[:, 1] - c[1]) / s,
        tol=1e-9,
        max_iter=30,
        start=start,
    )
    if not ok.all():
        if start is not None:  # retry from the cold start before giving up
            return _residuals(coef, pts, idx, n_sets, c, s)
        return np.full(len(pts), 1e6)  # the model folds over inside the data
    if cache is not None:
        cache["xy"] = (x, y)
    dist, nrm = _line_distances(np.column_stack([x, y]) * s, idx, n_sets)
    # Undistortion Jacobian J_u = J_f^-1; noise delta in the image moves the distance
    # by n^T J_u delta, so divide by |J_u^T n| = |J_f^-T n| to get image pixels.
    det = a * d - b * b
    gx = (d * nrm[:, 0] - b * nrm[:, 1]) / det
    gy = (a * nrm[:, 1] - b * nrm[:, 0]) / det
    return dist / np.hypot(gx, gy)


def estimate_radial_distortion(
    point_sets: Sequence[np.ndarray],
    *,
    principal_point: Sequence[float],
    scale_px: float,
    model: DistortionModel | str = DistortionModel.K1,
    fixed: Distortion | None = None,
    min_points: int = 3,
    max_relative_std: float = 1.0,
    max_points: int | None = 10_000,
    reject_outliers: bool = True,
) -> Distortion:
    """Plumb-line estimate of radial distortion (k1, optionally k2).

    Minimises the squared distances of the undistorted points from their best-fit
    lines (lines eliminated), with ``scipy.optimize.least_squares``. Standard errors:
    cov = sigma^2 (J^T J)^-1, sigma^2 = RSS / (N - 2 L - p) (N points, L lines,
    p coefficients).

    Args:
        point_sets (list[ndarray (n_i, 2)]): observed (distorted) pixel points, one
            array per physically straight line: stroke centre points, a
            checkerboard's corner rows and columns. NaN rows are dropped.
        principal_point (tuple[float, float]): (cx, cy) pixels, the distortion
            centre.
        scale_px (float): normaliser s (pixels) of the returned coefficients; any
            value of the order of the focal length (a guess is fine — the estimate
            is a pixel map; re-express it with :meth:`Distortion.with_reference_focal`).
        model (DistortionModel): ``"k1"`` or ``"k1k2"``. Defaults to ``"k1"``.
        fixed (Distortion | None): values for the coefficients not estimated
            (normalised by ``scale_px``). Defaults to None (zeros).
        min_points (int): sets with fewer points are ignored. Defaults to 3.
        max_points (int | None): thin every set evenly (keeping its ends) so that
            at most about this many points are used in all (for speed; the
            standard errors are those of the points used, and points from
            neighbouring, overlapping image profiles are correlated anyway).
            None: use all. Defaults to 10 000.
        reject_outliers (bool): after a first fit, drop points more than 5 robust
            sigmas off their line and whole sets whose RMS is more than 4x the
            median set's, then refit (up to 3 times). Defaults to True.
        max_relative_std (float): refuse if a freed coefficient's standard error
            exceeds this fraction of the image-corner displacement it causes,
            relative to the frame scale (see Raises). Defaults to 1.

    Returns:
        Distortion: coefficients, ``std`` and ``cov`` (zeros for fixed ones),
        ``reference_focal_px = scale_px``.

    Raises:
        NotObservableError: fewer than two usable lines, or the lines do not
            constrain the distortion (e.g. all through the principal point), or the
            redundancy is too small.
    """
    from scipy.optimize import least_squares

    model = DistortionModel(str(model))
    free = list(_FREE[model])
    division = model is DistortionModel.DIVISION
    sets = [np.asarray(p, dtype=float).reshape(-1, 2) for p in point_sets]
    sets = [p[np.all(np.isfinite(p), axis=1)] for p in sets]
    total = sum(len(p) for p in sets)
    if max_points is not None and total > max_points:
        keep = max_points / total
        thinned = []
        for p in sets:
            n = max(min_points, math.ceil(len(p) * keep))
            sel = np.unique(np.round(np.linspace(0, len(p) - 1, n)).astype(int))
            thinned.append(p[sel] if len(p) > n else p)
        sets = thinned
    c = _pp(principal_point)
    s = float(scale_px)
    if not s > 0:
        raise InputError("scale_px must be positive")
    base = (
        np.zeros(5)
        if fixed is None or bool(fixed.division) != division
        else fixed.coefficients.copy()
    )
    x0 = base[free]
    for _round in range(4 if reject_outliers else 1):
        pts, idx, n_sets = _stack_sets(sets, min_points)
        dof = len(pts) - 2 * n_sets - len(free)
        if dof < 1:
            raise NotObservableError(
                f"plumb-line distortion: {len(pts)} points on {n_sets} lines leave "
                f"no redundancy for {len(free)} coefficient(s)"
            )
        cache: dict = {}  # warm start of the Newton inverse from the last call

        def fun(theta: np.ndarray, pts=pts, idx=idx, n_sets=n_sets, cache=cache):
            coef = base.copy()
            coef[free] = theta
            return _residuals(coef, pts, idx, n_sets, c, s, cache, division=division)

        # Jacobian scale: a unit change of k1 moves a point at radius r by s r^3.
        r = np.hypot(*(pts - c).T) / s
        rmax = float(r.max())
        res = least_squares(
            fun,
            x0,
            method="lm",
            x_scale=np.array([rmax ** (-2 * (i + 1)) for i in range(len(free))]),
        )
        x0 = res.x
        if not reject_outliers:
            break
        # Robust clean-up: points far off their line (a hand's edge, a clip), and
        # whole sets that are not straight at all (not a physical line).
        used = [a for a in sets if len(a) >= min_points]
        per_set = np.split(res.fun, np.cumsum([len(a) for a in used])[:-1])
        sig = 1.4826 * float(np.median(np.abs(res.fun))) + 1e-12
        rms = np.array([math.sqrt(float(np.mean(q**2))) for q in per_set])
        bad_set = rms > max(4.0 * float(np.median(rms)), 3.0 * sig)
        new_sets = []
        dropped_pts = 0
        for a, q, bad in zip(used, per_set, bad_set, strict=True):
            if bad:
                continue
            keep = np.abs(q) <= 5.0 * sig
            dropped_pts += int((~keep).sum())
            new_sets.append(a[keep])
        if not bad_set.any() and dropped_pts == 0:
            break
        sets = new_sets
    theta = res.x
    J = res.jac
    rss = float(np.sum(res.fun**2))
    sigma2 = rss / dof
    JtJ = J.T @ J
    ev = np.linalg.eigvalsh(JtJ)
    # Displacement (px) at the data's edge per unit coefficient; how much of it
    # shows up as curvature (the Jacobian's size relative to it) says whether the
    # lines see the distortion at all (radial lines through the centre do not).
    g = np.array([s * rmax ** (2 * (i + 1) + 1) for i in range(len(free))])
    seen = np.sqrt(max(ev.min(), 0.0) / len(pts)) / g.max()
    if not seen > 1e-6:
        raise NotObservableError(
            "the straight lines do not constrain the distortion (nearly radial lines?)"
        )
    cov_free = sigma2 * np.linalg.inv(JtJ)
    # Refuse if the uncertainty of the displacement at the data's edge is larger
    # than max_relative_std times the displacement itself plus one pixel.
    disp = abs(float(g @ theta))
    disp_std = float(np.sqrt(g @ cov_free @ g))
    if disp_std > max_relative_std * disp + 1.0:
        raise NotObservableError(
            f"plumb-line distortion is not determined: displacement at the data's "
            f"edge {disp:.2f} ± {disp_std:.2f} px"
        )
    coef = base.copy()
    coef[free] = theta
    cov = np.zeros((5, 5))
    cov[np.ix_(free, free)] = cov_free
    return Distortion(*coef.tolist(), cov=cov, reference_focal_px=s, division=division)


def propagate_variance(
    fn: Callable[[np.ndarray], float],
    x0,
    cov,
    *,
    step: float = 1.0,
    at_x0: float | None = None,
) -> tuple[float, np.ndarray]:
    """First-order variance of ``fn(x)`` for x with mean ``x0`` and covariance
    ``cov``: g^T Σ g, each derivative g_i by a finite difference with a step of
    ``step`` standard deviations of x_i (the scale x_i is uncertain on). Central
    differences (2 calls per uncertain parameter), or one-sided ones from
    ``at_x0 = fn(x0)`` when it is given (1 call each).

    Returns:
        tuple[float, ndarray]: the variance and g (0 where x_i is exact).
    """
    x0 = np.asarray(x0, dtype=float)
    cov = np.asarray(cov, dtype=float)
    g = np.zeros(len(x0))
    for i in np.flatnonzero(np.diag(cov) > 0):
        h = step * math.sqrt(cov[i, i])
        hi = x0.copy()
        hi[i] += h
        if at_x0 is None:
            lo = x0.copy()
            lo[i] -= h
            g[i] = (fn(hi) - fn(lo)) / (2 * h)
        else:
            g[i] = (fn(hi) - float(at_x0)) / h
    free = np.diag(cov) > 0
    var = float(g[free] @ cov[np.ix_(free, free)] @ g[free]) if free.any() else 0.0
    return var, g


def focal_variance_from_distortion(
    focal_of: Callable[[Distortion], float],
    distortion: Distortion,
    *,
    focal_at_estimate: float | None = None,
) -> float:
    """Variance of f caused by the uncertainty of an estimated distortion.

    First-order propagation (:func:`propagate_variance`): var = g^T Σ g with
    g_i = df/dk_i, each derivative taken by a finite difference with a step of the
    coefficient's own standard error. Central differences by default (2 calls per
    estimated coefficient); one-sided ones when ``focal_at_estimate`` (f at the
    estimate itself, already known) is given (1 call per coefficient).

    Args:
        focal_of (Callable[[Distortion], float]): re-runs the focal-length
            estimate with the observations fixed and the distortion replaced.
        distortion (Distortion): the estimate, with ``cov``/``std``.
        focal_at_estimate (float | None): ``focal_of(distortion)`` if known.
            Defaults to None (central differences).

    Returns:
        float: variance of f (px^2); 0 if the distortion is not estimated.
    """

    def f_of(k: np.ndarray) -> float:
        kw = dict(zip(COEFFICIENT_NAMES, (float(v) for v in k), strict=True))
        return focal_of(replace(distortion, **kw))

    var, _ = propagate_variance(
        f_of,
        distortion.coefficients,
        distortion.covariance,
        at_x0=focal_at_estimate,
    )
    return var


def solve_focal_fixed_point(
    estimate: Callable[[float], float],
    f_start: float,
    *,
    rtol: float = 1e-10,
    max_iter: int = 60,
) -> tuple[float, float]:
    """Solve f = F(f) when the distortion is normalised by the tentative focal length.

    ``F(f)`` is the focal length estimated after undistorting with normaliser f. Plain
    substitution f <- F(f) diverges when |F'| > 1, which happens on real photos
    (OpenCV's sample camera: F' ~ 1.4-1.7), so this is a safeguarded secant solve of
    F(f) - f = 0 (steps that give no finite F are halved back).

    The variance of the solution is var[F] / (1 - F')^2 (implicit function theorem):
    a caller must scale the variance it computes at fixed normaliser by that factor.

    Args:
        estimate (Callable[[float], float]): F; NaN where no focal length results.
        f_start (float): first guess (pixels).
        rtol (float): relative tolerance on f. Defaults to 1e-10.
        max_iter (int): iterations at most. Defaults to 60.

    Returns:
        tuple[float, float]: f (pixels) and F'(f), the slope at the solution.

    Raises:
        NotObservableError: if no finite fixed point is found.
    """

    def g(f: float) -> float:
        return float(estimate(f)) - f

    f0 = float(f_start)
    g0 = g(f0)
    if not math.isfinite(g0):
        raise NotObservableError("no focal length at the starting guess")
    f1 = f0 + g0
    for _ in range(max_iter):
        g1 = g(f1)
        halvings = 0
        while not math.isfinite(g1) and halvings < 30:
            f1 = 0.5 * (f0 + f1)
            g1 = g(f1)
            halvings += 1
        if not math.isfinite(g1):
            break
        if abs(g1) <= rtol * abs(f1):
            h = 1e-5 * f1
            slope = (estimate(f1 + h) - estimate(f1 - h)) / (2 * h)
            return f1, float(slope)
        denom = g1 - g0
        f2 = f1 - g1 * (f1 - f0) / denom if denom != 0 else f1 + g1
        if not (math.isfinite(f2) and f2 > 0):
            f2 = 0.5 * (f1 + max(f1 + g1, 1e-3 * f1))
        f0, g0, f1 = f1, g1, f2
    raise NotObservableError(
        "the focal length does not settle with the distortion normalised by it"
    )
