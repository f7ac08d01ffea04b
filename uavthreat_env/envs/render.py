"""Rendering of an episode of the simulator: RGB frames, text frames and a matplotlib window.

The functions take a :class:`Scene` of plain arrays (the grid, the belief P(S), the UAVs' cells),
so any front end (ParallelEnv, Gymnasium env, scripts) renders the same picture. Images are in the
grid's offset layout (row 0 at the top; odd hex rows shifted half a cell to the east).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from ..grid import Grid

__all__ = ["Scene", "rgb_frame", "ansi_frame", "HumanWindow", "UAV_COLORS"]

UAV_COLORS = np.array(
    [
        [31, 119, 180],
        [255, 127, 14],
        [44, 160, 44],
        [148, 103, 189],
        [23, 190, 207],
        [227, 119, 194],
    ],
    dtype=np.uint8,
)
_TARGET = np.array([255, 200, 0], dtype=np.uint8)
_ORIGIN = np.array([0, 90, 200], dtype=np.uint8)
_THREAT = np.array([220, 20, 20], dtype=np.uint8)
_SHADES = " .:-=+*%@"  # ansi: increasing P(S)


class Scene(NamedTuple):
    """What a frame shows: one episode's map and UAVs at one step."""

    grid: Grid
    p_kill: NDArray[np.float64]
    """(n,) the belief P(S) of each cell (1 = impassable)."""
    positions: Sequence[int]
    """(m,) each UAV's flat cell."""
    active: Sequence[bool]
    """(m,) whether each UAV still flies (drawn filled; hollow once done)."""
    target: int
    origin: int | None = None


def _cell_px(grid: Grid, cell_px: int | None) -> int:
    if cell_px is None:
        cell_px = max(4, min(24, 480 // max(grid.rows, grid.cols)))
    return int(cell_px) + (int(cell_px) % 2)  # even, so hex rows shift by whole pixels


def _cell_box(grid: Grid, cell: int, s: int) -> tuple[int, int]:
    """Top-left pixel (y, x) of ``cell`` in a frame with ``s`` pixels per cell."""
    r, c = divmod(int(cell), grid.cols)
    shift = s // 2 if (grid.kind == "hex" and r % 2 == 1) else 0
    return r * s, c * s + shift


def rgb_frame(
    scene: Scene,
    trails: Sequence[Sequence[int]] | None = None,
    threats: NDArray | None = None,
    cell_px: int | None = None,
) -> NDArray[np.uint8]:
    """A uint8 (H, W, 3) picture: the map shaded by P(S) (white 0 to black 1), trails, target,
    origin, UAVs (filled while active, hollow when done) and optionally the true threats
    (``threats`` (n,) counts; a red dot where > 0)."""
    grid, p_kill, positions, active, target, origin = scene
    s = _cell_px(grid, cell_px)
    extra = s // 2 if grid.kind == "hex" else 0
    img = np.full((grid.rows * s, grid.cols * s + extra, 3), 255, dtype=np.uint8)
    shade = (255.0 * (1.0 - np.clip(np.asarray(p_kill, dtype=np.float64), 0.0, 1.0))).astype(
        np.uint8
    )
    for cell in range(grid.n_cells):
        y, x = _cell_box(grid, cell, s)
        img[y : y + s, x : x + s] = shade[cell]
    q = max(1, s // 4)

    def fill(cell: int, color: NDArray[np.uint8], inset: int, hollow: bool = False) -> None:
        y, x = _cell_box(grid, cell, s)
        y0, y1, x0, x1 = y + inset, y + s - inset, x + inset, x + s - inset
        if hollow:
            img[y0:y1, x0 : x0 + q] = color
            img[y0:y1, x1 - q : x1] = color
            img[y0 : y0 + q, x0:x1] = color
            img[y1 - q : y1, x0:x1] = color
        else:
            img[y0:y1, x0:x1] = color

    if threats is not None:
        for cell in np.flatnonzero(np.asarray(threats) > 0):
            fill(int(cell), _THREAT, s // 3)
    for i, trail in enumerate(trails or ()):
        light = (0.5 * UAV_COLORS[i % len(UAV_COLORS)] + 127).astype(np.uint8)
        for cell in trail:
            fill(int(cell), light, s // 3)
    if origin is not None:
        fill(origin, _ORIGIN, 0, hollow=True)
    fill(target, _TARGET, 0, hollow=True)
    for i, (cell, alive) in enumerate(zip(positions, active, strict=False)):
        fill(int(cell), UAV_COLORS[i % len(UAV_COLORS)], q, hollow=not alive)
    return img


def ansi_frame(scene: Scene) -> str:
    """A text picture: P(S) shaded by ``' .:-=+*%@'``, ``#`` impassable, ``O`` origin, ``T``
    target, UAV i as the letter ``A + i`` (lower case once it is done)."""
    grid, p_kill, positions, active, target, origin = scene
    ps = np.asarray(p_kill, dtype=np.float64)
    levels = np.minimum((ps * (len(_SHADES) - 1)).round().astype(int), len(_SHADES) - 1)
    chars = np.array([_SHADES[v] for v in levels], dtype="<U1")
    chars[ps >= 1.0] = "#"
    if origin is not None:
        chars[origin] = "O"
    chars[target] = "T"
    for i, (cell, alive) in enumerate(zip(positions, active, strict=False)):
        letter = chr(ord("A") + i % 26)
        chars[int(cell)] = letter if alive else letter.lower()
    lines = []
    for r in range(grid.rows):
        indent = " " if (grid.kind == "hex" and r % 2 == 1) else ""
        lines.append(indent + " ".join(chars[r * grid.cols : (r + 1) * grid.cols]))
    return "\n".join(lines) + "\n"


def _interactive_backend(name: str) -> bool:
    try:
        from matplotlib.backends import BackendFilter, backend_registry

        return name.lower() not in backend_registry.list_builtin(BackendFilter.NON_INTERACTIVE)
    except ImportError:  # matplotlib < 3.9
        return name.lower() not in ("agg", "cairo", "pdf", "pgf", "ps", "svg", "template")


class HumanWindow:
    """A matplotlib window showing RGB frames (works, without showing, under the Agg backend).

    Each window is a figure of its own, titled ``title``: several environments in one process
    (two ``render_mode="human"`` envs, a sync vector env of them, an env made again without
    ``close()``) each draw in their own window."""

    def __init__(self, title: str = "uavthreat", fps: int = 4) -> None:
        self.title = title
        self.fps = fps
        self._fig = None
        self._im = None

    def show(self, frame: NDArray[np.uint8]) -> None:
        import matplotlib.pyplot as plt  # lazy: matplotlib is only needed for human rendering

        if self._fig is None or not plt.fignum_exists(self._fig.number):
            self._fig, ax = plt.subplots()  # a new figure: a shared `num` would be one window
            manager = self._fig.canvas.manager
            if manager is not None:
                manager.set_window_title(self.title)
            ax.set_axis_off()
            self._im = ax.imshow(frame)
        else:
            self._im.set_data(frame)
        self._fig.canvas.draw_idle()
        if _interactive_backend(plt.get_backend()):
            plt.pause(1.0 / self.fps)
        else:  # Agg in tests and headless runs: draw, do not wait for a window that never opens
            self._fig.canvas.draw()

    def close(self) -> None:
        if self._fig is not None:
            import matplotlib.pyplot as plt

            plt.close(self._fig)
            self._fig = None
            self._im = None
