"""The ``rigidfold`` command line: a few lines around one library call per subcommand.

This module builds the parser and runs :func:`main`; each group of commands lives in its
own module (:mod:`.design`: examples, tessellate, design, info, develop; :mod:`.files`:
import, export; :mod:`.folding`: fold; :mod:`.fabrication`: gcode, machines, stream;
:mod:`.simulation`: simulate; :mod:`.pipeline`: pipeline, report; :mod:`.sweep`:
sweep) and what they share in :mod:`._common`. No module outside this package imports
it or argparse.

Exit codes (DESIGN.md): 0 done; 2 bad input or usage — one line on stderr naming the
file and the problem, no traceback, no output file; 3 the run finished but the result is
not valid (outputs are still written and say so).
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Sequence

from ._common import (_Parser, _examples, _finite_angle, _fraction, _lazy, _positive,
                      _positive_scale, bounded, run_command)

# ---------------------------------------------------------------------- subcommands
cmd_examples = _lazy("rigidfold.cli.design", "cmd_examples")
cmd_tessellate = _lazy("rigidfold.cli.design", "cmd_tessellate")
cmd_design = _lazy("rigidfold.cli.design", "cmd_design")
cmd_info = _lazy("rigidfold.cli.design", "cmd_info")
cmd_develop = _lazy("rigidfold.cli.design", "cmd_develop")
cmd_export = _lazy("rigidfold.cli.files", "cmd_export")
cmd_import = _lazy("rigidfold.cli.files", "cmd_import")
cmd_fold = _lazy("rigidfold.cli.folding", "cmd_fold")
cmd_gcode = _lazy("rigidfold.cli.fabrication", "cmd_gcode")
cmd_machines = _lazy("rigidfold.cli.fabrication", "cmd_machines")
cmd_stream = _lazy("rigidfold.cli.fabrication", "cmd_stream")
cmd_simulate = _lazy("rigidfold.cli.simulation", "cmd_simulate")
cmd_pipeline = _lazy("rigidfold.cli.pipeline", "cmd_pipeline")
cmd_report = _lazy("rigidfold.cli.pipeline", "cmd_report")
cmd_sweep = _lazy("rigidfold.cli.sweep", "cmd_sweep")
cmd_check = _lazy("rigidfold.cli.check", "cmd_check")


# ---------------------------------------------------------------------- parser
def _surface_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("surface", nargs="?", metavar="SURFACE",
                   help="mesh file: OBJ, OFF, PLY, STL or GLB (polygon faces are kept)")
    p.add_argument("--example", metavar="NAME[:k=v,...]",
                   help="a bundled surface instead of a file (see `rigidfold examples`)")
    p.add_argument("--cut", metavar="CUT.json",
                   help="JSON list of [u, v] vertex pairs along which to open the mesh")
    from .design import add_tuck_arguments

    add_tuck_arguments(p)
    p.add_argument("--scale", type=_positive_scale, default=0.8,
                   help="shrink factor 0 < s <= 1 of the surface faces (default 0.8)")
    p.add_argument("--depth-factor", type=bounded(0, 100, lo_open=True), default=1.0,
                   help="multiplies the pivot depth l·cot(π/n) (default 1)")
    p.add_argument("--digons", action="store_true",
                   help="insert digons even where a two-colouring exists")


def build_parser() -> argparse.ArgumentParser:
    from .. import __version__

    top = _Parser(prog="rigidfold", formatter_class=argparse.RawDescriptionHelpFormatter,
                  description="Freeform Resch-type origami tessellations (Tachi 2013).",
                  epilog=_examples("""
                      rigidfold examples
                      rigidfold tessellate --example dome:n=8 --scale 0.8 -o dome.fold
                      rigidfold info dome.fold
                  """))
    top.add_argument("--version", action="version", version=f"rigidfold {__version__}")
    sub = top.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    fmt = argparse.RawDescriptionHelpFormatter

    p = sub.add_parser("tessellate", formatter_class=fmt,
                       help="generate the Resch-type tessellation of a surface (initial estimate)",
                       description="Generate the Resch-type tessellation (star, truncated star, "
                                   "curly star or twist-fold tucks) of a disk-shaped "
                                   "polyhedral surface and write its initial 3D estimate "
                                   "as FOLD.",
                       epilog=_examples("""
                           rigidfold tessellate dome.obj --scale 0.8 -o dome.fold
                           rigidfold tessellate --example tri-tiling --scale 1 -o tri.fold
                           rigidfold tessellate sphere.obj --cut seam.json -o sphere.fold
                           rigidfold tessellate --example square-tiling:n=6 -o sq.fold
                           rigidfold tessellate dome.obj --tuck truncated --truncation 0.4 -o t.fold
                       """))
    _surface_args(p)
    p.add_argument("-o", "--output", required=True, metavar="OUT.fold")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=cmd_tessellate)

    p = sub.add_parser("design", formatter_class=fmt,
                       help="tessellate and solve: a valid folded form near the surface",
                       description="Tessellate a surface, then solve for a developable, "
                                   "non-intersecting folded form within the fold limits, "
                                   "fitted to the surface, and develop it. Writes "
                                   "DIR/pattern.fold (solved folded form; the crease pattern "
                                   "and the initial estimate as frames), DIR/solve.json, "
                                   "DIR/folded.obj and the crease pattern as "
                                   "DIR/crease_pattern.svg, .dxf and .pdf (1:1). Exit 3 when "
                                   "the solve does not converge (outputs still written).",
                       epilog=_examples("""
                           rigidfold design dome.obj --scale 0.8 --fold-limit 170deg -o build/dome
                           rigidfold design --example saddle -o build/saddle
                           rigidfold design --example quad-saddle --fit-weight 0.2 -o build/q
                           rigidfold design dome.obj --tuck curly --twist 15deg -o build/curly
                           rigidfold design --example tri-tiling --tuck twist --truncation 0.3 --twist 20deg -o build/tw
                       """))
    _surface_args(p)
    p.add_argument("--fold-limit", type=_finite_angle, default=math.pi, metavar="ANGLE",
                   help="largest |fold angle|, e.g. 170deg for metal (default 180deg)")
    p.add_argument("--fit-weight", type=_fraction, default=0.5, metavar="W",
                   help="w in [0, 1]: 0 fits along the normal only, 1 in every direction")
    p.add_argument("--no-fit", action="store_true", help="skip the fitting phase")
    p.add_argument("--max-iterations", type=bounded(1, 10**6, integer=True), default=300)
    p.add_argument("--max-seconds", type=bounded(0, 7 * 86400, lo_open=True), default=600.0,
                   help="wall-clock budget of the whole command: loading, solve, "
                        "development and writing (default 600 s); a solve stopped by "
                        "it says so (exit 3)")
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=cmd_design)

    from .design import add_develop_arguments
    from .files import add_export_arguments

    p = sub.add_parser("develop", formatter_class=fmt,
                       help="unfold a developable folded form into its flat crease pattern",
                       description="Lay a developable folded form (a disk whose interior "
                                   "angle sums are 2π) flat, polish it to the 3D edge "
                                   "lengths, and write the folded form with the crease "
                                   "pattern as file_frames[0] (2D, creasePattern). Exit 3 "
                                   "when the flat sheet overlaps itself or is not isometric "
                                   "(outputs still written); 2 when the input is not "
                                   "developable or not a disk.",
                       epilog=_examples("""
                           rigidfold develop build/dome/pattern.fold -o build/dome/cp.fold
                           rigidfold develop folded.fold --json develop.json -o cp.fold
                           rigidfold develop other-tool.fold --frame 1 --angle-tol 1e-5 -o cp.fold
                       """))
    add_develop_arguments(p)
    p.set_defaults(run=cmd_develop)

    p = sub.add_parser("export", formatter_class=fmt,
                       help="write the crease pattern (DXF, PDF, SVG) and folded form "
                            "(OBJ, GLB, STL)",
                       description="Export a FOLD design: the crease pattern (the file's "
                                   "creasePattern frame, else the flat frame, else its "
                                   "development) as DXF (layers MOUNTAIN, VALLEY, BORDER, CUT, "
                                   "UNASSIGNED; mm), a 1:1 PDF with scale bar and legend, or an "
                                   "Origami Simulator SVG; the folded form as OBJ, GLB "
                                   "(metres) or STL. Exit 3 when a development made here is "
                                   "not valid (files still written).",
                       epilog=_examples("""
                           rigidfold export build/dome/pattern.fold --dxf cp.dxf --pdf cp.pdf
                           rigidfold export pattern.fold --pdf cp.pdf --page a4
                           rigidfold export pattern.fold --svg cp.svg --obj f.obj --stl f.stl
                           rigidfold export unitless.fold --scale-mm 10 --dxf cp.dxf
                       """))
    add_export_arguments(p)
    p.set_defaults(run=cmd_export)

    from .folding import add_fold_arguments

    p = sub.add_parser("fold", formatter_class=fmt,
                       help="fold rigidly between flat and folded, checking global collisions",
                       description="Follow a rigid folding motion (folded form → flat, or "
                                   "crease pattern → folded), stop at the first collision, "
                                   "and write path.fold, fold.json and unfold.gif "
                                   "(unfold.mp4 when ffmpeg is installed). Exit 3 when the "
                                   "path stops early (collision, fold limit, stall).",
                       epilog=_examples("""
                           rigidfold fold build/dome/pattern.fold -o build/dome
                           rigidfold fold cp.fold --to 0.6 -o build/miura
                           rigidfold fold miura-ori.svg -o build/miura
                           rigidfold fold build/square/pattern.fold --panels triangulated -o build/square
                       """))
    add_fold_arguments(p)
    p.set_defaults(run=cmd_fold)

    from .fabrication import add_gcode_arguments, add_stream_arguments

    p = sub.add_parser("gcode", formatter_class=fmt,
                       help="crease pattern -> G-code for a GRBL laser or a CNC scorer",
                       description="Turn a crease pattern (FOLD or Origami Simulator SVG) "
                                   "into G-code for a machine profile: creases shortened at "
                                   "vertices, paths merged and ordered to cut travel, each "
                                   "path self-contained so a job can resume at it. Writes "
                                   "OUT.gcode and OUT.json (line ranges -> creases, travel, "
                                   "time estimate).",
                       epilog=_examples("""
                           rigidfold gcode build/dome/pattern.fold --machine laser-grbl -o dome.gcode
                           rigidfold gcode cp.svg --machine scorer -o cp.gcode
                           rigidfold machines
                       """))
    add_gcode_arguments(p)
    p.set_defaults(run=cmd_gcode)

    p = sub.add_parser("machines", formatter_class=fmt, help="list the machine profiles",
                       description="List the shipped machine profiles (rig/machines/*.toml).",
                       epilog=_examples("""
                           rigidfold machines
                       """))
    p.set_defaults(run=cmd_machines)

    p = sub.add_parser("stream", formatter_class=fmt,
                       help="stream G-code to a GRBL controller (progress, pause, abort)",
                       description="Stream a G-code file to a GRBL controller with "
                                   "character counting. Refuses laser jobs when $32=0 and "
                                   "jobs outside the soft limits; halts (hold, then reset) "
                                   "on error:N; stops on ALARM, a reset, a silent controller "
                                   "or lost acknowledgements, and never resumes by itself. "
                                   "Keys: p or space pause/resume (feed hold), a abort. "
                                   "Exit 0 only when every line was acknowledged and the "
                                   "controller is Idle with an empty planner.",
                       epilog=_examples("""
                           rigidfold stream dome.gcode --port /dev/ttyUSB0
                           rigidfold stream dome.gcode --port /dev/ttyUSB0 --check
                           rigidfold stream dome.gcode --port /dev/ttyUSB0 --resume-from-path 37
                           rigidfold stream dome.gcode --port 'grblemu://?latency_ms=10'
                       """))
    add_stream_arguments(p)
    p.set_defaults(run=cmd_stream)

    from .simulation import add_simulate_arguments

    p = sub.add_parser("simulate", formatter_class=fmt,
                       help="MuJoCo: can this sheet of metal really fold? (extra `sim`)",
                       description="Model the facets as thick panels (MuJoCo), hinged at "
                                   "the creases with the loops closed by equality "
                                   "constraints, and follow the rigid folding path: "
                                   "kinematic mode sweeps it for clashes between thick "
                                   "panels; dynamic mode drives it with servos under gravity "
                                   "with elasto-plastic creases and reports tracking, loop "
                                   "closure and torques against each crease's plastic "
                                   "moment. Writes DIR/sim.json (verdict, reasons), "
                                   "DIR/sim.gif and DIR/model.xml. The sheet is the "
                                   "size the file says, as `gcode` cuts it: a FOLD "
                                   "file's frame_unit (mm, cm, m, in, ...), an SVG's mm; "
                                   "a unitless FOLD file needs --scale-mm (else exit 2). "
                                   "Exit 0 feasible (the "
                                   "requested fold reached without a clash), 3 "
                                   "incomplete (the path ended early) or infeasible.",
                       epilog=_examples("""
                           rigidfold simulate build/dome/pattern.fold --thickness 0.5mm --material steel -o build/dome
                           rigidfold simulate cp.fold --thickness 1mm --path build/miura/path.fold --mode dynamic
                           rigidfold simulate unitless.fold --scale-mm 100 --thickness 0.5mm
                       """))
    add_simulate_arguments(p)
    p.set_defaults(run=cmd_simulate)

    p = sub.add_parser("import", formatter_class=fmt,
                       help="convert an Origami Simulator SVG crease pattern to FOLD",
                       description="Read an SVG crease pattern (Origami Simulator colours: "
                                   "mountain red, valley blue, border black, cut green, facet "
                                   "yellow, undriven magenta; fold angle = opacity x 180°), "
                                   "split crossing lines, rebuild and triangulate the faces, "
                                   "regularise the drawing (the least move of its vertices "
                                   "after which its fold exists with rigid panels; refused, "
                                   "exit 2, beyond --regularize-tol) and write a FOLD "
                                   "creasePattern in mm.",
                       epilog=_examples("""
                           rigidfold import miura-ori.svg -o miura.fold
                           rigidfold import drawing.svg --unit-mm 0.5 --snap 2e-4 -o cp.fold
                           rigidfold import sheet.svg --ignore-unknown -o cp.fold
                           rigidfold import twist.svg --regularize-tol off -o twist.fold
                       """))
    p.add_argument("svg", metavar="IN.svg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fold")
    from ._common import add_regularize_argument

    add_regularize_argument(p)
    p.add_argument("--unit-mm", type=bounded(1e-6, 1e4), default=None, metavar="MM",
                   help="millimetres per SVG user unit (default: width/height and viewBox; "
                        "1px = 25.4/96 mm)")
    p.add_argument("--snap", type=bounded(0, 0.01, lo_open=True), default=None, metavar="REL",
                   help="snapping distance / drawing diagonal (default: chosen from the "
                        "drawing, 1e-4 moved into the gap between the line ends meant "
                        "to meet and the rest; 1e-9 for files written by rigidfold)")
    p.add_argument("--ignore-unknown", action="store_true",
                   help="skip strokes of unknown colour (listed as warnings) instead of failing")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=cmd_import)

    p = sub.add_parser("examples", formatter_class=fmt, help="list the bundled surfaces",
                       description="List the bundled procedural surfaces, their parameters "
                                   "and sizes at the default parameters.",
                       epilog=_examples("""
                           rigidfold examples
                           rigidfold examples --json
                       """))
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p.set_defaults(run=cmd_examples)

    p = sub.add_parser("info", formatter_class=fmt, help="summarise a FOLD file",
                       description="Counts by role and assignment, angle-sum residuals, fold "
                                   "angles, bounds and degrees of freedom (crease motions "
                                   "with rigid panels at a folded state; the flat state's "
                                   "first-order count apart) of a FOLD pattern or an SVG "
                                   "drawing (regularised as import does).",
                       epilog=_examples("""
                           rigidfold info tri.fold
                           rigidfold info dome.fold --json info.json --plot dome.png
                           rigidfold info miura-ori.svg
                       """))
    p.add_argument("fold", metavar="IN.fold|IN.svg")
    p.add_argument("--frame", default=None,
                   help="frame to read: an index, foldedForm or creasePattern (default top level)")
    p.add_argument("--json", metavar="OUT.json", help="also write the summary as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="also render the pattern to a PNG")
    from ._common import add_regularize_argument

    add_regularize_argument(p)
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=cmd_info)

    from .pipeline import add_pipeline_arguments, add_report_arguments

    p = sub.add_parser("pipeline", formatter_class=fmt,
                       help="design → develop → fold → simulate → gcode → report, in one run",
                       description="Run every stage in order on a surface (through design) "
                                   "or a crease pattern (FOLD/SVG, from folding), stop a "
                                   "stage with its reason, and write DIR/report.html, "
                                   "DIR/report.json (verdict, reasons, stages) and "
                                   "DIR/path.glb beside each stage's files. A FOLD "
                                   "input's frame_unit sizes the sheet for simulate and "
                                   "gcode alike; a unitless one needs --scale-mm "
                                   "(refused, exit 2, before any stage runs). Exit 0 "
                                   "feasible, 3 not (infeasible or incomplete).",
                       epilog=_examples("""
                           rigidfold pipeline dome.obj --scale 0.8 --thickness 0.5mm --material steel -o build/dome
                           rigidfold pipeline --example dome --fold-limit 170deg --thickness 0.5mm -o build/dome
                           rigidfold pipeline cp.svg --thickness 1mm -o build/cp
                       """))
    add_pipeline_arguments(p, _surface_args)
    p.set_defaults(run=cmd_pipeline)
    p = sub.add_parser("report", formatter_class=fmt,
                       help="rebuild report.html, report.json and path.glb from a run's files",
                       description="Gather the files the stages wrote into DIR (solve.json, "
                                   "fold.json + path.fold, sim.json, a G-code sidecar) into "
                                   "DIR/report.json, DIR/report.html and DIR/path.glb. Exit "
                                   "0 feasible, 3 not.",
                       epilog=_examples("""
                           rigidfold report build/dome
                       """))
    add_report_arguments(p)
    p.set_defaults(run=cmd_report)

    from .sweep import add_sweep_arguments

    p = sub.add_parser("sweep", formatter_class=fmt,
                       help="a design-space sweep on a Dask cluster (extra `sweep`)",
                       description="Run `rigidfold pipeline` for every combination (or "
                                   "every row) of a sweep file's inputs and parameters, as "
                                   "tasks on an embedded Dask LocalCluster, an existing "
                                   "scheduler, or serially (--workers 1). Writes "
                                   "DIR/results.parquet and .csv (one row per run), "
                                   "DIR/summary.html and DIR/runs/<input>-<key>/. A re-run "
                                   "skips finished runs. Exit 0 every run has a row, 3 some "
                                   "run ended in an error, 130 interrupted (rows kept).",
                       epilog=_examples("""
                           rigidfold sweep sweep.toml -o build/sweep
                           rigidfold sweep sweep.toml -o build/sweep --scheduler tcp://head:8786
                           rigidfold sweep sweep.toml -o build/sweep --workers 1
                           rigidfold sweep --example -o build/sweep
                           rigidfold sweep --print-example
                           rigidfold sweep sweep.toml --dry-run
                       """))
    add_sweep_arguments(p)
    p.set_defaults(run=cmd_sweep)
    from .check import add_check_arguments

    p = sub.add_parser("check", formatter_class=fmt,
                       help="validity of a FOLD or SVG crease pattern (exit 0 valid, 3 not)",
                       description="Check a FOLD file (every frame) or an SVG crease pattern: "
                                   "developability, isometry between frames, M/V against fold "
                                   "angles, Kawasaki and Maekawa where flat-foldability is "
                                   "claimed, local and global face intersections, slivers "
                                   "and gaps. Exit 0 valid, 3 not valid, 2 unreadable.",
                       epilog=_examples("""
                           rigidfold check build/dome/pattern.fold
                           rigidfold check miura-ori.svg --json check.json
                           rigidfold check other-tool.fold --angle-tol 1e-5
                       """))
    add_check_arguments(p)
    p.set_defaults(run=cmd_check)
    return top


def _frame_arg(value: str | None) -> int | str | None:
    if value is None:
        return None
    return int(value) if value.lstrip("-").isdigit() else value


def main(argv: Sequence[str] | None = None) -> int:
    import time

    # when this process is the command (argv from the command line), its clock starts
    # with the process: a time budget (design --max-seconds) counts Python's start-up
    started = time.perf_counter() - (_seconds_since_process_start() if argv is None else 0.0)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, --version, or a usage error (already printed)
        return int(done.code or 0)
    args.started = started
    if getattr(args, "frame", None) is not None:
        args.frame = _frame_arg(args.frame)
    return run_command(args)


def _seconds_since_process_start() -> float:
    """Seconds since this process started (Linux ``/proc``; 0 where it cannot be read)."""
    import os

    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        start_ticks = int(fields[19])            # field 22, starttime (clock ticks)
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        return max(uptime - start_ticks / os.sysconf("SC_CLK_TCK"), 0.0)
    except (OSError, ValueError, IndexError):
        return 0.0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
