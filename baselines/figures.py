"""Figures in the style of the paper's §8 plots (Figures 6.5, 6.6 and 6.9).

A grayscale map in which darker cells have a higher P(S_i), the origin and the target
(marked ``*`` as in the paper), each vehicle's polygonal path (§6.1) and refined curve (§6.2)
drawn solid, dashed and dotted for vehicles 1, 2 and 3 (Figure 6.9). Hex grids are drawn as
hexagons. Drawing lives here, in ``baselines``, so that the planners and the environment
never plot.

The figures are built on :class:`matplotlib.figure.Figure` with the Agg canvas: no pyplot
state, no window, nothing shown; :func:`plot_plan` writes a PNG when given ``out``.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from numpy.typing import NDArray

from planners.path import Path
from planners.refine import RefinedPath, polygonal_path
from uavthreat_env.atomic import atomic_write
from uavthreat_env.grid import Grid, HexGrid
from uavthreat_env.risk import RiskMap
from uavthreat_env.scenario import Scenario

__all__ = ["plot_plan", "save_figure", "LINESTYLES", "COLORS"]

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
    if items and all(isinstance(v, (int, np.integer)) for v in items):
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
        color, style = COLORS[k % len(COLORS)], styles[k % len(styles)]
        label = labels[k] if labels is not None else f"UAV {k + 1}"
        poly = polygonal_path(grid, cells)
        curve = _curve_points(refined[k], k) if refined is not None else None
        if curve is None:
            ax.plot(poly[:, 0], poly[:, 1], linestyle=style, color=color, lw=2.0, label=label)
        else:
            ax.plot(
                poly[:, 0],
                poly[:, 1],
                linestyle=style,
                color=color,
                lw=0.8,
                alpha=0.55,
                marker=".",
                ms=3,
            )
            ax.plot(
                curve[:, 0],
                curve[:, 1],
                linestyle=style,
                color=color,
                lw=2.0,
                label=f"{label} (refined)",
            )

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


def _is_cell(where: object) -> bool:
    if isinstance(where, (int, np.integer)) and not isinstance(where, bool):
        return True
    return isinstance(where, tuple) and all(isinstance(v, (int, np.integer)) for v in where)


def save_figure(fig: Figure, out: str | os.PathLike, dpi: int = 120) -> None:
    """Write ``fig`` as a PNG to ``out`` atomically (complete or absent)."""
    with atomic_write(out, "wb") as fh:
        fig.savefig(fh, format="png", dpi=dpi)


def learning_curve(log: list[dict[str, Any]], path: str | os.PathLike, title: str = "") -> None:
    """Agent P(>= k) with its 95 % interval and the reference's against training steps (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavthreat_env.atomic import atomic_write

    steps = [r["timesteps"] for r in log]
    fig, ax = plt.subplots(figsize=(6, 4))
    k = log[0]["k"] if log else 1
    ax.plot(steps, [r["agent_p_at_least_k"] for r in log], "o-", label="agent")
    ax.fill_between(
        steps,
        [r["agent_ci_low"] for r in log],
        [r["agent_ci_high"] for r in log],
        alpha=0.25,
        label="agent 95% interval",
    )
    if log:
        ax.axhline(log[-1]["reference_p_at_least_k"], color="k", ls="--", label="reference")
    ax.set_xlabel("environment steps")
    ax.set_ylabel(f"P(at least {k} arrive)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title, fontsize=9)
    ax.legend(loc="lower right")
    fig.tight_layout()
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=100)
    plt.close(fig)
