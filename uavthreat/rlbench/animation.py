"""A short GIF per task: the best agent beside the reference, flying the same test map.

The episodes are those recorded by :func:`uavthreat.rlbench.runs.fly_episode` (first test map,
the same episode seed for both). Frames are drawn with matplotlib (Agg) and written with
Pillow's GIF writer into an atomic file.
"""

from __future__ import annotations

import os
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from uavthreat.rlbench.runs import read_run, reference_path
from uavthreat.rlbench.suites import Suite
from uavthreat_env.atomic import atomic_write

__all__ = ["best_agent", "render_episodes_gif", "write_task_animations", "MAX_FRAMES"]

#: Longest animation [frames]; longer episodes are shown every n-th step.
MAX_FRAMES = 60
_UAV_COLOURS = ("tab:red", "tab:blue", "tab:green", "tab:orange")


def best_agent(results: dict[str, Any], task: str) -> str | None:
    """The agent (other than the reference) of highest mean normalised success on ``task``."""
    best, value = None, -np.inf
    for a, d in results["agents"].items():
        if a == "reference" or task not in d["tasks"]:
            continue
        v = d["tasks"][task]["normalised"]["mean"]
        if v > value:
            best, value = a, v
    return best


def _belief_at(traj: dict[str, Any], frame: int) -> np.ndarray:
    current = traj["beliefs"][0][1]
    for start, belief in traj["beliefs"]:
        if start <= frame:
            current = belief
    return np.asarray(current, dtype=np.float64).reshape(traj["shape"])


def render_episodes_gif(
    episodes: list[tuple[str, dict[str, Any]]], out: str | os.PathLike, title: str = ""
) -> None:
    """Animate recorded episodes side by side (same map) into the GIF ``out``."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from PIL import Image

    length = max(len(tr["cells"]) for _, tr in episodes)
    stride = max(1, int(np.ceil(length / MAX_FRAMES)))
    frames_idx = list(range(0, length, stride))
    if frames_idx[-1] != length - 1:
        frames_idx.append(length - 1)
    images = []
    for f in frames_idx:
        fig = Figure(figsize=(3.2 * len(episodes), 3.5), dpi=70)
        canvas = FigureCanvasAgg(fig)
        for p, (label, tr) in enumerate(episodes):
            ax = fig.add_subplot(1, len(episodes), p + 1)
            rows, cols = tr["shape"]
            ax.imshow(_belief_at(tr, f), cmap="Greys", vmin=0, vmax=1, origin="upper")
            ax.plot(tr["target"][1], tr["target"][0], "*", color="gold", ms=12, mec="k")
            g = min(f, len(tr["cells"]) - 1)
            for u in range(len(tr["cells"][0])):
                colour = _UAV_COLOURS[u % len(_UAV_COLOURS)]
                trail = [c[u] for c in tr["cells"][: g + 1] if c[u] >= 0]
                if trail:
                    r, c = np.divmod(np.asarray(trail), cols)
                    ax.plot(c, r, "-", color=colour, lw=1.2)
                    if tr["cells"][g][u] >= 0:
                        ax.plot(c[-1], r[-1], "o", color=colour, ms=6, mec="k")
                    else:
                        ax.plot(c[-1], r[-1], "x", color=colour, ms=8, mew=2)
            arrived = sum(tr["reached"]) if g == len(tr["cells"]) - 1 else None
            ax.set_title(
                f"{label}" + ("" if arrived is None else f": {arrived} arrived"), fontsize=9
            )
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_xlim(-0.5, cols - 0.5)
            ax.set_ylim(rows - 0.5, -0.5)
        fig.suptitle(f"{title} step {f}", fontsize=9)
        fig.tight_layout()
        canvas.draw()
        images.append(Image.fromarray(np.asarray(canvas.buffer_rgba())[..., :3]))
    durations = [120] * (len(images) - 1) + [1200]  # [ms]; hold the last frame
    with atomic_write(out, "wb") as fh:
        images[0].save(
            fh,
            format="GIF",
            save_all=True,
            append_images=images[1:],
            duration=durations,
            loop=0,
        )


def write_task_animations(
    out: str | os.PathLike, suite: Suite, results: dict[str, Any], runs: dict
) -> list[str]:
    """``OUT/animations/TASK.gif`` for every task with an agent besides the reference; returns
    the paths written, relative to ``out``."""
    out = FilePath(out)
    made = []
    for t in suite.tasks:
        agent = best_agent(results, t.name)
        ref = read_run(reference_path(out, t.name))
        if agent is None or ref is None or not ref.get("trajectory"):
            continue
        recs = [r for r in runs[agent][t.name] if r.get("trajectory")]
        if not recs:
            continue
        best = max(recs, key=lambda r: (r["p_success"], -r["seed"]))
        (out / "animations").mkdir(exist_ok=True)
        path = out / "animations" / f"{t.name}.gif"
        render_episodes_gif(
            [
                (f"{agent} (seed {best['seed']})", best["trajectory"]),
                ("reference", ref["trajectory"]),
            ],
            path,
            title=f"{t.name}:",
        )
        made.append(f"animations/{t.name}.gif")
    return made
