"""Bundled example surfaces, built procedurally (no data files).

Every builder returns a validated :class:`~rigidfold.mesh.Surface` (a disk, faces CCW
seen from +z, so the front is up) with ``meta = {"example": name, "params": {...}}``.
Lengths are in mm; ``l`` is the edge length (about 10 mm by default).

Three exactly regular planar tilings (z = 0, every edge exactly ``l`` to rounding)
serve the exactness checks of METHOD.md §2.2:

- ``tri-tiling`` — equilateral triangles filling a hexagon of ``n`` rings
  (``6 n^2`` faces); interior vertices have degree 6.
- ``square-tiling`` — an ``n x n`` grid of squares (faces are quads); interior degree 4.
- ``hex-tiling`` — regular hexagons (faces are hexagons) in a hexagonal patch of ``n``
  rings (``3 n (n - 1) + 1`` faces); interior degree 3.

Four curved triangulated disks, each the ``tri-tiling`` lattice of ``n`` rings (degree 6
inside, so two-colourable without digons) with its interior vertices jittered in the
plane by up to ``jitter * l`` (seeded, deterministic by default), then lifted as a graph
``z = f(x, y)``. With ``R = n l`` the patch radius, the amplitude is set by the
dimensionless ``c = R / rho``, ``rho`` the Gaussian-curvature radius at the centre
(the surfaces are tame when ``rho`` is several times ``R``):

- ``saddle`` — ``z = c / (2 R) (x^2 - y^2)``, principal curvatures ``+-c / R``;
- ``dome`` — a spherical cap of radius ``rho = R / c``, rim at z = 0;
- ``bell`` — a Gaussian bump ``z = h exp(-r^2 / (2 sigma^2))``, ``sigma = R / 2``,
  ``h = c sigma^2 / R`` (apex curvature ``c / R``);
- ``wavy`` — an egg-crate ``z = h cos(pi x / R) cos(pi y / R)``, ``h = c R / pi^2``.

And ``quad-saddle``: an ``n x n`` grid of quads lifted on the same saddle. The saddle is
a translational surface (``f(x) + g(y)``), so every lifted grid quad is exactly planar —
rigid panels; interior degree 4, which needs digons in the tessellation.

Use :func:`example` with a spec string (``"dome:n=8"``, ``"tri-tiling:n=4,l=10"``) or
call a builder directly; :func:`list_examples` tabulates them for ``rigidfold examples``.

>>> s = example("tri-tiling:n=2")
>>> s.faces.shape, s.meta["example"]
((24, 3), 'tri-tiling')
"""

from __future__ import annotations

import inspect
import math
from types import MappingProxyType
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .mesh import Surface, surface_from_arrays

__all__ = [
    "Example",
    "EXAMPLES",
    "example",
    "list_examples",
    "tri_tiling",
    "square_tiling",
    "hex_tiling",
    "saddle",
    "dome",
    "bell",
    "wavy",
    "quad_saddle",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

SQRT3 = math.sqrt(3.0)


# ============================================================================ checks
def _check_int(name: str, value: Any, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise InputError(f"parameter {name} must be an integer, got {value!r}")
    if value < low:
        raise InputError(f"parameter {name} must be >= {low}, got {value}")
    return int(value)


def _check_float(name: str, value: Any, low: float | None = None,
                 high: float | None = None, *, low_open: bool = False,
                 high_open: bool = False) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"parameter {name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(f"parameter {name} must be finite, got {value!r}")
    if low is not None and (v < low or (low_open and v == low)):
        raise InputError(f"parameter {name} must be {'>' if low_open else '>='} {low}, "
                         f"got {v}")
    if high is not None and (v > high or (high_open and v == high)):
        raise InputError(f"parameter {name} must be {'<' if high_open else '<='} {high}, "
                         f"got {v}")
    return v


def _surface(name: str, params: Mapping[str, Any], vertices: FloatArray,
             faces: IntArray) -> Surface:
    return surface_from_arrays(vertices, faces,
                               meta={"example": name, "params": dict(params)},
                               source=f"example:{name}")


# ============================================================================ lattices
def _hexagon_lattice(n: int) -> tuple[IntArray, IntArray, NDArray[np.bool_]]:
    """Triangular-lattice points of a hexagon of ``n`` rings and its triangles.

    Returns
    -------
    ij : (V, 2) int
        Axial lattice coordinates, ``max(|i|, |j|, |i + j|) <= n``; ``V = 3n^2 + 3n + 1``.
    triangles : (6 n^2, 3) int
        CCW in the plane ``x = i + j/2, y = j sqrt(3)/2``: "up" triangles
        ``(i, j), (i+1, j), (i, j+1)`` and "down" triangles
        ``(i+1, j), (i+1, j+1), (i, j+1)`` with all three corners inside.
    boundary : (V,) bool
        Points on the hexagon's boundary (``max(...) == n``).
    """
    r = np.arange(-n, n + 1)
    I, J = np.meshgrid(r, r, indexing="ij")
    I, J = I.ravel(), J.ravel()
    inside = np.abs(I + J) <= n
    I, J = I[inside], J[inside]
    # index grid over i, j in [-n - 1, n + 1]; triangles are enumerated from every base
    # point (i, j) in [-n - 1, n]^2 (a "down" triangle's base may lie outside the hexagon)
    size = 2 * n + 3
    index = np.full((size, size), -1, dtype=np.int64)
    index[I + n + 1, J + n + 1] = np.arange(I.size)
    base = np.arange(size - 1)

    def at(di: int, dj: int) -> IntArray:
        return index[base[:, None] + di, base[None, :] + dj].ravel()

    up = np.stack([at(0, 0), at(1, 0), at(0, 1)], axis=1)
    down = np.stack([at(1, 0), at(1, 1), at(0, 1)], axis=1)
    tris = np.concatenate([up[(up >= 0).all(axis=1)], down[(down >= 0).all(axis=1)]])
    ij = np.stack([I, J], axis=1).astype(np.int64)
    boundary = np.maximum(np.maximum(np.abs(I), np.abs(J)), np.abs(I + J)) == n
    return ij, tris, boundary


def _lattice_xy(ij: IntArray, l: float) -> FloatArray:
    """Planar positions of axial lattice points, spacing ``l``, shape (V, 2)."""
    return np.stack([l * (ij[:, 0] + 0.5 * ij[:, 1]), l * (SQRT3 / 2) * ij[:, 1]], axis=1)


def _jittered_lattice(n: int, l: float, jitter: float, seed: int
                      ) -> tuple[FloatArray, IntArray]:
    """Hexagon lattice of ``n`` rings with interior points moved by up to ``jitter l``.

    Offsets are uniform in a disk of radius ``jitter * l`` (numpy ``default_rng(seed)``);
    boundary points stay put, so the outline is the regular hexagon of radius ``n l``.
    """
    ij, tris, boundary = _hexagon_lattice(n)
    xy = _lattice_xy(ij, l)
    rng = np.random.default_rng(seed)
    m = int((~boundary).sum())
    radius = jitter * l * np.sqrt(rng.random(m))
    angle = 2 * np.pi * rng.random(m)
    xy[~boundary] += radius[:, None] * np.stack([np.cos(angle), np.sin(angle)], axis=1)
    return xy, tris


def _square_grid(n: int, l: float) -> tuple[FloatArray, IntArray]:
    """``n x n`` squares of side ``l`` centred on the origin: (V, 2) xy and (n^2, 4) quads,
    CCW ``(i, j), (i+1, j), (i+1, j+1), (i, j+1)``."""
    k = np.arange(n + 1)
    I, J = np.meshgrid(k, k, indexing="ij")
    xy = np.stack([(I.ravel() - n / 2) * l, (J.ravel() - n / 2) * l], axis=1)
    idx = (n + 1) * I + J  # vertex index of (i, j)
    a = idx[:-1, :-1].ravel()
    quads = np.stack([a, a + (n + 1), a + (n + 1) + 1, a + 1], axis=1)
    return xy.astype(np.float64), quads.astype(np.int64)


def _with_z(xy: FloatArray, z: FloatArray) -> FloatArray:
    return np.column_stack([xy, z])


# ============================================================================ tilings
def tri_tiling(*, n: int = 4, l: float = 10.0) -> Surface:
    """Equilateral triangles of side ``l`` (mm) filling a hexagon of ``n`` rings.

    ``6 n^2`` faces, ``3 n^2 + 3 n + 1`` vertices; interior vertices have degree 6; z = 0.
    """
    n = _check_int("n", n, 1)
    l = _check_float("l", l, 0.0, low_open=True)
    ij, tris, _ = _hexagon_lattice(n)
    xy = _lattice_xy(ij, l)
    return _surface("tri-tiling", {"n": n, "l": l}, _with_z(xy, np.zeros(len(xy))), tris)


def square_tiling(*, n: int = 6, l: float = 10.0) -> Surface:
    """An ``n x n`` grid of squares of side ``l`` (mm), centred on the origin; faces are
    quads, interior vertices have degree 4; z = 0."""
    n = _check_int("n", n, 1)
    l = _check_float("l", l, 0.0, low_open=True)
    xy, quads = _square_grid(n, l)
    return _surface("square-tiling", {"n": n, "l": l}, _with_z(xy, np.zeros(len(xy))),
                    quads)


def hex_tiling(*, n: int = 3, l: float = 10.0) -> Surface:
    """Regular hexagons of side ``l`` (mm) in a hexagonal patch of ``n`` rings.

    ``3 n (n - 1) + 1`` hexagonal faces (1, 7, 19, ...); interior vertices have degree 3;
    z = 0.

    Notes
    -----
    Hexagon centres sit on a triangular lattice of spacing ``sqrt(3) l``; the hexagons'
    corners are the centroids of that lattice's triangles, so shared corners are
    identified combinatorially (by the triangle they are the centroid of), never by
    comparing floats. Corner ``k`` of the hexagon around lattice point ``(i, j)`` lies at
    angle ``30 + 60 k`` degrees.
    """
    n = _check_int("n", n, 1)
    l = _check_float("l", l, 0.0, low_open=True)
    ij, _, _ = _hexagon_lattice(n - 1)
    i, j = ij[:, 0], ij[:, 1]
    # corners CCW from 30 deg: (type, a, b) with type 0 = "up" triangle with lower-left
    # corner (a, b), type 1 = "down" triangle (a+1, b), (a+1, b+1), (a, b+1)
    kinds = np.array([0, 1, 0, 1, 0, 1])
    da = np.array([0, -1, -1, -1, 0, 0])
    db = np.array([0, 0, 0, -1, -1, -1])
    t = np.broadcast_to(kinds, (len(ij), 6))
    a = i[:, None] + da[None, :]
    b = j[:, None] + db[None, :]
    keys = np.stack([t.ravel(), a.ravel(), b.ravel()], axis=1)
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    faces = inverse.reshape(len(ij), 6).astype(np.int64)
    ua, ub = uniq[:, 1].astype(np.float64), uniq[:, 2].astype(np.float64)
    # lattice point (a, b) at l (sqrt3 (a + b/2), 3b/2); up centroid + l (sqrt3/2, 1/2),
    # down centroid + l (sqrt3, 1)
    up = uniq[:, 0] == 0
    x = l * (SQRT3 * (ua + 0.5 * ub) + np.where(up, SQRT3 / 2, SQRT3))
    y = l * (1.5 * ub + np.where(up, 0.5, 1.0))
    return _surface("hex-tiling", {"n": n, "l": l}, np.column_stack([x, y, np.zeros_like(x)]),
                    faces)


# ============================================================================ curved disks
def _lifted(name: str, n: int, l: float, jitter: float, seed: int, c: float,
            height: Callable[[FloatArray, FloatArray, float], FloatArray]) -> Surface:
    n = _check_int("n", n, 1)
    l = _check_float("l", l, 0.0, low_open=True)
    jitter = _check_float("jitter", jitter, 0.0, 0.2)
    seed = _check_int("seed", seed, 0)
    xy, tris = _jittered_lattice(n, l, jitter, seed)
    R = n * l
    z = height(xy[:, 0], xy[:, 1], R)
    params = {"n": n, "l": l, "c": c, "jitter": jitter, "seed": seed}
    return _surface(name, params, _with_z(xy, z), tris)


def saddle(*, n: int = 6, l: float = 10.0, c: float = 0.2, jitter: float = 0.06,
           seed: int = 0) -> Surface:
    """Jittered triangular lattice (``n`` rings, spacing ``l`` mm) lifted on the saddle
    ``z = c / (2 R) (x^2 - y^2)``, ``R = n l`` (principal curvatures ``+-c / R``)."""
    c = _check_float("c", c)
    return _lifted("saddle", n, l, jitter, seed, c,
                   lambda x, y, R: c / (2 * R) * (x ** 2 - y ** 2))


def dome(*, n: int = 6, l: float = 10.0, c: float = 0.4, jitter: float = 0.06,
         seed: int = 0) -> Surface:
    """Jittered triangular lattice lifted on a spherical cap of radius ``R / c``
    (``R = n l``, ``0 <= c < 1``), bulging towards +z with its rim corners at z = 0."""
    c = _check_float("c", c, 0.0, 1.0, high_open=True)

    def cap(x: FloatArray, y: FloatArray, R: float) -> FloatArray:
        if c == 0.0:
            return np.zeros_like(x)
        rho = R / c
        return np.sqrt(rho ** 2 - (x ** 2 + y ** 2)) - np.sqrt(rho ** 2 - R ** 2)

    return _lifted("dome", n, l, jitter, seed, c, cap)


def bell(*, n: int = 6, l: float = 10.0, c: float = 0.5, jitter: float = 0.06,
         seed: int = 0) -> Surface:
    """Jittered triangular lattice lifted on a Gaussian bump
    ``z = h exp(-r^2 / (2 sigma^2))``, ``sigma = R / 2``, ``h = c sigma^2 / R``
    (apex curvature ``c / R``, ``R = n l``)."""
    c = _check_float("c", c)

    def bump(x: FloatArray, y: FloatArray, R: float) -> FloatArray:
        sigma = R / 2
        return c * sigma ** 2 / R * np.exp(-(x ** 2 + y ** 2) / (2 * sigma ** 2))

    return _lifted("bell", n, l, jitter, seed, c, bump)


def wavy(*, n: int = 6, l: float = 10.0, c: float = 0.5, jitter: float = 0.06,
         seed: int = 0) -> Surface:
    """Jittered triangular lattice lifted on the egg-crate
    ``z = h cos(pi x / R) cos(pi y / R)``, ``h = c R / pi^2`` (curvature ``c / R`` at the
    centre, ``R = n l``): a bump in the middle, dips and saddles around it."""
    c = _check_float("c", c)
    return _lifted("wavy", n, l, jitter, seed, c,
                   lambda x, y, R: c * R / np.pi ** 2 * np.cos(np.pi * x / R)
                   * np.cos(np.pi * y / R))


def quad_saddle(*, n: int = 10, l: float = 10.0, c: float = 0.3) -> Surface:
    """An ``n x n`` grid of quads (spacing ``l`` mm) lifted on the saddle
    ``z = c / (2 R) (x^2 - y^2)``, ``R = n l / 2`` the half-width.

    Notes
    -----
    ``z = f(x) + g(y)`` makes every grid quad planar: its corners satisfy
    ``z00 + z11 = z10 + z01``, which for a parallelogram in xy means coplanar. So the
    quads are exact rigid panels (to rounding). No jitter: it would warp them.
    """
    n = _check_int("n", n, 1)
    l = _check_float("l", l, 0.0, low_open=True)
    c = _check_float("c", c)
    xy, quads = _square_grid(n, l)
    R = n * l / 2
    z = c / (2 * R) * (xy[:, 0] ** 2 - xy[:, 1] ** 2)
    return _surface("quad-saddle", {"n": n, "l": l, "c": c}, _with_z(xy, z), quads)


# ============================================================================ registry
class Example(NamedTuple):
    """One bundled example: its builder, default parameters and a one-line description."""

    builder: Callable[..., Surface]
    defaults: Mapping[str, Any]
    description: str


def _entry(builder: Callable[..., Surface], description: str) -> Example:
    sig = inspect.signature(builder)
    defaults = {k: p.default for k, p in sig.parameters.items()}
    return Example(builder, MappingProxyType(defaults), description)


EXAMPLES: Mapping[str, Example] = MappingProxyType({
    "tri-tiling": _entry(tri_tiling, "regular triangles in a hexagon of n rings "
                                     "(flat; interior degree 6)"),
    "square-tiling": _entry(square_tiling, "n x n regular squares, quad faces "
                                           "(flat; interior degree 4)"),
    "hex-tiling": _entry(hex_tiling, "regular hexagons in a patch of n rings, hexagon faces "
                                     "(flat; interior degree 3)"),
    "saddle": _entry(saddle, "jittered triangle lattice on a saddle z = c/(2R)(x^2 - y^2)"),
    "dome": _entry(dome, "jittered triangle lattice on a spherical cap of radius R/c"),
    "bell": _entry(bell, "jittered triangle lattice on a Gaussian bump"),
    "wavy": _entry(wavy, "jittered triangle lattice on an egg-crate cos(pi x/R) cos(pi y/R)"),
    "quad-saddle": _entry(quad_saddle, "n x n planar quads on a saddle (interior degree 4)"),
})


def _parse_value(name: str, key: str, text: str, default: Any, source: str) -> Any:
    try:
        if isinstance(default, bool):
            raise ValueError
        if isinstance(default, int):
            return int(text)
        return float(text)
    except ValueError:
        kind = "an integer" if isinstance(default, int) else "a number"
        raise InputError(f"example {name!r}: parameter {key}={text!r} is not {kind}",
                         source) from None


def example(spec: str) -> Surface:
    """Build a bundled example from a spec ``"name"`` or ``"name:key=value,key=value"``.

    Parameters
    ----------
    spec : str
        E.g. ``"dome"``, ``"dome:n=8"``, ``"tri-tiling:n=4,l=10"``. Parameters not given
        take their defaults (see :data:`EXAMPLES` / :func:`list_examples`).

    Returns
    -------
    Surface
        Validated, ``meta["example"]`` the name and ``meta["params"]`` all parameters.

    Raises
    ------
    InputError
        Unknown example (lists the valid names), unknown parameter (lists the valid
        ones for that example), or a bad value.

    >>> example("square-tiling:n=3").faces.shape
    (9, 4)
    """
    name, _, rest = spec.strip().partition(":")
    name = name.strip()
    if name not in EXAMPLES:
        raise InputError(f"unknown example {name!r}; valid examples: "
                         f"{', '.join(EXAMPLES)}", spec)
    entry = EXAMPLES[name]
    params: dict[str, Any] = {}
    for item in filter(None, (s.strip() for s in rest.split(","))):
        key, eq, value = (t.strip() for t in item.partition("="))
        if key not in entry.defaults:
            raise InputError(f"example {name!r} has no parameter {key!r}; valid parameters: "
                             f"{', '.join(entry.defaults)}", spec)
        if not eq or not value:
            raise InputError(f"example {name!r}: parameter {key!r} needs a value "
                             f"({key}={entry.defaults[key]})", spec)
        params[key] = _parse_value(name, key, value, entry.defaults[key], spec)
    try:
        return entry.builder(**params)
    except InputError as exc:
        raise exc.at(spec)


def list_examples() -> list[dict[str, Any]]:
    """The bundled examples, each built at its defaults, for ``rigidfold examples``.

    Returns
    -------
    list of dict
        ``name``, ``description``, ``params`` (defaults), ``vertices`` and ``faces``
        (counts at the defaults).
    """
    out = []
    for name, entry in EXAMPLES.items():
        s = entry.builder()
        out.append({"name": name, "description": entry.description,
                    "params": dict(entry.defaults), "vertices": s.n_vertices,
                    "faces": s.n_faces})
    return out
