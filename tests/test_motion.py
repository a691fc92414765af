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
DEG4 = (math.radians(70), math.radians(50))     # sectors 70°, 50°, 110°, 130° (Kawasaki)


def _kappas(alpha: float, beta: float) -> tuple[float, float]:
    """The two modes of a flat-foldable degree-4 vertex with creases c1..c4 at 0, alpha,
    alpha + beta, pi + beta (test_kinematics.test_degree4_vertex_follows_its_closed_form
    derives mode A; mode B is the same with the creases renumbered from c2, sectors
    beta, pi - alpha, ...):
    A: c1 = c3 = rho, c2 = -c4 = sigma, tan(sigma/2) = kA tan(rho/2);
    B: c2 = c4 = rho, c3 = -c1 = sigma, tan(sigma/2) = kB tan(rho/2)."""
    kA = -math.cos((alpha + beta) / 2) / math.cos((alpha - beta) / 2)
    a2, b2 = beta, math.pi - alpha
    kB = -math.cos((a2 + b2) / 2) / math.cos((a2 - b2) / 2)
    return kA, kB


def test_degree4_flat_foldable_vertex_has_two_modes_and_the_assignment_picks_one():
    """Of the 8 assignments with Maekawa's |M - V| = 2, the closed form predicts which
    fold rigidly: in mode A (kA < 0) c2 has the opposite sign of the rest, (s, -s, s, s);
    in mode B (kB < 0) c3 does, (s, s, -s, s). Every one of those 4 folds, on its mode,
    with tan(sigma/2) = k tan(rho/2) at every keyframe from the first one out of flat
    (the branch found by the second-order analysis); the other 4 stop blocked at flat
    and name the vertex."""
    kA, kB = _kappas(*DEG4)
    assert kA < 0 and kB < 0
    expected = {"VMVV": "A", "MVMM": "A", "VVMV": "B", "MMVM": "B"}
    folded = {}
    for letters in itertools.product("MV", repeat=4):
        asg = "".join(letters)
        if abs(asg.count("M") - asg.count("V")) != 2:
            continue
        p = degree4_vertex(*DEG4, asg)
        path = motion.fold_path(p, to=0.5, start="flat")
        e = _ring_edges(p, 4)
        if path.status is motion.FoldStatus.BLOCKED:
            assert asg not in expected, path.message
            assert path.fraction[-1] == 0.0 and "no branch out of the flat state" in \
                path.message and "vertices [0]" in path.message
            continue
        assert path.status is motion.FoldStatus.REACHED, (asg, path.message)
        assert path.events[1].kind == "branch" and "second-order cone" in \
            path.events[1].message
        r = path.fold_angles[1:, e]                  # every keyframe off flat
        assert np.all(_signs(p)[e] * r >= 0.0), asg  # every sign kept
        mode = "A" if abs(r[-1, 0] - r[-1, 2]) < 1e-9 else "B"
        c1, c2, c3, c4 = r.T
        if mode == "A":
            np.testing.assert_allclose(c1, c3, atol=1e-9)
            np.testing.assert_allclose(c2, -c4, atol=1e-9)
            np.testing.assert_allclose(np.tan(c2 / 2), kA * np.tan(c1 / 2), atol=1e-8)
        else:
            np.testing.assert_allclose(c2, c4, atol=1e-9)
            np.testing.assert_allclose(c3, -c1, atol=1e-9)
            np.testing.assert_allclose(np.tan(c3 / 2), kB * np.tan(c2 / 2), atol=1e-8)
        folded[asg] = mode
    assert folded == expected


def _waterbomb6(letters: str, degrees=(0, 45, 135, 180, 225, 315)) -> Pattern:
    """A degree-6 vertex (default the waterbomb: creases at 0°, 45°, 135°, 180°, 225°,
    315°), unequal crease lengths."""
    t = np.radians(degrees)
    r = np.array([1.0, 1.2, 1.1, 0.9, 1.3, 1.05])
    xy = np.vstack([[0, 0], r[:, None] * np.c_[np.cos(t), np.sin(t)]])
    faces = [[0, k + 1, (k + 1) % 6 + 1] for k in range(6)]
    return Pattern.from_faces(xy, faces, assignment={(0, k + 1): a
                                                     for k, a in enumerate(letters)})


def _waterbomb_symmetric_state(p: Pattern, a: float) -> np.ndarray:
    """Fold angles (E,) of the waterbomb's symmetric state with the line creases raised
    by ``a``, built from coordinates (a second method, no loop closure involved). With
    mirror symmetry in x = 0 and y = 0: line creases (±cos a, 0, sin a), diagonals
    (±p, ±q, r). The 90° sectors between diagonals give -p² + q² + r² = 0, so p = 1/√2;
    the 45° sectors give p cos a + r sin a = 1/√2, so r = tan(a/2)/√2, q = √(1/2 - r²)."""
    r = math.tan(a / 2) / math.sqrt(2)
    q = math.sqrt(0.5 - r * r)
    pp = 1 / math.sqrt(2)
    dirs = np.array([[math.cos(a), 0, math.sin(a)], [pp, q, r], [-pp, q, r],
                     [-math.cos(a), 0, math.sin(a)], [-pp, -q, r], [pp, -q, r]])
    lengths = np.linalg.norm(p.vertices_coords[1:], axis=1)
    X = np.vstack([[0, 0, 0], lengths[:, None] * dirs])
    return p.with_coords(X).fold_angles


@pytest.mark.parametrize("letters", ["VMMVMM", "MVVMVV"])
def test_degree6_waterbomb_vertex_folds_on_its_symmetric_branch(letters):
    """The waterbomb vertex (two valleys on a line, four mountain diagonals, or its
    mirror): 6 - 3 = 3 degrees of freedom at a folded state. The target being symmetric,
    the branch out of flat is the symmetric one, checked against the state built from
    coordinates with the same line-crease angle (bisection on the elevation a)."""
    p = _waterbomb6(letters)
    path = motion.fold_path(p, to=0.5, start="flat")
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert path.dof is not None and path.dof.dof == 3
    e = _ring_edges(p, 6)
    assert np.all(_signs(p)[e] * path.fold_angles[:, e] >= 0.0)
    assert path.max_isometry_error <= 1e-9
    for k, tol in ((1, 1e-7), (path.n_keyframes // 2, 1e-3), (path.n_keyframes - 1, 1e-3)):
        rho = path.fold_angles[k, e]
        lo, hi = 0.0, math.pi / 2 - 1e-9          # |line angle| grows with a
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if abs(_waterbomb_symmetric_state(p, mid)[e[0]]) < abs(rho[0]):
                lo = mid
            else:
                hi = mid
        ref = _waterbomb_symmetric_state(p, 0.5 * (lo + hi))[e]
        ref *= np.sign(ref[0]) * np.sign(rho[0])
        # the first keyframe is the landing along the cone direction (exact); later
        # ones drift by the inexact least-norm steps (1e-7 relative), ~1e-4 rad
        np.testing.assert_allclose(rho, ref, atol=tol * max(1.0, abs(rho).max()))


def test_degree6_vertex_with_a_straight_line_and_one_sign_folds_the_line_only():
    """All six creases valleys: the only motion keeping that is the simple fold of the
    straight line (0°-180°), the diagonals staying flat (held)."""
    p = _waterbomb6("VVVVVV")
    path = motion.fold_path(p, to=0.5, start="flat")
    assert path.status is motion.FoldStatus.FOLD_LIMIT, path.message
    e = _ring_edges(p, 6)
    r = path.fold_angles[:, e]
    assert np.all(r[:, [1, 2, 4, 5]] == 0.0)
    np.testing.assert_allclose(r[:, 0], r[:, 3], atol=1e-12)
    assert r[-1, 0] > math.pi - 2e-3
    assert any(ev.kind == "held" for ev in path.events)


def test_degree6_vertex_without_a_branch_says_which_vertex_forbids_it():
    """No two creases collinear and all valleys: no rigid motion keeps that."""
    p = _waterbomb6("VVVVVV", degrees=(0, 50, 105, 170, 240, 300))
    path = motion.fold_path(p, to=0.5, start="flat")
    assert path.status is motion.FoldStatus.BLOCKED and path.fraction[-1] == 0.0
    assert "no branch out of the flat state keeps every crease's assigned sign" in \
        path.message
    # what was tried, and where
    assert "second-order analysis" in path.message and "the target drive" in path.message
    assert "vertices [0]" in path.message


@pytest.mark.parametrize("zigzag", ["F", "miura"])
def test_miura_with_only_simple_folds_allowed_folds_its_straight_lines(zigzag):
    """A 4 × 4 Miura whose straight lines (rows) carry one sign each: at every vertex the
    collinear pair then has one sign, which the Miura mode forbids (it folds them with
    opposite signs), so the only motion is a simple fold of each straight line: dof =
    number of straight lines (3), the zigzags stay at exactly 0, whether they are
    assigned F (held) or keep their Miura signs (then the second-order analysis leaves
    them flat)."""
    p = miura(4, 4)
    a = np.array(p.edges_assignment)
    ev, X = p.edges_vertices, p.vertices_coords
    mv = np.isin(a, ["M", "V"])
    straight = mv & np.isclose(X[ev[:, 0], 1], X[ev[:, 1], 1])
    row = np.round(X[ev[:, 0], 1]).astype(int)
    a[straight] = np.where(row[straight] % 2 == 0, "V", "M")
    if zigzag == "F":
        a[mv & ~straight] = "F"
    q = p.replace(edges_assignment=a)
    lines = np.unique(row[straight]).size
    path = motion.fold_path(q, to=0.1, start="flat")
    assert path.status is motion.FoldStatus.REACHED, path.message
    assert path.dof is not None and path.dof.dof == lines == 3
    assert np.all(path.fold_angles[:, mv & ~straight] == 0.0)
    assert path.max_isometry_error <= 1e-9
    # each straight line folds as one hinge: its segments share one angle
    last = path.fold_angles[-1]
    for y in np.unique(row[straight]):
        seg = last[straight & (row == y)]
        assert np.ptp(seg) < 1e-9 and abs(seg[0]) > 0.05
        assert np.all(np.sign(seg) == (1 if y % 2 == 0 else -1))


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


def test_a_hopeless_creep_ends_stalled_long_before_the_step_cap(tmp_path):
    """The square tiling's design at scale 0.9 unfolds at first, then creeps: its trust
    radius stuck at ~2e-6 rad, +2.9e-7 in fraction per step; it used to run all 10,000
    steps (a minute) and end "step limit" at fraction 0.55. The creep rule ends it as
    soon as, at the rate of its last ``creep_window`` steps, the target would be more
    than ``creep_factor * max_steps`` steps away."""
    from rigidfold.foldfile import read_pattern

    d = tmp_path / "design"
    assert main(["design", "--example", "square-tiling", "--scale", "0.9", "-q", "-o",
                 str(d)]) == 0
    p = read_pattern(d / "pattern.fold")
    o = motion.FoldOptions()
    path = motion.fold_path(p, to=0.0, options=o)
    assert path.status is motion.FoldStatus.STALLED and "creeping" in path.message
    assert path.nit < 10 * o.creep_window < o.max_steps
    # the rule's premise, on the recorded path: over its last creep_window steps the
    # squared distance to the target fell so little that, at that rate, the rest would
    # take more than creep_factor * max_steps steps (no crease was held meanwhile)
    free = ~path.held & (p.edges_faces[:, 1] >= 0)
    dist2 = np.square(path.fold_angles[:, free] - path.target[free]).sum(axis=1)
    f0, f1 = dist2[-1 - o.creep_window], dist2[-1]
    assert 0.0 < f0 - f1 and f1 * o.creep_window / (f0 - f1) > o.creep_factor * o.max_steps
    assert 0.5 < path.fraction[-1] < 0.6          # where the creep set in (0.55)


def test_a_crease_the_motion_folds_from_flat_and_brings_back_is_held_there(tmp_path):
    """Issue 16's curly star on the saddle: the design leaves creases at 0 (to rounding,
    4.6e-15) that the unfolding folds (to 0.06°) and brings back to 0. Only creases
    folded at the start used to be held when they returned, so these crept towards 0 by
    0.9 per step and the path stalled at fraction 0.105; it reaches flat now."""
    from rigidfold.assignment import assigned_fold_angles
    from rigidfold.foldfile import read_pattern

    d = tmp_path / "curly"
    assert main(["design", "--example", "saddle", "--tuck", "curly", "--twist", "15deg",
                 "--scale", "0.8", "--fold-limit", "170deg", "-q", "-o", str(d)]) == 0
    p = read_pattern(d / "pattern.fold")
    o = motion.FoldOptions()
    path = motion.fold_path(p, to=0.0, options=o)
    assert path.status is motion.FoldStatus.REACHED, path.message
    start = np.abs(assigned_fold_angles(p.fold_angles, p.edges_assignment))
    back = [(int(e), ev.keyframe) for ev in path.events if ev.kind == "held"
            for e in ev.edges if start[e] <= o.hold_rtol * start.max()]  # flat at start
    assert back, [ev.message for ev in path.events]
    for e, k in back:
        # folded on the way (well past the hold threshold) before it came back ...
        assert np.abs(path.fold_angles[:k, e]).max() > 100 * o.hold_rtol * start.max()
        # ... came back below it at keyframe k (where the event is) and is exactly flat
        # from the next keyframe to the end
        assert abs(path.fold_angles[k, e]) <= o.hold_rtol * np.abs(path.fold_angles[k]).max()
        assert np.all(path.fold_angles[k + 1:, e] == 0.0)
