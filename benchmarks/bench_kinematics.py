"""Rigid folding path steps on Miura-ori sheets (rigidfold.motion).

For Miura sheets of about 1k and 10k triangles (parallelograms split by J diagonals,
held rigid), folded from flat towards ±180° by assignment: accepted path steps per
second (each step: projected drive, predictor, least-norm Newton corrector, sign and
fold-limit checks, and the positions rebuilt for the isometry check), with and without
the position rebuild. The baseline in the same run is one least-norm factorisation of
the same loop-closure Jacobian at a folded state (``least_norm(C, previous=...)``, the
analysis reused): ``step/factor`` is how many factorisations one step costs. Also the
pieces: one Jacobian evaluation (loop products, twists, CSR assembly) and one position
rebuild (spanning tree, pointer doubling).

Since issue 11's performance work the path factorises ``CᵀC + λI`` for these tall
Jacobians from 2000 columns (:func:`rigidfold.linalg.least_norm_columns`), so a second
baseline is that factorisation (``factor_cols_s``, ``step/factor_cols``); ``closure_s``
is one residual-only evaluation (the corrector's chord iterations). The same path with
the global collision check (:func:`rigidfold.motion_collisions.fold_with_collisions`,
``rigidfold fold``'s route): ``steps_per_s_collisions``, ``collision_checks`` and
``contacts_s`` (one :func:`rigidfold.intersect.find_intersections` of a folded state).
The load average is printed before and after: quote it with every figure.

Measured before that work (quiet machine, results in the coordinator's notes):
968 faces 38.2 steps/s (step/factor 8.9), 10082 faces 3.15 steps/s (step/factor 7.3,
1.84 factorisations per step), 49928 faces 0.50 steps/s (step/factor 5.2), all without
the collision check.

Measured after it (2026-12-22, quiet machine, load 0.4 before and 0.9 after; column-form
factorisation in CHOLMOD's simplicial mode, the compiled broad phase from 4000 faces,
chord polish of the interpolated states): 968 / 10082 / 49928 faces 76.8 / 13.5 / 2.0
steps/s without the collision check (step/factor 6.0 / 2.2 / 1.5; against the path's
own column-form factorisation 33 / 11 / 4.3), 31.9 / 4.0 / 0.72 with it (a check
5.9 / 43 / 278 ms, 2.0 / 2.5 / 1.9 checks per step; from scratch at 10k: 122 ms).

With the loop products and positions compiled and the pre-filter's per-pair test
written out in its loops (2026-12-22, quiet machine, load 0.77 before and 1.23 after):
968 / 10082 / 49928 faces 150 / 15.2 / 3.5 steps/s without the collision check (the
first run in the process, kernels loaded in it; the second, without coordinates: 210 /
21.9 / 3.7), 38.6 / 7.42 / 1.63 with it (a check 5.9 / 15.2 / 78 ms, the interpolated
states 5.1 / 40.5 / 149 ms a step; the 10k sheet's steady steps 30.8 ms, 0.91 of one
factorisation of C Cᵀ).

On the machine of 2026-12-22's second session (a slower one: one factorisation of the
10k sheet's C Cᵀ 47 ms against about 34 ms above; load 0.91 before, 1.02 after), with the
interpolated states' polish started from the cubic and the folded-through kernel: 968 /
10082 / 49928 faces 85.5 / 7.69 / 1.66 steps/s without the collision check (second run
115.9 / 13.4 / 1.75; the 10k sheet's steady steps 49.8 ms, 1.06 factorisations), 22.1 /
5.66 / 0.95 with it (a check 10.3 / 17.3 / 90 ms, the interpolated states 8.1 / 45.4 /
220 ms a step). The code of the session before, run right after on the same machine:
22.0 / 1.25 / 0.87 steps/s with the check (its 10k check 252 ms, likely with the contact
kernels compiling into that fresh checkout's cache: only fold_path had been warmed; the
interpolated states 9.7 / 67.6 / 303 ms a step, which the cubic start lowered). Issue 11's target (20 steps/s at 10k faces with the check,
a step within 3 factorisations) is not met: a checked step at 10k costs 3.8
factorisations of C Cᵀ, most of it the states sampled between steps.

Run: ``python -m benchmarks bench_kinematics`` (several minutes: the 50k-face collision
check dominates).
"""

from __future__ import annotations

import contextlib
import os
import time
from typing import Iterator

import numpy as np

from rigidfold import linkage, motion, motion_collisions
from rigidfold import linalg
from rigidfold.pattern import Pattern

from .common import best_time, print_table, write_results

#: (m, n) parallelograms: 2 m n triangles, about 1k and 10k
SIZES = ((22, 22), (71, 71), (158, 158))   # about 1k, 10k and 50k faces
STEPS = 40


def miura(m: int, n: int, gamma_deg: float = 60.0) -> Pattern:
    """The m × n Miura crease pattern of tests/test_kinematics.py, vectorised: rows
    straight, columns zigzag; zigzag column i has sign (-1)^i, the horizontal segment
    at (i, j) sign -(-1)^i on even rows and (-1)^i on odd rows; J diagonals."""
    d = 1.0 / np.tan(np.radians(gamma_deg))
    i, j = np.meshgrid(np.arange(m + 1), np.arange(n + 1), indexing="ij")
    xy = np.stack([(i + (j % 2) * d).ravel(), j.ravel()], axis=1).astype(float)
    idx = i * (n + 1) + j
    p00, p10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    p11, p01 = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    faces = np.concatenate([np.stack([p00, p10, p11], 1), np.stack([p00, p11, p01], 1)])
    z = np.where(i % 2 == 0, 1, -1)
    h_sign = np.where(j % 2 == 0, -z, z)[:-1, :]            # segments (i, j)-(i+1, j)
    h = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], 1)
    v = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], 1)
    pairs = np.concatenate([h, v, np.stack([p00, p11], 1)])
    letters = np.concatenate([np.where(h_sign.ravel() > 0, "V", "M"),
                              np.where(z[:, :-1].ravel() > 0, "V", "M"),
                              np.full(p00.size, "J")])
    return Pattern.from_faces(xy, faces, assignment=(pairs, letters))


@contextlib.contextmanager
def _timed_check(from_scratch: bool = False) -> Iterator[dict]:
    """Seconds spent in the contact checks and in the interpolated states of
    ``fold_with_collisions`` meanwhile; ``from_scratch``: every state checked by
    ``find_intersections`` (``motion_collisions._contacts``)."""
    spent = {"check": 0.0, "checks": 0, "states": 0.0}
    factory, state = motion_collisions._contact_checker, motion_collisions._Interpolator._state

    def timed_factory(pattern, eps):
        inner = (lambda X: motion_collisions._contacts(pattern, X, eps)) if from_scratch \
            else factory(pattern, eps)

        def check(X):
            t0 = time.perf_counter()
            try:
                return inner(X)
            finally:
                spent["check"] += time.perf_counter() - t0
                spent["checks"] += 1
        return check

    def timed_state(self, t):
        t0 = time.perf_counter()
        try:
            return state(self, t)
        finally:
            spent["states"] += time.perf_counter() - t0

    motion_collisions._contact_checker = timed_factory
    motion_collisions._Interpolator._state = timed_state
    try:
        yield spent
    finally:
        motion_collisions._contact_checker = factory
        motion_collisions._Interpolator._state = state


def bench(m: int, n: int) -> dict:
    p = miura(m, n)
    opts = motion.FoldOptions(max_steps=STEPS, compute_dof=False, monitor_rank=False)
    t0 = time.perf_counter()
    path = motion.fold_path(p, to=1.0, options=opts)
    with_coords = time.perf_counter() - t0
    t0 = time.perf_counter()
    bare = motion.fold_path(p, to=1.0, options=motion.FoldOptions(
        max_steps=STEPS, compute_dof=False, monitor_rank=False, record_coords=False))
    without = time.perf_counter() - t0
    # the same path with the global collision check (rigidfold fold's route), the time
    # inside the contact checks and inside the interpolated states (polish + rebuild)
    # apart; then, up to 10k faces, with every state checked from scratch (the check
    # before ContactChecker), for the ratio in the same run
    t0 = time.perf_counter()
    with _timed_check() as spent:
        report = motion_collisions.fold_with_collisions(p, to=1.0, options=opts)
    collisions = time.perf_counter() - t0
    scratch = None
    if p.n_faces <= 12_000:
        t0 = time.perf_counter()
        with _timed_check(from_scratch=True) as spent_scratch:
            ref = motion_collisions.fold_with_collisions(p, to=1.0, options=opts)
        scratch = (time.perf_counter() - t0, ref, spent_scratch)
    L = linkage.linkage(p)
    rho = path.fold_angles[-1]
    _, C, _ = L.evaluate(rho)
    with linalg.single_threaded_numpy_blas():
        ln = linalg.least_norm(C)
        factor = best_time(lambda: linalg.least_norm(C, previous=ln))
        # the path's own factorisation (CHOLMOD's simplicial factor, linalg.PATH_MODE)
        lc = linalg.least_norm_columns(C, mode=linalg.PATH_MODE)
        factor_cols = best_time(lambda: linalg.least_norm_columns(
            C, previous=lc, mode=linalg.PATH_MODE))
        evaluate = best_time(lambda: L.evaluate(rho))
        closure = best_time(lambda: L.closure(rho))
        tree = linkage._face_tree(p, None)
        delta = rho - p.fold_angles
        place = best_time(lambda: linkage._place(p, tree, delta))
        X = path.coords[-1]
        contacts = best_time(lambda: motion_collisions._contacts(p, X, 1e-9), repeat=2)
        checker = motion_collisions._contact_checker(p, 1e-9)
        checker_s = best_time(lambda: checker(X), repeat=2)
    step = with_coords / path.nit
    facs = sum(r["factorisations"] for r in path.log) / path.nit
    # the first step leaves the flat state (a bifurcation: candidate directions, the
    # second-order cone, several landings); the rest are the path's ordinary steps
    first = path.log[0]["seconds"]
    steady = (path.log[-1]["seconds"] - first) / max(path.nit - 1, 1)
    steady_facs = sum(r["factorisations"] for r in path.log[1:]) / max(path.nit - 1, 1)
    return {"faces": p.n_faces, "rows": C.shape[0], "cols": C.shape[1],
            "steps": path.nit, "rejected": path.rejected,
            "final_max_deg": float(np.degrees(np.abs(rho).max())),
            "steps_per_s": 1.0 / step, "steps_per_s_no_coords": bare.nit / without,
            "steps_per_s_collisions": report.path.nit / collisions,
            "collision_checks": report.checks, "collision_status": report.status.value,
            "checks_per_step": report.checks / max(report.path.nit, 1),
            "check_s": spent["check"] / max(spent["checks"], 1),
            "check_s_per_step": spent["check"] / max(report.path.nit, 1),
            "states_s_per_step": spent["states"] / max(report.path.nit, 1),
            "steps_per_s_collisions_scratch":
                None if scratch is None else scratch[1].path.nit / scratch[0],
            "check_s_scratch":
                None if scratch is None else scratch[2]["check"] / max(scratch[2]["checks"], 1),
            "same_report": None if scratch is None else (
                scratch[1].first_collision == report.first_collision
                and scratch[1].checks == report.checks
                and scratch[1].touching.tolist() == report.touching.tolist()
                and scratch[1].coplanar.tolist() == report.coplanar.tolist()),
            "step_s": step, "leave_flat_s": first, "steady_step_s": steady,
            "steady_steps_per_s": 1.0 / steady, "steady_factorisations_per_step": steady_facs,
            "factor_s": factor, "step/factor": step / factor,
            "steady/factor": steady / factor,
            "factor_cols_s": factor_cols, "step/factor_cols": step / factor_cols,
            "steady/factor_cols": steady / factor_cols,
            "step_collisions/factor_cols": collisions / report.path.nit / factor_cols,
            "factorisations_per_step": facs, "evaluate_s": evaluate, "closure_s": closure,
            "rebuild_s": place, "contacts_s": contacts, "checker_s": checker_s,
            "max_loop_residual": path.max_loop_residual,
            "max_isometry_error": path.max_isometry_error}


def main() -> None:
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    rows = [bench(m, n) for m, n in SIZES]
    print_table(f"fold_path on Miura sheets from flat ({STEPS} steps at most)", rows,
                ["faces", "rows", "cols", "steps", "rejected", "final_max_deg",
                 "steps_per_s", "steps_per_s_no_coords", "steps_per_s_collisions",
                 "collision_checks", "collision_status", "checks_per_step", "check_s",
                 "check_s_per_step", "states_s_per_step", "steps_per_s_collisions_scratch",
                 "check_s_scratch", "same_report", "step_s", "leave_flat_s",
                 "steady_step_s", "steady_steps_per_s", "steady_factorisations_per_step",
                 "factor_s", "step/factor", "steady/factor", "factor_cols_s",
                 "step/factor_cols", "steady/factor_cols",
                 "step_collisions/factor_cols", "factorisations_per_step", "evaluate_s",
                 "closure_s", "rebuild_s", "contacts_s", "checker_s", "max_loop_residual",
                 "max_isometry_error"])
    load = os.getloadavg()[0]
    print(f"load average after: {load:.2f}")
    out = write_results("kinematics", rows, {"steps_cap": STEPS, "load_after": load,
                                             "backends": list(linalg.available_backends())})
    print(f"written {out}")


if __name__ == "__main__":
    main()
