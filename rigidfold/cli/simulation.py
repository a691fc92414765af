"""``rigidfold simulate``: the CLI command around :func:`sim.simulate`.

::

    rigidfold simulate IN.fold|IN.svg --thickness 0.5mm --material steel
                       [--vertex-relief R] [--path PATH.fold] [--mode kinematic|dynamic]
                       [--scale-mm MM] [-o DIR]

writes ``DIR/sim.json`` (``verdict``, ``reasons``, ``max_loop_error_mm``,
``first_clash_fraction`` and the per-step log), ``DIR/sim.gif`` and ``DIR/model.xml``
(the MJCF, for MuJoCo's own viewer), each atomically. Exit 0 feasible, 3 incomplete or infeasible;
bad input raises :class:`InputError` (the CLI's main prints it as one line naming the
file and exits 2).

Input: an Origami Simulator SVG (its target fold angles), a FOLD crease pattern with
``edges_foldAngle``, or a FOLD folded form with a ``creasePattern`` frame (the target is
the folded form's fold angles). The sheet's size is the file's: a FOLD file's
``frame_unit`` (mm, cm, m, in, pt, um, nm; :func:`rigidfold.export.mm_per_unit`, the
scale ``rigidfold gcode`` cuts at) or, for a unitless file (``"unit"`` or no
``frame_unit``), ``--scale-mm`` millimetres per unit, without which it is refused (exit
2); an SVG is in mm already. Thickness units are converted here, at the edge ("0.5mm",
"1 mm", "0.05 cm", bare numbers are mm), the vertex relief radius too
(``--vertex-relief``, >= 0, default 0: none).
"""

from __future__ import annotations

import argparse
import json
import math
import re
from pathlib import Path

import numpy as np

from rigidfold.errors import InputError
from rigidfold.export import MM_PER_UNIT

__all__ = ["add_simulate_arguments", "cmd_simulate", "parse_length", "parse_thickness",
           "load_input"]

_UNITS_MM = {"": 1.0, "µm": 1e-3, **MM_PER_UNIT}   # a bare number is mm


def parse_length(text: str | float, option: str = "--thickness", *,
                 zero: bool = False) -> float:
    """A length in mm from ``"0.5mm"``, ``"1 mm"``, ``"0.5"`` (mm), ``"0.02in"``: > 0, or
    >= 0 with ``zero``; else :class:`InputError` naming ``option``."""
    if isinstance(text, (int, float)):
        value, unit = float(text), ""
    else:
        m = re.fullmatch(r"\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*([a-zA-Zµ]*)\s*",
                         str(text))
        if not m or m.group(2).lower() not in _UNITS_MM:
            raise InputError(f"{option}: expected a length like 0.5mm, 1 mm or 0.5 (mm), "
                             f"got {text!r}")
        value, unit = float(m.group(1)), m.group(2).lower()
    t = value * _UNITS_MM[unit]
    if not (math.isfinite(t) and (t >= 0.0 if zero else t > 0.0)):
        raise InputError(f"{option} must be {'>=' if zero else '>'} 0, got {text!r}")
    if not (t == 0.0 or _MIN_LENGTH_MM <= t <= _MAX_LENGTH_MM):
        raise InputError(f"{option} must lie between {_MIN_LENGTH_MM:g} mm and "
                         f"{_MAX_LENGTH_MM:g} mm, got {text!r}")
    return t


_MIN_LENGTH_MM, _MAX_LENGTH_MM = 1e-3, 100.0
"""Sheet thicknesses and relief radii outside this range are typing errors (1 µm foil to
10 cm plate): MuJoCo's panel masses and inertias vanish or overflow beyond them."""


def parse_thickness(text: str | float) -> float:
    """A sheet thickness in mm from ``"0.5mm"``, ``"1 mm"``, ``"0.5"`` (mm), ``"0.02in"``.

    >>> parse_thickness("0.5mm"), parse_thickness("1 mm"), parse_thickness("0.5")
    (0.5, 1.0, 0.5)
    """
    return parse_length(text, "--thickness")


def _angle(text: str) -> float:
    m = re.fullmatch(r"\s*([-+]?\d*\.?\d+(?:[eE][-+]?\d+)?)\s*(deg|°|rad)?\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"expected an angle like 170deg, got {text!r}")
    v = float(m.group(1))
    return v if m.group(2) == "rad" else math.radians(v)


def add_simulate_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``rigidfold simulate``."""
    p.add_argument("input", metavar="IN.fold|IN.svg",
                   help="a crease pattern (FOLD with edges_foldAngle, or an Origami "
                        "Simulator SVG) or a folded form with a creasePattern frame")
    p.add_argument("--thickness", required=True, metavar="T",
                   help="sheet thickness: 0.5mm, 1 mm, or a bare number in mm")
    p.add_argument("--material", default="steel",
                   help="steel, stainless, aluminium, card or paper (default steel)")
    p.add_argument("--vertex-relief", default="0", metavar="R",
                   help="radius of the relief hole cut at every vertex shared by two or more "
                        "panels: 0.5mm, 1 mm or a bare number in mm (default 0: none)")
    p.add_argument("--path", default=None, metavar="PATH.fold",
                   help="a folding path from `rigidfold fold` (default: computed from flat "
                        "to the target)")
    p.add_argument("--mode", choices=("kinematic", "dynamic"), default="kinematic",
                   help="kinematic: sweep the path, exact clearances (default); dynamic: "
                        "servos, gravity, plastic creases")
    p.add_argument("--fold-limit", type=_angle, default=math.pi, metavar="ANGLE",
                   help="largest fold angle of a crease (default 180deg)")
    from ._common import bounded

    p.add_argument("--duration", type=bounded(0, 3600, lo_open=True), default=2.0,
                   metavar="S",
                   help="dynamic: seconds to traverse the path (default 2)")
    p.add_argument("--drive", choices=("all", "dof"), default="all",
                   help="dynamic: a servo on every tree crease (default) or one per "
                        "degree of freedom")
    p.add_argument("-o", "--output", default=None, metavar="DIR",
                   help="directory for sim.json, sim.gif, model.xml (default: beside IN)")
    from ._common import add_panels_argument, add_regularize_argument, add_scale_mm_argument

    add_panels_argument(p, "(the triangles either side separate panels hinged there)")
    add_regularize_argument(p)
    add_scale_mm_argument(p)
    p.add_argument("-q", "--quiet", action="store_true")


def load_input(path: str, regularize_tol: float | bool | None = None):
    """The flat crease pattern, its target fold angles (radians) and whether it was drawn
    (:func:`rigidfold.sheetinput.load_sheet`: a drawing is regularised as ``rigidfold
    import`` does; panels are exactly rigid on every route)."""
    from rigidfold.sheetinput import load_sheet

    sheet = load_sheet(path, regularize_tol=regularize_tol)
    pattern, target = sheet.flat_and_target()
    return pattern, target, sheet.drawn


def cmd_simulate(args: argparse.Namespace) -> int:
    """``rigidfold simulate``: 0 feasible, 3 incomplete or infeasible; bad input raises
    :class:`InputError` attributed to the input file (the CLI prints it, exit 2)."""
    try:
        return _simulate_command(args)
    except InputError as err:
        raise err.at(args.input) from None


def _simulate_command(args: argparse.Namespace) -> int:
    from sim._mujoco import require_mujoco
    from sim.animation import write_result_gif
    from sim.dynamic import DynamicOptions
    from sim.materials import Sheet, material
    from sim.model import ModelOptions
    from sim.paths import path_from_fold
    from sim.result import Verdict
    from sim.simulate import SimOptions, simulate
    from rigidfold.atomic import write_text_atomic
    from rigidfold.export import mm_per_unit, pattern_in_mm

    src = args.input
    thickness = parse_thickness(args.thickness)
    relief = parse_length(getattr(args, "vertex_relief", "0"), "--vertex-relief", zero=True)
    mat = material(args.material)
    require_mujoco()
    from rigidfold.sheetinput import load_sheet

    given = load_sheet(src, regularize_tol=getattr(args, "regularize_tol", None))
    given.require_developable()
    pattern, target = given.flat_and_target()
    # the file's length unit (or --scale-mm) sizes the sheet, as `gcode` cuts it: a
    # unitless file is refused here, before any work
    scale_mm = getattr(args, "scale_mm", None)
    mm_per_unit(pattern, scale_mm)
    sheet = Sheet(thickness_mm=thickness, material=mat, fold_limit=args.fold_limit)
    path = None
    if args.path is not None:
        path = path_from_fold(pattern, args.path, target=target)
    elif target is None:
        raise InputError("a flat crease pattern needs edges_foldAngle (its target) or "
                         "--path", src)
    # a folded form's own fold angles are a rigid state: the sheet must reach them
    opts = SimOptions(mode=args.mode, stiff_panels=False,
                      model=ModelOptions(vertex_relief_mm=relief),
                      dynamic=DynamicOptions(duration=args.duration, drive=args.drive),
                      target_is_state=given.folded)
    panels: dict = {"model": "rigid"}
    panels_text = None
    if getattr(args, "panels", "rigid") == "triangulated":
        if path is not None:
            raise InputError("--panels triangulated finds its own creases and path from "
                             "flat; give it without --path", src)
        from rigidfold.bending import crease_joins, panels_entry
        from sim.paths import rigid_run

        if given.folded:
            # the joins the unfolding bends, as `rigidfold fold` and the pipeline crease
            # a folded form (the fold from flat asks another question: the square tiling
            # at 1 stopped at the fold limit at 0.61 with rigid panels, which crease_joins
            # once took for getting there, while its unfolding creased 34 joins)
            joined = crease_joins(given.pattern, to=0.0)
        else:
            fold_opts, tgt = rigid_run(pattern, target, fold_limit=sheet.fold_limit,
                                       rigid=opts.model.rigid)
            joined = crease_joins(pattern, to=1.0, target=tgt, start="flat",
                                  options=fold_opts)
        panels, panels_text = panels_entry(joined)
        if not isinstance(joined, str):
            # one topology: the folded form and its creasePattern frame share the edges
            pattern = pattern.replace(edges_assignment=joined.pattern.edges_assignment)
    # the path (fold angles) is the same at any scale; the model is built in mm
    result, sm, run = simulate(pattern_in_mm(pattern, scale_mm), sheet, target=target,
                               path=path, options=opts)
    # the rigid-panel path stopped short of the fold asked for (no clash): would panels
    # that bend get there? (rigidfold.bending, as `fold` says it; the verdict stands)
    bending = None
    doc = result.to_json()
    doc["panels"] = panels
    if path is None and result.verdict is Verdict.INCOMPLETE and result.first_clash is None \
            and panels["model"] == "rigid":
        from rigidfold.bending import bending_json, panel_bending
        from sim.paths import rigid_run

        fold_opts, tgt = rigid_run(pattern, target, fold_limit=sheet.fold_limit,
                                   rigid=opts.model.rigid)
        bending = panel_bending(pattern, to=1.0, target=tgt, start="flat",
                                options=fold_opts)
        doc.update(bending_json(bending))
    out = Path(args.output) if args.output else Path(src).resolve().parent
    from rigidfold.atomic import make_output_dir

    make_output_dir(out)
    write_text_atomic(out / "sim.json", json.dumps(doc, indent=1, allow_nan=False) + "\n")
    write_text_atomic(out / "model.xml", sm.to_xml())
    write_result_gif(result, sm, run, out / "sim.gif",
                     title=f"{thickness:g} mm {mat.name}: {result.verdict.value}")
    if not getattr(args, "quiet", False):
        if panels_text is not None:
            print(panels_text)
        print(result.message)
        if isinstance(bending, tuple):
            from rigidfold.bending import bending_summary

            print("panels allowed to bend (a diagnosis: the verdict above stands): "
                  + bending_summary(bending)
                  + " (collisions not checked; sim.json: panel_bending)")
    return 0 if result.success else 3
