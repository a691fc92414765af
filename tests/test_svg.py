"""Tests of rigidfold.svgread, .planargraph and .svgwrite: the Origami Simulator corpus,
flat-foldability of its flat-foldable patterns, FOLD -> SVG -> FOLD round trips, the SVG
features the reader accepts, the planar-graph construction, and malformed input.

Facts about corpus files are computed here from the raw text with a small parser of our
own (regular expressions; only what the corpus uses), never with rigidfold's own reader.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import re
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidfold import foldfile
from rigidfold.cli.files import cmd_import
from rigidfold.errors import InputError
from rigidfold.pattern import Pattern, edge_index
from rigidfold.planargraph import DRAWN_SNAP_REL, EXACT_SNAP_REL, SvgTolerances, _grid_pairs
from rigidfold.svgread import SVG_COLOURS, read_svg
from rigidfold.svgwrite import write_svg

from conftest import grid_triangles

PX_MM = 25.4 / 96.0          # CSS: 96 px per inch
CORPUS_FILES = ("huffmanWaterbomb.svg", "miura-ori.svg", "simpleVertex.svg",
                "singlesquaretwist.svg", "squareBase.svg", "waterbomb.svg",
                "waterbombBase.svg")
# flat-foldable by reading them: every interior vertex has an even number of creases and
# the designs are classic flat folds; huffmanWaterbomb has degree-3 and degree-5 vertices
FLAT_FOLDABLE = ("miura-ori.svg", "simpleVertex.svg", "singlesquaretwist.svg",
                 "squareBase.svg", "waterbomb.svg", "waterbombBase.svg")
COLOUR_LETTER = {"#ff0000": "M", "#0000ff": "V", "#000000": "B"}
SVG_HEAD = ('<svg xmlns="http://www.w3.org/2000/svg" width="200mm" height="200mm" '
            'viewBox="-100 -100 200 200">')
BORDER = '<rect x="-100" y="-100" width="200" height="200" stroke="#000000" fill="none"/>'


# ============================================================================ helpers
_NUM = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?")


def raw_strokes(path: Path) -> list[tuple[str, float, list[tuple[float, ...]]]]:
    """(stroke colour, opacity, segments in px) of every element of a corpus file."""
    out = []
    text = path.read_text()
    for m in re.finditer(r"<(line|rect|path)\b([^>]*?)/?>", text, re.S):
        tag, body = m.group(1), m.group(2)
        a = dict(re.findall(r'([\w:-]+)="([^"]*)"', body))
        colour, op = a["stroke"].lower(), float(a.get("opacity", 1.0))
        if tag == "line":
            segs = [tuple(float(a[k]) for k in ("x1", "y1", "x2", "y2"))]
        elif tag == "rect":
            x, y, w, h = (float(a[k]) for k in ("x", "y", "width", "height"))
            c = [(x, y), (x + w, y), (x + w, y + h), (x, y + h), (x, y)]
            segs = [c[i] + c[i + 1] for i in range(4)]
        else:
            segs = []
            cur = start = (0.0, 0.0)
            for cmd, args in re.findall(r"([MmLlHhVvZz])([^MmLlHhVvZz]*)", a["d"]):
                v = [float(x) for x in _NUM.findall(args)]
                if cmd in "Zz":
                    if cur != start:
                        segs.append(cur + start)
                    cur = start
                    continue
                step = 1 if cmd in "HhVv" else 2
                for k in range(0, len(v), step):
                    x, y = cur
                    if cmd in "Mm" and k == 0:
                        cur = start = (v[0], v[1]) if cmd == "M" else (x + v[0], y + v[1])
                        continue
                    c = cmd.upper() if cmd in "Mm" else cmd  # pairs after M/m are L/l
                    c = "l" if cmd == "m" else c
                    nxt = {"L": (v[k], v[k + 1] if step == 2 else 0), "H": (v[k], y),
                           "V": (x, v[k])}.get(c)
                    if nxt is None:
                        d = (v[k], v[k + 1]) if c == "l" else (v[k], 0.0) if c == "h" \
                            else (0.0, v[k])
                        nxt = (x + d[0], y + d[1])
                    segs.append(cur + nxt)
                    cur = nxt
        out.append((colour, op, segs))
    return out


def raw_segments(path: Path) -> dict[str, np.ndarray]:
    """(n, 4) px segments by assignment letter, from the raw file."""
    by: dict[str, list] = {"M": [], "V": [], "B": []}
    for colour, _, segs in raw_strokes(path):
        by[COLOUR_LETTER[colour]].extend(segs)
    return {k: np.array(v, dtype=float).reshape(-1, 4) for k, v in by.items()}


def chain_area(segs: np.ndarray, eps: float = 0.05) -> float:
    """Area enclosed by segments that join end to end into one loop (px^2)."""
    segs = [tuple(s) for s in segs]
    first = segs.pop(0)
    loop = [first[:2], first[2:]]
    while segs:
        end = np.array(loop[-1])
        dist = [min(np.hypot(*(np.array(s[:2]) - end)), np.hypot(*(np.array(s[2:]) - end)))
                for s in segs]
        k = int(np.argmin(dist))
        assert dist[k] < eps, "the raw border does not chain into a loop"
        s = segs.pop(k)
        nxt = s[2:] if np.hypot(*(np.array(s[:2]) - end)) < eps else s[:2]
        loop.append(nxt)
    P = np.array(loop[:-1])
    assert np.hypot(*(np.array(loop[-1]) - np.array(loop[0]))) < eps
    x, y = P[:, 0], P[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def endpoint_clusters(segs: np.ndarray, eps: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """Cluster label of each endpoint (within eps px, O(n^2)) and the largest spread of a
    cluster (how inconsistently the file draws one vertex)."""
    pts = np.concatenate([segs[:, :2], segs[:, 2:]])
    lab = -np.ones(len(pts), dtype=int)
    spread = 0.0
    for i in range(len(pts)):
        if lab[i] < 0:
            near = np.flatnonzero(np.hypot(*(pts - pts[i]).T) < eps)
            lab[near] = i
            spread = max(spread, float(np.ptp(pts[near], axis=0).max()))
    return lab, spread


def triangle_signed_areas(p: Pattern) -> np.ndarray:
    X = p.vertices_coords
    a, b, c = X[p.faces_vertices[:, 0]], X[p.faces_vertices[:, 1]], X[p.faces_vertices[:, 2]]
    return 0.5 * ((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1])
                  - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0]))


def kawasaki_residuals(p: Pattern) -> dict[int, tuple[float, np.ndarray]]:
    """|sum of alternate sector angles - pi| at each interior vertex with creases (M, V,
    F, U), with the lengths of its creases; J diagonals are not creases."""
    X = p.vertices_coords[:, :2]
    ev = p.edges_vertices
    crease = np.isin(p.edges_assignment, ["M", "V", "F", "U"])
    out = {}
    for v in p.interior_vertices:
        es = np.flatnonzero(crease & ((ev[:, 0] == v) | (ev[:, 1] == v)))
        if es.size == 0:
            continue
        other = np.where(ev[es, 0] == v, ev[es, 1], ev[es, 0])
        d = X[other] - X[v]
        th = np.sort(np.arctan2(d[:, 1], d[:, 0]))
        sectors = np.diff(np.concatenate([th, [th[0] + 2 * np.pi]]))
        assert sectors.size % 2 == 0, f"vertex {v} has an odd number of creases"
        out[int(v)] = (abs(sectors[::2].sum() - np.pi), np.hypot(*d.T))
    return out


def crease_table(p: Pattern, angles: np.ndarray) -> list[tuple]:
    """Sorted (x0, y0, x1, y1, letter, angle) of every edge, endpoints in sorted order."""
    X = p.vertices_coords[:, :2]
    rows = []
    for (u, v), L, a in zip(p.edges_vertices, p.edges_assignment, angles):
        e = sorted([tuple(X[u]), tuple(X[v])])
        rows.append((*e[0], *e[1], str(L), float(a)))
    return sorted(rows)


def miura_pattern(nx: int = 6, ny: int = 5, a: float = 13.0, b: float = 11.0,
                  s: float = 3.7) -> tuple[Pattern, np.ndarray]:
    """An exact Miura-ori crease pattern (flat, mm) and target fold angles (degrees).

    Columns of vertices at x = i a, rows at y = j b + (i mod 2) s: straight vertical
    creases and zigzag horizontal ones; each parallelogram split by a J diagonal. Zigzag
    row j is M for even j, V for odd; vertical pieces alternate, so every interior vertex
    has three creases of one kind and one of the other (Maekawa)."""
    i, j = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="ij")
    X = np.stack([i * a, j * b + (i % 2) * s], axis=-1).reshape(-1, 2).astype(float)
    idx = np.arange(X.shape[0]).reshape(nx + 1, ny + 1)
    p00, p10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    p11, p01 = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.concatenate([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)])
    asg = {}
    for ii in range(nx + 1):
        for jj in range(ny + 1):
            if ii < nx:
                asg[(idx[ii, jj], idx[ii + 1, jj])] = "M" if jj % 2 == 0 else "V"
            if jj < ny:
                asg[(idx[ii, jj], idx[ii, jj + 1])] = "M" if (ii + jj) % 2 else "V"
    p = Pattern.from_faces(X, F, assignment=asg, default_assignment="J")
    rng = np.random.default_rng(7)
    mag = rng.uniform(1.0, 179.0, p.n_edges)
    L = p.edges_assignment
    angles = np.where(L == "M", -mag, np.where(L == "V", mag, 0.0))
    return p, angles


def import_args(svg: Path, out: Path, **kw) -> argparse.Namespace:
    d = dict(svg=str(svg), output=str(out), unit_mm=None, snap=None, ignore_unknown=False,
             quiet=True)
    d.update(kw)
    return argparse.Namespace(**d)


def read_back(path: Path) -> tuple[Pattern, np.ndarray]:
    doc = foldfile.read_fold(path)
    fr = doc.frame(0)
    p = foldfile.frame_to_pattern(fr, source=str(path))
    return p, foldfile.frame_fold_angles_deg(fr, p)


def svg_of(*body: str, head: str = SVG_HEAD, border: str = BORDER) -> str:
    return head + border + "".join(body) + "</svg>"


def read_text(text: str, **kw):
    return read_svg(io.StringIO(text), **kw)


# ============================================================================ corpus
@pytest.fixture(scope="module")
def osim(corpus: Path) -> Path:
    return corpus / "origamisimulator"


def test_corpus_has_the_seven_files(osim: Path) -> None:
    assert sorted(p.name for p in osim.glob("*.svg")) == sorted(CORPUS_FILES)


@pytest.mark.parametrize("name", CORPUS_FILES)
def test_corpus_file_imports_to_a_valid_planar_pattern(osim: Path, name: str) -> None:
    path = osim / name
    res = read_svg(path)
    p = res.pattern
    raw = raw_segments(path)
    # units: every corpus file gives width/height in px with a matching viewBox
    assert res.mm_per_user_unit == pytest.approx((PX_MM, PX_MM), rel=1e-12)
    # a drawn file (no data-assignment): snapping at 1e-4 of the drawing's diagonal,
    # except where line ends meant to meet lie further apart (huffmanWaterbomb's border
    # corners: 0.156 mm, the next ends 14.3 mm apart): then between twice that and a
    # twentieth of the next distance
    ends = np.concatenate([np.concatenate([s[:, :2], s[:, 2:]]) for s in raw.values()])
    default = DRAWN_SNAP_REL * PX_MM * np.hypot(*np.ptp(ends, axis=0))
    if name == "huffmanWaterbomb.svg":
        assert 2 * 0.1557 <= res.snap_mm <= 14.27 / 20
        assert any(w.startswith("snapping distance 0.312 mm chosen from the drawing")
                   for w in res.warnings), res.warnings
    else:
        assert res.snap_mm == pytest.approx(default)
    assert np.all(p.vertices_coords[:, 2] == 0)
    counts = p.counts()["edges_assignment"]
    # every stroke survives, split into at least one edge; nothing else appears
    assert set(counts) <= {"M", "V", "B", "J"}
    for L, segs in raw.items():
        assert counts.get(L, 0) >= len(segs), L
    # lengths by assignment: splitting preserves length, snapping moves each endpoint by
    # less than the snapping distance, pieces outside the border are dropped
    length = p.edge_lengths
    for L, segs in raw.items():
        raw_len = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]).sum() * PX_MM
        ours = length[p.edges_assignment == L].sum()
        slack = 2 * res.snap_mm * len(segs)
        assert ours <= raw_len + slack
        if res.counts["outside"] == 0:
            assert ours == pytest.approx(raw_len, abs=slack)
    # the border is one closed loop, all of it B; the sheet is a disk
    loops = p.boundary_loops
    assert len(loops) == 1
    assert len(loops[0]) == counts["B"]
    assert set(p.edges_assignment[p.edges_faces[:, 1] < 0]) == {"B"}
    assert p.euler_characteristic == 1
    assert p.n_vertices - p.n_edges + p.n_faces == 1
    # faces CCW seen from the front, none degenerate, tiling the region inside the border
    areas = triangle_signed_areas(p)
    assert (areas > 0).all()
    border_area = chain_area(raw["B"]) * PX_MM ** 2
    assert areas.sum() == pytest.approx(border_area, rel=1e-6)
    # fold angles from opacity: mountain -180 x opacity, valley +180 x opacity
    expected = {L: set() for L in "MV"}
    for colour, op, _ in raw_strokes(path):
        L = COLOUR_LETTER[colour]
        if L in expected:
            expected[L].add(round((-180.0 if L == "M" else 180.0) * op, 9))
    for L in "MV":
        got = {round(float(a), 9) for a in res.fold_angles_deg[p.edges_assignment == L]}
        assert got == expected[L], L
    assert np.all(res.fold_angles_deg[np.isin(p.edges_assignment, ["B", "J"])] == 0)
    # J edges are exactly the triangulation's diagonals
    assert counts.get("J", 0) == res.counts["diagonals"]


@pytest.mark.parametrize("name", FLAT_FOLDABLE)
def test_corpus_flat_foldable_patterns_satisfy_kawasaki(osim: Path, name: str) -> None:
    """Kawasaki at every interior vertex: alternate sector angles sum to pi.

    The bound is the file's own precision: a crease of length l whose ends the file draws
    up to ``spread`` apart at one vertex (a coordinate written as 698.643 by one stroke
    and 698.645 by another) can turn by 2 spread / l, and the residual is at most the sum
    over the vertex's creases. Files that draw every vertex consistently get 1e-6 rad.
    """
    res = read_svg(osim / name)
    raw = raw_segments(osim / name)
    _, spread = endpoint_clusters(np.concatenate([raw["M"], raw["V"], raw["B"]]))
    k = kawasaki_residuals(res.pattern)
    assert k, "no interior vertex"
    for v, (residual, lengths) in k.items():
        bound = max(1e-6, float(np.sum(2 * spread * PX_MM / lengths)))
        assert residual <= bound, (v, residual, bound)
    if spread == 0:
        assert max(r for r, _ in k.values()) <= 1e-6


def test_miura_ori_counts_and_degrees_match_the_file(osim: Path) -> None:
    path = osim / "miura-ori.svg"
    res = read_svg(path)
    p = res.pattern
    raw = raw_segments(path)
    counts = p.counts()["edges_assignment"]
    # no crease crosses another: each stroke is one edge, only the border is split
    assert res.counts["crossings"] == 0
    assert counts["M"] == len(raw["M"]) and counts["V"] == len(raw["V"])
    # interior-vertex crease degrees, from the raw file: creases ending at each vertex,
    # for vertices that are no endpoint of a border stroke and not on a border stroke
    creases = np.concatenate([raw["M"], raw["V"]])
    lab, _ = endpoint_clusters(creases)
    B = raw["B"]
    pts = np.concatenate([creases[:, :2], creases[:, 2:]])

    def on_border(q: np.ndarray) -> bool:
        a, b = B[:, :2], B[:, 2:]
        d = b - a
        t = np.clip(((q - a) * d).sum(1) / (d * d).sum(1), 0, 1)
        return bool((np.hypot(*(a + t[:, None] * d - q).T) < 0.05).any())

    raw_deg = Counter()
    for c, n in Counter(lab).items():
        if not on_border(pts[c]):
            raw_deg[n] += 1
    ev = p.edges_vertices
    crease = np.isin(p.edges_assignment, ["M", "V"])
    deg = np.bincount(ev[crease].ravel(), minlength=p.n_vertices)
    ours = Counter(int(deg[v]) for v in p.interior_vertices)
    assert ours == raw_deg
    assert set(ours) == {4}
    # Maekawa at every interior vertex: |M - V| = 2
    m = np.bincount(ev[p.edges_assignment == "M"].ravel(), minlength=p.n_vertices)
    vv = np.bincount(ev[p.edges_assignment == "V"].ravel(), minlength=p.n_vertices)
    assert np.all(np.abs(m - vv)[p.interior_vertices] == 2)


def test_exact_miura_through_svg_satisfies_kawasaki_to_1e9(tmp_path: Path) -> None:
    p, angles = miura_pattern()
    write_svg(tmp_path / "m.svg", p, fold_angles_deg=angles)
    q = read_svg(tmp_path / "m.svg").pattern
    k = kawasaki_residuals(q)
    assert len(k) == (6 - 1) * (5 - 1)
    assert max(r for r, _ in k.values()) <= 1e-9


# ============================================================================ round trips
def test_round_trip_fold_svg_fold_is_exact(tmp_path: Path) -> None:
    cp, angles = miura_pattern()
    foldfile.write_fold(tmp_path / "cp.fold", cp, frame_classes=("creasePattern",))
    p = foldfile.read_pattern(tmp_path / "cp.fold")
    a = np.empty(p.n_edges)
    a[edge_index(p.edges_vertices, cp.edges_vertices, p.n_vertices)] = angles
    write_svg(tmp_path / "cp.svg", p, fold_angles_deg=a)
    assert cmd_import(import_args(tmp_path / "cp.svg", tmp_path / "back.fold")) == 0
    q, qa = read_back(tmp_path / "back.fold")
    assert q.n_vertices == p.n_vertices and q.n_faces == p.n_faces
    # every crease keeps its position (exactly: floats are written with repr), its
    # assignment and its fold angle (exactly, via data-foldAngle)
    assert crease_table(q, qa) == crease_table(p, a)
    # the file is a creasePattern frame with 2D coordinates in mm
    raw = json.loads((tmp_path / "back.fold").read_text())
    assert raw["frame_classes"] == ["creasePattern"]
    assert raw["frame_unit"] == "mm"
    assert all(len(row) == 2 for row in raw["vertices_coords"])
    assert raw["edges_foldAngle"] == [float(x) for x in qa]


def test_round_trip_through_opacity_alone(tmp_path: Path) -> None:
    """Without data-foldAngle the opacity carries |angle| / 180; a tool that stores it
    in 8 bits keeps the angle to half the 1/255 quantum."""
    p, angles = miura_pattern()
    write_svg(tmp_path / "cp.svg", p, fold_angles_deg=angles)
    text = (tmp_path / "cp.svg").read_text()
    stripped = re.sub(r' data-foldAngle="[^"]*"', "", text)
    assert "data-foldAngle" not in stripped
    res = read_text(stripped)
    assert [r[:5] for r in crease_table(res.pattern, res.fold_angles_deg)] == \
        [r[:5] for r in crease_table(p, angles)]
    diff = np.array([x[5] - y[5] for x, y in zip(crease_table(res.pattern, res.fold_angles_deg),
                                                 crease_table(p, angles))])
    assert np.abs(diff).max() <= 180.0 / 255.0
    assert np.abs(diff).max() <= 1e-9  # we write the opacity with every digit

    def quantise(m: re.Match) -> str:
        return f'stroke-opacity="{round(float(m.group(1)) * 255) / 255!r}"'

    q8 = re.sub(r'stroke-opacity="([^"]*)"', quantise, stripped)
    res8 = read_text(q8)
    diff8 = np.array([x[5] - y[5] for x, y in zip(crease_table(res8.pattern,
                                                               res8.fold_angles_deg),
                                                  crease_table(p, angles))])
    assert np.abs(diff8).max() <= 0.5 * 180.0 / 255.0 + 1e-9


def test_y_flip_keeps_the_front_view(tmp_path: Path) -> None:
    """SVG is y-down: the writer negates y, the reader negates it back, so the drawing is
    the sheet seen from the front and the pattern is neither mirrored nor turned."""
    p, angles = miura_pattern()
    buf = io.StringIO()
    write_svg(buf, p, fold_angles_deg=angles)
    text = buf.getvalue()
    X = p.vertices_coords
    e = 0
    u, v = p.edges_vertices[e]
    m = re.search(r"<line ([^>]*)/>", text)
    at = dict(re.findall(r'([\w-]+)="([^"]*)"', m.group(1)))
    assert (float(at["x1"]), float(at["y1"]), float(at["x2"]), float(at["y2"])) == \
        (X[u, 0], -X[u, 1], X[v, 0], -X[v, 1])
    assert at["stroke"] == SVG_COLOURS[p.edges_assignment[e]]
    q = read_text(text).pattern
    assert (triangle_signed_areas(q) > 0).all()     # CCW from the front stays CCW
    assert np.array_equal(np.sort(q.vertices_coords, axis=0), np.sort(X, axis=0))
    # width/height in mm equal the viewBox size: one user unit is one mm
    w = re.search(r'width="([^"]*)mm" height="([^"]*)mm" viewBox="([^"]*)"', text)
    vb = [float(x) for x in w.group(3).split()]
    assert [float(w.group(1)), float(w.group(2))] == vb[2:]
    assert vb[0] == X[:, 0].min() - 5 and vb[1] == -X[:, 1].max() - 5


def test_round_trip_with_cut_flat_undriven_and_centimetres(tmp_path: Path) -> None:
    V, F = grid_triangles(2, 2)
    V = V[:, :2] * 3.0
    # open a slit from the border vertex (1, 0) to the centre (1, 1): vertex 1 is split
    V = np.vstack([V, V[1]])
    F = F.copy()
    right = np.isin(F, [2]).any(axis=1) | (F == 5).any(axis=1) & (F == 1).any(axis=1)
    F[right & (F == 1).any(axis=1)] = np.where(F[right & (F == 1).any(axis=1)] == 1, 9,
                                                F[right & (F == 1).any(axis=1)])
    asg = {(1, 4): "C", (9, 4): "C", (3, 4): "F", (4, 5): "U", (4, 7): "M"}
    p = Pattern.from_faces(V, F, assignment=asg, default_assignment="V",
                           meta={"unit": "cm"})
    assert p.counts()["edges_assignment"]["C"] == 2
    rng = np.random.default_rng(3)
    L = p.edges_assignment
    angles = np.where(L == "M", -rng.uniform(0, 180, p.n_edges),
                      np.where(L == "V", rng.uniform(0, 180, p.n_edges),
                               np.where(L == "U", 12.5, 0.0)))
    write_svg(tmp_path / "cut.svg", p, fold_angles_deg=angles)
    text = (tmp_path / "cut.svg").read_text()
    assert text.count('stroke="#00ff00"') == 1           # one line per crease
    assert text.count('data-assignment="F"') == 1 and 'stroke="#ff00ff"' in text
    res = read_svg(tmp_path / "cut.svg")
    q = res.pattern
    assert q.meta["unit"] == "mm"
    scaled = p.with_coords(p.vertices_coords * 10.0)       # cm -> mm
    assert crease_table(q, res.fold_angles_deg) == crease_table(scaled, angles)
    assert q.n_vertices == p.n_vertices == 10
    assert len(q.boundary_loops) == 1 and q.euler_characteristic == 1


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 5), m=st.integers(1, 4), seed=st.integers(0, 2**31 - 1),
       scale=st.floats(1e-3, 1e4))
def test_round_trip_random_jittered_grids(n: int, m: int, seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    V, F = grid_triangles(n, m)
    V = V[:, :2]
    inner = (V[:, 0] > 0) & (V[:, 0] < n) & (V[:, 1] > 0) & (V[:, 1] < m)
    V[inner] += rng.uniform(-0.3, 0.3, (int(inner.sum()), 2))
    V *= scale
    p = Pattern.from_faces(V, F)
    L = np.where(p.edges_faces[:, 1] < 0, "B", rng.choice(list("MVJFU"), p.n_edges))
    p = p.replace(edges_assignment=L)
    mag = rng.uniform(0, 180, p.n_edges)
    angles = np.where(L == "M", -mag, np.where(L == "V", mag, 0.0))
    buf = io.StringIO()
    write_svg(buf, p, fold_angles_deg=angles)
    res = read_text(buf.getvalue())
    assert crease_table(res.pattern, res.fold_angles_deg) == crease_table(p, angles)
    assert res.snap_mm == pytest.approx(EXACT_SNAP_REL * np.hypot(*np.ptp(V, axis=0)))


# ============================================================================ writer
def test_writer_refuses_a_non_flat_pattern_and_leaves_no_file(tmp_path: Path) -> None:
    V, F = grid_triangles(2, 2, rng=np.random.default_rng(0), z=0.5)
    p = Pattern.from_faces(V, F)
    out = tmp_path / "x.svg"
    with pytest.raises(InputError, match=r"not flat: vertex \d+ has z"):
        write_svg(out, p)
    assert list(tmp_path.iterdir()) == []
    out.write_text("keep me")
    with pytest.raises(InputError):
        write_svg(out, p)
    assert out.read_text() == "keep me"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["x.svg"]


def test_writer_units(tmp_path: Path) -> None:
    V, F = grid_triangles(1, 1)
    p = Pattern.from_faces(V, F, meta={"unit": "unit"})
    with pytest.raises(InputError, match="unit_scale"):
        write_svg(io.StringIO(), p)
    buf = io.StringIO()
    write_svg(buf, p, unit_scale=2.5, margin_mm=0)
    assert 'width="2.5mm" height="2.5mm"' in buf.getvalue()
    q = read_text(buf.getvalue()).pattern
    assert np.array_equal(np.sort(q.vertices_coords[:, :2], axis=0),
                          np.sort(V[:, :2] * 2.5, axis=0))
    with pytest.raises(InputError, match="contradicts"):
        write_svg(io.StringIO(), p.replace(meta={"unit": "in"}), unit_scale=2.5)
    with pytest.raises(InputError, match="not a length"):
        write_svg(io.StringIO(), p.replace(meta={"unit": "furlong"}))
    buf = io.StringIO()
    write_svg(buf, p.replace(meta={"unit": "in"}), margin_mm=0)
    assert 'width="25.4mm"' in buf.getvalue()


def test_writer_checks_fold_angles() -> None:
    p, angles = miura_pattern(2, 2)
    with pytest.raises(InputError, match="shape"):
        write_svg(io.StringIO(), p, fold_angles_deg=angles[:-1])
    bad = angles.copy()
    bad[0] = np.nan
    with pytest.raises(InputError, match=r"fold_angles_deg\[0\]"):
        write_svg(io.StringIO(), p, fold_angles_deg=bad)
    e = int(np.flatnonzero(p.edges_assignment == "M")[0])
    bad = angles.copy()
    bad[e] = 30.0
    with pytest.raises(InputError, match=rf"edge {e} .* assigned M"):
        write_svg(io.StringIO(), p, fold_angles_deg=bad)


def test_writer_without_angles_draws_full_opacity_and_no_data_angle() -> None:
    p, _ = miura_pattern(2, 2)
    buf = io.BytesIO()
    write_svg(buf, p)
    text = buf.getvalue().decode()
    assert "data-foldAngle" not in text
    assert set(re.findall(r'stroke-opacity="([^"]*)"', text)) == {"1.0"}
    res = read_svg(io.BytesIO(buf.getvalue()))
    L = res.pattern.edges_assignment
    assert np.all(res.fold_angles_deg[L == "M"] == -180) and \
        np.all(res.fold_angles_deg[L == "V"] == 180)
    # only the writer's colours, hex, one line per edge
    assert set(re.findall(r'stroke="([^"]*)"', text)) <= set(SVG_COLOURS.values())
    assert text.count("<line ") == p.n_edges


def test_write_failure_leaves_existing_file_and_no_temporary(tmp_path: Path,
                                                            monkeypatch) -> None:
    p, angles = miura_pattern(2, 2)
    out = tmp_path / "cp.svg"
    out.write_text("old")

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError):
        write_svg(out, p, fold_angles_deg=angles)
    assert out.read_text() == "old"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["cp.svg"]


# ============================================================================ SVG features
def _affine(kind: str, *v: float) -> np.ndarray:
    """3x3 matrix of an SVG transform (independent of the module's parser)."""
    if kind == "matrix":
        a, b, c, d, e, f = v
        return np.array([[a, c, e], [b, d, f], [0, 0, 1]])
    if kind == "translate":
        return np.array([[1, 0, v[0]], [0, 1, v[1] if len(v) > 1 else 0], [0, 0, 1]])
    if kind == "scale":
        return np.diag([v[0], v[1] if len(v) > 1 else v[0], 1.0])
    if kind == "rotate":
        t = math.radians(v[0])
        R = np.array([[math.cos(t), -math.sin(t), 0], [math.sin(t), math.cos(t), 0], [0, 0, 1]])
        if len(v) == 3:
            return _affine("translate", v[1], v[2]) @ R @ _affine("translate", -v[1], -v[2])
        return R
    if kind == "skewX":
        return np.array([[1, math.tan(math.radians(v[0])), 0], [0, 1, 0], [0, 0, 1]])
    return np.array([[1, 0, 0], [math.tan(math.radians(v[0])), 1, 0], [0, 0, 1]])


@pytest.mark.parametrize("outer,inner", [
    (("translate", 10, -5), ("rotate", 30)),
    (("rotate", 45, 5, 5), ("scale", 1.5, 0.5)),
    (("matrix", 0.8, 0.3, -0.2, 0.9, 3, 4), ("skewX", 20)),
    (("skewY", -15), ("translate", 7)),
    (("scale", 2), ("rotate", -90, 1, 2)),
])
def test_transforms_compose_like_svg(outer, inner) -> None:
    def txt(t):
        return f"{t[0]}({', '.join(repr(float(x)) for x in t[1:])})"

    # the sheet itself (a border path) drawn through nested transforms
    body = (f'<g transform="{txt(outer)}"><g><path transform="{txt(inner)} translate(1 1)" '
            'stroke="black" d="M0,0 L10,0 l0,5 H0 z"/></g></g>')
    res = read_text(svg_of(body, border=""))
    M = _affine(*outer) @ _affine(*inner) @ _affine("translate", 1, 1)
    pts = np.array([[0, 0, 1], [10, 0, 1], [10, 5, 1], [0, 5, 1]], float) @ M.T
    expected = np.unique((pts[:, :2] * [1, -1]).round(9), axis=0)   # y flipped, 1 mm/unit
    got = np.unique(res.pattern.vertices_coords[:, :2].round(9), axis=0)
    assert np.allclose(got, expected, atol=1e-9)
    assert res.pattern.face_areas.sum() == pytest.approx(50.0 * abs(np.linalg.det(M)))
    assert (triangle_signed_areas(res.pattern) > 0).all()


def test_path_commands_absolute_relative_and_implicit() -> None:
    # one square ring of mountains written four ways; each closes on itself
    d_forms = ["M-50,-50 L50,-50 L50,50 L-50,50 Z", "m-50-50 100 0 0 100-100 0z",
               "M-50,-50H50V50H-50V-50", "M -50 -50 h 100 v 100 h -100 z"]
    tables = []
    for d in d_forms:
        res = read_text(svg_of(f'<path stroke="#f00" fill="none" d="{d}"/>',
                               '<line stroke="#00f" x1="-100" y1="0" x2="100" y2="0"/>'))
        p = res.pattern
        assert p.counts()["edges_assignment"]["M"] == 4 + 2   # ring split by the valley
        tables.append(crease_table(p, res.fold_angles_deg))
    assert all(t == tables[0] for t in tables)
    for shape in ('<polygon stroke="red" points="-50,-50 50,-50 50,50 -50,50"/>',
                  '<polyline stroke="red" points="-50,-50 50,-50 50,50 -50,50 -50,-50"/>',
                  '<rect stroke="red" x="-50" y="-50" width="100" height="100"/>'):
        res = read_text(svg_of(shape,
                               '<line stroke="#00f" x1="-100" y1="0" x2="100" y2="0"/>'))
        assert crease_table(res.pattern, res.fold_angles_deg) == tables[0]


def test_styles_classes_inheritance_and_opacity() -> None:
    body = ('<style>.m { stroke: #FF0000 } line.v { stroke: rgb(0, 0, 255); '
            'stroke-opacity: 50% } #x { stroke: red }</style>'
            '<line class="m" x1="-100" y1="-50" x2="100" y2="-50"/>'
            '<line class="v" x1="-100" y1="0" x2="100" y2="0"/>'
            '<g stroke="blue" opacity="0.5"><line stroke-opacity="0.5" x1="-100" y1="50" '
            'x2="100" y2="50"/></g>'
            '<line id="x" stroke="#000" style="stroke:#f00;stroke-opacity:0.25" x1="-50" '
            'y1="-100" x2="-50" y2="100"/>'
            '<line stroke="currentColor" color="lime" x1="50" y1="-100" x2="50" y2="0"/>')
    res = read_text(svg_of(body))
    p, a = res.pattern, res.fold_angles_deg
    X = p.vertices_coords
    ev = p.edges_vertices
    mid = 0.5 * (X[ev[:, 0]] + X[ev[:, 1]])
    y = -mid[:, 1]                                       # SVG y of each edge
    crease = p.edges_assignment != "J"
    horiz = crease & np.isclose(X[ev[:, 0], 1], X[ev[:, 1], 1])
    assert set(a[horiz & np.isclose(y, -50)]) == {-180.0}
    assert set(a[horiz & np.isclose(y, 0)]) == {90.0}
    assert set(a[horiz & np.isclose(y, 50)]) == {45.0}
    vert = crease & np.isclose(X[ev[:, 0], 0], X[ev[:, 1], 0])
    assert set(p.edges_assignment[vert & np.isclose(mid[:, 0], -50)]) == {"M"}
    assert set(a[vert & np.isclose(mid[:, 0], -50)]) == {-45.0}   # style attribute wins
    assert set(p.edges_assignment[vert & np.isclose(mid[:, 0], 50)]) == {"C"}


@pytest.mark.parametrize("colour,letter", [("#f00", "M"), ("#FF0000", "M"), ("red", "M"),
                                            ("rgb(100%, 0%, 0%)", "M"), ("#00f", "V"),
                                            ("blue", "V"), ("lime", "C"), ("#0f0", "C"),
                                            ("yellow", "J"), ("#ffff00", "J"),
                                            ("magenta", "U"), ("fuchsia", "U")])
def test_colours(colour: str, letter: str) -> None:
    res = read_text(svg_of(f'<line stroke="{colour}" x1="-100" y1="0" x2="100" y2="0"/>'))
    got = set(res.pattern.counts()["edges_assignment"])
    assert letter in got and got <= {letter, "B", "J"}    # J: the two halves' diagonals


def test_units_from_width_height_and_viewbox() -> None:
    body = '<line stroke="red" x1="0" y1="5" x2="10" y2="5"/>'
    border = '<rect x="0" y="0" width="10" height="10" stroke="black"/>'
    cases = [('width="100mm" height="100mm" viewBox="0 0 10 10"', 10.0),
             ('width="1in" height="1in" viewBox="0 0 10 10"', 2.54),
             ('width="10cm" height="20cm" viewBox="0 0 10 20"', 10.0),
             ('width="72pt" height="72pt" viewBox="0 0 10 10"', 2.54),
             ('width="10" height="10" viewBox="0 0 10 10"', PX_MM),
             ('viewBox="0 0 10 10"', PX_MM),
             ('width="20mm" height="10mm" viewBox="0 0 10 10"', 1.0)]   # meet: the smaller
    for attrs, mm in cases:
        res = read_text(f'<svg xmlns="http://www.w3.org/2000/svg" {attrs}>{border}{body}</svg>')
        assert res.mm_per_user_unit == pytest.approx((mm, mm), rel=1e-12), attrs
        assert res.pattern.face_areas.sum() == pytest.approx(100 * mm * mm, rel=1e-12)
    res = read_text(f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 10 10">{border}'
                    f'{body}</svg>', unit_mm=3.0)
    assert res.pattern.face_areas.sum() == pytest.approx(900.0)
    res = read_text('<svg xmlns="http://www.w3.org/2000/svg" width="20mm" height="10mm" '
                    f'viewBox="0 0 10 10" preserveAspectRatio="none">{border}{body}</svg>')
    assert res.mm_per_user_unit == (2.0, 1.0)


def test_ignored_content() -> None:
    """Hidden, unstroked, non-SVG-namespace and defs content is not a crease."""
    body = ('<defs><line stroke="red" x1="-100" y1="0" x2="100" y2="0"/></defs>'
            '<line display="none" stroke="red" x1="-100" y1="10" x2="100" y2="10"/>'
            '<g visibility="hidden"><line stroke="red" x1="-100" y1="20" x2="100" y2="20"/></g>'
            '<line stroke="none" x1="-100" y1="30" x2="100" y2="30"/>'
            '<rect x="-90" y="-90" width="10" height="10" fill="#f00"/>'
            '<text x="0" y="0">legend</text>'
            '<foo:bar xmlns:foo="urn:x"><foo:line stroke="red"/></foo:bar>'
            '<line stroke="red" x1="-100" y1="-40" x2="100" y2="-40"/>')
    res = read_text(svg_of(body))
    assert res.pattern.counts()["edges_assignment"]["M"] == 1


# ============================================================================ planar graph
def test_crossings_t_junctions_and_overlaps() -> None:
    body = ('<line stroke="red" x1="-100" y1="0" x2="40" y2="0"/>'      # overlapping pair
            '<line stroke="red" x1="-20" y1="0" x2="100" y2="0"/>'
            '<line stroke="red" x1="-100" y1="0" x2="100" y2="0"/>'     # and a third copy
            '<line stroke="blue" x1="0" y1="-100" x2="0" y2="100"/>'    # crosses at (0, 0)
            '<line stroke="blue" x1="50" y1="0" x2="50" y2="100"/>'     # T onto the red
            '<line stroke="blue" x1="-100" y1="-100" x2="100" y2="100"/>')  # through (0, 0)
    res = read_text(svg_of(body))
    p = res.pattern
    c = p.counts()["edges_assignment"]
    assert res.counts["merged"] > 0
    # red: the union, once, split at every end of the three strokes and at the T of the
    # x = 50 valley: -100, -20, 0, 40, 50, 100
    red = p.edge_lengths[p.edges_assignment == "M"]
    assert c["M"] == 5 and red.sum() == pytest.approx(200.0)
    # blue: x = 0 split at the centre; x = 50 split by the diagonal; the diagonal split at
    # the centre and at x = 50
    assert c["V"] == 2 + 2 + 3
    assert (triangle_signed_areas(p) > 0).all()
    assert triangle_signed_areas(p).sum() == pytest.approx(200.0 ** 2)
    # the triple point is one vertex of degree 6
    X = p.vertices_coords[:, :2]
    centre = int(np.flatnonzero(np.all(np.abs(X) < 1e-9, axis=1))[0])
    crease = p.edges_assignment != "J"
    assert np.sum(crease & (p.edges_vertices == centre).any(axis=1)) == 6


def _orient(p, q, r):
    return np.sign((q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1])
                   - (q[..., 1] - p[..., 1]) * (r[..., 0] - p[..., 0]))


def _chords(n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n chords of the square [-100, 100]^2 in general position — crossings and ends at
    least 0.2 apart, 7 times the snapping distance, so that no small triangle of three
    chords collapses — and which pairs cross."""
    def on(sd, tt):
        sd = sd[:, None]
        return np.select([sd == 0, sd == 1, sd == 2, sd == 3],
                         [np.stack([tt, -100 + 0 * tt], -1), np.stack([100 + 0 * tt, tt], -1),
                          np.stack([tt, 100 + 0 * tt], -1), np.stack([-100 + 0 * tt, tt], -1)])

    while True:
        side = rng.integers(0, 4, (n, 2))
        side[:, 1] = (side[:, 0] + rng.integers(1, 4, n)) % 4
        t = rng.uniform(-90, 90, (n, 2))
        A, B = on(side[:, 0], t[:, 0]), on(side[:, 1], t[:, 1])
        i, j = np.triu_indices(n, 1)
        cross = (_orient(A[i], B[i], A[j]) * _orient(A[i], B[i], B[j]) < 0) & \
            (_orient(A[j], B[j], A[i]) * _orient(A[j], B[j], B[i]) < 0)
        r, s_ = B[i] - A[i], B[j] - A[j]
        w = A[j] - A[i]
        with np.errstate(divide="ignore", invalid="ignore"):
            den = r[:, 0] * s_[:, 1] - r[:, 1] * s_[:, 0]
            tt = (w[:, 0] * s_[:, 1] - w[:, 1] * s_[:, 0]) / den
        X = (A[i] + tt[:, None] * r)[cross]
        pts = np.concatenate([X, A, B])
        d = np.hypot(*(pts[:, None] - pts[None]).T)[np.triu_indices(len(pts), 1)]
        if d.size == 0 or d.min() > 0.2:
            return A, B, cross


def test_random_chords_split_at_every_crossing() -> None:
    """Chords of the square in general position: the crossings found equal the pairs a
    brute-force orientation test says cross, every chord is cut at each of its
    crossings, and Euler's formula holds."""
    rng = np.random.default_rng(11)
    for n in (5, 30):
        A, B, cross = _chords(n, rng)
        body = "".join(f'<line stroke="red" x1="{a[0]!r}" y1="{a[1]!r}" x2="{b[0]!r}" '
                       f'y2="{b[1]!r}"/>' for a, b in zip(A.tolist(), B.tolist()))
        res = read_text(svg_of(body))
        assert res.counts["crossings"] == int(cross.sum())
        p = res.pattern
        assert int((p.edges_assignment == "M").sum()) == n + 2 * int(cross.sum())
        assert res.counts["merged"] == 0
        assert p.euler_characteristic == 1
        assert (triangle_signed_areas(p) > 0).all()
        assert triangle_signed_areas(p).sum() == pytest.approx(200.0 ** 2)


def test_nearly_concurrent_lines_meet_in_one_vertex() -> None:
    """Three lines whose pairwise crossings lie within the snapping distance (a drawn
    waterbomb centre) meet in one vertex with six creases."""
    eps = 0.3 * DRAWN_SNAP_REL * 200 * math.sqrt(2)          # well inside the snap
    body = (f'<line stroke="red" x1="-100" y1="{eps!r}" x2="100" y2="{eps!r}"/>'
            '<line stroke="red" x1="0" y1="-100" x2="0" y2="100"/>'
            f'<line stroke="blue" x1="-100" y1="-100" x2="{100 + eps!r}" y2="100"/>')
    res = read_text(svg_of(body))
    p = res.pattern
    crease = p.edges_assignment != "J"
    deg = np.bincount(p.edges_vertices[crease].ravel(), minlength=p.n_vertices)
    assert sorted(deg[p.interior_vertices].tolist()) == [6]
    assert res.counts["crossings"] == 3


def test_broad_phase_finds_every_pair_within_tolerance() -> None:
    rng = np.random.default_rng(5)
    A = rng.uniform(0, 1, (400, 2))
    B = A + rng.normal(0, 0.05, (400, 2))
    B[:20] = A[:20] + rng.normal(0, 0.6, (20, 2))          # a few long ones
    tol = 0.01
    cand = {tuple(x) for x in _grid_pairs(A, B, tol).tolist()}

    def seg_dist(p, q, r, s):
        def pt(x, a, b):
            d = b - a
            t = np.clip(((x - a) * d).sum(-1) / (d * d).sum(-1), 0, 1)
            return np.hypot(*(a + t[..., None] * d - x).T)
        return np.minimum.reduce([pt(p, r, s), pt(q, r, s), pt(r, p, q), pt(s, p, q)])

    i, j = np.triu_indices(len(A), 1)
    near = seg_dist(A[i], B[i], A[j], B[j]) <= tol
    # segments that properly cross are at distance 0 but the endpoint distances miss it
    near |= (_orient(A[i], B[i], A[j]) * _orient(A[i], B[i], B[j]) < 0) & \
        (_orient(A[j], B[j], A[i]) * _orient(A[j], B[j], B[i]) < 0)
    must = {(int(a), int(b)) for a, b in zip(i[near], j[near])}
    assert must <= cand
    assert len(must) > 100


def test_sheet_with_a_hole_and_creases_outside() -> None:
    body = ('<rect x="-30" y="-30" width="60" height="60" stroke="black"/>'
            + "".join(f'<line stroke="red" x1="{s * 30}" y1="{t * 30}" x2="{s * 100}" '
                      f'y2="{t * 100}"/>' for s in (-1, 1) for t in (-1, 1))
            + '<line stroke="blue" x1="-150" y1="90" x2="150" y2="90"/>'   # sticks out
            + '<line stroke="blue" x1="120" y1="-100" x2="140" y2="100"/>')  # all outside
    head = SVG_HEAD.replace('viewBox="-100 -100 200 200"', 'viewBox="-150 -150 300 300"') \
        .replace('"200mm"', '"300mm"')
    res = read_text(svg_of(body, head=head))
    p = res.pattern
    assert p.euler_characteristic == 0 and len(p.boundary_loops) == 2
    assert triangle_signed_areas(p).sum() == pytest.approx(200.0 ** 2 - 60.0 ** 2)
    assert (triangle_signed_areas(p) > 0).all()
    # outside: the two overhangs of y = 90 (the right one cut in two by the outside
    # line) and the outside line's two halves
    assert res.counts["outside"] == 5
    assert any("outside the border" in w for w in res.warnings)
    v = p.edge_lengths[p.edges_assignment == "V"]
    assert v.sum() == pytest.approx(200.0)


def test_non_convex_faces_are_triangulated_without_new_vertices() -> None:
    # a star-shaped sheet whose faces have reflex and straight corners
    k = 7
    ang = np.pi / 2 + 2 * np.pi * np.arange(2 * k) / (2 * k)
    r = np.where(np.arange(2 * k) % 2 == 0, 90.0, 35.0)
    pts = np.stack([r * np.cos(ang), -r * np.sin(ang)], axis=1)
    # split every edge of the star at its midpoint (straight corners)
    ring = []
    for a, b in zip(pts, np.roll(pts, -1, axis=0)):
        ring += [a, 0.5 * (a + b)]
    d = "M" + " L".join(f"{float(x)!r},{float(y)!r}" for x, y in ring) + " Z"
    res = read_text(svg_of(f'<path stroke="black" d="{d}"/>', border=""))
    p = res.pattern
    assert p.n_vertices == len(ring)
    assert p.n_faces == len(ring) - 2
    assert (triangle_signed_areas(p) > 0).all()
    x, y = np.array(ring).T
    assert triangle_signed_areas(p).sum() == pytest.approx(
        0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
    assert res.counts["diagonals"] == len(ring) - 3


# ============================================================================ bad input
def _error(text: str, tmp_path: Path, **kw) -> str:
    path = tmp_path / "bad.svg"
    path.write_text(text)
    with pytest.raises(InputError) as exc:
        read_svg(path, **kw)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: ")
    assert "\n" not in msg
    return msg


def test_no_border(tmp_path: Path) -> None:
    msg = _error(svg_of('<line stroke="red" x1="-100" y1="0" x2="100" y2="0"/>', border=""),
                 tmp_path)
    assert "no border" in msg
    assert "no border" in _error('<svg xmlns="http://www.w3.org/2000/svg"/>', tmp_path)


def test_unknown_colours_are_listed_not_guessed(tmp_path: Path) -> None:
    body = ('<line id="g" stroke="green" x1="-100" y1="0" x2="100" y2="0"/>'
            '<line stroke="#fe0000" x1="0" y1="-100" x2="0" y2="100"/>'
            '<line stroke="url(#grad)" x1="-100" y1="-50" x2="100" y2="-50"/>')
    msg = _error(svg_of(body), tmp_path)
    assert "3 stroke(s)" in msg
    assert '<line id="g"> at line 1 stroke green (#008000)' in msg
    assert "stroke #fe0000" in msg and "url(#grad)" in msg
    res = read_svg(tmp_path / "bad.svg", ignore_unknown=True)
    assert set(res.pattern.counts()["edges_assignment"]) == {"B", "J"}
    assert any("unknown colour" in w for w in res.warnings)


@pytest.mark.parametrize("body,what", [
    ('<path stroke="red" d="M-50,0 C0,-50 0,50 50,0"/>', "path command 'C' draws a curve"),
    ('<path stroke="red" d="M-50,0 a10,10 0 0 1 20,0"/>', "path command 'a'"),
    ('<circle stroke="red" cx="0" cy="0" r="10"/>', "<circle> is curved"),
    ('<rect stroke="red" x="0" y="0" width="5" height="5" rx="1"/>', "rounded corners"),
])
def test_curves_are_refused_naming_the_element(tmp_path: Path, body: str, what: str) -> None:
    msg = _error(svg_of(body), tmp_path)
    assert what in msg and "at line 1" in msg


def test_malformed_empty_and_non_svg(tmp_path: Path) -> None:
    msg = _error(SVG_HEAD + BORDER + '<line stroke="red" x1="0"', tmp_path)
    assert "malformed XML at line 1" in msg
    assert "empty file" in _error("", tmp_path)
    assert "empty file" in _error("  \n", tmp_path)
    assert "root element is <html>" in _error("<html/>", tmp_path)
    assert "not in the SVG namespace" in _error('<svg xmlns="urn:other"/>', tmp_path)
    assert "entity" in _error('<!DOCTYPE svg [<!ENTITY a "aaaa">]><svg/>', tmp_path)


@pytest.mark.parametrize("body,what", [
    ('<line stroke="red" x1="NaN" y1="0" x2="10" y2="0"/>', "x1 is 'NaN'"),
    ('<line stroke="red" x1="0" y1="inf" x2="10" y2="0"/>', "y1 is 'inf'"),
    ('<path stroke="red" d="M0,0 L NaN,3"/>', "cannot parse the path data near 'NaN"),
    ('<polyline stroke="red" points="0,0 nan,1"/>', "cannot parse points"),
    ('<line stroke="red" transform="scale(1e308) scale(1e308)" x1="0" y1="0" x2="1" '
     'y2="0"/>', "not finite after the transforms"),
    ('<line stroke="red" x1="1mm" y1="0" x2="10" y2="0"/>', "units other than px"),
    ('<line stroke="red" transform="rotate(1, 2)" x1="0" y1="0" x2="1" y2="0"/>',
     "not a valid SVG transform"),
    ('<use href="#a"/>', "<use> is not supported"),
])
def test_bad_numbers_and_unsupported_svg(tmp_path: Path, body: str, what: str) -> None:
    msg = _error(svg_of(body), tmp_path)
    assert what in msg and "at line 1" in msg


@pytest.mark.parametrize("body,what", [
    ('<path stroke="black" d="M-100,-100 H100 V100 H-100"/>', "border is not closed"),
    ('<line stroke="red" x1="-100" y1="0" x2="0" y2="0"/>', "ends inside the sheet at (0, 0)"),
    ('<line stroke="red" x1="-100" y1="0" x2="100" y2="0"/>'
     '<line stroke="blue" x1="-50" y1="0" x2="50" y2="0"/>', "both draw the line"),
    ('<path stroke="red" d="M-10,-10 L10,-10 L0,10 Z"/>', "meet no other line"),
    ('<line stroke="red" data-assignment="V" x1="-100" y1="0" x2="100" y2="0"/>',
     "contradicts the stroke colour"),
    ('<line stroke="blue" data-foldAngle="-30" x1="-100" y1="0" x2="100" y2="0"/>',
     "has the sign of a mountain"),
    ('<style>g line { stroke: red }</style>', "CSS selector 'g line' is not supported"),
])
def test_bad_patterns(tmp_path: Path, body: str, what: str) -> None:
    msg = _error(svg_of(body, border=BORDER if "black" not in body else ""), tmp_path)
    assert what in msg, msg


def test_cli_import_writes_nothing_on_bad_input(tmp_path: Path) -> None:
    (tmp_path / "bad.svg").write_text(svg_of('<line stroke="green" x1="-100" y1="0" '
                                             'x2="100" y2="0"/>'))
    out = tmp_path / "out.fold"
    with pytest.raises(InputError, match="bad.svg: 1 stroke"):
        cmd_import(import_args(tmp_path / "bad.svg", out))
    assert sorted(x.name for x in tmp_path.iterdir()) == ["bad.svg"]
    assert cmd_import(import_args(tmp_path / "bad.svg", out, ignore_unknown=True)) == 0
    q, qa = read_back(out)
    assert set(q.edges_assignment) == {"B", "J"}


def test_cli_import_of_a_corpus_file(osim: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "w.fold"
    assert cmd_import(import_args(osim / "waterbombBase.svg", out, quiet=False)) == 0
    printed = capsys.readouterr().out
    assert "9 vertices, 16 edges (B 8, M 4, V 4), 8 triangles" in printed
    q, qa = read_back(out)
    res = read_svg(osim / "waterbombBase.svg")
    assert crease_table(q, qa) == crease_table(res.pattern, res.fold_angles_deg)
    assert sorted(set(qa.tolist())) == [-180.0, 0.0, 90.0]


def test_tolerance_choice() -> None:
    # a drawn file: a crease that stops 0.02 short of the border on a 200-unit sheet
    # (7e-5 of the diagonal) snaps with the drawn default, not with a tighter tolerance
    text = svg_of('<line stroke="red" x1="-99.98" y1="0" x2="100" y2="0"/>')
    res = read_text(text)
    assert res.snap_mm == pytest.approx(DRAWN_SNAP_REL * 200 * math.sqrt(2))
    with pytest.raises(InputError, match="ends inside the sheet"):
        read_text(text, tolerances=SvgTolerances(snap_rel=1e-6))
    with pytest.raises(InputError, match="snap_rel"):
        SvgTolerances(snap_rel=0.5)
