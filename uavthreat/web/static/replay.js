// A recorded episode (POST /api/simulate): the frames as the server sent them, and the belief
// and true threats of any frame rebuilt from the changes sent (whole maps, or changed cells).
// A few full copies (every KEY_EVERY changes) keep scrubbing fast without a copy per frame.
"use strict";

const KEY_EVERY = 24;

class Track {
  // apply(state, frame) changes `state` in place by the frame's data; has(frame) says if any
  constructor(frames, initial, has, apply) {
    this.frames = frames; this.apply = apply;
    this.changes = [];        // frame indices carrying data, in order
    this.owner = new Int32Array(frames.length);  // the last data frame at or before each frame
    this.keys = new Map();    // position in `changes` -> full copy after applying it
    let state = initial.slice(), last = -1;
    frames.forEach((f, i) => {
      if (has(f)) {
        apply(state, f);
        this.changes.push(i);
        last = this.changes.length - 1;
        if (last % KEY_EVERY === 0) this.keys.set(last, state.slice());
      }
      this.owner[i] = last;
    });
    this.initial = initial;
    this.cache = {pos: -2, state: null};
  }

  at(i) {
    const pos = this.owner[i];
    if (pos === this.cache.pos) return this.cache.state;
    if (pos < 0) { this.cache = {pos, state: this.initial}; return this.initial; }
    let from = pos - (pos % KEY_EVERY), state;
    if (this.cache.pos >= from && this.cache.pos < pos && this.cache.state !== this.initial) {
      from = this.cache.pos + 1; state = this.cache.state;
    } else {
      state = this.keys.get(from).slice(); from += 1;
    }
    for (let p = from; p <= pos; p++) this.apply(state, this.frames[this.changes[p]]);
    this.cache = {pos, state};
    return state;
  }
}

export class Replay {
  constructor(res, prior) {
    this.frames = res.frames;
    this.summary = res.summary;
    const n = prior.length;
    this.belief = new Track(this.frames, Float64Array.from(prior),
      (f) => f.belief || f.belief_changes,
      (s, f) => {
        if (f.belief) s.set(f.belief);
        else { const {cells, values} = f.belief_changes; for (let j = 0; j < cells.length; j++) s[cells[j]] = values[j]; }
      });
    this.threats = new Track(this.frames, new Uint8Array(n),
      (f) => f.threats || f.threat_changes,
      (s, f) => {
        if (f.threats) { s.fill(0); for (const c of f.threats) s[c] = 1; }
        else { for (const c of f.threat_changes.add) s[c] = 1; for (const c of f.threat_changes.remove) s[c] = 0; }
      });
    let plans = {};
    for (const f of this.frames) { if (f.plans) plans = {...plans, ...f.plans}; f._plans = plans; }
    this.index = 0;
    this.timer = null;
    this.threatCells = {pos: -2, cells: []};
  }

  get length() { return this.frames.length; }
  frame(i = this.index) { return this.frames[i]; }
  beliefAt(i = this.index) { return this.belief.at(i); }
  threatMaskAt(i = this.index) { return this.threats.at(i); }
  threatCellsAt(i = this.index) {
    const pos = this.threats.owner[i];
    if (pos !== this.threatCells.pos) {
      const mask = this.threats.at(i), cells = [];
      for (let c = 0; c < mask.length; c++) if (mask[c]) cells.push(c);
      this.threatCells = {pos, cells};
    }
    return this.threatCells.cells;
  }
  // frames since the last belief sent whose belief changed (large replays are thinned)
  beliefStale(i = this.index) {
    const pos = this.belief.owner[i];
    const since = pos < 0 ? 0 : this.belief.changes[pos];
    for (let j = since + 1; j <= i; j++) if (this.frames[j].belief_changed) return true;
    return false;
  }
}
