"""grbl 1.1h's G-code parser as the emulator needs it: which blocks it rejects, with which
``error:N``, and what an accepted block does (issue 14, finding 8).

Written from gnea/grbl ``grbl/gcode.c`` (``gc_execute_line``: STEP 2 imports the words,
STEP 3 error-checks them, STEP 4 executes them in the NIST order of execution) and
``grbl/motion_control.c`` (``mc_arc``'s segment count, ``mc_dwell``), as facts; no code of
grbl's is copied. The checks kept, each with the code grbl answers:

* a character that is not a letter A-Z where a word starts → 1; a letter without a number → 2;
* a G or M command grbl does not support (``G99``, ``G41``, ``M6``, ``M7`` in the default
  build, ``G38.x`` probing, which this emulator does not model) or a letter it does not
  support (``A``, ``Q`` …) → 20; ``G1.5`` (a fraction on a command) → 23; two commands of
  one modal group → 21; a value word twice → 25; two axis commands (``G1 G92``) → 24;
* a negative ``F``, ``N``, ``P``, ``T`` or ``S`` → 4; ``T`` over 255 → 38; ``N`` over
  9,999,999 → 27;
* a feed move with no feed rate → 22; ``G4`` without ``P`` → 28; ``G10`` without ``P`` and
  ``L`` → 28, without axis words → 26, other ``L`` → 20, ``P`` over 6 → 29; ``G92`` without
  axis words → 26; ``G53`` without ``G0``/``G1`` → 30; axis words under ``G80`` → 31;
* arcs: no axis words → 26, none in the plane → 32, radius mode to the start point → 33,
  a radius too small → 34, offset mode without offsets in the plane → 35, offset mode whose
  end radius differs from the start radius by more than 0.005 mm and (0.5 mm or 0.1 %) →
  33; ``G43.1`` on an axis other than Z → 37; words no command used → 36.

An accepted block becomes a list of *actions* in grbl's order of execution (spindle-speed
sync, spindle, coolant, dwell, coordinate data, motion, program flow); the emulator runs
them, blocking the line (and so its ``ok``) where grbl blocks: a planner sync
(``protocol_buffer_synchronize``) before a spindle or coolant change, a dwell, an EEPROM
write (``G10``, ``G28.1``, ``G30.1``), ``M0`` and program end ``M2``/``M30``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

__all__ = ["Modal", "Block", "parse_block", "arc_points", "MM_PER_INCH"]

MM_PER_INCH = 25.4
MAX_LINE_NUMBER = 9_999_999
MAX_TOOL_NUMBER = 255
N_COORDINATE_SYSTEM = 6
ARC_ANGULAR_TRAVEL_EPSILON = 5e-7
_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)")

# modal groups (gcode.h numbering is grbl's; only identity matters here)
_G0, _G1, _G2, _G3, _G4, _G5, _G6, _G7, _G8, _G12, _G13 = range(11)
_M4, _M7, _M8 = 11, 12, 13


@dataclass
class Modal:
    """The parser state grbl keeps between blocks (``gc_state``)."""

    motion: int = 0              # 0, 1, 2, 3, 80
    plane: int = 17              # 17 XY, 18 ZX, 19 YZ
    absolute: bool = True        # G90 / G91
    inches: bool = False         # G20 / G21
    inverse_time: bool = False   # G93 / G94
    coord: int = 0               # 0..5 = G54..G59
    spindle: int = 5             # 3 CW, 4 CCW, 5 off
    flood: bool = False          # M8 / M9
    feed: float = 0.0            # mm/min
    s: float = 0.0
    tool: int = 0
    tlo: float = 0.0             # G43.1 tool length offset on Z, mm
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)   # machine, mm

    def gc_report(self) -> str:
        """The ``$G`` line, e.g. ``[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]``."""
        return ("[GC:G%d G%d G%d G%d G%d G%d M%d M%d T%d F%g S%g]"
                % (self.motion, 54 + self.coord, self.plane, 20 if self.inches else 21,
                   90 if self.absolute else 91, 93 if self.inverse_time else 94,
                   self.spindle, 8 if self.flood else 9, self.tool, self.feed, self.s))


@dataclass(frozen=True)
class Block:
    """One planner block: a straight move in machine coordinates (mm)."""

    start: tuple[float, float, float]
    target: tuple[float, float, float]
    rapid: bool
    feed_mm_min: float
    spindle: int          # 3, 4, 5 — the condition grbl stores with the block
    rpm: float            # 0 for a laser move that must not fire (G0 in laser mode)

    @property
    def length(self) -> float:
        return math.dist(self.start, self.target)


def _fail(code: int):
    return code, None, None


def parse_block(block: str, state: Modal, coords: dict[str, tuple[float, float, float]],
                settings: dict[int, float], *, check_mode: bool = False):
    """Parse one cleaned block (upper case, no spaces or comments) against ``state``.

    Returns ``(error, new_state, actions)``: ``error`` is 0 when grbl accepts the block,
    else its ``error:N`` code (and the state is unchanged). ``coords`` holds ``G54`` …
    ``G59``, ``G28``, ``G30`` and ``G92`` offsets (mm, machine); ``actions`` may change
    them through ``("coords", name, xyz)``.
    """
    # ---- STEP 2: import the words
    commands: set[int] = set()
    values: dict[str, float] = {}
    axis_command = None          # "motion", "nonmodal", "tlo"
    non_modal = None             # 4, 10, 28, 28.1, 30, 30.1, 53, 92, 92.1
    motion = state.motion
    plane = state.plane
    absolute = state.absolute
    inches = state.inches
    inverse = state.inverse_time
    coord = state.coord
    spindle = state.spindle
    flood = state.flood
    program_flow = None          # 0, 1, 2, 30
    tlo_mode = None              # "cancel" / "dynamic"
    i = 0
    n = len(block)
    while i < n:
        letter = block[i]
        if not ("A" <= letter <= "Z"):
            return _fail(1)
        m = _NUMBER.match(block, i + 1)
        if not m:
            return _fail(2)
        value = float(m.group(0))
        i = m.end()
        int_value = math.trunc(value)
        mantissa = round(100 * (value - int_value))
        if letter == "G":
            if int_value < 0:
                return _fail(20)
            if int_value in (10, 28, 30, 92):
                if mantissa == 0:
                    if axis_command:
                        return _fail(24)
                    axis_command = "nonmodal"
                group = _G0
                if int_value in (28, 30, 92):
                    if mantissa not in (0, 10):
                        return _fail(20)
                    non_modal = int_value + mantissa / 100
                    mantissa = 0
                else:
                    non_modal = int_value
            elif int_value in (4, 53):
                group, non_modal = _G0, int_value
            elif int_value in (0, 1, 2, 3, 38):
                if axis_command:
                    return _fail(24)
                axis_command = "motion"
                group, motion = _G1, int_value
                if int_value == 38:
                    return _fail(20)    # probing is not emulated (grbl supports G38.2-5)
            elif int_value == 80:
                group, motion = _G1, 80
            elif int_value in (17, 18, 19):
                group, plane = _G2, int_value
            elif int_value in (90, 91):
                if mantissa == 0:
                    group, absolute = _G3, int_value == 90
                else:
                    if mantissa != 10 or int_value == 90:
                        return _fail(20)
                    group, mantissa = _G4, 0
            elif int_value in (93, 94):
                group, inverse = _G5, int_value == 93
            elif int_value in (20, 21):
                group, inches = _G6, int_value == 20
            elif int_value == 40:
                group = _G7
            elif int_value in (43, 49):
                group = _G8
                if axis_command:
                    return _fail(24)
                axis_command = "tlo"
                if int_value == 49:
                    tlo_mode = "cancel"
                elif mantissa == 10:
                    tlo_mode = "dynamic"
                else:
                    return _fail(20)
                mantissa = 0
            elif 54 <= int_value <= 59:
                group, coord = _G12, int_value - 54
            elif int_value == 61:
                if mantissa != 0:
                    return _fail(20)
                group = _G13
            else:
                return _fail(20)
            if mantissa > 0:
                return _fail(23)
            if group in commands:
                return _fail(21)
            commands.add(group)
        elif letter == "M":
            if mantissa > 0:
                return _fail(23)
            if int_value in (0, 1, 2, 30):
                group = _M4
                if int_value != 1:      # M1 optional stop: ignored
                    program_flow = int_value
            elif int_value in (3, 4, 5):
                group, spindle = _M7, int_value
            elif int_value in (8, 9):
                group, flood = _M8, int_value == 8
            else:
                return _fail(20)        # M7 (not in the default build), M6, M56 …
            if group in commands:
                return _fail(21)
            commands.add(group)
        else:
            if letter not in "FIJKLNPRSTXYZ":
                return _fail(20)
            if letter == "T" and value > MAX_TOOL_NUMBER:
                return _fail(38)
            if letter in values:
                return _fail(25)
            if letter in "FNPTS" and value < 0:
                return _fail(4)
            values[letter] = value

    # ---- STEP 3: error-check
    axes = {k: values[k] for k in "XYZ" if k in values}
    ijk = {k: values[k] for k in "IJK" if k in values}
    if axes and not axis_command:
        axis_command = "motion"
    if "N" in values and values["N"] > MAX_LINE_NUMBER:
        return _fail(27)
    used = set("NFST")
    f = values.get("F")
    if inverse:
        if axis_command == "motion" and motion not in (80, 0) and f is None:
            return _fail(22)
        f = f or 0.0
    else:
        if not state.inverse_time:
            if f is None:
                f = state.feed
            elif inches:
                f *= MM_PER_INCH
        else:
            f = f or 0.0
    s = values.get("S", state.s)
    if non_modal == 4:
        if "P" not in values:
            return _fail(28)
        used.add("P")
    a0, a1, alin = {17: (0, 1, 2), 18: (2, 0, 1), 19: (1, 2, 0)}[plane]
    xyz = dict(axes)
    if inches:
        xyz = {k: v * MM_PER_INCH for k, v in xyz.items()}
    if axis_command == "tlo" and tlo_mode == "dynamic" and set(axes) != {"Z"}:
        return _fail(37)
    cs_name = "G%d" % (54 + coord)
    block_cs = coords[cs_name] if cs_name in coords else (0.0, 0.0, 0.0)
    g92 = coords.get("G92", (0.0, 0.0, 0.0))
    pos = list(state.position)
    target = list(pos)
    actions: list[tuple] = []
    coord_write = None
    intermediate = None
    if non_modal == 10:
        if not axes:
            return _fail(26)
        if "P" not in values and "L" not in values:
            return _fail(28)
        p = math.trunc(values.get("P", 0))
        if p > N_COORDINATE_SYSTEM:
            return _fail(29)
        l_word = math.trunc(values.get("L", 0))
        if l_word != 20:
            if l_word == 2:
                if "R" in values:
                    return _fail(20)
            else:
                return _fail(20)
        used |= {"L", "P"}
        which = "G%d" % (54 + (p - 1 if p > 0 else coord))
        data = list(coords.get(which, (0.0, 0.0, 0.0)))
        for k, axis in enumerate("XYZ"):
            if axis in xyz:
                if l_word == 20:
                    data[k] = pos[k] - g92[k] - xyz[axis] - (state.tlo if k == 2 else 0.0)
                else:
                    data[k] = xyz[axis]
        coord_write = (which, tuple(data))
    elif non_modal == 92:
        if not axes:
            return _fail(26)
        off = list(g92)
        for k, axis in enumerate("XYZ"):
            if axis in xyz:
                off[k] = pos[k] - block_cs[k] - xyz[axis] - (state.tlo if k == 2 else 0.0)
        coord_write = ("G92", tuple(off))
    else:
        if axis_command != "tlo" and axes:
            for k, axis in enumerate("XYZ"):
                if axis in xyz:
                    if non_modal == 53:
                        target[k] = xyz[axis]
                    elif absolute:
                        target[k] = (xyz[axis] + block_cs[k] + g92[k]
                                     + (state.tlo if k == 2 else 0.0))
                    else:
                        target[k] = pos[k] + xyz[axis]
        if non_modal in (28, 30):
            stored = coords.get("G%d" % non_modal, (0.0, 0.0, 0.0))
            home = list(stored)
            if axes:
                for k, axis in enumerate("XYZ"):
                    if axis not in xyz:
                        home[k] = pos[k]
                intermediate = tuple(target)
            else:
                axis_command = None
            target = home
        elif non_modal == 53 and motion not in (0, 1):
            return _fail(30)
    radius = None
    center = None
    if motion == 80:
        if axes:
            return _fail(31)
    elif axis_command == "motion":
        if motion == 0:
            if not axes:
                axis_command = None
        else:
            if f == 0.0:
                return _fail(22)
            if motion == 1:
                if not axes:
                    axis_command = None
            else:
                if not axes:
                    return _fail(26)
                if not ("XYZ"[a0] in axes or "XYZ"[a1] in axes):
                    return _fail(32)
                x = target[a0] - pos[a0]
                y = target[a1] - pos[a1]
                if "R" in values:
                    used.add("R")
                    if all(abs(t - p_) < 1e-9 for t, p_ in zip(target, pos)):
                        return _fail(33)
                    r = values["R"] * (MM_PER_INCH if inches else 1.0)
                    h4 = 4.0 * r * r - x * x - y * y
                    if h4 < 0:
                        return _fail(34)
                    h = -math.sqrt(h4) / math.hypot(x, y)
                    if motion == 3:
                        h = -h
                    if r < 0:
                        h = -h
                    off0, off1 = 0.5 * (x - y * h), 0.5 * (y + x * h)
                    radius = abs(r)
                else:
                    if not ("IJK"[a0] in ijk or "IJK"[a1] in ijk):
                        return _fail(35)
                    used |= set("IJK")
                    scale = MM_PER_INCH if inches else 1.0
                    off0 = ijk.get("IJK"[a0], 0.0) * scale
                    off1 = ijk.get("IJK"[a1], 0.0) * scale
                    radius = math.hypot(off0, off1)
                    target_r = math.hypot(x - off0, y - off1)
                    dr = abs(target_r - radius)
                    if dr > 0.005 and (dr > 0.5 or dr > 0.001 * radius):
                        return _fail(33)
                center = (off0, off1)
    if axis_command:
        used |= set("XYZ")
    unused = set(values) - used
    if unused:
        return _fail(36)

    # ---- STEP 4: execute (as actions)
    new = replace(state)
    laser = bool(settings.get(32, 0))
    laser_disable = laser and motion not in (1, 2, 3)
    is_motion = bool(axes) and axis_command == "motion"
    force_sync = False
    if laser and not is_motion and state.spindle == 3:
        was_feed = state.motion in (1, 2, 3)
        force_sync = laser_disable if was_feed else not laser_disable
    new.feed = f
    new.inverse_time = inverse
    if state.s != s or force_sync:
        if state.spindle != 5 and not is_motion and not check_mode:
            actions += [("sync",), ("spindle", state.spindle, 0.0 if laser_disable else s)]
        new.s = s
    pl_rpm = 0.0 if laser_disable else new.s
    new.tool = int(values.get("T", state.tool))
    if spindle != state.spindle:
        if not check_mode:
            actions += [("sync",), ("spindle", spindle, pl_rpm)]
        new.spindle = spindle
    if flood != state.flood:
        if not check_mode:
            actions += [("sync",), ("coolant", flood)]
        new.flood = flood
    if non_modal == 4 and not check_mode:
        actions += [("sync",), ("dwell", values["P"])]
    new.plane, new.inches = plane, inches
    if axis_command == "tlo":
        new.tlo = 0.0 if tlo_mode == "cancel" else xyz.get("Z", 0.0)
        actions.append(("wco",))
    if coord != state.coord:
        new.coord = coord
        actions.append(("wco",))
    new.absolute = absolute
    if coord_write is not None:
        if coord_write[0] != "G92" and not check_mode:
            actions.append(("sync",))        # FORCE_BUFFER_SYNC_DURING_EEPROM_WRITE
        actions += [("coords",) + coord_write, ("wco",)]
    elif non_modal in (28.1, 30.1):
        if not check_mode:
            actions.append(("sync",))
        actions.append(("coords", "G%d" % int(non_modal), tuple(pos)))
    elif non_modal == 92.1:
        actions += [("coords", "G92", (0.0, 0.0, 0.0)), ("wco",)]
    elif non_modal in (28, 30):
        start = tuple(pos)
        if intermediate is not None:
            actions.append(("line", Block(start, intermediate, True, 0.0, new.spindle, 0.0)))
            start = intermediate
        actions.append(("line", Block(start, tuple(target), True, 0.0, new.spindle, 0.0)))
        new.position = tuple(target)
    new.motion = motion
    if motion != 80 and axis_command == "motion":
        rpm = pl_rpm
        if motion in (0, 1):
            actions.append(("line", Block(tuple(pos), tuple(target), motion == 0, f,
                                          new.spindle, rpm)))
        else:
            for a, b in _pairs(arc_points(tuple(pos), tuple(target), center, radius,
                                          (a0, a1, alin), motion == 2,
                                          float(settings.get(12, 0.002)))):
                actions.append(("line", Block(a, b, False, f, new.spindle, rpm)))
        new.position = tuple(target)
    if program_flow is not None:
        actions.append(("sync",))
        if program_flow == 0:
            if not check_mode:
                actions.append(("pause",))
        else:
            new.motion, new.plane, new.absolute, new.inverse_time = 1, 17, True, False
            new.coord, new.spindle, new.flood = 0, 5, False
            if not check_mode:
                actions += [("wco",), ("spindle", 5, 0.0), ("coolant", False)]
            actions.append(("msg", b"[MSG:Pgm End]\r\n"))
    return 0, new, actions


def _pairs(points):
    return list(zip(points[:-1], points[1:]))


def arc_points(start, target, center_offset, radius, axes, clockwise, tolerance):
    """The segment end points grbl plans for an arc, start included.

    The number of segments is ``mc_arc``'s: ``floor(|½ θ r| / sqrt(tol (2 r - tol)))``
    (motion_control.c), at least one; the points are placed exactly on the circle (grbl
    uses a small-angle recurrence with periodic exact correction: the same points to
    within its float error).
    """
    a0, a1, alin = axes
    c0 = start[a0] + center_offset[0]
    c1 = start[a1] + center_offset[1]
    r0, r1 = -center_offset[0], -center_offset[1]
    rt0, rt1 = target[a0] - c0, target[a1] - c1
    theta = math.atan2(r0 * rt1 - r1 * rt0, r0 * rt0 + r1 * rt1)
    if clockwise:
        if theta >= -ARC_ANGULAR_TRAVEL_EPSILON:
            theta -= 2 * math.pi
    elif theta <= ARC_ANGULAR_TRAVEL_EPSILON:
        theta += 2 * math.pi
    denom = math.sqrt(max(tolerance * (2 * radius - tolerance), 1e-18))
    segments = max(1, int(math.floor(abs(0.5 * theta * radius) / denom)))
    phi0 = math.atan2(r1, r0)
    out = [tuple(start)]
    for k in range(1, segments):
        phi = phi0 + theta * k / segments
        p = list(start)
        p[a0] = c0 + radius * math.cos(phi)
        p[a1] = c1 + radius * math.sin(phi)
        p[alin] = start[alin] + (target[alin] - start[alin]) * k / segments
        out.append(tuple(p))
    out.append(tuple(target))
    return out
