"""The constraint solver at about 1k, 10k and 100k pattern vertices (issues 3 and 18).

For each size, all measured in this run:

- **Newton**: iterations and total time of the developability solve (the residuals a
  user would hand to a generic solver; activation checks and verification included, no
  fitting, no exact intersection check), best of 2, on the solver's fast path and on its
  reference path (``_solve(reference_path=True)``: the original assembly and checks, the
  "before" of issue 18), beside ``scipy.optimize.least_squares`` up to 10k (method 'trf',
  sparse Jacobian, same residuals and Jacobian, LSMR inner solver: what a user would
  otherwise reach for; run with numpy's BLAS pinned to one thread like the solver, so
  that BLAS threads fighting on a loaded machine do not flatter the ratio). Wall and CPU
  time both: on a shared, oversubscribed machine a 2-thread factorisation's wall time
  swings by 10x and more, CPU time much less.
- **One iteration against one factorisation**: a bare numeric factorisation of C Cᵀ
  (CHOLMOD ``cholesky_AAt`` from C with the analysis reused: the linear-algebra limit)
  and one complete Newton iteration as the solver runs it (Jacobian assembly,
  factorisation, least-norm solve, the line search's residual), three steps from the
  initial estimate, each followed by the bare factorisation of its C; best of each. The
  ratio is the issue's target (≤ 1.5). ``iteration_with_check`` adds the activation test
  the solver runs at every iteration near feasibility; ``reference_...`` is the same
  ratio on the reference path (the "before").
- **Where the time goes**: residual, Jacobian assembly, C Cᵀ product (CHOLMOD forms it
  inside ``cholesky_AAt``; shown as scipy's ``C @ C.T`` for scale), factorisation, solve,
  activation tests (fold limits, vertex-adjacent fans, boundary runs), exact intersection
  check (whole sheet), each timed alone at the solved state.
- **The full design** (``rigidfold design``: tessellate, solve with fitting and the exact
  checks, develop, write every output) at 10k and 100k in a fresh process
  (:mod:`benchmarks.design_stages`): time per stage and peak resident memory.
  ``RIGIDFOLD_BENCH_DESIGN=0`` skips it.

``RIGIDFOLD_BENCH_SIZES`` picks the sizes (comma-separated targets among 1000, 10000 and
100000, e.g. ``RIGIDFOLD_BENCH_SIZES=10000``: the 10k row alone, and the design at 10k
only). The output ends with issue 18's targets as measured in this run:

- **Newton vs least_squares** (>= 20x at 10k): ``least_squares`` wall time divided by the
  Newton total's wall time (best of 2 solves, each a whole ``solve(p,
  SolveOptions(fit=False, check_intersections=False))`` from the initial estimate: the
  pattern's set-up, the iterations, the activation checks, the verification and the
  result), both on the same pattern in the same process, one after the other; the same
  ratio in CPU time beside it (Newton's CPU time counts both CHOLMOD threads).
- **Per iteration / one factorisation** (<= 1.5 at 10k and 100k), see above.
- **Non-solve stages / solve** of the full design at 100k (< 1), with its time and peak
  memory.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rigidfold import constraints as cons
from rigidfold import linalg
from rigidfold.examples import example
from rigidfold.solve import SolveOptions, solve
from rigidfold.tessellate import tessellate

from .common import best_time, print_table, write_results

TARGETS = (1_000, 10_000, 100_000)
DESIGN_TARGETS = (10_000, 100_000)
TOL = 1e-10


def selected_sizes() -> tuple[int, ...]:
    """The sizes ``RIGIDFOLD_BENCH_SIZES`` asks for (all of :data:`TARGETS` by default)."""
    raw = os.environ.get("RIGIDFOLD_BENCH_SIZES", "").strip()
    if not raw:
        return TARGETS
    try:
        sizes = tuple(int(v) for v in raw.replace(" ", "").split(",") if v)
    except ValueError:
        sizes = ()
    if not sizes or any(v not in TARGETS for v in sizes):
        raise SystemExit(f"RIGIDFOLD_BENCH_SIZES={raw!r}: expected a comma-separated "
                         f"list among {', '.join(map(str, TARGETS))}")
    return tuple(v for v in TARGETS if v in sizes)


def spec_with_vertices(target: int) -> str:
    n = max(3, int(math.sqrt(target / 13.0)))
    while True:
        spec = f"saddle:n={n}"
        if tessellate(example(spec), scale=0.8).n_vertices >= target:
            return spec
        n += max(1, n // 20)


def pattern_with_vertices(target: int):
    return tessellate(example(spec_with_vertices(target)), scale=0.8)


NEWTON = SolveOptions(fit=False, check_intersections=False)


def newton_only(p, reference_path: bool = False, repeat: int = 2):
    """The solve on the same residuals least_squares gets (no fitting, no exact
    intersection check), activation checks and verification included; best of
    ``repeat``, with the spread."""
    import importlib

    sm = importlib.import_module("rigidfold.solve")
    times, cpu = [], []
    r = None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        if reference_path:
            with linalg.single_threaded_numpy_blas():
                r = sm._solve(p, NEWTON, None, None, p.vertices_coords, reference_path=True)
        else:
            r = solve(p, NEWTON)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return r, min(times), max(times), min(cpu)


def least_squares_run(p):
    from scipy.optimize import least_squares

    X0 = p.vertices_coords.ravel().copy()
    shape = p.vertices_coords.shape

    def fun(x):
        return cons.developability(p, x.reshape(shape)).values

    def jac(x):
        return cons.developability(p, x.reshape(shape)).jacobian

    with linalg.single_threaded_numpy_blas():
        t0, c0 = time.perf_counter(), time.process_time()
        res = least_squares(fun, X0, jac=jac, method="trf", tr_solver="lsmr",
                            ftol=1e-15, xtol=1e-15, gtol=1e-15,
                            max_nfev=200, x_scale=1.0)
        dt, dc = time.perf_counter() - t0, time.process_time() - c0
    return float(np.abs(res.fun).max()), res.nfev, dt, dc


def iteration_and_breakdown(p, X):
    """One bare factorisation against one complete Newton iteration, as the solver runs
    them: three Newton steps from the initial estimate (each: residual and Jacobian
    assembly, factorisation, least-norm solve, the line search's residual at the new
    state), each step followed by the bare factorisation of the same C; the best of each.
    The same again with the activation test the solver runs at every iteration near
    feasibility. Then each part of an iteration timed alone at the solved state ``X``."""
    from rigidfold import intersect
    from rigidfold.solve import _Active, _System

    out = {}
    with linalg.single_threaded_numpy_blas():
        def newton_steps(check: bool, reference: bool = False, clock=time.perf_counter):
            sysm, act = _System(p, SolveOptions(), None, reference), _Active()
            Y = np.array(p.vertices_coords, dtype=np.float64)
            sysm.residual(Y, act)                 # as the previous step's line search
            first = linalg.least_norm(sysm.evaluate(Y, act)[1])  # the analysis, once
            sym = first._analysis.symbolic
            its, facs = [], []
            for _ in range(3):
                t0 = clock()
                g, C, _ = sysm.evaluate(Y, act)
                if check:
                    sysm.update_active(Y, _Active())
                f = linalg.least_norm(C, previous=first)
                Yn = Y - f.step(g).reshape(Y.shape)
                sysm.residual(Yn, act)
                its.append(clock() - t0)
                if sym is not None:
                    Ccsc = linalg._cholmod_csc(sym, f.C)
                    t0 = clock()
                    sym.factor.cholesky_AAt(Ccsc, beta=f.regularization)
                else:                             # no CHOLMOD: the backend's own
                    t0 = clock()
                    linalg.least_norm(C, previous=first)
                facs.append(clock() - t0)
                Y = Yn
            return its, facs

        it, fac = newton_steps(False)
        itc, fac2 = newton_steps(True)
        itr, fac3 = newton_steps(False, reference=True)
        out["reference_per_iteration_over_factorisation"] = min(itr) / min(fac3)
        # the same ratio in CPU time with every BLAS (CHOLMOD's too) on one thread: on a
        # shared, oversubscribed machine wall times of a 2-thread factorisation swing
        # wildly, single-threaded CPU time does not (but one thread makes the
        # factorisation slower, so this ratio is lower than the 2-thread one would be)
        try:
            from threadpoolctl import threadpool_limits
        except ImportError:
            threadpool_limits = None
        if threadpool_limits is not None:
            with threadpool_limits(limits=1, user_api="blas"):
                it1, fac1 = newton_steps(False, clock=time.process_time)
                itr1, facr1 = newton_steps(False, reference=True, clock=time.process_time)
            out["cpu_1thread_per_iteration_over_factorisation"] = min(it1) / min(fac1)
            out["cpu_1thread_reference_over_factorisation"] = min(itr1) / min(facr1)
            out["cpu_1thread_factorisation_s"] = min(fac1)
        out["factorisation_s"] = min(fac)
        out["per_iteration_s"] = min(it)
        out["iteration_with_check_s"] = min(itc)
        out["per_iteration_over_factorisation"] = min(it) / min(fac)
        out["with_check_over_factorisation"] = min(itc) / min(fac2)
        out["iteration_over_factorisation_each"] = [a / b for a, b in zip(it, fac)]

        sysm, act = _System(p, SolveOptions(), None), _Active()
        g, C, _ = sysm.evaluate(X, act)
        first = linalg.least_norm(C)
        sym = first._analysis.symbolic
        Ccsc = linalg._cholmod_csc(sym, first.C) if sym is not None else None
        out["least_norm_call_s"] = best_time(lambda: linalg.least_norm(C, previous=first),
                                             repeat=3, min_time=0.0)
        ln = linalg.least_norm(C, previous=first)

        def jacobian():
            sysm._cache.clear()
            sysm.dev._last = None
            sysm.evaluate(X, act)

        def residual():
            sysm.dev._last = None
            sysm.residual(X, act)

        def factorisation():
            if Ccsc is not None:
                sym.factor.cholesky_AAt(Ccsc, beta=first.regularization)
            else:
                linalg.least_norm(C, previous=first)

        parts = {
            "residual": residual,
            "jacobian": jacobian,
            "CCt_product_scipy": lambda: C @ C.T,
            "factorisation": factorisation,
            "solve": lambda: ln.solve(g),
            "activation": lambda: sysm.update_active(X, _Active()),
            "exact_intersections": lambda: intersect.find_intersections(
                X, p.faces_vertices, include_adjacent=True),
        }
        for name, fn in parts.items():
            out[f"t_{name}_s"] = best_time(fn, repeat=1 if name == "exact_intersections"
                                           else 3, min_time=0.0)
    return out


def design_run(spec: str) -> dict:
    """``rigidfold design`` on ``spec`` in a fresh process, stage times and peak memory."""
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(root)] + [q for q in os.environ.get("PYTHONPATH", "").split(os.pathsep) if q])}
    with tempfile.TemporaryDirectory(prefix="bench-design-") as tmp:
        proc = subprocess.run([sys.executable, "-m", "benchmarks.design_stages", spec,
                               str(Path(tmp) / "out")], capture_output=True, text=True,
                              env=env, cwd=root)
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1:] or ["failed"]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _verdict(ok: bool) -> str:
    return "MET" if ok else "NOT MET"


def target_summary(rows: list[dict], design_rows: list[dict]) -> list[str]:
    """One line per target of issue 18, with the figures it is judged on."""
    out = []
    for r in rows:
        if r.get("speedup_vs_least_squares") is None:
            continue
        ratio = r["speedup_vs_least_squares"]
        out.append(
            f"Newton total vs scipy least_squares at {r['pattern_vertices']} vertices: "
            f"{r['least_squares_s']:.4g} s / {r['newton_total_s']:.4g} s = {ratio:.3g}x wall "
            f"(CPU {r['least_squares_cpu_s']:.4g} s / {r['newton_cpu_s']:.4g} s = "
            f"{r['cpu_speedup_vs_least_squares']:.3g}x); target >= 20x wall at 10k: "
            + (_verdict(ratio >= 20.0) if r["pattern_vertices"] >= 10_000 else "n/a"))
    for r in rows:
        if r["pattern_vertices"] < 10_000:
            continue
        ratio = r["per_iteration_over_factorisation"]
        out.append(f"one iteration / one factorisation at {r['pattern_vertices']} vertices: "
                   f"{r['per_iteration_s']:.4g} s / {r['factorisation_s']:.4g} s = "
                   f"{ratio:.3g}; target <= 1.5: {_verdict(ratio <= 1.5)}")
    for d in design_rows:
        if d.get("pattern_vertices") is None or d["pattern_vertices"] < 100_000 or \
                d.get("non_solve_over_solve") is None:
            continue
        ratio = d["non_solve_over_solve"]
        out.append(f"full design at {d['pattern_vertices']} vertices: {d['total_s']:.4g} s, "
                   f"peak {d['peak_rss_mib']} MiB, non-solve stages {d['non_solve_s']:.4g} s "
                   f"/ solve {d['solve_s']:.4g} s = {ratio:.3g}; target < 1: "
                   f"{_verdict(ratio < 1.0)}")
    return out


def main() -> None:
    rows, parts_rows, design_rows = [], [], []
    sizes = selected_sizes()
    print(f"load average at the start (1, 5, 15 min): "
          + " ".join(f"{v:.1f}" for v in os.getloadavg()) + f" on {os.cpu_count()} cores")
    for target in sizes:
        spec = spec_with_vertices(target)
        p = tessellate(example(spec), scale=0.8)
        r, total, total_max, total_cpu = newton_only(p)
        ref, ref_total, ref_max, ref_cpu = newton_only(p, reference_path=True,
                                                       repeat=2 if target <= 10_000 else 1)
        same = bool(np.array_equal(r.x, ref.x))
        newton_its = [h for h in r.history if h["phase"] == "developability" and h["alpha"] > 0]
        it = iteration_and_breakdown(p, r.x)
        row = {"pattern_vertices": p.n_vertices, "spec": spec,
               "newton_iterations": len(newton_its), "newton_total_s": total,
               "newton_total_max_s": total_max, "reference_newton_total_s": ref_total,
               "newton_cpu_s": total_cpu, "reference_newton_cpu_s": ref_cpu,
               "speedup_vs_reference": ref_total / total, "same_result_as_reference": same,
               "final_residual": r.history[-1]["residual"]["developability"], **it}
        if target <= 10_000:
            res, nfev, dt, dc = least_squares_run(p)
            row.update({"least_squares_s": dt, "least_squares_nfev": nfev,
                        "least_squares_residual": res,
                        "speedup_vs_least_squares": dt / total,
                        "least_squares_cpu_s": dc,
                        "cpu_speedup_vs_least_squares": dc / total_cpu})
        rows.append(row)
        parts_rows.append({"pattern_vertices": p.n_vertices,
                           **{k[2:-2]: v for k, v in it.items() if k.startswith("t_")}})
    for a, b in zip(rows, rows[1:]):
        b["growth_time"] = b["newton_total_s"] / a["newton_total_s"]
        b["growth_size"] = b["pattern_vertices"] / a["pattern_vertices"]
    print_table("solve: least-norm Newton on developability (tol 1e-10)", rows,
                ["pattern_vertices", "newton_iterations", "newton_total_s",
                 "reference_newton_total_s", "speedup_vs_reference",
                 "same_result_as_reference", "least_squares_s", "least_squares_residual",
                 "speedup_vs_least_squares", "growth_size", "growth_time"])
    print_table("solve: the same in CPU time (robust to load; Newton's counts both CHOLMOD "
                "threads, best of its runs)", rows,
                ["pattern_vertices", "newton_cpu_s", "reference_newton_cpu_s",
                 "least_squares_cpu_s", "cpu_speedup_vs_least_squares"])
    print_table("solve: one iteration against one factorisation of C C^T (best of 3, "
                "interleaved)", rows,
                ["pattern_vertices", "factorisation_s", "per_iteration_s",
                 "per_iteration_over_factorisation", "iteration_with_check_s",
                 "with_check_over_factorisation",
                 "reference_per_iteration_over_factorisation", "least_norm_call_s"])
    print_table("solve: the same ratio in CPU time, every BLAS on one thread (robust to "
                "load; lower than the 2-thread ratio)", rows,
                ["pattern_vertices", "cpu_1thread_factorisation_s",
                 "cpu_1thread_per_iteration_over_factorisation",
                 "cpu_1thread_reference_over_factorisation"])
    print_table("solve: where an iteration's time goes (s, each part alone, solved state)",
                parts_rows, ["pattern_vertices", "residual", "jacobian", "CCt_product_scipy",
                             "factorisation", "solve", "activation", "exact_intersections"])
    if os.environ.get("RIGIDFOLD_BENCH_DESIGN", "1") != "0":
        for target in (t for t in DESIGN_TARGETS if t in sizes):
            d = design_run(spec_with_vertices(target))
            st = d.get("stages_s", {})
            non_solve = sum(v for k, v in st.items() if k != "solve") + d.get("other_s", 0.0)
            design_rows.append({
                "pattern_vertices": d.get("vertices"), "status": d.get("status"),
                "exit_code": d.get("exit_code"), "total_s": d.get("total_s"),
                "tessellate_s": st.get("tessellate"), "solve_s": st.get("solve"),
                "solve_iterations_s": d.get("solve_iterations_s"),
                "solve_checks_after_s": d.get("solve_after_iterations_s"),
                "develop_s": st.get("develop"),
                "write_s": sum(v for k, v in st.items() if k.startswith("write")),
                "non_solve_s": non_solve,
                "non_solve_over_solve": non_solve / st["solve"] if st.get("solve") else None,
                "peak_rss_mib": d.get("peak_rss_mib"), "stages": st,
                "error": d.get("error")})
        print_table("design: the full command (fresh process)", design_rows,
                    ["pattern_vertices", "status", "exit_code", "total_s", "tessellate_s",
                     "solve_s", "solve_iterations_s", "solve_checks_after_s", "develop_s",
                     "write_s", "non_solve_over_solve", "peak_rss_mib"])
        for d in design_rows:
            print(f"  {d['pattern_vertices']} vertices, stages: " +
                  ", ".join(f"{k} {v:.3g} s" for k, v in d["stages"].items()))
    targets = target_summary(rows, design_rows)
    print("\nissue 18's targets, as measured in this run")
    for line in targets:
        print("  " + line)
    load = os.getloadavg()
    print(f"load average at the end (1, 5, 15 min): {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} "
          f"on {os.cpu_count()} cores")
    path = write_results("solve", rows, {"tolerance": TOL, "parts": parts_rows,
                                         "targets": targets,
                                         "load_average": load,
                                         "design": design_rows,
                                         "backend": linalg.available_backends()[0]})
    print(f"written {path}")


if __name__ == "__main__":
    main()
