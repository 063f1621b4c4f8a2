"""Synthetic data for tests and benchmarks: line-level Monte Carlo generators and
exactly projected, anti-aliased images of a grid pattern.

Geometry of the paper's analysis (sections 7-8, ``docs/paper-notes.md``): the plate
is tilted about the camera's x axis, its centre on the optical axis at distance r;
with s = (0, -cos b, sin b) the in-plate direction of steepest recession (camera
y down) and t = (1, 0, 0), the two families have directions
cos(a/2) s +- sin(a/2) t and make the angle theta with the optical axis, where
cos theta = cos(a/2) sin b.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera
from .focal import LineSet


def plate_axes(beta_rad: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """In-plate axes t (tilt axis), s (up the slope) and the plate normal, in camera
    coordinates, for a plate tilted by ``beta_rad`` (angle between plate normal and
    optical axis)."""
    t = np.array([1.0, 0.0, 0.0])
    s = np.array([0.0, -math.cos(beta_rad), math.sin(beta_rad)])
    normal = np.array([0.0, -math.sin(beta_rad), -math.cos(beta_rad)])
    return t, s, normal


def family_directions(alpha_rad: float, beta_rad: float) -> np.ndarray:
    """The two families' unit directions (2, 3) in camera coordinates."""
    t, s, _ = plate_axes(beta_rad)
    ca, sa = math.cos(alpha_rad / 2), math.sin(alpha_rad / 2)
    return np.stack([ca * s + sa * t, ca * s - sa * t])


def beta_for_theta(alpha_rad: float, theta_rad: float) -> float:
    """Plate tilt b for which both families make the angle theta with the optical
    axis: cos theta = cos(a/2) sin b."""
    return math.asin(min(1.0, math.cos(theta_rad) / math.cos(alpha_rad / 2)))


def roll_matrix(roll_rad: float) -> np.ndarray:
    """Rotation (3, 3) of scene points about the optical axis by ``roll_rad``
    (the image turns by the same angle, clockwise on screen for positive roll since
    y points down)."""
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def lattice_segments(
    camera: Camera,
    *,
    alpha_rad: float,
    beta_rad: float,
    n_lines: int,
    spacing: float,
    length: float,
    distance: float,
    roll_rad: float = 0.0,
) -> list[np.ndarray]:
    """Image segments of the paper's model grid (Fig. 6): two families of
    ``n_lines`` lines of length ``length``, each family's lines ``spacing`` apart
    along the other family's direction, centred at ``distance`` on the optical axis.

    Args:
        camera (Camera): the camera (focal length, principal point).
        alpha_rad (float): angle between the families on the plate.
        beta_rad (float): plate tilt.
        n_lines (int): lines per family.
        spacing (float): d, in scene units.
        length (float): l, in scene units.
        distance (float): r, in scene units.
        roll_rad (float): camera roll. Defaults to 0.

    Returns:
        list of two ndarray (n_lines, 2, 2): end points in pixels.
    """
    dirs = family_directions(alpha_rad, beta_rad) @ roll_matrix(roll_rad).T
    centre = np.array([0.0, 0.0, distance])
    k = np.arange(n_lines) - (n_lines - 1) / 2.0
    out = []
    for i in range(2):
        mid = centre + spacing * k[:, None] * dirs[1 - i]
        ends = np.stack(
            [mid - 0.5 * length * dirs[i], mid + 0.5 * length * dirs[i]], axis=1
        )
        out.append(camera.project(ends))
    return out


@dataclass(frozen=True)
class SimulatedFits:
    """Lines fitted to noisy edge points, batched over trials.

    Attributes:
        families (tuple[LineSet, LineSet]): fitted lines, arrays (T, N, ...).
        kappa (float): the true image resolution eps^2 / rho.
        residual_ms (ndarray (T,)): mean squared normal residual of the fits.
    """

    families: tuple[LineSet, LineSet]
    kappa: float
    residual_ms: np.ndarray


def simulate_line_fits(
    segments: list[np.ndarray],
    *,
    epsilon_px: float,
    density: float,
    trials: int,
    rng: np.random.Generator,
) -> SimulatedFits:
    """Fit lines to noisy edge points sampled along true segments.

    Each segment of length w gets round(density * w) points evenly spread over it,
    each displaced by isotropic Gaussian noise with mean squared 2-D displacement
    ``epsilon_px**2`` (variance eps^2 / 2 per axis), and a total-least-squares line
    is fitted; its length is the sampled extent and its midpoint the centroid.

    Args:
        segments (list of two ndarray (n, 2, 2)): true segments (pixels).
        epsilon_px (float): eps, RMS 2-D displacement of an edge point (pixels).
        density (float): rho, edge points per pixel of length.
        trials (int): number of independent trials T.
        rng (numpy.random.Generator): random source.

    Returns:
        SimulatedFits: the fitted families and the true kappa.
    """
    sigma = epsilon_px / math.sqrt(2.0)
    fams = []
    res_sum = np.zeros(trials)
    res_n = 0
    for seg in segments:
        mids, dirs, lens = [], [], []
        for a, b in np.asarray(seg, dtype=float):
            w = float(np.linalg.norm(b - a))
            n = max(3, round(density * w))
            u = (np.arange(n) + 0.5) / n
            pts = a + u[:, None] * (b - a)
            noisy = pts[None] + rng.normal(0.0, sigma, size=(trials, n, 2))
            c, d, r2 = _tls(noisy)
            mids.append(c)
            dirs.append(d)
            lens.append(np.full(trials, n / density))
            res_sum += r2.sum(axis=-1)
            res_n += n - 2
        fams.append(
            LineSet(np.stack(mids, axis=1), np.stack(dirs, axis=1), np.stack(lens, 1))
        )
    return SimulatedFits(
        families=(fams[0], fams[1]),
        kappa=epsilon_px**2 / density,
        residual_ms=res_sum / res_n,
    )


def _tls(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Total least squares line through points (..., n, 2): centroid, unit
    direction and squared normal residuals (..., n)."""
    c = points.mean(axis=-2)
    q = points - c[..., None, :]
    sxx = np.mean(q[..., 0] ** 2, axis=-1)
    syy = np.mean(q[..., 1] ** 2, axis=-1)
    sxy = np.mean(q[..., 0] * q[..., 1], axis=-1)
    ang = 0.5 * np.arctan2(2 * sxy, sxx - syy)
    d = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    nrm = np.stack([-d[..., 1], d[..., 0]], axis=-1)
    r = np.einsum("...ni,...i->...n", q, nrm)
    return c, d, r * r
