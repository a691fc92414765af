"""Regularising a drawn crease pattern (rigidfold.regularize): a Miura drawing of about
1k and 10k vertices, rotated by 0.3 rad and rounded to 3 decimals (mm), moved by the
least amount after which a state folded by 0.1 rad exists with exactly rigid panels and
Kawasaki holds at every vertex (phases 0, A and B of the module notes). Baseline in the
same run: one least-norm factorisation of the joint (positions + fold angles) Jacobian at
the drawing (``regularize/factor`` is how many of those one whole regularisation costs).
Target (issue 11): a 10k-vertex drawing in under 2 s.

Run: ``python -m benchmarks bench_regularize`` (about half a minute). Besides the
``C Cᵀ`` baseline (``factor_s``, the unit every figure since the first session is in) it
times one factorisation of ``Cᵀ C`` of the same Jacobian (``factor_CtC_s``: what phase B
factors now), and prints the load average (1 min) at the start of each size and whether
the target was met.

Measured (2 cores, shared with other engineers' test runs; ``regularize/factor`` is the
figure to compare, the seconds follow the load). Before is main at f0eb878, after this
module's present code, run alternately in one session (``regularize_s`` is the best of
three after one warm-up run, ``factor_s`` the best of three rounds of 0.2 s; the
"before" rows come from that commit's version of this benchmark, best of two):

==============  =====  ==========  ========  ==========  ========  ==========  =====
10201 vertices  load   regularize  factor    reg/factor  1024: s   reg/factor  iters
==============  =====  ==========  ========  ==========  ========  ==========  =====
before          6.8    10.04 s     1.44 s    6.95        0.69 s    9.3         7
after           7.7    3.62 s      1.42 s    2.54        0.21 s    3.2         6
before          7.4    5.41 s      1.56 s    3.47        0.34 s    4.5         7
after           7.6    3.30 s      1.40 s    2.35        0.21 s    3.3         6
before, quiet   ~0     2.51 s      0.70 s    3.58        0.16 s    4.4         7
==============  =====  ==========  ========  ==========  ========  ==========  =====

(``factor_CtC_s`` in the two "after" runs: 0.88 s and 0.86 s, 0.62 of ``factor_s``.)
The results: the largest move 7.8016e-4 mm at 10k (7.8023e-4 before), 6.690e-4 mm at 1k
(6.690e-4), every vertex within 2.4e-7 mm of where the old code put it; loop_after
3.2e-14 / 6.4e-14 (1.3e-14 / 6.3e-14), kawasaki_after 5.7e-13 / 3.2e-13 (2.5e-13 /
2.8e-13), all below the 1e-12 the solve stops at. The move differs in its fourth digit
because phase B now factors ``Cᵀ C`` (module notes: the same regularised step, rounding
along the solution set's tangent).

On the 2 s target: at 2.4-2.5 factorisation-times and the quiet machine's 0.70 s for
one, this is 1.6-1.8 s there; no quiet run of the after code was possible this session
(the load never fell below 4), so the target is met by that arithmetic, not by a quiet
measurement. What bounds it: the two joint factorisations (2 × 0.62-0.65 units, 1.3 of
the 2.4), then the small factorisations of phases 0 and A and the flat state (~0.3
units), the triangular solves (~0.25) and the rest (evaluations, angles, assembly,
analyses ~0.5); the breakdown and what was tried and rejected are in
:mod:`rigidfold.regularize`'s notes.
"""

from __future__ import annotations

import os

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
    kaw = reg._Kawasaki(p, loops.angles)
    _, Ck = kaw(X2)
    return sp.bmat([[CX, Cr], [Ck, None]], format="csr")


def main() -> None:
    rows = []
    for m, n in SIZES:
        p = rounded_miura(m, n)
        load = os.getloadavg()[0]
        r = reg.regularize(p)
        C = joint_jacobian(p)
        first = linalg.least_norm(C)
        first_kind = linalg.least_squares(C)
        # alternated, best of three each: the load moves both alike
        t = tf = tf1 = float("inf")
        for _ in range(3):
            t = min(t, best_time(lambda: reg.regularize(p), repeat=1, min_time=0.0))
            tf = min(tf, best_time(lambda: linalg.least_norm(C, previous=first),
                                   repeat=1, min_time=0.2))
            tf1 = min(tf1, best_time(lambda: linalg.least_squares(C, previous=first_kind),
                                     repeat=1, min_time=0.2))
        rows.append({"vertices": p.n_vertices, "kawasaki_rows": r.n_rows,
                     "iterations": r.iterations, "kawasaki_before": r.residual_before,
                     "kawasaki_after": r.residual_after, "loop_before": r.loop_before,
                     "loop_after": r.loop_after, "max_move_mm": r.max_move,
                     "regularize_s": t, "factor_s": tf, "factor_CtC_s": tf1,
                     "regularize/factor": t / tf, "load_1min": load})
    cols = list(rows[0])
    print_table("regularize (rounded Miura drawings)", rows, cols)
    big = rows[-1]
    print(f"target: {big['vertices']} vertices in under 2 s: "
          f"{'MET' if big['regularize_s'] < 2.0 else 'NOT MET'} "
          f"({big['regularize_s']:.2f} s, {big['regularize/factor']:.2f} joint C Cᵀ "
          f"factorisations; load average {os.getloadavg()[0]:.2f} at the end)")
    write_results("bench_regularize", rows, {"target": "10k vertices < 2 s"})


if __name__ == "__main__":
    main()
