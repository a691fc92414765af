"""Speed and scale benchmarks (``make bench``); each compares against a baseline measured
in the same run and writes ``benchmarks/results/<name>.json``."""
