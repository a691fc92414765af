"""rigidfold.bending: the diagnosis of a motion that stopped with rigid panels.

The square tiling at scale 1 (Resch's closed state, square panels split by J diagonals)
stops on its way to flat with rigid panels (issue 11, a strict xfail in
tests/test_motion_collisions.py); with its joins free it reaches flat. The claims the
diagnosis makes are checked here against the coordinates of its own keyframes (a second
method: the bend measured from the rebuilt faces, not the integrated angles).
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from rigidfold import cli
from rigidfold.bending import MODELS, panel_bending
from rigidfold.foldfile import read_fold, read_pattern
from rigidfold.motion import FoldOptions, FoldStatus


@pytest.fixture(scope="module")
def square_at_1(tmp_path_factory):
    d = tmp_path_factory.mktemp("square1")
    assert cli.main(["design", "--example", "square-tiling", "--scale", "1", "-q", "-o",
                     str(d)]) == 0
    return d / "pattern.fold"


def test_fold_reports_the_bending_a_locked_design_would_need(square_at_1, tmp_path,
                                                              capsys):
    out = tmp_path / "fold"
    rc = cli.main(["fold", str(square_at_1), "-o", str(out)])
    text = capsys.readouterr().out
    doc = json.loads((out / "fold.json").read_text())
    # the verdict of the rigid-panel run stands: it did not reach flat
    assert rc == 3 and doc["status"] != "reached" and doc["first_collision"] is None
    runs = doc["panel_bending"]
    assert [r["model"] for r in runs] == list(MODELS)      # stiff did not get there
    stiff, free = runs
    assert not stiff["reached"] and stiff["final_fraction"] < 1.0
    assert free["reached"] and free["status"] == "reached" and free["final_fraction"] == 1.0
    # the joins really bend on the way (a rigid-panel path would not need them to)
    assert free["max_bend_deg"] > 1.0 and free["edge"] is not None
    assert "panels allowed to bend" in text and "reached the flat state" in text
    # and says how to fold it with those joins creased; the panels were rigid
    assert "--panels triangulated -o DIR" in text and doc["panels"] == {"model": "rigid"}

    # the same numbers from the library, and checked on the rebuilt coordinates
    pattern = read_pattern(square_at_1)
    lib = panel_bending(pattern, to=0.0)
    assert isinstance(lib, tuple) and len(lib) == 2
    b = lib[1]
    assert b.max_bend_deg == pytest.approx(free["max_bend_deg"], rel=1e-12)
    path = b.path
    k = int(np.flatnonzero(path.fraction == b.at_fraction)[0])
    measured = pattern.with_coords(path.coords[k]).fold_angles[b.edge]
    assert np.degrees(abs(measured)) == pytest.approx(b.max_bend_deg, abs=1e-6)
    assert pattern.edges_assignment[b.edge] == "J"
    # every keyframe of the diagnostic run is an isometry of the sheet (triangles rigid)
    ev = pattern.edges_vertices
    L0 = np.linalg.norm(np.diff(pattern.vertices_coords[ev], axis=1)[:, 0], axis=1)
    for X in path.coords:
        L = np.linalg.norm(X[ev[:, 1]] - X[ev[:, 0]], axis=1)
        assert np.max(np.abs(L - L0) / L0) < 1e-8
    # and it ends flat
    last = pattern.with_coords(path.coords[-1]).fold_angles
    assert np.abs(last).max() < 1e-8


def test_no_diagnosis_when_the_rigid_panels_unfold(tmp_path):
    d = tmp_path / "design"
    assert cli.main(["design", "--example", "tri-tiling", "--scale", "1", "-q", "-o",
                     str(d)]) == 0
    out = tmp_path / "fold"
    assert cli.main(["fold", str(d / "pattern.fold"), "-q", "-o", str(out)]) == 0
    doc = json.loads((out / "fold.json").read_text())
    assert doc["status"] == "reached" and "panel_bending" not in doc


def test_no_diagnosis_without_joins_or_with_bending_panels(square_at_1, tmp_path):
    pattern = read_pattern(square_at_1)
    # the same sheet with its joins already free: nothing to diagnose
    said = panel_bending(pattern, options=FoldOptions(held="F"))
    assert isinstance(said, str) and "not held" in said
    # a sheet of triangles only (the joins made creases): no panel to bend
    tri = pattern.replace(edges_assignment=np.where(pattern.edges_assignment == "J", "V",
                                                    pattern.edges_assignment))
    said = panel_bending(tri)
    assert isinstance(said, str) and "triangle" in said


def test_bending_runs_keep_the_other_options(square_at_1):
    pattern = read_pattern(square_at_1)
    # unbounded, both runs take dozens of steps (83 and 38 measured): capped at 3, each
    # is cut there and says so, so neither reaches and both are tried
    runs = panel_bending(pattern, options=FoldOptions(max_steps=3))
    assert isinstance(runs, tuple) and len(runs) == 2
    assert all(r.status is FoldStatus.STEP_LIMIT and r.steps == 3 and not r.reached
               for r in runs)


def test_pipeline_fold_stage_carries_the_same_diagnosis(square_at_1, tmp_path):
    """`rigidfold pipeline` judges the fold as `fold` does (failed, infeasible) and its
    report carries the same diagnosis as `fold.json`, in the stage message too."""
    out = tmp_path / "pipe"
    assert cli.main(["pipeline", str(square_at_1), "--stages", "fold", "--no-animation",
                     "-q", "-o", str(out)]) == 3
    report = json.loads((out / "report.json").read_text())
    stage = report["stages"]["fold"]
    assert report["verdict"] == "infeasible" and stage["status"] == "failed"
    runs = stage["result"]["panel_bending"]
    assert runs == json.loads((out / "fold.json").read_text())["panel_bending"]
    assert runs[-1]["model"] == "free joins" and runs[-1]["reached"]
    assert "panels allowed to bend" in stage["message"]
    assert f"{runs[-1]['max_bend_deg']:.3g}°" in stage["message"]
    assert stage["message"].endswith("--panels triangulated creases those joins")


def _two_by_two(tmp_path, angles_deg):
    """2 x 2 squares of 50 mm (J diagonals through the centre), both midlines valleys,
    written as a flat crease pattern with the target ``angles_deg`` (horizontal line,
    vertical line)."""
    from rigidfold.foldfile import write_fold
    from rigidfold.pattern import Pattern

    xy = np.array([[x, y] for y in (0, 50, 100) for x in (0, 50, 100)], float)
    faces, assign = [], {}
    for i in range(2):
        for j in range(2):
            a, b, c, d = j * 3 + i, j * 3 + i + 1, (j + 1) * 3 + i + 1, (j + 1) * 3 + i
            if 4 in (a, c):
                faces += [[a, b, c], [a, c, d]]
                assign[(min(a, c), max(a, c))] = "J"
            else:
                faces += [[a, b, d], [b, c, d]]
                assign[(min(b, d), max(b, d))] = "J"
    lines = {(3, 4): 0, (4, 5): 0, (1, 4): 1, (4, 7): 1}
    assign.update({e: "V" for e in lines})
    p = Pattern.from_faces(xy, faces, assignment=assign)
    ang = np.zeros(p.n_edges)
    for e, which in lines.items():
        k = int(np.flatnonzero((p.edges_vertices == e).all(axis=1)
                               | (p.edges_vertices == e[::-1]).all(axis=1))[0])
        ang[k] = angles_deg[which]
    path = tmp_path / "cp.fold"
    write_fold(path, p, frame_classes=("creasePattern",), fold_angles_deg=ang)
    return path


def test_simulate_says_what_bending_panels_would_do_as_fold_does(tmp_path, capsys):
    """Four valleys at a degree-4 vertex of rigid squares cannot leave flat: `simulate`
    says incomplete (exit 3) and, as `fold` does, how far panels allowed to bend get
    (here: the stiff joins are blocked too, the free joins bend 32 deg to reach 0.61);
    the two commands report the same runs. A sheet that folds (one line only) gets no
    diagnosis."""
    pytest.importorskip("mujoco")
    cp = _two_by_two(tmp_path, (90.0, 90.0))
    rc = cli.main(["simulate", str(cp), "--thickness", "0.01mm", "--material", "steel",
                   "-o", str(tmp_path / "sim")])
    text = capsys.readouterr().out
    sim = json.loads((tmp_path / "sim" / "sim.json").read_text())
    assert rc == 3 and sim["verdict"] == "incomplete" and sim["first_clash"] is None
    assert "panels allowed to bend" in text and "sim.json: panel_bending" in text
    assert cli.main(["fold", str(cp), "-q", "-o", str(tmp_path / "fold")]) == 3
    fold = json.loads((tmp_path / "fold" / "fold.json").read_text())
    keys = ("model", "status", "reached", "final_fraction", "max_bend_deg", "edge")
    assert [{k: r[k] for k in keys} for r in sim["panel_bending"]] == \
        [{k: r[k] for k in keys} for r in fold["panel_bending"]]
    stiff, free = sim["panel_bending"]
    assert stiff["final_fraction"] == 0.0 and not free["reached"]
    assert 0.5 < free["final_fraction"] < 1.0 and free["max_bend_deg"] > 10.0

    (tmp_path / "one").mkdir()
    one = _two_by_two(tmp_path / "one", (90.0, 0.0))
    rc = cli.main(["simulate", str(one), "--thickness", "0.01mm", "--material", "steel",
                   "-q", "-o", str(tmp_path / "sim1")])
    sim1 = json.loads((tmp_path / "sim1" / "sim.json").read_text())
    assert rc == 0 and sim1["verdict"] == "feasible" and "panel_bending" not in sim1


# ============================================================================ --panels triangulated
def _pairs(pattern, edges):
    return {tuple(sorted(map(int, pattern.edges_vertices[e]))) for e in edges}


def test_triangulated_panels_crease_the_joins_the_motion_bends(square_at_1, tmp_path, capsys):
    """`fold --panels triangulated` on the square tiling at 1, which rigid panels cannot
    unfold: the joins a trial with free joins bends become M/V creases of path.fold, the
    rigid-triangle fold of that pattern reaches flat (exit 0), and what was written is
    checked on the keyframes' own coordinates: every creased join folds only to its
    letter's side, the joins left alone stay flat, every edge keeps its length; `gcode`
    of path.fold scores the creased joins and no other join."""
    from rigidfold.assignment import ZERO_TOL

    out = tmp_path / "fold"
    rc = cli.main(["fold", str(square_at_1), "--panels", "triangulated", "-o", str(out)])
    text = capsys.readouterr().out
    doc = json.loads((out / "fold.json").read_text())
    assert rc == 0 and doc["status"] == "reached" and "panel_bending" not in doc
    panels = doc["panels"]
    assert panels["model"] == "triangulated" and panels["trial"]["reached"]
    creased = panels["creased_edges"]
    assert 0 < len(creased) == panels["creased_joins"] == panels["mountains"] + \
        panels["valleys"] <= panels["joins"]
    assert f"panels triangulated: {len(creased)} of {panels['joins']} joins" in text

    design = read_pattern(square_at_1)
    folded = read_pattern(out / "path.fold")            # the start state, relabelled
    a0, a = np.asarray(design.edges_assignment), np.asarray(folded.edges_assignment)
    joins = np.flatnonzero(a0 == "J")
    assert set(np.flatnonzero(np.isin(a, ["M", "V"]) & (a0 == "J"))) == set(creased)
    assert np.array_equal(a[a0 != "J"], a0[a0 != "J"])  # nothing else relabelled
    kept = np.setdiff1d(joins, creased)
    assert np.all(a[kept] == "J")
    sign = np.where(a == "V", 1.0, np.where(a == "M", -1.0, 0.0))
    fd = read_fold(out / "path.fold")
    ev = folded.edges_vertices
    L0 = np.linalg.norm(np.diff(design.vertices_coords[ev], axis=1)[:, 0], axis=1)
    peak = 0.0
    for k in range(fd.n_frames):
        X = np.asarray(fd.frame(k)["vertices_coords"], dtype=float)
        rho = folded.with_coords(X).fold_angles          # measured from coordinates
        assert np.all(sign[creased] * rho[creased] >= -ZERO_TOL), k
        assert np.abs(rho[kept]).max(initial=0.0) < 1e-8, k
        L = np.linalg.norm(X[ev[:, 1]] - X[ev[:, 0]], axis=1)
        assert np.max(np.abs(L - L0) / L0) < 1e-9, k
        peak = max(peak, float(np.abs(rho[creased]).max()))
    assert np.degrees(peak) > 1.0                       # the creases are needed
    assert np.abs(read_pattern(out / "path.fold", frame=fd.n_frames - 1)
                  .fold_angles[folded.edges_faces[:, 1] >= 0]).max() < 1e-9   # flat

    # scored: every creased join, no join left alone (a fresh read of path.fold)
    job = tmp_path / "job"
    assert cli.main(["gcode", str(out / "path.fold"), "--machine", "laser-grbl", "-q",
                     "-o", str(job)]) == 0
    sidecar = json.loads(job.with_suffix(".json").read_text())
    scored = [e for p in sidecar["paths"] if p["kind"] == "crease" for e in p["edges"]]
    cut = read_pattern(out / "path.fold")
    assert _pairs(folded, creased) <= _pairs(cut, scored)
    assert not _pairs(folded, kept) & _pairs(cut, scored)


def test_simulate_and_fold_crease_a_folded_form_alike(square_at_1, tmp_path):
    """`simulate --panels triangulated` of a folded form creases the joins its unfolding
    bends, as `fold` does: it used to decide on the fold from flat, where rigid panels
    stop at the fold limit at 0.61, which it took for getting there ("nothing to
    crease"), so path.fold's G-code scored 34 creases the simulation never hinged. And a
    folded form's own angles are a rigid state: the rigid-panel simulation, stopping at
    the fold limit at 0.61 of them, did not reach the fold (checks.reached false)."""
    pytest.importorskip("mujoco")
    fold_out, sim_out = tmp_path / "fold", tmp_path / "sim"
    assert cli.main(["fold", str(square_at_1), "--panels", "triangulated", "-q", "-o",
                     str(fold_out)]) == 0
    cli.main(["simulate", str(square_at_1), "--thickness", "0.3mm", "--material",
              "aluminium", "--panels", "triangulated", "-q", "-o", str(sim_out)])
    fold = json.loads((fold_out / "fold.json").read_text())
    sim = json.loads((sim_out / "sim.json").read_text())
    assert sim["panels"]["model"] == "triangulated"
    assert sim["panels"]["creased_edges"] == fold["panels"]["creased_edges"]
    assert len(fold["panels"]["creased_edges"]) > 0
    rigid = tmp_path / "rigid"
    assert cli.main(["simulate", str(square_at_1), "--thickness", "0.3mm", "--material",
                     "aluminium", "-q", "-o", str(rigid)]) == 3
    doc = json.loads((rigid / "sim.json").read_text())
    assert doc["path"]["status"] == "fold limit" and doc["path"]["final_fraction"] < 0.9
    assert doc["checks"]["reached"] is False and doc["verdict"] != "feasible"


def test_crease_joins_says_why_when_there_is_nothing_to_crease(square_at_1):
    from rigidfold.bending import crease_joins

    pattern = read_pattern(square_at_1)
    tri = pattern.replace(edges_assignment=np.where(pattern.edges_assignment == "J", "V",
                                                    pattern.edges_assignment))
    said = crease_joins(tri)
    assert isinstance(said, str) and "triangle" in said
    said = crease_joins(pattern, options=FoldOptions(held="F"))
    assert isinstance(said, str) and "not held" in said


def test_simulate_with_triangulated_panels_hinges_the_creased_joins(tmp_path, capsys):
    """The 2 x 2 rigid squares with both midlines valleys cannot leave flat (above);
    with --panels triangulated, `simulate` creases the joins its trial bends and
    simulates triangles hinged there: the same creases `fold --panels triangulated`
    finds, and the sheet gets further than the rigid one (which stays at 0)."""
    pytest.importorskip("mujoco")
    cp = _two_by_two(tmp_path, (90.0, 90.0))
    rc = cli.main(["simulate", str(cp), "--thickness", "0.01mm", "--panels",
                   "triangulated", "-o", str(tmp_path / "sim")])
    text = capsys.readouterr().out
    sim = json.loads((tmp_path / "sim" / "sim.json").read_text())
    assert "panels triangulated" in text and "panel_bending" not in sim
    panels = sim["panels"]
    assert panels["model"] == "triangulated" and panels["creased_joins"] > 0
    cli.main(["fold", str(cp), "--panels", "triangulated", "-q", "-o",
              str(tmp_path / "fold")])
    fold = json.loads((tmp_path / "fold" / "fold.json").read_text())
    assert fold["panels"]["creased_edges"] == panels["creased_edges"]
    assert fold["final_fraction"] > 0.1
    assert rc in (0, 3) and (rc == 0) == (sim["verdict"] == "feasible")
    # the MuJoCo model: each creased join splits its panel in two and is one more hinge
    # (against the rigid-panel model of the same file), and the sheet gets further
    assert cli.main(["simulate", str(cp), "--thickness", "0.01mm", "-q", "-o",
                     str(tmp_path / "rigid")]) == 3
    rigid = json.loads((tmp_path / "rigid" / "sim.json").read_text())
    n = panels["creased_joins"]
    assert sim["model"]["panels"] == rigid["model"]["panels"] + n
    assert sim["model"]["creases"] == rigid["model"]["creases"] + n
    assert sim["path"]["final_fraction"] > rigid["path"]["final_fraction"] + 0.1
    # --path fixes the creases already: refused, naming the input (exit 2)
    assert cli.main(["simulate", str(cp), "--thickness", "0.01mm", "--panels",
                     "triangulated", "--path", str(tmp_path / "fold" / "path.fold"),
                     "-o", str(tmp_path / "sim2")]) == 2
    assert "--panels triangulated" in capsys.readouterr().err


@pytest.mark.slow   # 22 s; fold/simulate/gcode of triangulated panels stay fast above
def test_pipeline_with_triangulated_panels_creases_them_everywhere(tmp_path):
    """`pipeline --panels triangulated` on the square tiling at 1 (from the surface): the
    joins are creased before the crease pattern is written, so crease_pattern.svg (read
    back by the SVG reader), the fold (passed: flat, where rigid panels fail), path.fold
    and the G-code all carry the same creased joins."""
    from rigidfold.svgread import read_svg

    out = tmp_path / "pipe"
    rc = cli.main(["pipeline", "--example", "square-tiling", "--scale", "1", "--panels",
                   "triangulated", "--stages", "design,develop,fold,gcode",
                   "--no-animation", "-q", "-o", str(out)])
    report = json.loads((out / "report.json").read_text())
    stages = report["stages"]
    # (simulate not requested: no feasible verdict, exit 3; every stage run passed)
    assert rc == 3 and report["reasons"][0] == "simulate: not requested"
    assert all(stages[s]["status"] == "passed" for s in ("design", "develop", "fold",
                                                          "gcode"))
    fold = stages["fold"]
    panels = fold["result"]["panels"]
    assert fold["status"] == "passed" and panels["model"] == "triangulated"
    assert fold["message"].startswith(panels["sentence"])
    n = panels["creased_joins"]
    assert n > 0 and json.loads((out / "fold.json").read_text())["panels"] == panels
    # pattern.fold (the design with its crease pattern), path.fold, the SVG and the
    # G-code: the same creases, the joins among them
    design = read_pattern(out / "pattern.fold")
    folded = read_pattern(out / "path.fold")
    creased = panels["creased_edges"]
    assert np.array_equal(design.edges_assignment, folded.edges_assignment)
    assert np.all(np.isin(folded.edges_assignment[creased], ["M", "V"]))
    assert int((folded.edges_assignment == "J").sum()) == panels["joins"] - n
    svg = read_svg(out / "crease_pattern.svg").pattern
    mv = lambda p: int(np.isin(p.edges_assignment, ["M", "V"]).sum())   # noqa: E731
    assert mv(svg) == mv(folded)
    job = json.loads((out / "job.json").read_text())
    scored = sum(len(p["edges"]) for p in job["paths"]
                 if p["kind"] == "crease" and p["letter"] in ("M", "V"))
    assert scored == mv(folded)


def test_triangulated_panels_crease_nothing_where_rigid_panels_fold(corpus, tmp_path):
    """Origami Simulator's Miura (a real drawing; its quads split by joins) folds with
    rigid panels (dof 1): --panels triangulated creases none of its joins and gives the
    rigid fold, angle for angle. (A trial with the joins free bent 154 of its 156 joins,
    84 both ways, and held to their signs they blocked the fold at flat.)"""
    svg = corpus / "origamisimulator" / "miura-ori.svg"
    outs = {}
    for model in ("rigid", "triangulated"):
        out = tmp_path / model
        rc = cli.main(["fold", str(svg), "--panels", model, "-q", "-o", str(out)])
        outs[model] = (rc, json.loads((out / "fold.json").read_text()),
                       read_fold(out / "path.fold"))
    (rc_r, rigid, path_r), (rc_t, tri, path_t) = outs["rigid"], outs["triangulated"]
    assert rc_r == rc_t == 0 and rigid["dof"] == tri["dof"] == 1
    assert tri["panels"]["model"] == "triangulated"
    assert "rigid panels already fold it" in tri["panels"]["not_run"]
    assert path_r.n_frames == path_t.n_frames
    last = path_r.n_frames - 1
    assert np.array_equal(np.asarray(path_r.frame(last)["edges_foldAngle"]),
                          np.asarray(path_t.frame(last)["edges_foldAngle"]))


@pytest.mark.slow
def test_triangulated_panels_crease_nothing_when_the_trial_gets_no_further(corpus, tmp_path):
    """(30 s: both motions without the check run to their end.) The FOLD spec's box
    collides at its start: a free-join trial bends 7 joins by
    3e-5 deg and stays at fraction 0, so nothing is creased and `fold` reports what
    rigid panels do (the same collision, exit 3)."""
    box = corpus / "fold-spec" / "box.fold"
    docs = []
    for model in ("rigid", "triangulated"):
        out = tmp_path / model
        assert cli.main(["fold", str(box), "--panels", model, "-q", "-o", str(out)]) == 3
        docs.append(json.loads((out / "fold.json").read_text()))
    rigid, tri = docs
    assert "gets no further than rigid panels" in tri["panels"]["not_run"]
    assert tri["status"] == rigid["status"] == "collision"
    assert tri["first_collision"] == rigid["first_collision"]


def test_got_there_unfolding_means_flat_and_folding_up_allows_the_closest_state():
    """bending.got_there (fold's exit 0): unfolding, only the flat state counts — a
    developable sheet has it, so a local minimum of the distance to flat ("closest") or
    the fold limit on the way is not there; folding up, the closest state to a target
    that is no rigid state and the fold limit count, as the README says."""
    import dataclasses

    from rigidfold import motion
    from rigidfold.bending import got_there
    from test_kinematics import miura

    p = miura(3, 3)
    up = motion.fold_path(p, to=1.0, target=np.where(p.edges_assignment == "V", 2.5,
                                                     np.where(p.edges_assignment == "M",
                                                              -2.5, 0.0)), start="flat")
    down = motion.fold_path(p.with_coords(up.coords[-1]), to=0.0)
    assert down.status is FoldStatus.REACHED and got_there(down)
    for status, unfolding, folding in ((FoldStatus.CLOSEST, False, True),
                                       (FoldStatus.FOLD_LIMIT, False, True),
                                       (FoldStatus.STALLED, False, False),
                                       (FoldStatus.BLOCKED, False, False)):
        assert got_there(dataclasses.replace(down, status=status)) is unfolding, status
        assert got_there(dataclasses.replace(up, status=status)) is folding, status
