// The splatrel viewer: frames rendered by the engine (POST /api/render), an orbit camera kept here, queries on
// click (POST /api/query), the scene graph (GET /api/graph) and segmentation (POST /api/segment). docs/viewer.md.
'use strict';

const state = {
  info: null,
  camera: null,      // query-camera JSON: w, h, fl_x, fl_y, cx, cy, transform_matrix (camera to world, OpenGL)
  home: null,        // the selected dataset view's camera
  target: [0, 0, 0], // orbit center
  up: [0, 1, 0],     // orbit axis: the view's up at selection
  pending: null,     // a render asked for while one is in flight
  inFlight: false,
  overlay: false,    // a query picture is shown instead of the render
  selectedNode: 0,
};
// For tests and scripts: readiness, counters, the last answers and timings.
window.splatrel = { ready: false, frames: 0, lastQuery: null, lastSegment: null, clickMs: null };

const $ = (id) => document.getElementById(id);
// Answer pictures as JPEG (a fifth of the PNG's bytes to encode, send and decode); ?png asks for PNG.
const pictureFormat = new URLSearchParams(location.search).has('png') ? 'png' : 'jpeg';
const frame = $('frame');

function setStatus(text, isError) {
  const s = $('status');
  s.textContent = text;
  s.className = isError ? 'status error' : 'status';
}

async function api(method, path, body) {
  const res = await fetch(path, {
    method,
    headers: body ? { 'Content-Type': 'application/json' } : {},
    body: body ? JSON.stringify(body) : undefined,
  });
  if (!res.ok) {
    let msg = res.status + ' ' + res.statusText;
    try { msg = (await res.json()).error || msg; } catch (e) { /* not JSON */ }
    throw new Error(msg);
  }
  return res;
}

// ---- camera math (column vectors of the camera-to-world matrix) ----
const col = (m, c) => [m[0][c], m[1][c], m[2][c]];
const setCol = (m, c, v) => { for (let r = 0; r < 3; ++r) m[r][c] = v[r]; };
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const scale = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const len = (a) => Math.sqrt(dot(a, a));
const norm = (a) => scale(a, 1 / (len(a) || 1));
// Rotates v about the unit axis k by angle t (Rodrigues).
function rotate(v, k, t) {
  const c = Math.cos(t), s = Math.sin(t);
  const kxv = [k[1] * v[2] - k[2] * v[1], k[2] * v[0] - k[0] * v[2], k[0] * v[1] - k[1] * v[0]];
  return add(add(scale(v, c), scale(kxv, s)), scale(k, dot(k, v) * (1 - c)));
}
function cloneCamera(c) { return JSON.parse(JSON.stringify(c)); }

function orbit(dx, dy) {
  const m = state.camera.transform_matrix;
  const right = norm(col(m, 0));
  let rel = sub(col(m, 3), state.target);
  const yaw = -dx * 0.008, pitch = -dy * 0.008;
  for (let c = 0; c < 3; ++c) setCol(m, c, rotate(rotate(col(m, c), state.up, yaw), rotate(right, state.up, yaw), pitch));
  rel = rotate(rotate(rel, state.up, yaw), rotate(right, state.up, yaw), pitch);
  setCol(m, 3, add(state.target, rel));
}
function pan(dx, dy) {
  const m = state.camera.transform_matrix;
  const d = len(sub(col(m, 3), state.target)) / state.camera.fl_x;
  const move = add(scale(norm(col(m, 0)), -dx * d), scale(norm(col(m, 1)), dy * d));
  setCol(m, 3, add(col(m, 3), move));
  state.target = add(state.target, move);
}
function zoom(delta) {
  const m = state.camera.transform_matrix;
  const rel = sub(col(m, 3), state.target);
  const f = Math.exp(delta * 0.001);
  if (len(rel) * f < 1e-3) return;
  setCol(m, 3, add(state.target, scale(rel, f)));
}

// ---- frames ----
async function renderFrame() {
  if (state.inFlight) { state.pending = true; return; }
  state.inFlight = true;
  $('busy').hidden = false;
  try {
    do {
      state.pending = false;
      const t0 = performance.now();
      const res = await api('POST', '/api/render', { camera: state.camera });
      const url = URL.createObjectURL(await res.blob());
      await showImage(url);
      URL.revokeObjectURL(url);
      state.overlay = false;
      window.splatrel.frames++;
      setStatus(`frame ${Math.round(performance.now() - t0)} ms`);
    } while (state.pending);
  } catch (e) {
    setStatus(e.message, true);
  } finally {
    state.inFlight = false;
    $('busy').hidden = true;
  }
}
function showImage(url) {
  return new Promise((resolve, reject) => {
    frame.onload = () => resolve();
    frame.onerror = () => reject(new Error('the image did not decode'));
    frame.src = url;
  });
}

function selectView(value) {
  const [split, index] = value.split(':');
  const v = state.info.views.find((x) => x.split === split && String(x.view) === index);
  if (!v) return;
  const c = cloneCamera(v.camera);
  const s = 512 / c.w;  // frames 512 pixels wide, the view's field of view
  c.w = 512; c.h = Math.max(1, Math.round(c.h * s));
  c.fl_x *= s; c.fl_y *= s; c.cx *= s; c.cy *= s;
  state.camera = c;
  state.home = cloneCamera(c);
  frame.width = c.w; frame.height = c.h;
  frame.style.height = c.h + 'px';
  $('frame-box').style.height = c.h + 'px';
  const m = c.transform_matrix;
  const pos = col(m, 3), fwd = scale(norm(col(m, 2)), -1);
  const b = state.info.bounds;
  const center = scale(add(b.min, b.max), 0.5);
  state.target = add(pos, scale(fwd, Math.max(0.2 * len(sub(b.max, b.min)), dot(sub(center, pos), fwd))));
  state.up = norm(col(m, 1));
  return renderFrame();
}

// ---- queries ----
function listTop(items) {
  const ol = $('top');
  ol.textContent = '';
  for (const t of items) {
    const li = document.createElement('li');
    li.textContent = `${t.label} (instance ${t.instance}) ${t.relevancy.toFixed(2)}`;
    li.onclick = () => highlight(t.instance);
    ol.appendChild(li);
  }
}

async function queryAt(x, y, t0) {
  const relation = $('relation').value.trim();
  if (!relation) { $('answer').textContent = 'type a relation first'; return; }
  $('busy').hidden = false;
  try {
    const res = await api('POST', '/api/query', { camera: state.camera, click: [x, y], relation, role: $('role').value, format: pictureFormat });
    const q = await res.json();
    await showImage(q.image);
    state.overlay = true;
    const ms = Math.round(performance.now() - t0);
    window.splatrel.lastQuery = q;
    window.splatrel.clickMs = ms;
    const who = q.clicked_label ? `the ${q.clicked_label}` : 'the click';
    $('answer').textContent = q.role === 'subject' ? `what is ${who} ${relation}?` : `what is ${relation} ${who}?`;
    listTop(q.top);
    console.log(`click -> relevancy on screen: ${ms} ms (server ${Math.round(q.ms)} ms: render ${Math.round(q.render_ms)}, encode ${Math.round(q.encode_ms)}; ${q.hot_pixels} pixels above ${q.threshold})`);
    setStatus(`query ${ms} ms`);
  } catch (e) {
    $('answer').innerHTML = '';
    $('answer').appendChild(Object.assign(document.createElement('span'), { className: 'error', textContent: e.message }));
  } finally {
    $('busy').hidden = true;
  }
}

async function objectQuery(text) {
  try {
    const q = await (await api('POST', '/api/query', { camera: state.camera, object: text, format: pictureFormat })).json();
    await showImage(q.image);
    state.overlay = true;
    const taken = q.object_match && q.object_match !== q.object_class ? `, taken as ${q.object_match}` : '';  // "couch -> sofa 0.86"
    $('answer').textContent = `where is "${text}"? (${q.hot_pixels} pixels above ${q.threshold}${taken})`;
    $('top').textContent = '';
  } catch (e) {
    $('answer').textContent = e.message;
  }
}

async function segment(text) {
  try {
    const r = await (await api('POST', '/api/segment', { camera: state.camera, text, format: pictureFormat })).json();
    await showImage(r.image);
    state.overlay = true;
    window.splatrel.lastSegment = r;
    $('segment-answer').textContent = r.kept.length
      ? `${r.kept.map((k) => `${k.label} (instance ${k.instance})`).join(', ')}${r.below_threshold ? ' (the best match, below the threshold)' : ''} — red; the ${r.object_match || r.object} green (${Math.round(r.ms)} ms)`
      : `none found (${r.subject_class || 'any'} ${r.relation} ${r.object_class})`;
  } catch (e) {
    $('segment-answer').textContent = e.message;
  }
}

async function highlight(instance) {
  state.selectedNode = instance;
  for (const li of $('nodes').children) li.classList.toggle('on', li.dataset.id === String(instance));
  try {
    const r = await (await api('POST', '/api/highlight', { camera: state.camera, instance, format: pictureFormat })).json();
    await showImage(r.image);
    state.overlay = true;
    showEdges(instance);
  } catch (e) {
    $('graph-status').textContent = e.message;
  }
}

let graph = null;
function showEdges(instance) {
  const ul = $('edges');
  ul.textContent = '';
  if (!graph) return;
  const label = (id) => (graph.nodes.find((n) => n.id === id) || { label: '?' }).label;
  for (const e of graph.edges.filter((e) => e.subject === instance || e.object === instance).slice(0, 60)) {
    const li = document.createElement('li');
    li.textContent = `${label(e.subject)} ${e.subject} — ${e.predicate} — ${label(e.object)} ${e.object} (${e.score.toFixed(2)})`;
    li.onclick = () => highlight(e.subject === instance ? e.object : e.subject);
    ul.appendChild(li);
  }
}
async function loadGraph() {
  try {
    graph = await (await api('GET', '/api/graph')).json();
  } catch (e) {
    $('graph-status').textContent = e.message;
    return;
  }
  $('graph-status').textContent = `${graph.nodes.length} instances, ${graph.edges.length} edges (${graph.rule} rule, threshold ${graph.threshold}): click a node`;
  const ul = $('nodes');
  for (const n of graph.nodes) {
    const li = document.createElement('li');
    li.dataset.id = n.id;
    li.textContent = `${n.id} ${n.label}`;
    li.onclick = () => highlight(n.id);
    ul.appendChild(li);
  }
}

// ---- input ----
function wireInput() {
  const box = $('frame-box');
  let down = null;
  box.addEventListener('contextmenu', (e) => e.preventDefault());
  box.addEventListener('mousedown', (e) => {
    down = { x: e.clientX, y: e.clientY, lastX: e.clientX, lastY: e.clientY, panning: e.shiftKey || e.button === 2, moved: false, t0: performance.now() };
  });
  window.addEventListener('mousemove', (e) => {
    if (!down) return;
    const dx = e.clientX - down.lastX, dy = e.clientY - down.lastY;
    down.lastX = e.clientX; down.lastY = e.clientY;
    if (Math.abs(e.clientX - down.x) + Math.abs(e.clientY - down.y) > 4) down.moved = true;
    if (!down.moved) return;
    if (down.panning) pan(dx, dy); else orbit(dx, dy);
    renderFrame();
  });
  window.addEventListener('mouseup', (e) => {
    if (!down) return;
    const d = down;
    down = null;
    if (d.moved) return;
    const r = frame.getBoundingClientRect();
    const x = (e.clientX - r.left) * (state.camera.w / r.width), y = (e.clientY - r.top) * (state.camera.h / r.height);
    if (x >= 0 && y >= 0 && x < state.camera.w && y < state.camera.h) queryAt(x, y, d.t0);
  });
  box.addEventListener('wheel', (e) => { e.preventDefault(); zoom(e.deltaY); renderFrame(); }, { passive: false });
  $('view').addEventListener('change', (e) => selectView(e.target.value));
  $('reset').addEventListener('click', () => { state.camera = cloneCamera(state.home); renderFrame(); });
  $('object-form').addEventListener('submit', (e) => { e.preventDefault(); const t = $('object').value.trim(); if (t) objectQuery(t); });
  $('segment-form').addEventListener('submit', (e) => { e.preventDefault(); const t = $('segment').value.trim(); if (t) segment(t); });
}

async function start() {
  try {
    state.info = await (await api('GET', '/api/info')).json();
  } catch (e) {
    setStatus('cannot load the run: ' + e.message, true);
    return;
  }
  const info = state.info;
  $('run').textContent = `${info.run} — ${info.gaussians} Gaussians${info.field ? `, ${info.instances} instances` : ' (no field: rendering only)'}`;
  const sel = $('view');
  for (const v of info.views) sel.appendChild(Object.assign(document.createElement('option'), { value: `${v.split}:${v.view}`, textContent: `${v.split} ${v.view} (${v.name})` }));
  for (const p of info.predicates || []) if (p !== 'none') $('predicates').appendChild(Object.assign(document.createElement('option'), { value: p }));
  wireInput();
  if (info.views.length) await selectView(sel.value);
  if (info.field) await loadGraph();
  window.splatrel.ready = true;
}
start();
