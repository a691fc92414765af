"""Compiled kernels (numba) for the hot loops of the collision check and of the folding
path's loop products and positions.

Optional and lazy: :data:`AVAILABLE` says whether numba is installed (nothing is imported
until a kernel is first needed), and callers use the kernels only for sheets of at least
:data:`MIN_FACES` faces, keeping their numpy code otherwise (the reference the kernels
are tested against, tests/test_jit.py). Kernels are compiled on first use and cached
beside this file (``cache=True``): about 14 s once per installation, then about 0.5 s
per process to load them (numba's import included), which a small sheet's check would
not earn back.

Why numba here: the per-face planes, the broad phase, the shared-vertex filter and the
one-side pre-filter of :class:`rigidfold.intersect.ContactChecker` were a dozen numpy
passes of ``roll``/``cross``/``repeat``/``searchsorted``, fancy indexing and
temporaries over arrays several times the face count, and the pairs that pass the
pre-filter (12 390 of 17 290 at a mid-fold state) went through the full vectorised
classification although all were apart: 75 ms a check of a 10k-face Miura sheet. The
same steps as single compiled passes (a uniform grid for the broad phase; the planes and
the pre-filter in the same expressions and order, so bit for bit the same; a
certainly-apart interval test with a margin, so the exact test's verdicts stand) take
20 ms there, and a whole ``rigidfold fold`` of that sheet 5.5-6.3 s instead of 7.7-9.9 s
(the rest is the path and its interpolated states).

The path's own loops are here too: the loop products of :meth:`rigidfold.linkage.Linkage.
closure` and ``evaluate`` (one pass per vertex instead of D rounds of gathers and (Vi,)
temporaries) and the positions of ``rigidfold.linkage._place`` (the pointer-doubling
rounds, the vertex means and their spread as loops instead of numpy passes over (F,)
temporaries), each in the numpy code's expressions and order, so the same bits.

And the first step of the checker's ``FOLDED_THROUGH`` test (:func:`past_pi_candidates`):
the fold angles' sine and cosine terms of every M/V crease in one pass, keeping only the
creases whose cropped angle can be past ±pi, so a state with none (every valid state) is
that pass and nothing else. The arctangent and the depths stay numpy's, on the creases it
keeps: numpy's ``arctan2`` is not libm's here (an AVX-512 build of numpy: 1 ulp apart on
7 % of random inputs), and at the crop's ±pi/2 boundary one ulp decides a verdict.
"""

from __future__ import annotations

import functools
import importlib.util
import logging
import math

import numpy as np

log = logging.getLogger(__name__)

#: numba is installed (not imported: see :func:`_compile`)
AVAILABLE = importlib.util.find_spec("numba") is not None
#: the smallest sheet the callers use the kernels for (the compiled check of a 10k-face
#: Miura sheet saves ~50 ms a state, ~2.5 s over a 60-check fold; at 1k faces ~1 ms a
#: state, less than loading them); the linkage's kernels use it too (at 10k faces they
#: save ~6 ms a placement and 0.4-1.2 ms a loop product, ~0.6 s over that fold)
MIN_FACES = 4000

__all__ = ["AVAILABLE", "MIN_FACES", "adjacent_live", "apart", "box_pairs",
           "face_geometry", "far_pairs", "past_pi_candidates", "place", "ready",
           "ring_products", "wanted"]


def wanted(n_faces: int, min_faces: int | None, floor: int = 1) -> bool:
    """A caller's switch: the kernels for a sheet of ``n_faces`` faces when its threshold
    ``min_faces`` (None: never; tests set 0 to force them) and the smallest sheet they
    handle (``floor``) allow it and they are :func:`ready`."""
    return min_faces is not None and n_faces >= max(min_faces, floor) and ready()


@functools.lru_cache(maxsize=None)
def ready() -> bool:
    """Every kernel compiled (or loaded from the cache) and run on a small case: False
    when numba is missing or any of that fails (an incompatible numba and numpy, say),
    which is logged once; the callers then keep their numpy code."""
    if not AVAILABLE:
        return False
    try:
        _compile()
        lo = np.array([[0.0, 0, 0], [0.5, 0, 0], [3, 0, 0]])
        pairs = box_pairs(lo, lo + 1.0, (0, 1, 2))
        faces = np.array([[0, 1, 2], [3, 4, 5], [6, 7, 8]])
        X = np.arange(27, dtype=np.float64).reshape(9, 3)
        n = np.tile([0.0, 0, 1], (3, 1))
        tol, ok = np.zeros(3), np.ones(3, dtype=bool)
        far_pairs(lo, lo + 1.0, (0, 1, 2), faces, X, n, X[:3], tol, ok)
        adjacent_live(np.array([[0, 1]]), np.array([0]), np.array([[1, 2]]),
                      np.array([[4, 5]]), X, n, X[:3], tol, ok)
        apart(np.array([[0, 1]]), faces, X, n, X[:3], tol)
        face_geometry(X[faces], 1e-6)
        ring = np.ones((2, 3), dtype=bool), np.array([[0, 1, 2], [1, 2, 0]])
        for prefixes in (True, False):
            ring_products(*ring, np.ones(3), np.zeros(3), X[:2], X[:2], np.ones(3),
                          np.zeros(3), prefixes)
        place(np.array([[0, 0, 1], [0, 0, 0]]), X[:3], X[:3], np.ones(3), np.zeros(3), X,
              faces, np.ones(9), True)
        past_pi_candidates(X, faces, np.array([[0, 1]]), np.array([[0, 1]]),
                           np.array([0]), np.array([True]))
    except Exception as exc:                  # noqa: BLE001 - any failure: numpy instead
        log.warning("the compiled kernels (collision check, loop products, positions) "
                    "are not used (%s: %s); the numpy code is", type(exc).__name__, exc)
        return False
    if sorted(map(tuple, pairs.tolist())) != [(0, 1)]:
        log.warning("the compiled kernels (collision check, loop products, positions) "
                    "are not used (a test case gave %s); the numpy code is", pairs.tolist())
        return False
    return True


@functools.lru_cache(maxsize=None)
def _compile() -> None:
    """Import numba and replace the kernels below by their compiled dispatchers, callees
    first (a kernel's calls resolve these globals when it is compiled)."""
    import numba

    g = globals()
    for name in ("_distance", "_one_side", "_live", "_grid", "_fill", "_sweep",
                 "_grid_box_pairs", "_adjacent_live", "_far_pairs", "_interval_end",
                 "_apart", "_face_geometry", "_ring_products", "_qrot", "_vertex_means",
                 "_place", "_unit_normal", "_past_pi_candidates"):
        g[name] = numba.njit(cache=True, nogil=True)(g[name])


#: the pair buffers of :func:`_sweep` start at this many rows per face and double when
#: full (the 10k-face Miura: 7.6 box pairs a face mid-fold, 16 at its end state; 1.7 and
#: 10 of them share no vertex)
_PAIRS_PER_FACE = 4


def _grid(lo, hi, ax, bx, cx):                           # pragma: no cover - compiled
    """The uniform grid of :func:`box_pairs`: cells per row ``nb``, each box's first
    cell on a and b (``a0``, ``b0``) and the boxes by cell (``cell[start[k]:start[k +
    1]]``, each cell's boxes in increasing minimum along c)."""
    nF = lo.shape[0]
    oa, ob = lo[0, ax], lo[0, bx]
    ma, mb = lo[0, ax], lo[0, bx]
    ea, eb = 0.0, 0.0
    for i in range(nF):
        oa = min(oa, lo[i, ax])
        ob = min(ob, lo[i, bx])
        ma = max(ma, lo[i, ax])
        mb = max(mb, lo[i, bx])
        ea += hi[i, ax] - lo[i, ax]
        eb += hi[i, bx] - lo[i, bx]
    # cells of twice the mean box extent (at least 1/4096 of the spread; one cell on an
    # axis the minima do not spread along), widened until the boxes make at most 4 F
    # (cell, box) entries
    wa = max(2.0 * ea / nF, (ma - oa) / 4096.0)
    wb = max(2.0 * eb / nF, (mb - ob) / 4096.0)
    if not wa > 0.0:
        wa = 1.0
    if not wb > 0.0:
        wb = 1.0
    a0 = np.empty(nF, np.int64)
    a1 = np.empty(nF, np.int64)
    b0 = np.empty(nF, np.int64)
    b1 = np.empty(nF, np.int64)
    while True:
        na = int(math.floor((ma - oa) / wa)) + 1
        nb = int(math.floor((mb - ob) / wb)) + 1
        entries = 0
        for i in range(nF):
            a0[i] = int(math.floor((lo[i, ax] - oa) / wa))
            a1[i] = min(int(math.floor((hi[i, ax] - oa) / wa)), na - 1)
            b0[i] = int(math.floor((lo[i, bx] - ob) / wb))
            b1[i] = min(int(math.floor((hi[i, bx] - ob) / wb)), nb - 1)
            entries += (a1[i] - a0[i] + 1) * (b1[i] - b0[i] + 1)
        if entries <= 4 * nF and na * nb <= 4 * nF:
            break
        if na * nb > 4 * nF:                # too many cells: widen the finer axis
            if na >= nb:
                wa *= 2.0
            else:
                wb *= 2.0
        else:                                 # boxes spanning many cells: widen both
            wa *= 2.0
            wb *= 2.0
    order = np.argsort(lo[:, cx], kind="mergesort")
    start = np.zeros(na * nb + 1, np.int64)
    for i in range(nF):
        for a in range(a0[i], a1[i] + 1):
            for b in range(b0[i], b1[i] + 1):
                start[a * nb + b + 1] += 1
    for k in range(na * nb):
        start[k + 1] += start[k]
    fill = start[:-1].copy()
    cell = np.empty(start[-1], np.int64)
    for r in range(nF):
        i = order[r]
        for a in range(a0[i], a1[i] + 1):
            for b in range(b0[i], b1[i] + 1):
                k = a * nb + b
                cell[fill[k]] = i
                fill[k] += 1
    return nb, a0, b0, start, cell


def _fill(lo, hi, ax, bx, cx, nb, a0, b0, start, cell, out, keep, n_out, k0, p0, q0,
          faces, X, n, r, tol_face, ok):                # pragma: no cover - compiled
    """The grid's sweep from cell ``k0``, its entry ``p0`` against entry ``q0``, writing
    pairs into ``out`` (and ``keep``) from row ``n_out``: ``(n_out, k, p, q)``, where
    ``k, p, q`` is the pair it stopped at with ``out`` full (``k = -1``: done).

    A sweep along c in every cell; a pair is kept in the cell holding the larger of its
    two minima on a and on b (a cell both boxes enter), so once. With ``faces`` (not
    None), only the pairs that share no vertex of ``faces``, with whether :func:`_live`
    keeps each (numba prunes the ``faces is not None`` branches when it compiles the
    ``faces=None`` version, so :func:`box_pairs` runs a loop without them; with a
    run-time flag instead its pass took 3.0 ms against 1.7 ms). The buffers are
    arguments, never reassigned here: a buffer reassigned inside the loop when it grew
    made the one pass slower than the two it replaced, counting first and filling after
    (box pairs of a 10k-face Miura mid-fold: 2.9 ms against 2.2 ms; 1.6 ms this way)."""
    cap = out.shape[0]
    for k in range(k0, start.size - 1):
        ka, kb = k // nb, k % nb
        for p in range(p0 if k == k0 else start[k], start[k + 1]):
            i = cell[p]
            for q in range(q0 if (k == k0 and p == p0) else p + 1, start[k + 1]):
                j = cell[q]
                if lo[j, cx] > hi[i, cx]:
                    break
                if max(a0[i], a0[j]) != ka or max(b0[i], b0[j]) != kb:
                    continue
                if not (lo[j, ax] <= hi[i, ax] and lo[i, ax] <= hi[j, ax] and
                        lo[j, bx] <= hi[i, bx] and lo[i, bx] <= hi[j, bx] and
                        lo[i, cx] <= hi[j, cx]):
                    continue
                if faces is not None:
                    common = False
                    for u in range(3):
                        for v in range(3):
                            if faces[i, u] == faces[j, v]:
                                common = True
                    if common:
                        continue
                if n_out == cap:
                    return n_out, k, p, q
                s, t = min(i, j), max(i, j)
                out[n_out, 0] = s
                out[n_out, 1] = t
                if faces is not None:
                    if ok[s] and ok[t]:     # _live's body (see there)
                        tol = max(tol_face[s], tol_face[t])
                        keep[n_out] = not (_one_side(X, n, r, tol, faces, s, t)
                                           or _one_side(X, n, r, tol, faces, t, s))
                    else:
                        keep[n_out] = False
                n_out += 1
    return n_out, -1, 0, 0


def _sweep(lo, hi, ax, bx, cx, capacity, faces, X, n, r, tol_face, ok
           ):                                            # pragma: no cover - compiled
    """The box pairs ``i < j`` of :func:`box_pairs` in one pass over the grid
    (:func:`_fill`), into buffers of ``capacity`` rows that double when full; with
    ``faces`` (not None), the shared-vertex filter and the pre-filter in the same pass.
    Returns ``(pairs, keep)`` (``keep`` all False without ``faces``)."""
    nb, a0, b0, start, cell = _grid(lo, hi, ax, bx, cx)
    size = max(capacity, 1)
    out = np.empty((size, 2), np.int64)
    keep = np.zeros(size, np.bool_)
    n_out, k, p, q = 0, 0, 0, 1
    while True:
        n_out, k, p, q = _fill(lo, hi, ax, bx, cx, nb, a0, b0, start, cell, out, keep,
                               n_out, k, p, q, faces, X, n, r, tol_face, ok)
        if k < 0:
            return out[:n_out], keep[:n_out]
        size *= 2
        grown = np.empty((size, 2), np.int64)
        grown[:n_out] = out
        out = grown
        grown_keep = np.zeros(size, np.bool_)
        grown_keep[:n_out] = keep
        keep = grown_keep


def _grid_box_pairs(lo, hi, ax, bx, cx, capacity):     # pragma: no cover - compiled
    """:func:`box_pairs` (the buffers start at ``capacity`` rows)."""
    return _sweep(lo, hi, ax, bx, cx, capacity, None, None, None, None, None, None)[0]


def _distance(X, n, r, v, face):                         # pragma: no cover - compiled
    """Signed distance of vertex ``v`` to the plane of ``face``: the expression of
    rigidfold.intersect._Columns.one_side and _classify_chunk, in their order."""
    d = (X[v, 0] - r[face, 0]) * n[face, 0] + (X[v, 1] - r[face, 1]) * n[face, 1]
    d += (X[v, 2] - r[face, 2]) * n[face, 2]
    return d


def _one_side(X, n, r, tol, verts, row, face):          # pragma: no cover - compiled
    """Every vertex of ``verts[row]`` farther than ``tol`` from the plane of ``face``,
    all on one side."""
    above = True
    below = True
    for k in range(verts.shape[1]):
        d = _distance(X, n, r, verts[row, k], face)
        above = above and d > tol
        below = below and d < -tol
    return above or below


def _live(X, n, r, tol_face, ok, a, b, verts_a, row_a, verts_b, row_b
          ):                                             # pragma: no cover - compiled
    """Faces a and b both non-degenerate and neither's vertices (``verts_a[row_a]``,
    ``verts_b[row_b]``) strictly on one side of the other's plane (the pair goes on to
    the full classification).

    The callers' loops repeat this body instead of calling it: called per pair it made
    the shared-vertex filter of a 10k-face sheet (44k pairs) 5.3 ms instead of 0.8 ms
    (numba does not inline it). It stays, compiled, as the reference they are tested
    against (tests/test_jit.py)."""
    if not (ok[a] and ok[b]):
        return False
    tol = max(tol_face[a], tol_face[b])
    return not (_one_side(X, n, r, tol, verts_a, row_a, b)
                or _one_side(X, n, r, tol, verts_b, row_b, a))


def _adjacent_live(adj, simple, other_a, other_b, X, n, r, tol_face, ok
                   ):                                    # pragma: no cover - compiled
    keep = np.zeros(simple.size, np.bool_)
    for s in range(simple.size):
        a, b = adj[simple[s], 0], adj[simple[s], 1]
        if ok[a] and ok[b]:                 # _live's body (see there)
            tol = max(tol_face[a], tol_face[b])
            keep[s] = not (_one_side(X, n, r, tol, other_a, s, b)
                           or _one_side(X, n, r, tol, other_b, s, a))
    return keep


def _far_pairs(lo, hi, ax, bx, cx, capacity, faces, X, n, r, tol_face, ok
               ):                                        # pragma: no cover - compiled
    """:func:`far_pairs`: the shared-vertex filter and the pre-filter in the sweep's
    pass (the buffers start at ``capacity`` rows)."""
    return _sweep(lo, hi, ax, bx, cx, capacity, faces, X, n, r, tol_face, ok)


def _interval_end(d, t, lo, hi):                         # pragma: no cover - compiled
    """rigidfold.intersect._interval for one triangle: (lo, hi) of its zero set."""
    for i in range(3):
        j = (i + 1) % 3
        if d[i] == 0.0:
            lo = min(lo, t[i])
            hi = max(hi, t[i])
        if d[i] * d[j] < 0.0:
            tc = t[i] + (t[j] - t[i]) * (d[i] / (d[i] - d[j]))
            lo = min(lo, tc)
            hi = max(hi, tc)
    return lo, hi


def _apart(pairs, faces, X, n, r, tol_face, margin):   # pragma: no cover - compiled
    out = np.zeros(pairs.shape[0], np.bool_)
    dA = np.empty(3)
    dB = np.empty(3)
    tA = np.empty(3)
    tB = np.empty(3)
    for p in range(pairs.shape[0]):
        a, b = pairs[p, 0], pairs[p, 1]
        tol = max(tol_face[a], tol_face[b])
        lo_guard, hi_guard = tol * (1.0 - 1e-6), tol * (1.0 + 1e-6)
        unsure = False
        flat_a = True
        flat_b = True
        for k in range(3):
            da = _distance(X, n, r, faces[a, k], b)
            db = _distance(X, n, r, faces[b, k], a)
            if lo_guard <= abs(da) <= hi_guard or lo_guard <= abs(db) <= hi_guard:
                unsure = True
            dA[k] = 0.0 if abs(da) <= tol else da
            dB[k] = 0.0 if abs(db) <= tol else db
            flat_a = flat_a and dA[k] == 0.0
            flat_b = flat_b and dB[k] == 0.0
        if unsure or flat_a or flat_b:
            continue
        D0 = n[a, 1] * n[b, 2] - n[a, 2] * n[b, 1]
        D1 = n[a, 2] * n[b, 0] - n[a, 0] * n[b, 2]
        D2 = n[a, 0] * n[b, 1] - n[a, 1] * n[b, 0]
        Dn = math.sqrt(D0 * D0 + D1 * D1 + D2 * D2)
        if not Dn > 1e-6:                   # nearly parallel planes: the exact test
            continue
        D0, D1, D2 = D0 / Dn, D1 / Dn, D2 / Dn
        o = faces[a, 0]
        for k in range(3):
            u, v = faces[a, k], faces[b, k]
            tA[k] = ((X[u, 0] - X[o, 0]) * D0 + (X[u, 1] - X[o, 1]) * D1
                     + (X[u, 2] - X[o, 2]) * D2)
            tB[k] = ((X[v, 0] - X[o, 0]) * D0 + (X[v, 1] - X[o, 1]) * D1
                     + (X[v, 2] - X[o, 2]) * D2)
        loA, hiA = _interval_end(dA, tA, np.inf, -np.inf)
        loB, hiB = _interval_end(dB, tB, np.inf, -np.inf)
        out[p] = min(hiA, hiB) - max(loA, loB) < -tol * (1.0 + margin)
    return out


def apart(pairs, faces, X, n, r, tol_face, margin: float = 1e-3) -> np.ndarray:
    """(m,) pairs of faces sharing no vertex, both non-degenerate and each straddling
    the other's plane (what :func:`far_pairs`' pre-filter leaves), that are *certainly*
    separate: their intervals on the planes' common line (Möller's test, as
    ``rigidfold.intersect._classify_chunk`` computes them) are farther apart than the
    pair's tolerance by ``margin`` of it, so the exact classification, whose arithmetic
    differs from this at rounding level, says separate too. Pairs with a distance
    within 1e-6 of the tolerance (snapped either way), lying in the other's plane, or
    whose planes are nearly parallel are not claimed: the exact test decides them."""
    _compile()
    c = np.ascontiguousarray
    return _apart(c(pairs), c(faces), c(X), c(n), c(r), c(tol_face), float(margin))


def _face_geometry(T, min_sine):                        # pragma: no cover - compiled
    F = T.shape[0]
    n = np.zeros((F, 3))
    r = np.empty((F, 3))
    area = np.empty(F)
    ok = np.empty(F, np.bool_)
    longest = np.empty(F)
    lo = np.empty((F, 3))
    hi = np.empty((F, 3))
    c = np.empty((3, 3))
    cn = np.empty(3)
    en = np.empty(3)
    for f in range(F):
        for k in range(3):
            kn, kp = (k + 1) % 3, (k + 2) % 3
            a0 = T[f, kn, 0] - T[f, k, 0]
            a1 = T[f, kn, 1] - T[f, k, 1]
            a2 = T[f, kn, 2] - T[f, k, 2]
            b0 = T[f, kp, 0] - T[f, k, 0]
            b1 = T[f, kp, 1] - T[f, k, 1]
            b2 = T[f, kp, 2] - T[f, k, 2]
            c[k, 0] = a1 * b2 - a2 * b1
            c[k, 1] = a2 * b0 - a0 * b2
            c[k, 2] = a0 * b1 - a1 * b0
            cn[k] = math.sqrt(c[k, 0] * c[k, 0] + c[k, 1] * c[k, 1] + c[k, 2] * c[k, 2])
            en[k] = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        best, kb = -1.0, 0
        for k in range(3):
            lens = en[k] * en[(k + 2) % 3]        # |e_next| |e_prev| at corner k
            sine = cn[k] / lens if lens > 0 else 0.0
            if sine > best:
                best, kb = sine, k
        ok[f] = best >= min_sine
        if ok[f]:
            for i in range(3):
                n[f, i] = c[kb, i] / cn[kb]
        for i in range(3):
            r[f, i] = T[f, kb, i]
            lo[f, i] = min(T[f, 0, i], T[f, 1, i], T[f, 2, i])
            hi[f, i] = max(T[f, 0, i], T[f, 1, i], T[f, 2, i])
        area[f] = 0.5 * cn[kb]
        longest[f] = max(en[0], en[1], en[2])
    return n, r, area, ok, longest, lo, hi


def face_geometry(T, min_sine: float):
    """Per face of ``T`` (F, 3, 3): rigidfold.intersect._planes' unit normal, plane
    point, area and non-degenerate flag, the longest edge, and the box (min, max), in
    the same expressions and order (so bit for bit the same)."""
    _compile()
    return _face_geometry(np.ascontiguousarray(T, dtype=np.float64), float(min_sine))


def adjacent_live(adj, simple, other_a, other_b, X, n, r, tol_face, ok) -> np.ndarray:
    """(len(simple),) the vertex-adjacent pairs ``adj[simple]`` (each face's two other
    vertices ``other_a``, ``other_b``) with both faces non-degenerate that the
    pre-filter of :class:`rigidfold.intersect.ContactChecker` does not separate."""
    _compile()
    c = np.ascontiguousarray
    return _adjacent_live(c(adj), c(simple), c(other_a), c(other_b), c(X), c(n), c(r),
                          c(tol_face), c(ok))


def far_pairs(lo, hi, axes, faces, X, n, r, tol_face, ok) -> tuple[np.ndarray, np.ndarray]:
    """The box pairs (:func:`box_pairs`) that share no vertex, and which of them have
    both faces non-degenerate and are not separated by the pre-filter: both filters in
    the sweep's one pass (the box pairs that share a vertex, 77 % of them on a 10k-face
    Miura mid-fold, are never stored)."""
    c = np.ascontiguousarray
    lo = c(lo, dtype=np.float64)
    hi = c(hi, dtype=np.float64)
    if lo.shape[0] < 2:
        return np.empty((0, 2), dtype=np.int64), np.zeros(0, dtype=bool)
    ax, bx, cx = (int(a) for a in axes)
    _compile()
    return _far_pairs(lo, hi, ax, bx, cx, _PAIRS_PER_FACE * lo.shape[0], c(faces), c(X),
                      c(n), c(r), c(tol_face), c(ok))


def box_pairs(lo: np.ndarray, hi: np.ndarray, axes: tuple[int, int, int]) -> np.ndarray:
    """Every pair ``i < j`` of boxes ``lo``, ``hi`` (F, 3) whose closed boxes overlap on
    all three axes, each once, unsorted: a uniform grid on ``axes[0]`` and ``axes[1]``
    (cells of twice the mean box extent, widened until the boxes make at most 4 F
    entries), a sweep along ``axes[2]`` in each cell, and each pair kept only in the cell
    holding the larger of its two minima on both grid axes; one pass, into a buffer of
    ``_PAIRS_PER_FACE`` rows a face that doubles when full."""
    lo = np.ascontiguousarray(lo, dtype=np.float64)
    hi = np.ascontiguousarray(hi, dtype=np.float64)
    if lo.shape[0] < 2:
        return np.empty((0, 2), dtype=np.int64)
    ax, bx, cx = (int(a) for a in axes)
    _compile()
    return _grid_box_pairs(lo, hi, ax, bx, cx, _PAIRS_PER_FACE * lo.shape[0])


def _ring_products(on, edges, ce, se, cphi, sphi, hc, hs, prefixes
                   ):                                    # pragma: no cover - compiled
    D, Vi = on.shape
    q = np.empty((4, Vi))
    pre = np.empty((4, Vi, D) if prefixes else (4, 0, 0))
    for v in range(Vi):
        w, x, y, z = 1.0, 0.0, 0.0, 0.0
        for k in range(D):   # (w, x, y, z) <- (w, x, y, z) * (ca, sa c, sa s, 0)
            if prefixes:
                pre[0, v, k], pre[1, v, k], pre[2, v, k], pre[3, v, k] = w, x, y, z
            ca, sa = 1.0, 0.0                            # padding: the identity
            if on[k, v]:
                ca, sa = ce[edges[k, v]], se[edges[k, v]]
            b0, b1, b2 = ca, sa * cphi[k, v], sa * sphi[k, v]
            w, x, y, z = (w * b0 - x * b1 - y * b2, w * b1 + x * b0 - z * b2,
                          w * b2 + y * b0 + z * b1, z * b0 + x * b2 - y * b1)
        c, s = hc[v], hs[v]
        q[0, v], q[1, v], q[2, v], q[3, v] = (w * c - z * s, x * c + y * s, y * c - x * s,
                                              z * c + w * s)
    return q, pre


def ring_products(on, edges, ce, se, cphi, sphi, hc, hs, prefixes: bool
                  ) -> tuple[np.ndarray, np.ndarray | None]:
    """rigidfold.linkage.Linkage._chain's loop products, one vertex at a time. The ring
    tables are (D, Vi), ring position-major: ``on`` (the slot is a crease, not padding),
    ``edges`` (its edge), ``cphi``, ``sphi`` (its developed direction); ``ce``, ``se``
    (E,) are the cosines and sines of the edges' half fold angles, ``hc``, ``hs`` (Vi,)
    those of the half closing angles. Returns each vertex's ring product times its
    closing rotation as a unit quaternion, (4, Vi) ``(w, x, y, z)``, and with
    ``prefixes`` the products before each crease, (4, Vi, D) (None without). The same
    expressions in the same order as the numpy loop, so the same bits."""
    _compile()
    c = np.ascontiguousarray
    f = np.float64
    q, pre = _ring_products(c(on, dtype=np.bool_), c(edges, dtype=np.int64), c(ce, dtype=f),
                            c(se, dtype=f), c(cphi, dtype=f), c(sphi, dtype=f),
                            c(hc, dtype=f), c(hs, dtype=f), bool(prefixes))
    return q, (pre if prefixes else None)


def _qrot(w, x, y, z, vx, vy, vz):                      # pragma: no cover - compiled
    """rigidfold.linkage._qrot for one vector: ``t = 2 (q × v)``, ``v + w t + q × t``."""
    tx, ty, tz = 2.0 * (y * vz - z * vy), 2.0 * (z * vx - x * vz), 2.0 * (x * vy - y * vx)
    return (vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
            vz + w * tz + (x * ty - y * tx))


def _vertex_means(q, t, X, faces, count, spread):      # pragma: no cover - compiled
    F = faces.shape[0]
    acc = np.zeros((X.shape[0], 3))
    for f in range(F):               # corners summed in corner order
        for k in range(3):
            v = faces[f, k]
            rx, ry, rz = _qrot(q[f, 0], q[f, 1], q[f, 2], q[f, 3], X[v, 0], X[v, 1], X[v, 2])
            acc[v, 0] += rx + t[f, 0]
            acc[v, 1] += ry + t[f, 1]
            acc[v, 2] += rz + t[f, 2]
    out = X.copy()
    for v in range(X.shape[0]):
        if count[v] > 0:
            for i in range(3):
                out[v, i] = acc[v, i] / count[v]
    worst = 0.0
    if spread:
        for f in range(F):
            for k in range(3):
                v = faces[f, k]
                rx, ry, rz = _qrot(q[f, 0], q[f, 1], q[f, 2], q[f, 3],
                                   X[v, 0], X[v, 1], X[v, 2])
                dx = rx + t[f, 0] - out[v, 0]
                dy = ry + t[f, 1] - out[v, 1]
                dz = rz + t[f, 2] - out[v, 2]
                d2 = dx * dx + dy * dy + dz * dz
                if not d2 <= worst:     # (a NaN propagates, as numpy's max)
                    worst = d2
    return out, math.sqrt(worst)


def _place(ancestors, point, axis, ch, sh, X, faces, count, spread
           ):                                            # pragma: no cover - compiled
    F = point.shape[0]
    q = np.empty((F, 4))
    t = np.empty((F, 3))
    for f in range(F):               # each face's hinge: x -> R (x - p) + p
        hx, hy, hz = sh[f] * axis[f, 0], sh[f] * axis[f, 1], sh[f] * axis[f, 2]
        q[f, 0], q[f, 1], q[f, 2], q[f, 3] = ch[f], hx, hy, hz
        px, py, pz = point[f, 0], point[f, 1], point[f, 2]
        rx, ry, rz = _qrot(ch[f], hx, hy, hz, px, py, pz)
        t[f, 0], t[f, 1], t[f, 2] = px - rx, py - ry, pz - rz
    q2 = np.empty((F, 4))
    t2 = np.empty((F, 3))
    for r in range(ancestors.shape[0]):   # A_f <- A_anc o A_f, every face every round
        for f in range(F):
            g = ancestors[r, f]
            aw, ax, ay, az = q[g, 0], q[g, 1], q[g, 2], q[g, 3]
            sx, sy, sz = _qrot(aw, ax, ay, az, t[f, 0], t[f, 1], t[f, 2])
            t2[f, 0], t2[f, 1], t2[f, 2] = sx + t[g, 0], sy + t[g, 1], sz + t[g, 2]
            bw, bx, by, bz = q[f, 0], q[f, 1], q[f, 2], q[f, 3]
            q2[f, 0] = aw * bw - ax * bx - ay * by - az * bz
            q2[f, 1] = aw * bx + ax * bw + ay * bz - az * by
            q2[f, 2] = aw * by - ax * bz + ay * bw + az * bx
            q2[f, 3] = aw * bz + ax * by - ay * bx + az * bw
        q, q2 = q2, q
        t, t2 = t2, t
    return _vertex_means(q, t, X, faces, count, spread)


def place(ancestors, point, axis, ch, sh, X, faces, count, spread: bool
          ) -> tuple[np.ndarray, float]:
    """rigidfold.linkage._place compiled: each face's hinge transform (the rotation
    about the unit ``axis`` through ``point``, (F, 3), by the angle whose half has
    cosine ``ch`` and sine ``sh``, (F,)) composed with its ancestors' by pointer
    doubling (round ``r`` over every face, ``ancestors[r]`` (R, F) its ancestor then),
    each vertex of ``X`` (N, 3, the reference coordinates) the mean of its ``count``
    faces' corner positions (``faces`` (F, 3)), and (``spread``) the largest distance of
    a corner from it (NaN without). The same expressions in the same order as the numpy
    code, so the same bits. (Why doubling and not one pass in breadth-first order: a
    chain of up to ``depth`` products gathers ``depth`` roundings where the balanced
    products gather ``log2 depth``; measured at the end of a 40-step fold of a 50k-face
    Miura, depth 315, isometry error 8.0e-11 against 1.6e-12, vertex spread 1.9e-10
    against 3.1e-12.)"""
    _compile()
    c = np.ascontiguousarray
    out, worst = _place(c(ancestors, dtype=np.int64), c(point, dtype=np.float64),
                        c(axis, dtype=np.float64), c(ch, dtype=np.float64),
                        c(sh, dtype=np.float64), c(X, dtype=np.float64),
                        c(faces, dtype=np.int64), c(count, dtype=np.float64), bool(spread))
    return out, (worst if spread else np.nan)


#: a crease whose fold angle's cosine term is at least this is not a candidate of
#: :func:`past_pi_candidates` (its angle is then more than ~1e-8 inside ±pi/2)
PAST_PI_MIN_COS = 1e-8


def _unit_normal(X, faces, f):                           # pragma: no cover - compiled
    """rigidfold.geometry.face_normals for face ``f``: ``_unit(cross(p1 - p0, p2 -
    p0))``, the norm summed in numpy's order (x, y, then z)."""
    u, v, w = faces[f, 0], faces[f, 1], faces[f, 2]
    a0, a1, a2 = X[v, 0] - X[u, 0], X[v, 1] - X[u, 1], X[v, 2] - X[u, 2]
    b0, b1, b2 = X[w, 0] - X[u, 0], X[w, 1] - X[u, 1], X[w, 2] - X[u, 2]
    c0, c1, c2 = a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0
    n = math.sqrt(c0 * c0 + c1 * c1 + c2 * c2)
    if n > 0:
        return c0 / n, c1 / n, c2 / n
    return 0.0, 0.0, 0.0


def _past_pi_candidates(X, faces, edges_vertices, edges_faces, creases, valley, min_cos
                        ):                               # pragma: no cover - compiled
    nrm = np.empty((faces.shape[0], 3))  # each face once (per crease: 0.33 ms, not 0.20)
    for f in range(faces.shape[0]):
        nrm[f, 0], nrm[f, 1], nrm[f, 2] = _unit_normal(X, faces, f)
    m = creases.size
    rows = np.empty(m, np.int64)
    s_out = np.empty(m)
    c_out = np.empty(m)
    k = 0
    for i in range(m):
        e = creases[i]
        f0, f1 = edges_faces[e, 0], edges_faces[e, 1]
        n0x, n0y, n0z = nrm[f0, 0], nrm[f0, 1], nrm[f0, 2]
        n1x, n1y, n1z = nrm[f1, 0], nrm[f1, 1], nrm[f1, 2]
        u, v = edges_vertices[e, 0], edges_vertices[e, 1]
        dx, dy, dz = X[v, 0] - X[u, 0], X[v, 1] - X[u, 1], X[v, 2] - X[u, 2]
        ln = math.sqrt(dx * dx + dy * dy + dz * dz)
        ex, ey, ez = (dx / ln, dy / ln, dz / ln) if ln > 0 else (0.0, 0.0, 0.0)
        # (n1 x n0) . e and n0 . n1, each summed as numpy's einsum sums three terms:
        # (first + third) + second
        s = ((n1y * n0z - n1z * n0y) * ex + (n1x * n0y - n1y * n0x) * ez
             + (n1z * n0x - n1x * n0z) * ey)
        c = (n0x * n1x + n0z * n1z) + n0y * n1y
        if (s < 0.0 if valley[i] else s > 0.0) and not c >= min_cos:
            rows[k] = i
            s_out[k] = s
            c_out[k] = c
            k += 1
    return rows[:k], s_out[:k], c_out[:k]


def past_pi_candidates(X, faces, edges_vertices, edges_faces, creases, valley
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The M/V creases of :meth:`rigidfold.intersect.ContactChecker._folded_through`
    whose fold angle, cropped by assignment, can be past ±pi, and the two arguments of
    its arctangent there.

    Parameters
    ----------
    X : (N, 3) float
        Vertex coordinates.
    faces, edges_vertices, edges_faces : (F, 3), (E, 2), (E, 2) int
        The sheet's topology (``edges_faces[e, 0]`` runs along ``edges_vertices[e]``).
    creases : (m,) int
        Interior edges assigned M or V.
    valley : (m,) bool
        ``creases[i]`` is a valley (else a mountain).

    Returns
    -------
    rows : (k,) int64
        Positions in ``creases``, increasing.
    s, c : (k,) float64
        ``(n1 x n0) . e`` and ``n0 . n1`` at those creases (unit normals of the faces on
        either side, unit edge direction: rigidfold.geometry.fold_angles' terms), the
        same expressions in the same order as the numpy code, so the same bits;
        ``arctan2(s, c)`` is the uncropped fold angle.

    Notes
    -----
    The crop reads a valley at or below -pi/2 as its angle plus 2 pi and a mountain above
    pi/2 as its angle minus 2 pi (rigidfold.constraints.cropped_fold_angles); only those
    can come out beyond ±pi, the rest stay in [-pi, pi]. So a valley needs ``s < 0`` and a
    mountain ``s > 0`` (arctan2 has the sign of ``s``; ``s = ±0`` gives 0 or ±pi, never
    past), and both ``c`` below :data:`PAST_PI_MIN_COS`: with ``c >= 1e-8`` and ``|s| <=
    1`` (unit vectors) the angle is more than ~1e-8 inside ±pi/2, far beyond the
    arctangent's rounding, and the crop leaves it. Every crease the numpy code reports
    is kept (it may report only those: an angle of pi plus a rounding error of arctan2
    gives a depth below its threshold, since a face's height over the crease is at most
    the pair's longest edge and ``eps >= 1e-13``).
    """
    _compile()
    c = np.ascontiguousarray
    i64 = np.int64
    return _past_pi_candidates(c(X, dtype=np.float64), c(faces, dtype=i64),
                               c(edges_vertices, dtype=i64), c(edges_faces, dtype=i64),
                               c(creases, dtype=i64), c(valley, dtype=np.bool_),
                               PAST_PI_MIN_COS)
