"""Files a maker cuts and folds from: the crease pattern (FOLD frame, DXF, PDF) and the
folded form (OBJ, GLB, STL) — DESIGN.md "Files", issue 4.

Every writer takes a path and writes it **atomically** (:mod:`rigidfold.atomic`): the file
is built under a hidden temporary name in the same directory, flushed to disk and renamed
over the target with :func:`os.replace`; on any failure the temporary file is removed and
an existing target is left untouched.

Crease-pattern files
--------------------
:func:`write_design_fold`
    The design as one FOLD file: top level the folded form (``["foldedForm"]``),
    ``file_frames[0]`` the crease pattern (``["creasePattern"]``, 2D coordinates,
    ``frame_inherit``), then the initial estimate (``["foldedForm",
    "rigidfold:initialEstimate"]``) when given.
:func:`write_dxf`
    DXF R2010 through ezdxf, one ``LINE`` per edge, in millimetres (``$INSUNITS`` 4,
    ``$MEASUREMENT`` 1), one layer per kind of line, colour by layer:

    ==========  ==========  ====  =================================================
    layer       letters     ACI   why
    ==========  ==========  ====  =================================================
    MOUNTAIN    M           1     red: score / fold away from you
    VALLEY      V           5     blue: score / fold towards you
    BORDER      B           7     white/black: cut out the sheet
    CUT         C           3     green: cut through (slits inside the sheet)
    UNASSIGNED  U, F        6     magenta: a crease whose sense the pattern does not give
                                  (U), or that is unfolded in this state (F); written so
                                  that no crease is lost, on its own layer so that a
                                  maker decides
    FACET       J           2     yellow, only with ``facets=True``, layer turned off and
                                  not plotted: triangulation edges inside a rigid panel
                                  are not creases, and laser software that imports every
                                  visible layer must not score them
    ==========  ==========  ====  =================================================

    Layers that would be empty are still declared (a laser job template can rely on the
    five names), except FACET without ``facets``. Entities use ``BYLAYER`` colour and the
    ``CONTINUOUS`` line type. y is up, as in the pattern, so the sheet is seen from the
    front and mountain/valley keep their sense.
:func:`write_pdf`
    A 1:1 drawing through matplotlib's PDF backend, y up (seen from the front), with a
    scale bar of a round length (1-2-5 series, in mm) and a legend of the line styles of
    the letters present. Two layouts:

    - ``page="sheet"`` (default): **one page the size of the sheet** plus margins, for a
      plotter or print shop. Page width ``max(W, FOOTER_WIDTH_MM) + 2 margin``, height
      ``H + 2 margin + FOOTER_MM`` (``W x H`` the sheet's bounding box in mm; the
      legend band of ``FOOTER_MM`` lies below the sheet).
    - ``page="a4"`` / ``"letter"``: the sheet **tiled** on as few pages as possible
      (portrait or landscape, whichever needs fewer), each with the same margins and
      legend band, a grey frame around its window and its position ("tile 2 of 6, row 1,
      column 2"). Trim each page on its frame and butt the pages together; windows abut
      exactly, without overlap.

    Print at 100 % / "actual size"; the scale bar checks it.

Folded-form files
-----------------
:func:`export_mesh` writes OBJ, GLB, STL (or PLY) through trimesh, format from the suffix,
vertex order and faces kept (``process=False``). OBJ, STL and PLY are in the pattern's
unit (STL has none; the 3D-printing convention is mm). **GLB is in metres**, as glTF 2.0
requires, converted from the pattern's length unit (a pattern with no physical unit,
``"unit"``, is written as it is). GLB and STL store float32 coordinates (their formats).

Units
-----
Patterns carry ``meta["unit"]`` (``"mm"`` for ours; FOLD's ``frame_unit``: ``in``, ``pt``,
``m``, ``cm``, ``mm``, ``um``, ``nm`` or ``unit``). DXF and PDF are in millimetres, the
factor from :data:`MM_PER_UNIT`. A pattern whose unit is not a length (``unit``, as in
FOLD files from many tools, or any other name) needs an explicit ``scale_mm``
(millimetres per pattern unit): without it the writers raise
:class:`~rigidfold.errors.InputError` saying so. For a length unit ``scale_mm`` may be
given but must agree with it (as :func:`rigidfold.svgwrite.write_svg`'s ``unit_scale``): a
crease pattern is drawn at 1:1, never silently rescaled.

The ``rigidfold develop`` and ``rigidfold export`` commands around these writers are in
:mod:`rigidfold.cli.design` and :mod:`rigidfold.cli.files`.
"""

from __future__ import annotations

import io
import math
import os
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
from numpy.typing import NDArray

from .atomic import atomic_path, write_bytes_atomic
from .errors import InputError
from .pattern import Pattern

__all__ = [
    "MM_PER_UNIT", "DXF_LAYERS", "PDF_STYLES", "FOOTER_MM", "FOOTER_WIDTH_MM", "PAGE_SIZES_MM",
    "mm_per_unit", "pattern_in_mm", "crease_segments", "write_design_fold", "write_dxf", "write_pdf",
    "pdf_layout", "export_mesh", "MESH_FORMATS",
]

FloatArray = NDArray[np.float64]

MM_PER_UNIT: Mapping[str, float] = MappingProxyType({
    "mm": 1.0, "cm": 10.0, "m": 1000.0, "um": 1e-3, "nm": 1e-6, "in": 25.4,
    "pt": 25.4 / 72.0})
"""Millimetres per length unit a pattern's ``meta["unit"]`` (FOLD's ``frame_unit``) may
name; ``"unit"`` is absent: it has no physical length. The one table: the SVG writer and
the command line's lengths (``--thickness 0.02in``) read it too."""

DXF_LAYERS: Mapping[str, tuple[str, int]] = {
    "M": ("MOUNTAIN", 1), "V": ("VALLEY", 5), "B": ("BORDER", 7), "C": ("CUT", 3),
    "U": ("UNASSIGNED", 6), "F": ("UNASSIGNED", 6), "J": ("FACET", 2)}
"""Layer name and AutoCAD colour index of each assignment letter."""

PDF_STYLES: Mapping[str, dict[str, Any]] = {
    "B": {"label": "border (B): cut out", "color": "#000000", "linestyle": "solid",
          "linewidth": 0.8},
    "C": {"label": "cut (C)", "color": "#00a000", "linestyle": "solid", "linewidth": 0.8},
    "M": {"label": "mountain (M)", "color": "#ff0000", "linestyle": (0, (6, 2, 1, 2)),
          "linewidth": 0.5},
    "V": {"label": "valley (V)", "color": "#0000ff", "linestyle": (0, (4, 2)),
          "linewidth": 0.5},
    "U": {"label": "unassigned (U/F)", "color": "#ff00ff", "linestyle": (0, (1, 1.5)),
          "linewidth": 0.5},
    "J": {"label": "facet (J): do not crease", "color": "#b0b0b0",
          "linestyle": (0, (1, 3)), "linewidth": 0.3},
}
"""Line style of each letter in the PDF (``F`` is drawn as ``U``). Mountain dash-dot and
valley dashed follow the origami diagram convention, so they stay apart in grey print."""

PAGE_SIZES_MM: Mapping[str, tuple[float, float]] = {"a4": (210.0, 297.0),
                                                    "letter": (215.9, 279.4)}
"""Portrait paper sizes for the tiled PDF layout."""

FOOTER_MM = 28.0
"""Height of the legend band below the sheet on every PDF page (mm)."""

FOOTER_WIDTH_MM = 70.0
"""Smallest drawing width of a PDF page, so that the legend band fits (mm)."""

MAX_PAGE_MM = 5080.0
"""Largest PDF page side (200 in, the limit of Acrobat and most viewers)."""

MESH_FORMATS = ("obj", "glb", "stl", "ply")

_PT_PER_MM = 72.0 / 25.4


# ============================================================================ units, lines
def mm_per_unit(pattern: Pattern, scale_mm: float | None = None) -> float:
    """Millimetres per unit of ``pattern``.

    Raises
    ------
    InputError
        ``scale_mm`` not a positive finite number or contradicting a length unit; no
        ``scale_mm`` and a unit that is not a length (``"unit"`` or an unknown name).

    >>> p = Pattern.from_faces([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], meta={"unit": "cm"})
    >>> q = Pattern.from_faces([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], meta={"unit": "unit"})
    >>> mm_per_unit(p), mm_per_unit(p, 10), mm_per_unit(q, 2.5)
    (10.0, 10.0, 2.5)
    """
    unit = str(pattern.meta.get("unit", "mm"))
    if scale_mm is not None:
        s = float(scale_mm)
        if not (math.isfinite(s) and s > 0):
            raise InputError(f"scale_mm must be a positive number of millimetres per "
                             f"pattern unit, got {scale_mm!r}")
        if unit in MM_PER_UNIT and not math.isclose(s, MM_PER_UNIT[unit], rel_tol=1e-12):
            raise InputError(f"scale_mm = {s!r} mm per unit contradicts the pattern's unit "
                             f"{unit!r} ({MM_PER_UNIT[unit]!r} mm): a crease pattern is "
                             "drawn at 1:1; leave the scale out")
        return s
    if unit not in MM_PER_UNIT:
        raise InputError(f"the pattern's unit is {unit!r}, which is not a length, so its "
                         "size in millimetres is unknown: give the scale explicitly "
                         "(scale_mm=..., on the command line --scale-mm MM, millimetres "
                         "per pattern unit)")
    return MM_PER_UNIT[unit]


def pattern_in_mm(pattern: Pattern, scale_mm: float | None = None) -> Pattern:
    """``pattern`` with its coordinates (and targets) in millimetres, ``meta["unit"]``
    ``"mm"``; ``pattern`` itself when it already is in mm.

    The scale is :func:`mm_per_unit` (the pattern's length unit, or ``scale_mm`` for a
    unitless one), so that the simulation sizes a sheet exactly as the G-code cuts it.

    Raises
    ------
    InputError
        As :func:`mm_per_unit`: a unit that is not a length and no ``scale_mm``, or a
        ``scale_mm`` that contradicts the pattern's length unit.

    >>> p = Pattern.from_faces([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], meta={"unit": "in"})
    >>> q = pattern_in_mm(p)
    >>> q.vertices_coords[1].tolist(), q.meta["unit"], pattern_in_mm(q) is q
    ([25.4, 0.0, 0.0], 'mm', True)
    """
    s = mm_per_unit(pattern, scale_mm)
    if s == 1.0 and str(pattern.meta.get("unit", "mm")) == "mm":
        return pattern
    return pattern.replace(vertices_coords=np.asarray(pattern.vertices_coords) * s,
                           vertices_target=np.asarray(pattern.vertices_target) * s,
                           meta={**pattern.meta, "unit": "mm"})


def _check_flat(pattern: Pattern, what: str) -> None:
    X = np.asarray(pattern.vertices_coords)
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"vertices_coords[{bad[0]}] is not finite: {X[bad[0]].tolist()}")
    size = float(np.ptp(X[:, :2], axis=0).max()) if X.shape[0] else 0.0
    z = float(np.abs(X[:, 2]).max()) if X.shape[0] else 0.0
    if z > 1e-9 * max(size, 1e-300):
        raise InputError(f"the {what} must be a flat crease pattern (z = 0) but its z "
                         f"reaches {z:.3g}: develop the folded form first "
                         "(rigidfold.develop.develop, or `rigidfold develop`)")


def crease_segments(pattern: Pattern, *, scale_mm: float | None = None,
                    facets: bool = False) -> dict[str, FloatArray]:
    """The pattern's edges as segments in mm, grouped by letter.

    Parameters
    ----------
    pattern : Pattern
        A flat crease pattern (z = 0).
    scale_mm : float, optional
        Millimetres per pattern unit (see :func:`mm_per_unit`).
    facets : bool
        Include ``J`` edges (left out by default: they are not creases).

    Returns
    -------
    dict
        Letter -> ``(K, 2, 2)`` float64 segments ``[[x0, y0], [x1, y1]]`` in mm, in edge
        order, for the letters present (``F`` edges are listed under ``U``).

    >>> p = Pattern.from_faces([[0, 0], [1, 0], [1, 1], [0, 1]], [[0, 1, 2], [0, 2, 3]],
    ...                        assignment={(0, 2): "V"}, meta={"unit": "cm"})
    >>> {k: v.shape for k, v in crease_segments(p).items()}
    {'B': (4, 2, 2), 'V': (1, 2, 2)}
    >>> crease_segments(p)["V"].tolist()
    [[[10.0, 10.0], [0.0, 0.0]]]
    """
    _check_flat(pattern, "pattern")
    s = mm_per_unit(pattern, scale_mm)
    X = np.asarray(pattern.vertices_coords)[:, :2] * s
    seg = X[pattern.edges_vertices]
    letters = np.where(pattern.edges_assignment == "F", "U", pattern.edges_assignment)
    out: dict[str, FloatArray] = {}
    for letter in ("B", "C", "M", "V", "U", "J"):
        if letter == "J" and not facets:
            continue
        k = letters == letter
        if k.any():
            out[letter] = seg[k]
    return out


# ============================================================================ FOLD
def write_design_fold(path: str | os.PathLike, folded: Pattern, crease_pattern: Pattern,
                      initial: Pattern | None = None, *, title: str | None = None) -> None:
    """Write a design as one FOLD file: folded form, crease pattern, initial estimate.

    Parameters
    ----------
    path : str or PathLike
        Written atomically (:func:`rigidfold.foldfile.write_fold`).
    folded : Pattern
        The folded form: the top level, ``frame_classes ["foldedForm"]``, with its
        ``edges_foldAngle`` and ``meta``.
    crease_pattern : Pattern
        The same sheet flat (same faces, z = 0), e.g. ``develop(folded).pattern``:
        ``file_frames[0]`` with ``frame_classes ["creasePattern"]``, 2D
        ``vertices_coords``, ``frame_parent`` 0 and ``frame_inherit`` true (its
        ``edges_foldAngle`` are those of the flat state, all 0).
    initial : Pattern, optional
        The initial estimate (same faces): ``file_frames[1]``, ``["foldedForm",
        "rigidfold:initialEstimate"]``.
    title : str, optional
        ``file_title``.

    Raises
    ------
    InputError
        The crease pattern is not flat or not the same sheet (other faces).
    """
    from .foldfile import write_fold

    _check_flat(crease_pattern, "crease pattern")
    frames: list[tuple[Any, Any, str | None]] = [
        (crease_pattern, ("creasePattern",), "crease pattern (flat development)")]
    if initial is not None:
        frames.append((initial, ("foldedForm", "rigidfold:initialEstimate"),
                       "initial estimate (before solving)"))
    write_fold(path, folded, frames=frames, frame_classes=("foldedForm",), title=title)


# ============================================================================ DXF
def write_dxf(path: str | os.PathLike, crease_pattern: Pattern, *,
              scale_mm: float | None = None, facets: bool = False) -> None:
    """Write a flat crease pattern as DXF for laser and cutting software.

    Parameters
    ----------
    path : str or PathLike
        Written atomically.
    crease_pattern : Pattern
        Flat (z = 0), in a length unit or with ``scale_mm``.
    scale_mm : float, optional
        Millimetres per pattern unit (default from ``meta["unit"]``).
    facets : bool
        Also write ``J`` edges on the FACET layer (off, not plotted).

    Notes
    -----
    Layers and colours: :data:`DXF_LAYERS` and the module docstring. One ``LINE`` per
    edge, in the pattern's edge order within each layer, coordinates in mm.
    """
    import ezdxf

    segments = crease_segments(crease_pattern, scale_mm=scale_mm, facets=facets)
    doc = ezdxf.new("R2010", setup=False, units=4)   # 4: millimetres
    doc.header["$INSUNITS"] = 4
    doc.header["$MEASUREMENT"] = 1                   # metric
    for letter in ("M", "V", "B", "C", "U"):
        name, colour = DXF_LAYERS[letter]
        if name not in doc.layers:
            doc.layers.add(name, color=colour)
    if facets:
        layer = doc.layers.add(DXF_LAYERS["J"][0], color=DXF_LAYERS["J"][1])
        layer.off()
        layer.dxf.plot = 0
    msp = doc.modelspace()
    # The LINE entities are written as ezdxf writes them (the same tags, handles from the
    # document's own generator, owned by the model space) but as text, spliced into the
    # ENTITIES section: ezdxf's per-entity export took a minute for a 100k design's
    # 330k lines. Read back by ezdxf, they are ordinary model-space LINEs.
    owner = msp.block_record_handle
    handles = doc.entitydb.handles
    lines: list[str] = []
    for letter, seg in segments.items():
        layer = DXF_LAYERS[letter][0]
        head = f"330\n{owner}\n100\nAcDbEntity\n  8\n{layer}\n100\nAcDbLine\n 10\n"
        for (x0, y0), (x1, y1) in seg.tolist():
            lines.append(f"  0\nLINE\n  5\n{handles.next()}\n{head}{x0}\n 20\n{y0}\n 30\n"
                         f"0.0\n 11\n{x1}\n 21\n{y1}\n 31\n0.0\n")
    if segments:
        allpts = np.concatenate([s.reshape(-1, 2) for s in segments.values()])
        lo, hi = allpts.min(axis=0), allpts.max(axis=0)
        doc.header["$EXTMIN"] = (float(lo[0]), float(lo[1]), 0.0)
        doc.header["$EXTMAX"] = (float(hi[0]), float(hi[1]), 0.0)
        doc.set_modelspace_vport(height=float(hi[1] - lo[1]) * 1.1 or 1.0,
                                 center=(float(lo[0] + hi[0]) / 2, float(lo[1] + hi[1]) / 2))
    buf = io.StringIO()
    doc.write(buf)
    text = buf.getvalue()
    start = text.index("\nENTITIES\n")
    end = text.index("  0\nENDSEC\n", start)
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding=doc.output_encoding, newline="") as f:
            f.write(text[:end])
            f.writelines(lines)
            f.write(text[end:])


# ============================================================================ PDF
def _round_length(limit: float) -> float:
    """Largest 1-2-5 x 10^k length <= ``limit`` (at least 1)."""
    best = 1.0
    k = 0
    while True:
        for m in (1.0, 2.0, 5.0):
            v = m * 10.0 ** k
            if v > limit:
                return best
            best = v
        k += 1


def pdf_layout(sheet_mm: tuple[float, float], *, page: str = "sheet",
               margin_mm: float = 10.0) -> dict[str, Any]:
    """Page size and tiling of :func:`write_pdf` for a sheet of ``W x H`` mm.

    Returns
    -------
    dict
        ``page_mm`` (width, height) of every page, ``window_mm`` (width, height) of the
        part of the sheet one page shows, ``rows``, ``columns`` (tiles; 1 x 1 for
        ``"sheet"``) and ``scale_bar_mm``.

    >>> pdf_layout((100.0, 50.0))["page_mm"]
    (120.0, 98.0)
    >>> t = pdf_layout((300.0, 400.0), page="a4")
    >>> t["rows"], t["columns"], t["page_mm"]
    (2, 2, (210.0, 297.0))
    """
    W, H = (float(v) for v in sheet_mm)
    m = float(margin_mm)
    if not (math.isfinite(m) and m >= 0):
        raise InputError(f"the PDF margin must be a length >= 0 mm, got {margin_mm!r}")
    if page == "sheet":
        pw = max(W, FOOTER_WIDTH_MM) + 2 * m
        ph = H + 2 * m + FOOTER_MM
        if max(pw, ph) > MAX_PAGE_MM:
            raise InputError(f"a {pw:.0f} x {ph:.0f} mm page is larger than PDF viewers "
                             f"accept ({MAX_PAGE_MM:.0f} mm = 200 in): tile the sheet on "
                             "paper instead (page='a4' or 'letter'; --page a4)")
        layout = {"page_mm": (pw, ph), "window_mm": (W, H), "rows": 1, "columns": 1}
    elif page in PAGE_SIZES_MM:
        best = None
        a, b = PAGE_SIZES_MM[page]
        for pw, ph in ((a, b), (b, a)):
            ww, wh = pw - 2 * m, ph - 2 * m - FOOTER_MM
            if ww <= 0 or wh <= 0:
                raise InputError(f"a margin of {m} mm leaves no room on a {page} page")
            cols = max(1, math.ceil(W / ww - 1e-9))
            rows = max(1, math.ceil(H / wh - 1e-9))
            if best is None or rows * cols < best["rows"] * best["columns"]:
                best = {"page_mm": (pw, ph), "window_mm": (ww, wh), "rows": rows,
                        "columns": cols}
        layout = best
    else:
        raise InputError(f"page must be 'sheet', {', '.join(map(repr, PAGE_SIZES_MM))}; "
                         f"got {page!r}")
    pw = layout["page_mm"][0]
    layout["scale_bar_mm"] = _round_length(max(1.0, min(0.4 * (pw - 2 * m), 500.0)))
    return layout


def write_pdf(path: str | os.PathLike, crease_pattern: Pattern, *,
              scale_mm: float | None = None, page: str = "sheet", margin_mm: float = 10.0,
              facets: bool = False, title: str | None = None) -> dict[str, Any]:
    """Write a flat crease pattern as a PDF that prints at 1:1.

    Parameters
    ----------
    path : str or PathLike
        Written atomically.
    crease_pattern : Pattern
        Flat (z = 0), in a length unit or with ``scale_mm``.
    scale_mm : float, optional
        Millimetres per pattern unit (default from ``meta["unit"]``).
    page : {"sheet", "a4", "letter"}
        One page of the sheet's size plus margins, or tiles on paper of that size (see
        the module docstring and :func:`pdf_layout`).
    margin_mm : float
        Margin on every side (mm); the legend band adds :data:`FOOTER_MM` at the bottom.
    facets : bool
        Also draw ``J`` edges (light grey dots).
    title : str, optional
        Printed in the legend band and stored as the PDF title.

    Returns
    -------
    dict
        The layout (:func:`pdf_layout`) plus ``pages`` and ``sheet_mm``.
    """
    from matplotlib.backends.backend_pdf import PdfPages
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    segments = crease_segments(crease_pattern, scale_mm=scale_mm, facets=facets)
    pts = np.concatenate([s.reshape(-1, 2) for s in segments.values()])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    W, H = (float(v) for v in hi - lo)
    layout = pdf_layout((W, H), page=page, margin_mm=margin_mm)
    m = float(margin_mm)
    pw, ph = layout["page_mm"]
    ww, wh = layout["window_mm"]
    rows, cols = layout["rows"], layout["columns"]
    counts = {k: int(v.shape[0]) for k, v in segments.items()}
    n_pages = rows * cols
    info = {"Title": title or "crease pattern", "Creator": "rigidfold",
            "CreationDate": None}

    with atomic_path(path) as tmp:
        with PdfPages(tmp, metadata=info) as pdf:
            for r in range(rows):
                for c in range(cols):
                    fig = Figure(figsize=(pw / 25.4, ph / 25.4))
                    if page == "sheet":
                        # centre the sheet when the page is widened for the legend
                        x0 = float(lo[0]) - (pw - 2 * m - W) / 2
                        y0 = float(lo[1])
                    else:
                        x0 = float(lo[0]) + c * ww
                        y0 = float(hi[1]) - (r + 1) * wh     # row 1 at the top
                    ax = fig.add_axes((m / pw, (m + FOOTER_MM) / ph,
                                       (pw - 2 * m) / pw, wh / ph))
                    ax.set_xlim(x0, x0 + (pw - 2 * m))
                    ax.set_ylim(y0, y0 + wh)
                    ax.set_axis_off()
                    for letter, seg in segments.items():
                        # add_artist, not add_patch: the limits are set, and add_patch's
                        # data-limit update walks every segment in Python (20 of 31 s
                        # for a 10k design's crease pattern)
                        ax.add_artist(_segments_patch(seg, PDF_STYLES[letter],
                                                      clip_on=(page != "sheet")))
                    if page != "sheet":
                        ax.add_patch(Rectangle((x0, y0), ww, wh, fill=False, lw=0.3,
                                               edgecolor="#999999", clip_on=False))
                    where = None if n_pages == 1 else \
                        f"tile {r * cols + c + 1} of {n_pages}: row {r + 1}, column {c + 1}"
                    _draw_footer(fig, (pw, ph), m, layout["scale_bar_mm"], counts, title,
                                 (W, H), where)
                    pdf.savefig(fig)
    return {**layout, "pages": n_pages, "sheet_mm": (W, H)}


def _segments_patch(seg: FloatArray, style: Mapping[str, Any], *, clip_on: bool) -> Any:
    """All segments of one letter as ONE path of ``moveto``/``lineto`` pairs, stroked
    once: PDF restarts the dash pattern at every subpath, so it draws what one line per
    segment draws, but the file has one path object per letter instead of one per edge
    (a ``LineCollection`` of 330k segments took most of a 100k design's PDF time).
    Matplotlib's path simplification is switched off: it could merge nearly collinear
    creases."""
    from matplotlib.patches import PathPatch
    from matplotlib.path import Path as MplPath

    verts = np.asarray(seg, dtype=np.float64).reshape(-1, 2)
    codes = np.tile(np.array([MplPath.MOVETO, MplPath.LINETO], dtype=MplPath.code_type),
                    len(seg))
    path = MplPath(verts, codes)
    path.should_simplify = False
    return PathPatch(path, fill=False, edgecolor=style["color"],
                     linestyle=style["linestyle"], linewidth=style["linewidth"],
                     capstyle="round", clip_on=clip_on)


def _draw_footer(fig: Any, page_mm: tuple[float, float], m: float, bar_mm: float,
                 counts: Mapping[str, int], title: str | None, sheet: tuple[float, float],
                 where: str | None) -> None:
    """Scale bar, legend and captions in the band below the drawing (mm coordinates)."""
    from matplotlib.lines import Line2D

    pw, ph = page_mm
    ax = fig.add_axes((0.0, 0.0, 1.0, (m + FOOTER_MM) / ph))
    ax.set_xlim(0.0, pw)
    ax.set_ylim(0.0, m + FOOTER_MM)
    ax.set_axis_off()
    top = m + FOOTER_MM - 4.0                            # first text line (mm)
    caption = (title + ": " if title else "") + \
        f"sheet {sheet[0]:.1f} × {sheet[1]:.1f} mm, scale 1:1 — print at 100 % (actual size)"
    if where:
        caption += f"; {where}"
    ax.text(m, top, caption, fontsize=6.5, va="center", ha="left")
    y_bar = top - 6.0
    ax.add_line(Line2D([m, m + bar_mm], [y_bar, y_bar], color="black", lw=1.2,
                       solid_capstyle="butt"))
    for x in (m, m + bar_mm):
        ax.add_line(Line2D([x, x], [y_bar - 1.2, y_bar + 1.2], color="black", lw=0.6))
    label = f"{bar_mm:g} mm" if bar_mm < 1000 else f"{bar_mm / 1000:g} m"
    ax.text(m + bar_mm + 2.0, y_bar, label, fontsize=6.5, va="center", ha="left")
    # legend: two columns of 35 mm
    entries = [k for k in ("M", "V", "B", "C", "U", "J") if k in counts]
    for i, letter in enumerate(entries):
        st = PDF_STYLES[letter]
        col, row = i % 2, i // 2
        x = m + col * 36.0
        y = y_bar - 6.0 - 4.5 * row
        ax.add_line(Line2D([x, x + 8.0], [y, y], color=st["color"],
                           linestyle=st["linestyle"], lw=max(st["linewidth"], 0.6)))
        ax.text(x + 9.5, y, f"{st['label']} ×{counts[letter]}", fontsize=5.5, va="center",
                ha="left")


# ============================================================================ meshes
def export_mesh(pattern: Pattern, path: str | os.PathLike, *,
                file_type: str | None = None) -> None:
    """Write the folded form as a triangle mesh through trimesh.

    Parameters
    ----------
    pattern : Pattern
        Any state of the sheet (the folded form, usually).
    path : str or PathLike
        Written atomically; the format is ``file_type`` or the suffix.
    file_type : {"obj", "glb", "stl", "ply"}, optional

    Notes
    -----
    Vertices and faces are kept in order and unmerged (``process=False``); OBJ/STL/PLY
    in the pattern's unit, GLB in metres (module docstring); STL is a triangle soup.

    Raises
    ------
    InputError
        An unknown format, or non-finite coordinates.
    """
    import trimesh

    kind = (file_type or Path(path).suffix.lstrip(".")).lower()
    if kind not in MESH_FORMATS:
        raise InputError(f"{os.fspath(path)}: cannot tell the mesh format; use a suffix "
                         f"{', '.join('.' + f for f in MESH_FORMATS)}")
    X = np.asarray(pattern.vertices_coords, dtype=np.float64)
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"vertices_coords[{bad[0]}] is not finite: {X[bad[0]].tolist()}")
    if kind == "glb":
        unit = str(pattern.meta.get("unit", "mm"))
        if unit in MM_PER_UNIT:
            X = X * (MM_PER_UNIT[unit] / 1000.0)
    mesh = trimesh.Trimesh(X, np.asarray(pattern.faces_vertices), process=False)
    options = {"digits": 15, "include_normals": False} if kind == "obj" else {}
    data = mesh.export(file_type=kind, **options)
    write_bytes_atomic(path, data.encode("utf-8") if isinstance(data, str) else data)


# ============================================================================ crease patterns
def crease_pattern_of(doc: Any, folded: Pattern, source: str) -> tuple[Pattern, Any]:
    """The file's crease pattern frame, the folded frame itself if flat, or its
    development (returned second, else None)."""
    from .develop import develop
    from .foldfile import frame_to_pattern

    for k in range(doc.n_frames):
        if "creasePattern" in doc.frame_classes(k):
            return frame_to_pattern(doc.frames[k], source=doc.source), None
    if not np.any(folded.vertices_coords[:, 2]):
        return folded, None
    try:
        dev = develop(folded)
    except InputError as err:
        raise err.at(source) from None
    return dev.pattern, dev


def flat_noise_zeroed(angles_deg: NDArray, letters: NDArray) -> FloatArray:
    """Fold angles (degrees) read in the range of their assignment
    (:func:`rigidfold.assignment.assigned_fold_angles`): a crease folded by less than
    1e-6° against its M/V assignment gets 0 (rounding around flat; the SVG writer
    refuses sign mismatches) and one measured through 180° (a mountain at +180°) gets
    the assignment's ±180°."""
    from .assignment import assigned_fold_angles_deg

    return assigned_fold_angles_deg(angles_deg, letters, zero_tol_deg=1e-6)
