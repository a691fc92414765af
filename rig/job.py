"""Validation of a G-code job and its sidecar before a port is opened (issue 13).

:func:`validate_job` reads ``JOB.gcode`` and, when present, the sidecar ``JOB.json``
written beside it by ``rigidfold gcode``, and refuses — with one
:class:`~rigidfold.errors.InputError` naming the file, the line and the problem — what
the streamer must never trust:

- a file larger than ``RIGIDFOLD_MAX_BYTES`` (see :mod:`rigidfold.limits`);
- a G-code word without a number (``G1 X``), or with a number that is not a finite
  decimal (``Xnan``, ``F1e309``), or a letter that is not a G-code word;
- a sidecar that is not a JSON object of the ``rigidfold-gcode-sidecar`` format, nests
  too deep, or whose ``header_lines`` and path line ranges are not integers inside the
  file, in order (``header_lines < first_line <= last_line`` of path 1, each path after
  the one before), numbered 1, 2, 3, ...

It does not open the port, parse the controller's answers or decide how to stream (that
is :mod:`rig.stream`); it only makes sure that what :func:`rig.stream.prepare_job` and the
time estimate then read is well formed.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from rigidfold.errors import InputError

__all__ = ["validate_job", "validate_gcode_text", "validate_sidecar"]

_COMMENT = re.compile(r"\([^)]*\)|;.*$")
_WORD = re.compile(r"([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))?")
_G_LETTERS = set("GMXYZFSPTNIJKRLHABCD")     # grbl's words (no E: 1e309 is refused)


def validate_gcode_text(text: str, source: str) -> int:
    """Check every line's words; the number of lines. See the module notes."""
    lines = text.splitlines()
    for i, raw in enumerate(lines, start=1):
        ln = _COMMENT.sub("", raw).strip()
        if not ln or ln.startswith("$") or ln == "%":
            continue
        rest = ln
        pos = 0
        squeezed = rest.replace(" ", "").replace("\t", "")
        if len(squeezed) > 80:
            continue                   # too long for grbl: prepare_job says so
        while pos < len(squeezed):
            m = _WORD.match(squeezed, pos)
            if m is None:
                raise InputError(f"line {i} ({_short(raw)}): {squeezed[pos]!r} does not "
                                 "start a G-code word (a letter and a number)", source)
            letter, number = m.group(1).upper(), m.group(2)
            if number is None:
                after = squeezed[m.end():m.end() + 8]
                raise InputError(f"line {i} ({_short(raw)}): the word {letter} has no "
                                 f"number" + (f" (found {after!r})" if after else ""), source)
            if letter not in _G_LETTERS:
                raise InputError(f"line {i} ({_short(raw)}): {letter} is not a G-code word",
                                 source)
            if not math.isfinite(float(number)) or abs(float(number)) > 1e9:
                raise InputError(f"line {i} ({_short(raw)}): {letter}{number} is out of "
                                 "range", source)
            pos = m.end()
    return len(lines)


def _short(line: str) -> str:
    line = line.strip()
    return line if len(line) <= 40 else line[:39] + "…"


def _int(v: Any, where: str, source: str) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise InputError(f"{where} must be an integer, got {json.dumps(v)[:40]}", source)
    return v


def validate_sidecar(side: Any, n_lines: int, source: str) -> None:
    """Check a parsed sidecar against a G-code file of ``n_lines`` lines."""
    from rigidfold.limits import check_json_depth

    check_json_depth(side, "the sidecar", source)
    if not isinstance(side, dict) or side.get("format") != "rigidfold-gcode-sidecar":
        raise InputError("not a rigidfold G-code sidecar (format is not "
                         "'rigidfold-gcode-sidecar')", source)
    header = _int(side.get("header_lines"), "header_lines", source)
    if not 0 <= header <= n_lines:
        raise InputError(f"header_lines = {header} is outside the G-code file's {n_lines} "
                         "lines", source)
    paths = side.get("paths")
    if not isinstance(paths, list):
        raise InputError("paths must be a list", source)
    prev_last = header
    for k, p in enumerate(paths):
        where = f"paths[{k}]"
        if not isinstance(p, dict):
            raise InputError(f"{where} must be an object", source)
        number = _int(p.get("path"), f"{where}.path", source)
        if number != k + 1:
            raise InputError(f"{where}.path = {number}, expected {k + 1} (paths numbered "
                             "1, 2, 3, ... in order)", source)
        first = _int(p.get("first_line"), f"{where}.first_line", source)
        last = _int(p.get("last_line"), f"{where}.last_line", source)
        if not prev_last < first <= last <= n_lines:
            raise InputError(f"path {number} runs from line {first} to {last}; expected "
                             f"{prev_last} < first <= last <= {n_lines} (inside the file, "
                             "after the header and the path before)", source)
        prev_last = last


def validate_job(path: str | Path) -> None:
    """Validate ``path`` (G-code) and its sidecar ``path.json`` if there is one.

    Raises
    ------
    InputError
        Named after the file at fault (see the module notes).
    """
    from rigidfold.limits import check_limit

    path = Path(path)
    source = str(path)
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    check_limit("RIGIDFOLD_MAX_BYTES", size, "bytes in the G-code file", source)
    try:
        text = path.read_bytes().decode("ascii")
    except IsADirectoryError:
        raise InputError("is a directory", source) from None
    except UnicodeDecodeError as exc:
        raise InputError(f"byte at offset {exc.start} is not ASCII (GRBL reads 7-bit ASCII "
                         "G-code)", source) from None
    n_lines = validate_gcode_text(text, source)
    side_path = path.with_suffix(".json")
    if not side_path.is_file():
        return
    side_source = str(side_path)
    check_limit("RIGIDFOLD_MAX_BYTES", side_path.stat().st_size // 100,
                "hundreds of bytes in the sidecar", side_source)
    try:
        side = json.loads(side_path.read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as exc:
        raise InputError(f"malformed sidecar: {exc}", side_source) from None
    except RecursionError:
        raise InputError("malformed sidecar: nested too deeply", side_source) from None
    validate_sidecar(side, n_lines, side_source)
