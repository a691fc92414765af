"""``grblemu://`` — the GRBL emulator as a pyserial port, no threads and no device.

``serial.serial_for_url("grblemu://?latency_ms=10&rx=128&baud=115200")`` opens a port
whose far end is a :class:`rig.emulator.Wire`: the emulator runs in real time whenever
the port is read, written or asked how much is waiting. Query options (all optional):

``latency_ms``  acknowledgement latency (default 0)
``rx``          receive-buffer size in bytes (default 128)
``blocks``      planner blocks (default 15)
``baud``        emulated line rate (default: the port's baudrate)
``speedup``     motion runs this many times faster than real time (default 1)
``laser``       ``0`` to report ``$32=0`` (default 1)
``soft_limits`` ``1`` to enable ``$20`` soft limits (default 0)
``banner``      ``0``: no power-up banner (a native-USB board that does not reset)

The handler registry is pyserial's own: a module named ``protocol_<scheme>`` with a
``Serial`` class, in a package listed in ``serial.protocol_handler_packages``.
"""

from __future__ import annotations

import math
import time
import urllib.parse

from serial.serialutil import PortNotOpenError, SerialBase, SerialException

from rig.emulator import Emulator, Wire

__all__ = ["Serial"]

_AT_LEAST_ONE = ("rx", "blocks", "baud", "speedup")   # sizes and rates: 0 divides by zero

_OPTIONS = ("latency_ms", "rx", "blocks", "baud", "speedup", "laser", "soft_limits",
            "banner")


class Serial(SerialBase):
    """A pyserial port whose other end is an emulated GRBL controller."""

    def open(self) -> None:
        if self.is_open:
            raise SerialException("port is already open")
        if self._port is None:
            raise SerialException("port must be configured before it can be used")
        opts = self._options(self._port)
        emu = Emulator(rx_size=int(opts.get("rx", 128)),
                       planner_blocks=int(opts.get("blocks", 15)),
                       settings={32: int(opts.get("laser", 1)),
                                 20: int(opts.get("soft_limits", 0))})
        if opts.get("banner", 1) == 0:
            emu.read()
        if not opts.get("speedup", 1.0) > 0:
            raise SerialException(f"grblemu: speedup must be > 0, got {opts['speedup']:g}")
        self.wire = Wire(emu, baud=int(opts.get("baud", self._baudrate or 115200)),
                         ack_latency_s=opts.get("latency_ms", 0.0) / 1000.0,
                         speedup=opts.get("speedup", 1.0))
        self._buffer = bytearray()
        self.is_open = True

    @staticmethod
    def _options(url: str) -> dict[str, float]:
        parts = urllib.parse.urlsplit(url)
        if parts.scheme != "grblemu":
            raise SerialException(f"expected grblemu://[?option=value&...], got {url!r}")
        opts: dict[str, float] = {}
        for key, values in urllib.parse.parse_qs(parts.query, True).items():
            if key not in _OPTIONS:
                raise SerialException(f"grblemu: unknown option {key!r} "
                                      f"(known: {', '.join(_OPTIONS)})")
            try:
                opts[key] = float(values[-1])
            except ValueError:
                raise SerialException(f"grblemu: option {key} must be a number, "
                                      f"got {values[-1]!r}") from None
            low = 1.0 if key in _AT_LEAST_ONE else 0.0
            if not (math.isfinite(opts[key]) and low <= opts[key] <= 1e9):
                raise SerialException(f"grblemu: option {key} must be a finite number "
                                      f"from {low:g} to 1e9, got {values[-1]!r}")
        return opts

    def close(self) -> None:
        self.is_open = False
        super().close()

    def _reconfigure_port(self) -> None:
        pass

    def _pump(self) -> None:
        self.wire.advance()
        self._buffer += self.wire.receive()

    @property
    def in_waiting(self) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        self._pump()
        return len(self._buffer)

    def read(self, size: int = 1) -> bytes:
        if not self.is_open:
            raise PortNotOpenError()
        deadline = None if self._timeout is None else time.monotonic() + self._timeout
        while True:
            self._pump()
            if len(self._buffer) >= size:
                break
            if deadline is not None and time.monotonic() >= deadline:
                break
            time.sleep(0.0005)
        out = bytes(self._buffer[:size])
        del self._buffer[:size]
        return out

    def write(self, data: bytes) -> int:
        if not self.is_open:
            raise PortNotOpenError()
        data = bytes(data)
        self.wire.send(data)
        self._pump()
        return len(data)

    def reset_input_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()
        self._pump()
        self._buffer.clear()

    def reset_output_buffer(self) -> None:
        if not self.is_open:
            raise PortNotOpenError()

    @property
    def out_waiting(self) -> int:
        return 0
