"""Plain JSON values from what the stages return (numpy, tuples, enums, non-finite floats).

One function, :func:`json_ready`, shared by the report (:mod:`rigidfold.report.result`)
and the simulation's result (:mod:`sim.result`), so every JSON file the project writes
encodes a value the same way.
"""

from __future__ import annotations

import enum
import math
from typing import Any

import numpy as np

__all__ = ["json_ready"]


def json_ready(x: Any) -> Any:
    """``x`` as plain JSON data: dict keys as strings, tuples and arrays as lists, numpy
    scalars as Python numbers, enums as their values, NaN and infinities as ``None``.

    >>> json_ready({1: (np.float64(2.5), float("nan")), "a": np.arange(2)})
    {'1': [2.5, None], 'a': [0, 1]}
    """
    if isinstance(x, dict):
        return {str(k): json_ready(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_ready(v) for v in x]
    if isinstance(x, np.ndarray):
        return json_ready(x.tolist())
    if isinstance(x, np.generic):
        return json_ready(x.item())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, enum.Enum):
        return x.value
    return x
