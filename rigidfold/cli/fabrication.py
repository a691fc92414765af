"""The ``rigidfold gcode``, ``rigidfold machines`` and ``rigidfold stream`` commands (the
CLI's thin layer over :mod:`rig.toolpath`, :mod:`rig.gcode` and :mod:`rig.stream`; only
``stream`` opens a port, so only it needs the ``rig`` extra)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from rigidfold.atomic import write_text_atomic
from rigidfold.errors import InputError
from rigidfold.pattern import Pattern

from rig.gcode import gcode_program, job_sidecar
from rig.profiles import load_profile, shipped_profiles
from rig.toolpath import build_job

__all__ = ["add_gcode_arguments", "cmd_gcode", "cmd_machines", "crease_pattern_from",
           "add_stream_arguments", "cmd_stream"]


def crease_pattern_from(path: str) -> Pattern:
    """The flat crease pattern of a FOLD file (its creasePattern frame, the flat top
    level, or the development of its folded form) or of an Origami Simulator SVG."""
    if str(path).lower().endswith(".svg"):
        from rigidfold.svgread import read_svg

        return read_svg(path).pattern
    from rigidfold.export import crease_pattern_of
    from rigidfold.foldfile import frame_to_pattern, read_fold

    doc = read_fold(path)
    folded = frame_to_pattern(doc.frame(None), source=doc.source)
    cp, dev = crease_pattern_of(doc, folded, str(path))
    if dev is not None and not dev.success:
        raise InputError(f"its development is not valid ({dev.status.value}): "
                         f"{dev.message}", str(path))
    return cp


def add_gcode_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="IN.fold|IN.svg")
    p.add_argument("--machine", required=True, metavar="NAME|PROFILE.toml",
                   help="a shipped machine (see `rigidfold machines`) or a TOML profile")
    p.add_argument("-o", "--output", required=True, metavar="OUT.gcode",
                   help="output file; a two-sided job writes OUT.front.gcode and "
                        "OUT.back.gcode (each with its .json sidecar)")
    p.add_argument("--mountain", choices=("front", "back"), default=None,
                   help="side of the sheet the mountain creases are scored on "
                        "(default: the profile's)")
    p.add_argument("--valley", choices=("front", "back"), default=None,
                   help="side of the sheet the valley creases are scored on")
    from rigidfold.cli._common import bounded

    p.add_argument("--vertex-relief", type=bounded(0, 50), default=0.0, metavar="MM",
                   help="cut a relief hole of this radius at every vertex where panels "
                        "meet (with the C operation; `rigidfold simulate --vertex-relief` "
                        "tells the radius thick panels need)")
    p.add_argument("--registration-mm", type=bounded(0, 1000), default=5.0, metavar="MM",
                   help="two-sided jobs: registration crosses this far outside the pattern")
    from rigidfold.cli._common import add_scale_mm_argument

    add_scale_mm_argument(p)
    p.add_argument("-q", "--quiet", action="store_true")


def _output_stem(path: str) -> Path:
    out = Path(path)
    return out.with_suffix("") if out.suffix.lower() == ".gcode" else out


def _sides(profile, args) -> dict[str, str]:
    sides = {k: op.side for k, op in profile.ops.items()}
    for letter, flag in (("M", args.mountain), ("V", args.valley)):
        if flag is not None:
            if letter not in profile.ops:
                raise InputError(f"machine {profile.name} has no operation for {letter}")
            sides[letter] = flag
    return sides


def _mm_per_unit(cp: Pattern, args: argparse.Namespace) -> float:
    """Millimetres per unit of the pattern: from its length unit, or from ``--scale-mm``
    (which must not contradict a length unit); the errors name the input file and the
    option, as :func:`rigidfold.export.mm_per_unit`'s (a library's) cannot."""
    import math

    from rigidfold.export import MM_PER_UNIT, mm_per_unit

    unit = str(cp.meta.get("unit", "mm"))
    if args.scale_mm is None and unit not in MM_PER_UNIT:
        raise InputError(f"its unit is {unit!r}, which is not a length, so its size in "
                         "millimetres is unknown: give --scale-mm MM (millimetres per "
                         "pattern unit)", str(args.input))
    if args.scale_mm is not None and unit in MM_PER_UNIT and \
            not math.isclose(args.scale_mm, MM_PER_UNIT[unit], rel_tol=1e-12):
        raise InputError(f"--scale-mm {args.scale_mm:g} contradicts its unit {unit!r} "
                         f"({MM_PER_UNIT[unit]:g} mm per unit): it is drawn at 1:1; leave "
                         "--scale-mm out", str(args.input))
    return mm_per_unit(cp, args.scale_mm)


def cmd_gcode(args: argparse.Namespace) -> int:
    """Write OUT.gcode and its sidecar OUT.json (line ranges -> creases); a two-sided job
    (some crease on the back) writes OUT.front.gcode and OUT.back.gcode instead."""
    from rigidfold.atomic import check_output_path

    check_output_path(args.output)
    profile = load_profile(args.machine)
    if args.registration_mm is not None and not args.registration_mm >= 0:
        raise InputError(f"--registration-mm must be >= 0, got {args.registration_mm}")
    if not args.vertex_relief >= 0:
        raise InputError(f"--vertex-relief must be >= 0 mm, got {args.vertex_relief}")
    sides = _sides(profile, args)
    cp = crease_pattern_from(args.input)
    sheet_mm = _mm_per_unit(cp, args) * np.ptp(cp.vertices_coords[:, :2], axis=0)
    stem = _output_stem(args.output)
    creases = {k: v for k, v in sides.items() if k in ("M", "V")}
    if "back" not in sides.values():
        jobs = [("", build_job(cp, profile, scale_mm=args.scale_mm,
                               vertex_relief_mm=args.vertex_relief), None)]
    else:
        # Two sides, run front first, then flip the sheet left-right. Borders and cuts go
        # last, in the back job: cut free earlier, the sheet would lose its registration.
        front = "".join(k for k, v in creases.items() if v == "front")
        back = "".join(k for k, v in creases.items() if v == "back")
        back += "".join(k for k in ("C", "B") if k in sides)
        reg = args.registration_mm
        relief = args.vertex_relief
        jobs = [(".front", build_job(cp, profile, scale_mm=args.scale_mm, letters=front,
                                     registration_mm=reg, vertex_relief_mm=relief), "front"),
                (".back", build_job(cp, profile, scale_mm=args.scale_mm, letters=back,
                                    mirror=True, registration_mm=reg,
                                    vertex_relief_mm=relief), "back")]
    written = []
    for suffix, job, side in jobs:
        program = gcode_program(job, profile)
        out = stem.with_name(stem.name + suffix + ".gcode")
        sidecar = job_sidecar(program, job, profile, source=str(args.input),
                              vertex_relief_mm=args.vertex_relief,
                              sheet_size_mm=sheet_mm)
        seconds = sidecar["estimated_seconds"]
        notes = cp.meta.get("svg", {}).get("notes") if isinstance(cp.meta.get("svg"),
                                                                  dict) else None
        if notes:
            sidecar["import_notes"] = list(notes)   # what reading the drawing did
        if side is not None:
            sidecar.update({"side": side, "run_order": 1 if side == "front" else 2,
                            "mirrored": side == "back",
                            "registration_mm": args.registration_mm})
        written.append((out, "\n".join(program.lines) + "\n",
                        json.dumps(sidecar, indent=1) + "\n", program, job, seconds))
    for out, text, side_text, *_ in written:
        write_text_atomic(out, text)
        write_text_atomic(out.with_suffix(".json"), side_text)
    if not args.quiet:
        for out, _, _, program, job, seconds in written:
            print(f"{out}: {len(program.lines)} lines, {len(job.paths)} paths on "
                  f"{profile.name}; travel {job.travel_before_mm:.0f} -> "
                  f"{job.travel_after_mm:.0f} mm; at least {seconds / 60:.1f} min")
        if len(written) == 2:
            print("two-sided: run the front job, flip the sheet left-right (about the y axis) "
                  "onto the registration crosses, then run the back job (it cuts the "
                  "borders last)")
    return 0


def cmd_machines(args: argparse.Namespace) -> int:
    for name in shipped_profiles():
        prof = load_profile(name)
        kind = "laser" if prof.laser else "scorer"
        ops = ", ".join(sorted(prof.ops))
        print(f"{name:<12} {kind:<6} bed {prof.bed_mm[0]:g} x {prof.bed_mm[1]:g} mm, "
              f"max feed {prof.max_feed_mm_min:g} mm/min, operations {ops}")
    return 0


# --------------------------------------------------------------------------- stream


class _Keyboard:
    """Single key presses from a terminal's stdin (cbreak mode), else nothing."""

    def __init__(self, stream=None) -> None:
        import sys

        self.stream = stream if stream is not None else sys.stdin
        self._saved = None

    def __enter__(self) -> "_Keyboard":
        try:
            import termios
            import tty

            if self.stream.isatty():
                fd = self.stream.fileno()
                self._saved = termios.tcgetattr(fd)
                tty.setcbreak(fd)
        except (ImportError, OSError, ValueError, AttributeError):
            self._saved = None
        return self

    def __call__(self) -> str:
        if self._saved is None:
            return ""
        import os
        import select

        fd = self.stream.fileno()
        keys = ""
        while select.select([fd], [], [], 0)[0]:
            chunk = os.read(fd, 16)
            if not chunk:
                break
            keys += chunk.decode("ascii", "replace").lower()
        return keys

    def __exit__(self, *exc: object) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self.stream.fileno(), termios.TCSADRAIN, self._saved)


class _StreamProgress:
    """One status line on a terminal: line, path, percent, ETA, controller state."""

    def __init__(self, job, line_seconds, stream=None) -> None:
        import os
        import sys

        self.stream = stream if stream is not None else sys.stderr
        self.enabled = self.stream.isatty() and not os.environ.get("CI")
        self.job = job
        self.remaining = line_seconds        # seconds of motion from each sent index on
        self._drawn = False

    def __call__(self, r: dict) -> None:
        if not self.enabled:
            return
        done = r["acked"]
        left = self.remaining[min(done, len(self.remaining) - 1)] if self.remaining else 0.0
        el = r["elapsed_s"]
        path = f"  path {r['path']}/{r['paths']}" if r["path"] else ""
        state = "PAUSED (p: resume, a: abort)" if r["paused"] else r["state"]
        text = (f"line {r['line']}/{self.job.file_lines}{path}  "
                f"{100.0 * done / max(r['total'], 1):5.1f}%  elapsed {el // 60:.0f}:"
                f"{el % 60:04.1f}  ETA {left // 60:.0f}:{left % 60:02.0f}  [{state}]  "
                "p pause, a abort")
        self.stream.write("\r" + text[:118].ljust(118))
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()


def _line_seconds(job, info) -> list[float]:
    """Seconds of motion still ahead from each line on (the controller's own accelerations
    and rates, the same look-ahead model as ``rigidfold gcode``'s estimate)."""
    import numpy as np

    from rig.gcode import line_times

    s = info.settings
    try:
        prof = load_profile(job.machine) if job.machine else None
    except InputError:
        prof = None

    def slowest(keys: tuple[int, ...], fallback: float) -> float:
        """The smallest positive X/Y setting; else the profile's value."""
        vals = [s[k] for k in keys if s.get(k, 0) > 0]
        return min(vals) if vals else fallback
    accel = slowest((120, 121), prof.acceleration_mm_s2 if prof else 500.0)
    rate = slowest((110, 111), prof.max_feed_mm_min if prof else 6000.0)
    jd = slowest((11,), prof.junction_deviation_mm if prof else 0.01)
    t = line_times([ln for ln in job.lines if ln], accel, rate, jd)
    return list(np.cumsum(t[::-1])[::-1]) + [0.0]


def add_stream_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("input", metavar="OUT.gcode")
    p.add_argument("--port", required=True, metavar="PORT",
                   help="serial device (/dev/ttyUSB0, COM3, a pseudo-terminal) or a pyserial "
                        "URL (socket://host:port, grblemu:// for the built-in emulator)")
    from rigidfold.cli._common import bounded

    p.add_argument("--baud", type=bounded(1, 10**8, integer=True), default=115200)
    p.add_argument("--check", action="store_true",
                   help="dry run in GRBL's check mode ($C): parsed, not moved")
    p.add_argument("--resume-from-path", type=bounded(1, 10**9, integer=True), default=None,
                   metavar="N",
                   help="resume at path N (numbered as in OUT.json; the header is sent "
                        "first, and every path starts with its own travel, feed and power)")
    p.add_argument("--connect-timeout", type=bounded(0, 3600, lo_open=True), default=3.0,
                   metavar="S",
                   help="seconds to wait for the banner (again after a soft reset)")
    p.add_argument("--poll-hz", type=bounded(0.1, 100), default=5.0, metavar="HZ",
                   help="status reports per second, 0.1 to 100 (default 5)")
    p.add_argument("--verify", action=argparse.BooleanOptionalAction, default=None,
                   help="run the job through check mode ($C) first and stream it only if "
                        "every line passes (default: on, except for grblemu://)")
    p.add_argument("--send-response", action="store_true",
                   help="one line at a time instead of character counting (slower)")
    p.add_argument("-q", "--quiet", action="store_true")


def _verify(args: argparse.Namespace) -> bool:
    """--verify defaults on for a real port: under character counting grbl runs the lines
    already in its buffer after an error, and a check-mode pass costs only the transfer
    time; the built-in emulator has no machine to protect."""
    if args.check:
        return False
    return (not args.port.startswith("grblemu:")) if args.verify is None else args.verify


def cmd_stream(args: argparse.Namespace) -> int:
    """Stream a job: 0 done (every line acknowledged, controller idle), 3 stopped by the
    controller or a watchdog, 130 aborted by the user, 2 bad input or an unusable port."""
    from rig.stream import (StreamOptions, StreamStatus, connect, preflight, prepare_job,
                            stream_job)
    from rig.transport import open_port, require_pyserial

    if args.resume_from_path is not None and args.resume_from_path < 1:
        raise InputError(f"--resume-from-path must be >= 1, got {args.resume_from_path}")
    if not args.poll_hz > 0 or not args.connect_timeout > 0:
        raise InputError("--poll-hz and --connect-timeout must be > 0")
    from rig.job import validate_job

    validate_job(args.input)       # the job and its sidecar, before any port is opened
    job = prepare_job(args.input, resume_from_path=args.resume_from_path)
    require_pyserial()
    link = open_port(args.port, args.baud)
    try:
        info = connect(link, banner_timeout_s=args.connect_timeout)
        preflight(job, info, args.port)
        if not args.quiet:
            what = "checking" if args.check else "streaming"
            start = (f" from path {args.resume_from_path}" if args.resume_from_path else "")
            print(f"{args.port}: Grbl {info.version}, RX {info.rx_size + 1} bytes, "
                  f"{info.planner_blocks or '?'} planner blocks; {what} {len(job.lines)} "
                  f"lines of {args.input}{start}", flush=True)
        progress = _StreamProgress(job, _line_seconds(job, info))
        if args.quiet:
            progress.enabled = False
        with _Keyboard() as keys:
            try:
                result = stream_job(link, job, info, StreamOptions(poll_hz=args.poll_hz,
                                                                   check=args.check,
                                                                   send_response=args.send_response,
                                                                   verify=_verify(args)),
                                    keys=keys, progress=progress)
            finally:
                progress.close()
    finally:
        link.close()
    resume = (f"; resume with --resume-from-path {result.resume_from_path}"
              if result.resume_from_path else "")
    line = (f"{args.input}: {result.status.value}: {result.message} "
            f"({result.acked}/{result.total} lines acknowledged in {result.elapsed_s:.1f} s)"
            f"{resume}")
    if result.success:
        if not args.quiet:
            print(line)
        return 0
    import sys

    for err in result.errors[1:6] if args.check else ():
        print(f"  line {err.line}: error:{err.code} ({err.meaning})", file=sys.stderr)
    print(f"rigidfold stream: {line}", file=sys.stderr)
    return 130 if result.status is StreamStatus.ABORTED else 3
