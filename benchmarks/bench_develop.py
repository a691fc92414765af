"""Development speed: :func:`rigidfold.develop.develop` on 1k-100k vertices.

Inputs:

- ``pleated``: exactly developable synthetic sheets, an ``n x m`` grid of unit squares
  (two triangles each) with jittered interior vertices, folded rigidly along every 7th
  grid column (angles 0.8, -1.1, 0.5 rad in turn) — 1k, 10k and 100k vertices;
- ``solved``: the solver's output for the bundled saddle at ``n = 9`` (1k vertices) and
  ``n = 28`` (10k vertices); the solve time is reported, not compared.

Baselines in the same run, on the same mesh:

- ``lu_s``: one sparse LU (SuperLU, symmetric mode, minimum-degree ordering of A + Aᵀ) of
  the ``2N x 2N`` Gauss-Newton normal matrix ``JᵀJ`` of the edge-length residuals: the
  linear algebra of one polish step, which a least-squares development cannot avoid;
- ``half_edges_s``: :func:`rigidfold.topology.half_edges` of the faces (building the
  mesh's connectivity once).

Columns: ``develop_s`` (whole call, best of rounds), its parts ``layout_s`` (central face
+ breadth-first layout) and ``overlap_s`` (self-overlap test), the ratios
``develop / lu`` and ``develop / half_edges``, the polish iterations and the errors.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import importlib

dev = importlib.import_module("rigidfold.develop")  # the module (rigidfold.develop is the function)
from rigidfold.pattern import Pattern
from rigidfold.topology import half_edges

from .common import best_time, print_table, write_results

PLEATED = ((44, 22), (140, 70), (447, 223))      # (n + 1)(m + 1): 1035, 9941, 100128
SOLVED = (9, 28)                                 # saddle rings: 1024, 9574 vertices


def _rotation_y(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def pleated(n: int, m: int, seed: int = 0) -> Pattern:
    """A jittered n x m grid folded along every 7th column (exactly isometric)."""
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(n + 1, dtype=float), np.arange(m + 1, dtype=float))
    V = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1)
    idx = np.arange(V.shape[0]).reshape(m + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    F = np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])
    creases = np.arange(3, n, 7)
    on = np.isin(V[:, 0], creases)
    iy = (V[:, 1] > 0) & (V[:, 1] < m)
    ix = (V[:, 0] > 0) & (V[:, 0] < n) & ~on
    V[iy, 1] += rng.uniform(-0.2, 0.2, iy.sum())
    V[ix, 0] += rng.uniform(-0.2, 0.2, ix.sum())
    flat = V.copy()
    angles = np.resize([0.8, -1.1, 0.5], creases.size)
    for k in range(creases.size - 1, -1, -1):     # right to left: the axis has not moved
        right = flat[:, 0] > creases[k] + 1e-9
        o = np.array([creases[k], 0.0, 0.0])
        V[right] = (V[right] - o) @ _rotation_y(angles[k]).T + o
    return Pattern.from_faces(V, F, default_assignment="V")


def solved_saddle(rings: int) -> tuple[Pattern, float]:
    from rigidfold.examples import example
    from rigidfold.solve import SolveOptions, solve
    from rigidfold.tessellate import tessellate

    t0 = time.perf_counter()
    res = solve(tessellate(example(f"saddle:n={rings}"), scale=0.8),
                SolveOptions(max_seconds=600))
    return res.pattern, time.perf_counter() - t0


def normal_matrix(p: Pattern) -> sp.csc_matrix:
    """``JᵀJ`` of the relative edge-length residuals at the folded coordinates' lengths
    laid out as any flat chart would give (the values do not matter for the timing; the
    sparsity and size are those of the polish)."""
    ev = p.edges_vertices
    N, E = p.n_vertices, p.n_edges
    d = p.vertices_coords[ev[:, 1]] - p.vertices_coords[ev[:, 0]]
    L = np.linalg.norm(d, axis=1)
    g = d[:, :2] / (L * L)[:, None]
    rows = np.repeat(np.arange(E), 4)
    cols = np.column_stack([2 * ev[:, 0], 2 * ev[:, 0] + 1, 2 * ev[:, 1],
                            2 * ev[:, 1] + 1]).ravel()
    J = sp.coo_matrix((np.column_stack([-g, g]).ravel(), (rows, cols)),
                      shape=(E, 2 * N)).tocsc()
    A = (J.T @ J).tocsc()
    return (A + 1e-10 * float(A.diagonal().mean()) * sp.identity(2 * N, format="csc")).tocsc()


def lu(A: sp.csc_matrix) -> None:
    spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})


def measure(kind: str, p: Pattern, solve_s: float | None = None) -> dict:
    repeat = 3 if p.n_vertices < 20_000 else 1
    d = dev.develop(p)                            # warm-up (imports), and the answer
    t_dev = best_time(lambda: dev.develop(p), repeat=repeat)
    ff = dev._faces_faces(p)
    X, Fv = p.vertices_coords, p.faces_vertices
    t_layout = best_time(lambda: dev._layout(X, Fv, ff, dev._central_face(ff)),
                         repeat=repeat)
    P = d.pattern.vertices_coords
    t_overlap = best_time(lambda: dev.overlapping_pairs(P, Fv), repeat=repeat)
    A = normal_matrix(p)
    t_lu = best_time(lambda: lu(A), repeat=repeat)
    t_he = best_time(lambda: half_edges(Fv, p.n_vertices), repeat=repeat)
    row = {"input": kind, "vertices": p.n_vertices, "faces": p.n_faces,
           "develop_s": t_dev, "layout_s": t_layout, "overlap_s": t_overlap,
           "lu_s": t_lu, "half_edges_s": t_he,
           "develop_over_lu": t_dev / t_lu, "develop_over_half_edges": t_dev / t_he,
           "polish_iterations": d.nit, "layout_error": d.layout_error,
           "isometry_error": d.isometry_error, "status": d.status.value}
    if solve_s is not None:
        row["solve_s"] = solve_s
    return row


def main() -> None:
    rows = []
    for n, m in PLEATED:
        rows.append(measure("pleated", pleated(n, m)))
    for rings in SOLVED:
        p, t_solve = solved_saddle(rings)
        rows.append(measure(f"solved saddle n={rings}", p, t_solve))
    print_table("develop() against one sparse LU of the polish's normal matrix", rows,
                ["input", "vertices", "develop_s", "layout_s", "overlap_s", "lu_s",
                 "half_edges_s", "develop_over_lu", "develop_over_half_edges",
                 "polish_iterations", "layout_error", "isometry_error", "status",
                 "solve_s"])
    path = write_results("develop", rows, {
        "baselines": {"lu_s": "one SuperLU factorisation (symmetric mode) of the 2N x 2N "
                              "Gauss-Newton normal matrix J^T J of the same mesh",
                      "half_edges_s": "rigidfold.topology.half_edges of the same faces"},
        "inputs": {"pleated": "jittered grid folded along every 7th column, exactly "
                              "developable",
                   "solved": "rigidfold.solve on tessellate(saddle:n=..., scale=0.8)"}})
    print(f"written {path}")


if __name__ == "__main__":
    main()
