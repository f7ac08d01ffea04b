// Drawing for the planning page: the grid geometry of uavthreat_env.grid, the P(S) colour
// ramp, map layers, paths and §6.2 curves, the legend and the bar chart. No page state here.
"use strict";

export const SQRT3 = Math.sqrt(3);
export const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#17becf", "#e377c2", "#8c564b", "#bcbd22"];
export const MODELS = ["latent", "independent"];

// Eq. 2 P(S) in [0, 1] -> colour: white, through reds, to black at 1 (impassable).
export function color(p) {
  if (p >= 1) return [0, 0, 0];
  const t = Math.max(0, Math.min(1, p));
  return [255 - 70 * t, 255 - 240 * t, 255 - 230 * t].map(Math.round);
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

export function transform(g, canvas) {
  const [x0, x1, y0, y1] = extent(g);
  const pad = 4;
  const k = Math.min((canvas.width - 2 * pad) / (x1 - x0), (canvas.height - 2 * pad) / (y1 - y0));
  return {k, ox: pad - x0 * k, oy: pad - y0 * k};
}

export function toPixel(t, x, y) { return [t.ox + x * t.k, t.oy + y * t.k]; }

// ---------------------------------------------------------------------------- drawing
export function renderMapLayer(g, canvas, pKill) {
  const layer = document.createElement("canvas");
  layer.width = canvas.width; layer.height = canvas.height;
  const ctx = layer.getContext("2d");
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, layer.width, layer.height);
  const t = transform(g, canvas);
  if (g.kind === "square") {
    const img = new ImageData(g.cols, g.rows);
    for (let i = 0; i < g.rows * g.cols; i++) {
      const [r, gg, b] = color(pKill[i]);
      img.data[4 * i] = r; img.data[4 * i + 1] = gg; img.data[4 * i + 2] = b; img.data[4 * i + 3] = 255;
    }
    const small = document.createElement("canvas");
    small.width = g.cols; small.height = g.rows;
    small.getContext("2d").putImageData(img, 0, 0);
    ctx.imageSmoothingEnabled = false;
    const [px, py] = toPixel(t, 0, 0);
    ctx.drawImage(small, px, py, g.cols * g.cell_size * t.k, g.rows * g.cell_size * t.k);
  } else {
    const rad = g.cell_size / SQRT3;
    const ang = [0, 1, 2, 3, 4, 5].map((i) => Math.PI / 180 * (30 + 60 * i));
    for (let i = 0; i < g.rows * g.cols; i++) {
      const [cx, cy] = center(g, i);
      const [r, gg, b] = color(pKill[i]);
      ctx.fillStyle = `rgb(${r},${gg},${b})`;
      ctx.beginPath();
      for (let j = 0; j < 6; j++) {
        const [px, py] = toPixel(t, cx + rad * Math.cos(ang[j]), cy + rad * Math.sin(ang[j]));
        if (j === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
      }
      ctx.closePath(); ctx.fill();
    }
  }
  return layer;
}

export function polyline(ctx, t, pts, width, colour, dash) {
  if (pts.length < 2) return;
  ctx.beginPath();
  ctx.setLineDash(dash || []);
  ctx.lineWidth = width; ctx.strokeStyle = colour;
  pts.forEach(([x, y], i) => {
    const [px, py] = toPixel(t, x, y);
    if (i === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
  });
  ctx.stroke();
  ctx.setLineDash([]);
}

// The §6.2 curve: straight pieces and arcs of radius r_min. The view maps x and y with the
// same positive scale, so the angles of the library's arcs are the canvas's angles.
export function curve(ctx, t, segments, width, colour) {
  ctx.beginPath();
  ctx.lineWidth = width; ctx.strokeStyle = colour;
  segments.forEach((seg, i) => {
    if (seg.line) {
      const [x0, y0, x1, y1] = seg.line;
      if (i === 0) ctx.moveTo(...toPixel(t, x0, y0));
      ctx.lineTo(...toPixel(t, x1, y1));
    } else {
      const [cx, cy, r, a0, a1, dir] = seg.arc;
      const [px, py] = toPixel(t, cx, cy);
      ctx.arc(px, py, r * t.k, a0, a1, dir < 0);
    }
  });
  ctx.stroke();
}

export function marker(ctx, t, g, cell, fill, label) {
  const [x, y] = center(g, cell);
  const [px, py] = toPixel(t, x, y);
  const r = Math.min(12, Math.max(5, 0.45 * g.cell_size * t.k));
  ctx.beginPath(); ctx.arc(px, py, r, 0, 2 * Math.PI);
  ctx.fillStyle = fill; ctx.fill(); ctx.lineWidth = 1.5; ctx.strokeStyle = "#000"; ctx.stroke();
  ctx.fillStyle = "#000"; ctx.font = "bold 11px sans-serif"; ctx.fillText(label, px + r + 2, py + 4);
}

export function drawLegend(box) {
  box.innerHTML = "";
  const c = document.createElement("canvas");
  c.width = 200; c.height = 12;
  const ctx = c.getContext("2d");
  for (let x = 0; x < 200; x++) {
    const [r, g, b] = color(x / 199);
    ctx.fillStyle = `rgb(${r},${g},${b})`; ctx.fillRect(x, 0, 1, 12);
  }
  const a = document.createElement("span"); a.textContent = "P(S) 0";
  const b = document.createElement("span"); b.textContent = "1 (black: impassable)";
  const keys = document.createElement("span");
  keys.className = "note";
  keys.textContent = "  O origin, T target; plans: solid refined curve (r_min), dashed cell path; replay: dashed current plans, crosses true threats, black discs neutralised";
  box.append(a, c, b, keys);
}

// Bars of P(at least k) per strategy, both models side by side (latent solid, independent light).
export function drawChart(box, plans, m) {
  const names = Object.keys(plans).filter((s) => !plans[s].error);
  const groupW = 26 * names.length * 2 + 20, W = groupW * m + 60 + 240, H = 170;
  const ns = "http://www.w3.org/2000/svg";
  const svg = document.createElementNS(ns, "svg");
  svg.setAttribute("width", W); svg.setAttribute("height", H);
  const add = (tag, attrs, text) => {
    const e = document.createElementNS(ns, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    svg.append(e); return e;
  };
  const y = (p) => 140 - 120 * p;
  add("line", {x1: 40, y1: y(0), x2: W - 240, y2: y(0), stroke: "#444"});
  for (const p of [0, 0.5, 1]) add("text", {x: 8, y: y(p) + 4, "font-size": 10}, p.toFixed(1));
  for (let k = 1; k <= m; k++) {
    const gx = 44 + (k - 1) * groupW;
    add("text", {x: gx, y: 158, "font-size": 11}, `at least ${k}`);
    names.forEach((s, i) => MODELS.forEach((model, mi) => {
      const p = plans[s].exact[model].p_at_least[String(k)];
      const x = gx + (2 * i + mi) * 26;
      const r = add("rect", {x, y: y(p), width: 22, height: 120 * p, fill: COLORS[i % COLORS.length],
        "fill-opacity": mi === 0 ? 1 : 0.45});
      const tip = document.createElementNS(ns, "title");
      tip.textContent = `${s}, ${model}: ${p.toFixed(6)}`; r.append(tip);
    }));
  }
  names.forEach((s, i) => add("text", {x: W - 230, y: 14 + 12 * i, "font-size": 10, fill: COLORS[i % COLORS.length]}, `${s} (solid latent, light independent)`));
  box.innerHTML = ""; box.append(svg);
}
