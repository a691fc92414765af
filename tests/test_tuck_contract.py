"""Contract table: every tuck type x every stage's invariants (STYLE.md item 14).

Each row runs one tuck (star, truncated star, curly star, twist fold) on one surface
through the stages a user runs — tessellate, solve, develop, fold — and checks each
stage's invariants by a second method where there is one: developability from the angle
sums, non-intersection by the exact triangle test, non-overlap of the crease pattern by
orientation plus a simple boundary, planarity of every rigid panel by a plane fit of its
vertices (not by the solver's own J residual), the folding path by edge lengths and the
exact test on its last frame. Degenerate inputs (one face, a thin pair, a strip with no
interior vertex) go through every tuck too.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from rigidfold import intersect
from rigidfold.constraints import cropped_fold_angles
from rigidfold.develop import develop, overlapping_pairs
from rigidfold.examples import example
from rigidfold.mesh import surface_from_arrays
from rigidfold.linkage import fold_coords
from rigidfold.motion import FoldStatus
from rigidfold.motion_collisions import fold_with_collisions
from rigidfold.solve import SolveOptions, solve
from rigidfold.tessellate import TUCKS, tessellate

from test_develop import boundary_is_simple, signed_double_areas

# parameters every regular tiling solves with: the twist a quarter of the star's apex
# angle 180°/n (smaller twists leave thin slivers at the knees, larger ones crowd them)
def params(tuck, n):
    twist = np.radians(180.0 / n / 4)
    return {"star": {}, "truncated": {"truncation": 0.3}, "curly": {"twist": twist},
            "twist": {"truncation": 0.3, "twist": twist}}[tuck]


TUCK_TYPES = ["star", "truncated", "curly", "twist"]
# (surface, digons, n at interior vertices): n = 3 two-coloured; 4, 3 and 6 with digons
TILINGS = [("tri-tiling:n=3", None, 3), ("square-tiling:n=3", None, 4),
           ("hex-tiling:n=2", None, 3),
           pytest.param("tri-tiling:n=3", True, 6, marks=pytest.mark.slow)]  # 1.5k faces
# metal-sheet limit: a crease solved onto 180° would start the folding path at its limit
FOLD_LIMIT = np.radians(170.0)


def test_the_table_covers_every_registered_tuck():
    assert set(TUCK_TYPES) == set(TUCKS)


def panels(p):
    """Rigid panels: groups of faces joined across J edges, as lists of vertex indices."""
    j = np.flatnonzero((p.edges_assignment == "J") & (p.edges_faces[:, 1] >= 0))
    F = p.n_faces
    a, b = p.edges_faces[j, 0], p.edges_faces[j, 1]
    g = coo_matrix((np.ones(j.size), (a, b)), shape=(F, F))
    n, lab = connected_components(g, directed=False)
    sizes = np.bincount(lab, minlength=n)
    return [np.unique(p.faces_vertices[lab == k]) for k in np.flatnonzero(sizes > 1)]


def plane_distance(X):
    """Largest distance of the points X from their least-squares plane."""
    c = X - X.mean(0)
    return float(np.abs(c @ np.linalg.svd(c)[2][-1]).max())


def assert_tessellation_contract(surface, p):
    assert p.euler_characteristic == 1                       # still a disk
    inner = p.edges_faces[:, 1] >= 0
    a = p.edges_assignment
    assert set(np.unique(a[inner])) <= {"M", "V", "J"} and (a[~inner] == "B").all()
    # the estimate folds every crease its assigned way (or not at all)
    rho = cropped_fold_angles(p, p.vertices_coords)
    big = np.abs(rho) > 1e-6
    assert not (big & (((a == "M") & (rho > 0)) | ((a == "V") & (rho < 0)))).any()
    # targets exactly on the surface polygons' vertices
    has = ~np.isnan(p.vertices_target).any(1)
    assert np.array_equal(np.flatnonzero(has),
                          np.unique(p.faces_vertices[p.faces_role == "surface"]))
    assert p.n_faces >= surface.n_faces


def assert_solved_contract(result, rho_lim=np.pi):
    p = result.pattern
    assert result.success, result.message
    assert np.abs(p.developability_residual).max() < 1e-10
    rho = cropped_fold_angles(p, p.vertices_coords)
    a = p.edges_assignment
    s = 1e-9
    assert (rho[a == "V"] >= -s).all() and (rho[a == "V"] <= rho_lim + s).all()
    assert (rho[a == "M"] <= s).all() and (rho[a == "M"] >= -rho_lim - s).all()
    # most creases really fold (a crease held flat is valid but folds nothing)
    mv = (a == "M") | (a == "V")
    assert (np.abs(rho[mv]) > 1e-3).mean() > 0.9
    # rigid panels (surface polygons, bottoms) planar, measured on their vertices
    L = float(p.edge_lengths.mean())
    for verts in panels(p):
        assert plane_distance(p.vertices_coords[verts]) < 1e-8 * L
    # exact penetration test over all facet pairs
    contacts = intersect.find_intersections(p)
    assert not contacts.collides, contacts.counts()


def assert_developed_contract(p):
    d = develop(p)
    assert d.success, d.message
    cp = d.pattern
    assert np.array_equal(cp.faces_vertices, p.faces_vertices)
    assert np.abs(cp.edge_lengths / p.edge_lengths - 1).max() < 1e-9     # isometric
    # all faces CCW and a simple boundary imply an embedding (see test_develop), a check
    # independent of develop's own separating-axis test, which must agree
    assert (signed_double_areas(cp.vertices_coords, cp.faces_vertices) > 0).all()
    assert boundary_is_simple(cp)
    assert overlapping_pairs(cp.vertices_coords, cp.faces_vertices)[0].size == 0
    return cp


def bottoms(p):
    """Faces whose three vertices are tuck vertices (no copy): the bottoms' triangles."""
    C = int((~np.isnan(p.vertices_target).any(1)).sum())
    return np.flatnonzero((p.faces_vertices >= C).all(1))


@pytest.mark.parametrize("tuck", TUCK_TYPES)
@pytest.mark.parametrize("spec, digons, n", TILINGS)
def test_regular_tilings_through_every_stage(tuck, spec, digons, n):
    surface = example(spec)
    p = tessellate(surface, tuck=tuck, scale=0.8, digons=digons, **params(tuck, n))
    assert_tessellation_contract(surface, p)
    result = solve(p, SolveOptions(fold_limit=FOLD_LIMIT))
    assert_solved_contract(result, FOLD_LIMIT)
    solved = result.pattern
    if tuck in ("truncated", "twist"):
        # the bottoms exist, have area, and lie flat (their fan triangles coplanar)
        b = bottoms(solved)
        assert b.size > 0 and (solved.face_areas[b] > 1e-3 * solved.face_areas.max()).all()
    cp = assert_developed_contract(solved)
    # fold the solved form flat: reached, or stopped at a collision the exact test sees
    rep = fold_with_collisions(solved)
    path = rep.path
    iso = max(float(np.abs(np.linalg.norm(X[solved.edges_vertices[:, 1]]
                                          - X[solved.edges_vertices[:, 0]], axis=1)
                           / solved.edge_lengths - 1).max()) for X in path.coords)
    assert iso < 1e-6
    if rep.status is FoldStatus.REACHED:
        assert rep.success and np.abs(path.fold_angles[-1]).max() < 1e-9
        # flat at the end: every vertex on one plane, nothing penetrating
        last = path.coords[-1]
        assert plane_distance(last) < 1e-6 * float(solved.edge_lengths.mean())
        assert not intersect.find_intersections(last, solved.faces_vertices).collides
    else:
        # stopped at a global collision: rebuild the colliding state from its recorded
        # fold angles and see the pair penetrate by the exact test
        assert rep.status is FoldStatus.COLLISION, rep.message
        hit = rep.first_collision
        X = fold_coords(solved, np.radians(hit["fold_angles_deg"]))
        c = intersect.find_intersections(X, solved.faces_vertices)
        assert c.collides and hit["faces"][0] in c.pairs.tolist()


@pytest.mark.parametrize("tuck", TUCK_TYPES)
def test_degenerate_inputs_through_every_tuck(tuck):
    one = surface_from_arrays([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    thin = surface_from_arrays([[0, 0, 0], [1, 0, 0], [0.5, 0.01, 0], [0.5, -1, 0]],
                               [[0, 1, 2], [0, 3, 1]])
    strip = surface_from_arrays([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0],
                                 [2, 1, 0]], [[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]])
    for surface in (one, thin, strip):
        p = tessellate(surface, tuck=tuck, scale=0.8, **params(tuck, 3))
        assert_tessellation_contract(surface, p)
        assert p.interior_vertices.size == 0 or p.n_faces > surface.n_faces
    # one face: no gap opens, every tuck gives the bare shrunk triangle
    p = tessellate(one, tuck=tuck, scale=0.5, **params(tuck, 3))
    assert p.n_faces == 1 and (p.edges_assignment == "B").all()
