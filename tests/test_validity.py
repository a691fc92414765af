"""rigidfold.validity and ``rigidfold check`` against an independent re-implementation.

The second method is written another way on purpose: it reads the FOLD JSON itself (no
Pattern, no foldfile), computes corner angles with math.atan2 of raw coordinates in plain
Python loops, Kawasaki by alternating sums over neighbours sorted from scratch, Maekawa by
counting, edge lengths per frame from the JSON coordinates, and M/V signs from the raw
``edges_foldAngle``. Both are run on the shared corpus, on a design solved here, and on
broken files made from them.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rigidfold.cli import main
from rigidfold.validity import ValidityTolerances, check_file

TOL = ValidityTolerances()


# ----------------------------------------------------------------- the second method
def _fan(faces):
    for f in faces:
        for i in range(1, len(f) - 1):
            yield (f[0], f[i], f[i + 1])


def _corner(P, a, b, c):
    """Angle at a of triangle (a, b, c) by atan2(|u x v|, u . v), 3D."""
    u = [P[b][k] - P[a][k] for k in range(3)]
    v = [P[c][k] - P[a][k] for k in range(3)]
    cx = (u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0])
    return math.atan2(math.sqrt(sum(x * x for x in cx)), sum(u[k] * v[k] for k in range(3)))


def _coords3(frame):
    return [list(map(float, p)) + [0.0] * (3 - len(p)) for p in frame["vertices_coords"]]


def _boundary_vertices(faces):
    """Vertices on an edge used by one triangle side only (fan triangulation: the
    polygon's own sides)."""
    count = {}
    for f in faces:
        n = len(f)
        for i in range(n):
            e = tuple(sorted((f[i], f[(i + 1) % n])))
            count[e] = count.get(e, 0) + 1
    out = set()
    for e, k in count.items():
        if k == 1:
            out.update(e)
    return out


def angle_sum_worst(frame):
    """max |2π − Σθ| over interior vertices (polygon faces fanned)."""
    P = _coords3(frame)
    faces = frame["faces_vertices"]
    total = {}
    for a, b, c in _fan(faces):
        for x, y, z in ((a, b, c), (b, c, a), (c, a, b)):
            total[x] = total.get(x, 0.0) + _corner(P, x, y, z)
    bnd = _boundary_vertices(faces)
    res = [abs(2 * math.pi - s) for v, s in total.items() if v not in bnd]
    return max(res, default=0.0)


def kawasaki_failures(frame, tol):
    """Interior vertices whose M/V creases break Kawasaki (or have an odd count), and the
    Maekawa failures, from the raw edges of a flat frame."""
    P = frame["vertices_coords"]
    nbrs = {}
    for (u, v), a in zip(frame["edges_vertices"], frame["edges_assignment"]):
        if a in "MVU":
            nbrs.setdefault(u, []).append((v, a))
            nbrs.setdefault(v, []).append((u, a))
    bnd = _boundary_vertices(frame["faces_vertices"])
    kaw, mae = set(), set()
    for v, lst in nbrs.items():
        if v in bnd or any(a == "U" for _, a in lst):
            continue
        angles = sorted(math.atan2(P[w][1] - P[v][1], P[w][0] - P[v][0]) for w, _ in lst)
        if len(angles) % 2:
            kaw.add(v)
            mae.add(v)
            continue
        alt = 0.0
        for i in range(len(angles)):
            nxt = angles[(i + 1) % len(angles)] + (2 * math.pi if i == len(angles) - 1 else 0)
            alt += (1 if i % 2 == 0 else -1) * (nxt - angles[i])
        if abs(alt) / 2 > tol:
            kaw.add(v)
        m = sum(a == "M" for _, a in lst)
        if abs(m - (len(lst) - m)) != 2:
            mae.add(v)
    return kaw, mae


def fold_sign_failures(frame):
    """Edges whose file fold angle contradicts M/V (FOLD: valley > 0)."""
    out = set()
    for e, (a, deg) in enumerate(zip(frame["edges_assignment"],
                                     frame.get("edges_foldAngle") or [])):
        if deg is None:
            continue
        if (a == "M" and math.radians(deg) > TOL.fold_sign) or \
                (a == "V" and math.radians(deg) < -TOL.fold_sign):
            out.add(e)
    return out


def frames_of(doc):
    top = {k: v for k, v in doc.items() if not k.startswith("file_")}
    frames = [top]
    for fr in doc.get("file_frames", []):
        merged = dict(top) if fr.get("frame_inherit") else {}
        merged.update(fr)
        frames.append(merged)
    return frames


# ----------------------------------------------------------------- inputs
@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    out = tmp_path_factory.mktemp("design")
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["design", "--example", "dome:n=4", "-q", "-o", str(out)]) == 0
    return out / "pattern.fold"


def _fold_files(corpus):
    return sorted((corpus / "fold-spec").glob("*.fold"))


def test_corpus_fold_files_agree_with_second_method(corpus):
    for path in _fold_files(corpus):
        doc = json.loads(path.read_text())
        v = check_file(path)
        frame = frames_of(doc)[0]
        classes = frame.get("frame_classes", [])
        worst = angle_sum_worst(frame)
        dev = v.check("developability")
        if "foldedForm" in classes and all(len(p) == 2 or abs(p[2]) < 1e-12
                                           for p in frame["vertices_coords"]):
            continue   # a flat folded state: not an angle-sum check
        assert dev.worst == pytest.approx(worst, abs=1e-12), path.name
        assert (dev.status == "fail") == (worst > TOL.angle_sum), path.name
        mv = v.check("mv_fold_angles")
        file_bad = {it["edge"] for it in mv.items if it["from"] == "file"}
        assert file_bad == fold_sign_failures(frame), path.name


def test_corpus_drawings_kawasaki_agrees_with_second_method(corpus, tmp_path):
    """On the Origami Simulator drawings, through the FOLD the importer writes (so the
    second method reads plain JSON)."""
    from rigidfold.validity import DRAWN_KAWASAKI

    checked = 0
    for svg in sorted((corpus / "origamisimulator").glob("*.svg")):
        out = tmp_path / (svg.stem + ".fold")
        with contextlib.redirect_stdout(io.StringIO()):
            assert main(["import", str(svg), "-o", str(out), "-q"]) == 0
        v = check_file(svg)
        frame = json.loads(out.read_text())
        kaw, mae = kawasaki_failures(frame, DRAWN_KAWASAKI)
        k = v.check("kawasaki")
        if k.status == "skip":
            continue
        checked += 1
        assert {it["vertex"] for it in k.items} == kaw, svg.name
        assert {it["vertex"] for it in v.check("maekawa").items} == mae, svg.name
        assert angle_sum_worst(frame) == pytest.approx(v.check("developability").worst,
                                                       abs=1e-12)
    assert checked >= 4     # miura-ori, simpleVertex, squareBase, singlesquaretwist, ...


def test_solved_design_valid_by_both_methods(solved):
    doc = json.loads(solved.read_text())
    frames = frames_of(doc)
    v = check_file(solved)
    assert v.valid, v.summary()
    # isometry: folded form (top) vs crease pattern (file_frames[0]) from the JSON
    top, cp = frames[0], frames[1]
    assert "creasePattern" in cp["frame_classes"]
    P, Q = _coords3(top), _coords3(cp)
    worst = max(abs(math.dist(P[u], P[w]) - math.dist(Q[u], Q[w])) / math.dist(Q[u], Q[w])
                for u, w in top["edges_vertices"])
    assert worst < TOL.isometry_rel
    assert v.check("isometry").worst == pytest.approx(worst, rel=1e-6, abs=1e-15)
    assert angle_sum_worst(top) < TOL.angle_sum
    assert angle_sum_worst(top) == pytest.approx(v.check("developability").worst, abs=1e-12)
    assert fold_sign_failures(top) == set()


def _write(tmp_path, name, doc):
    p = tmp_path / name
    p.write_text(json.dumps(doc))
    return p


def test_broken_files_fail_the_right_check(solved, corpus, tmp_path):
    doc = json.loads(solved.read_text())
    # 1. not isometric: the folded form's vertex 0 moved by 1 %
    bad = json.loads(json.dumps(doc))
    bad["vertices_coords"][0] = [c * 1.01 + 0.5 for c in bad["vertices_coords"][0]]
    v = check_file(_write(tmp_path, "iso.fold", bad))
    assert v.check("isometry").status == "fail"
    assert not v.valid
    # 2. a valley with a negative fold angle in the file
    bad = json.loads(json.dumps(doc))
    e = bad["edges_assignment"].index("V")
    bad["edges_foldAngle"][e] = -abs(bad["edges_foldAngle"][e]) - 1.0
    v = check_file(_write(tmp_path, "mv.fold", bad))
    items = v.check("mv_fold_angles").items
    assert {it["edge"] for it in items if it["from"] == "file"} == \
        fold_sign_failures(frames_of(bad)[0]) == {e}
    # 3. Kawasaki: simpleVertex's centre moved off its flat-foldable position
    cp = tmp_path / "sv.fold"
    with contextlib.redirect_stdout(io.StringIO()):
        assert main(["import", str(corpus / "origamisimulator" / "simpleVertex.svg"),
                     "-o", str(cp), "-q"]) == 0
    d = json.loads(cp.read_text())
    ok_k, _ = kawasaki_failures(d, 1e-6)
    centre = next(v_ for v_ in range(len(d["vertices_coords"]))
                  if v_ not in _boundary_vertices(d["faces_vertices"]))
    d["vertices_coords"][centre][0] += 3.0      # off every symmetry line of the vertex
    d["vertices_coords"][centre][1] += 1.3
    d["edges_foldAngle"] = [180.0 if a == "V" else -180.0 if a == "M" else 0.0
                            for a in d["edges_assignment"]]
    d["frame_classes"] = ["creasePattern"]
    v = check_file(_write(tmp_path, "kaw.fold", d))
    kaw, mae = kawasaki_failures(d, TOL.kawasaki)
    assert ok_k == set() and kaw == {centre}
    assert {it["vertex"] for it in v.check("kawasaki").items} == kaw
    assert v.check("kawasaki").status == "fail"
    # 4. a global intersection: one face pushed through the others (exact test)
    bad = json.loads(json.dumps(doc))
    X = np.array(bad["vertices_coords"], dtype=float)
    f = bad["faces_vertices"][len(bad["faces_vertices"]) // 2]
    mid = X.mean(axis=0)
    for i in f:
        X[i] = mid + 3.0 * (X[i] - mid) - 0.0
    X[f[0]] = X[f[0]] + np.array([0.0, 0.0, 50.0])
    X[f[1]] = X[f[1]] - np.array([0.0, 0.0, 50.0])
    bad["vertices_coords"] = X.tolist()
    v = check_file(_write(tmp_path, "hit.fold", bad))
    assert v.check("intersections").status == "fail"
    # 5. a gap (a crack): the faces on one side of the centre use a copy of it 1e-9 mm away
    d2 = json.loads(cp.read_text())
    V = [list(map(float, p)) for p in d2["vertices_coords"]]
    faces = [list(f) for f in d2["faces_vertices"]]
    V.append([V[centre][0] + 1e-9, V[centre][1]])
    for f in faces[: len(faces) // 2]:
        f[:] = [len(V) - 1 if i == centre else i for i in f]
    crack = {"file_spec": 1.1, "frame_classes": ["creasePattern"], "vertices_coords": V,
             "faces_vertices": faces}
    v = check_file(_write(tmp_path, "gap.fold", crack))
    gaps = v.check("gaps")
    assert gaps.status == "fail" and gaps.items[0]["vertices"] == [centre, len(V) - 1]
    assert gaps.items[0]["distance"] == pytest.approx(1e-9, rel=1e-3)
    # 6. a sliver: a triangle glued on a border edge, its apex 1e-9 mm outside the edge
    d3 = json.loads(cp.read_text())
    V = [list(map(float, p)) + [0.0] for p in d3["vertices_coords"]]
    faces = [list(f) for f in d3["faces_vertices"]]
    sides = {}
    for f in faces:
        for i in range(3):
            sides.setdefault(tuple(sorted((f[i], f[(i + 1) % 3]))), []).append((f, i))
    (f, i), = next(v_ for v_ in sides.values() if len(v_) == 1)
    u, w = f[i], f[(i + 1) % 3]                      # the face runs u -> w on the border
    A, B = np.array(V[u]), np.array(V[w])
    out_normal = np.array([(B - A)[1], -(B - A)[0], 0.0]) / np.linalg.norm(B - A)
    V.append(list(0.5 * (A + B) + 1e-9 * out_normal))
    faces.append([w, u, len(V) - 1])
    sliver = {"file_spec": 1.1, "frame_classes": ["creasePattern"],
              "vertices_coords": [p[:2] for p in V], "faces_vertices": faces}
    v = check_file(_write(tmp_path, "sliver.fold", sliver))
    sl = v.check("slivers")
    assert sl.status == "fail" and [it["face"] for it in sl.items] == [len(faces) - 1]
    # the inradius of a triangle of height h on a base b: 2 * area / perimeter
    base = float(np.linalg.norm(B - A))
    assert sl.items[0]["inradius"] == pytest.approx(base * 1e-9 / (base + 2 * np.hypot(
        base / 2, 1e-9)), rel=1e-3)


def test_cli_check_exit_codes_and_json(solved, tmp_path, capsys):
    out = tmp_path / "c.json"
    assert main(["check", str(solved), "--json", str(out)]) == 0
    report = json.loads(out.read_text())
    assert report["valid"] is True
    assert {c["name"] for c in report["checks"]} == {
        "developability", "isometry", "mv_fold_angles", "kawasaki", "maekawa",
        "intersections", "slivers", "gaps"}
    text = capsys.readouterr().out
    assert "VALID" in text and len(text.splitlines()) <= 24          # one screen
    doc = json.loads(solved.read_text())
    doc["vertices_coords"][0][2] += 5.0
    bad = _write(tmp_path, "bad.fold", doc)
    assert main(["check", str(bad), "-q"]) == 3
    garbage = tmp_path / "g.fold"
    garbage.write_text("{not json")
    assert main(["check", str(garbage)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "g.fold" in err


# ------------------------------------------------- fold signs read from the geometry
def _newell(P, f):
    n = [0.0, 0.0, 0.0]
    for i in range(len(f)):
        a, b = P[f[i]], P[f[(i + 1) % len(f)]]
        n[0] += (a[1] - b[1]) * (a[2] + b[2])
        n[1] += (a[2] - b[2]) * (a[0] + b[0])
        n[2] += (a[0] - b[0]) * (a[1] + b[1])
    r = math.sqrt(sum(x * x for x in n))
    return [x / r for x in n]


def geometric_sign_failures(frame, flip=False):
    """M/V creases of a 3D frame whose dihedral angle, from the raw polygon faces (Newell
    normals, FOLD sign: valley > 0), has the wrong sign; creases at ±180° (either sign)
    are not judged. ``flip``: the faces wound the other way. Vertex pairs."""
    P = _coords3(frame)
    faces = [f[::-1] if flip else f for f in frame["faces_vertices"]]
    side = {}
    for fi, f in enumerate(faces):
        for i in range(len(f)):
            side[(f[i], f[(i + 1) % len(f)])] = fi
    out = set()
    for (u, v), a in zip(frame["edges_vertices"], frame["edges_assignment"]):
        if a not in "MV" or (u, v) not in side or (v, u) not in side:
            continue
        n1, n2 = _newell(P, faces[side[(u, v)]]), _newell(P, faces[side[(v, u)]])
        t = [P[v][k] - P[u][k] for k in range(3)]      # along the edge as face 1 runs it
        c = (n1[1] * n2[2] - n1[2] * n2[1], n1[2] * n2[0] - n1[0] * n2[2],
             n1[0] * n2[1] - n1[1] * n2[0])
        # face 1 runs u -> v; folding face 2 towards face 1's front (valley) turns n2
        # so that (n1 x n2) . t < 0
        rho = math.atan2(-sum(c[k] * t[k] for k in range(3)) / math.dist(P[u], P[v]),
                         sum(n1[k] * n2[k] for k in range(3)))
        if abs(abs(rho) - math.pi) < 1e-9:
            continue
        if (a == "M" and rho > TOL.fold_sign) or (a == "V" and rho < -TOL.fold_sign):
            out.add(frozenset((u, v)))
    return out


def test_geometric_fold_signs_agree_with_second_method_and_name_the_orientation(corpus,
                                                                                tmp_path):
    """The FOLD spec's own box.fold: its M/V are read from inside the box while its faces
    are wound counter-clockwise seen from outside, so as written 19 creases fold against
    their assignment (most of them read beyond 180° in the assignment's range); wound the
    other way every crease agrees. Both methods must find the same creases, and the check
    must say that reversing the orientation would make the file consistent."""
    path = corpus / "fold-spec" / "box.fold"
    doc = json.loads(path.read_text())
    expected = geometric_sign_failures(frames_of(doc)[0])
    assert len(expected) == 19
    assert geometric_sign_failures(frames_of(doc)[0], flip=True) == set()
    v = check_file(path)
    mv = v.check("mv_fold_angles")
    assert mv.status == "fail" and mv.count == len(expected)
    assert {frozenset(it["vertices"]) for it in mv.items
            if it["from"] == "geometry"} <= expected
    assert "wound the other way" in mv.message
    assert any("orientation is reversed" in n for n in v.notes)
    assert "folded past ±180°" in v.check("intersections").message
    doc["faces_vertices"] = [f[::-1] for f in doc["faces_vertices"]]
    flipped = tmp_path / "box-flipped.fold"
    flipped.write_text(json.dumps(doc))
    w = check_file(flipped)
    assert w.valid, w.summary()
    assert not any("orientation" in n for n in w.notes)


def test_crease_read_beyond_180_in_its_range_is_against_its_assignment(tmp_path):
    """A valley whose faces turned the mountain way by 90° is read at +270° in the
    valley's cropped range; that is a crease folded through itself, never a pass."""
    doc = {"file_spec": 1.1, "frame_classes": ["foldedForm"],
           "vertices_coords": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 0, -1]],
           "faces_vertices": [[0, 1, 2], [0, 3, 1]],
           "edges_vertices": [[0, 1], [1, 2], [2, 0], [0, 3], [3, 1]],
           "edges_assignment": ["V", "B", "B", "B", "B"]}
    path = tmp_path / "through.fold"
    path.write_text(json.dumps(doc))
    assert geometric_sign_failures(frames_of(doc)[0]) == {frozenset((0, 1))}
    mv = check_file(path).check("mv_fold_angles")
    assert mv.status == "fail" and mv.count == 1
    assert mv.items[0]["vertices"] in ([0, 1], [1, 0])
    assert mv.items[0]["fold_angle_deg"] == pytest.approx(270.0)
    doc["edges_assignment"][0] = "M"
    path.write_text(json.dumps(doc))
    assert check_file(path).check("mv_fold_angles").status == "pass"


def test_a_flat_folded_form_alone_skips_what_it_cannot_check(corpus):
    """The FOLD spec's diagonal-folded.fold is one flat-folded frame: intersections are
    skipped (it said PASS "no faces cross in 0 frame(s)"), and the note does not claim
    Kawasaki and Maekawa were checked when they were skipped; with a crease pattern
    frame (diagonal-cp.fold) they are checked and the note says so."""
    v = check_file(corpus / "fold-spec" / "diagonal-folded.fold")
    assert v.check("intersections").status == "skip"
    assert v.check("kawasaki").status == "skip"
    assert not any("Kawasaki and Maekawa checked" in n for n in v.notes)
    cp = check_file(corpus / "fold-spec" / "diagonal-cp.fold")
    assert cp.check("kawasaki").status == "pass"
    assert any("Kawasaki and Maekawa checked" in n for n in cp.notes)
