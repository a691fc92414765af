"""SVG crease patterns in Origami Simulator's convention: writing them (:func:`write_svg`).

The convention (colours, opacity, units, the y flip) is described in
:mod:`rigidfold.svgread`; a file written here reads back exactly there.
"""

from __future__ import annotations

import io
import math
import os
from typing import IO, Mapping

import numpy as np
from numpy.typing import ArrayLike

from .atomic import write_text
from .errors import InputError
from .export import MM_PER_UNIT
from .pattern import Pattern
from .svgread import SVG_COLOURS, _SVG_NS


__all__ = ["PATTERN_UNITS_MM", "write_svg"]

PathOrStream = str | os.PathLike | IO[str] | IO[bytes]

PATTERN_UNITS_MM: Mapping[str, float] = MM_PER_UNIT
"""Millimetres per unit of the length units a pattern's ``meta["unit"]`` may name
(:data:`rigidfold.export.MM_PER_UNIT`, under the name this module has exported)."""

# ============================================================================ writing
def write_svg(stream_or_path: PathOrStream, pattern: Pattern, *,
              fold_angles_deg: ArrayLike | None = None, unit_scale: float | None = None,
              margin_mm: float = 5.0, stroke_width_mm: float = 0.25,
              title: str | None = None) -> None:
    """Write a flat crease pattern as an Origami Simulator SVG, in mm.

    Parameters
    ----------
    stream_or_path
        A path (written atomically: a temporary file in the same directory, then
        ``os.replace``; on failure no file is left and an existing file is untouched) or
        a text or binary stream (nothing is written if the document cannot be built).
    pattern : Pattern
        A flat pattern (every ``z`` within ``1e-9`` of the drawing's size of 0); its
        x, y in ``meta["unit"]``.
    fold_angles_deg : (E,) float, optional
        The angle each edge has in the **folded** form (the target), degrees, valley >
        0, in ``[-180, 180]``; an M edge must not be positive nor a V edge negative.
        Written as ``data-foldAngle`` and, for M/V, as ``stroke-opacity = |angle| /
        180``. Default None: M/V at opacity 1 and no ``data-foldAngle``.
    unit_scale : float, optional
        Millimetres per pattern unit. Derived from ``meta["unit"]`` when that is a
        length (:data:`PATTERN_UNITS_MM`); required when it is ``"unit"`` (no physical
        meaning); if given for a length unit it must agree with it.
    margin_mm : float
        Blank margin around the pattern, mm (``>= 0``).
    stroke_width_mm : float
        Line width, mm (``> 0``); only for display, Origami Simulator ignores it.
    title : str, optional
        Written as ``<title>``.

    Raises
    ------
    InputError
        A pattern that is not flat (naming the vertex), a unit that is not a length
        without ``unit_scale``, fold angles of the wrong shape, not finite, beyond 180°
        or against an edge's assignment (naming the edge).

    Notes
    -----
    One ``<line>`` per edge (the two coincident edges of a cut are one line), in the
    order of ``pattern.edges_vertices``, with ``stroke`` (:data:`SVG_COLOURS`),
    ``data-assignment`` and, when given, ``data-foldAngle``. Coordinates are the pattern's
    in mm with y negated (SVG is y-down), written with ``repr``; ``width`` / ``height``
    are the ``viewBox`` size in mm, so one user unit is exactly 1 mm.

    Examples
    --------
    A 10 mm square folded 90° along a valley diagonal, written and read back:

    >>> p = Pattern.from_faces([[0, 0], [10, 0], [10, 10], [0, 10]], [[0, 1, 2], [0, 2, 3]],
    ...                        assignment={(0, 2): "V"})
    >>> angles = np.where(p.edges_assignment == "V", 90.0, 0.0)
    >>> buf = io.StringIO()
    >>> write_svg(buf, p, fold_angles_deg=angles)
    >>> 'stroke="#0000ff" stroke-opacity="0.5" data-assignment="V"' in buf.getvalue()
    True
    >>> from rigidfold.svgread import read_svg
    >>> r = read_svg(io.StringIO(buf.getvalue()))
    >>> r.pattern.counts()["edges_assignment"], float(r.fold_angles_deg.max())
    ({'B': 4, 'V': 1}, 90.0)
    """
    text = _svg_text(pattern, fold_angles_deg, unit_scale, margin_mm, stroke_width_mm, title)
    write_text(stream_or_path, text)


def _pattern_scale(pattern: Pattern, unit_scale: float | None) -> float:
    unit = str(pattern.meta.get("unit", "mm"))
    if unit_scale is not None:
        if isinstance(unit_scale, bool) or not isinstance(unit_scale, (int, float, np.floating)) \
                or not (math.isfinite(unit_scale) and unit_scale > 0):
            raise InputError(f"unit_scale must be a positive number of mm per unit, got "
                             f"{unit_scale!r}")
        unit_scale = float(unit_scale)
    if unit in PATTERN_UNITS_MM:
        factor = PATTERN_UNITS_MM[unit]
        if unit_scale is not None and not math.isclose(unit_scale, factor, rel_tol=1e-12):
            raise InputError(f"unit_scale {unit_scale!r} mm per unit contradicts the "
                             f"pattern's unit {unit!r} ({factor!r} mm per unit)")
        return factor
    if unit == "unit":
        if unit_scale is None:
            raise InputError("the pattern's unit is 'unit' (no physical meaning): give "
                             "unit_scale, the millimetres per unit, to write it in mm")
        return unit_scale
    raise InputError(f"the pattern's unit {unit!r} is not a length; expected one of "
                     f"{', '.join(PATTERN_UNITS_MM)} or 'unit' with unit_scale")


def _svg_text(pattern: Pattern, fold_angles_deg: ArrayLike | None, unit_scale: float | None,
              margin_mm: float, stroke_width_mm: float, title: str | None) -> str:
    if not isinstance(pattern, Pattern):
        raise InputError(f"write_svg needs a Pattern, got {type(pattern).__name__}")
    for name, v, low_ok in (("margin_mm", margin_mm, True),
                            ("stroke_width_mm", stroke_width_mm, False)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or \
                not math.isfinite(v) or v < 0 or (v == 0 and not low_ok):
            raise InputError(f"{name} must be a {'non-negative' if low_ok else 'positive'} "
                             f"number, got {v!r}")
    scale = _pattern_scale(pattern, unit_scale)
    X = np.asarray(pattern.vertices_coords, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"vertices_coords[{bad[0]}] is not finite: {X[bad[0]].tolist()}")
    if X.shape[0] == 0 or pattern.n_edges == 0:
        raise InputError("the pattern has no edges to draw")
    size = float(np.linalg.norm(X.max(axis=0) - X.min(axis=0)))
    z = np.abs(X[:, 2])
    if z.max() > 1e-9 * max(size, np.finfo(float).tiny):
        v = int(np.argmax(z))
        raise InputError(f"the pattern is not flat: vertex {v} has z = {X[v, 2]!r} "
                         f"{pattern.meta.get('unit', 'mm')}; an SVG crease pattern needs the "
                         "flat (developed) state, z = 0")
    E = pattern.n_edges
    letters = pattern.edges_assignment
    angles = None
    if fold_angles_deg is not None:
        angles = np.asarray(fold_angles_deg, dtype=np.float64)
        if angles.shape != (E,):
            raise InputError(f"fold_angles_deg has shape {angles.shape}, expected ({E},) "
                             "(one angle per edge of the pattern)")
        bad = np.flatnonzero(~np.isfinite(angles) | (np.abs(angles) > 180.0))
        if bad.size:
            e = int(bad[0])
            raise InputError(f"fold_angles_deg[{e}] is {angles[e]!r}, expected degrees in "
                             "[-180, 180]")
        wrong = np.flatnonzero(((letters == "M") & (angles > 0))
                               | ((letters == "V") & (angles < 0)))
        if wrong.size:
            e = int(wrong[0])
            raise InputError(f"edge {e} {pattern.edges_vertices[e].tolist()} is assigned "
                             f"{letters[e]} but fold_angles_deg[{e}] = {angles[e]!r} has the "
                             "opposite sign (valley > 0): an SVG cannot draw a crease folded "
                             "against its assignment")
    XY = X[:, :2] * scale
    # one line per crease: the two boundary copies of a cut edge coincide
    P = XY[pattern.edges_vertices[:, 0]]
    Q = XY[pattern.edges_vertices[:, 1]]
    keep = np.ones(E, dtype=bool)
    cut = np.flatnonzero(letters == "C")
    if cut.size:
        a, b = P[cut], Q[cut]
        swap = (a[:, 0] > b[:, 0]) | ((a[:, 0] == b[:, 0]) & (a[:, 1] > b[:, 1]))
        lo = np.where(swap[:, None], b, a)
        hi = np.where(swap[:, None], a, b)
        _, first = np.unique(np.hstack([lo, hi]), axis=0, return_index=True)
        keep[cut] = False
        keep[cut[first]] = True
    lo, hi = XY.min(axis=0), XY.max(axis=0)
    m = float(margin_mm)
    vb_x, vb_y = lo[0] - m, -hi[1] - m
    vb_w, vb_h = (hi[0] - lo[0]) + 2 * m, (hi[1] - lo[1]) + 2 * m
    if vb_w <= 0 or vb_h <= 0:
        raise InputError("the pattern has no extent in x or y (and margin_mm is 0)")
    out = io.StringIO()
    w = out.write
    w('<?xml version="1.0" encoding="UTF-8"?>\n')
    w(f'<svg xmlns="{_SVG_NS}" version="1.1" width="{_num(vb_w)}mm" height="{_num(vb_h)}mm" '
      f'viewBox="{_num(vb_x)} {_num(vb_y)} {_num(vb_w)} {_num(vb_h)}">\n')
    if title is not None:
        w(f"<title>{_xml_escape(str(title))}</title>\n")
    w("<desc>Crease pattern written by rigidfold. Origami Simulator convention: mountain "
      "#ff0000, valley #0000ff, border #000000, cut #00ff00, facet #ffff00, undriven "
      "#ff00ff; |fold angle| = stroke-opacity x 180 deg for M/V. Units: mm, y up = "
      "-y of the drawing.</desc>\n")
    w(f'<g fill="none" stroke-width="{_num(float(stroke_width_mm))}" '
      'stroke-linecap="round">\n')
    for e in np.flatnonzero(keep):
        L = str(letters[e])
        if L in "MV":
            op = 1.0 if angles is None else abs(float(angles[e])) / 180.0
        else:
            op = 1.0
        attrs = (f'x1="{_num(P[e, 0])}" y1="{_num(-P[e, 1])}" '
                 f'x2="{_num(Q[e, 0])}" y2="{_num(-Q[e, 1])}" stroke="{SVG_COLOURS[L]}" '
                 f'stroke-opacity="{_num(op)}" data-assignment="{L}"')
        if angles is not None:
            attrs += f' data-foldAngle="{_num(float(angles[e]))}"'
        w(f"<line {attrs}/>\n")
    w("</g>\n</svg>\n")
    return out.getvalue()


def _num(v: float) -> str:
    """Shortest round-trip text of a float (``repr``), ``0`` for negative zero."""
    v = float(v)
    return "0.0" if v == 0 else repr(v)


def _xml_escape(s: str) -> str:
    return s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
