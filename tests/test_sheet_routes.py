"""One model of a sheet, whatever the file (issue 11, scopes 1 and 5).

``fold X.svg`` and ``import X.svg -o X.fold && fold X.fold`` fold the same regularised
pattern with exactly rigid panels: the same fold angles (to 1e-6 rad), dof 1 for a Miura
sheet. A Miura written as SVG and rounded to 3 decimals folds like the exact Miura, moved
no further than its rounding. The corpus drawings fold at least as far as before the
change (the table measured on main at 2295bd5, in the commit message). Bad input to the
regulariser is one line, exit 2, no output.

Checks by a second method: the fold angles of the SVG route's last keyframe against the
exact pattern's own fold (edges matched by their midpoints, not by index); the
regularised pattern's folded state against the loop closures of a linkage built afresh
from the FOLD file the import wrote.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from rigidfold import svgwrite
from rigidfold.cli import main
from rigidfold.foldfile import frame_fold_angles_deg, frame_to_pattern, read_fold
from rigidfold.sheetinput import load_sheet
from test_kinematics import miura

ROUND = 5e-4          # 3 decimals, per coordinate (mm)


def _run(*argv: str) -> tuple[int, str]:
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(buf):
        code = main([str(a) for a in argv])
    return code, buf.getvalue()


def rounded_miura_svg(path: Path, m: int, n: int, gamma: float, angle: float = 0.3):
    """A Miura drawing rotated by ``angle``, written as SVG with every coordinate rounded
    to 3 decimals (as another tool's export would); returns the exact pattern, rotated."""
    p = miura(m, n, a=10.0, b=10.0, gamma_deg=gamma)
    X = np.asarray(p.vertices_coords).copy()
    c, s = math.cos(angle), math.sin(angle)
    X[:, :2] = X[:, :2] @ np.array([[c, s], [-s, c]])
    exact = p.with_coords(X, unit="mm")
    buf = io.StringIO()
    svgwrite.write_svg(buf, exact)
    text = re.sub(r'((?:x1|y1|x2|y2)=")(-?[0-9.]+)"',
                  lambda mt: f'{mt.group(1)}{float(mt.group(2)):.3f}"', buf.getvalue())
    path.write_text(text)
    return exact


def last_fold_angles(path_fold: Path) -> tuple[np.ndarray, np.ndarray]:
    """(E,) fold angles (radians) of the last keyframe of a ``path.fold`` and (E, 2)
    edge midpoints of its flat crease pattern (to match edges across patterns)."""
    doc = read_fold(path_fold)
    top = frame_to_pattern(doc.frame(None), source=doc.source)
    last = doc.frame(doc.n_frames - 1)
    deg = frame_fold_angles_deg(last, top)
    X = np.asarray(top.vertices_coords)
    ev = np.asarray(top.edges_vertices)
    return np.radians(deg), 0.5 * (X[ev[:, 0], :2] + X[ev[:, 1], :2])


def _match(mid_a: np.ndarray, mid_b: np.ndarray, tol: float) -> np.ndarray:
    """For each midpoint of ``a`` the index of the nearest of ``b`` (checked < tol)."""
    d = np.linalg.norm(mid_a[:, None, :] - mid_b[None, :, :], axis=2)
    j = np.argmin(d, axis=1)
    assert d[np.arange(len(j)), j].max() < tol
    return j


def _fold_json(out: Path) -> dict:
    return json.loads((out / "fold.json").read_text())


def _both_routes(svg: Path, tmp: Path, *extra: str):
    """``fold svg`` and ``import svg -> fold fold``: (codes, fold.json, angles)."""
    d1, d2, cp = tmp / "direct", tmp / "via", tmp / "cp.fold"
    c1, t1 = _run("fold", svg, "-o", d1, *extra)
    ci, ti = _run("import", svg, "-o", cp)
    assert ci == 0, ti
    c2, t2 = _run("fold", cp, "-o", d2, *extra)
    a1, m1 = last_fold_angles(d1 / "path.fold")
    a2, m2 = last_fold_angles(d2 / "path.fold")
    assert np.array_equal(m1, m2)            # the same pattern, edge for edge
    return (c1, c2), (_fold_json(d1), _fold_json(d2)), (a1, a2), ti


# ============================================================================ fast cases
def test_a_rounded_miura_drawing_folds_like_the_exact_miura_by_both_routes(tmp_path):
    """The issue's must-hold, on a 6 x 5 sheet at 60°: ``fold --to 0.95`` of the drawing
    rounded to 3 decimals reports dof 1, isometry <= 1e-9, every sign kept, and the
    fold angles of the exact FOLD Miura's own fold (matched by edge midpoints) to 1e-4
    rad; the import says it moved the drawing by no more than the rounding; the two
    routes agree to 1e-6 rad."""
    svg = tmp_path / "miura.svg"
    exact = rounded_miura_svg(svg, 6, 5, 60.0)
    codes, docs, (a1, a2), said = _both_routes(svg, tmp_path, "--to", "0.95")
    assert codes == (0, 0)
    assert float(np.abs(a1 - a2).max()) <= 1e-6
    for doc in docs:
        assert doc["status"] == "reached" and doc["dof"] == 1
        assert doc["max_isometry_error"] <= 1e-9
        assert doc["fold_fraction"] == pytest.approx(0.95, abs=1e-6)
        assert doc["dof_flat_first_order"] > 1           # the flat state, apart
    move = float(re.search(r"largest vertex move ([0-9.e+-]+) mm", said).group(1))
    assert 0.0 < move <= math.sqrt(2) * ROUND
    # the exact Miura folded the same way
    ex = tmp_path / "exact.fold"
    from rigidfold.foldfile import write_fold
    sign = np.where(exact.edges_assignment == "V", 180.0,
                    np.where(exact.edges_assignment == "M", -180.0, 0.0))
    write_fold(ex, exact, frame_classes=("creasePattern",), fold_angles_deg=sign)
    code, text = _run("fold", ex, "--to", "0.95", "-o", tmp_path / "exact")
    assert code == 0, text
    a0, m0 = last_fold_angles(tmp_path / "exact" / "path.fold")
    _, m1 = last_fold_angles(tmp_path / "direct" / "path.fold")
    j = _match(m1, m0, 1e-2)
    assert float(np.abs(a1 - a0[j]).max()) <= 1e-4
    # every crease keeps its assigned sign
    doc = read_fold(tmp_path / "direct" / "path.fold")
    asg = np.asarray(doc.frame(None)["edges_assignment"])
    assert np.all(a1[asg == "V"] > 0) and np.all(a1[asg == "M"] < 0)


def test_svg_and_imported_fold_load_the_same_sheet(tmp_path, corpus):
    """``simulate`` and ``fold`` read through one library function: the SVG and the FOLD
    the import wrote give the same pattern (coordinates bit for bit) and target; the
    folded state the regulariser found closes the loops of a linkage built afresh from
    the FOLD file (a second method)."""
    from rigidfold.cli.simulation import load_input
    from rigidfold.linkage import loop_residual

    svg = corpus / "origamisimulator" / "miura-ori.svg"
    cp = tmp_path / "m.fold"
    assert _run("import", svg, "-o", cp)[0] == 0
    a, b = load_sheet(svg), load_sheet(cp)
    assert np.array_equal(a.pattern.vertices_coords, b.pattern.vertices_coords)
    assert np.array_equal(a.pattern.edges_vertices, b.pattern.edges_vertices)
    assert np.allclose(a.target, b.target, atol=1e-12)
    assert a.regularization is not None and b.regularization is None
    r = a.regularization
    assert r.fold_angles is not None and not r.missing
    assert float(loop_residual(b.pattern, r.fold_angles).max()) <= 1e-11
    p1, t1, drawn1 = load_input(str(svg))
    p2, t2, drawn2 = load_input(str(cp))
    assert drawn1 and not drawn2
    assert np.array_equal(p1.vertices_coords, p2.vertices_coords)
    assert np.allclose(t1, t2, atol=1e-12)


def test_the_corpus_miura_folds_with_exact_panels_by_both_routes(tmp_path, corpus):
    """Origami Simulator's miura-ori.svg: 0.975 (stiff panels) and 0.0017 (the import
    route, exact panels, stalled) before; both routes now 0.999 with exact panels, the
    same angles to 1e-6 rad, dof 1 (it was 69: penalty-stiff panels counted warping)."""
    codes, docs, (a1, a2), said = _both_routes(
        corpus / "origamisimulator" / "miura-ori.svg", tmp_path)
    assert codes == (0, 0)
    assert float(np.abs(a1 - a2).max()) <= 1e-6
    for doc in docs:
        assert doc["fold_fraction"] >= 0.999 and doc["dof"] == 1
        assert doc["max_isometry_error"] <= 1e-9
    assert "drawing's own units" in said


# ============================================================================ bad input
def test_a_drawing_beyond_the_tolerance_is_refused_in_one_line_without_output(tmp_path):
    svg = tmp_path / "miura.svg"
    rounded_miura_svg(svg, 4, 4, 60.0)
    for cmd in (["import", svg, "-o", tmp_path / "cp.fold"],
                ["fold", svg, "-o", tmp_path / "out"]):
        code, text = _run(*cmd, "--regularize-tol", "1e-9")
        assert code == 2
        lines = text.strip().splitlines()
        assert len(lines) == 1 and str(svg) in lines[0], text
        assert "more than the tolerance 1e-09 mm" in lines[0]
        assert re.search(r"by [0-9.e-]+ mm", lines[0])
    assert not (tmp_path / "cp.fold").exists() and not (tmp_path / "out").exists()
    # a misdrawn vertex (an interior one 0.3 mm off on 10 mm panels) under the default
    # tolerance (1e-3 of the median crease, 0.01 mm)
    text = svg.read_text()
    ends = re.findall(r'x[12]="(-?[0-9.]+)" y[12]="(-?[0-9.]+)"', text)
    xy, _ = max(((e, ends.count(e)) for e in set(ends)), key=lambda t: t[1])
    assert ends.count(xy) >= 4                 # an interior vertex
    moved = f"{float(xy[0]) + 0.3:.3f}"
    bad = re.sub(rf'(x[12]=")({re.escape(xy[0])})(" y[12]="{re.escape(xy[1])}")',
                 lambda mt: mt.group(1) + moved + mt.group(3), text)
    svg.write_text(bad)
    code, out = _run("import", svg, "-o", tmp_path / "cp.fold")
    assert code == 2 and len(out.strip().splitlines()) == 1, out
    assert "more than the tolerance" in out and str(svg) in out
    assert not (tmp_path / "cp.fold").exists()


def test_regularisation_can_be_switched_off_and_then_the_drawing_locks(tmp_path):
    """``--regularize-tol off`` keeps the drawing as drawn (the import says so): with
    exact panels the rounded Miura then cannot leave the flat state (exit 3)."""
    svg = tmp_path / "miura.svg"
    rounded_miura_svg(svg, 4, 4, 60.0)
    code, text = _run("import", svg, "-o", tmp_path / "cp.fold", "--regularize-tol", "off")
    assert code == 0 and "not regularised" in text
    code, text = _run("fold", tmp_path / "cp.fold", "--to", "0.5", "-o", tmp_path / "o")
    assert code == 3, text
    assert _fold_json(tmp_path / "o")["fold_fraction"] < 0.1


# ============================================================================ corpus
# fold fraction by route, measured on main at 2295bd5 before this change (stiff panels
# for `fold X.svg`; `import` then `fold X.fold` with exact panels and no regularisation)
BEFORE = {
    "huffmanWaterbomb.svg": (0.0, 0.0),
    "miura-ori.svg": (0.9754, 0.0017),
    "simpleVertex.svg": (0.2929, 0.2929),
    "singlesquaretwist.svg": (0.0, 0.0),
    "squareBase.svg": (0.9998, 0.9998),
    "waterbomb.svg": (0.1606, 0.1606),
    "waterbombBase.svg": (0.9999, 0.9999),
}
# FOLD files (one route; a folded form unfolds: lower is further)
BEFORE_FOLD = {"diagonal-cp.fold": 0.9999, "diagonal-folded.fold": 0.9999,
               "simple.fold": 0.0, "squaretwist.fold": 0.8504}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BEFORE))
def test_every_corpus_drawing_folds_at_least_as_far_as_before_by_both_routes(
        name, tmp_path, corpus):
    codes, docs, (a1, a2), _ = _both_routes(corpus / "origamisimulator" / name, tmp_path)
    assert codes[0] == codes[1]
    assert float(np.abs(a1 - a2).max()) <= 1e-6
    for doc, before in zip(docs, BEFORE[name]):
        assert doc["fold_fraction"] >= before - 1e-4, (name, doc["message"])
        assert doc["max_isometry_error"] is None or doc["max_isometry_error"] <= 1e-8


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(BEFORE_FOLD))
def test_every_corpus_fold_file_folds_at_least_as_far_as_before(name, tmp_path, corpus):
    out = tmp_path / "o"
    _run("fold", corpus / "fold-spec" / name, "-o", out)
    doc = _fold_json(out)
    folded_form = doc["requested_fraction"] == 0.0
    if folded_form:
        assert doc["fold_fraction"] <= BEFORE_FOLD[name] + 1e-4, doc["message"]
    else:
        assert doc["fold_fraction"] >= BEFORE_FOLD[name] - 1e-4, doc["message"]


# ============================================================================ dof (scope 5)
def test_info_counts_crease_motions_with_rigid_panels_on_every_route(tmp_path, corpus):
    """``info`` of the drawing, of its import and of a path keyframe: a Miura sheet has 1
    crease motion with rigid panels; the flat state's first-order count is reported
    apart (23 for Origami Simulator's 12 x 11-vertex Miura). The count is checked by a
    second method: the singular values of the loop Jacobian at the state the fold
    itself reached (dense SVD, a gap of 8 orders)."""
    from rigidfold.linkage import linkage

    svg = corpus / "origamisimulator" / "miura-ori.svg"
    cp = tmp_path / "m.fold"
    assert _run("import", svg, "-o", cp)[0] == 0
    for src in (svg, cp):
        js = tmp_path / "info.json"
        code, text = _run("info", src, "--json", js)
        assert code == 0, text
        d = json.loads(js.read_text())["degrees_of_freedom"]
        assert d["dof"] == 1 and d["state"] == "folded by 0.1 rad"
        assert d["dof_flat_first_order"] == 23
        assert "degrees of freedom: 1 crease motion(s) with rigid panels" in text
    # the fold's own folded state: its Jacobian has exactly one null direction
    out = tmp_path / "o"
    assert _run("fold", cp, "--to", "0.3", "-o", out)[0] == 0
    doc = read_fold(out / "path.fold")
    pat = frame_to_pattern(doc.frame(None), source=doc.source)
    rho = np.radians(frame_fold_angles_deg(doc.frame(doc.n_frames - 1), pat))
    _, C, _ = linkage(pat, held="JF").evaluate(rho)
    s = np.linalg.svd(C.toarray(), compute_uv=False)
    n = C.shape[1]
    assert n - int((s > 1e-8 * s[0]).sum()) == 1 and s[n - 2] > 1e-6 * s[0]
    assert _fold_json(out)["dof"] == 1 and _fold_json(out)["dof_flat_first_order"] == 23


def test_info_of_a_folded_form_counts_at_its_own_state(tmp_path, corpus):
    js = tmp_path / "i.json"
    code, text = _run("info", corpus / "fold-spec" / "squaretwist.fold", "--json", js)
    assert code == 0, text
    d = json.loads(js.read_text())["degrees_of_freedom"]
    assert d["state"] == "folded form" and d["dof"] == 1
    assert d["dof_flat_first_order"] is None


def _pyramid_fold(path, height):
    """A square pyramid as a FOLD folded form: one interior vertex whose angle sum
    misses 2π by more and more as the apex rises (no flat sheet folds into it)."""
    doc = {"file_spec": 1.1, "frame_classes": ["foldedForm"], "frame_unit": "mm",
           "vertices_coords": [[0, 0, 0], [20, 0, 0], [20, 20, 0], [0, 20, 0],
                               [10, 10, height]],
           "faces_vertices": [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]],
           "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [0, 4], [1, 4], [2, 4],
                              [3, 4]],
           "edges_assignment": ["B", "B", "B", "B", "M", "V", "M", "V"]}
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("command", ["fold", "simulate"])
def test_a_folded_form_that_is_not_developable_is_refused(tmp_path, capsys, command):
    """fold and simulate refuse a folded form no flat sheet folds into, as develop and
    gcode do (a design stopped by its time limit, 0.67 rad off 2π, was "unfolded" to a
    closest state at fold fraction 0.45, exit 0): exit 2, the file and the worst vertex
    named, nothing written."""
    from rigidfold.cli import main

    src = _pyramid_fold(tmp_path / "pyramid.fold", 4.0)
    out = tmp_path / "out"
    args = [command, str(src), "-o", str(out)] + (
        ["--thickness", "0.1mm"] if command == "simulate" else [])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert str(src) in err and "not developable" in err and "vertex 4" in err
    assert "Traceback" not in err and not out.exists()


def test_a_folded_form_rounded_within_the_tolerance_is_folded(tmp_path, capsys):
    """Within FOLDED_ANGLE_SUM_TOL (files from other tools are rounded) the form is
    taken: a pyramid 4e-4 rad off 2π folds (whatever its motion reaches)."""
    from rigidfold.cli import main
    from rigidfold.foldfile import read_pattern
    from rigidfold.sheetinput import FOLDED_ANGLE_SUM_TOL

    src = _pyramid_fold(tmp_path / "flatish.fold", 0.2)
    defect = float(np.abs(read_pattern(src).developability_residual).max())
    assert 1e-6 < defect < FOLDED_ANGLE_SUM_TOL
    assert main(["fold", str(src), "-q", "-o", str(tmp_path / "out")]) in (0, 3)
    assert (tmp_path / "out" / "fold.json").exists()


def test_a_drawing_that_needs_no_move_names_no_vertex(tmp_path, capsys):
    """Origami Simulator's simple vertex is exact already: the note says no vertex
    moved (it said "vertex -1")."""
    from rigidfold.cli import main

    src = Path(__file__).resolve().parent / "data" / "corpus" / "origamisimulator" / \
        "simpleVertex.svg"
    assert main(["import", str(src), "-o", str(tmp_path / "sv.fold")]) == 0
    out = capsys.readouterr().out
    assert "largest vertex move 0 mm (no vertex moved," in out and "vertex -1" not in out
