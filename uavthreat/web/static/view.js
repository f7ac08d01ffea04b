// The map views of the planning page: one canvas per strategy (or the replay), a shared
// viewport (zoom and pan), the pointer (paint, drag origin and target, pan, hover readout)
// and the keyboard (a cursor cell, keys to paint, erase and set origin or target).
// The page (app.js) owns the mission; the views call back into it through `hooks`.
"use strict";

import {
  center, cellPixels, extent, locate, markerRadius, toPixel, toWorld, transform,
} from "./draw.js";

const KEY_HELP = "Arrow keys move the cursor (Shift: 5 cells); Space or Enter applies the tool; " +
  "P paints, E erases, R paints the readings, O sets the origin, T sets the target; " +
  "+ and - zoom, 0 fits the map; Ctrl+Z undoes, Ctrl+Y redoes.";

export class Views {
  // hooks: {grid(), origin(), target(), tool(), paintAt(x, y, stroke) -> bool,
  //         setEndpoint(kind, cell) -> bool, strokeEnd(), hover(cell), render(view, t), announce(text)}
  constructor(box, hooks) {
    this.box = box;
    this.hooks = hooks;
    this.list = [];
    this.viewport = null;
    this.cursor = -1;       // keyboard cursor cell
    this.hoverCell = -1;
    this.drag = null;       // {kind: "origin"|"target", cell} while an end point is dragged
  }

  // ------------------------------------------------------------------ layout
  layout(names, titles, multiples, heightLimit) {
    const g = this.hooks.grid();
    const focused = this.list.findIndex((v) => v.canvas === document.activeElement);
    this.box.innerHTML = "";
    this.box.classList.toggle("multiples", multiples);
    this.list = [];
    const [x0, x1, y0, y1] = extent(g);
    const aspect = (y1 - y0) / (x1 - x0);
    const cols = multiples ? 2 : 1, rows = multiples ? Math.ceil(names.length / 2) : 1;
    const avail = Math.max(200, this.box.parentElement.clientWidth || 600);
    const gap = 8, titleH = 20;
    let w = Math.floor((avail - gap * (cols - 1)) / cols) - 2;
    const maxH = Math.floor((heightLimit - gap * (rows - 1)) / rows) - titleH - 2;
    let h = Math.round(w * aspect) + 12;
    if (h > maxH && maxH > 120) { h = maxH; w = Math.min(w, Math.round((h - 12) / aspect) + 12); }
    w = Math.max(160, w); h = Math.max(120, h);
    const dpr = window.devicePixelRatio || 1;
    names.forEach((name, i) => {
      const div = document.createElement("figure");
      div.className = "view";
      div.style.width = `${w + 2}px`;  // a long error under the map wraps instead of widening it
      const title = document.createElement("figcaption");
      title.textContent = titles[i];
      const canvas = document.createElement("canvas");
      canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr);
      canvas.style.width = `${w}px`; canvas.style.height = `${h}px`;
      canvas.dataset.strategy = name;
      canvas.dataset.testid = "view";
      canvas.tabIndex = i === 0 ? 0 : -1;
      canvas.setAttribute("role", "application");
      canvas.setAttribute("aria-roledescription", "threat map");
      canvas.setAttribute("aria-label", `Threat map ${titles[i]}, ${g.rows} by ${g.cols} cells. ${KEY_HELP}`);
      div.append(title, canvas);
      this.box.append(div);
      const view = {name, canvas, title, div, w, h, dpr};
      this.attach(view);
      this.list.push(view);
    });
    if (!this.viewport || this.viewport.grid !== g) this.fit();
    if (focused >= 0 && this.list[focused]) this.list[focused].canvas.focus({preventScroll: true});  // a keyboard user stays on the map
  }

  fit() {
    const g = this.hooks.grid();
    const [x0, x1, y0, y1] = extent(g);
    this.viewport = {grid: g, zoom: 1, cx: (x0 + x1) / 2, cy: (y0 + y1) / 2};
    this.hooks.viewChanged();
  }

  transformOf(view) { return transform(this.hooks.grid(), view.w, view.h, this.viewport); }

  maxZoom() {
    const g = this.hooks.grid();
    return Math.max(1, Math.min(g.rows, g.cols) / 3);
  }

  // zoom by `factor` keeping the world point under canvas pixel (px, py) of `view` in place
  zoomAt(view, factor, px, py) {
    const vp = this.viewport, t = this.transformOf(view);
    const [wx, wy] = toWorld(t, px, py);
    const zoom = Math.max(1, Math.min(this.maxZoom(), vp.zoom * factor));
    const k = t.k0 * zoom;
    vp.zoom = zoom; vp.cx = wx - (px - view.w / 2) / k; vp.cy = wy - (py - view.h / 2) / k;
    this.clamp();
    this.hooks.viewChanged();
  }

  panBy(view, dx, dy) {
    const t = this.transformOf(view);
    this.viewport.cx -= dx / t.k; this.viewport.cy -= dy / t.k;
    this.clamp();
    this.hooks.viewChanged();
  }

  clamp() {
    const [x0, x1, y0, y1] = extent(this.hooks.grid()), vp = this.viewport;
    vp.cx = Math.max(x0, Math.min(x1, vp.cx)); vp.cy = Math.max(y0, Math.min(y1, vp.cy));
    if (vp.zoom <= 1) { vp.cx = (x0 + x1) / 2; vp.cy = (y0 + y1) / 2; }
  }

  // keep a cell inside the visible part of the views
  reveal(cell) {
    if (!this.list.length) return;
    const view = this.list[0], t = this.transformOf(view);
    const [px, py] = toPixel(t, ...center(this.hooks.grid(), cell));
    const m = Math.max(12, cellPixels(this.hooks.grid(), t));
    if (px < m || py < m || px > view.w - m || py > view.h - m) {
      const [wx, wy] = center(this.hooks.grid(), cell);
      this.viewport.cx = wx; this.viewport.cy = wy;
      this.clamp();
      this.hooks.viewChanged();
    }
  }

  // ------------------------------------------------------------------ drawing
  render() {
    for (const view of this.list) {
      const ctx = view.canvas.getContext("2d");
      ctx.setTransform(view.dpr, 0, 0, view.dpr, 0, 0);
      ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, view.w, view.h);
      this.hooks.render(view, ctx, this.transformOf(view));
    }
  }

  // ------------------------------------------------------------------ pointer
  eventXY(view, ev) {
    const rect = view.canvas.getBoundingClientRect();
    const px = (ev.clientX - rect.left) * view.w / rect.width, py = (ev.clientY - rect.top) * view.h / rect.height;
    return [px, py, ...toWorld(this.transformOf(view), px, py)];
  }

  endpointAt(view, px, py) {
    const g = this.hooks.grid(), t = this.transformOf(view), r = markerRadius(g, t) + 1;
    for (const kind of ["origin", "target"]) {
      const [x, y] = toPixel(t, ...center(g, this.hooks.cellOf(this.hooks[kind]())));
      if (Math.hypot(px - x, py - y) <= r) return kind;
    }
    return null;
  }

  attach(view) {
    const c = view.canvas;
    let mode = null, last = null, pressed = null;
    c.addEventListener("contextmenu", (ev) => ev.preventDefault());
    c.addEventListener("pointerdown", (ev) => {
      c.focus({preventScroll: true});
      const [px, py, x, y] = this.eventXY(view, ev);
      c.setPointerCapture(ev.pointerId);
      last = [px, py];
      const tool = this.hooks.tool();
      if (ev.button === 1 || ev.button === 2 || tool === "pan") { mode = "pan"; c.classList.add("panning"); return; }
      if (ev.button !== 0 || this.hooks.readOnly()) { mode = null; return; }
      const end = this.endpointAt(view, px, py);
      // on a marker: a drag once the pointer moves, else a click of the tool
      if (end) { mode = "press"; pressed = {end, x, y, px, py}; return; }
      this.apply(tool, x, y, ev.timeStamp);
      mode = tool === "origin" || tool === "target" ? null : "paint";
    });
    c.addEventListener("pointermove", (ev) => {
      const [px, py, x, y] = this.eventXY(view, ev);
      const cell = locate(this.hooks.grid(), x, y);
      if (cell !== this.hoverCell) { this.hoverCell = cell; this.hooks.hover(cell); }
      if (mode === "pan") { this.panBy(view, px - last[0], py - last[1]); last = [px, py]; return; }
      if (mode === "press" && Math.hypot(px - pressed.px, py - pressed.py) >= 3) {
        mode = "drag";
        this.drag = {kind: pressed.end, cell: this.hooks.cellOf(this.hooks[pressed.end]())};
      }
      if (mode === "drag") {
        if (cell >= 0 && cell !== this.drag.cell) { this.drag.cell = cell; this.hooks.viewChanged(); }
        return;
      }
      if (mode === "paint") this.hooks.paintAt(x, y, ev.timeStamp);
      if (!mode) c.classList.toggle("over-endpoint", !!this.endpointAt(view, px, py));
    });
    const up = (ev) => {
      if (mode === "drag") {
        const {kind, cell} = this.drag;
        this.drag = null;
        if (cell !== this.hooks.cellOf(this.hooks[kind]())) this.hooks.setEndpoint(kind, cell, ev.timeStamp);
        this.hooks.viewChanged();
      }
      if (mode === "press") this.apply(this.hooks.tool(), pressed.x, pressed.y, ev.timeStamp);
      if (mode === "paint" || mode === "press") this.hooks.strokeEnd();
      mode = null;
      c.classList.remove("panning");
    };
    c.addEventListener("pointerup", up);
    c.addEventListener("pointercancel", up);
    c.addEventListener("pointerleave", () => { if (!mode) { this.hoverCell = -1; this.hooks.hover(-1); } });
    c.addEventListener("wheel", (ev) => {
      ev.preventDefault();
      const [px, py] = this.eventXY(view, ev);
      this.zoomAt(view, Math.pow(1.0015, -ev.deltaY), px, py);
    }, {passive: false});
    c.addEventListener("keydown", (ev) => this.key(view, ev));
    c.addEventListener("focus", () => {
      if (this.cursor < 0) this.cursor = this.hooks.cellOf(this.hooks.origin());
      this.hooks.hover(this.cursor);
      this.hooks.viewChanged();
    });
    c.addEventListener("blur", () => this.hooks.viewChanged());
  }

  // the tool at world point (x, y): paint, erase, readings, or set the origin or target
  apply(tool, x, y, time) {
    if (tool === "origin" || tool === "target") {
      const cell = locate(this.hooks.grid(), x, y);
      if (cell >= 0) this.hooks.setEndpoint(tool, cell, time);
    } else if (tool !== "pan") {
      this.hooks.paintAt(x, y, time);
    }
  }

  // ------------------------------------------------------------------ keyboard
  key(view, ev) {
    const g = this.hooks.grid();
    if (ev.ctrlKey || ev.metaKey || ev.altKey) return;  // undo and redo are the page's
    const step = ev.shiftKey ? 5 : 1;
    let r = Math.floor(this.cursor / g.cols), c = this.cursor % g.cols;
    const moves = {ArrowUp: [-step, 0], ArrowDown: [step, 0], ArrowLeft: [0, -step], ArrowRight: [0, step]};
    if (ev.key in moves) {
      r = Math.max(0, Math.min(g.rows - 1, r + moves[ev.key][0]));
      c = Math.max(0, Math.min(g.cols - 1, c + moves[ev.key][1]));
      this.cursor = r * g.cols + c;
      this.reveal(this.cursor);
      this.hooks.hover(this.cursor);
      this.hooks.announce(this.cursor);
      this.hooks.viewChanged();
      ev.preventDefault();
      return;
    }
    const [x, y] = center(g, this.cursor);
    const t = this.transformOf(view), [px, py] = toPixel(t, x, y);
    const act = (tool) => {
      if (this.hooks.readOnly()) return;
      if (tool === "origin" || tool === "target") this.hooks.setEndpoint(tool, this.cursor, ev.timeStamp);
      else if (tool !== "pan") { this.hooks.paintAt(x, y, ev.timeStamp, tool); this.hooks.strokeEnd(); }
    };
    const keys = {
      " ": () => act(this.hooks.tool()), Enter: () => act(this.hooks.tool()),
      p: () => act("paint"), e: () => act("erase"), r: () => act("readings"),
      o: () => act("origin"), t: () => act("target"),
      "+": () => this.zoomAt(view, 1.5, px, py), "=": () => this.zoomAt(view, 1.5, px, py),
      "-": () => this.zoomAt(view, 1 / 1.5, px, py), 0: () => this.fit(),
    };
    const fn = keys[ev.key] || keys[ev.key.toLowerCase()];
    if (fn) { fn(); ev.preventDefault(); }
  }
}
