"""Lens distortion: OpenCV's model and its inverse, and the division model.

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
(:func:`.plumbline.estimate_radial_distortion`) measures the distortion in pixels,
so it returns ``reference_focal_px = scale_px``;
:meth:`Distortion.with_reference_focal` re-expresses the coefficients with another
normaliser (e.g. the calibrated f, to compare with OpenCV's numbers): k_i scales as
(s'/s)^(2i), p1, p2 as s'/s.

Inverse: :meth:`Distortion.undistort_points` solves the forward model by Newton's
method, vectorised, to 1e-6 px (OpenCV's ``undistortPoints`` stops after a few
fixed-point iterations, which is not accurate enough for strong distortion).

The plumb-line estimate of the coefficients from straight lines is
:mod:`..plumbline` (an estimator, not part of the model).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from ..core import InputError

#: Names of the five coefficients, in OpenCV's order.
COEFFICIENT_NAMES: tuple[str, ...] = ("k1", "k2", "p1", "p2", "k3")

#: A distortion may move the image's corner at most this factor closer to or
#: farther from the principal point (:meth:`Distortion.check_plausible`). Real
#: lenses that OpenCV's model describes stay within 3x (a 150-degree wide-angle
#: lens: about 2.5x); the factor keeps the models that fold beyond the image
#: (OpenCV's sample camera) and refuses coefficients such as k1 = 1e308, whose
#: undistorted image is a point.
MAX_RADIUS_FACTOR = 10.0


class DistortionModel(StrEnum):
    """Which radial coefficients :func:`estimate_radial_distortion` frees."""

    K1 = "k1"
    K1K2 = "k1k2"
    DIVISION = "division"


#: Indices into (k1, k2, p1, p2, k3) freed by each model.
FREE_COEFFICIENTS: dict[DistortionModel, tuple[int, ...]] = {
    DistortionModel.K1: (0,),
    DistortionModel.K1K2: (0, 1),
    DistortionModel.DIVISION: (0,),
}


def division_undistort(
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
    """The forward map of :func:`division_undistort`: r_d = 2 r_u / (1 + sqrt(1 -
    4 lam r_u^2)); NaN where it has no solution on the valid branch."""
    r2 = x * x + y * y
    disc = 1.0 - 4.0 * lam * r2
    with np.errstate(invalid="ignore"):
        q = 2.0 / (1.0 + np.sqrt(disc))
    q = np.where(disc >= 0, q, np.nan)
    return x * q, y * q


def as_principal_point(principal_point: Sequence[float]) -> np.ndarray:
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


def undistort_normalised(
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

    def check_plausible(
        self,
        width_px: int,
        height_px: int,
        principal_point: Sequence[float] | None = None,
        focal_length_px: float | None = None,
        *,
        what: str = "the lens distortion",
    ) -> Distortion:
        """Refuse a distortion no lens has, for an image of ``width_px`` x
        ``height_px``: one whose radial map folds over (is not monotonic) within
        the image's own radius, so that two image points would undistort to
        one, or one that moves the image's corner more than
        :data:`MAX_RADIUS_FACTOR` times closer or farther. A model that folds
        only outside the image is fine (high-order fits often do).

        Args:
            width_px, height_px (int): the image's size.
            principal_point (tuple | None): (cx, cy); the image centre if None.
            focal_length_px (float | None): the normaliser when the distortion
                has no ``reference_focal_px``.
            what (str): the distortion's name in the message.

        Returns:
            Distortion: ``self``.

        Raises:
            InputError: the model folds over or stretches the image beyond the
                factor, naming the radius and what to do.
        """
        if self.is_identity:
            return self
        s = self.scale(focal_length_px)
        w, h = float(width_px), float(height_px)
        c = (
            np.array([(w - 1) / 2.0, (h - 1) / 2.0])
            if principal_point is None
            else as_principal_point(principal_point)
        )
        corners = np.array(
            [[-0.5, -0.5], [w - 0.5, -0.5], [-0.5, h - 0.5], [w - 0.5, h - 0.5]]
        )
        r_image = float(np.max(np.hypot(*(corners - c).T))) / s  # distorted
        if not (math.isfinite(r_image) and r_image > 0):
            return self
        values = ", ".join(
            f"{n} = {getattr(self, n):.4g}"
            for n in COEFFICIENT_NAMES
            if getattr(self, n)
        )
        how = (
            f"{what} ({values}, normalised by {s:.6g} px) is not a lens for this "
            f"{int(width_px)}x{int(height_px)} image"
        )
        fix = (
            "check the coefficients, their order (k1,k2,p1,p2,k3) and focal length "
            "(@F), or recalibrate the lens with the board in the image's corners"
        )
        with np.errstate(all="ignore"):
            r_u = np.linspace(0.0, MAX_RADIUS_FACTOR * r_image, 20001)[1:]
            if self.division:
                # x_u = x_d / (1 + lam r_d^2): valid while 1 + lam r^2 > 0 and
                # lam r^2 < 1 (monotonic), on the image's distorted radii
                r_d = np.linspace(0.0, r_image, 2001)[1:]
                lam_r2 = self.k1 * r_d * r_d
                bad = ~(1.0 + lam_r2 > 0) | ~(lam_r2 < 1.0)
                if bad.any():
                    where = r_d[int(np.argmax(bad))] * s
                    raise InputError(
                        f"{how}: the division model folds over {where:.0f} px from "
                        f"the principal point, inside the image (whose corner is "
                        f"{r_image * s:.0f} px away); {fix}"
                    )
                corner_u = r_image / (1.0 + self.k1 * r_image**2)
                ratio, beyond = corner_u / r_image, False
            else:
                r2 = r_u * r_u
                radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
                r_d = r_u * radial
                slope = 1.0 + r2 * (3 * self.k1 + r2 * (5 * self.k2 + r2 * 7 * self.k3))
                bad = ~(slope > 0) | ~np.isfinite(r_d)
                reach = np.nonzero(r_d >= r_image)[0]
                first_bad = int(np.argmax(bad)) if bad.any() else r_u.size
                if reach.size == 0 or reach[0] > first_bad:
                    where = r_d[first_bad - 1] if first_bad > 0 else 0.0
                    if first_bad < r_u.size:
                        raise InputError(
                            f"{how}: it folds over {where * s:.0f} px from the "
                            f"principal point, inside the image (whose corner is "
                            f"{r_image * s:.0f} px away); {fix}"
                        )
                    raise InputError(
                        f"{how}: it moves the image's corner more than "
                        f"{MAX_RADIUS_FACTOR:g} times farther out; {fix}"
                    )
                ratio = float(r_u[reach[0]]) / r_image
                beyond = reach[0] == 0  # closer than the sampling resolves
        if not (1.0 / MAX_RADIUS_FACTOR <= ratio <= MAX_RADIUS_FACTOR):
            far = ratio > 1
            factor = ratio if far else (1 / ratio if ratio > 0 else math.inf)
            raise InputError(
                f"{how}: it moves the image's corner {'over ' if beyond else ''}"
                f"{factor:.3g} times "
                f"{'farther from' if far else 'closer to'} the principal point (at "
                f"most {MAX_RADIUS_FACTOR:g}); {fix}"
            )
        return self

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
        c = as_principal_point(principal_point)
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
        c = as_principal_point(principal_point)
        if self.is_identity:
            return p.copy()
        s = self.scale(focal_length_px)
        if self.division:
            x, y, *_, ok = division_undistort(
                self.k1, (p[:, 0] - c[0]) / s, (p[:, 1] - c[1]) / s
            )
        else:
            x, y, *_, ok = undistort_normalised(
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
