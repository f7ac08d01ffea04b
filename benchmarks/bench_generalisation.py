"""Does the learned planner hold up on maps unlike its training maps? (held-out map sets)

Four experiments, each over training seeds, each writing ``OUT/<experiment>.json`` after every
unit of work (a trained seed, an evaluated set) and ``OUT/<experiment>.md``; a trained model is
kept in ``OUT/runs/<recipe>-<seed>/`` and reused when the script runs again, so an interruption
loses little.

``ood``        the default 1-UAV recipe (``uavthreat train --scenario random-areas --timesteps N
               --seed S``: DAgger + planner-vin on 30x30 maps of seeds 0:100000) flown on every
               held-out set of :data:`uavthreat.experiments.generalisation.MAP_SETS`
               (in-distribution, 2x and 4x the side, another texture, threat densities, area
               counts, walls, hex), one episode per map, with the most probable action
               (deterministic) and with sampled actions, against the Bellman-Ford reference
               (:class:`baselines.reference.ReferencePolicy`, c = 0) on the same maps and episode
               seeds. ``--vin-rounds`` sets the value-iteration rounds K on the larger maps.
``rounds``     the size sets with K = the trained K (2 (30 + 30) = 120), K = 2 (rows + cols) of
               the map (the default) and the fixed point (K = rows x cols), deterministic, with
               the seconds and peak memory of one value iteration.
``map-count``  the default recipe trained on N distinct maps (``--train-seeds 0:N``), N in
               ``--counts``, flown on the in-distribution set (Procgen's measure of
               generalisation against the number of training levels); also the distinct maps a
               run actually flew (the recipe flies 200 maps: N above that cannot all be seen).
               Writes the figure ``OUT/map_count.png``.
``turn-limited`` the turn-limited recipe (``uavthreat train --scenario random-areas --sim
               kinematics=turn-limited --timesteps N --seed S``: the heading-aware expert and
               network) on the in-distribution set under turn-limited kinematics, against the
               reference planning on the (cell, heading) graph.

Every table gives P(arrive) per seed, the ratio to the reference, the mean with a 95 % Student-t
interval over seeds and the worst seed, deterministic and sampled apart. Seeds run one after
another with one torch thread.

``python benchmarks/bench_generalisation.py ood --seeds 0:5``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from baselines.agents import load_agent
from baselines.networks.planner_vin import BIG
from baselines.networks.value_kernels import value_fixed_point
from baselines.training.trainer import train
from uavthreat.cli.parser import build_parser
from uavthreat.cli.train import config_from_args
from uavthreat.experiments.generalisation import (
    MAP_SETS,
    MapSet,
    eval_config,
    get_map_set,
    model_for_maps,
    model_on_map_set,
    reference_on_map_set,
    verify_map_set,
)
from uavthreat_env.atomic import write_text_atomic
from uavthreat_env.sim import resolve_scenario

T975 = {1: 12.706, 2: 4.303, 3: 3.182, 4: 2.776, 5: 2.571, 6: 2.447, 7: 2.365, 8: 2.306, 9: 2.262}
TRAIN_SEEDS_LO = 0


def mean_ci(xs: list[float]) -> tuple[float, float, float]:
    """Mean and 95 % Student-t interval over seeds."""
    a = np.asarray(xs, float)
    m = float(a.mean())
    if len(a) < 2:
        return m, float("nan"), float("nan")
    h = T975.get(len(a) - 1, 1.96) * float(a.std(ddof=1)) / math.sqrt(len(a))
    return m, m - h, m + h


def _fmt(xs: list[float]) -> str:
    m, lo, hi = mean_ci(xs)
    return f"{m:.3f} [{lo:.3f}, {hi:.3f}]"


# ------------------------------------------------------------------------------- training
def recipe_argv(
    recipe: str, seed: int, timesteps: int, out: Path, n_maps: int | None, hp: list[str]
) -> list[str]:
    """The ``uavthreat train`` command line of a recipe (``hp``: ``--hp`` overrides)."""
    argv = ["train", "--scenario", "random-areas", "--timesteps", str(timesteps)]
    if recipe == "turn-limited":
        argv += ["--sim", "kinematics=turn-limited"]
    for item in hp:
        argv += ["--hp", item]
    if n_maps is not None:
        argv += ["--train-seeds", f"{TRAIN_SEEDS_LO}:{TRAIN_SEEDS_LO + n_maps}"]
        argv += ["--eval-seeds", "1000000:1000200"]
    # the end-of-run evaluation is not what this benchmark reports: keep it short
    argv += ["--eval-episodes", "20", "--seed", str(seed), "--out", str(out), "--no-progress"]
    return argv


def trained(
    recipe: str,
    seed: int,
    timesteps: int,
    root: Path,
    n_maps: int | None = None,
    hp: list[str] = (),  # type: ignore[assignment]
):
    """``(model, config, row)`` of a recipe's run: trained now, or reloaded from ``root/runs``
    when the run there was made by the same command (another ``--timesteps`` trains again)."""
    hp = list(hp)
    name = recipe + (f"-n{n_maps}" if n_maps is not None else "")
    name += "".join("-" + x.replace("=", "_") for x in hp)
    out = root / "runs" / f"{name}-{seed}"
    info = out / "bench_train.json"
    command = "uavthreat " + " ".join(recipe_argv(recipe, seed, timesteps, Path("DIR"), n_maps, hp))
    if (out / "model.zip").is_file() and info.is_file():
        row = json.loads(info.read_text())
        if row.get("command") == command:
            model, config = load_agent(out / "model.zip")
            return model, config, row
    args = build_parser().parse_args(recipe_argv(recipe, seed, timesteps, out, n_maps, hp))
    config = config_from_args(args)
    t = time.perf_counter()
    res = train(config, args.out)
    row = {
        "seed": seed,
        "transitions": res.transitions,
        "train_seconds": round(time.perf_counter() - t, 1),
        "load_average": round(os.getloadavg()[0], 2),
        "command": command,
    }
    if n_maps is not None:
        row["n_maps"] = n_maps
        row["distinct_maps_flown"] = distinct_maps_flown(config)
    write_text_atomic(info, json.dumps(row))
    return res.model, config, row


def distinct_maps_flown(config: Any) -> int:
    """Distinct training maps the imitation rounds drew (:func:`baselines.training.learners.
    make_imitation_sim` draws map i from ``(seed, i)``; the recipe flies rounds x maps_per_round
    maps unless the budget ends it first)."""
    hp = config.hp
    lo, hi = config.train_seeds
    n = int(hp["rounds"]) * int(hp["maps_per_round"])
    return len({int(np.random.default_rng([config.seed, i]).integers(lo, hi)) for i in range(n)})


# ----------------------------------------------------------------------------- evaluation
def evaluate_set(model: Any, config: Any, ms: MapSet, rounds: Any = None) -> dict[str, Any]:
    """P(arrive) deterministic and sampled on a set, or why the model cannot fly it."""
    out: dict[str, Any] = {"set": ms.name}
    t = time.perf_counter()
    try:
        for name, det in (("deterministic", True), ("sampled", False)):
            rep = model_on_map_set(model, config, ms, deterministic=det, rounds=rounds)
            out[name] = rep.p_at_least(1)
            out[name + "_steps"] = float(rep.mean_flight_time)
    except ValueError as exc:
        out["unsupported"] = str(exc)
    out["eval_seconds"] = round(time.perf_counter() - t, 1)
    return out


def reference(config: Any, ms: MapSet, cache: dict) -> float:
    """The reference's P(arrive) on a set (the same for every training seed: once per set)."""
    key = f"{ms.name}/{config.sim.kinematics}"
    if key not in cache:
        cache[key] = reference_on_map_set(config, ms).p_at_least(1)
    return cache[key]


def ratio_table(title: str, rows: list[dict], keys: list[str], label: str) -> list[str]:
    """Per group (``label``: the set, or N): reference, P and ratio with the mean [95% CI] and
    the worst seed, deterministic and sampled."""
    lines = [
        f"### {title}",
        "",
        f"| {label} | reference | seeds | P det mean [95% CI] | ratio det mean [95% CI] | ratio det "
        "worst seed | P sampled mean [95% CI] | ratio sampled mean [95% CI] | ratio sampled worst "
        "seed |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for key in keys:
        group = [r for r in rows if r["group"] == key]
        if not group:
            continue
        if any("unsupported" in r for r in group):
            why = group[0].get("unsupported", "")
            lines.append(
                f"| {key} | {group[0]['reference']:.3f} | {len(group)} | cannot fly: {why} |||||| "
            )
            continue
        ref = group[0]["reference"]
        cells = [f"{key}", f"{ref:.3f}", str(len(group))]
        for det in ("deterministic", "sampled"):
            ps = [r[det] for r in group]
            ratios = [r[det] / max(ref, 1e-12) for r in group]
            cells += [_fmt(ps), _fmt(ratios), f"{min(ratios):.3f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines + [""]


def per_seed_table(rows: list[dict], keys: list[str], label: str) -> list[str]:
    """P(arrive) of every seed (deterministic / sampled) per group."""
    seeds = sorted({r["seed"] for r in rows})
    lines = [
        f"| {label} | " + " | ".join(f"seed {s} det / sampled" for s in seeds) + " |",
        "|---|" + "---|" * len(seeds),
    ]
    for key in keys:
        by_seed = {r["seed"]: r for r in rows if r["group"] == key}
        if not by_seed or any("unsupported" in r for r in by_seed.values()):
            continue
        cells = []
        for s in seeds:
            r = by_seed.get(s)
            cells.append("" if r is None else f"{r['deterministic']:.3f} / {r['sampled']:.3f}")
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return lines + [""]


def _suffix(a: argparse.Namespace) -> str:
    """File-name suffix of a run's options (the sets, ``--hp``, ``--vin-rounds``)."""
    parts = [x.replace("=", "_") for x in a.hp]
    if a.sets:
        parts.append(a.sets.replace(",", "+"))
    if a.vin_rounds is not None:
        parts.append(f"K{a.vin_rounds}")
    return "".join("-" + p for p in parts)


def _cmd_options(a: argparse.Namespace) -> str:
    """The ``--timesteps`` (when not the default) and ``--hp`` options of the command line."""
    out = f" --timesteps {a.timesteps}" if a.timesteps != 300_000 else ""
    return out + "".join(f" --hp {x}" for x in a.hp)


def _save(out: Path, name: str, payload: dict, text: str) -> None:
    write_text_atomic(out / f"{name}.json", json.dumps(payload, indent=1))
    write_text_atomic(out / f"{name}.md", text)


# ----------------------------------------------------------------------------- experiments
def run_ood(a: argparse.Namespace, out: Path) -> str:
    sets = [get_map_set(s) for s in (a.sets.split(",") if a.sets else MAP_SETS)]
    for ms in sets:
        verify_map_set(ms)
    recipe = "turn-limited" if a.experiment == "turn-limited" else "default"
    if a.experiment == "turn-limited":
        sets = [get_map_set("in-distribution")]
    rows: list[dict] = []
    trains: list[dict] = []
    refs: dict[str, float] = {}
    lo, hi = (int(x) for x in a.seeds.split(":"))
    cmd = trained_cmd = ""
    for seed in range(lo, hi):
        model, config, trow = trained(recipe, seed, a.timesteps, out, hp=a.hp)
        trains.append(trow)
        trained_cmd = trow["command"].replace(f"--seed {seed}", "--seed S")
        for ms in sets:
            row = {"seed": seed, "group": ms.name, **evaluate_set(model, config, ms, a.vin_rounds)}
            row["reference"] = reference(config, ms, refs)
            rows.append(row)
            print(json.dumps(row), flush=True)
            cmd = f"python benchmarks/bench_generalisation.py {a.experiment} --seeds {a.seeds}"
            cmd += f" --sets {a.sets}" if a.sets else ""
            cmd += "".join(f" --hp {x}" for x in a.hp)
            text = _ood_text(a, rows, trains, sets, cmd, trained_cmd)
            _save(
                out,
                a.experiment + _suffix(a),
                {"command": cmd, "rows": rows, "train": trains},
                text,
            )
    return _ood_text(a, rows, trains, sets, cmd, trained_cmd)


def _ood_text(a, rows, trains, sets, cmd, trained_cmd) -> str:
    keys = [ms.name for ms in sets]
    title = f"`{cmd}`" + (f" `--vin-rounds {a.vin_rounds}`" if a.vin_rounds else "")
    lines = [f"Trained by `{trained_cmd}`.", ""]
    lines += ratio_table(title, rows, keys, "map set")
    lines += per_seed_table(rows, keys, "map set")
    tr = [t["transitions"] for t in trains]
    lines.append(f"Training: {min(tr)}-{max(tr)} transitions per seed.")
    return "\n".join(lines) + "\n"


def value_iteration_cost(model: Any, config: Any, ms: MapSet, rounds: Any) -> dict[str, float]:
    """Seconds and peak memory growth of one value iteration of the model on a map of the set."""
    import torch

    from uavthreat_env.observations import observations
    from uavthreat_env.sim import BatchSim

    cfg = eval_config(config, ms.scenario_kwargs)
    sc = resolve_scenario(cfg.scenario, **cfg.scenario_kwargs, seed=ms.seeds[0])
    m = model_for_maps(model, cfg, sc, rounds)
    sim = BatchSim(sc, 1, config=cfg.eval_sim(), seed=0)
    sim.reset(np.random.default_rng(0))
    obs, _ = observations(sim, np.zeros(1, np.int64), np.zeros(1, np.int64), "grid")
    fx = m.policy.features_extractor
    o = torch.as_tensor(obs)
    times = []
    for _ in range(3):
        t = time.perf_counter()
        with torch.no_grad():
            _, rounds_taken = value_fixed_point(
                fx.cost(o).numpy(), (1.0 - o[:, 3]).numpy(), fx.n_rounds, True, BIG
            )
        times.append(time.perf_counter() - t)
    # the compiled search holds O(rows x cols) arrays whatever K; the unrolled torch rounds
    # (a map not at its fixed point within K, or training with the soft min) keep K images
    # per map for autograd: K x rows x cols x 4 bytes
    n = int(o.shape[-1] * o.shape[-2])
    return {
        "K": int(fx.n_rounds),
        "seconds": min(times),
        "rounds_to_fixed_point": int(rounds_taken[0]),
        "unrolled_mb_per_map": fx.n_rounds * n * 4 / 2**20,
    }


def run_rounds(a: argparse.Namespace, out: Path) -> str:
    sets = [get_map_set(s) for s in ("in-distribution", "size-60", "size-120")]
    rows: list[dict] = []
    refs: dict[str, float] = {}
    lo, hi = (int(x) for x in a.seeds.split(":"))
    choices = ("train", None, "fixed-point")
    cmd = f"python benchmarks/bench_generalisation.py rounds --seeds {a.seeds}" + _cmd_options(a)
    for seed in range(lo, hi):
        model, config, _ = trained("default", seed, a.timesteps, out, hp=a.hp)
        for ms in sets:
            for k in choices:
                row = {"seed": seed, "group": f"{ms.name}, K {k or 'map'}", "set": ms.name}
                rep = model_on_map_set(model, config, ms, deterministic=True, rounds=k)
                row["deterministic"] = rep.p_at_least(1)
                row["steps"] = float(rep.mean_flight_time)
                row["reference"] = reference(config, ms, refs)
                row.update(value_iteration_cost(model, config, ms, k))
                rows.append(row)
                print(json.dumps(row), flush=True)
                text = _rounds_text(rows, cmd)
                _save(out, "rounds" + _suffix(a), {"command": cmd, "rows": rows}, text)
    return _rounds_text(rows, cmd)


def _rounds_text(rows: list[dict], cmd: str) -> str:
    lines = [
        f"### `{cmd}`",
        "",
        "| map set, K | K | reference | P det mean [95% CI] | ratio mean [95% CI] | ratio worst "
        "seed | mean steps | value iteration s | rounds the map needs (-1: more than K) | "
        "unrolled rounds MB per map |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key in dict.fromkeys(r["group"] for r in rows):
        g = [r for r in rows if r["group"] == key]
        ref = g[0]["reference"]
        ratios = [r["deterministic"] / max(ref, 1e-12) for r in g]
        lines.append(
            f"| {key} | {g[0]['K']} | {ref:.3f} | {_fmt([r['deterministic'] for r in g])} | "
            f"{_fmt(ratios)} | {min(ratios):.3f} | {np.mean([r['steps'] for r in g]):.0f} | "
            f"{np.median([r['seconds'] for r in g]):.4f} | {g[0]['rounds_to_fixed_point']} | "
            f"{g[0]['unrolled_mb_per_map']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def run_map_count(a: argparse.Namespace, out: Path) -> str:
    ms = get_map_set("in-distribution")
    verify_map_set(ms)
    counts = [int(x) for x in a.counts.split(",")]
    lo, hi = (int(x) for x in a.seeds.split(":"))
    rows: list[dict] = []
    refs: dict[str, float] = {}
    cmd = (
        f"python benchmarks/bench_generalisation.py map-count --seeds {a.seeds} --counts {a.counts}"
        + _cmd_options(a)
    )
    for n in counts:
        for seed in range(lo, hi):
            model, config, trow = trained("default", seed, a.timesteps, out, n, a.hp)
            row = {"seed": seed, "group": n, **evaluate_set(model, config, ms)}
            row["reference"] = reference(config, ms, refs)
            row["distinct_maps_flown"] = trow["distinct_maps_flown"]
            row["transitions"] = trow["transitions"]
            rows.append(row)
            print(json.dumps(row), flush=True)
            text = _map_count_text(rows, counts, cmd)
            _save(out, "map_count" + _suffix(a), {"command": cmd, "rows": rows}, text)
    figure(rows, counts, out / "map_count.png")
    return _map_count_text(rows, counts, cmd)


def _map_count_text(rows: list[dict], counts: list[int], cmd: str) -> str:
    lines = ratio_table(f"`{cmd}`", rows, counts, "training maps N")
    lines += ["| training maps N | distinct maps flown (per seed) | transitions (per seed) |"]
    lines += ["|---|---|---|"]
    for n in counts:
        g = [r for r in rows if r["group"] == n]
        if g:
            flown = ", ".join(str(r["distinct_maps_flown"]) for r in g)
            tr = ", ".join(str(r["transitions"]) for r in g)
            lines.append(f"| {n} | {flown} | {tr} |")
    return "\n".join(lines) + "\n"


def figure(rows: list[dict], counts: list[int], path: Path) -> None:
    """Held-out ratio to the reference against the number of training maps (mean, 95 % CI)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for det, style in (("deterministic", "o-"), ("sampled", "s--")):
        xs, ms, los, his = [], [], [], []
        for n in counts:
            g = [r for r in rows if r["group"] == n]
            if not g:
                continue
            m, lo, hi = mean_ci([r[det] / max(r["reference"], 1e-12) for r in g])
            xs.append(n)
            ms.append(m)
            los.append(m - lo if lo == lo else 0.0)
            his.append(hi - m if hi == hi else 0.0)
        ax.errorbar(xs, ms, yerr=[los, his], fmt=style, capsize=3, label=det)
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("distinct training maps N")
    ax.set_ylabel("held-out P(arrive) / reference")
    ax.set_title("planner-vin (DAgger), held-out 30x30 maps")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> None:
    import torch

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("experiment", choices=("ood", "rounds", "map-count", "turn-limited"))
    p.add_argument("--seeds", default="0:5")
    p.add_argument("--timesteps", type=int, default=300_000)
    p.add_argument("--sets", default=None, help="ood: comma-separated map sets (default: all)")
    p.add_argument("--counts", default="1,10,100,1000,10000,100000")
    p.add_argument("--vin-rounds", default=None, help="ood: train, fixed-point or K")
    p.add_argument(
        "--hp", action="append", default=[], metavar="KEY=VALUE", help="--hp of uavthreat train"
    )
    p.add_argument("--out", default="/tmp/generalisation")
    a = p.parse_args()
    if a.vin_rounds is not None and a.vin_rounds.isdigit():
        a.vin_rounds = int(a.vin_rounds)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    run = {
        "ood": run_ood,
        "turn-limited": run_ood,
        "rounds": run_rounds,
        "map-count": run_map_count,
    }
    print(run[a.experiment](a, out))


if __name__ == "__main__":
    main()
