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
