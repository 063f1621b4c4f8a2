"""The plate's 3MF: holes BRepMesh leaves are closed, the mesh is closed and has
the solid's volume, and a mesh that cannot be closed is refused."""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import numpy as np
import pytest

from focalgrid.cad import mesh3mf
from focalgrid.calib.core.errors import InputError
from focalgrid.cli import main

pytest.importorskip("build123d")

#: The unit cube, its 12 triangles counter-clockwise seen from outside.
CUBE_V = np.array(
    [[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)]
)
CUBE_T = np.array(
    [
        [0, 1, 3], [0, 3, 2],  # x = 0
        [4, 6, 7], [4, 7, 5],  # x = 1
        [0, 4, 5], [0, 5, 1],  # y = 0
        [2, 3, 7], [2, 7, 6],  # y = 1
        [0, 2, 6], [0, 6, 4],  # z = 0
        [1, 5, 7], [1, 7, 3],  # z = 1
    ]
)  # fmt: skip


def _volume(v, f) -> float:
    return float(
        np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
    )


def _assert_closed(f) -> None:
    directed = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    assert len(np.unique(directed, axis=0)) == len(directed), "edge used twice one way"
    assert mesh3mf.edge_use(f) == {2: len(directed) // 2}, "open or non-manifold edges"


def test_the_cube_is_closed_and_has_unit_volume():
    _assert_closed(CUBE_T)
    assert _volume(CUBE_V, CUBE_T) == pytest.approx(1.0)
    assert mesh3mf.boundary_loops(CUBE_T) == []


@pytest.mark.parametrize("face", range(6))
def test_a_missing_face_is_closed_with_the_right_orientation(face):
    t = np.delete(CUBE_T, [2 * face, 2 * face + 1], axis=0)
    assert mesh3mf.edge_use(t) == {2: 13, 1: 4}  # 18 edges, 1 diagonal gone
    loops = mesh3mf.boundary_loops(t)
    assert [len(loop) for loop in loops] == [4]
    fill = np.array(mesh3mf.fill_loop(CUBE_V, loops[0]))
    closed = np.vstack([t, fill])
    _assert_closed(closed)
    assert _volume(CUBE_V, closed) == pytest.approx(1.0)


def test_a_hole_across_two_faces_is_refused():
    """Two adjacent faces missing: the hole is not flat, so it is no missing
    planar triangle; closing it would change the solid."""
    t = np.delete(CUBE_T, [6, 7, 10, 11], axis=0)  # y = 1 and z = 1
    (loop,) = mesh3mf.boundary_loops(t)
    with pytest.raises(InputError, match="not flat") as exc:
        mesh3mf.fill_loop(CUBE_V, loop)
    assert "\n" not in str(exc.value) and "--formats step,stl" in str(exc.value)


def test_an_edge_used_twice_one_way_is_refused():
    t = np.vstack([CUBE_T, CUBE_T[:1]])
    with pytest.raises(InputError, match="same direction"):
        mesh3mf.boundary_loops(t)


def _meshes(path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{object name: (vertices, triangles)} of a 3MF written by write_3mf."""
    ns = {"m": "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"}
    with zipfile.ZipFile(path) as z:
        root = ET.fromstring(z.read("3D/3dmodel.model"))
    out = {}
    for obj in root.iter(f"{{{ns['m']}}}object"):
        mesh = obj.find("m:mesh", ns)
        if mesh is None:
            continue
        v = [[float(p.get(k)) for k in "xyz"] for p in mesh.find("m:vertices", ns)]
        f = [
            [int(t.get(k)) for k in ("v1", "v2", "v3")]
            for t in mesh.find("m:triangles", ns)
        ]
        out[obj.get("name")] = (np.array(v), np.array(f))
    return out


@pytest.mark.slow
@pytest.mark.parametrize(
    "flags",
    [
        ["--alpha", "90", "--beta", "45"],
        ["--lens", "18", "--resolution", "3840x2160"],
    ],
    ids=["alpha90_beta45", "18mm_4k"],
)
def test_designs_whose_mesh_had_holes_export_a_closed_3mf(tmp_path, flags, capsys):
    """The two designs of the before/after capture that crashed ("3mf mesh is
    invalid", exit 1): now exit 0 and a closed mesh with the solid's volume
    (~60 s and ~200 s on the shared machine)."""
    from focalgrid.cad import solids
    from focalgrid.calib.pattern.design import Design

    d = tmp_path / "d.json"
    assert main(["design", *flags, "--out", str(d)]) == 0
    out = tmp_path / "out"
    assert main(["fabricate", "--design", str(d), "--out", str(out),
                 "--formats", "3mf", "--quiet"]) == 0  # fmt: skip
    capsys.readouterr()
    assert sorted(p.name for p in out.iterdir()) == ["fabrication.json", "plate.3mf"]
    meshes = _meshes(out / "plate.3mf")
    assert sorted(meshes) == ["plate", "strokes"]
    plate, strokes = solids.plate_parts(Design.load(d))
    # the bug was in the plate body; the check would see it (4 open edges)
    raw = mesh3mf.boundary_loops(_raw_triangles(plate))
    assert raw, "the mesher no longer leaves a hole: this test checks nothing new"
    for name, ref in (("plate", plate), ("strokes", strokes)):
        v, f = meshes[name]
        _assert_closed(f)
        assert _volume(v, f) == pytest.approx(ref.volume, rel=1e-3), name


def _raw_triangles(shape) -> np.ndarray:
    """The triangles build123d's Mesher makes of a shape, before any filling."""
    import copy

    from build123d import Mesher

    from focalgrid.cad.fabrication import STL_ANGULAR_TOLERANCE, STL_TOLERANCE_MM

    nodes, tris = Mesher._mesh_shape(
        copy.deepcopy(shape), STL_TOLERANCE_MM, STL_ANGULAR_TOLERANCE
    )
    _, tris3 = Mesher._create_3mf_mesh(nodes, tris)
    return np.array([tuple(t.Indices[0:3]) for t in tris3])
