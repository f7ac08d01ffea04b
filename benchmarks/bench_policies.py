"""Which network flies held-out maps best under one imitation recipe? (policies x observations)

``python benchmarks/bench_policies.py --seeds 0:5 --rows 12 --cols 12 --timesteps 6000
--episodes 100 --out /tmp/obs`` trains, for each variant and training seed S,

    uavthreat train --scenario random-areas --set rows=R --set cols=C --n-uavs 1 --algo dagger
        --policy P --observation O --timesteps N --seed S --hp rounds=8 --hp maps_per_round=35

(DAgger imitation of the planner, :func:`baselines.training.learners.imitate`; every UAV-step flown
counts against the same budget N) with the variants

=================  ============  ===============  =============================================
variant            ``--policy``  ``--observation``  network
=================  ============  ===============  =============================================
mlp (local)        mlp           local            MLP [64, 64] on a 7x7 belief window + target
cnn (grid)         cnn           grid             small CNN on the (5, R, C) map image
cnn (egocentric)   cnn           egocentric       the same CNN on the (6, 2R-1, 2C-1) image
                                                  re-centred on the UAV
vin                vin           grid             Value Iteration Network (Tamar et al. 2016)
planner-vin        planner-vin   grid             learned cost + Bellman-Ford (Eq. 8)
=================  ============  ===============  =============================================

and evaluates each model on the run's held-out maps (``eval_seeds`` 1000000-1000199, disjoint
from the training maps ``train_seeds`` 0-99999; one episode per map, the first ``--episodes``
maps) with the most probable action (deterministic) and with sampled actions, against the
Bellman-Ford reference (:class:`baselines.reference.ReferencePolicy`, c = 0) on the same maps and
episode seeds. Runs one after another with one torch thread (the machine is shared). Writes
``OUT/policies.json`` (after every run) and ``OUT/policies.md``: per variant, the mean over
seeds with a 95 % Student-t interval and the worst seed of P(arrive) and of its ratio to the
reference, transitions flown and training seconds.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from bench_learning import mean_ci  # benchmarks/ runs as a script directory

from baselines.agent_evaluation import evaluate_agent
from baselines.agents import SB3Policy, reference_policy
from baselines.training.trainer import train
from uavthreat.cli.parser import build_parser
from uavthreat.cli.train import config_from_args

#: (label, --policy, --observation) of the compared variants, in table order.
VARIANTS = (
    ("mlp (local)", "mlp", "local"),
    ("cnn (grid)", "cnn", "grid"),
    ("cnn (egocentric)", "cnn", "egocentric"),
    ("vin", "vin", "grid"),
    ("planner-vin", "planner-vin", "grid"),
)


def command(a: argparse.Namespace, policy: str, observation: str, seed: int | str) -> list[str]:
    """The ``uavthreat train`` arguments of one run (module doc)."""
    argv = ["train", "--scenario", "random-areas", "--set", f"rows={a.rows}"]
    argv += ["--set", f"cols={a.cols}", "--n-uavs", "1", "--algo", "dagger"]
    argv += ["--policy", policy, "--observation", observation, "--timesteps", str(a.timesteps)]
    argv += ["--seed", str(seed), "--hp", f"rounds={a.rounds}"]
    argv += ["--hp", f"maps_per_round={a.maps_per_round}"]
    for kv in a.hp:  # extra imitation settings, the same for every variant
        argv += ["--hp", kv]
    return argv


def run_one(a: argparse.Namespace, label: str, policy: str, observation: str, seed: int) -> dict:
    out = Path(a.out) / f"{policy}-{observation}-{seed}"
    argv = command(a, policy, observation, seed)
    # the run's own end-of-training evaluation is kept small: the benchmark evaluates below
    argv += ["--out", str(out), "--no-progress", "--eval-episodes", "10"]
    args = build_parser().parse_args(argv)
    config = config_from_args(args)
    t = time.perf_counter()
    res = train(config, args.out)
    train_s = time.perf_counter() - t
    flown = int(res.log[-1]["timesteps"]) if res.log else a.timesteps
    row = {"variant": label, "policy": policy, "observation": observation, "seed": seed}
    row.update(transitions=flown, train_seconds=round(train_s, 1))
    row["train_seeds"], row["eval_seeds"] = config.train_seeds, config.eval_seeds
    t = time.perf_counter()
    for name, det in (("deterministic", True), ("sampled", False)):
        rep = evaluate_agent(SB3Policy(res.model, deterministic=det, seed=0), config, a.episodes, 0)
        row[name] = rep.p_at_least(1)
    row["eval_seconds"] = round(time.perf_counter() - t, 1)
    return row


def reference(a: argparse.Namespace) -> float:
    """P(arrive) of the Bellman-Ford reference on the benchmark's held-out maps (the same maps
    and episode seeds for every run: the config's ``eval_seeds`` do not depend on the seed)."""
    args = build_parser().parse_args(command(a, "cnn", "grid", 0) + ["--out", str(a.out)])
    config = config_from_args(args)
    return evaluate_agent(reference_policy(), config, a.episodes, 0, observation="grid").p_at_least(
        1
    )


def table(rows: list[dict], ref: float, cmd: str, wall_s: float) -> str:
    lines = [
        f"`{cmd}` (reference P(arrive) = {ref:.3f}; whole benchmark {wall_s / 60:.1f} min wall)",
        "",
        "| variant | seeds | P(arrive) det, mean [95% CI] | worst | ratio det | "
        "P(arrive) sampled, mean [95% CI] | worst | ratio sampled | transitions | train s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, _, _ in VARIANTS:
        rs = [r for r in rows if r["variant"] == label]
        if not rs:
            continue
        cells = [label, str(len(rs))]
        for key in ("deterministic", "sampled"):
            xs = [r[key] for r in rs]
            m, lo, hi = mean_ci(xs)
            ci = f"{m:.3f} [{lo:.3f}, {hi:.3f}]" if len(xs) > 1 else f"{m:.3f}"
            cells += [ci, f"{min(xs):.3f}", f"{m / max(ref, 1e-12):.3f}"]
        tr = [r["transitions"] for r in rs]
        ts = [r["train_seconds"] for r in rs]
        cells += [f"{min(tr)}-{max(tr)}", f"{sum(ts) / len(ts):.0f}"]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main() -> None:
    import torch

    torch.set_num_threads(1)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="0:5")
    p.add_argument("--rows", type=int, default=12)
    p.add_argument("--cols", type=int, default=12)
    p.add_argument("--timesteps", type=int, default=6_000)
    p.add_argument("--rounds", type=int, default=8)
    p.add_argument("--maps-per-round", type=int, default=35)
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument(
        "--hp",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="more --hp settings of uavthreat train, for every variant",
    )
    p.add_argument("--variants", default=",".join(v[1] + ":" + v[2] for v in VARIANTS))
    p.add_argument("--out", default="/tmp/obs")
    a = p.parse_args()
    lo, hi = (int(x) for x in a.seeds.split(":"))
    wanted = a.variants.split(",")
    variants = [v for v in VARIANTS if f"{v[1]}:{v[2]}" in wanted]
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    cmd = " ".join(["uavthreat", *command(a, "P", "O", "S")])
    t0 = time.perf_counter()
    ref = reference(a)
    rows: list[dict] = []
    # seed-major order: an interrupted benchmark still has every variant on the first seeds
    for seed in range(lo, hi):
        for label, policy, observation in variants:
            row = run_one(a, label, policy, observation, seed)
            row["reference"] = ref
            for key in ("deterministic", "sampled"):
                row[key + "_ratio"] = row[key] / max(ref, 1e-12)
            rows.append(row)
            print(json.dumps(row), flush=True)
            wall = time.perf_counter() - t0
            doc = {"command": cmd, "reference": ref, "wall_seconds": round(wall, 1), "rows": rows}
            (out / "policies.json").write_text(json.dumps(doc, indent=1))
            (out / "policies.md").write_text(table(rows, ref, cmd, wall))
    print(table(rows, ref, cmd, time.perf_counter() - t0))


if __name__ == "__main__":
    main()
