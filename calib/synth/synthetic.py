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

from ..camera import Camera
from ..core import linear_to_srgb8
from ..estimate import LineSet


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


def optimal_grid_trials(
    *,
    trials: int,
    seed: int,
    kappa_factor: float = 1.0,
    n_lines: int = 11,
    camera: Camera | None = None,
):
    """Line-level Monte Carlo of the optimal grid (alpha*, theta*: 11 lines per
    family 40 px apart and 400 px long, 1000 px away, eps = 1 px, 0.5 points per
    pixel) estimated with kappa ``kappa_factor`` times the true one.

    Returns:
        tuple[FocalEstimate, Camera]: the batched estimate and the camera.
    """
    from ..estimate import estimate_focal

    alpha = math.radians(66.42182152)
    cam = camera or Camera(1000.0, 1280, 960)
    segs = lattice_segments(
        cam,
        alpha_rad=alpha,
        beta_rad=beta_for_theta(alpha, math.radians(50.76847951)),
        n_lines=n_lines,
        spacing=40.0,
        length=400.0,
        distance=1000.0,
    )
    sim = simulate_line_fits(
        segs,
        epsilon_px=1.0,
        density=0.5,
        trials=trials,
        rng=np.random.default_rng(seed),
    )
    est = estimate_focal(
        sim.families,
        angle_rad=alpha,
        principal_point=cam.principal_point_px,
        kappa=sim.kappa * kappa_factor,
        initial_focal_px=np.full(trials, 0.8 * cam.focal_length_px),
    )
    return est, cam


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


# ------------------------------------------------------------------------ images
@dataclass(frozen=True)
class SyntheticImage:
    """A rendered test image and the truth behind it.

    Attributes:
        image (ndarray (H, W) uint8 or uint16): the grey image.
        camera (Camera): the camera that took it (true f and principal point).
        segments (list of two ndarray (n, 2, 2)): the true centre lines (pixels).
        vanishing_points_px (ndarray (2, 2)): the true vanishing points.
        angle_deg (float): angle between the families on the plate.
    """

    image: np.ndarray
    camera: Camera
    segments: list[np.ndarray]
    vanishing_points_px: np.ndarray
    angle_deg: float


def _scene_to_image(camera: Camera, T: np.ndarray, roll: np.ndarray, pts_mm):
    p = np.asarray(pts_mm, dtype=float)
    Xc = p[..., :1] * T[:3, 0] + p[..., 1:2] * T[:3, 1] + T[:3, 3]
    return camera.project(Xc @ roll.T)


def _clip_near(poly_mm: np.ndarray, T: np.ndarray, z_min: float) -> np.ndarray:
    """Clip a plate polygon to camera depth z >= z_min (Sutherland-Hodgman)."""
    z = poly_mm[:, 0] * T[2, 0] + poly_mm[:, 1] * T[2, 1] + T[2, 3]
    out = []
    n = len(poly_mm)
    for i in range(n):
        a, b = poly_mm[i], poly_mm[(i + 1) % n]
        za, zb = z[i], z[(i + 1) % n]
        if za >= z_min:
            out.append(a)
        if (za >= z_min) != (zb >= z_min):
            out.append(a + (z_min - za) / (zb - za) * (b - a))
    return np.array(out) if out else np.zeros((0, 2))


def render_polygons(
    camera: Camera,
    T_cam_plate: np.ndarray,
    layers: list[tuple[float, list[np.ndarray]]],
    *,
    background: float = 0.12,
    roll_rad: float = 0.0,
    supersample: int = 4,
    blur_px: float = 0.0,
    noise: float = 0.0,
    rng: np.random.Generator | None = None,
    bit_depth: int = 8,
    analytic: list[tuple[float, list[np.ndarray]]] | None = None,
    edge_sigma_px: float = 0.6,
) -> np.ndarray:
    """Render plate polygons by exact projection, anti-aliased by supersampling.

    Args:
        camera (Camera): camera (frame size, f, principal point).
        T_cam_plate (ndarray (4, 4)): plate -> camera.
        layers (list of (value, polygons)): grey value in [0, 1] and plate-mm
            polygons (k, 2), painted in order.
        background (float): grey value behind everything. Defaults to 0.12.
        roll_rad (float): camera roll about its optical axis. Defaults to 0.
        supersample (int): samples per pixel side. Defaults to 4.
        blur_px (float): Gaussian blur sigma (pixels). Defaults to 0.
        noise (float): Gaussian noise sigma (fraction of full scale). Defaults to 0.
        rng (numpy.random.Generator | None): for the noise.
        bit_depth (int): 8 or 16. Defaults to 8.
        analytic (list of (value, polygons) | None): convex polygons painted last
            with the analytic edge model (:func:`paint_polygons_analytic`), free
            of raster quantisation (the strokes). Defaults to none.
        edge_sigma_px (float): edge blur of the analytic polygons. Defaults to 0.6.

    Returns:
        ndarray (H, W): uint8 or uint16 grey image.
    """
    import cv2

    S = int(supersample)
    W, H = camera.width_px, camera.height_px
    roll = roll_matrix(roll_rad)
    canvas = np.full((H * S, W * S), round(background * 255), np.uint8)
    shift = 4
    for value, polys in layers:
        pts = []
        for poly in polys:
            poly = _clip_near(np.asarray(poly, dtype=float), T_cam_plate, 1e-3)
            if len(poly) < 3:
                continue
            px = _scene_to_image(camera, T_cam_plate, roll, poly)
            hi = (px + 0.5) * S - 0.5
            hi = np.clip(hi, -4 * W * S, 4 * W * S)
            pts.append(np.round(hi * (1 << shift)).astype(np.int32))
        if pts:
            cv2.fillPoly(canvas, pts, round(value * 255), cv2.LINE_8, shift)
    img = cv2.resize(canvas, (W, H), interpolation=cv2.INTER_AREA).astype(np.float32)
    img /= 255.0
    for value, polys in analytic or []:
        px_polys = []
        for poly in polys:
            poly = _clip_near(np.asarray(poly, dtype=float), T_cam_plate, 1e-3)
            if len(poly) >= 3:
                px_polys.append(_scene_to_image(camera, T_cam_plate, roll, poly))
        paint_polygons_analytic(img, px_polys, value, sigma_px=edge_sigma_px)
    if blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur_px)
    if noise > 0:
        rng = rng or np.random.default_rng(0)
        img = img + rng.normal(0.0, noise, img.shape).astype(np.float32)
    img = np.clip(img, 0.0, 1.0)
    if bit_depth == 16:
        return np.round(img * 65535).astype(np.uint16)
    return np.round(img * 255).astype(np.uint8)


def render_design(
    design,
    *,
    roll_deg: float = 0.0,
    camera: Camera | None = None,
    plate: float = 0.92,
    stroke: float = 0.06,
    background: float = 0.12,
    clutter: int = 0,
    print_affine: np.ndarray | None = None,
    **kwargs,
) -> SyntheticImage:
    """Render a :class:`~..pattern.Design` (white plate, black strokes), as
    designed or as a mis-made print of it.

    Args:
        design (Design): the pattern (``stroke_polygons()``, ``T_cam_plate``,
            ``camera``, ``plate``, ``families``, ``alpha_deg``).
        roll_deg (float): camera roll about the optical axis. Defaults to 0.
        camera (Camera | None): render with this camera instead (another focal
            length or principal point); the pose stays. Defaults to the design's.
        plate (float): plate grey level. Defaults to 0.92.
        stroke (float): stroke grey level. Defaults to 0.06.
        background (float): background grey level. Defaults to 0.12.
        clutter (int): number of random dark background lines on the plate border
            region (outliers). Defaults to 0.
        print_affine (ndarray (2, 2) | None): a mis-made print: every plate point
            p (strokes, plate, clutter) is printed at A p (about the plate origin;
            :func:`printer_affine` builds A from a printer's scales and skew). The
            truth (segments, vanishing points, ``angle_deg``) is the print's.
            Defaults to None (the design itself).
        **kwargs: passed to :func:`render_polygons` (supersample, blur_px, noise,
            rng, bit_depth).

    Returns:
        SyntheticImage: the image and its truth.
    """
    cam = camera or design.camera
    T = np.asarray(design.T_cam_plate, dtype=float)
    if print_affine is not None:
        # the print's plate points A p, seen at the design's pose
        A = np.asarray(print_affine, dtype=float)
        T = T.copy()
        T[:3, :2] = T[:3, :2] @ A
    roll = roll_matrix(math.radians(roll_deg))
    layers = [(plate, [design.plate.corners()])]
    if clutter:
        rng = np.random.default_rng(12345)
        pc = design.plate.corners()
        polys = []
        for _ in range(clutter):
            # a thin dark bar along the plate's near border strip
            x0 = rng.uniform(pc[0, 0], pc[1, 0])
            ang = rng.uniform(0, math.pi)
            d = np.array([math.cos(ang), math.sin(ang)])
            nu = np.array([-d[1], d[0]]) * 0.4
            c = np.array([x0, pc[0, 1] + design.plate.border_mm / 2])
            a, b = c - 15 * d, c + 15 * d
            polys.append(np.array([a - nu, b - nu, b + nu, a + nu]))
        layers.append((stroke, polys))
    strokes = [(stroke, [p for fam in design.stroke_polygons() for p in fam])]
    img = render_polygons(
        cam,
        T,
        layers,
        background=background,
        roll_rad=math.radians(roll_deg),
        analytic=strokes,
        **kwargs,
    )
    segs = [
        _scene_to_image(
            cam, T, roll, np.array([[s.p0_mm, s.p1_mm] for s in fam.strokes])
        )
        for fam in design.families
    ]
    vps, dirs = [], []
    for fam in design.families:
        d3 = roll @ (T[:3, :2] @ fam.direction)
        vps.append(cam.project(d3))
        dirs.append(d3 / np.linalg.norm(d3))
    angle = float(design.alpha_deg)
    if print_affine is not None:
        angle = math.degrees(math.acos(float(np.clip(dirs[0] @ dirs[1], -1, 1))))
    return SyntheticImage(img, cam, segs, np.array(vps), angle)


def printer_affine(
    scale_x: float = 1.0,
    scale_y: float = 1.0,
    skew_deg: float = 0.0,
    bed_angle_deg: float = 0.0,
) -> np.ndarray:
    """A mis-made print's affine map A (2, 2) in plate coordinates: the machine
    scales its x axis by ``scale_x`` and its y axis by ``scale_y``, and its axes
    meet at 90 degrees - ``skew_deg`` (> 0: the printed angle between plate x
    and y is acute, so the lower-left corner of a printed square is acute); the
    plate's x axis lies at ``bed_angle_deg`` from the machine's x
    (counter-clockwise seen from the printed face). The whole print's rotation
    is left out (the pose absorbs it).

    Machine frame: A_m = [[sx, sy sin k], [0, sy cos k]]; in plate coordinates
    A = R(phi)^T A_m R(phi)."""
    k = math.radians(skew_deg)
    Am = np.array([[scale_x, scale_y * math.sin(k)], [0.0, scale_y * math.cos(k)]])
    c, s = math.cos(math.radians(bed_angle_deg)), math.sin(math.radians(bed_angle_deg))
    R = np.array([[c, -s], [s, c]])
    return R.T @ Am @ R


def checkerboard_polygons(
    rows: int, cols: int, square_mm: float, *, angle_deg: float = 90.0
) -> tuple[list[np.ndarray], np.ndarray]:
    """Dark cells of a (rhombic) checkerboard centred on the plate origin.

    Args:
        rows (int): squares along the second direction.
        cols (int): squares along the first direction (plate x).
        square_mm (float): side of a cell.
        angle_deg (float): angle between the two edge directions. Defaults to 90.

    Returns:
        tuple: (list of (4, 2) cell polygons in plate mm, inner corners
        (rows - 1, cols - 1, 2) in plate mm).
    """
    a = math.radians(angle_deg)
    e1 = np.array([1.0, 0.0]) * square_mm
    e2 = np.array([math.cos(a), math.sin(a)]) * square_mm
    origin = -0.5 * cols * e1 - 0.5 * rows * e2
    cells = []
    for i in range(rows):
        for j in range(cols):
            if (i + j) % 2 == 0:
                p = origin + j * e1 + i * e2
                cells.append(np.array([p, p + e1, p + e1 + e2, p + e2]))
    ii, jj = np.meshgrid(np.arange(1, rows), np.arange(1, cols), indexing="ij")
    corners = origin + jj[..., None] * e1 + ii[..., None] * e2
    return cells, corners


def render_checkerboard(
    camera: Camera,
    *,
    rows: int = 8,
    cols: int = 10,
    square_mm: float = 20.0,
    angle_deg: float = 90.0,
    beta_deg: float = 45.0,
    distance_mm: float = 400.0,
    board_yaw_deg: float = 0.0,
    roll_deg: float = 0.0,
    print_affine: np.ndarray | None = None,
    **kwargs,
) -> SyntheticImage:
    """Render a checkerboard tilted about the camera x axis by ``beta_deg``.

    The board's first edge direction is turned by ``board_yaw_deg`` in its plane
    (0 puts it along the tilt axis; a yaw keeps both families' vanishing points
    finite). ``print_affine`` (2, 2): a mis-made print, every board point p
    printed at A p (in the board's own frame, before the yaw; see
    :func:`printer_affine`).

    Returns:
        SyntheticImage: with the corner-line families as ``segments``.
    """
    from ..pattern import pose_matrix

    T = pose_matrix(math.radians(beta_deg), distance_mm)
    yaw = math.radians(board_yaw_deg)
    Rz = np.eye(4)
    Rz[:2, :2] = [[math.cos(yaw), -math.sin(yaw)], [math.sin(yaw), math.cos(yaw)]]
    T = T @ Rz
    if print_affine is not None:
        T = T.copy()
        T[:3, :2] = T[:3, :2] @ np.asarray(print_affine, dtype=float)
    cells, corners = checkerboard_polygons(rows, cols, square_mm, angle_deg=angle_deg)
    margin = square_mm * 0.6
    e1 = np.array([1.0, 0.0])
    a = math.radians(angle_deg)
    e2 = np.array([math.cos(a), math.sin(a)])
    half = 0.5 * cols * square_mm * e1 + 0.5 * rows * square_mm * e2
    other = 0.5 * cols * square_mm * e1 - 0.5 * rows * square_mm * e2
    ext1 = (0.5 * cols * square_mm + margin) * e1
    ext2 = (0.5 * rows * square_mm + margin) * e2
    white = np.array([-ext1 - ext2, ext1 - ext2, ext1 + ext2, -ext1 + ext2])
    del half, other
    img = render_polygons(
        camera,
        T,
        [],
        roll_rad=math.radians(roll_deg),
        analytic=[(0.9, [white]), (0.08, cells)],
        **kwargs,
    )
    roll = roll_matrix(math.radians(roll_deg))
    segs = [
        _scene_to_image(camera, T, roll, np.stack([corners[i, 0], corners[i, -1]]))
        for i in range(corners.shape[0])
    ]
    segs2 = [
        _scene_to_image(camera, T, roll, np.stack([corners[0, j], corners[-1, j]]))
        for j in range(corners.shape[1])
    ]
    vps = []
    for d in (e1, e2):
        d3 = roll @ (T[:3, :2] @ d)
        vps.append(camera.project(d3))
    return SyntheticImage(
        img, camera, [np.array(segs), np.array(segs2)], np.array(vps), angle_deg
    )


def paint_polygons_analytic(
    image: np.ndarray,
    polygons_px: list[np.ndarray],
    value: float,
    *,
    sigma_px: float = 0.6,
) -> None:
    """Paint convex polygons onto a float image with an analytic Gaussian-blurred
    edge model, in place.

    Coverage of a pixel is the product over the polygon's edges of
    Phi(signed distance / sigma), the exact Gaussian-blurred image of a half-plane
    for each edge: symmetric about every edge, so the centre lines of strokes come
    out unbiased (no raster quantisation).

    Args:
        image (ndarray (H, W) float32): image in [0, 1], modified in place.
        polygons_px (list of ndarray (k, 2)): convex polygons in pixels.
        value (float): grey value of the polygons.
        sigma_px (float): blur of the edges (pixels). Defaults to 0.6.
    """
    import cv2
    from scipy.special import ndtr

    H, W = image.shape
    reach = 4.0 * sigma_px + 1.0
    trans = np.ones_like(image)
    for poly in polygons_px:
        p = np.asarray(poly, dtype=float)
        area2 = np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])
        if abs(area2) < 1e-12:
            continue
        e = np.roll(p, -1, axis=0) - p
        nrm = np.stack([-e[:, 1], e[:, 0]], axis=1)
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-300
        if area2 > 0:  # counter-clockwise in y-down pixels: inward normals flip
            nrm = -nrm
        # make inward: the centroid must have positive distance
        cen = p.mean(axis=0)
        sgn = np.sign(np.sum((cen - p) * nrm, axis=1))
        nrm *= sgn[:, None]
        x0 = max(int(np.floor(p[:, 0].min() - reach)), 0)
        x1 = min(int(np.ceil(p[:, 0].max() + reach)), W - 1)
        y0 = max(int(np.floor(p[:, 1].min() - reach)), 0)
        y1 = min(int(np.ceil(p[:, 1].max() + reach)), H - 1)
        if x1 < x0 or y1 < y0:
            continue
        # pixels within reach of the polygon: fill the polygon grown by `reach`
        grown = []
        for k in range(len(p)):
            grown.append(p[k] - reach * (nrm[k] + nrm[k - 1]))
        grown = np.array(grown)
        canvas = np.zeros((y1 - y0 + 1, x1 - x0 + 1), np.uint8)
        g = np.round((grown - [x0, y0]) * 16).astype(np.int32)
        cv2.fillPoly(canvas, [g], 1, cv2.LINE_8, 4)
        yy, xx = np.nonzero(canvas)
        if len(xx) == 0:
            continue
        px = np.stack([xx + x0, yy + y0], axis=1).astype(float)
        cov = np.ones(len(px))
        for k in range(len(p)):
            sd = (px - p[k]) @ nrm[k]
            cov *= ndtr(sd / sigma_px)
        trans[yy + y0, xx + x0] *= (1.0 - cov).astype(np.float32)
    image *= trans
    image += (1.0 - trans) * value


def blur_radius_plane(design, optics) -> tuple[float, float, float]:
    """The signed defocus blur radius R (px) over the image of the plate's plane,
    (r0, gx, gy) of R = r0 + gx x + gy y: the thin-lens circle of confusion
    A f (d − s) / (d (s − f)) / 2 in pixels, negative before the focus, with
    1 / d affine in the pixel coordinates (a plane)."""
    cam = design.camera
    T = np.asarray(design.T_cam_plate, dtype=float)
    normal, origin = T[:3, 2], T[:3, 3]
    k = float(normal @ origin)
    f_px = cam.focal_length_px
    # 1 / d = (n0 (x - cx) / f + n1 (y - cy) / f + n2) / k
    a = normal[0] / (f_px * k)
    b = normal[1] / (f_px * k)
    c = (normal[2] - normal[0] * cam.cx / f_px - normal[1] * cam.cy / f_px) / k
    r = optics
    f_mm, s = r.focal_length_mm, r.focus_distance_mm
    # R = A f / (2 (s - f) pitch) (1 - s / d)
    scale = (f_mm / r.f_number) * f_mm / (2.0 * (s - f_mm) * r.pixel_pitch_um * 1e-3)
    return (scale * (1.0 - s * c), -scale * s * a, -scale * s * b)


def render_design_defocus(
    design,
    optics,
    *,
    plate: float = 0.9,
    stroke: float = 0.0,
    background: float = 0.05,
    supersample: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """A design seen through a lens with depth of field, as a ray-traced render
    with the plate's emission shows it, before noise: the exact projection in
    linear light seen from every point of the aperture
    (:func:`calib.degrade.defocus_aperture`, the thin-lens blur of
    :func:`blur_radius_plane` at the report's focus and f-number). Add a path
    tracer's noise with :func:`path_traced`.

    Args:
        design (Design): the pattern and pose.
        optics (OpticsReport): the lens set-up (:func:`calib.optics.optics_report`).
        plate, stroke, background (float): linear grey levels. Default to the
            Blender rig's (emission 0.9, black strokes, world 0.05).
        supersample (int): anti-aliasing of the sharp image. Defaults to 4.

    Returns:
        tuple: the mean over the aperture of the light and of its square (linear,
        (H, W) float32 each).
    """
    from .degrade import defocus_aperture

    sharp = render_design(
        design,
        plate=plate,
        stroke=stroke,
        background=background,
        supersample=supersample,
        bit_depth=16,
    )
    linear = sharp.image.astype(np.float32) / 65535.0
    return defocus_aperture(
        linear, blur_radius_plane(design, optics), second_moment=True
    )


def path_traced(
    mean: np.ndarray,
    second: np.ndarray,
    *,
    samples: int,
    rng: np.random.Generator,
    noise: float = 0.0,
) -> np.ndarray:
    """One noisy render from :func:`render_design_defocus`'s moments: each pixel
    the mean of ``samples`` rays through random aperture points (Gaussian, with
    the variance (E[L²] − E[L]²) / samples of the light the pixel sees), plus
    ``noise`` (σ, linear light), sRGB-encoded to 8 bit.

    Returns:
        ndarray (H, W) uint8.
    """

    var = np.clip(second - mean * mean, 0.0, None) / float(samples) + noise * noise
    img = mean + np.sqrt(var) * rng.standard_normal(mean.shape, np.float32)
    return linear_to_srgb8(img)
