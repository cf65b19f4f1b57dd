// animtool view: the page's module. three.js samples the clips (AnimationMixer, as a player
// does); animtool supplies the node list, key times and, for two files, the diff set-up
// (measurement times and shell distance of `animtool diff`) in #animtool-data.
//
// Test hook: window.animtool = { ready, error, clips, pose(clip, t, file), diff(clip),
// curves(node), setClip(name), setTime(t), state() }. pose() returns { <glTF node index>: [x, y, z] }, world
// positions in the file's own frame (scene units); diff() returns B's worst joint error against
// A over the clip, measured like animtool diff (virtual vertices at the shell distance on each
// node's local axes, A's pose fixing where they sit).
import * as THREE from 'three';
import { GLTFLoader } from 'three/addons/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/addons/controls/OrbitControls.js';
import { MeshoptDecoder } from 'three/addons/libs/meshopt_decoder.module.js';

const DATA = JSON.parse(document.getElementById('animtool-data').textContent);
const PAIR = DATA.pair;
const $ = (id) => document.getElementById(id);
const hook = { ready: false, error: null };
window.animtool = hook;

const CURVE_SAMPLES = 240;
const LINE_COLOURS = [0xdddddd, 0xffa040];
const AXIS_COLOURS = ['#ff5555', '#55dd55', '#5599ff'];
const FILE_TAGS = ['A', 'B'];

function showStatus(text) { $('status').textContent = text; }

async function modelBuffer(i) {
  const f = DATA.files[i];
  if (f.url) {
    const response = await fetch(f.url);
    if (!response.ok) throw new Error(`${f.label}: HTTP ${response.status}`);
    return await response.arrayBuffer();
  }
  const el = document.querySelector(`script[data-file="${i}"]`);
  return window.animtoolBytes(el.textContent).buffer;
}

// 1x1 transparent PNG: what an external image (not embedded, so not named on the command line)
// is replaced with; the page fetches nothing but the files it was given.
const BLANK_PNG = 'data:image/png;base64,iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNkYPhfDwAChwGA60e6kgAAAABJRU5ErkJggg==';

async function parseModel(buffer, label) {
  await MeshoptDecoder.ready;
  const manager = new THREE.LoadingManager();
  manager.setURLModifier((url) => {
    if (/^(data|blob):/.test(url)) return url;
    console.warn(`animtool view: ${label}: external resource ${url} not loaded (not embedded)`);
    return BLANK_PNG;
  });
  const loader = new GLTFLoader(manager);
  loader.setMeshoptDecoder(MeshoptDecoder);
  return await loader.parseAsync(buffer, '');
}

// ------------------------------------------------------------------------------ one model
class Model {
  constructor(gltf, info, index) {
    this.gltf = gltf;
    this.info = info;
    this.index = index;
    this.root = new THREE.Group();
    this.root.add(gltf.scene);
    this.rootInverse = new THREE.Matrix4();
    this.mixer = new THREE.AnimationMixer(gltf.scene);
    this.clips = new Map(gltf.animations.map((c) => [c.name, c]));
    this.byNode = new Map();
    gltf.scene.traverse((o) => {
      const a = gltf.parser.associations.get(o);
      if (a && a.nodes !== undefined && !this.byNode.has(a.nodes)) this.byNode.set(a.nodes, o);
    });
    this.meshes = [];
    gltf.scene.traverse((o) => { if (o.isMesh) this.meshes.push(o); });
    this.action = null;
    this.clipName = null;
    this.buildOverlay();
  }

  buildOverlay() {
    const present = this.info.nodes.filter((n) => this.byNode.has(n.node));
    this.joints = present.filter((n) => n.joint).map((n) => n.node);
    const jointSet = new Set(this.joints);
    const parentOf = new Map(this.info.nodes.map((n) => [n.node, n.parent]));
    this.segments = [];
    for (const j of this.joints) {
      let p = parentOf.get(j);
      while (p !== undefined && p >= 0 && !jointSet.has(p)) p = parentOf.get(p);
      if (p !== undefined && p >= 0) this.segments.push([p, j]);
    }
    const lineGeometry = new THREE.BufferGeometry();
    lineGeometry.setAttribute('position',
      new THREE.BufferAttribute(new Float32Array(this.segments.length * 6), 3));
    this.lines = new THREE.LineSegments(lineGeometry, new THREE.LineBasicMaterial({
      color: LINE_COLOURS[this.index], depthTest: false, transparent: true, opacity: 0.9 }));
    this.lines.renderOrder = 10;
    this.lines.frustumCulled = false;
    const pointGeometry = new THREE.BufferGeometry();
    pointGeometry.setAttribute('position',
      new THREE.BufferAttribute(new Float32Array(this.joints.length * 3), 3));
    const colours = new Float32Array(this.joints.length * 3).fill(1);
    pointGeometry.setAttribute('color', new THREE.BufferAttribute(colours, 3));
    this.points = new THREE.Points(pointGeometry, new THREE.PointsMaterial({
      size: 7, sizeAttenuation: false, vertexColors: true, depthTest: false }));
    this.points.renderOrder = 11;
    this.points.frustumCulled = false;
    this.overlay = new THREE.Group();
    this.overlay.add(this.lines, this.points);
  }

  setClip(name) {
    if (name === this.clipName) return;
    if (this.action) this.action.stop();
    this.action = null;
    this.clipName = name;
    const clip = this.clips.get(name);
    if (clip) {
      const action = this.mixer.clipAction(clip);
      action.setLoop(THREE.LoopOnce, 1);
      action.clampWhenFinished = true;
      action.play();
      this.action = action;
    }
    this.mixer.update(0);
  }

  // Pose the model at clip time t (seconds; clamped to the clip as glTF does).
  setTime(t) {
    if (this.action) {
      this.action.enabled = true;
      this.action.paused = false;
      this.action.time = t;
      this.mixer.update(0);
    }
    this.root.updateMatrixWorld(true);
    this.rootInverse.copy(this.root.matrixWorld).invert();
  }

  // World matrix of glTF node `node` in the file's frame, into `out`; false if absent.
  world(node, out) {
    const o = this.byNode.get(node);
    if (!o) return false;
    out.multiplyMatrices(this.rootInverse, o.matrixWorld);
    return true;
  }

  updateOverlay(colourOf) {
    const pos = new THREE.Vector3();
    const lp = this.lines.geometry.attributes.position;
    this.segments.forEach(([a, b], i) => {
      pos.setFromMatrixPosition(this.byNode.get(a).matrixWorld);
      lp.setXYZ(2 * i, pos.x, pos.y, pos.z);
      pos.setFromMatrixPosition(this.byNode.get(b).matrixWorld);
      lp.setXYZ(2 * i + 1, pos.x, pos.y, pos.z);
    });
    lp.needsUpdate = true;
    const pp = this.points.geometry.attributes.position;
    const pc = this.points.geometry.attributes.color;
    this.joints.forEach((node, i) => {
      pos.setFromMatrixPosition(this.byNode.get(node).matrixWorld);
      pp.setXYZ(i, pos.x, pos.y, pos.z);
      const c = colourOf(node, this.index);
      pc.setXYZ(i, c[0], c[1], c[2]);
    });
    pp.needsUpdate = true;
    pc.needsUpdate = true;
  }
}

// ------------------------------------------------------------------------------ the error
// animtool.metrics shell error of candidate matrix mb against reference ma: per local axis k a
// vertex at `shell` world units from the joint in the reference, the same local offset in the
// candidate; the max distance over the three vertices.
function shellError(ma, mb, shell) {
  const ea = ma.elements;
  const eb = mb.elements;
  let worst = 0;
  for (let k = 0; k < 3; k++) {
    const ax = ea[4 * k], ay = ea[4 * k + 1], az = ea[4 * k + 2];
    const length = Math.hypot(ax, ay, az);
    const s = length > 1e-12 ? shell / length : shell;
    const dx = (eb[12] - ea[12]) + (eb[4 * k] - ax) * s;
    const dy = (eb[13] - ea[13]) + (eb[4 * k + 1] - ay) * s;
    const dz = (eb[14] - ea[14]) + (eb[4 * k + 2] - az) * s;
    worst = Math.max(worst, Math.hypot(dx, dy, dz));
  }
  return worst;
}

const _ma = new THREE.Matrix4();
const _mb = new THREE.Matrix4();

// ------------------------------------------------------------------------------ the page
const state = { clip: null, time: 0, playing: false, speed: 1, loop: true, bone: null,
  layout: 'overlay', start: 0, end: 0 };
let models = [];
let renderer, scene, camera, controls, frame;
let needsRender = true; // draw only when something changed: software WebGL is costly
const diffCache = new Map();
let curveCache = null;
const nameOf = new Map();

function clipInfo(fileIndex, name) {
  return DATA.files[fileIndex].clips.find((c) => c.name === name) || null;
}

function pairNodes() {
  return PAIR.nodeMap.filter(([a, b]) => b >= 0 && models[0].byNode.has(a)
    && models[1].byNode.has(b));
}

// B's error against A at every measurement time of the clip (animtool diff's times).
function computeDiff(name) {
  if (diffCache.has(name)) return diffCache.get(name);
  const entry = PAIR.clips[name];
  if (!entry) return null;
  const [A, B] = models;
  const pairs = pairNodes();
  const bones = pairs.map(([a]) => ({ node: a, name: nameOf.get(a), max: 0, time: 0 }));
  const perTime = new Float64Array(entry.times.length);
  A.setClip(name);
  B.setClip(name);
  entry.times.forEach((t, ti) => {
    A.setTime(t);
    B.setTime(t);
    let worstHere = 0;
    pairs.forEach(([a, b], i) => {
      A.world(a, _ma);
      B.world(b, _mb);
      const e = shellError(_ma, _mb, PAIR.shell);
      if (e > bones[i].max) { bones[i].max = e; bones[i].time = t; }
      if (e > worstHere) worstHere = e;
    });
    perTime[ti] = worstHere;
  });
  const sorted = bones.slice().sort((x, y) => y.max - x.max);
  const worst = sorted[0] && sorted[0].max > 0 ? sorted[0] : null;
  const result = { clip: name, max: worst ? worst.max : 0, bone: worst ? worst.name : null,
    node: worst ? worst.node : null, time: worst ? worst.time : 0,
    rigHeight: PAIR.rigHeight, shell: PAIR.shell, times: entry.times, perTime,
    bones: sorted.map((b) => ({ name: b.name, node: b.node, max: b.max, time: b.time })) };
  diffCache.set(name, result);
  poseAll();
  return result;
}

function liveErrors() {
  const errors = new Map();
  if (!PAIR || models.length < 2) return errors;
  for (const [a, b] of pairNodes()) {
    models[0].world(a, _ma);
    models[1].world(b, _mb);
    const e = shellError(_ma, _mb, PAIR.shell);
    errors.set(`0:${a}`, e);
    errors.set(`1:${b}`, e);
  }
  return errors;
}

function errorColour(e, scale) {
  const u = scale > 0 ? Math.min(1, e / scale) : 0;
  // green -> yellow -> red
  return u < 0.5 ? [0.2 + 1.6 * u, 0.9, 0.25] : [1.0, 0.9 - 1.6 * (u - 0.5), 0.25];
}

function poseAll() {
  for (const m of models) {
    m.setClip(state.clip);
    m.setTime(state.time);
  }
  let colourOf = () => [1, 1, 1];
  if (PAIR && models.length === 2) {
    const errors = liveErrors();
    const d = diffCache.get(state.clip);
    const scale = d ? d.max : 0;
    colourOf = (node, file) => errorColour(errors.get(`${file}:${node}`) || 0, scale);
  }
  for (const m of models) m.updateOverlay(colourOf);
  needsRender = true;
}

function setLayout(layout) {
  state.layout = layout;
  if (models.length === 2) {
    const box = new THREE.Box3().setFromObject(models[0].gltf.scene);
    const width = Math.max(box.max.x - box.min.x, DATA.files[0].rigHeight * 0.6);
    models[1].root.position.set(layout === 'side' ? width * 1.3 : 0, 0, 0);
  }
  poseAll();
  frameCamera('front');
}

// The box the joints sweep over the clip (all files, as laid out), padded for the mesh.
function clipBox() {
  const box = new THREE.Box3();
  const v = new THREE.Vector3();
  const steps = 16;
  for (const m of models) {
    m.setClip(state.clip);
    for (let k = 0; k <= steps; k++) {
      m.setTime(state.start + (state.end - state.start) * k / steps);
      for (const node of m.joints) box.expandByPoint(v.setFromMatrixPosition(m.byNode.get(node).matrixWorld));
    }
  }
  poseAll();
  for (const m of models) box.expandByObject(m.root);
  if (!box.isEmpty()) box.expandByScalar(0.08 * DATA.files[0].rigHeight);
  return box;
}

function frameCamera(view) {
  const box = clipBox();
  if (box.isEmpty()) box.set(new THREE.Vector3(-1, 0, -1), new THREE.Vector3(1, 2, 1));
  const centre = box.getCenter(new THREE.Vector3());
  const size = Math.max(...box.getSize(new THREE.Vector3()).toArray(), 1e-6);
  const d = size * 1.5;
  const offsets = { front: [0, 0, d], side: [d, 0, 0], top: [0, d, d * 1e-4] };
  const o = offsets[view] || offsets.front;
  camera.near = size / 1000;
  camera.far = size * 100;
  camera.position.set(centre.x + o[0], centre.y + o[1], centre.z + o[2]);
  camera.updateProjectionMatrix();
  controls.target.copy(centre);
  controls.update();
  frame = { centre, size };
  needsRender = true;
}

function fillPanel() {
  $('files').innerHTML = '';
  DATA.files.forEach((f, i) => {
    const div = document.createElement('div');
    div.textContent = `${DATA.files.length > 1 ? FILE_TAGS[i] + ': ' : ''}${f.label}`;
    div.title = f.label;
    div.style.color = '#' + LINE_COLOURS[i].toString(16).padStart(6, '0');
    $('files').appendChild(div);
  });
  const select = $('clip');
  for (const c of DATA.files[0].clips) {
    const option = document.createElement('option');
    option.value = c.name;
    option.textContent = `${c.name}  (${(c.end - c.start).toFixed(2)} s, ${c.keys.length} keys)`;
    select.appendChild(option);
  }
  const bone = $('bone');
  for (const n of DATA.files[0].nodes) {
    if (!models[0].byNode.has(n.node)) continue;
    const option = document.createElement('option');
    option.value = String(n.node);
    option.textContent = n.name;
    bone.appendChild(option);
  }
  if (PAIR) $('diff').hidden = false;
}

function setClip(name) {
  const info = clipInfo(0, name);
  state.clip = name;
  state.start = info ? info.start : 0;
  state.end = info ? info.end : 0;
  state.time = state.start;
  $('clip').value = name;
  const slider = $('time');
  slider.min = String(state.start);
  slider.max = String(Math.max(state.end, state.start + 1e-6));
  curveCache = null;
  if (PAIR && PAIR.clips[name]) {
    const d = computeDiff(name);
    showDiff(d);
    if (d.node !== null) selectBone(d.node);
  } else if (PAIR) {
    $('worst').textContent = `clip ${name} is not in ${DATA.files[1].label}`;
    $('worst-bones').innerHTML = '';
  }
  drawKeys();
  setTime(state.start);
  if (frame) frameCamera('front');
}

function showDiff(d) {
  const h = d.rigHeight;
  const pct = (e) => (100 * e / h).toPrecision(3);
  $('worst').textContent = d.bone === null ? 'no difference'
    : `worst: ${d.bone}, ${d.max.toPrecision(4)} (${pct(d.max)}% of rig height) at ${d.time.toFixed(3)} s`;
  const list = $('worst-bones');
  list.innerHTML = '';
  for (const b of d.bones.slice(0, 5)) {
    if (b.max <= 0) break;
    const li = document.createElement('li');
    li.textContent = `${b.name}: ${b.max.toPrecision(3)} at ${b.time.toFixed(3)} s`;
    list.appendChild(li);
  }
  $('legend').innerHTML = '';
  const legend = document.createElement('canvas');
  legend.width = 220;
  legend.height = 26;
  const g = legend.getContext('2d');
  for (let x = 0; x < 220; x++) {
    const c = errorColour(x / 219, 1).map((v) => Math.round(255 * Math.min(1, v)));
    g.fillStyle = `rgb(${c[0]},${c[1]},${c[2]})`;
    g.fillRect(x, 0, 1, 10);
  }
  g.fillStyle = '#ccc';
  g.font = '10px sans-serif';
  g.fillText('0', 0, 22);
  const top = `${d.max.toPrecision(3)} (clip worst)`;
  g.fillText(top, 220 - g.measureText(top).width, 22);
  $('legend').appendChild(legend);
}

function selectBone(node) {
  state.bone = node;
  $('bone').value = String(node);
  curveCache = null;
}

function setTime(t) {
  state.time = Math.min(Math.max(t, state.start), state.end);
  $('time').value = String(state.time);
  $('time-text').textContent = `${state.time.toFixed(3)} s`;
  poseAll();
  drawCurves();
}

function drawKeys() {
  const canvas = $('keys');
  canvas.width = canvas.clientWidth || 600;
  const g = canvas.getContext('2d');
  g.clearRect(0, 0, canvas.width, canvas.height);
  const span = Math.max(state.end - state.start, 1e-9);
  const inset = 8; // the range input's thumb radius
  const w = canvas.width - 2 * inset;
  DATA.files.forEach((f, i) => {
    const info = clipInfo(i, state.clip);
    if (!info) return;
    g.fillStyle = i === 0 ? '#cccccc' : '#ffa040';
    const y = DATA.files.length > 1 ? i * 7 : 0;
    const h = DATA.files.length > 1 ? 7 : 14;
    for (const k of info.keys) {
      g.fillRect(inset + Math.round(((k - state.start) / span) * w), y, 1, h);
    }
  });
}

// Local rotation (XYZ Euler angles, degrees, unwrapped) and translation of the selected bone
// over the clip, for each file.
function curveData() {
  if (curveCache) return curveCache;
  const node = state.bone;
  const times = [];
  for (let i = 0; i < CURVE_SAMPLES; i++) {
    times.push(state.start + (state.end - state.start) * i / (CURVE_SAMPLES - 1));
  }
  const series = models.map((m, fi) => {
    let target = node;
    if (fi === 1 && PAIR) {
      const pair = PAIR.nodeMap.find(([a]) => a === node);
      target = pair ? pair[1] : -1;
    }
    const o = m.byNode.get(target);
    if (!o) return null;
    const rot = [[], [], []];
    const pos = [[], [], []];
    const euler = new THREE.Euler();
    for (const t of times) {
      m.setClip(state.clip);
      m.setTime(t);
      euler.setFromQuaternion(o.quaternion, 'XYZ');
      [euler.x, euler.y, euler.z].forEach((v, k) => {
        let deg = THREE.MathUtils.radToDeg(v);
        const prev = rot[k].length ? rot[k][rot[k].length - 1] : deg;
        deg += 360 * Math.round((prev - deg) / 360);
        rot[k].push(deg);
      });
      [o.position.x, o.position.y, o.position.z].forEach((v, k) => pos[k].push(v));
    }
    return { rot, pos };
  });
  poseAll();
  curveCache = { times, series, node };
  return curveCache;
}

function drawCurves() {
  const canvas = $('curves');
  canvas.width = canvas.clientWidth || 800;
  const g = canvas.getContext('2d');
  g.fillStyle = '#1d1f23';
  g.fillRect(0, 0, canvas.width, canvas.height);
  if (state.bone === null || !models.length) return;
  const data = curveData();
  const half = canvas.width / 2;
  const panels = [['rotation (deg, XYZ Euler)', 'rot', 0], ['translation (scene units)', 'pos', half]];
  for (const [title, key, x0] of panels) {
    const left = x0 + 46, right = x0 + half - 10, top = 22, bottom = canvas.height - 20;
    let lo = Infinity, hi = -Infinity;
    for (const s of data.series) {
      if (!s) continue;
      for (const axis of s[key]) for (const v of axis) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    }
    if (!isFinite(lo)) continue;
    if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
    const pad = (hi - lo) * 0.05;
    lo -= pad; hi += pad;
    const span = Math.max(state.end - state.start, 1e-9);
    const X = (t) => left + ((t - state.start) / span) * (right - left);
    const Y = (v) => bottom - ((v - lo) / (hi - lo)) * (bottom - top);
    g.strokeStyle = '#444';
    g.strokeRect(left, top, right - left, bottom - top);
    g.fillStyle = '#bbb';
    g.font = '11px sans-serif';
    g.fillText(`${nameOf.get(data.node) || ''}: ${title}`, left, 14);
    g.fillText(hi.toPrecision(3), x0 + 2, top + 8);
    g.fillText(lo.toPrecision(3), x0 + 2, bottom);
    data.series.forEach((s, fi) => {
      if (!s) return;
      g.setLineDash(fi === 0 ? [] : [5, 3]);
      s[key].forEach((axis, k) => {
        g.strokeStyle = AXIS_COLOURS[k];
        g.lineWidth = fi === 0 ? 1.5 : 1.2;
        g.beginPath();
        axis.forEach((v, i) => {
          if (i === 0) g.moveTo(X(data.times[i]), Y(v)); else g.lineTo(X(data.times[i]), Y(v));
        });
        g.stroke();
      });
    });
    g.setLineDash([]);
    g.strokeStyle = '#fff';
    g.beginPath();
    g.moveTo(X(state.time), top);
    g.lineTo(X(state.time), bottom);
    g.stroke();
    const legend = DATA.files.length > 1 ? 'x y z; A solid, B dashed' : 'x y z';
    g.fillStyle = '#999';
    g.fillText(legend, right - g.measureText(legend).width, 14);
  }
}

function resize() {
  const view = $('view');
  const w = Math.max(view.clientWidth, 1), h = Math.max(view.clientHeight, 1);
  renderer.setSize(w, h, false);
  camera.aspect = w / h;
  camera.updateProjectionMatrix();
  needsRender = true;
  drawKeys();
  drawCurves();
}

function bindControls() {
  $('clip').addEventListener('change', (e) => setClip(e.target.value));
  $('time').addEventListener('input', (e) => { state.playing = false; updatePlay(); setTime(+e.target.value); });
  $('play').addEventListener('click', () => {
    if (!state.playing && state.time >= state.end) setTime(state.start);
    state.playing = !state.playing;
    updatePlay();
  });
  $('speed').addEventListener('change', (e) => { state.speed = +e.target.value; });
  $('loop').addEventListener('change', (e) => { state.loop = e.target.checked; });
  $('bone').addEventListener('change', (e) => { selectBone(+e.target.value); drawCurves(); });
  $('layout').addEventListener('change', (e) => setLayout(e.target.value));
  $('goto-worst').addEventListener('click', () => {
    const d = diffCache.get(state.clip);
    if (d && d.node !== null) { selectBone(d.node); setTime(d.time); }
  });
  $('show-mesh').addEventListener('change', (e) => {
    for (const m of models) for (const mesh of m.meshes) mesh.visible = e.target.checked;
    needsRender = true;
  });
  $('show-skeleton').addEventListener('change', (e) => {
    for (const m of models) m.overlay.visible = e.target.checked;
    needsRender = true;
  });
  for (const b of document.querySelectorAll('[data-cam]')) {
    b.addEventListener('click', () => frameCamera(b.dataset.cam));
  }
  new ResizeObserver(resize).observe($('view'));
}

function updatePlay() { $('play').textContent = state.playing ? 'Pause' : 'Play'; }

function loop() {
  timer.update();
  const dt = timer.getDelta();
  if (state.playing) {
    let t = state.time + dt * state.speed;
    if (t > state.end) {
      if (state.loop && state.end > state.start) {
        t = state.start + ((t - state.start) % (state.end - state.start));
      } else {
        t = state.end;
        state.playing = false;
        updatePlay();
      }
    }
    setTime(t);
  }
  controls.update();
  if (needsRender) {
    renderer.render(scene, camera);
    needsRender = false;
  }
  requestAnimationFrame(loop);
}
const timer = new THREE.Timer();

// ------------------------------------------------------------------------------ the hook
function withPose(fn) {
  try { return fn(); } finally { poseAll(); }
}

hook.pose = (clip, t, file = 0) => withPose(() => {
  const m = models[file];
  if (!m.clips.has(clip)) throw new Error(`no clip ${clip} in ${DATA.files[file].label}`);
  m.setClip(clip);
  m.setTime(t);
  const out = {};
  const v = new THREE.Vector3();
  for (const node of m.byNode.keys()) {
    m.world(node, _ma);
    v.setFromMatrixPosition(_ma);
    out[node] = [v.x, v.y, v.z];
  }
  return out;
});
// World matrices { <glTF node index>: 16 numbers, column-major } at clip time t.
hook.matrices = (clip, t, file = 0) => withPose(() => {
  const m = models[file];
  if (!m.clips.has(clip)) throw new Error(`no clip ${clip} in ${DATA.files[file].label}`);
  m.setClip(clip);
  m.setTime(t);
  const out = {};
  for (const node of m.byNode.keys()) {
    m.world(node, _ma);
    out[node] = Array.from(_ma.elements);
  }
  return out;
});
hook.diff = (clip) => {
  const d = computeDiff(clip);
  if (!d) return null;
  return { clip: d.clip, max: d.max, bone: d.bone, node: d.node, time: d.time,
    rigHeight: d.rigHeight, shell: d.shell, bones: d.bones };
};
// The curve view's data for glTF node `node` (A's numbering) over the current clip:
// { times, series: [per file { rot: [x, y, z] degrees, pos: [x, y, z] } or null] }.
hook.curves = (node) => {
  selectBone(node);
  const d = curveData();
  drawCurves();
  return { times: d.times, series: d.series };
};
hook.node = (name) => {
  const n = DATA.files[0].nodes.find((x) => x.name === name);
  return n ? n.node : null;
};
hook.setClip = (name) => setClip(name);
hook.setTime = (t) => setTime(t);
hook.frameCamera = (view) => frameCamera(view);
// Orbit the camera to azimuth / elevation (degrees; 0, 0 is the front view) at `zoom` x the
// framing distance.
hook.orbit = (azimuth, elevation, zoom = 1) => {
  const { centre, size } = frame;
  const d = size * 1.5 * zoom;
  const az = THREE.MathUtils.degToRad(azimuth), el = THREE.MathUtils.degToRad(elevation);
  camera.position.set(centre.x + d * Math.cos(el) * Math.sin(az), centre.y + d * Math.sin(el),
    centre.z + d * Math.cos(el) * Math.cos(az));
  controls.target.copy(centre);
  controls.update();
  needsRender = true;
};
hook.setLayout = (layout) => { $('layout').value = layout; setLayout(layout); };
hook.state = () => ({ ...state, frame });

// ------------------------------------------------------------------------------ start
async function main() {
  const gltfs = [];
  for (let i = 0; i < DATA.files.length; i++) gltfs.push(await parseModel(await modelBuffer(i), DATA.files[i].label));
  models = gltfs.map((g, i) => new Model(g, DATA.files[i], i));
  for (const n of DATA.files[0].nodes) nameOf.set(n.node, n.name);
  hook.clips = DATA.files[0].clips.map((c) => c.name);

  renderer = new THREE.WebGLRenderer({ canvas: $('canvas'), antialias: true,
    preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  scene = new THREE.Scene();
  scene.background = new THREE.Color(0x2b2f36);
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444455, 2.2));
  const sun = new THREE.DirectionalLight(0xffffff, 1.6);
  sun.position.set(1, 2, 3);
  scene.add(sun);
  camera = new THREE.PerspectiveCamera(40, 1, 0.01, 1000);
  controls = new OrbitControls(camera, renderer.domElement);
  controls.addEventListener('change', () => { needsRender = true; });
  for (const m of models) scene.add(m.root, m.overlay);

  fillPanel();
  bindControls();
  const first = DATA.clip || (DATA.files[0].clips[0] && DATA.files[0].clips[0].name) || null;
  state.bone = models[0].joints.length ? models[0].joints[0] : null;
  if (state.bone !== null) $('bone').value = String(state.bone);
  if (first !== null) setClip(first); else poseAll();
  setLayout('overlay');
  const box = new THREE.Box3().setFromObject(models[0].root);
  const grid = new THREE.GridHelper(frame.size * 3, 20, 0x666666, 0x3d424a);
  grid.position.set(frame.centre.x, box.isEmpty() ? 0 : box.min.y, frame.centre.z);
  scene.add(grid);
  resize();
  requestAnimationFrame(loop);
  showStatus('');
  hook.ready = true;
}

main().catch((err) => {
  hook.error = String(err && err.message ? err.message : err);
  showStatus(`error: ${hook.error}`);
  console.error(err);
});
