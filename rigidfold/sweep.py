"""Design-space sweeps: every run of a sweep file through the pipeline, on Dask.

:func:`run_sweep` takes a :class:`~rigidfold.sweepfile.Sweep` and an output directory and
runs each run that has not finished yet — serially in this process, or as tasks on a
``dask.distributed`` cluster (an embedded :class:`~distributed.LocalCluster`, or an
existing scheduler) — and writes, as each run completes, its folder
``OUT/runs/<input>-<key16>/`` (the pipeline's files and ``row.json``), then
``OUT/results.parquet``, ``OUT/results.csv`` and ``OUT/summary.html``.

What travels
------------
Inputs travel with the tasks: the client reads each distinct input file (and a machine
profile given as a file) once, ``client.scatter``\\ s its bytes, and every task that uses
it takes that future as an argument, so Dask moves each file to each worker at most
once. Outputs travel back: a task runs the pipeline into a temporary directory on its
worker and returns the files it wrote as bytes, which the client writes into the run's
folder. So workers need no shared file system and nothing but ``pip install
'rigidfold[sweep]'``; only the client touches ``OUT``.

One run
-------
:func:`execute_run` is the task: it runs :func:`run_one` (the one call of the pipeline)
and turns *any* outcome into a row — a verdict (feasible, infeasible, incomplete) with
``status = "done"``; ``"bad input"`` when the pipeline refused the input
(:class:`~rigidfold.errors.InputError`); ``"error"`` with the exception's type and
message for anything else. The client adds ``"error"`` rows for tasks Dask gave up on
(a worker that died :data:`allowed-failures <distributed.scheduler.allowed-failures>`
times). A failed run is a row, never the end of the sweep.

Resuming
--------
A run's folder is complete when its ``row.json`` holds the run's key and the status
``"done"`` or ``"bad input"`` (both are answers that a re-run would repeat). The folder
is assembled under a temporary name and renamed into place, so an interrupted run
leaves no folder that looks finished. A re-run of the same sweep skips complete folders
and runs the others (``"error"`` rows included).
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import socket
import tempfile
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from .errors import InputError, RigidfoldError
from .sweepfile import STAGES, Run, Sweep

__all__ = ["COLUMNS", "TIMING_COLUMNS", "Task", "SweepOutcome", "execute_run", "run_one",
           "row_of_report", "run_sweep", "local_cluster", "require_dask", "read_rows",
           "write_tables", "finished_row"]

FINISHED = ("done", "bad input")
Progress = Callable[[Mapping[str, Any]], None]


# ============================================================================ columns
#: The results table: (column, arrow type name), in order. Parameters in canonical units.
COLUMNS: tuple[tuple[str, str], ...] = (
    ("index", "int64"), ("run", "string"), ("folder", "string"), ("input", "string"),
    ("input_kind", "string"),
    ("tuck", "string"), ("truncation", "float64"), ("twist_deg", "float64"),
    ("scale", "float64"), ("depth_factor", "float64"),
    ("digons", "bool"), ("fold_limit_deg", "float64"), ("fit_weight", "float64"),
    ("fit", "bool"), ("max_iterations", "int64"), ("max_seconds", "float64"),
    ("thickness_mm", "float64"), ("material", "string"), ("vertex_relief_mm", "float64"),
    ("sim_mode", "string"), ("machine", "string"), ("stages", "string"),
    ("status", "string"), ("verdict", "string"), ("message", "string"),
    *((f"{s}_status", "string") for s in STAGES),
    ("iterations", "int64"), ("final_residual", "float64"), ("hausdorff_mm", "float64"),
    ("dof", "int64"), ("final_fraction", "float64"), ("first_collision_fraction", "float64"),
    ("first_clash_fraction", "float64"), ("smallest_clearance_mm", "float64"),
    ("suggested_relief_mm", "float64"), ("machine_seconds", "float64"),
    ("report", "string"),
    ("seconds", "float64"), *((f"{s}_seconds", "float64") for s in STAGES),
    ("worker", "string"),
)
#: Columns that depend on where and when a run ran, not on what it computed.
TIMING_COLUMNS: tuple[str, ...] = ("seconds", *(f"{s}_seconds" for s in STAGES), "worker")

_PARAM_COLUMNS = ("tuck", "truncation", "scale", "depth_factor", "digons", "fit_weight", "fit",
                  "max_iterations", "max_seconds", "thickness_mm", "material",
                  "vertex_relief_mm", "sim_mode", "machine")


def _empty_row() -> dict[str, Any]:
    return {name: None for name, _ in COLUMNS}


# ============================================================================ one run
@dataclass(frozen=True)
class Task:
    """What a worker needs to do one run (plain, picklable data; the input's bytes come
    as a separate argument of :func:`execute_run`, scattered once per input).

    Attributes
    ----------
    key, folder : str
        The run's key and folder name (:class:`~rigidfold.sweepfile.Run`).
    index : int
    input : str
        The input as the sweep file names it.
    input_kind : str
        ``"example"``, ``"surface"`` or ``"crease pattern"``.
    input_name : str
        The example's canonical spec, or the file's name (kept on the worker, so that
        the pipeline sees the same suffix).
    params : dict
        Normalised pipeline parameters.
    stages : tuple of str
    machine_name : str or None
        The machine profile's file name when it travels as bytes.
    """

    key: str
    folder: str
    index: int
    input: str
    input_kind: str
    input_name: str
    params: dict[str, Any]
    stages: tuple[str, ...]
    machine_name: str | None = None

    @classmethod
    def of(cls, run: Run) -> "Task":
        return cls(run.key, run.folder, run.index, run.source.text, run.source.kind,
                   run.source.spec, dict(run.params), run.stages,
                   None if run.machine_file is None else run.machine_file.name)


def run_one(source: Any, params: Mapping[str, Any], stages: Sequence[str],
            out_dir: Path) -> dict[str, Any]:
    """The one call of the pipeline: run it on ``source`` into ``out_dir`` and return its
    report document (``report.json``)."""
    from .pipeline import PipelineParams, run_pipeline

    result = run_pipeline(source, PipelineParams(**params, stages=tuple(stages),
                                                 animation=False), out_dir)
    return result.to_json()


def execute_run(task: Task, input_bytes: bytes | None = None,
                machine_bytes: bytes | None = None) -> dict[str, Any]:
    """Run one task in a temporary directory and return ``{"row": ..., "files": ...}``:
    its results row and every file it wrote (relative path → bytes). Never raises for
    a failing run: the row says what happened (module notes)."""
    t0 = time.perf_counter()
    row = _task_row(task)
    row["worker"] = _worker_name()
    files: dict[str, bytes] = {}
    with tempfile.TemporaryDirectory(prefix="rigidfold-run-") as tmp:
        work = Path(tmp)
        out = work / "run"
        params = dict(task.params)
        try:
            if task.input_kind == "example":
                from .examples import example

                source: Any = example(task.input_name)
            else:
                source = work / "input" / task.input_name
                source.parent.mkdir()
                source.write_bytes(input_bytes or b"")
            if task.machine_name is not None:
                m = work / "machine" / task.machine_name
                m.parent.mkdir()
                m.write_bytes(machine_bytes or b"")
                params["machine"] = str(m)
            report = run_one(source, params, task.stages, out)
            row.update(row_of_report(report))
            row["status"] = "done"
        except InputError as err:
            row.update(status="bad input", message=_one_line(str(err)))
        except Exception as err:                      # a bug: still a row, never the end
            where = traceback.extract_tb(err.__traceback__)[-1]
            row.update(status="error", message=_one_line(
                f"{type(err).__name__}: {err} ({Path(where.filename).name}:{where.lineno})"))
        if out.is_dir():
            for f in sorted(out.rglob("*")):
                if f.is_file():
                    files[f.relative_to(out).as_posix()] = f.read_bytes()
    row["seconds"] = time.perf_counter() - t0
    return {"row": row, "files": files}


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()} (serial)"


def _task_row(task: Task) -> dict[str, Any]:
    row = _empty_row()
    p = task.params
    row.update(index=task.index, run=task.key, folder=task.folder, input=task.input,
               input_kind=task.input_kind, stages=",".join(task.stages),
               fold_limit_deg=math.degrees(p["fold_limit"]), twist_deg=math.degrees(p["twist"]),
               report=f"runs/{task.folder}/report.html")
    row.update({c: p[c] for c in _PARAM_COLUMNS})
    return row


def _get(doc: Any, *path: str) -> Any:
    for k in path:
        if not isinstance(doc, Mapping):
            return None
        doc = doc.get(k)
    return doc


def _float(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def row_of_report(report: Mapping[str, Any]) -> dict[str, Any]:
    """The results columns a pipeline report (``report.json``) fills: verdict, first
    reason, each stage's status and seconds, and the key figures (None where a stage did
    not run or does not report one)."""
    st = report.get("stages") or {}
    row: dict[str, Any] = {"verdict": report.get("verdict"),
                           "message": _one_line((report.get("reasons") or [""])[0])}
    for s in STAGES:
        row[f"{s}_status"] = _get(st, s, "status")
        row[f"{s}_seconds"] = _float(_get(st, s, "seconds"))
    d = _get(st, "design", "figures") or {}
    res = d.get("final_residual") or {}
    row["iterations"] = d.get("iterations")
    row["final_residual"] = max((abs(v) for v in res.values() if _float(v) is not None),
                                default=None)
    row["hausdorff_mm"] = _float(_get(d, "fit_to_input_surface", "hausdorff_mm"))
    f = _get(st, "fold", "figures") or {}
    row["dof"] = f.get("dof")
    # progress of the fold stage's path towards its goal (1: got there; flat for a
    # design), fold.json's final_fraction: it was headed "fold_fraction", which fold.json
    # uses for how far folded (0 at flat), the opposite reading for an unfolded design
    row["final_fraction"] = _float(f.get("final_fraction"))
    row["first_collision_fraction"] = _float(_get(f, "first_collision", "fraction"))
    s = _get(st, "simulate", "figures") or {}
    row["first_clash_fraction"] = _float(s.get("first_clash_fraction"))
    row["smallest_clearance_mm"] = _float(s.get("smallest_clearance_mm"))
    row["suggested_relief_mm"] = _float(_get(st, "simulate", "result", "first_clash",
                                             "suggested_relief_mm"))
    row["machine_seconds"] = _float(_get(st, "gcode", "figures", "estimated_seconds"))
    return row


# ============================================================================ storage
def finished_row(out_dir: Path, run: Run) -> dict[str, Any] | None:
    """The stored row of ``run`` if its folder is complete (module notes), else None."""
    f = Path(out_dir) / "runs" / run.folder / "row.json"
    try:
        row = json.loads(f.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(row, dict) or row.get("run") != run.key or row.get("status") not in FINISHED:
        return None
    return row


def _store(out_dir: Path, outcome: Mapping[str, Any]) -> dict[str, Any]:
    """Write one run's files and ``row.json`` into its folder, atomically as a folder."""
    row = dict(outcome["row"])
    runs = out_dir / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    final = runs / row["folder"]
    tmp = Path(tempfile.mkdtemp(prefix=f".{row['folder']}.", dir=runs))
    try:
        for rel, data in outcome["files"].items():
            p = tmp / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(data)
        if not (tmp / "report.html").is_file():
            row["report"] = None
        (tmp / "row.json").write_text(json.dumps(_json_ready(row), indent=1) + "\n",
                                      encoding="utf-8")
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return row


def _json_ready(row: Mapping[str, Any]) -> dict[str, Any]:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in row.items()}


def read_rows(out_dir: Path, runs: Iterable[Run]) -> list[dict[str, Any]]:
    """The stored rows of ``runs`` (any status), in run order; runs without one are
    left out."""
    rows = []
    for run in runs:
        f = Path(out_dir) / "runs" / run.folder / "row.json"
        try:
            row = json.loads(f.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(row, dict) and row.get("run") == run.key:
            rows.append(row)
    return rows


def _arrow_schema():
    import pyarrow as pa

    types = {"int64": pa.int64(), "float64": pa.float64(), "string": pa.string(),
             "bool": pa.bool_()}
    return pa.schema([(name, types[t]) for name, t in COLUMNS])


def write_tables(out_dir: Path, rows: Sequence[Mapping[str, Any]]) -> dict[str, Path]:
    """Write ``results.parquet`` and ``results.csv`` (one row per run, :data:`COLUMNS`),
    each atomically."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    from .atomic import atomic_path

    table = pa.Table.from_pylist([{c: r.get(c) for c, _ in COLUMNS} for r in rows],
                                 schema=_arrow_schema())
    out = {"parquet": Path(out_dir) / "results.parquet", "csv": Path(out_dir) / "results.csv"}
    with atomic_path(out["parquet"]) as tmp:
        pq.write_table(table, tmp)
    with atomic_path(out["csv"]) as tmp:
        pacsv.write_csv(table, tmp)
    return out


# ============================================================================ dask
def require_dask():
    """Import ``distributed``, or raise InputError naming the extra to install."""
    try:
        import distributed
    except ImportError:
        raise InputError("a sweep needs dask.distributed and pyarrow: pip install "
                         "'rigidfold[sweep]'") from None
    return distributed


def dashboard_available() -> bool:
    """Whether bokeh is installed here, so that a local scheduler serves its dashboard."""
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


def local_cluster(n_workers: int):
    """An embedded LocalCluster of ``n_workers`` single-threaded worker processes.

    The workers ignore SIGINT (a preload, so a restarted worker does too): Ctrl-C on the
    terminal reaches the whole process group, and it is the client that cancels the
    sweep and shuts the cluster down. The scheduler's HTTP server (the dashboard when
    bokeh is installed) listens on a free port, so that several sweeps can run at once.
    """
    distributed = require_dask()
    import logging

    return distributed.LocalCluster(
        n_workers=n_workers, threads_per_worker=1, processes=True,
        dashboard_address=":0",
        # CRITICAL: shutting a cluster down races its workers' heartbeats (dask logs that
        # as an error with a traceback); a run's own failure is in its row, not a log
        silence_logs=logging.CRITICAL, preload=["rigidfold.sweepworker"])


@dataclass(frozen=True)
class SweepOutcome:
    """What :func:`run_sweep` did.

    Attributes
    ----------
    rows : list of dict
        Every stored row of the sweep's runs (finished before or now), in run order.
    total : int
        Runs in the sweep.
    skipped : int
        Runs already complete before this call.
    ran : int
        Runs completed (any status) by this call.
    interrupted : bool
        True when a KeyboardInterrupt cancelled the rest.
    files : dict
        ``parquet``, ``csv``, ``summary`` paths.
    """

    rows: list[dict[str, Any]]
    total: int
    skipped: int
    ran: int
    interrupted: bool
    files: dict[str, Path]

    @property
    def errors(self) -> int:
        return sum(r.get("status") == "error" for r in self.rows)


def run_sweep(sweep: Sweep, out_dir: str | os.PathLike, *, client: Any = None,
              progress: Progress | None = None) -> SweepOutcome:
    """Run every unfinished run of ``sweep`` and write its folders, tables and summary.

    Parameters
    ----------
    sweep : Sweep
        From :func:`rigidfold.sweepfile.read_sweep`.
    out_dir : path
        Created if missing; see the module notes for its layout.
    client : distributed.Client, optional
        Submit the runs as tasks to this client's cluster; None runs them one after
        another in this process (the same function, the same rows).
    progress : callable, optional
        Called with ``{"event": "start", "total", "skipped", "pending"}``, then
        ``{"event": "run", "row", "completed", "pending"}`` per finished run.

    Returns
    -------
    SweepOutcome
        On Ctrl-C the remaining tasks are cancelled, the finished rows kept and written
        to the tables and the summary, and ``interrupted`` is True (the caller decides
        the exit status).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    emit = progress or (lambda event: None)
    pending = [r for r in sweep.runs if finished_row(out, r) is None]
    skipped = len(sweep.runs) - len(pending)
    emit({"event": "start", "total": len(sweep.runs), "skipped": skipped,
          "pending": len(pending)})
    ran = 0
    interrupted = False

    def done(outcome: Mapping[str, Any]) -> None:
        nonlocal ran
        row = _store(out, outcome)
        ran += 1
        emit({"event": "run", "row": row, "completed": ran, "pending": len(pending)})

    try:
        if client is None:
            for run in pending:
                done(execute_run(Task.of(run), run.source.read_bytes(), _machine_bytes(run)))
        else:
            _run_on_dask(client, pending, done)
    except KeyboardInterrupt:
        interrupted = True
    rows = read_rows(out, sweep.runs)
    files = write_tables(out, rows)
    from .sweepreport import write_summary

    files["summary"] = write_summary(out / "summary.html", sweep, rows,
                                     interrupted=interrupted)
    return SweepOutcome(rows, len(sweep.runs), skipped, ran, interrupted, files)


def _machine_bytes(run: Run) -> bytes | None:
    return None if run.machine_file is None else run.machine_file.read_bytes()


def _run_on_dask(client: Any, pending: Sequence[Run], done: Callable[[Mapping], None]) -> None:
    distributed = require_dask()
    data: dict[Path, Any] = {}

    def scattered(path: Path | None) -> Any:
        if path is None:
            return None
        if path not in data:
            data[path] = client.scatter(path.read_bytes(), hash=True)
        return data[path]

    futures = {}
    for run in pending:
        fut = client.submit(execute_run, Task.of(run), scattered(run.source.path),
                            scattered(run.machine_file), key=f"rigidfold-run-{run.key}")
        futures[fut] = run
    try:
        for fut in distributed.as_completed(list(futures)):
            run = futures[fut]
            try:
                outcome = fut.result()
            except distributed.client.FutureCancelledError:
                continue
            except Exception as err:                  # e.g. KilledWorker: Dask gave up
                row = _task_row(Task.of(run))
                row.update(status="error", message=_one_line(f"{type(err).__name__}: {err}"))
                outcome = {"row": row, "files": {}}
            done(outcome)
            fut.release()
    except BaseException:
        client.cancel([f for f in futures if not f.done()], force=True)
        raise
