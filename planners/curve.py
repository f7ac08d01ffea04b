"""The §6.2 refined curve as a value: straight pieces and tangential arcs of radius ``r_min``.

:func:`planners.refine.refine_path` builds a :class:`RefinedPath` through a channel of cells
(the geometry and why it stays in the channel are in :mod:`planners.refine`); here are its
pieces (:class:`LineSegment`, :class:`ArcSegment`), the vertices it could not smooth
(:class:`Violation`, :class:`RefinementError`), and its evaluation along the arc length.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from uavthreat_env.validation import check_reals, is_int

from .turns import check_length

__all__ = ["ArcSegment", "LineSegment", "RefinedPath", "RefinementError", "Segment", "Violation"]


class RefinementError(ValueError):
    """``r_min`` is too large to smooth some vertex inside its cell (§6.2).

    Attributes
    ----------
    violations : tuple of Violation
        Every vertex that could not be smoothed, with the largest ``r_min`` that would work.
    """

    def __init__(self, message: str, violations: tuple[Violation, ...] = ()) -> None:
        super().__init__(message)
        self.violations = violations


@dataclass(frozen=True)
class LineSegment:
    """A straight piece from ``start`` to ``end`` [m]."""

    start: tuple[float, float]
    end: tuple[float, float]

    @property
    def length(self) -> float:  # [m]
        return math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1])

    @property
    def heading(self) -> float:
        """Direction of travel [rad], counter-clockwise from east."""
        return math.atan2(self.end[1] - self.start[1], self.end[0] - self.start[0])

    def evaluate(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points ``(k, 2)`` and headings ``(k,)`` at arc lengths ``s`` [m] from ``start``."""
        p0, p1 = np.asarray(self.start), np.asarray(self.end)
        length = self.length
        t = np.asarray(s, dtype=np.float64) / length if length > 0 else np.zeros(np.shape(s))
        return p0 + t[:, None] * (p1 - p0), np.full(t.shape, self.heading)


@dataclass(frozen=True)
class ArcSegment:
    """A circular arc of the smoothing circle at one vertex (Figure 6.4).

    Attributes
    ----------
    center : (float, float)
        Centre of the circle [m].
    radius : float
        Its radius [m] (``r_min``).
    start_angle, end_angle : float
        Polar angles [rad] of the start and end points about ``center``;
        ``end_angle = start_angle + direction * sweep`` (not wrapped).
    direction : int
        ``+1`` counter-clockwise (a left turn), ``-1`` clockwise (a right turn).
    vertex : int
        Position ``i`` (0-based) of the smoothed waypoint in the polygon.
    """

    center: tuple[float, float]
    radius: float
    start_angle: float
    end_angle: float
    direction: int
    vertex: int

    @property
    def sweep(self) -> float:
        """Turned angle [rad], equal to the vertex's deflection ``phi``."""
        return abs(self.end_angle - self.start_angle)

    @property
    def length(self) -> float:  # [m]
        return self.radius * self.sweep

    @property
    def start(self) -> tuple[float, float]:
        return self._at(self.start_angle)

    @property
    def end(self) -> tuple[float, float]:
        return self._at(self.end_angle)

    def _at(self, angle: float) -> tuple[float, float]:
        return (
            self.center[0] + self.radius * math.cos(angle),
            self.center[1] + self.radius * math.sin(angle),
        )

    def evaluate(self, s: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points ``(k, 2)`` and headings ``(k,)`` at arc lengths ``s`` [m] from ``start``."""
        ang = self.start_angle + self.direction * np.asarray(s, dtype=np.float64) / self.radius
        pts = np.stack(
            [
                self.center[0] + self.radius * np.cos(ang),
                self.center[1] + self.radius * np.sin(ang),
            ],
            axis=1,
        )
        # The velocity of a counter-clockwise circle points a quarter turn ahead of the radius.
        heading = ang + self.direction * (np.pi / 2.0)
        return pts, np.angle(np.exp(1j * heading))


Segment = LineSegment | ArcSegment


@dataclass(frozen=True)
class Violation:
    """A vertex that ``r_min`` cannot smooth inside its cell.

    Attributes
    ----------
    vertex : int
        Position ``i`` (0-based) of the waypoint in the polygon (and of its cell in the path).
    cell : int
        Flat id of the cell ``a_i``.
    turn : float
        Deflection ``phi`` at the vertex [rad].
    tangent_length : float
        ``d = r_min * tan(phi / 2)`` that the arc would need [m].
    budget : float
        The most the two adjacent segments allow (see the module docstring) [m].
    max_r_min : float
        The largest radius that would fit at this vertex, ``budget / tan(phi / 2)`` [m].
    """

    vertex: int
    cell: int
    turn: float
    tangent_length: float
    budget: float
    max_r_min: float

    def describe(self, r_min: float) -> str:
        return (
            f"vertex {self.vertex} (cell {self.cell}) turns by {math.degrees(self.turn):.1f}°: "
            f"r_min={r_min:g} m needs tangent length {self.tangent_length:.4g} m but only "
            f"{self.budget:.4g} m fit inside the cell; r_min <= {self.max_r_min:.6g} m works there"
        )


@dataclass(frozen=True, eq=False)
class RefinedPath:
    """The §6.2 refined curve: straight pieces and tangential arcs of radius ``r_min``.

    Attributes
    ----------
    segments : tuple of LineSegment | ArcSegment
        The curve in order of travel; consecutive pieces share their end points. Where
        ``feasible`` is true, headings are continuous too (the arcs are tangential).
    waypoints : ndarray, shape (l, 2)
        The §6.1 polygon [m] (read-only).
    cells : ndarray of int64, shape (l,)
        The channel ``a_1 ... a_l`` (read-only).
    r_min : float
        Radius of the arcs [m].
    length : float
        Length of the curve [m]: polygon length minus ``2 d_i`` plus ``r_min phi_i`` per arc.
    feasible : bool
        Whether every vertex was smoothed. If not (``on_violation="flag"``), the vertices in
        ``violations`` are left as sharp corners, so the curve still stays in the channel
        but is not flyable with turn radius ``r_min`` there.
    violations : tuple of Violation
        The vertices that could not be smoothed and why.
    """

    segments: tuple[Segment, ...]
    waypoints: NDArray[np.float64]
    cells: NDArray[np.int64]
    r_min: float
    length: float
    feasible: bool
    violations: tuple[Violation, ...] = field(default=())

    def __post_init__(self) -> None:
        for name, dtype in (("waypoints", np.float64), ("cells", np.int64)):
            arr = np.array(getattr(self, name), dtype=dtype)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def polygon_length(self) -> float:
        """Length of the unsmoothed polygon [m]."""
        return float(np.sum(np.hypot(*np.diff(self.waypoints, axis=0).T)))

    @property
    def arcs(self) -> tuple[ArcSegment, ...]:
        return tuple(s for s in self.segments if isinstance(s, ArcSegment))

    def evaluate(self, s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points ``(k, 2)`` [m] and headings ``(k,)`` [rad] at arc lengths ``s`` [m].

        ``s`` is clipped to ``[0, length]``. At a junction the later segment is used.
        """
        s_arr = check_reals("s", s, what="arc lengths in metres").reshape(-1)
        if not np.all(np.isfinite(s_arr)):
            raise ValueError("s has NaN or infinite arc lengths: give finite lengths in metres.")
        s_arr = np.clip(s_arr, 0.0, self.length)
        seg_len = np.array([seg.length for seg in self.segments])
        starts = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
        which = np.clip(np.searchsorted(starts, s_arr, side="right") - 1, 0, len(self.segments) - 1)
        pts = np.empty((s_arr.size, 2))
        hdg = np.empty(s_arr.size)
        for j in np.unique(which):
            m = which == j
            seg = self.segments[j]
            local = np.clip(s_arr[m] - starts[j], 0.0, seg_len[j])
            pts[m], hdg[m] = seg.evaluate(local)
        return pts, hdg

    def sample(self, spacing: float | None = None, *, n: int | None = None) -> NDArray[np.float64]:
        """Points along the curve [m], shape ``(k, 2)``, from start to end inclusive.

        Give either ``spacing`` [m] (``k = ceil(length / spacing) + 1`` evenly spaced points,
        so no gap exceeds ``spacing``) or ``n`` (exactly ``n >= 2`` evenly spaced points).
        """
        if (spacing is None) == (n is None):
            raise ValueError(
                f"sample got spacing={spacing!r} and n={n!r}: give exactly one of them."
            )
        if n is not None:
            if not is_int(n) or n < 2:
                raise ValueError(f"n={n!r} is not an int >= 2: give the number of points wanted.")
            k = int(n)
        else:
            step = check_length("spacing", spacing)
            k = int(math.ceil(self.length / step)) + 1
        return self.evaluate(np.linspace(0.0, self.length, k))[0]
