"""The figures of the experiments: the paper's §8 plots (Figures 6.5-6.9) and the comparisons'.

A grayscale map in which darker cells have a higher P(S_i), the origin and the target
(marked ``*`` as in the paper), each vehicle's polygonal path (§6.1) and refined curve (§6.2)
drawn solid, dashed and dotted for vehicles 1, 2 and 3 (Figure 6.9). Hex grids are drawn as
hexagons. Drawing lives in the application, so that the planners and the environment never
plot. Besides :func:`plot_plan` (maps with paths, the demo's figures) it holds the figures of
the experiments: :func:`plot_comparison` (``uavthreat compare``), :func:`plot_sweep`
(``uavthreat sweep``) and :func:`plot_convergence` (the asynchronous Bellman-Ford of
:mod:`planners.distributed`, §5.2).

The figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas: no pyplot
state, no window, nothing shown; :func:`plot_plan` writes a PNG when given ``out``. The RL benchmark's figures are :mod:`uavthreat.rlbench.figures`; the training runs'
learning curve is :mod:`baselines.training.curves`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from numpy.typing import NDArray

from planners.distributed import AsyncBellmanFordResult
from planners.path import Path
from planners.refine import RefinedPath, polygonal_path
from uavthreat_env.atomic import atomic_write
from uavthreat_env.evaluation import wilson_interval
from uavthreat_env.grid import Grid, HexGrid
from uavthreat_env.risk import RiskMap
from uavthreat_env.scenario import Scenario
from uavthreat_env.validation import is_int

if TYPE_CHECKING:  # annotations only: strategy_eval does not import figures, nor figures it
    from .strategy_eval import StrategyResult

__all__ = [
    "plot_plan",
    "plot_comparison",
    "plot_sweep",
    "plot_convergence",
    "save_figure",
    "LINESTYLES",
    "COLORS",
]

#: Line style of vehicle k (Figure 6.9: solid, dashed, dotted for vehicles 1, 2, 3).
LINESTYLES = ("-", "--", ":", "-.")
#: Colour of vehicle k; saturated so that paths stand out on the grayscale map.
COLORS = (
    "tab:red",
    "tab:blue",
    "tab:green",
    "tab:orange",
    "tab:purple",
    "tab:cyan",
    "tab:olive",
    "tab:pink",
)


def _as_path_list(paths: object) -> list[NDArray[np.int64]]:
    """Normalise one path or a list of paths (``Path`` or flat-id sequences) to id arrays."""
    if paths is None:
        return []
    if isinstance(paths, Path):
        return [np.asarray(paths.cells, dtype=np.int64)]
    if isinstance(paths, np.ndarray) and paths.ndim == 1 and paths.dtype.kind in "iu":
        return [paths.astype(np.int64)]
    items = list(paths)  # type: ignore[call-overload]
    if items and all(is_int(v) for v in items):
        return [np.asarray(items, dtype=np.int64)]
    out = []
    for k, p in enumerate(items):
        cells = p.cells if isinstance(p, Path) else p
        arr = np.asarray(cells)
        if arr.ndim != 1 or arr.dtype.kind not in "iu":
            raise ValueError(f"paths[{k}] is not a Path or a sequence of flat cell ids.")
        out.append(arr.astype(np.int64))
    return out


def _curve_points(curve: object, k: int) -> NDArray[np.float64] | None:
    if curve is None:
        return None
    if isinstance(curve, RefinedPath):
        # Fine enough that arcs look round at any cell size: ~20 points per r_min of curve.
        return curve.sample(max(curve.r_min / 20.0, curve.length / 4000.0))
    pts = np.asarray(curve, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ValueError(
            f"refined[{k}] has shape {pts.shape}: give a RefinedPath or (n, 2) points in metres."
        )
    return pts


def _draw_map(ax, grid: Grid, p_kill: NDArray[np.float64]):
    vmax = float(p_kill.max()) if p_kill.max() > 0 else 1.0
    if isinstance(grid, HexGrid):
        ang = np.deg2rad(30.0 + 60.0 * np.arange(6))
        ring = grid.circumradius * np.stack([np.cos(ang), np.sin(ang)], axis=1)  # (6, 2) [m]
        verts = grid.centers[:, None, :] + ring[None, :, :]
        coll = PolyCollection(verts, cmap="gray_r", edgecolors="0.85", linewidths=0.2)
        coll.set_array(p_kill)
        coll.set_clim(0.0, vmax)
        ax.add_collection(coll)
        mappable = coll
    else:
        mappable = ax.imshow(
            grid.as_image(p_kill),
            cmap="gray_r",
            vmin=0.0,
            vmax=vmax,
            origin="lower",  # row 0 at the bottom: y grows with the row (grid.py's frame)
            extent=grid.extent,
            interpolation="nearest",
        )
    xmin, xmax, ymin, ymax = grid.extent
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    return mappable


def plot_plan(
    scenario_or_risk: Scenario | RiskMap,
    paths: object = (),
    refined: Sequence[object] | None = None,
    *,
    title: str | None = None,
    out: str | os.PathLike | None = None,
    origin: object = None,
    target: object = None,
    labels: Sequence[str] | None = None,
    linestyles: Sequence[str] | None = None,
    marks: Sequence[tuple[object, str, str]] = (),
    dpi: int = 120,
) -> Figure:
    """Draw a threat map with planned paths in the style of Figures 6.5, 6.6 and 6.9.

    Parameters
    ----------
    scenario_or_risk : Scenario or RiskMap
        The map (darker = higher P(S_i)); a scenario also gives the origin and target.
    paths : Path, sequence of flat ids, or a list of them
        Vehicle ``k``'s polygonal path (§6.1: through the cell centres) is drawn in colour
        ``COLORS[k]`` with line style ``LINESTYLES[k]``.
    refined : list, optional
        Per path a :class:`planners.refine.RefinedPath`, an ``(n, 2)`` array of points [m]
        or ``None``. Where given, the refined curve is drawn bold and the polygon thin.
    title : str, optional
    out : path, optional
        Write the figure as a PNG there (atomically).
    origin, target : (row, col) or flat id, optional
        Override the scenario's (or, for a bare RiskMap, the first path's) end cells.
    labels : list of str, optional
        Legend label of each path (default ``"UAV k"``).
    linestyles : list of str, optional
        Override :data:`LINESTYLES`, e.g. ``["--", "-"]`` for a planned and a flown path.
    marks : list of (cell or (x, y), marker, label)
        Extra markers, e.g. the cell where a map change was reported (Figure 6.7's triangle).
    dpi : int

    Returns
    -------
    matplotlib.figure.Figure
    """
    if isinstance(scenario_or_risk, Scenario):
        risk = scenario_or_risk.risk
        o_default, t_default = scenario_or_risk.origin_cell, scenario_or_risk.target_cell
    elif isinstance(scenario_or_risk, RiskMap):
        risk = scenario_or_risk
        o_default = t_default = None
    else:
        raise ValueError(f"scenario_or_risk={scenario_or_risk!r} is not a Scenario or RiskMap.")
    grid = risk.grid
    cell_paths = _as_path_list(paths)
    if refined is not None and len(refined) != len(cell_paths):
        raise ValueError(
            f"refined has {len(refined)} entries for {len(cell_paths)} paths: give one per path (or None)."
        )
    if cell_paths:
        o_default = cell_paths[0][0] if o_default is None else o_default
        t_default = cell_paths[0][-1] if t_default is None else t_default
    o = grid.cell_of("origin", origin) if origin is not None else o_default
    t = grid.cell_of("target", target) if target is not None else t_default
    styles = tuple(linestyles) if linestyles else LINESTYLES

    xmin, xmax, ymin, ymax = grid.extent
    aspect = (ymax - ymin) / (xmax - xmin)  # height / width of the region
    fig = Figure(figsize=(6.4, float(np.clip(0.9 + 5.0 * aspect, 2.5, 9.0))))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    mappable = _draw_map(ax, grid, risk.p_kill)
    fig.colorbar(
        mappable,
        ax=ax,
        fraction=0.046,
        pad=0.03,
        shrink=float(np.clip(aspect, 0.4, 1.0)),
        label="P(S_i)  (darker = more dangerous)",
    )

    for k, cells in enumerate(cell_paths):
        line = {"color": COLORS[k % len(COLORS)], "linestyle": styles[k % len(styles)]}
        label = labels[k] if labels is not None else f"UAV {k + 1}"
        poly = polygonal_path(grid, cells)
        curve = _curve_points(refined[k], k) if refined is not None else None
        if curve is None:
            ax.plot(poly[:, 0], poly[:, 1], lw=2.0, label=label, **line)
        else:  # the polygon thin and faint under its refined curve
            ax.plot(poly[:, 0], poly[:, 1], lw=0.8, alpha=0.55, marker=".", ms=3, **line)
            ax.plot(curve[:, 0], curve[:, 1], lw=2.0, label=f"{label} (refined)", **line)

    for where, marker, label in marks:
        xy = (
            grid.centers[grid.cell_of("marks", where)]
            if _is_cell(where)
            else np.asarray(where, dtype=float)
        )
        ax.plot(*xy, marker=marker, ms=11, mfc="yellow", mec="black", ls="none", label=label)
    if o is not None:
        ax.plot(
            *grid.centers[o], marker="o", ms=9, mfc="white", mec="black", ls="none", label="origin"
        )
    if t is not None:
        ax.plot(
            *grid.centers[t], marker="*", ms=16, mfc="white", mec="black", ls="none", label="target"
        )

    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    if title:
        ax.set_title(title, fontsize=10)
    handles = ax.get_legend_handles_labels()[0]
    if handles:
        # Below the map, so that it never hides a path.
        ax.legend(
            loc="upper center",
            bbox_to_anchor=(0.5, -0.12),
            ncol=min(4, len(handles)),
            fontsize=7,
            frameon=False,
        )
    fig.tight_layout()
    if out is not None:
        save_figure(fig, out, dpi=dpi)
    return fig


# ------------------------------------------------------------------ experiment figures
def plot_comparison(
    scenario: Scenario,
    results: Sequence[StrategyResult],
    k: int,
    out=None,
    title: str | None = None,
) -> Figure:
    """The map with every strategy's paths (left) and the outcome distributions (right).

    Bars: Monte Carlo (with per-bar 95% Wilson intervals), or the exact distribution where no
    episodes were flown; black ticks: exact (absent on a map that changes during the flight).
    """
    ok = [r for r in results if r.paths is not None]
    fig = Figure(figsize=(12.5, 5.5))
    FigureCanvasAgg(fig)
    ax_map, ax_bar = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.1]})
    grid = scenario.grid
    mappable = _draw_map(ax_map, grid, scenario.risk.p_kill)
    fig.colorbar(mappable, ax=ax_map, fraction=0.046, pad=0.02, label="P(S)")
    styles = ("-", "--", ":", "-.")
    jitter = 0.12 * float(np.min(grid.step_lengths))  # [m] so that shared paths stay visible
    for i, r in enumerate(ok):
        colour = COLORS[i % len(COLORS)]
        offset = (i - (len(ok) - 1) / 2.0) * jitter
        for u, p in enumerate(r.paths):
            xy = grid.centers[p.cells] + offset
            ax_map.plot(
                xy[:, 0],
                xy[:, 1],
                styles[u % len(styles)],
                color=colour,
                lw=1.4,
                label=r.strategy if u == 0 else None,
            )
    o, t = grid.centers[scenario.origin_cell], grid.centers[scenario.target_cell]
    ax_map.plot(*o, "o", color="black", ms=6)
    ax_map.plot(*t, "*", color="black", ms=12)
    ax_map.legend(loc="lower right", fontsize=8, framealpha=0.85)
    ax_map.set_title("paths (line style = UAV)")
    m = len(ok[0].paths) if ok else 0
    width = 0.8 / max(len(ok), 1)
    j = np.arange(m + 1)
    for i, r in enumerate(ok):
        rep = r.monte_carlo or r.exact
        if rep is None:  # a changing map flown with no episodes: nothing to draw
            continue
        x = j - 0.4 + width * (i + 0.5)
        yerr = None
        if r.monte_carlo is not None:
            # 95% interval of each P(exactly j) from its own count (Wilson)
            ci = np.array([wilson_interval(int(c), rep.episodes) for c in rep.counts])
            yerr = np.abs(ci.T - rep.distribution)
        ax_bar.bar(
            x,
            rep.distribution,
            width,
            yerr=yerr,
            color=COLORS[i % len(COLORS)],
            label=r.strategy,
            capsize=2,
        )
        if r.exact is not None:
            ax_bar.plot(x, r.exact.distribution, "k_", ms=8)
    ax_bar.set_xticks(j)
    ax_bar.set_xlabel("UAVs that arrive")
    ax_bar.set_ylabel("probability (bars: Monte Carlo, black ticks: exact)")
    ax_bar.set_title(f"outcome distribution (mission: at least {k} of {m})")
    if ax_bar.get_legend_handles_labels()[0]:
        ax_bar.legend(fontsize=8)
    fig.suptitle(title or f"{scenario.name}: {m} UAVs, model {scenario.risk.model}")
    fig.tight_layout()
    if out is not None:
        save_figure(fig, out)
    return fig


def plot_sweep(cells: Sequence[Any], records: Mapping[str, Mapping[str, Any]], out=None) -> Figure:
    """P(>= k) by strategy across maps, with 95% Wilson intervals; one panel per (model, m, k).

    ``cells`` are :class:`uavthreat.experiments.sweeps.SweepCell` and ``records`` their results by cell id
    (:func:`uavthreat.experiments.sweeps.run_sweep`). Dots: Monte Carlo with its interval; crosses: exact.
    Cells without a result (no paths, failed, not run yet) leave a gap.
    """
    groups: dict[tuple, list[Any]] = {}
    for c in cells:
        groups.setdefault((c.model, c.n_uavs, c.k, c.episodes), []).append(c)
    n = max(len(groups), 1)
    ncols = min(n, 2)
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(6.5 * ncols, 3.8 * nrows))
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax, ((model, m, k, episodes), group) in zip(axes, groups.items(), strict=False):
        maps = list(dict.fromkeys(c.map_label for c in group))
        strategies = list(dict.fromkeys(c.strategy for c in group))
        width = 0.8 / max(len(strategies), 1)
        for si, strategy in enumerate(strategies):
            colour = COLORS[si % len(COLORS)]
            xs, ys, lo, hi, xe, ye = [], [], [], [], [], []
            for c in group:
                if c.strategy != strategy:
                    continue
                rec = records.get(c.cell_id)
                if rec is None or rec.get("status") != "ok":
                    continue
                x = maps.index(c.map_label) - 0.4 + width * (si + 0.5)
                mc, ex = rec.get("monte_carlo"), rec.get("exact")
                if mc:
                    p = mc["p_at_least"][str(k)]
                    a, b = mc["interval_95"][str(k)]
                    xs.append(x)
                    ys.append(p)
                    lo.append(max(p - a, 0.0))  # rounding may put p a hair outside
                    hi.append(max(b - p, 0.0))
                if ex:
                    xe.append(x)
                    ye.append(ex["p_at_least"][str(k)])
            if xs:
                ax.errorbar(
                    xs, ys, yerr=[lo, hi], fmt="o", ms=4, capsize=2, color=colour, label=strategy
                )
            if xe:
                ax.plot(xe, ye, "x", color=colour, ms=6, label=None if xs else strategy)
        ax.set_xticks(range(len(maps)))
        ax.set_xticklabels(maps, rotation=30, ha="right", fontsize=7)
        ax.set_ylabel(f"P(at least {k} of {m} arrive)")
        ax.set_title(f"{model}, m = {m}, k = {k}, {episodes} episodes", fontsize=10)
        ax.grid(axis="y", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # empty when no cell of the panel has a result
            ax.legend(fontsize=7)
    for ax in axes[len(groups) :]:
        ax.set_visible(False)
    fig.suptitle("sweep: dots Monte Carlo with 95% Wilson interval, crosses exact")
    fig.tight_layout()
    if out is not None:
        save_figure(fig, out)
    return fig


def plot_convergence(
    result: AsyncBellmanFordResult, path: str | os.PathLike, title: str | None = None
) -> str:
    """Save a PNG of the convergence of an asynchronous Bellman-Ford run (§5.2).

    ``max |D - D*|`` (Eq. 8 labels against the cold labels of the weights in force) and the
    number of labels not yet exact over simulated time, with the map changes and the
    convergence time marked.

    Parameters
    ----------
    result : planners.distributed.AsyncBellmanFordResult
    path : str
        Output file (PNG), written atomically.
    title : str, optional

    Returns
    -------
    str
        ``path``.
    """
    if not isinstance(result, AsyncBellmanFordResult):
        raise ValueError(
            f"result={result!r} is not an AsyncBellmanFordResult from simulate_async_bellman_ford."
        )
    fig = Figure(figsize=(7.0, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    t = result.trace_time
    err = np.where(result.trace_max_error > 0, result.trace_max_error, np.nan)
    ax.semilogy(t, err, color="C0", label=r"max $|D_i - D^*_i|$ (finite labels)")
    ax.set_xlabel("simulated time")
    ax.set_ylabel(r"max $|D - D^*|$")
    ax2 = ax.twinx()
    ax2.plot(t, result.trace_wrong, color="C1", label="labels not yet exact")
    ax2.set_ylabel("labels not yet exact")
    for k, tc in enumerate(result.change_times):
        ax.axvline(tc, color="0.5", ls="--", lw=1, label="map change" if k == 0 else None)
    ax.axvline(result.converge_time, color="C2", ls=":", lw=1.5, label="converged")
    lines = ax.get_legend_handles_labels()
    lines2 = ax2.get_legend_handles_labels()
    ax.legend(lines[0] + lines2[0], lines[1] + lines2[1], loc="upper right", fontsize=8)
    ax.set_title(
        title
        or f"Asynchronous Bellman-Ford (§5.2): {result.messages} messages, {result.updates} updates"
    )
    fig.tight_layout()
    save_figure(fig, path, dpi=110)
    return path if isinstance(path, str) else os.fspath(path)


def _is_cell(where: object) -> bool:
    if is_int(where):
        return True
    return isinstance(where, tuple) and all(is_int(v) for v in where)


def save_figure(fig: Figure, out: str | os.PathLike, dpi: int = 120) -> None:
    """Write ``fig`` as a PNG to ``out`` atomically (complete or absent)."""
    with atomic_write(out, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi)
