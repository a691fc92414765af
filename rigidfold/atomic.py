"""Atomic file output: a failed run never leaves a half-written file that looks complete.

Everything rigidfold writes goes through here: the content is written to a temporary file
in the target's directory (same file system), flushed and synced, given the permissions an
existing target had, and renamed over the target with ``os.replace``. On any failure the
temporary file is removed and an existing target is left untouched.
"""

from __future__ import annotations

import contextlib
import io
import os
import secrets
import stat
from pathlib import Path
from typing import Iterator

__all__ = ["atomic_path", "write_text_atomic", "write_bytes_atomic", "write_text"]


def _temporary_next_to(path: Path, suffix: str) -> tuple[int, Path]:
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp{suffix}"
        try:
            # 0o666 lets the umask decide the permissions, as for an ordinary new file
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
    raise FileExistsError(f"cannot create a temporary file next to {path}")  # pragma: no cover


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path``.

    For libraries that write to a file name themselves (matplotlib, ezdxf, trimesh).
    ``suffix`` (default: the target's) keeps format detection by extension working.

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "a.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "a.txt").read_text(), sorted(p.name for p in d.iterdir())
    ('hello', ['a.txt'])
    """
    target = Path(path)
    fd, tmp = _temporary_next_to(target, target.suffix if suffix is None else suffix)
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        try:
            os.chmod(tmp, stat.S_IMODE(os.stat(target).st_mode))
        except FileNotFoundError:
            pass
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8, ``\\n`` line ends) to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
            fh.write(text)


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)


def write_text(stream_or_path, text: str) -> None:
    """Write ``text`` to a text or binary stream as it is, or to a path atomically.

    A binary stream (``open(..., "wb")``, ``io.BytesIO``) gets UTF-8 bytes.
    """
    if hasattr(stream_or_path, "write"):
        mode = getattr(stream_or_path, "mode", "")
        binary = isinstance(stream_or_path, (io.RawIOBase, io.BufferedIOBase)) or (
            not isinstance(stream_or_path, io.TextIOBase) and isinstance(mode, str)
            and "b" in mode)
        stream_or_path.write(text.encode("utf-8") if binary else text)
        return
    write_text_atomic(stream_or_path, text)
