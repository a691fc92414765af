"""The folding path as an animated glTF 2.0 binary (``path.glb``), written with numpy.

One node per rigid panel, each with its own mesh (the panel's facets, and the crease and
boundary lines that bound it) and one rotation + translation channel. Rigid panels move
rigidly, so the keyframes are exact: at keyframe ``k`` a node's vertices are
``R_k (X_0 − c_0) + c_k`` with ``X_0`` the panel's vertices at the first keyframe, ``c``
the panel's centroid and ``R_k`` the best rotation (Kabsch) from keyframe 0 to ``k``.
Between keyframes viewers interpolate linearly (translation) and spherically (rotation).

Panels
------
A panel is a set of facets joined by ``J`` edges (triangulation edges inside a rigid
panel, held at 0) that moves rigidly along the whole path (to 1e-9 of its size). Facets
of a set that does not (a drawn pattern's panels warp slightly when their ``J`` edges are
stiff rather than held) become nodes of their own: a triangle is always rigid.

Conventions
-----------
Metres (glTF's unit; the pattern's mm × 0.001), y up: the pattern's (x, y, z) is written
as (x, z, −y) so that the folded form stands on the glTF ground plane. Facets are written
double-sided; materials: ``surface`` facets cream, ``tuck`` facets blue-grey, clashing
facets magenta, and line materials red (M), blue (V), grey (B). Keyframe times are the
path fraction × ``duration`` seconds.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .atomic import atomic_path

__all__ = ["rigid_panels", "path_keyframes", "write_path_glb", "read_glb"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

_MATERIALS = [("surface", (0.91, 0.86, 0.75)), ("tuck", (0.62, 0.69, 0.77)),
              ("clash", (1.0, 0.0, 0.78)), ("M", (0.89, 0.08, 0.11)),
              ("V", (0.08, 0.27, 0.88)), ("B", (0.19, 0.19, 0.19))]
_M_INDEX = {name: i for i, (name, _) in enumerate(_MATERIALS)}
MM_TO_M = 1e-3
#: pattern (x, y, z) -> glTF (x, z, -y): z up becomes y up.
_AXES = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def rigid_panels(faces_vertices: IntArray, edges_faces: IntArray, joined: NDArray,
                 states: FloatArray, rtol: float = 1e-9) -> list[IntArray]:
    """Facet index sets that move rigidly along ``states`` (K, N, 3).

    Facets joined across the edges flagged ``joined`` (E,) form a candidate panel (union
    find); a candidate whose vertices do not move rigidly (Kabsch residual above ``rtol``
    of its size at some state) is split into single facets.
    """
    F = faces_vertices.shape[0]
    parent = np.arange(F)

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for f, g in edges_faces[np.asarray(joined) & (edges_faces[:, 1] >= 0)]:
        a, b = find(int(f)), find(int(g))
        if a != b:
            parent[max(a, b)] = min(a, b)
    roots = np.array([find(i) for i in range(F)])
    panels: list[IntArray] = []
    for r in np.unique(roots):
        faces = np.flatnonzero(roots == r)
        verts = np.unique(faces_vertices[faces])
        if faces.size == 1 or _rigid(states[:, verts], rtol):
            panels.append(faces)
        else:
            panels.extend(np.array([f]) for f in faces)
    return panels


def _kabsch(A: FloatArray, B: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Rotation R and centroids (ca, cb) with ``B ≈ R (A − ca) + cb``."""
    ca, cb = A.mean(axis=0), B.mean(axis=0)
    H = (A - ca).T @ (B - cb)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T, ca, cb


def _rigid(S: FloatArray, rtol: float) -> bool:
    size = max(float(np.ptp(S[0], axis=0).max()), 1e-300)
    for X in S[1:]:
        R, ca, cb = _kabsch(S[0], X)
        if np.abs((S[0] - ca) @ R.T + cb - X).max() > rtol * size:
            return False
    return True


def _quaternion(R: FloatArray) -> FloatArray:
    """Unit quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    t = np.trace(R)
    if t > 0:
        s = 2.0 * np.sqrt(1.0 + t)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, s / 4]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = [0.0, 0.0, 0.0, 0.0]
        q[i] = s / 4
        q[j] = (R[j, i] + R[i, j]) / s
        q[k] = (R[k, i] + R[i, k]) / s
        q[3] = (R[k, j] - R[j, k]) / s
    q = np.array(q)
    return q / np.linalg.norm(q)


def path_keyframes(states: FloatArray, panels: list[IntArray], faces_vertices: IntArray
                   ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Per panel: its centred reference vertices and, per keyframe, quaternion and
    translation, all in glTF axes and metres.

    Returns
    -------
    rotations : (P, K, 4) float — (x, y, z, w), consecutive keyframes on the same
        hemisphere (q and −q are one rotation; slerp takes the short way).
    translations : (P, K, 3) float — the panel's centroid at each keyframe.
    centroids0 : (P, 3) float — its centroid at keyframe 0.
    """
    S = states @ _AXES.T * MM_TO_M
    P, K = len(panels), S.shape[0]
    rot, tra, c0 = np.zeros((P, K, 4)), np.zeros((P, K, 3)), np.zeros((P, 3))
    for p, faces in enumerate(panels):
        verts = np.unique(faces_vertices[faces])
        A = S[0, verts]
        c0[p] = A.mean(axis=0)
        for k in range(K):
            R, _, cb = _kabsch(A, S[k, verts])
            q = _quaternion(R)
            if k and np.dot(q, rot[p, k - 1]) < 0:
                q = -q
            rot[p, k], tra[p, k] = q, cb
    return rot, tra, c0


class _Buffer:
    def __init__(self) -> None:
        self.data = bytearray()
        self.views: list[dict[str, Any]] = []
        self.accessors: list[dict[str, Any]] = []

    def add(self, array: NDArray, component: int, kind: str, target: int | None = None,
            minmax: bool = False) -> int:
        while len(self.data) % 4:
            self.data.append(0)
        raw = np.ascontiguousarray(array).tobytes()
        view = {"buffer": 0, "byteOffset": len(self.data), "byteLength": len(raw)}
        if target is not None:
            view["target"] = target
        self.data.extend(raw)
        self.views.append(view)
        acc: dict[str, Any] = {"bufferView": len(self.views) - 1, "componentType": component,
                               "count": int(array.shape[0]), "type": kind}
        if minmax:
            a = array.reshape(array.shape[0], -1).astype(np.float64)
            acc["min"] = a.min(axis=0).tolist()
            acc["max"] = a.max(axis=0).tolist()
        self.accessors.append(acc)
        return len(self.accessors) - 1


_FLOAT, _UINT32 = 5126, 5125
_ARRAY, _ELEMENTS = 34962, 34963


def write_path_glb(path_or_frames: Any, out: str | Path, *, clash_faces: ArrayLike = (),
                   duration: float = 4.0) -> dict[str, Any]:
    """Write a folding path as an animated GLB, atomically (module notes).

    Parameters
    ----------
    path_or_frames
        A :class:`rigidfold.motion.FoldPath` (or any object with ``pattern``,
        ``coords`` (K, N, 3) and ``fraction`` (K,)).
    out : str or Path
    clash_faces : (C,) int
        Facets drawn in the clash material.
    duration : float
        Seconds from the first to the last keyframe.

    Returns
    -------
    dict
        ``panels`` (list of facet index arrays, in node order), ``keyframes``, ``times``.
    """
    pattern = path_or_frames.pattern
    S = np.asarray(path_or_frames.coords, dtype=np.float64)
    K = S.shape[0]
    frac = np.asarray(path_or_frames.fraction, dtype=np.float64)
    times = frac * duration
    if K < 2 or not np.all(np.diff(times) > 0):
        times = np.linspace(0.0, duration, K) if K > 1 else np.zeros(1)
    fv = pattern.faces_vertices
    ef = pattern.edges_faces
    a = np.asarray(pattern.edges_assignment)
    panels = rigid_panels(fv, ef, a == "J", S)
    rot, tra, c0 = path_keyframes(S, panels, fv)
    face_panel = np.empty(pattern.n_faces, dtype=np.int64)
    for p, faces in enumerate(panels):
        face_panel[faces] = p
    hit = np.zeros(pattern.n_faces, dtype=bool)
    hit[np.asarray(clash_faces, dtype=np.int64)] = True
    S0 = S[0] @ _AXES.T * MM_TO_M
    buf = _Buffer()
    meshes, nodes = [], []
    edge_panel = face_panel[ef[:, 0]]
    for p, faces in enumerate(panels):
        prims = []
        groups = {"surface": [], "tuck": [], "clash": []}
        for f in faces:
            role = "clash" if hit[f] else ("tuck" if str(pattern.faces_role[f]) == "tuck"
                                           else "surface")
            groups[role].append(f)
        for role, fs in groups.items():
            if not fs:
                continue
            corners = (S0[fv[np.array(fs)]] - c0[p]).reshape(-1, 3).astype(np.float32)
            pos = buf.add(corners, _FLOAT, "VEC3", _ARRAY, minmax=True)
            idx = buf.add(np.arange(corners.shape[0], dtype=np.uint32), _UINT32, "SCALAR",
                          _ELEMENTS)
            prims.append({"attributes": {"POSITION": pos}, "indices": idx,
                          "material": _M_INDEX[role], "mode": 4})
        for letter in ("M", "V", "B"):
            es = np.flatnonzero((edge_panel == p) & (a == letter))
            if not es.size:
                continue
            ends = (S0[pattern.edges_vertices[es]] - c0[p]).reshape(-1, 3).astype(np.float32)
            pos = buf.add(ends, _FLOAT, "VEC3", _ARRAY, minmax=True)
            prims.append({"attributes": {"POSITION": pos}, "material": _M_INDEX[letter],
                          "mode": 1})
        meshes.append({"name": f"panel {p}", "primitives": prims})
        nodes.append({"name": f"panel {p}", "mesh": p,
                      "translation": tra[p, 0].tolist(), "rotation": rot[p, 0].tolist(),
                      "extras": {"faces": faces.tolist()}})
    t_acc = buf.add(times.astype(np.float32), _FLOAT, "SCALAR", minmax=True)
    samplers, channels = [], []
    for p in range(len(panels)):
        r_acc = buf.add(rot[p].astype(np.float32), _FLOAT, "VEC4")
        x_acc = buf.add(tra[p].astype(np.float32), _FLOAT, "VEC3")
        for acc, prop in ((r_acc, "rotation"), (x_acc, "translation")):
            samplers.append({"input": t_acc, "output": acc, "interpolation": "LINEAR"})
            channels.append({"sampler": len(samplers) - 1,
                             "target": {"node": p, "path": prop}})
    materials = [{"name": name, "doubleSided": True,
                  "pbrMetallicRoughness": {"baseColorFactor": [*rgb, 1.0],
                                           "metallicFactor": 0.0, "roughnessFactor": 0.8}}
                 for name, rgb in _MATERIALS]
    while len(buf.data) % 4:
        buf.data.append(0)
    doc = {"asset": {"version": "2.0", "generator": "rigidfold"},
           "scene": 0, "scenes": [{"name": "folding path", "nodes": list(range(len(nodes)))}],
           "nodes": nodes, "meshes": meshes, "materials": materials,
           "animations": [{"name": "fold", "samplers": samplers, "channels": channels}],
           "buffers": [{"byteLength": len(buf.data)}], "bufferViews": buf.views,
           "accessors": buf.accessors,
           "extras": {"unit": "m", "axes": "pattern (x, y, z) -> glTF (x, z, -y)",
                      "keyframe_fraction": frac.tolist()}}
    text = json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    body = bytes(buf.data)
    total = 12 + 8 + len(text) + 8 + len(body)
    blob = (struct.pack("<4sII", b"glTF", 2, total) + struct.pack("<I4s", len(text), b"JSON")
            + text + struct.pack("<I4s", len(body), b"BIN\x00") + body)
    with atomic_path(out, suffix=".glb") as tmp:
        Path(tmp).write_bytes(blob)
    return {"panels": panels, "keyframes": K, "times": times}


def read_glb(path: str | Path) -> tuple[dict[str, Any], bytes]:
    """The JSON chunk and the binary chunk of a GLB file (for tests and tools)."""
    data = Path(path).read_bytes()
    magic, version, total = struct.unpack_from("<4sII", data, 0)
    if magic != b"glTF" or version != 2 or total != len(data):
        raise ValueError(f"{path}: not a glTF 2.0 binary")
    n, kind = struct.unpack_from("<I4s", data, 12)
    doc = json.loads(data[20:20 + n])
    m, kind2 = struct.unpack_from("<I4s", data, 20 + n)
    return doc, data[28 + n:28 + n + m]
