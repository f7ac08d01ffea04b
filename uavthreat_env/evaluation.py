"""Mission evaluation by simulation: Monte Carlo of fixed paths and policy play (paper §7, §9).

* :func:`monte_carlo` flies fixed paths open loop on the batched simulator
  (:class:`uavthreat_env.sim.BatchSim`, the one copy of the dynamics);
* :func:`evaluate_policy` plays any policy with a ``predict(observation)`` method (the
  :class:`Policy` protocol) through the PettingZoo environment.

Fixed paths flown open loop occupy only their own cells, so Monte Carlo simulates only those
(the simulator's ``region``): its per-cell tables and per-episode state, and so its time and
memory, grow with the paths, not the map, and its episodes are the whole-map simulator's, draw
for draw (see :func:`monte_carlo` for when the whole map is simulated instead). It runs in
batches whose size comes from a memory budget (:func:`chunk_for_budget`,
:func:`episode_state_bytes`) counted per simulated cell, so the per-episode state stays bounded
whatever the map. Both return a :class:`~uavthreat_env.report.MissionReport` and follow the model of
:mod:`uavthreat_env.exact` (presences drawn once per episode and shared by the UAVs, one kill
chance per entry). For users, this module also re-exports the exact evaluation
(:func:`exact_outcome`, :func:`exact_report`, :func:`conditional_presence`) and the report
types (:class:`MissionReport`, :func:`wilson_interval`, :class:`EvaluationError`), so
``from uavthreat_env.evaluation import exact_outcome, monte_carlo`` keeps working.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from .exact import MAX_EXACT_STATES, conditional_presence, exact_outcome, exact_report
from .flight_paths import as_path_cells, check_flyable
from .report import EvaluationError, MissionReport, combine_reports, wilson_interval
from .risk import RiskMap, kill_probability
from .scenario import Scenario
from .validation import as_generator, check_count, check_int, check_seed, is_int

__all__ = [
    "DEFAULT_CHUNK",
    "DEFAULT_MEMORY_BUDGET",
    "chunk_for_budget",
    "episode_state_bytes",
    "episode_seeds",
    "Policy",
    "evaluate_policy",
    "monte_carlo",
    # re-exported from uavthreat_env.exact, .flight_paths and .report
    "MAX_EXACT_STATES",
    "EvaluationError",
    "MissionReport",
    "as_path_cells",
    "check_flyable",
    "combine_reports",
    "conditional_presence",
    "exact_outcome",
    "exact_report",
    "wilson_interval",
]

# --------------------------------------------------------------------------- Monte Carlo
DEFAULT_CHUNK = 4096  # most episodes per batch: fastest with BatchSim.run in bench_montecarlo
# Bytes of per-episode simulator state one batch may hold: with the defaults, n simulated cells
# (the paths' cells, or the map's when monte_carlo simulates all of it) get batches of
# min(4096, 64 MiB / (2 n + ...)) episodes (4096 up to ~8k cells, 8 for 4M cells), so this
# part of the memory stays at most 64 MiB whatever the map.
DEFAULT_MEMORY_BUDGET = 64 * 2**20


def episode_state_bytes(
    n_cells: int, n_uavs: int, *, per_episode_beliefs: bool = False, n_events: int = 0
) -> int:
    """Estimated bytes :class:`~uavthreat_env.sim.BatchSim` holds per episode (its batch state).

    ``n_cells`` is the number of cells simulated: the map's, or the region's when the
    simulator is restricted to one (:func:`monte_carlo`'s paths).
    Per episode: the threat table ``truth`` (``int16`` per cell, 2 bytes x ``n_cells``), a
    belief row of ``float64`` per cell when beliefs are per episode (moving threats or
    reports; 8 bytes x ``n_cells``), one flag per scripted event, and per UAV about 64 bytes
    (position, heading, flight time, exposure, six state flags, the step outputs); plus 64
    bytes of episode counters. The per-map tables (the maps, exposure and neighbour tables)
    do not grow with the batch and are not counted.
    """
    n = check_int("n_cells", n_cells, lo=1, error=EvaluationError)
    m = check_int("n_uavs", n_uavs, lo=1, error=EvaluationError)
    e = check_int("n_events", n_events, lo=0, error=EvaluationError)
    return 2 * n + (8 * n if per_episode_beliefs else 0) + e + 64 * m + 64


def chunk_for_budget(
    n_cells: int,
    n_uavs: int,
    memory_budget: int | None = DEFAULT_MEMORY_BUDGET,
    *,
    per_episode_beliefs: bool = False,
    n_events: int = 0,
    cap: int = DEFAULT_CHUNK,
) -> int:
    """Episodes per batch: the most whose state (:func:`episode_state_bytes`) fits the budget.

    At least 1 and at most ``cap``; ``memory_budget=None`` gives ``cap``.

    Examples
    --------
    >>> chunk_for_budget(30 * 30, 3), chunk_for_budget(2000 * 2000, 1)
    (4096, 8)
    """
    cap = check_int("cap", cap, lo=1, error=EvaluationError)
    if memory_budget is None:
        return cap
    budget = check_int(
        "memory_budget",
        memory_budget,
        lo=1,
        hint="give the bytes of simulator state per batch, or None for no limit",
        error=EvaluationError,
    )
    per = episode_state_bytes(
        n_cells, n_uavs, per_episode_beliefs=per_episode_beliefs, n_events=n_events
    )
    return max(1, min(cap, budget // per))


def _check_positive(name: str, value: object, hint: str) -> int:
    return check_int(name, value, lo=1, hint=hint, error=EvaluationError)


def episode_seeds(seed: object, episodes: int) -> NDArray[np.uint32] | None:
    """The reset seed of each of ``episodes`` episodes, drawn from
    ``numpy.random.SeedSequence(seed)``; ``None`` for ``seed=None`` (unseeded episodes).

    :func:`evaluate_policy` and :func:`~uavthreat_env.batch_evaluation.evaluate_policy_batched`
    both seed their episodes here, so the same seed flies the same episodes in each.
    """
    seed = check_seed("seed", seed, error=EvaluationError)
    episodes = check_count("episodes", episodes, 0, error=EvaluationError)
    if seed is None:
        return None
    return np.random.SeedSequence(seed).generate_state(episodes, dtype=np.uint32)


@contextmanager
def _progress_bar(progress: bool | None, total: int, desc: str) -> Iterator[Callable[[int], Any]]:
    """``advance(n)``, which moves a bar of ``total`` episodes on by n episodes (a no-op without
    a bar: ``progress`` False, or None and stderr not a terminal); the bar closes on exit."""
    if progress is not None and not isinstance(progress, (bool, np.bool_)):
        raise EvaluationError(
            f"progress={progress!r} is not a bool: give True, False or None (bar on a terminal)."
        )
    show = sys.stderr.isatty() if progress is None else bool(progress)
    if not show:
        yield lambda n: None
        return
    from tqdm.auto import tqdm

    bar = tqdm(total=total, desc=desc, unit="ep", unit_scale=True, leave=False)
    try:
        yield bar.update
    finally:
        bar.close()


def _counted_report(
    counts: NDArray[np.int64], episodes: int, flight_time: float, exposure: float, **fields: Any
) -> MissionReport:
    """The report of ``episodes`` flown episodes, ``counts[j]`` of them with j arrivals, from
    the totals of flight time [steps] and exposure over every UAV of every episode."""
    m = len(counts) - 1
    return MissionReport(
        counts / episodes,
        episodes=episodes,
        counts=counts,
        mean_flight_time=flight_time / (episodes * m),
        mean_exposure=exposure / (episodes * m),
        **fields,
    )


def _mission_scenario(risk_or_scenario: object, cell_paths: list[NDArray[np.int64]] | None):
    """A Scenario for the simulator from a Scenario, a registered name or a RiskMap."""
    if isinstance(risk_or_scenario, Scenario):
        return risk_or_scenario
    if isinstance(risk_or_scenario, str):
        from .sim import resolve_scenario

        return resolve_scenario(risk_or_scenario)
    if isinstance(risk_or_scenario, RiskMap):
        if cell_paths is None:
            raise EvaluationError("a RiskMap alone has no origin and target: give a Scenario.")
        grid = risk_or_scenario.grid
        return Scenario(
            grid,
            risk_or_scenario,
            grid.row_col(int(cell_paths[0][0])),
            grid.row_col(int(cell_paths[0][-1])),
            n_uavs=len(cell_paths),
            name="monte-carlo",
        )
    raise EvaluationError(
        f"risk_or_scenario={risk_or_scenario!r} is not a RiskMap, a Scenario or a registered "
        "scenario name: give one of those."
    )


def _path_region(sc: Scenario, cell_paths: list[NDArray[np.int64]]) -> NDArray[np.int64] | None:
    """The cells of the paths (sorted unique flat ids), when the simulator restricted to them
    flies the same episodes as on the whole map; None when it might not (:func:`monte_carlo`).

    A UAV flies its direction table cell by cell along its path unless a move is masked: it
    then stays, and the rest of its table leads off the path. No move is masked when every
    cell a path enters has a finite exposure (P(S) < 1) under every map of the scenario (the
    prior and each event's: which of them holds at an entry may depend on the draws), and no
    patrol unit that makes its cell impassable (P(S) = 1 once present, e.g. latent model) sits
    in a cell at the step a UAV on schedule enters it (UAV entries are on schedule until the
    first masked move). Moving threats act on the whole map: None.
    """
    if sc.threat_speed > 0.0:
        return None
    maps = [sc.risk] + [ev.risk for ev in sc.events]
    for cells in cell_paths:
        entered = cells[1:]  # the cell entered at step s is cells[s + 1]
        if any(not np.isfinite(mp.exposure[entered]).all() for mp in maps):
            return None
        steps = np.arange(entered.size)
        for route in sc.patrols:
            r = np.asarray(route, dtype=np.int64)
            met = entered[r[steps % r.size] == entered]  # entered while the unit is there
            for mp in maps:
                pk = kill_probability(
                    1.0,
                    mp.p_detect_given_threat[met],
                    mp.p_detect_given_clear[met],
                    mp.p_kill_given_detect[met],
                )
                if np.any(pk >= 1.0 - 1e-9):  # a margin for the kernel's own rounding
                    return None
    return np.unique(np.concatenate(cell_paths))


# A signature with a numpy docstring, alike in shape to the planners' (plan_path, plan_heading)
# only.
def monte_carlo(
    risk_or_scenario: RiskMap | Scenario | str,
    paths: Sequence[object],
    episodes: int,
    seed: int | np.random.Generator | None = None,
    chunk_size: int | None = None,
    progress: bool | None = None,
    max_cycles: int | None = None,
    memory_budget: int | None = DEFAULT_MEMORY_BUDGET,
) -> MissionReport:
    """Fly fixed paths open loop on the batched simulator and count arrivals (§7, the exact model).

    Parameters
    ----------
    risk_or_scenario : RiskMap, Scenario or str
        A map (origin and target are then the first and last cell of ``paths[0]``), a
        :class:`Scenario` (its events, moving threats and patrols apply) or a registered
        scenario name.
    paths : list of Path or of sequences of flat ids
        One per UAV; each starts at the origin, ends at the target and does not visit the
        target before its end, nor enter a cell with P(S) = 1 (the simulator masks such a
        move, so the UAV could not follow the path). Only the paths' cells are simulated
        (time and memory grow with the paths, not the map; the same episodes, draw for draw),
        except where a UAV could leave its path: an event map or a patrol met on schedule
        makes a path cell impassable, or threats move (see :func:`_path_region`).
    episodes : int
        Number of episodes (missions).
    seed : int, numpy.random.Generator or None
        The same seed and the same batch size (the report's ``chunk_size``) give the same
        report; another batch size draws from the same distribution but other samples (the
        generator is consumed batch by batch). So a seeded run is reproducible on any machine
        for given ``chunk_size`` and ``memory_budget`` (or by passing the reported
        ``chunk_size`` with ``memory_budget=None``).
    chunk_size : int, optional
        Most episodes simulated together (default :data:`DEFAULT_CHUNK`).
    progress : bool or None
        A tqdm bar: ``None`` shows it only when stderr is a terminal.
    max_cycles : int, optional
        Time limit [steps]; default: the longest path's number of moves (every UAV can finish).
    memory_budget : int or None
        Bytes of per-episode simulator state a batch may hold (default
        :data:`DEFAULT_MEMORY_BUDGET`, 64 MiB): the batch is
        ``chunk_for_budget(n, m, memory_budget, cap=chunk_size)`` episodes, where n is the
        number of simulated cells (the paths' distinct cells, or the map's when the whole map
        is simulated), so memory stays bounded whatever the map and ``episodes`` (the estimate
        is :func:`episode_state_bytes`). ``None``: batches of ``chunk_size``. The simulator's
        per-cell tables come on top (they do not grow with the batch).

    Returns
    -------
    MissionReport
        ``method = "monte-carlo"``, with the counts, Wilson intervals, mean flight time
        [steps] and mean exposure (the simulator's ``-log`` survival of the entered cells);
        ``chunk_size`` is the batch size used.
    """
    from .sim import BatchSim, paths_to_actions

    episodes = _check_positive("episodes", episodes, "give the number of simulated missions")
    chunk_size = _check_positive(
        "chunk_size",
        DEFAULT_CHUNK if chunk_size is None else chunk_size,
        "give the most episodes simulated per batch",
    )
    if memory_budget is not None:
        memory_budget = check_int(
            "memory_budget",
            memory_budget,
            lo=1,
            hint="give the bytes of simulator state per batch, or None for no limit",
            error=EvaluationError,
        )
    # one stream of draws for the whole run; a non-negative int seed is kept in the report
    rng = as_generator(seed, "seed", error=EvaluationError)
    seed_value = None if isinstance(seed, np.random.Generator) else check_seed("seed", seed)
    if isinstance(risk_or_scenario, RiskMap):
        cell_paths = as_path_cells(risk_or_scenario.grid, paths)
        sc = _mission_scenario(risk_or_scenario, cell_paths)
    else:
        sc = _mission_scenario(risk_or_scenario, None)
        cell_paths = as_path_cells(sc.grid, paths)
    check_flyable(cell_paths, origin=sc.origin_cell, target=sc.target_cell, p_kill=sc.risk.p_kill)
    m = len(cell_paths)
    actions = paths_to_actions(sc.grid, cell_paths)  # (T, m) directions
    n_moves = actions.shape[0]
    if max_cycles is None:
        max_cycles = max(n_moves, 1)
    # the simulator keeps times in int64: refuse what does not fit rather than overflow
    max_cycles = check_int(
        "max_cycles",
        max_cycles,
        lo=1,
        hi=2**62,
        hint="give the mission time limit in steps",
        error=EvaluationError,
    )
    table = np.ascontiguousarray(actions[: min(n_moves, max_cycles)])
    # only the paths' cells, when the UAVs cannot leave them (the same episodes, draw for draw)
    region = _path_region(sc, cell_paths)
    n_simulated = sc.grid.n_cells if region is None else region.size
    # batch size from the memory budget (moving threats: beliefs per episode)
    chunk_size = chunk_for_budget(
        n_simulated,
        m,
        memory_budget,
        per_episode_beliefs=sc.threat_speed > 0.0,
        n_events=len(sc.events),
        cap=chunk_size,
    )
    with _progress_bar(progress, episodes, "monte carlo") as advance:
        # one simulator for every batch (its per-map tables are built once); the seed's one
        # stream of draws continues batch after batch
        # fixed paths are open loop: every UAV takes off at once and no loss is fused (with
        # static threats neither changes what a fixed path meets)
        sim = BatchSim(
            sc,
            n_envs=min(chunk_size, episodes),
            n_uavs=m,
            max_cycles=max_cycles,
            seed=rng,
            launch_interval=0,
            loss_evidence=False,
            region=region,
        )
        counts, moves, exposure = _fly_batches(sim, table, episodes, rng, advance)
    return _counted_report(
        counts,
        episodes,
        moves,
        exposure,
        method="monte-carlo",
        seed=seed_value,
        chunk_size=chunk_size,
    )


def _fly_batches(
    sim: Any,
    table: NDArray[np.int64],
    episodes: int,
    rng: np.random.Generator,
    advance: Callable[[int], object],
) -> tuple[NDArray[np.int64], int, float]:
    """``(counts of arrivals, moves flown, exposure)`` of ``episodes`` episodes flying the
    (S, m) direction ``table`` on ``sim`` (just made), batch after batch of ``sim.n_envs``."""
    chunk, m = sim.n_envs, sim.n_uavs
    counts = np.zeros(m + 1, dtype=np.int64)
    moves, exposure, done_eps = 0, 0.0, 0
    while done_eps < episodes:
        b = min(chunk, episodes - done_eps)
        if done_eps:
            sim.reset(seed=rng)
        # a last, partial batch flies its first b episodes only
        part = None if b == chunk else np.arange(chunk) < b
        if sim.shared_belief:
            # episode by episode in the step kernel (BatchSim.run): the same dynamics as
            # step(), with each episode's state kept in cache
            sim.run(table, episodes=part)
        else:
            # moving threats act between steps: every episode steps together
            _step_table(sim, table, part)
        moves += int(sim.flight_time[:b].sum())
        counts += np.bincount(sim.arrived[:b].sum(axis=1), minlength=m + 1)
        exposure += float(sim.exposure[:b].sum())
        done_eps += b
        advance(b)
    return counts, moves, exposure


def _step_table(sim: Any, table: NDArray[np.int64], part: NDArray[np.bool_] | None) -> None:
    """Fly the (S, m) direction ``table`` on ``sim`` (just reset) step by step, in the
    episodes ``part`` (None: all), until they end or the table does: what ``sim.run(table,
    part)`` does, for a simulator whose beliefs change between steps (:meth:`BatchSim.run`
    refuses those)."""
    fly = np.ones(sim.n_envs, dtype=bool) if part is None else part
    actions = np.empty((sim.n_envs, sim.n_uavs), dtype=np.int64)
    for row in table:
        advance = fly & ~sim.done
        if not advance.any():
            break
        actions[:] = row
        sim.step_trusted(actions, advance)


# --------------------------------------------------------------------------- policies
@runtime_checkable
class Policy(Protocol):
    """Anything with ``predict(observation, ...)``: a stable-baselines3 model, the reference
    planner policy, a hand-written rule. ``predict`` returns an action or ``(action, state)``
    as SB3 does; it is called with ``deterministic=True`` when it accepts that keyword."""

    def predict(self, observation: Any, *args: Any, **kwargs: Any) -> Any: ...


def _predict(policy: Any, observation: Any, deterministic: bool, use_kw: list[bool]) -> Any:
    if use_kw[0]:
        try:
            out = policy.predict(observation, deterministic=deterministic)
        except TypeError:
            use_kw[0] = False  # e.g. predict(self, observation) without keywords
            out = policy.predict(observation)
    else:
        out = policy.predict(observation)
    if isinstance(out, tuple) and len(out) == 2:  # SB3: (action, recurrent state)
        out = out[0]
    return out


def _as_action(agent: Any, action: Any) -> int:
    """The int action of ``agent`` from what ``predict`` returned: an int, or an integer array
    of one element (SB3's); a float, bool, complex or NaN action is refused, never truncated."""
    if isinstance(action, (np.ndarray, np.generic)) and action.size == 1:
        action = action.reshape(()).item()
    if not is_int(action):
        raise EvaluationError(
            f"policy.predict returned action {action!r} for {agent}: give an int action "
            "(a float, bool or complex one is not rounded to a move)."
        )
    return int(action)


def evaluate_policy(
    env_or_scenario: Any,
    policy: Policy,
    episodes: int,
    seed: int | None = None,
    *,
    deterministic: bool = True,
    progress: bool | None = None,
    **env_kwargs: Any,
) -> MissionReport:
    """Play a policy through the PettingZoo environment and count arrivals (§7 model).

    Parameters
    ----------
    env_or_scenario : ParallelEnv, Scenario or str
        An environment of :mod:`uavthreat_env.envs.pettingzoo_env` (or anything with the ParallelEnv API and
        its ``info`` keys ``reached`` and ``exposure``), or a scenario / registered name, for
        which ``uavthreat_env.parallel_env(scenario=..., **env_kwargs)`` is built.
    policy : Policy
        Called once per agent and step on that agent's observation; the same policy flies
        every UAV (decentralised execution). A *team* policy (class attribute
        ``team_policy = True``, e.g. the reference planner) is called once per step with the
        dict ``{agent: observation}`` of the agents in ``env.agents`` and returns
        ``{agent: action}`` (the UAVs are planned jointly).
    episodes : int
    seed : int, optional
        Episode e is reset with a seed drawn from ``numpy.random.SeedSequence(seed)``, so the
        report is reproducible whatever the environment's reset semantics.

    Returns
    -------
    MissionReport
        ``method = "policy"``; flight time = steps an agent was in ``env.agents``.
    """
    episodes = _check_positive("episodes", episodes, "give the number of episodes to play")
    if not callable(getattr(policy, "predict", None)):
        raise EvaluationError(
            f"policy={policy!r} has no predict(observation) method: give a stable-baselines3 model, "
            "the reference policy or any object with predict()."
        )
    if isinstance(env_or_scenario, (Scenario, str)):
        from .envs.pettingzoo_env import parallel_env

        env = parallel_env(scenario=env_or_scenario, **env_kwargs)
    else:
        if env_kwargs:
            raise EvaluationError(
                f"environment options {sorted(env_kwargs)} apply only when a scenario is given, not an env."
            )
        env = env_or_scenario
        if not all(hasattr(env, a) for a in ("reset", "step", "possible_agents")):
            raise EvaluationError(
                f"env_or_scenario={env_or_scenario!r} is not a ParallelEnv, a Scenario or a scenario name."
            )
    seeds = episode_seeds(seed, episodes)
    m = len(env.possible_agents)
    counts = np.zeros(m + 1, dtype=np.int64)
    steps = 0
    exposure = 0.0
    use_kw = [True]
    team = bool(getattr(policy, "team_policy", False))
    with _progress_bar(progress, episodes, "policy") as advance:
        for e in range(episodes):
            obs, infos = env.reset(seed=None if seeds is None else int(seeds[e]))
            last = dict(infos)
            while env.agents:
                # a UAV lost in the origin at reset is in env.agents for one step, but does not fly
                steps += sum(1 for a in env.agents if not last[a]["neutralised"])
                if team:
                    actions = _predict(
                        policy, {a: obs[a] for a in env.agents}, deterministic, use_kw
                    )
                    if isinstance(actions, dict):  # anything else: env.step says what to give
                        actions = {a: _as_action(a, x) for a, x in actions.items()}
                else:
                    actions = {
                        a: _as_action(a, _predict(policy, obs[a], deterministic, use_kw))
                        for a in env.agents
                    }
                obs, _, _, _, infos = env.step(actions)
                last.update(infos)
            counts[sum(bool(last[a]["reached"]) for a in env.possible_agents)] += 1
            exposure += sum(float(last[a]["exposure"]) for a in env.possible_agents)
            advance(1)
    return _counted_report(
        counts, episodes, steps, exposure, method="policy", seed=None if seed is None else int(seed)
    )
