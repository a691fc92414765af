"""Sans-IO GRBL streamer against the in-process emulator (issue 6, items 4-5)."""

from __future__ import annotations

import random

from hypothesis import given, settings, strategies as st

from rig.emulator import BANNER, Emulator
from rig.protocol import (Alarm, Banner, Done, Error, Message, Ok, Reset, Status, Streamer,
                          Unknown)


def make_line(length: int, rnd: random.Random) -> str:
    """A line grbl accepts of exactly ``length`` characters (2..70): a command or a word
    whose number is padded with digits, sometimes with a space after the first word."""
    if length == 2:
        return rnd.choice(["G0", "M9", "M5", "M3"])
    if length == 3:
        return rnd.choice(["G90", "G21", "M05"])
    head = rnd.choice([h for h in ("G0X", "G0Y", "G0Z", "F", "S", "G0 X", "G91X")
                       if len(h) < length])
    line = head + "1" * (length - len(head))
    assert len(line) == length, (line, length)
    return line


jobs = st.tuples(st.lists(st.integers(2, 70), min_size=1, max_size=60),
                 st.integers(0, 2**32 - 1).map(random.Random))


def drive(streamer: Streamer, emu: Emulator, rnd: random.Random, *, poll_rate=0.1,
          hook=None, max_iter=200_000) -> list:
    """Interleave sending, planner steps, reads and ``?`` polls in a random order."""
    events: list = streamer.receive(emu.read())  # the power-up banner, before streaming
    for i in range(max_iter):
        if streamer.done or streamer.stopped:
            break
        r = rnd.random()
        if r < poll_rate:
            emu.feed(streamer.poll())
        elif r < 0.4:
            emu.feed(streamer.bytes_to_send())
            assert streamer.buffered <= streamer.rx_size
        elif r < 0.7:
            emu.step()
        else:
            got = streamer.receive(emu.read())
            events += got
            if hook:
                hook(i, got)
        if i % 50 == 49:  # the 10 Hz poll of a real sender, whatever the schedule
            emu.feed(streamer.poll())
    events += streamer.receive(emu.read())
    return events


@settings(max_examples=150, deadline=None)
@given(jobs, st.integers(0, 5))
def test_random_jobs_never_overflow_and_finish_done(job, latency):
    lengths, rnd = job
    lines = [make_line(n, rnd) for n in lengths]
    emu = Emulator(latency_lines=latency)
    st_ = Streamer(lines)
    assert isinstance(st_.receive(emu.read())[0], Banner)  # power-up banner: no reset
    events = drive(st_, emu, rnd)
    assert emu.dropped == 0
    assert emu.received_lines == [ln.encode() for ln in lines]  # each exactly once, in order
    oks = [e.line for e in events if isinstance(e, Ok)]
    assert oks == list(range(1, len(lines) + 1))  # exactly one response per line
    assert not [e for e in events if isinstance(e, (Error, Alarm, Reset, Unknown))]
    assert st_.done and sum(isinstance(e, Done) for e in events) == 1
    # Done came after the last ok and after an Idle status.
    last_ok = max(i for i, e in enumerate(events) if isinstance(e, Ok))
    done_at = next(i for i, e in enumerate(events) if isinstance(e, Done))
    assert done_at > last_ok
    assert isinstance(events[done_at - 1], Status) and events[done_at - 1].state == "Idle"
    assert "?" not in "".join(ln.decode() for ln in emu.received_lines)


@settings(max_examples=80, deadline=None)
@given(jobs, st.integers(0, 3), st.data())
def test_error_mid_job_stops_at_once_with_source_line(job, latency, data):
    lengths, rnd = job
    lines = [make_line(n, rnd) for n in lengths]
    bad = data.draw(st.integers(1, len(lines)))
    emu = Emulator(latency_lines=latency, errors={bad: 22})
    s = Streamer(lines)
    sent_after_error = []

    def hook(_i, got):
        if any(isinstance(e, Error) for e in got):
            sent_after_error.append(s.bytes_to_send())

    events = drive(s, emu, rnd, hook=hook)
    assert s.state == "error" and not s.done
    assert s.error.line == bad and s.error.code == 22
    assert "Feed rate" in s.error.meaning
    assert sent_after_error == [b""]
    assert s.bytes_to_send() == b""
    assert emu.dropped == 0
    # Nothing after the bad line's ok was queued beyond what was already in flight.
    assert s.sent <= len(lines)
    assert [e.line for e in events if isinstance(e, Error)] == [bad]


def test_error_line_numbers_count_blank_lines():
    lines = ["G21", "", "G90", "   ", "G1X1F100", "G1X999"]
    emu = Emulator(errors={"G1X999": 33})
    s = Streamer(lines)
    drive(s, emu, random.Random(1))
    assert s.error == Error(6, 33, s.error.meaning) and "invalid target" in s.error.meaning


@settings(max_examples=80, deadline=None)
@given(jobs, st.data())
def test_reset_mid_job_clears_in_flight_and_never_resumes(job, data):
    lengths, rnd = job
    lines = [make_line(n, rnd) for n in lengths] * 3
    at = data.draw(st.integers(0, 200))
    emu = Emulator()
    s = Streamer(lines)

    def hook(i, _got):
        if i >= at and s.in_flight and s.state == "streaming":
            emu.feed(b"\x18")  # someone pressed reset on the controller

    events = drive(s, emu, rnd, hook=hook)
    resets = [e for e in events if isinstance(e, Reset)]
    if not resets:  # the job finished before the reset point
        assert s.done
        return
    # Reset while moving reports ALARM:3 before the banner; either way the queue is gone.
    assert s.state in ("reset", "alarm") and s.in_flight == [] and s.buffered == 0
    if s.state == "alarm":
        assert s.error.code == 3
    assert resets[0].lost >= 1
    assert s.bytes_to_send() == b""
    state = s.state
    sent = s.sent
    for _ in range(20):  # the controller comes back; the streamer never resumes by itself
        emu.feed(s.poll())
        emu.run()
        late = s.receive(emu.read())
        # Lines sent in the race before the banner arrived may still be answered: they
        # are stray acknowledgements, never counted as progress.
        assert not [e for e in late if isinstance(e, (Ok, Done))]
        assert s.bytes_to_send() == b""
    assert s.state == state and s.sent == sent and not s.done


def test_alarm_mid_job_stops_with_line():
    lines = [f"G1X{i}F500" for i in range(40)]
    emu = Emulator()
    s = Streamer(lines)
    s.receive(emu.read())
    emu.feed(s.bytes_to_send())
    for _ in range(5):
        emu.step()
    s.receive(emu.read())
    oldest = s.in_flight[0]
    emu.alarm(1)
    events = s.receive(emu.read())
    assert events[0] == Alarm(1, events[0].meaning, oldest) and "Hard limit" in events[0].meaning
    assert events[1:] == [Message("[MSG:Reset to continue]")]
    assert s.state == "alarm" and s.bytes_to_send() == b""
    emu.feed(s.poll())
    emu.run()
    assert emu.read() == b""         # protocol.c: locked, not even a status report
    emu.feed(b"\x18")
    emu.feed(b"G0X1\n")
    emu.run()
    out = emu.read()
    assert out.endswith(b"[MSG:'$H'|'$X' to unlock]\r\nerror:9\r\n")  # G-code locked out
    assert not [e for e in s.receive(out) if isinstance(e, Ok)]


def test_pause_resume_abort_bytes():
    s = Streamer(["G1X1F100"] * 50)
    assert s.pause() == b"!"
    assert s.bytes_to_send() == b""  # no new lines while held
    assert s.resume() == b"~"
    assert s.bytes_to_send() != b""
    assert s.poll() == b"?"
    assert s.abort() == b"!\x18"
    assert s.state == "aborted" and s.bytes_to_send() == b""


def test_pause_resume_abort_on_emulator():
    emu = Emulator()
    s = Streamer([f"G1X{i}F500" for i in range(60)])
    emu.read()
    emu.feed(s.bytes_to_send())
    emu.step(), emu.step()
    emu.feed(s.pause())
    assert emu.hold
    planned = len(emu._planner)
    for _ in range(10):
        emu.step()
    assert len(emu._planner) >= planned  # held: nothing executes
    emu.feed(b"?")
    assert b"<Hold:0|" in emu.read()
    emu.feed(s.resume())
    assert not emu.hold
    emu.feed(s.abort())
    assert emu.realtime == [ord("!"), ord("~"), ord("!"), 0x18]
    out = emu.read()
    assert BANNER in out and emu.ring_used == 0
    s.receive(out)
    assert s.state == "aborted"


# ---- emulator behaviour from GRBL.md


def test_emulator_crlf_gives_two_oks_and_realtime_in_comment():
    emu = Emulator()
    emu.read()
    emu.feed(b"G1X1F100 (ok?)\r\n")
    assert emu.read().startswith(b"<Idle|")  # '?' acted even inside the comment
    emu.run()
    assert emu.read() == b"ok\r\nok\r\n"


def test_emulator_ring_drops_overflow_silently():
    emu = Emulator()
    emu.feed(b"G1X1\n" * 30)  # 150 bytes into a 128-byte ring that holds 127 (serial.c)
    assert emu.ring_used == 127 and emu.dropped == 23
    emu.feed(b"?")  # real-time bytes still act when the ring is full
    assert b"<Idle|" in emu.read()


def test_emulator_errors_and_system_commands():
    emu = Emulator()
    emu.read()
    emu.feed(b"G1Q5\nX\n$I\n$C\nG1X5F100\nG1X" + b"1" * 90 + b"\n$C\n")
    emu.run()
    out = emu.read().decode()
    assert out.startswith("error:20\r\nerror:2\r\n[VER:")
    assert "[OPT:V,15,128]" in out and "[MSG:Enabled]" in out and "[MSG:Disabled]" in out
    # leaving check mode answers, then resets (the banner comes after the ok)
    assert "error:11" in out and out.endswith("[MSG:Disabled]\r\nok\r\n" + BANNER.decode())
    assert not emu.check_mode


def test_parser_is_not_frozen_by_junk():
    s = Streamer(["G1X1F100"])
    s.bytes_to_send()
    events = s.receive(b"<Run|MPos:0,0,0\r\n[MSG:x]\r\no")
    assert isinstance(events[0], Unknown)
    events = s.receive(b"k\r\n<Idle|MPos:0.000,0.000,0.000|FS:0,0>\r\n")
    assert events[0] == Ok(1) and events[1].state == "Idle" and events[1].get("FS") == "0,0"
    assert events[-1] == Done(1) and s.done


def test_done_needs_idle_after_last_ok():
    s = Streamer(["G1X1F100", "G1X2"])
    s.bytes_to_send()
    s.receive(b"<Idle|MPos:0,0,0>\r\nok\r\n")
    assert not s.done
    s.receive(b"ok\r\n<Run|MPos:0,0,0>\r\n")
    assert not s.done
    s.receive(b"<Idle|MPos:0,0,0>\r\n")
    assert s.done


def test_rejects_realtime_bytes_and_long_lines():
    import pytest
    for bad in ["G1X1 (ok?)", "G1!", "G1X\x18", "G1X" + "1" * 200]:
        with pytest.raises(ValueError):
            Streamer([bad])


def test_character_counting_respects_rx_size():
    s = Streamer(["G1X1234567"] * 40, rx_size=128)  # 11 bytes each
    out = s.bytes_to_send()
    assert len(out) == 11 * 11 and s.buffered == 121
    assert s.bytes_to_send() == b""
    s.receive(b"ok\r\n")
    assert len(s.bytes_to_send()) == 11
