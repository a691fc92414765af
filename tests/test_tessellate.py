"""The star-tuck generator: exactness, counts, topology, M/V against geometry."""

import numpy as np
import pytest

from rigidfold.constraints import cropped_fold_angles
from rigidfold.errors import InputError
from rigidfold.examples import example
from rigidfold.mesh import surface_from_arrays
from rigidfold.tessellate import tessellate, tuck_topology

# the four exact cases of METHOD.md §2.2: (example, digons, n at interior vertices)
EXACT_CASES = [
    ("tri-tiling", False, 3),    # degree 6, two-coloured
    ("square-tiling", True, 4),  # degree 4 -> 8 with digons
    ("hex-tiling", True, 3),     # degree 3 -> 6 with digons
    ("tri-tiling", True, 6),     # degree 6 -> 12 with digons
]
CURVED = ["saddle", "dome", "bell", "wavy", "quad-saddle"]


def interior_degree(surface):
    he = surface.halfedges
    N = surface.vertices.shape[0]
    boundary = np.zeros(N, bool)
    boundary[he.origin[he.twin < 0]] = True
    deg = np.bincount(he.edges_vertices.ravel(), minlength=N)
    return deg, boundary


@pytest.mark.parametrize("name, digons, n", EXACT_CASES)
@pytest.mark.parametrize("size", [2, 3, 5])
def test_regular_tilings_are_exactly_developable_at_scale_one(name, digons, n, size):
    surface = example(f"{name}:n={size}")
    p = tessellate(surface, scale=1.0, digons=digons or None)
    assert p.meta["generator"]["digons"] is digons
    assert p.interior_vertices.size > 0
    assert np.abs(p.developability_residual).max() < 1e-12
    # the default depth is l cot(pi/n): every star triangle is right-angled at its copy
    deg, boundary = interior_degree(surface)
    assert set((deg[~boundary] * (1 if digons else 0.5)).tolist()) <= {n}


@pytest.mark.parametrize("name, digons, n", EXACT_CASES)
def test_shrinking_breaks_developability(name, digons, n):
    p = tessellate(example(f"{name}:n=3"), scale=0.8, digons=digons or None)
    assert np.abs(p.developability_residual).max() > 0.1


@pytest.mark.parametrize("spec, digons", [(f"{name}:n=3", d) for name, d, _ in EXACT_CASES]
                         + [(name, None) for name in CURVED] + [("dome", True)])
def test_counts_follow_the_construction(spec, digons):
    surface = example(spec)
    topo = tuck_topology(surface, digons=digons)
    p = tessellate(surface, scale=0.8, digons=digons)
    deg, boundary = interior_degree(surface)
    N = surface.vertices.shape[0]
    splits = np.bincount(topo.gaps_vertex, minlength=N)
    copies = np.bincount(topo.copies_vertex, minlength=N)
    # interior vertex of degree 2n (after digons): n splits, n copies, one pivot, 2n star triangles
    two_n = deg * (2 if topo.digons else 1)
    assert np.array_equal(splits[~boundary], two_n[~boundary] // 2)
    assert np.array_equal(copies[~boundary], two_n[~boundary] // 2)
    # boundary vertex: an open chain of splits + 1 copies
    assert np.array_equal(copies[boundary], splits[boundary] + 1)
    assert np.array_equal(topo.pivots_vertex, np.flatnonzero(splits > 0))
    # totals
    F_in = surface.faces.shape[0]
    k = (surface.faces >= 0).sum(1)
    E_inner = int((surface.halfedges.edges_halfedges[:, 1] >= 0).sum())
    slots = E_inner * (2 if topo.digons else 1)
    assert topo.gaps_vertex.size == slots
    assert p.n_vertices == copies.sum() + topo.pivots_vertex.size
    assert p.n_faces == (k - 2).sum() + 2 * slots
    assert (p.faces_role == "surface").sum() == (k - 2).sum()
    # 2n star triangles around every interior pivot
    C = topo.n_copies
    tuck = p.faces_vertices[p.faces_role == "tuck"]
    per_pivot = np.bincount(tuck[:, 0] - C, minlength=topo.pivots_vertex.size)
    assert (tuck[:, 0] >= C).all()
    assert np.array_equal(per_pivot, 2 * splits[topo.pivots_vertex])
    # the Euler characteristic is the input's (a disk)
    assert p.euler_characteristic == surface.euler_characteristic == 1
    assert F_in > 0


@pytest.mark.parametrize("spec", ["tri-tiling:n=3", "square-tiling:n=3", "hex-tiling:n=2",
                                  *CURVED])
@pytest.mark.parametrize("scale", [1.0, 0.7])
def test_every_input_face_appears_once_scaled_about_its_centroid(spec, scale):
    surface = example(spec)
    topo = tuck_topology(surface)
    p = tessellate(surface, scale=scale)
    he = surface.halfedges
    V = surface.vertices
    F, K = surface.faces.shape
    rows = np.full((F, K), -1)
    rows[he.face, he.corner] = topo.corners_copy
    # one surface polygon per input face, on distinct copies of its own vertices
    assert len({tuple(sorted(r[r >= 0])) for r in rows}) == F
    assert np.array_equal(topo.copies_vertex[rows[rows >= 0]], surface.faces[surface.faces >= 0])
    # each corner: centroid + s (v - centroid); a copy sits at the mean over its faces
    deg = (surface.faces >= 0).sum(1)
    cen = np.array([V[f[f >= 0]].mean(0) for f in surface.faces])
    scaled = cen[he.face] + scale * (V[he.origin] - cen[he.face])
    for c in range(0, topo.n_copies, max(1, topo.n_copies // 50)):
        expect = scaled[topo.corners_copy == c].mean(0)
        assert np.allclose(p.vertices_coords[c], expect, atol=1e-12)
    if scale == 1.0:  # the polygon is the input face itself
        assert np.allclose(p.vertices_coords[rows[rows >= 0]], V[surface.faces[surface.faces >= 0]])
    # the surface triangles are exactly the fan triangulation of those polygons
    surf = p.faces_vertices[p.faces_role == "surface"]
    fan = [[r[0], r[i], r[i + 1]] for r, d in zip(rows, deg) for i in range(1, d - 1)]
    assert np.array_equal(surf, np.array(fan))


@pytest.mark.parametrize("spec, digons", [("tri-tiling:n=4", None), ("tri-tiling:n=4", True),
                                          ("square-tiling:n=4", None), ("hex-tiling:n=3", None)]
                         + [(name, None) for name in CURVED] + [("saddle", True)])
@pytest.mark.parametrize("scale", [0.95, 0.9, 0.8, 0.6])
def test_fold_angle_signs_agree_with_assignment(spec, digons, scale):
    p = tessellate(example(spec), scale=scale, digons=digons)
    # read each crease in its assignment's cropped range (METHOD.md §3 item 3): a mountain
    # folded a little past -180° is still a mountain, not a valley at +179°
    rho, a = cropped_fold_angles(p, p.vertices_coords), p.edges_assignment
    big = np.abs(rho) > 1e-6
    assert ((a == "M") | (a == "V")).sum() > 0
    assert not (big & (a == "M") & (rho > 0)).any()
    assert not (big & (a == "V") & (rho < 0)).any()
    # J diagonals of rigid panels and B edges carry no fold; every interior edge is M, V or J
    inner = p.edges_faces[:, 1] >= 0
    assert set(np.unique(a[inner])) <= {"M", "V", "J"}
    assert (a[~inner] == "B").all()


def test_pivots_lie_behind_the_front_at_the_default_depth():
    surface = example("dome")
    topo = tuck_topology(surface)
    p = tessellate(surface, scale=0.8)
    q = tessellate(surface, scale=0.8, depth_factor=2.0)
    C = topo.n_copies
    v = surface.vertices[topo.pivots_vertex]
    d1 = p.vertices_coords[C:] - v
    d2 = q.vertices_coords[C:] - v
    assert np.allclose(d2, 2 * d1)  # depth_factor scales the offset
    # behind: against the surface's up direction (the dome's front faces +z)
    assert (d1[:, 2] < 0).all()


def test_targets_are_the_initial_copy_positions():
    p = tessellate(example("saddle"), scale=0.75)
    target = p.vertices_target
    has = ~np.isnan(target).any(1)
    surface_vertices = np.unique(p.faces_vertices[p.faces_role == "surface"])
    assert np.array_equal(np.flatnonzero(has), surface_vertices)
    assert np.array_equal(target[has], p.vertices_coords[has])


def test_degree_four_or_odd_vertices_force_digons_and_can_be_forbidden():
    assert tuck_topology(example("square-tiling:n=3")).digons
    assert tuck_topology(example("hex-tiling:n=3")).digons
    assert not tuck_topology(example("tri-tiling:n=3")).digons
    with pytest.raises(InputError, match="degree 4 < 6"):
        tuck_topology(example("square-tiling:n=3"), digons=False)
    with pytest.raises(InputError, match="not two-colourable"):
        tuck_topology(example("hex-tiling:n=3"), digons=False)


def test_single_face_and_thin_triangle():
    one = surface_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    p = tessellate(one, scale=0.5)
    assert p.n_faces == 1 and p.n_vertices == 3 and (p.edges_assignment == "B").all()
    assert np.allclose(p.vertices_coords.mean(0), [1 / 3, 1 / 3, 0])
    assert p.edge_lengths.max() == pytest.approx(0.5 * np.sqrt(2))
    thin = surface_from_arrays([[0, 0, 0], [1, 0, 0], [0.5, 0.01, 0], [0.5, -1, 0]],
                               [[0, 1, 2], [0, 3, 1]])
    q = tessellate(thin, scale=0.9)
    assert q.euler_characteristic == 1 and q.n_faces == 2 + 2


@pytest.mark.parametrize("kwargs, match", [({"scale": 0.0}, "0 < s <= 1"),
                                           ({"scale": 1.5}, "0 < s <= 1"),
                                           ({"depth_factor": -1.0}, "positive"),
                                           ({"tuck": "curly"}, "unknown tuck")])
def test_bad_parameters(kwargs, match):
    with pytest.raises(InputError, match=match):
        tessellate(example("tri-tiling:n=2"), **kwargs)
