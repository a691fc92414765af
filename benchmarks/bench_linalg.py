"""Least-norm factorisation backends on developability Jacobians (rigidfold.linalg).

For tessellated saddles with about 1k, 10k and 100k pattern vertices (the pattern has
about 2 vertices per input face: ``saddle:n=k`` has ``6 k²`` faces), per installed
backend: the symbolic analysis, one numeric factorisation of ``C Cᵀ + λI`` with the
analysis reused, one bare solve with the factor, one complete :meth:`LeastNorm.solve`
(solve, back product, refinement, checks) and one :meth:`LeastNorm.project`; the ratios
factorise / analyse and step / factorise. Everything runs inside
``single_threaded_numpy_blas()`` (as the solver should); one extra row measures the
CHOLMOD factorisation right after a large ``np.dot`` *without* it.

Run: ``python -m benchmarks bench_linalg`` (about a minute).
"""

from __future__ import annotations

import numpy as np

from rigidfold import linalg
from rigidfold.constraints import developability
from rigidfold.examples import example
from rigidfold.tessellate import tessellate

from .common import best_time, print_table, write_results

#: saddle sizes giving about 1k, 10k and 100k pattern vertices
SADDLES = (9, 29, 91)


def _time(fn, large: bool) -> float:
    return best_time(fn, repeat=2 if large else 3, min_time=0.0 if large else 0.2)


def bench_backend(backend: str, C, g: np.ndarray, v: np.ndarray, large: bool) -> dict:
    ln = linalg.least_norm(C, backend=backend)
    lam = ln.regularization
    analysis = ln._analysis
    row: dict = {"backend": backend}
    if backend == "cholmod":
        row["analyse_s"] = _time(lambda: linalg._analyse(backend, ln.C, analysis.digest),
                                 large)
    else:
        row["analyse_s"] = None  # not separable from the factorisation (module notes)
    row["factor_s"] = _time(lambda: linalg._factorise(analysis, ln.C, lam), large)
    row["least_norm_s"] = _time(lambda: linalg.least_norm(C, previous=ln), large)
    row["solve_s"] = best_time(lambda: ln._solve_M(g), repeat=3, min_time=0.1)
    row["step_s"] = best_time(lambda: ln.solve(g), repeat=3, min_time=0.1)
    row["project_s"] = best_time(lambda: ln.project(v), repeat=3, min_time=0.1)
    if row["analyse_s"]:
        row["factor/analyse"] = row["factor_s"] / row["analyse_s"]
    row["step/factor"] = row["step_s"] / row["factor_s"]
    sol = ln.solve(g)
    row["status"] = sol.status.name
    row["residual"] = sol.residual
    row["rank_deficiency"] = ln.rank_deficiency
    row["_x"] = sol.x
    return row


def main() -> None:
    backends = linalg.available_backends()
    rows: list[dict] = []
    notes: dict = {"backends": list(backends)}
    with linalg.single_threaded_numpy_blas():
        for k in SADDLES:
            p = tessellate(example(f"saddle:n={k}"), scale=0.8)
            r = developability(p, p.vertices_coords)
            C, g = r.jacobian, r.values
            v = np.random.default_rng(0).standard_normal(C.shape[1])
            large = p.n_vertices > 50_000
            per = []
            for backend in backends:
                row = bench_backend(backend, C, g, v, large)
                row.update({"pattern_vertices": p.n_vertices, "rows": C.shape[0],
                            "cols": C.shape[1], "nnz": C.nnz})
                per.append(row)
            x0 = per[0].pop("_x")
            for row in per[1:]:
                x = row.pop("_x")
                row["vs_first"] = float(np.linalg.norm(x - x0) / np.linalg.norm(x0))
            rows.extend(per)
    # the thread pitfall: numpy's bundled OpenBLAS spinning next to CHOLMOD's threads
    if "cholmod" in backends:
        p = tessellate(example("saddle:n=29"), scale=0.8)
        C = developability(p, p.vertices_coords).jacobian
        ln = linalg.least_norm(C, backend="cholmod")
        big = np.ones(C.nnz)

        def dot_then_factor():
            np.dot(big, big)
            linalg._factorise(ln._analysis, ln.C, ln.regularization)

        unpinned = best_time(dot_then_factor, repeat=3)
        with linalg.single_threaded_numpy_blas():
            pinned = best_time(dot_then_factor, repeat=3)
        notes["threads_10k_cholmod_factor_after_np_dot"] = {"unpinned_s": unpinned,
                                                             "pinned_s": pinned}
        print(f"\ncholmod 10k factorisation right after a large np.dot: {unpinned:.4f} s "
              f"unpinned, {pinned:.4f} s inside single_threaded_numpy_blas()")
    print_table("least-norm backends on developability Jacobians of saddles", rows,
                ["pattern_vertices", "rows", "backend", "analyse_s", "factor_s",
                 "least_norm_s", "solve_s", "step_s", "project_s", "factor/analyse",
                 "step/factor", "status", "residual", "vs_first"])
    path = write_results("linalg", rows, notes)
    print(f"written {path}")


if __name__ == "__main__":
    main()
