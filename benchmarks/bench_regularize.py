"""Regularising a drawn crease pattern (rigidfold.regularize): a Miura drawing of about
1k and 10k vertices, rotated by 0.3 rad and rounded to 3 decimals (mm), made exactly
Kawasaki by least-norm Gauss-Newton steps. Baseline in the same run: one least-norm
factorisation of the same Kawasaki Jacobian (``regularize/factor`` is how many of those
one whole regularisation costs). Target (issue 11): a 10k-vertex drawing in under 2 s.

Run: ``python -m benchmarks bench_regularize`` (a few seconds).
"""

from __future__ import annotations

import numpy as np

from rigidfold import linalg
from rigidfold import regularize as reg

from .bench_kinematics import miura
from .common import best_time, print_table, write_results

SIZES = ((31, 31), (100, 100))     # 1024 and 10201 vertices


def rounded_miura(m: int, n: int):
    p = miura(m, n, gamma_deg=55.0)
    X = np.asarray(p.vertices_coords).copy() * 10.0          # 10 mm parallelograms
    c, s = np.cos(0.3), np.sin(0.3)
    X[:, :2] = X[:, :2] @ np.array([[c, s], [-s, c]])
    return p.with_coords(np.round(X, 3))


def main() -> None:
    rows = []
    for m, n in SIZES:
        p = rounded_miura(m, n)
        r = reg.regularize(p)
        t = best_time(lambda: reg.regularize(p), repeat=3, min_time=0.0)
        row_v, corner, sign, _ = reg.kawasaki_rows(p)
        _, row = np.unique(row_v, return_inverse=True)
        _, C = reg._residual_and_jacobian(np.asarray(p.vertices_coords)[:, :2],
                                          np.asarray(p.faces_vertices), row, corner, sign,
                                          int(row.max()) + 1)
        tf = best_time(lambda: linalg.least_norm(C), repeat=3, min_time=0.2)
        rows.append({"vertices": p.n_vertices, "rows": r.n_rows, "iterations": r.iterations,
                     "residual_before": r.residual_before, "residual_after": r.residual_after,
                     "max_move_mm": r.max_move, "regularize_s": t, "factor_s": tf,
                     "regularize/factor": t / tf})
    cols = list(rows[0])
    print_table("regularize (rounded Miura drawings)", rows, cols)
    write_results("bench_regularize", rows, {"target": "10k vertices < 2 s"})


if __name__ == "__main__":
    main()
