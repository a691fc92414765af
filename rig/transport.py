"""The thin transport under :mod:`rig.protocol`: a pyserial port with short timeouts.

``PORT`` is a device path (``/dev/ttyUSB0``, ``COM3``, a pseudo-terminal) or any pyserial
URL (``socket://host:23``, ``rfc2217://...``, ``loop://``, and our ``grblemu://``
emulator). Every read waits at most ``read_timeout_s`` and every write at most
``write_timeout_s``, so nothing above it can hang; a port that fails (unplugged, closed
by the other end) raises :class:`PortLost` at once.
"""

from __future__ import annotations

from rigidfold.errors import MachineError

__all__ = ["SerialLink", "PortLost", "open_port", "require_pyserial"]

URL_HANDLERS = "rig.urlhandler"


class PortLost(MachineError):
    """The port failed mid-run (unplugged, closed by the far end)."""


def require_pyserial():
    """The ``serial`` module, or an error saying which extra to install."""
    try:
        import serial
    except ImportError:
        raise MachineError("streaming needs pyserial, which is not installed: "
                           "pip install 'rigidfold[rig]'") from None
    if URL_HANDLERS not in serial.protocol_handler_packages:
        serial.protocol_handler_packages.append(URL_HANDLERS)
    return serial


class SerialLink:
    """A connected port: :meth:`write` bytes, :meth:`read` what has arrived."""

    def __init__(self, port: str, ser) -> None:
        self.port = port
        self._ser = ser
        self.bytes_written = 0
        self.bytes_read = 0

    def write(self, data: bytes) -> None:
        if not data:
            return
        serial = require_pyserial()
        try:
            self._ser.write(data)
        except (serial.SerialException, OSError) as exc:
            raise PortLost(f"{self.port}: the port failed while writing ({exc})") from None
        self.bytes_written += len(data)

    def read(self) -> bytes:
        """Whatever has arrived, waiting at most the read timeout for the first byte."""
        serial = require_pyserial()
        try:
            data = self._ser.read(max(1, self._ser.in_waiting))
        except (serial.SerialException, OSError) as exc:
            raise PortLost(f"{self.port}: the port failed while reading ({exc})") from None
        self.bytes_read += len(data)
        return data

    def close(self) -> None:
        try:
            self._ser.close()
        except Exception:  # noqa: BLE001 - closing a dead port must not mask the cause
            pass


def open_port(port: str, baud: int = 115200, *, read_timeout_s: float = 0.005,
              write_timeout_s: float = 1.0) -> SerialLink:
    """Open ``port`` (device path or pyserial URL) at ``baud`` 8-N-1.

    Raises
    ------
    MachineError
        pyserial missing (naming the extra), or the port cannot be opened (naming it and
        the reason: no such device, permission, unknown URL scheme).
    """
    serial = require_pyserial()
    try:
        if "://" in port:
            ser = serial.serial_for_url(port, baudrate=baud, timeout=read_timeout_s,
                                        write_timeout=write_timeout_s)
        else:
            ser = serial.Serial(port, baudrate=baud, timeout=read_timeout_s,
                                write_timeout=write_timeout_s)
    except (serial.SerialException, OSError, ValueError) as exc:
        reason = str(exc)
        if "could not open port" in reason and "No such file" in reason:
            reason = "no such device"
        raise MachineError(f"{port}: cannot open the port: {reason}") from None
    return SerialLink(port, ser)
