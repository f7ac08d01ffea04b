"""The RL benchmark's figures: the model comparison's bars and the protocol's aggregates,
performance profiles and learning curves (as rliable draws them)."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from uavthreat.experiments.figures import COLORS, save_figure

__all__ = ["plot_benchmark_rl", "plot_rl_aggregates", "plot_rl_profiles", "plot_rl_learning_curves"]


def plot_benchmark_rl(rows: Sequence[Mapping[str, Any]], out: str | os.PathLike) -> Figure:
    """Grouped bars of P(>= 1) with 95% intervals, one group per mission (``uavthreat benchmark-rl``).

    ``rows`` are those of :func:`uavthreat.rlbench.models.benchmark`; the PNG goes to ``out``.
    """
    missions = list(dict.fromkeys(r["mission"] for r in rows))
    policies = list(dict.fromkeys(r["policy"] for r in rows))
    fig = Figure(figsize=(max(6, 2.2 * len(missions)), 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / max(len(policies), 1)
    for p_i, pol in enumerate(policies):
        xs, ys, err = [], [], [[], []]
        for m_i, mis in enumerate(missions):
            for r in rows:
                if r["mission"] == mis and r["policy"] == pol:
                    lo, hi = (float(v) for v in r["P(>=1) 95%"].strip("[]").split(","))
                    xs.append(m_i + p_i * width)
                    ys.append(r["P(>=1)"])
                    err[0].append(max(r["P(>=1)"] - lo, 0.0))
                    err[1].append(max(hi - r["P(>=1)"], 0.0))
        ax.bar(xs, ys, width, yerr=err, capsize=3, label=pol)
    ax.set_xticks([i + 0.4 - width / 2 for i in range(len(missions))])
    ax.set_xticklabels(missions, fontsize=8)
    ax.set_ylabel("P(at least one UAV arrives)")
    ax.set_ylim(0, 1.05)
    ax.legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    save_figure(fig, out, dpi=100)
    return fig


def plot_rl_aggregates(
    results: Mapping[str, Any], stats: Mapping[str, Any], out: str | os.PathLike
) -> Figure:
    """IQM, mean, median and optimality gap of every agent with their 95 % stratified-bootstrap
    intervals (``uavthreat benchmark-rl --suite``; the documents of
    :mod:`uavthreat.rlbench.outputs`), one panel per aggregate, as rliable draws them."""
    agents = list(results["agents"])
    panels = [
        ("IQM", "iqm"),
        ("Mean", "mean"),
        ("Median", "median"),
        ("Optimality gap", "optimality_gap"),
    ]
    fig = Figure(figsize=(11, 0.45 * max(len(agents), 2) + 1.4))
    FigureCanvasAgg(fig)
    for p, (title, key) in enumerate(panels):
        ax = fig.add_subplot(1, len(panels), p + 1)
        for i, a in enumerate(agents):
            g = results["agents"][a]["aggregate"]
            ci = stats["median_ci"][a] if key == "median" else g[f"{key}_ci"]
            colour = COLORS[i % len(COLORS)]
            # a zero-width interval (every run alike) still shows as a thin bar
            width = max(ci[1] - ci[0], 0.008)
            ax.barh(
                i,
                width,
                left=ci[0] - (width - (ci[1] - ci[0])) / 2,
                height=0.6,
                color=colour,
                alpha=0.6,
            )
            ax.plot([g[key]] * 2, [i - 0.3, i + 0.3], color="k", lw=1.5)
        ax.set_yticks(range(len(agents)))
        ax.set_yticklabels(agents if p == 0 else [""] * len(agents), fontsize=8)
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("normalised success" if key != "optimality_gap" else "1 - min(score, 1)")
        ax.grid(axis="x", alpha=0.3)
    fig.suptitle(
        f"suite {results['suite']} v{results['version']}: 95% stratified-bootstrap intervals",
        fontsize=10,
    )
    fig.tight_layout()
    save_figure(fig, out, dpi=100)
    return fig


def plot_rl_profiles(stats: Mapping[str, Any], out: str | os.PathLike) -> Figure:
    """Performance profiles: fraction of runs with normalised success > tau, with 95 % bands."""
    prof = stats["performance_profiles"]
    taus = np.asarray(prof["taus"])
    fig = Figure(figsize=(6, 4))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for i, a in enumerate(a for a in prof if a != "taus"):
        colour = COLORS[i % len(COLORS)]
        ax.plot(taus, prof[a]["profile"], color=colour, label=a)
        ax.fill_between(taus, prof[a]["lo"], prof[a]["hi"], color=colour, alpha=0.2)
    ax.set_xlabel(r"normalised success $\tau$")
    ax.set_ylabel(r"fraction of runs with score > $\tau$")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out, dpi=100)
    return fig


def _curve_panels(
    panels: Mapping[str, Mapping[str, Mapping[str, list]]], key: str, ylabel: str, out: Any
) -> Figure:
    """One panel per title of ``panels`` ({title: {agent: band}}): ``band[key]`` against
    ``band["steps"]`` with the ``lo``-``hi`` band (an error bar for a single evaluation)."""
    titles = list(panels)
    cols = min(3, max(len(titles), 1))
    rows = math.ceil(len(titles) / cols)
    fig = Figure(figsize=(4.2 * cols, 3.0 * rows))
    FigureCanvasAgg(fig)
    agents = list(dict.fromkeys(a for per in panels.values() for a in per))
    for j, title in enumerate(titles):
        ax = fig.add_subplot(rows, cols, j + 1)
        for i, a in enumerate(agents):
            band = panels[title].get(a)
            if band is None:
                continue
            colour = COLORS[i % len(COLORS)]
            ax.plot(band["steps"], band[key], "o-", ms=3, color=colour, label=a)
            if len(band["steps"]) > 1:
                ax.fill_between(band["steps"], band["lo"], band["hi"], color=colour, alpha=0.2)
            else:  # one evaluation (imitation): the band is an error bar
                m = band[key][0]
                err = [[max(m - band["lo"][0], 0.0)], [max(band["hi"][0] - m, 0.0)]]
                ax.errorbar(band["steps"], band[key], yerr=err, color=colour, capsize=3)
        ax.axhline(1.0, color="k", ls="--", lw=0.8)
        ax.set_title(title, fontsize=9)
        ax.set_xlabel("training steps", fontsize=8)
        ax.set_ylabel(ylabel, fontsize=8)
        ax.set_ylim(-0.05, 1.25)
        ax.grid(alpha=0.3)
        if j == 0:
            ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out, dpi=90)
    return fig


def plot_rl_learning_curves(stats: Mapping[str, Any], out: str | os.PathLike) -> Figure:
    """Per task: normalised validation success against training steps, mean over seeds with a
    95 % bootstrap band, one line per trained agent."""
    panels: dict[str, dict[str, Any]] = {}
    for a, per in stats["learning_curves"].items():
        for t, band in per.items():
            panels.setdefault(t, {})[a] = band
    return _curve_panels(panels, "mean", "normalised success (val.)", out)


def plot_rl_sample_efficiency(stats: Mapping[str, Any], out: str | os.PathLike) -> Figure:
    """Per tier: the IQM of normalised validation success over its tasks and seeds against
    agent-steps with its 95 % stratified-bootstrap band (:mod:`uavthreat.rlbench.efficiency`)."""
    panels: dict[str, dict[str, Any]] = {}
    for a, per in stats["sample_efficiency"].items():
        for tier, band in per.items():
            panels.setdefault(f"tier {tier}", {})[a] = band
    return _curve_panels(panels, "iqm", "IQM normalised success (val.)", out)
