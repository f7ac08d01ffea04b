"""Demo step: the §8 dynamic examples (Figures 6.7 and 6.8) flown by the reference policy.

Each case builds the ``paper-dynamic`` scenario (:func:`uavthreat_env.scenarios.paper`)
with the paper's report cell, flies one episode of the PettingZoo environment with
:class:`baselines.ReferencePolicy` (Eq. 6, "the same weight as in the first example", with the
zero-risk ties broken by the same tiny per-move cost as the demo's Figure 6.5, so that the
dashed initial plan is the Figure 6.5 path, as in the paper) and draws, on the map after the
change, the initial plan dashed, the path actually flown solid,
the UAV's cell when the change was reported (a triangle) and the paper's report cell (a
diamond; see the scenario's docstring for why the two differ on our map).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path as FilePath

import numpy as np
from numpy.typing import NDArray

from baselines.reference import ReferencePolicy
from uavthreat.experiments.figures import plot_plan
from uavthreat.experiments.paper_demo.section import FIG65_TIE_BREAK_C, DemoSection
from uavthreat_env.envs.pettingzoo_env import parallel_env
from uavthreat_env.scenario import Scenario
from uavthreat_env.scenarios import REPORT_CELLS, paper_dynamic

__all__ = ["DynamicRun", "fly_dynamic", "dynamic_demo_step"]


@dataclass(frozen=True, eq=False)
class DynamicRun:
    """One flight of UAV 0 through a scenario with a map change.

    Attributes
    ----------
    initial : int array
        The plan at the start (flat cells, origin to target).
    flown : int array
        The cells UAV 0 was in, origin first (ends at the target if it arrived).
    report_step : int or None
        Step at which the change was reported (``info["report"]``), None if it never was.
    report_cell : int or None
        UAV 0's cell at that step.
    reached : bool
    remaining : int array
        What was left of UAV 0's plan when the episode ended (empty if it arrived).
    """

    initial: NDArray[np.int64]
    flown: NDArray[np.int64]
    report_step: int | None
    report_cell: int | None
    reached: bool
    remaining: NDArray[np.int64]


def fly_dynamic(
    scenario: Scenario, policy: ReferencePolicy | None = None, seed: int = 0
) -> DynamicRun:
    """Fly one episode of ``scenario`` with ``policy`` (default c = 0) and record UAV 0.

    The policy is bound to the episode's environment (:meth:`ReferencePolicy.bind`), so that
    it plans on the real map and belief.
    """
    env = parallel_env(scenario=scenario, observation="grid")
    policy = ReferencePolicy(c=0.0) if policy is None else policy
    policy.bind(env)
    obs, infos = env.reset(seed=seed)
    trail = [int(env.sim.position[0, 0])]
    report_step = report_cell = None
    t = 0
    while env.agents:
        flying = "uav_0" in env.agents
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        obs, _, _, _, infos = env.step(actions)
        t += 1
        if flying:
            trail.append(int(env.sim.position[0, 0]))
            if infos["uav_0"]["report"] and report_step is None:
                report_step, report_cell = t, trail[-1]
    reached = bool(env.sim.arrived[0, 0])
    remaining = np.zeros(0, dtype=np.int64)
    if not reached and "uav_0" in policy.paths:
        plan = policy.paths["uav_0"]
        where = np.flatnonzero(plan == trail[-1])
        remaining = plan[int(where[0]) :] if where.size else remaining
    env.close()
    return DynamicRun(
        np.asarray(policy.initial_paths["uav_0"], dtype=np.int64),
        np.asarray(trail, dtype=np.int64),
        report_step,
        report_cell,
        reached,
        remaining,
    )


def _survival(scenario: Scenario, cells: NDArray[np.int64], step: int | None) -> float:
    """Eq. 3 of a flight whose map changed after entry ``step`` (the prior before, the new map after)."""
    if step is None or not scenario.events:
        return scenario.risk.survival(cells)
    new = scenario.events[0].risk
    return scenario.risk.survival(cells[: step + 1]) * new.survival(cells[step + 1 :])


def dynamic_demo_step(out_dir: FilePath, seed: int = 0) -> list[DemoSection]:
    """Figures 6.7 and 6.8: ``fig6_7.png``, ``fig6_8.png`` and one summary row per case."""
    rows: list[dict] = []
    files: list[str] = []
    for stem, paper_cell in REPORT_CELLS.items():
        scenario = paper_dynamic(seed, report_cell=paper_cell)
        run = fly_dynamic(scenario, ReferencePolicy(c=FIG65_TIE_BREAK_C), seed=seed)
        grid = scenario.grid
        paper0 = (paper_cell[0] - 1, paper_cell[1] - 1)
        paths = [run.initial, run.flown]
        styles, labels = ["--", "-"], ["initial plan (as Fig 6.5)", "flown path"]
        if run.remaining.size > 1:
            paths.append(run.remaining)
            styles.append(":")
            labels.append("plan left when the UAV was lost")
        marks: list[tuple[object, str, str]] = []
        if run.report_cell is not None:
            rr, rc = grid.row_col(run.report_cell)
            marks.append(((rr, rc), "^", f"UAV at the report ({rr + 1}, {rc + 1})"))
        marks.append((paper0, "D", f"paper's report cell {paper_cell}"))
        fig_no = stem.replace("fig", "").replace("_", ".")
        plot_plan(
            scenario.events[0].risk,
            paths,
            title=f"Fig {fig_no}: change reported at step {run.report_step} (map after the change)",
            out=out_dir / f"{stem}.png",
            origin=scenario.origin,
            target=scenario.target,
            labels=labels,
            linestyles=styles,
            marks=marks,
        )
        files.append(f"{stem}.png")
        step = run.report_step
        initial_after = _survival(scenario, run.initial, step) if step is not None else float("nan")
        rows.append(
            {
                "case": f"Fig {fig_no}",
                "paper report cell": str(paper_cell),
                "report step": step,
                "UAV cell at report": (
                    None
                    if run.report_cell is None
                    else str(tuple(v + 1 for v in grid.row_col(run.report_cell)))
                ),
                "initial moves": len(run.initial) - 1,
                "flown moves": len(run.flown) - 1,
                "survival staying on initial plan": round(initial_after, 4),
                "survival of flown path": round(_survival(scenario, run.flown, step), 4),
                "reached": run.reached,
            }
        )
    notes = (
        f"`paper-dynamic` (seed {seed}): the §8 map; at the report two new threats close the "
        "zero-risk gaps at both ends of the band, so the initial zero-risk detour (dashed, the "
        f"Fig 6.5 plan: Eq. 6 with ties broken by c = {FIG65_TIE_BREAK_C:g}) is cut ahead of the "
        "UAV and the reference policy replans (warm-started Bellman-Ford) across the band "
        "(solid). Our map is not the paper's: its plan does not pass the paper's report cells "
        "(diamonds), so the report comes at the step at which a UAV on a shortest route through "
        "that cell would be in it (triangle: where our UAV was). Survivals are Eq. 3 with the "
        "prior before the report and the new map after it; cells are 1-based."
    )
    return [DemoSection("§8 dynamic examples (Figures 6.7, 6.8)", rows, files, notes)]
