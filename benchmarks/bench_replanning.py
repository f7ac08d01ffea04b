"""Replanning benchmark: D* Lite and warm Bellman-Ford against a cold plan_path.

Map: square-8 1000x1000, 5 random threat areas (``uavthreat_env.scenarios.random_areas``),
origin (999, 999), target (0, 0). The UAV flies the cold plan and stands either at the cell
of that path with the most risk within 10 cells (``threat``), a third of the way along it
(``third``), 20 cells after the origin (``early``) or 20 cells before the target (``near``);
then a report changes every cell within
radius 10 [cells] of the UAV:

* ``rise``: P(S) = max(P(S), 0.5) there (a new threat on top of the UAV);
* ``fall``: P(S) = 0 there (the threats near the UAV are gone).

For each report, in the same run and interleaved, the replanning time from the UAV's cell of

* cold ``plan_path`` on the new map (Bellman-Ford, and Dijkstra that stops at the UAV);
* ``DStarLite.update(cells, p_kill)`` + ``plan(uav)``, the planner having planned from the
  origin and from the UAV's cell before the report ("D* Lite"), and one whose only plan
  before the report was from the UAV's cell (the report right after the first plan);
* ``IncrementalBellmanFord.update(cells, weights)`` + path from the UAV (+ ``path_from_cells``);
* ``plan_path(..., labels=previous.labels)`` (the warm start through the public API).

Times are the best of ``--repeats`` (on a shared machine the least disturbed run); every repeat starts from fresh planners (built and run
from the origin and the UAV's cell, untimed), so every repeat replans the same change. Every
replanned cost is checked against the cold cost. Speed-ups are (cold time) / (incremental
time), against the default cold ``plan_path`` and against the faster of the two cold planners
(Dijkstra stops at the UAV, which is cheap near the target); the target is >= 10. A summary
table repeats the D* Lite cases over ``--seeds`` maps (worst and median speed-up).

A third table measures ``ReferencePolicy``'s replan of a whole team (``--team`` UAVs, the §7
sequential penalty 1.0): a fresh policy is started mid-mission with each UAV at the same point
(``WHERE``) of its own start plan (which labels the map of every UAV's replanner, its §7
penalty included, untimed), and the next
``predict`` brings the report (within radius 10 of UAV 0) and replans every UAV in §7 order.
Against it: a cold ``plan_path`` for each UAV with the same §7 penalty the policy gave it
(the remaining cells of the UAVs replanned before it). ``predict`` times include the policy's
own work (reading the observations, building the penalty maps); "replan" subtracts the
``predict`` of the following step (no report), which does all of that but the planning.

    python benchmarks/bench_replanning.py [--size 1000] [--repeats 5] [--seed 0] [--c 0.1,0]
        [--seeds 8] [--team 3] [--only all|single|team]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np

from baselines.reference import ReferencePolicy, remaining_penalty
from planners import DStarLite, IncrementalBellmanFord, link_weights, path_from_cells, plan_path
from planners.weights import link_weights_of
from uavthreat_env import RiskMap
from uavthreat_env.scenarios import random_areas

RADIUS = 10  # [cells]
COLUMNS = ("cold_bf", "cold_dij", "dstar", "dstar_first", "inc_bf", "warm_api")
WHERE = ("threat", "third", "early", "near")


def disk(grid, centre: int, radius: int) -> np.ndarray:
    """Flat ids of the cells whose centre is within ``radius`` cells of ``centre``'s."""
    r0, c0 = divmod(centre, grid.cols)
    dr, dc = np.mgrid[-radius : radius + 1, -radius : radius + 1]
    inside = dr**2 + dc**2 <= radius**2
    r, c = r0 + dr[inside], c0 + dc[inside]
    ok = (r >= 0) & (r < grid.rows) & (c >= 0) & (c < grid.cols)
    return (r[ok] * grid.cols + c[ok]).astype(np.int64)


def pick_uav(risk, path) -> int:
    """The cell of ``path`` (not its ends) with the most risk within RADIUS: a report there matters."""
    best, best_sum = int(path.cells[len(path.cells) // 2]), -1.0
    for cell in path.cells[RADIUS:-RADIUS:5]:
        s = float(risk.p_kill[disk(risk.grid, int(cell), RADIUS)].sum())
        if s > best_sum:
            best, best_sum = int(cell), s
    return best


def run(
    size: int, repeats: int, seed: int, c: float, where: str, rows: list, columns=COLUMNS
) -> None:
    sc = random_areas(size, size, 5, seed=seed, grid="square8")
    risk = sc.risk
    grid = risk.grid
    origin, target = sc.origin_cell, sc.target_cell
    first = plan_path(risk, origin, target, c)
    if where == "threat":
        uav = pick_uav(risk, first)
    elif where == "near":
        uav = int(first.cells[-21])  # 20 moves before the target: the report covers it too
    else:
        uav = int(first.cells[20 if where == "early" else len(first.cells) // 3])
    cells = disk(grid, uav, RADIUS)
    old_p = risk.p_kill[cells].copy()
    reports = {"rise": np.maximum(old_p, 0.5), "fall": np.zeros_like(old_p)}

    before_uav = plan_path(risk, uav, target, c)

    for kind, new_p in reports.items():
        new_risk = risk.with_p_kill(cells, new_p)
        times: dict[str, list[float]] = {k: [] for k in columns}
        costs: dict[str, float] = {}
        expanded: dict[str, list[int]] = {"dstar": [], "dstar_first": []}
        for _ in range(repeats):
            # Fresh incremental planners (untimed): "dstar" planned at the origin and again at
            # `uav` (a UAV that flew there), "dstar_first" planned only at `uav` (the report
            # comes right after the first plan). A replan after undoing a report would find
            # the region already repaired and be unfairly cheap.
            planners = {
                "dstar": DStarLite(risk, target, c),
                "dstar_first": DStarLite(risk, target, c),
            }
            planners["dstar"].plan(origin)
            planners["dstar"].plan(uav)
            planners["dstar_first"].plan(uav)
            inc = (
                IncrementalBellmanFord(grid, link_weights(risk, c), target)
                if "inc_bf" in columns
                else None
            )
            runs = {
                "cold_bf": lambda: plan_path(new_risk, uav, target, c),  # noqa: B023
                "cold_dij": lambda: plan_path(new_risk, uav, target, c, method="dijkstra"),  # noqa: B023
                "dstar": lambda: dstar_replan(planners["dstar"], cells, new_p, uav),  # noqa: B023
                "dstar_first": lambda: dstar_replan(planners["dstar_first"], cells, new_p, uav),  # noqa: B023
                "inc_bf": lambda: inc_replan(inc, new_risk, cells, uav, c),  # noqa: B023
                "warm_api": lambda: plan_path(new_risk, uav, target, c, labels=before_uav.labels),  # noqa: B023
            }
            runs = {k: v for k, v in runs.items() if k in columns}
            for name, fn in runs.items():
                t0 = time.perf_counter()
                path = fn()
                times[name].append(time.perf_counter() - t0)
                costs[name] = path.cost
                if name in expanded:
                    expanded[name].append(planners[name].expanded)
        ref = costs["cold_bf"]
        ok = all(math.isclose(v, ref, rel_tol=1e-9, abs_tol=1e-12) for v in costs.values())
        med = {k: min(v) * 1e3 for k, v in times.items()}  # best of the repeats [ms]
        n_exp = {k: int(statistics.median(v)) for k, v in expanded.items()}
        rows.append((c, where, kind, before_uav.cost, ref, med, n_exp, "yes" if ok else "NO"))


def dstar_replan(dstar: DStarLite, cells, new_p, uav: int):
    dstar.update(cells, new_p)
    return dstar.plan(uav)


def inc_replan(inc: IncrementalBellmanFord, new_risk, cells, uav: int, c: float):
    inc.update(cells, link_weights_of(new_risk, cells, c))
    return path_from_cells(new_risk, inc.path_from(uav), c)


def team_observations(grid, belief: np.ndarray, cells: dict, target: int) -> dict:
    """The ``"grid"`` observations of a team (belief, own cell, teammates, target)."""
    base = np.zeros((4, grid.n_cells), dtype=np.float32)
    base[0] = belief
    base[3, target] = 1.0
    obs = {}
    for a, cell in cells.items():
        img = base.copy()
        img[1, cell] = 1.0
        for b, other in cells.items():
            if b != a:
                img[2, other] = 1.0
        obs[a] = {
            "observation": img.reshape(4, grid.rows, grid.cols),
            "action_mask": np.ones(grid.max_degree, dtype=np.int8),
        }
    return obs


def team_case(size: int, repeats: int, seed: int, c: float, where: str, m: int) -> list:
    """Rows ``(kind, cold [ms], predict [ms], replan [ms], same cost)`` of one team case."""
    sc = random_areas(size, size, 5, seed=seed, grid="square8")
    grid = sc.grid
    belief = sc.risk.p_kill.astype(np.float32)  # what the unbound policy plans on
    risk = RiskMap.from_kill_probability(grid, belief.astype(np.float64))
    origin, target = sc.origin_cell, sc.target_cell
    agents = [f"uav_{i}" for i in range(m)]
    start = ReferencePolicy(c=c, grid=grid)
    start.predict(team_observations(grid, belief, dict.fromkeys(agents, origin), target))
    plans = start.initial_paths
    if where == "threat":
        at = {a: pick_uav(risk, _as_path(risk, plans[a], c)) for a in agents}
    else:
        at = {}
        for a in agents:
            cells_a = plans[a]
            k = {"third": len(cells_a) // 3, "early": 20, "near": len(cells_a) - 21}[where]
            at[a] = int(cells_a[k])
    disk_cells = disk(grid, at[agents[0]], RADIUS)
    old_p = belief[disk_cells].astype(np.float64)
    out = []
    for kind, new_p in (("rise", np.maximum(old_p, 0.5)), ("fall", np.zeros_like(old_p))):
        new_belief = belief.copy()
        new_belief[disk_cells] = new_p
        if np.array_equal(new_belief, belief):
            continue  # the report changes nothing (zero-risk cells): no replan to time
        new_risk = RiskMap.from_kill_probability(grid, new_belief.astype(np.float64))
        t_cold, t_pred, t_next, same = [], [], [], True
        for _ in range(repeats):
            policy = ReferencePolicy(c=c, grid=grid)
            policy.predict(team_observations(grid, belief, at, target))  # labels (untimed)
            nxt = {a: int(policy.paths[a][1]) for a in agents}
            obs = team_observations(grid, new_belief, nxt, target)
            t0 = time.perf_counter()
            policy.predict(obs)
            t_pred.append(time.perf_counter() - t0)
            replanned = {a: policy.paths[a].copy() for a in agents}
            after = {a: int(replanned[a][1]) for a in agents}
            obs2 = team_observations(grid, new_belief, after, target)
            t0 = time.perf_counter()
            policy.predict(obs2)  # no report: the policy's own work without planning
            t_next.append(time.perf_counter() - t0)
            # cold: each UAV from its cell with the penalty the policy gave it (§7 order)
            pens = [
                remaining_penalty(grid.n_cells, [replanned[b][1:] for b in agents[:u]], 1.0, target)
                for u in range(m)
            ]
            t0 = time.perf_counter()
            cold = [
                plan_path(new_risk, nxt[a], target, c, penalty=pens[u] if pens[u].any() else None)
                for u, a in enumerate(agents)
            ]
            t_cold.append(time.perf_counter() - t0)
            for u, a in enumerate(agents):
                got = path_from_cells(new_risk, replanned[a], c)
                mine = got.cost + pens[u][got.cells[1:]].sum()
                ref = cold[u].cost + pens[u][cold[u].cells[1:]].sum()
                same = same and math.isclose(mine, ref, rel_tol=1e-9, abs_tol=1e-12)
        med = [min(v) * 1e3 for v in (t_cold, t_pred, t_next)]  # best of the repeats
        out.append((kind, med[0], med[1], max(med[1] - med[2], 1e-3), same))
    return out


def _as_path(risk, cells, c):
    return path_from_cells(risk, cells, c)


def team_table(args, cs) -> None:
    """ReferencePolicy's team replans over seeds: worst and median speed-up per case."""
    per_case: dict = {}
    for seed in range(max(args.seeds, 1)):
        for c in cs:
            for where in WHERE:
                for kind, cold, pred, rep, same in team_case(
                    args.size, args.repeats, seed, c, where, args.team
                ):
                    per_case.setdefault((c, where, kind), []).append((seed, cold, pred, rep, same))
    print(
        f"\nReferencePolicy, {args.team} UAVs (§7 penalty 1.0), square-8 {args.size}x{args.size}, "
        f"seeds 0..{max(args.seeds, 1) - 1}, best of {args.repeats} per seed; speed-up = cold "
        "planning of every UAV / the policy's replan, worst (seed) and median over the seeds "
        "where the report changes the map\n"
    )
    print(
        "| c | UAVs at | report | cold plan_path x UAVs median [ms] | predict() median [ms] "
        "| replan median [ms] | vs predict(): worst / median | vs replan: worst / median "
        "| all same cost |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (c, where, kind), items in per_case.items():

        def ratio(col, items=items):  # seeds where the report changed nothing are left out
            rs = [(it[1] / it[col], it[0]) for it in items]
            worst = min(rs)
            return f"{worst[0]:.1f}x ({worst[1]}) / {statistics.median(r for r, _ in rs):.1f}x"

        print(
            f"| {c:g} | {where} | {kind} | {statistics.median(it[1] for it in items):.1f} "
            f"| {statistics.median(it[2] for it in items):.2f} "
            f"| {statistics.median(it[3] for it in items):.2f} | {ratio(2)} | {ratio(3)} "
            f"| {'yes' if all(it[4] for it in items) else 'NO'} |",
            flush=True,
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--seeds", type=int, default=8, help="seeds of the D* Lite summary (0: skip)")
    ap.add_argument("--c", default="0.1,0", help="comma-separated values of the Eq. 7 constant")
    ap.add_argument("--team", type=int, default=3, help="UAVs of the team-replan table")
    ap.add_argument("--only", choices=("all", "single", "team"), default="all")
    args = ap.parse_args()
    # compile every kernel once (numba cache) on a small map so no timing includes it
    rows: list = []
    cs = [float(x) for x in args.c.split(",")]
    for c in cs:
        run(40, 1, args.seed, c, "early", [])
        team_case(40, 1, args.seed, c, "early", args.team)
    if args.only == "team":
        team_table(args, cs)
        return
    for c in cs:
        for where in WHERE:
            run(args.size, args.repeats, args.seed, c, where, rows)
    n = args.size
    print(
        f"square-8 {n}x{n}, 5 random threat areas (seed {args.seed}), report within radius {RADIUS} "
        f"of the UAV; best of {args.repeats} [ms]; ratio = cold time / incremental time\n"
    )
    print(
        "| c | UAV | report | UAV cost before -> after | cold plan_path | cold Dijkstra "
        "| D* Lite | D* Lite, report right after the first plan | warm BF (incremental) "
        "| plan_path(labels=) | speed-up vs cold plan_path: D* Lite / after first plan "
        "| vs best cold: D* Lite / after first plan / warm BF | D* Lite expansions (after first plan) "
        "| same cost |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for c, where, kind, before, after, m, exp, ok in rows:
        best = min(m["cold_bf"], m["cold_dij"])
        print(
            f"| {c:g} | {where} | {kind} | {before:.2f} -> {after:.2f} | {m['cold_bf']:.1f} | {m['cold_dij']:.1f} "
            f"| {m['dstar']:.2f} | {m['dstar_first']:.2f} | {m['inc_bf']:.2f} | {m['warm_api']:.1f} "
            f"| {m['cold_bf'] / m['dstar']:.1f}x / {m['cold_bf'] / m['dstar_first']:.1f}x "
            f"| {best / m['dstar']:.1f}x / {best / m['dstar_first']:.1f}x / {best / m['inc_bf']:.1f}x "
            f"| {exp['dstar']} ({exp['dstar_first']}) | {ok} |"
        )
    if args.seeds:
        summary(args, cs)
    if args.only == "all":
        team_table(args, cs)


def summary(args, cs) -> None:
    """D* Lite's speed-up over seeds 0..seeds-1: worst and median for every case."""
    cols = ("cold_bf", "cold_dij", "dstar", "dstar_first")
    per_case: dict = {}
    for seed in range(args.seeds):
        for c in cs:
            for where in WHERE:
                rows: list = []
                run(args.size, args.repeats, seed, c, where, rows, cols)
                for c_, where_, kind, _, _, m, _, ok in rows:
                    per_case.setdefault((c_, where_, kind), []).append((seed, m, ok))
    print(
        f"\nD* Lite over seeds 0..{args.seeds - 1} (square-8 {args.size}x{args.size}, best of "
        f"{args.repeats} per seed); speed-up = cold time / replan time, worst (seed) and median\n"
    )
    print(
        "| c | UAV | report | cold plan_path median [ms] | D* Lite replan median [ms] "
        "| vs cold plan_path: D* Lite worst / median | after first plan worst / median "
        "| vs best cold (incl. Dijkstra to the UAV): D* Lite worst / median | all same cost |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for (c, where, kind), items in per_case.items():

        def ratios(col, base, items=items):
            rs = [(base(m) / m[col], seed) for seed, m, _ in items]
            worst = min(rs)
            return f"{worst[0]:.1f}x ({worst[1]}) / {statistics.median(r for r, _ in rs):.1f}x"

        cold = statistics.median(m["cold_bf"] for _, m, _ in items)
        rep = statistics.median(m["dstar"] for _, m, _ in items)
        same = all(ok == "yes" for _, _, ok in items)
        print(
            f"| {c:g} | {where} | {kind} | {cold:.1f} | {rep:.2f} "
            f"| {ratios('dstar', lambda m: m['cold_bf'])} | {ratios('dstar_first', lambda m: m['cold_bf'])} "
            f"| {ratios('dstar', lambda m: min(m['cold_bf'], m['cold_dij']))} | {'yes' if same else 'NO'} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
