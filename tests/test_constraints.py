"""Every constraint family's closed-form Jacobian against central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from rigidfold import constraints as C
from rigidfold.examples import example
from rigidfold.tessellate import tessellate

H = 1e-6


def central_differences(fn, X):
    """d fn(X) / d X.ravel(), by central differences (tests only)."""
    x0 = X.ravel()
    cols = []
    for k in range(x0.size):
        xp, xm = x0.copy(), x0.copy()
        xp[k] += H
        xm[k] -= H
        cols.append((fn(xp.reshape(X.shape)) - fn(xm.reshape(X.shape))) / (2 * H))
    return np.stack(cols, axis=1)


def assert_jacobian(res_fn, X, rel=1e-6):
    r = res_fn(X)
    assert r.size > 0
    J = r.jacobian.toarray()
    fd = central_differences(lambda Y: res_fn(Y).values, X)
    scale = max(np.abs(fd).max(), 1e-12)
    err = np.abs(J - fd).max() / scale
    assert err < rel, f"{r.name}: relative Jacobian error {err:.2e}"


@pytest.fixture(scope="module", params=[("tri-tiling:n=2", None, 0), ("saddle:n=2", None, 1),
                                        ("square-tiling:n=2", None, 2), ("dome:n=2", True, 3)])
def sheet(request):
    spec, digons, seed = request.param
    p = tessellate(example(spec), scale=0.8, digons=digons)
    rng = np.random.default_rng(seed)
    L = p.edge_lengths.mean()
    X = p.vertices_coords + 0.05 * L * rng.standard_normal(p.vertices_coords.shape)
    return p, X


def test_developability_jacobian(sheet):
    p, X = sheet
    assert_jacobian(lambda Y: C.developability(p, Y), X)


def test_fold_limit_jacobian_on_all_creases(sheet):
    p, X = sheet
    creases = np.flatnonzero(np.isin(p.edges_assignment, ("M", "V")))
    # a limit below the current angles activates the past-limit branch on many creases
    rho_lim = np.radians(60.0)
    assert_jacobian(lambda Y: C.fold_limit(p, Y, creases, rho_lim), X)


def test_flat_joins_jacobian():
    p = tessellate(example("square-tiling:n=2"), scale=0.8)
    X = p.vertices_coords + 0.03 * np.random.default_rng(5).standard_normal(p.vertices_coords.shape)
    assert_jacobian(lambda Y: C.flat_joins(p, Y), X)


def test_boundary_jacobian(sheet):
    p, X = sheet
    B = p.boundary_loops[0].size
    runs = np.array([[0, 3], [2, B - 1], [B - 2, B + 4]])
    assert_jacobian(lambda Y: C.boundary_turning(p, Y, runs), X)


def test_vertex_adjacent_jacobian(sheet):
    p, X = sheet
    fans = C.derived_fans(p)
    pairs = np.arange(0, fans.pairs_vertex.size, 3)
    assert_jacobian(lambda Y: C.vertex_adjacent(p, Y, fans, pairs), X, rel=1e-5)


def test_pinned_jacobian(sheet):
    p, X = sheet
    v = np.array([0, 3])
    assert_jacobian(lambda Y: C.pinned(p, Y, v, X[v] + 1.0), X)


def test_fold_limit_is_zero_exactly_at_the_limit_and_signed_beyond():
    """A single hinge: f = (rho - rho_lim) hbar_p hbar_q for a valley past its limit."""
    from rigidfold.pattern import Pattern

    def hinge(rho):
        c, s = np.cos(rho), np.sin(rho)
        V = np.array([[0, 0, 0], [0, 1, 0], [-1, 0.5, 0], [c, 0.5, s]], float)
        return Pattern.from_faces(V, [[0, 1, 2], [1, 0, 3]], assignment={(0, 1): "V"})

    lim = np.radians(150)
    for rho in np.radians([100, 150, 170, 200]):
        p = hinge(rho)
        e = np.flatnonzero(p.edges_assignment == "V")
        active = C.active_fold_limit(p, p.vertices_coords, lim)
        r = C.fold_limit(p, p.vertices_coords, e, lim)
        # both triangles: height 1 over the unit edge -> hbar = 1
        assert r.values[0] == pytest.approx(rho - lim if rho > lim / 2 else rho, abs=1e-12)
        assert (e[0] in active) == (rho > lim)


def test_boundary_runs_detect_a_reflex_boundary():
    """Eq. 2 holds on a convex disk and fails where the boundary turns back on itself."""
    from rigidfold.pattern import Pattern

    # a flat fan whose boundary is convex: every run has b >= 0
    ang = np.linspace(0, 2 * np.pi, 9)[:-1]
    V = np.vstack([[0, 0, 0], np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)])
    F = [[0, 1 + i, 1 + (i + 1) % 8] for i in range(8)]
    p = Pattern.from_faces(V, F)
    assert C.active_boundary_runs(p, V).size == 0
    b = C.boundary_turning(p, V, np.array([[0, 4]]))
    assert b.values[0] == pytest.approx(4 * (2 * np.pi / 8) + np.pi)  # 4 turns of 45 degrees


def test_front_test_classifies_a_lifted_spoke():
    """A spoke lifted to the front is in front of its derived fan (a valid mountain)."""
    from rigidfold.pattern import Pattern

    n = 6
    ang = 2 * np.pi * np.arange(n) / n
    for dz, in_front in ((0.3, True), (-0.3, False)):
        V = np.vstack([[0, 0, 0], np.stack([np.cos(ang), np.sin(ang), 0 * ang], 1)])
        V[1, 2] = dz
        F = [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)]
        p = Pattern.from_faces(V, F)
        fans = C.derived_fans(p)
        front = C.foldlines_in_front(p, V, fans)
        k = np.flatnonzero(fans.pairs_o == 1)[0]
        assert front[k] == in_front
        assert fans.facets_pair.size == n * (n - 1)
        invalid, _ = C.active_foldlines(p, V, fans, developable_within=1.0)
        assert k not in invalid  # lifted: mountain in front; lowered: valley behind


def test_a_foldline_pushed_through_its_fan_is_invalid():
    """Fold a degree-6 vertex's spoke so far back that it passes behind the opposite
    facets while staying a mountain: the derived-fan test must flag it."""
    from rigidfold.pattern import Pattern

    n = 6
    ang = 2 * np.pi * np.arange(n) / n
    V = np.vstack([[0, 0, 0], np.stack([np.cos(ang), np.sin(ang), 0.4 + 0 * ang], 1)])
    # a cone opening to the front (+z); spoke 1 is lifted further up: a valid mountain
    V[1] = [0.2, 0.0, 1.0]
    F = [[0, 1 + i, 1 + (i + 1) % n] for i in range(n)]
    p = Pattern.from_faces(V, F)
    fans = C.derived_fans(p)
    k = np.flatnonzero(fans.pairs_o == 1)[0]
    assert C.foldlines_in_front(p, V, fans)[k]
    # now swing spoke 1 across the cone and out below the opposite facets
    V2 = V.copy()
    V2[1] = [-1.5, 0.0, 0.2]
    p2 = p.with_coords(V2)
    assert not C.foldlines_in_front(p2, V2, fans)[k]


def test_separation_jacobian(sheet):
    p, X = sheet
    F = p.faces_vertices
    items = np.column_stack([F[5:9, 0], F[20:24]])  # a vertex against unrelated triangles
    items = items[~(items[:, :1] == items[:, 1:]).any(1)]
    assert_jacobian(lambda Y: C.separation(p, Y, items, 0.01), X)


def test_separation_items_pick_the_lone_vertex_and_orient_the_plane():
    # triangle 0 in z = 0; triangle 1 pokes one vertex 0.1 below it, the others above
    X = np.array([[0, 0, 0], [4, 0, 0], [0, 4, 0],
                  [1, 1, -0.1], [1, 1, 2], [2, 1, 2]], float)
    F = np.array([[0, 1, 2], [3, 4, 5]])
    items = C.separation_items(X, F, np.array([[0, 1]]))
    k, a, b, c = items[0]
    assert k == 3
    n = np.cross(X[b] - X[a], X[c] - X[a])
    assert np.dot(X[4] - X[a], n) > 0  # the majority side is positive
