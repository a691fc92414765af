"""``rigidfold sweep``: a design-space sweep on a Dask cluster (extra ``sweep``).

A few lines around :func:`rigidfold.sweepfile.read_sweep` and
:func:`rigidfold.sweep.run_sweep`: the cluster (embedded LocalCluster, an existing
scheduler, or none with ``--workers 1``), the progress line and the exit status.

Exit codes: 0 every run has a row (whatever its verdict: an infeasible design is an
answer); 2 a malformed sweep file or bad usage, before any run starts; 3 the sweep ran
to the end but some run ended in an error (its row says which); 130 interrupted
(finished rows kept).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any, Mapping

from ..errors import InputError
from ._common import EXIT_INVALID, EXIT_OK

EXAMPLE_SWEEP = Path(__file__).resolve().parents[1] / "example_sweep.toml"


def _workers(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {n}")
    return n


def add_sweep_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``rigidfold sweep`` (see :func:`cmd_sweep`)."""
    p.add_argument("input", nargs="?", metavar="SWEEP.toml",
                   help="the sweep file (surfaces, parameter lists and ranges, stages)")
    p.add_argument("--example", action="store_true",
                   help="run the bundled example sweep (printed by --print-example)")
    p.add_argument("--print-example", action="store_true",
                   help="print the bundled example sweep file and exit")
    p.add_argument("-o", "--output", metavar="DIR",
                   help="results.parquet, results.csv, summary.html and runs/ go here")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="submit to an existing Dask scheduler (tcp://head:8786)")
    where.add_argument("--workers", type=_workers, default=None, metavar="N",
                       help="worker processes of the embedded local cluster (default: "
                            "one per core); 1 runs serially in this process")
    p.add_argument("--dry-run", action="store_true",
                   help="check the sweep file and list its runs without running them")
    p.add_argument("-q", "--quiet", action="store_true")


class _ProgressLine:
    """One redrawn status line on a terminal (nothing in pipes or with CI set)."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled and sys.stderr.isatty() and not os.environ.get("CI")
        self.t0 = time.monotonic()
        self.counts: dict[str, int] = {}
        self.total = self.skipped = 0
        self.drawn = False

    def __call__(self, event: Mapping[str, Any]) -> None:
        if event["event"] == "start":
            self.total, self.skipped = event["total"], event["skipped"]
        elif event["event"] == "run":
            row = event["row"]
            k = row.get("verdict") or row.get("status")
            self.counts[k] = self.counts.get(k, 0) + 1
        if not self.enabled:
            return
        done = self.skipped + sum(self.counts.values())
        parts = ", ".join(f"{n} {k}" for k, n in sorted(self.counts.items()))
        line = (f"sweep: {done}/{self.total} runs"
                + (f" ({self.skipped} finished before)" if self.skipped else "")
                + (f"; {parts}" if parts else "")
                + f"  {time.monotonic() - self.t0:6.0f} s")
        sys.stderr.write("\r" + line[:118].ljust(118))
        sys.stderr.flush()
        self.drawn = True

    def end(self) -> None:
        if self.drawn:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.drawn = False


def cmd_sweep(args: argparse.Namespace) -> int:
    from ..sweepfile import read_sweep

    if args.print_example:
        sys.stdout.write(EXAMPLE_SWEEP.read_text(encoding="utf-8"))
        return EXIT_OK
    if (args.input is None) == (not args.example):
        raise InputError("give a SWEEP.toml file or --example (not both)")
    sweep = read_sweep(EXAMPLE_SWEEP if args.example else args.input)
    if args.dry_run:
        for r in sweep.runs:
            vary = " ".join(f"{f}={r.params[f]:g}" if isinstance(r.params[f], float)
                            else f"{f}={r.params[f]}" for f in sweep.varying)
            print(f"{r.index:4d}  {r.folder}  {r.source.text}  {vary}")
        print(f"{len(sweep.runs)} runs ({sweep.mode}); stages {', '.join(sweep.stages)}")
        return EXIT_OK
    if args.output is None:
        raise InputError("-o DIR is required (where the results and runs go)")
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory")
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise InputError("a sweep needs pyarrow and dask.distributed: pip install "
                         "'rigidfold[sweep]'") from None
    from ..atomic import write_bytes_atomic
    from ..sweep import dashboard_available, local_cluster, require_dask, run_sweep

    workers = args.workers if args.workers is not None else (os.cpu_count() or 1)
    serial = args.scheduler is None and workers == 1
    cluster = client = None
    bar = _ProgressLine(enabled=not args.quiet)
    try:
        if not serial:
            distributed = require_dask()
            if args.scheduler is not None:
                try:
                    client = distributed.Client(args.scheduler, timeout="20s")
                except (OSError, TimeoutError) as err:
                    raise InputError(f"cannot reach the scheduler {args.scheduler}: "
                                     f"{err}") from None
            else:
                cluster = local_cluster(workers)
                client = distributed.Client(cluster)
            # a local scheduler serves the dashboard only when bokeh is installed
            link = (client.dashboard_link if args.scheduler is not None
                    or dashboard_available() else None)
            if not args.quiet:
                n = len(client.scheduler_info(n_workers=-1).get("workers", {}))
                where = args.scheduler or f"a local cluster of {workers} worker processes"
                print(f"sweep: {len(sweep.runs)} runs on {where} ({n} workers connected)"
                      + (f"; dashboard {link}" if link else ""), file=sys.stderr)
        out.mkdir(parents=True, exist_ok=True)
        write_bytes_atomic(out / "sweep.toml", sweep.path.read_bytes())
        outcome = run_sweep(sweep, out, client=client, progress=bar)
    finally:
        bar.end()
        _close(client, cluster)
    counts: dict[str, int] = {}
    for r in outcome.rows:
        k = r.get("verdict") or r.get("status")
        counts[k] = counts.get(k, 0) + 1
    tally = ", ".join(f"{n} {k}" for k, n in sorted(counts.items())) or "no rows"
    if outcome.interrupted:
        print(f"rigidfold sweep: interrupted: {len(outcome.rows)} of {outcome.total} runs "
              f"have rows ({tally}), kept in {out / 'results.parquet'}; run the same "
              "command again to do the rest", file=sys.stderr)
        return 130
    if not args.quiet:
        print(f"{out}/: {outcome.total} runs ({outcome.skipped} finished before, "
              f"{outcome.ran} run now): {tally}; results.parquet, results.csv, "
              "summary.html")
    return EXIT_INVALID if outcome.errors else EXIT_OK


def _close(client: Any, cluster: Any) -> None:
    """Close the client and the embedded cluster, ignoring a second Ctrl-C meanwhile, and
    return only when the cluster's worker processes are gone (a worker still inside a
    cancelled run gets 10 s, then SIGKILL)."""
    import threading

    import psutil                                     # a dependency of distributed

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    children = []
    for nanny in (cluster.workers.values() if cluster is not None else ()):
        pid = getattr(getattr(nanny, "process", None), "pid", None)
        if pid:
            try:
                children.append(psutil.Process(pid))
            except psutil.NoSuchProcess:
                pass
    try:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close(timeout=10)
    finally:
        _, alive = psutil.wait_procs(children, timeout=10)
        for p in alive:
            try:
                p.kill()
            except psutil.NoSuchProcess:
                pass
        psutil.wait_procs(alive, timeout=5)
        if main:
            signal.signal(signal.SIGINT, previous)
