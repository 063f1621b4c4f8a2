"""N-vectors of image points and lines, and the covariance of a fitted line (eq. 2).

Conventions (``docs/conventions.md``): a pixel (x, y) has the N-vector
N[(x - cx, y - cy, f)]; a line a x + b y + c = 0 in principal-point-centred
coordinates has N[(a, b, c / f)]. N-vectors are defined up to sign.

A fitted image line is described here by its midpoint G (pixels), its unit direction
t (pixels) and its length w (pixels); every function broadcasts over leading axes, so
a batch of Monte Carlo trials is one call.
"""

from __future__ import annotations

from enum import StrEnum

import numpy as np


class CovarianceModel(StrEnum):
    """How the covariance V[n] of a fitted line's N-vector is computed.

    ``PAPER`` is eq. 2 of Kanatani & Maruyama:
    V[n] = 6 kappa / w^3 u u^T + kappa / (2 f^2 w) m_G m_G^T, exact only for a
    segment through the principal point. ``EXACT`` propagates the same noise model
    (edge-point noise of variance eps^2 / 2 normal to the line, rho points per pixel)
    through n = N[(G, f) x (t, 0)] to first order, which stays right for segments far
    from the principal point.
    """

    PAPER = "paper"
    EXACT = "exact"


def normalize(v: np.ndarray) -> np.ndarray:
    """N[v]: scale the last axis to unit length (zero vectors stay zero)."""
    v = np.asarray(v, dtype=float)
    norm = np.sqrt(np.add.reduce(v * v, axis=-1, keepdims=True))
    if np.all(norm > 0):
        return v / norm
    return np.divide(v, norm, out=np.zeros_like(v), where=norm > 0)


def point_nvectors(
    points_px: np.ndarray, focal_length_px, principal_point
) -> np.ndarray:
    """N-vectors of image points.

    Args:
        points_px (ndarray (..., 2)): pixel coordinates.
        focal_length_px (float | ndarray (...)): focal length (pixels); an array
            broadcasts against the leading axes of ``points_px``.
        principal_point (array-like (2,)): (cx, cy) in pixels.

    Returns:
        ndarray (..., 3): unit vectors N[(x - cx, y - cy, f)].
    """
    p = np.asarray(points_px, dtype=float) - np.asarray(principal_point, dtype=float)
    return normalize(_with_focal(_lift(p), focal_length_px))


def segment_nvectors(
    midpoints_px: np.ndarray, directions: np.ndarray, focal_length_px, principal_point
) -> np.ndarray:
    """N-vectors of the lines through ``midpoints_px`` along ``directions``.

    Args:
        midpoints_px (ndarray (..., 2)): a point on each line (pixels).
        directions (ndarray (..., 2)): unit direction of each line in the image.
        focal_length_px (float | ndarray): focal length (pixels).
        principal_point (array-like (2,)): (cx, cy) in pixels.

    Returns:
        ndarray (..., 3): n = N[(G, f) x (t, 0)].
    """
    return LineGeometry(midpoints_px, directions, principal_point).nvectors(
        focal_length_px
    )


def line_covariances(
    midpoints_px: np.ndarray,
    directions: np.ndarray,
    lengths_px: np.ndarray,
    focal_length_px,
    principal_point,
    kappa,
    *,
    model: CovarianceModel = CovarianceModel.PAPER,
    offset_lengths_px: np.ndarray | None = None,
) -> np.ndarray:
    """Covariance matrices V[n] of fitted lines' N-vectors (eq. 2).

    Args:
        midpoints_px (ndarray (..., 2)): segment midpoints G (pixels).
        directions (ndarray (..., 2)): unit segment directions t.
        lengths_px (ndarray (...)): segment lengths w (pixels).
        focal_length_px (float | ndarray): focal length f (pixels).
        principal_point (array-like (2,)): (cx, cy).
        kappa (float | ndarray): image resolution kappa = eps^2 / rho (pixels^3...
            strictly px^2 per (points/px)).
        model (CovarianceModel): eq. 2 as printed, or its exact first-order form.
            Defaults to ``PAPER``.
        offset_lengths_px (ndarray (...) | None): length n / rho used in the offset
            term kappa / (2 f^2 w) when the points are not spread evenly (gaps at
            crossings: n / rho is then shorter than the w that gives the angular
            term). Defaults to ``lengths_px``.

    Returns:
        ndarray (..., 3, 3): V[n], each of rank 2 and orthogonal to n.
    """
    lines = LineGeometry(
        midpoints_px, directions, principal_point, lengths_px, offset_lengths_px
    )
    return lines.covariances(focal_length_px, kappa, model)


class LineGeometry:
    """Fitted image lines with what their N-vectors and V[n] need, less f.

    An estimate of f evaluates the lines' N-vectors and covariances at one
    tentative f after another; what does not depend on f (the centred points,
    G x t, w^3) is computed once here.

    Args:
        midpoints_px (ndarray (..., 2)): segment midpoints G (pixels).
        directions (ndarray (..., 2)): unit segment directions t.
        principal_point (array-like (2,)): (cx, cy).
        lengths_px (ndarray (...) | None): segment lengths w (pixels); needed
            for :meth:`covariances`. Defaults to None.
        offset_lengths_px (ndarray (...) | None): see :func:`line_covariances`.
            Defaults to ``lengths_px``.
    """

    def __init__(
        self,
        midpoints_px: np.ndarray,
        directions: np.ndarray,
        principal_point,
        lengths_px: np.ndarray | None = None,
        offset_lengths_px: np.ndarray | None = None,
    ) -> None:
        G = np.asarray(midpoints_px, dtype=float)
        t = np.asarray(directions, dtype=float)
        self.principal_point = np.asarray(principal_point, dtype=float)
        self.midpoints, self.directions = G, t
        g = G - self.principal_point
        # (G, f) x (t, 0) = f (-t2, t1, 0) + (0, 0, G x t)
        self._cross_f = _lift(np.stack([-t[..., 1], t[..., 0]], axis=-1))
        self._cross_0 = np.zeros_like(self._cross_f)
        self._cross_0[..., 2] = g[..., 0] * t[..., 1] - g[..., 1] * t[..., 0]
        if lengths_px is None:
            return
        w = np.asarray(lengths_px, dtype=float)
        self.lengths = w
        self.offset_lengths = (
            w if offset_lengths_px is None else np.asarray(offset_lengths_px, float)
        )
        self._w3 = w**3
        # the end points A, B and the midpoint G, centred, as (x, y, 0)
        half = 0.5 * w[..., None] * t
        ends = np.stack([G + half, G - half, G], axis=-2)
        self._points = _lift(ends - self.principal_point)

    def nvectors(self, focal_length_px) -> np.ndarray:
        """n = N[(G, f) x (t, 0)] (ndarray (..., 3)); f (float | ndarray)
        broadcasts against the lines' leading axes."""
        f = np.asarray(focal_length_px, dtype=float)[..., None]
        return normalize(f * self._cross_f + self._cross_0)

    def covariances(
        self, focal_length_px, kappa, model: CovarianceModel = CovarianceModel.PAPER
    ) -> np.ndarray:
        """V[n] by eq. 2 (ndarray (..., 3, 3)); see :func:`line_covariances`."""
        f = np.asarray(focal_length_px, dtype=float)
        kappa = np.asarray(kappa, dtype=float)
        w, wo = self.lengths, self.offset_lengths
        if CovarianceModel(model) is CovarianceModel.PAPER:
            # eq. 2: V[n] = 6 kappa / w^3 u u^T + kappa / (2 f^2 w) m_G m_G^T
            m = normalize(_with_focal(self._points, f[..., None]))
            u = normalize(m[..., 0, :] - m[..., 1, :])
            f2 = np.broadcast_to(f, w.shape) ** 2
            a = (6.0 * kappa / self._w3)[..., None, None]
            b = (kappa / (2.0 * f2 * wo))[..., None, None]
            return a * _outer(u) + b * _outer(m[..., 2, :])
        t = self.directions
        g = _homogeneous(self.midpoints, f, self.principal_point)
        tau = _direction3(t)
        nu = _direction3(np.stack([-t[..., 1], t[..., 0]], axis=-1))
        raw = np.cross(g, tau)
        scale = np.linalg.norm(raw, axis=-1)
        n = raw / scale[..., None]
        proj = np.eye(3) - _outer(n)
        e_d = np.einsum("...ij,...j->...i", proj, np.cross(nu, tau)) / scale[..., None]
        e_p = np.einsum("...ij,...j->...i", proj, np.cross(g, nu)) / scale[..., None]
        var_d = (kappa / (2.0 * wo))[..., None, None]
        var_p = (6.0 * kappa / self._w3)[..., None, None]
        return var_d * _outer(e_d) + var_p * _outer(e_p)


def _lift(p: np.ndarray) -> np.ndarray:
    """(x, y) -> (x, y, 0) on the last axis."""
    out = np.zeros((*p.shape[:-1], 3))
    out[..., :2] = p
    return out


def _with_focal(lifted: np.ndarray, focal_length_px) -> np.ndarray:
    """(x, y, 0) -> (x, y, f), f broadcasting against the leading axes."""
    f = np.asarray(focal_length_px, dtype=float)[..., None]
    return lifted + f * _E3


_E3 = np.array([0.0, 0.0, 1.0])


def _homogeneous(points_px, focal_length_px, principal_point) -> np.ndarray:
    p = np.asarray(points_px, dtype=float) - np.asarray(principal_point, dtype=float)
    f = np.broadcast_to(np.asarray(focal_length_px, dtype=float), p.shape[:-1])
    return np.concatenate([p, f[..., None]], axis=-1)


def _direction3(d: np.ndarray) -> np.ndarray:
    d = np.asarray(d, dtype=float)
    return np.concatenate([d, np.zeros((*d.shape[:-1], 1))], axis=-1)


def _outer(v: np.ndarray) -> np.ndarray:
    return v[..., :, None] * v[..., None, :]
