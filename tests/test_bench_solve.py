"""benchmarks/bench_solve.py's size selection and its summary of issue 18's targets."""

from __future__ import annotations

import pytest

from benchmarks import bench_solve


def test_sizes_default_and_selection(monkeypatch):
    monkeypatch.delenv("RIGIDFOLD_BENCH_SIZES", raising=False)
    assert bench_solve.selected_sizes() == (1_000, 10_000, 100_000)
    monkeypatch.setenv("RIGIDFOLD_BENCH_SIZES", "100000, 10000")
    assert bench_solve.selected_sizes() == (10_000, 100_000)
    for bad in ("10k", "5000", ","):
        monkeypatch.setenv("RIGIDFOLD_BENCH_SIZES", bad)
        with pytest.raises(SystemExit, match="RIGIDFOLD_BENCH_SIZES"):
            bench_solve.selected_sizes()


def test_target_summary_states_the_ratio_and_the_verdict():
    rows = [{"pattern_vertices": 10264, "least_squares_s": 7.4, "newton_total_s": 0.37,
             "least_squares_cpu_s": 7.3, "newton_cpu_s": 0.5,
             "cpu_speedup_vs_least_squares": 14.6, "speedup_vs_least_squares": 20.0,
             "per_iteration_s": 0.066, "factorisation_s": 0.05,
             "per_iteration_over_factorisation": 1.32},
            {"pattern_vertices": 108868, "per_iteration_s": 1.2, "factorisation_s": 0.75,
             "per_iteration_over_factorisation": 1.6}]
    design = [{"pattern_vertices": 108868, "total_s": 115.0, "peak_rss_mib": 1700,
               "non_solve_s": 42.0, "solve_s": 73.0, "non_solve_over_solve": 42 / 73}]
    lines = bench_solve.target_summary(rows, design)
    assert lines[0].startswith("Newton total vs scipy least_squares at 10264 vertices: "
                               "7.4 s / 0.37 s = 20x wall")
    assert lines[0].endswith("target >= 20x wall at 10k: MET")
    assert lines[1].endswith("= 1.32; target <= 1.5: MET")
    assert lines[2].endswith("= 1.6; target <= 1.5: NOT MET")
    assert lines[3].endswith("= 0.575; target < 1: MET") and "peak 1700 MiB" in lines[3]
    rows[0]["speedup_vs_least_squares"] = 19.9
    assert bench_solve.target_summary(rows, [])[0].endswith("at 10k: NOT MET")
