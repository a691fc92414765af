"""The constraint solver at about 1k, 10k and 100k pattern vertices (issue 3).

For each size: time per least-norm Newton iteration, iterations to converge and total
time of the developability solve (the residuals a user would hand to a generic solver),
beside (a) ``scipy.optimize.least_squares`` (method 'trf', sparse Jacobian, same
residuals and Jacobian, LSMR inner solver: what a user would otherwise reach for) and
(b) one bare sparse factorisation of C C^T of the same size (the linear-algebra limit),
all measured in this run. The full ``solve`` (fitting and the exact intersection check
included) is timed too, up to 10k.
"""

from __future__ import annotations

import math
import time

import numpy as np

from rigidfold import constraints as cons
from rigidfold import linalg
from rigidfold.examples import example
from rigidfold.solve import SolveOptions, solve
from rigidfold.tessellate import tessellate

from .common import best_time, print_table, write_results

TARGETS = (1_000, 10_000, 100_000)
TOL = 1e-10


def pattern_with_vertices(target: int):
    n = max(3, int(math.sqrt(target / 13.0)))
    while True:
        p = tessellate(example(f"saddle:n={n}"), scale=0.8)
        if p.n_vertices >= target:
            return p
        n += max(1, n // 20)


def newton_only(p):
    """The solve on the same residuals least_squares gets (no fitting, no exact
    intersection check), activation checks and verification included; best of 2."""
    opts = SolveOptions(fit=False, check_intersections=False)
    best = None
    for _ in range(2):
        t0 = time.perf_counter()
        r = solve(p, opts)
        total = time.perf_counter() - t0
        best = total if best is None else min(best, total)
    return r, best


def least_squares_run(p, max_seconds: float):
    from scipy.optimize import least_squares

    X0 = p.vertices_coords.ravel().copy()
    shape = p.vertices_coords.shape

    def fun(x):
        return cons.developability(p, x.reshape(shape)).values

    def jac(x):
        return cons.developability(p, x.reshape(shape)).jacobian

    t0 = time.perf_counter()
    res = least_squares(fun, X0, jac=jac, method="trf", tr_solver="lsmr",
                        ftol=1e-15, xtol=1e-15, gtol=1e-15,
                        max_nfev=200, x_scale=1.0)
    dt = time.perf_counter() - t0
    return float(np.abs(res.fun).max()), res.nfev, dt


def one_factorisation(p):
    """A bare numeric factorisation of C C^T (analysis reused), and one complete Newton
    iteration of the solver on the same system: residual + Jacobian assembly,
    factorisation, least-norm solve, one line-search evaluation."""
    from rigidfold.solve import _Active, _System

    X = p.vertices_coords
    sysm, act = _System(p, SolveOptions(), None), _Active()
    with linalg.single_threaded_numpy_blas():
        g, C, _ = sysm.evaluate(X, act)
        first = linalg.least_norm(C)
        t_factor = best_time(lambda: linalg.least_norm(C, previous=first), repeat=3,
                             min_time=0.0)

        def iteration():
            g, C, _ = sysm.evaluate(X, act)
            f = linalg.least_norm(C, previous=first)
            dx = f.step(g).reshape(X.shape)
            sysm.residual(X - dx, act)

        t_iter = best_time(iteration, repeat=3, min_time=0.0)
    return t_factor, t_iter


def main() -> None:
    rows = []
    for target in TARGETS:
        p = pattern_with_vertices(target)
        r, total = newton_only(p)
        newton_its = [h for h in r.history if h["phase"] == "developability" and h["alpha"] > 0]
        t_factor, t_iter = one_factorisation(p)
        row = {"pattern_vertices": p.n_vertices, "newton_iterations": len(newton_its),
               "newton_total_s": total, "per_iteration_s": t_iter,
               "final_residual": r.history[-1]["residual"]["developability"],
               "factorisation_s": t_factor,
               "per_iteration_over_factorisation": t_iter / t_factor}
        if target <= 10_000:
            res, nfev, dt = least_squares_run(p, 600)
            row.update({"least_squares_s": dt, "least_squares_nfev": nfev,
                        "least_squares_residual": res,
                        "speedup_vs_least_squares": dt / total})
            t0 = time.perf_counter()
            full = solve(p)
            row["full_solve_s"] = time.perf_counter() - t0
            row["full_solve_status"] = full.status.value
        rows.append(row)
    for a, b in zip(rows, rows[1:]):
        b["growth_time"] = b["newton_total_s"] / a["newton_total_s"]
        b["growth_size"] = b["pattern_vertices"] / a["pattern_vertices"]
    print_table("solve: least-norm Newton on developability (tol 1e-10)", rows,
                ["pattern_vertices", "newton_iterations", "per_iteration_s", "newton_total_s",
                 "factorisation_s", "per_iteration_over_factorisation", "least_squares_s",
                 "least_squares_residual", "speedup_vs_least_squares", "full_solve_s",
                 "growth_size", "growth_time"])
    path = write_results("solve", rows, {"tolerance": TOL, "backend": getattr(
        linalg, "DEFAULT_BACKEND", "see rigidfold.linalg")})
    print(f"written {path}")


if __name__ == "__main__":
    main()
