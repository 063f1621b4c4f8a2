"""The plate's 3MF file: build123d's Mesher, with the holes its mesher leaves closed.

Why: the plate body's top face is the plate rectangle minus the strokes' outline,
one planar face with a few hundred vertices. Where the stroke ends of one family
lie almost on one line (the grid's border, e.g. ``--alpha 90 --beta 45`` or
``--lens 18 --resolution 3840x2160``), OpenCASCADE's BRepMesh (which
``Mesher.add_shape`` calls) leaves two triangles out of that face: four edges
are then used by one triangle only, lib3mf's ``IsValid`` is false and
``add_shape`` raises "3mf mesh is invalid". The B-rep itself is valid (STEP and
STL are written from the same solid); no deflection setting avoids it.

So this module meshes each body the way ``Mesher.add_shape`` does (its
``_mesh_shape`` and ``_create_3mf_mesh``: the same triangles, the same welded
vertices), closes every hole loop (a ring of edges used once, lying in one
plane) by ear clipping it, checks that every edge is then used by exactly two
triangles in opposite directions, and adds the mesh to the Mesher's model.
A body that still is not closed is refused with one line (no file written).
"""

from __future__ import annotations

import copy
import locale
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..calib.core import InputError

#: A hole loop is closed only if its vertices lie within this distance (mm) of
#: its mean plane: a hole that is not flat is not a missing planar triangle.
PLANAR_TOL_MM = 1e-3


def boundary_loops(tris: np.ndarray) -> list[list[int]]:
    """The closed rings of half-edges (a, b) whose twin (b, a) is missing.

    Raises:
        InputError: if the open edges do not form simple rings (a vertex with two
            open edges leaving it), or an edge is used twice in one direction.
    """
    half = [(int(t[i]), int(t[(i + 1) % 3])) for t in tris for i in range(3)]
    if len(set(half)) != len(half):
        raise InputError(_refusal("an edge is used twice in the same direction"))
    present = set(half)
    nxt: dict[int, int] = {}
    for a, b in half:
        if (b, a) not in present:
            if a in nxt:
                raise InputError(_refusal("its open edges do not form simple rings"))
            nxt[a] = b
    loops, seen = [], set()
    for start in nxt:
        if start in seen:
            continue
        loop, v = [], start
        while v not in seen:
            seen.add(v)
            loop.append(v)
            if v not in nxt:
                raise InputError(_refusal("an open edge ends nowhere"))
            v = nxt[v]
        loops.append(loop)
    return loops


def _refusal(why: str) -> str:
    return (
        f"cannot write a closed 3MF mesh of the plate ({why}); write STEP or STL "
        "(--formats step,stl) or change the design's strokes a little (e.g. --lines)"
    )


def _ear_clip(pts2: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles (indices into pts2) of a simple counter-clockwise polygon."""
    idx = list(range(len(pts2)))
    out = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    while len(idx) > 3:
        for k in range(len(idx)):
            i, j, m = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = pts2[i], pts2[j], pts2[m]
            if cross(a, b, c) <= 0:
                continue
            others = [p for p in idx if p not in (i, j, m)]
            if any(
                cross(a, b, pts2[p]) >= 0
                and cross(b, c, pts2[p]) >= 0
                and cross(c, a, pts2[p]) >= 0
                for p in others
            ):
                continue
            out.append((i, j, m))
            del idx[k]
            break
        else:
            raise InputError(_refusal("a hole in its mesh is not a simple polygon"))
    out.append(tuple(idx))
    return out


def fill_loop(verts: np.ndarray, loop: list[int]) -> list[tuple[int, int, int]]:
    """Triangles closing one planar hole ring, oriented to match its neighbours.

    The ring runs along the neighbours' half-edges (a, b); the filling must use
    (b, a), so it triangulates the reversed ring, counter-clockwise about that
    ring's own (Newell) normal.
    """
    ring = list(reversed(loop))
    p = verts[ring]
    n = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
    if np.linalg.norm(n) == 0:
        raise InputError(_refusal("a hole in its mesh has no area"))
    n /= np.linalg.norm(n)
    if np.abs((p - p.mean(axis=0)) @ n).max() > PLANAR_TOL_MM:
        raise InputError(_refusal("a hole in its mesh is not flat"))
    u = np.cross(n, [1.0, 0, 0] if abs(n[0]) < 0.9 else [0, 1.0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    pts2 = np.column_stack([p @ u, p @ v])
    return [(ring[i], ring[j], ring[k]) for i, j, k in _ear_clip(pts2)]


def closed_mesh(shape, linear: float, angular: float) -> tuple[list, list, int]:
    """(lib3mf vertices, lib3mf triangles, triangles added) of one body."""
    import ctypes

    from build123d import Mesher
    from lib3mf import Lib3MF

    nodes, tris = Mesher._mesh_shape(copy.deepcopy(shape), linear, angular)
    verts3, tris3 = Mesher._create_3mf_mesh(nodes, tris)
    verts = np.array([tuple(v.Coordinates) for v in verts3], dtype=float)
    t = np.array([tuple(x.Indices[0:3]) for x in tris3], dtype=np.int64)
    added = [tri for loop in boundary_loops(t) for tri in fill_loop(verts, loop)]
    if added:
        t = np.vstack([t, np.array(added, dtype=np.int64)])
        if boundary_loops(t):
            raise InputError(_refusal("its holes did not close"))
        c_uint3 = ctypes.c_uint * 3
        tris3 = tris3 + [Lib3MF.Triangle(c_uint3(*map(int, a))) for a in added]
    return verts3, tris3, len(added)


def write_3mf(bodies: dict, path: Path, linear: float, angular: float) -> int:
    """Write the named bodies ({part number: Part}) as one 3MF file (mm).

    Returns:
        int: triangles added to close the mesher's holes (0 for most designs).

    Raises:
        InputError: if a body's mesh cannot be closed (nothing is written).
    """
    from build123d import Mesher, Unit
    from lib3mf import Lib3MF

    m = Mesher(unit=Unit.MM)
    added = 0
    for key, shape in bodies.items():
        verts3, tris3, n = closed_mesh(shape, linear, angular)
        added += n
        mesh = m.model.AddMeshObject()
        mesh.SetGeometry(verts3, tris3)
        mesh.SetType(Lib3MF.ObjectType.Model)
        if shape.label:
            mesh.SetName(shape.label)
        mesh.SetPartNumber(key)
        m._add_color(shape, mesh)
        if not (mesh.IsValid() and mesh.IsManifoldAndOriented()):
            raise InputError(_refusal("lib3mf finds it not closed"))
        m.meshes.append(mesh)
        m.model.AddBuildItem(mesh, m.wrapper.GetIdentityTransform())
        # as Mesher.add_shape does, so that the file is the one it writes
        m.model.AddComponentsObject().AddComponent(
            mesh, m.wrapper.GetIdentityTransform()
        )
    # lib3mf sets the process's locale to "C" (ASCII) and leaves it:
    # put it back, or every later subprocess decodes UTF-8 as ASCII
    saved = locale.setlocale(locale.LC_ALL)
    try:
        m.write(str(path))
    finally:
        locale.setlocale(locale.LC_ALL, saved)
    return added


def edge_use(tris: np.ndarray) -> dict[int, int]:
    """How many undirected edges are used by 1, 2, 3 ... triangles."""
    uses: dict[tuple[int, int], int] = defaultdict(int)
    for t in np.asarray(tris):
        for i in range(3):
            a, b = int(t[i]), int(t[(i + 1) % 3])
            uses[(min(a, b), max(a, b))] += 1
    hist: dict[int, int] = defaultdict(int)
    for n in uses.values():
        hist[n] += 1
    return dict(hist)


__all__ = ["boundary_loops", "closed_mesh", "edge_use", "fill_loop", "write_3mf"]
