"""The emulator does what grbl 1.1h does where a sender depends on it (issue 14, finding 8).

Each expectation is a fact from gnea/grbl's source or documents (cited per test); each
failed on the emulator before issue 14 (it answered ``ok`` to all of these)."""

from __future__ import annotations

import math

import pytest

from rig.emulator import BANNER, SETTING_KEYS, Emulator
from rig.protocol import ERRORS


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def timed(**kw) -> tuple[Emulator, Clock]:
    """An emulator in continuous time (acceleration, holds that decelerate)."""
    clock = Clock()
    emu = Emulator(clock=clock, **kw)
    emu.continuous = True
    emu.read()
    return emu, clock


def run_for(emu: Emulator, clock: Clock, seconds: float, dt: float = 0.001) -> None:
    for _ in range(int(round(seconds / dt))):
        clock.t += dt
        emu.advance(dt)


def reply(emu: Emulator, line: bytes) -> bytes:
    emu.feed(line + b"\n")
    emu.run()
    return emu.read()


# gcode.c, STEP 2 and STEP 3: each line, from a fresh parser, and the code grbl answers
REJECTED = [
    ("G99", 20),                 # unsupported G command
    ("M99", 20),                 # unsupported M command
    ("M7", 20),                  # mist coolant is not in the default build
    ("G1 X1 A5 F100", 20),       # unsupported axis letter
    ("G1 X1 F-1", 4),            # negative F
    ("S-1", 4),                  # negative S
    ("G4 P-1", 4),               # negative P
    ("G1 X1", 22),               # feed move, no feed rate ever set
    ("G0 G1 X1", 24),            # two motion commands: axis command conflict
    ("G17 G18", 21),             # two commands of one modal group
    ("G1 X1 X2 F100", 25),       # a word repeated
    ("G4", 28),                  # dwell without P
    ("G1.5 X1", 23),             # a fraction on a command
    ("G80 X1", 31),              # axis words under G80
    ("G2 X10 F100", 35),         # offset mode without offsets in the plane
    ("G2 Z1 I1 F100", 32),       # no axis words in the plane
    ("G2 X1 R0.1 F100", 34),     # radius smaller than half the chord
    ("G2 X0 Y0 R5 F100", 33),    # radius mode to the start point
    ("G2 X10 I3 F100", 33),      # end radius 7 vs start radius 3
    ("G1 X1 F100 I5", 36),       # a word no command uses
    ("G43.1 X1", 37),            # tool length offset on X
    ("T300", 38),                # tool number over 255
    ("N99999999", 27),           # line number over 9,999,999
    ("G92", 26),                 # G92 without axis words
    ("G10 X1", 28),              # G10 with neither P nor L
    ("G10 P1", 26),              # G10 without axis words
    ("G10 L5 P1 X1", 20),        # unsupported L
    ("G10 L2 P7 X1", 29),        # no such coordinate system
    ("G53 G2 X1 I1 F100", 30),   # G53 needs G0 or G1
    ("X", 2),                    # a letter without a value
    ("#1", 1),                   # not a letter
]


@pytest.mark.parametrize("line, code", REJECTED)
def test_parser_rejects_what_grbl_rejects_with_its_code(line, code):
    emu = Emulator()
    emu.read()
    assert reply(emu, line.encode()) == b"error:%d\r\n" % code
    assert code in ERRORS                        # the streamer can explain it


@pytest.mark.parametrize("line", ["G21 G90 G1 X-10 F600", "G0 X-1 Y-2", "G91 G0 X-1",
                                  "G2 X-10 Y0 I-5 J0 F100", "G4 P0.01", "M3 S100", "M5",
                                  "G92 X0", "G92.1", "G54", "G10 L20 P1 X0", "G28.1",
                                  "G91.1", "G40", "G61", "G49", "G43.1 Z1", "M8", "M9", "T1",
                                  "N10 G0 X-1", "G1 F100", "$G", "$#", "$N"])
def test_parser_accepts_what_grbl_accepts(line):
    emu = Emulator()
    emu.read()
    out = reply(emu, line.encode())
    assert out.endswith(b"ok\r\n") and b"error" not in out


def test_dwell_holds_its_ok_while_the_status_says_idle():
    """motion_control.c mc_dwell: sync, then wait P seconds; the line's ok comes after."""
    emu, clock = timed()
    emu.feed(b"G4 P0.5\n")
    emu.service()
    run_for(emu, clock, 0.4)
    emu.feed(b"?")
    assert emu.read().startswith(b"<Idle|")      # no ok yet, and Idle
    run_for(emu, clock, 0.11)
    assert emu.read() == b"ok\r\n"


def test_program_end_holds_its_ok_until_the_planner_is_empty_then_pgm_end():
    """gcode.c [21. Program flow]: M2/M30 sync, reset modes, then [MSG:Pgm End]."""
    emu, clock = timed()
    emu.feed(b"G1 X-50 F3000\nM2\n")
    emu.service()
    run_for(emu, clock, 0.3)
    emu.feed(b"?")
    out = emu.read()
    assert out.startswith(b"ok\r\n<Run|") and b"Pgm End" not in out
    run_for(emu, clock, 1.5)
    assert emu.read() == b"[MSG:Pgm End]\r\nok\r\n"
    assert emu.modal.motion == 1 and emu.modal.spindle == 5


def test_soft_limit_alarm_locks_until_reset_then_ok_banner_and_unlock_message():
    """limits.c limits_soft_check + protocol.c's critical-event loop: ALARM:2, [MSG:Reset
    to continue], nothing answered (not even ``?``) until a soft reset; the interrupted
    line then returns its ok, the banner follows, and grbl stays in Alarm."""
    emu = Emulator(settings={20: 1, 22: 1})
    emu.read()
    emu.feed(b"G0 X-10\nG0 X10\nG0 X-20\n")
    emu.run()
    assert emu.read() == b"ok\r\nALARM:2\r\n[MSG:Reset to continue]\r\n"
    emu.feed(b"?$X\n")
    emu.run()
    assert emu.read() == b""                      # silent: no status, no reply to $X
    emu.feed(b"\x18")
    assert emu.read() == b"ok\r\n" + BANNER + b"[MSG:'$H'|'$X' to unlock]\r\n"
    emu.feed(b"?")
    assert emu.read().startswith(b"<Alarm|")
    assert reply(emu, b"G0 X-1") == b"error:9\r\n"


def test_hard_limit_is_the_same_lock():
    emu = Emulator()
    emu.read()
    emu.alarm(1)
    emu.feed(b"?")
    assert emu.read() == b"ALARM:1\r\n[MSG:Reset to continue]\r\n"


def test_settings_dump_has_the_34_settings_of_1_1h_in_order():
    emu = Emulator()
    emu.read()
    out = reply(emu, b"$$").decode().split("\r\n")
    keys = [int(ln[1:ln.index("=")]) for ln in out if ln.startswith("$")]
    assert keys == list(SETTING_KEYS) and len(keys) == 34
    assert "$11=0.010" in out and "$30=1000" in out and "$130=400.000" in out


def test_blank_eeprom_prints_error_7_and_the_settings_before_the_banner():
    """settings.c settings_init: a failed read reports error:7, restores and prints."""
    out = Emulator(blank_eeprom=True).read()
    assert out.startswith(b"error:7\r\n$0=10\r\n") and out.endswith(BANNER)
    assert out.count(b"\r\n$") == 34 - 1 + 1


def test_reset_during_a_dwell_prints_the_interrupted_lines_ok_before_the_banner():
    emu, clock = timed()
    emu.feed(b"G4 P2\n")
    emu.service()
    run_for(emu, clock, 0.1)
    emu.feed(b"\x18")
    assert emu.read() == b"ok\r\n" + BANNER


def test_status_fields_wco_ov_a_pn_and_their_refresh():
    """report.c: WCO: on the first report and after an offset change, Ov: the report
    after WCO:, A: only beside Ov:, Pn: whenever a pin is active."""
    emu = Emulator(settings={10: 1})
    emu.read()
    emu.feed(b"?")
    first = emu.read()
    assert b"|WCO:0.000,0.000,0.000" in first and b"Ov:" not in first
    emu.feed(b"?")
    assert b"|Ov:100,100,100" in emu.read()
    for _ in range(3):
        emu.feed(b"?")
        assert b"WCO" not in emu.read()
    reply(emu, b"G92 X5")
    emu.feed(b"?")
    assert b"|WCO:-5.000,0.000,0.000" in emu.read()
    emu.pins = "XP"
    emu.feed(b"?")
    assert b"|Pn:XP" in emu.read()


def test_planner_holds_15_blocks_and_bf_counts_them():
    emu = Emulator()
    emu.read()
    emu.feed(b"".join(b"G0X-%d\n" % (k + 1) for k in range(20)))
    for _ in range(40):
        emu.service(max_lines=1)               # read lines without executing a block
    emu.feed(b"?")
    status = emu.read()
    assert emu.planner_used == 15 and b"|Bf:0," in status
    assert emu.received_lines[-1] == b"G0X-16"  # the 16th is read and waits for room


def test_trapezoid_timing_matches_the_closed_form():
    """A 100 mm move at 6000 mm/min (100 mm/s) with 500 mm/s^2: 0.2 s up, 0.8 s cruising,
    0.2 s down = 1.2 s."""
    emu, clock = timed()
    emu.feed(b"G1 X-100 F6000\n")
    emu.service()
    t = 0.0
    while emu.state != "Idle" or emu._current is not None:
        clock.t += 0.001
        emu.advance(0.001)
        t += 0.001
    v, a, length = 100.0, 500.0, 100.0
    assert t == pytest.approx(length / v + v / a, abs=0.01)
    assert emu.position == pytest.approx([-100.0, 0.0, 0.0])


def test_junction_deviation_keeps_speed_through_a_shallow_corner_not_a_reversal():
    def duration(program: bytes) -> float:
        emu, clock = timed()
        emu.feed(program)
        t = 0.0
        while t < 0.01 or emu.state != "Idle":
            clock.t += 0.001
            emu.advance(0.001)
            t += 0.001
        return t
    straight = duration(b"G1 X-50 F6000\nG1 X-100\n")
    reversal = duration(b"G1 X-50 F6000\nG1 X0\n")
    assert straight == pytest.approx(1.2, abs=0.01)         # one trapezoid
    assert reversal == pytest.approx(2 * (0.5 + 0.2), abs=0.01)   # two: stop between


def test_feed_hold_decelerates_hold_1_then_hold_0():
    emu, clock = timed()
    emu.feed(b"G1 X-100 F6000\n")
    emu.service()
    run_for(emu, clock, 0.5)                      # cruising at 100 mm/s
    assert emu.read() == b"ok\r\n"
    emu.feed(b"!")
    run_for(emu, clock, 0.1)
    emu.feed(b"?")
    assert emu.read().startswith(b"<Hold:1|")
    x = emu.position[0]
    run_for(emu, clock, 0.2)
    emu.feed(b"?")
    assert emu.read().startswith(b"<Hold:0|")
    # decelerating from 100 mm/s at 500 mm/s^2 takes v^2 / 2a = 10 mm in all
    assert emu.position[0] > -40.0 - 10.0 - 0.5 and emu.position[0] < x


def test_m3_laser_goes_off_in_a_completed_hold_and_0x9e_turns_it_back_on():
    """protocol.c with DISABLE_LASER_DURING_HOLD (config.h, default): the hold requests
    the spindle-stop override, so the laser is off at Hold:0; 0x9E then *restores* it
    ([MSG:Restoring spindle]), at rest, in the hold. ``~`` resumes."""
    emu, clock = timed()
    emu.feed(b"G1 F3000\nM3 S250\nG1 X-100\n")
    emu.service()
    run_for(emu, clock, 0.5)
    assert emu.laser_pwm == 64                    # 250 of 1000 -> 1 + floor(63.5)
    emu.feed(b"!")
    run_for(emu, clock, 0.3)
    assert emu.state == "Hold:0" and emu.laser_pwm == 0
    emu.read()
    emu.feed(b"?")
    st = emu.read()
    assert b"|FS:0,0" in st and b"|A:" not in st
    emu.feed(b"\x9e")
    run_for(emu, clock, 0.05)
    out = emu.read()
    assert b"[MSG:Restoring spindle]" in out
    assert emu.state == "Hold:0" and emu.laser_pwm == 64
    emu.feed(b"??")
    assert b"|FS:0,250" in emu.read()
    emu.feed(b"\x9e")                             # a toggle: off again
    run_for(emu, clock, 0.05)
    assert emu.laser_pwm == 0
    emu.feed(b"~")
    run_for(emu, clock, 0.5)
    assert emu.state == "Run" and emu.laser_pwm == 64


def test_a_build_without_laser_off_in_hold_keeps_m3_lit_until_0x9e():
    emu, clock = timed(laser_off_in_hold=False)
    emu.feed(b"G1 F3000\nM3 S500\nG1 X-100\n")
    emu.service()
    run_for(emu, clock, 0.5)
    emu.feed(b"!")
    run_for(emu, clock, 0.3)
    assert emu.state == "Hold:0" and emu.laser_pwm > 100
    emu.feed(b"\x9e")
    run_for(emu, clock, 0.05)
    assert emu.laser_pwm == 0


def test_m4_power_follows_speed_and_is_off_at_rest():
    emu, clock = timed()
    emu.feed(b"G1 F6000\nM4 S1000\nG1 X-100\n")
    emu.service()
    run_for(emu, clock, 0.1)                      # accelerating: about 50 mm/s of 100
    assert 100 < emu.laser_pwm < 160
    run_for(emu, clock, 0.4)
    assert emu.laser_pwm == 255
    run_for(emu, clock, 1.0)
    assert emu.state == "Idle" and emu.laser_pwm == 0


def test_g0_in_laser_mode_never_fires():
    emu, clock = timed()
    emu.feed(b"M3 S1000\nG0 X-50\n")
    emu.service()
    peak = 0
    for _ in range(600):
        clock.t += 0.001
        emu.advance(0.001)
        peak = max(peak, emu.laser_pwm)
    assert peak == 0


def test_arc_is_planned_in_segments_within_the_arc_tolerance():
    """motion_control.c mc_arc: floor(|½ θ r| / sqrt(tol (2 r - tol))) segments."""
    emu = Emulator()
    emu.read()
    emu.feed(b"G0 X-20\nG2 X-20 Y0 I-10 J0 F600\n")
    for _ in range(10):
        emu.service(max_lines=1)
    r, tol = 10.0, 0.002
    n = math.floor(abs(0.5 * 2 * math.pi * r) / math.sqrt(tol * (2 * r - tol)))
    assert emu.planner_used == 15                 # a full circle: far more than 15
    assert n > 15
    emu.run()
    assert emu.position == pytest.approx([-20.0, 0.0, 0.0])


def test_m4_is_dark_in_a_completed_hold_on_any_build():
    """Dynamic power (M4) scales with speed: at rest in a hold it emits nothing, with or
    without DISABLE_LASER_DURING_HOLD (which is why M4 hides the 0x9E toggle)."""
    for stock in (True, False):
        emu, clock = timed(laser_off_in_hold=stock)
        emu.feed(b"G1 F3000\nM4 S800\nG1 X-100\n")
        emu.service()
        run_for(emu, clock, 0.5)
        assert emu.laser_pwm > 100
        emu.feed(b"!")
        run_for(emu, clock, 0.3)
        assert emu.state == "Hold:0" and emu.laser_pwm == 0
