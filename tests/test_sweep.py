"""``rigidfold sweep`` end to end: a real Dask LocalCluster with two worker processes
against the serial run, a worker killed mid-sweep, Ctrl-C and resuming, malformed sweep
files, failing runs as rows, and the summary page."""

from __future__ import annotations

import base64
import io
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed", reason="the sweep extra (dask.distributed) is not installed")
pa = pytest.importorskip("pyarrow", reason="the sweep extra (pyarrow) is not installed")
import pyarrow.csv as pacsv  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from rigidfold.sweep import COLUMNS, TIMING_COLUMNS, Task, execute_run  # noqa: E402
from rigidfold.sweepfile import read_sweep  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

# eight small designs: two bundled surfaces x two tuck scales x two sheet thicknesses,
# every stage (the 2 mm sheets clash somewhere: not every verdict is the same)
SWEEP = """
[sweep]
title = "test sweep"
surfaces = ["tri-tiling:n=1", "dome:n=1"]
stages = ["design", "develop", "fold", "simulate", "gcode"]

[parameters]
scale = [0.7, 0.9]
thickness = ["0.5mm", "2mm"]
fold_limit = "170deg"
"""
N_RUNS = 8


def rigidfold(*args: str, timeout: float = 600, **kw) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, "-m", "rigidfold", *args], capture_output=True,
                          text=True, timeout=timeout, env=env, **kw)


def table(path: Path) -> list[dict]:
    """The rows of a results.parquet, read back from the file."""
    return pq.read_table(path).to_pylist()


def without_timings(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("sweep")
    p = d / "sweep.toml"
    p.write_text(SWEEP, encoding="utf-8")
    return p


@pytest.fixture(scope="module")
def serial(sweep_file) -> Path:
    out = sweep_file.parent / "serial"
    r = rigidfold("sweep", str(sweep_file), "-o", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert f"{N_RUNS} runs (0 finished before, {N_RUNS} run now)" in r.stdout
    return out


# ---------------------------------------------------------------------------- the cluster
def test_two_worker_local_cluster_gives_the_serial_table(sweep_file, serial):
    out = sweep_file.parent / "cluster"
    r = rigidfold("sweep", str(sweep_file), "-o", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    assert "a local cluster of 2 worker processes (2 workers connected)" in r.stderr
    a, b = table(serial / "results.parquet"), table(out / "results.parquet")
    assert [c for c, _ in COLUMNS] == pq.read_schema(out / "results.parquet").names
    assert len(a) == len(b) == N_RUNS
    assert without_timings(a) == without_timings(b)          # every figure, bit for bit
    assert [row["index"] for row in b] == list(range(N_RUNS))
    assert all(row["status"] == "done" and row["verdict"] for row in b)
    # really two worker processes (tcp addresses), and really this process serially
    assert len({row["worker"] for row in b}) == 2
    assert all(row["worker"].startswith("tcp://") for row in b)
    assert all(row["worker"].endswith("(serial)") for row in a)
    # the CSV holds the same table
    csv = pacsv.read_csv(out / "results.csv", convert_options=pacsv.ConvertOptions(
        column_types=pq.read_schema(out / "results.parquet"),
        strings_can_be_null=True)).to_pylist()                # CSV writes null as ""
    assert without_timings(csv) == without_timings(b)
    # each run's folder: the pipeline's report and the row
    for row in b:
        folder = out / "runs" / row["folder"]
        assert json.loads((folder / "row.json").read_text()) == row
        report = json.loads((folder / "report.json").read_text())
        assert report["verdict"] == row["verdict"]
        assert (out / row["report"]).is_file()


def test_the_table_says_what_each_stage_did(serial):
    rows = table(serial / "results.parquet")
    folds = 0
    for row in rows:
        report = json.loads((serial / "runs" / row["folder"] / "report.json").read_text())
        for stage, doc in report["stages"].items():
            assert row[f"{stage}_status"] == doc["status"]
        assert row["message"] == " ".join(report["reasons"][0].split())
        assert (row["verdict"] == "feasible") == all(
            doc["status"] == "passed" for doc in report["stages"].values())
        # the fold's reach is fold.json's final_fraction, under that name (it was
        # headed fold_fraction, which fold.json uses for how far folded: 0 at flat)
        fold_json = serial / "runs" / row["folder"] / "fold.json"
        if fold_json.exists():
            doc = json.loads(fold_json.read_text())
            assert row["final_fraction"] == doc["final_fraction"]
            assert "fold_fraction" not in row
            folds += 1
    assert folds > 0


def test_each_row_is_the_pipeline_run_alone_with_those_parameters(serial, tmp_path):
    """Two runs of the sweep (a feasible and, where there is one, an infeasible), run
    again as `rigidfold pipeline` commands: the same report figures, the same row."""
    from rigidfold.sweep import row_of_report

    rows = table(serial / "results.parquet")
    picks = {r["verdict"]: r for r in rows}                  # one row per verdict
    for verdict, row in picks.items():
        out = tmp_path / verdict
        r = rigidfold("pipeline", "--example", row["input"], "--scale", str(row["scale"]),
                      "--thickness", f"{row['thickness_mm']}mm",
                      "--fold-limit", f"{row['fold_limit_deg']}deg", "--no-animation",
                      "-o", str(out))
        assert r.returncode == (0 if verdict == "feasible" else 3), r.stderr
        alone = json.loads((out / "report.json").read_text())
        swept = json.loads((serial / "runs" / row["folder"] / "report.json").read_text())
        assert alone["params"] == swept["params"]
        assert alone["verdict"] == swept["verdict"] == row["verdict"]
        assert alone["reasons"] == swept["reasons"]
        for stage in alone["stages"]:
            a, b = alone["stages"][stage], swept["stages"][stage]
            assert (a["status"], a["message"], a["figures"]) == (
                b["status"], b["message"], b["figures"]), stage
        expected = row_of_report(alone)
        assert {k: row[k] for k in expected if k not in TIMING_COLUMNS} == {
            k: v for k, v in expected.items() if k not in TIMING_COLUMNS}


def test_sweep_defaults_are_the_pipelines():
    import dataclasses

    from rigidfold.pipeline import PipelineParams
    from rigidfold.sweepfile import DEFAULTS

    defaults = {f.name: f.default for f in dataclasses.fields(PipelineParams)}
    assert {k: defaults[k] for k in DEFAULTS} == dict(DEFAULTS)
    # scale_mm is the millimetres per unit of one unitless FOLD input, not a parameter
    # to sweep across inputs (and a default in DEFAULTS would change every run's key)
    assert set(defaults) - set(DEFAULTS) == {"stages", "animation", "scale_mm", "unknown"}


@pytest.mark.slow   # 30-40 s each; the 2-worker LocalCluster table test stays fast
def test_killing_a_worker_mid_sweep_loses_no_run(sweep_file, serial):
    import distributed

    from rigidfold.sweep import local_cluster

    out = sweep_file.parent / "killed"
    with local_cluster(2) as cluster, distributed.Client(cluster) as client:
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        proc = subprocess.Popen([sys.executable, "-m", "rigidfold", "sweep", str(sweep_file),
                                 "-o", str(out), "--scheduler", cluster.scheduler_address],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                env=env)
        killed = None
        try:
            deadline = time.monotonic() + 300
            while killed is None and time.monotonic() < deadline and proc.poll() is None:
                busy = [w for w, keys in client.processing().items()
                        if any("rigidfold-run-" in str(k) for k in keys)]
                if busy:
                    pids = client.run(os.getpid)
                    os.kill(pids[busy[0]], signal.SIGKILL)
                    killed = busy[0]
                time.sleep(0.02)
            stdout, stderr = proc.communicate(timeout=600)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert killed is not None, "no task was seen running"
    assert proc.returncode == 0, stderr
    rows = table(out / "results.parquet")
    assert len(rows) == N_RUNS and all(r["status"] == "done" for r in rows)
    assert killed not in {r["worker"] for r in rows}      # its task ran again elsewhere
    assert without_timings(rows) == without_timings(table(serial / "results.parquet"))


def _session_processes(sid: int) -> list[int]:
    import psutil

    alive = []
    for p in psutil.process_iter():
        try:
            if os.getsid(p.pid) == sid:
                alive.append(p.pid)
        except (ProcessLookupError, PermissionError):
            pass
    return alive


@pytest.mark.slow   # 30-40 s each; the 2-worker LocalCluster table test stays fast
def test_ctrl_c_keeps_finished_rows_and_a_rerun_does_only_the_missing(sweep_file, serial):
    out = sweep_file.parent / "interrupted"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # its own session: the SIGINT below reaches the client and the cluster's worker
    # processes together, as Ctrl-C on a terminal reaches the foreground process group
    proc = subprocess.Popen([sys.executable, "-m", "rigidfold", "sweep", str(sweep_file),
                             "-o", str(out), "--workers", "2"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(list(out.glob("runs/*/row.json"))) < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "KeyboardInterrupt" not in stderr, stderr
    assert re.search(r"interrupted: \d+ of 8 runs have rows", stderr), stderr
    # no worker left behind (multiprocessing's resource tracker may take a moment to
    # see its client gone; a worker, which ignores SIGINT, would stay)
    deadline = time.monotonic() + 15
    while _session_processes(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _session_processes(proc.pid) == []
    kept = table(out / "results.parquet")
    finished = sorted(out.glob("runs/*/row.json"))
    assert 2 <= len(kept) < N_RUNS and len(kept) == len(finished)
    assert [json.loads(f.read_text()) for f in finished] == sorted(
        kept, key=lambda r: r["folder"])
    assert not [p for p in (out / "runs").iterdir() if p.name.startswith(".")]   # no debris
    before = {f: (f.stat().st_mtime_ns, f.read_bytes()) for f in finished}

    r = rigidfold("sweep", str(sweep_file), "-o", str(out), "--workers", "1")
    assert r.returncode == 0, r.stderr
    assert (f"{N_RUNS} runs ({len(kept)} finished before, {N_RUNS - len(kept)} run now)"
            in r.stdout)
    assert {f: (f.stat().st_mtime_ns, f.read_bytes()) for f in finished} == before
    rows = table(out / "results.parquet")
    assert without_timings(rows) == without_timings(table(serial / "results.parquet"))

    r = rigidfold("sweep", str(sweep_file), "-o", str(out), "--workers", "1")
    assert r.returncode == 0 and f"({N_RUNS} finished before, 0 run now)" in r.stdout


# ---------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("body, key", [
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nthikness = "0.5mm"\n',
     "parameters.thikness: unknown parameter"),
    ('[sweep]\nsurfaces = ["dome:n=2"]\n[parameters]\nscale = {start = 0.9, stop = 0.7, step = 0.1}\n',
     "parameters.scale: empty range"),
    ('[sweep]\n[parameters]\nscale = [0.7, 0.8]\n', "sweep.surfaces: missing"),
    ('[sweep]\nsurfaces = ["dome:n=2", "nowhere/bump.obj"]\n',
     "sweep.surfaces[1]: 'nowhere/bump.obj' does not exist"),
])
def test_malformed_sweep_file_exits_2_with_one_line_before_any_run(tmp_path, body, key):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    out = tmp_path / "out"
    r = rigidfold("sweep", str(f), "-o", str(out), "--workers", "2", timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert lines[0] == f"rigidfold sweep: error: {f}: " + lines[0].split(f"{f}: ", 1)[1]
    assert lines[0].split(f"{f}: ", 1)[1].startswith(key)
    assert not out.exists()                    # nothing started, nothing written
    assert "dashboard" not in r.stderr and r.stdout == ""


def test_a_failing_run_is_a_row_not_the_end_of_the_sweep(tmp_path):
    (tmp_path / "broken.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    f = tmp_path / "sweep.toml"
    f.write_text('[sweep]\nstages = ["design"]\n'
                 '[[runs]]\nsurface = "broken.obj"\n'
                 '[[runs]]\nsurface = "tri-tiling:n=1"\nscale = 0.9\n')
    out = tmp_path / "out"
    r = rigidfold("sweep", str(f), "-o", str(out), "--workers", "1", timeout=300)
    assert r.returncode == 0, r.stderr
    bad, good = table(out / "results.parquet")
    assert bad["status"] == "bad input" and bad["verdict"] is None
    assert "broken.obj" in bad["message"] and bad["report"] is None
    assert good["status"] == "done" and good["verdict"] is not None
    # a bad input is an answer: the next run does not repeat it
    r = rigidfold("sweep", str(f), "-o", str(out), "--workers", "1", timeout=300)
    assert "(2 finished before, 0 run now)" in r.stdout


def test_files_travel_to_the_cluster_workers_as_bytes(tmp_path):
    """A crease pattern from another tool and a machine profile given as a file reach the
    workers of a 2-process cluster with the tasks (no shared path is read there)."""
    svg = ROOT / "tests" / "data" / "corpus" / "origamisimulator" / "simpleVertex.svg"
    (tmp_path / "in").mkdir()
    (tmp_path / "in" / "vertex.svg").write_bytes(svg.read_bytes())
    profile = (ROOT / "rig" / "machines" / "laser-grbl.toml").read_text()
    assert "bed_mm = [400.0, 400.0]" in profile     # this drawing is 543 mm wide: a big bed
    (tmp_path / "in" / "my-laser.toml").write_text(
        profile.replace("bed_mm = [400.0, 400.0]", "bed_mm = [1000.0, 1000.0]"))
    f = tmp_path / "in" / "sweep.toml"
    f.write_text('[sweep]\ncrease_patterns = ["vertex.svg"]\nstages = ["fold", "gcode"]\n'
                 '[parameters]\nmachine = "my-laser.toml"\nfold_limit = [150, 170]\n')
    out = tmp_path / "out"
    r = rigidfold("sweep", str(f), "-o", str(out), "--workers", "2")
    assert r.returncode == 0, r.stderr
    rows = table(out / "results.parquet")
    assert len(rows) == 2 and all(row["status"] == "done" for row in rows), rows
    for row in rows:
        assert row["input_kind"] == "crease pattern" and row["fold_status"] is not None
        report = json.loads((out / "runs" / row["folder"] / "report.json").read_text())
        assert report["input"]["kind"] == "crease pattern"
        assert report["stages"]["gcode"]["figures"]["machine"] == "my-laser"
        assert row["worker"].startswith("tcp://")
        assert (out / "runs" / row["folder"] / "job.gcode").is_file()


def test_an_exception_in_a_run_becomes_an_error_row(tmp_path):
    s = tmp_path / "s.toml"
    s.write_text('[sweep]\nsurfaces = ["tri-tiling:n=1"]\nstages = ["design"]\n')
    task = Task.of(read_sweep(s).runs[0])
    broken = Task(**{**task.__dict__, "params": {**task.params, "no_such_parameter": 1}})
    out = execute_run(broken)
    assert out["row"]["status"] == "error"
    assert out["row"]["message"].startswith("TypeError: ")
    assert out["row"]["run"] == task.key and out["row"]["verdict"] is None


# ---------------------------------------------------------------------------- summary
def test_summary_links_every_report_and_plots_the_verdicts(serial):
    from PIL import Image

    from rigidfold.sweepreport import VERDICT_COLOURS, outcome_of

    page = (serial / "summary.html").read_text()
    rows = table(serial / "results.parquet")
    links = re.findall(r"<a href='([^']+)'>report</a>", page)
    assert sorted(links) == sorted(r["report"] for r in rows)
    assert all((serial / link).is_file() for link in links)
    pngs = re.findall(r"src='data:image/png;base64,([^']+)'", page)
    inputs = {r["input"] for r in rows}
    assert len(pngs) == len(inputs)
    present = set()
    for data in pngs:
        img = Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB")
        pixels = np.asarray(img).reshape(-1, 3)
        for outcome, hexcode in VERDICT_COLOURS.items():
            rgb = [int(hexcode[i:i + 2], 16) for i in (1, 3, 5)]
            if (pixels == rgb).all(axis=1).sum() >= 30:       # a marker's face, not a fleck
                present.add(outcome)
    assert present == {outcome_of(r) for r in rows}       # each verdict drawn, no other


def test_example_sweep_lists_its_runs():
    r = rigidfold("sweep", "--example", "--dry-run", timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1].startswith(f"{N_RUNS} runs (product)")
    shown = rigidfold("sweep", "--print-example", timeout=60).stdout
    assert shown == (ROOT / "rigidfold" / "example_sweep.toml").read_text()


def test_the_readme_prints_the_example_sweep():
    readme = (ROOT / "README.md").read_text()
    assert (ROOT / "rigidfold" / "example_sweep.toml").read_text() in readme


def test_the_tuck_variants_parameters_reach_the_pipeline(tmp_path):
    """``truncation`` and ``twist`` (degrees in the file, radians inside) expand like any
    other parameter and build the PipelineParams the run hands to the pipeline."""
    import math

    from rigidfold.errors import InputError
    from rigidfold.pipeline import PipelineParams
    from rigidfold.sweepfile import parse_sweep

    doc = {"sweep": {"surfaces": ["dome:n=2"], "stages": ["design"]},
           "parameters": {"tuck": "twist", "truncation": [0.2, 0.3], "twist": "20deg"}}
    runs = parse_sweep(doc, base=tmp_path).runs
    assert [r.params["truncation"] for r in runs] == [0.2, 0.3]
    assert all(math.isclose(r.params["twist"], math.radians(20)) for r in runs)
    p = PipelineParams(**runs[1].params)
    assert (p.tuck, p.truncation, p.twist) == ("twist", 0.3, runs[1].params["twist"])
    with pytest.raises(InputError, match="parameters.truncation"):
        parse_sweep({**doc, "parameters": {"truncation": 1.0}}, base=tmp_path)
