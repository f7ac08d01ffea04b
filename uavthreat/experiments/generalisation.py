"""Held-out map sets unlike the training maps, and a trained model flown on them.

The default random-map recipe of ``uavthreat train`` trains on ``random-areas`` maps of the
generator's defaults (30x30 square-8, k = 5 elliptic areas, P(S) uniform in [0, 0.9) per cell)
drawn from seeds 0:100000. :data:`MAP_SETS` are named test sets that vary one thing at a time
(the *axis*): the size (2x and 4x the side), the texture of the areas (one P(S) per area), the
density of the threat (``p_max``), the number of areas, impassable areas (walls, P(S) = 1,
never seen in training) and the grid kind (hex). ``in-distribution`` is the training
distribution itself, on held-out seeds, so each set is reported beside it.

Every set draws its maps from the seeds :data:`OOD_SEEDS` (3,000,000 and up: disjoint from the
default training range, from the default held-out evaluation maps 1,000,000:1,000,200 and from
the RL benchmark's seeds) and is frozen by the checksum of its generated maps
(:func:`map_set_checksum`, sha256 over :func:`uavthreat.rlbench.suites.scenario_digest` of every
map, as the benchmark suites do); :func:`verify_map_set` refuses maps that differ (a changed
generator needs a new set).

:func:`model_on_map_set` flies a model of ``uavthreat train`` on a set: the run's mission with the
set's generator parameters, its network rebuilt for the set's map size
(:func:`baselines.resize.resize_policy`; ``rounds`` chooses the value-iteration rounds K there),
one episode per map, with the same episode seeds for every policy;
:func:`reference_on_map_set` flies the Bellman-Ford reference on the same episodes.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from typing import Any

from uavthreat.rlbench.suites import scenario_digest
from uavthreat_env.evaluation import MissionReport
from uavthreat_env.scenario import Scenario
from uavthreat_env.sim import resolve_scenario

__all__ = [
    "OOD_SEEDS",
    "MapSet",
    "MAP_SETS",
    "MapSetChecksumError",
    "get_map_set",
    "map_set_maps",
    "map_set_checksum",
    "verify_map_set",
    "check_held_out",
    "eval_config",
    "observation_space_of",
    "model_for_maps",
    "model_on_map_set",
    "reference_on_map_set",
]

#: The map seeds of every set: disjoint from the default training seeds (0:100000), the default
#: held-out maps (1000000:1000200) and the RL benchmark's seeds.
OOD_SEEDS = (3_000_000, 3_000_200)


class MapSetChecksumError(ValueError):
    """The maps a set generates now differ from those it froze."""


@dataclass(frozen=True)
class MapSet:
    """A named held-out test set: ``scenario`` with ``scenario_kwargs`` on map seeds ``seeds``.

    ``axis`` says what differs from the training maps; ``checksum`` is the frozen
    :func:`map_set_checksum` of its maps.
    """

    name: str
    axis: str
    scenario_kwargs: dict[str, Any] = field(default_factory=dict)
    seeds: tuple[int, int] = OOD_SEEDS
    checksum: str = ""
    description: str = ""
    scenario: str = "random-areas"

    @property
    def n_maps(self) -> int:
        return self.seeds[1] - self.seeds[0]


# fmt: off
#: name -> (axis, generator parameters (over random-areas' defaults), maps, checksum, description)
# A table of map sets, one entry each: alike in shape by nature.
_SETS: dict[str, tuple[str, dict[str, Any], int, str, str]] = {
    "in-distribution": ("in-distribution", {}, 200,
        "961bed12d553f85ff80e304ca32171614c807ce1ddc86dc0255f3d72c208b992",
        "30x30, 5 areas, P(S) per cell in [0, 0.9): the training distribution"),
    "size-60": ("size", {"rows": 60, "cols": 60}, 200,
        "0ef2ec04a608e0f488402c803b5c5df0832ad5cfe1c8b0472be24349a2e97bea",
        "60x60 (2x the side): routes about twice as long"),
    "size-120": ("size", {"rows": 120, "cols": 120}, 100,
        "60d60150531d47bcf083b611f694b26fcc27a6f96bcdfb753ff716f513abfae4",
        "120x120 (4x the side): routes about four times as long"),
    "texture-area": ("texture", {"texture": "area"}, 200,
        "b7c56056a258ff2f514d6950b5f057d4f2c89bb2832657bff311573e234b5f86",
        "one P(S) per area (smooth areas) instead of one per cell"),
    "density-low": ("density", {"p_max": 0.3}, 200,
        "f84b4367dcfd8b9ab826567e2e56c0aedf06548b89922ea02a5f0a69041ffb7b",
        "P(S) in [0, 0.3): faint threats, crossing an area is often the best route"),
    "density-high": ("density", {"p_max": 1.0}, 200,
        "6e44a5104aed2a1cffe851bb14641f6599dd77b23703653940ab2b08ce3354e6",
        "P(S) in [0, 1): up to nearly certain death"),
    "areas-1": ("areas", {"k": 1}, 200,
        "1df8858660bbf8cd1ec9d5760dd5111df1570d6d83fe15e8bc7e5060414c3aae",
        "one area instead of five"),
    "areas-15": ("areas", {"k": 15}, 200,
        "1abf9118d366eb16423d46cc231f097418d3f2e21e4dfe0b14a16ccf45a7812b",
        "fifteen overlapping areas: a cluttered map"),
    "walls": ("walls", {"walls": True}, 200,
        "c3a5624a206d9b24c60f41116a83b33511ecbc5600ee22e9cf614e5f77202fe5",
        "impassable areas (P(S) = 1), never seen in training; a map may have no path"),
    "hex": ("grid", {"grid": "hex"}, 200,
        "3076cb582889f7b400ce01f9f7ad7526e91ab7d3d0a1d8d52dae514605b8a1b0",
        "hex grid, 6 moves (the training maps: square-8)"),
}
# fmt: on


def _sets() -> dict[str, MapSet]:
    out = {}
    for name, (axis, params, n, checksum, description) in _SETS.items():
        out[name] = MapSet(
            name,
            axis,
            dict(params),
            (OOD_SEEDS[0], OOD_SEEDS[0] + n),
            checksum,
            description,
        )
    return out


#: The held-out map sets by name (module doc).
MAP_SETS: dict[str, MapSet] = _sets()


def get_map_set(name: str) -> MapSet:
    """The set ``name`` of :data:`MAP_SETS` (``ValueError`` naming the sets otherwise)."""
    if name not in MAP_SETS:
        raise ValueError(f"map set {name!r} is unknown: use one of {sorted(MAP_SETS)}.")
    return MAP_SETS[name]


def map_set_maps(map_set: MapSet) -> list[tuple[int, Scenario]]:
    """``(map seed, scenario)`` of every map of the set, in order."""
    out = []
    for s in range(*map_set.seeds):
        out.append((s, resolve_scenario(map_set.scenario, **map_set.scenario_kwargs, seed=s)))
    return out


def map_set_checksum(map_set: MapSet) -> str:
    """sha256 over the :func:`~uavthreat.rlbench.suites.scenario_digest` of every map."""
    h = hashlib.sha256()
    for seed, sc in map_set_maps(map_set):
        h.update(f"{seed}:{scenario_digest(sc)};".encode())
    return h.hexdigest()


def verify_map_set(map_set: MapSet) -> None:
    """Recompute the set's checksum; :class:`MapSetChecksumError` if it differs from the frozen
    one (the generator changed: results would not be comparable)."""
    got = map_set_checksum(map_set)
    if got != map_set.checksum:
        raise MapSetChecksumError(
            f"map set {map_set.name!r}: its maps have checksum {got[:16]}... now, but the set "
            f"froze {(map_set.checksum or '(none)')[:16]}...: the generator of "
            f"{map_set.scenario!r} has changed. Restore it, or define a new set."
        )


def check_held_out(map_set: MapSet, config: Any) -> None:
    """``ValueError`` if the set's seeds overlap the run's training seeds (or its one map)."""
    lo, hi = map_set.seeds
    tr = getattr(config, "train_seeds", None)
    if tr is not None and lo < tr[1] and tr[0] < hi:
        raise ValueError(
            f"map set {map_set.name!r} (seeds {lo}:{hi}) overlaps the run's train_seeds "
            f"{tr[0]}:{tr[1]}: those maps were trained on."
        )
    fixed = dict(getattr(config, "scenario_kwargs", {}) or {}).get("seed")
    if tr is None and isinstance(fixed, int) and lo <= fixed < hi:
        raise ValueError(f"map set {map_set.name!r} contains the run's training map seed={fixed}.")


def eval_config(config: Any, scenario_kwargs: dict[str, Any], sim: dict[str, Any] | None = None):
    """The run's config with its generator parameters updated by ``scenario_kwargs`` and its
    simulation options by ``sim`` (validated as :class:`~uavthreat_env.config.SimConfig`
    validates them). The kinematics and the observation are the model's: a change is refused."""
    sim = dict(sim or {})
    for key in ("kinematics", "observation"):
        if key in sim and sim[key] != getattr(config.sim, key):
            raise ValueError(
                f"--sim {key}={sim[key]!r}: the model was trained with {key}="
                f"{getattr(config.sim, key)!r} and acts in it; evaluate with that {key}."
            )
    if "seed" in scenario_kwargs:
        raise ValueError(
            "--set seed=...: the held-out maps' seeds come from --eval-seeds (or the map set)."
        )
    params = {**dict(config.scenario_kwargs), **scenario_kwargs}
    new_sim = config.sim.replace(**sim) if sim else config.sim
    return dataclasses.replace(config, scenario_kwargs=params, sim=new_sim)


def observation_space_of(config: Any, scenario: Scenario):
    """The observation Box the evaluation env of ``config`` gives on ``scenario``."""
    from uavthreat_env.observations import observation_box

    sim = config.sim
    return observation_box(sim.observation, scenario.grid, sim.local_size, sim.kinematics)


def model_for_maps(model: Any, config: Any, scenario: Scenario, rounds: Any = None) -> Any:
    """``model`` able to fly ``scenario``'s maps (:func:`baselines.resize.resize_policy`): the
    network rebuilt for its size (a team network for its origin), ``rounds`` as there.
    ``ValueError`` when the model's actions are not the map's (hex: 6 moves, square-8: 8).
    ``model`` itself is left as it was trained (a shallow copy is rebuilt), so ``rounds="train"``
    and ``None`` on the next set mean the trained K and the map's default, not the last set's K."""
    import copy

    from baselines.resize import resize_policy
    from uavthreat_env.kinematics import TURN_ACTIONS

    n_act = (
        len(TURN_ACTIONS) if config.sim.kinematics == "turn-limited" else scenario.grid.max_degree
    )
    have = getattr(getattr(model, "action_space", None), "n", n_act)
    fx = getattr(getattr(model, "policy", None), "features_extractor", None)
    kind = _grid_kind(scenario.grid)
    # resize_policy and regrid_policy replace model.policy in place: on a copy, so that a run
    # of sets does not inherit one set's network (its size and K) in the next
    model = copy.copy(model)
    if have != n_act or getattr(fx, "grid_kind", "square8") != kind:
        if config.sim.observation != "grid" or not hasattr(model, "policy_kwargs"):
            raise ValueError(
                f"the model acts with {have} actions but these maps take {n_act} "
                f"({scenario.grid.kind} grid, {config.sim.kinematics} kinematics): a policy "
                "trained on square-8 maps cannot fly them (planner-vin with the q head can)."
            )
        from gymnasium import spaces

        from baselines.networks.grid_vin import regrid_policy

        space = observation_space_of(config, scenario)
        return regrid_policy(model, space, spaces.Discrete(n_act), kind)
    if config.sim.observation == "local" or not hasattr(model, "policy_kwargs"):
        return model
    space = observation_space_of(config, scenario)
    extra = None
    fx_cls = (model.policy_kwargs or {}).get("features_extractor_class")
    if fx_cls is not None and fx_cls.__name__ == "TeamPlannerVIN":
        extra = {"origin": tuple(int(x) for x in scenario.origin)}
    return resize_policy(model, space, rounds=rounds, extractor_kwargs=extra)


def _grid_kind(grid: Any) -> str:
    """``"hex"``, ``"square4"`` or ``"square8"`` of a grid."""
    if grid.kind == "hex":
        return "hex"
    return "square4" if grid.max_degree == 4 else "square8"


def _pairs(map_set: MapSet) -> list[tuple[int | None, int]]:
    return [(s, 1) for s in range(*map_set.seeds)]


def model_on_map_set(
    model: Any,
    config: Any,
    map_set: MapSet,
    deterministic: bool = True,
    rounds: Any = None,
    seed: int = 0,
) -> MissionReport:
    """The model flown on every map of ``map_set`` (one episode each; module doc)."""
    from baselines.agent_evaluation import evaluate_agent
    from baselines.agents import agent_policy

    check_held_out(map_set, config)
    cfg = eval_config(config, map_set.scenario_kwargs)
    first = resolve_scenario(cfg.scenario, **cfg.scenario_kwargs, seed=map_set.seeds[0])
    model = model_for_maps(model, cfg, first, rounds)
    policy = agent_policy(model, cfg, deterministic=deterministic, seed=seed)
    return evaluate_agent(policy, cfg, map_set.n_maps, seed, maps=_pairs(map_set))


def reference_on_map_set(config: Any, map_set: MapSet, seed: int = 0) -> MissionReport:
    """The Bellman-Ford reference on the episodes of :func:`model_on_map_set`."""
    from baselines.agent_evaluation import evaluate_agent
    from baselines.agents import reference_policy

    cfg = eval_config(config, map_set.scenario_kwargs)
    return evaluate_agent(
        reference_policy(), cfg, map_set.n_maps, seed, observation="grid", maps=_pairs(map_set)
    )
