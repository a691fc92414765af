"""Streaming a G-code job to a GRBL controller: connect, check, stream, stop safely.

:func:`prepare_job` reads a G-code file (and its sidecar) into the lines to send;
:func:`connect` opens the conversation with a controller on a :class:`~rig.transport.
SerialLink`; :func:`preflight` refuses jobs the controller cannot run safely;
:func:`stream_job` runs the job and returns a :class:`StreamResult` (a value, never an
exception, for everything the controller says; port failures raise
:class:`~rig.transport.PortLost`).

The facts this relies on are in ../shared/GRBL.md. The decisions:

- **Connect**: wait for the banner (opening resets most boards; it comes ~2 s later); if
  none comes, send a soft reset (0x18) once and wait again (native-USB boards do not
  reset on open). Refuse a controller in ``Alarm`` (never ``$X`` by ourselves) or busy.
  ``$I`` gives the RX size: we count against the ``[OPT:]`` value minus one (GRBL.md);
  0.9, which has no ``[OPT:]``, gets 127 - 1. ``$$`` and ``$#`` give the settings and
  offsets for the checks.
- **Refusals** (before a byte of the job is sent): a laser job (``M3``/``M4`` with
  ``S > 0``) on a controller with ``$32=0``; with soft limits on (``$20=1``), any target
  outside machine travel ``[-$13N, 0]`` after the G54 and G92 offsets (grbl's default
  build); with soft limits off, a job wider than the travel.
- **Stopping**: on ``error:N`` the sender stops at once and then holds and resets the
  controller, because grbl still executes the lines already in its buffer (GRBL.md). A
  user abort is the same hold-then-reset (``!``, wait for the hold to complete so that
  no position is lost, then 0x18). A pause is a feed hold ``!``; in a laser job, once
  the controller reports the hold complete (``Hold:0``), the spindle-stop override 0x9E
  switches the laser off explicitly (grbl 1.1's default build already disables the
  laser in a hold, ``DISABLE_LASER_DURING_HOLD``; other builds may not), and resume
  ``~`` restores it before motion continues.
- **Watchdogs**: ``?`` is polled at ``poll_hz``; no byte at all for ``silence_s`` means
  the controller stopped answering; lines in flight with no acknowledgement for
  ``ack_s`` while the controller reports ``Idle`` means acknowledgements were lost. Both
  end the run (after a feed hold) as ``LOST``. A reset seen mid-job (the banner) ends it
  as ``RESET``; nothing ever resumes by itself.
- **Done** only when every line was acknowledged and then a status report said Idle with
  the planner empty (``Bf``), or ``Check`` state in a ``$C`` dry run, which is then left
  with a second ``$C`` (grbl resets itself on leaving check mode).
- **Resume**: after a stop, the suggested path to resume from is the one holding the
  earliest line that may not have run: the planner holds up to ``planner_blocks``
  acknowledged lines that had not executed yet.
"""

from __future__ import annotations

import json
import re
import time
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

from rigidfold.errors import InputError, MachineError

from .protocol import Banner, Error, Message, Ok, Status, Streamer
from .transport import SerialLink

__all__ = ["Job", "prepare_job", "ControllerInfo", "connect", "preflight", "StreamOptions",
           "StreamStatus", "StreamResult", "stream_job", "GRBL_MAX_LINE"]

SPINDLE_STOP = b"\x9e"
"""grbl 1.1's spindle-stop override: toggles the spindle / laser off, only in a completed
hold; resuming (``~``) restores it before motion continues."""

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


def _extent(lines: Sequence[str]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Min and max of every programmed XYZ target (absolute work coordinates)."""
    pos = [0.0, 0.0, 0.0]
    lo = [float("inf")] * 3
    hi = [float("-inf")] * 3
    for ln in lines:
        for letter, value in re.findall(r"([XYZxyz])\s*([-+]?\d*\.?\d+)", ln):
            k = "XYZ".index(letter.upper())
            pos[k] = float(value)
            lo[k], hi[k] = min(lo[k], pos[k]), max(hi[k], pos[k])
    lo = [v if v != float("inf") else 0.0 for v in lo]
    hi = [v if v != float("-inf") else 0.0 for v in hi]
    return tuple(lo), tuple(hi)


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
    while clock() < t_settle:
        conv.read_events()
    st = conv.status(reply_timeout_s)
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
                          MappingProxyType(offsets), st.state)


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
    if s.get(20, 0) == 1:
        g54 = info.offsets.get("G54", (0.0, 0.0, 0.0))
        g92 = info.offsets.get("G92", (0.0, 0.0, 0.0))
        for k, axis in enumerate("XYZ"):
            if travel[k] is None:
                continue
            lo = job.extent_min[k] + g54[k] + g92[k]
            hi = job.extent_max[k] + g54[k] + g92[k]
            if hi > 1e-6 or lo < -travel[k] - 1e-6:
                raise MachineError(
                    f"{port}: {job.source} leaves the soft limits on {axis}: machine "
                    f"{axis} from {lo:.3f} to {hi:.3f} mm, travel is -{travel[k]:g} to 0 mm "
                    f"(work offset {g54[k] + g92[k]:.3f}); move the work origin")
    else:
        for k, axis in enumerate("XY"):
            span = job.extent_max[k] - job.extent_min[k]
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
    """Timing of :func:`stream_job` (seconds)."""

    poll_hz: float = 5.0
    silence_s: float = 1.5
    ack_s: float = 3.0
    hold_s: float = 2.0       # how long a hold may take to complete before the reset
    check: bool = False
    send_response: bool = False   # one line at a time (slow; for controllers that need it)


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


def _hold_then_reset(conv: _Conversation, s: Streamer, hold_s: float) -> None:
    """``!``, wait for the hold to complete (or Idle), then 0x18 — never ALARM:3."""
    seq = s.abort()
    for i, byte in enumerate(seq):
        conv.link.write(bytes((byte,)))
        if byte == ord("!") and i + 1 < len(seq):
            deadline = conv.clock() + hold_s
            while conv.clock() < deadline:
                conv.link.write(b"?")
                evs = conv.wait_for(lambda e: isinstance(e, Status), 0.1, parser=s)
                st = [e for e in evs if isinstance(e, Status)]
                if st and (st[-1].state in ("Hold:0", "Idle", "Check")
                           or st[-1].state.startswith("Alarm")):
                    break
    conv.wait_for(lambda e: isinstance(e, Banner), 1.0, parser=s)


def stream_job(link: SerialLink, job: Job, info: ControllerInfo,
               options: StreamOptions = StreamOptions(), *, keys: Keys | None = None,
               progress: Progress | None = None,
               clock: Callable[[], float] = time.monotonic) -> StreamResult:
    """Stream ``job`` with character counting (see the module notes).

    ``keys()`` returns the keys pressed since the last call: ``p`` or space toggles
    pause, ``r`` resumes, ``a``, ``q`` or Esc aborts; a KeyboardInterrupt aborts too.
    ``progress(record)`` receives ``line``, ``acked``, ``total``, ``path``, ``paths``,
    ``state``, ``elapsed_s``, ``paused`` about every poll.
    """
    conv = _Conversation(link, clock)
    try:
        s = Streamer(job.lines, rx_size=info.rx_size, numbers=job.numbers,
                     halt_on_error=not options.check,
                     idle_states=("Check",) if options.check else ("Idle",),
                     planner_blocks=info.planner_blocks,
                     max_in_flight=1 if options.send_response else None)
    except ValueError as exc:   # a line longer than the controller's receive buffer
        raise InputError(f"{exc} (the controller's receive buffer)", job.source) from None
    t0 = clock()
    if options.check:
        conv.command("$C", 2.0)
    period = 1.0 / options.poll_hz
    next_poll = t0
    last_ack = t0
    last_status: Status | None = None
    status_after_ack = False
    planner_empty_after_ack = False
    bytes0 = link.bytes_written
    aborted = False
    laser_off_due = False
    lost: str | None = None
    try:
        while not (s.done or s.stopped):
            now = clock()
            for key in (keys() if keys else ""):
                if key in "p " and not s.paused:
                    link.write(s.pause())
                    laser_off_due = job.laser
                elif key in "pr " and s.paused:
                    link.write(s.resume())
                    last_ack = clock()    # the ack watchdog restarts after a pause
                elif key in "aq\x1b":
                    aborted = True
            if aborted:
                break
            link.write(s.bytes_to_send())
            if now >= next_poll:
                link.write(s.poll())
                next_poll = max(next_poll + period, now)
                if progress:
                    progress({"line": s.last_acked_line, "acked": s.acked, "total": s.total,
                              "path": job.path_of_line(s.last_acked_line),
                              "paths": len(job.paths), "paused": s.paused,
                              "state": last_status.state if last_status else "?",
                              "elapsed_s": now - t0})
            for ev in conv.read_events(s):
                if isinstance(ev, (Ok, Error)):
                    last_ack = clock()
                    status_after_ack = planner_empty_after_ack = False
                elif isinstance(ev, Status):
                    last_status = ev
                    if laser_off_due and s.paused and ev.state == "Hold:0":
                        link.write(SPINDLE_STOP)   # laser off while held; ~ restores it
                        laser_off_due = False
                    status_after_ack = True
                    bf = ev.get("Bf")
                    if bf and info.planner_blocks is not None:
                        try:
                            planner_empty_after_ack = (int(bf.split(",")[0])
                                                       >= info.planner_blocks)
                        except ValueError:
                            pass
                    elif ev.state == "Idle":
                        planner_empty_after_ack = True
            now = clock()
            if now - conv.last_rx > options.silence_s:
                lost = (f"the controller stopped answering: no reply to status polls for "
                        f"{now - conv.last_rx:.1f} s")
                break
            if (s.in_flight and not s.paused and now - last_ack > options.ack_s
                    and status_after_ack and last_status is not None
                    and last_status.state == "Idle"):
                lost = (f"{len(s.in_flight)} line(s) from line {s.in_flight[0]} were never "
                        f"acknowledged although the controller is Idle "
                        f"({now - last_ack:.1f} s): acknowledgements or bytes were lost")
                break
    except KeyboardInterrupt:
        aborted = True
    elapsed = clock() - t0
    sent_bytes = link.bytes_written - bytes0

    def earliest_unfinished() -> int | None:
        if s.acked == 0:
            idx = 0
        elif planner_empty_after_ack:
            idx = s.acked
        else:
            idx = max(0, s.acked - (info.planner_blocks or 15))
        if isinstance(s.error, Error) and not options.check:
            idx = min(idx, s.acked - 1)
        if idx >= s.total:
            return None
        k = job.first_path_from(s.line_number(idx))
        if k is not None and job.resume_from_path is not None:
            k = max(k, job.resume_from_path)   # the header lines of a resumed run
        return k

    def result(status: StreamStatus, message: str, resume: bool = True) -> StreamResult:
        return StreamResult(status, message, s.total, s.sent, s.acked, elapsed,
                            tuple(s.errors), s.last_acked_line,
                            earliest_unfinished() if resume and job.paths else None,
                            sent_bytes)

    if aborted:
        _hold_then_reset(conv, s, options.hold_s)
        return result(StreamStatus.ABORTED,
                      f"aborted by the user after line {s.last_acked_line}: feed hold, "
                      "then soft reset")
    if lost is not None:
        link.write(b"!")
        return result(StreamStatus.LOST, f"{lost}; feed hold sent, the job was stopped")
    if s.state == "error":
        err = s.error
        _hold_then_reset(conv, s, options.hold_s)
        return result(StreamStatus.ERROR, f"line {err.line}: error:{err.code} "
                      f"({err.meaning}); the stream halted and the controller was held "
                      f"and reset so that no buffered line runs")
    if s.state == "alarm":
        a = s.error
        if a.code == 3 and s.reset_seen is None:   # a reset while moving: its banner follows
            conv.wait_for(lambda e: isinstance(e, Banner), 0.5, parser=s)
        what = f"ALARM:{a.code} ({a.meaning})" if a.code else a.meaning
        lost_text = ""
        if s.reset_seen is not None:
            r = s.reset_seen
            lost_text = (f"; the controller reset: {r.lost} line(s) in flight from line "
                         f"{r.first_lost} were lost and nothing was resumed")
        return result(StreamStatus.ALARM, f"{what} at about line {a.line}; the stream "
                      f"halted{lost_text}; check the machine, then home or unlock it "
                      "yourself")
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
