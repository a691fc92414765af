"""Sweeps on Dask (issue 17): serial against a 2-worker LocalCluster, and the per-task
overhead from 16 to 256 tiny runs.

1. **16 designs of about 1k pattern vertices** (four bundled surfaces x four tuck
   scales, stages design and develop): wall time of :func:`rigidfold.sweep.run_sweep`
   serially in this process and on an embedded 2-worker LocalCluster (started before the
   clock; its start-up is reported on its own). The ratio serial / cluster is the
   speed-up (ideal 2 on two idle cores). The per-task overhead is the worker time not
   spent inside runs, per run: ``(workers x wall - sum of run seconds) / runs`` (for
   the serial case, ``wall - sum``), the run seconds measured by the task itself.
2. **Tiny runs** (``tri-tiling:n=1``, design only, a few ms of work each) at 16, 64 and
   256 runs, serially and on the cluster: the same overhead per task, so its growth with
   the number of tasks shows.

Every figure is measured in this run; the machine's load average (``os.getloadavg``) is
recorded beside them, since a loaded machine moves the ratio.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from pathlib import Path

from rigidfold.examples import example
from rigidfold.sweep import local_cluster, require_dask, run_sweep
from rigidfold.sweepfile import read_sweep
from rigidfold.tessellate import tessellate

from .common import print_table, write_results

SURFACES = ("dome", "saddle", "bell", "wavy")
SCALES = (0.75, 0.8, 0.85, 0.9)
TINY = (16, 64, 256)
WORKERS = 2


def n_for_vertices(target: int = 1000) -> int:
    """The lattice size n at which a dome's tessellation first has >= target vertices."""
    n = 3
    while tessellate(example(f"dome:n={n}"), scale=0.8).n_vertices < target:
        n += 1
    return n


def _write(d: Path, name: str, text: str):
    f = d / name
    f.write_text(text, encoding="utf-8")
    return read_sweep(f)


def design_sweep(d: Path, n: int):
    surfaces = ", ".join(f'"{s}:n={n}"' for s in SURFACES)
    return _write(d, "designs.toml", f"""
[sweep]
surfaces = [{surfaces}]
stages = ["design", "develop"]
[parameters]
scale = [{", ".join(map(str, SCALES))}]
""")


def tiny_sweep(d: Path, runs: int):
    return _write(d, f"tiny{runs}.toml", f"""
[sweep]
surfaces = ["tri-tiling:n=1"]
stages = ["design"]
[parameters]
scale = {{start = 0.5, stop = 0.95, num = {runs}}}
""")


def timed(sweep, out: Path, client=None) -> dict:
    t0 = time.perf_counter()
    outcome = run_sweep(sweep, out, client=client)
    wall = time.perf_counter() - t0
    assert outcome.ran == len(sweep.runs) and not outcome.errors, "a run failed"
    inside = sum(r["seconds"] for r in outcome.rows)
    workers = 1 if client is None else WORKERS
    return {"runs": len(sweep.runs), "wall_s": wall, "run_s_sum": inside,
            "overhead_per_task_ms": 1e3 * (workers * wall - inside) / len(sweep.runs)}


def main(tiny_sizes: tuple[int, ...] = TINY) -> None:
    distributed = require_dask()
    load_before = os.getloadavg()
    n = n_for_vertices(1000)
    vertices = tessellate(example(f"dome:n={n}"), scale=0.8).n_vertices
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        d = Path(tmp)
        designs = design_sweep(d, n)
        serial = timed(designs, d / "serial")
        t0 = time.perf_counter()
        with local_cluster(WORKERS) as cluster, distributed.Client(cluster) as client:
            client.wait_for_workers(WORKERS)
            startup = time.perf_counter() - t0
            cluster_row = timed(designs, d / "cluster", client)
            tiny = []
            for runs in tiny_sizes:
                s = tiny_sweep(d, runs)
                tiny.append(({"mode": "serial", **timed(s, d / f"tiny{runs}-serial")},
                             {"mode": f"{WORKERS} workers",
                              **timed(s, d / f"tiny{runs}-cluster", client)}))
    load_after = os.getloadavg()
    ratio = serial["wall_s"] / cluster_row["wall_s"]
    rows.append({"case": f"16 designs (~{vertices} vertices)", "mode": "serial", **serial})
    rows.append({"case": f"16 designs (~{vertices} vertices)", "mode": f"{WORKERS} workers",
                 **cluster_row, "speedup": ratio})
    for a, b in tiny:
        rows.append({"case": "tiny runs", **a})
        rows.append({"case": "tiny runs", **b, "speedup": a["wall_s"] / b["wall_s"]})
    cols = ["case", "mode", "runs", "wall_s", "run_s_sum", "overhead_per_task_ms", "speedup"]
    print_table(f"sweep: serial vs a {WORKERS}-worker LocalCluster (cluster start-up "
                f"{startup:.1f} s, not in the wall times; load average "
                f"{load_before[0]:.1f} before, {load_after[0]:.1f} after, "
                f"{os.cpu_count()} cores)", rows, cols)
    path = write_results("bench_sweep", rows, {
        "speedup_16_designs": ratio, "cluster_startup_s": startup,
        "pattern_vertices": vertices, "lattice_n": n, "workers": WORKERS,
        "cores": os.cpu_count(), "load_average_before": list(load_before),
        "load_average_after": list(load_after),
        "notes": "overhead_per_task_ms = (workers x wall - sum of in-task run seconds) / "
                 "runs; wall times exclude the cluster's start-up"})
    print(f"speed-up serial / {WORKERS} workers on 16 designs: {ratio:.2f} (ideal "
          f"{WORKERS}); results in {path}")
    if not math.isfinite(ratio):  # pragma: no cover
        raise SystemExit("no ratio measured")


if __name__ == "__main__":
    import sys

    # python -m benchmarks.bench_sweep [16,64]: fewer tiny-run sizes on a busy machine
    main(tuple(int(x) for x in sys.argv[1].split(",")) if len(sys.argv) > 1 else TINY)
