"""The reference policy: the paper's Bellman-Ford planner flying the environment (§5-§7).

:class:`ReferencePolicy` plays :mod:`uavthreat_env` from what the UAVs observe (the ``"grid"``
observation: belief P(S) channel, own cell, teammates, target). At the start of an episode it
plans the team on the belief with the §7 strategy (sequential penalties by default, through
:func:`planners.team.strategies.team_paths`); whenever a report, a sensor reading, a loss or an
event changes the map (a change of the observed belief) it replans every UAV from its cell, one
after another as in §7, with the penalties kept only on the cells the other UAVs have still to
fly (§7, last paragraph: "removing penalties in the links that the vehicles have ... passed";
:func:`remaining_penalty`). Replans are incremental and exact: one :class:`planners.DStarLite`
per §7 slot keeps exact cost-to-go labels of its own map, slot 0 (the first UAV) the plain
belief and slot ``u`` the belief with UAV ``u``'s §7 penalty (``DStarLite.set_penalty``), each
labelled once, when the policy first plans toward the target. A report then updates every slot
with the cells it changed, and a slot's penalty changes only on the cells its teammates passed
since the last plan or left or took up in their new plans (``DStarLite.update_penalty``), so
each UAV's replan repairs only what those changes affect (a rise is a guided query, a fall D*
Lite's own repair). Every UAV is replanned with the rest of its plan as the route to keep
(``DStarLite.plan(prefer=)``): among equal-cost routes (many on open ground) it keeps its own,
so a teammate's penalty moves only where its route really changes. A replan's own work is
proportional to the cells that changed: the changed cells are found in the comparison of the
belief with the last one (which every step makes), and no map-sized array is built.
(``benchmarks/bench_replanning.py``.) Memory: about 260 MB per slot on a 1000x1000 map.

It offers ``predict(observation, state=None, episode_start=None, deterministic=True)`` like a
stable-baselines3 model, so :func:`uavthreat_env.evaluation.evaluate_policy` compares it with
trained agents. The observations carry no agent identity and the team is planned jointly, so it
is a *team* policy (``team_policy = True``): ``predict`` takes the ParallelEnv's dict
``{agent: observation}`` and returns ``({agent: action}, None)``; given one observation (the
single-UAV Gymnasium env :mod:`uavthreat_env.envs.gym_env`) it returns ``(action, None)``.

The map it plans on. Given the environment it flies (``ReferencePolicy(env=env)`` or
:meth:`ReferencePolicy.bind`), it plans on the real map: the environment's grid, the
scenario's :class:`~uavthreat_env.risk.RiskMap` while nothing has changed, and the current
belief P(S) of the simulation (:meth:`uavthreat_env.sim.BatchSim.belief_p_kill_of`, float64)
after a report or event; it reads only the UAVs' cells (and headings) from the observations.
Without an environment (e.g. behind :func:`uavthreat_env.evaluation.evaluate_policy`, which
passes observations only) the map is decoded from the observation: the grid from its shape and
action mask, the belief from the float32 P(S) channel.

Under turn-limited kinematics (``kinematics="turn-limited"``; recognised from the heading
planes of the observation) every UAV is planned with the heading-aware planner,
``planners.plan_heading(..., max_turn=1, initial_heading=its heading)``, in the same §7 order
with the penalties folded into the map, and its next move is sent as a relative action
(:func:`uavthreat_env.sim.relative_actions`).

Decoding the observation and the lazily built belief are :mod:`baselines.observed`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from baselines import observed
from baselines.observed import LazyRisk, as_risk
from planners.dstar_lite import DStarLite
from planners.heading import plan_heading
from planners.path import NoPathError
from planners.team.strategies import disjoint_paths, team_paths
from planners.weights import check_c
from uavthreat_env.grid import Grid
from uavthreat_env.risk import RiskMap
from uavthreat_env.sim import BatchSim, relative_actions
from uavthreat_env.validation import check_choice, check_int, check_real

__all__ = ["ReferencePolicy", "REFERENCE_STRATEGIES", "remaining_penalty", "DISJOINT_PENALTY"]

#: Team strategies of the reference policy (the planning ones of :mod:`planners.team.strategies`).
REFERENCE_STRATEGIES = ("sequential-penalty", "same", "disjoint", "optimize")

#: Penalty [link-weight units] on the cells of the others when ``disjoint`` replans from cells
#: that are no longer one common origin: a UAV then shares a cell only when every alternative
#: costs more than this (survival below exp(-50), i.e. never in practice).
DISJOINT_PENALTY = 50.0
_NO_CELLS = np.zeros(0, dtype=np.int64)  # no cells (an empty penalty)


def remaining_penalty(
    n_cells: int, remaining: Sequence[NDArray[np.int64]], penalty: float, target: int
) -> NDArray[np.float64]:
    """The §7 penalty map of a replan: ``penalty`` on every cell other UAVs have still to fly.

    Parameters
    ----------
    n_cells : int
    remaining : list of int arrays
        For each other UAV, the cells of its plan it has not flown yet (its current cell
        excluded: it is already in it).
    penalty : float
        Link-weight units, added once per UAV that still has to fly the cell (as
        :func:`planners.plan_team` accumulates them).
    target : int
        Flat id of the target, never penalised (every UAV ends there).

    Returns
    -------
    ndarray, shape ``(n_cells,)``; cells already flown carry no penalty.

    Examples
    --------
    >>> remaining_penalty(5, [np.array([2, 3, 4]), np.array([3, 4])], 1.0, target=4).tolist()
    [0.0, 0.0, 1.0, 2.0, 0.0]
    """
    extra = np.zeros(int(n_cells))
    for cells in remaining:
        cells = np.asarray(cells, dtype=np.int64)
        np.add.at(extra, cells[cells != target], penalty)
    return extra


class ReferencePolicy:
    """The Bellman-Ford planner with §7 team strategies as a (team) policy.

    Needs the environment's ``observation="grid"`` (the belief map is the planner's input):
    any other observation raises ``ValueError``. One instance flies one episode at a time; it
    keeps its plans between calls and notices a new episode from ``episode_start`` or from
    observations it did not expect (every UAV where its plan did not take it).

    Parameters
    ----------
    strategy : {"sequential-penalty", "same", "disjoint", "optimize"}
        Team paths at the start (§7, :func:`planners.team.strategies.team_paths`). ``same``: every
        UAV on the minimum-risk path; ``disjoint``: node-disjoint paths (min-cost flow) at the
        start, and at replans each UAV avoids the others' remaining cells with
        :data:`DISJOINT_PENALTY`; ``optimize``: the paths that maximise P(at least ``k`` arrive)
        (§9, :func:`planners.team.strategies.optimize_paths`) at the start, §7 replans.
    penalty : float
        ``sequential-penalty`` (and ``optimize``'s replans): the §7 penalty [link-weight units]
        on earlier UAVs' cells.
    k : int
        ``optimize``: the mission's k (success = at least k of the team arrive); the first
        ``predict`` of an episode raises ``ValueError`` if the team has fewer than k UAVs.
    c : float
        Per-move constant of Eq. 7 (0: the minimum-risk path of Eq. 6).
    grid : Grid, optional
        The grid. By default it is read off the observation: ``(4, rows, cols)`` and the
        action-mask length D (8: square, oblique moves; 4: square; 6: hex).
    env : environment, optional
        The environment to fly (a :func:`uavthreat_env.parallel_env` or the Gymnasium env:
        anything with a ``sim`` :class:`~uavthreat_env.sim.BatchSim`): the policy then plans on
        its real map and belief instead of decoding the observation (see the module
        docstring). Give ``grid`` or ``env``, not both; :meth:`bind` attaches one later.

    Attributes
    ----------
    initial_paths : dict
        Agent -> flat cells of its plan at the start of the episode.
    paths : dict
        Agent -> flat cells of its current plan (from its cell at the last replan).
    flown : dict
        Agent -> flat cells it has been observed in, origin first.
    replans : list of dict
        One entry per replan: ``{"step": t, "cells": {agent: cell}}`` (t = calls since the start).

    Examples
    --------
    Two UAVs on the ``tiny`` map: the first takes the zero-risk detour (10 moves); with a
    penalty of 1 on its cells the second prefers the direct route across the threats.

    >>> import uavthreat_env
    >>> env = uavthreat_env.parallel_env(scenario="tiny", n_uavs=2)
    >>> policy = ReferencePolicy(penalty=1.0, c=0.1)
    >>> obs, _ = env.reset(seed=0)
    >>> actions, _ = policy.predict(obs)
    >>> actions, [len(p) - 1 for p in policy.initial_paths.values()]
    ({'uav_0': 1, 'uav_1': 0}, [10, 6])
    """

    team_policy = True

    def __init__(
        self,
        strategy: str = "sequential-penalty",
        penalty: float = 1.0,
        c: float = 0.0,
        grid: Grid | None = None,
        *,
        env: Any = None,
        k: int = 1,
    ) -> None:
        check_choice("strategy", strategy, REFERENCE_STRATEGIES)
        self.k = check_int("k", k, lo=1)
        pen = check_real(
            "penalty", penalty, lo=0.0, hint="give a §7 penalty >= 0 in link-weight units"
        )
        if grid is not None and not isinstance(grid, Grid):
            raise ValueError(f"grid={grid!r} is not a SquareGrid or HexGrid: give one or None.")
        self.strategy = strategy
        self.penalty = pen
        self.c = check_c(c)
        self._given_grid = grid
        self.grid: Grid | None = grid  # the grid of the episode being flown
        self.env: Any = None  # the environment whose real map the policy plans on
        # start plans by (belief, origin, target, agents): evaluation replays the same start
        # thousands of times, and the plan is a deterministic function of these
        self._start_cache: dict[tuple, dict[Any, NDArray[np.int64]]] = {}
        # the replanners by §7 slot (kept across episodes: a new episode's reports update them
        # like any other), their grid and target, and the P(S) each holds
        self._replanners: dict[int, DStarLite] = {}
        self._replanner_key: tuple | None = None
        self._replanner_p: NDArray[np.float64] | None = None  # the latest P(S) seen
        # per slot, the cells whose P(S) changed since that replanner was last updated
        self._backlog: dict[int, list[NDArray[np.int64]]] = {}
        # per penalised slot, the cells its penalty is on, once per UAV that still flies them
        self._slot_cells: dict[int, NDArray[np.int64]] = {}
        # versions of the episode's belief (one more at every change of self._belief) and the
        # one the replanners hold: a replan then passes them only the cells that changed
        self._belief_version = 0
        self._held_version = -1
        self.reset()
        if env is not None:
            if grid is not None:
                raise ValueError(
                    "grid= and env= both given: the environment has its grid; give one of them."
                )
            self.bind(env)

    def bind(self, env: Any) -> ReferencePolicy:
        """Plan on ``env``'s real map and belief from now on (see the module docstring).

        ``env`` is anything with a ``sim`` attribute holding a :class:`BatchSim` of one
        episode (the ParallelEnv, the Gymnasium env). Returns the policy; the next
        ``predict`` plans from scratch.
        """
        sim = getattr(env, "sim", None)
        if not isinstance(sim, BatchSim):
            raise ValueError(
                f"env={env!r} has no 'sim' BatchSim: give the environment the policy flies "
                "(uavthreat_env.parallel_env(...) or the Gymnasium env)."
            )
        if sim.n_envs != 1:
            raise ValueError(
                f"env={env!r} simulates {sim.n_envs} episodes at once: the policy flies one "
                "episode; give a ParallelEnv or the Gymnasium env."
            )
        if self._given_grid is not None:
            raise ValueError(
                "the policy was built with grid=: the environment has its own grid; build it "
                "without grid= to bind it to an environment."
            )
        self.env = env
        self.grid = None
        self.reset()
        return self

    def _sim(self) -> BatchSim | None:
        # read at every call: an environment may rebuild its simulator (e.g. on a new map)
        return None if self.env is None else self.env.sim

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the episode (the next ``predict`` plans from scratch)."""
        self.initial_paths: dict[Any, NDArray[np.int64]] = {}
        self.paths: dict[Any, NDArray[np.int64]] = {}
        self.flown: dict[Any, list[int]] = {}
        self.replans: list[dict] = []
        self._index: dict[Any, int] = {}  # agent -> position of its cell in paths[agent]
        self._belief: NDArray[np.float32] | None = None
        self._belief_version += 1
        self._calls = 0
        self._headings: dict[Any, int] = {}  # turn-limited kinematics: agent -> heading now

    # ------------------------------------------------------------------ parsing
    def _parse(self, agent: Any, observation: object) -> tuple[NDArray[np.float32], int, int]:
        """``(belief image, own cell, target cell)`` of one agent's observation (and, under
        turn-limited kinematics, its heading into ``self._headings``)."""
        seen = observed.parse_grid_observation(agent, observation)
        if seen.heading is None:
            self._headings.pop(agent, None)
        else:
            self._headings[agent] = seen.heading
        sim = self._sim()
        bound = self._given_grid if sim is None else sim.grid
        self.grid = observed.grid_of(seen.belief.shape, seen.n_moves, bound, self.grid)
        return seen.belief, seen.own, seen.target

    # ------------------------------------------------------------------ planning
    def _planning_belief(self, observed: NDArray[np.float32]) -> NDArray:
        """The belief P(S) to plan on: the simulation's (float64) when bound, else observed."""
        sim = self._sim()
        if sim is None:
            return observed
        return np.array(sim.belief_p_kill_of(0), dtype=np.float64)

    def _risk(self, belief: NDArray) -> RiskMap:
        sim = self._sim()
        if sim is not None:
            prior = sim.scenario.risk
            if prior.grid is self.grid and np.array_equal(prior.p_kill, belief):
                return prior  # the real map itself while nothing has changed
            return RiskMap.from_kill_probability(self.grid, belief, prior.model)
        # The planners need only P(S) (Eq. 6/7 weights), so any model with that P(S) will do.
        p = np.asarray(belief, dtype=np.float64).reshape(-1)
        return RiskMap.from_kill_probability(self.grid, p, "latent")

    def _lazy_risk(
        self, belief: NDArray, changed: NDArray[np.int64] | None = None, base_version: int = -1
    ) -> LazyRisk:
        """``_risk(belief)`` built only on demand; its P(S) is the belief's (float64, flat), as
        the built map's is; ``changed``: the cells that differ from belief ``base_version``."""
        return LazyRisk(self.grid, belief, lambda: self._risk(belief), changed, base_version)

    def _drop_replanners(self) -> None:
        self._replanners = {}
        self._backlog = {}
        self._slot_cells = {}
        self._replanner_key = None
        self._held_version = -1

    def _replanner_for(self, risk: RiskMap | LazyRisk, target: int, slot: int = 0) -> DStarLite:
        """The incremental planner of §7 slot ``slot`` toward ``target`` holding ``risk``'s
        P(S) (the belief of the current version): built (and every cell labelled at its first
        plan) on first use, else updated with the changed cells.

        Slot 0 (the first UAV, and every UAV of an unpenalised strategy) plans on the plain
        map; slot ``u > 0`` keeps UAV ``u``'s §7 penalty on its map (``DStarLite.set_penalty``),
        so that its replans repair only what the report and its teammates' new routes changed
        instead of searching the penalty's detours from unpenalised labels.
        """
        key = (risk.grid, target)
        if self._replanner_key != key:
            self._drop_replanners()
            self._replanner_p = np.array(risk.p_kill, dtype=np.float64)
            self._replanner_key = key
        elif self._held_version != self._belief_version:
            # the belief's changes are found once and queued for every replanner
            held = self._replanner_p
            if (
                isinstance(risk, LazyRisk)
                and risk.changed is not None
                and risk.base_version == self._held_version
            ):
                changed = risk.changed  # a report: only its cells (no pass over the map)
                p_changed = risk.p_kill_of(changed)
            else:
                p = np.asarray(risk.p_kill, dtype=np.float64)
                changed = np.flatnonzero(held != p)
                p_changed = p[changed]
            if changed.size:
                held[changed] = p_changed
                for cells in self._backlog.values():
                    cells.append(changed)
        self._held_version = self._belief_version  # the slots of one replan share the belief
        planner = self._replanners.get(slot)
        if planner is None:
            planner = self._replanners[slot] = DStarLite(as_risk(risk), target, self.c)
            self._backlog[slot] = []
        else:
            backlog = self._backlog[slot]
            if backlog:
                cells = np.unique(np.concatenate(backlog))
                backlog.clear()
                planner.update(cells, self._replanner_p[cells])
        return planner

    def _set_slot_penalty(
        self, planner: DStarLite, slot: int, remaining: Sequence[NDArray[np.int64]], target: int
    ) -> None:
        """Give slot ``slot``'s planner the §7 penalty on ``remaining`` (the cells its
        teammates still fly, as :func:`remaining_penalty`), changing only the cells whose
        penalty changed (``DStarLite.update_penalty``: no pass over the map)."""
        new = np.concatenate([np.asarray(r, dtype=np.int64) for r in remaining] or [_NO_CELLS])
        new = new[new != target]
        old = self._slot_cells.get(slot, _NO_CELLS)
        self._slot_cells[slot] = new
        if old.size == new.size and np.array_equal(old, new):
            return
        cells, inverse = np.unique(np.concatenate([old, new]), return_inverse=True)
        before = np.bincount(inverse[: old.size], minlength=cells.size)
        after = np.bincount(inverse[old.size :], minlength=cells.size)
        moved = before != after
        if moved.any():
            # per UAV that still flies the cell, as remaining_penalty adds it
            planner.update_penalty(cells[moved], self._per_uav() * after[moved])

    def _plan_one(
        self,
        risk: RiskMap | LazyRisk,
        start: int,
        target: int,
        remaining: Sequence[NDArray[np.int64]] = (),
        heading: int | None = None,
        slot: int = 0,
        prefer: NDArray[np.int64] | None = None,
    ) -> NDArray[np.int64]:
        """One UAV's plan, with the §7 penalty on ``remaining`` (the cells its teammates still
        fly); ``slot``: the replanner that keeps its penalty (``_replanner_for``); ``prefer``:
        its previous route, kept among equal-cost routes (``DStarLite.plan``)."""
        per_uav = self._per_uav()
        if heading is not None:  # turn-limited: turns of one direction step from the heading
            risk = as_risk(risk)
            extra = None
            if remaining and per_uav > 0.0:
                extra = remaining_penalty(self.grid.n_cells, remaining, per_uav, target)
            if extra is not None and extra.any():
                # a penalty x on entering j is the weight of P(S_j)' = 1 - (1 - P(S_j)) e^-x
                p = 1.0 - (1.0 - risk.p_kill) * np.exp(-extra)
                risk = RiskMap.from_kill_probability(risk.grid, p, "latent")
            plan = plan_heading(risk, start, target, self.c, max_turn=1, initial_heading=heading)
            return np.asarray(plan.path.cells, dtype=np.int64)
        if slot == 0:
            planner = self._replanner_for(risk, target)
            penalty = None
            if remaining and per_uav > 0.0:
                penalty = remaining_penalty(self.grid.n_cells, remaining, per_uav, target)
                penalty = penalty if penalty.any() else None
            plan = planner.plan(start, penalty=penalty, prefer=prefer)
            return np.asarray(plan.cells, dtype=np.int64)
        planner = self._replanner_for(risk, target, slot)
        self._set_slot_penalty(planner, slot, remaining, target)
        return np.asarray(planner.plan(start, prefer=prefer).cells, dtype=np.int64)

    def _plan_start(self, risk: RiskMap, agents: list, cells: dict, target: int) -> None:
        """Plan the team from one common origin (the start of an episode)."""
        if self._headings:  # turn-limited: each UAV from its heading, in §7 order
            self._replan(risk, agents, cells, target)
            return
        origin = cells[agents[0]]
        m = len(agents)
        kw = {"penalty": self.penalty} if self.strategy == "sequential-penalty" else {}
        kw = {"k": self.k} if self.strategy == "optimize" else kw  # team_paths: k <= the team
        paths = team_paths(risk, origin, target, m, self.strategy, c=self.c, **kw)
        for a, p in zip(agents, paths, strict=True):
            self.paths[a] = np.asarray(p.cells, dtype=np.int64)
            self._index[a] = 0
        if self._replanner_key != (risk.grid, target):
            self._drop_replanners()
        if 0 not in self._replanners:
            # label the map now (one cold solve, once per target), so that the replans after
            # a report only repair what it changed
            self._replanner_for(risk, target).plan(origin)
        per_uav = self._per_uav()
        for u in range(1, m if per_uav > 0.0 else 1):
            if u not in self._replanners:
                # the same for each penalised UAV, on its map with its §7 penalty of the start
                remaining = [self.paths[b][1:] for b in agents[:u]]
                planner = self._replanner_for(risk, target, u)
                self._set_slot_penalty(planner, u, remaining, target)
                planner.plan(origin)

    def _per_uav(self) -> float:
        """The penalty [link-weight units] a replan puts on each cell another UAV still flies."""
        table = {"same": 0.0, "disjoint": DISJOINT_PENALTY}
        return table.get(self.strategy, self.penalty)

    def _replan(self, risk: RiskMap | LazyRisk, agents: list, cells: dict, target: int) -> None:
        """Replan every agent from its current cell, in §7 order, penalising only what the
        others have still to fly (their old plans until replanned, then their new ones)."""
        if (
            self.strategy == "disjoint"
            and not self._headings
            and len(agents) > 1
            and len({cells[a] for a in agents}) == 1
        ):
            try:
                paths = disjoint_paths(
                    as_risk(risk), cells[agents[0]], target, len(agents), c=self.c
                )
            except NoPathError:
                paths = None
            if paths is not None:
                for a, p in zip(agents, paths, strict=True):
                    self.paths[a] = np.asarray(p.cells, dtype=np.int64)
                    self._index[a] = 0
                return
        per_uav = self._per_uav()
        for u, a in enumerate(agents):
            remaining = []
            if per_uav > 0.0:
                # §7 order: UAVs before u have their new plans, which u must avoid; the later
                # ones are planned after u and avoid u (as in plan_team, earlier UAVs see no
                # penalty from later ones).
                remaining = [self.paths[b][self._index[b] + 1 :] for b in agents[:u]]
            slot = u if per_uav > 0.0 else 0  # a UAV with a penalty keeps it on its own map
            prefer = None
            old = self.paths.get(a)
            if old is not None and int(old[-1]) == target and int(old[self._index[a]]) == cells[a]:
                prefer = old[self._index[a] :]  # the rest of its plan, from where it is
            self.paths[a] = self._plan_one(
                risk, cells[a], target, remaining, self._headings.get(a), slot, prefer
            )
            self._index[a] = 0

    def _plan_or_hold(self, plan: Any, risk: Any, belief: NDArray, *where: Any) -> None:
        """``plan(risk, *where)``; if cells of P(S) = 1 (certain readings, losses) cut every route,
        on the belief with them just below 1 (the masked move then holds the UAV in place)."""
        try:
            plan(risk, *where)
        except NoPathError:
            self._drop_replanners()
            plan(self._risk(np.minimum(np.asarray(belief, np.float64), 1.0 - 1e-12)), *where)

    # ------------------------------------------------------------------ API
    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[Any, None]:
        """Actions for the UAVs (SB3's signature; ``state`` and ``deterministic`` are unused).

        Parameters
        ----------
        observation : dict
            The ParallelEnv's ``{agent: observation}`` for the agents to move (every agent in
            ``env.agents``), or one observation (a Gymnasium observation dict or the
            ``(4, rows, cols)`` image) for a single UAV.
        episode_start : bool or array, optional
            True at the first step of an episode (plans from scratch).

        Returns
        -------
        (actions, None)
            ``{agent: int}`` for a dict of agents, an ``int`` for a single observation.
        """
        single = not isinstance(observation, Mapping) or "observation" in observation
        obs = {"uav_0": observation} if single else dict(observation)
        if not obs:
            raise ValueError(
                "observation is an empty dict: give {agent: observation} for the agents to move."
            )
        parsed = {a: self._parse(a, o) for a, o in obs.items()}
        agents = observed.agent_order(list(parsed))
        beliefs = [parsed[a][0] for a in agents]
        targets = {parsed[a][2] for a in agents}
        if len(targets) != 1:
            raise ValueError(
                f"the agents' observations mark different targets {sorted(targets)}: give the "
                "observations of one team."
            )
        target = targets.pop()
        belief = self._planning_belief(beliefs[0])
        cells = {a: parsed[a][1] for a in agents}
        if np.any(episode_start) or not self._expected(agents, cells):
            headings = dict(self._headings)
            self.reset()
            self._headings = headings
            self._belief = belief.copy()
            self._belief_version += 1
            key = (belief.tobytes(), belief.shape, self.grid.max_degree, target, tuple(agents))
            key += tuple(cells[a] for a in agents)
            key += tuple(self._headings.get(a, -1) for a in agents)
            cached = self._start_cache.get(key)
            if cached is not None:
                self.paths = {a: p.copy() for a, p in cached.items()}
                self._index = dict.fromkeys(agents, 0)
            else:  # one origin: the start's team plan; mid-episode: each UAV from its cell
                plan = self._plan_start if len(set(cells.values())) == 1 else self._replan
                self._plan_or_hold(plan, self._risk(belief), belief, agents, cells, target)
                if len(self._start_cache) >= 64:
                    self._start_cache.clear()
                self._start_cache[key] = {a: self.paths[a].copy() for a in agents}
            self.initial_paths = {a: self.paths[a].copy() for a in agents}
            self.flown = {a: [cells[a]] for a in agents}
        else:
            for a in agents:
                self.flown[a].append(cells[a])
                if cells[a] != int(self.paths[a][self._index[a]]):
                    self._index[a] += 1  # a UAV waiting to take off stays on its plan's start
            changed = observed.changed_cells(self._belief, belief)
            if changed is None or changed.size:
                # a report or event changed the map (§8 dynamic case): replan everyone
                base = self._belief_version
                if changed is None:
                    self._belief = belief.copy()
                else:
                    self._belief.reshape(-1)[changed] = belief.reshape(-1)[changed]
                self._belief_version += 1
                risk = self._lazy_risk(belief, changed, base)
                self._plan_or_hold(self._replan, risk, belief, agents, cells, target)
                self.replans.append({"step": self._calls, "cells": dict(cells)})
        self._calls += 1
        actions = {}
        for a in agents:
            path, k = self.paths[a], self._index[a]
            if a in self._headings:
                actions[a] = int(relative_actions(self.grid, path[k : k + 2], self._headings[a])[0])
            else:
                actions[a] = self.grid.direction_between(int(path[k]), int(path[k + 1]))
        if single:
            return actions["uav_0"], None
        return {a: actions[a] for a in obs}, None

    def _expected(self, agents: list, cells: dict) -> bool:
        """Whether every agent is in the cell its plan took it to, or still in the cell it
        was in (waiting to take off, ``launch_interval``); else a new episode."""
        if not self.paths:
            return False
        for a in agents:
            if a not in self.paths:
                return False
            path, k = self.paths[a], self._index[a]
            stayed = int(path[k]) == cells[a]  # staggered launch: still waiting in the origin
            if not stayed and (k + 1 >= len(path) or int(path[k + 1]) != cells[a]):
                return False
        return True
