"""Tests of rigidfold.intersect: contact between the faces of one sheet.

Expected values are derived from the geometry in comments. The cross-check against an
independent reference uses exact integer orientation predicates on generic random pairs.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from hypothesis import assume, given, settings, strategies as st

from rigidfold.errors import InputError
from rigidfold.intersect import (DEFAULT_EPS, ContactKind, Contacts, candidate_pairs,
                                 classify_pairs, find_intersections, shared_vertex_counts)
from rigidfold.pattern import Pattern

from conftest import grid_triangles

PEN, TOUCH, COPLANAR, THROUGH = (ContactKind.PENETRATING, ContactKind.TOUCHING,
                                 ContactKind.COPLANAR_OVERLAP, ContactKind.FOLDED_THROUGH)


# ============================================================================ helpers
class Verdict(NamedTuple):
    kind: ContactKind | None     # None: separate
    shared: int
    depth: float


def weld(A, B):
    """Coordinates and faces of two triangles; identical points become one vertex."""
    P = np.vstack([A, B]).astype(float)
    V, inv = np.unique(P, axis=0, return_inverse=True)
    return V, inv.reshape(2, 3)


def verdict(V, F, eps=DEFAULT_EPS) -> Verdict:
    c = classify_pairs(V, F, [[0, 1]], eps=eps)
    assert c.degenerate.shape == (0, 2)
    s = int(shared_vertex_counts(F, [[0, 1]])[0])
    if len(c) == 0:
        return Verdict(None, s, 0.0)
    assert len(c) == 1 and c.pairs.tolist() == [[0, 1]] and c.shared[0] == s
    return Verdict(ContactKind(int(c.kind[0])), s, float(c.depth[0]))


def two(A, B, *, welded=True) -> Verdict:
    if welded:
        return verdict(*weld(A, B))
    return verdict(np.vstack([A, B]).astype(float), np.arange(6).reshape(2, 3))


def rotation(q) -> np.ndarray:
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def max_sine(T) -> float:
    """Largest sine of a corner angle: 0 for a collinear triangle."""
    T = np.asarray(T, float)
    best = 0.0
    for k in range(3):
        a, b = T[(k + 1) % 3] - T[k], T[(k + 2) % 3] - T[k]
        la, lb = np.linalg.norm(a), np.linalg.norm(b)
        if la > 0 and lb > 0:
            best = max(best, np.linalg.norm(np.cross(a, b)) / (la * lb))
    return best


def pair_length(V, F) -> float:
    T = V[F]
    return float(np.linalg.norm(np.roll(T, -1, axis=1) - T, axis=2).max())


def unit_normal(T) -> np.ndarray:
    n = np.cross(T[1] - T[0], T[2] - T[0])
    return n / np.linalg.norm(n)


T1 = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0]], float)   # in z = 0, legs 4


# ============================================================================ hand-made cases
def test_chain_link_penetrates():
    # A in the plane y = 0, B in x = 0: each passes through the other's interior.
    A = [[-1, 0, -1], [1, 0, -1], [0, 0, 1]]
    B = [[0, -1, 0.2], [0, 1, 0.2], [0, 0, -2]]
    v = two(A, B)
    # on the line x = y = 0: A covers z in [-1, 1], B covers z in [-2, 0.2]; overlap 1.2.
    # A's vertices are at x = -1, 1, 0 from B's plane, B's at y = -1, 1, 0 from A's:
    # both straddle by min(1, 1) = 1, so depth = min(1.2, 1, 1).
    assert v == (PEN, 0, pytest.approx(min(1.2, 1.0, 1.0)))


def test_vertex_on_the_face_interior_touches_and_flips_with_a_push():
    B = np.array([[1, 1, 0], [2, 1, 1], [1, 2, 1]], float)   # apex on T1's interior
    assert two(T1, B) == (TOUCH, 0, 0.0)
    h = 1e-3
    # pushed through by h along -z: B straddles z = 0 by h (its apex), T1 straddles
    # B's plane by much more, and the crossing segment is longer than h here.
    assert two(T1, B - [0, 0, h]) == (PEN, 0, pytest.approx(h))
    assert two(T1, B + [0, 0, h]).kind is None


def test_an_edge_lying_in_the_face_touches():
    assert two(T1, [[1, 1, 0], [2, 1, 0], [1.5, 1, 1]]) == (TOUCH, 0, 0.0)
    # the same edge lying on T1's boundary edge y = 0
    assert two(T1, [[1, 0, 0], [2, 0, 0], [1.5, 0, 1]]) == (TOUCH, 0, 0.0)


def test_parallel_planes_are_separate():
    assert two(T1, T1 + [0, 0, 1]).kind is None
    assert two(T1, T1 + [0, 0, 1e-6]).kind is None          # 1e-6 >> tol = 4e-9


def test_coplanar_overlap_has_the_in_plane_separation_depth():
    v = two(T1, T1 + [1, 1, 0])
    # separating axes: along x and y the projections overlap by 4 - 1 = 3; along the
    # hypotenuse normal (1, 1)/sqrt2, T1 spans x + y in [0, 4] and the shifted copy
    # [2, 6], i.e. [0, 4/sqrt2] and [2/sqrt2, 6/sqrt2]: overlap 2/sqrt2 = sqrt2, the minimum.
    assert v == (COPLANAR, 0, pytest.approx(np.sqrt(2.0)))


def test_coplanar_touching_at_an_edge():
    mirror = T1 * [1, -1, 1]                                # T1 reflected across y = 0
    assert two(T1, mirror, welded=False) == (TOUCH, 0, 0.0)
    assert two(T1, mirror) == (None, 2, 0.0)                # welded: just the shared edge
    assert two(T1, [[1, 0, 0], [3, 0, 0], [2, -1, 0]]) == (TOUCH, 0, 0.0)  # part of an edge
    # corner on corner, coplanar, not shared by index: a point contact
    assert two(T1, [[4, 0, 0], [5, 0, 0], [5, 1, 0]], welded=False) == (TOUCH, 0, 0.0)


def test_vertex_adjacent_pairs():
    A = [[0, 0, 0], [2, 0, 0], [0, 2, 0]]
    # B lies in the plane x = y and reaches into A: on the line x = y, z = 0 both cut
    # [0, sqrt2] from the shared vertex (A to its hypotenuse, B to the midpoint (1, 1, 0)
    # of its far edge); A's far vertices are 2/sqrt2 = sqrt2 from B's plane, B's are 1
    # from A's: depth = min(sqrt2, sqrt2, 1).
    assert two(A, [[0, 0, 0], [1, 1, 1], [1, 1, -1]]) == (PEN, 1, pytest.approx(1.0))
    # the same plane on the other side of the shared vertex: meet only there
    assert two(A, [[0, 0, 0], [-1, -1, 1], [-1, -1, -1]]) == (None, 1, 0.0)
    # above A, touching its plane only at the shared vertex
    assert two(A, [[0, 0, 0], [1, 0, 1], [0, 1, 1]]) == (None, 1, 0.0)
    # an edge from the shared vertex lying on A's face: touching beyond the vertex
    assert two(A, [[0, 0, 0], [1, 1, 0], [0.5, 0.5, 1]]) == (TOUCH, 1, 0.0)
    # coplanar fan neighbours (sectors meet along no ray) and overlapping sectors
    assert two(A, [[0, 0, 0], [-1, 2, 0], [-2, 0, 0]]) == (None, 1, 0.0)
    assert two(A, [[0, 0, 0], [2, 2, 0], [-2, 2, 0]]).kind is COPLANAR
    # coplanar, leaving the shared vertex along a common ray (shorter edge): touching
    assert two(A, [[0, 0, 0], [1, 0, 0], [0, -1, 0]]) == (TOUCH, 1, 0.0)


def test_edge_adjacent_pairs_only_meet_when_folded_flat_onto_each_other():
    A = [[0, 0, 0], [1, 0, 0], [0, 1, 0]]
    for rho in np.linspace(-0.99 * np.pi, 0.99 * np.pi, 13):
        B = [[0, 0, 0], [0, 1, 0], [-np.cos(rho), 0, np.sin(rho)]]
        assert two(A, B) == (None, 2, 0.0)
    # folded flat (rho = pi): B lies on A
    v = two(A, [[0, 0, 0], [0, 1, 0], [0.5, 0, 0]])
    assert v.kind is COPLANAR and v.shared == 2


def test_thin_sliver_crossing():
    w = 1e-4     # sliver width; its corner at (1, 1, 1) is a right angle, not degenerate
    B = [[1, 1, -1], [1 + w, 1, 1], [1, 1, 1]]
    # B meets z = 0 in the segment x in [1, 1 + w/2] (its slanted edge at mid-height),
    # inside T1, which covers x in [0, 3] on the line y = 1: depth = overlap = w/2.
    assert two(T1, B) == (PEN, 0, pytest.approx(w / 2, rel=1e-9))
    assert two(T1, np.array(B) + [0, 0, 1.5]).kind is None


def test_include_adjacent_false_skips_vertex_adjacent_pairs():
    A = [[0, 0, 0], [2, 0, 0], [0, 2, 0]]
    V, F = weld(A, [[0, 0, 0], [1, 1, 1], [1, 1, -1]])       # penetrating, sharing (0,0,0)
    assert find_intersections(V, F).penetrating.tolist() == [[0, 1]]
    assert len(find_intersections(V, F, include_adjacent=False)) == 0


def test_empty_and_single_face_sheets():
    for F in (np.empty((0, 3), int), np.array([[0, 1, 2]])):
        c = find_intersections(T1, F)
        assert len(c) == 0 and c.pairs.shape == (0, 2) and c.degenerate.shape == (0, 2)
    assert len(classify_pairs(T1, [[0, 1, 2]], np.empty((0, 2), int))) == 0


def test_degenerate_faces_are_reported_not_classified():
    V = np.vstack([T1, [[1, 1, -1], [1, 1, 1], [1, 1, 1]]])   # zero-area needle
    c = classify_pairs(V, np.arange(6).reshape(2, 3), [[1, 0]])
    assert len(c) == 0 and c.degenerate.tolist() == [[0, 1]]


def test_coincident_but_distinct_vertices_touch():
    # a cut: same position, different indices -> a geometric point contact, not a crossing
    A = [[0, 0, 0], [2, 0, 0], [0, 2, 0]]
    B = [[0, 0, 0], [-1, 0, 1], [0, -1, 1]]
    assert two(A, B, welded=False) == (TOUCH, 0, 0.0)
    assert two(A, B) == (None, 1, 0.0)


def test_input_errors_name_the_input():
    V, F = weld(T1, T1 + 1)
    with pytest.raises(InputError, match=r"pairs\[0\] = \[0, 2\] refers to a face"):
        classify_pairs(V, F, [[0, 2]])
    with pytest.raises(InputError, match="with itself"):
        classify_pairs(V, F, [[1, 1]])
    with pytest.raises(InputError, match=r"faces\[1\]"):
        candidate_pairs(V, [[0, 1, 2], [0, 1, 9]])
    with pytest.raises(InputError, match="eps must be"):
        find_intersections(V, F, eps=0.0)
    with pytest.raises(InputError, match="required"):
        find_intersections(V)
    with pytest.raises(InputError, match="not finite"):
        candidate_pairs(np.vstack([V, [np.nan, 0, 0]]), F)


def test_contacts_is_frozen_and_sorted():
    V = np.vstack([T1, T1 + [1, 1, 0], T1 + [0.5, 0.5, 0]])
    F = np.arange(9).reshape(3, 3)
    c = classify_pairs(V, F, [[2, 1], [1, 0], [2, 0]])
    assert c.pairs.tolist() == [[0, 1], [0, 2], [1, 2]]
    assert (c.kind == COPLANAR).all() and c.counts()["COPLANAR_OVERLAP"] == 3
    assert isinstance(c, Contacts) and not c.collides
    with pytest.raises(ValueError):
        c.depth[0] = 1.0
    with pytest.raises(AttributeError):
        c.eps = 1.0


# ============================================================================ invariances
@st.composite
def pair_of_triangles(draw):
    """Two well-shaped triangles: uniform (generic), on a coarse integer grid or on an
    integer grid in one plane (exact coincidences: touching, edges on faces, coplanar
    overlap and touching); optionally sharing vertex 0."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    mode = draw(st.sampled_from(["uniform", "grid", "plane", "contact"]))
    if mode == "uniform":
        P = rng.uniform(-1, 1, (6, 3))
    else:
        P = rng.integers(-2, 3, size=(6, 3)).astype(float)
        if mode == "plane":
            P[:, 2] = 0.0
    share = draw(st.booleans())
    if share:
        P[3] = P[0]
    if mode == "contact":        # a vertex of B on an edge midpoint or the centroid of A
        P[4 if share else 3] = (P[0] + P[1]) / 2 if rng.random() < 0.5 else P[:3].mean(0)
    A, B = P[:3], P[3:]
    assume(max_sine(A) > 0.05 and max_sine(B) > 0.05)
    return weld(A, B)


@st.composite
def similarity(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    q = rng.standard_normal(4)
    scale = 10.0 ** rng.uniform(-3, 3)
    shift = rng.uniform(-10, 10, 3) * scale
    return rotation(q), scale, shift


def same(v: Verdict, w: Verdict, scale: float = 1.0, L: float = 1.0) -> bool:
    return (v.kind == w.kind and v.shared == w.shared
            and w.depth == pytest.approx(v.depth * scale, rel=1e-7, abs=1e-12 * L * scale))


@given(pair_of_triangles(), similarity())
@settings(max_examples=150, deadline=None)
def test_verdict_is_invariant_under_similarity_swap_and_relabelling(pair, sim):
    V, F = pair
    R, s, t = sim
    L = pair_length(V, F)
    v = verdict(V, F)
    assert same(v, verdict(V @ R.T * s + t, F), s, L)
    assert same(v, verdict(V, F[::-1]), 1.0, L)                        # swap
    assert same(v, verdict(V, np.roll(F, 1, axis=1)), 1.0, L)
    assert same(v, verdict(V, np.stack([np.roll(F[0], 1), np.roll(F[1], 2)])), 1.0, L)
    assert same(v, verdict(V, F[:, ::-1]), 1.0, L)                     # orientation


@st.composite
def vertex_on_face(draw):
    """T1 uniform; T2 has its apex at an interior point of T1 and the rest above it."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    A = rng.uniform(-1, 1, (3, 3))
    assume(max_sine(A) > 0.2)
    w = rng.dirichlet([2, 2, 2])
    assume(w.min() > 0.15)
    x = w @ A
    n = unit_normal(A)
    e1 = A[1] - A[0]
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    others = [x + n * rng.uniform(0.2, 1) + e1 * rng.uniform(-1, 1) + e2 * rng.uniform(-1, 1)
              for _ in range(2)]
    B = np.array([x, *others])
    assume(max_sine(B) > 0.2)
    return A, B, n


@given(vertex_on_face())
@settings(max_examples=100, deadline=None)
def test_a_push_along_the_normal_flips_touching_to_penetrating_or_separate(case):
    A, B, n = case
    V = np.vstack([A, B])
    F = np.arange(6).reshape(2, 3)
    L = pair_length(V, F)
    tol = DEFAULT_EPS * L
    assert verdict(V, F) == (TOUCH, 0, 0.0)
    for tiny in (0.01 * tol, -0.01 * tol):                  # below the tolerance: no change
        assert verdict(V + np.r_[np.zeros((3, 3)), np.tile(n * tiny, (3, 1))], F).kind is TOUCH
    h = 1e-5 * L
    away = verdict(V + np.r_[np.zeros((3, 3)), np.tile(n * h, (3, 1))], F)
    into = verdict(V + np.r_[np.zeros((3, 3)), np.tile(-n * h, (3, 1))], F)
    assert away.kind is None
    # the apex reaches h below A's plane, so B's straddle and hence depth is at most h
    assert into.kind is PEN and 0 < into.depth <= h * (1 + 1e-9)


@st.composite
def coplanar_overlapping(draw):
    """Two triangles in one random plane, the second around the first's centroid."""
    rng = np.random.default_rng(draw(st.integers(0, 2 ** 32 - 1)))
    a2 = rng.uniform(-1, 1, (3, 2))
    (ux, uy), (vx, vy) = a2[1] - a2[0], a2[2] - a2[0]
    area = 0.5 * abs(ux * vy - uy * vx)
    assume(area > 0.05)
    c = a2.mean(0)
    ang = rng.uniform(0, 2 * np.pi) + np.array([0, 2, 4]) * np.pi / 3 + rng.uniform(-.4, .4, 3)
    b2 = c + rng.uniform(0.3, 1.0, 3)[:, None] * np.stack([np.cos(ang), np.sin(ang)], 1)
    R = rotation(rng.standard_normal(4))
    shift = rng.uniform(-5, 5, 3)
    lift = lambda p: np.c_[p, np.zeros(3)] @ R.T + shift  # noqa: E731
    return lift(a2), lift(b2), R[:, 2]


@given(coplanar_overlapping())
@settings(max_examples=100, deadline=None)
def test_stacked_layers_separate_when_pulled_apart_along_the_normal(case):
    A, B, n = case
    V = np.vstack([A, B])
    F = np.arange(6).reshape(2, 3)
    L = pair_length(V, F)
    v = verdict(V, F)
    assert v.kind is COPLANAR and v.depth > 0.01 * L
    shift = lambda d: V + np.r_[np.zeros((3, 3)), np.tile(n * d, (3, 1))]  # noqa: E731
    assert verdict(shift(0.01 * DEFAULT_EPS * L), F).kind is COPLANAR
    assert verdict(shift(1e-6 * L), F).kind is None
    assert verdict(shift(-1e-6 * L), F).kind is None


# ============================================================================ reference
def orient(a, b, c, d) -> int:
    """Exact sign of det[b - a, c - a, d - a] for integer points (Python ints)."""
    b0, b1, b2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    c0, c1, c2 = c[0] - a[0], c[1] - a[1], c[2] - a[2]
    d0, d1, d2 = d[0] - a[0], d[1] - a[1], d[2] - a[2]
    det = b0 * (c1 * d2 - c2 * d1) - b1 * (c0 * d2 - c2 * d0) + b2 * (c0 * d1 - c1 * d0)
    return (det > 0) - (det < 0)


def segment_crosses_interior(p, q, a, b, c) -> bool:
    """Segment pq meets the open triangle abc at a point interior to both (strictly)."""
    if orient(a, b, c, p) * orient(a, b, c, q) >= 0:
        return False
    s = (orient(p, q, a, b), orient(p, q, b, c), orient(p, q, c, a))
    return s[0] == s[1] == s[2] != 0


def reference_penetrates(A, B) -> bool:
    """Generic position: two triangles cross iff an edge of one crosses the other."""
    for S, T in ((A, B), (B, A)):
        for k in range(3):
            if segment_crosses_interior(S[k], S[(k + 1) % 3], *T):
                return True
    return False


@pytest.mark.parametrize("shared", [0, 1])
def test_agrees_with_an_edge_crossing_reference_on_generic_random_pairs(shared):
    rng = np.random.default_rng(20240601 + shared)
    n = 2000
    P = rng.integers(0, 1 << 20, size=(n, 6, 3))          # exact in float64 and in int
    if shared:
        P[:, 3] = P[:, 0]
    V = P.reshape(-1, 3).astype(float)
    F = np.arange(6 * n).reshape(-1, 3)
    if shared:                                            # weld vertex 3 onto vertex 0
        F[1::2, 0] = F[0::2, 0]
    pairs = np.stack([np.arange(0, 2 * n, 2), np.arange(1, 2 * n, 2)], 1)
    c = classify_pairs(V, F, pairs)
    assert c.degenerate.size == 0
    got = np.zeros(n, dtype=bool)
    got[c.pairs[c.kind == PEN, 0] // 2] = True
    # generic position: nothing merely touches or lies coplanar
    assert (c.kind == PEN).all() and (c.shared == shared).all()
    ref = np.array([reference_penetrates([tuple(map(int, v)) for v in p[:3]],
                                         [tuple(map(int, v)) for v in p[3:]]) for p in P])
    assert 0.1 * n < ref.sum() < 0.9 * n                 # both answers well represented
    assert np.array_equal(got, ref)


# ============================================================================ broad phase
def brute_force_pairs(V, F, pad=0.0):
    T = V[F]
    lo, hi = T.min(1) - pad, T.max(1) + pad
    ok = ((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :])).all(2)
    i, j = np.nonzero(np.triu(ok, 1))
    return np.stack([i, j], 1)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("pad", [0.0, 0.3])
def test_candidate_pairs_equal_brute_force_on_triangle_soups(seed, pad):
    rng = np.random.default_rng(seed)
    n = 300
    centre = rng.uniform(0, 10, (n, 1, 3)) * [1, 1, rng.uniform(0.01, 1)]
    size = rng.lognormal(-1, 0.7, (n, 1, 1))
    size[: seed % 3 * 4] = 6.0                 # a few huge triangles spanning many strips
    V = (centre + size * rng.standard_normal((n, 3, 3))).reshape(-1, 3)
    F = np.arange(3 * n).reshape(-1, 3)
    got = candidate_pairs(V, F, pad=pad)
    assert np.array_equal(got, brute_force_pairs(V, F, pad))


def test_candidate_pairs_on_ties_and_flat_sheets():
    V, F = grid_triangles(7, 5)                            # zero-thickness boxes, many ties
    assert np.array_equal(candidate_pairs(V, F), brute_force_pairs(V, F))
    Vs = np.tile(T1, (40, 1))                              # 40 identical boxes
    Fs = np.arange(120).reshape(-1, 3)
    assert candidate_pairs(Vs, Fs).shape == (40 * 39 // 2, 2)
    assert candidate_pairs(T1, [[0, 1, 2]]).shape == (0, 2)


# ============================================================================ folded sheets
N_COLS, N_ROWS, FOLD_X = 8, 5, 4          # grid of 8 x 5 unit squares, creased at x = 4


def cell_faces(i, j):
    """The two faces of grid cell (column i, row j): lower (a, b, c), upper (a, c, d)."""
    k = j * N_COLS + i
    return k, N_COLS * N_ROWS + k


def fold_line_assignment(V, letter="V"):
    on = np.flatnonzero(np.isclose(V[:, 0], FOLD_X) & np.isclose(V[:, 2], 0))
    on = on[np.argsort(V[on, 1])]
    return {(int(a), int(b)): letter for a, b in zip(on[:-1], on[1:])}


def rotate_right_half(V, phi):
    """Rotate the part x > FOLD_X about the line x = FOLD_X, z = 0 by phi (valley > 0)."""
    V = V.copy()
    r = V[:, 0] > FOLD_X + 1e-12
    s = V[r, 0] - FOLD_X
    V[r, 0] = FOLD_X + s * np.cos(phi)
    V[r, 2] = V[r, 2] + s * np.sin(phi)
    return V


def test_a_flat_grid_has_no_contacts():
    V, F = grid_triangles(N_COLS, N_ROWS)
    c = find_intersections(Pattern.from_faces(V, F))
    assert len(c) == 0 and c.degenerate.size == 0


def test_a_grid_folded_flat_in_half_stacks_without_penetrating():
    V, F = grid_triangles(N_COLS, N_ROWS)
    pattern = Pattern.from_faces(V, F, assignment=fold_line_assignment(V))
    X = V.copy()
    X[X[:, 0] > FOLD_X, 0] = 2 * FOLD_X - X[X[:, 0] > FOLD_X, 0]   # reflect: layers stack
    c = find_intersections(pattern.with_coords(X))
    assert not c.collides and len(c.penetrating) == 0
    # cell (i, j) lies on its mirror (2 FOLD_X - 1 - i, j). The diagonal and the mirrored
    # (anti-)diagonal cut the square into four quarters; each of the two triangles of a
    # side holds two quarters, one shared with each triangle of the other side: all four
    # cross pairs overlap, each by a quarter square. Edge-adjacent pairs (the two faces
    # on the crease) are not tested.
    expect = set()
    for i in range(FOLD_X):
        for j in range(N_ROWS):
            for f in cell_faces(i, j):
                for g in cell_faces(2 * FOLD_X - 1 - i, j):
                    if shared_vertex_counts(F, [[f, g]])[0] < 2:
                        expect.add((min(f, g), max(f, g)))
    got = c.of_kind(COPLANAR)
    assert set(map(tuple, got.pairs.tolist())) == expect
    assert len(expect) == 4 * FOLD_X * N_ROWS - N_ROWS
    # separation depth of two right triangles of a unit square with crossed diagonals:
    # along either diagonal's normal they overlap by half the diagonal, 1/sqrt2 (the
    # axis-aligned overlaps are 1).
    assert got.depth == pytest.approx(np.full(len(expect), 1 / np.sqrt(2)))
    assert set(c.kind.tolist()) <= {int(COPLANAR), int(TOUCH)}


@pytest.mark.parametrize("letter, sign", [("V", 1.0), ("M", -1.0)])
@pytest.mark.parametrize("phi_deg", [170.0, 190.0])
def test_folding_one_straight_crease_past_180_is_seen_only_by_the_crease(phi_deg, letter, sign):
    V, F = grid_triangles(N_COLS, N_ROWS)
    pattern = Pattern.from_faces(V, F, assignment=fold_line_assignment(V, letter))
    phi = sign * np.radians(phi_deg)          # valleys turn the flap up, mountains down
    folded = pattern.with_coords(rotate_right_half(V, phi))
    crease = np.flatnonzero(folded.edges_assignment == letter)
    # the measured fold angle is phi wrapped to [-pi, pi]: +-170 deg, or -+170 deg at 190
    assert folded.fold_angles[crease] == pytest.approx(np.full(N_ROWS, np.angle(np.exp(1j * phi))))
    # two half-planes meeting on a line never intersect beyond it, whatever the angle:
    # geometry alone finds nothing (the flap at 190 deg looks like a 170 deg mountain)
    assert len(find_intersections(folded.vertices_coords, F)) == 0
    c = find_intersections(folded)
    if phi_deg < 180:
        assert len(c) == 0
    else:
        # the crease is cropped to +-190 deg, 10 deg past pi; both faces on the crease have
        # height 1 over it, so the apex has gone sin(10 deg) through the other's plane
        assert set(c.kind.tolist()) == {int(THROUGH)} and c.collides
        assert (c.shared == 2).all()
        assert c.pairs.tolist() == sorted(np.sort(folded.edges_faces[crease], 1).tolist())
        assert c.depth == pytest.approx(np.full(N_ROWS, np.sin(np.radians(10.0))))


DROOP = 0.06      # the left half sags: z = -DROOP * s^2, s the distance to the crease


def drooping_sheet(phi):
    V, F = grid_triangles(N_COLS, N_ROWS)
    V = V.copy()
    left = V[:, 0] < FOLD_X
    V[left, 2] = -DROOP * (FOLD_X - V[left, 0]) ** 2
    return rotate_right_half(V, phi), F


def test_a_flap_pushed_past_180_cuts_through_a_sagging_sheet():
    psi = np.radians(10.0)                         # how far past (or short of) 180 deg
    X, F = drooping_sheet(np.pi - psi)
    # at 170 deg the flat flap stays above z = 0 and the sagging half below: nothing
    assert len(find_intersections(X, F)) == 0
    X, F = drooping_sheet(np.pi + psi)
    c = find_intersections(X, F)
    # at 190 deg the flap is the half-plane z = -s tan(psi) (s = distance from the crease,
    # measured leftwards). The sagging half is meshed by chords: in column s in [k, k+1]
    # z = -DROOP (k^2 + (s - k)(2k + 1)). They cross where the two are equal.
    for k in range(FOLD_X):
        s_cut = DROOP * (k * k - k * (2 * k + 1)) / (np.tan(psi) - DROOP * (2 * k + 1))
        if k < s_cut <= k + 1:          # (k = 0 gives the crease itself, s = 0)
            break
    r_cut = s_cut / np.cos(psi)                    # the same line, on the flap
    x_left, x_right = FOLD_X - s_cut, FOLD_X + r_cut    # in flat grid coordinates
    iL, iR = int(np.floor(x_left)), int(np.floor(x_right))
    fL, fR = x_left - iL, x_right - iR
    # On the line x = const, cell (i, j)'s lower face covers y in [j, j + f] and its upper
    # face [j + f, j + 1] (f the fraction of the cell): faces cross where those spans of a
    # left face and a right face overlap with positive length.
    spans = lambda i, j, f: {cell_faces(i, j)[0]: (j, j + f),           # noqa: E731
                             cell_faces(i, j)[1]: (j + f, j + 1)}
    expect = set()
    for j in range(N_ROWS):
        for jj in range(N_ROWS):
            for f, (a0, a1) in spans(iL, j, fL).items():
                for g, (b0, b1) in spans(iR, jj, fR).items():
                    if min(a1, b1) - max(a0, b0) > 1e-9:
                        expect.add((min(f, g), max(f, g)))
    assert set(map(tuple, c.penetrating.tolist())) == expect
    assert len(expect) == 3 * N_ROWS and c.collides
    assert (c.depth[c.kind == PEN] > 0).all()
    assert set(c.kind.tolist()) <= {int(PEN), int(TOUCH)}
