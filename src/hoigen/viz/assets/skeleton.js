// Drawing and playing hoigen's data with three.js: the object mesh, the per-sample skeletons, the
// player. Shared by the offline viewer (hoigen.viz.viewer inlines this file into its page) and `hoigen
// serve`'s page (which loads it as a classic script), so that there is one skeleton renderer and one
// player. Plain function declarations, no import/export: each page passes in its THREE module. Data as in
// hoigen.viz.viewer.viewer_data: positions and vertices in millimetres, flat.

// The canvas, lights and background both pages use: -> {renderer, scene}, the canvas in the body.
function hoigenStage(THREE) {
  const renderer = new THREE.WebGLRenderer({antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(window.innerWidth, window.innerHeight);
  document.body.appendChild(renderer.domElement);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0xf2f2f2);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x8a8a8a, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(3, 6, 4);
  scene.add(sun);
  return {renderer, scene};
}

// A sample of viewer_data -> the sample with `pos` (Float32Array, metres) and `T` (frames).
function hoigenSample(s, jointCount) {
  const pos = new Float32Array(s.positions.length);
  for (let i = 0; i < pos.length; i++) pos[i] = s.positions[i] / 1000;
  return {...s, pos, T: pos.length / (3 * jointCount)};
}

// viewer_data's object ({vertices, faces, color}) -> a lit, double-sided mesh.
function hoigenObjectMesh(THREE, object) {
  const geo = new THREE.BufferGeometry();
  const v = new Float32Array(object.vertices.length);
  for (let i = 0; i < v.length; i++) v[i] = object.vertices[i] / 1000;
  geo.setAttribute('position', new THREE.Float32BufferAttribute(v, 3));
  geo.setIndex(object.faces);
  geo.computeVertexNormals();
  return new THREE.Mesh(geo, new THREE.MeshLambertMaterial({color: object.color, side: THREE.DoubleSide}));
}

const hoigenBoneGeometry = new Map();  // one cylinder and one sphere per THREE module, shared by samples
function hoigenGeometries(THREE) {
  if (!hoigenBoneGeometry.has(THREE)) {
    hoigenBoneGeometry.set(THREE, {
      bone: new THREE.CylinderGeometry(1, 1, 1, 10), joint: new THREE.SphereGeometry(1, 12, 8),
    });
  }
  return hoigenBoneGeometry.get(THREE);
}

// Adds to sample `s` (from hoigenSample) `group` (joints and bones), `path` (the root's line on the
// floor) and `pose(f)`, which puts the skeleton in frame f. `joints`/`parents`: viewer_data's names and
// parent indices.
function hoigenSkeleton(THREE, s, joints, parents) {
  const J = joints.length;
  const {bone: boneGeo, joint: jointGeo} = hoigenGeometries(THREE);
  const yAxis = new THREE.Vector3(0, 1, 0);
  const a = new THREE.Vector3(), b = new THREE.Vector3(), dir = new THREE.Vector3();
  s.group = new THREE.Group();
  const mat = new THREE.MeshLambertMaterial({color: s.color});
  s.joints = joints.map((name) => {
    const m = new THREE.Mesh(jointGeo, mat);
    const r = name === 'head' ? 0.09 : 0.03;
    m.scale.set(r, r, r);
    s.group.add(m);
    return m;
  });
  s.bones = parents.map((p) => {
    if (p < 0) return null;
    const m = new THREE.Mesh(boneGeo, mat);
    s.group.add(m);
    return m;
  });
  const path = [];
  for (let t = 0; t < s.T; t++) path.push(s.pos[3 * J * t], 0.004, s.pos[3 * J * t + 2]);
  const pathGeo = new THREE.BufferGeometry();
  pathGeo.setAttribute('position', new THREE.Float32BufferAttribute(path, 3));
  s.path = new THREE.Line(pathGeo, new THREE.LineBasicMaterial({color: s.color}));
  s.pose = (f) => {
    const o = 3 * J * f;
    for (let j = 0; j < J; j++) {
      s.joints[j].position.set(s.pos[o + 3 * j], s.pos[o + 3 * j + 1], s.pos[o + 3 * j + 2]);
      const p = parents[j];
      if (p < 0) continue;
      a.set(s.pos[o + 3 * p], s.pos[o + 3 * p + 1], s.pos[o + 3 * p + 2]);
      b.set(s.pos[o + 3 * j], s.pos[o + 3 * j + 1], s.pos[o + 3 * j + 2]);
      dir.subVectors(b, a);
      const len = dir.length();
      const bone = s.bones[j];
      bone.position.addVectors(a, b).multiplyScalar(0.5);
      bone.scale.set(0.018, Math.max(len, 1e-4), 0.018);
      if (len > 1e-6) bone.quaternion.setFromUnitVectors(yAxis, dir.divideScalar(len));
    }
  };
  return s;
}

// The action label and phase of sample s at frame f, as text ('-' where unlabelled).
function hoigenFrameText(s, f, actions) {
  const label = s.labels[f] >= 0 ? actions[s.labels[f]] : '-';
  for (const [name, [first, last]] of Object.entries(s.phases))
    if (f >= first && f <= last) return `${label} · ${name}`;
  return label;
}

// The player both pages share: the sample selector ("all" or one), the play button (and the space
// bar), the timeline and the time and label boxes, over the samples of hoigenSkeleton.
// ui: {sel, play, scrub, time, labels} (the elements); samples(), actions(): the samples and action
// names shown now. Returns p: p.t (seconds), p.playing, p.fps (the timeline's steps per second),
// p.show() (poses the visible samples at p.t and writes the boxes), p.advance(dt) (plays dt seconds,
// looping), p.visible(), p.onSample (called after the selector changes).
function hoigenPlayer(ui, samples, actions) {
  const p = {t: 0, playing: true, fps: 30, onSample: null};
  p.visible = () => samples().filter((s, i) => ui.sel.value === 'all' || Number(ui.sel.value) === i);
  const duration = () => Math.max(0, ...p.visible().map((s) => (s.T - 1) / s.fps));
  const esc = (x) => { const d = document.createElement('span'); d.textContent = x; return d.innerHTML; };
  p.show = () => {
    const dur = duration();
    ui.scrub.max = String(Math.round(dur * p.fps));
    p.t = Math.min(p.t, dur);
    ui.scrub.value = String(Math.round(p.t * p.fps));
    const shown = p.visible(), lines = [];
    for (const s of samples()) {
      s.group.visible = s.path.visible = shown.includes(s);
      if (!shown.includes(s)) continue;
      const f = Math.min(Math.round(p.t * s.fps), s.T - 1);
      s.pose(f);
      const swatch = `<span class="sw" style="background:${s.color}"></span>`;
      lines.push(`<div>${swatch}${esc(s.name)}: frame ${f}/${s.T - 1} · ` +
        `${esc(hoigenFrameText(s, f, actions()))}</div>`);
    }
    ui.labels.innerHTML = lines.join('');
    ui.time.textContent = samples().length ? `t = ${p.t.toFixed(2)} s / ${dur.toFixed(2)} s` : '';
    ui.play.textContent = p.playing ? 'pause' : 'play';
  };
  p.advance = (dt) => {
    if (!p.playing || !samples().length) return;
    p.t += dt;
    if (p.t > duration()) p.t = 0;
  };
  ui.play.onclick = () => { p.playing = !p.playing; p.show(); };
  ui.sel.onchange = () => { p.show(); if (p.onSample) p.onSample(); };
  ui.scrub.oninput = () => { p.t = Number(ui.scrub.value) / p.fps; p.playing = false; p.show(); };
  window.addEventListener('keydown', (ev) => {  // a focused field or button keeps its own space
    if (ev.code === 'Space' && !['INPUT', 'SELECT', 'BUTTON'].includes(ev.target.tagName)) {
      ev.preventDefault();
      ui.play.onclick();
    }
  });
  return p;
}
