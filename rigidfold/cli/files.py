"""``rigidfold import`` and ``rigidfold export``: crease patterns and folded forms in and
out of FOLD (SVG in; DXF, PDF, SVG, OBJ, GLB, STL out)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..pattern import Pattern
from ._common import _print, check_outputs

FloatArray = NDArray[np.float64]


def cmd_import(args: Any) -> int:
    """``rigidfold import IN.svg -o OUT.fold``: an SVG crease pattern to a FOLD file.

    ``args`` (an ``argparse.Namespace``) must have:

    - ``svg`` (str): the input SVG;
    - ``output`` (str): the FOLD file to write (atomically);
    - ``unit_mm`` (float or None): millimetres per SVG user unit (default from the file);
    - ``snap`` (float or None): snapping distance relative to the drawing's diagonal
      (default: chosen by the file, see :class:`SvgTolerances`);
    - ``ignore_unknown`` (bool): skip strokes of unknown colour instead of failing;
    - ``regularize_tol`` (float, False or None): largest vertex move of the
      regularisation (:func:`rigidfold.regularize.regularize`), False for none, None
      for the default;
    - ``quiet`` (bool): print nothing on success.

    The drawing is regularised first (the same code ``fold``/``simulate`` of an SVG
    run, :func:`rigidfold.sheetinput.read_drawing`). Writes the crease pattern as the
    top-level frame with ``frame_classes:
    ["creasePattern"]``, 2D ``vertices_coords`` in mm and ``edges_foldAngle`` = the
    target angles from the SVG. Returns the exit code 0; raises
    :class:`~rigidfold.errors.InputError` for bad input (the CLI turns it into exit 2).
    Notes on what the import did (snapping, joins, merges, pieces outside the border) are
    in the FOLD file (``rigidfold:meta.svg.notes``) and, unless quiet, on stdout after
    the summary: they are part of the result, not errors.
    """
    from ..planargraph import SvgTolerances
    from ..sheetinput import read_drawing

    check_outputs(args, "output")
    tol = SvgTolerances() if getattr(args, "snap", None) is None else \
        SvgTolerances(snap_rel=float(args.snap))
    res, pattern, _, reg = read_drawing(
        args.svg, regularize_tol=getattr(args, "regularize_tol", None),
        unit_mm=getattr(args, "unit_mm", None),
        ignore_unknown=bool(getattr(args, "ignore_unknown", False)), tolerances=tol)
    from ..foldfile import write_fold

    write_fold(args.output, pattern, frame_classes=("creasePattern",),
               fold_angles_deg=res.fold_angles_deg)
    if not getattr(args, "quiet", False):
        c = pattern.counts()["edges_assignment"]
        print(f"{args.output}: {pattern.n_vertices} vertices, {pattern.n_edges} edges "
              f"({', '.join(f'{k} {v}' for k, v in sorted(c.items()))}), "
              f"{pattern.n_faces} triangles from {args.svg}")
        for w in res.warnings:
            print(f"  note: {w}")
        if reg is None:
            print("  not regularised (--regularize-tol off): the drawing as drawn")
        else:
            u = float(np.mean(res.mm_per_user_unit))
            print(f"  {reg.note()}; the largest move is {reg.max_move / u:.3g} in the "
                  "drawing's own units")
    return 0


def add_export_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments of ``rigidfold export`` (see :func:`cmd_export`)."""
    p.add_argument("fold", metavar="IN.fold", help="FOLD file (folded form and/or crease "
                   "pattern)")
    p.add_argument("--frame", default=None,
                   help="folded-form frame: an index or class name (default the top level)")
    p.add_argument("--dxf", metavar="CP.dxf", help="crease pattern as DXF (mm)")
    p.add_argument("--pdf", metavar="CP.pdf", help="crease pattern as a 1:1 PDF")
    p.add_argument("--svg", metavar="CP.svg", help="crease pattern as SVG (Origami "
                   "Simulator colours, mm)")
    p.add_argument("--obj", metavar="FOLDED.obj", help="folded form as OBJ")
    p.add_argument("--glb", metavar="FOLDED.glb", help="folded form as GLB (metres)")
    p.add_argument("--stl", metavar="FOLDED.stl", help="folded form as STL")
    p.add_argument("--page", default="sheet", choices=["sheet", "a4", "letter"],
                   help="PDF: one page of the sheet's size (default) or tiles on a4/letter")
    p.add_argument("--facets", action="store_true",
                   help="DXF/PDF: also draw J (facet) edges (DXF: layer FACET, off)")
    from ._common import add_scale_mm_argument

    add_scale_mm_argument(p, " (DXF, PDF, SVG)")
    p.add_argument("-q", "--quiet", action="store_true")


def _target_angles_deg(doc: Any, frame: Any, folded: Pattern,
                       cp: Pattern) -> FloatArray | None:
    """Fold angles (degrees, valley > 0) the crease pattern's edges have when folded.

    From the folded form's geometry when it is 3D; from the file's ``edges_foldAngle``
    when the chosen frame is itself flat (a crease pattern with target angles). Signs
    that contradict an M/V assignment by less than 1e-6° (rounding around a flat crease)
    are set to 0; None when the topologies differ or the file gives no angles.
    """
    from ..export import flat_noise_zeroed
    from ..foldfile import frame_fold_angles_deg

    if cp.n_edges != folded.n_edges or not np.array_equal(cp.edges_vertices,
                                                          folded.edges_vertices):
        return None
    if np.any(folded.vertices_coords[:, 2]):
        angles = np.degrees(folded.fold_angles)
    else:
        angles = frame_fold_angles_deg(doc.frame(frame), folded)
        if angles is None or np.isnan(angles).any():
            return None
    return flat_noise_zeroed(angles, cp.edges_assignment)


def cmd_export(args: argparse.Namespace) -> int:
    """``rigidfold export IN.fold --dxf --pdf --svg --obj --glb --stl``.

    The crease pattern is the file's ``creasePattern`` frame, else the folded frame if it
    is flat, else its development. Exit 0 done; 3 when the development made on the fly is
    not valid (files still written); 2 bad input (InputError, raised to the CLI).
    """
    from ..export import crease_pattern_of, export_mesh, write_dxf, write_pdf
    from ..foldfile import frame_to_pattern, read_fold

    outputs = [o for o in ("dxf", "pdf", "svg", "obj", "glb", "stl") if getattr(args, o)]
    if not outputs:
        raise InputError("nothing to export: give at least one of --dxf, --pdf, --svg, "
                         "--obj, --glb, --stl")
    check_outputs(args, *outputs)
    source = str(args.fold)
    doc = read_fold(args.fold)
    folded = frame_to_pattern(doc.frame(args.frame), source=doc.source)
    status = 0
    written = []
    try:
        if {"dxf", "pdf", "svg"} & set(outputs):
            cp, dev = crease_pattern_of(doc, folded, source)
            if dev is not None and not dev.success:
                status = 3
                _print(args, f"{source}: development {dev.status.value}: {dev.message}")
            if args.dxf:
                write_dxf(args.dxf, cp, scale_mm=args.scale_mm, facets=args.facets)
                written.append(args.dxf)
            if args.pdf:
                write_pdf(args.pdf, cp, scale_mm=args.scale_mm, page=args.page,
                          facets=args.facets, title=Path(source).stem)
                written.append(args.pdf)
            if args.svg:
                try:
                    from .. import svgwrite
                except ImportError:
                    raise InputError("--svg is not available in this version of rigidfold "
                                     "(rigidfold.svgwrite is missing)") from None
                svgwrite.write_svg(args.svg, cp, unit_scale=args.scale_mm,
                                   fold_angles_deg=_target_angles_deg(doc, args.frame,
                                                                      folded, cp),
                                   title=Path(source).stem)
                written.append(args.svg)
        for kind in ("obj", "glb", "stl"):
            target = getattr(args, kind)
            if target:
                export_mesh(folded, target, file_type=kind)
                written.append(target)
    except InputError as err:
        raise err.at(source) from None
    _print(args, f"{source}: wrote {', '.join(map(str, written))}")
    return status
