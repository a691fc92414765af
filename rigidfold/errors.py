"""The one small exception hierarchy of rigidfold.

Exceptions are for malformed input and for bugs; a result that is merely *not valid*
(not converged, collides, not foldable) is returned as a value, never raised.

``InputError`` messages name the input, what was expected and what was found, e.g.
``faces_vertices[12] refers to vertex 907 but there are 880 vertices``. The CLI prints
them as one line prefixed by the file name and exits with code 2.
"""

from __future__ import annotations

__all__ = ["RigidfoldError", "InputError", "MachineError"]


class RigidfoldError(Exception):
    """Base class of every error rigidfold raises on purpose."""


class InputError(RigidfoldError, ValueError):
    """Malformed or unusable input: a broken mesh, a bad FOLD field, a bad argument.

    Parameters
    ----------
    message
        What was expected and what was found.
    source
        The file (or other input) the problem is in, if known; the CLI prefixes it.
    """

    def __init__(self, message: str, source: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.source = source

    def __str__(self) -> str:
        return f"{self.source}: {self.message}" if self.source else self.message

    def at(self, source: str) -> "InputError":
        """The same error attributed to ``source`` (keeps an existing attribution)."""
        return self if self.source else InputError(self.message, source)


class MachineError(RigidfoldError):
    """A controller or port misbehaved (used by ``rig``)."""
