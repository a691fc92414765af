"""The full ``rigidfold design`` command, stage by stage, in a fresh process (issue 18).

``python -m benchmarks.design_stages SPEC OUTDIR`` runs the real command line,
``rigidfold design --example SPEC --scale 0.8 -q -o OUTDIR``, in this process with a
wall-clock timer wrapped around each stage function it calls (tessellate, solve, develop,
and each writer), and prints one JSON line: total and per-stage times, the solve's own
split (its Newton/fitting iterations vs the verification after them, from its history),
the exit code, and the process's peak resident memory (``VmHWM``). A fresh process so
that the peak memory is that of one design, not of the benchmark that launched it.
Stages the command calls through a name it imported before the timers were put in place
are not split out; their time shows up in ``other``.
"""

from __future__ import annotations

import functools
import importlib
import json
import resource
import sys
import time

#: (module, function, stage): the functions ``design`` calls, in pipeline order.
STAGES = [
    ("rigidfold.tessellate", "tessellate", "tessellate"),
    ("rigidfold.solve", "solve", "solve"),
    ("rigidfold.develop", "develop", "develop"),
    ("rigidfold.export", "write_design_fold", "write pattern.fold"),
    ("rigidfold.svgwrite", "write_svg", "write crease_pattern.svg"),
    ("rigidfold.export", "write_dxf", "write crease_pattern.dxf"),
    ("rigidfold.export", "write_pdf", "write crease_pattern.pdf"),
]


def _peak_rss_mib() -> float:
    """This process's peak resident memory: ``VmHWM`` (reset by ``exec``, unlike
    ``ru_maxrss``, which a child started by a big benchmark process inherits from it)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main(argv: list[str]) -> int:
    spec, out = argv[0], argv[1]
    stages: dict[str, float] = {}
    info: dict[str, object] = {}

    def timed(fn, name):
        @functools.wraps(fn)
        def wrapper(*a, **k):
            t0 = time.perf_counter()
            try:
                r = fn(*a, **k)
            finally:
                stages[name] = stages.get(name, 0.0) + time.perf_counter() - t0
            if name == "solve":
                info["status"] = r.status.value
                info["iterations"] = r.nit
                info["solve_iterations_s"] = r.history[-1]["seconds"] if r.history else 0.0
                info["vertices"] = r.pattern.n_vertices
            return r
        return wrapper

    for mod, fn, name in STAGES:
        try:
            m = importlib.import_module(mod)
        except ImportError:
            continue
        if hasattr(m, fn):
            setattr(m, fn, timed(getattr(m, fn), name))
    from rigidfold.cli import main as cli_main

    t0 = time.perf_counter()
    code = cli_main(["design", "--example", spec, "--scale", "0.8", "-q", "-o", out])
    total = time.perf_counter() - t0
    if "solve" in stages and "solve_iterations_s" in info:
        info["solve_after_iterations_s"] = stages["solve"] - float(info["solve_iterations_s"])
    print(json.dumps({"spec": spec, "exit_code": code, "total_s": total, "stages_s": stages,
                      "other_s": total - sum(stages.values()), **info,
                      "peak_rss_mib": _peak_rss_mib()}))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
