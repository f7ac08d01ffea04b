"""What a :class:`~uavthreat_env.sim.BatchSim` is built from: its options resolved against the
scenario (:func:`resolve_options`) and the per-map tables its kernels read (:func:`map_tables`).

Both run once, when the simulator is made; the options are validated by
:class:`~uavthreat_env.config.SimConfig`, and what depends on the scenario (default team size,
time limit, threat speed, the closed-loop options, ``k <= n_uavs``, the initial heading) is
resolved here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .config import SimConfig
from .errors import SimError
from .kernels import decode_neighbors, encode_neighbors, encode_region_neighbors
from .kinematics import check_initial_heading
from .rewards import progress_potential
from .risk import RiskMap
from .scenario import Scenario
from .sim_state import MapTables
from .validation import check_probability

__all__ = [
    "SimOptions",
    "resolve_scenario",
    "resolve_options",
    "check_flag",
    "map_tables",
    "motion_tables",
]


def resolve_scenario(scenario: Scenario | str, **kwargs: Any) -> Scenario:
    """A :class:`Scenario`, or the registered scenario of that name (``uavthreat_env.scenarios``)."""
    if isinstance(scenario, Scenario):
        if kwargs:
            raise SimError(f"scenario parameters {sorted(kwargs)} apply to named scenarios only.")
        return scenario
    if isinstance(scenario, str):
        from .scenarios import make_scenario  # lazy: the registry imports more than the core

        return make_scenario(scenario, **kwargs)
    raise SimError(
        f"scenario={scenario!r} is not a Scenario or a registered scenario name: "
        "give a Scenario object or a name such as 'paper', 'random-areas' or 'tiny'."
    )


def check_flag(name: str, value: object) -> bool:
    """A bool option; ``"no"``, 0 or None would otherwise be read as true or false silently."""
    if not isinstance(value, (bool, np.bool_)):
        raise SimError(f"{name}={value!r} is not a bool: give True or False.")
    return bool(value)


@dataclass(frozen=True)
class SimOptions:
    """The options of one simulator resolved against its scenario: the config's where it sets
    them, else the scenario's (:class:`BatchSim` holds them as attributes of the same names)."""

    kinematics: str  # "free" or "turn-limited"
    turn_limited: bool
    initial_heading: int  # direction index at reset
    n_uavs: int  # m
    max_cycles: int  # time limit [steps]
    threat_speed: float  # probability that a present threat moves per step
    report_every: int | None  # steps between map reports [steps]
    report_p_detect: float
    report_p_false_alarm: float
    launch_interval: int  # steps between take-offs [steps]
    loss_evidence: bool  # losses fused into the belief (Eq. 1)
    sensor_radius: int  # grid distance every active UAV senses after a step [cells]; 0: off
    sensor_p_detect: float  # P(D|E) of one sensor reading
    sensor_p_false_alarm: float  # P(D|~E) of one sensor reading
    reward_mode: str  # one of config.REWARD_MODES
    k: int  # the k of at_least_k [UAVs]
    reward_weights: dict[str, float]  # weight of each of config.REWARD_TERMS
    step_cost: float  # [reward per step flown]
    gamma: float  # discount of the progress potential
    shaped: bool  # the progress or exposure term is on
    potential: NDArray[np.float64] | None  # (n,) Phi of the progress term, None when off


def resolve_options(cfg: SimConfig, sc: Scenario) -> SimOptions:
    """The options of ``cfg`` resolved against the scenario ``sc`` (:class:`SimOptions`)."""
    turn_limited = cfg.kinematics == "turn-limited"
    heading = check_initial_heading(sc.grid, cfg.initial_heading, sc.origin_cell, sc.target_cell)
    n_uavs = sc.n_uavs if cfg.n_uavs is None else cfg.n_uavs
    if cfg.max_cycles is not None:
        max_cycles = cfg.max_cycles
    elif sc.time_limit is not None:
        max_cycles = sc.time_limit
    else:
        max_cycles = 4 * (sc.grid.rows + sc.grid.cols)
    threat_speed = check_probability(
        "threat_speed",
        sc.threat_speed if cfg.threat_speed is None else cfg.threat_speed,
        "give the probability in [0, 1] that a threat moves per step",
        error=SimError,
    )
    # the closed-loop options: the config's, else the scenario's (ClosedLoopScenario)
    launch_interval = (
        int(getattr(sc, "launch_interval", 0))
        if cfg.launch_interval is None
        else cfg.launch_interval
    )
    loss_evidence = (
        bool(getattr(sc, "loss_evidence", False))
        if cfg.loss_evidence is None
        else cfg.loss_evidence
    )
    if cfg.reward == "at_least_k" and cfg.k > n_uavs:
        raise SimError(f"k={cfg.k} exceeds n_uavs={n_uavs}: at_least_k needs k <= n_uavs.")
    for e, ev in enumerate(sc.events):
        if ev.cell is not None and ev.uav >= n_uavs:
            raise SimError(
                f"scenario.events[{e}] is triggered by UAV {ev.uav}, but n_uavs={n_uavs}: "
                "give more UAVs or an event for an existing UAV."
            )
    potential = None
    if cfg.reward_weights["progress"] > 0.0:
        potential = progress_potential(sc, cfg.progress_potential, cfg.reward_weights["progress"])
    return SimOptions(
        kinematics=cfg.kinematics,
        turn_limited=turn_limited,
        initial_heading=heading,
        n_uavs=n_uavs,
        max_cycles=max_cycles,
        threat_speed=threat_speed,
        report_every=cfg.report_every,
        report_p_detect=cfg.report_p_detect,
        report_p_false_alarm=cfg.report_p_false_alarm,
        launch_interval=launch_interval,
        loss_evidence=loss_evidence,
        sensor_radius=cfg.sensor_radius,
        sensor_p_detect=cfg.sensor_p_detect,
        sensor_p_false_alarm=cfg.sensor_p_false_alarm,
        reward_mode=cfg.reward,
        k=cfg.k,
        reward_weights=dict(cfg.reward_weights),
        step_cost=cfg.reward_weights["step_cost"],
        gamma=cfg.gamma,
        shaped=cfg.shaped,
        potential=potential,
    )


def _map_rows(rows: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """A read-only C-contiguous (K, n) float64 table of per-map rows: a view of the one row
    when K = 1 (the kernels only read it, and a copy would double the map's memory)."""
    if len(rows) == 1:
        out = np.ascontiguousarray(rows[0], dtype=np.float64)[None, :]
    else:
        out = np.stack(rows).astype(np.float64, copy=False)
    out = out.view()  # never flip the flags of the RiskMap's own array
    out.setflags(write=False)  # one numba signature: the kernels get read-only maps always
    return out


def map_tables(
    sc: Scenario,
    maps: list[RiskMap],
    copy_bytes: int,
    region: NDArray[np.int64] | None = None,
) -> tuple[MapTables, NDArray[np.float64]]:
    """The kernels' :class:`MapTables` of ``sc`` and its ``maps`` (the prior, then each event's),
    and the (K, n) read-only belief P(S) table (Eq. 2) of the maps.

    The probability and exposure tables are read-only views of the RiskMaps' own arrays when
    there is one map (no copy: on a 2000 x 2000 map each is 32 MB) and stacks of them with
    events; if the four probability tables take at most ``copy_bytes``, they are copied into
    one writable (4, K, n) block instead (and the exposure table copied), the kernels'
    fastest form. P(S) and the exposure are the RiskMaps' cached ``p_kill`` and ``exposure``
    (identical to clipping Eq. 2 here, and shared with the planners and monte_carlo's checks).

    ``region`` (sorted unique flat ids), when given, restricts every table to those cells,
    renumbered ``0..n-1`` in that order: the values are the same arrays' entries (bit for bit),
    the neighbour code is :func:`~uavthreat_env.kernels.encode_region_neighbors`, and patrol
    route cells and event trigger cells outside the region become -1 (never entered there).
    """

    def per_cell(a: NDArray[np.float64]) -> NDArray[np.float64]:
        return a if region is None else a[region]

    fields = [
        _map_rows([per_cell(getattr(mp, f)) for mp in maps])
        for f in (
            "p_occupied",
            "p_detect_given_threat",
            "p_detect_given_clear",
            "p_kill_given_detect",
        )
    ]  # 4 x (K, n) read-only views (K = 1) or stacks
    ps_table = _map_rows([per_cell(mp.p_kill) for mp in maps])
    expo = _map_rows([per_cell(mp.exposure) for mp in maps])
    if 4 * fields[0].nbytes <= copy_bytes:
        fields = list(np.stack(fields))
        expo = expo.copy()

    def region_ids(c: NDArray[np.int64]) -> NDArray[np.int64]:
        """Flat ids as region ids (-1 outside the region; -1 stays -1)."""
        if region is None or region.size == 0:
            return c
        pos = np.minimum(np.searchsorted(region, c), region.size - 1)
        return np.where((c >= 0) & (region[pos] == c), pos, -1)

    events = sc.events
    ev = np.array(
        [
            [-1 if e.step is None else e.step for e in events],
            [e.uav for e in events],
            [-1 if e.cell is None else e.cell for e in events],
        ],
        dtype=np.int64,
    ).reshape(3, len(events))  # (step, uav, cell) per event
    routes = sc.patrols
    patrol_routes = np.zeros((len(routes), max((len(r) for r in routes), default=1)), np.int64)
    for p, r in enumerate(routes):
        patrol_routes[p, : len(r)] = region_ids(np.asarray(r, dtype=np.int64))
    # the compact neighbour table: 4 bytes per cell (kernels.encode_neighbors)
    if region is None:
        nb_code, nb_delta = encode_neighbors(sc.grid)
    else:
        nb_code, nb_delta = encode_region_neighbors(sc.grid, region)
    tables = MapTables(
        *fields,
        exposure=expo,
        nb_code=nb_code,
        nb_delta=nb_delta,
        patrol_routes=patrol_routes,
        patrol_len=np.array([len(r) for r in routes], dtype=np.int64),
        ev_step=ev[0],
        ev_uav=ev[1],
        ev_cell=np.ascontiguousarray(region_ids(ev[2])),
    )
    return tables, ps_table


def motion_tables(
    nb_code: NDArray[np.int32], nb_delta: NDArray[np.int64], threat_speed: float
) -> tuple[NDArray[np.int32], NDArray[np.int32]]:
    """(n, D) valid neighbours first (-1 padded) and (n,) degrees, for moving threats only
    (:func:`~uavthreat_env.threats.move_threats`); empty tables when threats are static."""
    if threat_speed <= 0.0:
        return np.full((1, 1), -1, dtype=np.int32), np.zeros(1, dtype=np.int32)
    nb = decode_neighbors(nb_code, nb_delta, np.arange(nb_code.shape[0]))
    order = np.argsort(nb < 0, axis=1, kind="stable")  # valid ones first, in direction order
    valid = np.ascontiguousarray(np.take_along_axis(nb, order, axis=1), dtype=np.int32)
    return valid, (nb >= 0).sum(axis=1).astype(np.int32)
