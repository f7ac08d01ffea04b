"""One evaluation of a team routing strategy on a scenario (paper §7, §9).

:func:`evaluate_strategy` is the single implementation behind ``uavthreat compare`` (every
strategy of one map) and ``uavthreat sweep`` (one cell of the grid): it plans the team's paths
with :func:`planners.team.strategies.team_paths`, evaluates them exactly
(:func:`uavthreat_env.evaluation.exact_report`, the §7 probabilities of Eq. 3 on one static
map) where that applies, and flies them ``episodes`` times on the batched simulator
(:func:`uavthreat_env.evaluation.monte_carlo`, 95% Wilson intervals).

The exact figure is omitted (``exact is None``, with the reason in ``note``) when

* the scenario's map changes during the flight (scripted events, moving threats or patrols):
  the exact evaluation assumes one static map, so only Monte Carlo measures such a mission;
* the joint state space of the team is too large for the exact evaluation
  (:class:`uavthreat_env.evaluation.EvaluationError`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from planners.path import NoPathError, Path
from planners.team.strategies import STRATEGIES, team_paths
from uavthreat_env.evaluation import (
    MissionReport,
    exact_report,
    monte_carlo,
)
from uavthreat_env.exact import MAX_EXACT_STATES, ExactStatesError
from uavthreat_env.scenario import Scenario
from uavthreat_env.validation import check_choice, check_int

__all__ = [
    "DEFAULT_C",
    "DYNAMIC_MAP_NOTE",
    "StrategyResult",
    "evaluate_strategy",
    "exact_applies",
    "shared_cells",
]

#: Eq. 7 per-move constant of the strategy comparisons: with c = 0 every route of the §8 map
#: that has a zero-risk detour reaches P = 1 and the strategies do not differ.
DEFAULT_C = 0.1
#: ``note`` of a result whose exact figure was omitted because the map changes in flight.
DYNAMIC_MAP_NOTE = "exact skipped: the scenario's map changes during the flight"


@dataclass(frozen=True, eq=False)
class StrategyResult:
    """One strategy's paths and evaluations.

    ``paths`` is None when the strategy has none (``error`` says why, e.g. too few disjoint
    routes); ``exact`` is None when the exact evaluation does not apply (``note`` says why);
    ``monte_carlo`` is None when no episodes were asked for.
    """

    strategy: str
    paths: list[Path] | None
    exact: MissionReport | None
    monte_carlo: MissionReport | None
    plan_seconds: float
    error: str = ""  # why the strategy has no paths
    note: str = ""  # why there is no exact figure

    @property
    def mean_moves(self) -> float:
        """Mean number of moves of the team's paths."""
        if self.paths is None:
            raise ValueError(f"strategy {self.strategy!r} has no paths: {self.error}")
        return float(np.mean([p.n_moves for p in self.paths]))


def exact_applies(scenario: Scenario) -> bool:
    """Whether the exact evaluation describes ``scenario``: one static map for the whole flight.

    False with scripted map changes (``events``), moving threats (``threat_speed > 0``) or
    patrols, whose flights only the simulator (Monte Carlo) measures.
    """
    return not scenario.events and scenario.threat_speed == 0.0 and not scenario.patrols


def shared_cells(paths: list[Path]) -> int:
    """Cells (origin and target excepted) entered by more than one UAV."""
    inner = [np.unique(p.cells[1:-1]) for p in paths]
    _, counts = np.unique(np.concatenate(inner), return_counts=True)
    return int((counts > 1).sum())


# A signature with a numpy docstring, alike in shape to evaluate_agent's and the planners'
# only.
def evaluate_strategy(
    scenario: Scenario,
    strategy: str,
    n_uavs: int,
    k: int = 1,
    *,
    c: float = DEFAULT_C,
    penalty: float | None = None,
    episodes: int = 0,
    seed: int | None = 0,
    chunk_size: int | None = None,
    progress: bool | None = False,
) -> StrategyResult:
    """Plan ``strategy`` for ``n_uavs`` UAVs on ``scenario`` and evaluate it (§7, §9).

    Parameters
    ----------
    scenario : Scenario
    strategy : str
        One of :data:`planners.team.strategies.STRATEGIES`.
    n_uavs, k : int
        Team size m and mission threshold (at least k of m arrive; ``optimize`` maximises
        P(>= k)).
    c : float
        Eq. 7 per-move constant (default :data:`DEFAULT_C`).
    penalty : float, optional
        ``sequential-penalty``: the §7 penalty [link-weight units] (default: the strategy's).
    episodes : int
        Monte Carlo episodes (0: no Monte Carlo).
    seed : int, optional
        Monte Carlo seed.
    chunk_size : int, optional
        Monte Carlo episodes simulated together (memory grows with it); default: the one of
        :func:`uavthreat_env.evaluation.monte_carlo`.
    progress : bool, optional
        Monte Carlo progress bar (None: when the output is a terminal).

    Returns
    -------
    StrategyResult
        With ``paths = None`` and ``error`` set when the strategy has no paths (not an
        error: e.g. fewer node-disjoint routes than UAVs). The exact figure is omitted, with
        ``note``, on a map that changes during the flight or a team too large for it.
    """
    if not isinstance(scenario, Scenario):
        raise ValueError(f"scenario={scenario!r} is not a Scenario.")
    check_choice("strategy", strategy, STRATEGIES)
    episodes = check_int(
        "episodes", episodes, lo=0, hint="give an int >= 0 (0 = exact evaluation only)"
    )
    if chunk_size is not None:
        chunk_size = check_int(
            "chunk_size", chunk_size, lo=1, hint="give the Monte Carlo episodes per batch, >= 1"
        )
    # n_uavs, k, c and penalty are checked by team_paths, which names them
    t0 = time.perf_counter()
    try:
        paths = team_paths(
            scenario.risk,
            scenario.origin,
            scenario.target,
            n_uavs,
            strategy,
            c=c,
            penalty=penalty,
            k=k,
        )
    except NoPathError as exc:
        return StrategyResult(strategy, None, None, None, time.perf_counter() - t0, str(exc))
    plan_seconds = time.perf_counter() - t0
    exact, note = None, ""
    if not exact_applies(scenario):
        note = DYNAMIC_MAP_NOTE
    else:
        try:
            exact = exact_report(scenario.risk, paths)
        except ExactStatesError as exc:  # too many joint states: Monte Carlo only
            note = (
                f"exact skipped: {exc.n_uavs} UAVs on {exc.n_paths} distinct paths make "
                f"{exc.n_states} joint states, above MAX_EXACT_STATES={MAX_EXACT_STATES}"
            )
    mc = None
    if episodes > 0:
        chunk = {} if chunk_size is None else {"chunk_size": chunk_size}
        mc = monte_carlo(scenario, paths, episodes, seed=seed, progress=progress, **chunk)
    return StrategyResult(strategy, paths, exact, mc, plan_seconds, note=note)
