"""The batched simulation core: B episodes x m UAVs on a threat map (paper §3, §6.3, §7).

This is the one copy of the dynamics: :class:`BatchSim` makes, resets and steps the episodes
over the numba kernels (:mod:`uavthreat_env.kernels`) and the typed state they share
(:mod:`uavthreat_env.sim_state`). Its options are in :mod:`uavthreat_env.config`, resolved
against the scenario by :mod:`uavthreat_env.sim_setup`; its views read the state through
:mod:`uavthreat_env.sim_views`, and what is learnt in flight is fused by
:mod:`uavthreat_env.sim_evidence`.

The PettingZoo ``ParallelEnv`` (B = 1), the Gymnasium vector environment (B = ``num_envs``),
the SB3 ``VecEnv`` and the Monte Carlo evaluator all step a :class:`BatchSim`; it knows nothing
of agents' names, spaces or observations. Adapters use its public surface only:
:meth:`BatchSim.step_trusted` (a step on actions they validated), :attr:`BatchSim.neighbors`,
:attr:`BatchSim.p_kill_table`, the state arrays and the views.

The model
---------
* **Latent threats.** Threat presence E_i ~ Bernoulli(p_i = P(E_i)) is drawn once per cell and
  episode and shared by all UAVs of the episode (what correlates same-path UAVs, §7). For static
  threats without reports the draw is *lazy*: a cell's presence is drawn the first time any UAV
  of the episode enters it and reused afterwards (identical in distribution to drawing the whole
  field at reset, and ~n_cells times cheaper for short paths). With moving threats or reports the
  whole field is drawn at reset (``draw_all_threats``).
* **Exposure.** Every UAV starts in the origin and is exposed there (Eq. 3 includes the origin).
  Each step every active UAV moves to ``grid.neighbors[cell, action]``; on *entering* cell i it is
  detected with P(D|E) if a threat is present, P(D|~E) if not, and once detected neutralised with
  P(S|D): the marginal kill probability of one entry is P(S_i) of Eq. 2. One uniform u decides
  both: detected if ``u < P(D)``, neutralised if ``u < P(D) P(S|D)``.
* **Masked moves.** A move off the grid or into a cell the belief says is impassable (P(S) = 1)
  leaves the UAV in its cell, which it re-enters (exposed again); ``invalid_move`` flags it.
* **Turn-limited kinematics** (``kinematics="turn-limited"``; default ``"free"``). A
  fixed-wing UAV keeps its speed and turns by at most one direction step per move (45° on
  square-8, 60° on hex, 90° on square-4). Its ``heading`` (a direction index) is part of the
  state; it starts at ``initial_heading`` (default :func:`heading_toward` the target: the
  direction nearest the bearing from the origin's centre to the target's). Actions are
  relative, ``Discrete(3)`` (:data:`TURN_ACTIONS`): 0 turns left (heading + 1, counter-
  clockwise), 1 flies straight, 2 turns right, and the move goes to the neighbour in the new
  heading. There is no hovering, so where the free model lets a masked move stay, here the UAV
  is **lost** (``crashed``: it left the region or flew into a cell of belief P(S) = 1; inactive,
  terminated, neither arrived nor neutralised, exposure not increased), and a UAV that enters
  a cell from which none of its three relative moves is legal (a dead end, e.g. flying into
  a corner) is lost on that same step, before it could be asked to act: an agent still in the
  mission always has a legal action, except when a later belief change (report, motion) leaves
  it none, in which case its next move is masked and it is lost then. A UAV whose origin is
  already a dead end is lost at reset and reported by the first step, like one neutralised
  there. In free mode ``heading`` is the direction of the last move (informational).
* **Ending.** A UAV that enters the target has arrived; a neutralised UAV stops. An episode ends
  when no UAV is active, or at ``max_cycles`` steps (the active UAVs are truncated). A UAV
  neutralised in the origin at reset is inactive from the start; its termination is *reported*
  by the first step of the episode (so single-agent APIs can return it).
* **Moving threats** (``threat_speed > 0``): every present threat is a unit that moves to a
  uniformly chosen neighbour cell with probability ``threat_speed`` per step (stays otherwise);
  ``scenario.patrols`` are units that are always present and move one cell along their cyclic
  route per step (at step t a patrol sits at ``route[t % len(route)]``), known to the commanders.
  UAVs move first, against the threats as they were observed; then the threats move.
* **Belief.** The commanders' belief P(E) is propagated through the same motion model,
  ``b'_j = 1 - prod_i (1 - b_i T_ij)`` (a unit moves from i to j with probability T_ij), and
  corrected by **reports** every ``report_every`` steps: a simulated sensor reading of every
  cell of the true field (detection rate ``report_p_detect``, false-alarm rate
  ``report_p_false_alarm``) fused by Eq. 1 (:func:`~uavthreat_env.risk.occupancy_posterior`).
  UAVs observe the belief (P(S) through Eq. 2); outcomes follow the truth. With no motion and
  no reports the belief is the prior and stays it.
* **Sensing** (``sensor_radius`` r, default 0: off): at reset and after every step (after the
  motion) every active UAV reads each cell within grid distance r, fused into the team's belief
  by Eq. 1 as a report is (:func:`~uavthreat_env.sim_evidence.fuse_sensing`); ``report`` flags it.
* **Staggered launch** (``launch_interval`` L, default the scenario's, else 0): UAV i takes off
  at step ``i L``; until then it waits in the origin: it is active, but does not move, is not
  exposed again, pays no step cost and its actions are ignored.
* **Loss evidence** (``loss_evidence``, default the scenario's, else off): a UAV lost in cell j
  is a detection report on j, fused into its episode's belief P(E_j) by Eq. 1 with the kill
  model's likelihoods P(loss | E_j) = P(S|D) P(D|E) and P(loss | ~E_j) = P(S|D) P(D|~E)
  (:func:`loss_posterior`), right after the step and before the threats move; ``report``
  flags it. Survivals are not fused (the commanders learn of losses only). Under the latent
  model (P(D|E) = P(S|D) = 1, P(D|~E) = 0) a loss makes P(E_j) = 1: the cell becomes
  impassable to the teammates. Beliefs are then per episode and the field is drawn at reset.
* **Scripted events** (``scenario.events``, §8 Figures 6.7/6.8): at the first step at which its
  trigger holds (``step == t`` or UAV ``uav`` enters ``cell``), the belief becomes the event's
  map and the truth of the cells whose P(E) changed is redrawn from it; the event's detection
  and kill probabilities apply from then on. ``report`` flags it.
* **Rewards**: named, weighted terms (``SimConfig.reward_weights``, see
  :mod:`uavthreat_env.config`): ``arrival`` credited by the ``reward`` mode (``"individual"``
  +1 to a UAV that arrives; ``"team"`` every UAV still in the episode gets the number of the
  team's arrivals of the step; ``"at_least_k"`` every UAV still in the episode gets 1 at the
  step at which the k-th UAV arrives), ``step_cost`` per step an active UAV flies, and the
  shaping terms ``progress`` (potential-based) and ``exposure`` (Eq. 6 weight of the entered
  cell). ``StepResult.reward`` is their sum and ``StepResult.reward_terms`` each of them.

API (shapes: B = ``n_envs`` episodes, m = ``n_uavs``, n = ``n_cells``: ``grid.n_cells``, or the region's)
------------------------------------------------------------------------------
``BatchSim(scenario, n_envs, n_uavs=None, *, config=None, auto_reset=False, seed=None,
region=None, **options)``  (``options``: fields of :class:`~uavthreat_env.config.SimConfig`, overriding
``config``'s)

``reset(seed=None)``                   reset every episode (``seed`` re-seeds the generator)
``reset_episodes(mask)``               reset the episodes where ``mask`` (B,) is True
``reseed(seed)``                       re-seed the generator, resetting no episode
``step(actions, episodes=None)``       ``actions`` (B, m) int directions (turn-limited: relative
                                       actions) -> :class:`StepResult`;
                                       ``episodes`` (B,) bool: advance only these (others hold)
``step_to(next_cells, episodes=None)`` the same with the next cell of every UAV, (B, m)
``run(actions, episodes=None)``       open-loop table (S, m) or (S, B, m): up to S steps per episode,
                                       episode by episode (same kernel; fast fixed paths for
                                       Monte Carlo: ``reset(); run(paths_to_actions(grid, paths))``)
``step_trusted(actions, advance)``      :meth:`step` without checks, for adapters that validated
``action_mask()``                      (B, m, D) bool legal moves ((B, m, 3) when turn-limited)
``belief_p_kill(episodes=None)``       (len, n) belief P(S) (Eq. 2) of the given episodes
``paths_to_actions(grid, paths)``      open-loop direction table (T, m) for fixed paths
``relative_actions(grid, cells, h0)``  turn-limited actions that fly a walk from heading ``h0``

State (read them, do not write them): ``position`` (B, m) int64 flat cell, ``heading`` (B, m)
int64 direction index, ``crashed`` (B, m) (turn-limited: lost), ``active`` (B, m),
``arrived`` (B, m), ``neutralised`` (B, m), ``detected`` (B, m) (ever detected), ``exposure``
(B, m) float64 -log survival so far from the belief P(S) of the entered cells (Eq. 3, origin
included), ``flight_time`` (B, m) int64 steps each UAV has flown, ``t`` (B,) steps taken,
``done`` (B,), ``map_id`` (B,) current map (0 = prior, e + 1 = after event e), ``truth`` (B, n)
int16 threat units per cell (-1 = not drawn yet; lazily, a cell of P(E) 0 or 1 is never drawn),
``belief_occupancy`` (R, n) P(E) rows and ``belief_row`` (B,): episode b believes
``belief_occupancy[belief_row[b]]``. While no motion or report makes beliefs differ, R is the
number of maps (prior + events) and all episodes share those rows: the map is never copied per
episode.

Examples
--------
>>> from uavthreat_env import RiskMap, Scenario, SquareGrid
>>> g = SquareGrid(1, 3)
>>> sc = Scenario(g, RiskMap.from_kill_probability(g, [0.0, 0.5, 0.0]), (0, 0), (0, 2))
>>> sim = BatchSim(sc, n_envs=4000, seed=0)
>>> res = sim.step(np.zeros((4000, 1), dtype=np.int64))   # east, into the risky cell
>>> res = sim.step(np.zeros((4000, 1), dtype=np.int64))   # east, into the target
>>> round(float(sim.arrived.mean()), 1)
0.5
"""

from __future__ import annotations

from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .config import REWARD_MODES, REWARD_TERMS, SimConfig
from .errors import SimError
from .grid import Grid
from .kernels import decode_neighbors, reset_kernel, step_kernel
from .kinematics import (
    KINEMATICS,
    TURN_ACTIONS,
    heading_toward,
    paths_to_actions,
    relative_actions,
)
from .risk import RiskMap
from .scenario import Scenario
from .sim_checks import check_action_table, check_actions, check_episodes, check_region, moves_to
from .sim_evidence import fuse_losses, fuse_map_report, fuse_sensing, loss_posterior, make_sensor
from .sim_setup import check_flag, map_tables, motion_tables, resolve_options, resolve_scenario
from .sim_state import StepResult, new_episode_state, new_step_output, state_bytes, step_result
from .sim_views import (
    belief_p_kill,
    direction_mask,
    episode_ids,
    episode_index,
    patrol_cells,
    relative_mask,
    true_threats,
)
from .threats import move_threats, propagate_belief
from .validation import as_generator, check_int

__all__ = [
    "BatchSim",
    "StepResult",
    "loss_posterior",
    "REWARD_MODES",
    "REWARD_TERMS",
    "SimConfig",
    "SimError",
    "resolve_scenario",
    "MAX_STATE_BYTES",
    "MAP_COPY_BYTES",
    "state_bytes",
    "paths_to_actions",
    "relative_actions",
    "heading_toward",
    "KINEMATICS",
    "TURN_ACTIONS",
]

#: Most bytes of per-episode state a :class:`BatchSim` may allocate (:func:`state_bytes`): 8 GiB,
#: a third of the 24 GB machines the project targets. Sizes above it are refused with a
#: SimError before anything is allocated; change this module constant on a bigger machine.
MAX_STATE_BYTES = 8 * 2**30
#: Per-map tables up to this size (4 x K x n x 8 bytes: 16 MiB, maps of up to ~500k cells)
#: are copied into one block, the kernels' fastest form; larger ones are views (no copy).
MAP_COPY_BYTES = 16 * 2**20


class BatchSim:
    """B episodes x m UAVs on a scenario's threat map, stepped with numpy arrays (see the module doc).

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or a registered name (``uavthreat_env.scenarios.make_scenario``), resolved
        once here (adapters resolve named scenarios with their parameters and pass the Scenario).
    n_envs : int
        Number of episodes B stepped together.
    n_uavs : int, optional
        UAVs per episode m (overrides ``config.n_uavs``; default ``scenario.n_uavs``).
    config : SimConfig, optional
        The options (:class:`~uavthreat_env.config.SimConfig`); default ``SimConfig()``.
    auto_reset : bool
        Reset every finished episode at the end of :meth:`step` (same-step autoreset).
    reward_terms : bool
        Fill ``StepResult.reward_terms`` (the adapters do; forced on by shaping terms).
        Off, it is None and the step writes only the summed reward: materialising four more
        (B, m) arrays per step costs ~10 % of a large-B step.
    seed : int or numpy.random.Generator, optional
    region : sequence of flat ids, optional
        Only these cells, static threats (:func:`~uavthreat_env.sim_checks.check_region`).
    **options
        Fields of :class:`~uavthreat_env.config.SimConfig` (or its flat aliases such as
        ``step_cost``), overriding ``config``'s: ``max_cycles`` [steps] (default
        ``scenario.time_limit``, else ``4 (rows + cols)``), ``threat_speed`` (default
        ``scenario.threat_speed``), ``report_every``, ``report_p_detect``,
        ``report_p_false_alarm``, ``reward``, ``k``, ``reward_weights``, ``progress_potential``,
        ``gamma``, ``draw_all_threats`` (forced on by motion, reports and loss evidence),
        ``launch_interval``, ``loss_evidence`` (defaults: the scenario's attributes of these
        names, as :class:`~uavthreat_env.scenarios.ClosedLoopScenario` has, else 0 and
        False), ``kinematics``
        (``"free"``: action k moves in direction k, masked moves stay; ``"turn-limited"``:
        :data:`TURN_ACTIONS` relative to the heading, no hovering), ``initial_heading``
        (default :func:`heading_toward` the target). ``observation`` and ``local_size`` are
        carried for the adapters and not used here.

    Memory
    ------
    The state grows with the batch: :func:`state_bytes` (about 2 bytes per cell and episode for
    the threat table, 8 more with per-episode beliefs, ~128 bytes per UAV and episode); a size
    above :data:`MAX_STATE_BYTES` (8 GiB) raises :class:`SimError` before anything is
    allocated. The per-map tables do not grow with it and, on maps above
    :data:`MAP_COPY_BYTES` (~500k cells), are not copied: with one map, P(E),
    P(D|E), P(D|~E), P(S|D), P(S) and the exposure table are read-only views of the scenario's
    :class:`RiskMap` arrays (its cached ``p_kill`` and ``exposure``); with events they are
    stacked (K, n). (Smaller maps get one writable copy, the kernels' fastest form.) Neighbours
    are a compact int32 code per cell (:func:`~uavthreat_env.kernels.encode_neighbors`); the
    (n, D) ``Grid.neighbors`` table is built only if an adapter asks for :attr:`neighbors`,
    and the valid-neighbour and degree tables only for moving threats. So ``monte_carlo`` on a
    2000 x 2000 map holds ~200 MB on top of the scenario instead of ~900 MB.

    Resolved attributes (read them; :class:`~uavthreat_env.sim_setup.SimOptions`): ``config``
    (as given), ``n_uavs``, ``max_cycles``, ``threat_speed``, ``report_every``, ``report_p_*``,
    ``launch_interval``, ``loss_evidence``, ``sensor_radius``, ``sensor_p_*``, ``sensor`` (a
    :class:`~uavthreat_env.sim_evidence.Sensor` or None), ``reward_mode``, ``k``,
    ``reward_weights``, ``step_cost``, ``gamma``, ``kinematics``, ``initial_heading``,
    ``potential`` (Phi per cell of the progress term, or None), ``region`` (simulated cells'
    flat ids, None: the whole grid), ``n_cells`` (how many are simulated).
    """

    def __init__(
        self,
        scenario: Scenario | str,
        n_envs: int,
        n_uavs: int | None = None,
        *,
        config: SimConfig | None = None,
        auto_reset: bool = False,
        reward_terms: bool = False,
        seed: int | np.random.Generator | None = None,
        region: ArrayLike | None = None,
        **options: Any,
    ) -> None:
        if n_uavs is not None:
            options["n_uavs"] = n_uavs
        cfg = SimConfig.build(config, **options)
        self.config = cfg
        sc = scenario if isinstance(scenario, Scenario) else resolve_scenario(scenario)
        self.scenario = sc
        self.grid: Grid = sc.grid
        self.n_envs = check_int(
            "n_envs", n_envs, 1, hint="give the number of episodes to step together", error=SimError
        )
        # the options resolved against the scenario, as attributes of the same names
        vars(self).update(vars(resolve_options(cfg, sc)))
        dynamic = self._dynamic_belief
        self.region = check_region(region, sc.grid.n_cells, sc.origin_cell, sc.target_cell, dynamic)
        # refuse before allocating: numpy would raise MemoryError for some sizes and, for others,
        # commit pages until the OS kills the process
        B, m = self.n_envs, self.n_uavs
        n = self.n_cells = self.grid.n_cells if self.region is None else self.region.size
        need = state_bytes(B, m, n, per_episode_beliefs=dynamic, n_events=len(sc.events))
        if need > MAX_STATE_BYTES:
            raise SimError(
                f"n_envs={B} x n_uavs={m} on {n} cells needs ~{need / 2**30:.1f} GiB of "
                f"simulator state, above MAX_STATE_BYTES={MAX_STATE_BYTES / 2**30:.0f} GiB: give "
                "fewer episodes or UAVs (or step them in batches, as monte_carlo does)."
            )
        self.auto_reset = check_flag("auto_reset", auto_reset)
        # the shaping terms are computed into the terms array: a shaped config reports them
        self.reward_terms = check_flag("reward_terms", reward_terms) or self.shaped
        self.lazy = not dynamic and not bool(cfg.draw_all_threats)
        self.shared_belief = not dynamic
        ends = np.array([sc.origin_cell, sc.target_cell])
        if self.region is not None:  # cells are numbered by their place in the region
            ends = np.searchsorted(self.region, ends)
            self.potential = None if self.potential is None else self.potential[self.region]
        self.origin, self.target = int(ends[0]), int(ends[1])

        # maps: row 0 = prior, row e + 1 = event e (see "Memory" above)
        self.maps: list[RiskMap] = [sc.risk] + [ev.risk for ev in sc.events]
        tb, self._ps_table = map_tables(sc, self.maps, MAP_COPY_BYTES, self.region)
        self._tables, self._tables_args = tb, tuple(tb)  # the kernels take plain tuples
        self._pocc = tb.p_occupied
        # the (n, D) valid-neighbour and degree tables only where threats move
        self._valid_nb, self._deg = motion_tables(tb.nb_code, tb.nb_delta, self.threat_speed)
        rates = (self.sensor_p_detect, self.sensor_p_false_alarm)
        self.sensor = make_sensor(self.grid, self.sensor_radius, *rates)  # None: no sensor
        if self.shared_belief:
            # the kernels read the shared maps; they get a placeholder for the per-episode rows
            self.belief_occupancy = self._pocc  # shared rows, never copied per episode
            rows = np.zeros((1, 1), dtype=np.float64)
        else:
            rows = self.belief_occupancy = np.repeat(self._pocc[:1], B, axis=0)
        st = self._state = new_episode_state(B, m, n, len(sc.events), rows)
        self._state_args = tuple(st)  # the arrays never change: one tuple for every call
        if not self.shared_belief:
            st.belief_row[:] = np.arange(B)
        # the state's arrays, by name (the kernels write them in place)
        self.position, self.heading, self.flight_time = st.position, st.heading, st.flight_time
        self.active, self.arrived, self.neutralised = st.active, st.arrived, st.neutralised
        self.detected, self.crashed, self.exposure = st.detected, st.crashed, st.exposure
        self.t, self.map_id, self.belief_row = st.t, st.map_id, st.belief_row
        self.done, self.truth = st.done, st.truth
        self._pending = st.pending
        self._scratch_b = np.zeros((3, m), dtype=bool)  # per-UAV flags of the step in the kernel
        self._scratch_i = np.zeros(n, dtype=np.int16)
        self._scratch_f = np.zeros(n, dtype=np.float64)
        self.reseed(seed)
        self.reset_episodes(np.ones(B, dtype=bool))
        self._unseeded = seed is None  # the next reset draws fresh entropy: copies made meanwhile
        # (pickle, deepcopy, SuperSuit's vector envs) fly their own episodes, as Gymnasium's do

    # ------------------------------------------------------------------ helpers
    @property
    def _dynamic_belief(self) -> bool:
        """Whether beliefs change in flight (motion, reports, loss evidence, sensing): then every
        episode has its own belief row and the whole threat field is drawn at reset."""
        evidence = self.report_every is not None or self.loss_evidence or self.sensor_radius > 0
        return self.threat_speed > 0.0 or evidence

    def _rules(self) -> tuple:
        """The fields of :class:`~uavthreat_env.sim_state.Rules`, in order, as the plain tuple the
        kernels take; read every call (an adapter may change ``max_cycles`` between episodes)."""
        return (
            self.origin,
            self.target,
            self.max_cycles,
            self.initial_heading,
            self.lazy,
            self.shared_belief,
            self.turn_limited,
            self.launch_interval,
            REWARD_MODES.index(self.reward_mode),
            self.k,
            self.reward_weights["arrival"],
            self.step_cost,
        )

    @property
    def max_degree(self) -> int:
        """Directions per cell D (columns of :attr:`neighbors`)."""
        return int(self._tables.nb_delta.shape[1])

    @property
    def neighbors(self) -> NDArray[np.int64]:
        """(n, D) int64 C-contiguous neighbour table of the grid (-1 off the grid); read it only.

        The grid's own table (:attr:`Grid.neighbors`, built on first use: 8 D bytes per cell);
        the simulator itself steps with a compact one and never builds it (a region's: ids in it)."""
        if self.region is not None:
            return self.neighbors_of(np.arange(self.n_cells))
        return self.grid.neighbors

    def neighbors_of(self, cells: NDArray[np.integer]) -> NDArray[np.int64]:
        """``neighbors[cells]`` (shape ``cells.shape + (D,)``) without the full table."""
        return decode_neighbors(self._tables.nb_code, self._tables.nb_delta, cells)

    @cached_property
    def _blocked(self) -> NDArray[np.bool_]:
        """(K, n) cells impassable under each map (belief P(S) = 1), built on first use."""
        return self._ps_table >= 1.0

    @property
    def p_kill_table(self) -> NDArray[np.float64]:
        """(K, n) read-only belief P(S) (Eq. 2) of every map (prior, then events): the rows
        episodes index by :attr:`belief_row` while beliefs are shared (no motion, no reports)."""
        return self._ps_table

    @property
    def n_actions(self) -> int:
        """Size of the action space: ``max_degree`` (free) or 3 (turn-limited)."""
        return len(TURN_ACTIONS) if self.turn_limited else self.max_degree

    # ------------------------------------------------------------------ reset
    def reset(self, seed: int | np.random.Generator | None = None) -> None:
        """Reset every episode; ``seed`` (int or Generator) re-seeds the simulator's generator.
        Without a seed the random stream continues (as Gymnasium's ``reset`` does)."""
        if seed is not None:
            self.reseed(seed)
        self.reset_episodes(np.ones(self.n_envs, dtype=bool))

    def reseed(self, seed: int | np.random.Generator | None) -> None:
        """Re-seed the simulator's generator without resetting any episode (the next draws,
        e.g. of :meth:`reset_episodes`, come from ``seed``; None: fresh entropy)."""
        # numpy-level draws (reports) use ``rng``; the kernels the xoshiro256+ state seeded from it
        self.rng = as_generator(seed, "seed", error=SimError)
        state = self.rng.integers(0, 2**63, size=4, dtype=np.int64).astype(np.uint64)
        self._rs = state * np.uint64(2) + np.uint64(1)  # odd words, never all zero
        self._unseeded = False

    def reset_episodes(self, mask: ArrayLike) -> None:
        """Reset the episodes where ``mask`` (B,) is True (autoreset of finished episodes)."""
        mask = np.asarray(mask)
        if mask.shape != (self.n_envs,) or mask.dtype != np.bool_:
            raise SimError(
                f"mask has shape {mask.shape} and dtype {mask.dtype}: give a ({self.n_envs},) bool array."
            )
        if self._unseeded:  # the first reset after an unseeded construction
            self.reseed(None)
        reset_kernel(mask, self._rules(), self._tables_args, self._state_args, self._rs)
        if self.sensor is not None:  # the UAVs read their surroundings from the origin
            fuse_sensing(mask, self._tables, self._state, self.sensor, self.rng)

    # ------------------------------------------------------------------ step
    def step(self, actions: ArrayLike, episodes: ArrayLike | None = None) -> StepResult:
        """Advance the episodes by one step: every active UAV moves in direction ``actions[b, i]``.

        ``actions`` is (B, m) int; entries of inactive UAVs are ignored. ``episodes`` (B,) bool
        restricts the step to some episodes (the others hold still). Finished episodes do not
        advance; with ``auto_reset`` they are reset at the end of the step.
        """
        a = check_actions(actions, self.active, self.n_actions, self.turn_limited)
        return self.step_trusted(a, check_episodes(episodes, self.n_envs))

    def _kernel(self, table: NDArray[np.int64], adv: NDArray[np.bool_]) -> StepResult:
        """Run the step kernel for ``table.shape[0]`` steps per episode (episode by episode)."""
        # fresh blocks per call, handed out as views (fewer allocations at B = 1): the reward,
        # then the REWARD_TERMS; the per-UAV flags; the per-episode flags
        rows = 1 + len(REWARD_TERMS) if self.reward_terms else 1
        out = new_step_output(rows, self.n_envs, self.n_uavs)
        step_kernel(
            table,
            adv,
            self._rules(),
            self._tables_args,
            self._state_args,
            out,
            self._scratch_b,
            self._rs,
        )
        return step_result(out, self.reward_terms)

    def run(self, actions: ArrayLike, episodes: ArrayLike | None = None) -> StepResult:
        """Run up to S steps in every episode from an open-loop action table, episode by episode.

        ``actions`` is (S, m) (the same table for every episode, e.g. :func:`paths_to_actions`)
        or (S, B, m). The dynamics are those of :meth:`step` (the same kernel), but each episode
        runs all its steps before the next one starts, which keeps its state in cache: the fast
        way to fly fixed paths for Monte Carlo. The result sums the rewards and ORs the flags
        over the steps. Only for static threats without reports (motion and reports act between
        steps); ``auto_reset`` does not apply.
        """
        if self._dynamic_belief:
            raise SimError(
                "run() needs static threats without reports or loss evidence: use step() when "
                "threat_speed > 0, report_every is set or loss_evidence is on."
            )
        if self.shaped:
            raise SimError(
                "run() sums rewards over many steps without the progress and exposure terms: use "
                "step(), or a config whose reward_weights 'progress' and 'exposure' are 0."
            )
        table = check_action_table(
            actions, self.n_envs, self.n_uavs, self.n_actions, self.turn_limited
        )
        return self._kernel(table, check_episodes(episodes, self.n_envs))

    def step_trusted(self, actions: NDArray[np.int64], advance: NDArray[np.bool_]) -> StepResult:
        """:meth:`step` without the argument checks, for adapters that validated already.

        ``actions`` must be a (B, m) int64 C-contiguous array whose entries of active UAVs are
        in ``[0, n_actions)``, ``advance`` a (B,) bool array (the episodes to step). Wrong
        inputs are not detected (the kernel would read out of bounds): use :meth:`step`.
        """
        shaped = self.shaped
        if shaped:  # the state before the move, for the progress and exposure terms
            live = (self.active | self._pending) & (advance & ~self.done)[:, None]
            before = self.position.copy()
            expo_before = self.exposure.copy()
        if self.loss_evidence:  # the map and time of the entries (an event may fire in the step)
            map_before, t_before = self.map_id.copy(), self.t.copy()
        result = self._kernel(actions.reshape(1, self.n_envs, self.n_uavs), advance)
        if shaped:
            self._add_shaping(result, live, before, expo_before)
        stepped, report = result.stepped, result.report
        if self.loss_evidence and result.neutralised.any():
            # before the threats move: a loss is evidence about the field the UAV entered
            lost = result.neutralised
            report |= fuse_losses(lost, map_before, t_before, self._tables, self._state)
        if self.threat_speed > 0.0:
            speed = self.threat_speed
            nb, deg = self._valid_nb, self._deg
            move_threats(stepped, self.truth, nb, deg, speed, self._scratch_i, self._rs)
            propagate_belief(
                stepped, self.belief_occupancy, self.belief_row, nb, deg, speed, self._scratch_f
            )
        if self.sensor is not None:  # after the motion: the UAVs read the field they will fly
            report |= fuse_sensing(stepped, self._tables, self._state, self.sensor, self.rng)
        if self.report_every is not None:
            due = stepped & (self.t % self.report_every == 0)
            if due.any():
                pd, pf = self.report_p_detect, self.report_p_false_alarm
                fuse_map_report(np.flatnonzero(due), self._tables, self._state, pd, pf, self.rng)
                report |= due
        if self.auto_reset and self.done.any():
            self.reset_episodes(self.done.copy())
        return result

    def _add_shaping(
        self,
        result: StepResult,
        live: NDArray[np.bool_],
        before: NDArray[np.int64],
        expo_before: NDArray[np.float64],
    ) -> None:
        """Add the progress and exposure terms (:mod:`uavthreat_env.config`) of the UAVs that
        were in flight (``live``) to ``result`` in place."""
        reward, terms = result.reward, result.reward_terms
        w_exp = self.reward_weights["exposure"]
        if w_exp > 0.0:
            # the Eq. 6 link weight -log(1 - P(S)) of the entered cell under the belief [nats];
            # finite because a masked move is never entered, capped against P(S) near 1
            cost = w_exp * np.minimum(self.exposure - expo_before, 50.0)
            reward -= cost
            terms[3] = -cost
        phi = self.potential
        if phi is not None:
            # gamma Phi(s') - Phi(s), Phi = 0 once terminated: the optimal policies of the
            # mission reward are unchanged (Ng et al. 1999)
            after = self.gamma * np.where(result.terminated, 0.0, phi[self.position])
            reward += np.where(live, after, 0.0)
            reward -= np.where(live, phi[before], 0.0)
            terms[2] = np.where(live, after - phi[before], 0.0)

    def step_to(self, next_cells: ArrayLike, episodes: ArrayLike | None = None) -> StepResult:
        """:meth:`step` with the next cell of every UAV, (B, m) flat ids (ignored for inactive UAVs).

        A next cell that is not adjacent to an active UAV's cell raises :class:`SimError`.
        """
        nb = self.neighbors_of(self.position)
        a = moves_to(next_cells, self.position, self.heading, self.active, nb, self.turn_limited)
        return self.step(a, episodes)

    # ------------------------------------------------------------------ views
    def action_mask(self, episodes: ArrayLike | None = None) -> NDArray[np.bool_]:
        """(len, m, A) legal actions of the given episodes (indices; default all): moves on the
        grid and into a cell whose belief P(S) < 1 (the cells :attr:`RiskMap.impassable` would
        block). A = D directions (free) or the 3 relative actions (turn-limited)."""
        idx = episode_ids(episodes, self.n_envs)
        full = direction_mask(
            self._tables, self._ps_table, self._blocked, self._state, idx, self.shared_belief
        )
        if not self.turn_limited:
            return full
        return relative_mask(full, self.heading[idx], self.max_degree)

    def belief_p_kill(self, episodes: ArrayLike | None = None) -> NDArray[np.float64]:
        """Belief P(S) (Eq. 2) of the given episodes (indices; default all), shape (len, n).

        Known patrol units count as present. In shared mode rows are read from one table per map.
        """
        idx = episode_ids(episodes, self.n_envs)
        return belief_p_kill(self._tables, self._ps_table, self._state, idx, self.shared_belief)

    def belief_p_kill_of(self, b: int) -> NDArray[np.float64]:
        """Belief P(S) of episode ``b``, shape (n,) (a read-only shared row when possible)."""
        b = episode_index("b", b, self.n_envs)
        if self.shared_belief and not self._tables.patrol_len.size:
            return self._ps_table[self.belief_row[b]]
        return self.belief_p_kill([b])[0]

    def patrol_cells(self, b: int = 0) -> NDArray[np.int64]:
        """Cells of the patrol units of episode ``b`` now, shape (n_patrols,)."""
        b = episode_index("b", b, self.n_envs)
        return patrol_cells(self._tables, int(self.t[b]))

    def true_threats(self, b: int = 0) -> NDArray[np.int16]:
        """Threat units per cell of episode ``b`` (n,), patrols included; -1 = not drawn (lazy mode)."""
        return true_threats(self._tables, self._state, episode_index("b", b, self.n_envs))
