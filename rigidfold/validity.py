"""Validity of a crease pattern and its folded states, as values (``rigidfold check``).

:func:`check_document` checks every frame of a FOLD file, :func:`check_drawing` an SVG
crease pattern, :func:`check_file` either by extension. Each returns a :class:`Validity`:
a tuple of :class:`Check` results (``pass``, ``fail`` or ``skip``, the worst measured
value, the tolerance, and up to :data:`MAX_ITEMS` offending items with their indices and
values; an edge item names its two ``vertices``, the file's vertex indices, beside its
``edge`` index in the triangulated pattern). Nothing is raised for an invalid pattern; :class:`~rigidfold.errors.InputError`
only for an unreadable file.

The checks
----------
- ``developability``: at every interior vertex of every 3D frame (and of the crease
  pattern), ``|2π − Σθ| <= angle_sum`` (θ the sector angles at the vertex).
- ``isometry``: every frame with the crease pattern's topology has its edge lengths,
  ``max |ℓ_k − ℓ_cp| / ℓ_cp <= isometry_rel``.
- ``mv_fold_angles``: a mountain never has a positive fold angle, a valley never a
  negative one (FOLD's sign: valley > 0), beyond ``fold_sign``, and none is read beyond
  ±180° (folded through itself); facet (J) and flat (F)
  edges stay at 0 within ``facet``; read from the file's ``edges_foldAngle`` and from the
  geometry of each 3D frame (angles in the assignment's cropped range, METHOD.md §3), and
  the file's angles agree with the geometry within ``angle_agreement``. When a 3D frame
  fails but every crease agrees with the faces wound the other way, the message and a note
  say so (the FOLD spec's own ``box.fold`` is such a file: its M/V are read from inside
  the box while its faces are wound counter-clockwise seen from outside).
- ``kawasaki`` and ``maekawa`` (only where flat-foldability is claimed: a flat folded
  frame, or every M/V target angle ±180°): at every interior vertex of the crease pattern
  with creases, an even number of them, ``|Σ (−1)^i α_i| <= kawasaki`` (α the sector
  angles between consecutive creases) and ``|#M − #V| = 2``.
- ``intersections``: no two faces of a 3D frame penetrate (the exact test of
  :mod:`rigidfold.intersect`), ``local`` for faces that share a vertex, ``global`` else;
  on the crease pattern no two faces overlap.
- ``slivers``: no face with an inradius below ``sliver_rel`` times the sheet's diagonal.
- ``gaps``: no two distinct vertices closer than ``gap_rel`` times the diagonal, except
  the two sides of a cut (vertices on C edges).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from numpy.typing import NDArray

from . import geometry
from .errors import InputError
from .pattern import Pattern

__all__ = ["ValidityTolerances", "Check", "Validity", "check_document", "check_drawing",
           "check_file", "check_patterns", "kawasaki_maekawa"]

FloatArray = NDArray[np.float64]
DRAWN_KAWASAKI = 1e-4
"""Kawasaki tolerance (rad) of an SVG drawing: Origami Simulator's miura-ori.svg misses
Kawasaki by 2.5e-5 rad at 89 of its 132 vertices (a line drawn 0.0014° off)."""
MAX_ITEMS = 20
"""Offending items listed per check (the count says how many there are in all)."""


@dataclass(frozen=True)
class ValidityTolerances:
    """Tolerances of the checks (radians; relative lengths; degrees where FOLD uses them).

    Attributes
    ----------
    angle_sum : |2π − Σθ| at an interior vertex (rad).
    isometry_rel : relative edge-length change between frames.
    fold_sign : how far (rad) a crease may fold against its assignment (rounding).
    facet : |fold angle| allowed on J and F edges (rad).
    angle_agreement : |file edges_foldAngle − geometric angle| (rad).
    kawasaki : |alternating sum of sector angles| (rad).
    sliver_rel, gap_rel : inradius and vertex distance, relative to the diagonal.
    """

    angle_sum: float = 1e-6
    isometry_rel: float = 1e-6
    fold_sign: float = 1e-6
    facet: float = 1e-4
    angle_agreement: float = 1e-3
    kawasaki: float = 1e-6
    sliver_rel: float = 1e-5
    gap_rel: float = 1e-5


@dataclass(frozen=True)
class Check:
    """One check's result: ``status`` ``"pass"``, ``"fail"`` or ``"skip"``."""

    name: str
    status: str
    message: str
    worst: float | None = None
    tolerance: float | None = None
    count: int = 0
    items: tuple[dict[str, Any], ...] = ()

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["items"] = list(self.items)
        return d


@dataclass(frozen=True)
class Validity:
    """Every check of one file; ``valid`` when none failed."""

    source: str | None
    checks: tuple[Check, ...]
    notes: tuple[str, ...] = ()
    frames: int = 0

    @property
    def valid(self) -> bool:
        return all(c.status != "fail" for c in self.checks)

    def check(self, name: str) -> Check:
        return next(c for c in self.checks if c.name == name)

    def to_json(self) -> dict[str, Any]:
        return {"file": self.source, "valid": self.valid, "frames": self.frames,
                "checks": [c.to_json() for c in self.checks], "notes": list(self.notes)}

    def summary(self) -> str:
        """A one-screen text summary (one line per check, then the notes)."""
        head = f"{self.source or '<input>'}: {'VALID' if self.valid else 'NOT VALID'}"
        lines = [head + f" ({self.frames} frame(s) checked)"]
        for c in self.checks:
            lines.append(f"  {c.status.upper():4s}  {c.name:<15s} {c.message}")
        lines += [f"  note: {n}" for n in self.notes[:8]]
        return "\n".join(lines)


# ------------------------------------------------------------------ the single checks


def _result(name: str, bad: list[dict[str, Any]], worst: float | None, tol: float | None,
            ok_text: str, bad_text: str, *, count: int | None = None) -> Check:
    n = len(bad) if count is None else count
    if n == 0:
        return Check(name, "pass", ok_text, worst, tol, 0)
    return Check(name, "fail", bad_text, worst, tol, n, tuple(bad[:MAX_ITEMS]))


def _against(a: NDArray, rho: FloatArray) -> FloatArray:
    """How far (rad) each crease's cropped angle folds against its assignment: the wrong
    sign, or beyond ±180° (folded through itself); 0 or less where it agrees, 0 on
    edges that are not M/V."""
    return np.where(a == "M", np.maximum(rho, -np.pi - rho),
                    np.where(a == "V", np.maximum(-rho, rho - np.pi), 0.0))


def _against_count(a: NDArray, rho: FloatArray, tol: float) -> int:
    """M/V creases that fold against their assignment by more than ``tol``."""
    return int(np.count_nonzero(_against(a, rho) > tol))


def _g(v: float) -> str:
    return f"{v:.3g}"


def kawasaki_maekawa(cp: Pattern, tol: float) -> tuple[list[dict], list[dict], float, int]:
    """Kawasaki and Maekawa at every interior vertex of the flat crease pattern ``cp``
    that has M or V creases: (Kawasaki failures, Maekawa failures, worst alternating sum
    in rad, number of vertices checked). A vertex with a U (unassigned) crease is not
    checked (its assignment is not claimed)."""
    X = cp.vertices_coords[:, :2]
    a = cp.edges_assignment
    Ev = cp.edges_vertices
    crease = np.isin(a, ("M", "V", "U"))
    kaw, mae = [], []
    worst = 0.0
    checked = 0
    boundary = cp.vertices_boundary
    inc: dict[int, list[int]] = {}
    for e in np.flatnonzero(crease):
        for v in Ev[e]:
            inc.setdefault(int(v), []).append(int(e))
    for v, edges in sorted(inc.items()):
        if boundary[v]:
            continue
        letters = a[edges]
        if (letters == "U").any():
            continue
        checked += 1
        other = np.where(Ev[edges, 0] == v, Ev[edges, 1], Ev[edges, 0])
        d = X[other] - X[v]
        ang = np.sort(np.arctan2(d[:, 1], d[:, 0]))
        sectors = np.diff(np.r_[ang, ang[0] + 2 * np.pi])
        n = len(edges)
        if n % 2:
            kaw.append({"vertex": v, "creases": n, "reason": "odd number of creases"})
            mae.append({"vertex": v, "creases": n, "reason": "odd number of creases"})
            continue
        alt = float(abs(np.sum(sectors[0::2]) - np.sum(sectors[1::2])) / 2.0)
        worst = max(worst, alt)
        if alt > tol:
            kaw.append({"vertex": v, "alternating_sum_rad": alt})
        m, vv = int((letters == "M").sum()), int((letters == "V").sum())
        if abs(m - vv) != 2:
            mae.append({"vertex": v, "mountains": m, "valleys": vv})
    return kaw, mae, worst, checked


def _diag(p: Pattern) -> float:
    X = p.vertices_coords
    return float(np.linalg.norm(X.max(axis=0) - X.min(axis=0))) if X.size else 0.0


def _inradii(p: Pattern) -> FloatArray:
    T = p.vertices_coords[p.faces_vertices]
    la = np.linalg.norm(T[:, 1] - T[:, 2], axis=1)
    lb = np.linalg.norm(T[:, 2] - T[:, 0], axis=1)
    lc = np.linalg.norm(T[:, 0] - T[:, 1], axis=1)
    area = 0.5 * np.linalg.norm(np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0]), axis=1)
    return 2.0 * area / np.maximum(la + lb + lc, 1e-300)


def _flat(p: Pattern) -> bool:
    X = p.vertices_coords
    return float(np.abs(X[:, 2]).max(initial=0.0)) <= 1e-9 * max(_diag(p), 1e-300)


def check_patterns(frames: Sequence[tuple[str, Pattern, FloatArray | None, bool]],
                   tol: ValidityTolerances | None = None, *, claims_flat: bool = False,
                   source: str | None = None, notes: Sequence[str] = ()) -> Validity:
    """The checks over labelled frames ``(label, pattern, file_fold_angles_rad or None,
    is_crease_pattern)``; the crease pattern is the first frame marked so, else the first
    flat one that is not a folded form. See the module notes."""
    from .constraints import cropped_fold_angles

    tol = tol or ValidityTolerances()
    notes = list(notes)
    cp_item = next((f for f in frames if f[3]), None)
    checks: list[Check] = []
    # ---------------------------------------------------------------- developability
    bad, worst, n_v = [], 0.0, 0
    for label, p, _, _ in frames:
        if p is not (cp_item[1] if cp_item else None) and _flat(p):
            continue                      # a flat folded state: angle sums are not 2π
        res = p.developability_residual
        n_v += res.size
        if res.size:
            worst = max(worst, float(np.abs(res).max()))
            for i in np.flatnonzero(np.abs(res) > tol.angle_sum):
                bad.append({"frame": label, "vertex": int(p.interior_vertices[i]),
                            "residual_rad": float(res[i])})
    checks.append(_result("developability", bad, worst, tol.angle_sum,
                          f"max |2π − Σθ| {_g(worst)} rad at {n_v} interior vertex "
                          f"sample(s) (tol {tol.angle_sum:g})",
                          f"{len(bad)} vertex sample(s) with |2π − Σθ| above "
                          f"{tol.angle_sum:g} rad, worst {_g(worst)}"))
    # ---------------------------------------------------------------- isometry
    ref = cp_item[1] if cp_item else frames[0][1]
    bad, worst, n_f = [], 0.0, 0
    L0 = ref.edge_lengths
    for label, p, _, _ in frames:
        if p is ref or p.n_edges != ref.n_edges or \
                not np.array_equal(p.edges_vertices, ref.edges_vertices):
            continue
        n_f += 1
        rel = np.abs(p.edge_lengths - L0) / np.maximum(L0, 1e-300)
        worst = max(worst, float(rel.max(initial=0.0)))
        for e in np.flatnonzero(rel > tol.isometry_rel):
            bad.append({"frame": label, "edge": int(e), "relative_change": float(rel[e])})
    if n_f == 0:
        checks.append(Check("isometry", "skip", "only one frame with this topology"))
    else:
        checks.append(_result("isometry", bad, worst, tol.isometry_rel,
                              f"{n_f} frame(s) isometric to the crease pattern, max "
                              f"relative edge change {_g(worst)}",
                              f"{len(bad)} edge(s) change length by more than "
                              f"{tol.isometry_rel:g}, worst {_g(worst)}"))
    # ---------------------------------------------------------------- M/V vs fold angles
    bad, worst, sources = [], 0.0, 0
    flipped: list[tuple[str, int]] = []
    for label, p, file_rho, is_cp in frames:
        a = p.edges_assignment
        readings = []
        if file_rho is not None:
            readings.append(("file", np.nan_to_num(file_rho, nan=0.0)))
        geometric = None
        if not _flat(p):
            raw = geometry.fold_angles(p.vertices_coords, p.faces_vertices,
                                       p.edges_vertices, p.edges_faces)
            geometric = cropped_fold_angles(p, p.vertices_coords, raw)
            readings.append(("geometry", geometric))
            # the same faces wound the other way: every fold angle changes sign
            n_against = _against_count(a, geometric, tol.fold_sign)
            if n_against and _against_count(a, cropped_fold_angles(
                    p, p.vertices_coords, -raw), tol.fold_sign) == 0:
                flipped.append((label, n_against))
        for what, rho in readings:
            sources += 1
            against = _against(a, rho)
            facet = np.where(np.isin(a, ("J", "F")) & (p.edges_faces[:, 1] >= 0),
                             np.abs(rho), 0.0)
            worst = max(worst, float(against.max(initial=0.0)))
            for e in np.flatnonzero(against > tol.fold_sign):
                bad.append({"frame": label, "from": what, "edge": int(e),
                            "vertices": [int(i) for i in p.edges_vertices[e]],
                            "assignment": str(a[e]), "fold_angle_deg": math.degrees(rho[e])})
            for e in np.flatnonzero(facet > tol.facet):
                bad.append({"frame": label, "from": what, "edge": int(e),
                            "vertices": [int(i) for i in p.edges_vertices[e]],
                            "assignment": str(a[e]), "fold_angle_deg": math.degrees(rho[e])})
        if file_rho is not None and geometric is not None:
            inner = p.edges_faces[:, 1] >= 0
            diff = np.abs(np.nan_to_num(file_rho, nan=0.0) - geometric)
            for e in np.flatnonzero(inner & (diff > tol.angle_agreement)):
                bad.append({"frame": label, "from": "file vs geometry", "edge": int(e),
                            "file_deg": math.degrees(file_rho[e]),
                            "geometry_deg": math.degrees(geometric[e])})
    if sources == 0:
        checks.append(Check("mv_fold_angles", "skip", "no fold angles (flat pattern "
                                                      "without edges_foldAngle)"))
    else:
        hint = ""
        for label, n in flipped:
            hint = (f"; in {label} every crease agrees if the faces are wound the other "
                    "way (the M/V look assigned from the back side)")
            notes.append(f"{label}: every crease of the folded form agrees with its "
                         "assignment once the faces' orientation is reversed (or M and V "
                         f"swapped); as written, {n} fold against it")
        checks.append(_result("mv_fold_angles", bad, worst, tol.fold_sign,
                              f"every crease folds with its assignment ({sources} "
                              "reading(s) of the fold angles)",
                              f"{len(bad)} edge reading(s) against the assignment or the "
                              "geometry" + hint))
    # ---------------------------------------------------------------- Kawasaki / Maekawa
    if not claims_flat or cp_item is None:
        why = "flat-foldability is not claimed" if cp_item is not None else \
            "no crease pattern"
        checks.append(Check("kawasaki", "skip", why))
        checks.append(Check("maekawa", "skip", why))
    else:
        kaw, mae, worst, n = kawasaki_maekawa(cp_item[1], tol.kawasaki)
        checks.append(_result("kawasaki", kaw, worst, tol.kawasaki,
                              f"{n} interior vertices, max |Σ(−1)^i α_i|/2 {_g(worst)} rad "
                              f"(tol {tol.kawasaki:g})",
                              f"{len(kaw)} of {n} vertices break Kawasaki's theorem, "
                              f"worst |Σ(−1)^i α_i|/2 {_g(worst)} rad (tol {tol.kawasaki:g})"))
        checks.append(_result("maekawa", mae, None, None,
                              f"|M − V| = 2 at all {n} interior vertices",
                              f"{len(mae)} of {n} vertices break Maekawa's theorem"))
    # ---------------------------------------------------------------- intersections
    from . import intersect

    bad, n_frames = [], 0
    n_local = n_global = 0
    for label, p, _, is_cp in frames:
        if _flat(p) and p is not (cp_item[1] if cp_item else None):
            continue                # a flat folded state: layer order is not geometry
        n_frames += 1
        c = intersect.find_intersections(p, include_adjacent=True)
        K = intersect.ContactKind
        kinds = (K.COPLANAR_OVERLAP, K.PENETRATING, K.FOLDED_THROUGH) if _flat(p) else \
            (K.PENETRATING, K.FOLDED_THROUGH)
        hit = np.isin(c.kind, kinds)
        for (f, g), k, s in zip(c.pairs[hit], c.kind[hit], c.shared[hit]):
            local = int(s) > 0
            n_local += local
            n_global += not local
            bad.append({"frame": label, "faces": [int(f), int(g)],
                        "kind": K(int(k)).name.lower(), "local": local})
    through = bool(bad) and all(b["kind"] == "folded_through" for b in bad)
    if n_frames == 0:
        # every frame a flat folded state: no geometry to test (it said PASS "no faces
        # cross in 0 frame(s)")
        checks.append(Check("intersections", "skip", "every frame is flat-folded: its "
                            "layer order is not in the coordinates"))
    else:
        checks.append(_result("intersections", bad, None, None,
                              f"no faces cross in {n_frames} frame(s)",
                              f"{n_local} local and {n_global} global face pair(s) cross" +
                              ("; every one at a crease folded past ±180° (see "
                               "mv_fold_angles)" if through else ""),
                              count=n_local + n_global))
    # ---------------------------------------------------------------- slivers and gaps
    if cp_item is None:       # a folded form's vertices may touch and its faces stack
        checks.append(Check("slivers", "skip", "no crease pattern frame"))
        checks.append(Check("gaps", "skip", "no crease pattern frame"))
        return Validity(source, tuple(checks), tuple(notes), len(frames))
    p = cp_item[1]
    diag = _diag(p)
    r = _inradii(p)
    thin = np.flatnonzero(r < tol.sliver_rel * diag)
    checks.append(_result("slivers", [{"face": int(f), "inradius": float(r[f])}
                                      for f in thin], float(r.min(initial=np.inf)),
                          tol.sliver_rel * diag,
                          f"smallest face inradius {_g(float(r.min(initial=np.inf)))} "
                          f"(limit {_g(tol.sliver_rel * diag)})",
                          f"{thin.size} sliver face(s) with an inradius below "
                          f"{_g(tol.sliver_rel * diag)}"))
    from scipy.spatial import cKDTree

    on_cut = np.zeros(p.n_vertices, dtype=bool)
    on_cut[p.edges_vertices[p.edges_assignment == "C"].ravel()] = True
    pairs = cKDTree(p.vertices_coords).query_pairs(tol.gap_rel * diag, output_type="ndarray") \
        if p.n_vertices > 1 else np.zeros((0, 2), dtype=np.int64)
    pairs = pairs[~(on_cut[pairs[:, 0]] & on_cut[pairs[:, 1]])] if len(pairs) else pairs
    gaps = [{"vertices": [int(i), int(j)], "distance": float(np.linalg.norm(
        p.vertices_coords[i] - p.vertices_coords[j]))} for i, j in pairs[:MAX_ITEMS]]
    checks.append(_result("gaps", gaps, None, tol.gap_rel * diag,
                          f"no two vertices closer than {_g(tol.gap_rel * diag)} "
                          "(outside cuts)",
                          f"{len(pairs)} pair(s) of distinct vertices closer than "
                          f"{_g(tol.gap_rel * diag)}", count=len(pairs)))
    return Validity(source, tuple(checks), tuple(notes), len(frames))


# ------------------------------------------------------------------ files


def check_document(doc, tol: ValidityTolerances | None = None) -> Validity:
    """Check every frame of a read FOLD document (:func:`rigidfold.foldfile.read_fold`)."""
    from .foldfile import frame_fold_angles_deg, frame_to_pattern

    frames, notes = [], []
    claims_flat = False
    for k in range(doc.n_frames):
        label = "top level" if k == 0 else f"file_frames[{k - 1}]"
        try:
            p = frame_to_pattern(doc.frames[k], source=doc.source)
        except InputError as err:
            notes.append(f"{label} not checked: {err.message}")
            continue
        if p.n_faces == 0:
            notes.append(f"{label} not checked: no faces")
            continue
        classes = doc.frame_classes(k)
        if "rigidfold:initialEstimate" in classes:
            notes.append(f"{label} not checked: an initial estimate (before solving), not "
                         "a state of the sheet")
            continue
        deg = frame_fold_angles_deg(doc.frames[k], p)
        rho = None if deg is None else np.radians(np.asarray(deg, dtype=np.float64))
        is_cp = "creasePattern" in classes or ("foldedForm" not in classes and _flat(p))
        if "foldedForm" in classes and _flat(p) and not is_cp:
            claims_flat = True
        if rho is not None:
            creases = np.isin(p.edges_assignment, ("M", "V"))
            if creases.any() and np.allclose(np.abs(rho[creases]), np.pi, atol=1e-9):
                claims_flat = True
        frames.append((label, p, rho, is_cp))
    if not frames:
        raise InputError("no frame with faces to check", doc.source)
    if claims_flat:
        # said only where they are: with no crease pattern frame they are skipped
        done = "Kawasaki and Maekawa checked" if any(f[3] for f in frames) else \
            "Kawasaki and Maekawa need its crease pattern frame, which the file lacks"
        notes.append("flat-foldability claimed (a flat folded frame or every crease at "
                     f"±180°): {done}")
    return check_patterns(frames, tol, claims_flat=claims_flat, source=doc.source,
                          notes=notes)


def check_drawing(path, tol: ValidityTolerances | None = None) -> Validity:
    """Check an SVG crease pattern (read with the default settings)."""
    from .svgread import read_svg

    imp = read_svg(path)
    if imp.pattern.n_faces == 0:
        raise InputError("the drawing has no faces", str(path))
    rho = np.radians(np.nan_to_num(imp.fold_angles_deg, nan=0.0))
    creases = np.isin(imp.pattern.edges_assignment, ("M", "V"))
    claims = bool(creases.any() and np.allclose(np.abs(rho[creases]), np.pi, atol=1e-9))
    notes = [f"import: {w}" for w in imp.warnings]
    if claims:
        notes.append("every crease at ±180° (full opacity): flat-foldability claimed")
    if tol is None:       # drawn coordinates are rounded: Kawasaki to 1e-4 rad (0.006°)
        tol = ValidityTolerances(kawasaki=DRAWN_KAWASAKI)
    return check_patterns([("drawing", imp.pattern, rho, True)], tol, claims_flat=claims,
                          source=str(path), notes=notes)


def check_file(path: str | Path, tol: ValidityTolerances | None = None) -> Validity:
    """:func:`check_drawing` for ``.svg``, else :func:`check_document` of the FOLD file."""
    if str(path).lower().endswith(".svg"):
        return check_drawing(path, tol)
    from .foldfile import read_fold

    return check_document(read_fold(path), tol)
