"""``rigidfold fold``: a rigid folding motion checked for collisions
(:func:`rigidfold.motion_collisions.fold_with_collisions`) and its outputs."""

from __future__ import annotations

import argparse
import re

import numpy as np
from numpy.typing import NDArray

from ._common import _fraction, add_panels_argument, add_regularize_argument, bounded

FloatArray = NDArray[np.float64]


def add_fold_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``rigidfold fold IN.fold|IN.svg [--to FRACTION] -o DIR``."""
    p.add_argument("input", metavar="IN.fold|IN.svg",
                   help="a folded form (FOLD, 3D top level) or a crease pattern (FOLD "
                        "creasePattern with edges_foldAngle, or an Origami Simulator SVG)")
    p.add_argument("--to", type=_fraction, default=None, metavar="FRACTION",
                   help="how far to fold, as progress along the motion: the fold fraction "
                        "1 - |rho - target| / |target| over the creases, 0 = flat, 1 = the "
                        "target form (default: 0 for a folded form, 1 for a crease pattern)")
    p.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="directory for path.fold, fold.json, unfold.gif (and unfold.mp4)")
    p.add_argument("--thickness", type=_thickness_text, default="0", metavar="T",
                   help="sheet thickness: a length (0.5mm, 0.02in), or a bare number in "
                        "the pattern's unit; panels closer than this clash (default 0: "
                        "penetration only)")
    add_panels_argument(p, "(written to path.fold, so gcode scores them)")
    add_regularize_argument(p)
    p.add_argument("-q", "--quiet", action="store_true")


def _thickness_text(text: str) -> str:
    """``--thickness`` as typed: a bare number (the pattern's unit) is checked here, a
    length with a unit once the pattern's unit is known (:func:`thickness_in_units`)."""
    try:
        bounded(0, 1e3)(text)
    except argparse.ArgumentTypeError:
        if not re.fullmatch(r"\s*[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?\s*"
                            r"[a-zA-Zµ]+\s*", text):
            raise argparse.ArgumentTypeError(
                f"expected a length like 0.5mm or a number in the pattern's unit, got "
                f"{text!r}") from None
    return text


def thickness_in_units(text: str | float, pattern, source: str = "") -> float:
    """The sheet thickness ``--thickness`` asks for, in ``pattern``'s unit: a bare number
    is in that unit; a length with a unit (``"0.5mm"``, ``"0.02in"``) is converted by the
    pattern's length unit (:func:`rigidfold.export.mm_per_unit`), and refused, naming the
    option, for a pattern whose unit is not a length.

    >>> from rigidfold.pattern import Pattern
    >>> cm = Pattern.from_faces([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], meta={"unit": "cm"})
    >>> thickness_in_units("0.5mm", cm), thickness_in_units("0.5", cm)
    (0.05, 0.5)
    """
    from ..errors import InputError
    from ..export import mm_per_unit
    from .simulation import parse_length

    try:
        return bounded(0, 1e3)(str(text))
    except argparse.ArgumentTypeError:
        pass
    t_mm = parse_length(text, "--thickness", zero=True)
    try:
        return t_mm / mm_per_unit(pattern)
    except InputError:
        unit = str(pattern.meta.get("unit"))
        raise InputError(f"--thickness {text}: {source + ': ' if source else ''}the "
                         f"pattern's unit is {unit!r}, not a length, so a thickness in mm "
                         "cannot be placed on it; give it as a bare number in the "
                         "pattern's unit") from None


def cmd_fold(args: argparse.Namespace) -> int:
    """``rigidfold fold``: 0 done without collision (the target, the fraction asked for,
    the closest rigid state, or folding up as far as the fold limit), 3 collision,
    blocked, stalled or stopped at the fold limit on the way to flat, 2 bad input
    (InputError, turned into one line by the CLI's main)."""
    from ..motion_collisions import fold_with_collisions, write_fold_outputs
    from ..sheetinput import load_sheet

    from ..atomic import make_output_dir

    sheet = load_sheet(args.input, regularize_tol=getattr(args, "regularize_tol", None))
    sheet.require_developable()
    pattern, target = sheet.pattern, sheet.target
    thickness = thickness_in_units(args.thickness, pattern, args.input)
    make_output_dir(args.output)        # before the work; removed again if the run fails
    # exactly rigid panels on every route: a drawing was regularised on loading
    options = None
    if sheet.regularization is not None and not getattr(args, "quiet", False):
        print(f"{args.input}: {sheet.regularization.note()}")
    if target is None:
        to, start, top = (0.0 if args.to is None else args.to), None, None
    else:
        to, start, top = (1.0 if args.to is None else args.to), "flat", np.degrees(target)
    panels: dict = {"model": "rigid"}
    model = getattr(args, "panels", "rigid")
    if model == "triangulated":
        from ..bending import crease_joins, panels_entry

        joined = crease_joins(pattern, to=to, target=target, start=start, options=options)
        panels, text = panels_entry(joined)
        if not isinstance(joined, str):
            pattern = joined.pattern
        if not getattr(args, "quiet", False):
            print(text)
    report = fold_with_collisions(pattern, to=to, target=target, start=start,
                                  thickness=thickness, options=options)
    path = report.path
    # done: the target or the fraction asked for, a real local minimum of the distance
    # to a target that is no rigid state, or (folding up) as far as the fold limit
    # allows; a stall, a block, a collision or a fold limit on the way to flat is not
    from ..bending import got_there

    done = report.first_collision is None and got_there(path)
    # stopped short with rigid panels: would bendable panels get there? (a diagnosis;
    # the verdict stands)
    bending, extra = None, {"panels": panels,
                            "thickness": {"value": thickness, "unit": str(pattern.meta.get(
                                "unit", "mm")), "given": str(args.thickness)}}
    if not done and report.first_collision is None and model == "rigid":
        from ..bending import bending_json, panel_bending

        bending = panel_bending(pattern, to=to, target=target, start=start,
                                options=options)
        extra.update(bending_json(bending))
    write_fold_outputs(report, args.output, top_fold_angles_deg=top,
                       frame_classes=("creasePattern",) if target is not None
                       else ("foldedForm",), extra_json=extra)
    if not getattr(args, "quiet", False):
        print(f"{report.status.value}: {report.message}; fold fraction "
              f"{float(path.fold_fraction[-1]):.4f} (asked {to:g}), largest fold angle "
              f"on the path {np.degrees(path.max_fold_angle):.4g}°; {_dof_text(report)}")
        if isinstance(bending, tuple):
            from ..bending import bending_summary

            print("panels allowed to bend (a diagnosis: the verdict above stands): "
                  + bending_summary(bending)
                  + " (collisions not checked; fold.json: panel_bending)")
            if any(b.reached for b in bending if b.model == "free joins"):
                print(f"to fold it with those joins creased (scored as creases): "
                      f"rigidfold fold {args.input} --panels triangulated -o DIR")
    return 0 if done else 3


def _dof_text(report) -> str:
    """The crease motions with rigid panels, and the flat state's count apart."""
    dof = "not measured (no folded state)" if report.dof is None else str(report.dof)
    text = f"dof {dof} (crease motions with rigid panels at a folded state)"
    if report.dof_flat_first_order is not None:
        text += f", {report.dof_flat_first_order} first-order at the flat state"
    return text
