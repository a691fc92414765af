"""A GRBL 1.1h emulator for tests and dry runs (issues 6 and 14), faithful where a sender
depends on it.

Every behaviour below is written from gnea/grbl's documents (``doc/markdown/interface.md``,
``commands.md``, ``settings.md``, ``laser_mode.md``) and source (``grbl/protocol.c``,
``gcode.c``, ``report.c``, ``serial.c``, ``limits.c``, ``spindle_control.c``,
``motion_control.c``, ``planner.c``) as facts, each cited where it is used; no code of
grbl's is copied. The G-code parser is :mod:`rig.grbl_parser`.

Three layers, each usable alone:

:class:`Emulator` — the controller, in process, with no clock of its own.
    * ``feed(data)``: real-time bytes (``? ! ~ 0x18`` and 0x80-0xFF) are picked out
      wherever they appear, even mid-line or inside a comment, and never stored. Every
      other byte goes into the receive ring, which holds ``rx_size - 1`` bytes (serial.c:
      a ring buffer keeps one slot free to tell full from empty); a byte that does not
      fit is **dropped** and counted in :attr:`dropped`.
    * The main loop (:meth:`service`) reads the ring into a line (a line ends at ``\\r``
      **or** ``\\n``: ``\\r\\n`` is two lines and two ``ok``), parses it
      (:func:`rig.grbl_parser.parse_block`: grbl's ``error:N`` codes) and runs its actions;
      the line's ``ok`` waits where grbl's does: a full planner, a planner sync before a
      spindle/coolant change or an EEPROM write, a dwell ``G4`` (reported ``Idle`` while
      it runs), program end ``M2``/``M30`` (``[MSG:Pgm End]`` then ``ok`` once the
      planner is empty). No line is read while the machine is held (protocol.c: the
      suspend loop blocks the main program) or locked by a hard or soft limit.
    * Motion: :meth:`step` executes one planner block at once (a discrete tick, for
      sans-IO tests); :meth:`advance` moves the machine for ``dt`` seconds with grbl's
      model: 15 blocks, trapezoids at each block's acceleration (the smallest
      ``$12x / |u_axis|``), entry speeds limited by junction deviation ``$11`` and planned
      backwards so that the last block ends at rest (planner.c), and a feed hold that
      decelerates (``Hold:1``) to a stop (``Hold:0``).
    * Laser (``$32=1``): a block carries its spindle state and power (``G0`` carries 0);
      ``M3`` is constant power, ``M4`` scales it with speed and switches it off at rest.
      Stock 1.1h (``DISABLE_LASER_DURING_HOLD``, config.h) requests the spindle-stop
      override when a hold starts, so the laser goes off when the hold completes; 0x9E
      then *toggles* that override (protocol.c): restoring prints ``[MSG:Restoring
      spindle]`` and lights the laser again, in the hold. ``~`` restores, then resumes.
      :attr:`laser_pwm` is the output (0-255; spindle_control.c's linear map of
      ``$31..$30``).
    * Status ``<State|MPos or WPos|Bf:|FS:|Pn:|WCO:|Ov:|A:>`` as report.c prints it:
      ``Hold:1`` while decelerating, ``Hold:0`` held; ``WCO:`` and ``Ov:`` only every
      10 (idle) or 30/20 (busy) reports, at once after a change of offsets or of the
      spindle, never both in one report; ``A:`` only beside ``Ov:``.
    * Alarms: a soft limit (``$20=1``, a target outside ``[-$13N, 0]`` in machine
      coordinates, checked in check mode too, limits.c) holds a moving machine, then
      resets, prints ``ALARM:2`` and ``[MSG:Reset to continue]`` and blocks everything —
      status requests included — until a soft reset (protocol.c's critical-event loop);
      the line never gets its ``ok`` before that reset, and gets one after it (the
      interrupted ``gc_execute_line`` returns). A hard limit (:meth:`alarm` 1) is the same
      lock. After the reset grbl stays in ``Alarm`` (``[MSG:'$H'|'$X' to unlock]``).
    * Start-up: the banner; with ``blank_eeprom`` first ``error:7`` and the settings dump
      (settings.c restores defaults and prints them). ``$$`` lists the 34 settings of
      1.1h; ``$I``, ``$#``, ``$G``, ``$N``, ``$C``, ``$X``, ``$N=value``.
    * ``read()``: bytes the controller wrote; replies to lines are held back for
      ``latency_lines`` ticks (or ``latency_s`` seconds of ``clock``); status and alarms
      come at once.

    Not modelled: homing, probing (``G38.x`` answers ``error:20``), jogging, the safety
    door, sleep, parking.

:class:`Wire` — the emulator in real time behind a serial line of ``baud`` (8-N-1, ten
    bit times per byte) in both directions; motion runs ``speedup`` times faster than real
    time (1 = real time) so that long jobs can be tried quickly.

:class:`PtyEmulator` — a :class:`Wire` behind a real pseudo-terminal (``os.openpty``),
    driven by a thread; :attr:`PtyEmulator.port` is a device path any serial program can
    open. :meth:`PtyEmulator.vanish` closes the master side, which is what a host sees
    when a USB adapter is pulled. The pyserial URL handler ``grblemu://`` (module
    :mod:`rig.urlhandler.protocol_grblemu`) runs a :class:`Wire` without threads.
"""

from __future__ import annotations

import math
import os
import select
import threading
import time
from collections import deque
from typing import Callable

from .grbl_parser import Block, Modal, parse_block

__all__ = ["Emulator", "Wire", "PtyEmulator", "BANNER", "DEFAULT_SETTINGS", "SETTING_KEYS"]

BANNER = b"\r\nGrbl 1.1h ['$' for help]\r\n"
VERSION = b"[VER:1.1h.20190830:]"
_LINE_MAX = 80

SETTING_KEYS = (0, 1, 2, 3, 4, 5, 6, 10, 11, 12, 13, 20, 21, 22, 23, 24, 25, 26, 27, 30, 31,
                32, 100, 101, 102, 110, 111, 112, 120, 121, 122, 130, 131, 132)
"""The 34 settings ``$$`` lists in grbl 1.1h (settings.md, report.c)."""

_INTEGER_SETTINGS = {0, 1, 2, 3, 4, 5, 6, 10, 13, 20, 21, 22, 23, 26, 30, 31, 32}
# report.c prints these without decimals ($30/$31 with N_DECIMAL_RPMVALUE = 0)

DEFAULT_SETTINGS: dict[int, float] = {
    0: 10, 1: 25, 2: 0, 3: 0, 4: 0, 5: 0, 6: 0,   # grbl's defaults.h (generic)
    10: 2,         # status report mask: WPos (bit 0 clear), with buffer data Bf (bit 1)
    11: 0.010,     # junction deviation, mm
    12: 0.002,     # arc tolerance, mm
    13: 0,         # report mm
    20: 0,         # soft limits off
    21: 0, 22: 0,  # hard limits, homing off
    23: 0, 24: 25.0, 25: 500.0, 26: 250, 27: 1.0,
    30: 1000,      # max spindle / laser S
    31: 0,
    32: 1,         # laser mode on
    100: 80.0, 101: 80.0, 102: 400.0,   # steps/mm
    110: 6000, 111: 6000, 112: 1000,   # max rates, mm/min
    120: 500, 121: 500, 122: 100,      # accelerations, mm/s^2
    130: 400, 131: 400, 132: 50,       # max travel, mm
}
"""The settings a fresh emulator reports (a small laser: 400 x 400 mm bed)."""

# report.c refresh counts (config.h: REPORT_*_REFRESH_*_COUNT)
_WCO_BUSY, _WCO_IDLE, _OVR_BUSY, _OVR_IDLE = 30, 10, 20, 10
_SUBSTEP_S = 0.002


def _fmt(key: int, v: float) -> bytes:
    if key in _INTEGER_SETTINGS:
        return b"%d" % round(v)
    return b"%.3f" % v


class _Planned:
    """A block in the planner with what the motion model needs (mm, mm/s, mm/s^2)."""

    __slots__ = ("block", "length", "unit", "v_nominal", "accel", "max_entry", "exit",
                 "done")

    def __init__(self, block: Block, settings: dict[int, float], inverse_time: bool,
                 f_ovr: int, r_ovr: int):
        self.block = block
        self.length = block.length
        self.unit = tuple((t - s) / self.length for s, t in zip(block.start, block.target))
        rates = [float(settings.get(110 + k, 500.0)) for k in range(3)]
        accels = [float(settings.get(120 + k, 10.0)) for k in range(3)]
        limit_rate = min(r / abs(u) for r, u in zip(rates, self.unit) if abs(u) > 1e-12)
        self.accel = min(a / abs(u) for a, u in zip(accels, self.unit) if abs(u) > 1e-12)
        if block.rapid:
            rate = limit_rate * r_ovr / 100.0
        else:
            feed = block.feed_mm_min * self.length if inverse_time else block.feed_mm_min
            rate = min(feed * f_ovr / 100.0, limit_rate)
        self.v_nominal = rate / 60.0
        self.max_entry = 0.0
        self.exit = 0.0
        self.done = 0.0

    @property
    def remaining(self) -> float:
        return self.length - self.done


class Emulator:
    """The controller: receive ring, parser, planner and motion, laser, settings."""

    def __init__(self, latency_lines: int = 0, rx_size: int = 128, planner_blocks: int = 15,
                 errors: dict | None = None, settings: dict[int, float] | None = None, *,
                 clock: Callable[[], float] | None = None, latency_s: float = 0.0,
                 blank_eeprom: bool = False, laser_off_in_hold: bool = True):
        """``errors`` maps a 1-based line count (lines processed since the last reset) or
        an exact line text to an error code it should get whatever the parser says (fault
        injection). With ``clock`` (e.g. ``time.monotonic``) replies are delayed by
        ``latency_s`` seconds of that clock instead of ``latency_lines`` ticks.
        ``laser_off_in_hold=False`` is a build without ``DISABLE_LASER_DURING_HOLD``."""
        self.latency_lines = latency_lines
        self.rx_size = rx_size
        self.planner_blocks = planner_blocks
        self.errors = dict(errors or {})
        self.settings = dict(DEFAULT_SETTINGS)
        self.settings.update(settings or {})
        self.offsets: dict[str, tuple[float, float, float]] = {
            f"G{n}": (0.0, 0.0, 0.0) for n in (54, 55, 56, 57, 58, 59, 28, 30, 92)}
        self.clock = clock
        self.latency_s = latency_s
        self.laser_off_in_hold = laser_off_in_hold
        self.continuous = False                # set by Wire: holds decelerate in time
        self.dropped = 0
        self.realtime: list[int] = []          # every real-time byte but '?', in order
        self.polls: list[float] = []           # when each '?' arrived (clock or ticks)
        self.received_lines: list[bytes] = []  # every line processed (for tests)
        self.responses = 0                     # ok / error replies produced
        self.pins = ""                         # Pn: field, e.g. "X" or "P" (tests set it)
        self._out = bytearray()
        self._ticks = 0
        self._t = 0.0                          # motion time, s
        self._pending: deque[tuple[float, bytes]] = deque()  # (release time, bytes)
        self.check_mode = False
        self.alarm_code: int | None = None
        self.critical = False                  # hard/soft-limit lock: only reset acts
        self.position = [0.0, 0.0, 0.0]        # machine position, mm
        self.drop_replies = False              # fault injection: replies vanish
        self.mute = False                      # fault injection: controller falls silent
        self.f_ovr = self.r_ovr = self.s_ovr = 100
        self.laser_trace: list[tuple[float, str, int]] | None = None  # (t, state, pwm)
        self._boot()
        if blank_eeprom:   # settings.c: read fails -> error:7, restore defaults, print them
            self._out += b"error:7\r\n" + self._settings_dump()
        self._out += BANNER

    # ------------------------------------------------------------------ boot and reset
    def _now(self) -> float:
        return self.clock() if self.clock is not None else float(self._ticks)

    def _boot(self) -> None:
        self._ring: deque[int] = deque()
        self._line = bytearray()
        self._planner: deque[_Planned] = deque()
        self._pending.clear()
        self._current: list[tuple] | None = None   # actions of the line being executed
        self._current_reply = b""
        self._dwell_end: float | None = None
        self._prev_unit: tuple[float, float, float] | None = None
        self._prev_nominal = 0.0
        self.v = 0.0
        self.hold = False                 # feed hold requested (state Hold)
        self.hold_complete = False
        self._soft_limit_pending = False
        self._stop_ovr: set[str] = set()  # spindle-stop override flags
        self._restore = (5, 0.0)
        self._sp_dir, self._sp_rpm = 5, 0.0
        self.flood = False
        self.lines_since_reset = 0
        self.modal = Modal(position=tuple(self.position))
        self._wco_counter = 0
        self._ovr_counter = 0

    def soft_reset(self) -> None:
        """0x18 (protocol.c / motion_control.c ``mc_reset``): flush everything, banner."""
        moving = self.v > 0 or (bool(self._planner) and not (self.hold and self.hold_complete))
        interrupted = self._current is not None
        # replies already written stay on their way (only the receive side is flushed)
        out = b"".join(msg for _, msg in self._pending)
        if moving and self.alarm_code is None:
            self.alarm_code = 3           # position likely lost
            out += b"ALARM:3\r\n"
        if interrupted:
            out += b"ok\r\n"              # the interrupted gc_execute_line still returns
        was_alarm = self.alarm_code is not None
        self.critical = False
        self._boot()
        self.check_mode = False
        self._out += out + BANNER
        if was_alarm:
            self._out += b"[MSG:'$H'|'$X' to unlock]\r\n"

    def alarm(self, code: int) -> None:
        """Raise ``ALARM:code`` now. 1 (hard limit) and 2 (soft limit) lock the controller
        until a soft reset, answering nothing, status requests included: protocol.c's
        critical-event loop only waits for the reset flag (its comment says "except reset
        and status reports", but nothing in the loop prints a report, and the reset
        returns before the pending report is served)."""
        self.alarm_code = code
        self._planner.clear()
        self.v = 0.0
        self.hold = self.hold_complete = False
        self._set_output(5, 0.0)
        self._out += b"ALARM:%d\r\n" % code
        if code in (1, 2):
            self._out += b"[MSG:Reset to continue]\r\n"
            self.critical = True

    # ------------------------------------------------------------------ host side
    def feed(self, data: bytes) -> None:
        for b in data:
            if b == 0x18:
                self.realtime.append(b)
                self.soft_reset()
            elif self.critical:
                if b >= 0x80 or b in (0x21, 0x3F, 0x7E):
                    if b != 0x3F:
                        self.realtime.append(b)
                    else:
                        self.polls.append(self._now())
                elif len(self._ring) < self.rx_size - 1:
                    self._ring.append(b)
                else:
                    self.dropped += 1
            elif b == 0x3F:                 # '?'
                self.polls.append(self._now())
                self._release()
                self._out += self._status()
            elif b == 0x21:                 # '!'
                self.realtime.append(b)
                self._feed_hold()
            elif b == 0x7E:                 # '~'
                self.realtime.append(b)
                self._cycle_start()
            elif b == 0x9E:                 # spindle stop override, hold only
                self.realtime.append(b)
                if self.hold:
                    if not self._stop_ovr:
                        self._stop_ovr = {"initiate"}
                    elif "enabled" in self._stop_ovr:
                        self._stop_ovr.add("restore")
                    self._suspend_manager()
            elif b >= 0x80:
                self.realtime.append(b)
                self._override(b)
            elif len(self._ring) >= self.rx_size - 1:
                self.dropped += 1
            else:
                self._ring.append(b)

    def read(self) -> bytes:
        self._release()
        out, self._out = bytes(self._out), bytearray()
        return b"" if self.mute else out

    # ------------------------------------------------------------------ state
    @property
    def state(self) -> str:
        if self.alarm_code is not None:
            return "Alarm"
        if self.check_mode:
            return "Check"
        if self.hold:
            return "Hold:0" if self.hold_complete else "Hold:1"
        return "Run" if (self._planner or self.v > 0) else "Idle"

    @property
    def ring_used(self) -> int:
        return len(self._ring)

    @property
    def planner_used(self) -> int:
        return len(self._planner)

    @property
    def spindle_stopped(self) -> bool:
        """The spindle-stop override is active (the laser held off in a hold)."""
        return "enabled" in self._stop_ovr

    @property
    def spindle_rpm(self) -> float:
        """The output power/speed grbl reports as the second ``FS:`` value."""
        return self._sp_rpm

    @property
    def laser_pwm(self) -> int:
        """PWM duty 0-255 of the spindle/laser output (spindle_control.c: off at 0, else
        linear from 1 at ``$31`` to 255 at ``$30``)."""
        rpm = self._sp_rpm
        if rpm <= 0 or self._sp_dir == 5:
            return 0
        lo, hi = float(self.settings.get(31, 0)), float(self.settings.get(30, 1000))
        if rpm >= hi:
            return 255
        if rpm <= lo:
            return 1
        return int(math.floor((rpm - lo) * 254.0 / (hi - lo))) + 1

    def idle(self) -> bool:
        """Nothing left to do: ring empty, no line, planner empty, nothing pending."""
        return not (self._ring or self._line or self._planner or self._pending
                    or self._current or self.v > 0)

    # ------------------------------------------------------------------ discrete ticks
    def step(self) -> None:
        """One main-loop tick: one planner block done, at most one line read."""
        self._ticks += 1
        self._t += 0.01
        self.execute_block()
        self.service(max_lines=1)
        self._release()

    def execute_block(self) -> bool:
        """Finish the oldest planner block at once (unless held); True if one was done."""
        if self._planner and not self.hold and not self.critical:
            p = self._planner.popleft()
            self.position = list(p.block.target)
            self._block_output(p, 1.0)
            if not self._planner:
                self._planner_emptied(p)
            return True
        return False

    def take_line(self) -> bool:
        return self.service(max_lines=1) > 0

    def has_line(self) -> bool:
        return 0x0A in self._ring or 0x0D in self._ring

    def run(self, max_steps: int = 100_000) -> None:
        """Step until idle (tests)."""
        for _ in range(max_steps):
            if self.idle() or self.critical:
                return
            self.step()
        raise RuntimeError("emulator did not go idle")

    # ------------------------------------------------------------------ main loop
    def service(self, max_lines: int | None = None) -> int:
        """Run the current line's actions and read new lines; the number of lines read."""
        taken = 0
        while not self.critical:
            if self._soft_limit_pending:
                if self.v > 0 or (self._planner and not self.hold_complete):
                    return taken
                self._soft_limit_alarm()
                return taken
            if self.hold:
                return taken          # the suspend loop blocks the main program
            if self._current is not None:
                if not self._run_actions():
                    return taken
                continue
            if max_lines is not None and taken >= max_lines:
                return taken
            if not self._read_line():
                return taken
            taken += 1
        return taken

    def _read_line(self) -> bool:
        while self._ring:
            b = self._ring.popleft()
            if b in (0x0A, 0x0D):
                line, self._line = bytes(self._line), bytearray()
                self._execute(line)
                return True
            self._line.append(b)
        return False

    def _execute(self, raw: bytes) -> None:
        self.received_lines.append(raw)
        self.lines_since_reset += 1
        text = raw.decode("ascii", "replace")
        code = self.errors.get(self.lines_since_reset, self.errors.get(text))
        if code is not None:
            return self._respond(b"error:%d\r\n" % code)
        block, err = _clean(text)
        if err:
            return self._respond(b"error:%d\r\n" % err)
        if not block:
            return self._respond(b"ok\r\n")
        if block.startswith("$"):
            return self._respond(self._system(block))
        if self.alarm_code is not None:
            return self._respond(b"error:9\r\n")
        err, new, actions = parse_block(block, self.modal, self.offsets, self.settings,
                                        check_mode=self.check_mode)
        if err:
            return self._respond(b"error:%d\r\n" % err)
        self.modal = new
        self._current = list(actions)
        self._current_reply = b"ok\r\n"

    def _run_actions(self) -> bool:
        """Advance the current line; True when it finished (its reply is queued)."""
        acts = self._current
        while acts:
            a = acts[0]
            kind = a[0]
            if kind == "line":
                blk: Block = a[1]
                if self.settings.get(20) and not self._within_travel(blk.target):
                    self._soft_limit()
                    return False
                if not self.check_mode and blk.length > 1e-9:
                    if len(self._planner) >= self.planner_blocks:
                        return False
                    self._plan(blk)
            elif kind == "sync":
                if self._planner or self.v > 0:
                    return False
            elif kind == "dwell":
                if self._dwell_end is None:
                    self._dwell_end = self._t + a[1]
                if self._t < self._dwell_end - 1e-12:
                    return False
                self._dwell_end = None
            elif kind == "spindle":
                self._set_output(a[1], a[2])
            elif kind == "coolant":
                self.flood = a[1]
                self._ovr_counter = 0
            elif kind == "coords":
                self.offsets[a[1]] = tuple(a[2])
            elif kind == "wco":
                self._wco_counter = 0
            elif kind == "msg":
                self._respond(a[1])
            elif kind == "pause":       # M0: a feed hold once the planner is empty
                acts.pop(0)
                self._feed_hold()
                continue
            acts.pop(0)
        self._current = None
        self._respond(self._current_reply)
        return True

    def _within_travel(self, target) -> bool:
        for k in range(3):
            travel = float(self.settings.get(130 + k, 0))
            if not -travel - 1e-9 <= target[k] <= 1e-9:
                return False
        return True

    def _soft_limit(self) -> None:
        """limits.c: hold a moving machine to a stop, then reset and lock (ALARM:2)."""
        self._soft_limit_pending = True
        if self._planner or self.v > 0:
            self.hold = True
            self.hold_complete = not self.continuous
        self.service()

    def _soft_limit_alarm(self) -> None:
        self._soft_limit_pending = False
        self.hold = self.hold_complete = False
        self.alarm(2)

    # ------------------------------------------------------------------ planner, motion
    def _plan(self, blk: Block) -> None:
        p = _Planned(blk, self.settings, self.modal.inverse_time, self.f_ovr, self.r_ovr)
        if not self._planner and self.v <= 0:
            p.max_entry = 0.0         # planner.c: an empty planner starts from rest
        elif self._prev_unit is not None:
            cos_theta = -sum(a * b for a, b in zip(self._prev_unit, p.unit))
            if cos_theta > 0.999999:
                vj2 = 0.0             # a full reversal
            elif cos_theta < -0.999999:
                vj2 = float("inf")    # straight on
            else:
                sin_half = math.sqrt(0.5 * (1.0 - cos_theta))
                vj2 = (p.accel * float(self.settings.get(11, 0.01)) * sin_half
                       / (1.0 - sin_half))
            p.max_entry = math.sqrt(min(vj2, p.v_nominal ** 2, self._prev_nominal ** 2))
        self._prev_unit, self._prev_nominal = p.unit, p.v_nominal
        self._planner.append(p)
        self._replan()

    def _replan(self) -> None:
        """Backward pass: every block can still stop by the end of the planner."""
        exit_v = 0.0
        for p in reversed(self._planner):
            p.exit = exit_v
            exit_v = min(p.max_entry, math.sqrt(exit_v ** 2 + 2.0 * p.accel * p.remaining))

    def advance(self, dt: float, max_step: float = _SUBSTEP_S) -> None:
        """Move the machine for ``dt`` seconds of motion time, reading lines as it goes."""
        if dt <= 0:
            return
        if not self._planner and self.v <= 0 and self._dwell_end is None:
            self._t += dt
            self.service()
            return
        left = dt
        while left > 1e-12:
            h = min(left, max_step)
            left -= h
            self._t += h
            self._motion(h)
            self.service()

    def _motion(self, h: float) -> None:
        if self.critical:
            return
        if not self._planner:
            self.v = 0.0
            if self.hold and not self.hold_complete:
                self._hold_done()
            return
        p = self._planner[0]
        if self.hold:
            if self.hold_complete:
                return
            self.v = max(0.0, self.v - p.accel * h)
            if self.v == 0.0:
                self._hold_done()
                return
        else:
            limit = min(p.v_nominal * (1.0 if p.block.rapid else 1.0),
                        math.sqrt(p.exit ** 2 + 2.0 * p.accel * max(p.remaining, 0.0)))
            self.v = min(self.v + p.accel * h, limit) if self.v < limit else limit
            self.v = max(self.v, 0.5 * p.accel * h)
        d = self.v * h
        while d > 0 and self._planner:
            p = self._planner[0]
            if d < p.remaining:
                p.done += d
                d = 0.0
                self.position = [s + u * p.done for s, u in zip(p.block.start, p.unit)]
                self._block_output(p, self.v / p.v_nominal if p.v_nominal > 0 else 0.0)
            else:
                d -= p.remaining
                self._planner.popleft()
                self.position = list(p.block.target)
                if self._planner:
                    self._replan()
                else:
                    self.v = 0.0
                    self._planner_emptied(p)
        if self.hold and not self._planner and not self.hold_complete:
            self._hold_done()

    def _planner_emptied(self, last: _Planned) -> None:
        """stepper.c: after a rate-adjusted (M4 laser) block the PWM goes off at rest."""
        if self.settings.get(32) and last.block.spindle == 4:
            self._sp_rpm = 0.0

    def _block_output(self, p: _Planned, speed_fraction: float) -> None:
        if not self.settings.get(32) or self.hold and self.hold_complete:
            return
        b = p.block
        if b.spindle == 5 or b.rpm <= 0:
            self._sp_dir, self._sp_rpm = b.spindle, 0.0
            return
        rpm = b.rpm * self.s_ovr / 100.0
        if b.spindle == 4:
            rpm *= min(1.0, max(0.0, speed_fraction))
        self._sp_dir, self._sp_rpm = b.spindle, rpm

    def _set_output(self, direction: int, rpm: float) -> None:
        """spindle_control.c ``spindle_set_state``: M4 in laser mode starts at 0."""
        if direction == 5:
            rpm = 0.0
        elif self.settings.get(32) and direction == 4:
            rpm = 0.0
        if (direction, rpm) != (self._sp_dir, self._sp_rpm):
            self._ovr_counter = 0     # report the change at once
        self._sp_dir, self._sp_rpm = direction, rpm * (self.s_ovr / 100.0 if rpm else 1.0)

    # ------------------------------------------------------------------ hold, resume
    def _feed_hold(self) -> None:
        if self.alarm_code is not None or self.check_mode or self.hold:
            return
        self.hold = True
        if self._planner:
            b = self._planner[0].block
            self._restore = (b.spindle, b.rpm)
        else:
            self._restore = (self.modal.spindle, self.modal.s)
        # DISABLE_LASER_DURING_HOLD (config.h, default on) requests the spindle-stop
        # override as the suspend starts (protocol.c)
        if self.laser_off_in_hold and self.settings.get(32) and not self._stop_ovr:
            self._stop_ovr = {"initiate"}
        if not self.continuous or (not self._planner and self.v <= 0):
            self._hold_done()

    def _hold_done(self) -> None:
        self.v = 0.0
        self.hold_complete = True
        if self.settings.get(32) and self._sp_dir == 4:
            self._sp_rpm = 0.0        # M4: power in proportion to speed, none at rest
        self._suspend_manager()

    def _suspend_manager(self) -> None:
        """protocol.c's feed-hold manager, once the hold is complete."""
        if not (self.hold and self.hold_complete):
            return
        if "initiate" in self._stop_ovr:
            if self.modal.spindle != 5:
                self._set_output(5, 0.0)
                self._stop_ovr = {"enabled"}
            else:
                self._stop_ovr = set()
        elif self._stop_ovr & {"restore", "restore_cycle"}:
            if self.modal.spindle != 5:
                self._respond(b"[MSG:Restoring spindle]\r\n")
                self._set_output(*self._restore)
            cycle = "restore_cycle" in self._stop_ovr
            self._stop_ovr = set()
            if cycle:
                self._resume()

    def _cycle_start(self) -> None:
        if self.critical or not self.hold or not self.hold_complete:
            return
        if self._stop_ovr:
            self._stop_ovr.add("restore_cycle")
            if "enabled" in self._stop_ovr:
                self._stop_ovr.add("restore")
            self._suspend_manager()
        else:
            self._resume()

    def _resume(self) -> None:
        self.hold = self.hold_complete = False
        self._stop_ovr = set()
        if self._planner:
            self._replan()

    def _override(self, b: int) -> None:
        """Feed 0x90-0x94, rapid 0x95-0x97, spindle 0x99-0x9D (interface.md)."""
        f, r, s = self.f_ovr, self.r_ovr, self.s_ovr
        f = {0x90: 100, 0x91: f + 10, 0x92: f - 10, 0x93: f + 1, 0x94: f - 1}.get(b, f)
        r = {0x95: 100, 0x96: 50, 0x97: 25}.get(b, r)
        s = {0x99: 100, 0x9A: s + 10, 0x9B: s - 10, 0x9C: s + 1, 0x9D: s - 1}.get(b, s)
        f, s = min(max(f, 10), 200), min(max(s, 10), 200)
        if (f, r, s) != (self.f_ovr, self.r_ovr, self.s_ovr):
            self.f_ovr, self.r_ovr, self.s_ovr = f, r, s
            self._ovr_counter = 0

    # ------------------------------------------------------------------ reports
    def _busy(self) -> bool:
        return self.state.startswith(("Run", "Hold"))

    def _status(self) -> bytes:
        """report.c ``report_realtime_status``."""
        g5x = self.offsets.get("G%d" % (54 + self.modal.coord), (0.0, 0.0, 0.0))
        g92 = self.offsets.get("G92", (0.0, 0.0, 0.0))
        wco = [a + b for a, b in zip(g5x, g92)]
        wco[2] += self.modal.tlo
        mask = int(self.settings.get(10, 1))
        if mask & 1:
            pos = b"MPos:%.3f,%.3f,%.3f" % tuple(self.position)
        else:
            pos = b"WPos:%.3f,%.3f,%.3f" % tuple(p - o for p, o in zip(self.position, wco))
        out = b"<%s|%s" % (self.state.encode(), pos)
        if mask & 2:
            out += b"|Bf:%d,%d" % (self.planner_blocks - len(self._planner),
                                   self.rx_size - len(self._ring))
        out += b"|FS:%d,%d" % (round(self.v * 60.0), round(self._sp_rpm))
        if self.pins:
            out += b"|Pn:" + self.pins.encode()
        busy = self._busy()
        if self._wco_counter > 0:
            self._wco_counter -= 1
        else:
            self._wco_counter = (_WCO_BUSY if busy else _WCO_IDLE) - 1
            if self._ovr_counter == 0:
                self._ovr_counter = 1
            out += b"|WCO:%.3f,%.3f,%.3f" % tuple(wco)
        if self._ovr_counter > 0:
            self._ovr_counter -= 1
        else:
            self._ovr_counter = (_OVR_BUSY if busy else _OVR_IDLE) - 1
            out += b"|Ov:%d,%d,%d" % (self.f_ovr, self.r_ovr, self.s_ovr)
            acc = b""
            if self.laser_pwm > 0 or (not self.settings.get(32) and self._sp_dir != 5):
                acc += b"S" if self._sp_dir == 3 else b"C"
            if self.flood:
                acc += b"F"
            if acc:
                out += b"|A:" + acc
        return out + b">\r\n"

    def _settings_dump(self) -> bytes:
        return b"".join(b"$%d=%s\r\n" % (k, _fmt(k, self.settings.get(k, 0)))
                        for k in SETTING_KEYS)

    def _respond(self, msgs: bytes) -> None:
        if b"ok\r\n" in msgs or b"error:" in msgs:
            self.responses += 1
        if self.drop_replies:
            return
        delay = self.latency_s if self.clock is not None else self.latency_lines
        self._pending.append((self._now() + delay, msgs))

    def _release(self) -> None:
        now = self._now()
        while self._pending and self._pending[0][0] <= now:
            self._out += self._pending.popleft()[1]

    def _system(self, block: str) -> bytes:
        """system.c ``system_execute_line`` for the commands a sender uses."""
        busy = self.state.startswith(("Run", "Hold"))
        if block == "$C":
            if busy:
                return b"error:8\r\n"
            if self.check_mode:
                # grbl answers, then resets (buffers flushed, banner) on leaving check mode
                self.check_mode = False
                self._boot()
                return b"[MSG:Disabled]\r\nok\r\n" + BANNER
            if self.alarm_code is not None:
                return b"error:9\r\n"
            self.check_mode = True
            return b"[MSG:Enabled]\r\nok\r\n"
        if block == "$X":
            if self.alarm_code is not None:
                self.alarm_code = None
                return b"[MSG:Caution: Unlocked]\r\nok\r\n"
            return b"ok\r\n"
        if block == "$G":
            return self.modal.gc_report().encode() + b"\r\nok\r\n"
        if busy:
            return b"error:8\r\n"
        if block == "$I":
            return (VERSION + b"\r\n[OPT:V,%d,%d]\r\nok\r\n"
                    % (self.planner_blocks, self.rx_size))
        if block == "$$":
            return self._settings_dump() + b"ok\r\n"
        if block == "$#":
            names = ("G54", "G55", "G56", "G57", "G58", "G59", "G28", "G30", "G92")
            return (b"".join(b"[%s:%.3f,%.3f,%.3f]\r\n" % (n.encode(), *self.offsets[n])
                             for n in names)
                    + b"[TLO:%.3f]\r\n[PRB:0.000,0.000,0.000:0]\r\nok\r\n" % self.modal.tlo)
        if block == "$N":
            return b"$N0=\r\n$N1=\r\nok\r\n"
        if block == "$H":
            return b"error:5\r\n" if not self.settings.get(22) else b"ok\r\n"
        if block[1:2].isdigit() and "=" in block:
            key, _, value = block[1:].partition("=")
            try:
                k = int(key)
                v = float(value)
            except ValueError:
                return b"error:2\r\n"
            if k not in SETTING_KEYS:
                return b"error:3\r\n"
            if v < 0:
                return b"error:4\r\n"
            if k == 20 and v and not self.settings.get(22):
                return b"error:10\r\n"
            self.settings[k] = int(v) if k in _INTEGER_SETTINGS else v
            return b"ok\r\n"
        return b"error:3\r\n"


def _clean(text: str) -> tuple[str, int]:
    """protocol.c's line reader: spaces, control characters and comments go, letters
    are upper-cased; error 11 beyond 80 characters."""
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
        elif ch > " ":
            out.append(ch.upper())
    block = "".join(out)
    return block, (11 if len(block) > _LINE_MAX else 0)


# --------------------------------------------------------------------------- real time


class Wire:
    """An :class:`Emulator` in real time behind a serial line (see the module notes).

    The host side calls :meth:`send` with bytes it writes and :meth:`receive` for bytes
    that have arrived; :meth:`advance` moves the line, the parser and the machine up to
    ``now`` and must be called often (every millisecond or so). Motion and dwells run
    ``speedup`` times faster than real time; the serial line never does.
    """

    def __init__(self, emulator: Emulator | None = None, *, baud: int = 115200,
                 ack_latency_s: float = 0.0, speedup: float = 1.0,
                 clock: Callable[[], float] = time.monotonic):
        if not speedup > 0:
            raise ValueError(f"speedup must be > 0, got {speedup}")
        self.clock = clock
        self.emulator = emulator if emulator is not None else Emulator()
        self.emulator.clock = clock
        self.emulator.latency_s = ack_latency_s
        self.emulator.continuous = True
        self.byte_time = 10.0 / baud
        self.speedup = speedup
        self._max_step = _SUBSTEP_S * max(1.0, speedup / 5.0)
        self._to_controller = bytearray()
        self._to_host = bytearray()
        self._arrived = bytearray()
        now = clock()
        self._rx_clock = now        # when the wire towards the controller is free again
        self._tx_clock = now
        self._motion_clock = now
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
            # host -> controller at line rate, the machine moving meanwhile
            while self._to_controller and self._rx_clock + self.byte_time <= now:
                self._rx_clock += self.byte_time
                self._move_to(self._rx_clock)
                b = self._to_controller[0]
                del self._to_controller[0]
                emu.feed(bytes((b,)))
                self.bytes_to_controller += 1
                if b in (0x0A, 0x0D):
                    emu.service()
            self._move_to(now)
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

    def _move_to(self, t: float) -> None:
        if t > self._motion_clock:
            self.emulator.advance((t - self._motion_clock) * self.speedup, self._max_step)
            self._motion_clock = t
            tr = self.emulator.laser_trace
            if tr is not None:
                tr.append((t, self.emulator.state, self.emulator.laser_pwm))


class PtyEmulator:
    """A :class:`Wire` behind a real pseudo-terminal, run by a background thread.

    Use as a context manager; :attr:`port` is the device path to open (e.g. with
    pyserial at any baud rate: the emulated line rate is the Wire's). :meth:`vanish`
    closes the master side mid-run, as when a USB adapter is pulled out.
    """

    def __init__(self, emulator: Emulator | None = None, *, baud: int = 115200,
                 ack_latency_s: float = 0.0, speedup: float = 50.0,
                 tick_s: float = 0.0005):
        import tty

        self.wire = Wire(emulator, baud=baud, ack_latency_s=ack_latency_s, speedup=speedup)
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
        try:
            os.close(self._master)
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
