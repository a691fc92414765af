"""SVG crease patterns in Origami Simulator's convention: reading them (:func:`read_svg`).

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
- The planar graph (snapping, overlaps, the sheet inside the border, faces and their
  triangulation) is built by :mod:`rigidfold.planargraph`; the writer is
  :mod:`rigidfold.svgwrite`.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import math
import os
import re
import xml.parsers.expat
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import IO, Any, Mapping

import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .pattern import Pattern, edge_index
from .planargraph import (DRAWN_SNAP_REL, EXACT_SNAP_REL, SvgTolerances, _LETTER_NAMES,
                          _faces_and_pattern, _planar_graph)


__all__ = [
    "SVG_COLOURS",
    "SvgImport",
    "read_svg",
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

_SVG_NS = "http://www.w3.org/2000/svg"
_RGB_LETTER = {(255, 0, 0): "M", (0, 0, 255): "V", (0, 0, 0): "B", (0, 255, 0): "C",
               (255, 255, 0): "J", (255, 0, 255): "U"}
_DATA_LETTERS = {"M": "M", "V": "V", "B": "B", "C": "C", "J": "JF", "U": "U"}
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
        Notes on what the import did, none fatal: the snapping distance chosen, line ends
        snapped or joined, lines drawn twice merged, slivers merged, strokes of unknown
        colour skipped (only with ``ignore_unknown``), crease pieces outside the border,
        degenerate strokes, separate pieces. Also in ``pattern.meta["svg"]["notes"]``.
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
    from .limits import check_limit, limit

    check_limit("RIGIDFOLD_MAX_BYTES", len(data), "bytes in the file")
    max_depth = limit("RIGIDFOLD_MAX_DEPTH")
    parser = xml.parsers.expat.ParserCreate(namespace_separator=" ")
    root: list[_Node] = []
    stack: list[_Node | None] = []

    def start(name: str, attrs: dict[str, str]) -> None:
        if len(stack) >= max_depth:
            check_limit("RIGIDFOLD_MAX_DEPTH", len(stack) + 1,
                        f"elements nested deeper than the limit at line "
                        f"{parser.CurrentLineNumber}; depth")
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
    except InputError:
        raise
    except (LookupError, ValueError) as exc:   # unknown or multi-byte encoding declared
        raise InputError(f"cannot read the XML: {exc} (write the file as UTF-8)") from None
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
        if len(rows) + len(segs) > max_segments:
            check_limit("RIGIDFOLD_MAX_SEGMENTS", len(rows) + len(segs),
                        "straight stroke pieces in the drawing")
        rows.extend(segs)
        seg_rec.extend([k] * len(segs))

    from .limits import check_limit, limit

    max_segments = limit("RIGIDFOLD_MAX_SEGMENTS")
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
    from .limits import limit

    far = np.flatnonzero(np.abs(mm).max(axis=1, initial=0.0) > limit("RIGIDFOLD_MAX_COORD_MM"))
    if far.size:
        raise InputError(f"{elements[rec[far[0]]].describe()}: a coordinate reaches "
                         f"{np.abs(mm[far[0]]).max():.3g} mm, beyond the "
                         f"{limit('RIGIDFOLD_MAX_COORD_MM'):.3g} mm limit of a drawing "
                         "(check width, height and viewBox, or --unit-mm; raise it with "
                         "RIGIDFOLD_MAX_COORD_MM)")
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
    auto_snap = False
    from .planargraph import build_sheet, choose_snap, sheet_notes

    # a lossless file (every line with data-assignment, as rigidfold writes them) is
    # exact: no snapping beyond rounding, no gaps joined, no slivers merged
    lossless = all(_data_attributes(n)[0] is not None for n in st.elements)
    if tol.snap_rel is None:
        auto_snap = not lossless
        if lossless:
            snap_rel = EXACT_SNAP_REL
        else:
            snap_rel, chosen = choose_snap(seg)
            if chosen:
                warnings.append(chosen)
        tol = dataclasses.replace(tol, snap_rel=snap_rel)

    graph, result, joined = build_sheet(seg, rec, letters, np.array(st.angles), elements,
                                        tol, join_gaps=auto_snap, merge_slivers=not lossless)
    warnings.extend(graph.warnings)
    warnings.extend(joined)
    warnings.extend(result.warnings)
    svg_meta: dict = {"mm_per_user_unit": [scale[0], scale[1]], "snap_mm": graph.snap}
    meta = {"unit": "mm", "svg": svg_meta}
    if source is not None:
        meta["source"] = source
    # triangle sides that are no line of the drawing are the triangulation's J diagonals
    pattern = Pattern.from_faces(result.coords, result.faces, assignment=result.assignment,
                                 default_assignment="J", meta=meta)
    warnings.extend(sheet_notes(pattern))
    if warnings:
        # what the import did to the drawing travels with the pattern: FOLD files written
        # from it carry it (rigidfold:meta.svg.notes), and so do the results built on it
        svg_meta["notes"] = list(warnings)
    angles = np.zeros(pattern.n_edges)
    idx = edge_index(pattern.edges_vertices, result.assignment[0], pattern.n_vertices)
    angles[idx] = result.angles
    counts = dict(graph.counts)
    counts.update(result.counts)
    counts["elements"] = len(st.elements)
    for w in warnings:
        logger.info("%s: %s", source or "<svg>", w)
    return SvgImport(pattern, angles, tuple(warnings), source, scale, graph.snap, counts)
