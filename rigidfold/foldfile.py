"""FOLD files: read (``file_spec`` 1.0 to 1.2) and write (``file_spec`` 1.2).

FOLD (https://github.com/edemaine/fold) is a JSON dictionary of parallel arrays named
``prefix_property``. Our core type :class:`~rigidfold.pattern.Pattern` already uses
FOLD's names, so reading and writing is mostly validation and renaming.

Reading
-------
:func:`read_fold` parses a file into a :class:`FoldDocument`: its frames (frame 0 is the
top level, frame ``k`` is ``file_frames[k - 1]``), each already resolved through
``frame_parent`` / ``frame_inherit``, with the standard array fields as numpy arrays
(ragged index lists padded with ``-1``, as in :mod:`rigidfold.topology`). Every standard
array field is checked: types, finiteness, row widths, lengths that must agree (all
``vertices_*``, all ``edges_*``, all ``faces_*``) and index ranges. Any problem raises
:class:`~rigidfold.errors.InputError` naming the field and the index, attributed to the
file. :func:`frame_to_pattern` turns one frame into a ``Pattern``; :func:`read_pattern`
does both.

Writing
-------
:func:`write_fold` writes a pattern as the top-level frame, optionally with further states
of the same sheet as ``file_frames`` that inherit everything from frame 0 except their
coordinates, fold angles, classes, attributes and title. Given a path, writing is atomic.

Decisions (the rest of the code base relies on these)
-----------------------------------------------------
- **Units.** ``meta["unit"]`` is ``frame_unit`` when the frame has one (any string is
  kept; FOLD's standard ones are :data:`FOLD_UNITS`), else ``rigidfold:meta["unit"]``,
  else ``"unit"`` — FOLD's "no physical meaning", which is what a file without
  ``frame_unit`` says. We never guess millimetres for a foreign file. Files we write always
  carry ``frame_unit`` (``meta["unit"]``, default ``"mm"``), so our own files round-trip.
- **Assignments.** Letters are upper-cased on reading (lower case is common in the
  wild). Edges of the faces that the file does not list get ``U``; the diagonals added
  when triangulating a polygon get ``J``; boundary edges are always ``B`` unless the file
  says ``C`` (as :meth:`Pattern.from_faces` does), whatever letter the file gives them.
  An interior edge assigned ``B`` and a file edge that is no side of any face are errors.
- **Polygons** are cut into a fan from their first vertex; every fan triangle inherits
  its polygon's ``rigidfold:faces_role``. A polygon whose fan folds over (not convex) or
  that has no area is an error. Warped polygons are accepted; their ``J`` diagonals then
  carry the small fold angle of the warp. Triangles are kept as they are.
- **Fold angles** are not part of a ``Pattern`` (they are derived from coordinates);
  :func:`frame_fold_angles_deg` reads ``edges_foldAngle`` (degrees, valley > 0), and the
  writer writes ``numpy.degrees(pattern.fold_angles)``.
- ``meta["source"]``: if the file's ``rigidfold:meta`` has no ``source``, the reader sets
  it to the file name; a ``source`` already in the file (e.g. the surface a pattern was
  generated from) is kept.
- Version 1.0 names ``edges_foldAngles`` / ``edges_lengths`` are read as the 1.1 names.
  A ``file_spec`` above 1.2 but below 2 is read with a logged warning; 2 or more, or
  below 1, is an error.
- In the arrays of a ``FoldDocument``, ``null`` (``edges_faces``, ``vertices_faces``,
  ``faces_faces``) and padding are both ``-1``; ``null`` in
  ``rigidfold:vertices_target`` is NaN.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
from dataclasses import dataclass, field
from itertools import chain
from types import MappingProxyType
from typing import IO, Any, Iterable, Mapping, Sequence

import numpy as np
from numpy.typing import NDArray

from . import geometry, topology
from .assignment import assigned_fold_angles, assigned_fold_angles_deg
from .atomic import write_text
from .errors import InputError
from .pattern import ASSIGNMENTS, ROLES, Pattern, edge_index

__all__ = [
    "FoldDocument",
    "read_fold",
    "frame_to_pattern",
    "frame_fold_angles_deg",
    "read_pattern",
    "write_fold",
    "FOLD_UNITS",
    "FILE_SPEC",
]

logger = logging.getLogger(__name__)

FILE_SPEC = 1.2
"""The ``file_spec`` version this module writes."""

FOLD_UNITS = ("unit", "in", "pt", "m", "cm", "mm", "um", "nm")
"""FOLD's standard values of ``frame_unit`` (``"unit"``: no physical meaning)."""

PathOrStream = str | os.PathLike | IO[str] | IO[bytes]

_LETTERS = " ".join(ASSIGNMENTS)
_INHERIT_SKIP = ("frame_parent", "frame_inherit")
# relative tolerance (against the polygon's squared size) for degenerate fan triangles
_FAN_EPS = 1e-12


# ---------------------------------------------------------------------------- fields
@dataclass(frozen=True)
class _Field:
    """How one standard array field is converted and checked."""

    group: str | None          # whose count its length must match: vertices/edges/faces
    kind: str                  # coords | index | target | order | float | angle | letter | role
    refers: str | None = None  # group its entries index into
    width: tuple[int, int | None] | None = None  # (min, max) entries per row; None = scalar
    nullable: bool = False


_FIELDS: dict[str, _Field] = {
    "vertices_coords": _Field("vertices", "coords", width=(2, 3)),
    "vertices_vertices": _Field("vertices", "index", "vertices", (0, None)),
    "vertices_edges": _Field("vertices", "index", "edges", (0, None)),
    "vertices_faces": _Field("vertices", "index", "faces", (0, None), nullable=True),
    "edges_vertices": _Field("edges", "index", "vertices", (2, 2)),
    "edges_faces": _Field("edges", "index", "faces", (0, None), nullable=True),
    "edges_assignment": _Field("edges", "letter"),
    "edges_foldAngle": _Field("edges", "angle"),
    "edges_length": _Field("edges", "float"),
    "faces_vertices": _Field("faces", "index", "vertices", (3, None)),
    "faces_edges": _Field("faces", "index", "edges", (0, None)),
    "faces_faces": _Field("faces", "index", "faces", (0, None), nullable=True),
    "faceOrders": _Field(None, "order", "faces", (3, 3)),
    "edgeOrders": _Field(None, "order", "edges", (3, 3)),
    "rigidfold:faces_role": _Field("faces", "role"),
    "rigidfold:vertices_target": _Field("vertices", "target", width=(3, 3), nullable=True),
}
_LEGACY = {"edges_foldAngles": "edges_foldAngle", "edges_lengths": "edges_length"}
_GROUP_PRIMARY = {"vertices": "vertices_coords", "edges": "edges_vertices",
                  "faces": "faces_vertices"}
_SINGULAR = {"vertices": "vertex", "edges": "edge", "faces": "face"}


def _jtype(x: Any) -> str:
    """JSON name of a parsed value's type, for messages."""
    return {dict: "an object", list: "an array", str: "a string", bool: "a boolean",
            int: "a number", float: "a number", type(None): "null"}.get(type(x), type(x).__name__)


def _show(x: Any, limit: int = 40) -> str:
    r = repr(x)
    return r if len(r) <= limit else r[: limit - 3] + "..."


def _readonly(a: NDArray) -> NDArray:
    a.setflags(write=False)
    return a


def _ragged_numbers(value: Any, name: str, width: tuple[int, int | None], nullable: bool,
                    what: str) -> tuple[NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
    """A JSON array of arrays of numbers as a padded float array.

    Returns ``(values, null, filled)``, all ``(R, K)``: the values (NaN where null or
    padding), where an entry was ``null``, and where an entry exists (not padding).
    """
    if not isinstance(value, list):
        raise InputError(f"{name} must be an array, got {_jtype(value)}")
    R = len(value)
    is_row = np.fromiter((type(r) is list for r in value), dtype=bool, count=R)
    if not is_row.all():
        i = int(np.flatnonzero(~is_row)[0])
        raise InputError(f"{name}[{i}] must be an array, got {_jtype(value[i])}")
    lengths = np.fromiter(map(len, value), dtype=np.int64, count=R)
    lo, hi = width
    bad = (lengths < lo) | ((lengths > hi) if hi is not None else False)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        expected = (f"{lo}" if lo == hi else f"{lo} or {hi}" if hi == lo + 1
                    else f"at least {lo}" if hi is None else f"{lo} to {hi}")
        raise InputError(f"{name}[{i}] has {lengths[i]} {what}, expected {expected}")
    K = int(max(lengths.max(initial=0), lo))
    filled = np.arange(K)[None, :] < lengths[:, None]
    flat = list(chain.from_iterable(value))
    allowed = {int, float, type(None)} if nullable else {int, float}
    if not set(map(type, flat)) <= allowed:  # locate the culprit only when there is one
        j = next(j for j, x in enumerate(flat) if type(x) not in allowed)
        r, c = np.argwhere(filled)[j]
        raise InputError(f"{name}[{r}][{c}] is {_show(flat[j])}, expected a number"
                         + (" or null" if nullable else ""))
    try:
        flat_values = np.array(flat, dtype=np.float64)  # null becomes NaN
    except OverflowError:
        raise InputError(f"{name} holds a number too large for a float") from None
    values = np.full((R, K), np.nan)
    values[filled] = flat_values
    null_padded = np.zeros((R, K), dtype=bool)
    if nullable:
        null_padded[filled] = np.fromiter((x is None for x in flat), dtype=bool,
                                          count=len(flat))
    return values, null_padded, filled


def _scalars(value: Any, name: str, kind: type) -> list:
    """Check a JSON array of scalars of one kind (``float`` means any number)."""
    if not isinstance(value, (list, tuple)):
        raise InputError(f"{name} must be an array, got {_jtype(value)}")
    value = list(value)
    allowed = {int, float} if kind is float else {kind}
    if not set(map(type, value)) <= allowed:
        i = next(i for i, x in enumerate(value) if type(x) not in allowed)
        expected = "a number" if kind is float else "a string"
        raise InputError(f"{name}[{i}] is {_show(value[i])}, expected {expected}")
    return value


def _check_finite(values: NDArray, skip: NDArray[np.bool_], name: str, raw: list) -> None:
    bad = ~np.isfinite(values) & ~skip
    if bad.any():
        r = int(np.argwhere(bad)[0][0])
        raise InputError(f"{name}[{r}] is not finite: {_show(raw[r])}")


def _convert_field(key: str, value: Any, name: str) -> NDArray:
    """Convert and check one standard array field on its own (no cross-field checks).

    ``value`` may already be a numpy array (a frame of a :class:`FoldDocument`); then only
    its dtype and rank are checked.
    """
    spec = _FIELDS[key]
    if isinstance(value, np.ndarray):
        kinds = {"coords": "f", "target": "f", "float": "f", "angle": "f",
                 "index": "i", "order": "i", "letter": "U", "role": "U"}
        ndim = 1 if spec.width is None else 2
        if value.dtype.kind != kinds[spec.kind] or value.ndim != ndim:
            raise InputError(f"{name} is a {value.dtype} array of rank {value.ndim}, "
                             f"not a FOLD {key} array")
        return value
    if spec.kind in ("coords", "target", "index", "order"):
        what = {"coords": "coordinates", "target": "coordinates"}.get(
            spec.kind, "vertices" if spec.refers == "vertices" else "entries")
        values, null, filled = _ragged_numbers(value, name, spec.width, spec.nullable, what)
        if spec.kind in ("coords", "target"):
            _check_finite(values, null | ~filled, name, value)
            out = np.where(filled, values, 0.0) if spec.kind == "coords" else values
            return _readonly(np.ascontiguousarray(out, dtype=np.float64))
        real = filled & ~null
        nonint = real & ~(np.isfinite(values) & (values == np.floor(values))
                          & (np.abs(values) < 2.0 ** 62))
        if spec.kind == "order":
            nonint |= real & (np.arange(values.shape[1]) < 2)[None, :] & (values < 0)
        else:
            nonint |= real & (values < 0)
        if nonint.any():
            r, c = np.argwhere(nonint)[0]
            expected = "a non-negative integer" + (" or null" if spec.nullable else "")
            raise InputError(f"{name}[{r}][{c}] is {_show(value[r][c])}, expected {expected}")
        out = np.where(real, values, -1.0).astype(np.int64)
        if spec.kind == "order":
            bad = ~np.isin(out[:, 2], (-1, 0, 1))
            if bad.any():
                r = int(np.flatnonzero(bad)[0])
                raise InputError(f"{name}[{r}][2] is {out[r, 2]}, expected -1, 0 or 1")
        if key == "edges_vertices":
            loop = np.flatnonzero(out[:, 0] == out[:, 1])
            if loop.size:
                e = int(loop[0])
                raise InputError(f"{name}[{e}] joins vertex {out[e, 0]} to itself")
        return _readonly(out)
    if spec.kind in ("float", "angle"):
        raw = _scalars(value, name, float)
        try:
            out = np.array(raw, dtype=np.float64)
        except OverflowError:
            raise InputError(f"{name} holds a number too large for a float") from None
        bad = ~np.isfinite(out)
        if spec.kind == "angle":
            bad |= np.abs(out) > 180.0
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            expected = "a number of degrees in [-180, 180]" if spec.kind == "angle" \
                else "a finite number"
            raise InputError(f"{name}[{i}] is {_show(raw[i])}, expected {expected}")
        return _readonly(out)
    raw = _scalars(value, name, str)
    if spec.kind == "letter":
        out = np.char.upper(np.array(raw, dtype="<U1" if not raw else None))
        bad = ~np.isin(out, ASSIGNMENTS)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise InputError(f"{name}[{i}] is {_show(raw[i])}, expected one of {_LETTERS}")
        return _readonly(out.astype("<U1"))
    out = np.array(raw, dtype="<U7" if not raw else None)
    bad = ~np.isin(out, ROLES)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise InputError(f"{name}[{i}] is {_show(raw[i])}, expected one of {', '.join(ROLES)}")
    return _readonly(out.astype("<U7"))


def _strings(value: Any, name: str) -> tuple[str, ...]:
    return tuple(_scalars(value, name, str))


def _convert_frame(raw: Mapping[str, Any], where: str) -> dict[str, Any]:
    """Convert the fields of one frame dictionary as it stands (before inheritance)."""
    out: dict[str, Any] = {}
    keys = list(raw.keys())
    for key in keys:
        value = raw[key]
        target = _LEGACY.get(key, key)
        if target != key and target in raw:
            continue  # the current name wins over the 1.0 name
        name = where + key
        if target in _FIELDS:
            out[target] = _convert_field(target, value, name)
        elif key in ("frame_classes", "frame_attributes"):
            out[key] = _strings(value, name)
        elif key == "frame_unit":
            if not isinstance(value, str):
                raise InputError(f"{name} is {_jtype(value)}, expected a string such as "
                                 f"{', '.join(map(repr, FOLD_UNITS))}")
            out[key] = value
        elif key == "rigidfold:meta":
            if not isinstance(value, Mapping):
                raise InputError(f"{name} is {_jtype(value)}, expected an object")
            out[key] = MappingProxyType(dict(value))
        else:
            out[key] = value
    return out


def _check_frame(frame: Mapping[str, Any], where: str) -> None:
    """Cross-field checks of a resolved frame: lengths agree, indices are in range."""
    counts: dict[str, tuple[int, str]] = {}
    for group, primary in _GROUP_PRIMARY.items():
        names = [k for k, s in _FIELDS.items() if s.group == group and k in frame]
        names.sort(key=lambda k: k != primary)
        for k in names:
            n = int(np.shape(frame[k])[0])
            if group not in counts:
                counts[group] = (n, k)
            elif n != counts[group][0]:
                m, first = counts[group]
                raise InputError(f"{where}{k} has {n} entries but {where}{first} has {m}")
    for k, spec in _FIELDS.items():
        if spec.refers is None or k not in frame or spec.refers not in counts:
            continue
        a = frame[k]
        if spec.kind == "order":
            a = a[:, :2]
        n = counts[spec.refers][0]
        over = np.argwhere(a >= n)
        if over.size:
            r, c = over[0]
            raise InputError(f"{where}{k}[{r}] refers to {_SINGULAR[spec.refers]} {a[r, c]} "
                             f"but there are {n} {spec.refers}")


def _check_file_spec(value: Any) -> None:
    spec = value
    if isinstance(value, str):
        try:
            spec = float(value)
        except ValueError:
            spec = None
    if type(spec) not in (int, float) or not np.isfinite(spec):
        raise InputError(f"file_spec is {_show(value)}, expected a version number such as 1.2")
    if spec < 1 or spec >= 2:
        raise InputError(f"file_spec is {_show(value)}; this reader understands FOLD 1.0 to "
                         f"{FILE_SPEC}")
    if spec > FILE_SPEC:
        logger.warning("file_spec %s is newer than %s; reading it as %s", value, FILE_SPEC,
                       FILE_SPEC)


def _resolve(raw_frames: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Resolve ``frame_parent`` / ``frame_inherit`` for converted frames (frame 0 first)."""
    n = len(raw_frames)
    parent = np.full(n, -1, dtype=np.int64)
    for k in range(1, n):
        fr = raw_frames[k]
        where = f"file_frames[{k - 1}]."
        if "frame_parent" in fr:
            p = fr["frame_parent"]
            if type(p) is not int:
                raise InputError(f"{where}frame_parent is {_show(p)}, expected a frame index")
            if not 0 <= p < n:
                raise InputError(f"{where}frame_parent is {p} but there are {n} frames")
            parent[k] = p
        if "frame_inherit" in fr and type(fr["frame_inherit"]) is not bool:
            raise InputError(f"{where}frame_inherit is {_show(fr['frame_inherit'])}, "
                             "expected true or false")
    resolved: list[dict[str, Any] | None] = [None] * n
    resolved[0] = raw_frames[0]
    for k in range(1, n):
        chain_: list[int] = []
        j = k
        while j >= 0 and resolved[j] is None:
            if j in chain_:
                loop = chain_[chain_.index(j):] + [j]
                raise InputError(f"file_frames[{j - 1}].frame_parent forms a cycle: frames "
                                 + " -> ".join(map(str, loop)))
            chain_.append(j)
            j = int(parent[j])
        for j in reversed(chain_):
            own = raw_frames[j]
            p = int(parent[j])
            if p >= 0 and own.get("frame_inherit") is True:
                base = {key: v for key, v in resolved[p].items()
                        if key not in _INHERIT_SKIP and not key.startswith("file_")}
                base.update(own)
                resolved[j] = base
            else:
                resolved[j] = own
    return resolved  # type: ignore[return-value]


# ---------------------------------------------------------------------------- document
@dataclass(frozen=True, eq=False)
class FoldDocument:
    """A parsed, validated FOLD file.

    Attributes
    ----------
    frames : tuple of Mapping
        ``frames[0]`` is the top level (without its ``file_*`` keys), ``frames[k]`` is
        ``file_frames[k - 1]``, each resolved through ``frame_parent`` /
        ``frame_inherit``. Standard array fields are read-only numpy arrays:
        ``vertices_coords`` (N, 2) or (N, 3) float64 (mixed rows padded with z = 0);
        index lists such as ``faces_vertices`` (F, K) int64 padded with -1 (``null`` is
        -1 too); ``edges_assignment`` (E,) ``<U1`` upper case; ``edges_foldAngle``
        (E,) float64 degrees; ``rigidfold:faces_role`` (F,) str;
        ``rigidfold:vertices_target`` (N, 3) float64, NaN for ``null``.
        ``frame_classes`` / ``frame_attributes`` are tuples of str; other fields are
        kept as parsed.
    metadata : Mapping
        The top-level ``file_*`` keys except ``file_frames``.
    source : str or None
        The file name, when read from a path or a named stream.
    """

    frames: tuple[Mapping[str, Any], ...]
    metadata: Mapping[str, Any] = field(default_factory=dict)
    source: str | None = None

    @property
    def n_frames(self) -> int:
        return len(self.frames)

    def frame_classes(self, i: int) -> tuple[str, ...]:
        """The ``frame_classes`` of frame ``i`` (after inheritance); ``()`` if none."""
        return tuple(self.frames[self.frame_index(i)].get("frame_classes", ()))

    def frame_index(self, selector: int | str | None = None) -> int:
        """Index of a frame: ``None`` is the top level, an int is itself, a str is the
        first frame whose ``frame_classes`` contains it (e.g. ``"creasePattern"``).

        Raises
        ------
        InputError
            If there is no such frame.
        """
        if selector is None:
            return 0
        if isinstance(selector, str):
            for k, fr in enumerate(self.frames):
                if selector in fr.get("frame_classes", ()):
                    return k
            have = [list(fr.get("frame_classes", ())) for fr in self.frames]
            raise InputError(f"no frame has class {selector!r} (the frames' classes are "
                             f"{have})", self.source)
        if isinstance(selector, (int, np.integer)) and not isinstance(selector, bool):
            if 0 <= selector < self.n_frames:
                return int(selector)
            raise InputError(f"frame {selector} does not exist: there are {self.n_frames} "
                             "frames", self.source)
        raise InputError(f"a frame is chosen by index, class name or None, not "
                         f"{_show(selector)}", self.source)

    def frame(self, selector: int | str | None = None) -> Mapping[str, Any]:
        """The resolved frame chosen as in :meth:`frame_index`."""
        return self.frames[self.frame_index(selector)]


def read_source(stream_or_path: PathOrStream) -> tuple[str | bytes, str | None]:
    """The whole content of a path or readable stream, and its name (None if unknown).

    A file that cannot be read raises :class:`InputError` naming it (so the CLI exits 2).
    """
    if hasattr(stream_or_path, "read"):
        name = getattr(stream_or_path, "name", None)
        return stream_or_path.read(), (name if isinstance(name, str) else None)
    source = os.fspath(stream_or_path)
    try:
        with open(source, "rb") as fh:
            return fh.read(), source
    except OSError as exc:
        raise InputError(f"cannot read the file: {exc.strerror or exc}", source) from None


def read_fold(stream_or_path: PathOrStream) -> FoldDocument:
    """Read and validate a FOLD file (``file_spec`` 1.0 to 1.2).

    Parameters
    ----------
    stream_or_path
        A path, or a text or binary stream (UTF-8).

    Returns
    -------
    FoldDocument
        Frames resolved through inheritance, arrays as described there.

    Raises
    ------
    InputError
        For an unreadable or empty file, text that is not JSON, a top level that is not an
        object, and any malformed standard field (the message names the field, the frame
        and the index, e.g. ``file_frames[0].faces_vertices[3] refers to vertex 12 but
        there are 10 vertices``), attributed to the file.

    Examples
    --------
    >>> import io
    >>> doc = read_fold(io.StringIO('{"vertices_coords": [[0, 0], [1, 0], [0, 1]],'
    ...                             ' "faces_vertices": [[0, 1, 2]]}'))
    >>> doc.frames[0]["faces_vertices"].tolist()
    [[0, 1, 2]]
    """
    data, source = read_source(stream_or_path)
    try:
        return _parse(data, source)
    except InputError as exc:
        raise (exc.at(source) if source else exc) from None


def _parse(data: str | bytes, source: str | None) -> FoldDocument:
    from .limits import check_json_depth, check_limit

    check_limit("RIGIDFOLD_MAX_BYTES", len(data), "bytes in the file")
    if isinstance(data, bytes):
        try:
            data = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise InputError(f"not UTF-8 text: {exc}") from None
    if data.startswith("\ufeff"):
        data = data[1:]
    if not data.strip():
        raise InputError("empty file")
    try:
        top = json.loads(data)
    except json.JSONDecodeError as exc:
        raise InputError(f"not JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") \
            from None
    except RecursionError:
        raise InputError("not JSON: nested too deeply") from None
    check_json_depth(top, "the JSON")
    if not isinstance(top, dict):
        raise InputError(f"the top level is {_jtype(top)}, expected a JSON object "
                         "(a FOLD file is a dictionary of fields)")
    if "file_spec" in top:
        _check_file_spec(top["file_spec"])
    extra = top.get("file_frames", [])
    if not isinstance(extra, list):
        raise InputError(f"file_frames is {_jtype(extra)}, expected an array of objects")
    for i, fr in enumerate(extra):
        if not isinstance(fr, dict):
            raise InputError(f"file_frames[{i}] is {_jtype(fr)}, expected an object")
    from .limits import check_limit

    for i, fr in enumerate([top] + extra):
        where = "" if i == 0 else f"file_frames[{i - 1}]."
        for key, name in (("vertices_coords", "RIGIDFOLD_MAX_VERTICES"),
                          ("faces_vertices", "RIGIDFOLD_MAX_FACES")):
            if isinstance(fr.get(key), list):
                check_limit(name, len(fr[key]), f"{where}{key} entries")
    key_frame = {k: v for k, v in top.items() if not k.startswith("file_")}
    raw = [_convert_frame(key_frame, "")]
    raw += [_convert_frame(fr, f"file_frames[{i}].") for i, fr in enumerate(extra)]
    frames = _resolve(raw)
    for k, fr in enumerate(frames):
        _check_frame(fr, "" if k == 0 else f"file_frames[{k - 1}].")
    _check_other_numbers(top)
    metadata = {k: v for k, v in top.items() if k.startswith("file_") and k != "file_frames"}
    return FoldDocument(tuple(MappingProxyType(fr) for fr in frames),
                        MappingProxyType(metadata), source)


def _check_other_numbers(top: Mapping[str, Any]) -> None:
    """NaN or infinity anywhere outside the standard arrays (metadata, ``rigidfold:meta``,
    other tools' fields) is an error naming its key path: JSON has no such numbers, and
    they would reach every file written from this one. The standard arrays have their own
    checks, which name the field and the index."""
    stack: list[tuple[str, Any]] = []
    for i, fr in enumerate([top] + list(top.get("file_frames", []))):
        where = "" if i == 0 else f"file_frames[{i - 1}]."
        stack += [(where + k, v) for k, v in fr.items()
                  if k not in _FIELDS and k != "file_frames"]
    while stack:
        path, value = stack.pop()
        if isinstance(value, float) and not math.isfinite(value):
            raise InputError(f"{path} is {value}, not a finite number (JSON has no NaN or "
                             "infinity; write null for a missing value)")
        if isinstance(value, dict):
            stack += [(f"{path}.{k}", v) for k, v in value.items()]
        elif isinstance(value, list):
            stack += [(f"{path}[{j}]", v) for j, v in enumerate(value)]


# ---------------------------------------------------------------------------- to Pattern
def _prepare(frame: Mapping[str, Any]) -> dict[str, Any]:
    fr = _convert_frame(frame, "")
    _check_frame(fr, "")
    return fr


def _fan(faces: NDArray[np.int64]) -> tuple[NDArray[np.int64], NDArray[np.int64],
                                            NDArray[np.bool_]]:
    """Fan triangles of padded polygons from their first vertex.

    Returns ``(triangles (T, 3), face of each triangle (T,), is_diagonal (T,))`` where
    ``is_diagonal[t]`` marks a triangle whose side ``(tri[t, 0], tri[t, 2])`` is a new
    diagonal (every fan triangle except the last of each polygon). Triangles of one
    polygon are consecutive, in order around it.
    """
    F = faces.shape[0]
    deg = (faces >= 0).sum(axis=1)
    n_tri = deg - 2
    tri_face = np.repeat(np.arange(F, dtype=np.int64), n_tri)
    start = np.concatenate([[0], np.cumsum(n_tri)[:-1]]).astype(np.int64)
    k = np.arange(tri_face.size, dtype=np.int64) - start[tri_face] + 1
    tri = np.stack([faces[tri_face, 0], faces[tri_face, k], faces[tri_face, k + 1]], axis=1)
    return tri, tri_face, k < n_tri[tri_face]


def frame_to_pattern(frame: Mapping[str, Any], source: str | None = None) -> Pattern:
    """Build a :class:`Pattern` from one FOLD frame.

    Parameters
    ----------
    frame : Mapping
        A resolved frame of a :class:`FoldDocument`, or a raw FOLD frame dictionary
        (JSON lists), which is checked first. Uses ``vertices_coords`` (2D gets z = 0),
        ``faces_vertices``, ``edges_vertices`` + ``edges_assignment``, ``frame_unit``,
        ``rigidfold:faces_role``, ``rigidfold:vertices_target``, ``rigidfold:meta``.
    source : str, optional
        File name, for error messages and ``meta["source"]`` (see the module notes).

    Returns
    -------
    Pattern
        Triangles kept, polygons cut into fans from their first vertex whose diagonals
        are ``J``; edge letters from the file (boundary edges ``B`` unless ``C``,
        unlisted interior edges ``U``); ``meta["unit"]`` from ``frame_unit`` (default
        ``"unit"``).

    Raises
    ------
    InputError
        No coordinates or faces; a non-manifold or inconsistently oriented mesh (naming
        the file's faces); a polygon that is not convex (``face k is not convex and must be
        triangulated``) or has no area; a fan diagonal that is already an edge; a file
        edge that is no side of any face, listed twice, or assigned ``B`` inside;
        ``edges_assignment`` without ``edges_vertices``.
    """
    try:
        return _frame_to_pattern(frame, source)
    except InputError as exc:
        raise (exc.at(source) if source else exc) from None


def _frame_to_pattern(frame: Mapping[str, Any], source: str | None) -> Pattern:
    fr = _prepare(frame)
    for key in ("vertices_coords", "faces_vertices"):
        if key not in fr:
            raise InputError(f"the frame has no {key}; a pattern needs vertex coordinates "
                             "and faces")
    X = fr["vertices_coords"]
    if X.shape[1] == 2:
        X = np.hstack([X, np.zeros((X.shape[0], 1))])
    N = X.shape[0]
    faces = fr["faces_vertices"]
    if faces.shape[0] == 0:
        raise InputError("faces_vertices is empty; a pattern needs at least one face")
    he = topology.half_edges(faces, N, name="faces_vertices")  # errors name file faces
    tri, tri_face, is_diag = _fan(faces)
    deg = (faces >= 0).sum(axis=1)
    poly = deg > 3
    if poly.any():
        _check_fans(X, faces, deg, tri, tri_face)
    diag = tri[is_diag][:, [0, 2]]
    poly_ev = he.edges_vertices
    if diag.size:
        clash = edge_index(poly_ev, diag, N) >= 0
        key = np.minimum(diag[:, 0], diag[:, 1]) * N + np.maximum(diag[:, 0], diag[:, 1])
        _, first, cnt = np.unique(key, return_index=True, return_counts=True)
        twice = np.zeros(key.size, dtype=bool)
        twice[first[cnt > 1]] = True
        bad = np.flatnonzero(clash | twice)
        if bad.size:
            t = int(bad[0])
            f = int(tri_face[is_diag][t])
            raise InputError(f"faces_vertices[{f}]: the fan diagonal {diag[t].tolist()} of "
                             f"face {f} is already an edge of the mesh; triangulate face {f} "
                             "in the file")
    pairs = [diag]
    letters = [np.full(diag.shape[0], "J", dtype="<U1")]
    if "edges_vertices" in fr:
        fev = fr["edges_vertices"]
        idx = edge_index(poly_ev, fev, N)
        missing = np.flatnonzero(idx < 0)
        if missing.size:
            e = int(missing[0])
            raise InputError(f"edges_vertices[{e}] = {fev[e].tolist()} is not a side of any "
                             "face")
        order = np.argsort(idx, kind="stable")
        dup = np.flatnonzero(idx[order][1:] == idx[order][:-1])
        if dup.size:
            e0, e = int(order[dup[0]]), int(order[dup[0] + 1])
            raise InputError(f"edges_vertices[{e}] = {fev[e].tolist()} repeats "
                             f"edges_vertices[{e0}]")
        if "edges_assignment" in fr:
            asg = fr["edges_assignment"]
            inner = he.edges_halfedges[idx, 1] >= 0
            wrong = np.flatnonzero(inner & (asg == "B"))
            if wrong.size:
                e = int(wrong[0])
                raise InputError(f"edges_assignment[{e}] is 'B' but edge {fev[e].tolist()} "
                                 "has faces on both sides")
            pairs.append(fev)
            letters.append(asg)
    elif "edges_assignment" in fr:
        raise InputError("edges_assignment is given without edges_vertices")
    roles = None
    if "rigidfold:faces_role" in fr:
        roles = fr["rigidfold:faces_role"][tri_face]
    target = fr.get("rigidfold:vertices_target")
    meta = copy.deepcopy(dict(fr.get("rigidfold:meta", {})))  # no aliasing between reads
    meta["unit"] = fr.get("frame_unit", meta.get("unit", "unit"))
    if source is not None:
        meta.setdefault("source", source)
    return Pattern.from_faces(X, tri, assignment=(np.concatenate(pairs),
                                                  np.concatenate(letters)),
                              default_assignment="U", faces_role=roles,
                              vertices_target=target, meta=meta)


def _check_fans(X: NDArray, faces: NDArray, deg: NDArray, tri: NDArray,
                tri_face: NDArray) -> None:
    """Every fan triangle of a polygon must turn like the polygon (Newell normal)."""
    normal, area = geometry.polygon_normals(X, faces)
    safe = np.where(faces >= 0, faces, faces[:, :1])
    size2 = ((X[safe] - X[faces[:, 0]][:, None, :]) ** 2).sum(axis=2).max(axis=1)
    flat = (deg > 3) & (area <= _FAN_EPS * size2)
    if flat.any():
        f = int(np.flatnonzero(flat)[0])
        raise InputError(f"faces_vertices[{f}]: face {f} has no area and cannot be "
                         "triangulated")
    p = X[tri]
    twice_area = np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]),
                           normal[tri_face])
    bad = (deg[tri_face] > 3) & ~(twice_area > _FAN_EPS * size2[tri_face])
    if bad.any():
        t = int(np.flatnonzero(bad)[0])
        f = int(tri_face[t])
        raise InputError(f"faces_vertices[{f}]: face {f} is not convex and must be "
                         f"triangulated (its fan triangle {tri[t].tolist()} from the first "
                         "vertex turns against the face's normal)")


def frame_fold_angles_deg(frame: Mapping[str, Any],
                          pattern: Pattern | None = None) -> NDArray[np.float64] | None:
    """The frame's ``edges_foldAngle`` in degrees (valley > 0), or None if it has none.

    Parameters
    ----------
    frame : Mapping
        A frame of a :class:`FoldDocument` (or a raw frame dictionary).
    pattern : Pattern, optional
        The pattern built from this frame. If given, the angles are mapped onto its
        edges: shape ``(pattern.n_edges,)``, NaN for an edge the file does not list (such
        as a fan diagonal). Otherwise shape ``(E_file,)`` in the file's edge order.
    """
    fr = _prepare(frame)
    if "edges_foldAngle" not in fr:
        return None
    angles = np.array(fr["edges_foldAngle"], dtype=np.float64)
    if pattern is None:
        return angles
    if "edges_vertices" not in fr:
        raise InputError("edges_foldAngle is given without edges_vertices")
    idx = edge_index(pattern.edges_vertices, fr["edges_vertices"], pattern.n_vertices)
    missing = np.flatnonzero(idx < 0)
    if missing.size:
        e = int(missing[0])
        raise InputError(f"edges_vertices[{e}] = {fr['edges_vertices'][e].tolist()} is not "
                         "an edge of the pattern")
    out = np.full(pattern.n_edges, np.nan)
    out[idx] = angles
    return out


def read_pattern(stream_or_path: PathOrStream, frame: int | str | None = None) -> Pattern:
    """Read one frame of a FOLD file as a :class:`Pattern`.

    Parameters
    ----------
    stream_or_path
        As for :func:`read_fold`.
    frame : int, str or None
        ``None`` (default) the top level; an index; or a frame class such as
        ``"foldedForm"`` or ``"creasePattern"`` (the first frame having it).
    """
    doc = read_fold(stream_or_path)
    return frame_to_pattern(doc.frame(frame), source=doc.source)


# ---------------------------------------------------------------------------- writing
def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Mapping):
        return dict(o)
    raise TypeError(f"Object of type {type(o).__name__} is not JSON serializable")


def _dumps(value: Any) -> str:
    return json.dumps(value, ensure_ascii=False, allow_nan=False, default=_json_default,
                      separators=(", ", ": "))


# fields written one row per line
_ROW_FIELDS = frozenset({"vertices_coords", "faces_vertices", "edges_vertices", "edges_faces",
                         "rigidfold:vertices_target"})


def _encode_frame(d: Mapping[str, Any], level: int) -> str:
    pad = "  " * (level + 1)
    lines = []
    for key, value in d.items():
        if key in _ROW_FIELDS and value:
            # rows of numbers and nulls only, so "], [" occurs only between rows
            rows = _dumps(value)[1:-1].replace("], [", "],\n" + pad + "  [")
            text = "[\n" + pad + "  " + rows + "\n" + pad + "]"
        elif key == "file_frames" and value:
            text = "[\n" + ",\n".join(pad + "  " + _encode_frame(fr, level + 2)
                                      for fr in value) + "\n" + pad + "]"
        else:
            text = _dumps(value)
        lines.append(f"{pad}{_dumps(key)}: {text}")
    return "{\n" + ",\n".join(lines) + "\n" + "  " * level + "}"


def _classes(value: str | Iterable[str], name: str) -> list[str]:
    out = [value] if isinstance(value, str) else list(value)
    bad = [c for c in out if not isinstance(c, str)]
    if bad:
        raise InputError(f"{name} must be strings, got {_show(bad[0])}")
    return out


def _coords_out(X: NDArray[np.float64], classes: list[str]) -> list:
    """3D rows, or 2D rows for a flat crease pattern."""
    if "creasePattern" in classes and not np.any(X[:, 2]):
        return X[:, :2].tolist()
    return X.tolist()


def _attributes(X: NDArray[np.float64], pattern: Pattern) -> list[str]:
    attrs = ["2D" if not np.any(X[:, 2]) else "3D", "manifold", "orientable"]
    if (pattern.edges_assignment == "J").any():
        attrs.append("joins")
    if (pattern.edges_assignment == "C").any():
        attrs.append("cuts")
    return attrs


def _state(state: Any, pattern: Pattern, i: int) -> tuple[NDArray, NDArray]:
    """Coordinates (N, 3) and fold angles (E,) radians of an extra frame."""
    name = f"frames[{i}]"
    if isinstance(state, Pattern):
        if state.faces_vertices.shape != pattern.faces_vertices.shape or \
                not np.array_equal(state.faces_vertices, pattern.faces_vertices):
            raise InputError(f"{name} is a pattern with other faces than the one written; "
                             "frames must be states of the same sheet")
        return state.vertices_coords, state.fold_angles
    X = np.asarray(state, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] != pattern.n_vertices or X.shape[1] not in (2, 3):
        raise InputError(f"{name} has coordinates of shape {X.shape}, expected "
                         f"({pattern.n_vertices}, 3) or ({pattern.n_vertices}, 2)")
    if X.shape[1] == 2:
        X = np.hstack([X, np.zeros((X.shape[0], 1))])
    return X, geometry.fold_angles(X, pattern.faces_vertices, pattern.edges_vertices,
                                   pattern.edges_faces)


def _check_finite_coords(X: NDArray, name: str) -> None:
    bad = np.flatnonzero(~np.isfinite(X).all(axis=1))
    if bad.size:
        raise InputError(f"{name}[{bad[0]}] is not finite: {X[bad[0]].tolist()}")


def _fold_dict(pattern: Pattern, *, frames: Sequence[tuple[Any, Any, str | None]] = (),
                  frame_classes: str | Iterable[str] = ("foldedForm",),
                  title: str | None = None, creator: str = "rigidfold",
                  fold_angles_deg: Any = None) -> dict[str, Any]:
    """The FOLD dictionary :func:`write_fold` writes (JSON-native values only)."""
    classes = _classes(frame_classes, "frame_classes")
    if fold_angles_deg is None:
        angles = np.degrees(assigned_fold_angles(pattern.fold_angles,
                                                 pattern.edges_assignment))
    else:
        angles = np.asarray(fold_angles_deg, dtype=np.float64)
        if angles.shape != (pattern.n_edges,):
            raise InputError(f"fold_angles_deg has shape {angles.shape}, expected "
                             f"({pattern.n_edges},): one angle per edge")
        bad = np.flatnonzero(~np.isfinite(angles) | (np.abs(angles) > 180.0))
        if bad.size:
            raise InputError(f"fold_angles_deg[{bad[0]}] is {angles[bad[0]]}: a fold angle "
                             "is a finite number of degrees in [-180, 180]")
        angles = assigned_fold_angles_deg(angles, pattern.edges_assignment)
    X = np.asarray(pattern.vertices_coords, dtype=np.float64)
    _check_finite_coords(X, "vertices_coords")
    doc: dict[str, Any] = {"file_spec": FILE_SPEC, "file_creator": str(creator),
                           "file_classes": ["singleModel"]}
    if title is not None:
        doc["file_title"] = str(title)
    T = np.asarray(pattern.vertices_target, dtype=np.float64)
    bad = np.flatnonzero((np.isinf(T)).any(axis=1))
    if bad.size:
        raise InputError(f"vertices_target[{bad[0]}] is infinite: {T[bad[0]].tolist()} "
                         "(NaN marks a vertex without a target)")
    target = T.astype(object)
    target[np.isnan(T)] = None
    meta = dict(pattern.meta)
    try:
        meta = json.loads(_dumps(meta))
    except (TypeError, ValueError) as exc:
        raise InputError(f"pattern.meta cannot be written as JSON: {exc}") from None
    doc.update({
        "frame_classes": classes,
        "frame_attributes": _attributes(X, pattern),
        "frame_unit": str(pattern.meta.get("unit", "mm")),
        "vertices_coords": _coords_out(X, classes),
        "faces_vertices": pattern.faces_vertices.tolist(),
        "edges_vertices": pattern.edges_vertices.tolist(),
        "edges_faces": [r if r[1] >= 0 else r[:1] for r in pattern.edges_faces.tolist()],
        "edges_assignment": pattern.edges_assignment.tolist(),
        "edges_foldAngle": angles.tolist(),
        "rigidfold:faces_role": pattern.faces_role.tolist(),
        "rigidfold:vertices_target": target.tolist(),
        "rigidfold:meta": meta,
    })
    extra = []
    for i, item in enumerate(frames):
        if not isinstance(item, (tuple, list)) or len(item) != 3:
            raise InputError(f"frames[{i}] must be (coords or Pattern, classes, title), got "
                             f"{_show(item)}")
        state, state_classes, state_title = item
        Xs, rho = _state(state, pattern, i)
        _check_finite_coords(Xs, f"frames[{i}].vertices_coords")
        cls = _classes(state_classes, f"frames[{i}] classes")
        entry: dict[str, Any] = {"frame_parent": 0, "frame_inherit": True,
                                 "frame_classes": cls,
                                 "frame_attributes": _attributes(Xs, pattern)}
        if state_title is not None:
            entry["frame_title"] = str(state_title)
        entry["vertices_coords"] = _coords_out(Xs, cls)
        entry["edges_foldAngle"] = np.degrees(
            assigned_fold_angles(rho, pattern.edges_assignment)).tolist()
        extra.append(entry)
    if extra:
        doc["file_frames"] = extra
    return doc


def write_fold(stream_or_path: PathOrStream, pattern: Pattern, *,
               frames: Sequence[tuple[Any, Any, str | None]] = (),
               frame_classes: str | Iterable[str] = ("foldedForm",),
               title: str | None = None, creator: str = "rigidfold",
               fold_angles_deg: Any = None) -> None:
    """Write a pattern (and further states of it) as a FOLD 1.2 file.

    Parameters
    ----------
    stream_or_path
        A path (written atomically: a temporary file in the same directory, then
        ``os.replace``; on any failure no file is left and an existing file is untouched)
        or a text or binary stream (nothing is written if the document cannot be built).
    pattern : Pattern
        The top-level frame: ``vertices_coords`` (3D, or 2D for a flat frame whose classes
        include ``"creasePattern"``), ``faces_vertices``, ``edges_vertices``,
        ``edges_faces`` (``[f]`` on the boundary), ``edges_assignment``,
        ``edges_foldAngle`` (``numpy.degrees(pattern.fold_angles)``, valley > 0, unless
        ``fold_angles_deg`` is given), ``frame_unit`` (``meta["unit"]``, default ``"mm"``), ``rigidfold:faces_role``,
        ``rigidfold:vertices_target`` (``null`` where NaN), ``rigidfold:meta``.
    frames : sequence of (coords or Pattern, classes, title)
        Further states of the same sheet: (N, 3) or (N, 2) coordinates, or a Pattern
        with the same faces. Each becomes a ``file_frames`` entry with ``frame_parent``
        0 and ``frame_inherit`` true holding only ``vertices_coords``,
        ``edges_foldAngle``, ``frame_classes``, ``frame_attributes`` and ``frame_title``
        (omitted when None).
    frame_classes : str or iterable of str
        Of the top-level frame.
    title : str, optional
        ``file_title``.
    creator : str
        ``file_creator``.
    fold_angles_deg : (E,) float, optional
        The top level's ``edges_foldAngle`` instead of the pattern's own: a flat crease
        pattern's *target* angles (an imported SVG's, or the folded form's).

    Raises
    ------
    InputError
        Non-finite coordinates, ``meta`` that is not JSON (e.g. an arbitrary object or a
        NaN), a frame of another shape or topology.

    Notes
    -----
    Floats are written with ``repr`` (shortest round-trip form), so reading the file back
    gives bit-identical arrays. ``frame_attributes`` is ``"2D"`` or ``"3D"`` followed by
    ``"manifold"``, ``"orientable"`` and, when present, ``"joins"`` / ``"cuts"``.

    Examples
    --------
    >>> import io
    >>> p = Pattern.from_faces([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]])
    >>> buf = io.StringIO()
    >>> write_fold(buf, p)
    >>> q = read_pattern(io.StringIO(buf.getvalue()))
    >>> bool(np.array_equal(q.vertices_coords, p.vertices_coords))
    True
    """
    text = _encode_frame(_fold_dict(pattern, frames=frames, frame_classes=frame_classes,
                                       title=title, creator=creator,
                                       fold_angles_deg=fold_angles_deg), 0) + "\n"
    write_text(stream_or_path, text)


