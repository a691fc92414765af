"""Streaming to GRBL (rig.stream) and tool-path ordering (rig.toolpath).

A laser job of about 5,000 cutting segments (a Miura sheet, 8 mm cells, on the shipped
``laser-grbl`` profile) streamed to the emulator behind pyserial (``grblemu://``: the
controller runs in real time behind a 115200-baud 8-N-1 line, 10 ms acknowledgement
latency, its motion 1000 times faster than real time, so that the line and the
acknowledgements are what is measured). Reported, all measured in this run:

- wall time with character counting and with send-response (one line, then wait), and
  their ratio: the baseline is send-response on the same job, same link;
- the fraction of the serial line's capacity used: bytes sent x 10 bits / (115200 x wall
  time);
- travel (tool off) after ordering vs in the pattern's own edge order (ratio), and the
  time the ordering took.

Run: ``python -m benchmarks bench_stream`` (about a minute and a half: send-response is
slow by nature).
"""

from __future__ import annotations

import time

from rig.gcode import gcode_program
from rig.profiles import load_profile
from rig.stream import StreamOptions, connect, preflight, stream_job
from rig.stream import Job as StreamJob
from rig.toolpath import build_job
from rig.transport import open_port

from .bench_kinematics import miura
from .common import print_table, write_results

BAUD = 115200
LATENCY_MS = 10
CELL_MM = 8.0
SPEEDUP = 1000
URL = f"grblemu://?latency_ms={LATENCY_MS}&baud={BAUD}&speedup={SPEEDUP}"


def _job(lines: list[str]) -> StreamJob:
    return StreamJob("bench", tuple(lines), tuple(range(1, len(lines) + 1)), len(lines),
                     True, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))


def _stream(lines: list[str], send_response: bool) -> dict:
    link = open_port(URL, BAUD)
    try:
        info = connect(link, banner_timeout_s=1.0)
        job = _job(lines)
        preflight(job, info, URL)
        t0 = time.perf_counter()
        r = stream_job(link, job, info, StreamOptions(send_response=send_response))
        wall = time.perf_counter() - t0
    finally:
        link.close()
    assert r.success, r.message
    return {"wall_s": wall, "bytes": r.bytes_sent,
            "capacity_used": r.bytes_sent * 10 / (BAUD * wall)}


def main() -> None:
    profile = load_profile("laser-grbl")
    cp = miura(35, 35)
    cp = cp.with_coords(cp.vertices_coords * CELL_MM)
    t0 = time.perf_counter()
    job = build_job(cp, profile)
    t_order = time.perf_counter() - t0
    lines = list(gcode_program(job, profile).lines)
    segments = sum(1 for ln in lines if ln.startswith("G1 X"))
    count = _stream(lines, send_response=False)
    single = _stream(lines, send_response=True)
    rows = [
        {"protocol": "character counting", "lines": len(lines), "segments": segments,
         "bytes": count["bytes"], "wall_s": count["wall_s"],
         "capacity_used": count["capacity_used"], "speedup": single["wall_s"] / count["wall_s"]},
        {"protocol": "send-response (baseline)", "lines": len(lines), "segments": segments,
         "bytes": single["bytes"], "wall_s": single["wall_s"],
         "capacity_used": single["capacity_used"], "speedup": 1.0},
    ]
    print_table(f"Streaming {segments} segments at {BAUD} baud, {LATENCY_MS} ms ack latency",
                rows, ["protocol", "lines", "segments", "bytes", "wall_s", "capacity_used",
                       "speedup"])
    travel = [{"paths": len(job.paths), "travel_pattern_order_mm": job.travel_before_mm,
               "travel_ordered_mm": job.travel_after_mm,
               "ratio": job.travel_after_mm / job.travel_before_mm, "build_s": t_order}]
    print_table("Travel: ordered (nearest neighbour + 2-opt) vs the pattern's edge order",
                travel, ["paths", "travel_pattern_order_mm", "travel_ordered_mm", "ratio",
                         "build_s"])
    write_results("bench_stream", rows + travel,
                  {"baud": BAUD, "latency_ms": LATENCY_MS, "speedup": SPEEDUP})


if __name__ == "__main__":
    main()
