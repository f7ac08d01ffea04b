"""Frozen, versioned benchmark suites: :class:`Task`, :class:`Suite`, :data:`SUITES`.

A task is a scenario generator with its parameters, the team (size m, reward, k), the options
of the simulation, disjoint **train** and **test** map seeds (plus validation seeds for the
learning curves, disjoint from both), a training budget [UAV-steps] and the evaluation episodes
per test map. A task carries the checksum of its generated test maps (:func:`maps_checksum`:
sha256 of the arrays of every test scenario); :func:`verify_suite` recomputes it before a
benchmark and refuses, naming the task, the suite and its version, maps that differ: a change
of a generator that alters the maps needs a new suite version, with the new checksums printed
by :func:`suite_checksums` (``uavthreat benchmark-rl --suite NAME --print-checksums``).

``tiny`` has no seed (one 5x7 map): train and test fly the same map and only the episode seeds
(the threat draws) are held out; every other task draws its maps from seeds.

The success of a task is P(at least k of m arrive), k = 1 unless the reward is ``at_least_k``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavthreat_env.scenario import Scenario
from uavthreat_env.sim import resolve_scenario
from uavthreat_env.validation import check_choice

__all__ = [
    "Task",
    "Suite",
    "SUITES",
    "SuiteChecksumError",
    "get_suite",
    "test_maps",
    "scenario_digest",
    "maps_checksum",
    "verify_suite",
    "suite_checksums",
    "EPISODE_SEED_BASE",
    "TIERS",
    "V2_BUDGETS",
    "V2_TEST_MAPS",
    "V2_TEST_EPISODES",
    "episode_half_width",
]

#: Root of the episode seeds of the test episodes: test map i is flown with
#: ``evaluate_policy(..., seed=EPISODE_SEED_BASE + i)`` by every agent (the same episodes).
EPISODE_SEED_BASE = 7_000_000


#: The tiers of a suite from v2, in order of difficulty.
TIERS = ("easy", "medium", "hard")


def episode_half_width(episodes: int, p: float = 0.5, z: float = 1.959964) -> float:
    """The 95 % half-width ``z sqrt(p (1 - p) / n)`` of P(>= k) from the noise of ``episodes``
    test episodes (the worst case p = 0.5 by default; equal episodes per fixed test map make
    the stratified variance at most this)."""
    return z * (p * (1.0 - p) / episodes) ** 0.5


class SuiteChecksumError(ValueError):
    """The generated test maps of a task differ from those the suite froze."""


@dataclass(frozen=True)
class Task:
    """One task of a suite (module doc).

    ``train_seeds``, ``val_seeds`` and ``test_seeds`` are map-seed ranges ``(lo, hi)`` of the
    generator's ``seed`` parameter; None for a generator without one (the fixed map).
    ``sim`` holds further :class:`~uavthreat_env.config.SimConfig` fields (kinematics,
    threat speed, reports). ``budget`` is the training budget [UAV-steps];
    ``episodes_per_map`` the test episodes flown on each test map. ``tier`` (``easy``,
    ``medium``, ``hard``; empty before v2) and ``val_episodes_per_map`` (the episodes per
    validation map of each point of a learning curve; None before v2) are part of the
    definition only when set, so the tasks of the suites before them keep their fingerprints.
    """

    name: str
    scenario: str
    scenario_kwargs: dict[str, Any] = field(default_factory=dict)
    n_uavs: int = 1
    reward: str = "individual"
    k: int = 1
    sim: dict[str, Any] = field(default_factory=dict)
    train_seeds: tuple[int, int] | None = None
    val_seeds: tuple[int, int] | None = None
    test_seeds: tuple[int, int] | None = None
    episodes_per_map: int = 10
    budget: int = 20_000
    checksum: str = ""
    description: str = ""
    tier: str = ""
    val_episodes_per_map: int | None = None

    def __post_init__(self) -> None:
        if self.tier not in ("",) + TIERS:
            raise ValueError(f"task {self.name!r}: tier {self.tier!r} is not one of {TIERS}.")
        ranges = [r for r in (self.train_seeds, self.val_seeds, self.test_seeds) if r]
        if ranges and len(ranges) != 3:
            raise ValueError(
                f"task {self.name!r}: give train_seeds, val_seeds and test_seeds, or none."
            )
        for i, a in enumerate(ranges):
            for b in ranges[i + 1 :]:
                if a[0] < b[1] and b[0] < a[1]:
                    raise ValueError(f"task {self.name!r}: seed ranges {a} and {b} overlap.")

    @property
    def success_k(self) -> int:
        """The k of the task's success P(>= k)."""
        return self.k if self.reward == "at_least_k" else 1

    def sim_options(self) -> dict[str, Any]:
        """The SimConfig fields of the task (team, reward, further options)."""
        return {"n_uavs": self.n_uavs, "reward": self.reward, "k": self.k, **self.sim}

    def test_map_seeds(self) -> list[int | None]:
        """The map seed of every test map (``[None]``: the fixed map)."""
        if self.test_seeds is None:
            return [None]
        return list(range(*self.test_seeds))

    def val_map_seeds(self) -> list[int | None]:
        """The map seed of every validation map (``[None]``: the fixed map)."""
        if self.val_seeds is None:
            return [None]
        return list(range(*self.val_seeds))

    @property
    def test_episodes(self) -> int:
        """Test episodes of one evaluation: maps x episodes per map."""
        return len(self.test_map_seeds()) * self.episodes_per_map

    @property
    def team(self) -> bool:
        """Whether the task flies a team (m > 1)."""
        return self.n_uavs > 1

    def fingerprint(self) -> str:
        """sha256 of the task's definition (all but its description): a run of another
        definition (another budget, other episodes) is not a run of this task."""
        d = {k: v for k, v in self.to_dict().items() if k != "description"}
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "scenario": self.scenario,
            "scenario_kwargs": dict(self.scenario_kwargs),
            "n_uavs": self.n_uavs,
            "reward": self.reward,
            "k": self.k,
            "sim": dict(self.sim),
            "train_seeds": list(self.train_seeds) if self.train_seeds else None,
            "val_seeds": list(self.val_seeds) if self.val_seeds else None,
            "test_seeds": list(self.test_seeds) if self.test_seeds else None,
            "episodes_per_map": self.episodes_per_map,
            "budget": self.budget,
            "checksum": self.checksum,
            "description": self.description,
            # the fields that came with v2, only where set (module doc of Task)
            **({"tier": self.tier} if self.tier else {}),
            **(
                {"val_episodes_per_map": self.val_episodes_per_map}
                if self.val_episodes_per_map is not None
                else {}
            ),
        }


@dataclass(frozen=True)
class Suite:
    """A named, versioned set of tasks.

    ``batched_evaluation``: agents with a batch policy (``act_batch``) fly the test and
    validation episodes on the batched simulator
    (:func:`uavthreat_env.batch_evaluation.evaluate_policy_batched`), the others episode by
    episode (from v2; before it every agent flies episode by episode, as when the suite was
    frozen). ``configs``: the name of the suite's pinned agent configs
    (``uavthreat/rlbench/configs/NAME``, :mod:`uavthreat.rlbench.pinned`); None: the built-in
    recipes of :mod:`uavthreat.rlbench.recipes`.
    """

    name: str
    version: int
    tasks: tuple[Task, ...]
    description: str = ""
    batched_evaluation: bool = False
    configs: str | None = None

    def tier_tasks(self, tier: str) -> list[Task]:
        """The tasks of ``tier``, in order."""
        return [t for t in self.tasks if t.tier == tier]

    def task(self, name: str) -> Task:
        for t in self.tasks:
            if t.name == name:
                return t
        raise ValueError(
            f"task {name!r} is not in suite {self.name!r}: it has {[t.name for t in self.tasks]}."
        )


# Held-out map seeds lie far from the training range, as in the RL baselines of bench_rl.py.
_TRAIN = (0, 100_000)
_VAL = (500_000, 500_010)
_TEST_FROM = 1_000_000  # test map i has seed _TEST_FROM + i


#: The test maps the tasks fly, by name: scenario, its parameters, the number of held-out test
#: maps (None: the one fixed map, no seeds) and the frozen checksum of those maps
#: (:func:`maps_checksum`); tasks that fly the same maps share it.
_MAPS: dict[str, tuple[str, dict[str, Any], int | None, str]] = {
    "tiny": ("tiny", {}, None, "160c6478345251f38dddf8b63bfc802f61dc95c8041e673e3a67dad448724cca"),
    "paper": ("paper", {}, 10, "70a1e1783f90179dad41337d3719ec7a67c0da0db96104c2715b6b6800baf358"),
    "paper-dynamic": (
        "paper-dynamic",
        {},
        10,
        "9679c5307f2063c4c9ad8a19f2501263b46b287e2fa7d6799439a58679c47c14",
    ),
    "closed-loop": (
        "closed-loop",
        {},
        10,
        "2078229d3004697e5b90b959d00cd854a71fe657c47774e3288aeb5076aa1628",
    ),
    "random-8x8": (
        "random-areas",
        {"rows": 8, "cols": 8, "k": 3},
        4,
        "35174b8c56d5cea5a7e5b09d8b7e1264a554e3af84c33e7381e1c352c7f635ad",
    ),
    "random-15x15": (
        "random-areas",
        {"rows": 15, "cols": 15},
        20,
        "0b63c4cb24fb76f7aeb012a5175f524d155255d1cf183722c97ebda072561d75",
    ),
    "random-30x30": (
        "random-areas",
        {"rows": 30, "cols": 30},
        20,
        "6c8c2eacb0d1215f1f9b321f6461000e03e059d6b7f7f6e5abbfc2da5d578a56",
    ),
}

#: A team of three that succeeds when at least two arrive.
_TWO_OF_THREE = {"n_uavs": 3, "reward": "at_least_k", "k": 2}

# The tasks of each suite, in order, one per row: name, test maps (_MAPS), team (default: one
# UAV, reward individual), further simulation options, episodes per test map; then the
# description.
# fmt: off
_SMOKE_ROWS = (
    ("tiny",             "tiny",          {},            {},                    20,
     "the 5x7 test map, 1 UAV"),
    ("random-8x8",       "random-8x8",    {},            {"max_cycles": 32},    5,
     "held-out 8x8 random-areas maps, 1 UAV"),
)
_V1_ROWS = (
    ("tiny",             "tiny",          {},            {},                    40,
     "the 5x7 test map, 1 UAV"),
    ("paper-1uav",       "paper",         {},            {"max_cycles": 120},   4,
     "the §8 map (its areas, held-out draws of P(S)), 1 UAV"),
    ("random15-1uav",    "random-15x15",  {},            {"max_cycles": 60},    2,
     "held-out 15x15 random-areas maps, 1 UAV"),
    ("random30-1uav",    "random-30x30",  {},            {"max_cycles": 120},   2,
     "held-out 30x30 random-areas maps, 1 UAV"),
    ("random30-3uav-k2", "random-30x30",  _TWO_OF_THREE, {"max_cycles": 120},   2,
     "held-out 30x30 maps, 3 UAVs, success: at least 2 arrive (at_least_k)"),
    ("paper-dynamic",    "paper-dynamic", {},            {"max_cycles": 120},   4,
     "the §8 map with a map change reported in flight (Figures 6.7, 6.8), 1 UAV"),
    ("moving-reports",   "random-15x15",  {},
     {"threat_speed": 0.2, "report_every": 5, "max_cycles": 60},                2,
     "15x15 maps, threats move (speed 0.2), a map report every 5 steps, 1 UAV"),
    ("turn-limited",     "random-15x15",  {},
     {"kinematics": "turn-limited", "max_cycles": 60},                          2,
     "15x15 maps, turn-limited kinematics (45 degrees per move), 1 UAV"),
    ("closed-loop",      "closed-loop",   _TWO_OF_THREE, {},                    6,
     "the closed-loop mission (staggered launch, a loss is evidence), 3 UAVs, "
     "success: at least 2 arrive (at_least_k)"),
)
# fmt: on


def _task(
    name: str,
    maps: tuple[str, dict[str, Any], int | None, str],
    team: dict[str, Any],
    sim: dict[str, Any],
    **fields: Any,
) -> Task:
    """The task ``name`` of a suite's row: it flies ``maps`` (an entry of ``_MAPS`` or
    ``_MAPS_V2``, which gives its seeds and checksum) with ``team`` and ``sim``; ``fields``:
    the further :class:`Task` fields that the suite sets (budget, episodes, ...)."""
    # Every suite builds its tasks here: tests/uavthreat/rlbench pin v1's fingerprints and every
    # task's test-map checksum, so a change here that moves a frozen suite fails them.
    scenario, params, n_test, checksum = maps
    seeds = (None,) * 3 if n_test is None else (_TRAIN, _VAL, (_TEST_FROM, _TEST_FROM + n_test))
    return Task(
        name,
        scenario,
        dict(params),
        **team,
        sim=dict(sim),
        train_seeds=seeds[0],
        val_seeds=seeds[1],
        test_seeds=seeds[2],
        checksum=checksum,
        **fields,
    )


def _tasks(rows: tuple[tuple[Any, ...], ...], budget: int) -> tuple[Task, ...]:
    """The tasks of a suite's rows (above), each trained for ``budget`` UAV-steps."""
    return tuple(
        _task(
            name,
            _MAPS[maps],
            team,
            sim,
            episodes_per_map=episodes_per_map,
            budget=budget,
            description=description,
        )
        for name, maps, team, sim, episodes_per_map, description in rows
    )


_SMOKE = _tasks(_SMOKE_ROWS, budget=1_024)
_V1 = _tasks(_V1_ROWS, budget=10_000)

#: v2: at least 200 held-out maps per task that draws maps, and 9,800 test episodes per task
#: (200 x 49, or the one ``tiny`` map x 9,800), so the 95 % half-width of P(>= k) from episode
#: noise is at most 1.96 sqrt(0.25 / 9800) = 0.0099 (:func:`episode_half_width`).
V2_TEST_MAPS = 200
V2_TEST_EPISODES = 9_800
#: v2 budgets [agent-steps] by tier, as RL benchmarks give them.
V2_BUDGETS = {"easy": 1_000_000, "medium": 2_000_000, "hard": 5_000_000}
#: The maps of v2: those of v1 with 200 test maps (the same seeds from _TEST_FROM, more of
#: them), with their frozen checksums (``--print-checksums``).
_MAPS_V2: dict[str, tuple[str, dict[str, Any], int | None, str]] = {
    "tiny": _MAPS["tiny"],
    "paper": (
        "paper",
        {},
        V2_TEST_MAPS,
        "40566b98d34a0b8fc3029538f3fce98e9f6fc42ff1eed362a05c4849efd87e13",
    ),
    "paper-dynamic": (
        "paper-dynamic",
        {},
        V2_TEST_MAPS,
        "622244ad8dca5676c71367143bc7e5c9898e641c6237d85c4896f8d403400204",
    ),
    "closed-loop": (
        "closed-loop",
        {},
        V2_TEST_MAPS,
        "1856f6127819a9d335cdcf852cc018b851947c328a2424d081e2eac0d5174766",
    ),
    "random-15x15": (
        "random-areas",
        {"rows": 15, "cols": 15},
        V2_TEST_MAPS,
        "8951543c6b2ed96e87ffd8ee08db344cb964bc1784fdcee7acbe55b91a9260b0",
    ),
    "random-30x30": (
        "random-areas",
        {"rows": 30, "cols": 30},
        V2_TEST_MAPS,
        "5131b2c961774b14279d8cf3e3cae1ebcab82fc9c878a62cfbafe0e30934c078",
    ),
    # 12 areas on 15x15: routes must cross uncertain cells, where readings can find gaps
    "random-15x15-k12": (
        "random-areas",
        {"rows": 15, "cols": 15, "k": 12},
        V2_TEST_MAPS,
        "e0882afc5bcf4fa0a6b674f6467c2e69f71b9a8f3ca35a37ce885ced371590a6",
    ),
}
#: The UAVs' own sensor of ``partial-sensing``: reach 2 cells, P(D|E) = 0.7, P(D|~E) = 0.3.
_SENSOR = {"sensor_radius": 2, "sensor_p_detect": 0.7, "sensor_p_false_alarm": 0.3}
#: A team of three on 15x15 maps: MAPPO's state critic over 30x30 maps trains at 2.8k
#: agent-steps/s (measured), too slow for a leaderboard of 3 hours.
# fmt: off
_V2_ROWS = (
    ("easy",   "tiny",             "tiny",          {},            {},
     "the 5x7 test map, 1 UAV"),
    ("easy",   "paper-1uav",       "paper",         {},            {"max_cycles": 120},
     "the §8 map (its areas, held-out draws of P(S)), 1 UAV"),
    ("easy",   "random15-1uav",    "random-15x15",  {},            {"max_cycles": 60},
     "held-out 15x15 random-areas maps, 1 UAV"),
    ("medium", "random30-1uav",    "random-30x30",  {},            {"max_cycles": 120},
     "held-out 30x30 random-areas maps, 1 UAV"),
    ("medium", "turn-limited",     "random-15x15",  {},
     {"kinematics": "turn-limited", "max_cycles": 60},
     "15x15 maps, turn-limited kinematics (45 degrees per move), 1 UAV"),
    ("medium", "random15-3uav-k2", "random-15x15",  _TWO_OF_THREE, {"max_cycles": 60},
     "held-out 15x15 maps, 3 UAVs, success: at least 2 arrive (at_least_k)"),
    ("hard",   "paper-dynamic",    "paper-dynamic", {},            {"max_cycles": 120},
     "the §8 map with a map change reported in flight (Figures 6.7, 6.8), 1 UAV"),
    ("hard",   "moving-reports",   "random-15x15",  {},
     {"threat_speed": 0.2, "report_every": 5, "max_cycles": 60},
     "15x15 maps, threats move (speed 0.2), a map report every 5 steps, 1 UAV"),
    ("hard",   "closed-loop",      "closed-loop",   _TWO_OF_THREE, {},
     "the closed-loop mission (staggered launch, a loss is evidence), 3 UAVs, "
     "success: at least 2 arrive (at_least_k)"),
    ("hard",   "partial-sensing",  "random-15x15-k12", _TWO_OF_THREE, {**_SENSOR, "max_cycles": 60},
     "15x15 maps of 12 areas, each UAV senses the cells within 2 moves (P(D|E) 0.7, P(D|~E) "
     "0.3) into the team's belief (Eq. 1), 3 UAVs, success: at least 2 arrive (at_least_k)"),
    ("hard",   "moving-sparse",    "random-15x15",  {},
     {"threat_speed": 0.5, "report_every": 15, "max_cycles": 60},
     "15x15 maps, threats move (speed 0.5), a map report every 15 steps only, 1 UAV"),
)
# fmt: on
def _v2_tasks() -> tuple[Task, ...]:
    """The tasks of v2 (_V2_ROWS): each tier's budget, 9,800 test episodes, 10 validation
    episodes on each of the 10 validation maps per point of a learning curve."""
    return tuple(
        _task(
            name,
            _MAPS_V2[maps],
            team,
            sim,
            # the 9,800 test episodes spread over the test maps ([2]; None: the one fixed map)
            episodes_per_map=V2_TEST_EPISODES // (_MAPS_V2[maps][2] or 1),
            budget=V2_BUDGETS[tier],
            description=description,
            tier=tier,
            val_episodes_per_map=10,
        )
        for tier, name, maps, team, sim, description in _V2_ROWS
    )


_V2 = _v2_tasks()

#: The suites by name.
SUITES: dict[str, Suite] = {
    "smoke": Suite("smoke", 1, _SMOKE, "two tiny tasks for tests (under 2 minutes)"),
    "v1": Suite("v1", 1, _V1, "the RL benchmark"),
    "v2": Suite(
        "v2",
        2,
        _V2,
        "the RL benchmark at RL budgets: three tiers, 9,800 test episodes per task, pinned "
        "agent configs",
        batched_evaluation=True,
        configs="v2",
    ),
}


def get_suite(name: str) -> Suite:
    """The suite ``name`` of :data:`SUITES`."""
    check_choice("suite", name, tuple(SUITES))
    return SUITES[name]


def test_maps(task: Task) -> list[tuple[int | None, Scenario]]:
    """``(map seed, scenario)`` of every test map of ``task``."""
    out = []
    for s in task.test_map_seeds():
        params = dict(task.scenario_kwargs)
        if s is not None:
            params["seed"] = s
        out.append((s, resolve_scenario(task.scenario, **params)))
    return out


def _risk_arrays(risk: Any) -> list[np.ndarray]:
    return [
        np.ascontiguousarray(getattr(risk, name), dtype=np.float64)
        for name in (
            "p_occupied",
            "p_detect_given_threat",
            "p_detect_given_clear",
            "p_kill_given_detect",
        )
    ]


def scenario_digest(scenario: Scenario) -> str:
    """sha256 of a scenario's generated arrays: grid, risk, endpoints, team, events, threats."""
    h = hashlib.sha256()
    meta = {
        "grid": scenario.grid.spec(),
        "origin": list(scenario.origin),
        "target": list(scenario.target),
        "n_uavs": scenario.n_uavs,
        "time_limit": scenario.time_limit,
        "threat_speed": float(scenario.threat_speed),
        "patrols": [list(map(int, p)) for p in scenario.patrols],
        "events": [[e.step, e.uav, e.cell] for e in scenario.events],
        # the plain fields of a Scenario subclass (e.g. a mission's launch options)
        "fields": {
            f.name: getattr(scenario, f.name)
            for f in dataclasses.fields(scenario)
            if isinstance(getattr(scenario, f.name), (bool, int, float, str, type(None)))
        },
    }
    h.update(json.dumps(meta, sort_keys=True).encode())
    arrays = _risk_arrays(scenario.risk)
    for e in scenario.events:
        arrays += _risk_arrays(e.risk)
    for a in arrays:
        h.update(a.tobytes())
    return h.hexdigest()


def maps_checksum(task: Task) -> str:
    """sha256 over the digests of every test map of ``task``, in order."""
    h = hashlib.sha256()
    for seed, sc in test_maps(task):
        h.update(f"{seed}:{scenario_digest(sc)};".encode())
    return h.hexdigest()


def suite_checksums(suite: str | Suite) -> dict[str, str]:
    """``{task: checksum}`` of the test maps as the generators make them now."""
    s = get_suite(suite) if isinstance(suite, str) else suite
    return {t.name: maps_checksum(t) for t in s.tasks}


def verify_suite(suite: Suite, tasks: list[str] | None = None) -> None:
    """Recompute the test-map checksums of ``suite`` (or of its ``tasks``) and compare them
    with the frozen ones; :class:`SuiteChecksumError` names the first task that differs."""
    for t in suite.tasks:
        if tasks is not None and t.name not in tasks:
            continue
        got = maps_checksum(t)
        if got != t.checksum:
            raise SuiteChecksumError(
                f"task {t.name!r} of suite {suite.name!r} version {suite.version}: the test maps "
                f"generated now have checksum {got[:16]}... but the suite froze "
                f"{(t.checksum or '(none)')[:16]}...: the generator of scenario {t.scenario!r} "
                "has changed; results would not be comparable. Restore the generator, or "
                "define a new suite version with the checksums of "
                f"'uavthreat benchmark-rl --suite {suite.name} --print-checksums'."
            )
