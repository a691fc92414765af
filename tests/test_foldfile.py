"""Tests of rigidfold.foldfile: the FOLD corpus, exact round trips, the fold-angle sign,
frame inheritance, malformed inputs and atomic writes.

Expected values come from the raw JSON (parsed independently with ``json``), from
identities (Euler characteristic, area of a triangulated polygon) or from formulas.
"""

from __future__ import annotations

import io
import json
import math
import os
import stat
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rigidfold.assignment import assigned_fold_angles
from rigidfold import foldfile, geometry
from rigidfold.errors import InputError
from rigidfold.pattern import ROLES, Pattern

from conftest import CORPUS as CORPUS_DIR


CORPUS = sorted((CORPUS_DIR / "fold-spec").glob("*.fold"))


# ---------------------------------------------------------------------------- helpers
def _read_dict(d: dict, **kw) -> foldfile.FoldDocument:
    return foldfile.read_fold(io.StringIO(json.dumps(d)), **kw)


def _square(**extra) -> dict:
    """A unit square as two CCW triangles with all its edges listed (a valid file)."""
    d = {
        "file_spec": 1.2,
        "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]],
        "faces_vertices": [[0, 1, 2], [0, 2, 3]],
        "edges_vertices": [[0, 1], [1, 2], [2, 3], [3, 0], [0, 2]],
        "edges_assignment": ["B", "B", "B", "B", "V"],
        "edges_foldAngle": [0, 0, 0, 0, 90],
    }
    d.update(extra)
    return d


def _raw_sides(faces: list[list[int]]) -> list[tuple[int, int]]:
    return [(f[i], f[(i + 1) % len(f)]) for f in faces for i in range(len(f))]


def _raw_is_oriented_manifold(faces: list[list[int]]) -> bool:
    """Independent check on the raw lists: no repeated corner, every directed side used
    once, every undirected side at most twice, no vertex with two boundary sides leaving
    it (a pinch)."""
    if any(len(set(f)) != len(f) for f in faces):
        return False
    directed = Counter(_raw_sides(faces))
    undirected = Counter(frozenset(s) for s in _raw_sides(faces))
    if max(directed.values()) > 1 or max(undirected.values()) > 2:
        return False
    boundary_out = Counter(u for (u, v) in directed if (v, u) not in directed)
    return max(boundary_out.values(), default=0) <= 1


def _raw_strictly_convex(coords: np.ndarray, faces: list[list[int]]) -> bool:
    """Every polygon turns the same way at every corner (relative to its Newell normal)."""
    for f in faces:
        if len(f) == 3:
            continue
        p = coords[f]
        n = np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
        side = np.roll(p, -1, axis=0) - p
        turns = np.cross(side, np.roll(side, -1, axis=0))
        if not (turns @ n > 0).all():
            return False
    return True


def _coords3(raw: list[list[float]]) -> np.ndarray:
    return np.array([list(c) + [0.0] * (3 - len(c)) for c in raw], dtype=np.float64)


# ---------------------------------------------------------------------------- corpus
def test_corpus_is_vendored_unchanged_with_its_licences():
    """Every file of tests/data/corpus is listed in its SHA256SUMS with the digest of the
    source's file (so the real-file tests below run on the tools' own bytes), and each
    source folder carries its LICENSE."""
    import hashlib

    sums = {}
    for line in (CORPUS_DIR / "SHA256SUMS").read_text().splitlines():
        digest, name = line.split()
        sums[name] = digest
    files = {str(p.relative_to(CORPUS_DIR)) for p in CORPUS_DIR.glob("*/*") if p.is_file()}
    assert files == set(sums)
    for name, digest in sums.items():
        assert hashlib.sha256((CORPUS_DIR / name).read_bytes()).hexdigest() == digest, name
    assert {p.parent.name for p in CORPUS_DIR.glob("*/LICENSE")} == {"fold-spec",
                                                                     "origamisimulator"}
    assert [p.name for p in CORPUS] == ["box.fold", "diagonal-cp.fold", "diagonal-folded.fold",
                                        "simple.fold", "squaretwist.fold"]


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.name)
def test_corpus_reads_with_facts_of_the_raw_json(path: Path):
    raw = json.loads(path.read_text())
    doc = foldfile.read_fold(path)
    assert doc.source == str(path)
    assert doc.n_frames == 1 + len(raw.get("file_frames", []))
    assert dict(doc.metadata) == {k: v for k, v in raw.items()
                                  if k.startswith("file_") and k != "file_frames"}
    top = doc.frames[0]
    assert doc.frame_classes(0) == tuple(raw.get("frame_classes", ()))
    X = top["vertices_coords"]
    assert X.shape[0] == len(raw["vertices_coords"])
    np.testing.assert_array_equal(_coords3(raw["vertices_coords"])[:, :X.shape[1]], X)
    faces = top["faces_vertices"]
    assert faces.shape[0] == len(raw["faces_vertices"])
    deg = (faces >= 0).sum(axis=1)
    assert deg.tolist() == [len(f) for f in raw["faces_vertices"]]
    assert [row[:d].tolist() for row, d in zip(faces, deg)] == raw["faces_vertices"]
    assert (faces[np.arange(faces.shape[1])[None, :] >= deg[:, None]] == -1).all()
    if "edges_vertices" in raw:
        assert top["edges_vertices"].tolist() == raw["edges_vertices"]
    if "edges_assignment" in raw:
        assert top["edges_assignment"].tolist() == [a.upper() for a in raw["edges_assignment"]]
    # the arrays handed out are read-only
    with pytest.raises(ValueError):
        X[0, 0] = 1.0


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.name)
def test_corpus_converts_to_pattern_when_manifold(path: Path):
    raw = json.loads(path.read_text())
    faces = raw["faces_vertices"]
    coords = _coords3(raw["vertices_coords"])
    if not _raw_is_oriented_manifold(faces):
        with pytest.raises(InputError, match="manifold|oriented|repeats a vertex") as exc:
            foldfile.read_pattern(path)
        assert exc.value.source == str(path)
        return
    if not _raw_strictly_convex(coords, faces):
        try:
            foldfile.read_pattern(path)
        except InputError as exc:  # a fan may still work for a non-convex polygon
            assert "not convex and must be triangulated" in str(exc)
        return
    p = foldfile.read_pattern(path)
    n_poly = len(faces)
    extra_diagonals = sum(len(f) - 3 for f in faces)
    raw_edges = {frozenset(s) for s in _raw_sides(faces)}
    used = {v for f in faces for v in f}
    # triangulating adds one edge and one face per diagonal: chi is unchanged
    assert p.euler_characteristic == len(used) - len(raw_edges) + n_poly
    assert p.n_faces == n_poly + extra_diagonals
    assert p.n_edges == len(raw_edges) + extra_diagonals
    np.testing.assert_array_equal(p.vertices_coords, coords)
    # the fans cover each polygon exactly: total area is the polygons' Newell area
    K = max(map(len, faces))
    padded = np.array([f + [-1] * (K - len(f)) for f in faces])
    _, poly_area = geometry.polygon_normals(coords, padded)
    assert math.isclose(p.face_areas.sum(), poly_area.sum(), rel_tol=1e-6)
    # every file edge keeps its letter (boundary edges are B by construction)
    letter = {frozenset(e): a for e, a in zip(p.edges_vertices.tolist(), p.edges_assignment)}
    for (u, v), a in zip(raw.get("edges_vertices", []), raw.get("edges_assignment", [])):
        if a.upper() in "MVB":
            assert letter[frozenset((u, v))] == a.upper()
    file_j = sum(a.upper() == "J" for a in raw.get("edges_assignment", []))
    assert (p.edges_assignment == "J").sum() == extra_diagonals + file_j
    assert p.meta["unit"] == raw.get("frame_unit", "unit")
    assert p.meta["source"] == str(path)
    angles = foldfile.frame_fold_angles_deg(foldfile.read_fold(path).frames[0], p)
    if "edges_foldAngle" in raw:
        idx = [p.edges_vertices.tolist().index(e) if e in p.edges_vertices.tolist()
               else p.edges_vertices.tolist().index(e[::-1]) for e in raw["edges_vertices"]]
        np.testing.assert_array_equal(angles[idx], np.array(raw["edges_foldAngle"], float))
    else:
        assert angles is None


# ---------------------------------------------------------------------------- round trip
def _grid(rng: np.random.Generator, m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(m x n) grid of vertices with random z, each cell split by a random diagonal,
    triangles CCW seen from +z."""
    i, j = np.meshgrid(np.arange(m), np.arange(n), indexing="ij")
    scale = 10.0 ** rng.uniform(-3, 3)
    X = np.column_stack([i.ravel(), j.ravel(), rng.normal(size=m * n)]) * scale
    X[:, :2] += rng.normal(scale=0.1 * scale, size=(m * n, 2))
    ci, cj = np.meshgrid(np.arange(m - 1), np.arange(n - 1), indexing="ij")
    v00 = (ci * n + cj).ravel()
    v10, v01, v11 = v00 + n, v00 + 1, v00 + n + 1
    flip = rng.random(v00.size) < 0.5
    a = np.where(flip[:, None], np.column_stack([v00, v10, v01]), np.column_stack([v00, v10, v11]))
    b = np.where(flip[:, None], np.column_stack([v10, v11, v01]), np.column_stack([v00, v11, v01]))
    return X, np.vstack([a, b])


json_scalars = (st.none() | st.booleans() | st.integers(-(2 ** 60), 2 ** 60)
                | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8))
json_values = st.recursive(json_scalars, lambda c: st.lists(c, max_size=3)
                           | st.dictionaries(st.text(max_size=5), c, max_size=3), max_leaves=8)


def _random_pattern(seed: int, m: int, n: int, unit: str, meta: dict) -> Pattern:
    rng = np.random.default_rng(seed)
    X, F = _grid(rng, m, n)
    base = Pattern.from_faces(X, F)
    inner = base.edges_faces[:, 1] >= 0
    letters = np.where(inner, rng.choice(list("MVJFUC"), base.n_edges),
                       rng.choice(list("BBBC"), base.n_edges))
    target = np.where(rng.random((base.n_vertices, 1)) < 0.5, np.nan,
                      rng.normal(size=(base.n_vertices, 3)))
    return Pattern.from_faces(X, F, assignment=(base.edges_vertices, letters),
                              faces_role=rng.choice(ROLES, base.n_faces),
                              vertices_target=target, meta={**meta, "unit": unit})


def _assert_same_pattern(q: Pattern, p: Pattern) -> None:
    for name in ("vertices_coords", "faces_vertices", "edges_vertices", "edges_faces",
                 "edges_assignment", "faces_role"):
        a, b = getattr(q, name), getattr(p, name)
        assert a.shape == b.shape and a.dtype.kind == b.dtype.kind, name
        assert np.array_equal(a, b), name
    assert np.array_equal(q.vertices_target, p.vertices_target, equal_nan=True)
    assert dict(q.meta) == dict(p.meta)


@settings(deadline=None, max_examples=25)
@given(seed=st.integers(0, 2 ** 32 - 1), m=st.integers(2, 5), n=st.integers(2, 5),
       n_frames=st.integers(0, 3), unit=st.sampled_from(foldfile.FOLD_UNITS),
       meta=st.dictionaries(st.text(max_size=6).filter(lambda k: k not in ("unit", "source")),
                            json_values, max_size=4),
       title=st.none() | st.text(max_size=12))
def test_round_trip_is_exact_with_frames(seed, m, n, n_frames, unit, meta, title):
    p = _random_pattern(seed, m, n, unit, meta)
    rng = np.random.default_rng(seed + 1)
    states = []
    for k in range(n_frames):
        Y = p.vertices_coords + rng.normal(size=p.vertices_coords.shape)
        if k == 0:  # a flat crease pattern
            Y[:, 2] = 0.0
            states.append((Y, ["creasePattern"], f"cp {k}"))
        elif k == 1:
            states.append((p.with_coords(Y), ("foldedForm", "rigidfold:keyframe"), None))
        else:
            states.append((Y, "foldedForm", f"keyframe {k}"))
    buf = io.StringIO()
    foldfile.write_fold(buf, p, frames=states, title=title)
    text = buf.getvalue()
    raw = json.loads(text)
    doc = foldfile.read_fold(io.StringIO(text))
    assert doc.n_frames == 1 + n_frames
    assert doc.metadata.get("file_title") == title
    _assert_same_pattern(foldfile.frame_to_pattern(doc.frames[0]), p)
    # edges_foldAngle is the pattern's fold angle in degrees, valley positive, read in
    # the range of its assignment (a mountain measured at +180° is written −180°)
    assert raw["edges_foldAngle"] == np.degrees(
        assigned_fold_angles(p.fold_angles, p.edges_assignment)).tolist()
    for k, (state, classes, ftitle) in enumerate(states, start=1):
        Y = state.vertices_coords if isinstance(state, Pattern) else state
        q = foldfile.frame_to_pattern(doc.frames[k])
        _assert_same_pattern(q, p.with_coords(Y))
        assert np.array_equal(foldfile.frame_fold_angles_deg(doc.frames[k], q),
                              np.degrees(assigned_fold_angles(q.fold_angles,
                                                              q.edges_assignment)))
        entry = raw["file_frames"][k - 1]
        per_state = {"frame_parent", "frame_inherit", "frame_classes", "frame_attributes",
                     "vertices_coords", "edges_foldAngle"} | ({"frame_title"} if ftitle else set())
        assert set(entry) == per_state
        assert entry["frame_parent"] == 0 and entry["frame_inherit"] is True
        assert doc.frame_classes(k) == ((classes,) if isinstance(classes, str) else tuple(classes))
        flat_cp = "creasePattern" in doc.frame_classes(k) and not np.any(Y[:, 2])
        assert {len(c) for c in entry["vertices_coords"]} == {2 if flat_cp else 3}
        assert entry["frame_attributes"][0] == ("2D" if not np.any(Y[:, 2]) else "3D")


def test_round_trip_through_a_path_sets_source_and_keeps_arrays(tmp_path: Path):
    p = _random_pattern(7, 4, 3, "mm", {"tuck": "star", "scale": 0.8})
    path = tmp_path / "pattern.fold"
    foldfile.write_fold(path, p, frames=[(p.vertices_coords * [1, 1, 0], ["creasePattern"], "cp")])
    q = foldfile.read_pattern(path)
    assert q.meta["source"] == str(path)
    _assert_same_pattern(q, p.with_coords(p.vertices_coords, source=str(path)))
    cp = foldfile.read_pattern(path, frame="creasePattern")
    assert np.array_equal(cp.vertices_coords, p.vertices_coords * [1, 1, 0])
    assert foldfile.read_fold(path).frame_index("foldedForm") == 0
    # a source already in meta (the surface it came from) is kept
    foldfile.write_fold(path, p.with_coords(p.vertices_coords, source="dome.obj"))
    assert foldfile.read_pattern(path).meta["source"] == "dome.obj"


def test_written_file_uses_only_standard_or_namespaced_keys():
    p = _random_pattern(3, 3, 3, "mm", {})
    buf = io.StringIO()
    foldfile.write_fold(buf, p, frames=[(p.vertices_coords, ["foldedForm"], "again")])
    raw = json.loads(buf.getvalue())
    standard = {"file_spec", "file_creator", "file_classes", "file_title", "file_frames",
                "frame_classes", "frame_attributes", "frame_unit", "frame_title",
                "frame_parent", "frame_inherit", "vertices_coords", "faces_vertices",
                "edges_vertices", "edges_faces", "edges_assignment", "edges_foldAngle"}
    for d in [raw] + raw["file_frames"]:
        assert all(k in standard or ":" in k for k in d)
    assert raw["file_spec"] == foldfile.FILE_SPEC and raw["file_classes"] == ["singleModel"]
    assert raw["frame_unit"] == "mm" and raw["frame_classes"] == ["foldedForm"]
    # edges_faces: [left, right] inside, [left] on the boundary, never null or -1
    for faces, (l, r) in zip(raw["edges_faces"], p.edges_faces.tolist()):
        assert faces == ([l, r] if r >= 0 else [l])
    # NaN targets are null
    nan_rows = np.isnan(p.vertices_target).all(axis=1)
    assert all((row == [None] * 3) == bool(isnan)
               for row, isnan in zip(raw["rigidfold:vertices_target"], nan_rows))


def test_binary_and_text_streams_write_the_same_bytes():
    p = _random_pattern(5, 2, 3, "cm", {"a": [1, 2.5]})
    t, b = io.StringIO(), io.BytesIO()
    foldfile.write_fold(t, p)
    foldfile.write_fold(b, p)
    assert b.getvalue() == t.getvalue().encode("utf-8")
    _assert_same_pattern(foldfile.read_pattern(io.BytesIO(b.getvalue())), p)


# ---------------------------------------------------------------------------- fold angles
def test_valley_is_written_positive_and_equals_the_dihedral_formula():
    # square 0-1-2-3 CCW from +z (the front), crease 1-3; lifting corners 0 and 2 by h
    # turns both fronts towards each other: a valley. Each half tilts by atan(h / d), d
    # the distance of a corner from the crease, so the fold angle is 2 atan(h / d).
    h = 0.3
    X = np.array([[0, 0, h], [1, 0, 0], [1, 1, h], [0, 1, 0]], dtype=float)
    p = Pattern.from_faces(X, [[0, 1, 3], [1, 2, 3]], assignment={(1, 3): "V"})
    buf = io.StringIO()
    foldfile.write_fold(buf, p)
    raw = json.loads(buf.getvalue())
    crease = [k for k, a in enumerate(raw["edges_assignment"]) if a == "V"]
    assert len(crease) == 1
    angle_deg = raw["edges_foldAngle"][crease[0]]
    assert angle_deg > 0
    assert math.isclose(angle_deg, math.degrees(2 * math.atan2(h, math.sqrt(0.5))),
                        rel_tol=1e-12)
    assert raw["edges_foldAngle"] == np.degrees(p.fold_angles).tolist()
    assert all(raw["edges_foldAngle"][k] == 0 for k, a in enumerate(raw["edges_assignment"])
               if a == "B")


# ---------------------------------------------------------------------------- frames
def _framed() -> dict:
    d = _square(frame_classes=["foldedForm"], frame_unit="cm", **{"x:note": "kept"})
    d["vertices_coords"] = [[0, 0, 0.5], [1, 0, 0], [1, 1, 0.5], [0, 1, 0]]
    d["file_frames"] = [
        {"frame_parent": 0, "frame_inherit": True, "frame_classes": ["creasePattern"],
         "vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1]]},
        {"frame_parent": 1, "frame_inherit": True, "frame_title": "grandchild"},
        {"frame_parent": 0, "frame_inherit": False, "frame_title": "alone"},
    ]
    return d


def test_frame_inherit_resolves_chains():
    d = _framed()
    doc = _read_dict(d)
    top, cp, grand, alone = doc.frames
    # the child takes the parent's faces and edges and overrides coordinates and classes
    assert np.array_equal(cp["faces_vertices"], top["faces_vertices"])
    assert cp["edges_assignment"].tolist() == d["edges_assignment"]
    assert cp["vertices_coords"].tolist() == d["file_frames"][0]["vertices_coords"]
    assert cp["frame_unit"] == "cm" and cp["x:note"] == "kept"
    assert doc.frame_classes(1) == ("creasePattern",)
    # the grandchild inherits through its parent (coordinates of frame 1, faces of 0)
    assert grand["vertices_coords"].tolist() == d["file_frames"][0]["vertices_coords"]
    assert np.array_equal(grand["faces_vertices"], top["faces_vertices"])
    assert grand["frame_title"] == "grandchild" and grand["frame_parent"] == 1
    # without frame_inherit nothing is inherited
    assert set(alone) == {"frame_parent", "frame_inherit", "frame_title"}
    assert doc.frame_index("creasePattern") == 1 and doc.frame_index(None) == 0
    cpp = foldfile.frame_to_pattern(doc.frame("creasePattern"))
    assert np.array_equal(cpp.vertices_coords[:, 2], np.zeros(4)) and cpp.meta["unit"] == "cm"
    with pytest.raises(InputError, match="no frame has class 'graph'"):
        doc.frame_index("graph")
    with pytest.raises(InputError, match="frame 4 does not exist"):
        doc.frame_index(4)


@pytest.mark.parametrize("parents, match", [
    ([2, 1], r"cycle: frames (1 -> 2 -> 1|2 -> 1 -> 2)"),
    ([1, 0], r"file_frames\[0\]\.frame_parent forms a cycle: frames 1 -> 1"),
    ([0, 7], r"file_frames\[1\]\.frame_parent is 7 but there are 3 frames"),
    ([0, -1], r"file_frames\[1\]\.frame_parent is -1 but there are 3 frames"),
    ([0, "0"], r"file_frames\[1\]\.frame_parent is '0', expected a frame index"),
])
def test_bad_frame_parents_raise(parents, match):
    d = _square()
    d["file_frames"] = [{"frame_parent": p, "frame_inherit": True} for p in parents]
    with pytest.raises(InputError, match=match):
        _read_dict(d)


def test_inherited_faces_are_checked_against_the_child_vertices():
    d = _square()
    d["file_frames"] = [{"frame_parent": 0, "frame_inherit": True,
                         "vertices_coords": [[0, 0], [1, 0], [1, 1]]}]
    with pytest.raises(InputError, match=r"file_frames\[0\]\.(edges|faces)_vertices\[\d\] "
                                         r"refers to vertex 3 but there are 3 vertices"):
        _read_dict(d)
    d["file_frames"][0]["rigidfold:vertices_target"] = [[0, 0, 0]] * 4
    with pytest.raises(InputError, match=r"file_frames\[0\]\.rigidfold:vertices_target has 4 "
                                         r"entries but file_frames\[0\]\.vertices_coords has 3"):
        _read_dict(d)


# ---------------------------------------------------------------------------- malformed
def _set(**kv):
    return lambda d: d.update(kv)


MALFORMED = [
    (_set(faces_vertices=[[0, 1, 2], [0, 2, 9]]),
     r"faces_vertices\[1\] refers to vertex 9 but there are 4 vertices"),
    (_set(edges_assignment=["B", "B", "X", "B", "V"]),
     r"edges_assignment\[2\] is 'X', expected one of B M V F U C J"),
    (_set(edges_assignment=["B", "B", "B", "V"]),
     r"edges_assignment has 4 entries but edges_vertices has 5"),
    (_set(edges_foldAngle=[0, 0, 0, 0, 0, 0]),
     r"edges_foldAngle has 6 entries but edges_vertices has 5"),
    (_set(edges_foldAngle=[0, 0, 0, 0, 270]),
     r"edges_foldAngle\[4\] is 270, expected a number of degrees in \[-180, 180\]"),
    (_set(vertices_coords=[[0, 0], [1, 0], [1, 1, 0, 1], [0, 1]]),
     r"vertices_coords\[2\] has 4 coordinates"),
    (_set(vertices_coords=[[0, 0], ["a", 0], [1, 1], [0, 1]]),
     r"vertices_coords\[1\]\[0\] is 'a', expected a number"),
    (_set(vertices_coords=[[0, 0], [1, 0], [float("nan"), 1], [0, 1]]),
     r"vertices_coords\[2\] is not finite"),
    (_set(vertices_coords=[[0, 0], [1, 0], [1, float("inf")], [0, 1]]),
     r"vertices_coords\[2\] is not finite"),
    (_set(vertices_coords=[[0, 0], [1, 0], [1, 1], 7]),
     r"vertices_coords\[3\] must be an array, got a number"),
    (_set(vertices_coords={"0": [0, 0]}), r"vertices_coords must be an array, got an object"),
    (_set(faces_vertices=[[0, 1, 2], [0, 2]]),
     r"faces_vertices\[1\] has 2 vertices, expected at least 3"),
    (_set(faces_vertices=[[0, 1, 2], [0, -2, 3]]),
     r"faces_vertices\[1\]\[1\] is -2, expected a non-negative integer"),
    (_set(faces_vertices=[[0, 1, 2], [0, True, 3]]),
     r"faces_vertices\[1\]\[1\] is True, expected a number"),
    (_set(faces_vertices=[[0, 1, 2], [0, 2.5, 3]]),
     r"faces_vertices\[1\]\[1\] is 2.5, expected a non-negative integer"),
    (_set(edges_vertices=[[0, 1], [1, 2], [2, 3], [3, 3], [0, 2]]),
     r"edges_vertices\[3\] joins vertex 3 to itself"),
    (_set(edges_vertices=[[0, 1], [1, 2], [2, 3], [3, 0], [0, 2, 1]]),
     r"edges_vertices\[4\] has 3 vertices, expected 2"),
    (_set(edges_faces=[[0], [0], [1], [1], [0, 5]]),
     r"edges_faces\[4\] refers to face 5 but there are 2 faces"),
    (_set(faceOrders=[[0, 1, 2]]), r"faceOrders\[0\]\[2\] is 2, expected -1, 0 or 1"),
    (_set(faceOrders=[[0, 3, 1]]), r"faceOrders\[0\] refers to face 3 but there are 2 faces"),
    (_set(**{"rigidfold:faces_role": ["surface", "wing"]}),
     r"rigidfold:faces_role\[1\] is 'wing', expected one of surface, tuck"),
    (_set(**{"rigidfold:vertices_target": [[0, 0, 0], [1, 0], [None] * 3, [0, 1, 0]]}),
     r"rigidfold:vertices_target\[1\] has 2 coordinates, expected 3"),
    (_set(**{"rigidfold:meta": [1]}), r"rigidfold:meta is an array, expected an object"),
    (_set(frame_classes="foldedForm"), r"frame_classes must be an array, got a string"),
    (_set(frame_unit=3), r"frame_unit is a number, expected a string"),
    (_set(file_spec=2), r"file_spec is 2; this reader understands FOLD 1.0 to 1.2"),
    (_set(file_spec="one"), r"file_spec is 'one', expected a version number"),
    (_set(file_frames={}), r"file_frames is an object, expected an array of objects"),
    (_set(file_frames=[[]]), r"file_frames\[0\] is an array, expected an object"),
    (_set(file_frames=[{"frame_parent": 0, "frame_inherit": "yes"}]),
     r"file_frames\[0\]\.frame_inherit is 'yes', expected true or false"),
    (_set(file_frames=[{"faces_vertices": [[0, 1, 5]], "vertices_coords": [[0, 0]] * 3}]),
     r"file_frames\[0\]\.faces_vertices\[0\] refers to vertex 5 but there are 3 vertices"),
]


@pytest.mark.parametrize("mutate, match", MALFORMED, ids=[m for _, m in MALFORMED])
def test_malformed_fields_raise_naming_field_and_index(mutate, match):
    d = _square()
    mutate(d)
    with pytest.raises(InputError, match=match):
        _read_dict(d)


@pytest.mark.parametrize("text, match", [
    ("", r"empty file"),
    ("  \n\t", r"empty file"),
    ('{"vertices_coords": [[0, 0],', r"not JSON: .* line 1 column \d+"),
    ("{\n  'a': 1}", r"not JSON: .* line 2 column 3"),
    ("[1, 2]", r"the top level is an array, expected a JSON object"),
    ('"fold"', r"the top level is a string, expected a JSON object"),
    ('{"vertices_coords": [[0, NaN]]}', r"vertices_coords\[0\] is not finite"),
    ('{"vertices_coords": [[0, -Infinity]]}', r"vertices_coords\[0\] is not finite"),
])
def test_unparseable_text_raises(text, match):
    with pytest.raises(InputError, match=match):
        foldfile.read_fold(io.StringIO(text))


def test_errors_from_a_path_are_attributed_to_the_file(tmp_path: Path):
    path = tmp_path / "bad.fold"
    path.write_text("[]")
    with pytest.raises(InputError) as exc:
        foldfile.read_fold(path)
    assert exc.value.source == str(path) and str(exc.value).startswith(f"{path}: ")
    path.write_bytes(b"\xff\xfe{")
    with pytest.raises(InputError, match="not UTF-8"):
        foldfile.read_fold(path)
    with pytest.raises(InputError, match="cannot read the file") as exc:
        foldfile.read_fold(tmp_path / "missing.fold")
    assert exc.value.source == str(tmp_path / "missing.fold")


def test_lower_case_letters_and_legacy_names_are_accepted():
    d = _square(file_spec=1)
    d["edges_assignment"] = ["b", "b", "b", "b", "m"]
    d["edges_foldAngles"] = d.pop("edges_foldAngle")
    doc = _read_dict(d)
    assert doc.frames[0]["edges_assignment"].tolist() == list("BBBBM")
    assert doc.frames[0]["edges_foldAngle"].tolist() == [0, 0, 0, 0, 90]
    p = foldfile.frame_to_pattern(doc.frames[0])
    assert p.counts()["edges_assignment"] == {"B": 4, "M": 1}


def test_a_raw_frame_dict_is_checked_by_frame_to_pattern():
    p = foldfile.frame_to_pattern(_square())
    assert p.n_faces == 2 and p.meta["unit"] == "unit"
    with pytest.raises(InputError, match=r"faces_vertices\[1\] refers to vertex 9"):
        foldfile.frame_to_pattern(_square(faces_vertices=[[0, 1, 2], [0, 2, 9]]))


QUAD = {"vertices_coords": [[0, 0], [2, 0], [2, 2], [0, 2]], "faces_vertices": [[0, 1, 2, 3]]}


@pytest.mark.parametrize("d, match", [
    # a dart whose reflex corner (vertex 2) neighbours the fan's first vertex (1): the
    # diagonal 1-3 runs outside (a fan from vertex 0 would have worked: see below)
    ({**QUAD, "vertices_coords": [[0, 0], [2, 0], [0.5, 0.5], [0, 2]],
      "faces_vertices": [[1, 2, 3, 0]]},
     r"faces_vertices\[0\]: face 0 is not convex and must be triangulated"),
    ({**QUAD, "vertices_coords": [[0, 0], [1, 0], [2, 0], [3, 0]]},
     r"faces_vertices\[0\]: face 0 has no area"),
    ({**QUAD, "edges_vertices": [[0, 1], [0, 2]], "edges_assignment": ["B", "M"]},
     r"edges_vertices\[1\] = \[0, 2\] is not a side of any face"),
    ({**QUAD, "edges_vertices": [[0, 1], [1, 0]], "edges_assignment": ["B", "B"]},
     r"edges_vertices\[1\] = \[1, 0\] repeats edges_vertices\[0\]"),
    ({**QUAD, "edges_assignment": ["B", "B", "B", "B"]},
     r"edges_assignment is given without edges_vertices"),
    ({**_square(), "edges_assignment": ["B", "B", "B", "B", "B"]},
     r"edges_assignment\[4\] is 'B' but edge \[0, 2\] has faces on both sides"),
    ({"vertices_coords": [[0, 0], [1, 0], [0, 1], [1, 1], [-1, 1]],
      "faces_vertices": [[0, 1, 2], [1, 3, 2], [2, 4, 1]]}, r"not manifold"),
    ({"vertices_coords": [[0, 0], [1, 0], [0, 1], [1, 1]],
      "faces_vertices": [[0, 1, 2], [1, 2, 3]]}, r"not consistently oriented"),
    ({"vertices_coords": [[0, 0], [1, 0], [0, 1]]}, r"the frame has no faces_vertices"),
    ({"vertices_coords": [[0, 0], [1, 0], [0, 1]], "faces_vertices": []},
     r"faces_vertices is empty"),
    ({"vertices_coords": [[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]],
      "faces_vertices": [[0, 1, 2, 3], [0, 2, 4]]},
     r"faces_vertices\[0\]: the fan diagonal \[0, 2\] of face 0 is already an edge"),
])
def test_frames_that_are_no_pattern_raise(d, match, tmp_path: Path):
    path = tmp_path / "frame.fold"
    path.write_text(json.dumps(d))
    doc = foldfile.read_fold(path)  # valid FOLD
    with pytest.raises(InputError, match=match) as exc:
        foldfile.read_pattern(path)
    assert exc.value.source == str(path)
    with pytest.raises(InputError, match=match):
        foldfile.frame_to_pattern(doc.frames[0])


def test_a_non_convex_polygon_whose_fan_is_valid_is_accepted():
    d = {**QUAD, "vertices_coords": [[0, 0], [2, 0], [0.5, 0.5], [0, 2]]}
    p = foldfile.frame_to_pattern(d)
    # the fan from vertex 0 covers the dart exactly: area 2 * (1/2 * 2 * 0.5)
    assert math.isclose(p.face_areas.sum(), 1.0, rel_tol=1e-12)
    assert (p.face_normals[:, 2] > 0).all()


def test_quads_are_fanned_with_join_diagonals_and_inherit_roles():
    d = {"vertices_coords": [[0, 0], [1, 0], [2, 0], [2, 1], [1, 1], [0, 1]],
         "faces_vertices": [[0, 1, 4, 5], [1, 2, 3, 4]],
         "edges_vertices": [[1, 4]], "edges_assignment": ["V"],
         "rigidfold:faces_role": ["surface", "tuck"]}
    p = foldfile.frame_to_pattern(d)
    assert p.faces_role.tolist() == ["surface", "surface", "tuck", "tuck"]
    letter = {frozenset(e): a for e, a in zip(p.edges_vertices.tolist(), p.edges_assignment)}
    assert letter[frozenset((0, 4))] == "J" and letter[frozenset((1, 3))] == "J"
    assert letter[frozenset((1, 4))] == "V"
    assert (p.face_normals[:, 2] > 0).all()


# ---------------------------------------------------------------------------- writing
class _Opaque:
    pass


def _dir_listing(path: Path) -> set[str]:
    return {q.name for q in path.iterdir()}


@pytest.mark.parametrize("existing", [False, True])
def test_unserialisable_meta_leaves_no_file(tmp_path: Path, existing: bool):
    p = _random_pattern(1, 3, 3, "mm", {})
    path = tmp_path / "out.fold"
    if existing:
        path.write_text("old")
    for bad in ({"obj": _Opaque()}, {"x": float("nan")}):
        with pytest.raises(InputError, match="pattern.meta cannot be written as JSON"):
            foldfile.write_fold(path, p.with_coords(p.vertices_coords, **bad))
    assert _dir_listing(tmp_path) == ({"out.fold"} if existing else set())
    if existing:
        assert path.read_text() == "old"


@pytest.mark.parametrize("step", ["fsync", "replace"])
def test_failure_while_writing_leaves_old_file_and_no_temp(tmp_path: Path, monkeypatch, step):
    p = _random_pattern(2, 3, 3, "mm", {})
    path = tmp_path / "out.fold"
    path.write_text("old")

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(os, step, boom)
    with pytest.raises(OSError, match="disk full"):
        foldfile.write_fold(path, p)
    monkeypatch.undo()
    assert _dir_listing(tmp_path) == {"out.fold"}
    assert path.read_text() == "old"


def test_atomic_write_replaces_and_uses_ordinary_permissions(tmp_path: Path):
    p = _random_pattern(4, 3, 2, "mm", {})
    path = tmp_path / "out.fold"
    foldfile.write_fold(path, p)
    assert _dir_listing(tmp_path) == {"out.fold"}
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask
    foldfile.write_fold(str(path), p.with_coords(p.vertices_coords * 2))
    assert _dir_listing(tmp_path) == {"out.fold"}
    assert np.array_equal(foldfile.read_pattern(path).vertices_coords, p.vertices_coords * 2)


def test_write_rejects_bad_states():
    p = _random_pattern(6, 3, 3, "mm", {})
    other = _random_pattern(6, 3, 4, "mm", {})
    buf = io.StringIO()
    with pytest.raises(InputError, match=r"frames\[0\] is a pattern with other faces"):
        foldfile.write_fold(buf, p, frames=[(other, ["foldedForm"], None)])
    with pytest.raises(InputError, match=r"frames\[0\] has coordinates of shape \(2, 3\)"):
        foldfile.write_fold(buf, p, frames=[(np.zeros((2, 3)), ["foldedForm"], None)])
    with pytest.raises(InputError, match=r"frames\[0\] must be \(coords or Pattern"):
        foldfile.write_fold(buf, p, frames=[p.vertices_coords])
    Y = p.vertices_coords.copy()
    Y[4, 1] = np.nan
    with pytest.raises(InputError, match=r"frames\[0\]\.vertices_coords\[4\] is not finite"):
        foldfile.write_fold(buf, p, frames=[(Y, ["foldedForm"], None)])
    with pytest.raises(InputError, match=r"^vertices_coords\[4\] is not finite"):
        foldfile.write_fold(buf, p.with_coords(Y))
    assert buf.getvalue() == ""
