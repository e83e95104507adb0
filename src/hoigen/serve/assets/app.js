// `hoigen serve`'s page: place one object or several (with walls: a scene), a start and an end on the
// floor, list the tasks (sit or lie on which object, in order), generate, play, download.
// Conventions as the CLI's: +Y up, metres, yaw in degrees about +Y, 0 facing +Z (three.js rotation.y).
// The skeletons are drawn by the viewer's skeleton.js (loaded before this module); every check of the
// inputs is the server's: the page sends the fields as typed and shows the server's one-line message.
import * as THREE from './three.module.min.js';

const $ = (id) => document.getElementById(id);
const errBox = $('error');
function showError(msg) {
  errBox.textContent = msg;
  errBox.style.display = msg ? 'block' : 'none';
}
window.addEventListener('error', (ev) => {
  showError('page error: ' + ev.message);
  console.error(ev.message);
});
window.addEventListener('unhandledrejection', (ev) => {
  showError('page error: ' + String(ev.reason));
  console.error(String(ev.reason));
});

// ---- scene
const {renderer, scene} = hoigenStage(THREE);
scene.add(new THREE.GridHelper(20, 40, 0x888888, 0xcfcfcf));
const camera = new THREE.PerspectiveCamera(45, window.innerWidth / window.innerHeight, 0.01, 500);
camera.position.set(1.2, 5.5, 8.5);
const controls = new THREE.OrbitControls(camera, renderer.domElement);
controls.target.set(1.0, 0.4, 1.5);
controls.update();
const ORBIT = 0, DOLLY = 1, PAN = 2;  // OrbitControls' mouse actions (three's MOUSE)

// ---- the objects (one or several), the selected one on the gizmo
// An object: {group (placed on the floor), mesh, kind (a bundled object's name or an upload's id),
// name (what tasks name; `auto`: follows the kind), scale, text (its placement as shown and sent)}.
const objects = [];
let current = null;
const meshes = new Map();  // kind -> the server's object data ({name, vertices, faces, color})
const gizmo = new THREE.TransformControls(camera, renderer.domElement);
gizmo.addEventListener('dragging-changed', (ev) => { controls.enabled = !ev.value; });
scene.add(gizmo.getHelper());
gizmo.addEventListener('objectChange', () => {
  if (!current) return;
  if (gizmo.mode === 'scale') {  // the floor keeps its shape: uniform scale only, from the handle moved
    const s = current.group.scale;
    const off = (v) => Math.abs(v - current.scale);
    const moved = [s.x, s.y, s.z].reduce((a, b) => (off(b) > off(a) ? b : a));
    current.scale = Math.min(100, Math.max(0.01, Math.abs(moved)));
    s.setScalar(current.scale);
  }
  current.group.position.y = 0;
  writePlacement(current);
});
function setTool(tool) {
  const onObject = ['translate', 'rotate', 'scale'].includes(tool);
  gizmo.enabled = gizmo.getHelper().visible = onObject;
  if (onObject) {
    gizmo.setMode(tool);
    gizmo.showX = gizmo.showZ = tool !== 'rotate';
    gizmo.showY = tool !== 'translate';
  }
  // placing points: the left button clicks the floor, the right one orbits
  controls.mouseButtons = onObject
    ? {LEFT: ORBIT, MIDDLE: DOLLY, RIGHT: PAN}
    : {LEFT: null, MIDDLE: DOLLY, RIGHT: ORBIT};
}
const tool = () => document.querySelector('input[name=tool]:checked').value;
document.querySelectorAll('input[name=tool]').forEach((r) => { r.onchange = () => setTool(r.value); });
setTool('translate');

const fmt = (v) => String(Math.round(v * 100) / 100);
const forward = new THREE.Vector3();
function writePlacement(o) {
  // the yaw from where the object's +Z front points (its Euler angles flip past 90 degrees)
  forward.set(0, 0, 1).applyQuaternion(o.group.quaternion);
  const yaw = (Math.atan2(forward.x, forward.z) * 180) / Math.PI;
  const {x, z} = o.group.position;
  o.text = [x, z, yaw, o.scale].map(fmt).join(', ');
  if (o === current) $('placement').value = o.text;
}
function readNumbers(text) { return text.split(',').map((v) => Number(v)); }
function setPlacement(o, text) {  // as typed: the object moves where the text reads, the server checks it
  o.text = text;
  const [x, z, yaw, scale] = readNumbers(text);
  if ([x, z, yaw].every(Number.isFinite)) {
    o.group.position.set(x, 0, z);
    o.group.rotation.set(0, (yaw * Math.PI) / 180, 0);
  }
  if (Number.isFinite(scale) && scale > 0) { o.scale = scale; o.group.scale.setScalar(scale); }
}
$('placement').onchange = () => { if (current) setPlacement(current, $('placement').value); };

async function api(path, options) {
  const res = await fetch(path, options);
  const body = await res.json().catch(() => ({error: `${res.status} ${res.statusText}`}));
  if (!res.ok) throw new Error(body.error || `${res.status} ${res.statusText}`);
  return body;
}
async function meshOf(kind) {
  if (!meshes.has(kind)) meshes.set(kind, await api(`objects/${encodeURIComponent(kind)}`));
  return meshes.get(kind);
}
function autoName(o) {
  // the kind's name (an upload's file name without its suffix) in the characters a name may have
  const label = (meshes.get(o.kind) || {}).name || o.kind;
  const base = label.replace(/\.[A-Za-z0-9]+$/, '').replace(/[^A-Za-z0-9_.-]/g, '_').slice(0, 56) || 'object';
  const taken = new Set(objects.filter((p) => p !== o).map((p) => p.name));
  for (let i = 1; ; i++) if (!taken.has(i === 1 ? base : `${base}_${i}`)) return i === 1 ? base : `${base}_${i}`;
}
async function setKind(o, kind) {
  const data = await meshOf(kind);
  if (o.mesh) { o.group.remove(o.mesh); o.mesh.geometry.dispose(); }
  o.mesh = hoigenObjectMesh(THREE, data);
  o.mesh.userData.entry = o;
  o.group.add(o.mesh);
  o.kind = kind;
  if (o.auto) o.name = autoName(o);
}
async function addObject(kind, placement, name = '') {
  if (room.data) { clearRoom(); renderTasks(); }
  const o = {group: new THREE.Group(), mesh: null, kind, name, auto: !name, scale: 1, text: ''};
  scene.add(o.group);
  objects.push(o);
  setPlacement(o, placement);
  await setKind(o, kind);
  select(o);
  return o;
}
function dropObject(o) {
  scene.remove(o.group);
  if (o.mesh) o.mesh.geometry.dispose();
  objects.splice(objects.indexOf(o), 1);
  for (let i = tasks.length - 1; i >= 0; i--) if (tasks[i].obj === o) tasks.splice(i, 1);
  if (current === o) {  // the gizmo lets go first: it may not hold what is no longer drawn
    gizmo.detach();
    current = null;
  }
}
function select(o) {
  current = o;
  if (o) {
    gizmo.attach(o.group);
    objectSel.value = o.kind;
    $('placement').value = o.text;
  } else {
    gizmo.detach();
  }
  renderObjects();
  renderTasks();
}
function button(text, title, onclick, disabled = false) {
  const b = document.createElement('button');
  b.textContent = text;
  b.title = title;
  b.disabled = disabled;
  b.onclick = (ev) => { ev.stopPropagation(); onclick(); };
  return b;
}
function renderObjects() {
  const box = $('objects');
  box.textContent = '';
  for (const o of objects) {
    const row = document.createElement('div');
    row.className = 'item object' + (o === current ? ' sel' : '');
    row.onclick = () => select(o);
    const name = document.createElement('input');
    name.type = 'text';
    name.className = 'object-name';
    name.value = o.name;
    name.title = 'its name in the tasks (empty: from the mesh)';
    name.onchange = () => {
      o.auto = name.value.trim() === '';
      o.name = o.auto ? autoName(o) : name.value.trim();
      renderObjects();
      renderTasks();
    };
    const kind = document.createElement('span');
    kind.className = 'kind';
    kind.textContent = (meshes.get(o.kind) || {}).name || o.kind;
    const gone = () => { dropObject(o); select(current || objects[0] || null); };
    row.append(name, kind, button('×', 'remove this object', gone, objects.length === 1));
    box.append(row);
  }
}
const objectSel = $('object');
objectSel.onchange = async () => {
  showError('');
  if (!current) return;
  await setKind(current, objectSel.value);
  select(current);
};
$('add').onchange = async () => {
  const kind = $('add').value;
  $('add').value = '';
  if (!kind) return;
  showError('');
  // beside the others, on the side of larger x; the gizmo or the placement field puts it where it goes
  const x = Math.max(0, ...objects.map((o) => o.group.position.x + 2));
  const z = objects.length ? objects[objects.length - 1].group.position.z : 0;
  await addObject(kind, [x, z, 0, 1].map(fmt).join(', '));
};
async function upload(file) {
  showError('');
  $('status').textContent = `uploading ${file.name} ...`;
  try {
    const data = await api(`objects?name=${encodeURIComponent(file.name)}`, {method: 'POST', body: file});
    meshes.set(data.id, data);
    objectSel.add(new Option(`${data.name} (upload)`, data.id));
    $('add').add(new Option(`${data.name} (upload)`, data.id));
    if (current) await setKind(current, data.id);
    else await addObject(data.id, '0, 0, 0, 1');
    select(current);
    $('status').textContent = `${data.name}: ${data.faces.length / 3} triangles`;
  } catch (e) {
    $('status').textContent = '';
    showError(e.message);
  }
}
$('file').onchange = () => { if ($('file').files.length) upload($('file').files[0]); };
const drop = $('drop');
window.addEventListener('dragover', (ev) => { ev.preventDefault(); drop.style.display = 'flex'; });
window.addEventListener('dragleave', (ev) => { if (ev.target === drop) drop.style.display = 'none'; });
window.addEventListener('drop', (ev) => {
  ev.preventDefault();
  drop.style.display = 'none';
  if (ev.dataTransfer.files.length) (room.checked() ? uploadRoom : upload)(ev.dataTransfer.files[0]);
});

// ---- your room: one mesh, its seats and beds found by the server; a click on one adds a task on it
const ROOM_CUT = 1.4;  // metres: a room is drawn up to this height
const room = {
  data: null,  // POST /rooms's answer: id, name, line, affordances, start, vertices, faces
  mesh: null, marks: new THREE.Group(), tasks: [],  // tasks: 'sit:N' / 'lie:N'
  checked: () => $('room-drop').checked,
};
scene.add(room.marks);
const roomLabels = document.createElement('div');  // the affordances' numbers, over the view
document.body.append(roomLabels);
function showRoomLabels() {
  // each number where its cone is on the screen (CSS pixels), hidden behind the camera
  const r = renderer.domElement.getBoundingClientRect();
  [...roomLabels.children].forEach((label, i) => {
    const p = room.marks.children[i].position.clone().project(camera);
    label.style.display = p.z < 1 ? 'block' : 'none';
    label.style.left = `${r.left + ((p.x + 1) / 2) * r.width + 6}px`;
    label.style.top = `${r.top + ((1 - p.y) / 2) * r.height - 22}px`;
  });
}
function clearRoom() {
  roomLabels.textContent = '';
  if (room.mesh) { scene.remove(room.mesh); room.mesh.geometry.dispose(); room.mesh = null; }
  for (const m of [...room.marks.children]) room.marks.remove(m);
  room.data = null;
  room.tasks.length = 0;
  $('room-info').textContent = '';
  $('affordances').textContent = '';
}
function affordanceMark(a) {
  // a cone at the pelvis goal pointing the way the person faces (lie: head to feet)
  const mat = new THREE.MeshBasicMaterial({color: a.action === 'sit' ? 0x1f77b4 : 0xd62728});
  const cone = new THREE.Mesh(new THREE.ConeGeometry(0.06, 0.22, 12), mat);
  cone.rotation.x = Math.PI / 2;
  const g = new THREE.Group();
  g.add(cone);
  g.position.set(...a.position);
  g.rotation.y = Math.atan2(a.forward[0], a.forward[2]);
  g.userData.affordance = a;
  return g;
}
function renderRoom() {
  const box = $('affordances');
  box.textContent = '';
  for (const a of room.data.affordances) {
    const row = document.createElement('div');
    row.className = 'item affordance';
    const [x, , z] = a.position;
    row.append(`${a.number}. ${a.action} at ${fmt(x)}, ${fmt(z)}${a.backrest ? ' (backrest)' : ''} `,
      button('+ task', `${a.action} here`, () => { room.tasks.push(`${a.action}:${a.number}`); renderRoomTasks(); }));
    box.append(row);
  }
  renderRoomTasks();
}
function renderRoomTasks() {
  const box = $('tasks');
  box.textContent = '';
  room.tasks.forEach((t, i) => {
    const row = document.createElement('div');
    row.className = 'item task';
    row.append(`${i + 1}. ${t} `, button('×', 'remove this task', () => { room.tasks.splice(i, 1); renderRoomTasks(); }));
    box.append(row);
  });
}
async function uploadRoom(file) {
  showError('');
  $('status').textContent = `reading ${file.name} and finding its seats and beds ...`;
  try {
    const data = await api(`rooms?name=${encodeURIComponent(file.name)}`, {method: 'POST', body: file});
    for (const o of [...objects]) dropObject(o);
    tasks.length = 0;
    $('walls-on').checked = false;
    showWalls();
    clearRoom();
    room.data = data;
    room.mesh = hoigenObjectMesh(THREE, data);
    // cut away above ROOM_CUT: the walls and the ceiling would hide the furniture from any view
    renderer.localClippingEnabled = true;
    room.mesh.material.clippingPlanes = [new THREE.Plane(new THREE.Vector3(0, -1, 0), ROOM_CUT)];
    scene.add(room.mesh);
    // the view from above and in front of the room's middle, far enough to take it in
    room.mesh.geometry.computeBoundingBox();
    const box = room.mesh.geometry.boundingBox, mid = box.min.clone().add(box.max).multiplyScalar(0.5);
    const size = Math.max(box.max.x - box.min.x, box.max.z - box.min.z, 2);
    camera.position.set(mid.x, 1.1 * size, mid.z + 0.9 * size);
    controls.target.set(mid.x, 0.3, mid.z);
    controls.update();
    for (const a of data.affordances) {
      room.marks.add(affordanceMark(a));
      const label = document.createElement('div');
      label.className = `room-label ${a.action}`;
      label.textContent = String(a.number);
      roomLabels.append(label);
    }
    room.tasks.push(`${data.affordances[0].action}:${data.affordances[0].number}`);
    $('room-info').textContent = data.line;
    $('start').value = data.start.map(fmt).join(', ');
    $('end-on').checked = false;
    showMarker('start');
    showMarker('end');
    renderRoom();
    $('status').textContent = `${data.name}: ${data.affordances.length} places to sit or lie`;
  } catch (e) {
    $('status').textContent = '';
    showError(e.message);
  }
}
$('room-file').onchange = () => { if ($('room-file').files.length) uploadRoom($('room-file').files[0]); };

// ---- walls: a rectangle of four segments, each drawn as a see-through pane of the walls' height
const WALL_HEIGHT = 2.4;  // hoigen.pipeline.engine.scene's (its walls are 10 cm thick boxes over the segments)
const walls = new THREE.Group();
scene.add(walls);
const wallMaterial = new THREE.MeshLambertMaterial(
  {color: 0x8fa3b8, transparent: true, opacity: 0.22, depthWrite: false, side: THREE.DoubleSide});
const wallEdges = new THREE.LineBasicMaterial({color: 0x5a6b7c});
function wallSegments() {
  if (!$('walls-on').checked) return [];
  const [x0, z0, x1, z1] = readNumbers($('walls').value);
  return [[x0, z0, x1, z0], [x1, z0, x1, z1], [x1, z1, x0, z1], [x0, z1, x0, z0]];
}
function showWalls() {
  for (const m of [...walls.children]) { walls.remove(m); m.geometry.dispose(); }
  for (const [x0, z0, x1, z1] of wallSegments()) {
    if (![x0, z0, x1, z1].every(Number.isFinite)) continue;
    const corners = [x0, 0, z0, x1, 0, z1, x1, WALL_HEIGHT, z1, x0, WALL_HEIGHT, z0];
    const pane = new THREE.BufferGeometry();
    pane.setAttribute('position', new THREE.Float32BufferAttribute(corners, 3));
    pane.setIndex([0, 1, 2, 0, 2, 3]);
    pane.computeVertexNormals();
    const edges = new THREE.BufferGeometry();
    edges.setAttribute('position', new THREE.Float32BufferAttribute(
      [0, 1, 1, 2, 2, 3, 3, 0].flatMap((k) => corners.slice(3 * k, 3 * k + 3)), 3));
    walls.add(new THREE.Mesh(pane, wallMaterial), new THREE.LineSegments(edges, wallEdges));
  }
}
$('walls-on').onchange = $('walls').onchange = showWalls;

// ---- tasks: what to do on which object, in order
const tasks = [];  // {action: 'sit' | 'lie', obj: an entry of objects}
function renderTasks() {
  if (room.data) { renderRoomTasks(); return; }
  const box = $('tasks');
  box.textContent = '';
  tasks.forEach((t, i) => {
    const row = document.createElement('div');
    row.className = 'item task';
    const action = document.createElement('select');
    action.className = 'task-action';
    for (const a of ['sit', 'lie']) action.add(new Option(`${a} on`, a));
    action.value = t.action;
    action.onchange = () => { t.action = action.value; };
    const on = document.createElement('select');
    on.className = 'task-object';
    objects.forEach((o, j) => on.add(new Option(o.name, String(j))));
    on.value = String(objects.indexOf(t.obj));
    on.onchange = () => { t.obj = objects[Number(on.value)]; };
    const move = (d) => { tasks.splice(i + d, 0, tasks.splice(i, 1)[0]); renderTasks(); };
    row.append(`${i + 1}.`, action, on,
      button('↑', 'earlier', () => move(-1), i === 0),
      button('↓', 'later', () => move(1), i === tasks.length - 1),
      button('×', 'remove this task', () => { tasks.splice(i, 1); renderTasks(); }));
    box.append(row);
  });
}
$('add-task').onclick = () => {
  if (room.data) return;  // a room's tasks come from its affordances (+ task, or a click on a cone)
  tasks.push({action: 'sit', obj: current || objects[0]});
  renderTasks();
};

// ---- start and end markers: click the floor, drag for the heading
function marker(color) {
  const g = new THREE.Group();
  const mat = new THREE.MeshBasicMaterial({color, side: THREE.DoubleSide});
  const ring = new THREE.Mesh(new THREE.RingGeometry(0.16, 0.23, 32), mat);
  ring.rotation.x = -Math.PI / 2;
  const arrow = new THREE.Mesh(new THREE.ConeGeometry(0.08, 0.25, 16), mat);
  arrow.rotation.x = Math.PI / 2;  // the cone's +Y tip onto +Z: the marker's heading
  arrow.position.set(0, 0.02, 0.36);
  g.add(ring, arrow);
  scene.add(g);
  return g;
}
const markers = {start: marker(0x2ca02c), end: marker(0xd62728)};
function showMarker(which) {
  const m = markers[which];
  const on = which === 'start' || $('end-on').checked;
  const [x, z, yaw] = readNumbers($(which).value);
  m.visible = on && [x, z, yaw].every(Number.isFinite);
  if (m.visible) { m.position.set(x, 0.01, z); m.rotation.y = (yaw * Math.PI) / 180; }
}
for (const which of ['start', 'end']) $(which).onchange = () => showMarker(which);
$('end-on').onchange = () => showMarker('end');
showMarker('start');
showMarker('end');

const raycaster = new THREE.Raycaster();
const floor = new THREE.Plane(new THREE.Vector3(0, 1, 0), 0);
function aim(ev) {
  const r = renderer.domElement.getBoundingClientRect();
  const ndc = new THREE.Vector2(
    ((ev.clientX - r.left) / r.width) * 2 - 1, -((ev.clientY - r.top) / r.height) * 2 + 1);
  raycaster.setFromCamera(ndc, camera);
}
function floorPoint(ev) {
  aim(ev);
  return raycaster.ray.intersectPlane(floor, new THREE.Vector3());
}
let placing = null, pressed = null;
renderer.domElement.addEventListener('pointerdown', (ev) => {
  pressed = {x: ev.clientX, y: ev.clientY};
  const which = tool();
  if (ev.button !== 0 || (which !== 'start' && which !== 'end')) return;
  const p = floorPoint(ev);
  if (!p) return;
  if (which === 'end') $('end-on').checked = true;
  placing = {which, origin: p, yaw: readNumbers($(which).value)[2]};
  renderer.domElement.setPointerCapture(ev.pointerId);
  setPoint(p, placing.yaw);
});
renderer.domElement.addEventListener('pointerup', (ev) => {
  // a click (no drag) on an object with a gizmo tool selects it; one on the gizmo's handles does not
  const click = pressed && Math.hypot(ev.clientX - pressed.x, ev.clientY - pressed.y) < 4;
  pressed = null;
  if (!click || ev.button !== 0 || !gizmo.enabled || gizmo.axis !== null) return;
  aim(ev);
  if (room.data) {
    const mark = raycaster.intersectObjects(room.marks.children, true)[0];
    if (mark) {
      const a = mark.object.parent.userData.affordance;
      room.tasks.push(`${a.action}:${a.number}`);
      renderRoomTasks();
    }
    return;
  }
  const hit = raycaster.intersectObjects(objects.map((o) => o.mesh).filter(Boolean))[0];
  if (hit && hit.object.userData.entry !== current) select(hit.object.userData.entry);
});
renderer.domElement.addEventListener('pointermove', (ev) => {
  if (!placing) return;
  const p = floorPoint(ev);
  if (!p) return;
  const dx = p.x - placing.origin.x, dz = p.z - placing.origin.z;
  if (Math.hypot(dx, dz) > 0.1) {
    placing.yaw = (Math.atan2(dx, dz) * 180) / Math.PI;
    placing.dragged = true;
  }
  setPoint(placing.origin, placing.yaw);
});
renderer.domElement.addEventListener('pointerup', () => {
  if (placing && !placing.dragged && placing.which === 'start') {
    // a plain click: the person starts facing the first task's object
    const o = ((tasks[0] && tasks[0].obj) || current || objects[0]).group.position;
    setPoint(placing.origin, (Math.atan2(o.x - placing.origin.x, o.z - placing.origin.z) * 180) / Math.PI);
  }
  placing = null;
});
function setPoint(p, yaw) {
  $(placing.which).value = [p.x, p.z, Number.isFinite(yaw) ? yaw : 0].map(fmt).join(', ');
  showMarker(placing.which);
}

// ---- generation
let samples = [];
let resultId = null, firstFrame = null;
let actions = [];
const sel = $('sample');
// the player (the viewer's too: skeleton.js)
const ui = {sel, play: $('play'), scrub: $('scrub'), time: $('time'), labels: $('labels')};
const player = hoigenPlayer(ui, () => samples, () => actions);
function numberField(id) { const v = $(id).value.trim(); return v === '' ? null : Number(v); }
function request() {
  const body = {
    start: $('start').value,
    end: $('end-on').checked ? $('end').value : 'none',
    samples: numberField('samples'),
    seed: numberField('seed'),
    steps: numberField('steps'),
    hold_seconds: numberField('hold'),
  };
  if (room.data) return {room: room.data.id, tasks: [...room.tasks], ...body};
  const wallList = wallSegments();
  if (objects.length === 1 && tasks.length === 1 && tasks[0].obj === objects[0] && !wallList.length) {
    // one object, one task: the single-object request, as hoigen generate --object makes it
    return {object: objects[0].kind, placement: objects[0].text, action: tasks[0].action, ...body};
  }
  const placed = objects.map((o) => ({name: o.name, object: o.kind, placement: readNumbers(o.text)}));
  return {
    scene: {objects: placed, walls: wallList},
    tasks: tasks.map((t) => `${t.action}:${t.obj.name}`),
    ...body,
  };
}
$('generate').onclick = async () => {
  showError('');
  const body = request();
  const t0 = performance.now();
  $('generate').disabled = true;
  $('status').textContent = 'generating ...';
  try {
    const headers = {'Content-Type': 'application/json'};
    const r = await api('generate', {method: 'POST', headers, body: JSON.stringify(body)});
    showResult(r);
    firstFrame = {t0, r};  // the next drawn frame reports the time from the click
  } catch (e) {
    $('status').textContent = '';
    showError(e.message);
  } finally {
    $('generate').disabled = false;
  }
};
function showResult(r) {
  for (const s of samples) scene.remove(s.group, s.path);
  samples = r.samples.map((s) =>
    hoigenSkeleton(THREE, hoigenSample(s, r.joints.length), r.joints, r.parents));
  for (const s of samples) scene.add(s.group, s.path);
  actions = r.actions;
  player.fps = Math.max(...samples.map((s) => s.fps));
  while (sel.options.length > 1) sel.remove(1);
  samples.forEach((s, i) => sel.add(new Option(s.name, String(i))));
  sel.value = 'all';
  resultId = r.id;
  player.t = 0;
  player.playing = true;
  $('downloads').textContent = 'writing the files ...';
  api(`results/${r.id}`).then((m) => { if (m.id === resultId) showDownloads(m); })
    .catch((e) => { $('downloads').textContent = e.message; });
}
let manifest = null;
function showDownloads(m) {
  manifest = m;
  const box = $('downloads');
  box.textContent = '';
  box.className = '';
  const link = (name, text) => {
    const a = document.createElement('a');
    a.href = m.files[name];
    a.textContent = text;
    a.download = '';
    return a;
  };
  player.visible().forEach((s) => {
    const row = document.createElement('div');
    row.append(`${s.name}: `);
    for (const [ext, text] of [['bvh', 'BVH'], ['glb', 'GLB'], ['npz', 'npz'], ['smplx.npz', 'SMPL-X']])
      if (m.files[`${s.name}.${ext}`]) row.append(link(`${s.name}.${ext}`, text));
    box.append(row);
  });
  const all = document.createElement('div');
  all.append(link('all.zip', 'all samples (zip)'));
  box.append(all);
}

// ---- playback
player.onSample = () => { if (manifest) showDownloads(manifest); };
function fitView() {
  // the scene's centre in the middle of what the panel leaves visible
  const w = window.innerWidth, h = window.innerHeight;
  camera.aspect = w / h;
  camera.setViewOffset(w, h, -$('panel').offsetWidth / 2, 0, w, h);
  renderer.setSize(w, h);
}
window.addEventListener('resize', fitView);
fitView();
let last = performance.now();
function tick(now) {
  const dt = Math.min((now - last) / 1000, 0.25);
  last = now;
  player.advance(dt);
  player.show();
  controls.update();
  renderer.render(scene, camera);
  if (room.data) showRoomLabels();
  if (firstFrame) {
    const {t0, r} = firstFrame;
    const ms = performance.now() - t0;
    const done = r.tasks.length > 1 ? `${r.tasks.length} tasks · ` : '';
    $('status').textContent = `${done}${r.samples.length} × ${Math.max(...r.frames)} frames` +
      ` · generated in ${r.seconds.total.toFixed(2)} s` +
      ` · first frame ${(ms / 1000).toFixed(2)} s after Generate`;
    console.log(`hoigen serve: first frame ${ms.toFixed(0)} ms after Generate, ${r.samples.length} samples`);
    firstFrame = null;
  }
  requestAnimationFrame(tick);
}

// ---- the bundled room: its objects, walls, tasks, start and end in place of what is there
$('room').onclick = async () => {
  showError('');
  const room = await api('scenes/room');
  for (const o of [...objects]) dropObject(o);
  for (const o of room.objects) await addObject(o.object, o.placement.map(fmt).join(', '), o.name);
  const xs = room.walls.flatMap((w) => [w[0], w[2]]), zs = room.walls.flatMap((w) => [w[1], w[3]]);
  $('walls-on').checked = room.walls.length > 0;  // the room's walls are a rectangle: its corners
  if (room.walls.length) {
    $('walls').value = [Math.min(...xs), Math.min(...zs), Math.max(...xs), Math.max(...zs)].map(fmt).join(', ');
  }
  showWalls();
  tasks.length = 0;
  for (const task of room.tasks) {
    const [action, name] = typeof task === 'string' ? task.split(':') : [task.action, task.object];
    tasks.push({action, obj: objects.find((o) => o.name === name)});
  }
  $('start').value = room.start.map(fmt).join(', ');
  $('end-on').checked = room.end !== null;
  if (room.end) $('end').value = room.end.map(fmt).join(', ');
  showMarker('start');
  showMarker('end');
  select(tasks.length ? tasks[0].obj : objects[0]);
  camera.position.set(0.4, 8, 7.8);
  controls.target.set(0, 0.3, 0.2);
  controls.update();
};

// for the browser test and the console: the objects placed, where one is on the screen (the middle
// of its box, in CSS pixels), and hiding one (it was drawn if the view changes)
window.hoigenPage = {
  objects: () => objects.map((o) => ({name: o.name, kind: o.kind, placement: o.text})),
  screen: (name) => {
    const o = objects.find((p) => p.name === name);
    o.mesh.geometry.computeBoundingBox();
    const box = o.mesh.geometry.boundingBox;
    const c = box.min.clone().add(box.max).multiplyScalar(0.5).applyMatrix4(o.mesh.matrixWorld).project(camera);
    const r = renderer.domElement.getBoundingClientRect();
    return {x: r.left + ((c.x + 1) / 2) * r.width, y: r.top + ((1 - c.y) / 2) * r.height};
  },
  setVisible: (name, on) => { for (const o of objects) if (o.name === name) o.group.visible = on; },
};

// ---- start: the bundled objects; the first one placed, with the task to sit on it
const info = await api('info');
for (const name of info.objects) {
  objectSel.add(new Option(name, name));
  $('add').add(new Option(name, name));
}
$('samples').max = String(info.limits.samples);
$('steps').max = String(info.limits.steps);
await addObject(info.objects[0], '0, 0, 0, 1');
tasks.push({action: 'sit', obj: objects[0]});
renderTasks();
requestAnimationFrame(tick);
console.log(`hoigen serve ready: ${info.objects.length} bundled objects, three.js r${THREE.REVISION}`);
