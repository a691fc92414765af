"""Drawings as they are drawn (issue 13): the corpus imports with the default settings
and unchanged counts; drawings with sub-millimetre gaps, lines drawn twice, split lines
and 1e-5 rad angle noise import, the gaps with a note naming what was joined.

The perturbed drawings are made HERE from real corpus drawings (Origami Simulator's
miura-ori, waterbomb and single square twist): each is imported, its creases re-drawn as
one plain ``<line>`` per crease piece (no ``data-assignment``: a drawn file), then
perturbed with a seeded generator.
"""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from rigidfold.svgread import read_svg

# measured on main before this change (commit 7ba3640) with the default settings:
# (vertices, edges, triangles). huffmanWaterbomb.svg changed once, on purpose, when the
# snapping distance came to be chosen from the drawing: its border corners are drawn as
# line ends 0.156 mm apart (the next nearest ends are 14.3 mm apart, its shortest line is
# 20.2 mm); the fixed 1e-4 snap (0.040 mm) kept them apart and made 8 border edges of
# 0.154 mm and sliver triangles of inradius 0.076 mm (448, 1253, 806), the chosen snap
# merges them: no edge below 14.28 mm, thinnest inradius 4.18 mm
# (test_huffman_border_corners_merged).
CORPUS_COUNTS = {
    "huffmanWaterbomb.svg": (440, 1237, 798),
    "miura-ori.svg": (182, 493, 312),
    "simpleVertex.svg": (9, 16, 8),
    "singlesquaretwist.svg": (16, 33, 18),
    "squareBase.svg": (9, 16, 8),
    "waterbomb.svg": (195, 524, 330),
    "waterbombBase.svg": (9, 16, 8),
}

_COLOUR = {"M": "#ff0000", "V": "#0000ff", "B": "#000000", "C": "#00ff00"}


def test_corpus_counts_unchanged(corpus):
    for name, (nv, ne, nf) in CORPUS_COUNTS.items():
        r = read_svg(corpus / "origamisimulator" / name)
        assert (r.pattern.n_vertices, r.pattern.n_edges, r.pattern.n_faces) == (nv, ne, nf), \
            name
        assert not any("joined" in w for w in r.warnings), name


def _lines_of(path):
    """The drawn creases of a corpus file as (x1, y1, x2, y2, letter, opacity), mm, y up."""
    r = read_svg(path)
    p = r.pattern
    X = p.vertices_coords[:, :2]
    out = []
    for e, (u, w) in enumerate(p.edges_vertices):
        a = p.edges_assignment[e]
        if a in _COLOUR:
            out.append((*X[u], *X[w], a, abs(r.fold_angles_deg[e]) / 180.0))
    return r, out


def _svg(lines) -> str:
    xs = [v for ln in lines for v in (ln[0], ln[2])]
    ys = [v for ln in lines for v in (ln[1], ln[3])]
    x0, y0 = min(xs) - 5, min(ys) - 5
    w, h = max(xs) - x0 + 5, max(ys) - y0 + 5
    body = "".join(
        f'<line x1="{a - x0:.6f}" y1="{h - (b - y0):.6f}" x2="{c - x0:.6f}" '
        f'y2="{h - (d - y0):.6f}" stroke="{_COLOUR[k]}" opacity="{op:.4f}" '
        'stroke-width="0.2"/>\n' for a, b, c, d, k, op in lines)
    return (f'<svg xmlns="http://www.w3.org/2000/svg" width="{w:.6f}mm" '
            f'height="{h:.6f}mm" viewBox="0 0 {w:.6f} {h:.6f}">\n{body}</svg>\n')


def _counts(r):
    return r.pattern.n_vertices, r.pattern.n_edges, r.pattern.n_faces


def _interior_end(lines, r):
    """Indices of crease lines with an end at an interior vertex met by >= 3 others."""
    ends = {}
    for i, ln in enumerate(lines):
        for pt in ((round(ln[0], 6), round(ln[1], 6)), (round(ln[2], 6), round(ln[3], 6))):
            ends.setdefault(pt, []).append(i)
    return [(i, pt) for pt, ids in ends.items() if len(ids) >= 4
            for i in ids if lines[i][4] in "MV"]


@pytest.mark.parametrize("name", ["miura-ori.svg", "waterbomb.svg", "singlesquaretwist.svg"])
def test_perturbed_corpus_drawings_import(corpus, tmp_path, name):
    r0, lines = _lines_of(corpus / "origamisimulator" / name)
    redrawn = tmp_path / "redrawn.svg"
    redrawn.write_text(_svg(lines))
    base = read_svg(redrawn)
    assert _counts(base) == _counts(r0)
    rnd = random.Random(13)
    cands = _interior_end(lines, r0)
    assert cands
    # --- gaps of 0.03 to 0.8 mm: lines ending short of the vertex they were meant to reach
    for gap in (0.03, 0.2, 0.8):
        i, pt = rnd.choice(cands)
        x1, y1, x2, y2, k, op = lines[i]
        L = math.hypot(x2 - x1, y2 - y1)
        ux, uy = (x2 - x1) / L, (y2 - y1) / L
        if (round(x2, 6), round(y2, 6)) == pt:
            x2, y2 = x2 - gap * ux, y2 - gap * uy
        else:
            x1, y1 = x1 + gap * ux, y1 + gap * uy
        pert = list(lines)
        pert[i] = (x1, y1, x2, y2, k, op)
        f = tmp_path / f"gap-{gap}.svg"
        f.write_text(_svg(pert))
        r = read_svg(f)
        assert _counts(r) == _counts(r0), gap
        # within the default snapping distance the end is snapped, beyond it joined;
        # either way the note names the gap
        note = [w for w in r.warnings if w.startswith(("joined 1 line end",
                                                       "snapped 1 line end"))]
        assert note, r.warnings
        measured = [float(w.split(" by " if "snapped" in w else " stopped ")[1].split()[0])
                    for w in note]
        assert any(m == pytest.approx(gap, rel=1e-3) for m in measured), note
    # --- lines drawn twice (a copy with 1e-5 rad of angle noise) and 1e-5 rad noise
    # everywhere: the same sheet
    twice = list(lines)
    for i in rnd.sample(range(len(lines)), min(10, len(lines))):
        x1, y1, x2, y2, k, op = lines[i]
        twice.append(_rotate(lines[i], 1e-5))
    f = tmp_path / "twice.svg"
    f.write_text(_svg(twice))
    assert _counts(read_svg(f)) == _counts(r0)
    noisy = [_rotate(ln, rnd.choice((-1, 1)) * 1e-5) for ln in lines]
    f = tmp_path / "noisy.svg"
    f.write_text(_svg(noisy))
    assert _counts(read_svg(f)) == _counts(r0)
    # --- split lines: each of 5 creases drawn as two collinear pieces; the sheet gains one
    # vertex per split on a straight crease (two collinear edges) and nothing else
    split = list(lines)
    picked = [i for i in rnd.sample(range(len(lines)), len(lines)) if lines[i][4] in "MV"][:5]
    for i in picked:
        x1, y1, x2, y2, k, op = lines[i]
        mx, my = 0.5 * (x1 + x2), 0.5 * (y1 + y2)
        split[i] = (x1, y1, mx, my, k, op)
        split.append((mx, my, x2, y2, k, op))
    f = tmp_path / "split.svg"
    f.write_text(_svg(split))
    r = read_svg(f)
    nv, ne, nf = _counts(r0)
    assert r.pattern.n_vertices == nv + 5
    assert r.pattern.counts()["edges_assignment"]["M"] + \
        r.pattern.counts()["edges_assignment"]["V"] == \
        r0.pattern.counts()["edges_assignment"]["M"] + \
        r0.pattern.counts()["edges_assignment"]["V"] + 5


def _rotate(line, angle):
    x1, y1, x2, y2, k, op = line
    mx, my = 0.5 * (x1 + x2), 0.5 * (y1 + y2)
    c, s = math.cos(angle), math.sin(angle)

    def r(x, y):
        return mx + c * (x - mx) - s * (y - my), my + s * (x - mx) + c * (y - my)
    return (*r(x1, y1), *r(x2, y2), k, op)


def test_gap_near_feature_size_is_not_joined(corpus, tmp_path):
    """A gap that is not far below the smallest feature stays an error naming the line."""
    r0, lines = _lines_of(corpus / "origamisimulator" / "miura-ori.svg")
    i, pt = _interior_end(lines, r0)[0]
    x1, y1, x2, y2, k, op = lines[i]
    L = math.hypot(x2 - x1, y2 - y1)
    gap = 0.3 * L
    if (round(x2, 6), round(y2, 6)) == pt:
        x2, y2 = x2 - gap * (x2 - x1) / L, y2 - gap * (y2 - y1) / L
    else:
        x1, y1 = x1 + gap * (x2 - x1) / L, y1 + gap * (y2 - y1) / L
    pert = list(lines)
    pert[i] = (x1, y1, x2, y2, k, op)
    f = tmp_path / "far.svg"
    f.write_text(_svg(pert))
    from rigidfold.errors import InputError

    with pytest.raises(InputError, match="ends inside the sheet"):
        read_svg(f)


def test_separate_pieces_and_slivers_reported(corpus, tmp_path):
    r0, lines = _lines_of(corpus / "origamisimulator" / "singlesquaretwist.svg")
    xs = [v for ln in lines for v in (ln[0], ln[2])]
    dx = max(xs) - min(xs) + 20.0
    two = lines + [(a + dx, b, c + dx, d, k, op) for a, b, c, d, k, op in lines]
    f = tmp_path / "two.svg"
    f.write_text(_svg(two))
    r = read_svg(f)
    assert r.pattern.n_faces == 2 * r0.pattern.n_faces
    assert any("2 separate pieces" in w for w in r.warnings), r.warnings
    assert not any("separate pieces" in w for w in r0.warnings)


def test_lines_meeting_within_snapping_are_not_duplicates(tmp_path):
    """A mountain and a valley crossing at a small angle, cut by a third line within the
    snapping distance of their crossing: snapping makes both share a piece 0.02 mm long
    (shorter than 3 snapping distances, 0.042 mm). Not a line drawn twice: the piece is
    collapsed and the note says so (before, 'both draw the line' was raised)."""
    a = 0.01                                   # radians between the two lines
    dx, dy = 50 * math.cos(a), 50 * math.sin(a)
    s = 0.02                                   # where the third line cuts, from the crossing
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
           'viewBox="0 0 100 100">'
           '<polygon points="0,0 100,0 100,100 0,100" stroke="#000000" fill="none"/>'
           '<line x1="0" y1="50" x2="100" y2="50" stroke="#ff0000"/>'
           f'<line x1="{50 - dx}" y1="{50 - dy}" x2="{50 + dx}" y2="{50 + dy}" '
           'stroke="#0000ff"/>'
           f'<line x1="{50 + s}" y1="0" x2="{50 + s}" y2="100" stroke="#ff0000"/></svg>')
    f = tmp_path / "micro.svg"
    f.write_text(svg)
    r = read_svg(f)
    assert any(w.startswith("collapsed 1 piece") for w in r.warnings), r.warnings
    # the crossing and the cut are one vertex: 4 border corners, 6 line ends on the
    # border, 1 interior vertex
    assert r.pattern.n_vertices == 4 + 6 + 1


# ------------------------------------------------------------------ snap independence
SNAPS = (None, 2e-5, 5e-5, 1e-4, 2e-4)


def _micro_crossing_lines(lines, rnd):
    """Two creases crossing at 0.1 rad near the middle of the drawing, cut by a third
    crease 0.05 mm from their crossing, all from border to border (so the drawing stays
    valid): their crossings with the third line lie 0.005 mm apart, which snapping at
    5e-5 .. 1e-4 of the diagonal merges into a point both of them then share a piece to
    (on main before this change: 'both draw the line' at those snaps, imported at 2e-5)."""
    xs = [v for ln in lines for v in (ln[0], ln[2])]
    ys = [v for ln in lines for v in (ln[1], ln[3])]
    x0, x1, y0, y1 = min(xs), max(xs), min(ys), max(ys)
    cx, cy = x0 + 0.37 * (x1 - x0), y0 + 0.43 * (y1 - y0)
    a, s = 0.1, 0.05
    t = math.tan(a)
    return [(x0, cy, x1, cy, "M", 1.0),
            (x0, cy - (cx - x0) * t, x1, cy + (x1 - cx) * t, "V", 1.0),
            (cx + s, y0, cx + s, y1, "M", 0.5)]


def _perturbed(lines, rnd):
    """A corpus drawing as other tools err: 1e-5 rad off everywhere, 10 lines drawn twice
    (with their own 1e-5 rad), 5 creases drawn as two pieces overlapping by a third of
    their length, and a sliver: one crease drawn twice, the copy's border end 0.02 mm
    along the border from the original's."""
    out = [_rotate(ln, rnd.choice((-1, 1)) * 1e-5) for ln in lines]
    for i in rnd.sample(range(len(lines)), 10):
        out.append(_rotate(lines[i], rnd.choice((-1, 1)) * 1e-5))
    creases = [i for i in range(len(lines)) if lines[i][4] in "MV"]
    for i in rnd.sample(creases, 5):
        x1, y1, x2, y2, k, op = out[i]
        out[i] = (x1, y1, x1 + 2 / 3 * (x2 - x1), y1 + 2 / 3 * (y2 - y1), k, op)
        out.append((x1 + 1 / 3 * (x2 - x1), y1 + 1 / 3 * (y2 - y1), x2, y2, k, op))
    return out


def _sliver_copy(lines):
    """A crease with one end on the border, drawn again from a point 0.02 mm along the
    border: the two make a sliver triangle (0.02 mm at its base)."""
    xs = [v for ln in lines for v in (ln[0], ln[2])]
    x0 = min(xs)
    for ln in lines:
        x1, y1, x2, y2, k, op = ln
        if k in "MV" and abs(x1 - x0) < 1e-6 and abs(x2 - x0) > 1.0:
            return (x1, y1 + 0.02, x2, y2, k, op)
        if k in "MV" and abs(x2 - x0) < 1e-6 and abs(x1 - x0) > 1.0:
            return (x1, y1, x2, y2 + 0.02, k, op)
    raise AssertionError("no crease ends on the left border")


@pytest.mark.parametrize("name", ["miura-ori.svg", "waterbomb.svg", "singlesquaretwist.svg"])
def test_perturbed_drawing_does_not_depend_on_the_snap(corpus, tmp_path, name):
    """The same sheet at every snapping distance from 2e-5 to 2e-4 of the diagonal (and
    the one chosen from the drawing), with every perturbation at once; no 'both draw
    the line' for lines that only share a snapped micro-edge."""
    r0, lines = _lines_of(corpus / "origamisimulator" / name)
    rnd = random.Random(18)
    extra = _micro_crossing_lines(lines, rnd)
    clean = tmp_path / "clean.svg"
    clean.write_text(_svg(lines + extra))
    nv, ne, nf = _counts(read_svg(clean))
    # a crease drawn as two overlapping pieces keeps both piece ends as vertices on the
    # straight crease (as a split line does): each of the 5 adds 2 vertices, and each
    # such vertex 1 edge piece, 2 diagonals and 2 triangles (one on either side)
    want = (nv + 10, ne + 30, nf + 20)
    pert = _perturbed(lines, rnd) + extra + [_sliver_copy(lines)]
    f = tmp_path / "perturbed.svg"
    f.write_text(_svg(pert))
    from rigidfold.planargraph import SvgTolerances, panel_inradii, sliver_threshold

    for snap in SNAPS:
        r = read_svg(f, tolerances=SvgTolerances(snap_rel=snap))
        assert _counts(r) == want, (snap, r.warnings)
        # the drawn-twice lines are named as such, and no panel is left a sliver
        assert any(w.startswith("merged") and "drawn twice" in w for w in r.warnings), \
            (snap, r.warnings)
        assert not any("sliver panel(s) with" in w for w in r.warnings), (snap, r.warnings)
        X = r.pattern.vertices_coords
        diag = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
        inr = panel_inradii(r.pattern)[0]
        assert inr.min() >= sliver_threshold(inr, diag), snap


def test_micro_edge_lines_import_at_every_snap(tmp_path):
    """The case of the issue: two lines at 0.1 rad cut by a third 0.05 mm from their
    crossing. Before: imported at snap 2e-5, failed ('both draw the line') at 5e-5,
    1e-4 and 2e-4. Now one sheet at every snap: the crossing, 4 border corners and 6
    line ends on the border (the 0.005 mm triangle between the three is merged)."""
    t = math.tan(0.1)
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
           'viewBox="0 0 100 100">'
           '<polygon points="0,0 100,0 100,100 0,100" stroke="#000000" fill="none"/>'
           '<line x1="0" y1="50" x2="100" y2="50" stroke="#ff0000"/>'
           f'<line x1="0" y1="{50 - 50 * t}" x2="100" y2="{50 + 50 * t}" stroke="#0000ff"/>'
           '<line x1="50.05" y1="0" x2="50.05" y2="100" stroke="#ff0000"/></svg>')
    f = tmp_path / "micro.svg"
    f.write_text(svg)
    from rigidfold.planargraph import SvgTolerances

    for snap in SNAPS:
        r = read_svg(f, tolerances=SvgTolerances(snap_rel=snap))
        assert r.pattern.n_vertices == 4 + 6 + 1, (snap, r.warnings)
        assert any(w.startswith(("collapsed", "merged 1 sliver")) for w in r.warnings), \
            (snap, r.warnings)


def test_same_line_with_two_assignments_is_an_error(tmp_path):
    """Collinear and overlapping (a third of their length), mountain and valley: the same
    line drawn twice differently is an error naming both elements, at every snap."""
    svg = ('<svg xmlns="http://www.w3.org/2000/svg" width="100mm" height="100mm" '
           'viewBox="0 0 100 100">'
           '<polygon points="0,0 100,0 100,100 0,100" stroke="#000000" fill="none"/>'
           '<line x1="0" y1="50" x2="66" y2="50.0001" stroke="#ff0000"/>'
           '<line x1="33" y1="50" x2="100" y2="50" stroke="#0000ff"/></svg>')
    f = tmp_path / "conflict.svg"
    f.write_text(svg)
    from rigidfold.errors import InputError
    from rigidfold.planargraph import SvgTolerances

    for snap in SNAPS:
        with pytest.raises(InputError, match=r"line 1 \(mountain.*line 1 \(valley.*both draw "
                                             r"the line from \(33"):
            read_svg(f, tolerances=SvgTolerances(snap_rel=snap))


def test_huffman_border_corners_merged(corpus):
    """huffmanWaterbomb.svg draws its border corners as line ends 0.156 mm apart; the
    snapping distance chosen from the drawing merges them (the note says so) and leaves
    no edge shorter than its real features (14.3 mm) and no thin triangle."""
    r = read_svg(corpus / "origamisimulator" / "huffmanWaterbomb.svg")
    assert any(w.startswith("snapping distance") and "chosen from the drawing" in w
               for w in r.warnings), r.warnings
    assert r.pattern.edge_lengths.min() > 14.0
    assert not any("outside the border" in w for w in r.warnings), r.warnings


def test_choose_snap_finds_the_gap():
    """Ends 1e-3 apart (noise) and 10 mm apart (features): the snap lies in the gap; no
    noise: the default, at most a twentieth of the shortest line."""
    from rigidfold.planargraph import DRAWN_SNAP_REL, GAP_FEATURE_RATIO, choose_snap

    rnd = np.random.default_rng(1)
    grid = np.array([(x, y) for x in range(0, 101, 10) for y in range(0, 101, 10)], float)
    seg = np.array([(*p, *(p + (10, 0))) for p in grid if p[0] < 100], float)
    diag = float(np.hypot(110, 100))
    rel, note = choose_snap(seg)
    assert rel == pytest.approx(DRAWN_SNAP_REL) and note is None
    noisy = seg + rnd.uniform(-5e-4, 5e-4, seg.shape)
    rel, note = choose_snap(noisy)
    assert 2e-3 / diag * 0.5 <= rel <= 10 / GAP_FEATURE_RATIO / diag
    assert note and "chosen from the drawing" in note
    # lines 0.05 mm long: the default 0.0149 mm snap is kept below a twentieth of them
    tiny = seg * 0.005
    rel, note = choose_snap(tiny)
    assert rel * float(np.hypot(0.55, 0.5)) <= 0.05 / GAP_FEATURE_RATIO + 1e-12


# ------------------------------------------------------------------ notes in the results
def _gap_drawing(corpus, tmp_path):
    """miura-ori.svg redrawn with one crease ending 0.2 mm short of its vertex."""
    r0, lines = _lines_of(corpus / "origamisimulator" / "miura-ori.svg")
    i, pt = _interior_end(lines, r0)[0]
    x1, y1, x2, y2, k, op = lines[i]
    L = math.hypot(x2 - x1, y2 - y1)
    if (round(x2, 6), round(y2, 6)) == pt:
        x2, y2 = x2 - 0.2 * (x2 - x1) / L, y2 - 0.2 * (y2 - y1) / L
    else:
        x1, y1 = x1 + 0.2 * (x2 - x1) / L, y1 + 0.2 * (y2 - y1) / L
    pert = list(lines)
    pert[i] = (x1, y1, x2, y2, k, op)
    f = tmp_path / "gap.svg"
    f.write_text(_svg(pert))
    return f


def test_import_notes_are_in_the_result_not_on_stderr(corpus, tmp_path, capsys):
    """What the import did (here: a gap joined) is in the FOLD file it writes and on
    stdout after the summary; stderr stays empty (it is for errors)."""
    import json

    from rigidfold.cli import main

    f = _gap_drawing(corpus, tmp_path)
    out = tmp_path / "cp.fold"
    assert main(["import", str(f), "-o", str(out)]) == 0
    stdout, stderr = capsys.readouterr()
    assert stderr == ""
    assert "  note: joined 1 line end(s)" in stdout or "  note: snapped 1 line end(s)" \
        in stdout, stdout
    notes = json.loads(out.read_text())["rigidfold:meta"]["svg"]["notes"]
    assert any(n.startswith(("joined 1 line end", "snapped 1 line end")) for n in notes)
    # the same notes reach the G-code job's sidecar
    assert main(["gcode", str(f), "--machine", "laser-grbl", "-o",
                 str(tmp_path / "job.gcode"), "-q"]) == 0
    side = json.loads((tmp_path / "job.json").read_text())
    assert side["import_notes"] == notes
    assert capsys.readouterr().err == ""


def test_pipeline_report_keeps_the_import_notes():
    """report.json["input"]["notes"], lossless through from_json."""
    from rigidfold.pipeline import PipelineParams
    from rigidfold.report.result import PipelineResult

    r = PipelineResult("incomplete", ("fold: not requested",), (), "a.svg",
                       "crease pattern", PipelineParams(), "out", notes=("joined 1 end",))
    doc = r.to_json()
    assert doc["input"]["notes"] == ["joined 1 end"]
    assert PipelineResult.from_json(doc).notes == ("joined 1 end",)


def test_merged_sliver_gives_no_near_zero_mass_panel(corpus, tmp_path):
    """The issue's MuJoCo failure ("mass and inertia of moving bodies must be larger than
    mjMINVAL") came from 0.02 mm sliver panels left by an import. A crease drawn twice,
    the copy's border end 0.02 mm off, at a snap below that gap: the sliver is merged,
    and every MuJoCo panel of the 0.5 mm steel sheet weighs at least a tenth of the
    median panel (without the merge: 6e-4 of the median, measured)."""
    pytest.importorskip("mujoco")
    from rigidfold.planargraph import SvgTolerances
    from sim.materials import Sheet, material
    from sim.model import build_model

    r0, lines = _lines_of(corpus / "origamisimulator" / "singlesquaretwist.svg")
    f = tmp_path / "sliver.svg"
    f.write_text(_svg(lines + [_sliver_copy(lines)]))
    r = read_svg(f, tolerances=SvgTolerances(snap_rel=2e-5))
    assert any(w.startswith("merged 1 sliver panel") for w in r.warnings), r.warnings
    assert _counts(r) == _counts(r0)
    sm = build_model(r.pattern, Sheet(0.5, material("steel")))
    mass = sm.model.body_mass[sm.panel_body]
    assert mass.min() >= 0.1 * np.median(mass), mass


def test_pipeline_report_page_lists_the_import_notes(corpus, tmp_path):
    """A drawing whose import joined a line end: the note is in report.json and on the
    page a user reads, the same text, and it is not on stderr."""
    import html as _html
    import json
    import re

    from rigidfold.pipeline import PipelineParams, run_pipeline

    f = _gap_drawing(corpus, tmp_path)
    out = tmp_path / "run"
    result = run_pipeline(f, PipelineParams(animation=False, stages=("fold",)), out)
    notes = json.loads((out / "report.json").read_text())["input"]["notes"]
    assert list(result.notes) == notes
    assert any(n.startswith(("joined 1 line end", "snapped 1 line end")) for n in notes)
    page = (out / "report.html").read_text()
    block = re.search(r'<ul class="notes" id="input-notes">(.*?)</ul>', page, re.S)
    assert block is not None
    items = [_html.unescape(t) for t in re.findall(r"<li>(.*?)</li>", block.group(1))]
    assert items == notes
