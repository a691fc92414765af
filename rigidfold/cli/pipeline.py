"""``rigidfold pipeline`` and ``rigidfold report``: a few lines around
:func:`rigidfold.pipeline.run_pipeline` and :func:`rigidfold.report.load_run`."""

from __future__ import annotations

import argparse
import math

from ..errors import InputError
from ._common import _angle, _fraction, _positive, add_panels_argument, add_scale_mm_argument

__all__ = ["add_pipeline_arguments", "cmd_pipeline", "add_report_arguments", "cmd_report"]


def _stages(text: str) -> tuple[str, ...]:
    from ..pipeline import STAGES

    names = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in names if s not in STAGES]
    if bad or not names:
        raise argparse.ArgumentTypeError(f"expected a comma-separated list of "
                                         f"{', '.join(STAGES)}, got {text!r}")
    return names


def add_pipeline_arguments(p: argparse.ArgumentParser, surface_args) -> None:
    """Arguments of ``rigidfold pipeline IN [design options] [--thickness T --material M]
    -o DIR`` (``surface_args`` adds the design commands' surface options)."""
    surface_args(p)
    p.add_argument("--fold-limit", type=_angle, default=math.pi, metavar="ANGLE",
                   help="largest |fold angle| for the solve, the fold and the sheet, e.g. "
                        "170deg for metal (default 180deg)")
    p.add_argument("--fit-weight", type=_fraction, default=0.5, metavar="W")
    p.add_argument("--no-fit", action="store_true", help="skip the solver's fitting phase")
    p.add_argument("--max-iterations", type=int, default=300)
    p.add_argument("--max-seconds", type=_positive, default=600.0, metavar="S",
                   help="time limit of the design stage's solve (default 600); a solve "
                        "that reaches it reports 'time limit' and the verdict is not "
                        "feasible. The other stages are not bounded by it")
    p.add_argument("--thickness", default=None, metavar="T",
                   help="sheet thickness (0.5mm, 1 mm, bare number = mm): runs the MuJoCo "
                        "simulation; without it `simulate` is not run")
    p.add_argument("--material", default="steel",
                   help="steel, stainless, aluminium, card or paper (default steel)")
    p.add_argument("--vertex-relief", default="0", metavar="R",
                   help="relief-hole radius at shared vertices, in the simulation and the "
                        "G-code (default 0: none)")
    p.add_argument("--sim-mode", choices=("kinematic", "dynamic"), default="kinematic",
                   help="kinematic: clearances along the path (default); dynamic: servos, "
                        "gravity, torques against the plastic moments")
    p.add_argument("--machine", default="laser-grbl", metavar="NAME|PROFILE.toml",
                   help="machine for the G-code (default laser-grbl; see `rigidfold "
                        "machines`)")
    p.add_argument("--stages", type=_stages, default=None, metavar="LIST",
                   help="comma-separated stages to run (default all: design,develop,fold,"
                        "simulate,gcode)")
    p.add_argument("--no-animation", action="store_true",
                   help="skip unfold.gif and sim.gif (faster)")
    add_panels_argument(p, "of the crease pattern, the fold, the simulation and the "
                           "G-code alike")
    add_scale_mm_argument(p, " (the simulation and the G-code alike)")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("-q", "--quiet", action="store_true")


def cmd_pipeline(args: argparse.Namespace) -> int:
    """Exit 0 when the verdict is feasible, 3 when not, 2 on bad input."""
    from ..pipeline import STAGES, PipelineParams, run_pipeline
    from ..progress import PipelineProgress
    from .simulation import parse_length

    if (args.surface is None) == (args.example is None):
        raise InputError("give an input file (surface, FOLD or SVG) or --example NAME "
                         "(not both)")
    if args.example is not None:
        from ..examples import example

        if args.cut is not None:
            raise InputError("--cut applies to a SURFACE file, not to --example")
        source = example(args.example)
    elif args.cut is not None:
        from ..mesh import load_surface

        source = load_surface(args.surface, cut=args.cut)
    else:
        source = args.surface
    params = PipelineParams(
        tuck=args.tuck, scale=args.scale, depth_factor=args.depth_factor,
        truncation=args.truncation, twist=args.twist,
        digons=args.digons, fold_limit=args.fold_limit, fit_weight=args.fit_weight,
        fit=not args.no_fit, max_iterations=args.max_iterations,
        max_seconds=args.max_seconds,
        thickness_mm=None if args.thickness is None else parse_length(args.thickness),
        material=args.material,
        vertex_relief_mm=parse_length(args.vertex_relief, "--vertex-relief", zero=True),
        sim_mode=args.sim_mode, machine=args.machine, scale_mm=args.scale_mm,
        stages=args.stages or STAGES, animation=not args.no_animation,
        panels=getattr(args, "panels", "rigid"))
    with PipelineProgress(len(params.stages), enabled=not args.quiet) as bar:
        result = run_pipeline(source, params, args.output, progress=bar)
    if not args.quiet:
        print(f"{result.verdict}: {result.reasons[0] if result.reasons else ''}")
        print(f"report: {result.out_dir}/report.html")
    return 0 if result.feasible else 3


def add_report_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", metavar="DIR",
                   help="a directory written by `rigidfold pipeline` (or by design, fold, "
                        "simulate and gcode run into it)")
    p.add_argument("-q", "--quiet", action="store_true")


def cmd_report(args: argparse.Namespace) -> int:
    """Rebuild DIR/report.html, report.json (and path.glb) from the run's files."""
    from ..report import load_run, write_report

    result, extras = load_run(args.dir)
    write_report(result, args.dir, **extras)
    if not args.quiet:
        print(f"{result.verdict}: {result.reasons[0] if result.reasons else ''}")
        print(f"report: {args.dir}/report.html")
    return 0 if result.feasible else 3

