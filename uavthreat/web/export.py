"""The self-contained HTML report of a mission: maps with paths and curves, tables, a chart.

Nothing in the report is fetched at view time: the maps are PNG ``data:`` URIs, the chart is
inline SVG, the style is inline, and there is no script. Every number is the server's own:
the plans and their exact numbers are recomputed by :func:`uavthreat.web.plans.plan_strategies`
from the mission sent, and Monte Carlo reports are taken from the server's store of finished
runs after checking that they belong to these plans (:func:`verify_monte_carlo`); a report of
another plan is refused (409), never printed.

The map uses the page's colour scale (:func:`page_rgb`: white at P(S) = 0 through red, black
at 1 = impassable) and the page's UAV colours (:data:`UAV_COLORS`); paths are haloed as on the
page, refined curves solid, cell paths dashed.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
from datetime import datetime, timezone
from typing import Any

import numpy as np

from uavthreat.web.mission import Mission, WebError, mission_json
from uavthreat.web.plans import MonteCarloStore
from uavthreat_env import RISK_MODELS

__all__ = [
    "UAV_COLORS",
    "STRATEGY_COLORS",
    "export_html",
    "map_png",
    "chart_svg",
    "page_rgb",
    "package_version",
    "verify_monte_carlo",
]

#: The page's UAV colours (static/draw.js), dark enough to read on the white halo.
UAV_COLORS = (
    "#1f4e9c",
    "#b34700",
    "#1b7a34",
    "#6a1b9a",
    "#00707a",
    "#a3144e",
    "#5d4037",
    "#37474f",
)
#: The page's strategy colours in the chart (static/draw.js), unlike any UAV colour.
STRATEGY_COLORS = {
    "same": "#8c8c8c",
    "sequential-penalty": "#e5a82e",
    "disjoint": "#5fb3d9",
    "optimize": "#b08fd6",
}


def package_version() -> str:
    """The installed ``uavthreat`` version, or ``"unknown"`` from a source tree."""
    try:
        from importlib.metadata import version

        return version("uavthreat")
    except Exception:  # not installed
        return "unknown"


def page_rgb(p: np.ndarray) -> np.ndarray:
    """RGB (uint8, shape ``p.shape + (3,)``) of P(S) as the page draws it (static/draw.js
    ``color``): white at 0, through reds, black at 1 (impassable)."""
    t = np.clip(np.asarray(p, dtype=np.float64), 0.0, 1.0)[..., None]
    rgb = np.floor(np.array([255.0, 255.0, 255.0]) - np.array([70.0, 240.0, 230.0]) * t + 0.5)
    rgb[np.asarray(p) >= 1.0] = 0.0
    return rgb.astype(np.uint8)


def _arc_points(cx: float, cy: float, r: float, a0: float, a1: float, direction: float):
    if direction > 0 and a1 < a0:
        a1 += 2 * math.pi
    if direction < 0 and a1 > a0:
        a1 -= 2 * math.pi
    n = max(2, int(abs(a1 - a0) / 0.1) + 2)
    theta = np.linspace(a0, a1, n)
    return np.column_stack([cx + r * np.cos(theta), cy + r * np.sin(theta)])


def _curve_points(segments: list[dict[str, Any]]) -> np.ndarray:
    pts: list[np.ndarray] = []
    for seg in segments:
        if "line" in seg:
            x0, y0, x1, y1 = seg["line"]
            pts.append(np.array([[x0, y0], [x1, y1]]))
        else:
            pts.append(_arc_points(*seg["arc"]))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def map_png(mission: Mission, plan: dict[str, Any] | None = None, title: str = "") -> bytes:
    """A PNG of the map in the page's colours (row 0 at the top) with the plan's paths and
    refined curves (``plan`` as in :func:`plan_strategies`, or ``None`` for the map alone)."""
    from matplotlib import patheffects
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    grid = mission.grid
    fig = Figure(figsize=(6.4, 5.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.06, 0.06, 0.74, 0.86))
    xmin, xmax, ymin, ymax = grid.extent
    rgb = page_rgb(mission.p_kill)
    if grid.kind == "square":
        img = rgb.reshape(grid.rows, grid.cols, 3)
        ax.imshow(img, extent=(xmin, xmax, ymax, ymin), interpolation="nearest")
    else:
        polys = [grid.cell_polygon(c) for c in range(grid.n_cells)]
        ax.add_collection(PolyCollection(polys, facecolors=rgb / 255.0, edgecolors="none"))

    def halo(lw: float) -> list:  # the page's halo: a white band with a thin dark rim
        return [
            patheffects.withStroke(linewidth=lw + 3.0, foreground="#000000", alpha=0.55),
            patheffects.withStroke(linewidth=lw + 1.8, foreground="#ffffff"),
        ]

    centers = grid.centers
    paths = (plan or {}).get("paths") or []
    curves = (plan or {}).get("curves")
    for j, cells in enumerate(paths):
        colour = UAV_COLORS[j % len(UAV_COLORS)]
        xy = centers[np.asarray(cells, dtype=np.int64)]
        lw = 2.0 + 1.2 * (len(paths) - 1 - j)  # identical paths overlap: the first widest
        if curves:
            ax.plot(xy[:, 0], xy[:, 1], color=colour, lw=1.0, ls=(0, (3, 2)))
            xy = _curve_points(curves[j]["segments"])
        ax.plot(
            xy[:, 0], xy[:, 1], color=colour, lw=lw, label=f"UAV {j + 1}", path_effects=halo(lw)
        )
    for cell, fill, label in (
        (mission.origin_cell, "#ffd400", "O"),
        (mission.target_cell, "#7fdc7f", "T"),
    ):
        x, y = centers[cell]
        ax.plot([x], [y], marker="o", ms=11, color="black", mfc=fill, ls="")
        ax.annotate(
            label,
            (x, y),
            xytext=(7, -7),
            textcoords="offset points",
            fontsize=9,
            fontweight="bold",
            path_effects=[patheffects.withStroke(linewidth=3, foreground="white")],
        )
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymax, ymin)  # row 0 at the top
    ax.set_aspect("equal")
    ax.set_title(title, fontsize=10)
    if paths:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8, frameon=False)
    # the page's colour scale: the ramp of P(S) < 1 and black for P(S) = 1 (impassable)
    bar = fig.add_axes((0.86, 0.10, 0.03, 0.42))
    ramp = page_rgb(np.linspace(0.0, 0.999, 256))[::-1, None, :]
    bar.imshow(ramp, extent=(0, 1, 0, 1), aspect="auto")
    bar.set_xticks([])
    bar.yaxis.tick_right()
    bar.set_yticks([0, 0.5, 1])
    bar.set_yticklabels(["0", "0.5", "<1"], fontsize=7)
    bar.set_title("P(S)", fontsize=8)
    black = fig.add_axes((0.86, 0.05, 0.03, 0.03))
    black.imshow(np.zeros((1, 1, 3), dtype=np.uint8), extent=(0, 1, 0, 1), aspect="auto")
    black.set_xticks([])
    black.set_yticks([])
    fig.text(0.90, 0.055, "1 impassable", fontsize=7)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


# ------------------------------------------------------------------------------ chart
def _mc_of(monte_carlo: dict | None, strategy: str, model: str) -> dict[str, Any] | None:
    return ((monte_carlo or {}).get(strategy) or {}).get(model)


def chart_svg(planned: dict[str, Any], monte_carlo: dict[str, Any] | None = None) -> str:
    """Inline SVG of P(at least k arrive) per strategy (its colour) and model (latent solid,
    independent light), with the Monte Carlo estimate and its 95% interval on each bar."""
    plans = {s: p for s, p in planned["plans"].items() if "paths" in p}
    m = planned["team"]["n_uavs"]
    if not plans:
        return ""
    bar, gap = 16, 14
    group = bar * 2 * len(plans) + gap
    width, height, top, base = 50 + group * m, 190, 12, 150
    y = lambda p: base - (base - top) * p  # noqa: E731
    out = [
        f'<svg role="img" viewBox="0 0 {width} {height}" '
        f'width="{width}" height="{height}" aria-label="P(at least k arrive) per strategy">'
    ]
    for p in (0.0, 0.5, 1.0):
        out.append(f'<line x1="40" x2="{width}" y1="{y(p):.1f}" y2="{y(p):.1f}" stroke="#ddd"/>')
        out.append(f'<text x="4" y="{y(p) + 4:.1f}" font-size="10">{p:.1f}</text>')
    for k in range(1, m + 1):
        gx = 46 + (k - 1) * group
        out.append(f'<text x="{gx}" y="{base + 16}" font-size="10">at least {k}</text>')
        for i, (strategy, plan) in enumerate(plans.items()):
            colour = STRATEGY_COLORS.get(strategy, "#999")
            for mi, model in enumerate(RISK_MODELS):
                p = plan["exact"][model]["p_at_least"][str(k)]
                x = gx + (2 * i + mi) * bar
                out.append(
                    f'<rect x="{x}" y="{y(p):.2f}" width="{bar - 2}" height="{(base - top) * p:.2f}" '
                    f'fill="{colour}" fill-opacity="{1 if mi == 0 else 0.45}" stroke="{colour}">'
                    f"<title>{html.escape(strategy)}, {model}: {p:.6f}</title></rect>"
                )
                mc = _mc_of(monte_carlo, strategy, model)
                if mc:
                    lo, hi = mc["interval_95"][str(k)]
                    cx = x + (bar - 2) / 2
                    est = mc["p_at_least"][str(k)]
                    out.append(
                        f'<line x1="{cx}" x2="{cx}" y1="{y(lo):.2f}" y2="{y(hi):.2f}" '
                        f'stroke="#000" stroke-width="1.5"/><line x1="{cx - 4}" x2="{cx + 4}" '
                        f'y1="{y(lo):.2f}" y2="{y(lo):.2f}" stroke="#000"/><line x1="{cx - 4}" '
                        f'x2="{cx + 4}" y1="{y(hi):.2f}" y2="{y(hi):.2f}" stroke="#000"/>'
                        f'<circle cx="{cx}" cy="{y(est):.2f}" r="2.5" fill="#000"><title>Monte '
                        f"Carlo {est:.6f} [{lo:.6f}, {hi:.6f}]</title></circle>"
                    )
    out.append("</svg>")
    legend = "".join(
        f'<span class="key"><span class="swatch" style="background:{STRATEGY_COLORS.get(s, "#999")}">'
        f"</span>{html.escape(s)}</span>"
        for s in plans
    )
    legend += (
        '<span class="key">solid: latent, light: independent; black bar: Monte Carlo 95% '
        "Wilson interval</span>"
    )
    return f'<figure class="chart">{"".join(out)}<figcaption>{legend}</figcaption></figure>'


# ------------------------------------------------------------------------------ Monte Carlo
def _field(report: dict, key: str, where: str) -> int | None:
    value = report.get(key)
    if value is not None and (not isinstance(value, int) or isinstance(value, bool)):
        raise WebError(
            f"{where} {key}={value!r} is not an int: send the report as the job gave it."
        )
    return value


def verify_monte_carlo(
    planned: dict[str, Any], submitted: object, store: MonteCarloStore
) -> dict[str, dict[str, Any]]:
    """The server's own copies of the Monte Carlo reports in ``submitted`` (a job's
    ``result``: ``{strategy: {model: report}}``), each checked to be a run of the plan
    ``planned`` has for that strategy; :class:`WebError` 400 for a malformed body, 409 for a
    report of another plan or one the server did not compute."""
    if submitted is None:
        return {}
    if not isinstance(submitted, dict):
        raise WebError("monte_carlo_result must be the 'result' of a finished job or null.")
    out: dict[str, dict[str, Any]] = {}
    for strategy, by_model in submitted.items():
        where = f"monte_carlo_result[{strategy!r}]"
        plan = planned["plans"].get(strategy)
        if plan is None or "paths" not in plan:
            raise WebError(f"{where}: the report has no plan of strategy {strategy!r}.", 409)
        if not isinstance(by_model, dict):
            raise WebError(f"{where} must be an object {{model: report}}.")
        for model, report in by_model.items():
            here = f"{where}[{model!r}]"
            if model not in RISK_MODELS:
                raise WebError(f"{here}: model {model!r} is unknown: give one of {RISK_MODELS}.")
            if not isinstance(report, dict):
                raise WebError(f"{here} must be a Monte Carlo report object.")
            key = (
                plan["plan_hash"],
                model,
                _field(report, "episodes", here),
                _field(report, "seed", here),
                _field(report, "chunk_size", here),
            )
            stored = store.get(key)
            if stored is None or (report.get("counts") not in (None, stored["counts"])):
                raise WebError(
                    f"{here} is not a Monte Carlo run of this plan on this map: the mission or "
                    "the team changed after it ran (or the server restarted). Run Monte Carlo "
                    "again, or export without it.",
                    409,
                )
            out.setdefault(strategy, {})[model] = stored
    return out


# ------------------------------------------------------------------------------ HTML
def _table(headers: list[str], rows: list[list[Any]], cls: str = "") -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>" for row in rows
    )
    return (
        f'<div class="scroll"><table class="{cls}"><thead><tr>{head}</tr></thead>'
        f"<tbody>{body}</tbody></table></div>"
    )


def _fmt(x: float) -> str:
    return f"{x:.6f}"


def _numbers_rows(plan: dict[str, Any], mc_plan: dict[str, Any], m: int) -> list[list[Any]]:
    rows = []
    for model, rep in plan["exact"].items():
        dist = rep["distribution"]
        rows.append(
            [model, "exact"]
            + [_fmt(dist[j]) for j in range(m + 1)]
            + [_fmt(rep["p_at_least"][str(k)]) for k in range(1, m + 1)]
        )
        mc = mc_plan.get(model)
        if mc:
            rows.append(
                [
                    model,
                    f"Monte Carlo ({mc['episodes']} episodes, seed {mc['seed']}, batch {mc['chunk_size']})",
                ]
                + [_fmt(x) for x in mc["distribution"]]
                + [
                    f"{_fmt(mc['p_at_least'][str(k)])} [{_fmt(mc['interval_95'][str(k)][0])}, "
                    f"{_fmt(mc['interval_95'][str(k)][1])}]"
                    for k in range(1, m + 1)
                ]
            )
    return rows


def _section(mission: Mission, strategy: str, plan: dict[str, Any], mc_plan: dict, m: int) -> str:
    if "error" in plan:
        return f"<h2>{html.escape(strategy)}</h2><p>{html.escape(plan['error'])}</p>"
    png = base64.b64encode(map_png(mission, plan, strategy)).decode("ascii")
    headers = (
        ["model", "method"]
        + [f"P(exactly {j})" for j in range(m + 1)]
        + [f"P(at least {k})" for k in range(1, m + 1)]
    )
    uav_rows = []
    for j, cells in enumerate(plan["paths"]):
        row = [j + 1, len(cells) - 1, f"{plan['cost'][j]:.6f}", f"{plan['survival'][j]:.6f}"]
        if plan.get("curves"):
            curve = plan["curves"][j]
            row += [
                f"{curve['length']:.3f}",
                "yes" if curve["feasible"] else f"no ({curve['violations']} violations)",
            ]
        uav_rows.append(row + [" ".join(map(str, cells))])
    uav_head = ["UAV", "moves", "cost (Eq. 6/7)", "survival (Eq. 3)"]
    if plan.get("curves"):
        uav_head += ["refined length [m] (§6.2)", "r_min feasible"]
    return (
        f"<h2>{html.escape(strategy)}</h2>"
        f'<img alt="map and paths: {html.escape(strategy)}" src="data:image/png;base64,{png}">'
        + _table(headers, _numbers_rows(plan, mc_plan, m), "numbers")
        + f"<p class='note'>plan hash {plan['plan_hash']}</p>"
        + "<details><summary>paths per UAV (flat cell ids, origin first)</summary>"
        + _table(uav_head + ["cells"], uav_rows)
        + "</details>"
    )


_STYLE = (
    "body{font-family:system-ui,sans-serif;margin:2em auto;max-width:70em;padding:0 1em;"
    "overflow-wrap:anywhere}table{border-collapse:collapse;margin:.5em 0}"
    "td,th{border:1px solid #bbb;padding:2px 6px;font-size:90%}th{background:#eee}"
    "table.numbers td{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}"
    ".scroll{overflow-x:auto;max-width:100%}img,svg{max-width:100%;height:auto}"
    "pre{white-space:pre-wrap;overflow-wrap:anywhere;word-break:break-all;font-size:80%;"
    "max-height:20em;overflow-y:auto;background:#f6f6f6;padding:.5em}"
    ".note{color:#555;font-size:90%}.key{display:inline-flex;align-items:center;gap:4px;"
    "margin-right:12px;font-size:85%}.swatch{display:inline-block;width:12px;height:12px;"
    "border:1px solid #555}figure{margin:.5em 0}"
)


def _monte_carlo_text(mc: dict[str, dict[str, Any]], strategies: list[str]) -> str:
    """The Monte Carlo settings of every run: one line when all runs share them, else one per
    setting naming its runs (the first run's settings stood for all, so a strategy re-run with
    other episodes or seed was reported under the wrong ones), and the strategies not run."""
    groups: dict[tuple[int, int, int], list[str]] = {}
    for strategy, by_model in mc.items():
        for model, r in by_model.items():
            key = (int(r["episodes"]), int(r["seed"]), int(r["chunk_size"]))
            groups.setdefault(key, []).append(f"{strategy} {model}")
    if not groups:
        return "not run"
    texts = [f"{e} episodes, seed {seed}, batches of {b}" for e, seed, b in groups]
    if len(groups) == 1:
        parts = [f"{texts[0]} per strategy and model"]
    else:
        parts = [f"{t} ({', '.join(runs)})" for t, runs in zip(texts, groups.values(), strict=True)]
    missing = [s for s in strategies if not mc.get(s)]
    if missing:
        parts.append(f"not run for {', '.join(missing)}")
    return "; ".join(parts)


def export_html(
    mission: Mission,
    planned: dict[str, Any],
    monte_carlo: dict[str, Any] | None = None,
    *,
    replay_seed: int | None = None,
) -> str:
    """The HTML report of ``mission`` with the plans of :func:`plan_strategies` (``planned``)
    and the verified Monte Carlo reports of :func:`verify_monte_carlo` (``{strategy: {model:
    report}}``). ``replay_seed`` is the seed of the replay flown on the page (labelled: no
    number of the report depends on it)."""
    team = planned["team"]
    m = team["n_uavs"]
    mc = monte_carlo or {}
    sections = [
        _section(mission, strategy, plan, mc.get(strategy, {}), m)
        for strategy, plan in planned["plans"].items()
    ]
    mc_text = _monte_carlo_text(mc, list(planned["plans"]))
    source = mission.source or {}
    params = [
        ["mission", mission.name],
        ["grid", json.dumps(mission.grid.spec())],
        ["origin (row, col)", list(mission.origin)],
        ["target (row, col)", list(mission.target)],
        ["planning model", mission.model],
        ["source", json.dumps(mission.source)],
        [
            "map seed (scenario parameter)",
            (source.get("params") or {}).get("seed", "the scenario's default"),
        ],
        ["UAVs", m],
        ["c (Eq. 7)", team["c"]],
        ["penalty (§7)", "sweep" if team["penalty"] is None else team["penalty"]],
        ["k (at least k arrive)", team["k"]],
        ["r_min [m] (§6.2 curves)", team["r_min"] if team["r_min"] is not None else "no curves"],
        ["plan seed", "none: planning is deterministic"],
        ["Monte Carlo", mc_text],
        [
            "replay seed (the page's replay; no number here depends on it)",
            "none" if replay_seed is None else replay_seed,
        ],
        ["mission hash", planned["mission_hash"]],
        ["uavthreat version", package_version()],
        ["generated", datetime.now(timezone.utc).isoformat(timespec="seconds")],
    ]
    data = json.dumps({"mission": mission_json(mission), "team": team, "replay_seed": replay_seed})
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>uavthreat mission report: {html.escape(mission.name)}</title>"
        f"<style>{_STYLE}</style></head><body>"
        f"<h1>Mission report: {html.escape(mission.name)}</h1>"
        + _table(["parameter", "value"], params)
        + "<h2>P(at least k arrive)</h2>"
        + chart_svg(planned, mc)
        + "".join(sections)
        + "<h2>Mission data</h2><details><summary>The mission as JSON (docs/web.md), to load it "
        + "again</summary>"
        + f"<pre id='mission-data'>{html.escape(data)}</pre></details>"
        + "</body></html>"
    )
