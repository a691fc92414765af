"""``rigidfold fold``: a rigid folding motion checked for collisions
(:func:`rigidfold.motion_collisions.fold_with_collisions`) and its outputs."""

from __future__ import annotations

import argparse

import numpy as np
from numpy.typing import NDArray

from ..assignment import assigned_fold_angles
from ..errors import InputError
from ..pattern import Pattern
from ._common import _fraction, bounded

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
    p.add_argument("--thickness", type=bounded(0, 1e3), default=0.0, metavar="T",
                   help="sheet thickness in the pattern's unit: panels closer than this "
                        "clash (default 0: penetration only)")
    p.add_argument("-q", "--quiet", action="store_true")


def _load(path: str) -> tuple[Pattern, FloatArray | None, bool]:
    """The pattern, its target angles (radians; None for a folded form) and whether it
    came from an SVG drawing."""
    if path.lower().endswith(".svg"):
        from ..svgread import read_svg

        imp = read_svg(path)
        return imp.pattern, assigned_fold_angles(np.radians(imp.fold_angles_deg),
                                                 imp.pattern.edges_assignment), True
    from ..foldfile import frame_fold_angles_deg, frame_to_pattern, read_fold

    doc = read_fold(path)
    frame = doc.frame(None)
    pattern = frame_to_pattern(frame, source=doc.source)
    if pattern.n_faces == 0:
        raise InputError("the top level has no faces", path)
    flat = float(np.abs(pattern.vertices_coords[:, 2]).max(initial=0.0)) <= 1e-9 * max(
        float(np.ptp(pattern.vertices_coords, axis=0).max(initial=0.0)), 1e-300)
    if not flat:
        return pattern, None, False
    deg = frame_fold_angles_deg(frame, pattern)
    if deg is None:
        raise InputError("a flat crease pattern needs edges_foldAngle (its target fold "
                         "angles) to be folded", path)
    return pattern, assigned_fold_angles(np.radians(np.nan_to_num(deg, nan=0.0)),
                                         pattern.edges_assignment), False


def cmd_fold(args: argparse.Namespace) -> int:
    """``rigidfold fold``: 0 done without collision (the target, the fraction asked for,
    the closest rigid state, or folding up as far as the fold limit), 3 collision,
    blocked, stalled or stopped at the fold limit on the way to flat, 2 bad input
    (InputError, turned into one line by the CLI's main)."""
    from .. import motion
    from ..motion import FoldStatus
    from ..motion_collisions import fold_with_collisions, write_fold_outputs

    from ..atomic import make_output_dir

    pattern, target, drawn = _load(args.input)
    make_output_dir(args.output)        # before the work; removed again if the run fails
    # drawn patterns miss rigid-foldability by rounding: stiff panels instead of held
    options = motion.FoldOptions(held="", stiff="J", max_steps=2000) if drawn else None
    if target is None:
        to = 0.0 if args.to is None else args.to
        report = fold_with_collisions(pattern, to=to, thickness=args.thickness,
                                      options=options)
        top = None
    else:
        to = 1.0 if args.to is None else args.to
        report = fold_with_collisions(pattern, to=to, target=target, start="flat",
                                      thickness=args.thickness, options=options)
        top = np.degrees(target)
    write_fold_outputs(report, args.output, top_fold_angles_deg=top,
                       frame_classes=("creasePattern",) if target is not None
                       else ("foldedForm",))
    path = report.path
    folding_up = bool(np.any(path.target[path.pattern.edges_faces[:, 1] >= 0]))
    if not getattr(args, "quiet", False):
        print(f"{report.status.value}: {report.message}; fold fraction "
              f"{float(path.fold_fraction[-1]):.4f} (asked {to:g}), largest fold angle "
              f"{np.degrees(path.max_fold_angle):.4g}°")
    # done: the target or the fraction asked for, a real local minimum of the distance
    # to a target that is no rigid state, or (folding up) as far as the fold limit
    # allows; a stall, a block, a collision or a fold limit on the way to flat is not
    done = report.first_collision is None and (
        report.status in (FoldStatus.REACHED, FoldStatus.CLOSEST)
        or (report.status is FoldStatus.FOLD_LIMIT and folding_up))
    return 0 if done else 3
