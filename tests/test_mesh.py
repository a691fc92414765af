"""The input surface: file round trips (polygons kept), validation messages, cuts."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree

from rigidfold import topology
from rigidfold.errors import InputError
from rigidfold.mesh import Surface, load_surface, pad_faces, surface_from_arrays
from rigidfold.pattern import edge_index

from conftest import grid_triangles

# ---------------------------------------------------------------------------- meshes
# a mixed polygon disk: two quads, a triangle, a pentagon and a hexagon (with one
# straight corner, at vertex 1), all CCW from +z; values exact in decimal
MIXED_V = np.array([
    [0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0],      # 0 1 2
    [0.0, 1.0, 0.0], [1.0, 1.0, 0.25], [2.0, 1.0, 0.0],     # 3 4 5
    [0.5, 1.75, 0.0], [1.5, 2.5, 0.125], [2.25, 1.875, 0.0],  # 6 7 8
    [0.25, -0.75, 0.0], [1.0, -1.25, -0.5], [1.75, -0.75, 0.0],  # 9 10 11
])
MIXED_F = [[0, 1, 4, 3], [1, 2, 5, 4], [3, 4, 6], [4, 5, 8, 7, 6],
           [10, 11, 2, 1, 0, 9]]


def polygons(surface: Surface) -> list[list[int]]:
    return [row[row >= 0].tolist() for row in surface.faces]


def write_obj(path: Path, V, F, *, slashes: str = "", negative: bool = False) -> Path:
    """OBJ by hand: ``slashes`` in {"", "vt", "vn", "vt/vn"}; negative = relative indices."""
    lines = ["# test", "o piece"] + [f"v {float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in V]
    if "vt" in slashes:
        lines += [f"vt {float(x)!r} {float(y)!r}" for x, y, _ in V]
    if "vn" in slashes:
        lines += ["vn 0 0 1"]
    n = len(V)
    for face in F:
        toks = []
        for v in face:
            i = v - n if negative else v + 1
            if slashes == "vt":
                toks.append(f"{i}/{i}")
            elif slashes == "vn":
                toks.append(f"{i}//1")
            elif slashes == "vt/vn":
                toks.append(f"{i}/{i}/1")
            else:
                toks.append(str(i))
        lines.append("f " + " ".join(toks))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_off(path: Path, V, F) -> Path:
    lines = ["OFF", "# a comment", f"{len(V)} {len(F)} 0"]
    lines += [f"{float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in V]
    lines += [f"{len(f)} " + " ".join(map(str, f)) for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def write_ply(path: Path, V, F) -> Path:
    lines = ["ply", "format ascii 1.0", "comment by hand", f"element vertex {len(V)}",
             "property double x", "property double y", "property double z",
             f"element face {len(F)}", "property list uchar int vertex_indices",
             "property uchar red", "end_header"]
    lines += [f"{float(x)!r} {float(y)!r} {float(z)!r}" for x, y, z in V]
    lines += [f"{len(f)} " + " ".join(map(str, f)) + " 200" for f in F]
    path.write_text("\n".join(lines) + "\n")
    return path


def cube():
    """Unit cube, 8 vertices, 6 quads CCW seen from outside (closed, genus 0)."""
    V = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    # index = x + 2 y + 4 z
    F = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    return V, F


def uv_sphere(rings: int = 6, sectors: int = 8):
    """Closed sphere: triangle fans at the poles, quads between; outward CCW.

    Vertex 0 is the south pole, 1 the north pole, then ring r (bottom to top), sector k at
    ``2 + r * sectors + k``.
    """
    theta = np.pi * np.arange(1, rings) / rings  # polar angle of the inner rings
    phi = 2 * np.pi * np.arange(sectors) / sectors
    ring = np.stack([np.sin(theta)[:, None] * np.cos(phi), np.sin(theta)[:, None] *
                     np.sin(phi), -np.cos(theta)[:, None] * np.ones_like(phi)], -1)
    V = np.vstack([[0, 0, -1], [0, 0, 1], ring.reshape(-1, 3)])
    at = lambda r, k: 2 + r * sectors + k % sectors  # noqa: E731
    F = [[0, at(0, k + 1), at(0, k)] for k in range(sectors)]
    F += [[at(r, k), at(r, k + 1), at(r + 1, k + 1), at(r + 1, k)]
          for r in range(rings - 2) for k in range(sectors)]
    F += [[1, at(rings - 2, k), at(rings - 2, k + 1)] for k in range(sectors)]
    return V, F, at


def cylinder(sectors: int = 8, rows: int = 3):
    """Open tube (an annulus) of quads, outward CCW; vertex of row h, sector k at
    ``h * sectors + k``."""
    phi = 2 * np.pi * np.arange(sectors) / sectors
    V = np.array([[np.cos(p), np.sin(p), float(h)] for h in range(rows + 1) for p in phi])
    at = lambda h, k: h * sectors + k % sectors  # noqa: E731
    F = [[at(h, k), at(h, k + 1), at(h + 1, k + 1), at(h + 1, k)]
         for h in range(rows) for k in range(sectors)]
    return V, F, at


def torus(n: int = 6, m: int = 4):
    u = 2 * np.pi * np.arange(n) / n
    v = 2 * np.pi * np.arange(m) / m
    V = np.array([[(2 + np.cos(b)) * np.cos(a), (2 + np.cos(b)) * np.sin(a), np.sin(b)]
                  for a in u for b in v])
    at = lambda i, j: (i % n) * m + j % m  # noqa: E731
    F = [[at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]
         for i in range(n) for j in range(m)]
    return V, F


def expected_copies(surface_faces, n_vertices: int, pairs) -> int:
    """Vertices a cut adds, from the cut's own structure: an interior vertex met by k
    cut edges splits into max(k - 1, 0) more copies (k = 1 only slits its fan open), a
    boundary vertex into k more (its fan is already open)."""
    he = topology.half_edges(pad_faces(surface_faces), n_vertices)
    boundary = np.zeros(n_vertices, bool)
    boundary[he.origin[he.twin < 0]] = True
    k = np.bincount(np.asarray(pairs).ravel(), minlength=n_vertices)
    return int(np.where(boundary, k, np.maximum(k - 1, 0)).sum())


def assert_disk(s: Surface) -> None:
    assert s.euler_characteristic == 1
    assert len(s.boundary_loops) == 1


# ---------------------------------------------------------------------------- the type
def test_surface_is_frozen_and_derives_its_topology():
    s = surface_from_arrays(MIXED_V, MIXED_F, meta={"note": "x"})
    assert polygons(s) == MIXED_F
    assert s.faces.dtype == np.int64 and s.vertices.dtype == np.float64
    assert s.faces.shape == (5, 6) and (s.faces[2, 3:] == -1).all()
    with pytest.raises(ValueError):
        s.vertices[0, 0] = 1.0
    with pytest.raises(ValueError):
        s.faces[0, 0] = 1
    with pytest.raises(TypeError):
        s.meta["unit"] = "m"  # type: ignore[index]
    assert s.meta["unit"] == "mm" and s.meta["note"] == "x" and s.meta["dropped_vertices"] == 0
    assert s.face_degrees.tolist() == [len(f) for f in MIXED_F]
    # Euler: V - E + F with E = (sum of degrees + boundary edges) / 2
    E = (sum(map(len, MIXED_F)) + len(s.boundary_loops[0])) // 2
    assert s.n_edges == E and s.euler_characteristic == 12 - E + 5 == 1
    assert s.vertex_degrees.sum() == 2 * s.n_edges
    assert s.vertex_degrees[4] == 4 and s.vertex_degrees[1] == 3  # 1: 0, 2, 4; 4: 1, 3, 5, 6
    assert np.flatnonzero(~s.vertices_boundary).tolist() == [1, 4]
    loop = s.boundary_loops[0]
    assert np.roll(loop, -int(np.argmin(loop))).tolist() == [0, 9, 10, 11, 2, 5, 8, 7, 6, 3]
    assert s.mean_edge_length == pytest.approx(s.edge_lengths.mean())


def test_fan_triangles_keep_orientation_and_map_back():
    s = surface_from_arrays(MIXED_V, MIXED_F)
    tri, tri_face = s.triangles()
    assert tri.shape == (sum(len(f) - 2 for f in MIXED_F), 3)
    assert np.array_equal(tri_face, np.repeat(np.arange(5), [len(f) - 2 for f in MIXED_F]))
    # every triangle's corners belong to its polygon, triangle 0 of a face starts the fan
    for t, f in zip(tri, tri_face):
        assert set(t) <= set(MIXED_F[f]) and t[0] == MIXED_F[f][0]
    # orientation agrees with the polygon's Newell normal
    p = s.vertices[tri]
    cr = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert (np.einsum("ij,ij->i", cr, s.face_normals[tri_face]) > 0).all()
    assert not tri.flags.writeable
    # on the flattened copy (planar polygons) the fan's areas add up to each polygon's
    flat = surface_from_arrays(MIXED_V * [1, 1, 0], MIXED_F)
    ftri, fface = flat.triangles()
    q = flat.vertices[ftri]
    signed = 0.5 * np.cross(q[:, 1] - q[:, 0], q[:, 2] - q[:, 0])[:, 2]
    x, y = MIXED_V[:, 0], MIXED_V[:, 1]
    shoelace = [0.5 * sum(x[f[i]] * y[f[(i + 1) % len(f)]] - x[f[(i + 1) % len(f)]] * y[f[i]]
                          for i in range(len(f))) for f in MIXED_F]
    assert np.allclose(np.bincount(fface, weights=signed), shoelace, rtol=0, atol=1e-15)
    assert (signed > 0).all()


def test_padded_array_and_ragged_lists_give_the_same_surface():
    a = surface_from_arrays(MIXED_V, MIXED_F)
    b = surface_from_arrays(MIXED_V, pad_faces(MIXED_F))
    c = surface_from_arrays(MIXED_V.tolist(), [tuple(f) for f in MIXED_F])
    for s in (b, c):
        assert np.array_equal(s.faces, a.faces) and np.array_equal(s.vertices, a.vertices)


def test_unused_vertices_are_compacted_and_counted():
    V = np.vstack([[9.0, 9.0, 9.0], MIXED_V[:6], [7.0, 7.0, 7.0], MIXED_V[6:]])
    remap = np.concatenate([np.arange(1, 7), np.arange(8, 14)])  # old index of new vertex
    F = [[int(remap[v]) for v in f] for f in MIXED_F]
    s = surface_from_arrays(V, F)
    assert s.meta["dropped_vertices"] == 2
    assert np.array_equal(s.vertices, MIXED_V) and polygons(s) == MIXED_F


# ---------------------------------------------------------------------------- files
@pytest.mark.parametrize("writer, kw", [
    (write_obj, {}),
    (write_obj, {"slashes": "vt"}),
    (write_obj, {"slashes": "vn", "negative": True}),
    (write_obj, {"slashes": "vt/vn", "negative": True}),
    (write_off, {}),
    (write_ply, {}),
])
def test_polygons_survive_a_file_round_trip(tmp_path, writer, kw):
    ext = {"write_obj": "obj", "write_off": "off", "write_ply": "ply"}[writer.__name__]
    path = writer(tmp_path / f"mixed.{ext}", MIXED_V, MIXED_F, **kw)
    s = load_surface(path)
    assert polygons(s) == MIXED_F
    assert np.array_equal(s.vertices, MIXED_V)
    assert s.meta["polygons"] == "file records" and s.meta["source"] == str(path)
    assert s.meta["format"] == ext and s.meta["unit"] == "mm"


@pytest.mark.parametrize("writer, ext", [(write_obj, "obj"), (write_off, "off"),
                                         (write_ply, "ply")])
def test_records_are_cross_checked_against_trimesh(tmp_path, writer, ext):
    """Where trimesh reads the file (quads only: its OFF reader fails on larger
    polygons), our records are used over trimesh's vertices after the cross-check."""
    quads = [f for f in MIXED_F if len(f) == 4]
    path = writer(tmp_path / f"quads.{ext}", MIXED_V, quads)
    s = load_surface(path)
    assert s.meta["reader"] == "trimesh" and s.meta["polygons"] == "file records"
    used = np.unique(np.concatenate(quads))
    assert polygons(s) == [np.searchsorted(used, f).tolist() for f in quads]
    assert np.array_equal(s.vertices, MIXED_V[used]) and s.meta["dropped_vertices"] == 6


def test_obj_groups_and_materials_are_one_surface(tmp_path):
    path = tmp_path / "groups.obj"
    V = "".join(f"v {float(x)!r} {float(y)!r} {float(z)!r}\n" for x, y, z in MIXED_V)
    F = ["f " + " ".join(str(v + 1) for v in f) + "\n" for f in MIXED_F]
    path.write_text("mtllib missing.mtl\n" + V + "g one\nusemtl a\n" + "".join(F[:2])
                    + "g two\nusemtl b\n" + "".join(F[2:]))
    s = load_surface(path, unit="inch")
    assert polygons(s) == MIXED_F and s.meta["unit"] == "inch"


def test_inconsistent_records_fall_back_to_trimesh(tmp_path, monkeypatch):
    import rigidfold.mesh as mesh

    path = write_obj(tmp_path / "m.obj", MIXED_V, MIXED_F)
    monkeypatch.setattr(mesh, "_obj_records",
                        lambda text, src: mesh._Records(MIXED_V.copy(), [[0, 1, 2]]))
    s = load_surface(path)
    assert s.meta["polygons"] == "triangulated by trimesh"
    assert s.faces.shape[1] == 3 and s.n_faces == sum(len(f) - 2 for f in MIXED_F)


def same_triangles(V, F, X, G, atol=1e-6) -> bool:
    """Whether (X, G) is (V, F) with vertices renumbered (positions to ``atol``, float32
    files) and triangles reordered, each keeping its orientation."""
    V, X = np.asarray(V, float), np.asarray(X, float)
    if len(V) != len(X):
        return False
    d = np.linalg.norm(V[:, None, :] - X[None, :, :], axis=2)
    m = d.argmin(axis=1)  # loaded index of each original vertex
    if not (d[np.arange(len(V)), m] < atol).all() or np.unique(m).size != len(V):
        return False

    def canon(T):  # rotate each triangle to start at its smallest index, sort rows
        T = np.asarray(T)
        r = np.argmin(T, axis=1)
        T = np.stack([T[np.arange(len(T)), (r + k) % 3] for k in range(3)], axis=1)
        return T[np.lexsort(T.T[::-1])]

    return np.array_equal(canon(m[np.asarray(F)]), canon(G))


@pytest.mark.parametrize("ext", ["stl", "glb", "ply"])
def test_triangle_formats_round_trip_through_trimesh(tmp_path, ext):
    V, F = grid_triangles(4, 3, np.random.default_rng(1), z=0.3)
    path = tmp_path / f"grid.{ext}"
    trimesh.Trimesh(V, F, process=False).export(path)  # binary STL / GLB / binary PLY
    s = load_surface(path)
    assert s.n_vertices == len(V) and s.n_faces == len(F)  # shared vertices restored
    assert same_triangles(V, F, s.vertices, s.faces)  # also keeps every orientation
    assert_disk(s)


def test_ascii_stl_round_trip(tmp_path):
    V, F = grid_triangles(3, 2)
    path = tmp_path / "grid.stl"
    path.write_bytes(trimesh.Trimesh(V, F, process=False).export(file_type="stl_ascii")
                     .encode())
    s = load_surface(path)
    assert same_triangles(V, F, s.vertices, s.faces)


def test_scene_with_several_meshes_is_refused(tmp_path):
    V, F = grid_triangles(2, 2)
    a = trimesh.Trimesh(V, F, process=False)
    b = trimesh.Trimesh(V + [5, 0, 0], F, process=False)
    path = tmp_path / "two.glb"
    trimesh.Scene([a, b]).export(path)
    with pytest.raises(InputError, match=r"has 2 meshes .*export one") as e:
        load_surface(path)
    assert str(path) in str(e.value)


def test_glb_node_transform_is_applied(tmp_path):
    V, F = grid_triangles(2, 2)
    T = trimesh.transformations.translation_matrix([10.0, 0.0, 0.0])
    scene = trimesh.Scene()
    scene.add_geometry(trimesh.Trimesh(V, F, process=False), transform=T)
    path = tmp_path / "moved.glb"
    scene.export(path)
    s = load_surface(path)
    assert np.allclose(np.sort(s.vertices[:, 0]), np.sort(V[:, 0] + 10.0))


# ---------------------------------------------------------------------------- bad input
def _text(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _tri_obj(path, V, F):
    return write_obj(path, np.asarray(V, float), F)


TRI = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0.5, -1, 0], [2, 2, 0], [3, 2, 0]]
ANNULUS_V, ANNULUS_F, _ = cylinder()

BAD_FILES = {
    "non-manifold": (lambda p: _tri_obj(p, TRI[:5] + [[0.5, 0.5, 1.0]],
                                        [[0, 1, 2], [1, 0, 4], [0, 1, 5]]),
                     r"edge \(\d, \d\) is shared by 3 faces .*not manifold"),
    "bow-tie": (lambda p: _tri_obj(p, TRI[:3] + [[-1, 0, 0], [0, -1, 0]],
                                   [[0, 1, 2], [0, 3, 4]]),
                r"around vertex 0 form 2 separate fans"),
    "tetrahedron": (lambda p: _tri_obj(p, [[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]],
                                       [[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2]]),
                    r"not a disk: closed surface \(genus 0, no boundary\).*--cut cut\.json"),
    "cube": (lambda p: write_obj(p, *cube()),
             r"not a disk: closed surface \(genus 0, no boundary\)"),
    "torus": (lambda p: write_obj(p, *torus()),
              r"not a disk: closed surface \(genus 1, no boundary\)"),
    "annulus": (lambda p: write_obj(p, ANNULUS_V, ANNULUS_F),
                r"not a disk: 2 boundary loops, genus 0 \(an annulus\).*cut it to a disk"),
    "zero-area": (lambda p: _tri_obj(p, [[0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 1, 0]],
                                     [[0, 1, 3], [1, 2, 3], [0, 2, 1]]),
                  r"face 2 \[0, 2, 1\] is degenerate: its area 0"),
    "repeated-vertex": (lambda p: _tri_obj(p, TRI[:4], [[0, 1, 3, 1]]),
                        r"face 0 \[0, 1, 3, 1\] repeats vertex 1: a degenerate face"),
    "duplicate": (lambda p: _tri_obj(p, TRI[:4], [[0, 1, 3], [0, 3, 2], [3, 1, 0]]),
                  r"faces 0 and 2 have the same vertices \[0, 1, 3\]: a duplicate face"),
    "inconsistent-orientation": (lambda p: _tri_obj(p, TRI[:3] + [[1, -1, 0]],
                                                    [[0, 1, 2], [0, 1, 3]]),
                                 r"faces 0 and 1 both run along edge \(0, 1\) in the same "
                                 r"direction"),
    "disconnected": (lambda p: _tri_obj(p, TRI, [[0, 1, 2], [3, 5, 6]]),
                     r"disconnected: 2 separate pieces \(1, 1 faces\)"),
    "nan": (lambda p: _text(p, "v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
            r"vertex 0 has a non-finite coordinate \[nan, 0\.0, 0\.0\]"),
    "empty-obj": (lambda p: _text(p, ""), r"the file is empty"),
    "text-obj": (lambda p: _text(p, "this is a text file,\nnot a mesh\n"),
                 r"has no faces: not a mesh"),
    "point-cloud": (lambda p: _text(p, "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
                    r"point cloud \(3 points\) and no faces: not a mesh"),
    "obj-index-0": (lambda p: _text(p, "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
                    r"line 4: face refers to vertex 0 .*start at 1"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
def test_bad_files_name_the_file_and_the_problem(tmp_path, case):
    make, pattern = BAD_FILES[case]
    path = make(tmp_path / f"{case}.obj")
    with pytest.raises(InputError, match=pattern) as e:
        load_surface(path)
    assert e.value.source == str(path)
    assert str(e.value).startswith(f"{path}: ")


@pytest.mark.parametrize("name, content, pattern", [
    ("empty.stl", b"", r"the file is empty"),
    ("random.stl", np.random.default_rng(7).bytes(999), r"not a readable STL mesh"),
    ("random.glb", np.random.default_rng(8).bytes(999), r"not a readable GLB mesh"),
    ("shape.xyz", b"1 2 3\n", r"unsupported file type '\.xyz'"),
])
def test_files_that_are_not_meshes(tmp_path, name, content, pattern):
    path = tmp_path / name
    path.write_bytes(content)
    with pytest.raises(InputError, match=pattern) as e:
        load_surface(path)
    assert str(path) in str(e.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        load_surface(tmp_path / "nothing.obj")


@pytest.mark.parametrize("V, F, pattern", [
    (TRI[:3], [[0, 1, 5]], r"face 0 refers to vertex 5 but there are 3 vertices"),
    (TRI[:3], [[0, 1]], r"face 0 has 2 vertices"),
    (TRI[:3], [], r"has no faces"),
    ([[0, 0, 0], [1, 0, 0], [0, 1, np.inf]], [[0, 1, 2]], r"vertex 2 has a non-finite"),
    ([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], r"\(N, 3\)"),
    (TRI[:3], [[0.5, 1, 2]], r"integer vertex indices"),
    # an interior vertex of degree 2: two quads folded onto each other along two edges
    ([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [1, -1, 0]],
     [[0, 1, 2, 3], [2, 1, 0, 4]], r"(interior vertex 1 has only 2 edges|not manifold)"),
])
def test_bad_arrays(V, F, pattern):
    with pytest.raises(InputError, match=pattern) as e:
        surface_from_arrays(V, F, source="arrays")
    assert str(e.value).startswith("arrays: ")


def test_near_zero_area_is_relative_to_the_edge_length():
    # a sliver of height 1e-6 x its width is fine; 1e-12 is degenerate, at any scale
    for scale in (1e-3, 1.0, 1e4):
        ok = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-6, 0]]) * scale
        surface_from_arrays(ok, [[0, 1, 2]])
        bad = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-12, 0]]) * scale
        with pytest.raises(InputError, match="degenerate"):
            surface_from_arrays(bad, [[0, 1, 2]])


# ---------------------------------------------------------------------------- cuts
def check_cut(V, F, pairs, s: Surface) -> None:
    """The strongest statements about a cut surface: a disk, same faces corner by
    corner at the same positions, original indices kept for the first copy, the
    predicted number of new vertices, each a copy of a cut vertex, boundary length."""
    N = len(V)
    assert_disk(s)
    assert s.n_faces == len(F) and s.face_degrees.tolist() == [len(f) for f in F]
    P = pad_faces(F)
    valid = P >= 0
    assert np.array_equal(s.vertices[s.faces[valid]], np.asarray(V, float)[P[valid]])
    added = expected_copies(F, N, pairs)
    assert s.n_vertices == N + added and s.meta["cut_copies"] == added
    assert s.meta["cut_edges"] == len({tuple(sorted(p)) for p in pairs})
    assert np.array_equal(s.vertices[:N], V)
    moved = s.faces[valid] != P[valid]
    assert (s.faces[valid][moved] >= N).all()  # a corner changes only to a new copy
    cut_vertices = set(np.asarray(pairs).ravel().tolist())
    assert set(P[valid][moved].tolist()) <= cut_vertices
    # each interior cut edge appears twice on the boundary (a boundary one is unchanged)
    he = topology.half_edges(P, N)
    e = edge_index(he.edges_vertices, np.asarray(pairs).reshape(-1, 2), N)
    interior_cut = int((he.edges_halfedges[np.unique(e), 1] >= 0).sum())
    assert len(s.boundary_loops[0]) == int((he.twin < 0).sum()) + 2 * interior_cut


def test_a_slit_that_closes_again_is_refused():
    """A single interior cut edge leaves both ends one vertex each: an indexed mesh
    cannot hold that slit, so it is an error, not a silent no-op."""
    V, F = cube()
    with pytest.raises(InputError, match=r"cut pair 0 \[0, 1\] opens nothing"):
        surface_from_arrays(V, F, cut=[[0, 1]], source="cube")
    # from the boundary of a disk, one edge inwards is a proper slit
    s0 = surface_from_arrays(MIXED_V, MIXED_F)
    pairs = [[0, 1]]  # vertex 0 on the boundary, 1 interior
    s = surface_from_arrays(MIXED_V, MIXED_F, cut=pairs)
    check_cut(MIXED_V, MIXED_F, pairs, s)
    assert s.n_vertices == s0.n_vertices + 1


def test_cube_cut_along_a_path_opens_to_a_disk(tmp_path):
    V, F = cube()
    pairs = [[0, 1], [1, 3], [3, 7]]
    path = write_obj(tmp_path / "cube.obj", V, F)
    cut = tmp_path / "cut.json"
    cut.write_text(json.dumps(pairs))
    s = load_surface(path, cut=cut)
    check_cut(V, F, pairs, s)
    assert s.n_vertices == 8 + 2
    assert polygons(load_surface(path, cut=pairs)) == polygons(s)  # list == JSON file


def test_sphere_cut_along_a_meridian_opens_to_a_disk():
    V, F, at = uv_sphere(rings=6, sectors=8)
    chain = [0] + [at(r, 0) for r in range(5)] + [1]
    pairs = [[a, b] for a, b in zip(chain[:-1], chain[1:])]
    s = surface_from_arrays(V, F, cut=pairs)
    check_cut(V, F, pairs, s)
    assert s.n_vertices == len(V) + 5  # the five ring vertices on the meridian split


def test_cylinder_cut_along_its_seam_opens_to_a_disk():
    V, F, at = cylinder(sectors=8, rows=3)
    pairs = [[at(h, 0), at(h + 1, 0)] for h in range(3)]
    s = surface_from_arrays(V, F, cut=pairs)
    check_cut(V, F, pairs, s)
    assert s.n_vertices == len(V) + 4  # every seam vertex, two on the boundary loops


def test_torus_needs_two_loops_cut():
    V, F = torus(6, 4)
    at = lambda i, j: (i % 6) * 4 + j % 4  # noqa: E731
    meridian = [[at(0, j), at(0, j + 1)] for j in range(4)]
    longitude = [[at(i, 0), at(i + 1, 0)] for i in range(6)]
    with pytest.raises(InputError, match=r"not a disk after the cut: 2 boundary loops, "
                                         r"genus 0 \(an annulus\).*the cut must open it"):
        surface_from_arrays(V, F, cut=meridian, source="torus")
    s = surface_from_arrays(V, F, cut=meridian + longitude)
    check_cut(V, F, meridian + longitude, s)
    # vertex (0, 0) meets 4 cut edges (3 more copies), the 3 + 5 others on the loops 2
    assert s.n_vertices == len(V) + 3 + 3 + 5


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), size=st.integers(3, 25))
def test_any_tree_cut_opens_a_sphere_to_a_disk(seed, size):
    """A tree of edges cut from a sphere always leaves a disk; property over random
    trees (random spanning tree, pruned to a random subtree of ``size`` >= 3 vertices,
    so that every edge has an end met by another cut edge)."""
    V, F, _ = uv_sphere(rings=5, sectors=7)
    N = len(V)
    he = topology.half_edges(pad_faces(F), N)
    ev = he.edges_vertices
    rng = np.random.default_rng(seed)
    w = rng.random(len(ev)) + 0.1
    T = minimum_spanning_tree(coo_matrix((w, (ev[:, 0], ev[:, 1])), shape=(N, N))).tocoo()
    tree = np.stack([T.row, T.col], 1)
    # grow a subtree from a random root by breadth-first order over the tree edges
    keep, frontier, chosen = {int(rng.integers(N))}, True, []
    while frontier and len(keep) < size:
        frontier = False
        for a, b in tree:
            if (a in keep) != (b in keep) and len(keep) < size:
                keep |= {int(a), int(b)}
                chosen.append([int(a), int(b)])
                frontier = True
    s = surface_from_arrays(V, F, cut=chosen)
    check_cut(V, F, chosen, s)


@pytest.mark.parametrize("cut, pattern", [
    ([[0, 6]], r"cut pair 0 \[0, 6\] is not an edge of the mesh"),
    ([[0, 1], [0, 99]], r"cut pair 1 \[0, 99\] refers to a vertex outside 0\.\.7"),
    ([[0, 1, 2]], r"a cut must be a JSON list of vertex-index pairs"),
    ({"edges": [[0, 1]]}, r"a cut must be a JSON list of vertex-index pairs"),
    ([], r"not a disk after the cut: closed surface \(genus 0"),
])
def test_bad_cuts(tmp_path, cut, pattern):
    V, F = cube()
    path = write_obj(tmp_path / "cube.obj", V, F)
    with pytest.raises(InputError, match=pattern) as e:
        load_surface(path, cut=cut)
    assert str(path) in str(e.value)


def test_cut_file_errors_name_the_cut_file(tmp_path):
    V, F = cube()
    path = write_obj(tmp_path / "cube.obj", V, F)
    bad = tmp_path / "cut.json"
    bad.write_text("[[0, 1], ")
    with pytest.raises(InputError, match="cut file is not JSON") as e:
        load_surface(path, cut=bad)
    assert e.value.source == str(bad)
    with pytest.raises(InputError, match="cut file not found"):
        load_surface(path, cut=tmp_path / "none.json")


def test_cut_into_two_pieces_is_disconnected():
    V, F, at = uv_sphere(rings=6, sectors=8)
    equator = [[at(2, k), at(2, k + 1)] for k in range(8)]
    with pytest.raises(InputError, match=r"disconnected after the cut: 2 separate pieces"):
        surface_from_arrays(V, F, cut=equator)


def test_cut_indices_refer_to_the_files_vertices_before_compaction(tmp_path):
    V, F = cube()
    V2 = np.vstack([[5.0, 5.0, 5.0], V])  # an unused vertex 0 shifts every index by one
    F2 = [[v + 1 for v in f] for f in F]
    pairs = [[1, 2], [2, 4], [4, 8]]
    s = load_surface(write_obj(tmp_path / "c.obj", V2, F2), cut=pairs)
    assert s.meta["dropped_vertices"] == 1
    check_cut(V, F, [[a - 1, b - 1] for a, b in pairs], s)
    with pytest.raises(InputError, match=r"cut pair 0 \[0, 1\] is not an edge of the mesh"):
        load_surface(tmp_path / "c.obj", cut=[[0, 1]])
