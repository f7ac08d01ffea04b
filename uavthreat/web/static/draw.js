// Drawing for the planning page: the grid geometry of uavthreat_env.grid, the P(S) colour
// ramp, the map and threat layers, haloed paths and §6.2 curves, markers, the legend and the
// bar chart. No page state here: every function takes what it draws.
"use strict";

export const SQRT3 = Math.sqrt(3);
// UAV colours: dark enough to read on the white halo (contrast >= 4.5:1 against white); the
// report uses the same (uavthreat/web/export.py UAV_COLORS).
export const COLORS = ["#1f4e9c", "#b34700", "#1b7a34", "#6a1b9a", "#00707a", "#a3144e", "#5d4037", "#37474f"];
// Strategy colours of the chart: light tints, unlike any UAV colour (export.py STRATEGY_COLORS).
export const STRATEGY_COLORS = {
  "same": "#8c8c8c", "sequential-penalty": "#e5a82e", "disjoint": "#5fb3d9", "optimize": "#b08fd6",
};
export const MODELS = ["latent", "independent"];
export const HALO = "#ffffff";
export const RIM = [0, 0, 0, 0.55];  // rgba of the thin dark edge around the halo

// Eq. 2 P(S) in [0, 1] -> colour: white, through reds, to black at 1 (impassable).
export function color(p) {
  if (p >= 1) return [0, 0, 0];
  const t = Math.max(0, Math.min(1, p));
  return [255 - 70 * t, 255 - 240 * t, 255 - 230 * t].map(Math.round);
}

// WCAG contrast of two sRGB colours ([r, g, b] 0..255).
export function luminance([r, g, b]) {
  const f = (v) => { v /= 255; return v <= 0.04045 ? v / 12.92 : ((v + 0.055) / 1.055) ** 2.4; };
  return 0.2126 * f(r) + 0.7152 * f(g) + 0.0722 * f(b);
}
export function contrast(a, b) {
  const [hi, lo] = [luminance(a), luminance(b)].sort((x, y) => y - x);
  return (hi + 0.05) / (lo + 0.05);
}
export function hexRGB(hex) { return [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16)); }
// The best contrast a haloed path has against the map at P(S) = p: its white halo or its
// dark rim (drawn over the map colour with alpha RIM[3]).
export function haloContrast(p) {
  const bg = color(p), a = RIM[3];
  const rim = bg.map((v, i) => (1 - a) * v + a * RIM[i]);
  return Math.max(contrast(hexRGB(HALO), bg), contrast(rim, bg));
}

// ---------------------------------------------------------------------------- geometry
// Same layout as uavthreat_env.grid: square cell (r, c) spans [c, c+1) x [r, r+1) cells;
// pointy-top hex "odd-r" rows; y grows with the row, drawn downwards (row 0 at the top).
export function extent(g) {
  const s = g.cell_size;
  if (g.kind === "square") return [0, g.cols * s, 0, g.rows * s];
  const rad = s / SQRT3;
  return [0, s * (g.cols + (g.rows > 1 ? 0.5 : 0)), 0, s * SQRT3 / 2 * (g.rows - 1) + 2 * rad];
}

export function center(g, cell) {
  const r = Math.floor(cell / g.cols), c = cell % g.cols, s = g.cell_size;
  if (g.kind === "square") return [(c + 0.5) * s, (r + 0.5) * s];
  return [s * (c + 0.5 + 0.5 * (r % 2)), s * SQRT3 / 2 * r + s / SQRT3];
}

export function locate(g, x, y) {
  const s = g.cell_size;
  if (g.kind === "square") {
    const c = Math.floor(x / s), r = Math.floor(y / s);
    return r >= 0 && r < g.rows && c >= 0 && c < g.cols ? r * g.cols + c : -1;
  }
  const base = Math.floor((y - s / SQRT3) / (s * SQRT3 / 2));
  let best = -1, bestD = Infinity;
  for (const r of [base, base + 1]) {
    for (const dc of [-1, 0, 1]) {
      const c = Math.floor(x / s - 0.5 * (((r % 2) + 2) % 2)) + dc;
      if (r < 0 || r >= g.rows || c < 0 || c >= g.cols) continue;
      const [cx, cy] = center(g, r * g.cols + c);
      const d = Math.hypot(x - cx, y - cy);
      if (d < bestD) { bestD = d; best = r * g.cols + c; }
    }
  }
  if (best < 0) return -1;
  // a point nearest to a boundary cell's centre may still lie outside its hexagon
  const [cx, cy] = center(g, best);
  const rad = s / SQRT3, dx = Math.abs(x - cx), dy = Math.abs(y - cy), eps = 1e-9 * rad;
  return dx <= rad * SQRT3 / 2 + eps && dx / SQRT3 + dy <= rad + eps ? best : -1;
}

// World -> canvas (CSS pixels): the map fitted into w x h, then zoomed by viewport.zoom
// around the world point (viewport.cx, viewport.cy) placed at the canvas centre.
export function transform(g, w, h, viewport) {
  const [x0, x1, y0, y1] = extent(g);
  const pad = 14;  // room for the origin and target markers at the map's edge
  const k0 = Math.min((w - 2 * pad) / (x1 - x0), (h - 2 * pad) / (y1 - y0));
  const vp = viewport || {zoom: 1, cx: (x0 + x1) / 2, cy: (y0 + y1) / 2};
  const k = k0 * vp.zoom;
  return {k, k0, ox: w / 2 - vp.cx * k, oy: h / 2 - vp.cy * k, w, h};
}

export function toPixel(t, x, y) { return [t.ox + x * t.k, t.oy + y * t.k]; }
export function toWorld(t, px, py) { return [(px - t.ox) / t.k, (py - t.oy) / t.k]; }
export function cellPixels(g, t) { return g.cell_size * t.k; }

// ---------------------------------------------------------------------------- map layers
// A raster of per-cell colours, drawn scaled without smoothing and updated cell by cell after
// an edit: one pixel per cell for square grids; for hexagons two pixels per cell, each row
// shifted by one (the "brick" layout of odd-r hexagons), and the exact hexagons of the cells
// in view once they are large enough on screen to show their shape.
const HEX_EXACT_PX = 12;

export class CellLayer {
  constructor(g) {
    this.g = g;
    this.n = g.rows * g.cols;
    this.hex = g.kind !== "square";
    this.small = document.createElement("canvas");
    this.small.width = this.hex ? 2 * g.cols + 1 : g.cols; this.small.height = g.rows;
    this.ctx = this.small.getContext("2d");
    this.img = this.ctx.createImageData(this.small.width, this.small.height);
    this.rgba = new Uint8ClampedArray(4 * this.n);
    this.version = 0;
  }

  // paint(i) -> [r, g, b, a] for every cell (or only `cells`)
  fill(paint, cells) {
    const d = this.rgba, px = this.img.data, g = this.g, W = this.small.width;
    const each = (i) => {
      const c = paint(i), a = c.length > 3 ? c[3] : 255;
      d[4 * i] = c[0]; d[4 * i + 1] = c[1]; d[4 * i + 2] = c[2]; d[4 * i + 3] = a;
      const r = Math.floor(i / g.cols), col = i % g.cols;
      const first = this.hex ? r * W + 2 * col + (r % 2) : i;
      for (let k = 0; k < (this.hex ? 2 : 1); k++) {
        const o = 4 * (first + k);
        px[o] = c[0]; px[o + 1] = c[1]; px[o + 2] = c[2]; px[o + 3] = a;
      }
    };
    if (cells) for (const i of cells) each(i); else for (let i = 0; i < this.n; i++) each(i);
    if (cells && cells.length < this.n / 8) {
      let r0 = g.rows, r1 = -1, c0 = W, c1 = -1;
      for (const i of cells) {
        const r = Math.floor(i / g.cols), c = this.hex ? 2 * (i % g.cols) + (r % 2) : i % g.cols;
        r0 = Math.min(r0, r); r1 = Math.max(r1, r); c0 = Math.min(c0, c); c1 = Math.max(c1, c + (this.hex ? 1 : 0));
      }
      if (r1 >= 0) this.ctx.putImageData(this.img, 0, 0, c0, r0, c1 - c0 + 1, r1 - r0 + 1);
    } else {
      this.ctx.putImageData(this.img, 0, 0);
    }
    this.version++;
  }

  draw(ctx, t) {
    const g = this.g, s = g.cell_size;
    ctx.imageSmoothingEnabled = false;
    if (!this.hex) {
      const [px, py] = toPixel(t, 0, 0);
      ctx.drawImage(this.small, px, py, g.cols * s * t.k, g.rows * s * t.k);
      return;
    }
    if (cellPixels(g, t) >= HEX_EXACT_PX) { this.drawHexagons(ctx, t); return; }
    const rad = s / SQRT3, [px, py] = toPixel(t, 0, 0.25 * rad);
    ctx.drawImage(this.small, px, py, this.small.width * s / 2 * t.k, g.rows * 1.5 * rad * t.k);
  }

  drawHexagons(ctx, t) {
    const g = this.g, rad = g.cell_size / SQRT3, d = this.rgba;
    const off = [0, 1, 2, 3, 4, 5].map((i) => {
      const a = Math.PI / 180 * (30 + 60 * i);
      return [rad * Math.cos(a) * t.k, rad * Math.sin(a) * t.k];
    });
    // only the rows and columns in view
    const [wx0, wy0] = toWorld(t, 0, 0), [wx1, wy1] = toWorld(t, t.w, t.h);
    const rowH = g.cell_size * SQRT3 / 2;
    const r0 = Math.max(0, Math.floor((wy0 - 2 * rad) / rowH)), r1 = Math.min(g.rows - 1, Math.ceil(wy1 / rowH));
    const c0 = Math.max(0, Math.floor(wx0 / g.cell_size) - 1), c1 = Math.min(g.cols - 1, Math.ceil(wx1 / g.cell_size));
    for (let r = r0; r <= r1; r++) {
      for (let c = c0; c <= c1; c++) {
        const i = r * g.cols + c;
        if (d[4 * i + 3] === 0) continue;
        const [cx, cy] = toPixel(t, ...center(g, i));
        ctx.fillStyle = `rgba(${d[4 * i]},${d[4 * i + 1]},${d[4 * i + 2]},${d[4 * i + 3] / 255})`;
        ctx.beginPath();
        ctx.moveTo(cx + off[0][0], cy + off[0][1]);
        for (let j = 1; j < 6; j++) ctx.lineTo(cx + off[j][0], cy + off[j][1]);
        ctx.closePath(); ctx.fill();
      }
    }
  }
}

// True threats of a replay frame: a translucent raster on small cells, crosses on large ones.
export function drawThreats(ctx, t, g, layer, cells) {
  const px = cellPixels(g, t);
  if (px < 7 || cells.length > 4000) { layer.draw(ctx, t); return; }
  ctx.strokeStyle = "#3b0057"; ctx.lineWidth = 1.5;
  const d = Math.max(2, 0.25 * px);
  ctx.beginPath();
  for (const cell of cells) {
    const [x, y] = toPixel(t, ...center(g, cell));
    if (x < -d || y < -d || x > t.w + d || y > t.h + d) continue;
    ctx.moveTo(x - d, y - d); ctx.lineTo(x + d, y + d); ctx.moveTo(x + d, y - d); ctx.lineTo(x - d, y + d);
  }
  ctx.stroke();
}

// ---------------------------------------------------------------------------- paths
// Points of a §6.2 curve (lines and arcs of radius r_min) in world coordinates; the view maps
// x and y with the same positive scale, so the library's angles are the canvas's angles.
export function curvePoints(segments, step) {
  const pts = [];
  for (const seg of segments) {
    if (seg.line) {
      const [x0, y0, x1, y1] = seg.line;
      if (!pts.length) pts.push([x0, y0]);
      pts.push([x1, y1]);
    } else {
      const [cx, cy, r, a0, a1raw, dir] = seg.arc;
      let a1 = a1raw;
      if (dir > 0 && a1 < a0) a1 += 2 * Math.PI;
      if (dir < 0 && a1 > a0) a1 -= 2 * Math.PI;
      const n = Math.max(2, Math.ceil(Math.abs(a1 - a0) * r / step) + 1);
      for (let i = pts.length ? 1 : 0; i < n; i++) {
        const a = a0 + (a1 - a0) * i / (n - 1);
        pts.push([cx + r * Math.cos(a), cy + r * Math.sin(a)]);
      }
    }
  }
  return pts;
}

// A pixel polyline moved sideways by `d` pixels (mitred joins, limited at sharp turns), so
// the paths of a team that share cells are drawn side by side instead of on top of each other.
export function offsetPolyline(px, d) {
  if (!d || px.length < 2) return px;
  const out = [];
  const normal = (a, b) => {
    const dx = b[0] - a[0], dy = b[1] - a[1], L = Math.hypot(dx, dy) || 1;
    return [-dy / L, dx / L];
  };
  for (let i = 0; i < px.length; i++) {
    const n0 = i > 0 ? normal(px[i - 1], px[i]) : null, n1 = i < px.length - 1 ? normal(px[i], px[i + 1]) : null;
    let nx, ny, s = 1;
    if (n0 && n1) {
      nx = n0[0] + n1[0]; ny = n0[1] + n1[1];
      const L = Math.hypot(nx, ny);
      if (L < 1e-6) { nx = n1[0]; ny = n1[1]; } else { nx /= L; ny /= L; s = Math.min(2, 1 / Math.max(0.5, nx * n1[0] + ny * n1[1])); }
    } else { [nx, ny] = n0 || n1; }
    out.push([px[i][0] + nx * d * s, px[i][1] + ny * d * s]);
  }
  return out;
}

function strokePx(ctx, px, width, colour, dash) {
  if (px.length < 2) return;
  ctx.beginPath();
  ctx.setLineDash(dash || []);
  ctx.lineWidth = width; ctx.strokeStyle = colour;
  ctx.moveTo(px[0][0], px[0][1]);
  for (let i = 1; i < px.length; i++) ctx.lineTo(px[i][0], px[i][1]);
  ctx.stroke();
  ctx.setLineDash([]);
}

// Paths drawn as coloured cores on a white halo with a thin dark rim, readable on every P(S)
// colour (haloContrast). items: [{pts (world), width, colour, dash, offset (pixels)}]. All
// rims, then all halos, then all cores: paths side by side keep every core visible.
export function haloPaths(ctx, t, items) {
  const px = items.map((it) => offsetPolyline(it.pts.map(([x, y]) => toPixel(t, x, y)), it.offset || 0));
  ctx.lineJoin = "round"; ctx.lineCap = "round";
  items.forEach((it, i) => strokePx(ctx, px[i], it.width + 4, `rgba(${RIM.join(",")})`, it.dash));
  items.forEach((it, i) => strokePx(ctx, px[i], it.width + 2.5, HALO, it.dash));
  items.forEach((it, i) => strokePx(ctx, px[i], it.width, it.colour, it.dash));
}

// Sideways offsets [px] of m paths, so that shared stretches show every UAV's colour.
export function pathOffsets(m, cellPx, width) {
  const spacing = Math.max(1.5, Math.min(width + 1, 0.8 * cellPx / Math.max(1, m)));
  return Array.from({length: m}, (_, j) => (j - (m - 1) / 2) * spacing);
}

export function marker(ctx, t, g, cell, fill, label, ghost) {
  const [x, y] = center(g, cell);
  const [px, py] = toPixel(t, x, y);
  const r = markerRadius(g, t);
  ctx.globalAlpha = ghost ? 0.6 : 1;
  ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI);
  ctx.fillStyle = fill; ctx.fill(); ctx.lineWidth = 2; ctx.strokeStyle = "#000"; ctx.stroke();
  ctx.font = "bold 11px sans-serif";
  const lx = px + r + 10 > t.w ? px - r - 10 : px + r + 2;  // inside the view
  ctx.lineWidth = 3; ctx.strokeStyle = "#fff"; ctx.strokeText(label, lx, py + 4);
  ctx.fillStyle = "#000"; ctx.fillText(label, lx, py + 4);
  ctx.globalAlpha = 1;
}
export function markerRadius(g, t) { return Math.min(12, Math.max(6, 0.45 * cellPixels(g, t))); }

// The keyboard cursor: the cell's outline, dashed black on white.
export function cursorCell(ctx, t, g, cell) {
  const [x, y] = toPixel(t, ...center(g, cell));
  const h = Math.max(5, cellPixels(g, t) / 2);
  ctx.lineWidth = 3; ctx.strokeStyle = "#fff"; ctx.strokeRect(x - h, y - h, 2 * h, 2 * h);
  ctx.setLineDash([3, 2]); ctx.lineWidth = 1.5; ctx.strokeStyle = "#000"; ctx.strokeRect(x - h, y - h, 2 * h, 2 * h);
  ctx.setLineDash([]);
}

export function uavDisc(ctx, t, g, cell, colour, dead) {
  const [px, py] = toPixel(t, ...center(g, cell));
  const r = Math.max(4, Math.min(9, 0.4 * cellPixels(g, t)));
  ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI);
  ctx.fillStyle = dead ? "#000" : colour; ctx.fill();
  ctx.strokeStyle = "#fff"; ctx.lineWidth = 2; ctx.stroke();
}

// ---------------------------------------------------------------------------- legends
export function drawRamp(canvas) {
  const w = canvas.width, h = canvas.height, ctx = canvas.getContext("2d");
  for (let x = 0; x < w; x++) {
    const [r, g, b] = color(x / (w - 1) * 0.999);
    ctx.fillStyle = `rgb(${r},${g},${b})`; ctx.fillRect(x, 0, 1, h);
  }
}

// A small canvas with a haloed line sample in a UAV's colour (the UAV key).
export function uavSwatch(colour) {
  const c = document.createElement("canvas");
  c.width = 26; c.height = 12;
  const ctx = c.getContext("2d");
  ctx.fillStyle = "rgb(213,111,117)"; ctx.fillRect(0, 0, 26, 12);  // P(S) = 0.6 behind it
  haloPaths(ctx, {k: 1, ox: 0, oy: 0}, [{pts: [[3, 6], [23, 6]], width: 2.5, colour}]);
  return c;
}

// ---------------------------------------------------------------------------- chart
// Bars of P(at least k) per strategy (its colour) and model (latent solid, independent
// light), with each Monte Carlo estimate and its 95% Wilson interval as an error bar.
// `mc(strategy, model)` gives the Monte Carlo report shown beside the plan, or null.
export function drawChart(box, plans, m, mc) {
  const names = Object.keys(plans).filter((s) => !plans[s].error && plans[s].exact);
  box.innerHTML = "";
  if (!names.length) return;
  const bar = names.length <= 2 ? 20 : 14, gap = 12, group = bar * 2 * names.length + gap;
  const W = 46 + group * m, H = 150, top = 10, base = 124;
  const y = (p) => base - (base - top) * p;
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("viewBox", `0 0 ${W} ${H}`);
  svg.setAttribute("width", W); svg.setAttribute("height", H);
  svg.setAttribute("role", "img");
  svg.setAttribute("aria-label", "P(at least k arrive) per strategy and model");
  const add = (tag, attrs, text, parent) => {
    const e = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    (parent || svg).append(e); return e;
  };
  for (const p of [0, 0.5, 1]) {
    add("line", {x1: 34, y1: y(p), x2: W, y2: y(p), stroke: "#ddd"});
    add("text", {x: 4, y: y(p) + 4, "font-size": 10}, p.toFixed(1));
  }
  for (let k = 1; k <= m; k++) {
    const gx = 40 + (k - 1) * group;
    add("text", {x: gx, y: base + 16, "font-size": 10}, `≥ ${k}`);
    names.forEach((s, i) => MODELS.forEach((model, mi) => {
      const p = plans[s].exact[model].p_at_least[String(k)];
      const x = gx + (2 * i + mi) * bar, colour = STRATEGY_COLORS[s] || "#999";
      const r = add("rect", {x, y: y(p), width: bar - 2, height: (base - top) * p, fill: colour,
        "fill-opacity": mi === 0 ? 1 : 0.4, stroke: colour, "data-strategy": s, "data-model": model, "data-k": k});
      add("title", {}, `${s}, ${model}: exact ${p.toFixed(6)}`, r);
      const rep = mc(s, model);
      if (rep) {
        const [lo, hi] = rep.interval_95[String(k)], est = rep.p_at_least[String(k)];
        const cx = x + (bar - 2) / 2;
        const gbar = add("g", {class: "errorbar", "data-strategy": s, "data-model": model, "data-k": k});
        add("line", {x1: cx, x2: cx, y1: y(lo), y2: y(hi), stroke: "#000", "stroke-width": 1.5}, undefined, gbar);
        for (const v of [lo, hi]) add("line", {x1: cx - 3.5, x2: cx + 3.5, y1: y(v), y2: y(v), stroke: "#000"}, undefined, gbar);
        const dot = add("circle", {cx, cy: y(est), r: 2.2, fill: "#000"}, undefined, gbar);
        add("title", {}, `${s}, ${model}: Monte Carlo ${est.toFixed(6)} [${lo.toFixed(6)}, ${hi.toFixed(6)}]`, dot);
      }
    }));
  }
  const legend = document.createElement("div");
  legend.className = "chart-legend";
  for (const s of names) {
    const key = document.createElement("span"), sw = document.createElement("span");
    key.className = "key"; sw.className = "swatch"; sw.style.background = STRATEGY_COLORS[s] || "#999";
    key.append(sw, document.createTextNode(s));
    legend.append(key);
  }
  const note = document.createElement("span");
  note.className = "key note";
  note.textContent = "solid latent, light independent; black: Monte Carlo with 95% interval";
  legend.append(note);
  box.append(svg, legend);
}
