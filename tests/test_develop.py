"""Tests of rigidfold.develop: the flat crease pattern of a developable folded form.

Exactly developable meshes are built here from a known flat layout (a jittered grid
folded along parallel straight creases by rigid rotations; strips of a polyhedral cone,
whose triangles between two rulings are coplanar with the apex), so the expected
development is known up to a rigid motion. Solved examples come from the solver.
Non-overlap is checked independently of the separating-axis test in the module: all
faces counter-clockwise plus a simple boundary polygon imply an embedding (the degree of
the map is the winding number of the boundary, 1 inside, and every point's preimages
count positively), and a point sampling checks that no point is covered twice.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidfold.develop import (DevelopStatus, DevelopTolerances, Development, develop,
                               overlapping_pairs)
from rigidfold.errors import InputError
from rigidfold.pattern import Pattern

from conftest import grid_triangles

TWO_PI = 2.0 * np.pi


# ============================================================================ meshes
def rotation(axis, angle) -> np.ndarray:
    """Rodrigues' rotation matrix about ``axis`` by ``angle``."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def pleated(n=12, m=8, creases=(3, 6, 9), angles=(1.0, -1.5, 0.7), jitter=0.2, seed=0):
    """A jittered n x m grid folded along the grid columns x = creases (exactly isometric).

    Vertices on a crease column keep x (they stay on the crease line), so every triangle
    lies between two crease lines and each fold is a rigid rotation of everything to
    its right about the still unmoved crease line (folding right to left). Crease edges
    get M/V by their fold angle's sign, other interior edges J. Returns the pattern (moved
    by a random rigid motion) and the flat (N, 3) layout.
    """
    rng = np.random.default_rng(seed)
    V, F = grid_triangles(n, m)
    on_crease = np.isin(V[:, 0], creases)
    inner_y = (V[:, 1] > 0) & (V[:, 1] < m)
    inner_x = (V[:, 0] > 0) & (V[:, 0] < n) & ~on_crease
    V[inner_y, 1] += rng.uniform(-jitter, jitter, inner_y.sum())
    V[inner_x, 0] += rng.uniform(-jitter, jitter, inner_x.sum())
    flat = V.copy()
    X = V.copy()
    for a, t in sorted(zip(creases, angles), reverse=True):
        right = flat[:, 0] > a + 1e-9
        c = np.array([a, 0.0, 0.0])
        X[right] = (X[right] - c) @ rotation([0, 1, 0], t).T + c
    X = X @ rotation(rng.normal(size=3), rng.uniform(0, np.pi)).T + 10 * rng.normal(size=3)
    p = Pattern.from_faces(X, F)
    rho = p.fold_angles
    letters = np.where(rho > 1e-9, "V", np.where(rho < -1e-9, "M", "J"))
    letters = np.where(p.edges_faces[:, 1] >= 0, letters, "B")
    return p.replace(edges_assignment=letters), flat


def cone_strip(n_rulings=20, n_rings=4, beta=0.3, span=TWO_PI * 0.95, r0=1.0, dr=0.5,
               close=False):
    """Triangulated strip of a polyhedral cone with apex at the origin (apex excluded).

    Ruling ``i`` has azimuth ``psi_i`` (spread over ``span``) and elevation ``+-beta``
    alternately; vertex ``(i, j)`` sits at ``r_j d_i``. The two triangles between rulings
    ``i`` and ``i + 1`` are coplanar with the apex, so the strip is exactly developable:
    flat, vertex ``(i, j)`` is at polar ``(r_j, phi_i)`` with ``phi`` the running sum of
    the angles between consecutive rulings. Zigzag rulings (``beta > 0``) make the flat
    angle exceed the azimuth span: the development winds around more than once and
    overlaps itself. ``close=True`` joins the last ruling to the first (an annulus).
    Returns the pattern, the flat (N, 2) layout and the total flat angle.
    """
    psi = np.linspace(0.0, span, n_rulings, endpoint=not close)
    b = np.where(np.arange(n_rulings) % 2 == 0, beta, -beta)
    d = np.stack([np.cos(psi) * np.cos(b), np.sin(psi) * np.cos(b), np.sin(b)], 1)
    dphi = np.arccos(np.clip(np.einsum("ij,ij->i", d[:-1], d[1:]), -1, 1))
    phi = np.concatenate([[0.0], np.cumsum(dphi)])
    r = r0 + dr * np.arange(n_rings + 1)
    idx = np.arange(n_rulings * (n_rings + 1)).reshape(n_rulings, n_rings + 1)
    X = (r[None, :, None] * d[:, None, :]).reshape(-1, 3)
    flat = np.stack([(r[None, :] * np.cos(phi)[:, None]).ravel(),
                     (r[None, :] * np.sin(phi)[:, None]).ravel()], 1)
    nxt = np.roll(idx, -1, axis=0) if close else idx[1:]
    cur = idx if close else idx[:-1]
    p0, p1 = cur[:, :-1].ravel(), cur[:, 1:].ravel()
    p2, p3 = nxt[:, 1:].ravel(), nxt[:, :-1].ravel()
    F = np.concatenate([np.stack([p0, p1, p2], 1), np.stack([p0, p2, p3], 1)])
    return Pattern.from_faces(X, F, default_assignment="J"), flat, float(phi[-1])


@pytest.fixture(scope="module")
def solved():
    """Solved folded forms of the bundled examples (saddle, dome, quad-saddle)."""
    from rigidfold.examples import example
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    out = {}
    for name in ("saddle", "dome", "quad-saddle"):
        res = solve(tessellate(example(name), scale=0.8))
        assert res.success, res.message
        out[name] = res.pattern
    return out


# ============================================================================ invariants
def signed_double_areas(P, F):
    u = P[F[:, 1], :2] - P[F[:, 0], :2]
    v = P[F[:, 2], :2] - P[F[:, 0], :2]
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def segments_cross(A, B, C, D):
    """Whether closed segments AB and CD intersect (proper or touching), vectorised."""
    def orient(p, q, r):
        return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                       - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))
    o1, o2 = orient(A, B, C), orient(A, B, D)
    o3, o4 = orient(C, D, A), orient(C, D, B)
    return (o1 != o2) & (o3 != o4)


def boundary_is_simple(pattern: Pattern) -> bool:
    (loop,) = pattern.boundary_loops
    P = pattern.vertices_coords[:, :2]
    A, B = P[loop], P[np.roll(loop, -1)]
    n = loop.size
    i, j = np.triu_indices(n, 2)
    keep = ~((i == 0) & (j == n - 1))            # the first and last segments meet
    i, j = i[keep], j[keep]
    return not segments_cross(A[i], B[i], A[j], B[j]).any()


def coverage(pattern: Pattern, n: int = 800) -> tuple[np.ndarray, float]:
    """How many faces strictly cover each point of an ``n``-wide grid over the bounding
    box (shifted by an irrational fraction of a cell, so no point lies on an edge of
    these meshes); returns the counts and the area of one cell."""
    P = pattern.vertices_coords[:, :2]
    lo = P.min(0)
    h = float(np.ptp(P, axis=0).max()) / n
    xs = lo[0] + (np.arange(int(np.ptp(P[:, 0]) / h) + 1) + 0.5 / np.sqrt(2)) * h
    ys = lo[1] + (np.arange(int(np.ptp(P[:, 1]) / h) + 1) + 0.5 / np.sqrt(3)) * h
    count = np.zeros((ys.size, xs.size), dtype=np.int64)
    for tri in P[pattern.faces_vertices]:
        i0, i1 = np.searchsorted(xs, [tri[:, 0].min(), tri[:, 0].max()])
        j0, j1 = np.searchsorted(ys, [tri[:, 1].min(), tri[:, 1].max()])
        gx, gy = np.meshgrid(xs[i0:i1], ys[j0:j1])
        inside = np.ones(gx.shape, dtype=bool)
        for k in range(3):
            (ax, ay), (bx, by) = tri[k], tri[(k + 1) % 3]
            inside &= (bx - ax) * (gy - ay) - (by - ay) * (gx - ax) > 0
        count[j0:j1, i0:i1] += inside
    return count, h * h


def assert_isometric_ccw(folded: Pattern, d: Development, rtol: float) -> None:
    flat = d.pattern
    assert np.array_equal(flat.faces_vertices, folded.faces_vertices)
    assert np.array_equal(flat.edges_assignment, folded.edges_assignment)
    assert (flat.vertices_coords[:, 2] == 0).all()
    rel = np.abs(flat.edge_lengths / folded.edge_lengths - 1)
    assert rel.max() <= rtol
    assert d.isometry_error == pytest.approx(rel.max(), abs=1e-15)
    # sector angles, hence angle sums, are those of the folded form
    assert np.abs(flat.sector_angles - folded.sector_angles).max() <= 1e3 * rtol + 1e-12
    inner = folded.interior_vertices
    assert np.abs(flat.angle_sums[inner] - TWO_PI).max(initial=0) <= 1e3 * rtol + 1e-12
    assert (signed_double_areas(flat.vertices_coords, flat.faces_vertices) > 0).all()
    assert d.flipped_faces.size == 0
    # placed: bounding box from the origin, landscape
    lo = flat.vertices_coords[:, :2].min(0)
    assert np.abs(lo).max() <= 1e-12 * max(d.sheet_size)
    assert d.sheet_size[0] >= d.sheet_size[1]
    assert d.sheet_size == pytest.approx(tuple(np.ptp(flat.vertices_coords[:, :2], axis=0)))


def assert_rigid_image(flat_known: np.ndarray, P: np.ndarray, atol: float) -> None:
    """``P`` is a proper rigid motion of ``flat_known`` (Procrustes, det +1)."""
    A = flat_known[:, :2] - flat_known[:, :2].mean(0)
    B = P[:, :2] - P[:, :2].mean(0)
    U, _, Vt = np.linalg.svd(A.T @ B)
    R = U @ Vt
    assert np.linalg.det(R) > 0                  # not mirrored: still seen from the front
    assert np.abs(A @ R - B).max() <= atol


# ============================================================================ exact meshes
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_pleated_grid_develops_to_its_flat_layout(seed):
    p, flat = pleated(seed=seed)
    d = develop(p)
    assert d.status is DevelopStatus.VALID and d.success, d.message
    assert_isometric_ccw(p, d, 1e-12)
    assert_rigid_image(flat, d.pattern.vertices_coords, 1e-10)
    assert d.overlapping_pairs.shape == (0, 2)
    assert d.angle_sum_residual <= 1e-12


def test_cone_strip_under_one_turn_is_valid():
    p, flat, total = cone_strip(beta=0.0, span=TWO_PI * 0.9)
    assert total < TWO_PI
    d = develop(p)
    assert d.success, d.message
    assert_isometric_ccw(p, d, 1e-12)
    assert_rigid_image(flat, d.pattern.vertices_coords, 1e-10)
    assert boundary_is_simple(d.pattern)


def test_development_is_canonical_under_rigid_motion():
    """Moving the folded form rigidly does not move its crease pattern (placement)."""
    p, _ = pleated(seed=3)
    R = rotation([1, 2, 3], 0.7)
    q = p.with_coords(p.vertices_coords @ R.T + [5.0, -2.0, 1.0])
    a, b = develop(p), develop(q)
    assert a.root_face == b.root_face
    assert np.abs(a.pattern.vertices_coords - b.pattern.vertices_coords).max() <= 1e-9


def test_layout_error_does_not_grow_geometrically_with_depth():
    """20k vertices, ~300 BFS levels: the layout alone (before the polish) stays within
    1e-10 (placing each face from two already placed vertices instead made the error
    grow geometrically with the depth: 2e-5 at 50k vertices)."""
    creases = tuple(range(3, 200, 7))
    p, _ = pleated(n=200, m=100, creases=creases,
                   angles=tuple(np.resize([0.8, -1.1, 0.5], len(creases))))
    d = develop(p)
    assert d.layout_depth > 150
    assert d.layout_error < 1e-10 and d.isometry_error < 1e-12
    assert d.nit <= 1


def test_minimum_area_rectangle():
    """The sheet is turned to its smallest bounding rectangle (checked on a fine sweep)."""
    p, _ = pleated(seed=4)
    d = develop(p)
    P = d.pattern.vertices_coords[:, :2]
    P = P - P.mean(0)
    t = np.linspace(0, np.pi / 2, 20001)
    c, s = np.cos(t)[:, None], np.sin(t)[:, None]
    areas = np.ptp(P[:, 0] * c + P[:, 1] * s, axis=1) * np.ptp(-P[:, 0] * s + P[:, 1] * c,
                                                                 axis=1)
    assert np.prod(d.sheet_size) <= areas.min() * (1 + 1e-9)


# ============================================================================ solved
@pytest.mark.parametrize("name", ["saddle", "dome", "quad-saddle"])
def test_solved_examples_isometric_and_embedded(solved, name):
    p = solved[name]
    d = develop(p)
    assert d.success, d.message
    assert_isometric_ccw(p, d, 1e-9)
    assert d.overlapping_pairs.shape == (0, 2)
    # independent proof of non-overlap: CCW faces + a simple boundary => an embedding,
    # and then the boundary polygon's area is the sum of the face areas
    flat = d.pattern
    assert boundary_is_simple(flat)
    (loop,) = flat.boundary_loops
    x, y = flat.vertices_coords[loop, 0], flat.vertices_coords[loop, 1]
    polygon_area = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
    assert polygon_area == pytest.approx(flat.face_areas.sum(), rel=1e-12)
    # and by sampling: no point of the sheet is covered twice, and the union's area
    # (cells covered) matches the sum of the face areas to the grid's resolution: the
    # error is below (boundary length) x (cell size) / 2
    cov, cell = coverage(flat)
    assert cov.max() == 1
    perimeter = np.linalg.norm(np.diff(flat.vertices_coords[np.r_[loop, loop[0]], :2],
                                       axis=0), axis=1).sum()
    assert abs((cov > 0).sum() * cell - flat.face_areas.sum()) <= perimeter * np.sqrt(cell) / 2
    json.dumps(d.to_json())


# ============================================================================ overlap
def test_spiral_strip_overlap_is_reported():
    p, flat, total = cone_strip(beta=0.3, span=TWO_PI * 0.95)
    assert total > TWO_PI * 1.5                 # winds around one and a half times
    d = develop(p)
    assert d.status is DevelopStatus.OVERLAPPING and not d.success
    assert "overlaps itself" in d.message
    assert_isometric_ccw(p, d, 1e-12)           # still an exact, CCW development
    assert_rigid_image(flat, d.pattern.vertices_coords, 1e-10)
    pairs = d.overlapping_pairs
    assert pairs.shape[0] > 0 and (pairs[:, 0] < pairs[:, 1]).all()
    assert (d.overlap_depth > 0).all()
    # every point covered twice lies in two faces that form a reported pair
    P = d.pattern.vertices_coords[:, :2]
    T = P[d.pattern.faces_vertices]
    rng = np.random.default_rng(5)
    Q = P.min(0) + rng.random((20_000, 2)) * np.ptp(P, axis=0)

    def inside(q):
        a, b, c = T[:, 0], T[:, 1], T[:, 2]
        s = [((v[:, 0] - u[:, 0]) * (q[1] - u[:, 1]) - (v[:, 1] - u[:, 1]) * (q[0] - u[:, 0]))
             for u, v in ((a, b), (b, c), (c, a))]
        return np.flatnonzero((s[0] > 1e-9) & (s[1] > 1e-9) & (s[2] > 1e-9))
    reported = {tuple(r) for r in pairs.tolist()}
    doubles = 0
    for q in Q:
        faces = inside(q)
        if faces.size >= 2:
            doubles += 1
            for i in range(faces.size):
                for j in range(i + 1, faces.size):
                    assert (int(faces[i]), int(faces[j])) in reported
    assert doubles > 0
    # overlapping faces that share no vertex exist (one turn later in the spiral)
    Fv = d.pattern.faces_vertices
    shared = [len(set(Fv[i]) & set(Fv[j])) for i, j in pairs.tolist()]
    assert min(shared) == 0
    assert set(d.overlapping_faces.tolist()) == set(pairs.ravel().tolist())
    out = d.to_json()
    assert out["status"] == "overlapping" and out["success"] is False
    assert len(out["overlapping_pairs"]) == pairs.shape[0]


def test_fan_winding_past_a_full_turn_at_a_boundary_vertex():
    """A fan of 12 triangles around boundary vertex 0 whose flat angles sum past 2 pi:
    faces sharing vertex 0 overlap there (the wedge shortcut must not hide them)."""
    n = 13
    psi = np.linspace(0, TWO_PI * 0.9, n)
    b = np.where(np.arange(n) % 2 == 0, 0.5, -0.5)
    d = np.stack([np.cos(psi) * np.cos(b), np.sin(psi) * np.cos(b), np.sin(b)], 1)
    V = np.vstack([[0.0, 0.0, 0.0], d])
    F = np.array([[0, 1 + k, 2 + k] for k in range(n - 1)])
    p = Pattern.from_faces(V, F)
    total = np.arccos(np.einsum("ij,ij->i", d[:-1], d[1:])).sum()
    assert total > 2 * TWO_PI
    dev = develop(p)
    assert dev.status is DevelopStatus.OVERLAPPING
    assert_isometric_ccw(p, dev, 1e-12)
    # the wedge of face k at vertex 0 spans [phi_k, phi_k+1]: faces k < l overlap iff
    # their wedges overlap modulo 2 pi (all faces reach radius 1 along their rulings)
    phi = np.concatenate([[0], np.cumsum(np.arccos(np.einsum("ij,ij->i", d[:-1], d[1:])))])
    want = set()
    for k in range(n - 1):
        for l in range(k + 2, n - 1):             # k + 1 shares an edge with k
            for turns in range(1, 4):             # the fan winds about twice
                lo, hi = phi[l] - turns * TWO_PI, phi[l + 1] - turns * TWO_PI
                if min(hi, phi[k + 1]) - max(lo, phi[k]) > 1e-9:
                    want.add((k, l))
    assert want and {tuple(x) for x in dev.overlapping_pairs.tolist()} == want


def test_overlapping_pairs_touching_is_not_overlap():
    V = np.array([[0., 0], [2, 0], [0, 2], [1, 1], [3, 1], [1, 3]])
    assert overlapping_pairs(V, [[0, 1, 2], [3, 4, 5]])[0].shape == (0, 2)
    # two triangles sharing an edge segment but not by index: touching, not overlapping
    V2 = np.array([[0., 0], [1, 0], [0, 1], [1, 0], [0, 1], [1, 1]])
    assert overlapping_pairs(V2, [[0, 1, 2], [3, 5, 4]])[0].shape == (0, 2)
    # pushed across by 1e-6 of the edge: overlapping, depth = the push
    W = V.copy()
    W[3:] -= 1e-6
    pairs, depth = overlapping_pairs(W, [[0, 1, 2], [3, 4, 5]])
    assert pairs.tolist() == [[0, 1]]
    assert depth[0] == pytest.approx(1e-6 * np.sqrt(2), rel=1e-6)


# ============================================================================ refusals
def test_initial_estimate_is_refused_naming_vertices():
    from rigidfold.examples import example
    from rigidfold.tessellate import tessellate

    p = tessellate(example("saddle"), scale=0.8)
    res = np.abs(p.developability_residual)
    worst = int(p.interior_vertices[np.argmax(res)])
    with pytest.raises(InputError) as exc:
        develop(p)
    msg = str(exc.value)
    assert "not developable" in msg and f"vertex {worst} " in msg
    assert f"at {(res > 1e-6).sum()} of {res.size} interior vertices" in msg


def test_pyramid_is_refused():
    # a hexagonal fan with its centre lifted: angle sum < 2 pi at the centre (vertex 0)
    t = np.arange(6) * np.pi / 3
    V = np.vstack([[0, 0, 0.5], np.stack([np.cos(t), np.sin(t), np.zeros(6)], 1)])
    F = np.array([[0, 1 + k, 1 + (k + 1) % 6] for k in range(6)])
    p = Pattern.from_faces(V, F)
    with pytest.raises(InputError, match=r"vertex 0 \(\+"):
        develop(p)
    # within a loose tolerance it develops, but not isometrically
    d = develop(p, tol=DevelopTolerances(angle_sum=1.0))
    assert d.status is DevelopStatus.NOT_ISOMETRIC and "not isometric" in d.message


def test_nan_is_refused():
    p, _ = pleated()
    X = p.vertices_coords.copy()
    X[7, 1] = np.nan
    with pytest.raises(InputError, match=r"vertices_coords\[7\] is not finite"):
        develop(p.with_coords(X))


@pytest.mark.parametrize("case, words", [
    ("annulus", "2 boundary loops"),
    ("octahedron", "no boundary"),
    ("two pieces", "2 separate pieces"),
])
def test_not_a_disk_is_refused(case, words):
    if case == "annulus":
        p, _, _ = cone_strip(beta=0.0, span=TWO_PI, n_rulings=12, close=True)
    elif case == "octahedron":
        V = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1.]])
        F = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4],
             [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
        p = Pattern.from_faces(V, F)
    else:
        V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 0, 0], [6, 0, 0], [5, 1, 0]]
        p = Pattern.from_faces(V, [[0, 1, 2], [3, 4, 5]])
    with pytest.raises(InputError, match="not a disk") as exc:
        develop(p)
    assert words in str(exc.value)


def test_degenerate_face_and_unused_vertex_are_refused():
    p = Pattern.from_faces([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0]],
                           [[0, 1, 3], [1, 2, 3]])
    with pytest.raises(InputError, match=r"face 0 \[0, 1, 3\] is degenerate"):
        develop(p.with_coords([[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]]))
    q = Pattern.from_faces([[0, 0, 0], [1, 0, 0], [0, 1, 0], [9, 9, 9]], [[0, 1, 2]])
    with pytest.raises(InputError, match="vertex 3 belongs to no face"):
        develop(q)


def test_bad_tolerances_and_input():
    with pytest.raises(InputError, match="angle_sum"):
        DevelopTolerances(angle_sum=-1.0)
    with pytest.raises(InputError, match="max_iterations"):
        DevelopTolerances(max_iterations=-1)
    with pytest.raises(InputError, match="needs a Pattern"):
        develop(np.zeros((3, 3)))


# ============================================================================ degenerate
def test_one_face():
    p = Pattern.from_faces([[0, 0, 1], [0, 3, 1], [0, 0, 5]], [[0, 1, 2]])
    d = develop(p)
    assert d.success and d.angle_sum_residual == 0.0 and d.worst_vertex is None
    assert_isometric_ccw(p, d, 1e-15)
    # a 3-4-5 right triangle: its smallest rectangles are 4 x 3 (legs) and 5 x 2.4
    # (hypotenuse), both of area 12
    assert np.prod(d.sheet_size) == pytest.approx(12.0)
    assert d.sheet_size in (pytest.approx((4.0, 3.0)), pytest.approx((5.0, 2.4)))


def test_thin_triangles_and_boundary_only_strip():
    # a fan of needles: each triangle 1e-6 wide, no interior vertex
    n = 10
    t = np.linspace(0, 1e-5, n + 1)
    V = np.vstack([[0, 0, 0], np.stack([np.cos(t), np.sin(t), 0 * t], 1)])
    V = V @ rotation([1, 1, 0], 0.4).T
    F = np.array([[0, 1 + k, 2 + k] for k in range(n)])
    p = Pattern.from_faces(V, F)
    assert p.interior_vertices.size == 0
    d = develop(p)
    assert d.success, d.message
    assert_isometric_ccw(p, d, 1e-9)
    # a zigzag strip of triangles folded along every rung (boundary only)
    V, F = grid_triangles(8, 1)
    q, _ = pleated(n=8, m=1, creases=(2, 4, 6), angles=(2.0, -2.5, 1.0), jitter=0.0)
    d = develop(q)
    assert d.success, d.message
    assert_isometric_ccw(q, d, 1e-12)


def test_to_json_round_trips():
    p, _ = pleated()
    d = develop(p)
    out = json.loads(json.dumps(d.to_json()))
    assert out["status"] == "valid" and out["success"] is True
    assert out["isometry_error"] == d.isometry_error
    assert out["sheet_size"] == list(d.sheet_size) and out["unit"] == "mm"
    assert out["iterations"] == d.nit == len(d.history) - 1
    assert out["tolerances"]["isometry"] == 1e-9


def test_polish_repairs_a_perturbed_layout():
    """The Gauss-Newton polish reaches full precision from a perturbed start."""
    import importlib

    dev_mod = importlib.import_module("rigidfold.develop")  # the module, not the function

    p, flat = pleated(seed=6)
    L = p.edge_lengths
    ev = p.edges_vertices
    rng = np.random.default_rng(0)
    P0 = flat[:, :2] + 1e-4 * rng.standard_normal((p.n_vertices, 2))
    root = p.faces_vertices[0, :2]
    P0 = P0 - P0[root[0]]
    u = P0[root[1]] / np.linalg.norm(P0[root[1]])
    P0 = P0 @ np.array([[u[0], -u[1]], [u[1], u[0]]])      # b on the x axis
    P, history = dev_mod._polish(P0, ev, L, root, DevelopTolerances())
    errs = [h["isometry_error"] for h in history]
    assert errs[0] > 1e-5 and errs[-1] < 1e-13
    assert len(history) - 1 <= 6                           # quadratic convergence
