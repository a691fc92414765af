"""MuJoCo panels (sim/): issue 7's "Must hold" list with real MuJoCo.

Independent references wherever possible: body placements against
:func:`rigidfold.linkage.fold_coords`, fold angles against the kinematic path, held
torques against virtual work computed here from the loop-closure null space and
:func:`fold_coords` (no MuJoCo), thick-panel clashes against
:func:`rigidfold.clearance.thick_clashes`, plastic moments against sigma_y t² l / 4.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
import scipy.linalg as sla

mujoco = pytest.importorskip("mujoco")

from rigidfold import linkage  # noqa: E402
from rigidfold.cli.simulation import (add_simulate_arguments, cmd_simulate,  # noqa: E402
                                      parse_thickness)
from rigidfold.clearance import thick_clashes  # noqa: E402
from rigidfold.errors import InputError  # noqa: E402
from rigidfold.pattern import Pattern  # noqa: E402
from sim.dynamic import DynamicOptions, run_dynamic  # noqa: E402
from sim.kinematic import sweep  # noqa: E402
from sim.materials import MATERIALS, Sheet, material  # noqa: E402
from sim.model import ModelOptions, build_model, panels_of  # noqa: E402
from sim.paths import rigid_path  # noqa: E402
from sim.simulate import SimOptions, simulate  # noqa: E402

from test_kinematics import degree4_vertex, miura  # noqa: E402

STEEL_1MM = Sheet(1.0, material("steel"))
LOOP_REL = 1e-4          # loop error per panel size (issue 7)
TRACK_DEG = 0.1          # fold-angle tracking (issue 7)
VIRTUAL_WORK_REL = 0.01  # held torque vs virtual work (issue 7)


def scaled(p: Pattern, s: float) -> Pattern:
    return p.with_coords(p.vertices_coords * s)


def mv_target(p: Pattern, deg: float) -> np.ndarray:
    a = p.edges_assignment
    r = math.radians(deg)
    return np.where(a == "V", r, np.where(a == "M", -r, 0.0))


def vertex4() -> Pattern:
    return scaled(degree4_vertex(math.radians(70), math.radians(50)), 50.0)


def miura3(size: float = 50.0) -> Pattern:
    return scaled(miura(3, 3), size)


@pytest.fixture(scope="module")
def miura_path_120():
    p = miura3()
    return p, rigid_path(p, mv_target(p, 120), fold_limit=math.radians(120))


@pytest.fixture(scope="module")
def vertex_path_120():
    p = vertex4()
    return p, rigid_path(p, mv_target(p, 120), fold_limit=math.radians(120))


# ============================================================================ materials
def test_plastic_moment_is_sigma_t2_l_over_4():
    for m in MATERIALS.values():
        s = Sheet(0.8, m)
        # sigma_y [Pa] * t^2 [m^2] * l [m] / 4
        assert s.plastic_moment_nm(40.0) == pytest.approx(
            m.yield_stress_pa * 0.8e-3 ** 2 * 40e-3 / 4, rel=1e-12)


def test_unknown_material_lists_the_known_ones():
    with pytest.raises(InputError) as err:
        material("unobtainium")
    for name in MATERIALS:
        assert name in str(err.value)
    assert material("Aluminum").name == "aluminium"


@pytest.mark.parametrize("text, mm", [("0.5mm", 0.5), ("1 mm", 1.0), ("0.5", 0.5),
                                      ("0.1cm", 1.0), (" 2e-1 mm ", 0.2)])
def test_thickness_units(text, mm):
    assert parse_thickness(text) == pytest.approx(mm)


@pytest.mark.parametrize("text", ["0", "-1mm", "abc", "1 furlong", "nan"])
def test_bad_thickness_is_an_input_error(text):
    with pytest.raises(InputError):
        parse_thickness(text)
    with pytest.raises(InputError):
        Sheet(float("nan") if text == "nan" else -1.0, material("steel"))


# ============================================================================ the model
def test_degree4_model_structure():
    p = vertex4()
    sm = build_model(p, STEEL_1MM)
    m = sm.model
    assert sm.n_panels == 4 and m.nbody == 5                # world + one per panel
    assert m.njnt == 3                                      # spanning tree: P - 1 hinges
    assert sm.connects.shape == (2, 4) and m.neq == 2       # one loop crease, 2 connects
    # excluded pairs: exactly the 4 crease-sharing pairs
    assert m.nexclude == 4
    # every panel's mass is density * area * t (MuJoCo stores mesh vertices as float32)
    areas = np.bincount(sm.faces_panel, weights=p.face_areas)
    np.testing.assert_allclose(m.body_mass[sm.panel_body],
                               7850.0 * areas * 1e-6 * 1e-3, rtol=1e-6)


def test_miura_panels_join_the_j_triangles():
    p = miura(3, 3)
    n, faces_panel = panels_of(p)
    assert n == 9 and np.all(np.bincount(faces_panel) == 2)


def test_body_poses_place_every_vertex_where_kinematics_does(miura_path_120):
    """Conventions (mid-plane hinges, +qpos = valley, tree, root) checked at once: the
    MuJoCo bodies put every vertex where fold_coords puts it, for folded states."""
    p, path = miura_path_120
    sm = build_model(p, STEEL_1MM)
    d = mujoco.MjData(sm.model)
    root_face = int(np.flatnonzero(sm.faces_panel == sm.info["root_panel"])[0])
    for k in (path.n_samples // 3, path.n_samples - 1):
        rho = path.fold_angles[k]
        d.qpos[:] = sm.qpos(rho)
        mujoco.mj_kinematics(sm.model, d)
        X = linkage.fold_coords(p, rho, root_face=root_face)
        body = sm.panel_body[sm.faces_panel]
        R = d.xmat.reshape(-1, 3, 3)[body]
        flat = p.vertices_coords[p.faces_vertices] * 1e-3
        placed = (np.einsum("fij,fkj->fki", R, flat) + d.xpos[body][:, None]) * 1e3
        np.testing.assert_allclose(placed, X[p.faces_vertices], atol=1e-9)
        # and the fold angles read back from the body rotations are the path's
        np.testing.assert_allclose(sm.crease_angles(d.xmat), rho[sm.creases], atol=1e-12)


def test_valley_lifts_the_left_face_to_the_front():
    sq = Pattern.from_faces([[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 1, 2], [0, 2, 3]],
                            assignment={(0, 2): "V"})
    sm = build_model(sq, Sheet(0.1, material("paper")))
    d = mujoco.MjData(sm.model)
    d.qpos[:] = 0.5
    mujoco.mj_kinematics(sm.model, d)
    child = sm.panel_body[[b for b in range(2) if sm.panel_parent[b] >= 0][0]]
    # the child's far vertex (not on the crease) moved to z > 0
    face = int(np.flatnonzero(sm.panel_body[sm.faces_panel] == child)[0])
    v = [x for x in sq.faces_vertices[face] if x not in (0, 2)][0]
    z = (d.xmat[child].reshape(3, 3) @ (sq.vertices_coords[v] * 1e-3) + d.xpos[child])[2]
    assert z > 0 and sm.crease_angles(d.xmat)[0] == pytest.approx(0.5, abs=1e-12)


def _corpus_patterns(corpus, names):
    from rigidfold.svgread import read_svg

    return [(n, read_svg(corpus / "origamisimulator" / n).pattern) for n in names]


def _steps_one_second_cleanly(name: str, p: Pattern, sheet: Sheet) -> None:
    sm = build_model(p, sheet)
    m = sm.model
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d, nstep=int(round(1.0 / m.opt.timestep)))
    assert d.time == pytest.approx(1.0), name
    warnings = {i: d.warning[i].number for i in range(len(d.warning)) if d.warning[i].number}
    assert not warnings, (name, warnings)
    assert np.all(np.isfinite(d.qpos)), name
    # a clean MJCF round trip
    m2 = mujoco.MjModel.from_xml_string(sm.to_xml())
    assert (m2.nbody, m2.njnt, m2.neq, m2.ngeom) == (m.nbody, m.njnt, m.neq, m.ngeom), name


def test_every_model_compiles_and_steps_one_second_without_warnings(corpus):
    """Bundled examples (degree-4 vertex, Miura, a solved design's crease pattern, the
    small corpus drawings and the 156-panel Miura drawing), default model (gravity,
    plastic creases, capped insets), 1 s of simulated time; steel and card alternate."""
    from rigidfold.develop import develop
    from rigidfold.examples import example
    from rigidfold.solve import solve
    from rigidfold.tessellate import tessellate

    cp = develop(solve(tessellate(example("dome:n=2"), scale=0.8)).pattern).pattern
    models = [("vertex", vertex4()), ("miura", miura3()), ("dome:n=2", cp),
              *_corpus_patterns(corpus, ("simpleVertex.svg", "singlesquaretwist.svg",
                                         "squareBase.svg", "waterbombBase.svg",
                                         "miura-ori.svg"))]
    sheets = (STEEL_1MM, Sheet(0.3, material("card")), Sheet(0.5, material("aluminium")))
    for i, (name, p) in enumerate(models):
        _steps_one_second_cleanly(name, p, sheets[i % len(sheets)])


@pytest.mark.slow
def test_the_large_corpus_models_step_one_second_without_warnings(corpus):
    """The 330- and 718-panel waterbombs (about 25 s)."""
    for name, p in _corpus_patterns(corpus, ("waterbomb.svg", "huffmanWaterbomb.svg")):
        _steps_one_second_cleanly(name, p, STEEL_1MM)


# ============================================================================ loops, tracking
@pytest.mark.parametrize("which", ["vertex", "miura"])
def test_loops_close_while_folding_to_120_kinematic(which, miura_path_120, vertex_path_120):
    p, path = miura_path_120 if which == "miura" else vertex_path_120
    sm = build_model(p, STEEL_1MM, rho_max=np.abs(path.fold_angles).max(axis=0))
    sw = sweep(sm, path)
    # the path stops within FoldOptions.limit_tol (1e-3 rad) of the fold limit
    assert np.degrees(np.abs(path.fold_angles[-1]).max()) == pytest.approx(120, abs=0.06)
    assert sw.loop_error_mm.max() < LOOP_REL * sm.panel_size_mm.min()
    assert sw.angle_error.max() < 1e-9
    assert sw.first_clash is None


@pytest.mark.parametrize("which", ["vertex", "miura"])
def test_driven_along_the_path_loops_close_and_angles_track(which, miura_path_120,
                                                            vertex_path_120):
    """Servos on the tree creases follow the kinematic path (gravity and plastic creases
    on): every crease — driven or not — within 0.1° of rigidfold.motion's path at every
    record, loops within 1e-4 of the panel size."""
    p, path = miura_path_120 if which == "miura" else vertex_path_120
    run = run_dynamic(p, STEEL_1MM, path, options=DynamicOptions(duration=1.0, hold=0.2))
    size = run.model.panel_size_mm.min()
    assert run.loop_error_mm.max() < LOOP_REL * size
    assert run.tracking_error_deg.max() < TRACK_DEG
    assert run.final_error_deg < TRACK_DEG
    assert not run.warnings and not run.saturated.any()
    # the sheet really got there
    assert np.degrees(np.abs(run.fold_angles[-1]).max()) == pytest.approx(120, abs=TRACK_DEG)


def _virtual_work_torque(p: Pattern, sm, rho: np.ndarray, dof_edge: int,
                         springs: bool) -> float:
    """Quasi-static torque on the DOF crease from virtual work, without MuJoCo:
    tau = sum_e M_p,e sign(rho_e) drho_e/dtheta + g sum_f m_f dz_f/dtheta, the tangent
    from the loop-closure null space (one DOF), the heights from fold_coords about the
    model's root panel, panel masses density * area * t at the triangles' centroids."""
    L = linkage.linkage(p, held="JF")
    _, C, _ = L.evaluate(rho)
    N = sla.null_space(C.toarray(), rcond=1e-8)
    assert N.shape[1] == 1
    t = np.zeros(p.n_edges)
    t[L.free_edges] = N[:, 0] / N[L.columns[dof_edge], 0]
    tau = 0.0
    if springs:
        Mp = np.zeros(p.n_edges)
        Mp[sm.creases] = sm.creases_plastic_moment
        tau += float(np.sum(Mp * np.sign(rho) * t))
    root_face = int(np.flatnonzero(sm.faces_panel == sm.info["root_panel"])[0])
    mass = sm.sheet.material.density_kg_m3 * p.face_areas * 1e-6 * sm.sheet.thickness_m

    def potential(r):
        X = linkage.fold_coords(p, r, root_face=root_face)
        return 9.81 * float(np.sum(mass * X[p.faces_vertices][:, :, 2].mean(axis=1) * 1e-3))

    h = 1e-5
    return tau + (potential(rho + h * t) - potential(rho - h * t)) / (2 * h)


@pytest.mark.parametrize("drive, springs", [("all", True), ("dof", False)])
def test_held_torque_matches_virtual_work(miura_path_120, drive, springs):
    """Held quasi-statically at a folded state: the servos' torque on the DOF (their
    virtual work when every tree crease is driven; the one servo's torque when one per
    DOF is) equals virtual work of the plastic crease moments and gravity within 1 %."""
    p, path = miura_path_120
    end = path.n_samples * 2 // 3
    run = run_dynamic(p, STEEL_1MM, path, model_options=ModelOptions(springs=springs),
                      options=DynamicOptions(duration=1.0, hold=0.5, end_sample=end,
                                             drive=drive, loop_springs=springs))
    assert run.dof_edges.size == 1
    predicted = _virtual_work_torque(p, run.model, path.fold_angles[end],
                                     int(run.dof_edges[0]), springs)
    assert abs(predicted) > 0
    assert run.held_dof_torque[0] == pytest.approx(predicted, rel=VIRTUAL_WORK_REL)
    if drive == "dof":
        assert run.held_dof_torque[0] == pytest.approx(run.actuator_torque[-1, 0], rel=1e-9)


# ============================================================================ thickness
@pytest.fixture(scope="module")
def miura_path_175():
    p = miura3(size=20.0)
    return p, rigid_path(p, mv_target(p, 175), fold_limit=math.radians(175))


def _shared_vertices(p: Pattern, faces_panel, a: int, b: int) -> int:
    va = set(p.faces_vertices[faces_panel == a].ravel().tolist())
    vb = set(p.faces_vertices[faces_panel == b].ravel().tolist())
    return len(va & vb)


def test_thickness_makes_the_first_clash_come_earlier(miura_path_175):
    """The Miura folds to 175° at (nearly) zero thickness; 1 mm panels clash before the
    end and 2 mm ones earlier still; the first clash is between panels that share only
    a vertex (crease neighbours are hinged, not clashing), our own thick-panel test
    (clearance.thick_clashes) finds those panels clashing at that state too, and the
    dynamic mode finds its first clash at the same place on the path, between panels the
    kinematic sweep reports clashing there."""
    from rigidfold.intersect import find_intersections

    p, path = miura_path_175
    assert np.degrees(np.abs(path.fold_angles[-1]).max()) == pytest.approx(175, abs=0.06)
    for k in range(0, path.n_samples, 5):       # zero thickness: nothing penetrates
        assert not find_intersections(linkage.fold_coords(p, path.fold_angles[k]),
                                      p.faces_vertices).collides, k
    thin, _, _ = simulate(p, Sheet(0.01, material("steel")), path=path)
    assert thin.first_clash is None and thin.success
    res = {}
    for t in (1.0, 2.0):
        r, sm, run = simulate(p, Sheet(t, material("steel")), path=path)
        assert not r.success and r.first_clash is not None
        a, b = r.first_clash["panels"]
        assert _shared_vertices(p, sm.faces_panel, a, b) == 1
        k = r.first_clash["sample"]
        root_face = int(np.flatnonzero(sm.faces_panel == sm.info["root_panel"])[0])
        X = linkage.fold_coords(p, path.fold_angles[k], root_face=root_face)
        ours = {tuple(sorted((int(sm.faces_panel[i]), int(sm.faces_panel[j]))))
                for i, j in thick_clashes(X, p.faces_vertices, t).pairs}
        assert (a, b) in ours
        res[t] = (r, sm)
    assert res[2.0][0].first_clash_fraction < res[1.0][0].first_clash_fraction < 1.0
    # dynamic mode agrees on where
    for t in (1.0, 2.0):
        kin, sm = res[t]
        dyn, _, drun = simulate(p, Sheet(t, material("steel")), path=path,
                                options=SimOptions(mode="dynamic",
                                                   dynamic=DynamicOptions(duration=1.0)))
        assert dyn.first_clash is not None
        assert dyn.first_clash_fraction == pytest.approx(kin.first_clash_fraction, abs=0.01)
        # the kinematic sweep's clashing pairs at the dynamic clash's path state
        k = int(np.argmin(np.abs(path.fraction - dyn.first_clash_fraction)))
        from sim.kinematic import _Probe, _clash_at

        here = _clash_at(_Probe(sm), path.fold_angles[min(k + 1, path.n_samples - 1)],
                         0.01 * t)
        assert here is not None and dyn.first_clash["panels"] in here["pairs"]


# ============================================================================ end to end
def main(argv: list[str]) -> int:
    """``rigidfold simulate ARGV`` in this process (the CLI's own error handling)."""
    from rigidfold.cli import main as rigidfold_main

    return rigidfold_main(["simulate", *argv])


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="rigidfold simulate")
    add_simulate_arguments(p)
    return p


@pytest.fixture(scope="module")
def resch(tmp_path_factory):
    """A solved Resch-type design written by `rigidfold design` (in-process)."""
    from rigidfold.cli import main as rigidfold_main

    out = tmp_path_factory.mktemp("resch")
    rc = rigidfold_main(["design", "--example", "dome:n=2", "--scale", "0.8",
                         "--fold-limit", "170deg", "-o", str(out), "-q"])
    assert rc == 0
    return out / "pattern.fold"


def test_resch_design_builds_simulates_and_gets_a_verdict(resch, tmp_path):
    args = _parser().parse_args([str(resch), "--thickness", "0.5mm", "--material", "steel",
                                 "-o", str(tmp_path), "-q"])
    rc = cmd_simulate(args)
    rep = json.loads((tmp_path / "sim.json").read_text())
    assert rc == (0 if rep["verdict"] == "feasible" else 3)
    assert rep["verdict"] in ("feasible", "infeasible") and rep["reasons"]
    assert rep["max_loop_error_mm"] < LOOP_REL * rep["model"]["panel_size_mm"]["min"]
    assert "first_clash_fraction" in rep
    assert (rep["first_clash_fraction"] is None) == (rep["first_clash"] is None)
    assert len(rep["steps"]) == rep["path"]["samples"]
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "model.xml"))
    assert m.nbody == rep["model"]["bodies"]
    assert (tmp_path / "sim.gif").read_bytes()[:4] == b"GIF8"
    assert not list(tmp_path.glob(".*.tmp*"))          # atomic writes left nothing behind


def test_svg_input_dynamic_end_to_end(corpus, tmp_path):
    svg = corpus / "origamisimulator" / "simpleVertex.svg"
    rc = main([str(svg), "--thickness", "1 mm", "--mode", "dynamic", "--duration", "0.5",
               "-o", str(tmp_path), "-q"])
    rep = json.loads((tmp_path / "sim.json").read_text())
    assert rc in (0, 3) and rep["mode"] == "dynamic"
    assert rep["tracking"]["final_deg"] >= 0 and rep["torques"]["creases"]
    for c in rep["torques"]["creases"]:
        assert c["plastic_moment_nm"] == pytest.approx(250e6 * 1e-6 * c["length_mm"] * 1e-3 / 4)


# ============================================================================ bad input
def _empty_fold(path):
    path.write_text(json.dumps({"file_spec": 1.1, "vertices_coords": [[0, 0], [1, 0], [0, 1]],
                                "faces_vertices": [], "edges_vertices": []}))


@pytest.mark.parametrize("case", ["no faces", "thickness 0", "negative thickness",
                                  "unknown material", "missing file", "garbage file"])
def test_bad_input_exits_2_with_one_line(case, tmp_path, capsys, corpus):
    good = str(corpus / "origamisimulator" / "simpleVertex.svg")
    argv = [good, "--thickness", "1mm"]
    name = good
    if case == "no faces":
        f = tmp_path / "empty.fold"
        _empty_fold(f)
        argv, name = [str(f), "--thickness", "1mm"], str(f)
    elif case == "thickness 0":
        argv = [good, "--thickness", "0"]
        name = "thickness"
    elif case == "negative thickness":
        argv = [good, "--thickness=-1mm"]
        name = "thickness"
    elif case == "unknown material":
        argv = [good, "--thickness", "1mm", "--material", "unobtainium"]
        name = "unobtainium"
    elif case == "missing file":
        argv, name = [str(tmp_path / "nope.fold"), "--thickness", "1mm"], "nope.fold"
    elif case == "garbage file":
        f = tmp_path / "bad.fold"
        f.write_text("{ not json")
        argv, name = [str(f), "--thickness", "1mm"], str(f)
    rc = main(argv + ["-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and "Traceback" not in err
    assert not (tmp_path / "out" / "sim.json").exists()


# ============================================================================ units
IN_MM = 25.4     # mm per inch (FOLD's "in"); cm: 10 mm


def _diagonal_in(corpus, tmp_path, unit: str | None):
    from conftest import diagonal_with_unit

    return diagonal_with_unit(tmp_path, unit)


def _simulated(src, out, *extra: str) -> dict:
    assert main([str(src), "--thickness", "0.5mm", *extra, "-o", str(out), "-q"]) == 0
    return json.loads((out / "sim.json").read_text())["model"]


def test_the_files_unit_sizes_the_simulated_sheet(corpus, tmp_path):
    """The same 1 × 1 diagonal fold in mm, cm and in: every length of the model scales
    by the unit (panel diameters are the square's diagonal, sqrt(2) units), the mass by
    its square (a prism of the same 0.5 mm thickness), as `gcode` cuts the sheet."""
    mm = _simulated(_diagonal_in(corpus, tmp_path, "mm"), tmp_path / "mm")
    assert mm["sheet_size_mm"] == pytest.approx([1.0, 1.0], rel=1e-12)
    assert mm["panel_size_mm"]["min"] == pytest.approx(math.sqrt(2), rel=1e-12)
    # steel 7850 kg/m³, the 1 mm² square 0.5 mm thick
    assert mm["mass_kg"] == pytest.approx(7850 * 1e-6 * 0.5e-3, rel=1e-6)
    for unit, s in (("in", IN_MM), ("cm", 10.0)):
        got = _simulated(_diagonal_in(corpus, tmp_path, unit), tmp_path / unit)
        assert got["sheet_size_mm"] == pytest.approx([s, s], rel=1e-12), unit
        for k in ("min", "median"):
            assert got["panel_size_mm"][k] == pytest.approx(s * mm["panel_size_mm"][k],
                                                            rel=1e-12), unit
        # MuJoCo holds mesh vertices in float32: masses agree to its 1e-7, not to 1e-12
        assert got["mass_kg"] == pytest.approx(s * s * mm["mass_kg"], rel=1e-6), unit
        # folded flat (180°), the crease's inset (t/2) tan(rho_max/2) is capped at
        # inset_cap × the triangle's inradius on every sheet: it scales with the sheet
        assert got["capped_insets"] == mm["capped_insets"] == 1
        for k in ("min", "max"):
            assert got["inset_mm"][k] == pytest.approx(s * mm["inset_mm"][k], rel=1e-12)


def test_a_unitless_file_is_refused_unless_scaled(corpus, tmp_path, capsys):
    """No frame_unit: the size in mm is unknown, so simulate refuses it (exit 2, one
    line naming the file and --scale-mm, nothing written) as gcode does; --scale-mm 25.4
    gives the inch file's model, and a --scale-mm that contradicts a file's unit is
    refused."""
    src = _diagonal_in(corpus, tmp_path, None)
    out = tmp_path / "out"
    assert main([str(src), "--thickness", "0.5mm", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(src) in lines[0] and "--scale-mm" in lines[0], err
    assert "'unit'" in lines[0] and "Traceback" not in err
    assert not out.exists()
    scaled_ = _simulated(src, tmp_path / "scaled", "--scale-mm", str(IN_MM))
    inch = _simulated(_diagonal_in(corpus, tmp_path, "in"), tmp_path / "in")
    for k in ("sheet_size_mm", "panel_size_mm", "mass_kg", "inset_mm"):
        assert scaled_[k] == inch[k], k
    assert main([str(_diagonal_in(corpus, tmp_path, "in")), "--thickness", "0.5mm",
                 "--scale-mm", "10", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "contradicts" in err and "diagonal_in.fold" in err and not out.exists()


def test_an_svg_is_simulated_at_its_drawn_size(corpus, tmp_path):
    """SVGs are read in mm (width/height units): the 1 in square drawn with a valley
    diagonal gives the inch FOLD file's sheet."""
    f = tmp_path / "diagonal.svg"
    f.write_text('<svg xmlns="http://www.w3.org/2000/svg" width="1in" height="1in" '
                 'viewBox="0 0 1 1">'
                 + "".join(f'<line x1="{a}" y1="{b}" x2="{c}" y2="{d}" stroke="#000000"/>'
                           for a, b, c, d in ((0, 0, 1, 0), (1, 0, 1, 1), (1, 1, 0, 1),
                                              (0, 1, 0, 0)))
                 + '<line x1="0" y1="1" x2="1" y2="0" stroke="#0000ff" opacity="1"/></svg>')
    svg = _simulated(f, tmp_path / "svg")
    inch = _simulated(_diagonal_in(corpus, tmp_path, "in"), tmp_path / "in")
    assert svg["sheet_size_mm"] == pytest.approx([IN_MM, IN_MM], rel=1e-9)
    assert svg["mass_kg"] == pytest.approx(inch["mass_kg"], rel=1e-6)
    assert svg["panel_size_mm"]["min"] == pytest.approx(inch["panel_size_mm"]["min"],
                                                        rel=1e-9)


def test_without_mujoco_the_command_names_the_extra(tmp_path, corpus):
    from conftest import run_without

    svg = corpus / "origamisimulator" / "simpleVertex.svg"
    r = run_without(("mujoco",), f"""
        import sys
        import sim
        from rigidfold.cli import main
        sys.exit(main(['simulate', {str(svg)!r}, '--thickness', '1mm', '-o',
                       {str(tmp_path)!r}]))
        """)
    assert r.returncode == 2
    assert "pip install 'rigidfold[sim]'" in r.stderr and "Traceback" not in r.stderr


def test_a_path_from_rigidfold_fold_is_followed(resch, tmp_path):
    """`rigidfold fold` unfolds the design; `simulate --path` sweeps those keyframes (in
    their order: folded at 0, flat at 1) and their loops close in the model."""
    from rigidfold.cli import main as rigidfold_main

    assert rigidfold_main(["fold", str(resch), "-o", str(tmp_path / "fold"), "-q"]) == 0
    rc = main([str(resch), "--thickness", "0.5mm", "--path", str(tmp_path / "fold" / "path.fold"),
               "-o", str(tmp_path), "-q"])
    rep = json.loads((tmp_path / "sim.json").read_text())
    assert rc in (0, 3) and rep["path"]["status"] == "file"
    assert rep["steps"][0]["fraction"] == 0.0 and rep["steps"][-1]["fraction"] == 1.0
    assert rep["steps"][0]["max_fold_angle_deg"] > 90 > rep["steps"][-1]["max_fold_angle_deg"]
    assert rep["max_loop_error_mm"] < LOOP_REL * rep["model"]["panel_size_mm"]["min"]


@pytest.mark.slow
def test_the_issue_example_dome_design(tmp_path):
    """`rigidfold design --example dome:n=6 --scale 0.8 --fold-limit 170deg`, then
    `rigidfold simulate ... --thickness 0.5mm --material steel` (828 panels, ~10 s)."""
    from rigidfold.cli import main as rigidfold_main

    assert rigidfold_main(["design", "--example", "dome:n=6", "--scale", "0.8",
                           "--fold-limit", "170deg", "-o", str(tmp_path), "-q"]) == 0
    rc = main([str(tmp_path / "pattern.fold"), "--thickness", "0.5mm", "--material", "steel",
               "-o", str(tmp_path), "-q"])
    rep = json.loads((tmp_path / "sim.json").read_text())
    assert rc == (0 if rep["verdict"] == "feasible" else 3) and rep["reasons"]
    assert rep["max_loop_error_mm"] < LOOP_REL * rep["model"]["panel_size_mm"]["min"]
    if rep["first_clash"] is not None:
        assert rep["reasons"][0].startswith("clash: panels")


# ============================================================================ vertex reliefs
from rigidfold.cli.simulation import parse_length  # noqa: E402
from sim.kinematic import diagnose_clash, pair_penetration_mm  # noqa: E402
from sim.model import CollisionPiece, relieve  # noqa: E402
from sim.paths import SimPath  # noqa: E402


def _area(P: np.ndarray) -> float:
    x, y = P[:, 0], P[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def _inside(P: np.ndarray, pts: np.ndarray, tol: float) -> np.ndarray:
    """Points inside (or within tol of) a convex CCW polygon."""
    e = np.roll(P, -1, axis=0) - P
    n = np.stack([-e[:, 1], e[:, 0]], axis=1) / np.linalg.norm(e, axis=1)[:, None]
    return np.all(pts @ n.T - np.einsum("kj,kj->k", n, P)[None] >= -tol, axis=1)


def _check_relief(piece: CollisionPiece, X2: np.ndarray, r: float, relieved: np.ndarray,
                  cap: float = 0.4) -> tuple[list, list]:
    """The invariants of a relieved piece: convex CCW pieces with disjoint interiors
    inside the original; every corner >= r from every relieved vertex of the piece
    (unless reported capped); only points inside the discs removed (conservative)."""
    polys, done, capped = relieve(piece, X2, r, relieved, cap)
    Q = piece.polygon
    scale = float(np.ptp(Q, axis=0).max())
    tol = 1e-9 * scale
    verts = [int(v) for v in piece.corner_vertex if v >= 0 and relieved[v]] + \
        [v for _, v in piece.side_vertices if relieved[v]]
    for P in polys:
        assert _area(P) > 0                                   # CCW, not degenerate
        e = np.roll(P, -1, axis=0) - P
        assert np.all(e[:, 0] * np.roll(e, -1, axis=0)[:, 1]
                      - e[:, 1] * np.roll(e, -1, axis=0)[:, 0] >= -tol * scale)   # convex
        assert np.all(_inside(Q, P, tol))                    # inside the original
        for v in verts:
            if v not in capped:
                assert np.linalg.norm(P - X2[v], axis=1).min() >= r - tol, (v, r)
    assert sum(_area(P) for P in polys) <= _area(Q) + tol * scale
    # conservative: sample the original; a point outside every disc is still material
    rng = np.random.default_rng(7)
    w = rng.dirichlet(np.ones(len(Q)), size=4000)
    pts = w @ Q
    far = np.all(np.linalg.norm(pts[:, None] - X2[verts][None], axis=2) > r + tol, axis=1) \
        if verts else np.ones(len(pts), bool)
    kept = np.zeros(len(pts), bool)
    for P in polys:
        kept |= _inside(P, pts, tol)
    assert np.all(kept[far])
    return done, capped


def test_relief_chamfers_stay_inside_and_clear_of_the_vertices():
    """Geometric invariant on every collision polygon of a real model (the 10 mm degree-4
    vertex, 1 mm sheet, several radii) and on a synthetic square with a straight-angle
    vertex inside a side and a side shorter than the relief (capped, and reported)."""
    p = scaled(degree4_vertex(math.radians(70), math.radians(50)), 10.0)
    sm = build_model(p, STEEL_1MM)
    X2 = p.vertices_coords[:, :2]
    assert sm.relieved_vertices.tolist() == [True] * 5      # every vertex is in 2+ panels
    for r in (0.5, 2.0, 3.0, 6.0):
        for pcs in sm.collision_pieces:
            for pc in pcs:
                _check_relief(pc, X2, r, sm.relieved_vertices)
    # synthetic: unit square 0-1-2-3 with vertex 4 inside the bottom side (merged away)
    X2 = np.array([[0, 0], [10, 0], [10, 10], [0, 10], [4, 0], [0, 1]], dtype=float)
    piece = CollisionPiece(np.array([[0, 0], [10, 0], [10, 10], [0, 10]], float),
                           np.array([0, 1, 2, 3]), ((0, 4),))
    relieved = np.array([True, True, False, True, True, False])
    done, capped = _check_relief(piece, X2, 1.5, relieved)
    assert done == [0, 1, 3, 4] and capped == []
    polys, _, _ = relieve(piece, X2, 1.5, relieved)
    assert len(polys) == 2                                   # split at the side vertex
    # a short side (0 -> 5 is 1 mm) takes a chamfer of at most cap × its length
    tri = CollisionPiece(np.array([[0, 0], [10, 0], [0, 1]], float), np.array([0, 1, 5]))
    done, capped = _check_relief(tri, X2, 1.5, np.ones(6, bool))
    assert 0 in capped and 5 in capped
    # no relief: the polygon itself
    same, _, _ = relieve(tri, X2, 0.0, np.ones(6, bool))
    assert len(same) == 1 and np.array_equal(same[0], tri.polygon)


@pytest.fixture(scope="module")
def vertex_clash():
    """The 10 mm degree-4 vertex of a 1 mm steel sheet folded towards 170°: its
    opposite panels (sharing only the centre vertex) clash; the path up to the bisected
    clash state, and the clash."""
    p = scaled(degree4_vertex(math.radians(70), math.radians(50)), 10.0)
    path = rigid_path(p, mv_target(p, 170), fold_limit=math.radians(170))
    sm = build_model(p, STEEL_1MM, rho_max=np.abs(path.fold_angles).max(axis=0))
    c = sweep(sm, path).first_clash
    assert c is not None
    k = c["sample"]
    s = (c["fraction"] - path.fraction[k - 1]) / (path.fraction[k] - path.fraction[k - 1])
    rho = np.vstack([path.fold_angles[:k], (1 - s) * path.fold_angles[k - 1]
                     + s * path.fold_angles[k]])
    frac = np.r_[path.fraction[:k], c["fraction"]]
    upto = SimPath(rho, frac, np.zeros(k + 1), "test", "reached", "up to the clash")
    return p, path, upto, c


def _first_clash(p, path, relief):
    sm = build_model(p, STEEL_1MM, rho_max=np.abs(path.fold_angles).max(axis=0),
                     options=ModelOptions(vertex_relief_mm=relief))
    return sweep(sm, path).first_clash


def test_a_vertex_relief_wider_than_the_contact_separates_a_vertex_only_clash(vertex_clash):
    """Without relief the opposite panels clash near the shared vertex; a relief wider
    than the contact's distance from it separates them on the path up to that state, a
    narrower one does not (the same pair clashes again); and the diagnosis' radius,
    measured from the clash to the end of the path, is the one the full model agrees
    with on the whole path (within ±3 %)."""
    p, path, upto, c = vertex_clash
    pair = sorted(c["panels"])
    assert c["shared"] == "vertex" and c["shared_vertices"] == [0] and c["vertex"] == 0
    assert 0 < c["vertex_radius_mm"] <= c["vertex_distance_mm"]
    clears = c["relief_clears_mm"]
    assert clears is not None and c["suggested_relief_mm"] >= 1.1 * clears
    assert _first_clash(p, upto, 0.0) is not None                      # as found
    assert _first_clash(p, upto, 1.2 * c["vertex_distance_mm"]) is None
    assert _first_clash(p, upto, c["suggested_relief_mm"]) is None
    again = _first_clash(p, upto, 0.5 * c["vertex_radius_mm"])
    assert again is not None and sorted(again["panels"]) == pair
    assert c["relief_states"] == path.n_samples - c["sample"] + 1
    assert _first_clash(p, upto, 1.03 * clears) is None
    assert _first_clash(p, path, 1.03 * clears) is None
    below = _first_clash(p, path, 0.97 * clears)
    assert below is not None and pair in [sorted(q) for q in below["pairs"]]


def test_the_clash_reason_names_the_vertex_and_the_relief(vertex_clash):
    p, path, _, c = vertex_clash
    res, sm, _ = simulate(p, STEEL_1MM, path=path)
    why = res.reasons[0]
    assert why.startswith("clash: panels") and not res.success
    assert f"share only vertex {c['vertex']}" in why and "--vertex-relief" in why
    assert f"{c['suggested_relief_mm']:g} mm" in why
    # with a relief the reason says so, and the relief is reported
    res, sm, _ = simulate(p, STEEL_1MM, path=path,
                          options=SimOptions(model=ModelOptions(vertex_relief_mm=1.0)))
    assert "with 1 mm vertex reliefs" in res.reasons[0]
    assert any(r.startswith("relief: 1 mm vertex reliefs chamfer") for r in res.reasons)
    assert res.sheet["vertex_relief_mm"] == 1.0 and res.model["vertex_relief_mm"] == 1.0
    # the pair's measured penetration at the clash state, relieved by the diagnosis'
    # radius, is within the tolerance; without the relief it is not
    sw = sweep(sm, path)
    d = mujoco.MjData(sm.model)
    d.qpos[:] = sm.qpos(path.fold_angles[sw.first_clash["sample"]])
    mujoco.mj_kinematics(sm.model, d)
    assert pair_penetration_mm(sm, sw.first_clash["panels"], 0.0, d.xpos, d.xmat) > 0.01
    again = diagnose_clash(sm, sw.first_clash["panels"], sw.first_clash["position_mm"],
                           d.xpos, d.xmat, 0.01)
    assert pair_penetration_mm(sm, sw.first_clash["panels"], again["relief_clears_mm"],
                               d.xpos, d.xmat) <= 0.01


def test_a_clash_the_two_panel_re_test_does_not_reproduce_suggests_no_relief(vertex_clash):
    """The diagnosis re-tests the clashing pair alone. At a pose where the two panels are
    clear (the flat start of the same path) it says the clash is not confirmed, measures
    no relief and suggests none; the reason says so, never "a relief of about 0 mm". At
    the real clash state the same call confirms it and suggests a positive relief."""
    from sim.simulate import _clash_reason

    p, path, _, c = vertex_clash
    sm = build_model(p, STEEL_1MM, rho_max=np.abs(path.fold_angles).max(axis=0))
    d = mujoco.MjData(sm.model)
    poses = {}
    for name, k in (("flat", 0), ("clash", c["sample"])):
        d.qpos[:] = sm.qpos(path.fold_angles[k])
        mujoco.mj_kinematics(sm.model, d)
        poses[name] = (np.array(d.xpos), np.array(d.xmat))
    X, R = poses["flat"]
    assert pair_penetration_mm(sm, c["panels"], 0.0, X, R) == 0.0       # clear there
    flat = diagnose_clash(sm, c["panels"], c["position_mm"], X, R, 0.01)
    assert flat["shared"] == "vertex" and flat["confirmed"] is False
    assert flat["suggested_relief_mm"] is None and flat["relief_clears_mm"] is None
    why = _clash_reason({**c, **flat}, 1.0)
    assert "not confirmed" in why and "about" not in why and "--vertex-relief" not in why
    X, R = poses["clash"]
    real = diagnose_clash(sm, c["panels"], c["position_mm"], X, R, 0.01)
    assert real["confirmed"] is True and real["suggested_relief_mm"] > 0
    assert "--vertex-relief" in _clash_reason({**c, **real}, 1.0)


def test_relief_cuts_the_mass_too():
    """The mass prisms carry the same chamfers: a relieved panel weighs density × its
    chamfered area × t; no relief gives exactly the unrelieved model."""
    p = vertex4()
    plain = build_model(p, STEEL_1MM)
    cut = build_model(p, STEEL_1MM, options=ModelOptions(vertex_relief_mm=2.0))
    m0, m1 = plain.model.body_mass[plain.panel_body], cut.model.body_mass[cut.panel_body]
    assert np.all(m1 < m0)
    X2 = p.vertices_coords[:, :2]
    for q in range(cut.n_panels):
        f = np.flatnonzero(cut.faces_panel == q)
        assert f.size == 1
        polys, _, _ = relieve(CollisionPiece(X2[p.faces_vertices[f[0]]],
                                             p.faces_vertices[f[0]]), X2, 2.0,
                              cut.relieved_vertices)
        area = sum(_area(P) for P in polys)
        assert m1[q] == pytest.approx(7850.0 * area * 1e-6 * 1e-3, rel=1e-5)
    same = build_model(p, STEEL_1MM, options=ModelOptions(vertex_relief_mm=0.0))
    assert same.to_xml() == plain.to_xml() and same.relieved_corners == 0


@pytest.mark.parametrize("text, mm", [("0.5mm", 0.5), ("1 mm", 1.0), ("0.2", 0.2),
                                      ("0", 0.0), ("0.01in", 0.254)])
def test_vertex_relief_units(text, mm):
    assert parse_length(text, "--vertex-relief", zero=True) == pytest.approx(mm)


@pytest.mark.parametrize("text, mm", [("0.5mm", 0.5), ("0", 0.0)])
def test_vertex_relief_cli_round_trip(text, mm, corpus, tmp_path):
    svg = corpus / "origamisimulator" / "simpleVertex.svg"
    rc = main([str(svg), "--thickness", "1 mm", "--vertex-relief", text,
               "-o", str(tmp_path), "-q"])
    rep = json.loads((tmp_path / "sim.json").read_text())
    assert rc == (0 if rep["verdict"] == "feasible" else 3)
    assert rep["sheet"]["vertex_relief_mm"] == pytest.approx(mm)
    assert rep["model"]["vertex_relief_mm"] == pytest.approx(mm)
    relief = [r for r in rep["reasons"] if r.startswith("relief:")]
    if mm > 0:
        assert len(relief) == 1 and f"{mm:g} mm vertex reliefs" in relief[0]
        assert rep["model"]["relieved_corners"] > 0
    else:
        assert not relief and rep["model"]["relieved_corners"] == 0


@pytest.mark.parametrize("text", ["-1mm", "-0.1", "abc", "1 furlong", "nan", "inf"])
def test_bad_vertex_relief_exits_2_with_one_line(text, corpus, tmp_path, capsys):
    svg = corpus / "origamisimulator" / "simpleVertex.svg"
    rc = main([str(svg), "--thickness", "1mm", f"--vertex-relief={text}",
               "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "--vertex-relief" in lines[0] and "Traceback" not in err
    assert not (tmp_path / "out" / "sim.json").exists()
    with pytest.raises(InputError):
        ModelOptions(vertex_relief_mm=-1.0)


def test_the_gif_names_where_the_clash_begins(miura_path_175, tmp_path, monkeypatch):
    """sim.gif's clash frame is the first sample past the clash, so it shows a larger
    fraction than the clash's own (bisected) one; its label names both, and no frame
    before it says clash."""
    import rigidfold.render as render
    from sim.animation import write_result_gif

    p, path = miura_path_175
    r, sm, run = simulate(p, Sheet(2.0, material("steel")), path=path)
    assert r.first_clash is not None and r.mode == "kinematic"
    seen = {}
    monkeypatch.setattr(render, "write_animation",
                        lambda pattern, T, labels, out, **kw: seen.update(labels=labels, **kw))
    write_result_gif(r, sm, run, tmp_path / "sim.gif")
    labels, start = seen["labels"], seen["clash_from"]
    want = f"clash (magenta) from {100 * r.first_clash['fraction']:.1f} %"
    assert all("clash" not in s for s in labels[:start])
    assert all(want in s for s in labels[start:]), labels[start:]
    shown = float(labels[start].split(" %")[0])
    assert shown >= round(100 * r.first_clash["fraction"], 1)
