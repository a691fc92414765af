"""SVG crease patterns in Origami Simulator's convention: :func:`write_svg`, :func:`read_svg`.

The convention (DESIGN.md "Files")
----------------------------------
One stroked straight line per crease, its kind told by the stroke colour and its target
fold angle by the opacity:

==========  ===========  ==============================================================
letter      colour       meaning
==========  ===========  ==============================================================
``M``       ``#ff0000``  mountain; fold angle ``-180° × opacity``
``V``       ``#0000ff``  valley; fold angle ``+180° × opacity``
``B``       ``#000000``  border (outline of the sheet)
``C``       ``#00ff00``  cut (a slit: the sheet is opened along it)
``J``       ``#ffff00``  facet / triangulation edge inside a rigid panel (held at 0)
``U``       ``#ff00ff``  undriven crease (folds freely; no target angle)
==========  ===========  ==============================================================

Colours are matched exactly (after parsing ``#rgb``, ``#rrggbb``, ``rgb(r, g, b)`` with
numbers or percentages, or the CSS names ``red``, ``blue``, ``black``, ``lime``,
``yellow``, ``magenta`` / ``fuchsia``); any other colour — CSS ``green`` is ``#008000``,
not the cut colour — is *unknown* and never guessed (see :func:`read_svg`). Two
attributes of our own make a file lossless: ``data-assignment`` (the FOLD letter; it must
agree with the colour, and tells ``F`` from ``J`` on yellow lines) and ``data-foldAngle``
(degrees, valley > 0, written with ``repr`` so it reads back bit-identical).

Geometry
--------
SVG is y-down, the pattern y-up: a point ``(x, y)`` of the root user space is
``(s_x x, -s_y y)`` mm in the pattern, where ``s`` is the millimetres per user unit (from
``width`` / ``height`` and ``viewBox``). No translation is applied, so the writer (which
writes ``(x, -y)`` with a ``viewBox`` in mm) and the reader are exact inverses. The flip
keeps what a viewer sees: the drawing is the sheet seen from the **front**, so faces that
are counter-clockwise in the picture are counter-clockwise from the front, and a red
line is a mountain as seen from the front.

Decisions
---------
- **F and U.** ``F`` (a crease that is flat in this state) is drawn yellow like ``J``
  with ``data-assignment="F"``: to Origami Simulator it is a facet line, and our reader
  restores the ``F``. ``U`` is drawn magenta (Origami Simulator's undriven crease).
- **Opacity** carries the fold angle of ``M`` and ``V`` only: ``stroke-opacity`` is
  ``|rho| / 180°`` of the angle the crease has in the *folded* form (the target). ``B``,
  ``C``, ``J``, ``F`` and ``U`` are written with opacity 1 so they stay visible; their
  angle (if any) is in ``data-foldAngle``. Without target angles
  (``fold_angles_deg=None``) M/V are written at opacity 1 (Origami Simulator: fold
  completely) and no ``data-foldAngle`` is written. On reading, the opacity of an
  element is ``opacity`` (of it and of every enclosing group, multiplied) times
  ``stroke-opacity`` times the stroke colour's alpha.
- **Units.** The reader converts with CSS absolute units (``1px = 1/96 in``, also for
  user units when ``width`` / ``height`` give none): an Illustrator "px" file therefore
  comes in at 0.2646 mm per px. ``unit_mm`` overrides the scale.
- **Snapping.** Points (endpoints, crossings, an endpoint near another segment) closer
  than ``snap_rel`` times the diagonal of the drawing's bounding box are one vertex
  (:class:`SvgTolerances`). By default ``snap_rel`` depends on the file: ``1e-4`` for a
  drawn file (0.1 mm on a 1 m sheet; 5× the largest drawing gap in the Origami
  Simulator corpus, a crease that stops 0.029 px short of the border in
  ``huffmanWaterbomb.svg``, 1.9e-5 of its diagonal), but ``1e-9`` (rounding only) for a
  *lossless* file, one whose every line carries ``data-assignment`` as this module
  writes it: its coordinates are exact, and a drawing-sized tolerance could merge the
  fine features of a large design (a 1e-4 snap is 0.2 mm on a 1.5 m sheet). A vertex
  takes the exact coordinates of one point of its cluster: a point on the border first
  (a border end, a crossing with or T-junction on a border line), then a point on a line
  (a crossing, or where a crease end that stops short of a line, or overshoots it, is
  projected onto it), then a free crease end, in file order. So exact input stays exact
  and straight lines, the border above all, stay straight. Any fixed tolerance
  misbehaves on features of about its own size (three nearly concurrent lines whose
  crossings chain into two clusters): two lines may then share a piece (merged, or an
  error naming both if they differ), never a silent change of assignment.
- **Overlaps and conflicts.** Collinear overlapping strokes are split and merged; two
  strokes that draw the same piece of line with a different assignment or fold angle are
  an error naming both elements (no later-wins rule).
- **Outside the border.** The sheet is the region enclosed by the border (a point is on
  the sheet if it is inside an odd number of border loops). Crease pieces outside it are
  dropped and reported in :attr:`SvgImport.warnings`; a crease that ends inside the sheet
  without meeting another line, a network of creases not connected to the rest, and a
  border loop that is not closed are errors.
- **Faces.** Rebuilt from the planar graph (half-edges sorted by angle around each
  vertex; each face's next half-edge is the twin's clockwise neighbour), the unbounded
  faces dropped, and every face that is not a triangle triangulated without new
  vertices by ear clipping (convex faces vectorised); the new diagonals are ``J`` with
  fold angle 0. Cut edges get faces on both sides first; then the vertices along them
  are split so that they become boundary edges on both sides (``C``), as FOLD wants.
"""

from __future__ import annotations

import dataclasses
import functools
import io
import logging
import math
import os
import re
import xml.parsers.expat
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import IO, Any, Mapping, NamedTuple, Sequence

import numpy as np
import scipy.sparse as sp
from numpy.typing import ArrayLike, NDArray
from scipy.sparse.csgraph import connected_components, shortest_path
from scipy.spatial import cKDTree

from . import topology
from .atomic import write_text
from .errors import InputError
from .pattern import Pattern, edge_index

__all__ = [
    "SVG_COLOURS",
    "PATTERN_UNITS_MM",
    "SvgTolerances",
    "DRAWN_SNAP_REL",
    "EXACT_SNAP_REL",
    "SvgImport",
    "write_svg",
    "read_svg",
    "cmd_import",
]

logger = logging.getLogger(__name__)

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
PathOrStream = str | os.PathLike | IO[str] | IO[bytes]

SVG_COLOURS: Mapping[str, str] = MappingProxyType({
    "M": "#ff0000", "V": "#0000ff", "B": "#000000", "C": "#00ff00",
    "J": "#ffff00", "F": "#ffff00", "U": "#ff00ff",
})
"""Stroke colour of each FOLD assignment letter (Origami Simulator's convention)."""

PATTERN_UNITS_MM: Mapping[str, float] = MappingProxyType({
    "mm": 1.0, "cm": 10.0, "m": 1000.0, "in": 25.4, "pt": 25.4 / 72.0, "um": 1e-3,
    "nm": 1e-6,
})
"""Millimetres per unit of the length units a pattern's ``meta["unit"]`` may name."""

_SVG_NS = "http://www.w3.org/2000/svg"
_RGB_LETTER = {(255, 0, 0): "M", (0, 0, 255): "V", (0, 0, 0): "B", (0, 255, 0): "C",
               (255, 255, 0): "J", (255, 0, 255): "U"}
_DATA_LETTERS = {"M": "M", "V": "V", "B": "B", "C": "C", "J": "JF", "U": "U"}
_LETTER_NAMES = {"M": "mountain", "V": "valley", "B": "border", "C": "cut", "J": "facet",
                 "F": "flat", "U": "undriven"}
_NAMED = {  # CSS basic colours (the convention's six and the other basic ones, to report)
    "black": (0, 0, 0), "silver": (192, 192, 192), "gray": (128, 128, 128),
    "grey": (128, 128, 128), "white": (255, 255, 255), "maroon": (128, 0, 0),
    "red": (255, 0, 0), "purple": (128, 0, 128), "fuchsia": (255, 0, 255),
    "magenta": (255, 0, 255), "green": (0, 128, 0), "lime": (0, 255, 0),
    "olive": (128, 128, 0), "yellow": (255, 255, 0), "navy": (0, 0, 128),
    "blue": (0, 0, 255), "teal": (0, 128, 128), "aqua": (0, 255, 255),
    "cyan": (0, 255, 255), "orange": (255, 165, 0),
}
# CSS absolute lengths in mm ("" = px = user unit)
_CSS_MM = {"": 25.4 / 96.0, "px": 25.4 / 96.0, "mm": 1.0, "cm": 10.0, "q": 0.25,
           "in": 25.4, "pt": 25.4 / 72.0, "pc": 25.4 / 6.0}
_NUMBER = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"
_NUMBER_RE = re.compile(_NUMBER)
_LENGTH_RE = re.compile(rf"\s*({_NUMBER})\s*([a-zA-Z%]*)\s*$")
_PATH_TOKEN_RE = re.compile(rf"([MmLlHhVvZzCcSsQqTtAa])|({_NUMBER})|([\s,]+)|(.)", re.S)
_TRANSFORM_RE = re.compile(r"\s*,?\s*([a-zA-Z]+)\s*\(([^)]*)\)\s*")
_SKIP_SUBTREE = {"defs", "symbol", "clipPath", "mask", "pattern", "marker", "metadata",
                 "linearGradient", "radialGradient", "filter", "title", "desc", "script",
                 "foreignObject", "style", "font", "font-face", "cursor", "view"}
_CONTAINERS = {"svg", "g", "a", "switch"}
_SHAPES = {"line", "polyline", "polygon", "rect", "path"}
_CURVED = {"circle", "ellipse"}
_STYLE_PROPS = ("stroke", "stroke-opacity", "opacity", "display", "visibility", "color")
_INHERITED = ("stroke", "stroke-opacity", "visibility", "color")
_PAIR_CHUNK = 1 << 22     # candidate pairs generated per numpy step (memory bound)
_CELL_PER_MEAN_LENGTH = 0.35  # broad-phase grid cell size / mean segment length


# ============================================================================ tolerances
DRAWN_SNAP_REL = 1e-4
"""Default snapping distance of a drawn SVG, relative to the drawing's diagonal."""

EXACT_SNAP_REL = 1e-9
"""Default snapping distance of a lossless SVG (every line has ``data-assignment``)."""


@dataclass(frozen=True)
class SvgTolerances:
    """Tolerances of the SVG reader (dimensionless, relative to the drawing's size).

    Attributes
    ----------
    snap_rel : float or None
        Points closer than ``snap_rel * diagonal`` (the diagonal of the bounding box of
        every stroke, in mm) are one vertex; an endpoint that close to another segment
        splits it there (a T-junction); two strokes closer than that along their length
        overlap. None (default): :data:`DRAWN_SNAP_REL` for a drawn file,
        :data:`EXACT_SNAP_REL` for a lossless one (see the module notes).
    convex_sin : float
        A polygon corner whose turn has ``|sin| <= convex_sin`` counts as straight when
        triangulating (no ear is cut at a straight corner).
    """

    snap_rel: float | None = None
    convex_sin: float = 1e-10

    def __post_init__(self) -> None:
        for name in ("snap_rel", "convex_sin"):
            v = getattr(self, name)
            if v is None and name == "snap_rel":
                continue
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0.0 < v < 0.1):
                raise InputError(f"SvgTolerances.{name} must be a number in (0, 0.1), "
                                 f"got {v!r}")


# ============================================================================ result
@dataclass(frozen=True, eq=False)
class SvgImport:
    """What :func:`read_svg` found in an SVG crease pattern.

    Attributes
    ----------
    pattern : Pattern
        The flat crease pattern (z = 0), in mm, faces CCW seen from the front,
        ``meta = {"unit": "mm", "source": file, "svg": {...}}``.
    fold_angles_deg : (E,) float64, read-only
        Target fold angle of every edge of ``pattern`` in degrees, valley > 0: exact
        from ``data-foldAngle`` where given, else ``∓180° × opacity`` for M/V, 0 for the
        rest (and for the ``J`` diagonals added by the triangulation).
    warnings : tuple of str
        What was skipped: strokes of unknown colour (only with ``ignore_unknown``),
        crease pieces outside the border, degenerate (zero-length) strokes.
    source : str or None
        The file name, if known.
    mm_per_user_unit : (float, float)
        Scale of the root user space in x and y.
    snap_mm : float
        The snapping distance used (``snap_rel`` times the drawing's diagonal).
    counts : Mapping[str, int]
        ``elements`` (stroked elements read), ``segments`` (straight pieces in the
        file), ``crossings`` (proper crossings split), ``t_junctions`` (segments split
        at another's endpoint), ``merged`` (duplicate pieces merged),
        ``outside`` (pieces dropped outside the border), ``diagonals`` (J edges added).
    """

    pattern: Pattern
    fold_angles_deg: FloatArray
    warnings: tuple[str, ...]
    source: str | None
    mm_per_user_unit: tuple[float, float]
    snap_mm: float
    counts: Mapping[str, int] = field(default_factory=dict)

    def __post_init__(self) -> None:
        a = np.array(self.fold_angles_deg, dtype=np.float64, copy=True)
        a.setflags(write=False)
        object.__setattr__(self, "fold_angles_deg", a)
        object.__setattr__(self, "warnings", tuple(self.warnings))
        object.__setattr__(self, "counts", MappingProxyType(dict(self.counts)))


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


# ============================================================================ XML
class _Node:
    """One SVG element: local tag name, attributes (local names), children, line."""

    __slots__ = ("tag", "attrib", "children", "line", "text")

    def __init__(self, tag: str, attrib: dict[str, str], line: int) -> None:
        self.tag = tag
        self.attrib = attrib
        self.children: list[_Node] = []
        self.line = line
        self.text: list[str] = []

    def describe(self) -> str:
        ident = self.attrib.get("id")
        name = f'<{self.tag} id="{ident}">' if ident else f"<{self.tag}>"
        return f"{name} at line {self.line}"


def _parse_xml(data: bytes | str) -> _Node:
    """Parse SVG text into a tree of SVG-namespace (or un-namespaced) elements.

    Elements of other namespaces (Inkscape's ``sodipodi:namedview``, RDF metadata) are
    skipped with their content. Entity declarations are refused (no entity expansion).
    """
    if isinstance(data, str):
        data = data.encode("utf-8")
    if not data.strip():
        raise InputError("empty file (expected an SVG document)")
    parser = xml.parsers.expat.ParserCreate(namespace_separator=" ")
    root: list[_Node] = []
    stack: list[_Node | None] = []

    def start(name: str, attrs: dict[str, str]) -> None:
        ns, _, local = name.rpartition(" ")
        parent = stack[-1] if stack else None
        if (ns not in ("", _SVG_NS)) or (stack and parent is None):
            stack.append(None)
            return
        # attributes without a namespace (namespaced ones are "uri local")
        attrib = {k: v for k, v in attrs.items() if " " not in k}
        node = _Node(local, attrib, parser.CurrentLineNumber)
        if parent is not None:
            parent.children.append(node)
        elif not stack:
            root.append(node)
        stack.append(node)

    def end(name: str) -> None:
        stack.pop()

    def chars(text: str) -> None:
        if stack and stack[-1] is not None and stack[-1].tag == "style":
            stack[-1].text.append(text)

    def entity_decl(name, *args) -> None:
        raise InputError(f"the document declares the entity {name!r}; entity declarations "
                         "are not accepted in an SVG crease pattern")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = chars
    parser.EntityDeclHandler = entity_decl
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        raise InputError(f"malformed XML at line {exc.lineno}, column {exc.offset + 1}: "
                         f"{xml.parsers.expat.ErrorString(exc.code)}") from None
    if not root:
        raise InputError("no SVG element: the root element is not in the SVG namespace")
    if root[0].tag != "svg":
        raise InputError(f"the root element is <{root[0].tag}>, expected <svg>")
    return root[0]


# ============================================================================ CSS
def _declarations(text: str, where: str) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in text.split(";"):
        if not item.strip():
            continue
        if ":" not in item:
            raise InputError(f"{where}: malformed style declaration {item.strip()!r}")
        k, v = item.split(":", 1)
        v = re.sub(r"\s*!important\s*$", "", v.strip())
        out[k.strip().lower()] = v
    return out


_SIMPLE_SELECTOR = re.compile(r"^(\*|[A-Za-z][\w-]*)?((?:[.#][\w-]+)*)$")


def _stylesheet(root: _Node) -> list[tuple[tuple[int, int, int], int, str | None,
                                          tuple[str, ...], str | None, dict[str, str]]]:
    """Rules of every ``<style>`` element: (specificity, order, tag, classes, id, decls)."""
    rules = []
    order = 0

    def walk(n: _Node) -> None:
        nonlocal order
        for c in n.children:
            if c.tag == "style":
                css = re.sub(r"/\*.*?\*/", "", "".join(c.text), flags=re.S)
                css = css.replace("<![CDATA[", "").replace("]]>", "")
                for block in css.split("}"):
                    if not block.strip():
                        continue
                    if "{" not in block:
                        raise InputError(f"{c.describe()}: malformed CSS near "
                                         f"{block.strip()[:40]!r}")
                    sel, body = block.split("{", 1)
                    if sel.strip().startswith("@"):
                        raise InputError(f"{c.describe()}: the CSS at-rule "
                                         f"{sel.strip()[:40]!r} is not supported")
                    decls = _declarations(body, c.describe())
                    for s in sel.split(","):
                        s = s.strip()
                        m = _SIMPLE_SELECTOR.match(s)
                        if not s or not m:
                            raise InputError(f"{c.describe()}: the CSS selector {s!r} is not "
                                             "supported (only tag, .class, #id and "
                                             "tag.class)")
                        tag = m.group(1) if m.group(1) not in (None, "*") else None
                        parts = re.findall(r"([.#])([\w-]+)", m.group(2))
                        classes = tuple(p for k, p in parts if k == ".")
                        ids = [p for k, p in parts if k == "#"]
                        spec = (len(ids), len(classes), 1 if tag else 0)
                        rules.append((spec, order, tag, classes, ids[0] if ids else None,
                                      decls))
                        order += 1
            else:
                walk(c)

    walk(root)
    rules.sort(key=lambda r: (r[0], r[1]))
    return rules


# ============================================================================ values
def _where(where: "str | _Node") -> str:
    return where if isinstance(where, str) else where.describe()


def _float(text: str, what: str, where: "str | _Node") -> float:
    """A finite number (``where``, an element or a description, is for the message)."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{_where(where)}: {what} is {text!r}, expected a number") from None
    if not math.isfinite(v) or "_" in text:
        raise InputError(f"{_where(where)}: {what} is {text!r}, expected a finite number")
    return v


def _user_length(node: _Node, name: str, default: float | None = 0.0) -> float:
    """A coordinate attribute in user units (a number, optionally ``px``)."""
    text = node.attrib.get(name)
    if text is None:
        if default is None:
            raise InputError(f"{node.describe()}: the attribute {name} is missing")
        return default
    try:
        v = float(text)
    except ValueError:
        m = _LENGTH_RE.match(text)
        if not m:
            return _float(text, name, node)  # raises, naming the bad text
        v = _float(m.group(1), name, node)
        if m.group(2).lower() not in ("", "px"):
            raise InputError(f"{node.describe()}: {name}={text!r}: units other than px "
                             "inside the drawing are not supported")
        return v
    if not math.isfinite(v) or "_" in text:
        raise InputError(f"{node.describe()}: {name} is {text!r}, expected a finite number")
    return v


@functools.lru_cache(maxsize=1024)
def _opacity_value(text: str) -> float | None:
    t = text.strip()
    pct = t.endswith("%")
    try:
        v = float(t[:-1] if pct else t)
    except ValueError:
        return None
    if not math.isfinite(v) or "_" in t:
        return None
    v = v / 100.0 if pct else v
    return min(max(v, 0.0), 1.0)


def _opacity(text: str, where: "str | _Node", what: str) -> float:
    """An opacity (number or percentage), clamped to [0, 1] as CSS does."""
    v = _opacity_value(text)
    if v is None:
        raise InputError(f"{_where(where)}: {what} is {text!r}, expected a number in [0, 1] "
                         "or a percentage")
    return v


@functools.lru_cache(maxsize=1024)
def _colour(text: str) -> tuple[tuple[int, int, int] | None, float]:
    """Parse a colour: ``(rgb or None if not a colour we can read, alpha)``."""
    t = text.strip().lower()
    if t.startswith("#"):
        h = t[1:]
        if re.fullmatch(r"[0-9a-f]{3,4}", h):
            rgb = tuple(int(c * 2, 16) for c in h[:3])
            alpha = int(h[3] * 2, 16) / 255.0 if len(h) == 4 else 1.0
            return rgb, alpha  # type: ignore[return-value]
        if re.fullmatch(r"[0-9a-f]{6}([0-9a-f]{2})?", h):
            rgb = tuple(int(h[i:i + 2], 16) for i in (0, 2, 4))
            alpha = int(h[6:8], 16) / 255.0 if len(h) == 8 else 1.0
            return rgb, alpha  # type: ignore[return-value]
        return None, 1.0
    m = re.fullmatch(r"rgba?\(\s*([^)]*)\)", t)
    if m:
        parts = [p for p in re.split(r"[\s,/]+", m.group(1).strip()) if p]
        if len(parts) not in (3, 4):
            return None, 1.0
        rgb = []
        for p in parts[:3]:
            try:
                v = float(p[:-1]) * 2.55 if p.endswith("%") else float(p)
            except ValueError:
                return None, 1.0
            if not (math.isfinite(v) and abs(v - round(v)) < 1e-9 and 0 <= v <= 255):
                return None, 1.0
            rgb.append(int(round(v)))
        alpha = 1.0
        if len(parts) == 4:
            alpha = _opacity_value(parts[3])
            if alpha is None:
                return None, 1.0
        return tuple(rgb), alpha  # type: ignore[return-value]
    if t in _NAMED:
        return _NAMED[t], 1.0
    return None, 1.0


# ============================================================================ transforms
def _affine_mul(A: tuple, B: tuple) -> tuple:
    """``A ∘ B`` for affine maps ``(a, b, c, d, e, f)``:
    ``x' = a x + c y + e``, ``y' = b x + d y + f`` (SVG's ``matrix`` order)."""
    a1, b1, c1, d1, e1, f1 = A
    a2, b2, c2, d2, e2, f2 = B
    return (a1 * a2 + c1 * b2, b1 * a2 + d1 * b2, a1 * c2 + c1 * d2, b1 * c2 + d1 * d2,
            a1 * e2 + c1 * f2 + e1, b1 * e2 + d1 * f2 + f1)


_IDENTITY = (1.0, 0.0, 0.0, 1.0, 0.0, 0.0)


def _transform(text: str, where: str) -> tuple:
    """Parse an SVG ``transform`` list into one affine map (applied right to left)."""
    M = _IDENTITY
    pos = 0
    text = text.strip()
    while pos < len(text):
        m = _TRANSFORM_RE.match(text, pos)
        if not m:
            raise InputError(f"{where}: cannot parse transform {text!r} near "
                             f"{text[pos:pos + 20]!r}")
        name, args = m.group(1), m.group(2)
        rest = _NUMBER_RE.sub(" ", args)
        if rest.replace(",", " ").strip():
            raise InputError(f"{where}: bad arguments in transform {name}({args})")
        v = [_float(x, f"transform {name}", where) for x in _NUMBER_RE.findall(args)]
        n = len(v)
        if name == "matrix" and n == 6:
            T = tuple(v)
        elif name == "translate" and n in (1, 2):
            T = (1.0, 0.0, 0.0, 1.0, v[0], v[1] if n == 2 else 0.0)
        elif name == "scale" and n in (1, 2):
            T = (v[0], 0.0, 0.0, v[1] if n == 2 else v[0], 0.0, 0.0)
        elif name == "rotate" and n in (1, 3):
            r = math.radians(v[0])
            co, si = math.cos(r), math.sin(r)
            T = (co, si, -si, co, 0.0, 0.0)
            if n == 3:
                cx, cy = v[1], v[2]
                T = _affine_mul(_affine_mul((1.0, 0.0, 0.0, 1.0, cx, cy), T),
                                (1.0, 0.0, 0.0, 1.0, -cx, -cy))
        elif name == "skewX" and n == 1:
            T = (1.0, 0.0, math.tan(math.radians(v[0])), 1.0, 0.0, 0.0)
        elif name == "skewY" and n == 1:
            T = (1.0, math.tan(math.radians(v[0])), 0.0, 1.0, 0.0, 0.0)
        else:
            raise InputError(f"{where}: transform {name}({args}) is not a valid SVG "
                             "transform (matrix/6, translate/1-2, scale/1-2, rotate/1 or 3, "
                             "skewX/1, skewY/1)")
        M = _affine_mul(M, T)
        pos = m.end()
    return M


# ============================================================================ shapes
def _points_list(node: _Node) -> FloatArray:
    text = node.attrib.get("points", "")
    nums = _NUMBER_RE.findall(text)
    rest = _NUMBER_RE.sub(" ", text).replace(",", " ")
    if rest.strip():
        raise InputError(f"{node.describe()}: cannot parse points {text[:40]!r}")
    if len(nums) % 2:
        raise InputError(f"{node.describe()}: points has an odd number of coordinates")
    v = np.array([_float(x, "points", node.describe()) for x in nums], dtype=np.float64)
    return v.reshape(-1, 2)


def _path_segments(node: _Node) -> tuple[list[tuple[float, float, float, float]], bool]:
    """Straight segments of a path's ``d``: (x0, y0, x1, y1) in user units."""
    d = node.attrib.get("d", "")
    where = node.describe()
    tokens: list[Any] = []
    for m in _PATH_TOKEN_RE.finditer(d):
        cmd, num, _, other = m.groups()
        if cmd:
            tokens.append(cmd)
        elif num is not None:
            tokens.append(float(num))
        elif other is not None:
            raise InputError(f"{where}: cannot parse the path data near "
                             f"{d[m.start():m.start() + 20]!r}")
    segs: list[tuple[float, float, float, float]] = []
    x = y = sx = sy = 0.0
    i, n = 0, len(tokens)
    cmd = None
    started = False
    while i < n:
        t = tokens[i]
        if isinstance(t, str):
            cmd = t
            i += 1
            if cmd in "Zz":
                if not started:
                    raise InputError(f"{where}: path data closes before it starts")
                if (x, y) != (sx, sy):
                    segs.append((x, y, sx, sy))
                x, y = sx, sy
                continue
            if cmd not in "MmLlHhVv":
                raise InputError(f"{where}: path command {cmd!r} draws a curve; crease lines "
                                 "must be straight (use M, L, H, V, Z)")
        elif cmd is None:
            raise InputError(f"{where}: path data must start with a moveto (M or m)")
        elif cmd in "Zz":
            raise InputError(f"{where}: a number follows the closepath {cmd!r}")
        need = 1 if cmd in "HhVv" else 2
        if i + need > n or any(isinstance(tk, str) for tk in tokens[i:i + need]):
            raise InputError(f"{where}: path command {cmd!r} is missing coordinates")
        args = tokens[i:i + need]
        i += need
        if not all(math.isfinite(a) for a in args):
            raise InputError(f"{where}: path data holds a number that is not finite")
        if cmd in "Mm":
            if cmd == "m" and started:
                x, y = x + args[0], y + args[1]
            else:
                x, y = (args[0], args[1]) if cmd == "M" else (x + args[0], y + args[1])
            sx, sy = x, y
            started = True
            cmd = "L" if cmd == "M" else "l"  # further pairs are linetos
            continue
        if not started:
            raise InputError(f"{where}: path data must start with a moveto (M or m)")
        if cmd == "L":
            nx, ny = args
        elif cmd == "l":
            nx, ny = x + args[0], y + args[1]
        elif cmd == "H":
            nx, ny = args[0], y
        elif cmd == "h":
            nx, ny = x + args[0], y
        elif cmd == "V":
            nx, ny = x, args[0]
        else:  # v
            nx, ny = x, y + args[0]
        segs.append((x, y, nx, ny))
        x, y = nx, ny
    return segs, started


def _shape_segments(node: _Node) -> list[tuple[float, float, float, float]]:
    """Segments ``(x0, y0, x1, y1)`` of a shape element in its user space."""
    tag = node.tag
    if tag == "line":
        return [(_user_length(node, "x1"), _user_length(node, "y1"),
                 _user_length(node, "x2"), _user_length(node, "y2"))]
    if tag in ("polyline", "polygon"):
        pts = _points_list(node).tolist()
        if tag == "polygon" and len(pts) >= 2:
            pts.append(pts[0])
        return [(p[0], p[1], q[0], q[1]) for p, q in zip(pts[:-1], pts[1:])]
    if tag == "rect":
        x, y = _user_length(node, "x"), _user_length(node, "y")
        w, h = _user_length(node, "width"), _user_length(node, "height")
        for r in ("rx", "ry"):
            if r in node.attrib and _user_length(node, r) > 0:
                raise InputError(f"{node.describe()}: a rect with rounded corners ({r}) is "
                                 "curved; crease lines must be straight")
        if w < 0 or h < 0:
            raise InputError(f"{node.describe()}: the rect has a negative width or height")
        c = [(x, y), (x + w, y), (x + w, y + h), (x, y + h), (x, y)]
        return [(p[0], p[1], q[0], q[1]) for p, q in zip(c[:-1], c[1:])]
    segs, _ = _path_segments(node)
    return segs


# ============================================================================ document
@dataclass
class _Strokes:
    """Straight pieces of the drawing and the records of the elements drawing them."""

    segments: FloatArray                                   # (S, 4) mm, y up
    record: IntArray                                       # (S,) element record
    elements: list[_Node] = field(default_factory=list)    # per record
    letters: list[str] = field(default_factory=list)
    angles: list[float] = field(default_factory=list)
    unknown: list[str] = field(default_factory=list)


def _root_scale(root: _Node, unit_mm: float | None) -> tuple[float, float]:
    """Millimetres per root user unit in x and y."""
    where = root.describe()
    if unit_mm is not None:
        if isinstance(unit_mm, bool) or not isinstance(unit_mm, (int, float)) or \
                not (math.isfinite(unit_mm) and unit_mm > 0):
            raise InputError(f"unit_mm must be a positive number of mm per user unit, got "
                             f"{unit_mm!r}")
        return float(unit_mm), float(unit_mm)
    vb = root.attrib.get("viewBox")
    box = None
    if vb is not None:
        nums = _NUMBER_RE.findall(vb)
        if len(nums) != 4 or _NUMBER_RE.sub(" ", vb).replace(",", " ").strip():
            raise InputError(f"{where}: viewBox={vb!r}, expected four numbers")
        box = [_float(x, "viewBox", where) for x in nums]
        if box[2] <= 0 or box[3] <= 0:
            raise InputError(f"{where}: viewBox={vb!r} has no positive width and height")

    def length_mm(name: str) -> float | None:
        text = root.attrib.get(name)
        if text is None:
            return None
        m = _LENGTH_RE.match(text)
        if not m:
            raise InputError(f"{where}: {name}={text!r}, expected a length such as 210mm")
        unit = m.group(2).lower()
        if unit == "%":
            return None
        if unit not in _CSS_MM:
            raise InputError(f"{where}: {name}={text!r} has the unit {unit!r}; expected "
                             f"one of {', '.join(u for u in _CSS_MM if u)}")
        v = _float(m.group(1), name, where) * _CSS_MM[unit]
        if v <= 0:
            raise InputError(f"{where}: {name}={text!r} is not positive")
        return v

    w_mm, h_mm = length_mm("width"), length_mm("height")
    px = _CSS_MM["px"]
    if box is None:
        return px, px  # user unit = CSS px
    if w_mm is None and h_mm is None:
        return px, px
    sx = w_mm / box[2] if w_mm is not None else None
    sy = h_mm / box[3] if h_mm is not None else None
    if sx is None:
        sx = sy
    if sy is None:
        sy = sx
    par = root.attrib.get("preserveAspectRatio", "xMidYMid meet").split()
    if par and par[0] == "defer":
        par = par[1:]
    if par and par[0] == "none":
        return float(sx), float(sy)
    s = max(sx, sy) if (len(par) > 1 and par[1] == "slice") else min(sx, sy)
    return float(s), float(s)


def _collect(root: _Node, scale: tuple[float, float]) -> _Strokes:
    """Walk the document: every stroked straight element, its assignment and angle."""
    rules = _stylesheet(root)
    sx, sy = scale
    root_map = (sx, 0.0, 0.0, -sy, 0.0, 0.0)  # user units -> mm, y up
    rows: list[tuple[float, float, float, float]] = []   # segments in element space
    seg_rec: list[int] = []
    affines: list[tuple] = []                             # per record
    elements: list[_Node] = []
    letters: list[str] = []
    angles: list[float] = []
    unknown: list[str] = []

    def props_of(node: _Node, parent: dict[str, str]) -> dict[str, str]:
        attrib = node.attrib
        own = {k: attrib[k].strip() for k in _STYLE_PROPS if k in attrib}
        if rules:
            classes = set(attrib.get("class", "").split())
            ident = attrib.get("id")
            for _, _, tag, cls, rid, decls in rules:
                if (tag is None or tag == node.tag) and set(cls) <= classes and \
                        (rid is None or rid == ident):
                    own.update({k: v for k, v in decls.items() if k in _STYLE_PROPS})
        if "style" in attrib:
            decls = _declarations(attrib["style"], node.describe())
            own.update({k: v for k, v in decls.items() if k in _STYLE_PROPS})
        res = {k: parent[k] for k in _INHERITED if k in parent}
        for k, v in own.items():
            if v == "inherit":
                if k in parent:
                    res[k] = parent[k]
                continue
            res[k] = v
        return res

    def walk(node: _Node, ctm: tuple, parent: dict[str, str], opacity: float,
             is_root: bool) -> None:
        props = props_of(node, parent)
        if props.get("display") == "none":
            return
        tag = node.tag
        op = opacity
        if "opacity" in props:
            op *= _opacity(props["opacity"], node, "opacity")
        M = ctm
        if "transform" in node.attrib:
            M = _affine_mul(M, _transform(node.attrib["transform"], node.describe()))
        if tag == "svg" and not is_root:
            M = _affine_mul(M, _nested_viewport(node))
        if tag in _CONTAINERS:
            for c in node.children:
                if c.tag not in _SKIP_SUBTREE:
                    walk(c, M, props, op, False)
            return
        if tag == "use":
            raise InputError(f"{node.describe()}: <use> is not supported in a crease "
                             "pattern; replace it by the lines it references")
        if tag not in _SHAPES and tag not in _CURVED:
            return  # text, image, ...: not drawn as creases
        stroke = props.get("stroke", "none")
        if stroke == "none" or props.get("visibility") in ("hidden", "collapse"):
            return
        if tag in _CURVED:
            raise InputError(f"{node.describe()}: a <{tag}> is curved; crease lines must "
                             "be straight")
        if stroke == "currentColor":
            stroke = props.get("color", "black")
        rgb, alpha = _colour(stroke)
        letter = _RGB_LETTER.get(rgb) if rgb is not None else None
        segs = _shape_segments(node)
        if letter is None:
            shown = stroke if rgb is None or stroke.startswith("#") else \
                f"{stroke} (#{rgb[0]:02x}{rgb[1]:02x}{rgb[2]:02x})"
            unknown.append(f"{node.describe()} stroke {shown}")
            return
        data, angle_text = _data_attributes(node)
        if data is not None:
            d = data.strip().upper()
            if len(d) != 1 or d not in _DATA_LETTERS[letter]:
                raise InputError(f"{node.describe()}: data-assignment={data!r} contradicts "
                                 f"the stroke colour {stroke} ({_LETTER_NAMES[letter]}, "
                                 f"{' or '.join(_DATA_LETTERS[letter])})")
            letter = d
        if angle_text is not None:
            angle = _float(angle_text, "data-foldAngle", node)
            if abs(angle) > 180.0:
                raise InputError(f"{node.describe()}: data-foldAngle={angle_text!r} is "
                                 "beyond ±180 degrees")
            if (letter == "M" and angle > 0) or (letter == "V" and angle < 0):
                raise InputError(f"{node.describe()}: data-foldAngle={angle_text!r} has the "
                                 f"sign of a {'valley' if angle > 0 else 'mountain'} but the "
                                 f"line is a {_LETTER_NAMES[letter]} (valley > 0)")
        elif letter in "MV":
            total = op * alpha * _opacity(props.get("stroke-opacity", "1"), node,
                                          "stroke-opacity")
            angle = (-180.0 if letter == "M" else 180.0) * min(max(total, 0.0), 1.0)
        else:
            angle = 0.0
        if not segs:
            return
        k = len(elements)
        elements.append(node)
        letters.append(letter)
        angles.append(angle + 0.0)  # no negative zero
        affines.append(_affine_mul(root_map, M))
        rows.extend(segs)
        seg_rec.extend([k] * len(segs))

    if props_of(root, {}).get("display") != "none":
        walk(root, _IDENTITY, {}, 1.0, True)
    rec = np.array(seg_rec, dtype=np.int64)
    raw = np.array(rows, dtype=np.float64).reshape(-1, 4)
    T = np.array(affines, dtype=np.float64).reshape(-1, 6)[rec]
    a, b, c, d, e, f = T.T
    x0, y0, x1, y1 = raw.T
    mm = np.stack([a * x0 + c * y0 + e, b * x0 + d * y0 + f,
                   a * x1 + c * y1 + e, b * x1 + d * y1 + f], axis=1)
    bad = np.flatnonzero(~np.isfinite(mm).all(axis=1))
    if bad.size:
        raise InputError(f"{elements[rec[bad[0]]].describe()}: coordinates are not finite "
                         "after the transforms")
    return _Strokes(mm, rec, elements, letters, angles, unknown)


def _data_attributes(node: _Node) -> tuple[str | None, str | None]:
    """``data-assignment`` and ``data-foldAngle`` (attribute names in any case)."""
    attrib = node.attrib
    asg = attrib.get("data-assignment")
    ang = attrib.get("data-foldAngle")
    if asg is None or ang is None:
        for k, v in attrib.items():
            if k[:5].lower() == "data-":
                low = k.lower()
                if low == "data-assignment" and asg is None:
                    asg = v
                elif low == "data-foldangle" and ang is None:
                    ang = v
    return asg, ang


def _nested_viewport(node: _Node) -> tuple:
    """The map of a nested ``<svg>``'s user space into its parent's."""
    x, y = _user_length(node, "x"), _user_length(node, "y")
    M = (1.0, 0.0, 0.0, 1.0, x, y)
    vb = node.attrib.get("viewBox")
    if vb is None:
        return M
    where = node.describe()
    nums = [_float(v, "viewBox", where) for v in _NUMBER_RE.findall(vb)]
    if len(nums) != 4 or nums[2] <= 0 or nums[3] <= 0:
        raise InputError(f"{where}: viewBox={vb!r}, expected four numbers with a positive "
                         "width and height")
    if "width" not in node.attrib or "height" not in node.attrib:
        raise InputError(f"{where}: a nested <svg> with a viewBox needs width and height "
                         "in user units")
    w, h = _user_length(node, "width"), _user_length(node, "height")
    s = min(w / nums[2], h / nums[3])
    return _affine_mul(M, (s, 0.0, 0.0, s, -s * nums[0], -s * nums[1]))


# ============================================================================ reading
def read_svg(stream_or_path: PathOrStream, *, unit_mm: float | None = None,
             ignore_unknown: bool = False,
             tolerances: SvgTolerances | None = None) -> SvgImport:
    """Read an Origami Simulator–style SVG crease pattern into a flat :class:`Pattern`.

    Parameters
    ----------
    stream_or_path
        A path, or a text or binary stream.
    unit_mm : float, optional
        Millimetres per user unit of the root ``<svg>``; default from ``width`` /
        ``height`` and ``viewBox`` (CSS units; 1 px = 25.4 / 96 mm).
    ignore_unknown : bool
        Skip strokes whose colour is not one of the convention's (listing them in
        :attr:`SvgImport.warnings`) instead of raising.
    tolerances : SvgTolerances, optional
        Snapping distance (relative to the drawing) and the straightness threshold;
        default ``SvgTolerances()`` (snapping chosen by the file, see the module notes).

    Returns
    -------
    SvgImport
        The pattern (2D, mm, CCW from the front), each edge's target fold angle in
        degrees, warnings, counts.

    Raises
    ------
    InputError
        Attributed to the file: empty or malformed XML; a curved element or path
        command; a non-finite or unparsable coordinate; a stroke of unknown colour
        (listing every such element and its colour) unless ``ignore_unknown``; a
        ``data-assignment`` or ``data-foldAngle`` that contradicts the colour; no border
        (no black stroke); a border that is not closed; two strokes drawing the same line
        differently; a crease ending inside the sheet or creases not connected to the
        rest; unsupported SVG (``<use>``, complex CSS selectors, units inside the drawing).

    Notes
    -----
    Accepted elements: ``line``, ``polyline``, ``polygon``, ``rect`` (square corners) and
    ``path`` with ``M L H V Z`` and their relative forms, inside nested ``g`` / ``a`` /
    ``svg`` with ``transform`` lists composed as SVG does (``matrix``, ``translate``,
    ``scale``, ``rotate`` with a centre, ``skewX``, ``skewY``). Style from presentation
    attributes, ``<style>`` rules with simple selectors and ``style=""``, in CSS order;
    ``stroke`` and ``stroke-opacity`` inherit, ``opacity`` multiplies down the tree.
    ``display="none"`` and hidden elements, ``defs`` and non-SVG namespaces are ignored,
    as are elements without a stroke. See the module notes for the planar-graph
    construction.
    """
    from .foldfile import read_source

    data, source = read_source(stream_or_path)
    try:
        return _read(data, source, unit_mm, ignore_unknown, tolerances)
    except InputError as exc:
        raise (exc.at(source) if source else exc) from None


def _read(data: bytes | str, source: str | None, unit_mm: float | None,
          ignore_unknown: bool, tol: SvgTolerances) -> SvgImport:
    if tol is None:
        tol = SvgTolerances()
    if not isinstance(tol, SvgTolerances):
        raise InputError(f"tolerances must be an SvgTolerances, got {type(tol).__name__}")
    root = _parse_xml(data)
    scale = _root_scale(root, unit_mm)
    st = _collect(root, scale)
    warnings: list[str] = []
    if st.unknown:
        listed = "; ".join(st.unknown[:8]) + (f"; and {len(st.unknown) - 8} more"
                                              if len(st.unknown) > 8 else "")
        if not ignore_unknown:
            raise InputError(f"{len(st.unknown)} stroke(s) of a colour that is not in the "
                             f"convention (mountain #ff0000, valley #0000ff, border #000000, "
                             f"cut #00ff00, facet #ffff00, undriven #ff00ff): {listed}")
        warnings.append(f"ignored {len(st.unknown)} stroke(s) of unknown colour: {listed}")
    if st.segments.shape[0] == 0:
        raise InputError("no border: the file has no crease lines at all (no stroked line, "
                         "polyline, polygon, rect or path)")
    seg, rec = st.segments, st.record
    letters = np.array(st.letters, dtype="<U1")
    if not (letters[rec] == "B").any():
        raise InputError("no border: no stroke has the border colour #000000 (black); the "
                         "outline of the sheet must be drawn in black")
    elements = [n.describe() for n in st.elements]
    if tol.snap_rel is None:
        lossless = all(_data_attributes(n)[0] is not None for n in st.elements)
        tol = dataclasses.replace(tol, snap_rel=EXACT_SNAP_REL if lossless
                                  else DRAWN_SNAP_REL)
    graph = _planar_graph(seg, rec, letters, np.array(st.angles), elements, tol)
    warnings.extend(graph.warnings)
    result = _faces_and_pattern(graph, letters, np.array(st.angles), elements, tol)
    warnings.extend(result.warnings)
    meta = {"unit": "mm", "svg": {"mm_per_user_unit": [scale[0], scale[1]],
                                  "snap_mm": graph.snap}}
    if source is not None:
        meta["source"] = source
    # triangle sides that are no line of the drawing are the triangulation's J diagonals
    pattern = Pattern.from_faces(result.coords, result.faces, assignment=result.assignment,
                                 default_assignment="J", meta=meta)
    angles = np.zeros(pattern.n_edges)
    idx = edge_index(pattern.edges_vertices, result.assignment[0], pattern.n_vertices)
    angles[idx] = result.angles
    counts = dict(graph.counts)
    counts.update(result.counts)
    counts["elements"] = len(st.elements)
    for w in warnings:
        logger.info("%s: %s", source or "<svg>", w)
    return SvgImport(pattern, angles, tuple(warnings), source, scale, graph.snap, counts)


# ============================================================================ planar graph
@dataclass
class _Graph:
    coords: FloatArray        # (V, 2) mm
    edges: IntArray           # (E, 2) vertex ids, no duplicates
    edge_record: IntArray     # (E,) element record of each edge
    snap: float
    counts: dict[str, int]
    warnings: list[str]


def _unique(a: IntArray) -> IntArray:
    """Sorted distinct values (by sorting: ``np.unique``'s hash path is far slower on
    millions of keys)."""
    s = np.sort(a)
    return s[np.concatenate([[True], s[1:] != s[:-1]])] if s.size else s


def _unique_inverse(a: IntArray) -> tuple[IntArray, IntArray]:
    """``np.unique(a, return_inverse=True)`` for a 1D integer array, by one argsort."""
    order = np.argsort(a, kind="stable")
    s = a[order]
    first = np.concatenate([[True], s[1:] != s[:-1]]) if s.size else np.zeros(0, bool)
    inv = np.empty(a.size, dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    return s[first], inv


def _cluster(points: FloatArray, tol: float, rank: IntArray) -> IntArray:
    """Label points closer than ``tol`` (transitively) with their cluster's representative:
    the point of lowest ``rank``, then lowest index. Exact duplicates are merged by sorting
    first, so the k-d tree sees each position once."""
    n = points.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    order = np.lexsort((points[:, 1], points[:, 0]))
    sp_ = points[order]
    first = np.concatenate([[True], (sp_[1:] != sp_[:-1]).any(axis=1)])
    uniq = sp_[first]
    inv = np.empty(n, dtype=np.int64)
    inv[order] = np.cumsum(first) - 1
    m = uniq.shape[0]
    pairs = cKDTree(uniq).query_pairs(tol, output_type="ndarray") if m > 1 else \
        np.zeros((0, 2), dtype=np.int64)
    g = sp.coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])),
                      shape=(m, m))
    _, lab = connected_components(g, directed=False)
    comp = lab[inv]
    key = np.asarray(rank, dtype=np.int64) * n + np.arange(n)
    best = np.full(int(comp.max()) + 1, np.iinfo(np.int64).max, dtype=np.int64)
    np.minimum.at(best, comp, key)
    return best[comp] % n


def _grid_pairs(A: FloatArray, B: FloatArray, tol: float) -> IntArray:
    """Candidate pairs of segments that may meet within ``tol``: both cover a common cell
    of a uniform grid (each segment covers every cell its ``tol``-thickened self meets)."""
    S = A.shape[0]
    if S < 2:
        return np.zeros((0, 2), dtype=np.int64)
    lo = np.minimum(A, B)
    hi = np.maximum(A, B)
    origin = lo.min(axis=0) - 2 * tol
    L = np.linalg.norm(B - A, axis=1)
    extent = float((hi.max(axis=0) - origin).max())
    h = max(_CELL_PER_MEAN_LENGTH * float(L.mean()), extent / 4096.0, 4.0 * tol)
    # columns each segment's thickened box spans
    c0 = np.floor((lo[:, 0] - tol - origin[0]) / h).astype(np.int64)
    c1 = np.floor((hi[:, 0] + tol - origin[0]) / h).astype(np.int64)
    nc = c1 - c0 + 1
    sidx = np.repeat(np.arange(S), nc)
    col = c0[sidx] + (np.arange(sidx.size) - np.repeat(np.cumsum(nc) - nc, nc))
    # y-range of the segment within the column's (thickened) slab
    xa = np.maximum(lo[sidx, 0], origin[0] + col * h - tol)
    xb = np.minimum(hi[sidx, 0], origin[0] + (col + 1) * h + tol)
    dx = B[sidx, 0] - A[sidx, 0]
    dy = B[sidx, 1] - A[sidx, 1]
    steep = np.abs(dx) <= 1e-300
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = np.where(steep, 0.0, dy / np.where(steep, 1.0, dx))
    ya = A[sidx, 1] + (xa - A[sidx, 0]) * slope
    yb = A[sidx, 1] + (xb - A[sidx, 0]) * slope
    ylo = np.where(steep, lo[sidx, 1], np.minimum(ya, yb))
    yhi = np.where(steep, hi[sidx, 1], np.maximum(ya, yb))
    ylo = np.maximum(ylo, lo[sidx, 1])
    yhi = np.minimum(yhi, hi[sidx, 1])
    r0 = np.floor((ylo - tol - origin[1]) / h).astype(np.int64)
    r1 = np.floor((yhi + tol - origin[1]) / h).astype(np.int64)
    nr = np.maximum(r1 - r0 + 1, 1)
    eidx = np.repeat(np.arange(sidx.size), nr)
    row = r0[eidx] + (np.arange(eidx.size) - np.repeat(np.cumsum(nr) - nr, nr))
    nrows = int(row.max()) + 2
    cell = col[eidx] * nrows + row
    seg_of = sidx[eidx]
    order = np.lexsort((seg_of, cell))
    cell, seg_of = cell[order], seg_of[order]
    start = np.flatnonzero(np.concatenate([[True], cell[1:] != cell[:-1]]))
    size = np.diff(np.concatenate([start, [cell.size]]))
    multi = size > 1
    start, size = start[multi], size[multi]
    # all pairs within each cell, a bounded number of pairs at a time
    npairs = size * (size - 1) // 2
    csum = np.cumsum(npairs)
    keys = []
    lo_c = 0
    while lo_c < size.size:
        done = csum[lo_c] - npairs[lo_c]
        hi_c = max(int(np.searchsorted(csum, done + _PAIR_CHUNK, side="right")), lo_c + 1)
        st_, sz = start[lo_c:hi_c], size[lo_c:hi_c]
        pos = _ranges(st_, sz)                 # every entry of these cells ...
        end = np.repeat(st_ + sz, sz)
        cnt = end - pos - 1                    # ... pairs with the entries after it
        p = np.repeat(pos, cnt)
        q = p + 1 + (np.arange(p.size) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        i, j = seg_of[p], seg_of[q]
        keys.append(_unique(np.minimum(i, j) * S + np.maximum(i, j)))
        lo_c = hi_c
    if not keys:
        return np.zeros((0, 2), dtype=np.int64)
    k = _unique(np.concatenate(keys))
    i, j = k // S, k % S
    # boxes (grown by tol) must overlap
    ok = (i != j) & (lo[i] <= hi[j] + tol).all(axis=1) & (lo[j] <= hi[i] + tol).all(axis=1)
    return np.stack([i[ok], j[ok]], axis=1)


def _cross(u: FloatArray, v: FloatArray) -> FloatArray:
    """z of the cross product of rows of 2D vectors."""
    return u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]


def _ranges(start: IntArray, size: IntArray) -> IntArray:
    """Concatenated ``arange(start[i], start[i] + size[i])``."""
    off = np.repeat(np.cumsum(size) - size, size)
    return np.repeat(start, size) + (np.arange(int(size.sum())) - off)


def _planar_graph(seg: FloatArray, rec: IntArray, letters: NDArray, angles: FloatArray,
                  elements: Sequence[str], tol_: SvgTolerances) -> _Graph:
    """Snap, split at crossings and T-junctions, merge duplicates (vectorised)."""
    warnings: list[str] = []
    P, Q = seg[:, :2], seg[:, 2:]
    pts = np.concatenate([P, Q])
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    if diag == 0.0:
        raise InputError("the drawing has no extent (every line is a point)")
    tol = tol_.snap_rel * diag
    S = P.shape[0]
    # which point of a cluster becomes the vertex: points on the border first (its
    # endpoints, and crossings and T-junctions on a border line), then other points on a
    # line (crossings, T-junctions), then free crease ends; file order within a rank.
    # So a crease end that stops short of a line (or overshoots it) moves onto the line,
    # and straight lines, the border above all, stay straight.
    on_border = letters[rec] == "B"
    rank = np.concatenate([np.where(on_border, 0, 2)] * 2)
    lab = _cluster(pts, tol, rank)
    a, b = lab[:S], lab[S:]
    degenerate = a == b
    if degenerate.any():
        els = sorted({elements[r] for r in rec[degenerate]})
        warnings.append(f"ignored {int(degenerate.sum())} stroke piece(s) shorter than the "
                        f"snapping distance {tol:.3g} mm in {', '.join(els[:5])}"
                        + (" ..." if len(els) > 5 else ""))
    keep = ~degenerate
    a, b, rec, on_border = a[keep], b[keep], rec[keep], on_border[keep]
    V0 = pts  # vertex id = index into pts (cluster representative)
    A, B = V0[a], V0[b]
    S = A.shape[0]
    # ------------------------------------------------------------- intersections
    cand = _grid_pairs(A, B, tol)
    ev_seg, ev_t, ev_vert = [], [], []
    new_pts, new_rank = [], []
    n_cross = n_t = 0

    def add_points(X: FloatArray, rank_: IntArray) -> IntArray:
        base = V0.shape[0] + sum(x.shape[0] for x in new_pts)
        new_pts.append(X)
        new_rank.append(rank_)
        return base + np.arange(X.shape[0])

    for lo in range(0, cand.shape[0], 1 << 20):
        i, j = cand[lo:lo + (1 << 20)].T
        # an endpoint near the interior of the other segment (a T-junction): split that
        # segment at the endpoint's projection onto it, which joins the endpoint's cluster
        for s_on, vert in ((i, a[j]), (i, b[j]), (j, a[i]), (j, b[i])):
            p0, d = A[s_on], B[s_on] - A[s_on]
            L2 = np.einsum("ij,ij->i", d, d)
            w = V0[vert] - p0
            t = np.einsum("ij,ij->i", w, d) / L2
            Ls = np.sqrt(L2)
            dist = np.abs(_cross(d, w)) / Ls
            hit = (dist <= tol) & (t * Ls > tol) & ((1 - t) * Ls > tol) & \
                (vert != a[s_on]) & (vert != b[s_on])
            if hit.any():
                sh, th = s_on[hit], t[hit]
                ids = add_points(A[sh] + th[:, None] * d[hit], np.where(on_border[sh], 0, 1))
                ev_seg.append(sh)
                ev_t.append(th)
                ev_vert.append(ids)
                n_t += int(hit.sum())
        # proper crossings: each segment's ends strictly on both sides of the other
        p, r = A[i], B[i] - A[i]
        q, s = A[j], B[j] - A[j]
        lr = np.linalg.norm(r, axis=1)
        ls = np.linalg.norm(s, axis=1)
        o1, o2 = _cross(r, q - p) / lr, _cross(r, q + s - p) / lr   # signed distances
        o3, o4 = _cross(s, p - q) / ls, _cross(s, p + r - q) / ls
        cross = (((o1 > tol) & (o2 < -tol)) | ((o1 < -tol) & (o2 > tol))) & \
            (((o3 > tol) & (o4 < -tol)) | ((o3 < -tol) & (o4 > tol)))
        if cross.any():
            ii, jj = i[cross], j[cross]
            rr, ss = r[cross], s[cross]
            w = A[jj] - A[ii]
            den = _cross(rr, ss)
            t, u = _cross(w, ss) / den, _cross(w, rr) / den
            X = A[ii] + t[:, None] * rr
            ids = add_points(X, np.where(on_border[ii] | on_border[jj], 0, 1))
            ev_seg += [ii, jj]
            ev_t += [t, u]
            ev_vert += [ids, ids]
            n_cross += int(cross.sum())
    allpts = np.concatenate([V0] + new_pts) if new_pts else V0
    # crossings and projections snap to the file's points and to each other
    lab2 = _cluster(allpts, tol, np.concatenate([rank] + new_rank)) if new_pts \
        else np.arange(allpts.shape[0])
    a2, b2 = lab2[a], lab2[b]
    seg_ids = np.concatenate([np.arange(S), np.arange(S)] + ev_seg)
    ts = np.concatenate([np.zeros(S), np.ones(S)] + ev_t)
    vs = np.concatenate([a2, b2] + [lab2[v] for v in ev_vert])
    order = np.lexsort((ts, seg_ids))
    seg_ids, vs = seg_ids[order], vs[order]
    same = seg_ids[1:] == seg_ids[:-1]
    u, v = vs[:-1][same], vs[1:][same]
    erec = rec[seg_ids[:-1][same]]
    ok = u != v
    u, v, erec = u[ok], v[ok], erec[ok]
    # ------------------------------------------------------------- merge duplicates
    lo_, hi_ = np.minimum(u, v), np.maximum(u, v)
    used, inv = _unique_inverse(np.concatenate([lo_, hi_]))
    n_used = used.size
    lo_i, hi_i = inv[:lo_.size], inv[lo_.size:]
    key = lo_i * n_used + hi_i
    order = np.lexsort((erec, key))
    key_s, rec_s = key[order], erec[order]
    first = np.concatenate([[True], key_s[1:] != key_s[:-1]])
    grp = np.cumsum(first) - 1
    rep = rec_s[first][grp]
    differs = (letters[rec_s] != letters[rep]) | ~np.isclose(angles[rec_s], angles[rep],
                                                            rtol=0, atol=1e-9)
    if differs.any():
        k = int(np.flatnonzero(differs)[0])
        r1, r2 = int(rep[k]), int(rec_s[k])
        e = order[k]
        mid = 0.5 * (allpts[used[lo_i[e]]] + allpts[used[hi_i[e]]])
        raise InputError(
            f"{elements[r1]} ({_LETTER_NAMES[letters[r1]]}, {angles[r1]:.6g}°) and "
            f"{elements[r2]} ({_LETTER_NAMES[letters[r2]]}, {angles[r2]:.6g}°) both draw "
            f"the line through ({mid[0]:.6g}, {mid[1]:.6g}) mm with a different "
            "assignment or fold angle; remove one of them (or, if they are distinct lines "
            f"closer than the snapping distance {tol:.3g} mm, lower the tolerance)")
    n_merged = int((~first).sum())
    keys_u = key_s[first]
    edges = np.stack([keys_u // n_used, keys_u % n_used], axis=1)
    coords = allpts[used]
    counts = {"segments": int(seg.shape[0]), "crossings": n_cross, "t_junctions": n_t,
              "merged": n_merged}
    return _Graph(coords, edges, rec_s[first], tol, counts, warnings)


# ============================================================================ faces
class _Sheet(NamedTuple):
    """The triangulated sheet, ready for :meth:`Pattern.from_faces`."""

    coords: FloatArray                      # (N, 2) mm
    faces: IntArray                         # (F, 3) CCW
    assignment: tuple[IntArray, NDArray]    # vertex pairs of drawn lines, their letters
    angles: FloatArray                      # fold angle (deg) of each of those pairs
    warnings: list[str]
    counts: dict[str, int]


def _faces_and_pattern(g: _Graph, letters: NDArray, angles: FloatArray,
                       elements: Sequence[str], tol: SvgTolerances) -> _Sheet:
    """Faces of the planar graph inside the border, triangulated, cuts opened.

    Half-edges are sorted by angle around each vertex; the face to the left of ``u -> v``
    continues along the half-edge just clockwise of ``v -> u`` around ``v``, so bounded
    faces come out counter-clockwise and each component's unbounded face clockwise (the
    most negative area). A face is on the sheet when an odd number of border edges
    separates it from its component's unbounded face (a breadth-first search over the
    faces, stepping across border edges).
    """
    X, Ev, Er = g.coords, g.edges, g.edge_record
    n, E = X.shape[0], Ev.shape[0]
    L = letters[Er]
    isB = L == "B"
    # ---------------------------------------------------------------- border closed?
    bdeg = np.bincount(Ev[isB].ravel(), minlength=n)
    odd = np.flatnonzero(bdeg % 2 == 1)
    if odd.size:
        v = int(odd[0])
        e = int(np.flatnonzero(isB & ((Ev[:, 0] == v) | (Ev[:, 1] == v)))[0])
        raise InputError(f"the border is not closed: the border line of {elements[Er[e]]} "
                         f"ends at ({X[v, 0]:.6g}, {X[v, 1]:.6g}) mm without meeting another "
                         f"border line ({odd.size} open end(s) in all)")
    # ---------------------------------------------------------------- half-edges
    orig = np.concatenate([Ev[:, 0], Ev[:, 1]])
    dest = np.concatenate([Ev[:, 1], Ev[:, 0]])
    H = orig.size
    twin = np.concatenate([np.arange(E, 2 * E), np.arange(E)])
    centre = X.mean(axis=0)
    Xc = X - centre
    d = X[dest] - X[orig]
    ang = np.arctan2(d[:, 1], d[:, 0])
    order = np.lexsort((ang, orig))           # CCW around each vertex
    pos = np.empty(H, dtype=np.int64)
    pos[order] = np.arange(H)
    deg = np.bincount(orig, minlength=n)
    start = np.concatenate([[0], np.cumsum(deg)[:-1]])
    # next(h) = the half-edge just clockwise of twin(h) around h's head
    t = twin
    tp = pos[t]
    v = orig[t]
    prev_pos = start[v] + (tp - start[v] - 1) % deg[v]
    nxt = order[prev_pos]
    cyc, cpos = topology.order_successors(nxt)
    nf = int(cyc.max()) + 1
    area2 = np.bincount(cyc, weights=Xc[orig, 0] * Xc[dest, 1] - Xc[dest, 0] * Xc[orig, 1],
                        minlength=nf)
    # ---------------------------------------------------------------- inside the sheet
    ncomp, vcomp = connected_components(
        sp.coo_matrix((np.ones(E, np.int8), (Ev[:, 0], Ev[:, 1])), shape=(n, n)),
        directed=False)
    fcomp = np.zeros(nf, dtype=np.int64)
    fcomp[cyc] = vcomp[orig]
    # outer face of each component: the most negative area
    outer = np.full(ncomp, -1, dtype=np.int64)
    order_f = np.lexsort((area2, fcomp))
    first_f = np.concatenate([[True], fcomp[order_f][1:] != fcomp[order_f][:-1]])
    outer[fcomp[order_f][first_f]] = order_f[first_f]
    f1, f2 = cyc[:E], cyc[E:]
    nb = ~isB
    reg_g = sp.coo_matrix((np.ones(int(nb.sum()), np.int8), (f1[nb], f2[nb])),
                          shape=(nf, nf))
    nreg, reg = connected_components(reg_g, directed=False)
    # parity of border crossings from the component's outer face (multi-source BFS)
    src = nreg
    rows = np.concatenate([reg[f1[isB]], reg[f2[isB]], np.full(ncomp, src)])
    cols = np.concatenate([reg[f2[isB]], reg[f1[isB]], reg[outer]])
    rg = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(nreg + 1, nreg + 1)).tocsr()
    dist = shortest_path(rg, method="D", unweighted=True, directed=False, indices=src)
    parity = ((dist[reg] - 1) % 2).astype(np.int64)
    if (parity[f1[isB]] == parity[f2[isB]]).any():  # pragma: no cover - Eulerian border
        e = int(np.flatnonzero(isB & (parity[f1] == parity[f2]))[0])
        raise InputError(f"the border drawn by {elements[Er[e]]} does not separate the sheet "
                         "from the outside")
    inside = parity == 1
    # components nested in another component's sheet
    has_b = np.zeros(ncomp, dtype=bool)
    has_b[vcomp[Ev[isB, 0]]] = True
    if ncomp > 1:
        Bv = Ev[isB]
        bc = vcomp[Bv[:, 0]]
        probe = np.full(ncomp, -1, dtype=np.int64)
        probe[vcomp[::-1]] = np.arange(n)[::-1]
        for c in range(ncomp):
            others = bc != c
            if not others.any():
                continue
            p = X[probe[c]]
            y1, y2 = X[Bv[others, 0], 1], X[Bv[others, 1], 1]
            x1, x2 = X[Bv[others, 0], 0], X[Bv[others, 1], 0]
            straddle = (y1 > p[1]) != (y2 > p[1])
            with np.errstate(divide="ignore", invalid="ignore"):
                xc = x1 + (p[1] - y1) * (x2 - x1) / (y2 - y1)
            crossings = int((straddle & (xc > p[0])).sum())
            if crossings % 2:
                e = int(np.flatnonzero(vcomp[Ev[:, 0]] == c)[0])
                what = ("a border loop" if has_b[c] else "creases")
                raise InputError(
                    f"{what} drawn by {elements[Er[e]]} near ({p[0]:.6g}, {p[1]:.6g}) mm "
                    "lie inside the sheet but meet no other line; connect them to the rest "
                    "of the pattern (a face with a hole cannot be triangulated)")
    e_in1, e_in2 = inside[f1], inside[f2]
    outside_e = ~e_in1 & ~e_in2
    warnings = []
    if outside_e.any():
        els = sorted({elements[r] for r in Er[outside_e]}, key=lambda s: s)
        warnings.append(f"ignored {int(outside_e.sum())} crease piece(s) outside the border "
                        f"(from {len(els)} element(s): {', '.join(els[:5])}"
                        + (" ..." if len(els) > 5 else "") + ")")
    # an edge with the same face on both sides inside the sheet: a crease that stops
    # in a face (or a bridge between two parts); name its free end if it has one
    dangling = e_in1 & e_in2 & (f1 == f2)
    if dangling.any():
        deg_all = np.bincount(Ev.ravel(), minlength=n)
        free = np.flatnonzero(dangling & (deg_all[Ev] == 1).any(axis=1))
        e = int(free[0]) if free.size else int(np.flatnonzero(dangling)[0])
        u, w = Ev[e]
        where = X[u] if deg_all[u] == 1 else X[w] if deg_all[w] == 1 else 0.5 * (X[u] + X[w])
        raise InputError(f"the {_LETTER_NAMES[L[e]]} line of {elements[Er[e]]} ends inside the "
                         f"sheet at ({where[0]:.6g}, {where[1]:.6g}) mm without meeting another "
                         "line; extend it to a crease or the border, or raise the snapping "
                         f"tolerance (now {g.snap:.3g} mm)")
    # ---------------------------------------------------------------- faces
    keep_f = np.flatnonzero(inside)
    if keep_f.size == 0:
        raise InputError("no border: the black lines enclose no region")
    if (area2[keep_f] <= 0).any():  # pragma: no cover - guarded by the parity
        raise InputError("a face inside the border has no area")
    hs = np.flatnonzero(inside[cyc])
    o = np.lexsort((cpos[hs], cyc[hs]))
    hs = hs[o]
    fid = cyc[hs]
    fverts = orig[hs]
    cnt = np.bincount(fid, minlength=nf)[keep_f]
    # a face that visits a vertex twice (pinch)
    key = fid * n + fverts
    ks = np.sort(key)
    rep = np.flatnonzero(ks[1:] == ks[:-1])
    if rep.size:
        vtx = int(ks[rep[0]] % n)
        raise InputError(f"the sheet touches itself at ({X[vtx, 0]:.6g}, {X[vtx, 1]:.6g}) mm: "
                         "a face passes this vertex twice; add a crease that separates the "
                         "two sides")
    tris, n_diag = _triangulate(X, fverts, cnt, tol)
    # ---------------------------------------------------------------- cuts and pattern
    used_e = ~outside_e
    letters_e = L.copy()
    ang_e = angles[Er]
    cut_inner = used_e & (L == "C") & e_in1 & e_in2
    coords = X
    tri = tris
    sides = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]], axis=1).reshape(-1, 2)
    side_e = edge_index(Ev, sides, n)
    if cut_inner.any():
        tri, coords = _open_cuts(X, tri, side_e, cut_inner)
        sides_new = np.stack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]],
                             axis=1).reshape(-1, 2)
    else:
        sides_new = sides
    is_edge = side_e >= 0
    pair = sides_new[is_edge]
    lets = letters_e[side_e[is_edge]]
    angs = np.where(np.isin(lets, ["B", "C"]), 0.0, ang_e[side_e[is_edge]])
    # compact the vertices used by the faces
    used_v, inv = _unique_inverse(tri.ravel())
    remap = np.full(coords.shape[0], -1, dtype=np.int64)
    remap[used_v] = np.arange(used_v.size)
    faces = inv.reshape(-1, 3)
    pair = remap[pair]
    return _Sheet(coords[used_v], faces, (pair, lets), angs, warnings,
                  {"outside": int(outside_e.sum()), "diagonals": n_diag})


def _open_cuts(X: FloatArray, tri: IntArray, side_e: IntArray,
               cut: NDArray[np.bool_]) -> tuple[IntArray, FloatArray]:
    """Split the vertices along cut edges so that each side of a cut is a boundary."""
    T = tri.shape[0]
    corner_v = tri.ravel()
    # side k of triangle t runs from corner k to corner k+1
    s_from = np.arange(3 * T)
    s_to = (s_from // 3) * 3 + (s_from % 3 + 1) % 3
    e = side_e
    inner = (e >= 0) & ~cut[np.maximum(e, 0)] | (e < 0)  # diagonals are inner too
    # pair each side with its twin (same vertices reversed)
    n = X.shape[0]
    k_dir = corner_v[s_from] * n + corner_v[s_to]
    k_rev = corner_v[s_to] * n + corner_v[s_from]
    order = np.argsort(k_dir)
    pos = np.searchsorted(k_dir[order], k_rev)
    pos = np.minimum(pos, k_dir.size - 1)
    has = k_dir[order][pos] == k_rev
    twin = np.where(has, order[pos], -1)
    join = inner & (twin >= 0)
    a = s_from[join]
    b = twin[join]
    # corners at the side's start join the twin's end corner, and vice versa
    ja = np.concatenate([s_from[a], s_to[a]])
    jb = np.concatenate([s_to[b], s_from[b]])
    ngroups, labels = topology.corner_groups(3 * T, ja, jb)
    newX = np.zeros((ngroups, X.shape[1]))
    newX[labels] = X[corner_v]
    return labels.reshape(-1, 3), newX


def _triangulate(X: FloatArray, fverts: IntArray, cnt: IntArray,
                 tol: SvgTolerances) -> tuple[IntArray, int]:
    """Triangles of the faces (vertex lists concatenated, ``cnt`` each, CCW)."""
    out = []
    starts = np.concatenate([[0], np.cumsum(cnt)[:-1]])
    n_diag = int((cnt - 3).sum())
    for k in _unique(cnt):
        sel = np.flatnonzero(cnt == k)
        polys = fverts[starts[sel][:, None] + np.arange(k)[None, :]]
        if k == 3:
            out.append(polys)
            continue
        P = X[polys]
        e1 = P - np.roll(P, 1, axis=1)
        e2 = np.roll(P, -1, axis=1) - P
        cr = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
        nrm = np.linalg.norm(e1, axis=2) * np.linalg.norm(e2, axis=2)
        convex = (cr >= -tol.convex_sin * nrm).all(axis=1)
        if convex.any():
            out.append(_clip_convex(X, polys[convex], tol.convex_sin))
        for row in polys[~convex]:
            out.append(_ear_clip(X, row, tol.convex_sin))
    return np.concatenate(out).astype(np.int64), n_diag


def _turn_sin(X: FloatArray, a: IntArray, b: IntArray, c: IntArray) -> FloatArray:
    """Sine of the turn at ``b`` on the way ``a -> b -> c`` (> 0 left, CCW convex)."""
    e1, e2 = X[b] - X[a], X[c] - X[b]
    cr = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    n = np.sqrt((e1 ** 2).sum(-1) * (e2 ** 2).sum(-1))
    return cr / np.where(n > 0, n, 1.0)


def _ears(X: FloatArray, polys: IntArray, sin_tol: float) -> tuple[FloatArray, NDArray]:
    """Quality of the ear at every corner of CCW polygons (rows), ``-inf`` where no ear
    may be cut, and which corners are straight or reflex (``|sin| <= sin_tol`` or < 0).

    An ear needs a strictly convex corner, and the polygon left after cutting it must
    keep at least three corners that are not straight (else its last triangle would be
    flat: e.g. a rectangle whose long sides carry extra vertices). Quality is twice the
    area over the longest side squared (shape, not size).
    """
    prev, nxt = np.roll(polys, 1, axis=-1), np.roll(polys, -1, axis=-1)
    prev2, nxt2 = np.roll(polys, 2, axis=-1), np.roll(polys, -2, axis=-1)
    sin = _turn_sin(X, prev, polys, nxt)
    strict = sin > sin_tol
    bent = np.abs(sin) > sin_tol
    # corners of the two neighbours once this corner is cut
    bent_prev = np.abs(_turn_sin(X, prev2, prev, nxt)) > sin_tol
    bent_next = np.abs(_turn_sin(X, prev, nxt, nxt2)) > sin_tol
    after = (bent.sum(axis=-1, keepdims=True) - bent - np.roll(bent, 1, axis=-1)
             - np.roll(bent, -1, axis=-1) + bent_prev + bent_next)
    a, b, c = X[prev], X[polys], X[nxt]
    e1, e2, e3 = b - a, c - b, a - c
    cr = e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]
    longest = np.maximum(np.maximum((e1 ** 2).sum(-1), (e2 ** 2).sum(-1)), (e3 ** 2).sum(-1))
    quality = np.where(strict & (after >= 3), cr / longest, -np.inf)
    return quality, ~strict


def _clip_convex(X: FloatArray, polys: IntArray, sin_tol: float) -> IntArray:
    """Ear clipping of convex polygons (straight corners allowed), all rows at once: at
    each step cut the best-shaped admissible ear of every row (:func:`_ears`).

    In a convex polygon every strictly convex corner is an ear; one next to a straight
    corner keeps the count of bent corners, so an admissible ear always exists."""
    tris = []
    polys = polys.copy()
    rows = np.arange(polys.shape[0])
    while polys.shape[1] > 3:
        k = polys.shape[1]
        q, _ = _ears(X, polys, sin_tol)
        pick = np.argmax(q, axis=1)
        prev, nxt = np.roll(polys, 1, axis=1), np.roll(polys, -1, axis=1)
        tris.append(np.stack([prev[rows, pick], polys[rows, pick], nxt[rows, pick]], axis=1))
        mask = np.arange(k)[None, :] != pick[:, None]
        polys = polys[mask].reshape(-1, k - 1)
    tris.append(polys)
    return np.concatenate(tris)


def _ear_clip(X: FloatArray, poly: IntArray, sin_tol: float) -> IntArray:
    """Ear clipping of one simple CCW polygon: an admissible ear (:func:`_ears`) that
    holds no reflex or straight corner of the polygon in its closed triangle."""
    idx = np.asarray(poly, dtype=np.int64)
    tris = []
    while idx.size > 3:
        q, notconvex = _ears(X, idx, sin_tol)
        prev, nxt = np.roll(idx, 1), np.roll(idx, -1)
        concave = idx[notconvex]
        best = -1
        for i in np.argsort(-q):
            if not np.isfinite(q[i]):
                break
            others = concave[(concave != prev[i]) & (concave != idx[i]) & (concave != nxt[i])]
            if others.size and _in_triangle(X[others], X[prev[i]], X[idx[i]], X[nxt[i]]).any():
                continue
            best = int(i)
            break
        if best < 0:
            v = X[idx[0]]
            raise InputError(f"cannot triangulate the face with a corner at "
                             f"({v[0]:.6g}, {v[1]:.6g}) mm (it may overlap itself)")
        tris.append((int(prev[best]), int(idx[best]), int(nxt[best])))
        idx = np.delete(idx, best)
    tris.append(tuple(int(v) for v in idx))
    return np.array(tris, dtype=np.int64)


def _in_triangle(p: FloatArray, a: FloatArray, b: FloatArray, c: FloatArray) -> NDArray:
    """Points inside or on the closed CCW triangle abc."""
    def side(u, w):
        return (w[0] - u[0]) * (p[:, 1] - u[1]) - (w[1] - u[1]) * (p[:, 0] - u[0])
    return (side(a, b) >= 0) & (side(b, c) >= 0) & (side(c, a) >= 0)


# ============================================================================ CLI
def cmd_import(args: Any) -> int:
    """``rigidfold import IN.svg -o OUT.fold``: an SVG crease pattern to a FOLD file.

    ``args`` (an ``argparse.Namespace``) must have:

    - ``svg`` (str): the input SVG;
    - ``output`` (str): the FOLD file to write (atomically);
    - ``unit_mm`` (float or None): millimetres per SVG user unit (default from the file);
    - ``snap`` (float or None): snapping distance relative to the drawing's diagonal
      (default: chosen by the file, see :class:`SvgTolerances`);
    - ``ignore_unknown`` (bool): skip strokes of unknown colour instead of failing;
    - ``quiet`` (bool): print nothing on success.

    Writes the crease pattern as the top-level frame with ``frame_classes:
    ["creasePattern"]``, 2D ``vertices_coords`` in mm and ``edges_foldAngle`` = the
    target angles from the SVG. Returns the exit code 0; raises
    :class:`~rigidfold.errors.InputError` for bad input (the CLI turns it into exit 2).
    Warnings (pieces outside the border, ignored strokes) go to stderr unless quiet.
    """
    import sys

    tol = SvgTolerances() if getattr(args, "snap", None) is None else \
        SvgTolerances(snap_rel=float(args.snap))
    res = read_svg(args.svg, unit_mm=getattr(args, "unit_mm", None),
                   ignore_unknown=bool(getattr(args, "ignore_unknown", False)), tolerances=tol)
    from .foldfile import write_fold

    write_fold(args.output, res.pattern, frame_classes=("creasePattern",),
               fold_angles_deg=res.fold_angles_deg)
    if not getattr(args, "quiet", False):
        for w in res.warnings:
            print(f"rigidfold import: warning: {args.svg}: {w}", file=sys.stderr)
        c = res.pattern.counts()["edges_assignment"]
        print(f"{args.output}: {res.pattern.n_vertices} vertices, {res.pattern.n_edges} edges "
              f"({', '.join(f'{k} {v}' for k, v in sorted(c.items()))}), "
              f"{res.pattern.n_faces} triangles from {args.svg}")
    return 0


