"""Tests of rigidfold.pipeline and rigidfold.report: run_pipeline end to end, report.json,
report.html (figures, headless Chromium), the failing cases, `rigidfold pipeline|report`."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rigidfold.pipeline import (STAGES, PipelineParams, PipelineResult, fit_to_surface,
                                run_pipeline)

ROOT = Path(__file__).resolve().parents[1]
DOME = "dome:n=2"


@pytest.fixture(scope="module")
def dome(tmp_path_factory):
    """One full run on a small bundled dome: 0.5 mm steel, laser G-code, animations."""
    pytest.importorskip("mujoco")
    from rigidfold.examples import example

    out = tmp_path_factory.mktemp("dome")
    params = PipelineParams(thickness_mm=0.5, vertex_relief_mm=0.5)
    result = run_pipeline(example(DOME), params, out)
    return result, out, params


def _doc(out: Path) -> dict:
    return json.loads((out / "report.json").read_text())


# ---------------------------------------------------------------------- report.json
def test_valid_design_is_feasible_and_every_stage_passed(dome):
    result, out, _ = dome
    doc = _doc(out)
    assert doc["verdict"] == result.verdict == "feasible"
    assert list(doc["stages"]) == list(STAGES)
    assert all(s["status"] == "passed" for s in doc["stages"].values())
    assert len(doc["reasons"]) == len(STAGES)
    for name in ("report.html", "report.json", "path.glb", "path.fold", "sim.json",
                 "job.gcode", "unfold.gif", "sim.gif", "crease_pattern.svg"):
        assert (out / name).is_file(), name


def test_report_json_round_trips_losslessly(dome):
    result, out, _ = dome
    doc = _doc(out)
    again = PipelineResult.from_json(doc)
    assert again.to_json() == doc
    assert again == PipelineResult.from_json(json.loads(json.dumps(result.to_json())))
    assert again.params == result.params


def test_figures_are_the_stage_results_recomputed_independently(dome):
    """The report's numbers equal what each stage's entry function returns for the same
    inputs (run again here, deterministically), not a recomputation of the report's."""
    from rigidfold.develop import develop
    from rigidfold.examples import example
    from rigidfold.motion_collisions import fold_with_collisions
    from rigidfold.solve import SolveOptions, solve
    from rigidfold.tessellate import tessellate

    result, out, params = dome
    fig = {s.name: s.figures for s in result.stages}
    surface = example(DOME)
    solved = solve(tessellate(surface, scale=params.scale),
                   SolveOptions(fold_limit=params.fold_limit))
    assert fig["design"]["vertex_targets_hausdorff_mm"] == solved.hausdorff
    assert fig["design"]["fitness"] == solved.fitness
    assert fig["design"]["iterations"] == solved.nit
    assert fig["design"]["final_residual"] == solved.history[-1]["residual"]
    dev = develop(solved.pattern)
    assert fig["develop"]["isometry_error"] == dev.isometry_error
    assert fig["develop"]["sheet_size_mm"] == list(dev.sheet_size)
    rep = fold_with_collisions(solved.pattern, to=0.0)
    fj = rep.to_json()
    assert fig["fold"]["max_isometry_error"] == fj["max_isometry_error"]
    assert fig["fold"]["keyframes"] == rep.path.n_keyframes
    assert fig["fold"]["dof"] == rep.dof
    sim = json.loads((out / "sim.json").read_text())
    assert fig["simulate"]["max_loop_error_mm"] == sim["max_loop_error_mm"]
    assert fig["simulate"]["verdict"] == sim["verdict"] == "feasible"
    assert fig["simulate"]["smallest_clearance_mm"] == min(
        s["clearance_mm"] for s in sim["steps"] if s["clearance_mm"] is not None)


def test_gcode_figures_are_the_written_job(dome):
    from rig.gcode import estimate_time
    from rig.profiles import load_profile

    result, out, params = dome
    g = result.stage("gcode").figures
    lines = (out / "job.gcode").read_text().splitlines()
    assert g["lines"] == len(lines)
    assert g["estimated_seconds"] == estimate_time(lines, load_profile(params.machine))
    side = json.loads((out / "job.json").read_text())
    assert g["paths"] == len(side["paths"])
    assert g["relief_holes"] == sum(p["kind"] == "relief" for p in side["paths"]) > 0
    # crease length by assignment == the crease pattern's M and V edges (tool paths are
    # the creases shortened at their ends, so never longer)
    cp = _crease_pattern(out)
    for letter in ("M", "V"):
        sel = cp.edges_assignment == letter
        full = float(cp.edge_lengths[sel].sum())
        assert 0.5 * full < g["tool_length_mm"][letter] <= full + 1e-9


def test_gcode_command_writes_the_pipelines_sidecar(dome, tmp_path):
    """`rigidfold gcode` of the pipeline's pattern.fold, same machine and reliefs, writes
    the same G-code and the same sidecar as the pipeline's gcode stage (only `source`
    differs): one definition (rig.gcode.job_sidecar), so `lines`, `sheet_size_mm` and the
    tool lengths are in both (the command's had none of them)."""
    from rigidfold.cli import main

    result, out, params = dome
    job = tmp_path / "cli.gcode"
    assert main(["gcode", str(out / "pattern.fold"), "--machine", params.machine,
                 "--vertex-relief", str(params.vertex_relief_mm), "-o", str(job),
                 "-q"]) == 0
    assert job.read_text() == (out / "job.gcode").read_text()
    cli = json.loads(job.with_suffix(".json").read_text())
    pipe = json.loads((out / "job.json").read_text())
    assert cli.pop("source") == str(out / "pattern.fold")
    assert pipe.pop("source") == "crease pattern of the pipeline"
    assert cli == pipe
    assert cli["lines"] == len(job.read_text().splitlines())
    lo, hi = np.min(_crease_pattern(out).vertices_coords, 0), np.max(
        _crease_pattern(out).vertices_coords, 0)
    assert cli["sheet_size_mm"] == pytest.approx((hi - lo)[:2].tolist(), rel=1e-12)


def _crease_pattern(out: Path):
    from rigidfold.foldfile import frame_to_pattern, read_fold

    doc = read_fold(out / "pattern.fold")
    top = frame_to_pattern(doc.frame(None))
    cp = frame_to_pattern(doc.frame("creasePattern"))
    return cp.replace(edges_assignment=top.edges_assignment)


def test_fit_figure_measures_the_input_surface_both_ways():
    """Closed form: a flat square panel at height h over the plane z = 0 is h away from
    it both ways where they overlap; the input's uncovered strip adds its width."""
    from rigidfold.mesh import surface_from_arrays
    from rigidfold.pattern import Pattern

    h = 0.25
    panel = Pattern.from_faces([[0, 0, h], [1, 0, h], [1, 1, h], [0, 1, h]],
                               [[0, 1, 2], [0, 2, 3]], assignment={(0, 2): "J"})
    panel = panel.replace(faces_role=np.array(["surface", "surface"]))
    plane = surface_from_arrays([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], [[0, 1, 2, 3]])
    fit = fit_to_surface(panel, plane)
    assert fit["panels_to_input_mm"]["max"] == pytest.approx(h, abs=1e-12)
    assert fit["panels_to_input_mm"]["mean"] == pytest.approx(h, abs=1e-12)
    # the input point (2, y, 0) is sqrt(1 + h²) from the panel's edge x = 1
    assert fit["input_to_panels_mm"]["max"] == pytest.approx(math.hypot(1.0, h), abs=1e-12)
    assert fit["hausdorff_mm"] == fit["input_to_panels_mm"]["max"]


# ---------------------------------------------------------------------- report.html
_FIG = re.compile(r"data-figure=\"([^\"]+)\" data-value='([^']*)'")
_FIG2 = re.compile(r"data-figure='([^']+)' data-value='([^']*)'")


def _html_figures(text: str) -> list[tuple[str, object]]:
    import html as H

    found = [(k, json.loads(H.unescape(v))) for k, v in _FIG.findall(text)]
    found += [(k, json.loads(H.unescape(v))) for k, v in _FIG2.findall(text)]
    return found


def _lookup(doc: dict, key: str):
    if key == "verdict":
        return doc["verdict"]
    stage, *rest = key.split(".")
    if stage == "stages":
        return doc["stages"][rest[0]][rest[1]]
    node = doc["stages"][stage]["figures"]
    for part in rest:
        node = node[part]
    return node


def test_every_figure_in_the_html_equals_the_json(dome):
    _, out, _ = dome
    doc = _doc(out)
    text = (out / "report.html").read_text()
    figures = _html_figures(text)
    assert len(figures) > 40
    keys = {k for k, _ in figures}
    for key in ("verdict", "design.fit_to_input_surface.hausdorff_mm",
                "design.vertex_targets_hausdorff_mm", "fold.dof", "simulate.max_loop_error_mm",
                "gcode.tool_length_mm.M", "gcode.estimated_seconds", "develop.isometry_error"):
        assert key in keys, key
    for key, value in figures:
        assert _lookup(doc, key) == value, key


def test_html_is_self_contained_and_small(dome):
    _, out, _ = dome
    text = (out / "report.html").read_text()
    assert len(text.encode()) < 5_000_000
    # no fetches: every src/href is inline data (or an in-page anchor)
    for url in re.findall(r"(?:src|href)=[\"']([^\"']+)", text):
        assert url.startswith(("data:", "#")), url
    assert 'id="crease-pattern"' in text and 'id="viewer"' in text
    assert "three-core" in text and "OrbitControls" in text


@pytest.fixture(scope="module")
def chromium():
    from chromium import chromium_path

    if chromium_path() is None:
        pytest.skip("chromium is not installed (Debian package `chromium`; `make venv` "
                    "installs it when run as root)")
    pytest.importorskip("websockets")


def _blank(img, box) -> bool:
    """True when the region has (almost) one colour."""
    x, y, w, h = (int(round(box[k])) for k in ("x", "y", "width", "height"))
    region = np.asarray(img.crop((x + 2, y + 2, x + w - 2, y + h - 2)).convert("RGB"),
                        dtype=np.int16)
    bg = np.median(region.reshape(-1, 3), axis=0)
    drawn = (np.abs(region - bg).max(axis=2) > 30).mean()
    return drawn < 0.02


def test_report_renders_in_headless_chromium_without_errors(dome, chromium, tmp_path):
    from io import BytesIO

    from PIL import Image

    from chromium import Page

    _, out, _ = dome
    with Page(1280, 900) as page:
        page.open(out / "report.html",
                  ready="document.getElementById('viewer').dataset.ready === '1'")
        errors = page.errors()
        rects = {s: page.rect(s) for s in ("#crease-pattern", "#folded", "#viewer",
                                           "#target-surface", "#verdict")}
        png = page.screenshot()
        # the slider scrubs the path: the canvas changes
        before = page.evaluate("document.getElementById('viewer').toDataURL()")
        page.evaluate("(() => { const s = document.getElementById('viewer-slider');"
                      " s.value = s.max; s.dispatchEvent(new Event('input')); })()")
        import time

        time.sleep(0.5)
        after = page.evaluate("document.getElementById('viewer').toDataURL()")
        errors += page.errors()
    assert errors == []
    (tmp_path / "report.png").write_bytes(png)
    img = Image.open(BytesIO(png))
    for sel, box in rects.items():
        assert box is not None and box["width"] > 100 and box["height"] > 30, sel
        if sel != "#verdict":
            assert not _blank(img, box), f"{sel} is blank"
    assert before != after


# every figure cell's box, the box of the card (section) it is in, and whether the card
# or the cell overflows sideways (scrollWidth beyond clientWidth: content cut or painted
# under the next card)
_FIGURE_CELLS_JS = """[...document.querySelectorAll('.stagefigs section')].flatMap(sec => {
  const s = sec.getBoundingClientRect();
  return [...sec.querySelectorAll('th, td')].map(c => {
    const r = c.getBoundingClientRect();
    return {key: c.dataset.figure || c.textContent, left: r.left, right: r.right,
            card_left: s.left, card_right: s.right,
            card_overflow: sec.scrollWidth - sec.clientWidth,
            cell_overflow: c.scrollWidth - c.clientWidth};
  });
})"""


@pytest.mark.parametrize("width", [1280, 700, 400])
def test_every_figure_cell_lies_inside_its_card(dome, chromium, width):
    """The "Every figure, by stage" cards: no key or value cell sticks out of its card
    (long dotted keys such as fit_to_input_surface.panels_to_input_mm.max once widened
    the design card's table past its 360 px grid cell, under the develop card)."""
    from chromium import Page

    _, out, _ = dome
    with Page(width, 900) as page:
        page.open(out / "report.html")
        cells = page.evaluate(_FIGURE_CELLS_JS)
    assert len(cells) > 80
    assert any(c["key"] == "design.fit_to_input_surface.panels_to_input_mm.max"
               for c in cells)
    for c in cells:
        assert c["card_overflow"] <= 0 and c["cell_overflow"] <= 0, (width, c)
        assert c["card_left"] - 0.5 <= c["left"] and c["right"] <= c["card_right"] + 0.5, \
            (width, c)


# ---------------------------------------------------------------------- failing cases
def test_not_converged_design_is_infeasible_and_later_stages_say_why(tmp_path):
    from rigidfold.examples import example

    result = run_pipeline(example(DOME), PipelineParams(max_iterations=2, animation=False,
                                                        thickness_mm=0.5), tmp_path)
    doc = _doc(tmp_path)
    assert doc["verdict"] == result.verdict == "infeasible"
    assert doc["stages"]["design"]["status"] == "failed"
    assert doc["stages"]["design"]["figures"]["status"] == "iteration limit"
    for name in ("develop", "fold", "simulate", "gcode"):
        assert doc["stages"][name]["status"] == "not run"
        assert "design" in doc["stages"][name]["message"]
    assert doc["reasons"][0].startswith("design: iteration limit")
    text = (tmp_path / "report.html").read_text()
    assert "infeasible" in text and "iteration limit" in text


def _colliding_strip(path: Path) -> None:
    """Three unit squares in a row, both inner creases valleys to 180°: the two end flaps
    fold towards each other and their tips meet at 120° (fraction 2/3)."""
    from rigidfold.foldfile import write_fold
    from rigidfold.pattern import Pattern

    V = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0], [3, 1, 0], [2, 1, 0], [1, 1, 0],
         [0, 1, 0]]
    F = [[0, 1, 6], [0, 6, 7], [1, 2, 5], [1, 5, 6], [2, 3, 4], [2, 4, 5]]
    p = Pattern.from_faces(V, F, assignment={(1, 6): "V", (2, 5): "V", (0, 6): "J",
                                             (1, 5): "J", (2, 4): "J"})
    angles = np.where(p.edges_assignment == "V", 180.0, 0.0)
    write_fold(path, p, frame_classes=("creasePattern",), fold_angles_deg=angles)


def test_collision_on_the_path_is_infeasible_and_marked(tmp_path):
    src = tmp_path / "strip.fold"
    _colliding_strip(src)
    result = run_pipeline(src, PipelineParams(animation=False), tmp_path / "out")
    doc = _doc(tmp_path / "out")
    assert result.kind == "crease pattern"
    assert doc["verdict"] == "infeasible"
    assert doc["stages"]["design"]["status"] == "not run"          # does not apply
    assert doc["stages"]["fold"]["status"] == "failed"
    fc = doc["stages"]["fold"]["figures"]["first_collision"]
    assert fc["fraction"] == pytest.approx(2 / 3, abs=0.02)
    assert doc["stages"]["simulate"]["status"] == "not run"
    assert not any(r.startswith("design") for r in doc["reasons"])  # n/a is no reason
    # the clash is marked: magenta facets on the crease pattern and in the 3D data
    text = (tmp_path / "out" / "report.html").read_text()
    assert 'fill="#ff00c8"' in text
    data = json.loads(re.search(r'id="viewer-data">(.*?)</script>', text).group(1))
    assert sorted(data["clash"]) == sorted(set(np.ravel(fc["faces"]).tolist()))


def test_infeasible_simulation_is_reported_with_its_reason(tmp_path):
    pytest.importorskip("mujoco")
    from rigidfold.examples import example

    result = run_pipeline(example(DOME), PipelineParams(thickness_mm=2.0, animation=False,
                                                        stages=("design", "develop", "fold",
                                                                "simulate")), tmp_path)
    doc = _doc(tmp_path)
    assert doc["verdict"] == "infeasible"
    assert doc["stages"]["simulate"]["status"] == "failed"
    assert doc["stages"]["gcode"] == {**doc["stages"]["gcode"], "status": "not run",
                                      "message": "not requested"}
    sim = json.loads((tmp_path / "sim.json").read_text())
    assert doc["reasons"][0] == f"simulate: {sim['message']}"
    assert sim["first_clash"] is not None
    assert doc["stages"]["simulate"]["figures"]["first_clash_faces"]


def test_a_rerun_leaves_no_stale_stage_file_for_report_to_read(tmp_path):
    src = tmp_path / "strip.fold"
    _colliding_strip(src)
    out = tmp_path / "o"
    run_pipeline(src, PipelineParams(animation=False), out)
    assert (out / "job.gcode").is_file() and (out / "fold.json").is_file()
    r = run_pipeline(src, PipelineParams(animation=False, stages=("fold",)), out)
    assert r.stage("gcode").status == "not run"
    assert not (out / "job.gcode").exists() and not (out / "job.json").exists()
    from rigidfold.report import load_run

    again, _ = load_run(out)
    assert again.stage("gcode").status == "not run" and again.verdict == r.verdict


def test_stage_without_thickness_is_not_run_and_the_verdict_incomplete(tmp_path):
    src = tmp_path / "strip.fold"
    _colliding_strip(src)
    r = run_pipeline(src, PipelineParams(animation=False, stages=("gcode", "simulate")),
                     tmp_path / "o")
    assert r.stage("fold").status == "not run" and r.stage("fold").message == "not requested"
    assert r.stage("simulate").message.startswith("no sheet thickness")
    assert r.stage("gcode").status == "passed"
    assert r.verdict == "incomplete"
    # the reason to act on comes first; the user's own "not requested" after it
    assert r.reasons[:2] == (f"simulate: {r.stage('simulate').message}", "fold: not requested")


def test_reasons_put_a_stage_that_could_not_run_before_its_consequences_and_skips():
    """verdict_of: failed stages first; then stages that could not run for their own
    reason, then those skipped because an earlier stage did not pass, then "not
    requested"; passed stages last. Each group keeps the stages' order."""
    from rigidfold.report.result import StageReport, verdict_of

    st = (StageReport("design", "not run", "not requested"),
          StageReport("develop", "not run", "needs the design stage, which did not run "
                      "(not requested)"),
          StageReport("fold", "failed", "stalled at 3 %"),
          StageReport("simulate", "not run", "MuJoCo is not available (x)"),
          StageReport("gcode", "passed", "ok"))
    verdict, reasons = verdict_of(st)
    assert verdict == "infeasible"
    assert [r.split(":")[0] for r in reasons] == ["fold", "simulate", "develop", "design",
                                                  "gcode"]
    verdict, reasons = verdict_of(st[:2] + st[3:])
    assert verdict == "incomplete" and reasons[0].startswith("simulate: MuJoCo")


# ---------------------------------------------------------------------- command line
def _rigidfold(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rigidfold", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


def test_cli_pipeline_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.fold"
    bad.write_text("{not json")
    r = _rigidfold("pipeline", bad, "-o", tmp_path / "out")
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "bad.fold" in r.stderr
    assert "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()
    r = _rigidfold("pipeline", "--example", DOME, "--thickness", "-1mm", "-o", tmp_path / "o")
    assert r.returncode == 2 and "--thickness" in r.stderr and not (tmp_path / "o").exists()
    for option in (["--machine", "no-such-laser"], ["--thickness", "1mm", "--material", "cheese"]):
        r = _rigidfold("pipeline", "--example", DOME, *option, "-o", tmp_path / "o")
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert option[-1] in r.stderr and not (tmp_path / "o").exists()


def test_cli_pipeline_exit_3_when_infeasible_and_report_rebuilds_the_same(tmp_path):
    src = tmp_path / "strip.fold"
    _colliding_strip(src)
    out = tmp_path / "out"
    r = _rigidfold("pipeline", src, "--no-animation", "-o", out)
    assert r.returncode == 3, r.stderr
    assert f"{out}/report.html" in r.stdout
    first = _doc(out)
    (out / "report.json").unlink()
    (out / "report.html").unlink()
    r = _rigidfold("report", out)
    assert r.returncode == 3, r.stderr
    again = _doc(out)
    assert again["verdict"] == first["verdict"]
    for name in ("fold", "gcode"):
        assert again["stages"][name]["status"] == first["stages"][name]["status"]
        assert again["stages"][name]["figures"] == first["stages"][name]["figures"]
    assert (out / "report.html").is_file()


def test_report_of_a_full_run_keeps_every_stage(dome, tmp_path):
    import shutil

    from rigidfold.report import load_run, write_report

    _, out, _ = dome
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    first = _doc(copy)
    result, extras = load_run(copy)
    write_report(result, copy, **extras)
    again = _doc(copy)
    assert again["verdict"] == first["verdict"]
    assert again["stages"] == first["stages"]
    assert again["params"] == first["params"] and first["params"]["unknown"] == {}
    # the input surface is rebuilt from the report's full example spec for its picture
    assert first["input"]["source"].startswith("example:dome:n=2,")
    assert 'id="target-surface"' in (copy / "report.html").read_text()


def test_report_of_stages_run_one_by_one_reads_what_each_stage_used(tmp_path):
    """`rigidfold report DIR` after design, fold, simulate and gcode were run into DIR
    one by one: the params are read from the files each command wrote (not
    PipelineParams() defaults), a parameter the stages recorded differently is unknown
    with the reason, and the G-code stage counts its lines (the sidecar of `rigidfold
    gcode` has no "lines")."""
    pytest.importorskip("mujoco")
    from rigidfold.cli import main

    out = tmp_path / "dome"
    cp = str(out / "pattern.fold")
    assert main(["design", "--example", DOME, "--fold-limit", "170deg", "--scale", "0.7",
                 "-o", str(out), "-q"]) == 0
    assert main(["fold", cp, "-o", str(out), "-q"]) == 0
    assert main(["simulate", cp, "--thickness", "0.5mm", "--fold-limit", "170deg",
                 "--material", "aluminium", "-o", str(out), "-q"]) in (0, 3)
    assert main(["gcode", cp, "--machine", "laser-grbl", "-o", str(out / "job.gcode"),
                 "-q"]) == 0
    assert main(["report", str(out), "-q"]) in (0, 3)
    doc = _doc(out)
    p = doc["params"]
    assert p["fold_limit_deg"] == pytest.approx(170.0, rel=1e-12)
    assert (p["thickness_mm"], p["material"], p["scale"], p["machine"]) == \
        (0.5, "aluminium", 0.7, "laser-grbl")
    assert p["unknown"] == {} and p["stages"] == list(STAGES)
    n_lines = len((out / "job.gcode").read_text().splitlines())
    side = json.loads((out / "job.json").read_text())
    assert side["lines"] == n_lines        # (it had none: the report said "? lines")
    g = doc["stages"]["gcode"]
    assert g["figures"]["lines"] == n_lines and g["figures"]["paths"] == len(side["paths"])
    assert g["message"] == f"{n_lines} lines, {len(side['paths'])} paths on laser-grbl"
    assert g["files"] == {"gcode": "job.gcode", "json": "job.json"}
    # simulate again with its default fold limit (180°): the stages now disagree, and
    # the report says so instead of picking one (its own earlier report.json is not
    # taken for the run's parameters)
    assert main(["simulate", cp, "--thickness", "0.5mm", "-o", str(out), "-q"]) in (0, 3)
    assert main(["report", str(out), "-q"]) in (0, 3)
    p = _doc(out)["params"]
    assert p["fold_limit"] is None and p["fold_limit_deg"] is None
    assert p["unknown"] == {"fold_limit": "the stages used different values: design 170°, "
                                          "simulate 180°"}
    assert p["material"] == "steel" and p["thickness_mm"] == 0.5


def test_report_of_a_design_alone_says_which_parameters_it_cannot_know(tmp_path):
    """Only design ran: the sheet and the machine are unknown (null, with the reason),
    not the defaults (no thickness, steel, laser-grbl)."""
    from rigidfold.cli import main

    out = tmp_path / "d"
    assert main(["design", "--example", DOME, "--no-fit", "-o", str(out), "-q"]) == 0
    main(["report", str(out), "-q"])
    p = _doc(out)["params"]
    assert p["fold_limit_deg"] == pytest.approx(180.0) and p["fit"] is False
    assert p["stages"] == ["design", "develop"]
    for name in ("thickness_mm", "material", "sim_mode", "machine", "panels", "animation"):
        assert p[name] is None and "did not run here" in p["unknown"][name] or \
            name in ("panels", "animation") and p["unknown"][name].startswith("neither"), name
    assert p["unknown"]["machine"] == "gcode did not run here (no G-code sidecar)"


def test_gallery_readme_lists_each_report_with_its_verdict(dome, tmp_path):
    import shutil

    from rigidfold.report.gallery import gallery_readme

    _, out, _ = dome
    shutil.copy(out / "report.json", tmp_path / "dome.json")
    text = gallery_readme(tmp_path, ["dome"])
    assert "| [dome](dome.html) ([json](dome.json)) |" in text
    assert "**feasible**" in text and "0.5 mm steel" in text


@pytest.mark.slow
def test_the_demo_run_is_feasible_and_its_page_under_5_mb(tmp_path):
    """`make demo`'s pipeline run (the bundled dome, 0.5 mm steel, laser G-code)."""
    pytest.importorskip("mujoco")
    r = _rigidfold("pipeline", "--example", "dome:n=6", "--scale", "0.8", "--fold-limit",
                   "170deg", "--thickness", "0.5mm", "--material", "steel",
                   "--vertex-relief", "0.5", "--machine", "laser-grbl", "-o", tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == f"report: {tmp_path}/report.html"
    assert (tmp_path / "report.html").stat().st_size < 5_000_000
    assert _doc(tmp_path)["verdict"] == "feasible"


def test_simulation_of_a_drawing_is_measured_against_the_fold_asked_for(corpus, tmp_path):
    """Origami Simulator's Miura drawing asks for ±180° on every crease, which is no
    rigid state: the fold stage (regularised drawing, exact panels) ends at the fold limit
    99.9 % of the way (it was the closest state at 97.5 % with stiff panels). The simulation
    must measure its path against that same target (it used to measure the path against
    its own end, so any path that stopped early was "100 % of the fold"), and so may not
    call the sheet feasible for a fold it did not reach."""
    pytest.importorskip("mujoco")
    src = corpus / "origamisimulator" / "miura-ori.svg"
    run_pipeline(src, PipelineParams(thickness_mm=0.2, animation=False,
                                     stages=("fold", "simulate")), tmp_path)
    fold = json.loads((tmp_path / "fold.json").read_text())
    sim = json.loads((tmp_path / "sim.json").read_text())
    # measured 0.99950 at the fold limit since the branch out of flat is chosen with the
    # second-order cone (just under 0.9995 before): not the target either way
    assert fold["status"] in ("closest", "fold limit") and fold["final_fraction"] < 0.9999
    assert sim["path"]["final_fraction"] == pytest.approx(fold["final_fraction"], abs=1e-9)
    assert sim["path"]["target_max_fold_angle_deg"] == pytest.approx(180.0)
    assert sim["verdict"] != "feasible"
    # reached exactly when the fold stage got there (to reach_tol, or at the fold limit)
    assert sim["checks"]["reached"] == (fold["final_fraction"] >= 1 - 1e-3
                                        or fold["status"] == "fold limit")


def test_pipeline_into_a_file_is_one_error_naming_it(tmp_path, capsys):
    """`pipeline -o X` where X is a file: one line naming X, exit 2, the file untouched
    (it was a FileExistsError traceback, exit 1; every other command said this)."""
    from rigidfold.cli import main

    afile = tmp_path / "afile"
    afile.write_text("mine\n")
    assert main(["pipeline", "--example", "dome:n=2", "-q", "-o", str(afile)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and str(afile) in err and "not a folder" in err
    assert afile.read_text() == "mine\n"


def test_a_read_only_file_system_is_named_as_such():
    """EROFS is told apart from a missing folder (the folder that cannot be made there
    is missing too, which the message used to blame)."""
    import errno

    from rigidfold.atomic import _why_unwritable

    err = OSError(errno.EROFS, "Read-only file system")
    assert _why_unwritable(Path("/nonexistent-ro/new/x.fold"), err) == \
        "the file system is read-only"

# ---------------------------------------------------------------------- units
def _diagonal(corpus, tmp_path: Path, unit: str | None) -> Path:
    from conftest import diagonal_with_unit

    return diagonal_with_unit(tmp_path, unit)


def test_a_unitless_fold_file_is_bad_input_before_any_stage(corpus, tmp_path, capsys):
    """No frame_unit: the simulate and gcode stages would not know the sheet's size in
    mm. `pipeline` refuses it before running anything (exit 2, one line naming the file
    and --scale-mm, no output directory), never as an infeasible gcode stage."""
    from rigidfold.cli import main
    from rigidfold.errors import InputError

    src = _diagonal(corpus, tmp_path, None)
    out = tmp_path / "out"
    rc = main(["pipeline", str(src), "--thickness", "0.5mm", "--no-animation", "-q",
               "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and str(src) in lines[0] and "--scale-mm" in lines[0], err
    assert "Traceback" not in err and not out.exists()
    with pytest.raises(InputError, match="needed by the gcode stage"):
        run_pipeline(src, PipelineParams(stages=("fold", "gcode")), out)
    assert not out.exists()
    # a surface is designed in mm: --scale-mm is refused there too, before any work
    rc = main(["pipeline", "--example", DOME, "--scale-mm", "10", "-q", "-o", str(out)])
    assert rc == 2 and "--scale-mm" in capsys.readouterr().err and not out.exists()


def test_simulate_and_gcode_take_the_fold_files_unit_alike(corpus, tmp_path):
    """A 1 in sheet: the G-code cuts 25.4 mm and the simulation models 25.4 mm (it
    modelled a 1 mm sheet); the unitless file with --scale-mm 25.4 is the same run."""
    pytest.importorskip("mujoco")
    from rigidfold.cli import main

    side = [25.4, 25.4]             # mm: 1 in
    runs = {"in": (_diagonal(corpus, tmp_path, "in"), ()),
            "scaled": (_diagonal(corpus, tmp_path, None), ("--scale-mm", "25.4"))}
    for name, (src, extra) in runs.items():
        out = tmp_path / name
        rc = main(["pipeline", str(src), "--thickness", "0.5mm", "--no-animation", "-q",
                   *extra, "-o", str(out)])
        doc = _doc(out)
        assert rc == (0 if doc["verdict"] == "feasible" else 3), doc["reasons"]
        gcode = doc["stages"]["gcode"]
        assert gcode["status"] == "passed", gcode["message"]
        assert gcode["figures"]["sheet_size_mm"] == pytest.approx(side, rel=1e-12)
        model = json.loads((out / "sim.json").read_text())["model"]
        assert doc["stages"]["simulate"]["status"] == "passed"
        assert model["sheet_size_mm"] == pytest.approx(side, rel=1e-12)
        assert model["panel_size_mm"]["min"] == pytest.approx(math.hypot(*side), rel=1e-12)
        # the border, cut at the machine's coordinates: 4 sides of 25.4 mm
        assert gcode["figures"]["tool_length_mm"]["B"] == pytest.approx(4 * 25.4, rel=1e-6)
