"""G-code from a job: pure text, no I/O (issue 6, item 3).

Program layout (every line ASCII, < 80 characters, no comments, one command group each)::

    G21                     header: mm, absolute; laser: M4 S0 (dynamic power, off)
    G90
    M4 S0                   (laser only)
    --- per path, self-contained so that a job can resume at any path ---
    G0 X.. Y.. S0           laser: travel, laser off (G0 is off in laser mode anyway)
    M4                      laser: dynamic power mode re-armed
    G1 X.. Y.. F.. S..      first cutting move carries feed and power
    G1 X.. Y..              ...; a dash gap is ``G1 X.. Y.. S0`` and the next dash
                            ``G1 X.. Y.. S..`` (motion stays continuous)
    --- scorer: G0 Z{safe}, G0 X.. Y.., G1 Z{depth} F{plunge}, G1 X.. Y.. F.., and a
        dash gap lifts (G0 Z{safe}, G0 X.. Y.., G1 Z{depth} F{plunge}) ---
    M5 S0 / G0 Z{safe}      trailer, then M2

Each pass of a path starts again with its own travel move to the path's start.
Resuming at path *k* means sending the header, then the lines from
``Program.path_lines[k][0]``; :meth:`Program.sidecar` gives that mapping as JSON-ready data.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from rigidfold.errors import InputError

from .profiles import Operation, Profile
from .toolpath import Job, ToolPath

__all__ = ["Program", "gcode_program", "job_sidecar", "gcode_lines", "parse_gcode", "estimate_time",
           "line_times", "MAX_LINE"]

MAX_DASHES = 200_000
"""Dashes of one path at most (each is two G-code lines)."""

MAX_LINE = 79
"""Longest line emitted (grbl accepts 80 characters after stripping)."""


def _num(v: float) -> str:
    if not math.isfinite(v):   # the writer's promise: never a NaN or an infinity on the wire
        raise InputError(f"refusing to write the non-finite number {v!r} into G-code (a "
                         "profile value or option is not finite)")
    s = f"{v:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _xy(p: np.ndarray) -> str:
    return f"X{_num(float(p[0]))} Y{_num(float(p[1]))}"


@dataclass(frozen=True)
class Program:
    """Emitted G-code and its sidecar.

    lines : the program, without line endings. path_lines : per job path, the
    (first, last) 0-based line index of its block. header_lines : how many lines precede
    the first path (to send before resuming).
    """

    lines: tuple[str, ...]
    path_lines: tuple[tuple[int, int], ...]
    header_lines: int
    paths: tuple[ToolPath, ...]

    def path_of_line(self, line: int) -> int | None:
        """The job path index of 0-based ``line`` (None for header and trailer)."""
        for k, (a, b) in enumerate(self.path_lines):
            if a <= line <= b:
                return k
        return None

    def sidecar(self) -> dict[str, Any]:
        """JSON-ready mapping: 1-based line ranges -> path number (1-based, the number
        ``rigidfold stream --resume-from-path`` takes), letter, crease edges."""
        return {"format": "rigidfold-gcode-sidecar", "version": 1,
                "header_lines": self.header_lines,
                "paths": [{"path": k + 1, "letter": p.letter, "first_line": a + 1,
                           "last_line": b + 1, "edges": list(p.edges),
                           "kind": p.kind}
                          for k, ((a, b), p) in enumerate(zip(self.path_lines, self.paths))]}


def _dash_pieces(P: np.ndarray, dash: tuple[float, float] | None) -> list[tuple[np.ndarray, bool]]:
    """Split polyline P into consecutive (end point, tool on) moves by the dash pattern."""
    if dash is None:
        return [(q, True) for q in P[1:]]
    on, off = dash
    period = on + off
    total = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum())
    if total / period > MAX_DASHES:
        raise InputError(f"a {total:.1f} mm path with dashes of {on:g} + {off:g} mm would "
                         f"need {total / period:,.0f} dashes, more than the limit of "
                         f"{MAX_DASHES:,} (use longer dashes)")
    out: list[tuple[np.ndarray, bool]] = []
    s = 0.0                                         # arc length at the current point
    for a, b in zip(P[:-1], P[1:]):
        L = float(np.linalg.norm(b - a))
        t = 0.0
        while t < L - 1e-9:
            phase = math.fmod(s, period)
            state_on = phase < on - 1e-9
            left = (on - phase) if state_on else (period - phase)
            step = min(left, L - t)
            t += step
            s += step
            q = a + (b - a) * (t / L)
            out.append((q, state_on))
    return out


def _path_block(p: ToolPath, op: Operation, profile: Profile) -> list[str]:
    lines: list[str] = []
    feed = _num(op.feed_mm_min)
    for _ in range(op.passes):
        if profile.laser:
            power = _num(float(op.power))
            lines += [f"G0 {_xy(p.start)} S0", "M4"]
            first, prev_on = True, False
            for q, on in _dash_pieces(p.points, op.dash):
                words = [f"G1 {_xy(q)}"]
                if first:
                    words.append(f"F{feed}")
                if on != prev_on or first:
                    words.append(f"S{power}" if on else "S0")
                lines.append(" ".join(words))
                first, prev_on = False, on
        else:
            safe = _num(float(profile.safe_z_mm))
            z = _num(float(op.z_mm))
            plunge = _num(float(profile.plunge_feed_mm_min))
            lines += [f"G0 Z{safe}", f"G0 {_xy(p.start)}", f"G1 Z{z} F{plunge}"]
            first = True
            for q, on in _dash_pieces(p.points, op.dash):
                if on:
                    lines.append(f"G1 {_xy(q)} F{feed}" if first else f"G1 {_xy(q)}")
                    first = False
                else:
                    lines += [f"G0 Z{safe}", f"G0 {_xy(q)}", f"G1 Z{z} F{plunge}"]
                    first = True
            lines.append(f"G0 Z{safe}")
    return lines


def gcode_program(job: Job, profile: Profile) -> Program:
    """The G-code of ``job`` on ``profile`` with its sidecar (see the module docstring).

    Raises
    ------
    InputError
        A path whose letter has no operation in ``profile``.
    """
    lines = ["G21", "G90"] + (["M4 S0"] if profile.laser else [f"G0 Z{_num(profile.safe_z_mm)}"])
    header = len(lines)
    ranges = []
    for k, p in enumerate(job.paths):
        op = profile.ops.get(p.letter)
        if op is None:
            raise InputError(f"job path {k} is {p.letter!r} but machine {profile.name} "
                             f"has no operation for it")
        a = len(lines)
        lines += _path_block(p, op, profile)
        ranges.append((a, len(lines) - 1))
    lines += (["M5 S0"] if profile.laser else []) + ["M2"]
    for i, ln in enumerate(lines):          # a bug guard: the emitter's own promise
        if len(ln) > MAX_LINE or not ln.isascii():
            raise InputError(f"G-code line {i + 1} is {len(ln)} characters or not ASCII: {ln!r}")
    _check_on_bed(lines, profile)
    return Program(tuple(lines), tuple(ranges), header, job.paths)


_WORDS = re.compile(r"([A-Za-z])\s*([-+]?(?:\d+\.?\d*|\.\d+))")
_XY_WORD = re.compile(r"\b([XY])(-?[\d.]+)")


def job_sidecar(program: Program, job: Job, profile: Profile, *, source: str,
                vertex_relief_mm: float, sheet_size_mm: Iterable[float]) -> dict[str, Any]:
    """The sidecar ``rigidfold gcode`` and ``pipeline`` write beside a job: the line
    ranges (:meth:`Program.sidecar`) and what the job is: machine, ``source``, travel
    before and after ordering, the time estimate, dropped creases, relief holes, the
    G-code's line count, path count, tool length per letter (mm) and the sheet's size
    (mm). One definition, so that a report reads the same keys from either."""
    lengths: dict[str, float] = {}
    for p in job.paths:
        P = np.asarray(p.points, dtype=float)
        L = float(np.linalg.norm(np.diff(P, axis=0), axis=1).sum()) if len(P) > 1 else 0.0
        key = p.letter if p.kind == "crease" else p.kind
        lengths[key] = lengths.get(key, 0.0) + L
    side = program.sidecar()
    side.update({"machine": profile.name, "source": source, "laser": profile.laser,
                 "travel_before_mm": job.travel_before_mm,
                 "travel_after_mm": job.travel_after_mm,
                 "estimated_seconds": estimate_time(program.lines, profile),
                 "dropped_creases": job.dropped, "vertex_relief_mm": vertex_relief_mm,
                 "relief_holes": sum(p.kind == "relief" for p in job.paths),
                 "lines": len(program.lines), "path_count": len(job.paths),
                 "tool_length_mm": lengths,
                 "sheet_size_mm": [float(v) for v in sheet_size_mm]})
    return side


def _check_on_bed(lines: list[str], profile: Profile) -> None:
    """:class:`InputError` if any X or Y the program moves to lies off the bed
    ``[0, bed_mm]`` (0.001 mm of rounding allowed): the writer's last check, after every
    path, registration mark and relief hole."""
    for i, ln in enumerate(lines):
        for axis, value in _XY_WORD.findall(ln):
            v = float(value)
            size = profile.bed_mm[0 if axis == "X" else 1]
            if not -1e-3 <= v <= size + 1e-3:
                raise InputError(f"G-code line {i + 1} ({ln}) moves to {axis} = {v:g} mm, "
                                 f"off the bed of machine {profile.name} (0 to {size:g} mm)")


def gcode_lines(job: Job, profile: Profile) -> list[str]:
    """The G-code of ``job`` as a list of lines (no line endings); pure text.

    >>> from rig.profiles import load_profile
    >>> from rig.toolpath import Job
    >>> gcode_lines(Job((), (0.0, 0.0), 0.0, 0.0, 0), load_profile("laser-grbl"))
    ['G21', 'G90', 'M4 S0', 'M5 S0', 'M2']
    """
    return list(gcode_program(job, profile).lines)


@dataclass(frozen=True)
class Move:
    """One parsed motion: ``rapid`` for G0; ``power`` the modal S (laser) and ``z`` the
    position's Z; ``start``/``end`` (3,) mm; ``feed_mm_min`` the modal F (G1)."""

    rapid: bool
    start: tuple[float, float, float]
    end: tuple[float, float, float]
    power: float
    feed_mm_min: float
    line: int


def _moves(lines: Iterable[str]) -> list[Move]:
    pos = [0.0, 0.0, 0.0]
    mode, s, f = 0, 0.0, 0.0
    out = []
    for i, ln in enumerate(lines):
        # words as grbl reads them: a letter and a number, spaces optional ("G1X1Y2")
        words = _WORDS.findall(ln.split(";")[0])
        target = list(pos)
        moved = False
        for c, v in words:
            c = c.upper()
            if c == "G" and v in ("0", "1", "00", "01"):
                mode = int(v)
            elif c in "XYZ":
                target["XYZ".index(c)] = float(v)
                moved = True
            elif c == "S":
                s = float(v)
            elif c == "F":
                f = float(v)
        if moved and target != pos:
            out.append(Move(mode == 0, tuple(pos), tuple(target), s, f, i))
            pos = target
    return out


def parse_gcode(lines: Iterable[str], *, laser: bool = True) -> dict[float, np.ndarray]:
    """Cutting segments of a program grouped by tool setting: a small re-parser for tests.

    Laser: G1 moves with S > 0, keyed by S. Scorer: G1 XY moves with Z < 0, keyed by Z.

    Returns
    -------
    dict
        Key -> (K, 2, 2) float64 segments in mm, in program order.
    """
    out: dict[float, list] = {}
    for m in _moves(lines):
        if m.rapid:
            continue
        if laser:
            key, cutting = m.power, m.power > 0
        else:
            key, cutting = m.end[2], m.end[2] < 0 and m.start[2] == m.end[2]
        if cutting:
            out.setdefault(key, []).append([m.start[:2], m.end[:2]])
    return {k: np.array(v, dtype=np.float64).reshape(-1, 2, 2) for k, v in out.items()}


def estimate_time(lines: Iterable[str], profile: Profile) -> float:
    """Run time in seconds with acceleration, grbl-style junction speeds and lookahead.

    Notes
    -----
    Each move is a trapezoid (accelerate, cruise, decelerate) at the profile's single
    ``acceleration_mm_s2`` for all axes; G0 runs at ``max_feed``. The speed through a
    junction is grbl's junction-deviation limit
    ``v^2 = a * delta * sin(theta/2) / (1 - sin(theta/2))`` (theta the angle between the
    two directions, 180 degrees = straight on), also bounded by both moves' nominal
    speeds and by what acceleration allows over the neighbouring moves (a backward then a
    forward pass over the **whole** program: grbl's 15-16 block planner can only be as
    fast or slower, so this is a lower bound on the real time). The machine stops at the
    start and end of the program; M-codes cost nothing (laser mode does not stop for
    them).
    """
    return float(line_times(list(lines), profile.acceleration_mm_s2,
                            profile.max_feed_mm_min, profile.junction_deviation_mm).sum())


def line_times(lines: list[str], acceleration_mm_s2: float, max_feed_mm_min: float,
               junction_deviation_mm: float) -> np.ndarray:
    """Seconds each line's motion takes under the model of :func:`estimate_time`
    (``(len(lines),)``, zero for lines that do not move)."""
    out = np.zeros(len(lines))
    ms = _moves(lines)
    if not ms:
        return out
    a = acceleration_mm_s2
    d = np.array([np.subtract(m.end, m.start) for m in ms])
    L = np.linalg.norm(d, axis=1)
    u = d / L[:, None]
    v_nom = np.array([(max_feed_mm_min if m.rapid
                       else min(m.feed_mm_min, max_feed_mm_min)) / 60.0 for m in ms])
    n = len(ms)
    v_junc = np.zeros(n + 1)                         # entry speed of move i (n = end)
    cos_t = -(u[:-1] * u[1:]).sum(axis=1)
    sin_h = np.sqrt(np.clip(0.5 * (1.0 - cos_t), 0.0, 1.0))
    with np.errstate(divide="ignore"):
        vj = np.sqrt(a * junction_deviation_mm * sin_h / np.maximum(1.0 - sin_h, 1e-12))
    v_junc[1:n] = np.minimum(vj, np.minimum(v_nom[:-1], v_nom[1:]))
    for i in range(n - 1, -1, -1):                   # backward: can decelerate in time
        v_junc[i] = min(v_junc[i], math.sqrt(v_junc[i + 1] ** 2 + 2 * a * L[i]))
    for i in range(n):                               # forward: can accelerate in time
        v_junc[i + 1] = min(v_junc[i + 1], math.sqrt(v_junc[i] ** 2 + 2 * a * L[i]))
    for i in range(n):
        v0, v1, vn, li = v_junc[i], v_junc[i + 1], v_nom[i], L[i]
        d1 = (vn ** 2 - v0 ** 2) / (2 * a)
        d2 = (vn ** 2 - v1 ** 2) / (2 * a)
        if d1 + d2 <= li:
            t = (vn - v0) / a + (vn - v1) / a + (li - d1 - d2) / vn
        else:
            vp = math.sqrt(max((2 * a * li + v0 ** 2 + v1 ** 2) / 2, 0.0))
            t = (vp - v0) / a + (vp - v1) / a
        out[ms[i].line] += t
    return out
