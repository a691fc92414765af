"""``report.html``: one self-contained page (no network: every picture, script and the
three.js viewer are inlined) that a maker reads top to bottom.

Order: the verdict and its reasons; the target surface beside the folded form; the
crease pattern at scale (scale bar, legend); the interactive 3D view of the folding path
(three.js, vendored in ``vendor/three`` at the version in :data:`THREE_VERSION`, MIT);
the unfolding animation; the solver's residual and fitness against iteration and the
fold-angle histogram against the limit; the fabrication figures; every stage's figures.

Every figure printed is the report's own value, tagged ``data-figure="stage.key[.sub]"``
with ``data-value`` = its JSON text (a stage's status is ``stages.NAME.status``), so a
test (or a reader) checks the page against ``report.json`` exactly. Problems are marked in :data:`rigidfold.render.CLASH` magenta:
clashing facets (the fold's first collision, the simulation's clashing panels, the
solver's penetrating pairs) on the form, the crease pattern and in 3D; vertices where a
constraint stays violated as rings.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import re
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..atomic import write_text_atomic
from ..render import CLASH, CREASE

__all__ = ["write_html", "THREE_VERSION", "viewer_scripts"]

#: The three.js release vendored in ``vendor/three`` (``make vendor-three`` re-fetches it).
THREE_VERSION = "0.180.0"
_VENDOR = Path(__file__).with_name("vendor") / "three"
_VERDICT_COLOUR = {"feasible": "#1a7f37", "infeasible": "#c62828", "incomplete": "#b26a00"}
_STATUS_COLOUR = {"passed": "#1a7f37", "failed": "#c62828", "not run": "#777777"}


# ============================================================================ helpers
def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _png(fig: Any, dpi: int = 100) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return "data:image/png;base64," + _b64(buf.getvalue())


def _fmt(v: Any) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if v == 0.0:
            return "0"
        if abs(v) >= 1e4 or abs(v) < 1e-3:
            return f"{v:.3e}"
        return f"{v:.4g}"
    if isinstance(v, (list, tuple)):
        if len(v) <= 4 and all(isinstance(x, (int, float)) for x in v):
            return " × ".join(_fmt(x) for x in v) if len(v) == 2 else \
                "[" + ", ".join(_fmt(x) for x in v) + "]"
        return html.escape(json.dumps(v)[:120])
    return html.escape(str(v))


LONG_VALUE = 24
"""A figure shown in more characters than this may wrap in its cell (a list, a message);
shorter ones (numbers, ``170.6 × 152.9``) stay on one line."""


def _figure_cell(key: str, v: Any) -> str:
    text = _fmt(v)
    cls = "num long" if len(html.unescape(text)) > LONG_VALUE else "num"
    return (f'<td class="{cls}" data-figure="{html.escape(key)}" '
            f"data-value='{html.escape(json.dumps(v), quote=True)}'>{text}</td>")


def _breakable(key: str) -> str:
    """``key`` escaped, with a line-break opportunity (``<wbr>``) after every ``.`` and
    ``_``: a long dotted key (``fit_to_input_surface.panels_to_input_mm.max``) wraps at its
    parts instead of widening its table past the card."""
    return re.sub(r"([._])", r"\1<wbr>", html.escape(key))


def _flatten(prefix: str, d: Mapping[str, Any]) -> list[tuple[str, Any]]:
    rows: list[tuple[str, Any]] = []
    for k, v in d.items():
        key = f"{prefix}.{k}"
        if isinstance(v, Mapping):
            rows.extend(_flatten(key, v))
        else:
            rows.append((key, v))
    return rows


def _figure_table(stage: str, figures: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{_breakable(k.split('.', 1)[1])}</th>{_figure_cell(k, v)}</tr>"
                   for k, v in _flatten(stage, figures))
    return f'<table class="figs">{rows}</table>'


# ============================================================================ pictures
def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _still(pattern, X, title: str, clash_faces, marks=None) -> str:
    """A PNG data URL of one state through the one renderer."""
    from ..render import png_bytes, still_pixels

    img = still_pixels(pattern, np.asarray(X), clash_faces=clash_faces,
                       marks=() if marks is None else marks, title=title, width=6.0, dpi=100)
    return "data:image/png;base64," + _b64(png_bytes(img))


def _surface_still(surface) -> str:
    from ..render import (_figure, _figure_size, _pixels, crop_to_content, fit_view,
                          path_view, png_bytes, with_caption)
    from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

    tri, _ = surface.triangles()
    T = surface.vertices[tri]
    view = path_view(T)
    plt, fig, ax = _figure(_figure_size(view, 6.0))
    try:
        n = np.cross(T[:, 1] - T[:, 0], T[:, 2] - T[:, 0])
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
        light = np.array([-0.45, -0.35, 0.82]) / np.linalg.norm([-0.45, -0.35, 0.82])
        shade = 0.55 + 0.45 * np.abs(n @ light)
        base = np.array([0.62, 0.74, 0.64])
        ax.add_collection3d(Poly3DCollection(T, facecolors=base[None] * shade[:, None],
                                             edgecolors="none"))
        E = surface.vertices[surface.edges_vertices]
        ax.add_collection3d(Line3DCollection(E, colors="#3d5443", linewidths=0.5))
        fit_view(ax, (view.lo, view.span))
        ax.set_axis_off()
        fig.set_dpi(100)
        img = with_caption(crop_to_content([_pixels(fig)])[0], "target surface (input)")
        return "data:image/png;base64," + _b64(png_bytes(img))
    finally:
        plt.close(fig)


def _round_length(limit: float) -> float:
    """Largest 1-2-5 length not above ``limit``."""
    if limit <= 0:
        return 1.0
    e = 10.0 ** math.floor(math.log10(limit))
    for m in (5.0, 2.0, 1.0):
        if m * e <= limit:
            return m * e
    return e


def crease_pattern_svg(cp, *, clash_faces=(), marks=(), overlap_faces=()) -> str:
    """The flat crease pattern as inline SVG in mm (viewBox in mm, y up as seen from the
    front), M red, V blue, boundary dark, with a scale bar and a legend; clashing facets
    filled magenta, violated vertices ringed."""
    X = np.asarray(cp.vertices_coords)[:, :2]
    lo, hi = X.min(axis=0), X.max(axis=0)
    W, H = hi - lo
    pad = 0.04 * max(W, H)
    foot = 0.09 * max(W, H)
    vb_w, vb_h = W + 2 * pad, H + 2 * pad + foot

    def xy(P: np.ndarray) -> np.ndarray:
        return np.column_stack([P[:, 0] - lo[0] + pad, hi[1] - P[:, 1] + pad])

    parts = []
    fv = cp.faces_vertices
    for faces, colour, op in ((overlap_faces, "#ff9900", 0.6), (clash_faces, CLASH, 0.85)):
        for f in np.asarray(faces, dtype=np.int64):
            p = xy(X[fv[f]])
            pts = " ".join(f"{a:.4g},{b:.4g}" for a, b in p)
            parts.append(f'<polygon points="{pts}" fill="{colour}" fill-opacity="{op}"/>')
    sw = max(W, H) / 900
    a = np.asarray(cp.edges_assignment)
    for letter in ("B", "M", "V", "C"):
        sel = np.flatnonzero(a == letter)
        if not sel.size:
            continue
        P = xy(X[cp.edges_vertices[sel].ravel()]).reshape(-1, 4)
        d = "".join(f"M{x0:.4g} {y0:.4g}L{x1:.4g} {y1:.4g}" for x0, y0, x1, y1 in P)
        parts.append(f'<path d="{d}" stroke="{CREASE[letter]}" stroke-width="{sw * 1.6:.4g}" '
                     f'fill="none" stroke-linecap="round" data-assignment="{letter}"/>')
    for v in np.asarray(marks, dtype=np.int64):
        c = xy(X[v:v + 1])[0]
        parts.append(f'<circle cx="{c[0]:.4g}" cy="{c[1]:.4g}" r="{6 * sw:.4g}" fill="none" '
                     f'stroke="{CLASH}" stroke-width="{2.5 * sw:.4g}"/>')
    bar = _round_length(0.3 * W)
    y0 = H + 2 * pad + 0.35 * foot
    fs = min(0.28 * foot, 0.045 * W)
    parts.append(f'<path d="M{pad:.4g} {y0:.4g}h{bar:.4g}" stroke="#000" '
                 f'stroke-width="{4 * sw:.4g}"/>')
    parts.append(f'<text x="{pad:.4g}" y="{y0 + 1.1 * fs:.4g}" font-size="{fs:.4g}">'
                 f'{bar:g} mm</text>')
    x = pad + bar + 2.0 * fs
    for letter, name in (("M", "mountain"), ("V", "valley"), ("B", "boundary")):
        parts.append(f'<path d="M{x:.4g} {y0:.4g}h{1.6 * fs:.4g}" stroke="{CREASE[letter]}" '
                     f'stroke-width="{3 * sw:.4g}"/><text x="{x + 1.9 * fs:.4g}" '
                     f'y="{y0 + 0.35 * fs:.4g}" font-size="{fs:.4g}">{name}</text>')
        x += (1.9 + 0.62 * len(name) + 1.4) * fs
    parts.append(f'<rect x="{x:.4g}" y="{y0 - 0.4 * fs:.4g}" width="{1.2 * fs:.4g}" '
                 f'height="{0.8 * fs:.4g}" fill="{CLASH}"/><text x="{x + 1.5 * fs:.4g}" '
                 f'y="{y0 + 0.35 * fs:.4g}" font-size="{fs:.4g}">clash</text>')
    x += (1.5 + 0.62 * 5) * fs
    vb_w = max(vb_w, x + pad)
    return (f'<svg id="crease-pattern" xmlns="http://www.w3.org/2000/svg" '
            f'viewBox="0 0 {vb_w:.6g} {vb_h:.6g}" data-width-mm="{W:.6g}" '
            f'data-height-mm="{H:.6g}" style="background:#fff">'
            f'<rect width="100%" height="100%" fill="#fff"/>{"".join(parts)}</svg>')


def _charts(design: Mapping[str, Any] | None) -> str:
    """Residual and fitness against iteration, and the fold-angle histogram (PNG)."""
    if not design or not design.get("result"):
        return ""
    doc = design["result"]
    hist = doc.get("history") or []
    plt = _plt()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.4))
    try:
        it = [h.get("iteration", i) for i, h in enumerate(hist)]
        res = [max((h.get("residual") or {"": 0.0}).values()) for h in hist]
        ax = axes[0]
        ax.semilogy(it, np.maximum(res, 1e-300), color="#333", lw=1.5, label="max |g|")
        ax.set_xlabel("iteration")
        ax.set_ylabel("max constraint residual |g|")
        ax2 = ax.twinx()
        ax2.plot(it, [h.get("fitness", np.nan) for h in hist], color="#2e7d32", lw=1.2,
                 label="fitness d")
        ax2.set_ylabel("fitness d [mm²]", color="#2e7d32")
        ax.set_title("solver: residual and fitness per iteration", fontsize=10)
        ax.grid(alpha=0.3)
        fa = doc.get("fold_angles") or {}
        ang = np.asarray(fa.get("crease_angles_deg") or [], dtype=float)
        asg = np.asarray(fa.get("crease_assignment") or [], dtype=str)
        ax = axes[1]
        lim = fa.get("limit_deg", 180.0)
        bins = np.linspace(-180, 180, 73)
        if ang.size:
            ax.hist(ang[asg == "M"], bins=bins, color=CREASE["M"], alpha=0.85, label="mountain")
            ax.hist(ang[asg == "V"], bins=bins, color=CREASE["V"], alpha=0.85, label="valley")
        for s in (-1, 1):
            ax.axvline(s * lim, color="#000", ls="--", lw=1)
        ax.text(lim, ax.get_ylim()[1] * 0.95, f" limit {lim:g}°", ha="right", va="top",
                fontsize=8)
        ax.set_xlabel("fold angle [°] (valley > 0)")
        ax.set_ylabel("creases")
        ax.set_title("fold angles of the folded form", fontsize=10)
        ax.legend(fontsize=8, loc="upper center")
        fig.tight_layout()
        return f'<img id="charts" alt="solver and fold-angle charts" src="{_png(fig, 90)}">'
    finally:
        plt.close(fig)


# ============================================================================ 3D viewer
def viewer_scripts() -> str:
    """The import map with three.js and OrbitControls inlined as ``data:`` URLs.

    ``three.module.min.js`` imports ``./three.core.min.js`` by a relative URL, which a
    ``data:`` URL cannot resolve; the specifier is renamed to the bare ``three-core``
    (mapped below), the one change made to the vendored files.
    """
    core = (_VENDOR / "three.core.min.js").read_bytes()
    module = (_VENDOR / "three.module.min.js").read_bytes()
    orbit = (_VENDOR / "OrbitControls.js").read_bytes()
    if b'"./three.core.min.js"' not in module:
        raise RuntimeError("vendored three.module.min.js does not import ./three.core.min.js")
    module = module.replace(b'"./three.core.min.js"', b'"three-core"')
    imports = {"three-core": "data:text/javascript;base64," + _b64(core),
               "three": "data:text/javascript;base64," + _b64(module),
               "three/addons/controls/OrbitControls.js":
                   "data:text/javascript;base64," + _b64(orbit)}
    return f'<script type="importmap">{json.dumps({"imports": imports})}</script>'


def _viewer_data(fold, clash_faces, most: int = 40) -> dict[str, Any] | None:
    """Keyframes of the folding path for the viewer: aligned onto the most folded state
    (as the animations are), float32, base64."""
    from ..render import align_states, level_rotation

    if fold is None:
        return None
    path = fold.path
    K = path.n_keyframes
    keys = sorted(set(np.linspace(0, K - 1, min(most, K)).round().astype(int).tolist()))
    ref = int(np.argmax(np.abs(np.asarray(path.fold_angles)[keys]).max(axis=1)))
    S = align_states(np.asarray(path.coords)[keys], ref)
    S = S @ level_rotation(S[ref][path.pattern.faces_vertices]).T
    c = S.reshape(-1, 3).mean(axis=0)
    S = (S - c).astype(np.float32)
    p = path.pattern
    a = np.asarray(p.edges_assignment)
    sel = np.isin(a, ("M", "V", "B"))
    return {"frames": _b64(S.tobytes()), "keyframes": len(keys),
            "vertices": int(p.n_vertices),
            "fractions": [float(path.fraction[k]) for k in keys],
            "faces": _b64(np.asarray(p.faces_vertices, dtype=np.int32).tobytes()),
            "tuck": _b64(np.asarray(np.asarray(p.faces_role) == "tuck",
                                    dtype=np.uint8).tobytes()),
            "edges": _b64(np.asarray(p.edges_vertices[sel], dtype=np.int32).tobytes()),
            "edge_letters": "".join(a[sel].tolist()),
            "clash": [int(f) for f in np.asarray(clash_faces).ravel()],
            "clash_from": len(keys) - 1 if len(clash_faces) else None}


_VIEWER_JS = r"""
import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
const D = JSON.parse(document.getElementById("viewer-data").textContent);
function bytes(b64) { const s = atob(b64); const a = new Uint8Array(s.length);
  for (let i = 0; i < s.length; i++) a[i] = s.charCodeAt(i); return a; }
const frames = new Float32Array(bytes(D.frames).buffer);
const faces = new Int32Array(bytes(D.faces).buffer);
const tuck = bytes(D.tuck);
const edges = new Int32Array(bytes(D.edges).buffer);
const N = D.vertices, F = faces.length / 3, E = edges.length / 2, K = D.keyframes;
const canvas = document.getElementById("viewer");
const renderer = new THREE.WebGLRenderer({ canvas, antialias: true, preserveDrawingBuffer: true });
renderer.setPixelRatio(window.devicePixelRatio || 1);
const scene = new THREE.Scene();
scene.background = new THREE.Color(0xf4f4f1);
scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8a8a, 1.6));
const sun = new THREE.DirectionalLight(0xffffff, 1.8); sun.position.set(-1, -0.8, 2); scene.add(sun);
const geom = new THREE.BufferGeometry();
const pos = new Float32Array(F * 9), col = new Float32Array(F * 9);
geom.setAttribute("position", new THREE.BufferAttribute(pos, 3));
geom.setAttribute("color", new THREE.BufferAttribute(col, 3));
const cSurf = new THREE.Color(0xe9dcc0), cTuck = new THREE.Color(0x9fb0c4), cHit = new THREE.Color(CLASH_HEX);
const clash = new Set(D.clash);
function paint(showClash) {
  for (let f = 0; f < F; f++) { const c = (showClash && clash.has(f)) ? cHit : (tuck[f] ? cTuck : cSurf);
    for (let j = 0; j < 3; j++) { col.set([c.r, c.g, c.b], 9 * f + 3 * j); } }
  geom.attributes.color.needsUpdate = true; }
const mesh = new THREE.Mesh(geom, new THREE.MeshStandardMaterial({ vertexColors: true,
  side: THREE.DoubleSide, flatShading: true, roughness: 0.85, metalness: 0.0,
  polygonOffset: true, polygonOffsetFactor: 1, polygonOffsetUnits: 1 }));
scene.add(mesh);
const lgeom = new THREE.BufferGeometry();
const lpos = new Float32Array(E * 6), lcol = new Float32Array(E * 6);
const letterColour = { M: new THREE.Color(CREASE_M), V: new THREE.Color(CREASE_V), B: new THREE.Color(CREASE_B) };
for (let e = 0; e < E; e++) { const c = letterColour[D.edge_letters[e]];
  lcol.set([c.r, c.g, c.b, c.r, c.g, c.b], 6 * e); }
lgeom.setAttribute("position", new THREE.BufferAttribute(lpos, 3));
lgeom.setAttribute("color", new THREE.BufferAttribute(lcol, 3));
scene.add(new THREE.LineSegments(lgeom, new THREE.LineBasicMaterial({ vertexColors: true })));
function setState(t) {           // t in [0, K-1]: linear between keyframes
  const k = Math.min(Math.floor(t), K - 2 < 0 ? 0 : K - 2), u = K > 1 ? t - k : 0;
  const A = k * N * 3, B = Math.min(k + 1, K - 1) * N * 3;
  const X = (v, d) => (1 - u) * frames[A + 3 * v + d] + u * frames[B + 3 * v + d];
  for (let f = 0; f < F; f++) for (let j = 0; j < 3; j++) { const v = faces[3 * f + j];
    for (let d = 0; d < 3; d++) pos[9 * f + 3 * j + d] = X(v, d); }
  for (let e = 0; e < E; e++) for (let j = 0; j < 2; j++) { const v = edges[2 * e + j];
    for (let d = 0; d < 3; d++) lpos[6 * e + 3 * j + d] = X(v, d); }
  geom.attributes.position.needsUpdate = true; geom.computeBoundingSphere();
  lgeom.attributes.position.needsUpdate = true; lgeom.computeBoundingSphere();
  paint(D.clash_from !== null && t >= D.clash_from - 1e-9);
  const i = Math.round(t);
  document.getElementById("viewer-fraction").textContent =
    (100 * ((1 - u) * D.fractions[k] + u * D.fractions[Math.min(k + 1, K - 1)])).toFixed(1) + " % of the path";
}
// the camera: fixed over the whole path (the bounding sphere of every keyframe)
let r = 0; for (let i = 0; i < frames.length; i += 3)
  r = Math.max(r, Math.hypot(frames[i], frames[i + 1], frames[i + 2]));
const camera = new THREE.PerspectiveCamera(30, 1, r / 100, r * 100);
camera.up.set(0, 0, 1);
const dist = 0.8 * r / Math.sin(Math.PI * 15 / 180);   // the flat sheet is seen foreshortened
camera.position.set(-0.43 * dist, -0.62 * dist, 0.66 * dist);
const controls = new OrbitControls(camera, canvas);
controls.target.set(0, 0, 0); controls.update();
function resize() { const w = canvas.clientWidth, h = canvas.clientHeight;
  renderer.setSize(w, h, false); camera.aspect = w / h; camera.updateProjectionMatrix(); }
const slider = document.getElementById("viewer-slider");
slider.max = String(K - 1); slider.step = "0.01";
slider.value = String(D.initial !== undefined ? D.initial : 0);
slider.addEventListener("input", () => setState(parseFloat(slider.value)));
let playing = false;
document.getElementById("viewer-play").addEventListener("click", () => { playing = !playing; });
function loop() { if (playing) { let t = parseFloat(slider.value) + 0.05; if (t > K - 1) t = 0;
    slider.value = String(t); setState(t); }
  controls.update(); renderer.render(scene, camera); requestAnimationFrame(loop); }
resize(); window.addEventListener("resize", resize);
setState(parseFloat(slider.value));
renderer.render(scene, camera);
document.getElementById("viewer").dataset.ready = "1";
requestAnimationFrame(loop);
"""


def _viewer_html(data: Mapping[str, Any] | None) -> str:
    if data is None:
        return '<p class="muted">No folding path (the fold stage did not run).</p>'
    js = (_VIEWER_JS.replace("CLASH_HEX", "0x" + CLASH[1:])
          .replace("CREASE_M", "0x" + CREASE["M"][1:])
          .replace("CREASE_V", "0x" + CREASE["V"][1:])
          .replace("CREASE_B", "0x" + CREASE["B"][1:]))
    return (f'<div class="viewer"><canvas id="viewer"></canvas>'
            f'<div class="controls"><button id="viewer-play" type="button">play / pause'
            f'</button><input id="viewer-slider" type="range" min="0" value="0">'
            f'<span id="viewer-fraction"></span></div>'
            f'<p class="muted">Drag to rotate, wheel to zoom, right-drag to pan; the '
            f'slider scrubs the folding path ({data["keyframes"]} keyframes). Mountain red, '
            f'valley blue, clash magenta.</p></div>'
            f'<script type="application/json" id="viewer-data">{json.dumps(data)}</script>'
            f'{viewer_scripts()}<script type="module">{js}</script>')


# ============================================================================ page
_CSS = """
body{font:15px/1.45 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#1d1d1d;
background:#fafaf7}
main{max-width:1180px;margin:0 auto;padding:18px 24px 60px}
h1{font-size:22px;margin:6px 0 2px} h2{font-size:18px;margin:28px 0 8px;border-bottom:1px solid #ddd}
.verdict{display:inline-block;color:#fff;font-weight:700;font-size:20px;padding:6px 16px;
border-radius:6px;text-transform:uppercase;letter-spacing:.04em}
.reasons li{margin:2px 0} .muted{color:#666;font-size:13px}
.pair{display:flex;gap:12px;flex-wrap:wrap} .pair figure{flex:1 1 420px;max-width:580px;margin:0;background:#fff;
border:1px solid #e2e2dc;border-radius:6px;padding:6px} .pair img{width:100%;display:block}
figcaption{font-size:13px;color:#555;padding:2px 4px}
#crease-pattern{width:100%;max-height:760px;display:block;border:1px solid #e2e2dc;border-radius:6px}
.viewer canvas{width:100%;height:520px;display:block;border:1px solid #e2e2dc;border-radius:6px;
background:#f4f4f1} .controls{display:flex;gap:10px;align-items:center;margin:6px 0}
.controls input{flex:1}
table{border-collapse:collapse;font-size:13px} th,td{padding:2px 8px;text-align:left;
border-bottom:1px solid #eee} td.num{font-variant-numeric:tabular-nums;white-space:nowrap}
.stages{width:100%} .status{color:#fff;border-radius:4px;padding:0 6px;font-size:12px;
white-space:nowrap}
.stagefigs{display:grid;grid-template-columns:repeat(auto-fill,minmax(min(360px,100%),1fr));
gap:14px}
.stagefigs section{min-width:0;background:#fff;border:1px solid #e2e2dc;border-radius:6px;
padding:6px 10px}
.figs{max-width:100%} .figs th{overflow-wrap:anywhere}
.figs td.long{white-space:normal;overflow-wrap:anywhere}
#charts{width:100%;background:#fff;border:1px solid #e2e2dc;border-radius:6px}
#animation{max-width:100%}
"""


def _status(s: str) -> str:
    return (f'<span class="status" style="background:{_STATUS_COLOUR.get(s, "#777")}">'
            f"{html.escape(s)}</span>")


def write_html(result, path: str | Path, *, fold=None, crease_pattern=None, folded=None,
               surface=None) -> None:
    """Write the report page of ``result`` (a PipelineResult) to ``path``, atomically."""
    out = Path(path)
    doc = result.to_json()
    stages = doc["stages"]
    clash_faces = _clash_faces(stages, fold)
    marks = _violation_vertices(stages, folded)
    v = doc["verdict"]
    parts = [f"<h1>rigidfold feasibility report — {html.escape(doc['input']['source'])}</h1>",
             f'<p class="muted">{html.escape(doc["input"]["kind"])}; rigidfold '
             f'{html.escape(doc.get("rigidfold_version", ""))}; written to '
             f'{html.escape(doc["out_dir"])}</p>',
             f'<p><span id="verdict" class="verdict" data-figure="verdict" '
             f"data-value='{html.escape(json.dumps(v))}' "
             f'style="background:{_VERDICT_COLOUR.get(v, "#555")}">{html.escape(v)}</span></p>',
             '<ul class="reasons" id="reasons">' + "".join(
                 f"<li>{html.escape(r)}</li>" for r in doc["reasons"]) + "</ul>"]
    rows = "".join(f"<tr><th>{n}</th><td data-figure='stages.{n}.status' data-value='"
                   f"{html.escape(json.dumps(s['status']))}'>{_status(s['status'])}</td>"
                   f"<td>{html.escape(s['message'])}</td><td class='num'>"
                   f"{s['seconds']:.1f} s</td></tr>" for n, s in stages.items())
    parts.append(f'<table class="stages">{rows}</table>')
    notes = doc["input"].get("notes") or []
    if notes:      # what reading the drawing changed (joined ends, merged lines, slivers)
        parts.append('<h2>Notes on the input</h2><ul class="notes" id="input-notes">' +
                     "".join(f"<li>{html.escape(n)}</li>" for n in notes) + "</ul>")
    # ---- forms
    pics = []
    if surface is not None:
        pics.append(f'<figure><img id="target-surface" alt="target surface" '
                    f'src="{_surface_still(surface)}"><figcaption>The input surface.'
                    f'</figcaption></figure>')
    if folded is not None:
        pics.append(f'<figure><img id="folded" alt="folded form" src="'
                    f'{_still(folded, folded.vertices_coords, "folded form", clash_faces, marks)}'
                    f'"><figcaption>The folded form (surface facets light, tucks darker; '
                    f'mountain red, valley blue; problems magenta).</figcaption></figure>')
    elif fold is not None:
        from ..render import level_rotation

        p = fold.path
        k = int(np.argmax(np.abs(np.asarray(p.fold_angles)).max(axis=1)))
        Xk = np.asarray(p.coords)[k]
        Xk = Xk @ level_rotation(Xk[p.pattern.faces_vertices]).T
        pics.append(f'<figure><img id="folded" alt="folded form" src="'
                    f'{_still(p.pattern, Xk, "most folded state of the path", clash_faces)}'
                    f'"><figcaption>The most folded state of the folding path.'
                    f'</figcaption></figure>')
    if pics:
        parts.append("<h2>Target and folded form</h2><div class=pair>" + "".join(pics)
                     + "</div>")
    if crease_pattern is not None:
        dev = (stages.get("develop") or {}).get("result") or {}
        overlap = np.unique(np.concatenate([np.asarray(dev.get("overlapping_pairs") or [],
                                                       dtype=np.int64).ravel(),
                                            np.asarray(dev.get("flipped_faces") or [],
                                                       dtype=np.int64)]))
        X = np.asarray(crease_pattern.vertices_coords)
        W, H = np.ptp(X[:, 0]), np.ptp(X[:, 1])
        parts.append(f"<h2>Crease pattern</h2><p class=muted>{W:.1f} × {H:.1f} mm, drawn "
                     f"to scale (scale bar); seen from the front. The 1:1 files are "
                     f"crease_pattern.pdf, .svg and .dxf.</p>"
                     + crease_pattern_svg(crease_pattern, clash_faces=clash_faces,
                                          marks=marks, overlap_faces=overlap))
    parts.append("<h2>Folding path in 3D</h2>" + _viewer_html(_viewer_data(fold, clash_faces)))
    gif = out.parent / "unfold.gif"
    if gif.is_file() and gif.stat().st_size < 2_500_000:
        parts.append(f'<h2>Unfolding animation</h2><img id="animation" alt="unfolding '
                     f'animation" src="data:image/gif;base64,{_b64(gif.read_bytes())}">')
    charts = _charts(stages.get("design"))
    if charts:
        parts.append("<h2>Solver and fold angles</h2>" + charts)
    parts.append(_fabrication(stages))
    parts.append("<h2>Every figure, by stage</h2><div class=stagefigs>" + "".join(
        f"<section><h3>{n} {_status(s['status'])}</h3>"
        f"{_figure_table(n, s['figures']) if s['figures'] else '<p class=muted>—</p>'}"
        f"</section>" for n, s in stages.items()) + "</div>")
    parts.append('<p class="muted">Files: ' + ", ".join(
        html.escape(f) for f in sorted(set(doc["files"].values()))) + "</p>")
    page = ("<!DOCTYPE html><html lang=en><head><meta charset=utf-8>"
            "<meta name=viewport content='width=device-width,initial-scale=1'>"
            f"<title>rigidfold report: {html.escape(v)}</title><style>{_CSS}</style>"
            f"</head><body><main>{''.join(parts)}</main></body></html>\n")
    write_text_atomic(out, page)


def _fabrication(stages: Mapping[str, Any]) -> str:
    g = stages.get("gcode") or {}
    s = stages.get("simulate") or {}
    f = g.get("figures") or {}
    sf = s.get("figures") or {}
    rows = []
    if f:
        for letter, name in (("M", "mountain creases"), ("V", "valley creases"),
                             ("B", "boundary cut"), ("C", "cuts"), ("relief", "relief holes")):
            L = (f.get("tool_length_mm") or {}).get(letter)
            if L is not None:
                rows.append((f"{name}: tool length [mm]", f"gcode.tool_length_mm.{letter}", L))
        rows += [("relief holes", "gcode.relief_holes", f.get("relief_holes")),
                 ("travel between cuts, ordered [mm]", "gcode.travel_after_mm",
                  f.get("travel_after_mm")),
                 ("estimated machine time [s]", "gcode.estimated_seconds",
                  f.get("estimated_seconds")),
                 ("G-code lines", "gcode.lines", f.get("lines")),
                 ("machine", "gcode.machine", f.get("machine"))]
    if sf:
        rows += [("sheet thickness [mm]", "simulate.thickness_mm", sf.get("thickness_mm")),
                 ("material", "simulate.material", sf.get("material")),
                 ("vertex relief radius [mm]", "simulate.vertex_relief_mm",
                  sf.get("vertex_relief_mm")),
                 ("smallest clearance between panels [mm]", "simulate.smallest_clearance_mm",
                  sf.get("smallest_clearance_mm"))]
    if not rows:
        return ""
    body = "".join(f"<tr><th>{html.escape(t)}</th>{_figure_cell(k, v)}</tr>"
                   for t, k, v in rows)
    return f'<h2>For the fabricator</h2><table id="fabrication">{body}</table>'


def _clash_faces(stages: Mapping[str, Any], fold) -> np.ndarray:
    faces = []
    fc = ((stages.get("fold") or {}).get("figures") or {}).get("first_collision")
    if fc and fc.get("faces"):
        faces.append(np.asarray(fc["faces"], dtype=np.int64).ravel())
    sim = (stages.get("simulate") or {}).get("figures") or {}
    if sim.get("first_clash_faces"):
        faces.append(np.asarray(sim["first_clash_faces"], dtype=np.int64))
    d = (stages.get("design") or {}).get("result") or {}
    pairs = (d.get("intersections") or {}).get("pairs") or []
    if pairs:
        faces.append(np.asarray(pairs, dtype=np.int64).ravel())
    return np.unique(np.concatenate(faces)) if faces else np.empty(0, dtype=np.int64)


def _violation_vertices(stages: Mapping[str, Any], folded) -> np.ndarray:
    d = (stages.get("design") or {}).get("result") or {}
    viol = d.get("violations") or []
    if not viol or folded is None:
        return np.empty(0, dtype=np.int64)
    from ..solve import _item_vertices

    vs = [np.asarray(_item_vertices(folded, v["family"], np.asarray(v.get("items", []))),
                     dtype=np.int64).ravel() for v in viol if v.get("items")]
    return np.unique(np.concatenate(vs)) if vs else np.empty(0, dtype=np.int64)
