"""The self-contained HTML report of a mission: map with paths (inline PNG), tables, parameters.

Nothing in the report is fetched at view time: the picture is a ``data:`` URI, the style is
inline. The numbers are recomputed by :func:`uavthreat.web.plans.plan_strategies` from the
mission sent, not copied from the page.
"""

from __future__ import annotations

import base64
import html
import io
import json
from datetime import datetime, timezone
from typing import Any

import numpy as np

from uavthreat.web.mission import Mission, mission_json

__all__ = ["export_html", "map_png", "package_version"]

_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#17becf", "#e377c2", "#8c564b", "#bcbd22")


def package_version() -> str:
    """The installed ``uavthreat`` version, or ``"unknown"`` from a source tree."""
    try:
        from importlib.metadata import version

        return version("uavthreat")
    except Exception:  # not installed
        return "unknown"


def map_png(mission: Mission, paths: list[list[int]] | None = None, title: str = "") -> bytes:
    """A PNG of the map coloured by P(S) (row 0 at the top, as on the page) with ``paths``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.collections import PolyCollection
    from matplotlib.figure import Figure

    grid = mission.grid
    fig = Figure(figsize=(6.4, 5.6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    xmin, xmax, ymin, ymax = grid.extent
    if grid.kind == "square":
        img = mission.p_kill.reshape(grid.rows, grid.cols)
        art = ax.imshow(img, cmap="Reds", vmin=0, vmax=1, extent=(xmin, xmax, ymax, ymin))
    else:
        polys = [grid.cell_polygon(c) for c in range(grid.n_cells)]
        art = PolyCollection(polys, array=mission.p_kill, cmap="Reds", edgecolors="none")
        art.set_clim(0, 1)
        ax.add_collection(art)
    fig.colorbar(art, ax=ax, label="P(S) kill probability (Eq. 2)")
    centers = grid.centers
    for j, cells in enumerate(paths or []):
        xy = centers[np.asarray(cells, dtype=np.int64)]
        ax.plot(xy[:, 0], xy[:, 1], color=_COLORS[j % len(_COLORS)], lw=2, label=f"UAV {j}")
    for cell, marker, label in (
        (mission.origin_cell, "o", "origin"),
        (mission.target_cell, "*", "target"),
    ):
        x, y = centers[cell]
        ax.plot([x], [y], marker=marker, ms=12, color="black", mfc="yellow", ls="", label=label)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymax, ymin)  # row 0 at the top
    ax.set_aspect("equal")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(title, fontsize=10)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _table(headers: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{html.escape(str(h))}</th>" for h in headers)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row) + "</tr>" for row in rows
    )
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _fmt(x: float) -> str:
    return f"{x:.6f}"


def export_html(
    mission: Mission,
    planned: dict[str, Any],
    monte_carlo: dict[str, Any] | None = None,
    seed: int | None = None,
) -> str:
    """The HTML report of ``mission`` with the plans of :func:`plan_strategies` (``planned``)
    and optionally the results of a Monte Carlo job (``{strategy: {model: report}}``)."""
    team = planned["team"]
    sections = []
    for strategy, plan in planned["plans"].items():
        if "error" in plan:
            sections.append(f"<h2>{html.escape(strategy)}</h2><p>{html.escape(plan['error'])}</p>")
            continue
        png = base64.b64encode(map_png(mission, plan["paths"], strategy)).decode("ascii")
        m = len(plan["paths"])
        rows = []
        for model, rep in plan["exact"].items():
            dist = rep["distribution"]
            rows.append(
                [model, "exact"]
                + [_fmt(dist[j]) for j in range(m + 1)]
                + [_fmt(rep["p_at_least"][str(k)]) for k in range(1, m + 1)]
            )
            mc = (monte_carlo or {}).get(strategy, {}).get(model)
            if mc:
                rows.append(
                    [model, f"Monte Carlo ({mc['episodes']} episodes, seed {mc['seed']})"]
                    + [_fmt(x) for x in mc["distribution"]]
                    + [
                        f"{_fmt(mc['p_at_least'][str(k)])} [{_fmt(mc['interval_95'][str(k)][0])}, "
                        f"{_fmt(mc['interval_95'][str(k)][1])}]"
                        for k in range(1, m + 1)
                    ]
                )
        headers = (
            ["model", "method"]
            + [f"P(exactly {j})" for j in range(m + 1)]
            + [f"P(at least {k})" for k in range(1, m + 1)]
        )
        uav_rows = [
            [
                j,
                len(cells) - 1,
                f"{plan['cost'][j]:.6f}",
                f"{plan['survival'][j]:.6f}",
                json.dumps(cells),
            ]
            for j, cells in enumerate(plan["paths"])
        ]
        sections.append(
            f"<h2>{html.escape(strategy)}</h2>"
            f'<img alt="map and paths: {html.escape(strategy)}" src="data:image/png;base64,{png}">'
            + _table(headers, rows)
            + "<details><summary>paths (flat cell ids, origin first)</summary>"
            + _table(["UAV", "moves", "cost (Eq. 6/7)", "survival (Eq. 3)", "cells"], uav_rows)
            + "</details>"
        )
    grid = mission.grid
    params = [
        ["mission", mission.name],
        ["grid", json.dumps(grid.spec())],
        ["origin (row, col)", list(mission.origin)],
        ["target (row, col)", list(mission.target)],
        ["planning model", mission.model],
        ["source", json.dumps(mission.source)],
        ["UAVs", team["n_uavs"]],
        ["c (Eq. 7)", team["c"]],
        ["penalty (§7)", "sweep" if team["penalty"] is None else team["penalty"]],
        ["k", team["k"]],
        ["r_min [m]", team["r_min"]],
        ["seed", seed],
        ["uavthreat version", package_version()],
        ["generated", datetime.now(timezone.utc).isoformat(timespec="seconds")],
    ]
    data = json.dumps({"mission": mission_json(mission), "team": team, "seed": seed})
    style = (
        "body{font-family:system-ui,sans-serif;margin:2em;max-width:70em}"
        "table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 6px;"
        "font-size:90%}th{background:#eee}img{max-width:100%}"
    )
    return (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<title>uavthreat mission report: {html.escape(mission.name)}</title>"
        f"<style>{style}</style></head><body>"
        f"<h1>Mission report: {html.escape(mission.name)}</h1>"
        + _table(["parameter", "value"], params)
        + "".join(sections)
        + "<h2>Mission data</h2><p>The mission as JSON (docs/web.md), to load it again.</p>"
        + f"<pre id='mission-data'>{html.escape(data)}</pre>"
        + "</body></html>"
    )
