"""The ``rigidfold`` command line: a few lines around one library call per subcommand.

Exit codes (DESIGN.md): 0 done; 2 bad input or usage — one line on stderr naming the
file and the problem, no traceback, no output file; 3 the run finished but the result is
not valid (outputs are still written and say so).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import textwrap
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np

from ..errors import InputError, MachineError

EXIT_OK, EXIT_INPUT, EXIT_INVALID = 0, 2, 3


class _Parser(argparse.ArgumentParser):
    """argparse with examples kept verbatim and usage errors as one line (exit 2)."""

    def error(self, message: str) -> None:  # noqa: D401 - argparse API
        self.exit(EXIT_INPUT, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _examples(text: str) -> str:
    return "examples:\n" + textwrap.indent(textwrap.dedent(text).strip("\n"), "  ")


# ---------------------------------------------------------------------- subcommands
def _load_surface(args: argparse.Namespace):
    from .. import examples, mesh

    if (args.surface is None) == (args.example is None):
        raise InputError("give a SURFACE file or --example NAME (not both)")
    if args.example is not None:
        if args.cut is not None:
            raise InputError("--cut applies to a SURFACE file, not to --example")
        return examples.example(args.example)
    return mesh.load_surface(args.surface, cut=args.cut)


def cmd_tessellate(args: argparse.Namespace) -> int:
    from ..foldfile import write_fold
    from ..tessellate import tessellate

    surface = _load_surface(args)
    pattern = tessellate(surface, tuck=args.tuck, scale=args.scale,
                         depth_factor=args.depth_factor, digons=True if args.digons else None)
    write_fold(args.output, pattern, frame_classes=("foldedForm", "rigidfold:initialEstimate"),
               title="initial estimate of the tessellation (before solving)")
    if not args.quiet:
        res = pattern.developability_residual
        worst = float(np.abs(res).max()) if res.size else 0.0
        g = pattern.meta["generator"]
        print(f"{args.output}: {pattern.n_vertices} vertices, {pattern.n_edges} edges, "
              f"{pattern.n_faces} triangles ({g['colouring']}, scale {g['scale']}); "
              f"max |2π − Σθ| = {worst:.3g} rad")
    return EXIT_OK


def cmd_design(args: argparse.Namespace) -> int:
    from ..develop import develop
    from ..export import flat_noise_zeroed, write_design_fold, write_dxf, write_pdf
    from ..foldfile import write_fold
    from ..progress import TerminalProgress
    from ..solve import SolveOptions, solve
    from ..svgwrite import write_svg
    from ..tessellate import tessellate

    options = SolveOptions(fold_limit=args.fold_limit, fit_weight=args.fit_weight,
                           max_iterations=args.max_iterations, max_seconds=args.max_seconds,
                           fit=not args.no_fit)
    surface = _load_surface(args)
    initial = tessellate(surface, tuck=args.tuck, scale=args.scale,
                         depth_factor=args.depth_factor, digons=True if args.digons else None)
    with TerminalProgress("design", enabled=not args.quiet) as bar:
        result = solve(initial, options, progress=bar)
    out = Path(args.output)
    out.mkdir(parents=True, exist_ok=True)
    solved = result.pattern.replace(meta={**result.pattern.meta,
                                          "solve": {"status": result.status.value,
                                                    "message": result.message}})
    title = ("solved folded form" if result.success
             else f"NOT VALID ({result.status.value}): {result.message}")
    # the crease pattern: only a developable result has one (a failed solve may not be)
    try:
        development = develop(solved)
    except InputError as err:
        development, why = None, str(err)
    if development is not None:
        write_design_fold(out / "pattern.fold", solved, development.pattern, initial,
                          title=title)
        cp = development.pattern
        angles = flat_noise_zeroed(np.degrees(solved.fold_angles), cp.edges_assignment)
        a = cp.edges_assignment
        against = ((a == "M") & (angles > 0)) | ((a == "V") & (angles < 0))
        # a result that did not converge can fold creases against their assignment: its
        # SVG then carries no target angles rather than wrong ones
        write_svg(out / "crease_pattern.svg", cp,
                  fold_angles_deg=None if against.any() else angles)
        write_dxf(out / "crease_pattern.dxf", cp)
        write_pdf(out / "crease_pattern.pdf", cp, title=str(args.surface or args.example))
    else:
        write_fold(out / "pattern.fold", solved, frame_classes=("foldedForm",),
                   frames=[(initial, ("foldedForm", "rigidfold:initialEstimate"),
                            "initial estimate (before solving)")], title=title)
    report = result.to_json()
    report["development"] = (development.to_json() if development is not None
                             else {"status": "not developed", "message": why})
    report["input"] = {"surface": str(args.surface or args.example),
                       "tuck": args.tuck, "scale": args.scale,
                       "depth_factor": args.depth_factor,
                       "pattern": {"vertices": initial.n_vertices, "faces": initial.n_faces,
                                   "edges": initial.n_edges}}
    _write_text_atomic(out / "solve.json", json.dumps(report, indent=2, default=_json_default)
                       + "\n")
    _write_text_atomic(out / "folded.obj", _obj_text(result.pattern))
    if not args.quiet:
        r = result
        print(f"{out}/: {r.status.value} after {r.nit} iterations; "
              f"Hausdorff distance to the target {r.hausdorff:.3g} "
              f"{r.pattern.meta.get('unit', 'mm')}; {r.message}")
    valid = result.success and development is not None and development.success
    return EXIT_OK if valid else EXIT_INVALID


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _obj_text(pattern) -> str:
    """The folded form as OBJ text (through trimesh), keeping vertex order."""
    import trimesh

    mesh = trimesh.Trimesh(pattern.vertices_coords, pattern.faces_vertices, process=False)
    return mesh.export(file_type="obj")


def _lazy(module: str, name: str) -> Callable[[argparse.Namespace], int]:
    """A subcommand whose implementation lives in ``module`` and is imported only when the
    command runs (so ``rigidfold --help`` stays fast and optional parts stay optional)."""

    def run(args: argparse.Namespace) -> int:
        import importlib

        return getattr(importlib.import_module(module), name)(args)

    return run


cmd_develop = _lazy("rigidfold.export", "cmd_develop")
cmd_export = _lazy("rigidfold.export", "cmd_export")
cmd_fold = _lazy("rigidfold.motion_collisions", "cmd_fold")
cmd_gcode = _lazy("rigidfold.cli.fabrication", "cmd_gcode")
cmd_machines = _lazy("rigidfold.cli.fabrication", "cmd_machines")
cmd_stream = _lazy("rigidfold.cli.fabrication", "cmd_stream")
cmd_simulate = _lazy("rigidfold.cli.simulation", "cmd_simulate")
cmd_import = _lazy("rigidfold.svgread", "cmd_import")


def cmd_examples(args: argparse.Namespace) -> int:
    from ..examples import list_examples

    rows = list_examples()
    if args.json:
        print(json.dumps(rows, indent=2))
        return EXIT_OK
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        params = ",".join(f"{k}={v}" for k, v in r["params"].items())
        print(f"{r['name']:<{width}}  {r['vertices']:>6} vertices {r['faces']:>6} faces  "
              f"[{params}]  {r['description']}")
    return EXIT_OK


def pattern_summary(pattern) -> dict[str, Any]:
    """Everything ``rigidfold info`` reports, as JSON-ready plain data."""
    X = pattern.vertices_coords
    res = pattern.developability_residual
    from ..constraints import cropped_fold_angles

    rho = cropped_fold_angles(pattern, pattern.vertices_coords)
    a = pattern.edges_assignment
    creases = np.isin(a, ("M", "V"))
    valid = ((a == "V") & (rho >= 0)) | ((a == "M") & (rho <= 0))
    out: dict[str, Any] = {
        "vertices": pattern.n_vertices,
        "edges": pattern.n_edges,
        "faces": pattern.n_faces,
        "euler_characteristic": pattern.euler_characteristic,
        "boundary_loops": len(pattern.boundary_loops),
        "interior_vertices": int(pattern.interior_vertices.size),
        **pattern.counts(),
        "angle_sum_residual_rad": {
            "max_abs": float(np.abs(res).max()) if res.size else 0.0,
            "rms": float(np.sqrt(np.mean(res ** 2))) if res.size else 0.0,
            "worst_vertex": int(pattern.interior_vertices[np.argmax(np.abs(res))])
            if res.size else None,
        },
        "fold_angle_deg": {
            "min": float(np.degrees(rho.min())) if rho.size else 0.0,
            "max": float(np.degrees(rho.max())) if rho.size else 0.0,
            "creases_against_assignment": int((creases & ~valid).sum()),
            "note": "creases read in their assignment's cropped range (METHOD.md §3)",
        },
        "bounds": {"min": X.min(axis=0).tolist(), "max": X.max(axis=0).tolist(),
                   "unit": pattern.meta.get("unit", "mm")},
        "meta": {k: v for k, v in pattern.meta.items()},
    }
    return out


def cmd_info(args: argparse.Namespace) -> int:
    from ..foldfile import read_pattern

    pattern = read_pattern(args.fold, frame=args.frame)
    info = pattern_summary(pattern)
    info["file"] = str(args.fold)
    if args.json:
        _write_text_atomic(args.json, json.dumps(info, indent=2, default=str) + "\n")
    if args.plot:
        from ..render import render_pattern

        render_pattern(pattern, args.plot, title=Path(args.fold).name)
    if not args.quiet:
        _print_info(info)
    return EXIT_OK


def _print_info(info: dict[str, Any]) -> None:
    u = info["bounds"]["unit"]
    lo, hi = info["bounds"]["min"], info["bounds"]["max"]
    r = info["angle_sum_residual_rad"]
    f = info["fold_angle_deg"]
    print(f"{info['file']}")
    print(f"  {info['vertices']} vertices ({info['interior_vertices']} interior), "
          f"{info['edges']} edges, {info['faces']} faces; Euler characteristic "
          f"{info['euler_characteristic']}, {info['boundary_loops']} boundary loop(s)")
    print("  faces by role:       " + ", ".join(f"{k} {v}" for k, v in info["faces_role"].items()))
    print("  edges by assignment: " + ", ".join(f"{k} {v}" for k, v in
                                               info["edges_assignment"].items()))
    print(f"  angle-sum residual 2π − Σθ: max |.| {r['max_abs']:.3g} rad, rms {r['rms']:.3g} rad")
    print(f"  fold angles {f['min']:.1f}° … {f['max']:.1f}°; "
          f"{f['creases_against_assignment']} crease(s) folded against their assignment")
    print("  bounds: " + " × ".join(f"[{a:.4g}, {b:.4g}]" for a, b in zip(lo, hi)) + f" {u}")


def _write_text_atomic(path: str | Path, text: str) -> None:
    from ..atomic import write_text_atomic

    write_text_atomic(path, text)


# ---------------------------------------------------------------------- parser
def _positive_scale(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0.0 < v <= 1.0):
        raise argparse.ArgumentTypeError(f"scale must satisfy 0 < s <= 1, got {text}")
    return v


def _angle(text: str) -> float:
    """An angle: ``170deg``, ``170°``, ``2.9rad`` or a plain number of degrees -> radians."""
    t = text.strip().lower()
    try:
        if t.endswith("rad"):
            return float(t[:-3])
        for suffix in ("deg", "°"):
            if t.endswith(suffix):
                return math.radians(float(t[: -len(suffix)]))
        return math.radians(float(t))
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an angle: {text!r} (e.g. 170deg)") from None


def _fraction(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (0.0 <= v <= 1.0):
        raise argparse.ArgumentTypeError(f"must lie in [0, 1], got {text}")
    return v


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (v > 0.0 and math.isfinite(v)):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text}")
    return v


def _surface_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("surface", nargs="?", metavar="SURFACE",
                   help="mesh file: OBJ, OFF, PLY, STL or GLB (polygon faces are kept)")
    p.add_argument("--example", metavar="NAME[:k=v,...]",
                   help="a bundled surface instead of a file (see `rigidfold examples`)")
    p.add_argument("--cut", metavar="CUT.json",
                   help="JSON list of [u, v] vertex pairs along which to open the mesh")
    p.add_argument("--tuck", default="star", choices=["star"], help="tuck type (default star)")
    p.add_argument("--scale", type=_positive_scale, default=0.8,
                   help="shrink factor 0 < s <= 1 of the surface faces (default 0.8)")
    p.add_argument("--depth-factor", type=_positive, default=1.0,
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
                       description="Generate the star-tuck tessellation of a disk-shaped "
                                   "polyhedral surface and write its initial 3D estimate "
                                   "as FOLD.",
                       epilog=_examples("""
                           rigidfold tessellate dome.obj --scale 0.8 -o dome.fold
                           rigidfold tessellate --example tri-tiling --scale 1 -o tri.fold
                           rigidfold tessellate sphere.obj --cut seam.json -o sphere.fold
                           rigidfold tessellate --example square-tiling:n=6 -o sq.fold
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
                       """))
    _surface_args(p)
    p.add_argument("--fold-limit", type=_angle, default=math.pi, metavar="ANGLE",
                   help="largest |fold angle|, e.g. 170deg for metal (default 180deg)")
    p.add_argument("--fit-weight", type=_fraction, default=0.5, metavar="W",
                   help="w in [0, 1]: 0 fits along the normal only, 1 in every direction")
    p.add_argument("--no-fit", action="store_true", help="skip the fitting phase")
    p.add_argument("--max-iterations", type=int, default=300)
    p.add_argument("--max-seconds", type=_positive, default=600.0)
    p.add_argument("-o", "--output", required=True, metavar="DIR")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=cmd_design)

    from ..export import add_develop_arguments, add_export_arguments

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

    from ..motion_collisions import add_fold_arguments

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
                                   "DIR/sim.gif and DIR/model.xml. Exit 0 feasible, 3 "
                                   "infeasible.",
                       epilog=_examples("""
                           rigidfold simulate build/dome/pattern.fold --thickness 0.5mm --material steel -o build/dome
                           rigidfold simulate cp.fold --thickness 1mm --path build/miura/path.fold --mode dynamic
                       """))
    add_simulate_arguments(p)
    p.set_defaults(run=cmd_simulate)

    p = sub.add_parser("import", formatter_class=fmt,
                       help="convert an Origami Simulator SVG crease pattern to FOLD",
                       description="Read an SVG crease pattern (Origami Simulator colours: "
                                   "mountain red, valley blue, border black, cut green, facet "
                                   "yellow, undriven magenta; fold angle = opacity x 180°), "
                                   "split crossing lines, rebuild and triangulate the faces, "
                                   "and write a FOLD creasePattern in mm.",
                       epilog=_examples("""
                           rigidfold import miura-ori.svg -o miura.fold
                           rigidfold import drawing.svg --unit-mm 0.5 --snap 2e-4 -o cp.fold
                           rigidfold import sheet.svg --ignore-unknown -o cp.fold
                       """))
    p.add_argument("svg", metavar="IN.svg")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fold")
    p.add_argument("--unit-mm", type=_positive, default=None, metavar="MM",
                   help="millimetres per SVG user unit (default: width/height and viewBox; "
                        "1px = 25.4/96 mm)")
    p.add_argument("--snap", type=_positive, default=None, metavar="REL",
                   help="snapping distance / drawing diagonal (default 1e-4; 1e-9 for files "
                        "written by rigidfold)")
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
                                   "angles and bounds of a FOLD pattern.",
                       epilog=_examples("""
                           rigidfold info tri.fold
                           rigidfold info dome.fold --json info.json --plot dome.png
                       """))
    p.add_argument("fold", metavar="IN.fold")
    p.add_argument("--frame", default=None,
                   help="frame to read: an index, foldedForm or creasePattern (default top level)")
    p.add_argument("--json", metavar="OUT.json", help="also write the summary as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="also render the pattern to a PNG")
    p.add_argument("-q", "--quiet", action="store_true")
    p.set_defaults(run=cmd_info)
    return top


def _frame_arg(value: str | None) -> int | str | None:
    if value is None:
        return None
    return int(value) if value.lstrip("-").isdigit() else value


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as done:  # --help, --version, or a usage error (already printed)
        return int(done.code or 0)
    if getattr(args, "frame", None) is not None:
        args.frame = _frame_arg(args.frame)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except (InputError, MachineError) as err:
        print(f"rigidfold {args.command}: error: {err}", file=sys.stderr)
        return EXIT_INPUT
    except FileNotFoundError as err:
        print(f"rigidfold {args.command}: error: {err.filename}: no such file", file=sys.stderr)
        return EXIT_INPUT
    except IsADirectoryError as err:
        print(f"rigidfold {args.command}: error: {err.filename}: is a directory",
              file=sys.stderr)
        return EXIT_INPUT
    except PermissionError as err:
        print(f"rigidfold {args.command}: error: {err.filename}: permission denied",
              file=sys.stderr)
        return EXIT_INPUT
    except BrokenPipeError:  # stdout closed early (`rigidfold info x.fold | head`)
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print(f"rigidfold {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
