"""``rigidfold check FILE``: the validity report of a FOLD or SVG crease pattern
(:mod:`rigidfold.validity`) as a one-screen summary and ``--json``.

Exit 0 valid; 3 read but not valid (a check failed); 2 unreadable (one stderr line).
"""

from __future__ import annotations

import argparse
import json

from ._common import EXIT_INVALID, EXIT_OK, bounded, check_outputs


def add_check_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="FILE", help="a FOLD file (every frame) or an SVG "
                   "crease pattern (Origami Simulator colours)")
    p.add_argument("--json", metavar="OUT.json", help="also write the report as JSON "
                   "(every check, its worst value, tolerance and offending items)")
    p.add_argument("--angle-tol", type=bounded(0, 0.1, lo_open=True), default=None,
                   metavar="RAD", help="tolerance of the angle-sum and Kawasaki checks "
                   "(default 1e-6 rad; 1e-4 rad for Kawasaki on an SVG drawing)")
    p.add_argument("-q", "--quiet", action="store_true", help="print nothing; exit code only")


def cmd_check(args: argparse.Namespace) -> int:
    from ..atomic import write_text_atomic
    from ..validity import ValidityTolerances, check_file

    check_outputs(args, "json")
    tol = None if args.angle_tol is None else ValidityTolerances(
        angle_sum=args.angle_tol, kawasaki=args.angle_tol)
    result = check_file(args.input, tol)
    if args.json:
        write_text_atomic(args.json, json.dumps(result.to_json(), indent=1,
                                                allow_nan=False, default=float) + "\n")
    if not args.quiet:
        print(result.summary())
    return EXIT_OK if result.valid else EXIT_INVALID
