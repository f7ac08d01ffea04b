"""Demo step: free vs turn-limited paths on the §8 map (turn-limited kinematics; paper §6.2, §9).

Writes ``fig_turns.png`` (both paths and their §6.2 refined curves) and returns one summary
section: per path its survival (Eq. 3), cost (Eq. 7), refined length [m], number of heading
changes (§9's proxy for manoeuvres), largest turn, whether it refines with the turn radius
``r_min`` inside its channel, and its arrival rate flown in the simulator.
"""

from __future__ import annotations

from pathlib import Path as FilePath

import numpy as np

from planners.heading import plan_heading, turn_angles
from planners.refine import max_r_min, refine_path
from uavthreat.experiments.figures import plot_plan
from uavthreat.experiments.paper_demo.section import DemoSection
from uavthreat_env.scenarios import paper_section8
from uavthreat_env.sim import BatchSim, heading_toward, paths_to_actions

__all__ = ["turns_demo_step", "TURNS_C", "FLOWN_EPISODES"]

TURNS_C = 0.1  # Eq. 7 per-move constant: short, well-defined paths (Fig 6.6)
FLOWN_EPISODES = 20_000  # Monte Carlo episodes of each path in the simulator


def turns_demo_step(out_dir: FilePath, seed: int = 0) -> list[DemoSection]:
    """Free vs turn-limited (45° per move) minimum-risk paths on the §8 map."""
    sc = paper_section8(seed)
    grid, risk = sc.grid, sc.risk
    o, t = sc.origin_cell, sc.target_cell
    h0 = heading_toward(grid, o, t)  # the environment's default initial heading
    r_min = max_r_min(grid, max_turn=1)  # [m] the largest radius that smooths every 45° turn
    cases = [
        ("free", plan_heading(risk, o, t, c=TURNS_C), "free", None),
        (
            "turn-limited (45°/move)",
            plan_heading(risk, o, t, c=TURNS_C, max_turn=1, initial_heading=h0),
            "turn-limited",
            h0,
        ),
    ]
    rows, paths, curves = [], [], []
    for name, plan, kinematics, heading in cases:
        cells = plan.path.cells
        curve = refine_path(grid, cells, r_min, on_violation="flag")
        angles = turn_angles(grid, cells, heading)
        sim = BatchSim(sc, FLOWN_EPISODES, 1, kinematics=kinematics, seed=seed)
        sim.run(paths_to_actions(grid, [cells], kinematics=kinematics, initial_heading=heading))
        rows.append(
            {
                "path": name,
                "cells": len(cells),
                "survival": float(plan.path.survival),
                "flown arrival": float(sim.arrived.mean()),
                "cost": float(plan.path.cost),
                "refined length [m]": float(curve.length),
                "heading changes": int(np.count_nonzero(angles)),
                "max turn [deg]": float(angles.max(initial=0.0)),
                f"flyable at r_min={r_min:.3g} m": bool(curve.feasible),
                "unsmoothable vertices": len(curve.violations),
            }
        )
        paths.append(cells)
        curves.append(curve)
    plot_plan(
        sc,
        paths,
        curves,
        title=f"free vs turn-limited paths, c={TURNS_C:g}, r_min={r_min:.3g} m",
        labels=[r["path"] for r in rows],
        out=out_dir / "fig_turns.png",
    )
    notes = (
        f"The §8 map (`paper`, seed {seed}), c = {TURNS_C:g}. The free path may turn by up to 135° "
        "at a cell; the turn-limited one (planners.plan_heading, max_turn=1, initial heading "
        f"{h0 * 45}° toward the target, the environment's default) turns by at most 45° per move, "
        "what kinematics='turn-limited' can fly. Both are refined (§6.2) with the largest r_min "
        "that smooths every 45° turn inside its cell; vertices that r_min cannot smooth are left "
        "sharp (not flyable). Survival is Eq. 3 of the plan; 'flown arrival' is the fraction of "
        f"{FLOWN_EPISODES:,} simulated episodes (its own kinematics) that arrived."
    )
    return [DemoSection("Turn-limited flight (§6.2, §9)", rows, ["fig_turns.png"], notes)]
