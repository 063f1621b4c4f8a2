"""Small exact 2-D polygon helpers (pure numpy, mm).

Polygons are (N, 2) arrays of vertices without repeating the first one. Outer
outlines run counter-clockwise, holes clockwise, so "to the right of travel" is
always away from the material.
"""

from __future__ import annotations

import numpy as np


def signed_area(poly: np.ndarray) -> float:
    """Signed area (mm²); positive for counter-clockwise polygons."""
    p = np.asarray(poly, dtype=float)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


def ccw(poly: np.ndarray) -> np.ndarray:
    """The polygon, counter-clockwise."""
    p = np.asarray(poly, dtype=float)
    return p if signed_area(p) > 0 else p[::-1].copy()


def cw(poly: np.ndarray) -> np.ndarray:
    """The polygon, clockwise."""
    return ccw(poly)[::-1].copy()


def simplify(poly: np.ndarray, *, tol: float = 1e-9) -> np.ndarray:
    """Drop repeated and collinear vertices.

    Args:
        poly (ndarray (N, 2)): the polygon.
        tol (float): distance (mm) below which points coincide or are collinear.
            Defaults to 1e-9.

    Returns:
        ndarray (M, 2): the simplified polygon.
    """
    p = [np.asarray(v, dtype=float) for v in poly]
    changed = True
    while changed and len(p) > 3:
        changed = False
        out = []
        n = len(p)
        for i in range(n):
            a, b, c = p[i - 1], p[i], p[(i + 1) % n]
            if np.linalg.norm(b - a) <= tol:
                changed = True
                continue
            ab, bc = b - a, c - b
            cross = ab[0] * bc[1] - ab[1] * bc[0]
            if abs(cross) <= tol * max(np.linalg.norm(ab), np.linalg.norm(bc)) and (
                np.dot(ab, bc) > 0
            ):
                changed = True
                continue
            out.append(b)
        if changed:
            p = out
    return np.array(p)


def _intersect(
    p: np.ndarray, d: np.ndarray, q: np.ndarray, e: np.ndarray
) -> np.ndarray:
    """Intersection of the lines p + λ d and q + μ e (not parallel)."""
    m = np.array([[d[0], -e[0]], [d[1], -e[1]]])
    lam = np.linalg.solve(m, q - p)[0]
    return p + lam * d


def offset_right(poly: np.ndarray, dist: float | np.ndarray) -> np.ndarray:
    """Offset every edge to the right of travel and re-intersect (mitred corners).

    For a counter-clockwise outline this grows it, for a clockwise hole it grows
    the hole; a negative distance does the opposite. Valid while ``dist`` is small
    against the features (kerf compensation, wall offsets).

    Args:
        poly (ndarray (N, 2)): the polygon (no repeated or collinear vertices).
        dist (float | ndarray (N,)): offset (mm), one per edge i → i+1 or one for all.

    Returns:
        ndarray (N, 2): the offset polygon.
    """
    p = np.asarray(poly, dtype=float)
    n = len(p)
    dist = np.broadcast_to(np.asarray(dist, dtype=float), (n,))
    dirs = np.roll(p, -1, axis=0) - p
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    right = np.column_stack([dirs[:, 1], -dirs[:, 0]])
    starts = p + dist[:, None] * right
    out = np.empty_like(p)
    for i in range(n):
        j = i - 1  # the edge ending at vertex i
        out[i] = _intersect(starts[j], dirs[j], starts[i], dirs[i])
    return out


def point_in_polygon(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Even-odd test of points (..., 2) against a polygon (N, 2); bool (...)."""
    pts = np.asarray(points, dtype=float)
    p = np.asarray(poly, dtype=float)
    x, y = pts[..., 0][..., None], pts[..., 1][..., None]
    x0, y0 = p[:, 0], p[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        xi = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return (np.count_nonzero(crosses & (x < xi), axis=-1) % 2) == 1


def clip_convex(subject: np.ndarray, clip: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: ``subject`` clipped to the convex CCW polygon ``clip``.

    Returns:
        ndarray (M, 2): the clipped polygon (empty (0, 2) if nothing is left).
    """
    out = [np.asarray(v, dtype=float) for v in subject]
    c = np.asarray(clip, dtype=float)
    for i in range(len(c)):
        a, b = c[i], c[(i + 1) % len(c)]
        e = b - a

        def inside(q, a=a, e=e):
            return e[0] * (q[1] - a[1]) - e[1] * (q[0] - a[0]) >= -1e-12

        src, out = out, []
        for j in range(len(src)):
            cur, prev = src[j], src[j - 1]
            if inside(cur):
                if not inside(prev):
                    out.append(_intersect(prev, cur - prev, a, e))
                out.append(cur)
            elif inside(prev):
                out.append(_intersect(prev, cur - prev, a, e))
        if not out:
            return np.zeros((0, 2))
    return np.array(out)


def _seg_meet(a0, a1, b0, b1, eps: float = 1e-9) -> bool:
    """Whether the closed segments a0a1 and b0b1 share a point."""

    def orient(p, q, r):
        return (q[0] - p[0]) * (r[1] - p[1]) - (q[1] - p[1]) * (r[0] - p[0])

    def on(p, q, r):  # r on segment pq, given collinear
        return (
            min(p[0], q[0]) - eps <= r[0] <= max(p[0], q[0]) + eps
            and min(p[1], q[1]) - eps <= r[1] <= max(p[1], q[1]) + eps
        )

    o1, o2 = orient(a0, a1, b0), orient(a0, a1, b1)
    o3, o4 = orient(b0, b1, a0), orient(b0, b1, a1)
    if ((o1 > eps and o2 < -eps) or (o1 < -eps and o2 > eps)) and (
        (o3 > eps and o4 < -eps) or (o3 < -eps and o4 > eps)
    ):
        return True
    return (
        (abs(o1) <= eps and on(a0, a1, b0))
        or (abs(o2) <= eps and on(a0, a1, b1))
        or (abs(o3) <= eps and on(b0, b1, a0))
        or (abs(o4) <= eps and on(b0, b1, a1))
    )


def polygons_meet(poly_a: np.ndarray, poly_b: np.ndarray) -> bool:
    """Whether any edge of ``poly_a`` crosses or touches an edge of ``poly_b``."""
    a = np.asarray(poly_a, dtype=float)
    b = np.asarray(poly_b, dtype=float)
    for i in range(len(a)):
        for j in range(len(b)):
            if _seg_meet(a[i], a[(i + 1) % len(a)], b[j], b[(j + 1) % len(b)]):
                return True
    return False


def is_simple(poly: np.ndarray) -> bool:
    """Whether no two non-adjacent edges of the polygon meet."""
    p = np.asarray(poly, dtype=float)
    n = len(p)
    for i in range(n):
        a0, a1 = p[i], p[(i + 1) % n]
        for j in range(i + 2, n):
            if i == 0 and j == n - 1:
                continue
            if _seg_meet(a0, a1, p[j], p[(j + 1) % n]):
                return False
    return True
