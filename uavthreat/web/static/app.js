// uavthreat serve: the mission-planning page. Plain JS modules, no build step, nothing fetched
// from outside the server. The page holds the mission (map, origin, target) and sends it with
// every request (docs/web.md); the server plans and evaluates with the library. Every result
// carries the hash of the mission and plan it belongs to, and is shown only beside that plan.
import {
  COLORS, CellLayer, SQRT3, center, color, contrast, cursorCell, curvePoints, drawRamp,
  drawThreats, extent, haloContrast, haloPaths, hexRGB, locate, marker, pathOffsets, toPixel,
  transform, uavDisc, uavSwatch, cellPixels,
} from "./draw.js";
import {drawNumbers} from "./numbers.js";
import {Replay} from "./replay.js";
import {Views} from "./view.js";

const $ = (id) => document.getElementById(id);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));
const HISTORY = 200;  // undo steps kept

const app = {
  info: null,
  token: document.querySelector("meta[name=uavthreat-token]")?.content || "",
  mission: null,      // {name, grid, p_kill (Float64Array), origin, target, model, source}
  plan: null,         // last plan answer ({team, mission_hash, plans}) and `rev`, the edit it is for
  rev: 0,             // edits so far: a plan or result of an older rev is stale
  mc: null,           // last finished Monte Carlo job {result, plan_hashes, settings}
  mcJob: null,        // the running Monte Carlo job {id, mission_hash}
  replay: null,       // Replay (replay.js) while one is shown
  replayJob: null,
  latency: [],        // ms from the pointer event of an edit to its redrawn plan
  timing: [],         // per measured edit: times of the edit, request, answer, drawing, frame
  inflight: false,
  pending: null,      // time of the first edit not yet sent
  seq: 0,
  history: {undo: [], redo: []},
  stroke: null,       // Map cell -> P(S) before the brush stroke under way
  layers: {belief: true, threats: true, paths: true, curves: true},
  replayInterval: 120, // ms per replay step
  wake: null,         // resolves the wait of a background plan when an edit comes
};
window.app = app;
app.geometry = {center, extent, locate};  // the grid layout, shared with the tests
app.colours = {COLORS, color, contrast, hexRGB, haloContrast};

// ---------------------------------------------------------------------------- helpers
function setStatus(text, error) {
  const s = $("status");
  s.textContent = text;
  s.classList.toggle("error", !!error);
}

async function api(path, body, raw) {
  const opts = body === undefined ? {} : {
    method: "POST",
    headers: {"content-type": raw ? "application/octet-stream" : "application/json", "x-uavthreat-token": app.token},
    body: raw ? body : JSON.stringify(body),
  };
  const res = await fetch(path, opts);
  const type = res.headers.get("content-type") || "";
  if (!res.ok) {
    let msg = res.statusText;
    if (type.includes("json")) msg = (await res.json()).error || msg;
    const err = new Error(msg); err.status = res.status;
    throw err;
  }
  app.serverMs = Number((res.headers.get("server-timing") || "").split("dur=")[1]);
  if (type.includes("json")) return res.json();
  return res;
}

// P(S) as base64 of its float64 bytes (little-endian, as every browser's typed arrays): the
// same numbers as a JSON list, bit for bit, and much faster to write and to parse.
function base64Of(f64) {
  const bytes = new Uint8Array(f64.buffer, f64.byteOffset, f64.byteLength);
  let text = "";
  for (let i = 0; i < bytes.length; i += 0x8000) text += String.fromCharCode.apply(null, bytes.subarray(i, i + 0x8000));
  return btoa(text);
}

function missionJSON() {
  const m = app.mission;
  return {name: m.name, grid: m.grid, p_kill_b64: base64Of(m.p_kill), origin: m.origin,
          target: m.target, model: m.model, source: m.source};
}

function numberOrNull(id) {
  const v = $(id).value.trim();
  return v === "" ? null : Number(v);
}

function team() {
  return {
    n_uavs: Number($("n_uavs").value), c: Number($("c").value), penalty: numberOrNull("penalty"),
    k: Number($("k").value), r_min: numberOrNull("r_min"), strategy: $("strategy").value,
  };
}

const grid = () => app.mission.grid;
const cellOf = (rc) => rc[0] * grid().cols + rc[1];
const rcOf = (cell) => [Math.floor(cell / grid().cols), cell % grid().cols];
function tool() { return document.querySelector("input[name=tool]:checked").value; }

// ---------------------------------------------------------------------------- layers
function paintLayer(cells) {
  const p = app.replay ? app.replay.beliefAt() : app.mission.p_kill;
  app.layer.fill((i) => color(p[i]), cells);
}

function paintThreats() {
  const mask = app.replay.threatMaskAt();
  app.threatLayer.fill((i) => (mask[i] ? [40, 0, 110, 120] : [0, 0, 0, 0]));  // the belief shows through
}

// ---------------------------------------------------------------------------- drawing
function renderView(view, ctx, t) {
  const g = grid();
  if (app.layers.belief) app.layer.draw(ctx, t);
  else { ctx.strokeStyle = "#bbb"; const [x0, y0] = toPixel(t, 0, 0), [, x1, , y1] = extent(g); ctx.strokeRect(x0, y0, x1 * t.k, y1 * t.k); }
  if (app.replay) drawReplay(ctx, t);
  else drawPlan(view, ctx, t);
  const drag = app.views.drag;
  for (const [kind, fill, label] of [["origin", "#ffd400", "O"], ["target", "#7fdc7f", "T"]]) {
    const cell = cellOf(app.mission[kind]);
    if (drag && drag.kind === kind) { marker(ctx, t, g, cell, fill, label, true); marker(ctx, t, g, drag.cell, fill, label); }
    else marker(ctx, t, g, cell, fill, label);
  }
  if (document.activeElement === view.canvas && app.views.cursor >= 0) cursorCell(ctx, t, g, app.views.cursor);
}

function drawPlan(view, ctx, t) {
  const g = grid();
  const plan = app.plan && app.plan.plans[view.name];
  view.title.textContent = view.name;
  view.div.querySelector(".err")?.remove();
  view.div.classList.toggle("stale", !!app.plan && app.plan.rev !== app.rev);
  if (plan && plan.error) {
    const e = document.createElement("div"); e.className = "err"; e.textContent = plan.error;
    view.div.append(e);
    return;
  }
  if (!plan) { if (app.plan) view.title.textContent = `${view.name} (planning…)`; return; }
  const m = plan.paths.length, px = cellPixels(g, t);
  const offsets = pathOffsets(m, px, 2.5);
  const cells = [], curves = [];
  plan.paths.forEach((path, j) => {
    const colour = COLORS[j % COLORS.length];
    const pts = path.map((c) => center(g, c));
    const refined = plan.curves && app.layers.curves;
    if (app.layers.paths) cells.push({pts, width: refined ? 1.2 : 2.5, colour, dash: refined ? [4, 3] : null, offset: offsets[j]});
    if (refined) curves.push({pts: curvePoints(plan.curves[j].segments, 0.5 / t.k), width: 2.5, colour, offset: offsets[j]});
  });
  haloPaths(ctx, t, cells);
  haloPaths(ctx, t, curves);
}

function drawReplay(ctx, t) {
  const rp = app.replay, g = grid(), f = rp.frame();
  if (app.layers.threats) drawThreats(ctx, t, g, app.threatLayer, rp.threatCellsAt());
  const m = f.positions.length, offsets = pathOffsets(m, cellPixels(g, t), 2.5);
  const plans = [], trails = [];
  for (let u = 0; u < m; u++) {
    const colour = COLORS[u % COLORS.length];
    const plan = f._plans[String(u)];
    if (plan && f.active[u] && app.layers.paths) plans.push({pts: plan.map((c) => center(g, c)), width: 1.5, colour, dash: [4, 3], offset: offsets[u]});
    const trail = [];
    for (let i = 0; i <= rp.index; i++) trail.push(center(g, rp.frames[i].positions[u]));
    trails.push({pts: trail, width: 2.5, colour, offset: offsets[u]});
  }
  haloPaths(ctx, t, plans);
  haloPaths(ctx, t, trails);
  for (let u = 0; u < m; u++) uavDisc(ctx, t, g, f.positions[u], COLORS[u % COLORS.length], f.neutralised[u]);
}

let renderQueued = false;
function requestRender() {
  if (renderQueued) return;
  renderQueued = true;
  requestAnimationFrame(() => { renderQueued = false; app.views.render(); });
}

function mcOf(strategy, model) {
  const p = app.plan && app.plan.plans[strategy];
  if (!app.mc || !p || !p.plan_hash || app.plan.rev !== app.rev) return null;
  if (app.mc.plan_hashes[strategy] !== p.plan_hash) return null;
  return (app.mc.result[strategy] || {})[model] || null;
}

function showNumbers() {
  drawNumbers($("table"), $("chart"), app.plan, mcOf, app.plan && app.plan.rev !== app.rev);
  document.body.dataset.stale = String(!!app.plan && app.plan.rev !== app.rev);
}

function drawKey() {
  const box = $("uav-key");
  box.innerHTML = "";
  const m = app.replay ? app.replay.summary.n_uavs : (app.plan ? app.plan.team.n_uavs : Number($("n_uavs").value));
  app.keyFor = m;
  for (let j = 0; j < m; j++) {
    const key = document.createElement("span");
    key.className = "key"; key.dataset.uav = String(j);
    key.append(uavSwatch(COLORS[j % COLORS.length]), document.createTextNode(`UAV ${j + 1}`));
    box.append(key);
  }
}

// ---------------------------------------------------------------------------- layout
function layoutViews() {
  const all = $("strategy").value === "all" && !app.replay;
  const names = app.replay ? ["replay"] : (all ? app.info.strategies.filter((s) => s !== "all") : [$("strategy").value]);
  const titles = app.replay ? ["replay"] : names;
  const panes = $("panes"), wide = getComputedStyle(panes).gridTemplateColumns.split(" ").length > 1;
  const chrome = $("map-toolbar").offsetHeight + $("map-footer").offsetHeight + 12;
  const limit = wide ? $("map-panel").clientHeight - chrome : Math.max(260, Math.min(window.innerHeight * 0.62, window.innerHeight - 300));
  app.views.layout(names, titles, all, limit);
  app.layoutPending = false;
  app.layoutAt = performance.now();
  // drawn in the same task: new canvases are blank, and nothing (a test's pixel read, an export)
  // should find them so between this task and the next animation frame
  app.views.render();
}

// ---------------------------------------------------------------------------- planning loop
// An edit sets `pending`; one request is in flight at a time, and edits made meanwhile are
// sent together when it returns, so a drag of the brush never queues stale replans.
function edited(time) {
  app.rev++;
  if (app.pending === null) app.pending = time ?? performance.now();
  if (app.replay) stopReplay();
  if (app.wake) app.wake();
  const sent = !app.inflight;
  replan();
  markStale();  // until the new plan arrives
  // the plan on its way redraws the map with the edit; a stroke made while a request is in
  // flight (folded into the next one) is drawn at once
  if (!sent) requestRender();
}

// the numbers on screen are not the edited mission's: grey them and hide Monte Carlo rows
function markStale() {
  const stale = !!app.plan && app.plan.rev !== app.rev;
  document.body.dataset.stale = String(stale);
  const table = document.querySelector("#table table");
  if (table) table.classList.toggle("stale", stale);
  if (stale) for (const el of document.querySelectorAll("#table tr.mc, #chart g.errorbar")) el.remove();
}

// Side by side, the slower strategies (disjoint: a min-cost flow; optimize: a local search on
// the exact evaluator, run as a background job) are asked for after the fast ones are drawn,
// and dropped when a newer edit comes.
const PHASES = [["same", "sequential-penalty"], ["disjoint"], ["optimize"]];
const SLOW = new Set(["optimize"]);

async function planInBackground(body, settings, rev) {
  const job = await api("/api/plan", {mission: body, team: settings, background: true});
  if (job.plans) return job;  // the server kept this plan
  try {
    for (;;) {
      await Promise.race([sleep(150), new Promise((r) => { app.wake = r; })]);
      if (app.rev !== rev) return null;
      const s = await api(`/api/jobs/${job.job}`);
      if (s.status === "done") return s.result;
      if (s.status !== "queued" && s.status !== "running") throw new Error(s.error || s.status);
    }
  } finally {
    app.wake = null;
    if (app.rev !== rev) api(`/api/jobs/${job.job}/cancel`, {}).catch(() => {});
  }
}

// The mission of a plan request: P(S) as the cells changed since the last map the server
// planned on (uavthreat/web/edits.py), or the whole map when there is no such map or most
// cells changed. `snapshot` is the P(S) sent, the next request's base once it is answered.
function planMission() {
  const p = app.mission.p_kill, base = app.sentBase;
  const snapshot = p.slice();
  const full = {mission: missionJSON(), snapshot};
  if (!base || base.values.length !== p.length || base.grid !== app.mission.grid) return full;
  const cells = [], values = [];
  for (let i = 0; i < p.length; i++) {
    if (p[i] !== base.values[i]) {  // painted values are never -0 (paintAt), so !== sees every change
      cells.push(i); values.push(p[i]);
      if (cells.length > p.length / 4) return full;
    }
  }
  const m = app.mission;
  return {mission: {name: m.name, grid: m.grid, p_kill_base: base.hash, p_kill_changes: {cells, values},
                    origin: m.origin, target: m.target, model: m.model, source: m.source},
          snapshot, full: () => full.mission};
}

async function planRequest(sent, team) {
  try {
    return await api("/api/plan", {mission: sent.mission, team});
  } catch (e) {
    if (e.status !== 409 || !sent.full) throw e;
    app.sentBase = null;  // the server forgot the base: the whole map once more
    sent.mission = sent.full(); sent.full = null;
    return api("/api/plan", {mission: sent.mission, team});
  }
}

async function replan() {
  if (app.inflight || app.pending === null) return;
  const started = app.pending;
  app.pending = null;
  app.inflight = true;
  const seq = ++app.seq, rev = app.rev, settings = team(), missionId = app.missionId;
  const all = settings.strategy === "all";
  const phases = all ? PHASES : [[settings.strategy]];
  try {
    const request = planMission();
    for (let i = 0; i < phases.length; i++) {
      const strategy = all ? phases[i] : phases[i][0];
      const sent = performance.now();
      const res = phases[i].some((s) => SLOW.has(s))
        ? await planInBackground(request.full ? request.full() : request.mission, {...settings, strategy}, rev)
        : await planRequest(request, {...settings, strategy});
      const answered = performance.now();
      if (!res || missionId !== app.missionId) break;  // a newer edit, or another map loaded
      if (res.p_kill_hash) app.sentBase = {hash: res.p_kill_hash, values: request.snapshot, grid: app.mission.grid};
      if (i === 0) app.plan = {...res, plans: {...res.plans}, rev};
      else Object.assign(app.plan.plans, res.plans);
      planArrived();
      if (i === 0) {
        // measured at the next frame, once the drawing has been handed to the compositor
        const drawn = performance.now();
        await new Promise((r) => requestAnimationFrame(r));
        const frame = performance.now();
        app.latency.push(frame - started);
        app.timing.push({edit: started, sent, answered, drawn, frame, server: app.serverMs});  // where the time goes
      }
      const t = Object.values(app.plan.plans).map((p) => p.ms).filter((x) => x !== undefined);
      const more = i + 1 < phases.length && app.pending === null ? `, planning ${phases[i + 1].join(", ")}…` : "";
      setStatus(`replanned in ${(performance.now() - started).toFixed(0)} ms (planner ${t.map((x) => x.toFixed(1)).join(", ")} ms)${more}`);
      if (app.pending !== null) break;
    }
  } catch (e) {
    setStatus(e.message, true);
    requestRender();  // the edit itself is still drawn
  } finally {
    app.inflight = false;
    if (app.pending !== null) replan();
    else document.body.dataset.planned = String(seq);
  }
}

function planArrived() {
  // a Monte Carlo job of another map can never be shown beside this plan: stop it
  if (app.mcJob && app.plan.rev === app.rev && app.mcJob.mission_hash !== app.plan.mission_hash) {
    cancelMonteCarlo("cancelled: the map changed while it ran");
  }
  if (!app.replay) app.views.render();
  showNumbers();
  if (app.keyFor !== app.plan.team.n_uavs) drawKey();
}

// ---------------------------------------------------------------------------- editing
function paintAt(x, y, time, toolName) {
  const g = grid(), s = g.cell_size;
  const kind = toolName || tool();
  if (kind === "origin" || kind === "target" || kind === "pan") return false;
  let value = kind === "erase" ? 0 : Number($("pvalue").value);
  if (kind === "readings") {
    if (app.fused === undefined) { setStatus("the readings are not valid: see Occupancy readings", true); return false; }
    value = app.fused;
  }
  if (!(value >= 0 && value <= 1)) { setStatus("P(S) must be in [0, 1]", true); return false; }
  value += 0;  // -0 (typed as P(S)) is 0: the same bits as the server's zeros
  const radius = Math.max(0, Number($("brush").value)) * s;
  const hit = locate(g, x, y);
  const rowH = g.kind === "square" ? s : s * SQRT3 / 2;
  const r0 = Math.max(0, Math.floor((y - radius) / rowH) - 1), r1 = Math.min(g.rows - 1, Math.ceil((y + radius) / rowH) + 1);
  const c0 = Math.max(0, Math.floor((x - radius) / s) - 1), c1 = Math.min(g.cols - 1, Math.ceil((x + radius) / s) + 1);
  const o = cellOf(app.mission.origin), tg = cellOf(app.mission.target), p = app.mission.p_kill;
  const changed = [];
  if (!app.stroke) app.stroke = new Map();
  for (let r = r0; r <= r1; r++) {
    for (let c = c0; c <= c1; c++) {
      const cell = r * g.cols + c;
      const [cx, cy] = center(g, cell);
      if (cell !== hit && Math.hypot(cx - x, cy - y) > radius) continue;
      if (cell === o || cell === tg || p[cell] === value) continue;
      if (!app.stroke.has(cell)) app.stroke.set(cell, p[cell]);
      p[cell] = value; changed.push(cell);
    }
  }
  if (!changed.length) return false;
  if (!app.replay) paintLayer(changed);
  edited(time);
  return true;
}

function strokeEnd() {
  const stroke = app.stroke;
  app.stroke = null;
  if (!stroke || !stroke.size) return;
  const cells = [...stroke.keys()];
  record({type: "cells", cells, before: cells.map((c) => stroke.get(c)), after: cells.map((c) => app.mission.p_kill[c])});
}

function setEndpoint(kind, cell, time) {
  const rc = rcOf(cell), other = app.mission[kind === "origin" ? "target" : "origin"];
  if (rc[0] === other[0] && rc[1] === other[1]) { setStatus("origin and target must differ", true); return false; }
  const before = app.mission[kind];
  if (before[0] === rc[0] && before[1] === rc[1]) return false;
  record({type: "endpoint", kind, before, after: rc});
  app.mission[kind] = rc;
  syncFields();
  edited(time);
  return true;
}

function record(entry) {
  app.history.undo.push(entry);
  if (app.history.undo.length > HISTORY) app.history.undo.shift();
  app.history.redo = [];
  syncHistory();
}

function applyEntry(entry, forward) {
  if (entry.type === "cells") {
    const values = forward ? entry.after : entry.before;
    entry.cells.forEach((c, i) => { app.mission.p_kill[c] = values[i]; });
    if (!app.replay) paintLayer(entry.cells);
  } else {
    app.mission[entry.kind] = forward ? entry.after : entry.before;
    syncFields();
  }
  edited();
}

// Undo (forward false) or redo (forward true): the newest entry of one stack is applied and
// moves onto the other.
function travel(forward) {
  const e = (forward ? app.history.redo : app.history.undo).pop();
  if (!e) return;
  applyEntry(e, forward);
  (forward ? app.history.undo : app.history.redo).push(e);
  syncHistory();
  setStatus(forward ? "redone" : "undone");
}

function undo() { travel(false); }

function redo() { travel(true); }

function syncHistory() {
  $("undo").disabled = !app.history.undo.length;
  $("redo").disabled = !app.history.redo.length;
}

function syncFields() {
  const g = grid();
  for (const kind of ["origin", "target"]) {
    $(`${kind}-row`).value = app.mission[kind][0]; $(`${kind}-row`).max = g.rows - 1;
    $(`${kind}-col`).value = app.mission[kind][1]; $(`${kind}-col`).max = g.cols - 1;
  }
}

function fieldEndpoint(kind) {
  const g = grid(), r = Number($(`${kind}-row`).value), c = Number($(`${kind}-col`).value);
  if (!Number.isInteger(r) || !Number.isInteger(c) || r < 0 || c < 0 || r >= g.rows || c >= g.cols) {
    setStatus(`${kind} must be a cell: row 0..${g.rows - 1}, col 0..${g.cols - 1}`, true);
    syncFields();
    return;
  }
  if (!setEndpoint(kind, r * g.cols + c)) syncFields();
}

function describe(cell) {
  if (cell < 0) return "";
  const [r, c] = rcOf(cell), [x, y] = center(grid(), cell);
  const p = app.mission.p_kill[cell];
  let text = `row ${r}, col ${c} · P(S) ${p.toFixed(6)}${p >= 1 ? " (impassable)" : ""} · x ${x.toFixed(2)} m, y ${y.toFixed(2)} m`;
  if (cellOf(app.mission.origin) === cell) text += " · origin";
  if (cellOf(app.mission.target) === cell) text += " · target";
  if (app.replay) {
    text += ` · belief ${app.replay.beliefAt()[cell].toFixed(6)}`;
    if (app.replay.threatMaskAt()[cell]) text += " · true threat here";
  }
  return text;
}

function hover(cell) {
  $("readout").textContent = describe(cell) || "point at the map for a cell's row, column and P(S)";
  document.body.dataset.hover = String(cell);
}

async function fuseReadings() {
  const readings = $("readings").value.split(",").map((s) => s.trim()).filter((s) => s).map(Number);
  const seq = (app.fuseSeq = (app.fuseSeq || 0) + 1);  // answers may arrive out of order
  try {
    const res = await api("/api/fuse", {readings, prior: Number($("prior").value), lethality: Number($("lethality").value)});
    if (seq !== app.fuseSeq) return;
    app.fused = res.p_kill;
    $("fused").textContent = `Eq. 1: P(E | X) = ${res.p_occupied.toFixed(4)}, painted P(S) = ${res.p_kill.toFixed(4)}`;
  } catch (e) {
    if (seq !== app.fuseSeq) return;
    app.fused = undefined;
    $("fused").textContent = e.message;
  }
}

// ---------------------------------------------------------------------------- missions
function setMission(data) {
  const m = data.mission;
  app.missionId = (app.missionId || 0) + 1;
  if (app.replay) stopReplay(true);
  app.mission = {...m, p_kill: Float64Array.from(m.p_kill)};
  $("model").value = m.model;
  // the team size is the analyst's: a file sets it, a scenario only when asked (n_uavs=...)
  if (data.n_uavs && data.n_uavs_source && data.n_uavs_source !== "default") {
    $("n_uavs").value = Math.max(1, Math.min(app.info.limits.max_uavs, data.n_uavs));
  }
  const g = m.grid;
  const extra = data.events ? `, ${data.events} scripted event(s)` : "";
  $("map-info").textContent = `${m.name}: ${g.kind} ${g.rows}x${g.cols}${g.connectivity ? ` (${g.connectivity}-connected)` : ""}, cell ${g.cell_size} m${extra}`;
  app.plan = null;
  app.sentBase = null;
  app.history = {undo: [], redo: []};
  syncHistory();
  app.layer = new CellLayer(g);
  app.threatLayer = new CellLayer(g);
  paintLayer();
  app.views.viewport = null;
  app.views.cursor = -1;
  syncFields();
  layoutViews();
  edited();
}

function parseParams(text) {
  const params = {};
  for (const part of text.split(/[\s,]+(?=[A-Za-z_][\w-]*=)/)) {
    const p = part.trim();
    if (!p) continue;
    const i = p.indexOf("=");
    if (i < 1) throw new Error(`parameter '${p}' is not key=value`);
    const key = p.slice(0, i).replace(/-/g, "_"), raw = p.slice(i + 1).trim();
    try { params[key] = JSON.parse(raw); } catch (e) { params[key] = raw; }
  }
  return params;
}

async function guarded(label, fn) {
  try { setStatus(`${label}…`); await fn(); } catch (e) { setStatus(`${label}: ${e.message}`, true); }
}

// ---------------------------------------------------------------------------- jobs
async function pollJob(id, onState) {
  for (;;) {
    const s = await api(`/api/jobs/${id}`);
    if (onState(s) === false) return s;
    if (s.status !== "queued" && s.status !== "running") return s;
    await sleep(200);
  }
}

// ---------------------------------------------------------------------------- Monte Carlo
async function runMonteCarlo() {
  const bar = $("mc-progress");
  const job = await api("/api/montecarlo", {mission: missionJSON(), team: team(),
    monte_carlo: {episodes: Number($("episodes").value), seed: Number($("mc-seed").value)}});
  app.mcJob = {id: job.job, mission_hash: job.mission_hash};
  bar.hidden = false; bar.max = 1; bar.value = 0;
  $("mc-cancel").disabled = false;
  const s = await pollJob(job.job, (st) => {
    if (!app.mcJob || app.mcJob.id !== job.job) return false;  // cancelled or replaced
    bar.max = Math.max(1, st.total); bar.value = st.done;
    $("mc-text").textContent = `${st.status}: ${st.done}/${st.total} batches, ${st.elapsed.toFixed(1)} s`;
    return true;
  });
  if (!app.mcJob || app.mcJob.id !== job.job) {
    if (s.status !== "done") return;  // cancelled by the page (which said why) or replaced
  } else { app.mcJob = null; $("mc-cancel").disabled = true; }
  if (s.status === "done") {
    app.mc = {result: s.result, plan_hashes: s.plan_hashes, settings: s.settings, mission_hash: s.mission_hash};
    app.mcSettings = s.settings;
    showNumbers();
    const shown = Object.keys(s.result).some((st) => mcOf(st, "latent"));
    $("mc-text").textContent = shown
      ? `done: ${s.settings.episodes} episodes per strategy and model (${s.elapsed.toFixed(1)} s)`
      : "done, but the plan changed while it ran: not shown beside the new plan (run it again)";
    setStatus(shown ? `Monte Carlo done: ${s.settings.episodes} episodes per strategy and model` : "Monte Carlo result dropped: it is for another plan");
    document.body.dataset.mc = shown ? "shown" : "dropped";
  } else if (s.status === "error") {
    throw new Error(s.error || "Monte Carlo failed");
  } else {
    document.body.dataset.mc = s.status;
  }
}

function cancelMonteCarlo(why) {
  const job = app.mcJob;
  if (!job) return;
  app.mcJob = null;
  $("mc-cancel").disabled = true;
  $("mc-text").textContent = why || "cancelled";
  document.body.dataset.mc = "cancelled";
  api(`/api/jobs/${job.id}/cancel`, {}).catch(() => {});
}

// ---------------------------------------------------------------------------- replay
async function fly() {
  const strategy = $("strategy").value;
  const pilot = $("pilot").value === "model"
    ? {kind: "model", model: $("model-path").value}
    : {kind: "reference", strategy: ["same", "disjoint"].includes(strategy) ? strategy : "sequential-penalty",
       penalty: numberOrNull("penalty") ?? 1, c: Number($("c").value)};
  const body = {mission: missionJSON(), n_uavs: Number($("n_uavs").value), seed: Number($("sim-seed").value), pilot, background: true};
  const every = numberOrNull("report-every");
  if (every !== null) body.report_every = every;
  const speed = numberOrNull("threat-speed");
  if (speed !== null) body.threat_speed = speed;
  const rev = app.rev;
  const job = await api("/api/simulate", body);
  app.replayJob = job.job;
  $("fly-cancel").disabled = false;
  const s = await pollJob(job.job, (st) => {
    if (app.replayJob !== job.job) return false;
    $("replay-info").textContent = `flying: step ${st.done}, ${st.elapsed.toFixed(1)} s`;
    return true;
  });
  if (app.replayJob === job.job) { app.replayJob = null; $("fly-cancel").disabled = true; }
  if (s.status !== "done") {
    if (s.status === "error") throw new Error(s.error);
    $("replay-info").textContent = "replay cancelled";
    return;
  }
  if (app.rev !== rev) { $("replay-info").textContent = "the map changed while the episode was flown: fly again"; return; }
  const res = s.result;
  stopReplay(true);
  app.replay = new Replay(res, app.mission.p_kill);
  $("layer-threats").disabled = false;
  layoutViews();
  for (const id of ["play", "pause", "step", "stop-replay", "frame"]) $(id).disabled = false;
  $("frame").max = res.frames.length - 1;
  showFrame(0);
  drawKey();
  setStatus(`episode flown: ${res.summary.steps} steps, ${res.summary.arrived} arrived, ${res.summary.neutralised} neutralised, ${res.summary.replans} replan(s)`);
}

function showFrame(i) {
  const rp = app.replay;
  if (!rp) return;
  const before = [rp.belief.owner[rp.index], rp.threats.owner[rp.index]];
  rp.index = Math.max(0, Math.min(rp.length - 1, i));
  const f = rp.frame();
  if (before[0] !== rp.belief.owner[rp.index] || !rp.drawn) paintLayer();
  if (before[1] !== rp.threats.owner[rp.index] || !rp.drawn) paintThreats();
  rp.drawn = true;
  requestRender();
  const flying = f.active.filter(Boolean).length, arrived = f.arrived.filter(Boolean).length;
  const dead = f.neutralised.filter(Boolean).length;
  const last = rp.index === rp.length - 1;
  $("frame").value = rp.index;
  const thinned = rp.beliefStale() ? ` (belief shown every ${rp.summary.belief_stride} changes: large replay)` : "";
  $("replay-info").textContent = `step ${f.t}/${rp.length - 1}: ${flying} flying, ${arrived} arrived, ${dead} neutralised${f.report ? " - report: the map changed" : ""}${thinned}${f.plans && rp.index > 0 ? " - replanned" : ""}${last ? " (end)" : ""}`;
  if (app.views.list[0]) app.views.list[0].title.textContent = `replay, step ${f.t}`;
  document.body.dataset.replayFrame = String(rp.index);
  document.body.dataset.replayEnd = String(last);
  if (last) pause();
}

function play() {
  const rp = app.replay;
  if (!rp || rp.timer) return;
  if (rp.index >= rp.length - 1) showFrame(0);
  rp.timer = setInterval(() => showFrame(rp.index + 1), app.replayInterval);
}

function pause() {
  if (app.replay && app.replay.timer) { clearInterval(app.replay.timer); app.replay.timer = null; }
}

function stopReplay(quiet) {
  pause();
  const was = !!app.replay;
  app.replay = null;
  for (const id of ["play", "pause", "step", "stop-replay", "frame"]) $(id).disabled = true;
  $("layer-threats").disabled = true;
  document.body.dataset.replayEnd = "false";
  if (was && app.mission && !quiet) { paintLayer(); layoutViews(); drawKey(); }
}

// ---------------------------------------------------------------------------- export
function shownMonteCarlo() {
  if (!app.plan || !app.mc) return null;
  const out = {};
  for (const s of Object.keys(app.plan.plans)) {
    for (const model of ["latent", "independent"]) {
      const rep = mcOf(s, model);
      if (rep) (out[s] = out[s] || {})[model] = rep;
    }
  }
  return Object.keys(out).length ? out : null;
}

async function exportReport() {
  const res = await api("/api/export", {mission: missionJSON(), team: team(),
    seed: Number($("sim-seed").value), monte_carlo_result: shownMonteCarlo()});
  const blob = await res.blob();
  const a = $("export-link");
  if (a.href) URL.revokeObjectURL(a.href);
  a.href = URL.createObjectURL(blob);
  a.download = `${app.mission.name || "mission"}-report.html`;
  a.hidden = false;
  a.click();
  setStatus(`report exported (${(blob.size / 1024).toFixed(0)} kB)`);
}

// ---------------------------------------------------------------------------- warm-up
async function watchWarmup() {
  const box = $("warmup");
  for (;;) {
    let w;
    try { w = (await api("/api/health")).warmup; } catch (e) { await sleep(1000); continue; }
    box.dataset.state = w.state;
    if (w.state === "running") {
      box.textContent = `warming up: compiling or loading kernels (${w.done}/${w.total}${w.step ? `, ${w.step}` : ""})…`;
      await sleep(500);
      continue;
    }
    box.textContent = w.state === "ready" ? `ready (kernels loaded in ${w.elapsed.toFixed(1)} s)` : `warm-up failed: ${w.error}; the first requests compile`;
    document.body.dataset.ready = "true";
    return;
  }
}

// ---------------------------------------------------------------------------- start
function toggleControls(show) {
  const hidden = show === undefined ? !document.body.classList.contains("controls-hidden") : !show;
  document.body.classList.toggle("controls-hidden", hidden);
  $("toggle-controls").setAttribute("aria-expanded", String(!hidden));
  setTimeout(layoutViews, 0);
}

function wire() {
  const sel = $("scenario");
  $("load").onclick = () => guarded("load", async () => {
    setMission(await api("/api/load", {scenario: sel.value, params: parseParams($("params").value)}));
  });
  $("load-file").onclick = () => guarded("load file", async () => {
    setMission(await api("/api/load", {file: $("file").value}));
  });
  $("save").onclick = () => guarded("save", async () => {
    const res = await api("/api/save", {mission: missionJSON(), path: $("file").value, n_uavs: Number($("n_uavs").value)});
    setStatus(`saved ${res.path} (${res.bytes} bytes)`);
    document.body.dataset.saved = res.path;
  });
  $("download").onclick = () => guarded("download", async () => {
    const res = await api("/api/download", {mission: missionJSON(), n_uavs: Number($("n_uavs").value)});
    const a = document.createElement("a");
    a.href = URL.createObjectURL(await res.blob()); a.download = `${app.mission.name}.npz`; a.click();
    setStatus("downloaded");
  });
  $("upload").onchange = () => guarded("upload", async () => {
    const f = $("upload").files[0];
    if (f) setMission(await api("/api/upload", await f.arrayBuffer(), true));
  });
  $("model").onchange = () => { app.mission.model = $("model").value; edited(); };
  for (const id of ["n_uavs", "c", "penalty", "k", "r_min"]) $(id).addEventListener("change", () => { drawKey(); edited(); });
  $("strategy").onchange = () => { layoutViews(); edited(); };
  for (const id of ["readings", "prior", "lethality"]) $(id).addEventListener("change", fuseReadings);
  for (const kind of ["origin", "target"]) for (const part of ["row", "col"]) $(`${kind}-${part}`).addEventListener("change", () => fieldEndpoint(kind));
  $("mc").onclick = () => guarded("Monte Carlo", runMonteCarlo);
  $("mc-cancel").onclick = () => cancelMonteCarlo("cancelled");
  $("fly").onclick = () => guarded("replay", fly);
  $("fly-cancel").onclick = () => { const id = app.replayJob; app.replayJob = null; $("fly-cancel").disabled = true; if (id) api(`/api/jobs/${id}/cancel`, {}).catch(() => {}); $("replay-info").textContent = "replay cancelled"; };
  $("play").onclick = play;
  $("pause").onclick = pause;
  $("step").onclick = () => { pause(); showFrame(app.replay.index + 1); };
  $("stop-replay").onclick = () => stopReplay();
  $("frame").oninput = () => { pause(); showFrame(Number($("frame").value)); };
  $("export").onclick = () => guarded("export", exportReport);
  $("undo").onclick = undo;
  $("redo").onclick = redo;
  $("zoom-in").onclick = () => { const v = app.views.list[0]; app.views.zoomAt(v, 1.5, v.w / 2, v.h / 2); };
  $("zoom-out").onclick = () => { const v = app.views.list[0]; app.views.zoomAt(v, 1 / 1.5, v.w / 2, v.h / 2); };
  $("zoom-fit").onclick = () => app.views.fit();
  for (const name of Object.keys(app.layers)) {
    $(`layer-${name}`).addEventListener("change", () => { app.layers[name] = $(`layer-${name}`).checked; requestRender(); });
  }
  $("toggle-controls").onclick = () => toggleControls();
  window.addEventListener("keydown", (ev) => {
    const typing = ev.target.matches && ev.target.matches("input:not([type=radio]):not([type=checkbox]):not([type=range]), select, textarea");
    if (typing || !(ev.ctrlKey || ev.metaKey)) return;
    const k = ev.key.toLowerCase();
    if (k === "z" && !ev.shiftKey) { undo(); ev.preventDefault(); }
    else if (k === "y" || (k === "z" && ev.shiftKey)) { redo(); ev.preventDefault(); }
  });
  // the views follow the size of the workspace and of the map's column (which shrinks when
  // the table grows, e.g. with more UAVs)
  let resizeTimer = null, lastSize = "";
  const observer = new ResizeObserver(() => {
    const size = `${$("workspace").clientWidth}x${$("workspace").clientHeight}x${$("map-panel").clientWidth}`;
    if (size === lastSize) return;
    lastSize = size;
    app.layoutPending = true;
    clearTimeout(resizeTimer); resizeTimer = setTimeout(layoutViews, 60);
  });
  observer.observe($("workspace"));
  observer.observe($("map-panel"));
}

async function start() {
  app.info = await api("/api/info");
  if (!app.token) app.token = app.info.token;
  if (window.innerWidth < 1000) toggleControls(false);
  const sel = $("scenario");
  for (const name of app.info.scenarios) {
    const o = document.createElement("option"); o.textContent = name; sel.append(o);
  }
  const src = app.info.mission.source;
  if (src && src.scenario) sel.value = src.scenario;
  const hint = () => { $("params").placeholder = app.info.parameter_hints[sel.value] || "key=value …"; };
  sel.addEventListener("change", hint); hint();
  drawRamp($("ramp"));
  app.views = new Views($("canvases"), {
    grid, cellOf, tool, paintAt, setEndpoint, strokeEnd, hover,
    origin: () => app.mission.origin, target: () => app.mission.target,
    render: renderView, viewChanged: requestRender, readOnly: () => false,
    announce: (cell) => { $("cursor-live").textContent = describe(cell); },
  });
  wire();
  watchWarmup();
  setMission({mission: app.info.mission});
  fuseReadings();
}

// Client coordinates of a cell's centre in the first view (used by the browser tests).
app.cellToClient = function (cell, viewIndex = 0) {
  const view = app.views.list[viewIndex];
  const rect = view.canvas.getBoundingClientRect();
  const t = transform(grid(), view.w, view.h, app.views.viewport);
  const [px, py] = toPixel(t, ...center(grid(), cell));
  return [rect.left + px * rect.width / view.w, rect.top + py * rect.height / view.h];
};
app.undo = undo;
app.redo = redo;

// Back to the page as it opened: the first mission, every control at its default, no Monte
// Carlo, replay or history (the browser tests reuse one page through this).
app.reset = function () {
  if (app.replay) stopReplay(true);
  cancelMonteCarlo("");
  app.replayJob = null;
  for (const el of document.querySelectorAll("#controls input, #controls select, #map-toolbar input")) {
    if (el.type === "file") el.value = "";
    else if (el.type === "checkbox" || el.type === "radio") el.checked = el.defaultChecked;
    else if (el.tagName === "SELECT") { for (const o of el.options) o.selected = o.defaultSelected; }
    else el.value = el.defaultValue;
  }
  const src = app.info.mission.source;
  if (src && src.scenario) $("scenario").value = src.scenario;
  $("params").placeholder = app.info.parameter_hints[$("scenario").value] || "key=value …";
  for (const name of Object.keys(app.layers)) app.layers[name] = true;
  app.mc = null;
  $("mc-progress").hidden = true; $("mc-text").textContent = ""; $("replay-info").textContent = "";
  $("export-link").hidden = true;
  for (const key of ["mc", "saved", "hover", "replayFrame"]) delete document.body.dataset[key];
  document.body.dataset.replayEnd = "false";
  setStatus("reset");
  setMission({mission: app.info.mission});
  fuseReadings();
};

start().catch((e) => setStatus(`cannot start: ${e.message}`, true));
