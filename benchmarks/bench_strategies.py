"""The §7 claim measured: same path vs diverse paths under the latent and independent models.

Prints markdown tables (exact evaluation, :func:`uavthreat_env.evaluation.exact_outcome`, through
:func:`uavthreat.experiments.strategy_eval.evaluate_strategy`, the evaluation of compare and sweep):

1. the §8 map (``paper``, c = 0.1 as for Figure 6.9) and ``barrier`` (a band every route
   crosses): P(none), P(all), P(>= 1), P(>= 2) of 3 UAVs for each strategy and model;
2. over ``--maps`` ``random-areas`` maps (15 areas by default, so that most maps have no risk-free
   route): the share of maps on which each strategy is best
   (ties count for every tied strategy) for each model and k, the share where diverse paths
   (``disjoint``) lower P(none) and P(all) relative to ``same``, and how far ``optimize``
   beats the best heuristic.

``optimize`` and the ``sequential-penalty`` sweep are scored for the k of the column (k = 1
for table 1). Run: ``python benchmarks/bench_strategies.py [--maps 300] [--rows 20]``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from planners.team.strategies import STRATEGIES
from uavthreat.experiments.strategy_eval import evaluate_strategy
from uavthreat_env.scenarios import make_scenario, random_areas

M = 3
# c of Eq. 7 per named map: the §8 map has a zero-risk detour, so c = 0.1 (as for Figure 6.9
# in the demo) makes its routes short and risky; the barrier is risky at any c.
NAMED_C = {"paper": 0.1, "barrier": 0.0}


def table(rows: list[dict]) -> str:
    cols = list(rows[0])
    out = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    for r in rows:
        out.append(
            "| "
            + " | ".join(f"{r[c]:.4f}" if isinstance(r[c], float) else str(r[c]) for c in cols)
            + " |"
        )
    return "\n".join(out)


def scores(sc, k: int, c: float) -> dict[str, np.ndarray | None]:
    """Exact distribution of the number of arrivals per strategy (None: no paths)."""
    out = {}
    for s in STRATEGIES:
        r = evaluate_strategy(sc, s, M, k, c=c)  # the evaluation of compare and sweep
        out[s] = None if r.exact is None else r.exact.distribution
    return out


def named_maps() -> None:
    rows = []
    for name in ("paper", "barrier"):
        for model in ("latent", "independent"):
            sc = make_scenario(name, model=model)
            for s, d in scores(sc, 1, NAMED_C[name]).items():
                if d is None:
                    continue
                rows.append(
                    {
                        "map": name,
                        "c": NAMED_C[name],
                        "model": model,
                        "strategy": s,
                        "P(none)": float(d[0]),
                        "P(all)": float(d[-1]),
                        "P(>=1)": float(d[1:].sum()),
                        "P(>=2)": float(d[2:].sum()),
                    }
                )
    print(f"## {M} UAVs on the named maps (strategies tuned for k = 1)\n")
    print(table(rows) + "\n")


def random_maps(n_maps: int, rows_: int, areas: int, c: float) -> None:
    t0 = time.perf_counter()
    ks = (1, 2, 3)
    wins = {(model, k, s): 0 for model in ("latent", "independent") for k in ks for s in STRATEGIES}
    strict = dict.fromkeys(wins, 0)
    all_tie = {(model, k): 0 for model in ("latent", "independent") for k in ks}
    lower_none = dict.fromkeys(("latent", "independent"), 0)
    lower_all = dict.fromkeys(("latent", "independent"), 0)
    compared = dict.fromkeys(("latent", "independent"), 0)
    gain = {(model, k): [] for model in ("latent", "independent") for k in ks}
    for i in range(n_maps):
        for model in ("latent", "independent"):
            sc = random_areas(rows_, rows_, k=areas, seed=i, model=model)
            for k in ks:
                res = scores(sc, k, c)
                val = {s: float(d[k:].sum()) for s, d in res.items() if d is not None}
                best = max(val.values())
                winners = [s for s, v in val.items() if v >= best - 1e-9]
                for s in winners:
                    wins[(model, k, s)] += 1
                if len(winners) == 1:
                    strict[(model, k, winners[0])] += 1
                if len(winners) == len(val):
                    all_tie[(model, k)] += 1
                heur = max(v for s, v in val.items() if s != "optimize")
                gain[(model, k)].append(val["optimize"] - heur)
                # only maps on which the safest route carries risk: elsewhere nothing can be lowered
                if k == 1 and res["disjoint"] is not None and res["same"][0] > 1e-12:
                    compared[model] += 1
                    lower_none[model] += res["disjoint"][0] < res["same"][0] - 1e-12
                    lower_all[model] += res["disjoint"][-1] < res["same"][-1] - 1e-12
    rows = []
    for model in ("latent", "independent"):
        for k in ks:
            row = {"model": model, "k": k}
            for s in STRATEGIES:
                row[f"{s} best (strict)"] = (
                    f"{100 * wins[(model, k, s)] / n_maps:.0f}% ({100 * strict[(model, k, s)] / n_maps:.0f}%)"
                )
            row["all tie"] = f"{100 * all_tie[(model, k)] / n_maps:.0f}%"
            g = np.array(gain[(model, k)])
            g[np.abs(g) < 1e-12] = 0.0  # same paths scored twice: rounding only
            row["optimize - best heuristic: mean / max"] = f"{g.mean():.4f} / {g.max():.4f}"
            rows.append(row)
    print(
        f"## {n_maps} random-areas maps ({rows_}x{rows_}, {areas} areas, p_max 0.9, seeds 0..{n_maps - 1}), {M} UAVs, c = {c}\n"
    )
    print(
        "Share of maps on which each strategy maximises P(at least k of 3 arrive) (ties count for every tied strategy; strict = sole best).\n"
    )
    print(table(rows) + "\n")
    rows = [
        {
            "model": model,
            "maps with a risky safest route and 3 disjoint paths": compared[model],
            "disjoint lowers P(none) vs same": f"{100 * lower_none[model] / max(compared[model], 1):.0f}%",
            "disjoint lowers P(all) vs same": f"{100 * lower_all[model] / max(compared[model], 1):.0f}%",
        }
        for model in ("latent", "independent")
    ]
    print(table(rows) + "\n")
    print(f"({time.perf_counter() - t0:.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--maps", type=int, default=300)
    ap.add_argument("--rows", type=int, default=20)
    # 15 areas: on ~3/4 of the 20x20 maps the c = 0.1 route carries risk (with 5, on ~1/3)
    ap.add_argument("--areas", type=int, default=15)
    # c = 0: the 'same' path is then the most probable one (Eq. 4), as §7's argument assumes;
    # with c > 0 every strategy trades probability for length.
    ap.add_argument("--c", type=float, default=0.0)
    args = ap.parse_args()
    named_maps()
    random_maps(args.maps, args.rows, args.areas, args.c)


if __name__ == "__main__":
    main()
