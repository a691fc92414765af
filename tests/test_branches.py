"""rigidfold.branches: the second-order conditions at the flat state and directions on
their cone, checked against the loop closures themselves and against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rigidfold.branches import _slots, cone_direction, second_order_forms
from rigidfold.linkage import linkage

from test_kinematics import crease_signs, degree4_vertex, miura
from test_motion import DEG4, _kappas, _waterbomb6


def _first_order_basis(L) -> np.ndarray:
    """Null space of J(0) (the in-plane rows), dense."""
    _, C, _ = L.evaluate(np.zeros(L.pattern.n_edges))
    _, s, Vt = np.linalg.svd(C.toarray())
    rank = int((s > 1e-10 * s[0]).sum())
    return Vt[rank:].T


@pytest.mark.parametrize("build", [lambda: degree4_vertex(*DEG4),
                                   lambda: _waterbomb6("VMMVMM"),
                                   lambda: miura(3, 3, gamma_deg=70.0)])
def test_second_order_forms_are_the_loop_residual_at_second_order(build):
    """For a first-order motion a, the residual at s a is s² q_v(a) along the normal and
    O(s³) in the plane (the BCH derivation in the module notes), checked against the
    linkage's own loop products at two step sizes."""
    p = build()
    L = linkage(p, held="J")
    N = _first_order_basis(L)
    H = second_order_forms(L)
    rng = np.random.default_rng(3)
    for _ in range(3):
        a = N @ rng.standard_normal(N.shape[1])
        a /= np.linalg.norm(a)
        av = _slots(L, a)
        q = 0.5 * np.einsum("vk,vkj,vj->v", av, H, av)
        for s in (1e-3, 1e-4):
            rho = np.zeros(p.n_edges)
            rho[L.free_edges] = s * a
            r = L.residual(rho).reshape(-1, 3)
            np.testing.assert_allclose(r[:, 2] / s**2, q, atol=5 * s)
            assert np.abs(r[:, :2]).max() <= 5 * s**3


def test_cone_direction_of_a_degree4_vertex_is_the_closed_form_tangent():
    """Mode A's tangent: c1 = c3, c2 = -c4 = kA c1 (tan(sigma/2) = kA tan(rho/2) to first
    order); on the cone the residual at s a is O(s³), off it O(s²)."""
    p = degree4_vertex(*DEG4, "VMVV")
    L = linkage(p, held="J")
    signs = crease_signs(p)[L.free_edges]
    kA, _ = _kappas(*DEG4)
    N = _first_order_basis(L)
    start = N @ (N.T @ (signs * math.pi))
    c = cone_direction(L, start, signs)
    assert c.success, c.message
    a = c.direction
    ring = L.columns[L.ring_edges[0]]
    c1, c2, c3, c4 = a[ring]
    assert c1 > 0 and c1 == pytest.approx(c3, abs=1e-12)
    assert c2 == pytest.approx(-c4, abs=1e-12) and c2 == pytest.approx(kA * c1, abs=1e-10)
    assert np.linalg.norm(a) == pytest.approx(1.0)
    for s in (1e-3, 1e-4):
        rho = np.zeros(p.n_edges)
        rho[L.free_edges] = s * a
        assert np.abs(L.residual(rho)).max() <= 2 * s**3
    assert np.abs(L.residual(np.where(p.edges_faces[:, 1] >= 0, 1e-4, 0.0))).max() > 1e-9


def test_cone_direction_holds_creases_against_their_sign_or_says_where_it_fails():
    """VVVVVV at the waterbomb vertex: the line fold, diagonals held flat (exact zeros).
    With no collinear pair, none exists: not a success, vertex 0 named."""
    p = _waterbomb6("VVVVVV")
    L = linkage(p, held="J")
    signs = np.ones(L.n_variables)
    N = _first_order_basis(L)
    c = cone_direction(L, N @ (N.T @ signs), signs)
    assert c.success, c.message
    ring = L.columns[L.ring_edges[0]]
    a = c.direction[ring]
    assert a[0] == pytest.approx(a[3]) and a[0] == pytest.approx(1 / math.sqrt(2))
    assert np.all(a[[1, 2, 4, 5]] == 0.0)
    assert set(L.free_edges[ring[[1, 2, 4, 5]]]) <= set(c.held.tolist())
    q = _waterbomb6("VVVVVV", degrees=(0, 50, 105, 170, 240, 300))
    L = linkage(q, held="J")
    N = _first_order_basis(L)
    c = cone_direction(L, N @ (N.T @ signs), signs)
    assert not c.success and c.message and c.worst_vertices == (0,)


def test_a_design_with_its_tucks_closed_leaves_its_singular_start_on_the_cone():
    """hex-tiling at scale 1 (issue 11): 126 creases start at exactly 180° and the
    Jacobian has dependent rows; the first-order motions are no motions (the path that
    takes them stops at fraction 0). The cone directions are first-order motions that
    open every closed crease or leave it, with a vanishing second-order term on every
    dependent row (checked here on the residual itself, at two step sizes: O(s³)), and
    fold_path leaves the start along one with every check of a step."""
    from rigidfold.assignment import assigned_fold_angles
    from rigidfold.branches import singular_cone_directions
    from rigidfold.examples import example
    from rigidfold.linkage import _held_mask
    from rigidfold.motion import fold_path
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    result = solve(tessellate(example("hex-tiling"), scale=1.0))
    assert result.success, result.message
    p = result.pattern
    L = linkage(p, held=_held_mask(p, "JF"))
    rho = assigned_fold_angles(p.fold_angles, p.edges_assignment)
    x = rho[L.free_edges]
    at = np.abs(x) >= np.pi - 1e-12
    assert at.sum() == 126
    inward = np.where(at, -np.sign(x), 0.0)
    dirs, msg = singular_cone_directions(L, rho, inward, -x)
    assert dirs, msg
    cos, a = dirs[0]
    assert cos > 0 and np.linalg.norm(a) == pytest.approx(1.0)
    _, C, _ = L.evaluate(rho)
    assert np.abs(C @ a).max() < 1e-9                                # first order
    assert (inward * a)[at].min() >= -1e-9                           # closed creases open
    U, s, _ = np.linalg.svd(C.toarray())
    Y = U[:, np.count_nonzero(s > 1e-9 * s[0]):]                     # dependent rows
    for h in (1e-3, 1e-4):
        r = rho.copy()
        r[L.free_edges] += h * a
        # along a dependent row the residual is second order in general; on the cone
        # its second-order term vanishes (1e-7 is the forms' tolerance)
        assert np.abs(Y.T @ L.residual(r)).max() <= 1e-7 * h ** 2 + 10 * h ** 3
    path = fold_path(p, to=0.0)
    assert any(e.kind == "branch" and "singular start" in e.message for e in path.events)
    assert path.fraction[-1] > 1e-3
    assert path.max_loop_residual <= 1e-10 and path.max_isometry_error <= 1e-9
    signs = crease_signs(p)
    assert np.all(signs * path.fold_angles >= -1e-12)
    assert np.abs(path.fold_angles).max() <= np.pi
