"""A self-contained HTML viewer of generated samples and their object (three.js, offline).

Conventions: right-handed, +Y up, metres, seconds (three.js shares them). The page embeds
everything it needs: the vendored three.js (``assets/three.module.min.js``, r187, MIT), the
drawing code it shares with ``hoigen serve``'s page (``assets/skeleton.js``) and the data as JSON,
joint and vertex positions rounded to millimetres. It needs no network and opens from ``file://``.

What the page offers: play/pause (button or space bar), a timeline scrubber, a sample selector
("all" overlays every sample), an orbit camera (drag, wheel), a floor grid, each sample's root
path on the floor, the skeleton as bones and joints coloured per sample, and per sample its frame,
action label and phase as text. Once the first frame is drawn the page logs one console line,
``hoigen viewer ready: ...``; its errors are logged as ``hoigen viewer: ...`` and shown in a red
box. URL parameters set the start state: ``?t=2.5`` (seconds),
``&paused=1``, ``&sample=0`` (index; default all).
"""

from __future__ import annotations

import html
import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hoigen.data.clips import ACTIONS
from hoigen.data.sequence import MotionSequence
from hoigen.data.skeleton import BODY_JOINTS, BODY_PARENTS, PELVIS
from hoigen.errors import HoigenError
from hoigen.export.files import check_sequence, read_npz
from hoigen.io.atomic import atomic_write

ASSETS = Path(__file__).resolve().parent / "assets"
THREE_JS = ASSETS / "three.module.min.js"
SKELETON_JS = ASSETS / "skeleton.js"  # the drawing code, shared with `hoigen serve`'s page
SAMPLE_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf")
OBJECT_COLOUR = "#c9a46c"

_CSS = """
html, body { margin: 0; height: 100%; overflow: hidden; background: #f2f2f2;
  font: 13px/1.35 system-ui, sans-serif; color: #222; }
#ui { position: absolute; top: 0; left: 0; right: 0; display: flex; gap: 8px; align-items: center;
  padding: 6px 10px; background: rgba(255, 255, 255, 0.85); z-index: 2; }
#ui input[type=range] { flex: 1; accent-color: #555; }
#time { font-variant-numeric: tabular-nums; min-width: 11em; }
#labels { position: absolute; left: 10px; bottom: 10px; background: rgba(255, 255, 255, 0.85);
  padding: 6px 8px; border-radius: 4px; z-index: 2; font-variant-numeric: tabular-nums; }
#labels .sw { display: inline-block; width: 10px; height: 10px; margin-right: 5px; border-radius: 2px; }
#error { display: none; position: absolute; top: 40px; left: 10px; right: 10px; padding: 8px;
  background: #fdd; color: #900; white-space: pre-wrap; z-index: 3; }
canvas { display: block; }
"""

_JS = r"""
const errBox = document.getElementById('error');
function fail(msg) {
  errBox.textContent = 'viewer error: ' + msg;
  errBox.style.display = 'block';
  console.error('hoigen viewer: ' + msg);
}
window.addEventListener('error', (ev) => fail(ev.message));
window.addEventListener('unhandledrejection', (ev) => fail(String(ev.reason)));

const D = JSON.parse(document.getElementById('hoigen-data').textContent);
const blob = new Blob([document.getElementById('three-src').textContent], {type: 'text/javascript'});
const THREE = await import(URL.createObjectURL(blob));

const params = new URLSearchParams(location.search);
const {renderer, scene} = hoigenStage(THREE);

// ---- data
const samples = D.samples.map((s) => hoigenSample(s, D.joints.length));
const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
function grow(arr, scale) {
  for (let i = 0; i < arr.length; i += 3)
    for (let k = 0; k < 3; k++) {
      const v = arr[i + k] * scale;
      lo[k] = Math.min(lo[k], v);
      hi[k] = Math.max(hi[k], v);
    }
}
samples.forEach((s) => grow(s.pos, 1));

// ---- object
if (D.object) {
  grow(D.object.vertices, 0.001);
  scene.add(hoigenObjectMesh(THREE, D.object));
}
const centre = new THREE.Vector3((lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, (lo[2] + hi[2]) / 2);
const extent = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 2.5);
const gridSize = 2 * Math.ceil(Math.max(hi[0] - lo[0], hi[2] - lo[2], 4) / 2 + 1);
const grid = new THREE.GridHelper(gridSize, 2 * gridSize, 0x888888, 0xcfcfcf);
grid.position.set(Math.round(centre.x), 0, Math.round(centre.z));
scene.add(grid);

// ---- skeletons (assets/skeleton.js)
for (const s of samples) {
  hoigenSkeleton(THREE, s, D.joints, D.parents);
  scene.add(s.group, s.path);
}

// ---- camera
const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.01, 500);
camera.position.set(centre.x + 0.55 * extent, centre.y + 0.5 * extent, centre.z + 0.7 * extent);
const controls = new THREE.OrbitControls(camera, renderer.domElement);
controls.target.copy(centre);
controls.update();

// ---- UI (the player: assets/skeleton.js)
const ui = {sel: document.getElementById('sample'), play: document.getElementById('play'),
  scrub: document.getElementById('scrub'), time: document.getElementById('time'),
  labels: document.getElementById('labels')};
samples.forEach((s, i) => ui.sel.add(new Option(s.name, String(i))));
const player = hoigenPlayer(ui, () => samples, () => D.actions);
player.fps = Math.max(...samples.map((s) => s.fps));
player.t = Math.max(0, Number(params.get('t')) || 0);
player.playing = params.get('paused') !== '1';
const chosen = params.get('sample');
if (chosen !== null && Number(chosen) < samples.length) ui.sel.value = chosen;
window.addEventListener('resize', () => {
  camera.aspect = window.innerWidth / window.innerHeight;
  camera.updateProjectionMatrix();
  renderer.setSize(window.innerWidth, window.innerHeight);
});
let last = performance.now();
function tick(now) {
  const dt = Math.min((now - last) / 1000, 0.25);
  last = now;
  if (player.playing) {
    player.advance(dt);
    player.show();
  }
  controls.update();
  renderer.render(scene, camera);
  requestAnimationFrame(tick);
}
player.show();
renderer.render(scene, camera);
requestAnimationFrame(tick);
console.log(`hoigen viewer ready: ${samples.length} samples, three.js r${THREE.REVISION}`);
"""


def _hex(colour: str) -> str:
    return colour if re.fullmatch(r"#[0-9a-fA-F]{6}", colour) else "#888888"


def _mm(values: np.ndarray) -> list[int]:
    """Flat list of integers: the values in millimetres."""
    return np.rint(np.asarray(values, dtype=np.float64) * 1000.0).astype(np.int64).ravel().tolist()


def viewer_data(sequences: Sequence[MotionSequence], mesh=None, names: Sequence[str] | None = None) -> dict:
    """The JSON payload of the page: samples (positions in mm), skeleton, action names, object."""
    names = [f"sample_{i}" for i in range(len(sequences))] if names is None else [str(n) for n in names]
    if len(names) != len(sequences):
        raise ValueError(f"{len(names)} names for {len(sequences)} sequences")
    samples = []
    for i, (seq, name) in enumerate(zip(sequences, names, strict=True)):
        check_sequence(seq)
        if seq.num_frames < 1:
            raise ValueError("every sequence needs at least one frame")
        samples.append(
            {
                "name": name,
                "color": SAMPLE_COLOURS[i % len(SAMPLE_COLOURS)],
                "fps": float(seq.fps),
                "positions": _mm(seq.positions),  # (T * 22 * 3,) mm
                "labels": np.asarray(seq.labels, dtype=np.int64).tolist(),
                "phases": {str(k): [int(a), int(b)] for k, (a, b) in seq.phases.items()},
            }
        )
    data = {
        "joints": list(BODY_JOINTS),
        "parents": np.asarray(BODY_PARENTS).tolist(),
        "root_joint": PELVIS,
        "actions": list(ACTIONS),
        "samples": samples,
        "object": None,
    }
    if mesh is not None and len(mesh.faces):
        data["object"] = object_data(mesh)
    return data


def object_data(mesh) -> dict:
    """The page's object: vertices in millimetres and faces, both flat, and its colour."""
    return {
        "vertices": _mm(mesh.vertices),
        "faces": np.asarray(mesh.faces, dtype=np.int64).ravel().tolist(),
        "color": OBJECT_COLOUR,
    }


def _script_json(data: dict) -> str:
    """JSON safe inside a <script> element (no '<', so no '</script>' or '<!--')."""
    return json.dumps(data, separators=(",", ":")).replace("<", "\\u003c")


def write_viewer(
    path: str | os.PathLike,
    sequences: Sequence[MotionSequence] | MotionSequence,
    mesh=None,
    title: str = "hoigen samples",
    names: Sequence[str] | None = None,
) -> Path:
    """Write one self-contained HTML page that plays the samples over the object, atomically.

    Parameters
    ----------
    path : str or path-like
        Destination ``.html``; its folder must exist.
    sequences : MotionSequence or list of MotionSequence
    mesh : TriangleMesh (or anything with vertices and faces), optional
        The object in world coordinates (metres).
    title : str
        Page title and heading.
    names : list of str, optional
        One per sample; default ``sample_0``, ``sample_1``, ...

    Returns
    -------
    Path
    """
    seqs = [sequences] if isinstance(sequences, MotionSequence) else list(sequences)
    if not seqs:
        raise ValueError("write_viewer needs at least one sequence")
    three, drawing = THREE_JS.read_text(encoding="utf-8"), SKELETON_JS.read_text(encoding="utf-8")
    for asset, text in ((THREE_JS, three), (SKELETON_JS, drawing)):
        if re.search(r"</script|<!--", text, re.IGNORECASE):
            raise RuntimeError(f"{asset} cannot be inlined in a <script> element")
    page = (
        '<!doctype html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(title)}</title>\n<style>{_CSS}</style>\n</head>\n<body>\n"
        f'<div id="ui"><b>{html.escape(title)}</b>'
        '<select id="sample" title="sample"><option value="all">all</option></select>'
        '<button id="play">pause</button>'
        '<input id="scrub" type="range" min="0" max="0" step="1" value="0" title="timeline">'
        '<span id="time"></span></div>\n<div id="labels"></div>\n<div id="error"></div>\n'
        f'<script type="application/json" id="hoigen-data">{_script_json(viewer_data(seqs, mesh, names))}'
        "</script>\n"
        f'<script type="text/plain" id="three-src">{three}</script>\n'
        f'<script type="module">{drawing}\n{_JS}</script>\n</body>\n</html>\n'
    )
    with atomic_write(path, "w") as f:
        f.write(page)
    return Path(path)


def _natural_key(p: Path) -> list:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p.name)]


def view_dir(folder: str | os.PathLike, title: str | None = None) -> Path:
    """Build ``viewer.html`` in ``folder`` from its ``sample_*.npz`` files (natural order) and,
    if present, ``object.obj``. Returns the page's path.

    Raises
    ------
    HoigenError
        No ``sample_*.npz`` in the folder, or one that is not a motion npz.
    """
    import trimesh

    folder = Path(folder)
    # the motions, not the SMPL-X parameters beside them (sample_<k>.smplx.npz)
    files = [p for p in folder.glob("sample_*.npz") if not p.name.endswith(".smplx.npz")]
    files = sorted(files, key=_natural_key)
    if not files:
        raise HoigenError("no sample_*.npz files to view", folder)
    seqs = [read_npz(f) for f in files]
    obj = folder / "object.obj"
    mesh = trimesh.load(obj, force="mesh", process=False) if obj.exists() else None
    return write_viewer(
        folder / "viewer.html", seqs, mesh, title=title or folder.name, names=[f.stem for f in files]
    )
