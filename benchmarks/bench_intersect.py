"""Contact detection speed on folded sheets of ~2k, 20k and 50k triangles.

Two folded states of an n x n grid of unit squares (2 n^2 triangles), built with numpy:

- ``corrugated``: a Miura-like corrugation (pleats of height 0.8 along y, zigzag crease
  lines shifted 0.4 in y on every other column, x compressed to 0.9) under a smooth random
  displacement (four sine modes of wavelength ~n cells and amplitude 0.04 n each, the same
  strain at every size), strong enough that pleats pass through each other in places;
- ``flat-folded``: the grid folded flat in half along x and then along y (four coplanar
  layers everywhere): the worst case for the broad phase (every box overlaps three
  stacked ones and their neighbours) and for the coplanar branch.

Columns: broad phase (:func:`candidate_pairs`), candidate count, classification of the
candidates that :func:`find_intersections` tests (all but edge-adjacent pairs), the whole
:func:`find_intersections`, and the contacts found. Baseline on the 2k case only: the
brute-force all-pairs AABB test (numpy broadcasting over F x F, the fair vectorised
baseline), whose result must equal the broad phase's.
"""

from __future__ import annotations

import time

import numpy as np

from rigidfold.intersect import (ContactChecker, candidate_pairs, classify_pairs,
                                 find_intersections, shared_vertex_counts)

from .common import best_time, print_table, write_results

SIZES = (32, 100, 158)          # 2 n^2 = 2048, 20000, 49928 triangles


def grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n x n unit squares split along one diagonal; vertex (i, j) at index j (n + 1) + i."""
    i, j = np.meshgrid(np.arange(n + 1, dtype=float), np.arange(n + 1, dtype=float))
    V = np.stack([i.ravel(), j.ravel(), np.zeros(i.size)], axis=1)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    return V, np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)])


def corrugated(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    V, F = grid(n)
    i, j = V[:, 0].copy(), V[:, 1].copy()
    V[:, 0] = 0.9 * i
    V[:, 1] = j + 0.4 * (i % 2)
    V[:, 2] = 0.8 * (j % 2)
    rng = np.random.default_rng(seed)
    for _ in range(4):                       # smooth: wavelengths ~ n cells
        k = rng.normal(size=(3, 2)) * 2 * np.pi / n
        phase = rng.uniform(0, 2 * np.pi, 3)
        V += 0.04 * n * np.sin(np.stack([i, j], 1) @ k.T + phase)
    return V, F


def flat_folded(n: int) -> tuple[np.ndarray, np.ndarray]:
    V, F = grid(n)
    h = n // 2
    for ax in (0, 1):
        far = V[:, ax] > h
        V[far, ax] = 2 * h - V[far, ax]
    return V, F


def brute_force_aabb(V: np.ndarray, F: np.ndarray) -> np.ndarray:
    T = V[F]
    lo, hi = T.min(1), T.max(1)
    ok = ((lo[:, None, :] <= hi[None, :, :]) & (lo[None, :, :] <= hi[:, None, :])).all(2)
    i, j = np.nonzero(np.triu(ok, 1))
    return np.stack([i, j], 1)


def fcl_manager_time(V: np.ndarray, F: np.ndarray, repeat: int) -> tuple[float, int] | None:
    """trimesh's CollisionManager (python-fcl) on the same facets, one object per facet:
    what a user would otherwise reach for. It reports every touching pair too (METHOD §5),
    so only the time is comparable. None when python-fcl is not installed."""
    try:
        import fcl  # noqa: F401
        import trimesh
        from trimesh.collision import CollisionManager
    except ImportError:
        return None
    manager = CollisionManager()
    for i, f in enumerate(F):
        manager.add_object(str(i), trimesh.Trimesh(V[f], [[0, 1, 2]], process=False))
    hit, names = manager.in_collision_internal(return_names=True)
    t = best_time(lambda: manager.in_collision_internal(return_names=True), repeat=repeat,
                  min_time=0.0)
    return t, len(names)


def main() -> None:
    rows = []
    for state, build in (("corrugated", corrugated), ("flat-folded", flat_folded)):
        for n in SIZES:
            V, F = build(n)
            repeat = 3 if F.shape[0] < 10_000 else 2 if F.shape[0] < 40_000 else 1
            pairs = candidate_pairs(V, F)
            tested = pairs[shared_vertex_counts(F, pairs) < 2]
            c = find_intersections(V, F)      # warm-up, and the answer
            t_broad = best_time(lambda: candidate_pairs(V, F), repeat=repeat)
            t_class = best_time(lambda: classify_pairs(V, F, tested), repeat=repeat)
            t_total = best_time(lambda: find_intersections(V, F), repeat=repeat)
            t0 = time.perf_counter()
            checker = ContactChecker((F, V.shape[0]))
            t_init = time.perf_counter() - t0
            c2 = checker(V)
            assert all(np.array_equal(getattr(c, k), getattr(c2, k)) for k in
                       ("pairs", "kind", "shared", "depth", "degenerate")), \
                "ContactChecker disagrees with find_intersections"
            t_checker = best_time(lambda: checker(V), repeat=repeat)
            counts = c.counts()
            row = {"state": state, "triangles": int(F.shape[0]),
                   "candidates": int(pairs.shape[0]), "tested": int(tested.shape[0]),
                   "broad_s": t_broad, "classify_s": t_class, "total_s": t_total,
                   "checker_init_s": t_init, "checker_s": t_checker,
                   "total_over_checker": t_total / t_checker,
                   "us_per_tested_pair": 1e6 * t_class / max(1, tested.shape[0]),
                   "penetrating": counts["PENETRATING"], "touching": counts["TOUCHING"],
                   "coplanar": counts["COPLANAR_OVERLAP"]}
            if F.shape[0] < 10_000:
                brute = brute_force_aabb(V, F)
                assert np.array_equal(brute, pairs), "broad phase disagrees with brute force"
                t_brute = best_time(lambda: brute_force_aabb(V, F), repeat=repeat)
                row["brute_aabb_s"] = t_brute
                row["brute_over_broad"] = t_brute / t_broad
            if F.shape[0] < 30_000:
                fcl_run = fcl_manager_time(V, F, repeat=1)
                if fcl_run is not None:
                    row["fcl_manager_s"], row["fcl_contacts"] = fcl_run
                    row["fcl_over_ours"] = fcl_run[0] / t_total
            rows.append(row)
    print_table("find_intersections on folded grids (eps = 1e-9)", rows,
                ["state", "triangles", "candidates", "tested", "broad_s", "classify_s",
                 "total_s", "checker_init_s", "checker_s", "total_over_checker",
                 "us_per_tested_pair", "penetrating", "touching", "coplanar",
                 "brute_aabb_s", "brute_over_broad", "fcl_manager_s", "fcl_contacts",
                 "fcl_over_ours"])
    path = write_results("intersect", rows, {
        "baseline": "brute-force all-pairs AABB overlap (numpy broadcasting), 2k case only; "
                    "trimesh CollisionManager (python-fcl), one object per facet, up to 20k",
        "states": {"corrugated": "Miura-like pleats + smooth random displacement",
                   "flat-folded": "grid folded flat in half twice (four coplanar layers)"}})
    print(f"written {path}")


if __name__ == "__main__":
    main()
