"""In-process GRBL 1.1 emulator for tests (issue 6, item 5), written from ../shared/GRBL.md.

Byte-level model:

* ``feed(data)``: real-time bytes (``? ! ~ 0x18`` and 0x80-0xFF) are picked out wherever
  they appear, even mid-line or inside a comment, and never stored. Every other byte goes
  into a strict ``rx_size``-byte receive ring; a byte that does not fit is **dropped** and
  counted in :attr:`dropped` (GRBL's overflow is silent).
* ``step()``: one tick of the main loop / planner. First the planner executes one block
  (unless in feed hold), then at most one line is taken from the ring (a line ends at
  ``\\r`` **or** ``\\n``, so ``\\r\\n`` is two lines and two ``ok``s) and answered with
  ``ok`` or ``error:N``. A motion line waits while the planner is full, as in GRBL.
* ``read()``: bytes the controller has written. A line's response is held back for
  ``latency_lines`` steps after the line was processed; pushed messages (status, alarms,
  banner) come at once.
"""

from __future__ import annotations

from collections import deque

__all__ = ["Emulator", "BANNER"]

BANNER = b"\r\nGrbl 1.1h ['$' for help]\r\n"
_WORD_LETTERS = set("FGIJKLMNPRSTXYZ")
_LINE_MAX = 80


class Emulator:
    def __init__(self, latency_lines: int = 0, rx_size: int = 128, planner_blocks: int = 15,
                 errors: dict | None = None):
        """``errors`` maps a 1-based line count (lines processed since the last reset) or
        an exact line text to the error code it should get."""
        self.latency_lines = latency_lines
        self.rx_size = rx_size
        self.planner_blocks = planner_blocks
        self.errors = dict(errors or {})
        self.dropped = 0
        self.realtime: list[int] = []      # every real-time byte seen, in order
        self.received_lines: list[bytes] = []  # every line processed (for tests)
        self._out = bytearray()
        self._clock = 0
        self._pending: deque[tuple[int, bytes]] = deque()  # (release tick, bytes)
        self.check_mode = False
        self.alarm_code: int | None = None
        self._boot()
        self._out += BANNER

    def _boot(self) -> None:
        self._ring: deque[int] = deque()
        self._line = bytearray()
        self._planner: deque[bytes] = deque()
        self._pending.clear()
        self.hold = False
        self.lines_since_reset = 0

    # -- host side
    def feed(self, data: bytes) -> None:
        for b in data:
            if b == 0x3F:                   # '?'
                self._out += self._status()
            elif b == 0x21:                 # '!'
                if self._planner:
                    self.hold = True
                self.realtime.append(b)
            elif b == 0x7E:                 # '~'
                self.hold = False
                self.realtime.append(b)
            elif b == 0x18:
                self.realtime.append(b)
                self.soft_reset()
            elif b >= 0x80:                 # overrides, safety door, jog cancel: ignored
                self.realtime.append(b)
            elif len(self._ring) >= self.rx_size:
                self.dropped += 1
            else:
                self._ring.append(b)

    def read(self) -> bytes:
        self._release()
        out, self._out = bytes(self._out), bytearray()
        return out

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

    def idle(self) -> bool:
        """Nothing left to do: ring empty, no partial line, planner empty, no pending."""
        return not (self._ring or self._line or self._planner or self._pending)

    def step(self) -> None:
        self._clock += 1
        if self._planner and not self.hold:
            self._planner.popleft()
        self._take_line()
        self._release()

    def _release(self) -> None:
        while self._pending and self._pending[0][0] <= self._clock:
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
        return (b"<%s|MPos:0.000,0.000,0.000|Bf:%d,%d|FS:0,0>\r\n"
                % (self.state.encode(), avail, rx))

    def _take_line(self) -> None:
        # Like grbl's main loop: move characters out of the ring into the line buffer up
        # to the first terminator, freeing ring space even for a partial line.
        if len(self._planner) >= self.planner_blocks:
            return  # planner full: grbl blocks in plan_buffer_line, reads nothing
        while self._ring:
            b = self._ring.popleft()
            if b in (0x0A, 0x0D):
                line, self._line = bytes(self._line), bytearray()
                self._respond(self._execute(line))
                return
            self._line.append(b)

    def _respond(self, msgs: bytes) -> None:
        self._pending.append((self._clock + self.latency_lines, msgs))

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
        err = _parse_words(block)
        if err:
            return b"error:%d\r\n" % err
        if not self.check_mode and any(axis in block for axis in "XYZ"):
            self._planner.append(block.encode())  # one motion block
        return b"ok\r\n"

    def _system(self, block: str) -> bytes:
        busy = bool(self._planner) or self.state not in ("Idle", "Check", "Alarm")
        if block == "$C":
            if busy:
                return b"error:8\r\n"
            if self.check_mode:
                self.check_mode = False
                self.soft_reset()
                return b"[MSG:Disabled]\r\nok\r\n"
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
            return (b"$30=1000\r\n$32=1\r\n$130=400.000\r\n$131=400.000\r\n"
                    b"$132=50.000\r\nok\r\n")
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


def _parse_words(block: str) -> int:
    i = 0
    while i < len(block):
        letter = block[i]
        if not letter.isalpha():
            return 1
        if letter not in _WORD_LETTERS:
            return 20
        j = i + 1
        while j < len(block) and (block[j].isdigit() or block[j] in ".-+"):
            j += 1
        number = block[i + 1:j]
        try:
            float(number)
        except ValueError:
            return 2
        i = j
    return 0
