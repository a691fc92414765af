"""Run every benchmark: ``python -m benchmarks [name ...]``."""

from __future__ import annotations

import importlib
import sys

BENCHES = ["bench_tessellate", "bench_intersect", "bench_linalg", "bench_solve", "bench_svg", "bench_develop", "bench_kinematics", "bench_stream", "bench_sim", "bench_sweep"]


def main(argv: list[str]) -> int:
    names = argv or BENCHES
    for name in names:
        mod = importlib.import_module(f"benchmarks.{name}")
        mod.main()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
