"""Sans-IO GRBL streaming core: bytes in, bytes out, events (issue 6, item 4).

No serial port here. A transport feeds whatever it reads to :meth:`Streamer.receive`,
writes what :meth:`Streamer.bytes_to_send` returns, and writes the real-time bytes from
:meth:`pause`, :meth:`resume`, :meth:`abort` and :meth:`poll` whenever it likes (they skip
the controller's receive buffer, so they are never counted).

Protocol facts follow ../shared/GRBL.md: character counting against the RX size, one
``ok``/``error:N`` per line freeing the oldest line in flight, everything else pushed and
never counted, a reset banner meaning every line in flight is gone, and "done" meaning
idle after the last ``ok`` (the last ``ok`` only means "planned").
"""

from __future__ import annotations

import re
from collections import deque
from dataclasses import dataclass
from typing import Iterable, Union

__all__ = [
    "ERRORS", "ALARMS", "REALTIME", "Event", "Ok", "Error", "Alarm", "Status", "Banner",
    "Message", "Reset", "Done", "Unknown", "Streamer", "error_meaning", "alarm_meaning",
]

# Bytes GRBL acts on wherever they appear; a job line must never contain them.
REALTIME = frozenset(b"?!~\x18")

# grbl 1.1 error codes (doc/markdown/interface.md), the common ones.
ERRORS: dict[int, str] = {
    1: "G-code words consist of a letter and a value; letter was not found",
    2: "Numeric value format is not valid or missing an expected value",
    3: "'$' system command was not recognized or supported",
    4: "Negative value received for an expected positive value",
    5: "Homing cycle is not enabled via settings",
    8: "'$' command cannot be used unless Grbl is IDLE",
    9: "G-code locked out during alarm or jog state",
    10: "Soft limits cannot be enabled without homing also enabled",
    11: "Max characters per line exceeded",
    13: "Safety door detected as opened and door state initiated",
    15: "Jog target exceeds machine travel",
    16: "Jog command with no '=' or contains prohibited g-code",
    17: "Laser mode requires PWM output",
    20: "Unsupported or invalid g-code command found in block",
    21: "More than one g-code command from same modal group found in block",
    22: "Feed rate has not yet been set or is undefined",
    23: "G-code command in block requires an integer value",
    24: "Two G-code commands that both require XYZ axis words in the block",
    25: "A G-code word was repeated in the block",
    26: "A G-code command requires XYZ axis words in the block, but none were detected",
    27: "N line number value is not within the valid range of 1 - 9,999,999",
    28: "A G-code command is missing some required P or L value words",
    29: "Unsupported work coordinate system (only G54-G59)",
    30: "G53 requires either a G0 seek or G1 feed motion mode to be active",
    31: "Unused axis words in the block while G80 motion mode cancel is active",
    32: "G2/G3 arc has no XYZ axis words in the selected plane",
    33: "The motion command has an invalid target",
    34: "G2/G3 arc with radius definition had a mathematical error",
    35: "G2/G3 arc with offset definition is missing the IJK offset word",
    36: "Unused, leftover G-code words that aren't used by any command in the block",
    37: "G43.1 cannot apply an offset to an axis other than its configured axis",
    38: "Tool number greater than max supported value",
}

# grbl 1.1 alarm codes.
ALARMS: dict[int, str] = {
    1: "Hard limit triggered; position likely lost, re-home",
    2: "Soft limit: motion target exceeds machine travel",
    3: "Reset while in motion; position likely lost, re-home",
    4: "Probe fail: probe not in the expected initial state",
    5: "Probe fail: probe did not contact the workpiece",
    6: "Homing fail: reset during active homing cycle",
    7: "Homing fail: safety door opened during homing",
    8: "Homing fail: pull-off failed to clear limit switch",
    9: "Homing fail: could not find limit switch",
}


def error_meaning(code: int) -> str:
    return ERRORS.get(code, f"unknown error {code}")


def alarm_meaning(code: int) -> str:
    return ALARMS.get(code, f"unknown alarm {code}")


# --------------------------------------------------------------------------- events


@dataclass(frozen=True)
class Ok:
    """``ok`` for job line ``line`` (1-based, in the caller's list)."""
    line: int


@dataclass(frozen=True)
class Error:
    """``error:N`` for job line ``line``; the stream has stopped."""
    line: int
    code: int
    meaning: str


@dataclass(frozen=True)
class Alarm:
    """``ALARM:N`` (or an ``Alarm`` status); ``line`` is the oldest line in flight, else
    the last acknowledged one (0 if none) — the best guess at what was running."""
    code: int
    meaning: str
    line: int


@dataclass(frozen=True)
class Status:
    """``<State|Key:val|...>``; ``state`` is e.g. ``Idle``, ``Run``, ``Hold:0``."""
    state: str
    fields: tuple[tuple[str, str], ...] = ()

    def get(self, key: str) -> str | None:
        for k, v in self.fields:
            if k == key:
                return v
        return None


@dataclass(frozen=True)
class Banner:
    """``Grbl 1.1h ['$' for help]`` (after power-up or a soft reset)."""
    version: str


@dataclass(frozen=True)
class Reset:
    """The controller reset mid-job: ``lost`` lines in flight will never be acknowledged
    (``first_lost`` is the oldest, 0 if none). The stream has stopped and never resumes
    by itself."""
    lost: int
    first_lost: int


@dataclass(frozen=True)
class Message:
    """A pushed ``[...]`` message or ``$N=value`` setting line: never counted."""
    text: str


@dataclass(frozen=True)
class Done:
    """Every line acknowledged and the controller reported Idle after the last ``ok``."""
    lines: int


@dataclass(frozen=True)
class Unknown:
    """A line we could not parse (malformed status, stray ``ok``): reported, never fatal."""
    text: str


Event = Union[Ok, Error, Alarm, Status, Banner, Reset, Message, Done, Unknown]

_BANNER = re.compile(r"^Grbl\s+(\S+)\s+\['\$' for help\]")
_ERROR = re.compile(r"^error:(\d+)$")
_ALARM = re.compile(r"^ALARM:(\d+)$")
_SETTING = re.compile(r"^\$\d+=")


# --------------------------------------------------------------------------- streamer


class Streamer:
    """Character-counting GRBL streamer for one job.

    ``lines`` are str or bytes without their newline; blank lines are skipped (no bytes
    wasted) but keep their numbers, so every line number reported is 1-based in ``lines``.
    A line containing a real-time byte, a non-ASCII byte, or too long to ever fit
    ``rx_size`` raises ``ValueError`` up front.

    States: ``streaming`` → ``draining`` (all sent) → ``done``; or stopped in ``error``,
    ``alarm``, ``reset`` or ``aborted``. Once stopped, nothing more is ever sent.
    """

    def __init__(self, lines: Iterable[str | bytes], rx_size: int = 127, *,
                 numbers: Iterable[int] | None = None, halt_on_error: bool = True,
                 idle_states: tuple[str, ...] = ("Idle",), planner_blocks: int | None = None,
                 max_in_flight: int | None = None):
        """``numbers`` gives each line's number for reports (default 1, 2, ...; a resumed
        job passes the original file's numbers). ``halt_on_error=False`` keeps streaming
        after ``error:N`` (a ``$C`` dry run lists every error; all are in
        :attr:`errors`). ``idle_states`` are the states that count as finished after the
        last ``ok`` (``("Check",)`` in check mode). With ``planner_blocks`` a status report
        carrying ``Bf:`` must also show the planner empty. ``max_in_flight=1`` is the
        send-response protocol (one line, then wait for its reply)."""
        if rx_size < 2:
            raise ValueError("rx_size must be at least 2")
        self.rx_size = rx_size
        self.halt_on_error = halt_on_error
        self.idle_states = tuple(idle_states)
        self.planner_blocks = planner_blocks
        self.max_in_flight = max_in_flight
        self.errors: list[Error] = []
        self._queue: list[tuple[int, bytes]] = []  # (source line, bytes incl. b"\n")
        lines = list(lines)
        numbers = list(numbers) if numbers is not None else list(range(1, len(lines) + 1))
        if len(numbers) != len(lines):
            raise ValueError(f"{len(numbers)} line numbers for {len(lines)} lines")
        for number, raw in zip(numbers, lines):
            data = raw.encode("ascii") if isinstance(raw, str) else bytes(raw)
            data = data.rstrip(b"\r\n").strip()
            if not data:
                continue
            bad = [b for b in data if b in REALTIME or b > 0x7E or (b < 0x20 and b != 0x09)]
            if bad:
                raise ValueError(f"line {number}: contains byte 0x{bad[0]:02x} "
                                 "(real-time, control or non-ASCII)")
            if len(data) + 1 > rx_size:
                raise ValueError(f"line {number}: {len(data) + 1} bytes never fit "
                                 f"an RX buffer of {rx_size}")
            self._queue.append((number, data + b"\n"))
        self.total = len(self._queue)
        self._next = 0                                   # index into _queue
        self._in_flight: deque[tuple[int, int]] = deque()  # (source line, length)
        self.buffered = 0                                # bytes in flight
        self.acked = 0
        self.last_acked_line = 0
        self.state = "streaming" if self.total else "draining"
        self.paused = False
        self.error: Error | Alarm | Reset | None = None
        self.reset_seen: Reset | None = None   # a banner mid-job, whatever stopped us first
        self.behind_error: list[int] = []      # lines in flight behind the error line
        self.acked_at_error = 0
        self._partial = b""

    def line_number(self, index: int) -> int:
        """Source line number of the ``index``-th line sent (0-based)."""
        return self._queue[index][0]

    # -- properties
    @property
    def done(self) -> bool:
        return self.state == "done"

    @property
    def stopped(self) -> bool:
        return self.state in ("error", "alarm", "reset", "aborted")

    @property
    def in_flight(self) -> list[int]:
        """Source line numbers sent but not yet acknowledged, oldest first."""
        return [n for n, _ in self._in_flight]

    @property
    def sent(self) -> int:
        return self._next

    # -- bytes out
    def bytes_to_send(self) -> bytes:
        """Whole lines that fit the controller's RX buffer now (may be b"")."""
        if self.state != "streaming" or self.paused:
            return b""
        out = bytearray()
        while self._next < self.total:
            number, data = self._queue[self._next]
            if self.buffered + len(data) > self.rx_size:
                break
            if self.max_in_flight is not None and len(self._in_flight) >= self.max_in_flight:
                break
            out += data
            self.buffered += len(data)
            self._in_flight.append((number, len(data)))
            self._next += 1
        if self._next == self.total:
            self.state = "draining"
        return bytes(out)

    def poll(self) -> bytes:
        return b"?"

    def pause(self) -> bytes:
        """Feed hold. Sending stops until :meth:`resume` (lines already in the controller
        stay planned). For a laser job the caller may follow up with ``M5``."""
        if not self.stopped:
            self.paused = True
        return b"!"

    def resume(self) -> bytes:
        self.paused = False
        return b"~"

    def abort(self) -> bytes:
        """Feed hold then soft reset: decelerate, then flush everything."""
        if self.state != "done":
            self.state = "aborted"
        self._in_flight.clear()
        self.buffered = 0
        return b"!\x18"

    # -- bytes in
    def receive(self, data: bytes) -> list[Event]:
        """Parse whatever the controller sent; partial lines are kept for next time."""
        buf = self._partial + data
        *complete, self._partial = buf.split(b"\n")
        events: list[Event] = []
        for raw in complete:
            text = raw.strip(b"\r").decode("ascii", "replace").strip()
            if text:
                events.extend(self._line(text))
        return events

    def _line(self, text: str) -> list[Event]:
        if text == "ok":
            return self._ack(None)
        m = _ERROR.match(text)
        if m:
            return self._ack(int(m.group(1)))
        m = _ALARM.match(text)
        if m:
            return [self._alarm(int(m.group(1)))]
        if text.startswith("<"):
            return self._status(text)
        m = _BANNER.match(text)
        if m:
            return self._banner(m.group(1))
        if text.startswith("[") or _SETTING.match(text):
            return [Message(text)]
        return [Unknown(text)]

    def _ack(self, code: int | None) -> list[Event]:
        if not self._in_flight or self.state == "alarm":
            # after an alarm grbl runs no line: a later reply is the lock-out error:9 or
            # the ok of the line a reset interrupted (protocol.c), never progress
            return [Unknown("ok" if code is None else f"error:{code}")]
        number, length = self._in_flight.popleft()
        self.buffered -= length
        self.acked += 1
        self.last_acked_line = number
        if code is None:
            return [Ok(number)]
        ev = Error(number, code, error_meaning(code))
        self.errors.append(ev)
        if self.halt_on_error and not self.stopped:
            self.state = "error"
            self.error = ev
            # lines sent after it: grbl parses and runs them all the same (GRBL.md)
            self.behind_error = [n for n, _ in self._in_flight]
            self.acked_at_error = self.acked
        return [ev]

    def _alarm(self, code: int) -> Alarm:
        line = self._in_flight[0][0] if self._in_flight else self.last_acked_line
        ev = Alarm(code, alarm_meaning(code), line)
        if self.state != "done" and not self.stopped:
            self.state = "alarm"
            self.error = ev
        return ev

    def _status(self, text: str) -> list[Event]:
        if not text.endswith(">") or len(text) < 3:
            return [Unknown(text)]
        parts = text[1:-1].split("|")
        state = parts[0]
        if not state:
            return [Unknown(text)]
        fields = []
        for part in parts[1:]:
            key, sep, value = part.partition(":")
            fields.append((key, value) if sep else (part, ""))
        ev = Status(state, tuple(fields))
        events: list[Event] = [ev]
        if state.startswith("Alarm") and self.state in ("streaming", "draining"):
            alarm = Alarm(0, "controller reports Alarm state", self._alarm_line())
            self.state, self.error = "alarm", alarm
            events.append(alarm)
        elif (state in self.idle_states and self.state == "draining" and not self._in_flight
              and self.acked == self.total and self._planner_empty(ev)):
            self.state = "done"
            events.append(Done(self.total))
        return events

    def _planner_empty(self, status: Status) -> bool:
        bf = status.get("Bf")
        if bf is None or self.planner_blocks is None:
            return True
        try:
            return int(bf.split(",")[0]) >= self.planner_blocks
        except ValueError:
            return False

    def _alarm_line(self) -> int:
        return self._in_flight[0][0] if self._in_flight else self.last_acked_line

    def _banner(self, version: str) -> list[Event]:
        events: list[Event] = [Banner(version)]
        started = self._next > 0
        if started and self.state not in ("done", "aborted", "reset"):
            # Also after ALARM:3 (reset while moving): the alarm stays the recorded cause,
            # but the lines in flight are gone all the same.
            first = self._in_flight[0][0] if self._in_flight else 0
            ev = Reset(len(self._in_flight), first)
            self.reset_seen = ev
            if not self.stopped:
                self.state, self.error = "reset", ev
            events.append(ev)
        self._in_flight.clear()
        self.buffered = 0
        return events
