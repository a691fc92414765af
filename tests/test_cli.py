"""The command line end to end: what a user types, what they get, and exit codes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigidfold.cli import main
from rigidfold.foldfile import read_fold, read_pattern


def run(args, capsys):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_examples_lists_every_bundled_surface_with_sizes(capsys):
    from rigidfold.examples import EXAMPLES, example

    code, out, _ = run(["examples", "--json"], capsys)
    assert code == 0
    rows = json.loads(out)
    assert [r["name"] for r in rows] == list(EXAMPLES)
    for r in rows:
        s = example(r["name"])
        assert (r["vertices"], r["faces"]) == (s.n_vertices, s.n_faces)
    code, out, _ = run(["examples"], capsys)
    assert code == 0 and all(name in out for name in EXAMPLES)


def test_tessellate_example_then_info(tmp_path, capsys):
    out_fold = tmp_path / "tri.fold"
    code, out, err = run(["tessellate", "--example", "tri-tiling", "--scale", "1", "-o", out_fold],
                         capsys)
    assert code == 0, err
    doc = read_fold(out_fold)
    assert doc.frame_classes(0)[0] == "foldedForm"
    p = read_pattern(out_fold)
    assert np.abs(p.developability_residual).max() < 1e-12  # exact at s = 1
    info_json = tmp_path / "info.json"
    png = tmp_path / "tri.png"
    code, out, err = run(["info", out_fold, "--json", info_json, "--plot", png], capsys)
    assert code == 0, err
    info = json.loads(info_json.read_text())
    assert info["faces"] == p.n_faces and info["euler_characteristic"] == 1
    assert sum(info["edges_assignment"].values()) == p.n_edges
    assert info["faces_role"]["surface"] == 96  # the default tri-tiling: 6 n^2, n = 4
    assert info["angle_sum_residual_rad"]["max_abs"] < 1e-12
    assert info["fold_angle_deg"]["creases_against_assignment"] == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "angle-sum residual" in out


def test_tessellate_a_surface_file_keeps_its_quads(tmp_path, capsys):
    obj = tmp_path / "quads.obj"
    lines = [f"v {x} {y} {0.05 * (x * x - y * y)}" for y in range(4) for x in range(4)]
    lines += [f"f {j * 4 + i + 1} {j * 4 + i + 2} {(j + 1) * 4 + i + 2} {(j + 1) * 4 + i + 1}"
              for j in range(3) for i in range(3)]
    obj.write_text("\n".join(lines) + "\n")
    out_fold = tmp_path / "q.fold"
    code, _, err = run(["tessellate", obj, "--scale", "0.8", "-o", out_fold], capsys)
    assert code == 0, err
    p = read_pattern(out_fold)
    assert (p.faces_role == "surface").sum() == 9 * 2          # 9 quads, 2 triangles each
    assert (p.edges_assignment == "J").sum() == 9              # one diagonal per quad
    assert p.meta["generator"]["digons"] is True               # degree-4 vertices


BAD_INPUTS = {
    "nonmanifold.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\n"
                        "f 1 2 3\nf 2 1 4\nf 1 2 5\n", "not manifold"),
    "closed.obj": ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
                   "f 1 3 2\nf 1 2 4\nf 2 3 4\nf 3 1 4\n", "cut"),
    "degenerate.obj": ("v 0 0 0\nv 1 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n", "degenerate"),
    "nan.obj": ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "finite"),
    "empty.obj": ("", "empty"),
    "notamesh.stl": (bytes(range(256)) * 3, "mesh"),
}


@pytest.mark.parametrize("name", sorted(BAD_INPUTS))
def test_bad_surfaces_exit_2_with_one_line_and_no_output(name, tmp_path, capsys):
    content, words = BAD_INPUTS[name]
    path = tmp_path / name
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    out_fold = tmp_path / "out.fold"
    code, out, err = run(["tessellate", path, "-o", out_fold], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and name in lines[0] and words in lines[0].lower()
    assert "Traceback" not in err
    assert not out_fold.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [name]  # no temp file left


@pytest.mark.parametrize("args, words", [
    (["tessellate", "--example", "nosuch", "-o", "x.fold"], "nosuch"),
    (["tessellate", "--example", "dome:n=-1", "-o", "x.fold"], "n"),
    (["tessellate", "--example", "dome", "--scale", "1.5", "-o", "x.fold"], "scale"),
    (["tessellate", "-o", "x.fold"], "--example"),
    (["tessellate", "missing.obj", "-o", "x.fold"], "missing.obj"),
    (["info", "missing.fold"], "missing.fold"),
])
def test_usage_errors_exit_2(args, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code = main(args)
    err = capsys.readouterr().err
    assert code == 2 and words in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.fold").exists()


def test_console_script_runs_in_a_subprocess(tmp_path):
    exe = Path(sys.executable).with_name("rigidfold")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rigidfold"]
    out = tmp_path / "w.fold"
    r = subprocess.run(cmd + ["tessellate", "--example", "wavy", "-o", str(out), "--quiet"],
                       capture_output=True, text=True, env={**os.environ, "PYTHONWARNINGS": ""})
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and out.exists()
    r = subprocess.run(cmd + ["info", str(tmp_path / "nope.fold")], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "nope.fold" in r.stderr


def test_design_writes_the_solved_form_report_and_obj(tmp_path, capsys):
    import trimesh

    from rigidfold import intersect

    out = tmp_path / "saddle"
    code, stdout, err = run(["design", "--example", "saddle", "--fold-limit", "170deg",
                             "-o", out], capsys)
    assert code == 0, err
    doc = read_fold(out / "pattern.fold")
    assert doc.frame_classes(0) == ("foldedForm",)
    assert "rigidfold:initialEstimate" in doc.frame_classes(2)
    solved = read_pattern(out / "pattern.fold")
    initial = read_pattern(out / "pattern.fold", frame=2)
    assert np.array_equal(solved.faces_vertices, initial.faces_vertices)
    assert np.abs(solved.developability_residual).max() < 1e-10
    assert np.abs(initial.developability_residual).max() > 0.1
    assert not intersect.find_intersections(solved).collides
    report = json.loads((out / "solve.json").read_text())
    assert report["status"] == "converged" and report["success"] is True
    assert report["options"]["fold_limit"] == pytest.approx(np.radians(170))
    assert report["hausdorff_to_target"] > 0 and report["intersections"]["penetrating"] == 0
    # the crease pattern: FOLD frame, SVG, DXF, PDF, all of the same flat sheet
    cp = read_pattern(out / "pattern.fold", frame="creasePattern")
    assert doc.frame_classes(1) == ("creasePattern",)
    assert np.abs(cp.vertices_coords[:, 2]).max() == 0.0
    assert np.allclose(cp.edge_lengths, solved.edge_lengths, rtol=1e-9, atol=0)
    assert report["development"]["status"] == "valid"
    from rigidfold.svgread import read_svg

    back = read_svg(out / "crease_pattern.svg")
    creases = np.isin(cp.edges_assignment, ("M", "V"))
    assert (np.isin(back.pattern.edges_assignment, ("M", "V"))).sum() == creases.sum()
    import ezdxf

    lines = [e for e in ezdxf.readfile(out / "crease_pattern.dxf").modelspace()
             if e.dxftype() == "LINE"]
    by_layer = {}
    for e in lines:
        by_layer[e.dxf.layer] = by_layer.get(e.dxf.layer, 0) + 1
    assert by_layer["MOUNTAIN"] == (cp.edges_assignment == "M").sum()
    assert by_layer["VALLEY"] == (cp.edges_assignment == "V").sum()
    assert (out / "crease_pattern.pdf").read_bytes()[:5] == b"%PDF-"
    mesh = trimesh.load(out / "folded.obj", process=False, maintain_order=True)
    assert mesh.faces.shape == solved.faces_vertices.shape
    assert np.allclose(mesh.vertices, solved.vertices_coords, atol=1e-6)
    assert "converged" in stdout


def test_design_that_cannot_converge_exits_3_and_still_writes_marked_outputs(tmp_path, capsys):
    out = tmp_path / "bell"
    code, stdout, err = run(["design", "--example", "bell:c=2", "--scale", "0.2",
                             "--max-seconds", "60", "-o", out], capsys)
    assert code == 3
    report = json.loads((out / "solve.json").read_text())
    assert report["success"] is False and report["status"] != "converged"
    assert "around (" in report["message"]
    doc = read_fold(out / "pattern.fold")
    assert doc.metadata["file_title"].startswith("NOT VALID")
    assert (out / "folded.obj").exists()


@pytest.mark.parametrize("args, words", [
    (["design", "--example", "saddle", "--fold-limit", "abc", "-o", "d"], "angle"),
    (["design", "--example", "saddle", "--fit-weight", "2", "-o", "d"], "[0, 1]"),
])
def test_design_rejects_bad_options(args, words, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    assert words in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


@pytest.mark.parametrize("name, content, words", [
    ("noborder.svg", '<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" '
     'viewBox="0 0 10 10"><line x1="0" y1="0" x2="10" y2="10" stroke="#ff0000"/></svg>',
     "no border"),
    ("grey.svg", '<svg xmlns="http://www.w3.org/2000/svg" width="10mm" height="10mm" '
     'viewBox="0 0 10 10"><rect x="0" y="0" width="10" height="10" fill="none" '
     'stroke="#000000"/><line x1="0" y1="0" x2="10" y2="10" stroke="#808080"/></svg>',
     "#808080"),
    ("broken.svg", "<svg><line", "svg"),
])
def test_import_bad_svg_exits_2_with_one_line_and_no_file(name, content, words, tmp_path,
                                                         capsys):
    src = tmp_path / name
    src.write_text(content)
    code, _, err = run(["import", src, "-o", tmp_path / "out.fold"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert name in err and words in err.lower()
    assert not (tmp_path / "out.fold").exists()


def test_develop_refuses_a_non_developable_form(tmp_path, capsys):
    out = tmp_path / "t.fold"
    assert run(["tessellate", "--example", "saddle", "-o", out], capsys)[0] == 0
    code, _, err = run(["develop", out, "-o", tmp_path / "cp.fold"], capsys)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "t.fold" in err and "developable" in err
    assert not (tmp_path / "cp.fold").exists()


def test_gcode_and_machines_commands(tmp_path, capsys, corpus):
    from rig.gcode import parse_gcode

    code, out, _ = run(["machines"], capsys)
    assert code == 0 and "laser-grbl" in out and "scorer" in out
    src = corpus / "origamisimulator" / "miura-ori.svg"
    target = tmp_path / "miura.gcode"
    code, out, err = run(["gcode", src, "--machine", "laser-grbl", "-o", target], capsys)
    assert code == 0, err
    lines = target.read_text().splitlines()
    sidecar = json.loads(target.with_suffix(".json").read_text())
    assert sidecar["travel_after_mm"] < sidecar["travel_before_mm"]
    assert sidecar["paths"][-1]["last_line"] <= len(lines)
    assert all(len(line) < 80 and line.isascii() for line in lines)
    assert parse_gcode(lines, laser=True)  # cutting segments re-parse
    code, _, err = run(["gcode", src, "--machine", "nosuch", "-o", tmp_path / "x.gcode"],
                       capsys)
    assert code == 2 and "nosuch" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.gcode").exists()


def test_simulate_is_wired_and_bad_input_exits_2(tmp_path, capsys):
    """`rigidfold simulate` reaches rigidfold.cli.simulation through the CLI's lazy import;
    bad input (a missing file, a zero thickness, an unknown material) is one line and exit
    2."""
    from rigidfold.cli import main as cli_main
    from rigidfold.foldfile import write_fold

    from conftest import grid_triangles
    from rigidfold.pattern import Pattern

    V, F = grid_triangles(2, 2)
    fold = tmp_path / "cp.fold"
    write_fold(fold, Pattern.from_faces(V, F))
    cases = [([str(tmp_path / "nope.fold"), "--thickness", "1mm"], "nope.fold"),
             ([str(fold), "--thickness", "0"], "must be > 0"),
             ([str(fold), "--thickness", "1mm", "--material", "unobtainium"], "unobtainium")]
    for argv, needle in cases:
        assert cli_main(["simulate", *argv]) == 2
        err = capsys.readouterr().err
        assert needle in err and err.count("\n") == 1, err


# ---------------------------------------------------------------------- tuck variants
@pytest.mark.parametrize("tuck, extra", [("truncated", ["--truncation", "0.3"]),
                                         ("curly", ["--twist", "15deg"]),
                                         ("twist", ["--truncation", "0.3", "--twist", "15deg"])])
def test_tessellate_and_design_take_every_tuck_variant(tuck, extra, tmp_path, capsys):
    from rigidfold import intersect

    star = tmp_path / "star.fold"
    assert run(["tessellate", "--example", "tri-tiling:n=2", "-o", star], capsys)[0] == 0
    out = tmp_path / f"{tuck}.fold"
    code, stdout, err = run(["tessellate", "--example", "tri-tiling:n=2", "--tuck", tuck,
                             *extra, "-o", out], capsys)
    assert code == 0, err
    p, s = read_pattern(out), read_pattern(star)
    assert p.meta["generator"]["tuck"] == tuck and p.n_faces > s.n_faces
    assert p.meta["generator"].get("truncation", 0.0) == (0.3 if "--truncation" in extra else 0.0)
    d = tmp_path / tuck
    code, stdout, err = run(["design", "--example", "tri-tiling:n=2", "--tuck", tuck, *extra,
                             "--fold-limit", "170deg", "-o", d], capsys)
    assert code == 0, err
    solved = read_pattern(d / "pattern.fold")
    assert np.abs(solved.developability_residual).max() < 1e-10
    assert not intersect.find_intersections(solved).collides
    report = json.loads((d / "solve.json").read_text())
    assert report["input"]["tuck"] == tuck and report["development"]["status"] == "valid"


@pytest.mark.parametrize("args, words", [
    (["--tuck", "star", "--twist", "10deg"], "--twist applies to --tuck curly and --tuck twist"),
    (["--tuck", "curly", "--twist", "65deg"], "must stay below the star's apex angle 60deg"),
    (["--tuck", "truncated", "--truncation", "1"], "must satisfy 0 <= t < 1"),
    (["--tuck", "twist", "--twist", "sideways"], "not an angle"),
])
def test_bad_tuck_parameters_exit_2_with_one_line_and_no_output(args, words, tmp_path, capsys):
    out = tmp_path / "x.fold"
    code, _, err = run(["tessellate", "--example", "tri-tiling:n=2", *args, "-o", out], capsys)
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.parametrize("surface, tuck, extra", [
    (surface, tuck, extra) for surface in ("dome", "saddle")
    for tuck, extra in [("truncated", ["--truncation", "0.4"]), ("curly", ["--twist", "15deg"]),
                        ("twist", ["--truncation", "0.3", "--twist", "20deg"])]])
def test_every_variant_designs_and_folds_on_the_bundled_dome_and_saddle(surface, tuck, extra,
                                                                        tmp_path, capsys):
    """design converges with the star's validity and develops without overlap; the rigid
    unfolding then reaches the flat sheet or stops at a collision that the exact test sees
    in the state rebuilt from the recorded fold angles."""
    from rigidfold import intersect
    from rigidfold.linkage import fold_coords
    from rigidfold.motion import FoldStatus
    from rigidfold.motion_collisions import fold_with_collisions

    d = tmp_path / tuck
    code, _, err = run(["design", "--example", surface, "--tuck", tuck, *extra, "--scale", "0.8",
                        "--fold-limit", "170deg", "-q", "-o", d], capsys)
    assert code == 0, err
    solved = read_pattern(d / "pattern.fold")
    assert np.abs(solved.developability_residual).max() < 1e-10
    assert not intersect.find_intersections(solved).collides
    report = json.loads((d / "solve.json").read_text())
    assert report["development"]["status"] == "valid"
    assert report["development"]["overlapping_pairs"] in (0, [])
    assert report["development"]["flipped_faces"] in (0, [])
    rep = fold_with_collisions(solved)
    if rep.status is not FoldStatus.REACHED:
        assert rep.status is FoldStatus.COLLISION, rep.message
        hit = rep.first_collision
        X = fold_coords(solved, np.radians(hit["fold_angles_deg"]))
        c = intersect.find_intersections(X, solved.faces_vertices)
        assert c.collides and hit["faces"][0] in c.pairs.tolist()


def test_design_time_cap_is_honest_and_bounds_the_command(tmp_path, capsys):
    """--max-seconds bounds the whole command: the solve gets what is left after loading
    and a reserve for development and writing; a solve it stops says so (exit 3, status
    'time limit', the marked outputs still written) — never 'converged'."""
    out = tmp_path / "d"
    code, stdout, err = run(["design", "--example", "dome:n=8", "--max-seconds", "0.5",
                             "-o", out], capsys)
    assert code == 3, (stdout, err)
    report = json.loads((out / "solve.json").read_text())
    assert report["status"] == "time limit" and report["success"] is False
    sec = report["seconds"]
    assert sec["max_seconds"] == 0.5
    # the solve's share is the budget less what came before and the reserve after
    assert sec["solve_budget"] <= 0.5 - sec["start_load_and_tessellate"] \
        - sec["post_solve_reserve"] + 1e-9 or sec["solve_budget"] == 1e-3
    assert read_fold(out / "pattern.fold").metadata["file_title"].startswith("NOT VALID")


@pytest.mark.slow
def test_design_max_seconds_bounds_the_wall_clock(tmp_path):
    """A design that needs far longer than its budget ends near its budget from a shell:
    within 25 s plus 25 % for what the reserve after the solve cannot foresee. The solve's
    iterations never run past its share by more than one. dome:n=60 with 25 s: the solve gets 5.5 s of them
    and stops at "time limit" after 7 iterations, 18.5 s in all, on an idle machine (2
    cores). The test used dome:n=30 with 30 s until the solver's fast path (issue 18) made
    that design converge in 11.5 s, then dome:n=45 with 20 s until it converged within
    its 8.2 s share (18 iterations, 11 s, on a quiet machine; exit 0 once in the slow
    suite), so that neither needed longer than its budget any more."""
    import subprocess
    import sys
    import time

    out = tmp_path / "d"
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "rigidfold", "design", "--example",
                           "dome:n=60", "--max-seconds", "25", "-q", "-o", str(out)],
                          capture_output=True, text=True, timeout=300)
    wall = time.monotonic() - t0
    assert proc.returncode == 3, proc.stderr
    report = json.loads((out / "solve.json").read_text())
    assert report["status"] == "time limit"
    sec = report["seconds"]
    # the budget is checked between iterations: the iterations end at most one
    # iteration past the share (about 0.8-1.1 s each here, quiet; 1.5 x the mean for a
    # loaded machine's variance). Judged at the last iteration's record: the
    # verification of the result after the loop (a contact check and the violations,
    # ~1.3 s at dome:n=60) is not budgeted by the solver (the closing note of 2026-12-22:
    # it made `solve` overshoot the share by 1.09 s against 1.19 s allowed, quiet)
    per_iteration = sec["solve"] / max(report["iterations"], 1)
    last = report["history"][-1]["seconds"]
    assert last <= sec["solve_budget"] + 1.5 * per_iteration, (last, sec)
    assert wall < 25 * 1.25, (wall, sec)
