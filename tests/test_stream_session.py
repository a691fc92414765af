"""Streaming over real ports: a pseudo-terminal and the ``grblemu://`` pyserial handler
(issue 6, items 4-5). Every test talks to the emulator through pyserial."""

from __future__ import annotations

import json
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
from rig.transport import PortLost, open_port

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
    job, r = _stream("grblemu://?latency_ms=10&rx=128", job_file)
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
        ln = f"G1X{i % 97}Y{i % 89}"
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


def test_vanished_port_ends_within_two_seconds(job_file, capsys):
    pe = PtyEmulator(ack_latency_s=0.002, block_time_s=0.01)
    try:
        t_vanish = []

        def pull():
            while len(pe.emulator.received_lines) < 40:
                time.sleep(0.001)
            t_vanish.append(time.monotonic())
            pe.vanish()
        threading.Thread(target=pull, daemon=True).start()
        rc = main(["stream", str(job_file), "--port", pe.port, "--connect-timeout", "0.3"])
        elapsed = time.monotonic() - t_vanish[0]
    finally:
        pe.close()
    err = capsys.readouterr().err
    assert rc == 2 and elapsed < 2.0
    assert err.count("\n") == 1 and "port failed" in err and pe.port in err


def test_vanished_port_raises_port_lost(job_file):
    pe = PtyEmulator(block_time_s=0.01)
    try:
        job = prepare_job(job_file)
        link = open_port(pe.port)
        info = connect(link, banner_timeout_s=0.3)
        threading.Timer(0.2, pe.vanish).start()
        with pytest.raises(PortLost):
            stream_job(link, job, info, FAST)
    finally:
        pe.close()


# ------------------------------------------------------------------ keys


def test_pause_resume_abort_send_exactly_the_realtime_bytes(job_file):
    """p pauses (``!``: no new line is sent while held; once the hold is complete the
    laser is switched off with 0x9E), p resumes (``~``), a aborts (``!``, the hold
    completes, then 0x18)."""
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
            state["laser_off_in_hold"] = emu.spindle_stopped and emu.hold
            script.append("p2")
            state["held_lines"] = n
            return "p"
        if script == ["p", "p2"] and n > state["held_lines"] + 20:
            script.append("a")
            return "a"
        return ""
    with PtyEmulator(emu, block_time_s=0.004) as pe:
        job, r = _stream(pe.port, job_file, keys=keys)
    assert r.status is StreamStatus.ABORTED
    # (a leading 0x18 is connect's soft reset when pyserial's open flushed the banner)
    assert emu.realtime in ([ord("!"), 0x9E, ord("~"), ord("!"), 0x18],
                            [0x18, ord("!"), 0x9E, ord("~"), ord("!"), 0x18])
    assert state["laser_off_in_hold"] and not emu.spindle_stopped
    # while held, at most what was already in the ring got parsed
    assert state["held_lines"] - state["sent_at_pause"] <= 128 // 4
    assert emu.alarm_code is None            # reset after the hold completed: no ALARM:3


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
    assert main(["stream", str(job_file), "--port", "grblemu://?latency_ms=2"]) == 0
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
