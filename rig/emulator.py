"""A GRBL 1.1 emulator for tests and dry runs (issue 6, item 5), written from ../shared/GRBL.md.

Three layers, each usable alone:

:class:`Emulator` — the controller, in process, with no clock of its own.
    * ``feed(data)``: real-time bytes (``? ! ~ 0x18`` and 0x80-0xFF) are picked out
      wherever they appear, even mid-line or inside a comment, and never stored. Every
      other byte goes into a strict ``rx_size``-byte receive ring; a byte that does not
      fit is **dropped** and counted in :attr:`dropped` (GRBL's overflow is silent).
    * ``step()``: one tick of the main loop: the planner executes one block
      (:meth:`execute_block`, unless in feed hold), then at most one line is taken from
      the ring (:meth:`take_line`; a line ends at ``\\r`` **or** ``\\n``, so ``\\r\\n``
      is two lines and two ``ok``s) and answered with ``ok`` or ``error:N``. A motion
      line waits while the planner is full, as in GRBL.
    * ``read()``: bytes the controller has written. A line's response is held back for
      ``latency_lines`` ticks (or ``latency_s`` seconds of ``clock``); pushed messages
      (status, alarms, banner) come at once.
    * Settings ``$$`` / ``$N=value`` (``$20`` soft limits with ``$130..$132`` travel,
      ``$32`` laser mode), ``$I``, ``$#``, ``$G``, ``$C`` check mode, ``$X``; soft limits
      raise ``ALARM:2`` for a target outside machine travel ``[-$13N, 0]``.

:class:`Wire` — the emulator in real time behind a serial line of ``baud`` (8-N-1, ten
    bit times per byte) in both directions: bytes written by the host arrive at the
    controller at line rate, lines are parsed as soon as they are complete, a planner
    block takes ``block_time_s``, and replies travel back at line rate after the
    acknowledgement latency. :meth:`Wire.advance` brings everything up to "now"; it is
    driven by the two transports below.

:class:`PtyEmulator` — a :class:`Wire` behind a real pseudo-terminal (``os.openpty``),
    driven by a thread; :attr:`PtyEmulator.port` is a device path any serial program can
    open. :meth:`PtyEmulator.vanish` closes the master side, which is what a host sees
    when a USB adapter is pulled. The pyserial URL handler ``grblemu://`` (module
    :mod:`rig.urlhandler.protocol_grblemu`) runs a :class:`Wire` without threads.
"""

from __future__ import annotations

import os
import select
import threading
import time
from collections import deque
from typing import Callable

__all__ = ["Emulator", "Wire", "PtyEmulator", "BANNER", "DEFAULT_SETTINGS"]

BANNER = b"\r\nGrbl 1.1h ['$' for help]\r\n"
_WORD_LETTERS = set("FGIJKLMNPRSTXYZ")
_LINE_MAX = 80

DEFAULT_SETTINGS: dict[int, float] = {
    10: 2,         # status report mask: WPos, with buffer data (Bf)
    11: 0.010,     # junction deviation, mm
    20: 0,         # soft limits off
    22: 0,         # homing off
    30: 1000,      # max spindle / laser S
    31: 0,
    32: 1,         # laser mode on
    110: 6000, 111: 6000, 112: 1000,   # max rates, mm/min
    120: 500, 121: 500, 122: 100,      # accelerations, mm/s^2
    130: 400, 131: 400, 132: 50,       # max travel, mm
}
"""The settings a fresh emulator reports (a small laser: 400 x 400 mm bed)."""


def _fmt(v: float) -> bytes:
    return b"%d" % v if isinstance(v, int) else b"%.3f" % v


class Emulator:
    """The controller: receive ring, line parser, planner, settings (see module notes)."""

    def __init__(self, latency_lines: int = 0, rx_size: int = 128, planner_blocks: int = 15,
                 errors: dict | None = None, settings: dict[int, float] | None = None, *,
                 clock: Callable[[], float] | None = None, latency_s: float = 0.0):
        """``errors`` maps a 1-based line count (lines processed since the last reset) or
        an exact line text to the error code it should get. With ``clock`` (e.g.
        ``time.monotonic``) replies are delayed by ``latency_s`` seconds of that clock
        instead of ``latency_lines`` ticks."""
        self.latency_lines = latency_lines
        self.rx_size = rx_size
        self.planner_blocks = planner_blocks
        self.errors = dict(errors or {})
        self.settings = dict(DEFAULT_SETTINGS)
        self.settings.update(settings or {})
        self.offsets = {"G54": (0.0, 0.0, 0.0), "G92": (0.0, 0.0, 0.0)}
        self.clock = clock
        self.latency_s = latency_s
        self.dropped = 0
        self.realtime: list[int] = []          # every real-time byte seen, in order
        self.received_lines: list[bytes] = []  # every line processed (for tests)
        self.responses = 0                     # ok / error replies produced
        self._out = bytearray()
        self._ticks = 0
        self._pending: deque[tuple[float, bytes]] = deque()  # (release time, bytes)
        self.check_mode = False
        self.alarm_code: int | None = None
        self.position = [0.0, 0.0, 0.0]        # machine position of the executed blocks
        # fault injection for tests: replies to lines vanish / the controller falls silent
        self.drop_replies = False
        self.mute = False
        self.spindle_stopped = False           # 0x9E in a hold
        self._boot()
        self._out += BANNER

    def _now(self) -> float:
        return self.clock() if self.clock is not None else float(self._ticks)

    def _boot(self) -> None:
        self._ring: deque[int] = deque()
        self._line = bytearray()
        self._planner: deque[tuple[float, float, float]] = deque()
        self._pending.clear()
        self.hold = False
        self.lines_since_reset = 0
        self._target = list(self.position)     # modal position of the parser (machine)

    # -- host side
    def feed(self, data: bytes) -> None:
        for b in data:
            if b == 0x3F:                   # '?'
                self._out += self._status()
            elif b == 0x21:                 # '!'
                if self._planner:
                    self.hold = True
                self.realtime.append(b)
            elif b == 0x7E:                 # '~' (restores a stopped spindle first)
                self.hold = False
                self.spindle_stopped = False
                self.realtime.append(b)
            elif b == 0x18:
                self.realtime.append(b)
                self.soft_reset()
            elif b == 0x9E:                 # spindle / laser stop override, hold only
                if self.hold:             # (the emulator's hold completes at once)
                    self.spindle_stopped = not self.spindle_stopped
                self.realtime.append(b)
            elif b >= 0x80:                 # other overrides, safety door, jog cancel
                self.realtime.append(b)
            elif len(self._ring) >= self.rx_size:
                self.dropped += 1
            else:
                self._ring.append(b)

    def read(self) -> bytes:
        self._release()
        out, self._out = bytes(self._out), bytearray()
        return b"" if self.mute else out

    # -- controller side
    @property
    def state(self) -> str:
        if self.alarm_code is not None:
            return "Alarm"
        if self.check_mode:
            return "Check"
        if self.hold:
            return "Hold:0"
        return "Run" if self._planner else "Idle"

    @property
    def ring_used(self) -> int:
        return len(self._ring)

    @property
    def planner_used(self) -> int:
        return len(self._planner)

    def idle(self) -> bool:
        """Nothing left to do: ring empty, no partial line, planner empty, no pending."""
        return not (self._ring or self._line or self._planner or self._pending)

    def step(self) -> None:
        self._ticks += 1
        self.execute_block()
        self.take_line()
        self._release()

    def execute_block(self) -> bool:
        """Finish the oldest planner block (unless held); True if one was executed."""
        if self._planner and not self.hold:
            self.position = list(self._planner.popleft())
            return True
        return False

    def take_line(self) -> bool:
        """Parse and answer one complete line from the ring; True if one was taken.

        Like grbl's main loop, characters move out of the ring into the line buffer up to
        the first terminator, freeing ring space even for a partial line; nothing is read
        while the planner is full (grbl blocks in ``plan_buffer_line``)."""
        if len(self._planner) >= self.planner_blocks:
            return False
        while self._ring:
            b = self._ring.popleft()
            if b in (0x0A, 0x0D):
                line, self._line = bytes(self._line), bytearray()
                self._respond(self._execute(line))
                return True
            self._line.append(b)
        return False

    def has_line(self) -> bool:
        return 0x0A in self._ring or 0x0D in self._ring

    def _release(self) -> None:
        now = self._now()
        while self._pending and self._pending[0][0] <= now:
            self._out += self._pending.popleft()[1]

    def run(self, max_steps: int = 100_000) -> None:
        """Step until idle (tests)."""
        for _ in range(max_steps):
            if self.idle():
                return
            self.step()
        raise RuntimeError("emulator did not go idle")

    def alarm(self, code: int) -> None:
        """Raise ``ALARM:code`` now (e.g. 1 hard limit): motion stops, G-code locked out."""
        self.alarm_code = code
        self._planner.clear()
        self.hold = False
        self._out += b"ALARM:%d\r\n" % code

    def soft_reset(self) -> None:
        moving = bool(self._planner) and not self.hold
        self._boot()
        if moving:
            self.alarm_code = 3
            self._out += b"ALARM:3\r\n"
        if self.check_mode:
            self.check_mode = False
        self._out += BANNER
        if self.alarm_code is not None:
            self._out += b"[MSG:'$H'|'$X' to unlock]\r\n"

    # -- internals
    def _status(self) -> bytes:
        avail = self.planner_blocks - len(self._planner)
        rx = self.rx_size - len(self._ring)
        wco = [a + b for a, b in zip(self.offsets["G54"], self.offsets["G92"])]
        w = [p - o for p, o in zip(self.position, wco)]
        return (b"<%s|WPos:%.3f,%.3f,%.3f|Bf:%d,%d|FS:0,0>\r\n"
                % (self.state.encode(), w[0], w[1], w[2], avail, rx))

    def _respond(self, msgs: bytes) -> None:
        if b"ok\r\n" in msgs or b"error:" in msgs:
            self.responses += 1
        if self.drop_replies:
            return
        delay = self.latency_s if self.clock is not None else self.latency_lines
        self._pending.append((self._now() + delay, msgs))

    def _execute(self, raw: bytes) -> bytes:
        self.received_lines.append(raw)
        self.lines_since_reset += 1
        text = raw.decode("ascii", "replace")
        code = self.errors.get(self.lines_since_reset, self.errors.get(text))
        if code is not None:
            return b"error:%d\r\n" % code
        block, err = _clean(text)
        if err:
            return b"error:%d\r\n" % err
        if not block:
            return b"ok\r\n"
        if block.startswith("$"):
            return self._system(block)
        if self.alarm_code is not None:
            return b"error:9\r\n"
        words, err = _parse_words(block)
        if err:
            return b"error:%d\r\n" % err
        target = list(self._target)
        moved = False
        wco = [a + b for a, b in zip(self.offsets["G54"], self.offsets["G92"])]
        for letter, value in words:
            if letter in "XYZ":
                k = "XYZ".index(letter)
                target[k] = value + wco[k]
                moved = True
        if not moved:
            return b"ok\r\n"
        if self.settings.get(20) and not self.check_mode:
            for k in range(3):
                if not -float(self.settings.get(130 + k, 0)) - 1e-9 <= target[k] <= 1e-9:
                    # grbl: a soft-limit violation halts and alarms before the move
                    self.alarm(2)
                    return b"ok\r\n"  # the line itself parsed; what follows is locked out
        self._target = target
        if not self.check_mode:
            self._planner.append(tuple(target))  # one motion block
        return b"ok\r\n"

    def _system(self, block: str) -> bytes:
        busy = bool(self._planner) or self.state not in ("Idle", "Check", "Alarm")
        if block == "$C":
            if busy:
                return b"error:8\r\n"
            if self.check_mode:
                # grbl answers, then resets (buffers flushed, banner) on leaving check mode
                self.check_mode = False
                self._boot()
                return b"[MSG:Disabled]\r\nok\r\n" + BANNER
            self.check_mode = True
            return b"[MSG:Enabled]\r\nok\r\n"
        if block == "$X":
            self.alarm_code = None
            return b"[MSG:Caution: Unlocked]\r\nok\r\n"
        if block == "$G":
            return b"[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\nok\r\n"
        if busy:
            return b"error:8\r\n"
        if block == "$I":
            return (b"[VER:1.1h.20190825:]\r\n[OPT:V,%d,%d]\r\nok\r\n"
                    % (self.planner_blocks, self.rx_size))
        if block == "$$":
            return b"".join(b"$%d=%s\r\n" % (k, _fmt(v)) for k, v in
                            sorted(self.settings.items())) + b"ok\r\n"
        if block == "$#":
            return b"".join(b"[%s:%.3f,%.3f,%.3f]\r\n" % (name.encode(), *xyz)
                            for name, xyz in self.offsets.items()) + b"ok\r\n"
        if block[1:2].isdigit() and "=" in block:
            key, _, value = block[1:].partition("=")
            try:
                self.settings[int(key)] = float(value) if "." in value else int(value)
            except ValueError:
                return b"error:2\r\n"
            return b"ok\r\n"
        return b"error:3\r\n"


def _clean(text: str) -> tuple[str, int]:
    """Strip spaces and comments, upper-case; error 11 beyond 80 characters."""
    out = []
    depth = False
    for ch in text:
        if depth:
            if ch == ")":
                depth = False
            continue
        if ch == "(":
            depth = True
        elif ch == ";":
            break
        elif ch not in " \t":
            out.append(ch.upper())
    block = "".join(out)
    return block, (11 if len(block) > _LINE_MAX else 0)


def _parse_words(block: str) -> tuple[list[tuple[str, float]], int]:
    words = []
    i = 0
    while i < len(block):
        letter = block[i]
        if not letter.isalpha():
            return words, 1
        if letter not in _WORD_LETTERS:
            return words, 20
        j = i + 1
        while j < len(block) and (block[j].isdigit() or block[j] in ".-+"):
            j += 1
        try:
            value = float(block[i + 1:j])
        except ValueError:
            return words, 2
        words.append((letter, value))
        i = j
    return words, 0


# --------------------------------------------------------------------------- real time


class Wire:
    """An :class:`Emulator` in real time behind a serial line (see the module notes).

    The host side calls :meth:`send` with bytes it writes and :meth:`receive` for bytes
    that have arrived; :meth:`advance` moves the line, the parser and the planner up to
    ``now`` and must be called often (every millisecond or so).
    """

    def __init__(self, emulator: Emulator | None = None, *, baud: int = 115200,
                 ack_latency_s: float = 0.0, block_time_s: float = 0.001,
                 clock: Callable[[], float] = time.monotonic):
        self.clock = clock
        self.emulator = emulator if emulator is not None else Emulator()
        self.emulator.clock = clock
        self.emulator.latency_s = ack_latency_s
        self.byte_time = 10.0 / baud
        self.block_time_s = block_time_s
        self._to_controller = bytearray()
        self._to_host = bytearray()
        self._arrived = bytearray()
        now = clock()
        self._rx_clock = now        # when the wire towards the controller is free again
        self._tx_clock = now
        self._next_block = now
        self.lock = threading.Lock()
        self.bytes_to_controller = 0

    def send(self, data: bytes) -> None:
        with self.lock:
            if not self._to_controller:   # an idle line starts sending now
                self._rx_clock = max(self._rx_clock, self.clock())
            self._to_controller += data

    def receive(self) -> bytes:
        with self.lock:
            out, self._arrived = bytes(self._arrived), bytearray()
            return out

    def advance(self) -> None:
        with self.lock:
            now = self.clock()
            emu = self.emulator
            # host -> controller at line rate; lines are parsed as they complete
            while self._to_controller and self._rx_clock + self.byte_time <= now:
                self._rx_clock += self.byte_time
                b = self._to_controller[0]
                del self._to_controller[0]
                emu.feed(bytes((b,)))
                self.bytes_to_controller += 1
                if b in (0x0A, 0x0D):
                    while emu.take_line():
                        pass
            # planner: one block per block_time_s of running
            if not emu._planner or emu.hold:
                self._next_block = now + self.block_time_s
            while emu._planner and not emu.hold and self._next_block <= now:
                emu.execute_block()
                self._next_block += self.block_time_s
                while emu.has_line() and emu.take_line():
                    pass
            if not emu._planner:
                self._next_block = max(self._next_block, now)
            out = emu.read()
            if out and not self._to_host:
                self._tx_clock = max(self._tx_clock, now)
            self._to_host += out
            # controller -> host at line rate
            n = 0
            while n < len(self._to_host) and self._tx_clock + self.byte_time <= now:
                self._tx_clock += self.byte_time
                n += 1
            self._arrived += self._to_host[:n]
            del self._to_host[:n]


class PtyEmulator:
    """A :class:`Wire` behind a real pseudo-terminal, run by a background thread.

    Use as a context manager; :attr:`port` is the device path to open (e.g. with
    pyserial at any baud rate: the emulated line rate is the Wire's). :meth:`vanish`
    closes the master side mid-run, as when a USB adapter is pulled out.
    """

    def __init__(self, emulator: Emulator | None = None, *, baud: int = 115200,
                 ack_latency_s: float = 0.0, block_time_s: float = 0.001,
                 tick_s: float = 0.0005):
        import tty

        self.wire = Wire(emulator, baud=baud, ack_latency_s=ack_latency_s,
                         block_time_s=block_time_s)
        self.emulator = self.wire.emulator
        self._master, self._slave = os.openpty()
        tty.setraw(self._master)
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self.tick_s = tick_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="grbl-pty", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        wire, fd = self.wire, self._master
        while not self._stop.is_set():
            try:
                r, _, _ = select.select([fd], [], [], self.tick_s)
                if r:
                    wire.send(os.read(fd, 4096))
                wire.advance()
                out = wire.receive()
                while out:
                    n = os.write(fd, out)
                    out = out[n:]
            except OSError:
                return

    def vanish(self) -> None:
        """Close the master side now: the host's next read or write fails."""
        self._stop.set()
        self._thread.join(timeout=2)
        for fd in (self._master,):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = -1

    def close(self) -> None:
        if self._master >= 0:
            self.vanish()
        try:
            os.close(self._slave)
        except OSError:
            pass

    def __enter__(self) -> "PtyEmulator":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
