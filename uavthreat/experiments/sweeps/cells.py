"""The cells of a sweep: one evaluation each, with a stable id and its own Monte Carlo seed.

:func:`expand_cells` lists the grid of a :class:`~uavthreat.experiments.sweeps.sweep_config.SweepConfig`;
:func:`run_cell` evaluates one cell with :func:`uavthreat.experiments.strategy_eval.evaluate_strategy` (the
evaluation ``uavthreat compare`` uses too) and returns its JSON-ready record.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import os
import socket
import time
from dataclasses import asdict, dataclass, field
from typing import Any

from uavthreat.experiments.strategy_eval import evaluate_strategy, shared_cells
from uavthreat.experiments.sweeps.sweep_config import SweepConfig, SweepConfigError
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import make_scenario

__all__ = [
    "SweepCell",
    "build_cell_scenario",
    "derive_seed",
    "expand_cells",
    "check_cell_scenarios",
    "record_problem",
    "run_cell",
    "worker_name",
]


@dataclass(frozen=True)
class SweepCell:
    """One evaluation of the grid: a map, a strategy, a team size, a mission and a budget.

    ``mc_seed`` is derived from the config's seed and the cell's map, model, m and episodes
    (not its strategy), so the strategies of one map share their Monte Carlo stream as in
    ``uavthreat compare``.
    """

    scenario: str
    map_seed: int | None
    params: tuple[tuple[str, Any], ...]
    strategy: str
    n_uavs: int
    k: int
    model: str
    episodes: int
    c: float
    mc_seed: int
    chunk_size: int
    index: int = field(default=0, compare=False)  # position in the grid (table order)

    def spec(self) -> dict[str, Any]:
        """The fields that define the result (JSON-ready, without ``index``)."""
        d = asdict(self)
        d.pop("index")
        d["params"] = {k: v for k, v in self.params}
        return d

    @property
    def cell_id(self) -> str:
        """A content hash of :meth:`spec`: the same cell has the same id in every run."""
        key = json.dumps(self.spec(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(key.encode()).hexdigest()[:16]

    @property
    def map_label(self) -> str:
        """``name`` or ``name:seed``, and the params when there are any."""
        label = self.scenario if self.map_seed is None else f"{self.scenario}:{self.map_seed}"
        if self.params:
            label += "(" + ",".join(f"{k}={v}" for k, v in self.params) + ")"
        return label


def derive_seed(*parts: Any) -> int:
    """A stable 63-bit seed from JSON-able ``parts`` (the same in every process and run)."""
    # A stable 63-bit seed from the cell's identity (sha256, not hash(): hash() is salted per process).
    key = json.dumps(parts, sort_keys=True, separators=(",", ":"), default=str)
    return int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little") >> 1


def expand_cells(config: SweepConfig) -> list[SweepCell]:
    """Every cell of the grid in table order; combinations with k > n_uavs are left out.

    Order: scenario entry, map seed, then model, m, k, episodes and strategy (the strategies
    of one map side by side).
    """
    cells = []
    for spec in config.scenarios:
        params_json = {k_: v for k_, v in spec.params}
        for map_seed in spec.seeds:
            for model, m, k, episodes, strategy in itertools.product(
                config.models, config.n_uavs, config.k, config.episodes, config.strategies
            ):
                if k > m:
                    continue
                mc_seed = derive_seed(
                    config.seed, spec.name, map_seed, params_json, model, m, episodes
                )
                cells.append(
                    SweepCell(
                        spec.name,
                        map_seed,
                        spec.params,
                        strategy,
                        m,
                        k,
                        model,
                        episodes,
                        config.c,
                        mc_seed,
                        config.chunk_size,
                        index=len(cells),
                    )
                )
    ids = [c.cell_id for c in cells]
    if len(set(ids)) != len(ids):
        raise SweepConfigError(
            "the config lists the same cell twice (a scenario entry repeated): remove the repeat."
        )
    return cells


def build_cell_scenario(cell: SweepCell) -> Scenario:
    """The cell's :class:`Scenario` (its factory with ``seed``, ``model`` and its params)."""
    if cell.scenario.endswith(".npz"):
        sc = make_scenario(cell.scenario)
        if sc.risk.model != cell.model:
            raise ValueError(
                f"scenario file {cell.scenario!r} has model {sc.risk.model!r}, not "
                f"{cell.model!r}: list only its model in 'models' for this file."
            )
        return sc
    kwargs = dict(cell.params)
    kwargs["model"] = cell.model
    if cell.map_seed is not None:
        kwargs["seed"] = cell.map_seed
    return make_scenario(cell.scenario, **kwargs)


def check_cell_scenarios(cells: list[SweepCell]) -> None:
    """Build the first map of every scenario entry, so that bad inputs fail before the sweep.

    A factory refusing a parameter value (``rows=-3``, an origin outside the grid), or a
    scenario file that is missing, does not load or has another risk model than the cell's,
    raises :class:`SweepConfigError` naming the scenario, instead of failing every cell after
    its retries. One map per (name, params, model): the others differ by seed only.
    """
    seen = set()
    for cell in cells:
        key = (cell.scenario, json.dumps(cell.spec()["params"], sort_keys=True), cell.model)
        if key in seen:
            continue
        seen.add(key)
        try:
            build_cell_scenario(cell)
        except ValueError as exc:
            what = "scenario file" if cell.scenario.endswith(".npz") else "scenario"
            raise SweepConfigError(
                f"the config's {what} {cell.map_label} cannot be built: {exc}"
            ) from None


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _report_problem(rep: Any, k: str, what: str, intervals: bool) -> str:
    if rep is None:
        return ""
    if not isinstance(rep, dict):
        return f"{what} is not an object"
    p = rep.get("p_at_least")
    if not isinstance(p, dict) or not _number(p.get(k)):
        return f"{what} has no p_at_least[{k!r}]"
    if not all(_number(rep.get(f)) for f in ("p_all", "p_none")):
        return f"{what} lacks p_all or p_none"
    if intervals:
        ci = rep.get("interval_95")
        pair = ci.get(k) if isinstance(ci, dict) else None
        if not (isinstance(pair, list) and len(pair) == 2 and all(map(_number, pair))):
            return f"{what} has no interval_95[{k!r}]"
    return ""


def record_problem(rec: dict[str, Any], cell: SweepCell) -> str:
    """Why the stored ``rec`` cannot be the finished record of ``cell`` ("" when it can).

    The cell's spec must match field by field (a record edited by hand, or of another version),
    and the result must have the shape :func:`run_cell` writes and the table reads.
    """
    spec = json.loads(json.dumps(cell.spec()))  # as stored: tuples became lists
    wrong = [key for key, value in spec.items() if rec.get(key) != value]
    if wrong:
        return f"its {', '.join(wrong[:4])} differ from the cell's"
    if rec.get("status") == "no-paths":
        return "" if isinstance(rec.get("note"), str) else "no 'note' saying why it has no paths"
    if not isinstance(rec.get("note", ""), str):
        return "its 'note' is not text"
    k = str(cell.k)
    return _report_problem(rec.get("exact"), k, "'exact'", False) or _report_problem(
        rec.get("monte_carlo"), k, "'monte_carlo'", True
    )


def run_cell(cell: SweepCell) -> dict[str, Any]:
    """Evaluate one cell: plan the team's paths, exact where it applies, then Monte Carlo.

    Returns a JSON-ready record: the cell's spec and id, ``status`` (``"ok"``, or
    ``"no-paths"`` when the strategy has no paths, e.g. too few disjoint routes: a result,
    not a failure), the exact and Monte Carlo evaluations and the wall time. The exact figure
    is omitted (``note`` says why) as :func:`uavthreat.experiments.strategy_eval.evaluate_strategy`
    decides: on a map that changes during the flight, or a team too large for it. Any other
    error propagates, so that the runner retries the cell and reports it.
    """
    t0 = time.perf_counter()
    sc = build_cell_scenario(cell)
    record: dict[str, Any] = {
        "cell_id": cell.cell_id,
        "index": cell.index,
        **cell.spec(),
        "status": "ok",
        "note": "",
        "exact": None,
        "monte_carlo": None,
    }
    result = evaluate_strategy(
        sc,
        cell.strategy,
        cell.n_uavs,
        cell.k,
        c=cell.c,
        episodes=cell.episodes,
        seed=cell.mc_seed,
        chunk_size=cell.chunk_size,
        progress=False,
    )
    if result.paths is None:
        record.update(status="no-paths", note=result.error)
        record.update(seconds=time.perf_counter() - t0, worker=worker_name())
        return record
    record["mean_moves"] = result.mean_moves
    record["shared_cells"] = shared_cells(result.paths)
    record["paths"] = [p.cells.tolist() for p in result.paths]
    record["note"] = result.note
    if result.exact is not None:
        record["exact"] = result.exact.to_dict()
    if result.monte_carlo is not None:
        record["monte_carlo"] = result.monte_carlo.to_dict()
    record.update(seconds=time.perf_counter() - t0, worker=worker_name())
    return record


def worker_name() -> str:
    """``host:pid`` of the process evaluating a cell (recorded, never in the table)."""
    return f"{socket.gethostname()}:{os.getpid()}"
