"""The closed-loop mission: ``closed-loop``, :func:`closed_loop` (paper §5.2, §7, Eq. 1).

A mission in which a policy that reacts to what the team learns in flight does measurably
better than the open-loop plan. Two options of :class:`~uavthreat_env.config.SimConfig` make
it closed loop, and this scenario turns both on by default (:class:`ClosedLoopScenario`):

* **Staggered launch** (``launch_interval`` L [steps]): UAV i takes off at step ``i L``; until
  then it waits in the origin (not exposed again, its actions ignored).
* **Loss evidence** (``loss_evidence``): a UAV lost in cell j is a detection report on cell j,
  fused into the commanders' belief by Eq. 1 with the kill model's likelihoods
  (:mod:`uavthreat_env.sim`), so the teammates still behind can avoid the cell.

The map (16 x 16 square cells, oblique moves; origin ``(15, 15)``, target ``(0, 0)``)::

    rows 0-6    free (P(S) = 0)                        . = free
    row 7       W W W ... W . W W   (gate A: col 13)    W = wall, P(S) uniform in [0.85, 0.95)
    row 8       W B W ... W G W W   (gate B: col 1)     G = (8, 13): P(E) = 0.4 (an uncertain
    rows 9-15   free                                       threat), B = (7, 1), (8, 1): 0.25
                                                           each; (7, 13) is free

A wall across the region leaves two gates. Gate A, on the short route (21 moves), holds one
uncertain threat G of prior P(E) = 0.4 (Eq. 6 weight 0.51 nats); gate B, on a route one move
longer, holds two known low-risk cells (0.25 each: 0.58 nats together). So the minimum-risk
plan of every UAV goes through G, and flown open loop, the whole team shares G's fate: with
the latent model (one adversary per cell, shared by the UAVs, §7) the team arrives with
probability 0.6 and loses everything with probability 0.4. UAV 0 reaches G at step 7; with the
default launch interval 4 its teammates take off at steps 4 and 8, so when UAV 0 is lost in G
(the loss is evidence that G holds the threat: P(E_G) becomes 1 under this kill model) the
others are still on their way and replan through gate B. Under the ``"same"`` team strategy
the expected arrivals of 3 UAVs are 3 x 0.6 = 1.8 open loop against 1.8 + 0.4 x 2 x 0.5625 =
2.25 closed loop (``benchmarks/bench_closed_loop.py`` measures both).

Only the wall's values are drawn (from ``seed``); the gates are fixed, so every seed has the
same decision structure. The generated maps are stable: changing them changes benchmarks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..grid import SquareGrid
from ..risk import RiskMap
from ..scenario import Scenario, ScenarioError
from ..validation import check_bool, check_count
from .common import scenario_rng

__all__ = [
    "ClosedLoopScenario",
    "closed_loop",
    "CLOSED_LOOP_SHAPE",
    "GATE_A",
    "GATE_B",
    "UNCERTAIN_THREAT",
]

CLOSED_LOOP_SHAPE = (16, 16)
#: The uncertain threat G of gate A (row, col) and its prior P(E).
UNCERTAIN_THREAT = ((8, 13), 0.4)
#: The cells of gate A and gate B (row, col) across the wall rows 7 and 8.
GATE_A = ((8, 13), (7, 13))
GATE_B = ((8, 1), (7, 1))
_GATE_B_P = 0.25  # P(S) of each gate-B cell
_WALL_ROWS = (7, 8)
_WALL_P = (0.85, 0.95)  # range of the uniform P(S) of wall cells


@dataclass(frozen=True, eq=False)
class ClosedLoopScenario(Scenario):
    """A :class:`Scenario` that carries the defaults of the two closed-loop options.

    :class:`~uavthreat_env.sim.BatchSim` reads ``launch_interval`` [steps] and
    ``loss_evidence`` from its scenario when the :class:`~uavthreat_env.config.SimConfig`
    leaves them ``None``. The scenario file format stores them (header key ``closed_loop``),
    so a saved closed-loop scenario loads back as one.
    """

    launch_interval: int = 0
    loss_evidence: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        # a step count, bounded as SimConfig's launch_interval; alike in shape to Scenario's
        # check of threat_speed, another field of another kind: kept apart
        li = check_count(
            "launch_interval",
            self.launch_interval,
            0,
            hint="give the steps between take-offs, an int >= 0",
            error=ScenarioError,
        )
        object.__setattr__(self, "launch_interval", li)
        object.__setattr__(
            self, "loss_evidence", check_bool("loss_evidence", self.loss_evidence, ScenarioError)
        )


# A factory's parameters and numpy docstring: alike in shape to other functions' only.
def closed_loop(
    seed: int = 0,
    n_uavs: int = 3,
    launch_interval: int = 4,
    loss_evidence: bool = True,
) -> ClosedLoopScenario:
    """The closed-loop mission (module doc): a wall with two gates, one of them uncertain.

    Parameters
    ----------
    seed : int or numpy.random.Generator
        Seed of the wall's uniform P(S) draws (the gates are fixed).
    n_uavs : int
        Default team size (3).
    launch_interval : int
        Steps between take-offs [steps] (UAV i takes off at step ``i * launch_interval``);
        the default of the simulation option of that name.
    loss_evidence : bool
        Whether a loss is fused into the belief (Eq. 1); the default of that option.

    Examples
    --------
    >>> sc = closed_loop()
    >>> sc.name, sc.origin, sc.target, sc.n_uavs, sc.launch_interval, sc.loss_evidence
    ('closed-loop', (15, 15), (0, 0), 3, 4, True)
    >>> float(sc.risk.p_kill[sc.grid.index(8, 13)])
    0.4
    """
    n_uavs = check_count("n_uavs", n_uavs, 1, hint="give the team size", error=ScenarioError)
    rng = scenario_rng(seed)
    rows, cols = CLOSED_LOOP_SHAPE
    grid = SquareGrid(rows, cols, connectivity=8)
    p = np.zeros((rows, cols))
    p[list(_WALL_ROWS)] = rng.uniform(*_WALL_P, size=(len(_WALL_ROWS), cols))
    (gr, gc), g_prior = UNCERTAIN_THREAT
    for r, c in GATE_A:
        p[r, c] = 0.0
    p[gr, gc] = g_prior
    for r, c in GATE_B:
        p[r, c] = _GATE_B_P
    risk = RiskMap.from_kill_probability(grid, p.reshape(-1), "latent")
    return ClosedLoopScenario(
        grid,
        risk,
        (rows - 1, cols - 1),
        (0, 0),
        n_uavs=n_uavs,
        time_limit=4 * rows,
        name="closed-loop",
        launch_interval=launch_interval,
        loss_evidence=loss_evidence,
    )
