"""Streaming a G-code job to a GRBL controller: connect, check, stream, stop safely.

:func:`prepare_job` reads a G-code file (and its sidecar) into the lines to send;
:func:`connect` opens the conversation with a controller on a :class:`~rig.transport.
SerialLink`; :func:`preflight` refuses jobs the controller cannot run safely;
:func:`stream_job` runs the job and returns a :class:`StreamResult` (a value, never an
exception, for everything the controller says and for a port that fails mid-run).

The facts this relies on are in ../shared/GRBL.md and gnea/grbl's source (issue 14 checked
each against ``protocol.c``, ``gcode.c``, ``report.c``, ``limits.c``,
``spindle_control.c``, ``motion_control.c``). The decisions:

- **Connect**: wait for the banner (opening resets most boards; it comes ~2 s later); if
  none comes, send a soft reset (0x18) once and wait again (native-USB boards do not
  reset on open). Refuse a controller in ``Alarm`` (never ``$X`` by ourselves; a
  controller locked by a limit answers no status at all, and is refused too) or busy.
  ``$I`` gives the RX size: we count against the ``[OPT:]`` value minus one (GRBL.md);
  0.9, which has no ``[OPT:]``, gets 127 - 1. ``$$`` and ``$#`` give the settings and
  offsets for the checks, the status the machine position.
- **Refusals** (before a byte of the job is sent): a laser job (``M3``/``M4`` with
  ``S > 0``) on a controller with ``$32=0``; with soft limits on (``$20=1``), any point
  the machine would reach outside machine travel ``[-$13N, 0]`` (grbl's default build),
  found by running the job through grbl's parser model (:func:`job_targets`: ``G91``,
  ``G92``, ``G53``, ``G20``, ``G28``/``G30`` and arc segments as grbl plans them, from the
  controller's offsets and position); with soft limits off, a job wider than the travel.
- **Verify** (``StreamOptions.verify``): the job runs through check mode ``$C`` first and
  is streamed only if every line passes. With character counting grbl parses and runs
  the lines already in its receive buffer after an ``error:N``; only a dry run first
  keeps a bad line from moving the machine at all.
- **Stopping**: on ``error:N`` the sender stops sending at once, then holds and resets
  the controller, and reports how many of the lines behind the bad one grbl accepted
  before the reset (they may have moved the machine). A user abort, a watchdog and an
  alarm end the same way: ``!``, wait (polling at ``poll_hz``) for the hold to complete so
  that no position is lost, then 0x18 and the banner; a second Ctrl-C skips the wait,
  never the reset. After ``ALARM:1``/``ALARM:2`` grbl answers nothing until reset
  (protocol.c), so the reset comes without the hold. A port that fails cannot be reset:
  the result says so. Every stop reports the line count and the resume path.
- **Pause** is a feed hold ``!``. Stock 1.1h (``DISABLE_LASER_DURING_HOLD``) switches the
  laser off when the hold completes, and the spindle-stop override 0x9E is a toggle
  (protocol.c): on a completed hold (``Hold:0``) it is sent only if the status shows the
  laser on (:func:`laser_on_in`: ``FS:`` speed, ``A:``), once — on stock grbl never.
  Resume ``~`` is sent once the hold is complete (grbl ignores it before) and restores
  the laser as motion continues.
- **Watchdogs**: ``?`` is polled at ``poll_hz``; no byte at all for ``silence_s`` means
  the controller stopped answering; lines in flight with no acknowledgement for
  ``ack_s`` (plus the dwell of a ``G4 P…`` whose ``ok`` grbl holds, :func:`held_ok_seconds`)
  while the controller reports ``Idle`` means acknowledgements were lost. Both end the
  run as ``LOST``. A reset seen mid-job (the banner) ends it as ``RESET``; nothing ever
  resumes by itself.
- **Done** only when every line was acknowledged and then a status report said Idle with
  the planner empty (``Bf``), or ``Check`` state in a ``$C`` dry run, which is then left
  with a second ``$C`` (grbl resets itself on leaving check mode).
- **Resume**: after a stop, the suggested path to resume from is the one holding the
  earliest line that may not have run: the planner holds up to ``planner_blocks``
  acknowledged lines that had not executed yet (after an error: the error line's path).
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass, field, replace
from enum import Enum
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

from rigidfold.errors import InputError, MachineError

from .protocol import Alarm, Banner, Error, Message, Ok, Status, Streamer
from .transport import PortLost, SerialLink

__all__ = ["Job", "prepare_job", "ControllerInfo", "connect", "preflight", "StreamOptions",
           "StreamStatus", "StreamResult", "stream_job", "GRBL_MAX_LINE", "job_targets",
           "held_ok_seconds", "laser_on_in"]

SPINDLE_STOP = b"\x9e"
"""grbl 1.1's spindle-stop override: in a hold it *toggles* the spindle / laser (off, or
back on with ``[MSG:Restoring spindle]``, protocol.c); resuming (``~``) restores it before
motion continues. Never sent without a status showing the laser on."""

GRBL_MAX_LINE = 80
"""Characters per line grbl accepts after removing spaces and comments."""

_COMMENT = re.compile(r"\([^)]*\)|;.*$")


# --------------------------------------------------------------------------- the job


@dataclass(frozen=True)
class Job:
    """The lines to send, with their numbers in the file, and what we know of them.

    ``paths`` maps path number (1-based, from the sidecar) to its (first, last) line.
    """

    source: str
    lines: tuple[str, ...]
    numbers: tuple[int, ...]
    file_lines: int
    laser: bool
    extent_min: tuple[float, float, float]
    extent_max: tuple[float, float, float]
    paths: Mapping[int, tuple[int, int]] = field(default_factory=dict)
    resume_from_path: int | None = None
    machine: str | None = None

    def path_of_line(self, number: int) -> int | None:
        for k, (a, b) in self.paths.items():
            if a <= number <= b:
                return k
        return None

    def first_path_from(self, number: int) -> int | None:
        """The path holding line ``number``, else the first path after it."""
        for k, (a, b) in sorted(self.paths.items()):
            if number <= b:
                return k
        return None


def _clean_line(raw: str, number: int, source: str) -> str:
    """Strip comments and surrounding space; refuse what GRBL would misread."""
    bad = [c for c in raw if ord(c) > 0x7E or (ord(c) < 0x20 and c not in "\t\r\n")]
    if bad:
        raise InputError(f"line {number}: byte 0x{ord(bad[0]):02x} is not printable ASCII",
                         source)
    for comment in _COMMENT.findall(raw):
        hit = set(comment) & set("?!~")
        if hit:
            ch = sorted(hit)[0]
            raise InputError(f"line {number}: {ch!r} inside the comment {comment!r} — GRBL "
                             "acts on ?, ! and ~ anywhere in a line, even in comments "
                             "(remove the comment)", source)
    text = _COMMENT.sub("", raw).strip()
    hit = set(text) & set("?!~")
    if hit:
        raise InputError(f"line {number}: {sorted(hit)[0]!r} is a GRBL real-time command, "
                         "not G-code", source)
    stripped = text.replace(" ", "").replace("\t", "")
    if len(stripped) > GRBL_MAX_LINE:
        raise InputError(f"line {number} is {len(stripped)} characters without spaces and "
                         f"comments; GRBL accepts at most {GRBL_MAX_LINE} (error:11)", source)
    return text


def _is_laser(lines: Sequence[str]) -> bool:
    spindle_on = False
    for ln in lines:
        u = ln.upper().replace(" ", "")
        if re.search(r"M0?[34](?!\d)", u):
            spindle_on = True
        if re.search(r"M0?5(?!\d)", u):
            spindle_on = False
        m = re.search(r"S(\d+\.?\d*|\.\d+)", u)
        if m and float(m.group(1)) > 0 and (spindle_on or re.search(r"M0?[34](?!\d)", u)):
            return True
    return False


def job_targets(lines: Sequence[str], *, start: tuple[float, float, float] = (0.0, 0.0, 0.0),
                offsets: Mapping[str, tuple[float, float, float]] | None = None,
                settings: Mapping[int, float] | None = None) -> list[tuple[int, tuple]]:
    """Every point the machine moves to, in machine coordinates (mm), with its line index.

    The lines go through grbl's own parser model (:func:`rig.grbl_parser.parse_block`), so
    ``G91`` incremental moves, ``G92`` offsets, ``G53`` machine moves, ``G20`` inches,
    ``G28``/``G30`` and the segments of ``G2``/``G3`` arcs (their real extent, not only
    their end points) count as grbl counts them; soft limits are checked on exactly these
    points (limits.c checks each planned segment). A line grbl would reject moves nothing.
    """
    from .grbl_parser import Modal, parse_block

    coords = {f"G{n}": (0.0, 0.0, 0.0) for n in (54, 55, 56, 57, 58, 59, 28, 30, 92)}
    coords.update(offsets or {})
    sets = dict(settings or {})
    sets[32] = 0                       # power does not matter here; skip laser rules
    state = Modal(position=tuple(start))
    out: list[tuple[int, tuple]] = []
    for i, ln in enumerate(lines):
        block = ln.upper().replace(" ", "").replace("\t", "")
        if not block or block.startswith("$"):
            continue
        err, new, actions = parse_block(block, state, coords, sets)
        if err:
            continue
        state = new
        for a in actions:
            if a[0] == "line":
                out.append((i, a[1].target))
            elif a[0] == "coords":
                coords[a[1]] = tuple(a[2])
    return out


def _extent(lines: Sequence[str]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Min and max of every point the job moves to (work coordinates, zero offsets)."""
    pts = [p for _, p in job_targets(lines)]
    if not pts:
        return (0.0, 0.0, 0.0), (0.0, 0.0, 0.0)
    return (tuple(min(p[k] for p in pts) for k in range(3)),
            tuple(max(p[k] for p in pts) for k in range(3)))


def prepare_job(path: str | Path, *, resume_from_path: int | None = None) -> Job:
    """Read ``path`` (G-code) and its sidecar ``path.json`` when present.

    Comments are removed (grbl would count their bytes and act on real-time characters in
    them); blank lines are skipped but keep their numbers. Resuming at path ``k`` sends
    the header, then everything from path ``k``'s first line (each path is self-contained:
    its own travel move, feed and power) and needs the sidecar.

    Raises
    ------
    InputError
        Unreadable file, non-ASCII bytes, a real-time character anywhere (comments
        included), a line over 80 characters, resuming without a sidecar or at a path
        that does not exist.
    """
    path = Path(path)
    source = str(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError("no such file", source) from None
    except IsADirectoryError:
        raise InputError("is a directory", source) from None
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError as exc:
        raise InputError(f"byte 0x{raw[exc.start]:02x} at offset {exc.start} is not ASCII "
                         "(GRBL reads 7-bit ASCII G-code)", source) from None
    file_lines = text.splitlines()
    if not any(ln.strip() for ln in file_lines):
        raise InputError("no G-code lines", source)
    cleaned = [_clean_line(ln, i + 1, source) for i, ln in enumerate(file_lines)]
    sidecar_path = path.with_suffix(".json")
    paths: dict[int, tuple[int, int]] = {}
    header = 0
    machine = None
    if sidecar_path.is_file():
        try:
            side = json.loads(sidecar_path.read_text(encoding="utf-8"))
            if side.get("format") != "rigidfold-gcode-sidecar":
                raise ValueError("not a rigidfold G-code sidecar")
            header = int(side["header_lines"])
            paths = {int(p["path"]): (int(p["first_line"]), int(p["last_line"]))
                     for p in side["paths"]}
            machine = side.get("machine")
        except (ValueError, KeyError, TypeError) as exc:
            raise InputError(f"malformed sidecar: {exc}", str(sidecar_path)) from None
    numbers = list(range(1, len(cleaned) + 1))
    send = list(cleaned)
    if resume_from_path is not None:
        if not paths:
            raise InputError(f"--resume-from-path needs the sidecar {sidecar_path.name} "
                             "written beside it by `rigidfold gcode`", source)
        if resume_from_path not in paths:
            raise InputError(f"path {resume_from_path} does not exist; the job has paths "
                             f"1 to {max(paths)}", source)
        first = paths[resume_from_path][0]
        keep = list(range(header)) + list(range(first - 1, len(cleaned)))
        send = [cleaned[i] for i in keep]
        numbers = [i + 1 for i in keep]
    lo, hi = _extent(cleaned)
    return Job(source, tuple(send), tuple(numbers), len(file_lines), _is_laser(cleaned),
               lo, hi, MappingProxyType(paths), resume_from_path, machine)


# --------------------------------------------------------------------------- the controller


@dataclass(frozen=True)
class ControllerInfo:
    """What the controller told us at connect time."""

    version: str
    rx_size: int                  # bytes we may have in flight (the [OPT:] value - 1)
    planner_blocks: int | None
    settings: Mapping[int, float]
    offsets: Mapping[str, tuple[float, float, float]]
    state: str
    machine_position: tuple[float, float, float] = (0.0, 0.0, 0.0)


class _Conversation:
    """Reads and writes with deadlines, parsing every line through a Streamer."""

    def __init__(self, link: SerialLink, clock: Callable[[], float] = time.monotonic):
        self.link = link
        self.clock = clock
        self.parser = Streamer([])
        self.last_rx = clock()

    def read_events(self, parser: Streamer | None = None) -> list:
        data = self.link.read()
        if data:
            self.last_rx = self.clock()
        return (parser or self.parser).receive(data) if data else []

    def wait_for(self, predicate, timeout: float, parser: Streamer | None = None) -> list:
        """Read until an event satisfies ``predicate``; all events read, or [] on timeout."""
        deadline = self.clock() + timeout
        seen: list = []
        while self.clock() < deadline:
            evs = self.read_events(parser)
            seen += evs
            if any(predicate(e) for e in evs):
                return seen
        return []

    def command(self, text: str, timeout: float) -> list[str]:
        """Send one ``$`` command; the pushed lines before its ``ok``."""
        s = Streamer([text], rx_size=256)
        self.link.write(s.bytes_to_send())
        evs = self.wait_for(lambda e: isinstance(e, (Ok, Error)), timeout, parser=s)
        if not evs:
            raise MachineError(f"{self.link.port}: no reply to {text} within {timeout:g} s")
        err = [e for e in evs if isinstance(e, Error)]
        if err:
            raise MachineError(f"{self.link.port}: {text} answered error:{err[0].code} "
                               f"({err[0].meaning})")
        return [e.text for e in evs if isinstance(e, Message)]

    def status(self, timeout: float) -> Status:
        self.link.write(b"?")
        evs = self.wait_for(lambda e: isinstance(e, Status), timeout)
        st = [e for e in evs if isinstance(e, Status)]
        if not st:
            raise MachineError(f"{self.link.port}: no status report within {timeout:g} s")
        return st[-1]


def connect(link: SerialLink, *, banner_timeout_s: float = 3.0, reply_timeout_s: float = 2.0,
            clock: Callable[[], float] = time.monotonic) -> ControllerInfo:
    """Greet the controller on ``link`` (see the module notes).

    Raises
    ------
    MachineError
        No banner (even after a soft reset), no reply to ``$I``/``$$``, an Alarm state
        (home or unlock it yourself), a busy controller.
    """
    conv = _Conversation(link, clock)
    port = link.port
    evs = conv.wait_for(lambda e: isinstance(e, Banner), banner_timeout_s)
    if not evs:
        link.write(b"\x18")
        evs = conv.wait_for(lambda e: isinstance(e, Banner), banner_timeout_s)
    if not evs:
        raise MachineError(f"{port}: no GRBL banner within {banner_timeout_s:g} s, nor after "
                           "a soft reset: is a GRBL controller on this port at 115200 baud?")
    version = next(e.version for e in evs if isinstance(e, Banner))
    t_settle = clock() + 0.05                  # the unlock message follows the banner
    seen = list(evs)
    while clock() < t_settle:
        seen += conv.read_events()
    alarms = [e for e in seen if isinstance(e, Alarm)]
    try:
        st = conv.status(reply_timeout_s)
    except MachineError:
        if alarms or any(isinstance(e, Message) and "Reset to continue" in e.text
                         for e in seen):
            code = alarms[-1].code if alarms else 0
            raise MachineError(f"{port}: the controller is in Alarm state (ALARM:{code}) "
                               "and waits for a reset ([MSG:Reset to continue]); check the "
                               "machine, reset it, then home ($H) or unlock ($X) it "
                               "yourself — rigidfold never unlocks a controller") from None
        raise
    if st.state.startswith("Alarm"):
        raise MachineError(f"{port}: the controller is in Alarm state; home ($H) or unlock "
                           "($X) it yourself after checking the machine — rigidfold never "
                           "unlocks a controller")
    if st.state not in ("Idle", "Check"):
        raise MachineError(f"{port}: the controller is busy ({st.state}); wait until it is "
                           "Idle")
    rx, blocks = 127, None
    for text in conv.command("$I", reply_timeout_s):
        m = re.match(r"\[OPT:[^,\]]*,(\d+),(\d+)", text)
        if m:
            blocks, rx = int(m.group(1)), int(m.group(2))
    settings: dict[int, float] = {}
    for text in conv.command("$$", reply_timeout_s):
        m = re.match(r"\$(\d+)=([-+]?\d*\.?\d+)", text)
        if m:
            settings[int(m.group(1))] = float(m.group(2))
    offsets: dict[str, tuple[float, float, float]] = {}
    for text in conv.command("$#", reply_timeout_s):
        m = re.match(r"\[(G5[4-9]|G28|G30|G92):([-\d.]+),([-\d.]+),([-\d.]+)", text)
        if m:
            offsets[m.group(1)] = tuple(float(m.group(k)) for k in (2, 3, 4))
    return ControllerInfo(version, rx - 1, blocks, MappingProxyType(settings),
                          MappingProxyType(offsets), st.state, _machine_position(st, offsets))


def _machine_position(st: Status, offsets: Mapping[str, tuple]) -> tuple[float, float, float]:
    """MPos from a status report: ``MPos:``, or ``WPos:`` plus ``WCO:`` (report.c), else
    plus the G54 and G92 offsets of ``$#`` (G54 is active after a reset)."""
    def xyz(text: str | None):
        try:
            v = [float(t) for t in (text or "").split(",")[:3]]
        except ValueError:
            return None
        return v if len(v) == 3 else None
    m = xyz(st.get("MPos"))
    if m is not None:
        return tuple(m)
    w = xyz(st.get("WPos"))
    if w is None:
        return (0.0, 0.0, 0.0)
    wco = xyz(st.get("WCO"))
    if wco is None:
        g54 = offsets.get("G54", (0.0, 0.0, 0.0))
        g92 = offsets.get("G92", (0.0, 0.0, 0.0))
        wco = [a + b for a, b in zip(g54, g92)]
    return tuple(a + b for a, b in zip(w, wco))


def preflight(job: Job, info: ControllerInfo, port: str) -> None:
    """Refuse a job the controller cannot run safely (see the module notes).

    Raises
    ------
    MachineError
        Laser job with ``$32=0``; a target outside the soft limits; a job larger than the
        machine's travel.
    """
    s = info.settings
    if job.laser and s.get(32, 0) != 1:
        raise MachineError(f"{port}: {job.source} is a laser job but the controller has "
                           f"$32={s.get(32, 0):g} (laser mode off: grbl would stop at every "
                           "power change and keep the beam on through G0); set $32=1 first")
    travel = [s.get(130 + k) for k in range(3)]
    offsets = dict(info.offsets)
    start = info.machine_position
    pts = job_targets(job.lines, start=start, offsets=offsets, settings=dict(s))
    if not pts:
        return
    if s.get(20, 0) == 1:
        # grbl's default build: machine travel is [-$13N, 0] (limits.c / system.c)
        for i, p in pts:
            for k, axis in enumerate("XYZ"):
                if travel[k] is None:
                    continue
                if p[k] > 1e-6 or p[k] < -travel[k] - 1e-6:
                    raise MachineError(
                        f"{port}: {job.source} line {job.numbers[i]} ({job.lines[i]!r}) "
                        f"leaves the soft limits on {axis}: it moves to machine {axis} "
                        f"{p[k]:.3f} mm, travel is -{travel[k]:g} to 0 mm (G91, G92, G53 "
                        "and arcs included; grbl would stop with ALARM:2); move the work "
                        "origin")
    else:
        for k, axis in enumerate("XY"):
            span = max(p[k] for _, p in pts) - min(p[k] for _, p in pts)
            if travel[k] is not None and span > travel[k] + 1e-6:
                raise MachineError(f"{port}: {job.source} spans {span:.1f} mm in {axis} but "
                                   f"the machine travels {travel[k]:g} mm ($13{k})")


# --------------------------------------------------------------------------- streaming


class StreamStatus(Enum):
    DONE = "done"            # every line acknowledged, then Idle with the planner empty
    CHECKED = "checked"      # $C dry run: every line acknowledged without an error
    ERROR = "error"          # error:N (the stream halted; in a dry run: errors listed)
    ALARM = "alarm"
    RESET = "reset"          # the controller reset mid-job
    ABORTED = "aborted"      # by the user
    LOST = "lost"            # a watchdog: no answer, or acknowledgements lost


@dataclass(frozen=True)
class StreamOptions:
    """Timing of :func:`stream_job` (seconds) and what it does.

    ``poll_hz`` is the status rate everywhere, stops included (GRBL.md: 4-5 Hz).
    ``verify`` runs the whole job through check mode ``$C`` first and streams it only if
    every line passes (see the module notes: with character counting grbl runs the lines
    already in its buffer after an ``error:N``)."""

    poll_hz: float = 5.0
    silence_s: float = 1.5
    ack_s: float = 3.0
    hold_s: float = 2.0       # how long a hold may take to complete before the reset
    check: bool = False
    send_response: bool = False   # one line at a time (slow; for controllers that need it)
    verify: bool = False


@dataclass(frozen=True)
class StreamResult:
    """How a stream ended (``success`` for DONE and CHECKED)."""

    status: StreamStatus
    message: str
    total: int
    sent: int
    acked: int
    elapsed_s: float
    errors: tuple[Error, ...]
    last_line: int
    resume_from_path: int | None
    bytes_sent: int

    @property
    def success(self) -> bool:
        return self.status in (StreamStatus.DONE, StreamStatus.CHECKED)


Keys = Callable[[], str]
Progress = Callable[[dict[str, Any]], None]

_DWELL = re.compile(r"G0*4(?![\d.])")
_P_WORD = re.compile(r"P([-+]?\d*\.?\d+)")


def held_ok_seconds(line: str) -> float:
    """How long grbl may hold this line's ``ok`` while reporting Idle: a dwell ``G4 Pn``
    holds it ``n`` seconds after the planner empties (motion_control.c ``mc_dwell``).
    Program end and spindle/coolant changes hold it only while the planner drains, when
    grbl reports Run, so they need no allowance."""
    u = line.upper().replace(" ", "")
    if _DWELL.search(u):
        m = _P_WORD.search(u)
        if m:
            try:
                return max(0.0, float(m.group(1)))
            except ValueError:
                return 0.0
    return 0.0


class _Poller:
    """Writes ``?`` at most ``hz`` times a second, whoever asks."""

    def __init__(self, link: SerialLink, hz: float, clock: Callable[[], float]):
        self.link, self.period, self.clock = link, 1.0 / hz, clock
        self.next = clock()
        self.sent = 0

    def poll(self) -> bool:
        now = self.clock()
        if now < self.next:
            return False
        self.link.write(b"?")
        self.sent += 1
        self.next = max(self.next + self.period, now)
        return True


def laser_on_in(status: Status) -> bool | None:
    """Whether a status report shows the spindle/laser output on.

    ``FS:feed,speed``: grbl's speed is the output it drives (0 when the PWM is off,
    spindle_control.c); ``A:`` lists ``S``/``C`` when the output is on, but report.c only
    prints it beside ``Ov:``, so a report without ``Ov:`` says nothing by omitting it.
    ``None`` when the report cannot tell."""
    acc = status.get("A")
    if acc is not None and ("S" in acc or "C" in acc):
        return True
    fs = status.get("FS")
    if fs is not None:
        try:
            return float(fs.split(",")[1]) > 0
        except (IndexError, ValueError):
            pass
    if status.get("Ov") is not None:
        return bool(acc and ("S" in acc or "C" in acc))
    return None


def _halt(conv: _Conversation, s: Streamer, poller: _Poller, hold_s: float, *,
          hold: bool = True) -> str:
    """Stop the controller: feed hold ``!``, wait (polling at the poll rate) until the hold
    is complete so that no position is lost, then soft reset 0x18 and wait for the banner.

    A second Ctrl-C (KeyboardInterrupt) while waiting sends the reset at once; the reset
    is written whatever happens. Returns what was done, for the message."""
    note = ""
    try:
        if hold:
            conv.link.write(b"!")
            deadline = conv.clock() + hold_s
            while conv.clock() < deadline:
                poller.poll()
                st = [e for e in conv.read_events(s) if isinstance(e, Status)]
                if st and (st[-1].state in ("Hold:0", "Idle", "Check")
                           or st[-1].state.startswith("Alarm")):
                    break
            else:
                note = (f"; the hold did not complete within {hold_s:g} s, so the reset "
                        "came while moving (position may be lost: ALARM:3)")
    except KeyboardInterrupt:
        note = ("; interrupted again, so the reset was sent without waiting for the hold "
                "(position may be lost: ALARM:3)")
    for _ in range(10):
        try:
            conv.link.write(b"\x18")
            break
        except KeyboardInterrupt:
            continue
    try:
        # replies grbl sent before the reset still arrive before its banner: counted
        got = conv.wait_for(lambda e: isinstance(e, Banner), 1.0, parser=s)
    except KeyboardInterrupt:
        got = []
    s.abort()
    if not got:
        return (note + "; the reset got no banner within 1 s: check that the controller "
                "stopped, and reset or power it off yourself")
    return note


def stream_job(link: SerialLink, job: Job, info: ControllerInfo,
               options: StreamOptions = StreamOptions(), *, keys: Keys | None = None,
               progress: Progress | None = None,
               clock: Callable[[], float] = time.monotonic) -> StreamResult:
    """Stream ``job`` with character counting (see the module notes).

    ``keys()`` returns the keys pressed since the last call: ``p`` or space toggles
    pause, ``r`` resumes, ``a``, ``q`` or Esc aborts; a KeyboardInterrupt aborts too.
    ``progress(record)`` receives ``line``, ``acked``, ``total``, ``path``, ``paths``,
    ``state``, ``elapsed_s``, ``paused`` about every poll. Every way of ending returns a
    result (a failed port included: :attr:`StreamStatus.LOST`).
    """
    if options.verify and not options.check:
        t0 = clock()
        dry = _stream(link, job, info, replace(options, check=True, verify=False), keys,
                      progress, clock)
        if dry.status is StreamStatus.ERROR:
            return replace(dry, message=f"--verify found the job unsafe to stream, nothing "
                           f"was streamed: {dry.message}", resume_from_path=None)
        if dry.status is not StreamStatus.CHECKED:
            return replace(dry, message=f"during the --verify check-mode pass (nothing had "
                           f"moved yet): {dry.message}", resume_from_path=None)
        run = _stream(link, job, info, replace(options, verify=False), keys, progress, clock)
        return replace(run, elapsed_s=clock() - t0,
                       message=f"{run.message} (verified in check mode first: "
                               f"{dry.elapsed_s:.1f} s)",
                       bytes_sent=run.bytes_sent + dry.bytes_sent)
    return _stream(link, job, info, options, keys, progress, clock)


def _stream(link: SerialLink, job: Job, info: ControllerInfo, options: StreamOptions,
            keys: Keys | None, progress: Progress | None,
            clock: Callable[[], float]) -> StreamResult:
    conv = _Conversation(link, clock)
    try:
        s = Streamer(job.lines, rx_size=info.rx_size, numbers=job.numbers,
                     halt_on_error=not options.check,
                     idle_states=("Check",) if options.check else ("Idle",),
                     planner_blocks=info.planner_blocks,
                     max_in_flight=1 if options.send_response else None)
    except ValueError as exc:   # a line longer than the controller's receive buffer
        raise InputError(f"{exc} (the controller's receive buffer)", job.source) from None
    text_of = dict(zip(job.numbers, job.lines))
    laser = job.laser and bool(info.settings.get(32, 0))
    t0 = clock()
    bytes0 = link.bytes_written
    poller = _Poller(link, options.poll_hz, clock)
    st = {"last_ack": t0, "idle_since": None, "last_status": None,
          "planner_empty": False}
    aborted = False
    lost: str | None = None
    port_lost: str | None = None
    hold = {"on": False, "toggled_at": None, "resume_due": False, "laser": None}

    def earliest_unfinished() -> int | None:
        if s.acked == 0:
            idx = 0
        elif st["planner_empty"]:
            idx = s.acked
        else:
            idx = max(0, s.acked - (info.planner_blocks or 15))
        if isinstance(s.error, Error) and not options.check:
            idx = min(idx, s.acked_at_error - 1)     # the error line itself
        if idx >= s.total:
            return None
        k = job.first_path_from(s.line_number(idx))
        if k is not None and job.resume_from_path is not None:
            k = max(k, job.resume_from_path)   # the header lines of a resumed run
        return k

    def result(status: StreamStatus, message: str, resume: bool = True) -> StreamResult:
        return StreamResult(status, message, s.total, s.sent, s.acked, clock() - t0,
                            tuple(s.errors), s.last_acked_line,
                            earliest_unfinished() if resume and job.paths else None,
                            link.bytes_written - bytes0)

    def on_status(ev: Status, now: float) -> str | None:
        """Watch a status report; a reason to stop, or None."""
        st["last_status"] = ev
        if ev.state == "Idle":
            if st["idle_since"] is None:
                st["idle_since"] = now
        else:
            st["idle_since"] = None
        bf = ev.get("Bf")
        if bf and info.planner_blocks is not None:
            try:
                st["planner_empty"] = int(bf.split(",")[0]) >= info.planner_blocks
            except ValueError:
                pass
        elif ev.state == "Idle":
            st["planner_empty"] = True
        if not (s.paused and ev.state == "Hold:0"):
            return None
        if hold["resume_due"]:
            link.write(s.resume())               # the hold is complete: ~ acts now
            hold.update(on=False, toggled_at=None, resume_due=False, laser=None)
            st["last_ack"] = now
            return None
        if not laser:
            return None
        on = laser_on_in(ev)
        hold["laser"] = on
        if on and hold["toggled_at"] is None:
            # this build left the laser on in the hold: the spindle-stop override (a
            # toggle) switches it off; only ever sent when a report shows it on
            link.write(SPINDLE_STOP)
            hold["toggled_at"] = now
        elif on and now - hold["toggled_at"] > 1.0:
            return ("the laser stayed on in the hold although the spindle-stop override "
                    "0x9E was sent")
        return None

    try:
        if options.check:
            conv.command("$C", 2.0)
        while not (s.done or s.stopped):
            now = clock()
            for key in (keys() if keys else ""):
                if key in "p " and not s.paused:
                    link.write(s.pause())
                    hold.update(on=True, toggled_at=None, resume_due=False, laser=None)
                    st["last_status"] = None       # only a report after the ! counts
                elif key in "pr " and s.paused and not hold["resume_due"]:
                    last = st["last_status"]
                    if last is not None and last.state == "Hold:0":
                        link.write(s.resume())
                        hold.update(on=False, toggled_at=None, resume_due=False)
                        st["last_ack"] = clock()   # the ack watchdog restarts
                    else:
                        hold["resume_due"] = True  # grbl ignores ~ until the hold is done
                elif key in "aq\x1b":
                    aborted = True
            if aborted:
                break
            link.write(s.bytes_to_send())
            if poller.poll() and progress:
                progress({"line": s.last_acked_line, "acked": s.acked, "total": s.total,
                          "path": job.path_of_line(s.last_acked_line),
                          "paths": len(job.paths), "paused": s.paused,
                          "state": st["last_status"].state if st["last_status"] else "?",
                          "elapsed_s": now - t0})
            for ev in conv.read_events(s):
                if isinstance(ev, (Ok, Error)):
                    st["last_ack"] = clock()
                    st["planner_empty"] = False
                    st["idle_since"] = None
                elif isinstance(ev, Status):
                    why = on_status(ev, clock())
                    if why:
                        lost = why
            if lost:
                break
            now = clock()
            if now - conv.last_rx > options.silence_s:
                lost = (f"the controller stopped answering: no reply to status polls for "
                        f"{now - conv.last_rx:.1f} s")
                break
            last = st["last_status"]
            if (s.in_flight and not s.paused and last is not None and last.state == "Idle"
                    and st["idle_since"] is not None):
                allowance = held_ok_seconds(text_of.get(s.in_flight[0], ""))
                waited = now - max(st["last_ack"], st["idle_since"])
                if waited > options.ack_s + allowance:
                    lost = (f"{len(s.in_flight)} line(s) from line {s.in_flight[0]} were "
                            f"never acknowledged although the controller is Idle "
                            f"({waited:.1f} s): acknowledgements or bytes were lost")
                    break
    except KeyboardInterrupt:
        aborted = True
    except PortLost as exc:
        port_lost = str(exc)

    if port_lost is not None:
        behind = len(s.in_flight)
        return result(StreamStatus.LOST, f"{port_lost}; rigidfold could not hold or reset "
                      f"the controller (no port): it may still run the {behind} line(s) "
                      "it had received"
                      + (f" (from line {s.in_flight[0]})" if s.in_flight else "")
                      + " — stop it yourself (reset button or power)")
    try:
        return _finish(conv, s, job, options, poller, st, aborted, lost, result)
    except PortLost as exc:
        return result(StreamStatus.LOST, f"{exc} while stopping the job; the controller "
                      "could not be reset: stop it yourself (reset button or power)")


def _finish(conv, s, job, options, poller, st, aborted, lost, result) -> StreamResult:
    if aborted:
        note = _halt(conv, s, poller, options.hold_s)
        return result(StreamStatus.ABORTED,
                      f"aborted by the user after line {s.last_acked_line}: feed hold, "
                      f"then soft reset{note}")
    if lost is not None:
        note = _halt(conv, s, poller, options.hold_s)
        return result(StreamStatus.LOST, f"{lost}; the job was stopped: feed hold, then "
                      f"soft reset{note}")
    if s.state == "error":
        err = s.error
        behind = s.behind_error
        note = _halt(conv, s, poller, options.hold_s)
        ran = s.acked - s.acked_at_error
        if behind:
            tail = (f"; {len(behind)} line(s) sent after it (lines {behind[0]} to "
                    f"{behind[-1]}) were already in grbl's receive buffer, and grbl keeps "
                    f"running buffered lines after an error (character counting): it "
                    f"accepted {ran} of them before rigidfold held and reset it, so they "
                    f"may have moved the machine{note}; --verify checks a job in check "
                    "mode before streaming it")
        else:
            tail = f"; no line after it had been sent; held and reset{note}"
        return result(StreamStatus.ERROR, f"line {err.line}: error:{err.code} "
                      f"({err.meaning}); the stream halted{tail}")
    if s.state == "alarm":
        a = s.error
        if a.code == 3 and s.reset_seen is None:   # a reset while moving: its banner follows
            conv.wait_for(lambda e: isinstance(e, Banner), 0.5, parser=s)
        what = f"ALARM:{a.code} ({a.meaning})" if a.code else a.meaning
        if s.reset_seen is not None:
            r = s.reset_seen
            reset = (f"the controller reset itself: {r.lost} line(s) in flight from line "
                     f"{r.first_lost} were lost and nothing was resumed")
        else:
            # grbl locks after a hard or soft limit ([MSG:Reset to continue]) and answers
            # nothing until reset; after any alarm a reset flushes the buffered lines
            note = _halt(conv, s, poller, options.hold_s, hold=False)
            reset = ("rigidfold reset the controller (grbl needs a reset after an alarm), "
                     f"flushing the lines it had buffered{note}")
        return result(StreamStatus.ALARM, f"{what} at about line {a.line}; the stream "
                      f"halted; {reset}; it stays in Alarm: check the machine, "
                      "then home ($H) or unlock ($X) it yourself")
    if s.state == "reset":
        r = s.error
        return result(StreamStatus.RESET, f"the controller reset mid-job: {r.lost} line(s) "
                      f"in flight from line {r.first_lost} were lost; nothing was resumed")
    # done
    if options.check:
        conv.command("$C", 2.0)  # leaving check mode resets grbl
        conv.wait_for(lambda e: isinstance(e, Banner), 2.0)
        if s.errors:
            first = s.errors[0]
            return result(StreamStatus.ERROR, f"check mode: {len(s.errors)} line(s) "
                          f"rejected, the first is line {first.line}: error:{first.code} "
                          f"({first.meaning})", resume=False)
        return result(StreamStatus.CHECKED, f"check mode: all {s.total} lines accepted",
                      resume=False)
    return result(StreamStatus.DONE, f"all {s.total} lines acknowledged and the controller "
                  "is Idle with an empty planner", resume=False)
