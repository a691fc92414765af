"""Bundled example surfaces: disks, exact regularity, degrees, orientation, registry."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from rigidfold.errors import InputError
from rigidfold.examples import EXAMPLES, example, list_examples
from rigidfold.geometry import polygon_normals
from rigidfold.mesh import Surface

TILINGS = {"tri-tiling": 3, "square-tiling": 4, "hex-tiling": 6}  # polygon sides
INTERIOR_DEGREE = {"tri-tiling": 6, "square-tiling": 4, "hex-tiling": 3}
LATTICE = ["saddle", "dome", "bell", "wavy"]
ALL = list(EXAMPLES)


def interior(s: Surface) -> np.ndarray:
    return np.flatnonzero(~s.vertices_boundary)


def corner_vectors(s: Surface):
    """For every polygon corner: vectors to the previous and next corner, (C, 3) each."""
    P = s.faces
    valid = P >= 0
    deg = valid.sum(axis=1)
    k = np.arange(P.shape[1])[None, :]
    nxt = np.take_along_axis(P, np.where(k + 1 < deg[:, None], k + 1, 0), axis=1)
    prv = np.take_along_axis(P, np.where(k > 0, k - 1, deg[:, None] - 1), axis=1)
    X = s.vertices
    here = X[P[valid]]
    return X[prv[valid]] - here, X[nxt[valid]] - here


def two_colourable(s: Surface) -> bool:
    """Faces 2-colourable across edges: the bipartite double cover of the face
    adjacency graph has twice as many components as the graph itself."""
    he = s.halfedges
    inner = he.twin >= 0
    a, b = he.face[inner], he.face[he.twin[inner]]
    F = s.n_faces
    g = sp.coo_matrix((np.ones(a.size), (a, b)), shape=(F, F))
    n1, _ = connected_components(g, directed=False)
    cover = sp.coo_matrix((np.ones(2 * a.size), (np.r_[a, a + F], np.r_[b + F, b])),
                          shape=(2 * F, 2 * F))
    n2, _ = connected_components(cover, directed=False)
    return n2 == 2 * n1


def second_size(name: str) -> str:
    return f"{name}:n={EXAMPLES[name].defaults['n'] + 2}"


# ---------------------------------------------------------------------------- all of them
@pytest.mark.parametrize("spec", ALL + [second_size(n) for n in ALL])
def test_every_example_is_a_front_up_disk(spec):
    s = example(spec)
    name = spec.split(":")[0]
    assert s.euler_characteristic == 1 and len(s.boundary_loops) == 1
    assert s.meta["example"] == name and s.meta["unit"] == "mm"
    assert set(s.meta["params"]) == set(EXAMPLES[name].defaults)
    # CCW seen from +z: every polygon's Newell normal points up (graphs over the plane)
    normals, area = polygon_normals(s.vertices, s.faces)
    assert (normals[:, 2] > 0.5).all() and (area > 0).all()
    # and every fan triangle too (no folded-over corner)
    tri, _ = s.triangles()
    p = s.vertices[tri]
    assert (np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])[:, 2] > 0).all()
    assert 5 <= s.mean_edge_length <= 15  # about 10 mm edges by default


@pytest.mark.parametrize("name", ALL)
def test_face_counts_grow_with_n(name):
    n0 = EXAMPLES[name].defaults["n"]
    counts = [example(f"{name}:n={n}").n_faces for n in (max(n0 - 1, 1), n0, n0 + 1, n0 + 3)]
    assert all(a < b for a, b in zip(counts[:-1], counts[1:]))


def test_lifted_defaults_have_at_least_100_faces_and_reach_1000():
    for name in LATTICE + ["quad-saddle"]:
        assert example(name).n_faces >= 100
    n = math.ceil(math.sqrt(1000 / 6))  # a hexagon of n rings has 6 n^2 triangles
    assert example(f"saddle:n={n}").n_faces == 6 * n * n >= 1000
    assert example(f"saddle:n={n - 1}").n_faces < 1000
    assert example("saddle:n=20").n_faces == 2400


# ---------------------------------------------------------------------------- tilings
@pytest.mark.parametrize("name", TILINGS)
@pytest.mark.parametrize("n", [1, 2, 3, 5])
@pytest.mark.parametrize("l", [10.0, 0.7])
def test_tilings_are_exactly_regular(name, n, l):
    s = example(f"{name}:n={n},l={l}")
    k = TILINGS[name]
    assert (s.face_degrees == k).all()
    assert (s.vertices[:, 2] == 0).all()
    assert np.abs(s.edge_lengths - l).max() < 1e-12 * max(l, 1.0) * 10
    a, b = corner_vectors(s)
    angle = np.arctan2(np.cross(b, a)[:, 2], np.einsum("ij,ij->i", a, b))
    # interior angle of a regular k-gon, turning CCW from the next to the previous edge
    assert np.abs(angle - (k - 2) * np.pi / k).max() < 1e-12
    # vertex and face counts of each construction
    V, F = {"tri-tiling": (3 * n * n + 3 * n + 1, 6 * n * n),
            "square-tiling": ((n + 1) ** 2, n * n),
            "hex-tiling": (6 * n * n, 3 * n * (n - 1) + 1)}[name]
    assert (s.n_vertices, s.n_faces) == (V, F)


@pytest.mark.parametrize("name", TILINGS)
def test_tiling_interior_degrees(name):
    s = example(f"{name}:n=4")
    inner = interior(s)
    assert inner.size > 0
    assert (s.vertex_degrees[inner] == INTERIOR_DEGREE[name]).all()
    # the angles around an interior vertex close up exactly: degree x (k - 2) pi / k
    k = TILINGS[name]
    assert INTERIOR_DEGREE[name] * (k - 2) * np.pi / k == pytest.approx(2 * np.pi)


def test_tilings_are_centred():
    for name in TILINGS:
        s = example(name)
        assert np.abs(s.vertices.mean(axis=0)).max() < 1e-9


# ---------------------------------------------------------------------------- lattice disks
@pytest.mark.parametrize("name", LATTICE)
@pytest.mark.parametrize("n", [2, 6, 9])
def test_lattice_surfaces_have_even_interior_degrees_and_two_colour(name, n):
    s = example(f"{name}:n={n}")
    inner = interior(s)
    assert inner.size == 3 * (n - 1) ** 2 + 3 * (n - 1) + 1  # the hexagon of n - 1 rings
    deg = s.vertex_degrees[inner]
    assert (deg % 2 == 0).all() and (deg >= 6).all()
    assert two_colourable(s)
    assert s.n_faces == 6 * n * n and (s.face_degrees == 3).all()


@pytest.mark.parametrize("name", LATTICE)
def test_jitter_is_seeded_and_bounded(name):
    base = example(f"{name}:jitter=0")
    s = example(name)
    assert np.array_equal(s.vertices, example(name).vertices)  # deterministic default
    assert not np.array_equal(s.vertices, example(f"{name}:seed=1").vertices)
    assert np.array_equal(s.faces, base.faces)
    d = np.linalg.norm(s.vertices[:, :2] - base.vertices[:, :2], axis=1)
    l, j = s.meta["params"]["l"], s.meta["params"]["jitter"]
    assert d.max() <= j * l + 1e-12 and d.max() > 0.5 * j * l
    assert (d[s.vertices_boundary] == 0).all()
    # the flat lattice is the exact tri-tiling
    flat = example(f"tri-tiling:n={s.meta['params']['n']}")
    assert np.allclose(base.vertices[:, :2], flat.vertices[:, :2], atol=1e-12)


def test_heights_follow_their_formulas():
    def params(name):
        p = example(name).meta["params"]
        return p["n"] * p["l"], p["c"]  # patch radius R and c = R / curvature radius

    R, c = params("saddle")
    x, y, z = example("saddle").vertices.T
    assert np.allclose(z, c / (2 * R) * (x ** 2 - y ** 2), rtol=0, atol=1e-12)
    # dome: every vertex on the sphere of radius R / c, the rim corners at z = 0
    R, c = params("dome")
    X = example("dome").vertices
    rho = R / c
    centre = np.array([0.0, 0.0, -math.sqrt(rho ** 2 - R ** 2)])
    assert np.allclose(np.linalg.norm(X - centre, axis=1), rho, rtol=0, atol=1e-9)
    assert abs(X[:, 2].min()) < 1e-9 and X[:, 2].max() == pytest.approx(
        rho - math.sqrt(rho ** 2 - R ** 2), abs=0.5)
    R, c = params("bell")
    x, y, z = example("bell").vertices.T
    sigma = R / 2
    assert np.allclose(z, c * sigma ** 2 / R * np.exp(-(x ** 2 + y ** 2) / (2 * sigma ** 2)))
    R, c = params("wavy")
    x, y, z = example("wavy").vertices.T
    assert np.allclose(z, c * R / np.pi ** 2 * np.cos(np.pi * x / R) * np.cos(np.pi * y / R))


@pytest.mark.parametrize("name", LATTICE + ["quad-saddle"])
def test_curved_but_tame(name):
    """Visibly curved (height range several % of the patch) but tame (the surface stays a
    graph with gentle slopes)."""
    s = example(name)
    X = s.vertices
    R = np.abs(X[:, :2]).max()
    assert np.ptp(X[:, 2]) > 0.04 * R
    normals, _ = polygon_normals(X, s.faces)
    assert normals[:, 2].min() > math.cos(math.radians(35))


def test_quad_saddle_quads_are_planar_and_interior_degree_4():
    s = example("quad-saddle")
    assert (s.face_degrees == 4).all()
    P = s.vertices[s.faces]
    # coplanar corners: the tetrahedron volume of the four is zero to rounding
    vol = np.einsum("ij,ij->i", np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), P[:, 3] - P[:, 0])
    assert np.abs(vol).max() < 1e-9 * s.mean_edge_length ** 3
    assert (s.vertex_degrees[interior(s)] == 4).all()


# ---------------------------------------------------------------------------- registry
def test_spec_parsing():
    s = example(" tri-tiling : n = 4 , l = 10 ")
    assert s.meta["params"] == {"n": 4, "l": 10.0}
    assert np.array_equal(s.vertices, example("tri-tiling:n=4,l=10.0").vertices)
    assert example("dome").meta["params"] == dict(EXAMPLES["dome"].defaults)


@pytest.mark.parametrize("spec, pattern", [
    ("cone", r"unknown example 'cone'; valid examples: tri-tiling, square-tiling, "
             r"hex-tiling, saddle, dome, bell, wavy, quad-saddle"),
    ("dome:k=3", r"example 'dome' has no parameter 'k'; valid parameters: n, l, c, "
                 r"jitter, seed"),
    ("dome:n=2.5", r"parameter n='2\.5' is not an integer"),
    ("dome:l=ten", r"parameter l='ten' is not a number"),
    ("dome:n", r"parameter 'n' needs a value"),
    ("dome:n=0", r"parameter n must be >= 1"),
    ("dome:c=1", r"parameter c must be < 1"),
    ("saddle:l=-1", r"parameter l must be > 0"),
    ("saddle:jitter=0.5", r"parameter jitter must be <= 0\.2"),
    ("hex-tiling:l=nan", r"parameter l must be finite"),
])
def test_bad_specs(spec, pattern):
    with pytest.raises(InputError, match=pattern) as e:
        example(spec)
    assert e.value.source == spec


def test_list_examples_matches_the_builds():
    rows = list_examples()
    assert [r["name"] for r in rows] == list(EXAMPLES)
    for r in rows:
        s = example(r["name"])
        assert (r["vertices"], r["faces"]) == (s.n_vertices, s.n_faces)
        assert r["params"] == dict(EXAMPLES[r["name"]].defaults)
        assert r["description"] and "\n" not in r["description"]
