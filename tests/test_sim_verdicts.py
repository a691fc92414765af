"""Honest simulation verdicts (issue 11): "feasible" only when the sheet reached the fold
asked for without a clash; a path that ended early is "incomplete" (exit 3) with how far
it got; every path is checked for isometry with coordinates rebuilt from its angles."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mujoco")

from rigidfold.cli import main as rigidfold_main  # noqa: E402
from rigidfold.foldfile import write_fold  # noqa: E402
from rigidfold.pattern import Pattern  # noqa: E402

from sim.materials import Sheet, material  # noqa: E402
from sim.paths import rigid_path  # noqa: E402
from sim.simulate import simulate  # noqa: E402
from sim.result import Verdict  # noqa: E402

from test_kinematics import degree4_vertex, miura  # noqa: E402

CORPUS = Path(__file__).resolve().parent / "data" / "corpus"


def _mv(p: Pattern, deg: float) -> np.ndarray:
    a = p.edges_assignment
    return np.where(a == "V", math.radians(deg), np.where(a == "M", -math.radians(deg), 0.0))


def _crease_pattern_fold(path: Path, p: Pattern, target_deg: np.ndarray) -> Path:
    write_fold(path, p, frame_classes=("creasePattern",), fold_angles_deg=target_deg)
    return path


def test_a_pattern_that_cannot_leave_flat_is_incomplete_exit_3(tmp_path):
    """Four valleys around a vertex break Maekawa: no rigid motion out of flat keeps
    every sign. Before: the verdict rested on a 'path' check alone; now it is never
    feasible, exit 3, and it says how far it got (nowhere)."""
    p = degree4_vertex(math.radians(70), math.radians(50), "VVVV")
    p = p.with_coords(p.vertices_coords * 40.0)
    f = _crease_pattern_fold(tmp_path / "vvvv.fold", p, np.degrees(_mv(p, 150)))
    rc = rigidfold_main(["simulate", str(f), "--thickness", "0.5mm",
                         "-o", str(tmp_path / "out"), "-q"])
    assert rc == 3
    res = json.loads((tmp_path / "out" / "sim.json").read_text())
    assert res["verdict"] == "incomplete" and not res["success"]
    assert res["checks"]["reached"] is False and res["checks"]["clash"] is True
    assert res["path"]["final_fraction"] == 0.0
    assert res["path"]["max_fold_angle_deg"] == 0.0
    assert "0.0 % of the requested fold" in res["message"]
    assert "flat" in res["message"]          # the path's own reason (blocked at flat)


def test_a_path_that_stops_short_is_incomplete_with_degrees_and_fraction(tmp_path):
    """Origami Simulator's square twist with its ±180° targets: the path stops at once
    (the twist is no rigid mechanism as drawn) — "closest" at fraction 2e-6, 0.0006°,
    which counted as a good path (verdict feasible, exit 0), its fractions rescaled to
    its own end."""
    src = CORPUS / "origamisimulator" / "singlesquaretwist.svg"
    rc = rigidfold_main(["simulate", str(src), "--thickness", "0.1mm", "-o", str(tmp_path),
                         "-q"])
    res = json.loads((tmp_path / "sim.json").read_text())
    assert rc == 3 and res["verdict"] == "incomplete"
    frac, deg = res["path"]["final_fraction"], res["path"]["max_fold_angle_deg"]
    assert 0.0 <= frac < 0.01 and deg < 1.0
    assert res["path"]["target_max_fold_angle_deg"] == pytest.approx(180.0)
    assert f"{100 * frac:.1f} % of the requested fold" in res["message"]
    assert f"largest fold angle {deg:.3g}° of 180°" in res["message"]
    # the per-step fractions are of the requested fold, not of the path's own end
    assert res["steps"][-1]["fraction"] == pytest.approx(frac, abs=1e-12)


def test_a_path_that_reaches_its_target_is_feasible_and_isometric():
    from rigidfold import motion as K

    p = miura(3, 3)
    p = p.with_coords(p.vertices_coords * 50.0)
    # a rigid state to aim at: the Miura's one-dof motion at about 90°
    motion = K.fold_path(p, to=1.0, target=_mv(p, 150), start="flat")
    k = int(np.argmin(np.abs(np.abs(motion.fold_angles).max(axis=1) - math.radians(90))))
    path = rigid_path(p, motion.fold_angles[k])
    assert path.status == "reached" and path.final_fraction == pytest.approx(1.0, abs=1e-9)
    assert path.max_isometry_error <= 1e-9
    res, _, _ = simulate(p, Sheet(0.1, material("steel")), path=path)
    assert res.verdict is Verdict.FEASIBLE and res.checks["isometry"]
    assert res.checks["reached"]


def test_a_path_file_with_stretched_coordinates_fails_isometry(tmp_path):
    """A path file is checked against the crease pattern's edge lengths: here a keyframe
    with one vertex moved by 1 % of the sheet (loops still close: its fold angles are
    measured from the moved coordinates) fails, so the verdict is not feasible."""
    p = miura(2, 2)
    p = p.with_coords(p.vertices_coords * 50.0)
    target = _mv(p, 60)
    cp = _crease_pattern_fold(tmp_path / "cp.fold", p, np.degrees(target))
    assert rigidfold_main(["fold", str(cp), "-o", str(tmp_path / "fold"), "-q"]) == 0
    doc = json.loads((tmp_path / "fold" / "path.fold").read_text())
    frame = doc["file_frames"][-1]
    X = np.array(frame["vertices_coords"], dtype=float)
    corner = int(np.argmax(np.linalg.norm(X - X.mean(axis=0), axis=1)))
    X[corner] += 0.5
    frame["vertices_coords"] = X.tolist()
    (tmp_path / "bad.fold").write_text(json.dumps(doc))
    rc = rigidfold_main(["simulate", str(cp), "--thickness", "0.1mm",
                         "--path", str(tmp_path / "bad.fold"), "-o", str(tmp_path / "out"),
                         "-q"])
    res = json.loads((tmp_path / "out" / "sim.json").read_text())
    assert rc == 3 and res["checks"]["isometry"] is False
    assert res["verdict"] == "infeasible" and res["path"]["max_isometry_error"] > 1e-3


def test_the_fold_limit_ends_the_fold_only_for_a_target_that_is_no_rigid_state(tmp_path):
    """A path that stops at the fold limit short of its target: for target angles from
    a file (rarely a rigid state) that is folding as far as the sheet allows (reached);
    for a folded form's own angles (SimOptions.target_is_state, a rigid state the sheet
    could be in) it is incomplete, never feasible."""
    from sim.paths import path_from_states
    from sim.simulate import SimOptions, simulate

    from rigidfold import motion

    p = miura(3, 3)
    p = p.with_coords(p.vertices_coords * 50.0)
    target = _mv(p, 150)
    rho = np.asarray(motion.fold_path(p, to=1.0, target=target, start="flat").fold_angles)
    half = rho[: len(rho) // 2]                         # stopped part of the way
    sheet = Sheet(thickness_mm=0.01, material=material("steel"))
    verdicts = {}
    for is_state in (False, True):
        sp = path_from_states(p, half, target=target, rigid="JF", source="test",
                              status="fold limit", message="held at the fold limit")
        res, _, _ = simulate(p, sheet, path=sp, options=SimOptions(target_is_state=is_state))
        assert 0.0 < res.path["final_fraction"] < 0.9
        verdicts[is_state] = (res.checks["reached"], res.verdict.value)
    assert verdicts[False][0] is True
    assert verdicts[True] == (False, "incomplete")
