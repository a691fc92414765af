"""Tests of rigidfold.motion_collisions: rigid folding with global collision detection, outputs, CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidfold import cli
from rigidfold import motion
from rigidfold.errors import InputError
from rigidfold.foldfile import read_fold, write_fold
from rigidfold.motion_collisions import fold_with_collisions
from rigidfold.motion import FoldStatus
from rigidfold.pattern import Pattern

ISOMETRY = 1e-9     # relative edge-length error allowed along a path (issue 5)


def edge_length_error(p: Pattern, X: np.ndarray) -> float:
    ev = p.edges_vertices
    L = np.linalg.norm(X[ev[:, 1]] - X[ev[:, 0]], axis=1)
    return float(np.max(np.abs(L - p.edge_lengths) / p.edge_lengths))


def strip_of_three_squares() -> Pattern:
    """Unit squares [0,1], [1,2], [2,3] × [0,1], each two triangles with a J diagonal;
    the creases x = 1 and x = 2 are valleys. Faces 0, 1: square 1; 4, 5: square 3."""
    xy = np.array([[x, y] for y in (0, 1) for x in range(4)], dtype=float)
    faces = []
    for i in range(3):
        a, b, c, d = i, i + 1, i + 5, i + 4
        faces += [[a, b, c], [a, c, d]]
    asg = {(1, 5): "V", (2, 6): "V", (0, 5): "J", (1, 6): "J", (2, 7): "J"}
    return Pattern.from_faces(xy, faces, assignment=asg)


@pytest.fixture(scope="module")
def saddle() -> Pattern:
    from rigidfold.examples import example
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    result = solve(tessellate(example("saddle:n=3"), scale=0.8))
    assert result.success, result.message
    return result.pattern


# ============================================================================ clean unfold
def test_a_solved_design_unfolds_to_flat_without_collision(saddle):
    rep = fold_with_collisions(saddle, to=0.0)
    assert rep.first_collision is None
    assert rep.status is FoldStatus.REACHED, rep.message
    assert np.abs(rep.path.fold_angles[-1]).max() == 0.0          # snapped flat
    for X in rep.path.coords:                                      # every keyframe
        assert edge_length_error(saddle, X) <= ISOMETRY
    assert rep.touching.shape == rep.coplanar.shape == (rep.path.n_keyframes,)
    # more states checked than keyframes: steps above 5° are subdivided
    gaps = np.abs(np.diff(rep.path.fold_angles, axis=0)).max(axis=1)
    assert rep.checks >= rep.path.n_keyframes + int(np.sum(np.ceil(gaps / np.radians(5)) - 1))
    s = rep.to_json()
    assert s["first_collision"] is None and s["status"] == "reached"
    assert isinstance(s["dof"], int) and s["dof"] >= 1
    assert s["steps"] == rep.path.nit and s["max_isometry_error"] <= ISOMETRY


# ============================================================================ collision
def test_a_designed_collision_is_found_at_the_right_faces_and_fraction():
    """Both valleys fold together (no interior vertex: the drive is linear, rho = f ·
    175°). In the cross-section, square 1 is [0, 1] on z = 0 and square 3's far edge is
    P3 = (1 + cos rho + cos 2 rho, sin rho + sin 2 rho); z(P3) = sin rho (1 + 2 cos rho)
    turns negative at rho = 120°, where P3 = (0, 0) — the far edge reaches square 1's
    edge and then passes through it. So the first contact is at f* = 120° / 175°."""
    p = strip_of_three_squares()
    target = np.where(p.edges_assignment == "V", np.radians(175.0), 0.0)
    rep = fold_with_collisions(p, to=1.0, target=target)
    assert rep.status is FoldStatus.COLLISION
    fc = rep.first_collision
    f_star = 120.0 / 175.0
    lo, hi = fc["bracket"]
    assert lo <= f_star <= hi and hi - lo < 1e-4
    assert fc["fraction"] == hi
    square1, square3 = {0, 1}, {4, 5}
    for f, g in fc["faces"]:
        assert {f, g} & square1 and {f, g} & square3
    assert set(fc["kind"]) == {"PENETRATING"}
    # the path is cut at the clean end of the bracket, every kept state isometric
    assert rep.path.fraction[-1] == pytest.approx(lo, abs=1e-12)
    assert rep.path.fraction[-1] < f_star
    for X in rep.path.coords:
        assert edge_length_error(p, X) <= ISOMETRY
    assert rep.to_json()["first_collision"]["faces"] == fc["faces"]


def test_the_path_stops_at_its_first_collision_and_the_report_is_the_full_checks():
    """fold_with_collisions checks each stretch as fold_path records it and ends the
    path there (status COLLISION): the same first collision, bracket, cut path and
    contact counts as checking the whole path afterwards (the path followed to its end,
    every keyframe checked by the same checker), and no keyframe past the collision."""
    from rigidfold import motion
    from rigidfold.motion_collisions import CollisionOptions, _Checker, _contacts, _Check

    p = strip_of_three_squares()
    target = np.where(p.edges_assignment == "V", np.radians(175.0), 0.0)
    o = CollisionOptions()
    full = motion.fold_path(p, to=1.0, target=target)
    assert full.status is FoldStatus.REACHED          # the path alone goes through
    checker = _Checker(p, o, lambda X: _Check(_contacts(p, X, o.eps), None))
    for k in range(full.n_keyframes):
        if checker(k, full.fold_angles[k], full.coords[k], float(full.fraction[k])):
            break
    after = checker.report(full, None)
    rep = fold_with_collisions(p, to=1.0, target=target)
    assert rep.status is after.status is FoldStatus.COLLISION
    assert rep.first_collision == after.first_collision
    assert rep.checks == after.checks
    np.testing.assert_array_equal(rep.touching, after.touching)
    np.testing.assert_array_equal(rep.path.fold_angles, after.path.fold_angles)
    assert rep.path.status is FoldStatus.COLLISION and "collision" in rep.path.message
    # the stopped path ends at the first keyframe at or past the collision
    stopped = motion.fold_path(p, to=1.0, target=target, stop=_Checker(
        p, o, lambda X: _Check(_contacts(p, X, o.eps), None)))
    assert stopped.status is FoldStatus.COLLISION
    assert stopped.n_keyframes < full.n_keyframes
    assert stopped.fraction[-2] <= rep.first_collision["bracket"][0]
    assert stopped.fraction[-1] >= rep.first_collision["fraction"]


def test_fold_path_stop_check_ends_the_path_where_it_says():
    from rigidfold import motion

    p = strip_of_three_squares()
    target = np.where(p.edges_assignment == "V", np.radians(175.0), 0.0)
    seen = []

    def stop(k, rho, X, frac):
        seen.append((k, float(frac), X is not None))
        return "enough" if k == 3 else None
    path = motion.fold_path(p, to=1.0, target=target, stop=stop)
    assert path.status is FoldStatus.COLLISION and path.message == "enough"
    assert path.nit == 3 and [s[0] for s in seen] == [0, 1, 2, 3]
    assert all(s[2] for s in seen)
    assert [s[1] for s in seen] == pytest.approx(path.fraction.tolist())
    with pytest.raises(InputError, match="record_coords"):
        fold_with_collisions(p, to=1.0, target=target,
                             options=motion.FoldOptions(record_coords=False))


def test_a_thick_sheet_clashes_before_the_zero_thickness_sheet_penetrates():
    """Folding the strip toward 175°/175°: square 3 reaches square 1's plane at 120°
    (zero thickness); panels 0.05 thick come within 0.05 of each other earlier."""
    p = strip_of_three_squares()
    target = np.where(p.edges_assignment == "V", np.radians(175.0), 0.0)
    thin = fold_with_collisions(p, to=1.0, target=target)
    thick = fold_with_collisions(p, to=1.0, target=target, thickness=0.05)
    assert thin.status is FoldStatus.COLLISION and thick.status is FoldStatus.COLLISION
    assert thick.first_collision["fraction"] < thin.first_collision["fraction"]
    assert "THICK_CLASH" in thick.first_collision["kind"]
    with pytest.raises(InputError, match="thickness"):
        fold_with_collisions(strip_of_three_squares(), to=0.0, thickness=-1.0)


# ============================================================================ corpus
def _assigned_signs(p: Pattern) -> np.ndarray:
    a = p.edges_assignment
    return np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))


def test_corpus_miura_folds_most_of_the_way(corpus):
    from rigidfold.svgread import read_svg

    imp = read_svg(corpus / "origamisimulator" / "miura-ori.svg")
    p, target = imp.pattern, np.radians(imp.fold_angles_deg)
    opts = motion.FoldOptions(held="", stiff="J", max_steps=2000)   # drawn: panels not exact
    rep = fold_with_collisions(p, to=1.0, target=target, start="flat", options=opts)
    assert rep.first_collision is None, rep.message
    assert rep.path.fraction[-1] >= 0.9, rep.message
    s = _assigned_signs(p)
    creases = s != 0
    rho = rep.path.fold_angles
    assert np.all(s[creases] * rho[:, creases] >= 0.0)             # never against M/V
    assert np.abs(rho).max() <= np.pi
    # each crease at >= 90 % of its own target at the end
    assert np.all(rho[-1, creases] / target[creases] >= 0.9)
    assert rep.path.max_isometry_error <= ISOMETRY
    assert np.max(rep.path.loop_residual) <= 1e-9                 # every loop closes


def test_corpus_waterbomb_folds_as_far_as_it_rigidly_can(corpus):
    from rigidfold.svgread import read_svg

    imp = read_svg(corpus / "origamisimulator" / "waterbomb.svg")
    p, target = imp.pattern, np.radians(imp.fold_angles_deg)
    opts = motion.FoldOptions(held="", stiff="J", max_steps=2000)
    rep = fold_with_collisions(p, to=1.0, target=target, start="flat", options=opts)
    s = _assigned_signs(p)
    creases = s != 0
    rho = rep.path.fold_angles
    assert np.all(s[creases] * rho[:, creases] >= 0.0)
    assert np.abs(rho).max() <= np.pi
    assert rep.path.max_isometry_error <= ISOMETRY
    assert np.max(rep.path.loop_residual) <= 1e-9
    # measured: the uniformly driven sheet curls until its opposite borders meet at
    # ~16 % (faces 60 and 61, one on each side of the sheet): a global collision
    assert rep.path.fraction[-1] > 0.1
    if rep.status is FoldStatus.COLLISION:
        fc = rep.first_collision
        lo, hi = fc["bracket"]
        assert lo <= rep.path.fraction[-1] <= hi and hi - lo < 1e-4
        X = p.vertices_coords
        a, b = (X[p.faces_vertices[f]].mean(axis=0) for f in fc["faces"][0])
        # flat distance between the colliding faces: far apart on the sheet
        assert np.linalg.norm(a - b) > 0.5 * np.ptp(X[:, 0])
    # where it stops and why: a message with the fraction
    assert "fraction" in rep.message
    assert rep.to_json()["final_fraction"] == pytest.approx(float(rep.path.fraction[-1]))


# ============================================================================ CLI
def _main(argv: list[str], monkeypatch) -> int:
    """The real command line (``monkeypatch`` kept for the tests' signatures)."""
    return cli.main(argv)


def test_cli_writes_path_report_and_animation(saddle, tmp_path, monkeypatch):
    src = tmp_path / "design.fold"
    write_fold(src, saddle)
    out = tmp_path / "out"
    code = _main(["fold", str(src), "-o", str(out), "-q"], monkeypatch)
    assert code == 0
    doc = read_fold(out / "path.fold")
    assert doc.n_frames >= 3                                     # top level + keyframes
    assert np.allclose(np.asarray(doc.frame(0)["vertices_coords"]), saddle.vertices_coords)
    report = json.loads((out / "fold.json").read_text())
    for key in ("dof", "steps", "max_isometry_error", "first_collision", "status",
                "message"):
        assert key in report
    assert isinstance(report["dof"], int) and report["first_collision"] is None
    assert report["steps"] == doc.n_frames - 2
    assert (out / "unfold.gif").read_bytes()[:4] == b"GIF8"
    import shutil

    if shutil.which("ffmpeg"):  # the MP4 is promised only where ffmpeg exists
        assert (out / "unfold.mp4").read_bytes()[4:8] == b"ftyp"
    else:
        assert not (out / "unfold.mp4").exists()


def test_cli_collision_exits_3_and_still_writes(tmp_path, monkeypatch):
    p = strip_of_three_squares()
    src = tmp_path / "strip.fold"
    target_deg = np.where(p.edges_assignment == "V", 175.0, 0.0)
    write_fold(src, p, frame_classes=("creasePattern",), fold_angles_deg=target_deg)
    out = tmp_path / "out"
    assert _main(["fold", str(src), "-o", str(out), "-q"], monkeypatch) == 3
    report = json.loads((out / "fold.json").read_text())
    assert report["status"] == "collision"
    assert report["first_collision"]["fraction"] == pytest.approx(120 / 175, abs=1e-4)
    assert (out / "unfold.gif").read_bytes()[:4] == b"GIF8"
    assert read_fold(out / "path.fold").n_frames >= 2


@pytest.mark.parametrize("doc", [
    {"file_spec": 1.1, "vertices_coords": [[0, 0], [1, 0], [0, 1]], "faces_vertices": []},
    {"file_spec": 1.1,   # two separate triangles: not a disk
     "vertices_coords": [[0, 0, 0], [1, 0, 0], [0, 1, 0.5], [3, 0, 0], [4, 0, 0],
                         [3, 1, 0.2]],
     "faces_vertices": [[0, 1, 2], [3, 4, 5]]},
])
def test_cli_bad_input_exits_2_and_writes_nothing(doc, tmp_path, monkeypatch, capsys):
    src = tmp_path / "bad.fold"
    src.write_text(json.dumps(doc))
    out = tmp_path / "out"
    assert _main(["fold", str(src), "-o", str(out)], monkeypatch) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "error" in err
    assert not out.exists() or not any(out.iterdir())


# ============================================================================ designs unfold
# Issue 11's must-hold: every converged design from the tests' surfaces (scales 0.7-0.9
# and the regular tilings at 1) unfolds to flat with `rigidfold fold` or stops at a
# collision the exact test confirms; none stops at fraction 0; every written fold angle
# agrees in sign with its assignment. The cases that still fail are strict xfails with
# what was measured (see the reasons); they pass the day the integrator unfolds them.
# With their joins creased (Tachi's triangulated model, `fold --panels triangulated`)
# all five unfold or stop at a confirmed collision: the test after this one.
_QUAD_SADDLE = (
    "measured: the design is a near-singular state of the linkage (quad-saddle at 0.8: "
    "1215 loop rows for 1224 creases, 7 dependent rows and 4 singular values of 4e-10 to "
    "2.5e-9 of the largest). Before rigidfold.nearnull the corrector's normal equations "
    "damped those directions and stalled at a loop residual of 1e-10 > loop_tol near "
    "fraction 0.002; with the near-null rows solved apart: {how}. With the quads' J "
    "diagonals allowed to bend (rigidfold.bending, which `fold` now runs and reports): "
    "{bend}")
DESIGN_CASES = (
    [(s, c, None) for s in ("saddle", "dome", "bell", "wavy") for c in (0.7, 0.8, 0.9)]
    + [("tri-tiling", 1.0, None)]
    + [pytest.param("quad-saddle", c, None, marks=pytest.mark.xfail(strict=True, reason=(
        _QUAD_SADDLE.format(how=how, bend=bend))))
       for c, how, bend in (
           (0.7, "stalls at 0.0023 as before (the corrector fails at every step size "
                 "from a state at loop residual 1.0e-10, just under loop_tol)",
                 "stiff, it reaches flat with a bend of at most 0.107 deg"),
           (0.8, "stalls at 0.0089 (from a state at loop residual 1e-10 whose near-null "
                 "step leaves the linear range: rows of singular value ~6e-10)",
                 "stiff, blocked at 0.99996 (bend <= 0.351 deg); free, flat (bend "
                 "<= 23.5 deg)"),
           (0.9, "stops at the fold limit at 0.0144 as before (2 creases held at "
                 "-180 deg; the rest: the corrector fails from a state whose residual "
                 "9e-11 lies along rows of singular value 1e-11 of the largest)",
                 "stiff, fold limit at 0.419 (bend <= 0.303 deg); free, flat (bend "
                 "<= 33.3 deg)"))]
    + [pytest.param("square-tiling", 1.0, None, marks=pytest.mark.xfail(strict=True, reason=(
        "measured: stops at the fold limit at fraction 0.22: 12 creases held at 180 deg "
        "and the rest at a local minimum of the distance to flat (the projected drive is "
        "a descent method; an unfolding would have to move away from flat first). With "
        "the squares' J diagonals stiff: fold limit at 0.236 (bend <= 0.093 deg); free: "
        "flat, bending them up to 41.8 deg (rigidfold.bending)")))]
    + [pytest.param("hex-tiling", 1.0, None, marks=pytest.mark.xfail(strict=True, reason=(
        "measured: 126 creases start at exactly 180 deg (the tucks closed), the Jacobian "
        "(288 rows, 282 creases) has 19 dependent rows and 13 first-order motions that "
        "are no motions, so the projected drive stopped at fraction 0. It now leaves "
        "along its second-order cone (rigidfold.branches.singular_cone_directions: the "
        "closed creases open) but stops at the fold limit at fraction 0.0049: 6 creases "
        "pushed to 180 deg and the rest at a local minimum of the distance to flat "
        "(the projected drive is a descent method). With the hexagons' J diagonals "
        "stiff: fold limit at 0.012 (bend <= 0.071 deg); free: flat, bending them up "
        "to 35.6 deg (rigidfold.bending)")))])


@pytest.mark.slow
@pytest.mark.parametrize("surface, scale, extra", DESIGN_CASES)
def test_every_converged_design_unfolds_or_stops_at_a_confirmed_collision(surface, scale,
                                                                          extra, tmp_path):
    _assert_design_unfolds(surface, scale, tmp_path)


# The same must-hold in the model of Tachi's paper, which counts the tessellations'
# degrees of freedom with every non-triangular facet triangulated: `fold --panels
# triangulated` creases the joins a trial motion bends (rigidfold.bending.crease_joins)
# and folds that pattern with rigid triangles. Measured (2026-12-22): quad-saddle 0.7,
# the square and hex tilings at 1 reach flat; quad-saddle 0.8 and 0.9 stop at a
# collision at fractions 0.261 and 0.167 of the way to flat. (The other designs have
# triangular panels only: nothing to crease.)
TRIANGULATED_CASES = [("quad-saddle", 0.7), ("quad-saddle", 0.8), ("quad-saddle", 0.9),
                      ("square-tiling", 1.0), ("hex-tiling", 1.0)]


@pytest.mark.slow
@pytest.mark.parametrize("surface, scale", TRIANGULATED_CASES)
def test_every_converged_design_unfolds_with_triangulated_panels(surface, scale, tmp_path):
    doc = _assert_design_unfolds(surface, scale, tmp_path, "--panels", "triangulated")
    panels = doc["panels"]
    assert panels["model"] == "triangulated" and panels["creased_joins"] > 0


def _assert_design_unfolds(surface, scale, tmp_path, *fold_args) -> dict:
    """Design ``surface`` at ``scale``, ``rigidfold fold`` it (with ``fold_args``) and
    check the must-hold on what was written; fold.json."""
    from rigidfold import intersect
    from rigidfold.foldfile import read_pattern
    from rigidfold.linkage import fold_coords

    d = tmp_path / "design"
    assert cli.main(["design", "--example", surface, "--scale", str(scale), "-q", "-o",
                     str(d)]) == 0
    out = tmp_path / "fold"
    rc = cli.main(["fold", str(d / "pattern.fold"), "-q", "-o", str(out), *fold_args])
    report = json.loads((out / "fold.json").read_text())
    assert report["final_fraction"] > 1e-3, report["message"]          # left the design
    # the pattern that was folded: the design, its joins creased with --panels
    # triangulated (path.fold's top level is the start state with its assignment)
    solved = read_pattern(out / "path.fold")
    # every written fold angle has its assignment's sign (path.fold, every frame)
    doc = read_fold(out / "path.fold")
    a = np.asarray(solved.edges_assignment)
    for k in range(doc.n_frames):
        ang = np.asarray(doc.frame(k)["edges_foldAngle"], dtype=float)
        assert np.all(ang[a == "V"] >= 0.0) and np.all(ang[a == "M"] <= 0.0), k
    if report["status"] == "reached":
        assert rc == 0
        last = read_pattern(out / "path.fold", frame=doc.n_frames - 1)
        inner = last.edges_faces[:, 1] >= 0
        assert np.abs(last.fold_angles[inner]).max() < 1e-9          # flat
        return report
    assert report["status"] == "collision" and rc == 3, report["message"]
    # the collision, confirmed by the exact intersection test on the rebuilt state
    rep = fold_with_collisions(solved)
    assert rep.status is FoldStatus.COLLISION
    hit = rep.first_collision
    assert hit["fraction"] == pytest.approx(report["first_collision"]["fraction"], abs=1e-9)
    X = fold_coords(solved, np.radians(hit["fold_angles_deg"]))
    c = intersect.find_intersections(solved.with_coords(X))
    assert c.collides and hit["faces"][0] in c.pairs.tolist()
    return report
