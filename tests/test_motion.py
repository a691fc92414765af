"""rigidfold.motion on patterns with known structure (issue 11): the branch out of the
flat state, ``to`` as progress along the motion, Miura crease patterns from FOLD with
quad faces and ±180° targets folded by the command line."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest

from rigidfold import motion
from rigidfold.cli import main
from rigidfold.pattern import Pattern

from test_kinematics import degree4_vertex, miura

PI = math.pi


def _ring_edges(p: Pattern, n: int) -> list[int]:
    """Edges 0-k, k = 1..n, of a single-vertex pattern, in CCW order."""
    ev = p.edges_vertices
    return [int(np.flatnonzero(((ev[:, 0] == 0) & (ev[:, 1] == k)) |
                               ((ev[:, 0] == k) & (ev[:, 1] == 0)))[0]) for k in range(1, n + 1)]


def _signs(p: Pattern) -> np.ndarray:
    a = p.edges_assignment
    return np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))


# ============================================================================ branches
def test_degree4_flat_foldable_vertex_has_two_modes_and_the_assignment_picks_one():
    """Sectors 70°, 50°, 110°, 130° (Kawasaki). Of the 8 assignments with Maekawa's
    |M - V| = 2, exactly 4 fold rigidly: two modes and their mirror images (which crease
    of an opposite pair is the lone one). The branch found keeps every sign, and in each
    mode the known structure holds: one opposite pair folds equally with the same sign,
    the other equally with opposite signs, and tan(rho_b/2) / tan(rho_a/2) is constant
    along the motion."""
    folded = {}
    for letters in itertools.product("MV", repeat=4):
        asg = "".join(letters)
        if abs(asg.count("M") - asg.count("V")) != 2:
            continue
        p = degree4_vertex(math.radians(70), math.radians(50), asg)
        path = motion.fold_path(p, to=0.5, start="flat")
        e = _ring_edges(p, 4)
        if path.status is motion.FoldStatus.BLOCKED:
            assert path.fraction[-1] == 0.0 and "no branch out of the flat state" in \
                path.message and "vertices [0]" in path.message
            continue
        assert path.status is motion.FoldStatus.REACHED, (asg, path.message)
        r = path.fold_angles[:, e]
        assert np.all(_signs(p)[e] * r >= 0.0), asg          # every sign kept
        last = r[-1]
        same = [k for k in (0, 1) if abs(last[k] - last[k + 2]) < 1e-9]
        opposite = [k for k in (0, 1) if abs(last[k] + last[k + 2]) < 1e-9]
        assert len(same) == 1 and len(opposite) == 1, (asg, np.degrees(last))
        ratio = np.tan(r[1:, 1] / 2) / np.tan(r[1:, 0] / 2)
        assert np.ptp(ratio) < 1e-8 * np.abs(ratio).max()
        folded[asg] = same[0]
    assert len(folded) == 4
    assert sorted(set(folded.values())) == [0, 1]            # both modes appear


def _waterbomb6(letters: str) -> Pattern:
    """A degree-6 waterbomb vertex: creases at 0°, 45°, 135°, 180°, 225°, 315°."""
    t = np.radians([0, 45, 135, 180, 225, 315])
    r = np.array([1.0, 1.2, 1.1, 0.9, 1.3, 1.05])
    xy = np.vstack([[0, 0], r[:, None] * np.c_[np.cos(t), np.sin(t)]])
    faces = [[0, k + 1, (k + 1) % 6 + 1] for k in range(6)]
    return Pattern.from_faces(xy, faces, assignment={(0, k + 1): a
                                                     for k, a in enumerate(letters)})


@pytest.mark.parametrize("letters", ["VMMVMM", "MVVMVV"])
def test_degree6_waterbomb_vertex_folds_symmetrically_with_dof_3(letters):
    """The waterbomb vertex (two valleys on a line, four mountain diagonals, or its
    mirror): 6 - 3 = 3 degrees of freedom at a folded state; the branch found out of
    flat keeps every sign and, the target being symmetric, is the symmetric one: both
    line creases equal, all four diagonals equal."""
    p = _waterbomb6(letters)
    path = motion.fold_path(p, to=0.5, start="flat")
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert path.dof is not None and path.dof.dof == 3
    e = _ring_edges(p, 6)
    r = path.fold_angles[-1][e]
    assert np.all(_signs(p)[e] * path.fold_angles[:, e] >= 0.0)
    # symmetric to the path's accuracy (inexact least-norm steps, 1e-7 relative, over
    # some 20 steps drift it by ~1e-4 rad; a wrong branch differs by tenths)
    assert abs(r[0] - r[3]) < 1e-3
    assert np.ptp(r[[1, 2, 4, 5]]) < 1e-3
    assert path.max_isometry_error <= 1e-9


def test_degree6_vertex_without_a_branch_says_which_vertex_forbids_it():
    p = _waterbomb6("VVVVVV")
    path = motion.fold_path(p, to=0.5, start="flat")
    assert path.status is motion.FoldStatus.BLOCKED and path.fraction[-1] == 0.0
    assert "no branch out of the flat state keeps every crease's assigned sign" in \
        path.message
    # what was tried, and where
    assert "the target drive" in path.message and "vertices [0]" in path.message


def test_miura_with_only_simple_folds_allowed_folds_its_straight_lines():
    """A 4 × 4 Miura whose zigzag creases are assigned F (flat) and whose straight lines
    carry one sign each: the only motion keeping that assignment is a simple fold of
    each straight line, so dof = number of straight lines (3) and the zigzags stay at 0."""
    p = miura(4, 4)
    a = np.array(p.edges_assignment)
    ev, X = p.edges_vertices, p.vertices_coords
    mv = np.isin(a, ["M", "V"])
    straight = mv & np.isclose(X[ev[:, 0], 1], X[ev[:, 1], 1])
    row = np.round(X[ev[:, 0], 1]).astype(int)
    a[straight] = np.where(row[straight] % 2 == 0, "V", "M")
    a[mv & ~straight] = "F"
    q = p.replace(edges_assignment=a)
    lines = np.unique(row[straight]).size
    path = motion.fold_path(q, to=0.5, start="flat")
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert path.dof is not None and path.dof.dof == lines == 3
    assert np.all(path.fold_angles[:, mv & ~straight] == 0.0)
    # each straight line folds as one hinge: its segments share one angle
    last = path.fold_angles[-1]
    for y in np.unique(row[straight]):
        seg = last[straight & (row == y)]
        assert np.ptp(seg) < 1e-9 and abs(seg[0]) > 0.1


# ============================================================================ --to
def test_to_unfolds_a_folded_form_along_the_motion_until_the_fraction():
    p = degree4_vertex(math.radians(70), math.radians(50))
    up = motion.fold_path(p, to=0.8, start="flat")
    top = up.frame(up.n_keyframes - 1)
    down = motion.fold_path(top, to=0.3)
    assert down.status is motion.FoldStatus.REACHED, down.message
    full = np.where(top.edges_faces[:, 1] >= 0, top.fold_angles, 0.0)
    got = 1 - np.linalg.norm(down.fold_angles[-1] - full) / np.linalg.norm(full)
    assert got == pytest.approx(0.3, abs=1e-6)
    assert np.all(np.diff(down.fold_fraction) <= 1e-12)     # unfolding: monotone down


# ============================================================================ Miura FOLD
def miura_fold_document(m: int, n: int, gamma_deg: float, a: float = 10.0,
                        b: float = 10.0) -> dict:
    """An m × n Miura-ori crease pattern as another tool writes it: quad faces, 2D
    coordinates in mm, M/V/B assignments and ±180° targets (``edges_foldAngle``).
    Vertex (i, j) at (i a + (j mod 2) b cot(gamma), j b); zigzag column i has the sign
    (-1)^i, the straight segment (i, j)-(i+1, j) the opposite on even rows."""
    d = b / math.tan(math.radians(gamma_deg))

    def idx(i: int, j: int) -> int:
        return i * (n + 1) + j

    V = [[i * a + (j % 2) * d, j * b] for i in range(m + 1) for j in range(n + 1)]
    faces = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)]
             for i in range(m) for j in range(n)]
    edges, letters = [], []
    for i in range(m + 1):
        for j in range(n):
            edges.append([idx(i, j), idx(i, j + 1)])
            letters.append("B" if i in (0, m) else "VM"[i % 2])
    for i in range(m):
        for j in range(n + 1):
            edges.append([idx(i, j), idx(i + 1, j)])
            letters.append("B" if j in (0, n) else "MV"[(i + j) % 2])
    angles = [{"V": 180.0, "M": -180.0}.get(x, 0.0) for x in letters]
    return {"file_spec": 1.1, "file_creator": "test", "frame_classes": ["creasePattern"],
            "vertices_coords": V, "faces_vertices": faces, "edges_vertices": edges,
            "edges_assignment": letters, "edges_foldAngle": angles}


def _fold_miura(tmp_path: Path, m: int, gamma: float) -> tuple[dict, dict]:
    src = tmp_path / f"miura{m}_{gamma:g}.fold"
    src.write_text(json.dumps(miura_fold_document(m, m, gamma)))
    out = tmp_path / f"out{m}_{gamma:g}"
    rc = main(["fold", str(src), "--to", "0.95", "-o", str(out), "-q"])
    report = json.loads((out / "fold.json").read_text())
    assert rc == 0, report["message"]
    return report, json.loads((out / "path.fold").read_text())


def _check_miura_report(report: dict, path_doc: dict) -> None:
    assert report["status"] == "reached" and report["dof"] == 1
    assert report["max_isometry_error"] <= 1e-9
    assert report["fold_fraction"] == pytest.approx(0.95, abs=1e-6)
    a = np.array(path_doc["edges_assignment"])
    s = np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))
    for frame in path_doc["file_frames"]:                     # every sign kept
        assert np.all(s * np.array(frame["edges_foldAngle"]) >= 0.0)
    assert report["max_fold_angle_deg"] > 150.0


@pytest.mark.parametrize("gamma", [45.0, 60.0, 85.0])
def test_miura_fold_file_with_quads_and_180_targets_folds_to_0_95(tmp_path, gamma):
    """Before: fraction 0.35 at 60° and 0.42 at 85°, stopped by a "collision" that was
    a diverged interpolation polish (a crease at −1212°) — no state of the path had it."""
    _check_miura_report(*_fold_miura(tmp_path, 3, gamma))


@pytest.mark.slow
@pytest.mark.parametrize("m,gamma", [(10, 45.0), (10, 85.0), (30, 60.0)])
def test_large_miura_fold_files_fold_to_0_95(tmp_path, m, gamma):
    _check_miura_report(*_fold_miura(tmp_path, m, gamma))
