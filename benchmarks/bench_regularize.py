"""Regularising a drawn crease pattern (rigidfold.regularize): a Miura drawing of about
1k and 10k vertices, rotated by 0.3 rad and rounded to 3 decimals (mm), moved by the
least amount after which a state folded by 0.1 rad exists with exactly rigid panels and
Kawasaki holds at every vertex (phases 0, A and B of the module notes). Baseline in the
same run: one least-norm factorisation of the joint (positions + fold angles) Jacobian at
the drawing (``regularize/factor`` is how many of those one whole regularisation costs).
Target (issue 11): a 10k-vertex drawing in under 2 s.

Run: ``python -m benchmarks bench_regularize`` (about half a minute).

Measured (2 cores, shared; ``regularize/factor`` is the figure to compare, the seconds
follow the load). Before is main at 1f7419f, after is this module's present code; the
two were run alternately in one session, the load average (1 min) at each start:

=============  =====  ==========  ========  ==========  ========  ==========  ========
10201 vertices load   regularize  factor    reg/factor  1024: s   reg/factor  iters
=============  =====  ==========  ========  ==========  ========  ==========  ========
before         5.4    6.45 s      1.25 s    5.2         0.43 s    6.4         8
after          5.6    5.34 s      1.28 s    4.2         0.35 s    3.9         7
before         6.2    8.01 s      1.33 s    6.0         1.20 s    5.9         8
after          7.8    5.09 s      1.30 s    3.9         0.32 s    4.9         7
before, quiet  ~0     4.49 s      0.72 s    6.2         0.28 s    7.1         8
=============  =====  ==========  ========  ==========  ========  ==========  ========

Same max_move (0.00078 mm at 10k: 7.8023e-4 against 7.7996e-4; 0.000669 at 1k),
loop_after (1.3e-14 / 6.3e-14) and kawasaki_after (2.5e-13 / 2.8e-13) to rounding.

The 2 s target is not met: at ~4 factorisation-times and 0.72 s for the joint
factorisation on a quiet machine this is about 2.9 s there. Where the time goes
(cProfile at 10k, load 7, 5.4 s in all): the two joint factorisations 2.5 s (46 %); the
phase-0, flat-state and phase-A factorisations 0.65 s; triangular solves 0.52 s; the
loop-closure evaluations 0.67 s and the Kawasaki rows 0.43 s (numpy; the corner angles
and their gradients shared between them, 0.29 s); symbolic analyses 0.17 s; building
the loops 0.12 s. Why not one joint factorisation: :mod:`rigidfold.regularize`'s notes.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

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
    return p.with_coords(np.round(X, 3), unit="mm")


def joint_jacobian(p) -> sp.csr_matrix:
    """The phase-B Jacobian (loop rows in positions and fold angles, Kawasaki rows) at
    the drawing and the first-order folded state."""
    loops = reg._Loops.build(p)
    X2 = np.asarray(p.vertices_coords)[:, :2]
    rho, _ = reg.first_order_state(p)
    _, Cr, CX, _ = loops.evaluate(X2, rho)
    row_v, corner, sign, _ = reg.kawasaki_rows(p)
    _, row = np.unique(row_v, return_inverse=True)
    _, Ck = reg._residual_and_jacobian(X2, np.asarray(p.faces_vertices), row, corner,
                                       sign, int(row.max()) + 1)
    return sp.bmat([[CX, Cr], [Ck, None]], format="csr")


def main() -> None:
    rows = []
    for m, n in SIZES:
        p = rounded_miura(m, n)
        r = reg.regularize(p)
        t = best_time(lambda: reg.regularize(p), repeat=2, min_time=0.0)
        C = joint_jacobian(p)
        tf = best_time(lambda: linalg.least_norm(C), repeat=3, min_time=0.2)
        rows.append({"vertices": p.n_vertices, "kawasaki_rows": r.n_rows,
                     "iterations": r.iterations, "kawasaki_before": r.residual_before,
                     "kawasaki_after": r.residual_after, "loop_before": r.loop_before,
                     "loop_after": r.loop_after, "max_move_mm": r.max_move,
                     "regularize_s": t, "factor_s": tf, "regularize/factor": t / tf})
    cols = list(rows[0])
    print_table("regularize (rounded Miura drawings)", rows, cols)
    write_results("bench_regularize", rows, {"target": "10k vertices < 2 s"})


if __name__ == "__main__":
    main()
