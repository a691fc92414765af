"""Streaming over real ports: a pseudo-terminal and the ``grblemu://`` pyserial handler
(issue 6, items 4-5). Every test talks to the emulator through pyserial."""

from __future__ import annotations

import json
import re
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from rigidfold.cli import main
from rigidfold.errors import InputError, MachineError
from rigidfold.foldfile import write_fold
from rig.emulator import Emulator, PtyEmulator
from rig.stream import (StreamOptions, StreamStatus, connect, preflight, prepare_job,
                        stream_job)
from rig.transport import open_port

from test_gcode import miura_grid

FAST = StreamOptions(poll_hz=10.0, silence_s=1.0, ack_s=0.6, hold_s=1.0)


@pytest.fixture(scope="module")
def job_file(tmp_path_factory) -> Path:
    """A laser job (with sidecar) from a 4 x 4 Miura-like grid: ~40 paths, ~250 lines."""
    d = tmp_path_factory.mktemp("job")
    write_fold(d / "cp.fold", miura_grid(4, 20.0))
    assert main(["gcode", str(d / "cp.fold"), "--machine", "laser-grbl", "-o",
                 str(d / "cp.gcode"), "-q"]) == 0
    return d / "cp.gcode"


def _lines(path: Path) -> list[str]:
    return [ln for ln in path.read_text().splitlines() if ln.strip()]


def _stream(port: str, path: Path, options=FAST, **kw):
    job = prepare_job(path, resume_from_path=kw.pop("resume", None))
    link = open_port(port)
    try:
        info = connect(link, banner_timeout_s=0.3)
        preflight(job, info, port)
        return job, stream_job(link, job, info, options, **kw)
    finally:
        link.close()


# ------------------------------------------------------------------ complete runs


def test_pty_stream_done_every_line_once_nothing_dropped(job_file):
    """Through a real pseudo-terminal with 5 ms acknowledgement latency: every job line
    reaches the controller once, byte for byte, gets exactly one reply, and the run is
    done only with the planner empty."""
    with PtyEmulator(ack_latency_s=0.005) as pe:
        job, r = _stream(pe.port, job_file)
        emu = pe.emulator
        assert r.status is StreamStatus.DONE and r.success, r.message
        sent = [ln.decode() for ln in emu.received_lines]
        # the connect sequence, then the job exactly
        assert sent[:3] == ["$I", "$$", "$#"]
        assert sent[3:] == _lines(job_file)
        assert emu.dropped == 0
        assert emu.responses == len(sent)
        assert emu.planner_used == 0 and emu.idle()
        assert r.acked == r.total == len(_lines(job_file))


def test_url_handler_with_latency_matches_the_file(job_file):
    job, r = _stream("grblemu://?latency_ms=10&rx=128&speedup=50", job_file)
    assert r.status is StreamStatus.DONE
    assert r.bytes_sent >= sum(len(ln) + 1 for ln in _lines(job_file))


@settings(max_examples=12, deadline=None)
@given(st.lists(st.integers(3, 60), min_size=5, max_size=120), st.integers(0, 8),
       st.sampled_from([64, 128, 256]))
def test_random_jobs_real_time_no_drop_one_reply_each(tmp_path_factory, lengths, latency_ms,
                                                      rx):
    """Randomised line lengths, RX sizes and latencies, ``?`` polled at 10 Hz: the strict
    ring never drops a byte and each line gets exactly one reply."""
    d = tmp_path_factory.mktemp("rand")
    lines = []
    for i, n in enumerate(lengths):
        ln = f"G0X{i % 97}Y{i % 89}"
        lines.append(ln + "F" + "1" * (n - len(ln) - 1) if n > len(ln) + 1 else ln)
    (d / "r.gcode").write_text("\n".join(lines) + "\n")
    emu = Emulator(rx_size=rx)
    with PtyEmulator(emu, ack_latency_s=latency_ms / 1000.0) as pe:
        job, r = _stream(pe.port, d / "r.gcode")
    assert r.status is StreamStatus.DONE, r.message
    got = [ln.decode() for ln in emu.received_lines[3:]]
    assert got == [ln.strip() for ln in lines]
    assert emu.dropped == 0 and emu.responses == len(emu.received_lines)


# ------------------------------------------------------------------ stops


def test_error_mid_job_halts_with_the_source_line_then_holds_and_resets(job_file):
    lines = _lines(job_file)
    bad = 120
    emu = Emulator(errors={lines[bad - 1]: 20})
    with PtyEmulator(emu, ack_latency_s=0.002) as pe:
        job, r = _stream(pe.port, job_file)
    assert r.status is StreamStatus.ERROR
    assert r.errors[0].line == bad and f"line {bad}: error:20" in r.message
    assert emu.realtime[-2:] == [ord("!"), 0x18]      # hold, then reset
    # nothing after the error line was sent beyond what was already in flight
    assert len(emu.received_lines) - 3 <= bad + 128 // 4
    # the suggested resume path holds the error line or an earlier one
    assert r.resume_from_path is not None
    assert job.paths[r.resume_from_path][0] <= bad


def _during(pe: PtyEmulator, when, action) -> threading.Thread:
    """Run ``action(emulator)`` under the wire's lock once ``when(emulator)`` holds."""
    def run():
        for _ in range(20000):
            with pe.wire.lock:
                if when(pe.emulator):
                    action(pe.emulator)
                    return
            time.sleep(0.0005)
    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


def test_reset_mid_job_clears_in_flight_and_never_resumes(job_file):
    """After a reset the sender writes nothing more than what was already on its way (at
    most one receive buffer of job bytes, plus ``?`` polls), and never resumes."""
    at_reset = {}

    def reset(e):
        at_reset["bytes"] = pe.wire.bytes_to_controller + len(pe.wire._to_controller)
        e.soft_reset()
    with PtyEmulator(ack_latency_s=0.002) as pe:
        _during(pe, lambda e: len(e.received_lines) > 80, reset)
        job = prepare_job(job_file)
        link = open_port(pe.port)
        info = connect(link, banner_timeout_s=0.3)
        base = link.bytes_written
        r = stream_job(link, job, info, FAST)
        time.sleep(0.3)
        written = link.bytes_written
        link.close()
        assert pe.wire.bytes_to_controller == written   # all delivered, nothing queued
    # a reset while moving also raises ALARM:3 (position lost) before the banner
    assert r.status in (StreamStatus.RESET, StreamStatus.ALARM), r.message
    assert "lost" in r.message and "nothing was resumed" in r.message
    assert written - at_reset["bytes"] <= info.rx_size + 16
    assert written > base


def test_alarm_mid_job_stops(job_file):
    with PtyEmulator(ack_latency_s=0.002) as pe:
        _during(pe, lambda e: len(e.received_lines) > 60, lambda e: e.alarm(1))
        job, r = _stream(pe.port, job_file)
    assert r.status is StreamStatus.ALARM and "ALARM:1" in r.message
    assert "Hard limit" in r.message


def test_lost_acknowledgements_watchdog(job_file):
    with PtyEmulator(ack_latency_s=0.002) as pe:
        _during(pe, lambda e: len(e.received_lines) > 50,
                lambda e: setattr(e, "drop_replies", True))
        t0 = time.monotonic()
        job, r = _stream(pe.port, job_file)
    assert r.status is StreamStatus.LOST and "never acknowledged" in r.message
    assert time.monotonic() - t0 < 5.0


def test_silent_controller_watchdog(job_file):
    with PtyEmulator(ack_latency_s=0.002) as pe:
        _during(pe, lambda e: len(e.received_lines) > 50, lambda e: setattr(e, "mute", True))
        t0 = time.monotonic()
        job, r = _stream(pe.port, job_file)
    assert r.status is StreamStatus.LOST and "stopped answering" in r.message
    assert time.monotonic() - t0 < 5.0


def test_vanished_port_mid_job_exits_3_with_line_count_and_resume_path(job_file, capsys):
    """Issue 14, finding 3: a port that vanishes mid-job is a stop like any other: exit 3
    (not 2, the input was fine), within 2 s, with the line count and the resume path,
    saying plainly that the controller could not be reset."""
    pe = PtyEmulator(ack_latency_s=0.002, speedup=5)
    try:
        t_vanish = []

        def pull():
            while len(pe.emulator.received_lines) < 40:
                time.sleep(0.001)
            t_vanish.append(time.monotonic())
            pe.vanish()
        threading.Thread(target=pull, daemon=True).start()
        rc = main(["stream", str(job_file), "--port", pe.port, "--connect-timeout", "0.3",
                   "--no-verify"])
        elapsed = time.monotonic() - t_vanish[0]
    finally:
        pe.close()
    err = capsys.readouterr().err
    assert rc == 3 and elapsed < 2.0, err
    assert err.count("\n") == 1 and "port failed" in err and pe.port in err
    assert re.search(r"\(\d+/\d+ lines acknowledged", err)
    assert re.search(r"resume with --resume-from-path \d+", err)
    assert "could not hold or reset the controller" in err


def test_vanished_port_returns_lost_with_the_resume_path(job_file):
    pe = PtyEmulator(speedup=5)
    try:
        job = prepare_job(job_file)
        link = open_port(pe.port)
        info = connect(link, banner_timeout_s=0.3)
        threading.Timer(0.2, pe.vanish).start()
        r = stream_job(link, job, info, FAST)
    finally:
        pe.close()
    assert r.status is StreamStatus.LOST and "port failed" in r.message
    assert r.resume_from_path is not None and 0 < r.acked < r.total


# ------------------------------------------------------------------ keys


def test_pause_resume_abort_send_exactly_the_realtime_bytes(job_file):
    """p pauses (``!``: no new line is sent while held), p resumes (``~``), a aborts
    (``!``, the hold completes, then 0x18). Stock grbl already switched the laser off in
    the hold, so no 0x9E is sent."""
    emu = Emulator()
    script = []
    state = {"t": None, "sent_at_pause": None}

    def keys() -> str:
        n = len(emu.received_lines)
        if not script and n > 40:
            script.append("p")
            state["t"] = time.monotonic()
            state["sent_at_pause"] = n
            return "p"
        if script == ["p"] and time.monotonic() - state["t"] > 0.3:
            script.append("p2")
            state["held_lines"] = n
            return "p"
        if script == ["p", "p2"] and n > state["held_lines"] + 20:
            script.append("a")
            return "a"
        return ""
    with PtyEmulator(emu, speedup=10) as pe:
        job, r = _stream(pe.port, job_file, keys=keys)
    assert r.status is StreamStatus.ABORTED
    # (a leading 0x18 is connect's soft reset when pyserial's open flushed the banner)
    assert emu.realtime in ([ord("!"), ord("~"), ord("!"), 0x18],
                            [0x18, ord("!"), ord("~"), ord("!"), 0x18])
    # while held, at most what was already in the ring got parsed
    assert state["held_lines"] - state["sent_at_pause"] <= 128 // 4
    assert emu.alarm_code is None            # reset after the hold completed: no ALARM:3


def m3_job(path: Path, n: int = 60) -> Path:
    """A constant-power (M3) laser job: the case where a lit laser at rest burns."""
    lines = ["G21", "G90", "G0 X-5 Y-5", "M3 S250", "G1 F1200"]
    lines += [f"G1 X{-5 - 10 * (k % 2)} Y{-5 - 2 * k} S250" for k in range(n)]
    lines += ["M5 S0", "M2"]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.mark.parametrize("stock", [True, False])
def test_a_paused_m3_laser_job_keeps_the_laser_off_for_the_whole_hold(tmp_path, stock):
    """Issue 14, finding 1. Stock 1.1h switches the laser off when the hold completes and
    0x9E would turn it back on: the streamer reads the hold's status (FS:/A:) and sends
    0x9E only on a build that left the laser lit, once. Sampled every emulator tick, the
    laser is off in the whole hold (a non-stock build: from the first status that shows
    it on, within a poll period)."""
    emu = Emulator(laser_off_in_hold=stock)
    emu.laser_trace = []
    state: dict = {}

    def keys() -> str:
        now = time.monotonic()
        if "t" not in state and emu.laser_pwm > 0 and len(emu.received_lines) > 20:
            state["t"] = now
            return "p"
        if "t" in state and "resumed" not in state and now - state["t"] > 1.0:
            state["resumed"] = True
            return "p"
        return ""
    with PtyEmulator(emu, speedup=4, ack_latency_s=0.002) as pe:
        job, r = _stream(pe.port, m3_job(tmp_path / "m3.gcode", 24), keys=keys)
    assert r.status is StreamStatus.DONE, r.message
    held = [(t, pwm) for t, st, pwm in emu.laser_trace if st == "Hold:0"]
    assert held and state.get("resumed")
    assert max(p for _, _, p in emu.laser_trace) == 64         # S250 of 1000 when cutting
    if stock:
        assert all(pwm == 0 for _, pwm in held)
        assert 0x9E not in emu.realtime
    else:
        assert emu.realtime.count(0x9E) == 1                     # never toggled blind
        lit = [t for t, pwm in held if pwm > 0]
        assert lit and lit[-1] - held[0][0] <= 1.0 / FAST.poll_hz + 0.1
        assert all(pwm == 0 for t, pwm in held if t > lit[-1])


# ------------------------------------------------------------------ check mode, resume


def test_check_mode_parses_without_motion_and_lists_every_error(job_file, tmp_path):
    with PtyEmulator() as pe:
        job, r = _stream(pe.port, job_file, options=StreamOptions(check=True))
        assert r.status is StreamStatus.CHECKED, r.message
        assert pe.emulator.position == [0.0, 0.0, 0.0] and not pe.emulator.check_mode
        sent = [ln.decode() for ln in pe.emulator.received_lines]
        assert sent[3] == "$C" and sent[-1] == "$C"
    lines = _lines(job_file)
    emu = Emulator(errors={lines[9]: 33, lines[99]: 20})
    with PtyEmulator(emu) as pe:
        job, r = _stream(pe.port, job_file, options=StreamOptions(check=True))
    assert r.status is StreamStatus.ERROR
    assert [e.line for e in r.errors][:2] == [10, 100]


def test_resume_from_path_sends_header_then_that_path_on(job_file):
    side = json.loads(job_file.with_suffix(".json").read_text())
    k = 7
    first = side["paths"][k - 1]["first_line"]
    lines = job_file.read_text().splitlines()
    bad = first + 5
    emu = Emulator(errors={lines[bad - 1]: 20})
    with PtyEmulator(emu) as pe:
        job, r = _stream(pe.port, job_file, resume=k)
    sent = [ln.decode() for ln in emu.received_lines[3:]]
    head = side["header_lines"]
    assert sent[:head] == lines[:head]
    assert sent[head:head + 5] == lines[first - 1:first + 4]
    assert r.errors[0].line == bad                     # numbered as in the file
    assert r.resume_from_path == k


# ------------------------------------------------------------------ refusals, bad input


def test_refuses_laser_job_with_laser_mode_off(job_file, capsys):
    rc = main(["stream", str(job_file), "--port", "grblemu://?laser=0"])
    err = capsys.readouterr().err
    assert rc == 2 and "$32=0" in err and err.count("\n") == 1


def test_soft_limits_use_the_work_offset(job_file):
    job = prepare_job(job_file)
    emu = Emulator(settings={20: 1})
    with PtyEmulator(emu) as pe:
        link = open_port(pe.port)
        try:
            info = connect(link, banner_timeout_s=0.3)
            with pytest.raises(MachineError, match="soft limits on X"):
                preflight(job, info, pe.port)
        finally:
            link.close()
    emu = Emulator(settings={20: 1})
    emu.offsets["G54"] = (-300.0, -300.0, -10.0)
    with PtyEmulator(emu) as pe:
        job, r = _stream(pe.port, job_file)
    assert r.status is StreamStatus.DONE and emu.alarm_code is None


def test_controller_in_alarm_is_refused_never_unlocked(job_file):
    emu = Emulator()
    emu.alarm(1)
    with PtyEmulator(emu) as pe:
        link = open_port(pe.port)
        try:
            with pytest.raises(MachineError, match="Alarm state"):
                connect(link, banner_timeout_s=0.3)
        finally:
            link.close()
    assert b"$X" not in b"".join(emu.received_lines)


def test_no_banner_then_soft_reset(job_file):
    emu = Emulator()
    emu.read()                                         # a board that did not reset on open
    with PtyEmulator(emu) as pe:
        link = open_port(pe.port)
        try:
            info = connect(link, banner_timeout_s=0.2)
        finally:
            link.close()
    assert emu.realtime[:1] == [0x18] and info.rx_size == 127 and info.planner_blocks == 15
    assert info.settings[32] == 1


@pytest.mark.parametrize("text, needle", [
    ("G21\nG1 X1 F100 (ok?)\n", "'?' inside the comment"),
    ("G21\nG1 X1 F100 ; stop!\n", "'!' inside the comment"),
    ("G21\nG1 X" + "1" * 90 + "\n", "at most 80"),
    ("G21\nG1 X1 \u00b0\n", "not ASCII"),
    ("\n\n", "no G-code lines"),
])
def test_bad_gcode_exit_2_one_line(tmp_path, capsys, text, needle):
    p = tmp_path / "bad.gcode"
    p.write_bytes(text.encode("utf-8"))
    rc = main(["stream", str(p), "--port", "grblemu://"])
    err = capsys.readouterr().err
    assert rc == 2 and needle in err and err.count("\n") == 1 and str(p) in err


def test_comments_are_stripped_before_sending(tmp_path):
    p = tmp_path / "c.gcode"
    p.write_text("G21 (mm)\nG90 ; absolute\n(just a comment)\nG1 X1 F100\n")
    emu = Emulator()
    with PtyEmulator(emu) as pe:
        job, r = _stream(pe.port, p)
    assert r.status is StreamStatus.DONE
    assert [ln.decode() for ln in emu.received_lines[3:]] == ["G21", "G90", "G1 X1 F100"]


def test_nonexistent_port_and_bad_resume(job_file, capsys):
    assert main(["stream", str(job_file), "--port", "/dev/does-not-exist"]) == 2
    err = capsys.readouterr().err
    assert "/dev/does-not-exist: cannot open the port" in err and err.count("\n") == 1
    assert main(["stream", str(job_file), "--port", "grblemu://", "--resume-from-path",
                 "100000"]) == 2
    assert "does not exist; the job has paths 1 to" in capsys.readouterr().err
    bare = job_file.parent / "bare.gcode"
    bare.write_text(job_file.read_text())
    assert main(["stream", str(bare), "--port", "grblemu://", "--resume-from-path", "2"]) == 2
    assert "needs the sidecar" in capsys.readouterr().err
    with pytest.raises(InputError):
        prepare_job(job_file.parent / "missing.gcode")


def test_cli_stream_check_and_done_exit_codes(job_file, capsys):
    assert main(["stream", str(job_file), "--port", "grblemu://?latency_ms=2&speedup=50"]) == 0
    out = capsys.readouterr().out
    assert "done: all" in out and "Idle with an empty planner" in out
    assert main(["stream", str(job_file), "--port", "grblemu://", "--check"]) == 0
    assert "check mode: all" in capsys.readouterr().out


def test_stream_without_pyserial_names_the_extra(job_file):
    from conftest import run_without

    r = run_without(("serial",), f"""
        import sys
        from rigidfold.cli import main
        sys.exit(main(['stream', {str(job_file)!r}, '--port', '/dev/ttyUSB0']))
        """)
    assert r.returncode == 2, r.stderr
    assert "pip install 'rigidfold[rig]'" in r.stderr and r.stderr.count("\n") == 1


# ------------------------------------------------------------------ two-sided CLI


def test_two_sided_cli_writes_front_and_back(tmp_path, corpus):
    svg = corpus / "origamisimulator" / "miura-ori.svg"
    out = tmp_path / "cp"
    assert main(["gcode", str(svg), "--machine", "laser-grbl", "--mountain", "back",
                 "--valley", "front", "-o", str(out), "-q"]) == 0
    front = json.loads((tmp_path / "cp.front.json").read_text())
    back = json.loads((tmp_path / "cp.back.json").read_text())
    assert (front["side"], front["run_order"], back["side"], back["run_order"]) == \
        ("front", 1, "back", 2)
    f_letters = {p["letter"] for p in front["paths"] if p["kind"] == "crease"}
    b_letters = [p["letter"] for p in back["paths"] if p["kind"] == "crease"]
    assert f_letters == {"V"} and set(b_letters) == {"M", "B"}
    assert b_letters[-1] == "B" and "B" not in b_letters[:b_letters.index("B")]
    assert sum(p["kind"] == "registration" for p in front["paths"]) == 6
    # both files stream cleanly (and are real G-code for the parser)
    for name in ("cp.front.gcode", "cp.back.gcode"):
        job = prepare_job(tmp_path / name)
        assert job.laser and np.all(np.asarray(job.extent_min) >= 0)
    assert not (tmp_path / "cp.gcode").exists()


def test_gcode_unknown_machine_exit_2_one_line(job_file, capsys):
    fold = job_file.with_name("cp.fold")
    assert main(["gcode", str(fold), "--machine", "laser-9000", "-o",
                 str(job_file.with_name("x.gcode"))]) == 2
    err = capsys.readouterr().err
    assert "unknown machine 'laser-9000'" in err and "laser-grbl" in err
    assert err.count("\n") == 1 and not job_file.with_name("x.gcode").exists()


def test_a_pause_longer_than_the_ack_watchdog_then_resume_finishes(job_file):
    """Held for longer than ``ack_s``: no watchdog fires, and the job completes."""
    emu = Emulator()
    state: dict = {}

    def keys() -> str:
        if "t" not in state and len(emu.received_lines) > 40:
            state["t"] = time.monotonic()
            return "p"
        if "t" in state and "resumed" not in state and \
                time.monotonic() - state["t"] > 2 * FAST.ack_s:
            state["resumed"] = True
            return "r"
        return ""
    with PtyEmulator(emu, ack_latency_s=0.002) as pe:
        job, r = _stream(pe.port, job_file, keys=keys)
    assert state.get("resumed") and r.status is StreamStatus.DONE, r.message
    assert emu.responses == len(emu.received_lines)


# ------------------------------------------------------------------ issue 14: what grbl does


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_dwell_that_holds_its_ok_while_idle_is_not_declared_lost(tmp_path):
    """Finding 2: grbl reports Idle during ``G4 P1.5`` and holds the ok; the ack watchdog
    (0.6 s here) allows for the dwell and the job completes."""
    job = _write(tmp_path / "dwell.gcode", ["G21", "G90", "G1 X-5 F3000", "G4 P1.5",
                                              "G1 X-10", "G1 X-12", "M2"])
    with PtyEmulator(speedup=1) as pe:
        t0 = time.monotonic()
        _, r = _stream(pe.port, job)
        took = time.monotonic() - t0
    assert r.status is StreamStatus.DONE, r.message
    assert took > 1.5 and pe.emulator.position == [-12.0, 0.0, 0.0]


def test_g4_p5_job_completes_exit_0(tmp_path, capsys):
    """Must hold: a real ``G4 P5`` (5 s, in real time) completes with exit 0."""
    job = _write(tmp_path / "p5.gcode", ["G21", "G90", "G1 X-2 F3000", "G4 P5", "G1 X-4",
                                           "M2"])
    t0 = time.monotonic()
    assert main(["stream", str(job), "--port", "grblemu://?speedup=1"]) == 0
    assert time.monotonic() - t0 > 5.0
    assert "done: all 6 lines acknowledged" in capsys.readouterr().out


def test_lost_acknowledgements_stop_resets_the_controller(job_file):
    """Finding 2, second half: a watchdog stop holds, then resets — nothing stays queued."""
    with PtyEmulator(ack_latency_s=0.002) as pe:
        _during(pe, lambda e: len(e.received_lines) > 50,
                lambda e: setattr(e, "drop_replies", True))
        job, r = _stream(pe.port, job_file)
        time.sleep(0.1)
        emu = pe.emulator
        assert r.status is StreamStatus.LOST and "soft reset" in r.message
        assert emu.realtime[-1] == 0x18 and emu.idle() and not emu.hold


def _accel_settings(a: float) -> dict:
    return {120: a, 121: a}


def test_status_is_polled_at_the_poll_rate_while_waiting_for_the_hold(job_file):
    """Finding 5: a slow hold (30 mm/s^2 from the travel speed: seconds) is waited for
    with ``?`` at ``poll_hz``, not as fast as replies come back."""
    emu = Emulator(settings=_accel_settings(30.0))
    aborted: dict = {}

    def keys() -> str:
        if not aborted and emu.v > 20.0:
            aborted["t"] = time.monotonic()
            aborted["polls"] = len(emu.polls)
            return "a"
        return ""
    opts = StreamOptions(poll_hz=5.0, silence_s=1.0, ack_s=0.6, hold_s=3.0)
    with PtyEmulator(emu, speedup=1) as pe:
        job, r = _stream(pe.port, job_file, options=opts, keys=keys)
    assert r.status is StreamStatus.ABORTED and aborted
    polls = emu.polls[aborted["polls"]:]
    span = polls[-1] - polls[0]
    assert span > 0.5                               # the hold took a while
    assert len(polls) <= opts.poll_hz * span + 2    # 5 Hz, not hundreds a second


def test_second_ctrl_c_during_the_hold_still_resets(job_file):
    """Finding 4: Ctrl-C, then Ctrl-C again 50 ms later (while the hold decelerates): the
    controller still gets its reset — never left in Hold with lines queued — and the
    message gives the line count and the resume path. A real process, a real SIGINT, a
    real pseudo-terminal."""
    import os
    import signal
    import subprocess
    import sys

    emu = Emulator(settings=_accel_settings(20.0))
    with PtyEmulator(emu, speedup=1) as pe:
        env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]))
        proc = subprocess.Popen(
            [sys.executable, "-c", "import sys; from rigidfold.cli import main; "
             f"sys.exit(main(['stream', {str(job_file)!r}, '--port', {pe.port!r}, "
             "'--no-verify', '--connect-timeout', '0.5']))"],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 20
        while emu.v < 15.0 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.005)
        assert emu.v >= 15.0, "the job never got moving"
        proc.send_signal(signal.SIGINT)
        time.sleep(0.05)
        assert emu.hold and not emu.hold_complete      # still decelerating
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=20)
        time.sleep(0.1)
        assert proc.returncode == 130, err
        assert emu.realtime[-1] == 0x18 and not emu.hold
        assert emu.ring_used == 0 and emu.planner_used == 0
    assert "aborted" in err and "interrupted again" in err
    assert re.search(r"\(\d+/\d+ lines acknowledged", err)
    assert re.search(r"resume with --resume-from-path \d+", err)


def test_error_mid_job_message_says_what_character_counting_ran(tmp_path):
    """Finding 6, measured: an error at line 4 while lines behind it are already in the
    receive buffer — grbl runs them; the message reports how many it accepted, which is
    exactly what the emulator processed after the bad line, and never claims that no
    buffered line ran."""
    lines = ["G21", "G90", "G1 F600", "G1 X-0.3 F-1"] + \
            [f"G1 X-{0.3 * (k + 2):.1f} Y-{0.2 * (k % 2):.1f}" for k in range(40)]
    job = _write(tmp_path / "err.gcode", lines)
    emu = Emulator()
    with PtyEmulator(emu, speedup=1) as pe:
        _, r = _stream(pe.port, job)
    assert r.status is StreamStatus.ERROR and r.errors[0].line == 4
    assert "line 4: error:4" in r.message and "no buffered line runs" not in r.message
    got = [ln.decode() for ln in emu.received_lines]
    after = len(got) - 1 - got.index("G1 X-0.3 F-1")
    m = re.search(r"it accepted (\d+) of them", r.message)
    assert m and int(m.group(1)) == after and after > 0
    assert emu.position[0] < 0                      # and they moved the machine


def test_verify_refuses_the_job_before_anything_moves(tmp_path, capsys):
    """Finding 6's safe way: ``--verify`` (the default on a real port) runs ``$C`` first."""
    lines = ["G21", "G90", "G1 F600", "G1 X-0.3 F-1"] + [f"G1 X-{k}" for k in range(1, 30)]
    job = _write(tmp_path / "err.gcode", lines)
    emu = Emulator()
    with PtyEmulator(emu) as pe:
        rc = main(["stream", str(job), "--port", pe.port, "--connect-timeout", "0.5"])
    err = capsys.readouterr().err
    assert rc == 3 and "line 4: error:4" in err and "nothing was streamed" in err
    assert emu.position == [0.0, 0.0, 0.0] and not emu.check_mode
    assert b"$C" in emu.received_lines


@pytest.mark.parametrize("bad, code", [("G99", 20), ("G1 X-3 F-1", 4)])
def test_check_over_grblemu_finds_what_grbl_rejects(tmp_path, capsys, bad, code):
    """Must hold: ``stream --check`` over ``grblemu://`` exits 3 naming the line."""
    job = _write(tmp_path / "bad.gcode", ["G21", "G90", "G1 X-1 F600", bad, "G1 X-2", "M2"])
    assert main(["stream", str(job), "--port", "grblemu://", "--check"]) == 3
    err = capsys.readouterr().err
    assert f"the first is line 4: error:{code}" in err


@pytest.mark.parametrize("program, axis, where", [
    (["G21", "G91", "G0 X-100", "G0 X-100", "G0 X-100", "G0 X-150"], "X", -450.0),
    (["G21", "G90", "G0 X-10", "G92 X-300", "G0 X0"], "X", 290.0),
    (["G21", "G90", "G53 G0 Y10"], "Y", 10.0),
    (["G21", "G90", "G0 X-395 Y-200", "G2 X-395 Y-200 I-10 J0 F600"], "X", None),
    (["G20", "G90", "G0 X-16"], "X", -406.4),
])
def test_bed_precheck_follows_g91_g92_g53_arcs_and_inches(tmp_path, program, axis, where):
    """Finding 7: each job is refused before a byte is sent, where grbl would stop with
    ALARM:2; the message names the line and the machine coordinate reached."""
    job = prepare_job(_write(tmp_path / "j.gcode", program))
    emu = Emulator(settings={20: 1, 22: 1})
    with PtyEmulator(emu) as pe:
        link = open_port(pe.port)
        try:
            info = connect(link, banner_timeout_s=0.3)
            with pytest.raises(MachineError, match=f"soft limits on {axis}") as exc:
                preflight(job, info, pe.port)
        finally:
            link.close()
    reached = float(re.search(rf"machine {axis} (-?\d+\.\d+) mm", str(exc.value)).group(1))
    assert not -400.0 <= reached <= 0.0
    if where is not None:
        assert reached == pytest.approx(where)
    else:                                 # the arc: its first segment end beyond -400
        assert -415.0 <= reached < -400.0
    assert not [ln for ln in emu.received_lines if ln.startswith(b"G")]


def test_soft_limit_alarm_mid_job_is_reset_and_said_so(tmp_path):
    """Finding 7: past the pre-check (called without it here), grbl's ALARM:2 locks the
    controller ([MSG:Reset to continue], silent to ``?``); the streamer resets it and says
    so, instead of asking the user to home or unlock a controller that ignores both."""
    job = prepare_job(_write(tmp_path / "j.gcode",
                             ["G21", "G91", "G1 F3000"] + ["G1 X-30"] * 20))
    emu = Emulator(settings={20: 1, 22: 1})
    with PtyEmulator(emu) as pe:
        link = open_port(pe.port)
        try:
            info = connect(link, banner_timeout_s=0.3)
            r = stream_job(link, job, info, FAST)
        finally:
            link.close()
    assert r.status is StreamStatus.ALARM and "ALARM:2" in r.message
    assert "reset the controller" in r.message and "stays in Alarm" in r.message
    assert not emu.critical and emu.alarm_code == 2 and emu.realtime[-1] == 0x18
    assert emu.position[0] >= -400.0 - 1e-6


def test_connect_through_a_blank_eeprom_start_up(job_file):
    """settings.c: a blank EEPROM prints error:7 and the settings before the banner; the
    connect sequence is not confused by a reply to no line (and may miss it entirely if
    opening the port flushed it)."""
    emu = Emulator(blank_eeprom=True)
    with PtyEmulator(emu) as pe:
        link = open_port(pe.port)
        try:
            info = connect(link, banner_timeout_s=0.3)
        finally:
            link.close()
    assert info.version == "1.1h" and len(info.settings) == 34 and info.rx_size == 127


@pytest.mark.parametrize("report, on", [
    ("<Hold:0|MPos:0,0,0|FS:0,0>", False),
    ("<Hold:0|MPos:0,0,0|FS:0,250|A:S>", True),
    ("<Hold:0|MPos:0,0,0|FS:0,250>", True),
    ("<Hold:0|MPos:0,0,0|F:0|Ov:100,100,100>", False),     # no variable spindle: Ov, no A
    ("<Hold:0|MPos:0,0,0|F:0|Ov:100,100,100|A:C>", True),
    ("<Hold:0|MPos:0,0,0|F:0>", None),                     # cannot tell: never toggle
])
def test_laser_state_is_read_from_the_report_never_guessed(report, on):
    from rig.protocol import Streamer
    from rig.stream import laser_on_in

    st = Streamer([]).receive(report.encode() + b"\r\n")[0]
    assert laser_on_in(st) is on


@pytest.mark.parametrize("line, seconds", [("G4 P5", 5.0), ("G04P0.25", 0.25),
                                           ("G1 X4 P5", 0.0), ("G40", 0.0), ("M2", 0.0)])
def test_held_ok_allowance(line, seconds):
    from rig.stream import held_ok_seconds

    assert held_ok_seconds(line) == seconds
