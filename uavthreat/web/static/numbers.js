// The numbers of the planning page: the table of P(exactly j) and P(at least k) per strategy
// and model, exact and (when it belongs to the plan shown) Monte Carlo, and the chart.
"use strict";

import {MODELS, drawChart} from "./draw.js";

function fmt(x) { return x.toFixed(6); }

function cell(tr, kind, j, value, text, extra) {
  const td = document.createElement("td");
  td.dataset.kind = kind; td.dataset.j = String(j); td.dataset.value = String(value);
  td.textContent = text;
  if (extra) {
    const small = document.createElement("span");
    small.className = "interval"; small.textContent = extra;
    td.append(small);
    td.title = "95% Wilson interval";
  }
  tr.append(td);
}

function label(tr, text, cls) {
  const td = document.createElement("td");
  td.className = `label ${cls || ""}`; td.textContent = text;
  tr.append(td);
  return td;
}

// plan: the page's current plan ({team, plans, rev}); mcOf(strategy, model) -> report or null;
// stale: the plan is not the edited mission's yet (a newer plan is on its way).
export function drawNumbers(tableBox, chartBox, plan, mcOf, stale) {
  tableBox.innerHTML = "";
  if (!plan) { chartBox.innerHTML = ""; return; }
  const m = plan.team.n_uavs;
  const names = Object.keys(plan.plans), several = names.length > 1;
  const table = document.createElement("table");
  table.className = "numbers";
  table.classList.toggle("stale", !!stale);
  if (!several) {
    const cap = document.createElement("caption");
    cap.textContent = names[0] || "";
    table.append(cap);
  }
  const head = document.createElement("tr");
  const th = (text, title) => { const e = document.createElement("th"); e.textContent = text; if (title) e.title = title; head.append(e); };
  if (several) th("strategy");
  th("model");
  for (let j = 0; j <= m; j++) th(`P(=${j})`, `P(exactly ${j} arrive)`);
  for (let k = 1; k <= m; k++) th(`P(≥${k})`, `P(at least ${k} arrive)`);
  const thead = document.createElement("thead"); thead.append(head); table.append(thead);
  const body = document.createElement("tbody");
  for (const [strategy, p] of Object.entries(plan.plans)) {
    const rows = [];
    if (p.error) {
      const tr = document.createElement("tr");
      const msg = label(tr, p.error, "error"); msg.colSpan = 2 * m + 2;
      rows.push(tr);
    } else if (p.exact) {
      for (const model of MODELS) {
        const rep = p.exact[model];
        const tr = document.createElement("tr");
        tr.dataset.strategy = strategy; tr.dataset.model = model; tr.dataset.method = "exact";
        label(tr, model).title = "exact (exact_outcome)";
        rep.distribution.forEach((v, j) => cell(tr, "exactly", j, v, fmt(v)));
        for (let k = 1; k <= m; k++) { const v = rep.p_at_least[String(k)]; cell(tr, "at-least", k, v, fmt(v)); }
        rows.push(tr);
        const mc = mcOf(strategy, model);
        if (mc && mc.n_uavs === m) {
          const row = document.createElement("tr");
          row.className = "mc";
          row.dataset.strategy = strategy; row.dataset.model = model; row.dataset.method = "monte-carlo";
          const lab = label(row, `${model} · MC`);
          const sub = document.createElement("span");
          sub.className = "interval"; sub.textContent = `${mc.episodes} episodes, seed ${mc.seed}`;
          lab.append(sub);
          mc.distribution.forEach((v, j) => cell(row, "exactly", j, v, fmt(v)));
          for (let k = 1; k <= m; k++) {
            const v = mc.p_at_least[String(k)], [lo, hi] = mc.interval_95[String(k)];
            cell(row, "at-least", k, v, fmt(v), `[${lo.toFixed(4)}, ${hi.toFixed(4)}]`);
          }
          rows.push(row);
        }
      }
    }
    if (several && rows.length) {
      const td = document.createElement("td");
      td.className = "label strategy"; td.textContent = strategy; td.rowSpan = rows.length;
      rows[0].prepend(td);
    }
    body.append(...rows);
  }
  table.append(body);
  tableBox.append(table);
  drawChart(chartBox, plan.plans, m, mcOf);
}
