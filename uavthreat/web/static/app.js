// uavthreat serve: the mission-planning page. Plain JS, no build step, nothing fetched from
// outside the server. The page holds the mission (map, origin, target) and sends it with
// every request (docs/web.md); the server plans and evaluates with the library.
import {
  COLORS, MODELS, SQRT3, center, curve, drawChart, drawLegend, extent, locate, marker,
  polyline, renderMapLayer, toPixel, transform,
} from "./draw.js";

const $ = (id) => document.getElementById(id);

const app = {
  info: null,
  mission: null,      // {name, grid, p_kill (Float64Array), origin, target, model, source}
  plan: null,         // last /api/plan response
  mc: null,           // last finished Monte Carlo job result
  replay: null,       // {frames, summary, index, timer, beliefs}
  latency: [],        // ms from edit to redraw, one entry per served edit
  inflight: false,
  pending: null,      // time of the first edit not yet sent
  views: [],          // [{canvas, strategy}]
  mapLayer: null,     // offscreen canvas of the map at the view size
  mapDirty: true,
  seq: 0,
  replayInterval: 120, // ms per replay step
};
window.app = app;
app.geometry = {center, extent, locate};  // the grid layout, shared with the tests

// ---------------------------------------------------------------------------- helpers
function setStatus(text, error) {
  const s = $("status");
  s.textContent = text;
  s.classList.toggle("error", !!error);
}

async function api(path, body, raw) {
  const opts = body === undefined ? {} : {
    method: "POST",
    headers: {"content-type": raw ? "application/octet-stream" : "application/json"},
    body: raw ? body : JSON.stringify(body),
  };
  const res = await fetch(path, opts);
  const type = res.headers.get("content-type") || "";
  if (!res.ok) {
    let msg = res.statusText;
    if (type.includes("json")) msg = (await res.json()).error || msg;
    throw new Error(msg);
  }
  if (type.includes("json")) return res.json();
  return res;
}

function missionJSON() {
  const m = app.mission;
  return {name: m.name, grid: m.grid, p_kill: Array.from(m.p_kill), origin: m.origin,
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

// ---------------------------------------------------------------------------- drawing
function layoutViews() {
  const box = $("canvases");
  const all = $("strategy").value === "all" && !app.replay;
  const names = all ? app.info.strategies.filter((s) => s !== "all") : [all ? "all" : $("strategy").value];
  box.classList.toggle("multiples", all);
  box.innerHTML = "";
  app.views = [];
  const g = app.mission.grid;
  const [x0, x1, y0, y1] = extent(g);
  const width = Math.max(260, Math.floor((box.clientWidth || 800) / (all ? 2 : 1)) - 12);
  const height = Math.min(all ? 420 : 760, Math.round(width * (y1 - y0) / (x1 - x0)) + 8);
  for (const name of names) {
    const div = document.createElement("div");
    div.className = "view";
    const canvas = document.createElement("canvas");
    canvas.width = width; canvas.height = height;
    canvas.dataset.strategy = app.replay ? "replay" : name;
    canvas.dataset.testid = "view";
    const h = document.createElement("h3");
    h.textContent = app.replay ? "replay" : name;
    div.append(canvas, h);
    box.append(div);
    attachPointer(canvas);
    app.views.push({canvas, strategy: name, title: h, div});
  }
  app.mapDirty = true;
}

function cellIndex(rc) { return rc[0] * app.mission.grid.cols + rc[1]; }

function drawPlans() {
  const g = app.mission.grid;
  if (app.mapDirty || !app.mapLayer || app.mapLayer.width !== app.views[0].canvas.width) {
    app.mapLayer = renderMapLayer(app.mission.grid, app.views[0].canvas, app.mission.p_kill);
    app.mapDirty = false;
  }
  for (const view of app.views) {
    const ctx = view.canvas.getContext("2d");
    ctx.drawImage(app.mapLayer, 0, 0);
    const t = transform(app.mission.grid, view.canvas);
    const plan = app.plan && app.plan.plans[view.strategy];
    view.title.textContent = view.strategy;
    view.div.querySelector(".err")?.remove();
    if (plan && plan.error) {
      const e = document.createElement("div"); e.className = "err"; e.textContent = plan.error;
      view.div.append(e);
    } else if (!plan && app.plan) {
      view.title.textContent = `${view.strategy} (planning…)`;
    } else if (plan) {
      const m = plan.paths.length;
      plan.paths.forEach((cells, j) => {
        const width = 2 + 1.5 * (m - 1 - j);  // identical paths overlap: the first drawn widest
        const pts = cells.map((c) => center(g, c));
        if (plan.curves) {
          polyline(ctx, t, pts, 1, COLORS[j % COLORS.length], [3, 3]);
          curve(ctx, t, plan.curves[j].segments, width, COLORS[j % COLORS.length]);
        } else {
          polyline(ctx, t, pts, width, COLORS[j % COLORS.length]);
        }
      });
    }
    marker(ctx, t, app.mission.grid, cellIndex(app.mission.origin), "#ffd400", "O");
    marker(ctx, t, app.mission.grid, cellIndex(app.mission.target), "#7fdc7f", "T");
  }
}

// ---------------------------------------------------------------------------- numbers
function fmt(x) { return x.toFixed(6); }

function drawNumbers() {
  const box = $("table");
  box.innerHTML = "";
  if (!app.plan) return;
  const plans = app.plan.plans;
  const m = app.plan.team.n_uavs;
  const table = document.createElement("table");
  table.className = "numbers";
  let head = "<tr><th>strategy</th><th>model</th><th>method</th>";
  for (let j = 0; j <= m; j++) head += `<th>P(exactly ${j})</th>`;
  for (let k = 1; k <= m; k++) head += `<th>P(at least ${k})</th>`;
  table.innerHTML = `<thead>${head}</tr></thead>`;
  const body = document.createElement("tbody");
  for (const [strategy, plan] of Object.entries(plans)) {
    if (plan.error) {
      const tr = document.createElement("tr");
      const name = document.createElement("td"), msg = document.createElement("td");
      name.className = msg.className = "label";
      name.textContent = strategy; msg.textContent = plan.error; msg.colSpan = 2 * m + 3;
      tr.append(name, msg);
      body.append(tr);
      continue;
    }
    for (const model of MODELS) {
      const rep = plan.exact[model];
      const tr = document.createElement("tr");
      tr.dataset.strategy = strategy; tr.dataset.model = model; tr.dataset.method = "exact";
      let html = `<td class="label">${strategy}</td><td class="label">${model}</td><td class="label">exact</td>`;
      rep.distribution.forEach((p, j) => { html += `<td data-kind="exactly" data-j="${j}" data-value="${p}">${fmt(p)}</td>`; });
      for (let k = 1; k <= m; k++) {
        const p = rep.p_at_least[String(k)];
        html += `<td data-kind="at-least" data-j="${k}" data-value="${p}">${fmt(p)}</td>`;
      }
      tr.innerHTML = html;
      body.append(tr);
      const mc = app.mc && app.mc[strategy] && app.mc[strategy][model];
      if (mc && mc.n_uavs === m) {
        const row = document.createElement("tr");
        row.className = "mc";
        row.dataset.strategy = strategy; row.dataset.model = model; row.dataset.method = "monte-carlo";
        let h = `<td class="label">${strategy}</td><td class="label">${model}</td><td class="label">MC ${mc.episodes}, seed ${mc.seed}</td>`;
        mc.distribution.forEach((p, j) => { h += `<td data-kind="exactly" data-j="${j}" data-value="${p}">${fmt(p)}</td>`; });
        for (let k = 1; k <= m; k++) {
          const p = mc.p_at_least[String(k)], [lo, hi] = mc.interval_95[String(k)];
          h += `<td data-kind="at-least" data-j="${k}" data-value="${p}" title="95% Wilson interval">${fmt(p)} [${lo.toFixed(4)}, ${hi.toFixed(4)}]</td>`;
        }
        row.innerHTML = h;
        body.append(row);
      }
    }
  }
  table.append(body);
  box.append(table);
  drawChart($("chart"), plans, m);
}

// ---------------------------------------------------------------------------- planning loop
// An edit sets `pending`; one request is in flight at a time, and edits made meanwhile are
// sent together when it returns, so a drag of the brush never queues stale replans.
function edited() {
  if (app.pending === null) app.pending = performance.now();
  app.mapDirty = true;
  if (app.replay) stopReplay();
  drawPlans();
  replan();
}

// Side by side, the slower strategies (disjoint: a min-cost flow; optimize: a local search on
// the exact evaluator) are asked for after the fast ones are drawn, and skipped when a newer
// edit is waiting.
const PHASES = [["same", "sequential-penalty"], ["disjoint"], ["optimize"]];

async function replan() {
  if (app.inflight || app.pending === null) return;
  const started = app.pending;
  app.pending = null;
  app.inflight = true;
  const seq = ++app.seq;
  const settings = team();
  const phases = settings.strategy === "all" ? PHASES : [settings.strategy];
  const missionId = app.missionId;
  try {
    for (let i = 0; i < phases.length; i++) {
      const res = await api("/api/plan", {mission: missionJSON(), team: {...settings, strategy: phases[i]}});
      if (missionId !== app.missionId) break;  // another map was loaded meanwhile: replan it
      if (i === 0) app.plan = res;
      else Object.assign(app.plan.plans, res.plans);
      if (app.mc && app.mcSeq < seq) app.mc = null;  // Monte Carlo of paths no longer shown
      if (!app.replay) drawPlans();
      drawNumbers();
      const t = Object.values(app.plan.plans).map((p) => p.ms).filter((x) => x !== undefined);
      if (i === 0) {
        // measured at the next frame, once the drawing has been handed to the compositor
        await new Promise((r) => requestAnimationFrame(r));
        app.latency.push(performance.now() - started);
      }
      const ms = performance.now() - started;
      const more = i + 1 < phases.length && app.pending === null ? `, planning ${phases[i + 1].join(", ")}…` : "";
      setStatus(`replanned in ${ms.toFixed(0)} ms (planner ${t.map((x) => x.toFixed(1)).join(", ")} ms)${more}`);
      if (app.pending !== null) break;
    }
  } catch (e) {
    setStatus(e.message, true);
  } finally {
    app.inflight = false;
    if (app.pending !== null) replan();
    else document.body.dataset.planned = String(seq);
  }
}

// ---------------------------------------------------------------------------- editing
function tool() { return document.querySelector("input[name=tool]:checked").value; }

function paintAt(x, y) {
  const g = app.mission.grid, s = g.cell_size;
  const kind = tool();
  let value = kind === "erase" ? 0 : Number($("pvalue").value);
  if (kind === "readings") {
    if (app.fused === undefined) return false;
    value = app.fused;
  }
  if (!(value >= 0 && value <= 1)) { setStatus("P(S) must be in [0, 1]", true); return false; }
  const radius = Math.max(0, Number($("brush").value)) * s;
  const hit = locate(g, x, y);
  const rowH = g.kind === "square" ? s : s * SQRT3 / 2;
  const r0 = Math.max(0, Math.floor((y - radius) / rowH) - 1), r1 = Math.min(g.rows - 1, Math.ceil((y + radius) / rowH) + 1);
  const c0 = Math.max(0, Math.floor((x - radius) / s) - 1), c1 = Math.min(g.cols - 1, Math.ceil((x + radius) / s) + 1);
  let changed = false;
  for (let r = r0; r <= r1; r++) {
    for (let c = c0; c <= c1; c++) {
      const cell = r * g.cols + c;
      const [cx, cy] = center(g, cell);
      if (cell !== hit && Math.hypot(cx - x, cy - y) > radius) continue;
      if (cell === cellIndex(app.mission.origin) || cell === cellIndex(app.mission.target)) continue;
      if (app.mission.p_kill[cell] !== value) { app.mission.p_kill[cell] = value; changed = true; }
    }
  }
  return changed;
}

function pointerXY(canvas, ev) {
  const rect = canvas.getBoundingClientRect();
  const t = transform(app.mission.grid, canvas);
  const px = (ev.clientX - rect.left) * canvas.width / rect.width;
  const py = (ev.clientY - rect.top) * canvas.height / rect.height;
  return [(px - t.ox) / t.k, (py - t.oy) / t.k];
}

function attachPointer(canvas) {
  let down = false;
  const act = (ev) => {
    const [x, y] = pointerXY(canvas, ev);
    const kind = tool();
    if (kind === "origin" || kind === "target") {
      const cell = locate(app.mission.grid, x, y);
      if (cell < 0) return;
      const rc = [Math.floor(cell / app.mission.grid.cols), cell % app.mission.grid.cols];
      const other = kind === "origin" ? app.mission.target : app.mission.origin;
      if (rc[0] === other[0] && rc[1] === other[1]) { setStatus("origin and target must differ", true); return; }
      app.mission[kind] = rc;
      edited();
      return;
    }
    if (paintAt(x, y)) edited();
  };
  canvas.addEventListener("pointerdown", (ev) => { down = true; canvas.setPointerCapture(ev.pointerId); act(ev); });
  canvas.addEventListener("pointermove", (ev) => {
    if (down && tool() !== "origin" && tool() !== "target") act(ev);
  });
  const up = () => { down = false; };
  canvas.addEventListener("pointerup", up);
  canvas.addEventListener("pointercancel", up);
}

// Client coordinates of a cell's centre in the first view (used by the browser tests).
app.cellToClient = function (cell) {
  const canvas = app.views[0].canvas;
  const rect = canvas.getBoundingClientRect();
  const t = transform(app.mission.grid, canvas);
  const [x, y] = center(app.mission.grid, cell);
  const [px, py] = toPixel(t, x, y);
  return [rect.left + px * rect.width / canvas.width, rect.top + py * rect.height / canvas.height];
};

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
  app.mission = {...m, p_kill: Float64Array.from(m.p_kill)};
  $("model").value = m.model;
  if (data.n_uavs) $("n_uavs").value = Math.min(8, data.n_uavs);
  const g = m.grid;
  const extra = data.events ? `, ${data.events} scripted event(s)` : "";
  $("map-info").textContent = `${m.name}: ${g.kind} ${g.rows}x${g.cols}${g.connectivity ? ` (${g.connectivity}-connected)` : ""}, cell ${g.cell_size} m${extra}`;
  app.plan = null; app.mc = null;
  if (app.replay) stopReplay();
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

// ---------------------------------------------------------------------------- Monte Carlo
async function runMonteCarlo() {
  const bar = $("mc-progress");
  const job = await api("/api/montecarlo", {mission: missionJSON(), team: team(),
    monte_carlo: {episodes: Number($("episodes").value), seed: Number($("mc-seed").value)}});
  bar.hidden = false; bar.max = job.total; bar.value = 0;
  const seq = app.seq;
  for (;;) {
    const s = await api(`/api/jobs/${job.job}`);
    bar.value = s.done;
    $("mc-text").textContent = `${s.status}: ${s.done}/${s.total} runs, ${s.elapsed.toFixed(1)} s`;
    if (s.status === "done") {
      app.mc = s.result; app.mcSeq = seq;
      app.mcSettings = s.settings;
      drawNumbers();
      setStatus(`Monte Carlo done: ${s.settings.episodes} episodes per strategy and model`);
      break;
    }
    if (s.status !== "running") throw new Error(s.error || s.status);
    await new Promise((r) => setTimeout(r, 200));
  }
}

// ---------------------------------------------------------------------------- replay
async function fly() {
  const pilot = $("pilot").value === "model"
    ? {kind: "model", model: $("model-path").value}
    : {kind: "reference", strategy: $("strategy").value === "same" ? "same" : ($("strategy").value === "disjoint" ? "disjoint" : "sequential-penalty"),
       penalty: numberOrNull("penalty") ?? 1, c: Number($("c").value)};
  const body = {mission: missionJSON(), n_uavs: Number($("n_uavs").value), seed: Number($("sim-seed").value), pilot};
  const every = numberOrNull("report-every");
  if (every !== null) body.report_every = every;
  const speed = numberOrNull("threat-speed");
  if (speed !== null) body.threat_speed = speed;
  const res = await api("/api/simulate", body);
  // belief and threats are sent when they change: carry them forward frame by frame
  let belief = app.mission.p_kill, threats = [], plans = {};
  for (const f of res.frames) {
    if (f.belief) belief = Float64Array.from(f.belief);
    if (f.threats) threats = f.threats;
    if (f.plans) plans = {...plans, ...f.plans};
    f._belief = belief; f._threats = threats; f._plans = plans;
  }
  stopReplay();
  app.replay = {frames: res.frames, summary: res.summary, index: 0, timer: null, layer: null, layerFor: null};
  layoutViews();
  for (const id of ["play", "pause", "step", "stop-replay", "frame"]) $(id).disabled = false;
  $("frame").max = res.frames.length - 1;
  showFrame(0);
  setStatus(`episode flown: ${res.summary.steps} steps, ${res.summary.arrived} arrived, ${res.summary.neutralised} neutralised, ${res.summary.replans} replan(s)`);
}

function showFrame(i) {
  const rp = app.replay;
  if (!rp) return;
  rp.index = Math.max(0, Math.min(rp.frames.length - 1, i));
  const f = rp.frames[rp.index];
  const view = app.views[0];
  if (rp.layerFor !== f._belief) {
    rp.layer = renderMapLayer(app.mission.grid, view.canvas, f._belief);
    rp.layerFor = f._belief;
  }
  const ctx = view.canvas.getContext("2d");
  ctx.drawImage(rp.layer, 0, 0);
  const t = transform(app.mission.grid, view.canvas);
  const g = app.mission.grid;
  // true threats: small dark crosses
  ctx.strokeStyle = "#600"; ctx.lineWidth = 1.5;
  const d = Math.max(2, 0.25 * g.cell_size * t.k);
  for (const cell of f._threats) {
    const [px, py] = toPixel(t, ...center(g, cell));
    ctx.beginPath(); ctx.moveTo(px - d, py - d); ctx.lineTo(px + d, py + d); ctx.moveTo(px + d, py - d); ctx.lineTo(px - d, py + d); ctx.stroke();
  }
  const m = f.positions.length;
  for (let u = 0; u < m; u++) {
    const plan = f._plans[String(u)];
    if (plan && f.active[u]) polyline(ctx, t, plan.map((c) => center(g, c)), 1.5, COLORS[u % COLORS.length], [4, 3]);
    const trail = rp.frames.slice(0, rp.index + 1).map((fr) => center(g, fr.positions[u]));
    polyline(ctx, t, trail, 2.5, COLORS[u % COLORS.length]);
  }
  marker(ctx, t, app.mission.grid, cellIndex(app.mission.origin), "#ffd400", "O");
  marker(ctx, t, app.mission.grid, cellIndex(app.mission.target), "#7fdc7f", "T");
  for (let u = 0; u < m; u++) {
    const [px, py] = toPixel(t, ...center(g, f.positions[u]));
    const r = Math.max(4, 0.4 * g.cell_size * t.k);
    ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI);
    ctx.fillStyle = f.neutralised[u] ? "#000" : COLORS[u % COLORS.length];
    ctx.fill(); ctx.strokeStyle = "#fff"; ctx.lineWidth = 1.5; ctx.stroke();
  }
  const flying = f.active.filter(Boolean).length, arrived = f.arrived.filter(Boolean).length;
  const dead = f.neutralised.filter(Boolean).length;
  const last = rp.index === rp.frames.length - 1;
  $("frame").value = rp.index;
  const stale = f.belief_changed ? " (belief not sent: replay too large)" : "";
  $("replay-info").textContent = `step ${f.t}/${rp.frames.length - 1}: ${flying} flying, ${arrived} arrived, ${dead} neutralised${f.report ? " - report: the map changed" + stale : ""}${f.plans && rp.index > 0 ? " - replanned" : ""}${last ? " (end)" : ""}`;
  view.title.textContent = `replay, step ${f.t}`;
  document.body.dataset.replayFrame = String(rp.index);
  document.body.dataset.replayEnd = String(last);
  if (last) pause();
}

function play() {
  const rp = app.replay;
  if (!rp || rp.timer) return;
  if (rp.index >= rp.frames.length - 1) showFrame(0);
  rp.timer = setInterval(() => showFrame(rp.index + 1), app.replayInterval);
}

function pause() {
  if (app.replay && app.replay.timer) { clearInterval(app.replay.timer); app.replay.timer = null; }
}

function stopReplay() {
  pause();
  app.replay = null;
  for (const id of ["play", "pause", "step", "stop-replay", "frame"]) $(id).disabled = true;
  document.body.dataset.replayEnd = "false";
  if (app.mission) { layoutViews(); drawPlans(); }
}

// ---------------------------------------------------------------------------- export
async function exportReport() {
  const res = await api("/api/export", {mission: missionJSON(), team: team(),
    seed: Number($("sim-seed").value), monte_carlo_result: app.mc || null});
  const blob = await res.blob();
  const a = $("export-link");
  if (a.href) URL.revokeObjectURL(a.href);
  a.href = URL.createObjectURL(blob);
  a.download = `${app.mission.name || "mission"}-report.html`;
  a.hidden = false;
  a.click();
  setStatus(`report exported (${(blob.size / 1024).toFixed(0)} kB)`);
}

// ---------------------------------------------------------------------------- start
async function start() {
  app.info = await api("/api/info");
  const sel = $("scenario");
  for (const name of app.info.scenarios) {
    const o = document.createElement("option"); o.textContent = name; sel.append(o);
  }
  const src = app.info.mission.source;
  if (src && src.scenario) sel.value = src.scenario;
  const hint = () => { $("params").placeholder = app.info.parameter_hints[sel.value] || "key=value …"; };
  sel.addEventListener("change", hint); hint();
  drawLegend($("legend"));
  setMission({mission: app.info.mission});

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
  for (const id of ["n_uavs", "c", "penalty", "k", "r_min"]) $(id).addEventListener("change", edited);
  $("strategy").onchange = () => { layoutViews(); edited(); };
  for (const id of ["readings", "prior", "lethality"]) $(id).addEventListener("change", fuseReadings);
  fuseReadings();
  $("mc").onclick = () => guarded("Monte Carlo", runMonteCarlo);
  $("fly").onclick = () => guarded("replay", fly);
  $("play").onclick = play;
  $("pause").onclick = pause;
  $("step").onclick = () => { pause(); showFrame(app.replay.index + 1); };
  $("stop-replay").onclick = stopReplay;
  $("frame").oninput = () => { pause(); showFrame(Number($("frame").value)); };
  $("export").onclick = () => guarded("export", exportReport);
  window.addEventListener("resize", () => { if (app.replay) { app.replay.layerFor = null; layoutViews(); showFrame(app.replay.index); } else { layoutViews(); drawPlans(); } });
}

start().catch((e) => setStatus(`cannot start: ${e.message}`, true));
