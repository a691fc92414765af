"""Tessellation speed at 1k, 10k and 100k input faces (issue 2).

Baseline in the same run: building the input's half-edge structure
(``topology.half_edges``), the least work any mesh algorithm must do. The generator is
vectorised, so its time should stay a fixed multiple of that and grow near-linearly.
"""

from __future__ import annotations

import math

from rigidfold import topology
from rigidfold.examples import example
from rigidfold.tessellate import tessellate

from .common import best_time, print_table, write_results

TARGETS = (1_000, 10_000, 100_000)


def surface_with_faces(target: int):
    """The bundled saddle at the smallest n with at least ``target`` faces."""
    n = max(2, int(math.sqrt(target / 6)))
    while True:
        s = example(f"saddle:n={n}")
        if s.faces.shape[0] >= target:
            return s
        n += max(1, n // 20)


def main() -> None:
    rows = []
    for target in TARGETS:
        s = surface_with_faces(target)
        F, N = s.faces.shape[0], s.vertices.shape[0]
        p = tessellate(s, scale=0.8)  # warm-up: the first large allocation pays page faults
        t_tess = best_time(lambda: tessellate(s, scale=0.8), repeat=3)
        t_base = best_time(lambda: topology.half_edges(s.faces, N), repeat=3)
        rows.append({"input_faces": F, "pattern_vertices": p.n_vertices,
                     "pattern_faces": p.n_faces, "tessellate_s": t_tess,
                     "half_edges_s": t_base, "ratio_to_baseline": t_tess / t_base})
    for a, b in zip(rows, rows[1:]):
        b["growth_time"] = b["tessellate_s"] / a["tessellate_s"]
        b["growth_faces"] = b["input_faces"] / a["input_faces"]
    print_table("tessellate (star tuck, s = 0.8) on the bundled saddle", rows,
                ["input_faces", "pattern_faces", "tessellate_s", "half_edges_s",
                 "ratio_to_baseline", "growth_faces", "growth_time"])
    path = write_results("tessellate", rows, {"baseline": "topology.half_edges on the input"})
    print(f"written {path}")


if __name__ == "__main__":
    main()
