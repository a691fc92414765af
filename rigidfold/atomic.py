"""Atomic file output: a failed run never leaves a half-written file that looks complete.

Everything rigidfold writes goes through here: the content is written to a temporary file
in the target's directory (same file system), flushed and synced, given the permissions an
existing target had, and renamed over the target with ``os.replace``. On any failure the
temporary file is removed and an existing target is left untouched.

Several outputs of one command appear together or not at all: inside
:func:`output_transaction` (the CLI runs every command in one) the renames are deferred
until the transaction commits; if the command fails, every temporary file is removed, and
so is every folder :func:`make_output_dir` created for it. An output path that cannot be
written (its folder is missing or is a file, the name is too long, the target is a
folder) is an :class:`~rigidfold.errors.InputError` naming that path, raised before
anything is computed into it.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import io
import os
import secrets
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

from .errors import InputError

__all__ = ["atomic_path", "write_text_atomic", "write_bytes_atomic", "write_text",
           "output_transaction", "make_output_dir", "check_output_path"]


@dataclass
class _Transaction:
    """Temporary files waiting for their rename, and the folders made for them."""

    pending: list[tuple[Path, Path]] = field(default_factory=list)   # (tmp, target)
    made_dirs: list[Path] = field(default_factory=list)               # outermost first


_CURRENT: contextvars.ContextVar[_Transaction | None] = contextvars.ContextVar(
    "rigidfold_output_transaction", default=None)


def _is_dir(p: Path) -> bool:
    """``p.is_dir()`` that is False (not an OSError) for a name too long."""
    try:
        return stat.S_ISDIR(os.stat(p).st_mode)
    except OSError:
        return False


def _exists(p: Path) -> bool:
    try:
        os.stat(p)
        return True
    except OSError:
        return False


def _why_unwritable(path: Path, err: OSError) -> str:
    """Why ``path`` cannot be created, in words, from the error and the file system."""
    parent = path.parent
    if err.errno == errno.ENAMETOOLONG:
        return "the file name is too long for the file system"
    if err.errno == errno.EROFS:
        # before "does not exist": a folder that cannot be made there is missing too
        return "the file system is read-only"
    if isinstance(err, IsADirectoryError) or _is_dir(path):
        return "is a folder, not a file"
    for up in (parent, *parent.parents):
        if _exists(up):
            if not _is_dir(up):
                return f"{up} is a file, not a folder"
            break
    if not _exists(parent):
        return f"the folder {parent} does not exist"
    if isinstance(err, PermissionError):
        return "permission denied"
    return err.strerror or type(err).__name__


def check_output_path(path: str | os.PathLike[str]) -> Path:
    """``path`` as a Path if a file can be written there; else :class:`InputError` naming
    it (empty name, a folder, a missing folder, a file in the way, a name too long)."""
    p = Path(path)
    if str(path) == "":
        raise InputError("an output file name is empty")
    if _is_dir(p):
        raise InputError("is a folder, not a file", str(path))
    if not _is_dir(p.parent):
        raise InputError(_why_unwritable(p, FileNotFoundError(errno.ENOENT, "")), str(path))
    return p


def make_output_dir(path: str | os.PathLike[str]) -> Path:
    """Create the output folder ``path`` (and missing parents) for this command's files.

    Inside :func:`output_transaction` the folders made here are removed again when the
    command fails (so a failed run leaves no empty folder). A file in the way or a name too
    long is an :class:`InputError` naming ``path``.
    """
    p = Path(path)
    if str(path) == "":
        raise InputError("the output folder name is empty")
    try:
        missing = [q for q in (p, *p.parents) if not _exists(q)][::-1]
        p.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError, OSError) as err:
        if _exists(p) and not _is_dir(p):
            raise InputError("exists and is a file, not a folder", str(path)) from None
        raise InputError(_why_unwritable(p / "x", err).replace(" for the file system", ""),
                         str(path)) from None
    tx = _CURRENT.get()
    if tx is not None:
        tx.made_dirs += [q for q in missing if q not in tx.made_dirs]
    return p


@contextlib.contextmanager
def output_transaction() -> Iterator[None]:
    """Defer the renames of every :func:`atomic_path` inside to the end: on success all
    outputs appear (in the order written); on an exception none does, the temporaries are
    removed and so are the folders :func:`make_output_dir` created."""
    tx = _Transaction()
    token = _CURRENT.set(tx)
    try:
        yield
    except BaseException:
        _CURRENT.reset(token)
        for tmp, _ in tx.pending:
            tmp.unlink(missing_ok=True)
        for d in reversed(tx.made_dirs):
            try:
                d.rmdir()
            except OSError:
                pass
        raise
    _CURRENT.reset(token)
    done = []
    try:
        for tmp, target in tx.pending:
            _replace(tmp, target)
            done.append(tmp)
    finally:
        for tmp, _ in tx.pending:
            if tmp not in done:
                tmp.unlink(missing_ok=True)


def _replace(tmp: Path, target: Path) -> None:
    try:
        os.chmod(tmp, stat.S_IMODE(os.stat(target).st_mode))
    except FileNotFoundError:
        pass
    try:
        os.replace(tmp, target)
    except IsADirectoryError:
        raise InputError("is a folder, not a file", str(target)) from None


def _temporary_next_to(path: Path, suffix: str) -> tuple[int, Path]:
    if str(path) in ("", "."):
        raise InputError("an output file name is empty")
    if _is_dir(path):
        raise InputError("is a folder, not a file", str(path))
    if len(path.name) > 255:
        raise InputError("the file name is too long for the file system", str(path))
    for _ in range(100):
        tmp = path.parent / f".{path.name}.{secrets.token_hex(6)}.tmp{suffix}"
        if len(tmp.name) > 255 and len(path.name) <= 255:  # a long name: shorter temporary
            tmp = path.parent / f".{secrets.token_hex(6)}.tmp{suffix[-16:]}"
        try:
            # 0o666 lets the umask decide the permissions, as for an ordinary new file
            return os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666), tmp
        except FileExistsError:
            continue
        except OSError as err:
            raise InputError(f"cannot write here: {_why_unwritable(path, err)}",
                             str(path)) from None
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
        tx = _CURRENT.get()
        if tx is not None:
            tx.pending.append((tmp, target))
        else:
            _replace(tmp, target)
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
