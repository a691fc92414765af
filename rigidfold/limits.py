"""Size limits of the readers: what one process is allowed to read before it refuses.

A reader refuses an input beyond a limit with an :class:`~rigidfold.errors.InputError`
that names the file, the limit and how to raise it (an environment variable), before it
allocates anything in proportion to the input. The defaults keep every command of the
command line under about 1 GB of memory on the largest inputs they admit.

==========================  =======================  =====================================
limit                       default                  what it bounds
==========================  =======================  =====================================
``RIGIDFOLD_MAX_BYTES``     200,000,000              bytes of one input file
``RIGIDFOLD_MAX_DEPTH``     200                      nesting of SVG elements / JSON values
``RIGIDFOLD_MAX_SEGMENTS``  200,000                  straight stroke pieces of an SVG
``RIGIDFOLD_MAX_VERTICES``  2,000,000                vertices of a FOLD file or a mesh
``RIGIDFOLD_MAX_FACES``     4,000,000                faces of a FOLD file or a mesh
``RIGIDFOLD_MAX_COORD_MM``  1e7                      |coordinate| of a drawing, mm (10 km)
==========================  =======================  =====================================
"""

from __future__ import annotations

import os

from .errors import InputError

__all__ = ["limit", "check_limit", "DEFAULTS"]

DEFAULTS: dict[str, float] = {
    "RIGIDFOLD_MAX_BYTES": 200_000_000,
    "RIGIDFOLD_MAX_DEPTH": 200,
    "RIGIDFOLD_MAX_SEGMENTS": 200_000,
    "RIGIDFOLD_MAX_VERTICES": 2_000_000,
    "RIGIDFOLD_MAX_FACES": 4_000_000,
    "RIGIDFOLD_MAX_COORD_MM": 1e7,
}


def limit(name: str) -> float:
    """The limit ``name`` (a key of :data:`DEFAULTS`): the environment's value if it is a
    positive number, else the default.

    >>> limit("RIGIDFOLD_MAX_DEPTH")
    200
    """
    text = os.environ.get(name)
    if text:
        try:
            v = float(text)
        except ValueError:
            raise InputError(f"{name}={text!r} is not a number") from None
        if v > 0:
            return int(v) if v.is_integer() else v
    return DEFAULTS[name]


def check_limit(name: str, found: float, what: str, source: str | None = None) -> None:
    """:class:`InputError` if ``found`` exceeds :func:`limit` ``(name)``; the message
    says what, how many, the limit and the variable that raises it."""
    lim = limit(name)
    if found > lim:
        raise InputError(f"{what}: {found:,.0f} is more than the limit of {lim:,.0f} "
                         f"(raise it with the environment variable {name})", source)


def check_json_depth(obj: object, what: str = "JSON", source: str | None = None) -> None:
    """:class:`InputError` if the JSON value ``obj`` nests arrays/objects deeper than
    ``RIGIDFOLD_MAX_DEPTH`` (checked without recursion, so before anything recurses).

    >>> check_json_depth({"a": [[1]]})
    """
    max_depth = limit("RIGIDFOLD_MAX_DEPTH")
    stack = [(obj, 1)]
    while stack:
        value, depth = stack.pop()
        if isinstance(value, dict):
            children = value.values()
        elif isinstance(value, list):
            children = value
        else:
            continue
        if depth > max_depth:
            check_limit("RIGIDFOLD_MAX_DEPTH", depth, f"{what} nested deeper than the limit; "
                        "depth", source)
        stack.extend((c, depth + 1) for c in children if isinstance(c, (dict, list)))
