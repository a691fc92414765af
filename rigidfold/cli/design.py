"""``rigidfold examples``, ``tessellate``, ``design``, ``info`` and ``develop``: from a
surface to a solved folded form and its crease pattern."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError
from ._common import EXIT_INVALID, EXIT_OK, _print, _write_text_atomic, check_outputs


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

    check_outputs(args, "output")
    surface = _load_surface(args)
    pattern = tessellate(surface, tuck=args.tuck, scale=args.scale,
                         depth_factor=args.depth_factor, digons=True if args.digons else None,
                         truncation=args.truncation, twist=args.twist)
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


POST_SOLVE_SECONDS_PER_FACE = 2e-4
"""What ``design`` reserves of ``--max-seconds`` for the work after the solve's iterations
(the solve's exact intersection check and verification, development, writing FOLD, SVG,
DXF, PDF, OBJ, JSON), per face of the pattern on an idle machine (times
:func:`_machine_load`): about twice the 1.1e-4 s per face measured for development and
writing on ``dome:n=30`` (21,420 faces) with the writers' modules already imported."""


def _machine_load() -> float:
    """How many times slower than on an idle machine the work after the solve can be
    expected to run: the 1-minute load average per core, at least 1 (measured: the
    development and writing of dome:n=30 took 2.4 s idle and 9.7 s at a load of 7.5 on
    2 cores, 4.0x for a ratio of 3.75)."""
    import os

    try:
        return max(1.0, os.getloadavg()[0] / max(os.cpu_count() or 1, 1))
    except (OSError, AttributeError):
        return 1.0


def _preload_writers() -> None:
    """Import the writers' heavy modules (matplotlib's PDF backend, ezdxf, trimesh) before
    the solve, so that their import time is spent, and counted, before the solve's share
    of the budget is set."""
    import ezdxf  # noqa: F401
    import matplotlib.backends.backend_pdf  # noqa: F401
    import trimesh  # noqa: F401


def cmd_design(args: argparse.Namespace) -> int:
    """``rigidfold design``: tessellate, solve, develop, write. ``--max-seconds`` bounds the
    whole command from its start (the process's start when run from a shell, see
    :func:`rigidfold.cli.main`): the solve gets what is left after loading and
    tessellating, less a reserve for the work after it
    (:data:`POST_SOLVE_SECONDS_PER_FACE`); a solve stopped by that cap says so (status
    "time limit", exit 3), its outputs still written. ``solve.json["seconds"]`` records
    the budget and where the time went."""
    import time

    t_start = getattr(args, "started", None) or time.perf_counter()
    from ..develop import develop
    from ..export import flat_noise_zeroed, write_design_fold, write_dxf, write_pdf
    from ..foldfile import write_fold
    from ..progress import TerminalProgress
    from ..solve import SolveOptions, solve
    from ..svgwrite import write_svg
    from ..tessellate import tessellate

    from ..atomic import make_output_dir

    surface = _load_surface(args)
    out = make_output_dir(args.output)   # removed again if the run fails
    initial = tessellate(surface, tuck=args.tuck, scale=args.scale,
                         depth_factor=args.depth_factor, digons=True if args.digons else None,
                         truncation=args.truncation, twist=args.twist)
    _preload_writers()
    t_ready = time.perf_counter()
    reserve = POST_SOLVE_SECONDS_PER_FACE * initial.n_faces * _machine_load()
    solve_budget = args.max_seconds - (t_ready - t_start) - reserve
    options = SolveOptions(fold_limit=args.fold_limit, fit_weight=args.fit_weight,
                           max_iterations=args.max_iterations,
                           max_seconds=max(solve_budget, 1e-3), fit=not args.no_fit)
    with TerminalProgress("design", enabled=not args.quiet) as bar:
        result = solve(initial, options, progress=bar)
    t_solved = time.perf_counter()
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
    t_developed = time.perf_counter()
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
    obj = _obj_text(result.pattern)
    report = result.to_json()
    report["development"] = (development.to_json() if development is not None
                             else {"status": "not developed", "message": why})
    report["input"] = {"surface": str(args.surface or args.example),
                       "tuck": args.tuck, "scale": args.scale,
                       "truncation": args.truncation, "twist_deg": float(np.degrees(args.twist)),
                       "depth_factor": args.depth_factor,
                       "pattern": {"vertices": initial.n_vertices, "faces": initial.n_faces,
                                   "edges": initial.n_edges}}
    t_end = time.perf_counter()
    report["seconds"] = {
        "max_seconds": args.max_seconds, "solve_budget": options.max_seconds,
        "post_solve_reserve": reserve, "start_load_and_tessellate": t_ready - t_start,
        "solve": t_solved - t_ready, "develop": t_developed - t_solved,
        "write": t_end - t_developed, "total": t_end - t_start,
        "note": "from the start of the process; total excludes writing this file and "
                "folded.obj"}
    _write_text_atomic(out / "solve.json", json.dumps(report, indent=2, default=_json_default)
                       + "\n")
    _write_text_atomic(out / "folded.obj", obj)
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
    from ..foldfile import frame_fold_angles_deg, frame_to_pattern, read_fold
    from ..sheetinput import load_sheet, rigid_dof

    check_outputs(args, "json", "plot")
    target = None
    if str(args.fold).lower().endswith(".svg"):
        # a drawing: regularised as import/fold/simulate do (the same pattern)
        sheet = load_sheet(args.fold, regularize_tol=getattr(args, "regularize_tol", None))
        pattern, target = sheet.pattern, sheet.target
    else:
        doc = read_fold(args.fold)
        frame = doc.frame(args.frame)
        pattern = frame_to_pattern(frame, source=doc.source)
        deg = frame_fold_angles_deg(frame, pattern)
        if deg is not None and not np.any(pattern.vertices_coords[:, 2]):
            target = np.radians(np.nan_to_num(deg, nan=0.0))
    info = pattern_summary(pattern)
    info["file"] = str(args.fold)
    info["degrees_of_freedom"] = rigid_dof(pattern, target)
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
    d = info.get("degrees_of_freedom") or {}
    if d.get("dof") is not None:
        text = (f"  degrees of freedom: {d['dof']} crease motion(s) with rigid panels "
                f"({d['state']})")
    else:
        text = f"  degrees of freedom: not measured ({d.get('why')})"
    if d.get("dof_flat_first_order") is not None:
        text += f"; the flat state: {d['dof_flat_first_order']} at first order"
    print(text)


def _truncation(text: str) -> float:
    from ._common import _fraction

    v = _fraction(text)
    if v >= 1.0:
        raise argparse.ArgumentTypeError(f"must satisfy 0 <= t < 1, got {text}")
    return v


def add_tuck_arguments(p: argparse.ArgumentParser) -> None:
    """``--tuck`` and the variants' shape parameters (METHOD.md §2.4)."""
    from ._common import _angle

    p.add_argument("--tuck", default="star", choices=["star", "truncated", "curly", "twist"],
                   help="tuck type: star (default), truncated star, curly star or twist fold")
    p.add_argument("--truncation", type=_truncation, default=0.0, metavar="T",
                   help="truncated/twist: size of the flat bottom, 0 <= T < 1 (its "
                        "circumradius in the initial estimate is T·l/2; default 0)")
    p.add_argument("--twist", type=_angle, default=0.0, metavar="ANGLE",
                   help="curly/twist: rotation of the radial creases about the pivot, e.g. "
                        "15deg, below 180°/n (default 0)")


def add_develop_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``rigidfold develop`` (see :func:`cmd_develop`)."""
    p.add_argument("fold", metavar="IN.fold", help="FOLD file with a folded form")
    p.add_argument("-o", "--output", required=True, metavar="OUT.fold",
                   help="FOLD file: the folded form with the crease pattern as file_frames[0]")
    p.add_argument("--frame", default=None,
                   help="frame to develop: an index or class name (default the top level)")
    p.add_argument("--json", metavar="OUT.json", help="also write the development report")
    from ._common import bounded

    p.add_argument("--angle-tol", type=bounded(0, 1, lo_open=True), default=1e-6,
                   metavar="RAD",
                   help="refuse vertices with |2π − Σθ| above this (default 1e-6 rad)")
    p.add_argument("-q", "--quiet", action="store_true")


def cmd_develop(args: argparse.Namespace) -> int:
    """``rigidfold develop IN.fold -o OUT.fold``: exit 0 valid, 3 written but not valid
    (overlapping or not isometric), 2 bad input (InputError, raised to the CLI).

    Writes the chosen frame as the folded form with its development as
    ``file_frames[0]`` (:func:`write_design_fold`), keeping a frame of class
    ``rigidfold:initialEstimate`` as ``file_frames[1]``; ``meta["develop"]`` of the
    folded form records status, message and isometry error; ``--json`` writes
    :meth:`Development.to_json`.
    """
    from ..atomic import write_bytes_atomic
    from ..develop import DevelopTolerances, develop
    from ..export import write_design_fold
    from ..foldfile import read_fold, frame_to_pattern

    check_outputs(args, "output", "json")
    doc = read_fold(args.fold)
    folded = frame_to_pattern(doc.frame(args.frame), source=doc.source)
    initial = None
    for k in range(1, doc.n_frames):                 # keep an initial estimate if any
        if "rigidfold:initialEstimate" in doc.frame_classes(k):
            initial = frame_to_pattern(doc.frames[k], source=doc.source)
            break
    try:
        dev = develop(folded, tol=DevelopTolerances(angle_sum=args.angle_tol))
    except InputError as err:
        raise err.at(str(args.fold)) from None
    report = dev.to_json()
    out_folded = folded.replace(meta={**folded.meta, "develop": {
        "status": dev.status.value, "message": dev.message,
        "isometry_error": dev.isometry_error}})
    write_design_fold(args.output, out_folded, dev.pattern, initial,
                      title=None if dev.success else
                      f"NOT VALID ({dev.status.value}): {dev.message}")
    if args.json:
        write_bytes_atomic(args.json, (json.dumps(report, indent=2) + "\n").encode())
    _print(args, f"{args.output}: {dev.status.value}: {dev.message}")
    return 0 if dev.success else 3
