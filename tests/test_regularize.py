"""rigidfold.regularize: Kawasaki made exact by the least change of a drawing's vertices.

The drawings are Miura crease patterns written by rigidfold.svgwrite and then rounded to
3 decimals in the SVG text (as another tool's export would), read back by read_svg. The
Kawasaki residual after regularisation is checked by a second method: sector angles from
the crease directions (atan2 of the edge vectors around each vertex), not the triangle
corners the solver uses."""

from __future__ import annotations

import io
import math
import re

import numpy as np
import pytest

from rigidfold import svgwrite
from rigidfold.errors import InputError
from rigidfold.regularize import kawasaki_rows, regularize
from rigidfold.svgread import read_svg
from test_kinematics import miura

ROUND = 5e-4          # 3 decimals, per coordinate


def _rounded_svg_pattern(m: int, n: int, gamma: float, angle: float = 0.3):
    """A Miura drawing rotated by ``angle`` (so the rounding is not the same for every
    row), written as SVG and rounded to 3 decimals in the text, read back."""
    p = miura(m, n, a=10.0, b=10.0, gamma_deg=gamma)
    X = np.asarray(p.vertices_coords).copy()
    c, s = math.cos(angle), math.sin(angle)
    X[:, :2] = X[:, :2] @ np.array([[c, s], [-s, c]])
    buf = io.StringIO()
    svgwrite.write_svg(buf, p.with_coords(X, unit="mm"))
    text = re.sub(r'((?:x1|y1|x2|y2)=")(-?[0-9.]+)"',
                  lambda mt: f'{mt.group(1)}{float(mt.group(2)):.3f}"', buf.getvalue())
    return read_svg(io.BytesIO(text.encode())).pattern


def _kawasaki_by_directions(pattern) -> np.ndarray:
    """|alternating sum of the sector angles between consecutive creases| at every
    interior vertex whose creases are all M/V and even in number, from atan2 of the
    crease directions."""
    X = np.asarray(pattern.vertices_coords)[:, :2]
    ev = np.asarray(pattern.edges_vertices)
    asg = np.asarray(pattern.edges_assignment)
    bnd = np.asarray(pattern.vertices_boundary)
    out = []
    for v in range(pattern.n_vertices):
        if bnd[v]:
            continue
        sel = ((ev[:, 0] == v) | (ev[:, 1] == v)) & np.isin(asg, ("M", "V", "U"))
        if not sel.any() or np.any(asg[sel] == "U") or sel.sum() % 2:
            continue
        other = np.where(ev[sel, 0] == v, ev[sel, 1], ev[sel, 0])
        d = X[other] - X[v]
        t = np.sort(np.arctan2(d[:, 1], d[:, 0]))
        sectors = np.diff(np.concatenate([t, [t[0] + 2 * math.pi]]))
        out.append(abs(sectors[::2].sum() - sectors[1::2].sum()))
    return np.array(out)


@pytest.mark.parametrize("gamma", [45.0, 60.0, 85.0])
def test_rounded_miura_drawing_is_made_exact_by_a_move_within_the_rounding(gamma):
    p = _rounded_svg_pattern(6, 5, gamma)
    before = _kawasaki_by_directions(p)
    assert before.max() > 1e-6                    # the rounding broke Kawasaki
    r = regularize(p)
    after = _kawasaki_by_directions(r.pattern)
    assert after.size == before.size == r.n_rows == 5 * 4
    assert after.max() <= 1e-12 and r.residual_after <= 1e-12
    # no further than the rounding moved a vertex (each coordinate by <= 5e-4)
    assert 0.0 < r.max_move <= math.sqrt(2) * ROUND
    moved = np.linalg.norm(np.asarray(r.pattern.vertices_coords)
                           - np.asarray(p.vertices_coords), axis=1)
    assert moved.max() == pytest.approx(r.max_move, rel=1e-12)
    assert moved[r.max_move_vertex] == r.max_move
    assert np.all(np.asarray(r.pattern.vertices_coords)[:, 2] == 0.0)
    assert "regularised" in r.pattern.meta["regularized"]
    # same topology and assignment
    assert np.array_equal(r.pattern.faces_vertices, p.faces_vertices)
    assert np.array_equal(r.pattern.edges_assignment, p.edges_assignment)


def test_regularisation_is_idempotent():
    r = regularize(_rounded_svg_pattern(5, 5, 60.0))
    again = regularize(r.pattern)
    assert again.max_move < 1e-12
    assert again.residual_after <= 1e-12


def test_an_exact_pattern_is_left_unchanged():
    p = miura(5, 4, a=10.0, b=10.0, gamma_deg=70.0)
    r = regularize(p)
    assert r.iterations == 0 and r.max_move == 0.0 and r.max_move_vertex == -1
    assert np.array_equal(r.pattern.vertices_coords, p.vertices_coords)


def test_a_move_beyond_the_tolerance_is_refused_naming_the_vertex_and_the_amount():
    p = _rounded_svg_pattern(5, 5, 60.0)
    r = regularize(p)
    with pytest.raises(InputError) as e:
        regularize(p, tol_mm=r.max_move / 2, name="drawing.svg")
    msg = str(e.value)
    assert "drawing.svg" in msg and f"vertex {r.max_move_vertex}" in msg
    assert f"{r.max_move:.3g}" in msg
    # the default tolerance is 1e-3 of the median crease (0.01 mm): a 5 mm distortion
    # is refused
    X = np.asarray(miura(4, 4, a=10.0, b=10.0).vertices_coords).copy()
    X[12, 0] += 5.0
    with pytest.raises(InputError, match="more than the tolerance"):
        regularize(miura(4, 4, a=10.0, b=10.0).with_coords(X))


def test_vertices_with_an_unassigned_crease_get_no_row():
    p = miura(4, 4, a=10.0, b=10.0)
    asg = np.asarray(p.edges_assignment).copy()
    ev = np.asarray(p.edges_vertices)
    bnd = np.asarray(p.vertices_boundary)
    e = int(np.flatnonzero(np.isin(asg, ("M", "V")) & ~bnd[ev[:, 0]] & ~bnd[ev[:, 1]])[0])
    asg[e] = "U"
    q = p.replace(edges_assignment=asg)
    rows_full = np.unique(kawasaki_rows(p)[0])
    rows, _, _, skipped = kawasaki_rows(q)
    assert skipped == 2
    assert set(rows_full) - set(np.unique(rows)) == set(ev[e].tolist())


def test_a_folded_pattern_is_refused():
    p = miura(3, 3)
    X = np.asarray(p.vertices_coords).copy()
    X[5, 2] = 0.1
    with pytest.raises(InputError, match="flat"):
        regularize(p.with_coords(X))


def test_the_folded_state_exists_on_the_regularised_drawing_and_not_on_the_drawing():
    """Phase B's condition, checked by a second method (a linkage built afresh from the
    regularised pattern): the drawing's own nearest state misses its loops by its
    rounding; after regularising, the state closes them to 1e-12 with every M/V crease
    of its assigned sign."""
    from rigidfold.linkage import loop_residual

    p = _rounded_svg_pattern(5, 4, 70.0)
    r = regularize(p)
    assert not r.missing and r.fold_angles is not None
    assert r.loop_before > 1e-9
    assert float(loop_residual(r.pattern, r.fold_angles).max()) <= 1e-11
    a = np.asarray(p.edges_assignment)
    rho = r.fold_angles
    assert np.all(rho[a == "V"] > 0) and np.all(rho[a == "M"] < 0)
    # folded by eps: the crease that fixes the amount is at exactly 0.1 rad
    assert np.any(np.abs(np.abs(rho) - 0.1) <= 1e-12) and np.abs(rho).max() < 0.101
    assert np.all(rho[a == "J"] == 0.0)                   # rigid panels


def test_a_square_twist_gets_only_kawasaki_and_says_why(corpus):
    """Origami Simulator's single square twist is not rigid-foldable with its
    assignment: no folded state with the assignment's signs near the drawing, so only
    Kawasaki is made exact, the note says so, and nothing is refused."""
    from rigidfold.svgread import read_svg

    imp = read_svg(corpus / "origamisimulator" / "singlesquaretwist.svg")
    r = regularize(imp.pattern)
    assert r.fold_angles is None and "no state folded" in r.missing
    assert "only Kawasaki made exact" in r.note()
    assert r.residual_after <= 1e-12 and r.max_move <= r.tolerance


def _central_difference(f, x: np.ndarray, h: float) -> np.ndarray:
    cols = []
    for j in range(x.size):
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        cols.append((f(xp) - f(xm)) / (2 * h))
    return np.column_stack(cols)


def test_the_loop_and_kawasaki_jacobians_are_the_derivatives_of_their_residuals():
    """The closed-form Jacobians phase B factors (loop rows in the positions and fold
    angles, Kawasaki rows in the positions) against central differences of the
    residuals, at a drawing and a state folded by 0.1 rad; and the loop residual against
    the rotation-matrix product of :meth:`rigidfold.linkage.Linkage.loop_matrices`."""
    from rigidfold import regularize as reg
    from rigidfold.linkage import _vee_skew

    p = _rounded_svg_pattern(3, 3, 60.0)
    rho_full, _ = reg.first_order_state(p)
    loops = reg._Loops.build(p)
    X2 = np.asarray(p.vertices_coords)[:, :2].copy()
    free = loops.L.free_edges
    g, Cr, CX, _ = loops.evaluate(X2, rho_full)
    N = X2.shape[0]

    def loop_x(x):
        return loops.residual(x.reshape(N, 2), rho_full)[0]

    def loop_rho(r):
        full = rho_full.copy()
        full[free] = r
        return loops.residual(X2, full)[0]

    fd_x = _central_difference(loop_x, X2.ravel(), 1e-6)
    fd_r = _central_difference(loop_rho, rho_full[free], 1e-6)
    assert np.abs(CX.toarray() - fd_x).max() <= 1e-7 * np.abs(fd_x).max()
    assert np.abs(Cr.toarray() - fd_r).max() <= 1e-7 * np.abs(fd_r).max()
    # the residual by a second method: rotation matrices, not quaternions
    L, _ = loops.at(X2, gradients=False)
    Q, _ = L.loop_matrices(rho_full)
    assert np.abs(_vee_skew(Q).ravel()[loops.rows] - g).max() <= 1e-14
    # Kawasaki: residual and Jacobian
    kaw = reg._Kawasaki(p, reg._Angles(np.asarray(p.faces_vertices)))
    gk, Ck = kaw(X2)
    fd_k = _central_difference(lambda x: kaw(x.reshape(N, 2), jac=False)[0],
                               X2.ravel(), 1e-6)
    assert kaw.m > 0
    assert np.abs(Ck.toarray() - fd_k).max() <= 1e-7 * np.abs(fd_k).max()
    assert np.abs(gk).max() == pytest.approx(_kawasaki_by_directions(p).max(), rel=1e-6)


def test_planar_corner_angles_and_gradients_are_the_meshs():
    """The planar corner angles and gradients the regulariser uses are those of
    :func:`rigidfold.geometry.sector_angle_gradients` on the same triangles in 3-D,
    both orientations."""
    from rigidfold import geometry
    from rigidfold.regularize import _planar_angles

    rng = np.random.default_rng(3)
    X2 = rng.normal(size=(40, 2))
    faces = np.array([rng.choice(40, 3, replace=False) for _ in range(60)])
    theta, grad = _planar_angles(X2, faces, True)
    theta_only, none = _planar_angles(X2, faces, False)
    X3 = np.column_stack([X2, np.zeros(40)])
    t_ref, g_ref = geometry.sector_angle_gradients(X3, faces)
    assert none is None and np.array_equal(theta, theta_only)
    assert np.abs(theta - t_ref).max() <= 1e-14
    assert np.abs(grad - g_ref[..., :2]).max() <= 1e-12 * np.abs(g_ref).max()
    assert np.all(g_ref[..., 2] == 0)
