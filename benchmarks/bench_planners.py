"""Planner benchmark: plan_path against scipy.sparse.csgraph and a compiled C++ Dijkstra.

Single-source minimum-risk planning (weights Eq. 7 with c = 0.1, 5 random threat areas of
§8-style uniform P(S_i)) on square-8 30x30, 300x300, 1000x1000 and hex 1000x1000, with the
areas' P(S_i) drawn per cell ("cell" texture, rough) and once per area ("area", smooth). For each
map, in the same run and interleaved: ``planners.plan_path`` (Bellman-Ford and Dijkstra),
scipy (CSR build with numpy + ``csgraph.dijkstra`` solve), and a C++ Dijkstra on the implicit
grid (``benchmarks/cpp/grid_dijkstra.cpp``, built with g++ -O3 if g++ is present). Times are
the median of ``--repeats`` runs; memory is the tracemalloc peak of one plan_path call per
cell. Also the first call in a fresh process with a warm numba cache.

Then, on 1000x1000 maps of every kind of the generator (square-8 and hex, "cell" and "area"
textures, c = 0.1 and c = 0, ``--seeds`` seeds each), the worst and median ratio of the C++
Dijkstra's time to plan_path's; and the team strategies' many queries on the §8 map.

    python benchmarks/bench_planners.py [--repeats 5] [--sizes 30,300,1000] [--no-cpp]
        [--seeds 8] [--only all|hard|queries] [--before DIR]
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc

import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph

from planners import link_weights, plan_path
from uavthreat_env.scenarios import random_areas

HERE = os.path.dirname(os.path.abspath(__file__))


def scipy_build(grid, w):
    """CSR of the reversed §5.1 digraph (edge j -> i of weight w[j]) built with numpy."""
    n = grid.n_cells
    r, c = np.divmod(np.arange(n), grid.cols)
    srcs, dsts = [], []
    for k in range(grid.max_degree):
        off = grid.offsets[r % 2, k]
        nr, nc = r + off[:, 0], c + off[:, 1]
        ok = (nr >= 0) & (nr < grid.rows) & (nc >= 0) & (nc < grid.cols)
        j = (nr * grid.cols + nc)[ok]
        i = np.arange(n)[ok]
        fin = np.isfinite(w[j])
        srcs.append(j[fin])
        dsts.append(i[fin])
    src = np.concatenate(srcs)
    dst = np.concatenate(dsts)
    return sp.csr_matrix((w[src], (src, dst)), shape=(n, n))


def scipy_solve(mat, target):
    return csgraph.dijkstra(mat, directed=True, indices=target)


def build_cpp():
    if shutil.which("g++") is None:
        return None
    exe = os.path.join(tempfile.gettempdir(), "uavthreat_grid_dijkstra")
    src = os.path.join(HERE, "cpp", "grid_dijkstra.cpp")
    if not os.path.exists(exe) or os.path.getmtime(exe) < os.path.getmtime(src):
        subprocess.run(["g++", "-O3", "-march=native", "-std=c++17", "-o", exe, src], check=True)
    return exe


def run_cpp(exe, grid, w, origin, target, repeats):
    with tempfile.NamedTemporaryFile(suffix=".bin", delete=False) as f:
        hdr = np.array([grid.rows, grid.cols, grid.max_degree, target, repeats], dtype=np.int32)
        f.write(hdr.tobytes())
        f.write(np.ascontiguousarray(grid.offsets, dtype=np.int32).tobytes())
        f.write(np.ascontiguousarray(w, dtype=np.float64).tobytes())
        name = f.name
    try:
        out = subprocess.run(
            [exe, name, str(origin)], check=True, capture_output=True, text=True
        ).stdout
    finally:
        os.unlink(name)
    secs, dist = out.split()
    return float(secs), float(dist)


def peak_bytes(fn):
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak - base


def first_call_seconds():
    code = (
        "import time; t0 = time.perf_counter();"
        "from planners import plan_path; from uavthreat_env.scenarios import paper_section8;"
        "s = paper_section8(); t1 = time.perf_counter();"
        "plan_path(s.risk, s.origin, s.target); t2 = time.perf_counter();"
        "plan_path(s.risk, s.origin, s.target, method='dijkstra'); t3 = time.perf_counter();"
        "print(t1 - t0, t2 - t1, t3 - t2)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # warm the cache
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True
    ).stdout
    return [float(x) for x in out.split()]


def hard_maps(exe, seeds, repeats, side=1000):
    """plan_path against the C++ Dijkstra on every 1000x1000 generator map, per seed.

    For each grid kind, texture and c: the best of ``repeats`` times of plan_path and of the
    C++ Dijkstra (which reports its best of ``repeats``) on each seed, run one after the
    other; the table gives the worst and the median ratio C++ / plan_path over the seeds.
    """
    print(
        f"\n## plan_path against the compiled C++ Dijkstra, {side}x{side}, seeds 0..{seeds - 1}\n"
    )
    print(
        "| grid | texture | c | plan_path (best of repeats), median over seeds [ms] | C++ median [ms] "
        "| C++ / plan_path: worst (seed) | median | same cost |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for kind in ("square8", "hex"):
        for texture in ("cell", "area"):
            for c in (0.1, 0.0):
                ratios, t_bf, t_cpp, ok = [], [], [], True
                for seed in range(seeds):
                    sc = random_areas(side, side, k=5, seed=seed, grid=kind, texture=texture)
                    risk, o, t = sc.risk, sc.origin_cell, sc.target_cell
                    w = link_weights(risk, c)
                    plan_path(risk, o, t, c=c)  # warm the caches
                    times = []
                    for _ in range(repeats):
                        t0 = time.perf_counter()
                        path = plan_path(risk, o, t, c=c)
                        times.append(time.perf_counter() - t0)
                    secs, d_cpp = run_cpp(exe, sc.grid, w, o, t, repeats)
                    ok &= abs(path.cost - d_cpp) <= 1e-9 * max(1.0, d_cpp)
                    bf = min(times)
                    ratios.append((secs / bf, seed))
                    t_bf.append(bf)
                    t_cpp.append(secs)
                worst = min(ratios)
                med = statistics.median(r for r, _ in ratios)
                print(
                    f"| {kind} | {texture} | {c:g} | {statistics.median(t_bf) * 1e3:.1f} "
                    f"| {statistics.median(t_cpp) * 1e3:.1f} | {worst[0]:.2f} ({worst[1]}) | {med:.2f} "
                    f"| {'yes' if ok else 'NO'} |",
                    flush=True,
                )


QUERY_ROWS = [
    (model, c, m, k)
    for model in ("latent", "independent")
    for c in (0.0, 0.1)
    for m, k in ((3, 1), (3, 2), (5, 2))
]


def query_times(repeats: int) -> list[dict]:
    """Times and results of the many-queries rows for the code on ``sys.path`` (any version).

    For each row: the 20-penalty ``penalty_sweep`` and ``optimize_paths`` on the §8 map, each
    as a first call on a fresh map object (nothing kept from earlier calls) and repeated on the
    same map (what the kept work of :mod:`planners.team.strategies` gives a user who evaluates
    strategies call after call), and the same sweep written with public calls (a cold
    ``plan_path`` per vehicle and one exact evaluation per team).
    """
    from planners.team import strategies
    from planners.team.scores import p_at_least
    from planners.team.strategies import optimize_paths, penalty_sweep
    from uavthreat_env import RiskMap
    from uavthreat_env.scenarios import paper_section8

    sc = paper_section8()
    pens = np.linspace(0.0, 2.0, 20)
    clear = getattr(strategies, "clear_map_cache", lambda: None)

    def loop_sweep(risk, m, k, c):
        best = None
        for pen in pens:
            extra, team = np.zeros(sc.grid.n_cells), []
            for _ in range(m):
                team.append(
                    plan_path(risk, sc.origin, sc.target, c, penalty=extra if extra.any() else None)
                )
                extra[team[-1].cells[1:-1]] += pen
            s = p_at_least(risk, team, k)
            if best is None or s > best[0] + 1e-12:
                best = (s, team)
        return best

    def fresh_map(model):
        return RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)

    def first_call(fn, model):
        """Median over repeats of fn on a new map object, nothing kept from earlier calls."""
        times = []
        for _ in range(repeats):
            clear()
            risk = fresh_map(model)
            t0 = time.perf_counter()
            out = fn(risk)
            times.append(time.perf_counter() - t0)
        return statistics.median(times), out

    def repeated(fn, model):
        risk = fresh_map(model)
        fn(risk)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            fn(risk)
            times.append(time.perf_counter() - t0)
        return statistics.median(times)

    rows = []
    for model, c, m, k in QUERY_ROWS:

        def sweep(risk, m=m, k=k, c=c):
            return penalty_sweep(risk, sc.origin, sc.target, m, k, c=c, penalties=pens)

        def optimize(risk, m=m, k=k, c=c):
            return optimize_paths(risk, sc.origin, sc.target, m, k, c=c)

        ref = loop_sweep(fresh_map(model), m, k, c)
        t_loop = statistics.median(
            _timed(lambda model=model, m=m, k=k, c=c: loop_sweep(fresh_map(model), m, k, c))
            for _ in range(repeats)
        )
        t_sweep, got = first_call(sweep, model)
        t_opt, opt = first_call(optimize, model)
        rows.append(
            {
                "row": [model, c, m, k],
                "loop": t_loop,
                "sweep_first": t_sweep,
                "sweep_repeat": repeated(sweep, model),
                "opt_first": t_opt,
                "opt_repeat": repeated(optimize, model),
                "loop_same": bool(
                    ref[0] == got.scores.max()
                    and [p.cells.tolist() for p in ref[1]] == [p.cells.tolist() for p in got.paths]
                ),
                "sweep_paths": [p.cells.tolist() for p in got.paths],
                "sweep_scores": got.scores.tolist(),
                "opt_paths": [p.cells.tolist() for p in opt.paths],
                "opt_score": float(opt.score),
            }
        )
    return rows


def _timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def many_queries(repeats: int, before: str | None = None) -> None:
    """Team strategies on the §8 map: the reuse of one map's work within and across calls.

    ``before`` is a source tree of earlier code (e.g. ``git archive <commit> | tar -x -C
    DIR``); its rows are timed in a subprocess right before this code's, for the speed-up.
    """
    import json

    old = None
    if before:
        out = subprocess.run(
            [sys.executable, __file__, "--queries-json", "--repeats", str(repeats)],
            env=dict(os.environ, PYTHONPATH=before),
            capture_output=True,
            text=True,
            check=True,
        )
        old = json.loads(out.stdout.strip().splitlines()[-1])
    rows = query_times(repeats)
    print("\n## Many queries on one map: the §8 map (30x30), 20-penalty sweep and optimize\n")
    print(
        "| model | c | m, k | sweep, public calls [ms] | penalty_sweep first / repeated [ms] "
        "| optimize first / repeated [ms] | same as public calls |"
        + (
            " before: sweep / optimize [ms] | first-call speed-up: sweep / optimize "
            "| same as before |"
            if old
            else ""
        )
    )
    print("|---|---|---|---|---|---|---|" + ("---|---|---|" if old else ""))
    worst = {"sweep": (np.inf, ""), "optimize": (np.inf, "")}
    sums = dict.fromkeys(("loop", "sweep_first", "sweep_repeat", "opt_first", "opt_repeat"), 0.0)
    sums.update(before_sweep=0.0, before_opt=0.0)
    for i, r in enumerate(rows):
        model, c, m, k = r["row"]
        for key in ("loop", "sweep_first", "sweep_repeat", "opt_first", "opt_repeat"):
            sums[key] += r[key]
        line = (
            f"| {model} | {c:g} | {m}, {k} | {r['loop'] * 1e3:.1f} "
            f"| {r['sweep_first'] * 1e3:.1f} / {r['sweep_repeat'] * 1e3:.2f} "
            f"| {r['opt_first'] * 1e3:.1f} / {r['opt_repeat'] * 1e3:.2f} "
            f"| {'yes' if r['loop_same'] else 'NO'} |"
        )
        if old:
            o = old[i]
            sums["before_sweep"] += o["sweep_first"]
            sums["before_opt"] += o["opt_first"]
            same = all(o[key] == r[key] for key in ("sweep_paths", "sweep_scores", "opt_paths"))
            same = same and o["opt_score"] == r["opt_score"]
            up_s, up_o = o["sweep_first"] / r["sweep_first"], o["opt_first"] / r["opt_first"]
            name = f"{model} c={c:g} m={m} k={k}"
            worst["sweep"] = min(worst["sweep"], (up_s, name))
            worst["optimize"] = min(worst["optimize"], (up_o, name))
            line += (
                f" {o['sweep_first'] * 1e3:.1f} / {o['opt_first'] * 1e3:.1f} "
                f"| {up_s:.1f}x / {up_o:.1f}x | {'yes' if same else 'NO'} |"
            )
        print(line, flush=True)
    ms = {key: v * 1e3 for key, v in sums.items()}
    print(
        f"\nSummed over the rows [ms]: public calls {ms['loop']:.0f}; penalty_sweep first call "
        f"{ms['sweep_first']:.0f}, repeated {ms['sweep_repeat']:.1f}; optimize first call "
        f"{ms['opt_first']:.0f}, repeated {ms['opt_repeat']:.1f}."
    )
    if old:
        print(
            f"Before: penalty_sweep {ms['before_sweep']:.0f}, optimize {ms['before_opt']:.0f}; "
            f"speed-up first call / repeated: sweep {ms['before_sweep'] / ms['sweep_first']:.1f}x"
            f" / {ms['before_sweep'] / ms['sweep_repeat']:.0f}x, optimize "
            f"{ms['before_opt'] / ms['opt_first']:.1f}x / {ms['before_opt'] / ms['opt_repeat']:.0f}x."
        )
        print(
            f"Worst row, first call: sweep {worst['sweep'][0]:.1f}x ({worst['sweep'][1]}), "
            f"optimize {worst['optimize'][0]:.1f}x ({worst['optimize'][1]})."
        )
    fresh = {"this code": strategies_fresh_process(None)}
    if before:
        fresh["before"] = strategies_fresh_process(before)
    for name, (imp, sweep, opt) in fresh.items():
        print(
            f"Fresh process, warm numba cache ({name}): imports + §8 map {imp * 1e3:.0f} ms, "
            f"first penalty_sweep {sweep * 1e3:.0f} ms, then first optimize_paths "
            f"{opt * 1e3:.0f} ms (latent, c = 0.1, m = 3, k = 1)."
        )


def strategies_fresh_process(src: str | None) -> list[float]:
    """Seconds of imports, a first ``penalty_sweep`` and then a first ``optimize_paths`` in a
    new process whose numba cache is warm (the second of two runs), for the code on
    ``sys.path`` or the source tree ``src``."""
    code = (
        "import time; t0 = time.perf_counter(); import numpy as np;"
        "from planners.team.strategies import optimize_paths, penalty_sweep;"
        "from uavthreat_env.scenarios import paper_section8;"
        "s = paper_section8(); t1 = time.perf_counter();"
        "penalty_sweep(s.risk, s.origin, s.target, 3, 1, c=0.1, penalties=np.linspace(0, 2, 20));"
        "t2 = time.perf_counter(); optimize_paths(s.risk, s.origin, s.target, 3, 1, c=0.1);"
        "t3 = time.perf_counter(); print(t1 - t0, t2 - t1, t3 - t2)"
    )
    env = dict(os.environ, PYTHONPATH=src) if src else None
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, env=env)
    out = subprocess.run(
        [sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env
    ).stdout
    return [float(x) for x in out.split()]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--sizes", default="30,300,1000")
    ap.add_argument("--hex", type=int, default=1000, help="side of the hex map (0 to skip)")
    ap.add_argument("--no-cpp", action="store_true")
    ap.add_argument("--c", type=float, default=0.1)
    ap.add_argument(
        "--seeds", type=int, default=8, help="seeds of the 1000x1000 C++ comparison (0 to skip)"
    )
    ap.add_argument("--only", choices=("all", "hard", "queries"), default="all")
    ap.add_argument(
        "--before",
        default=None,
        help="source tree of earlier code whose many-queries rows are timed for comparison",
    )
    ap.add_argument("--queries-json", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.queries_json:  # the worker of --before: this tree's rows as JSON
        import json

        print(json.dumps(query_times(args.repeats)))
        return
    exe = None if args.no_cpp else build_cpp()
    if args.only != "all":
        if args.only == "hard" and exe and args.seeds:
            hard_maps(exe, args.seeds, args.repeats)
        if args.only == "queries":
            many_queries(args.repeats, args.before)
        return

    cases = [("square-8", int(s), "cell") for s in args.sizes.split(",")]
    big = max(int(s) for s in args.sizes.split(","))
    cases.append(("square-8", big, "area"))
    if args.hex:
        cases += [("hex", args.hex, "cell"), ("hex", args.hex, "area")]

    print(
        "| map | plan_path BF [ms] | plan_path Dijkstra [ms] | scipy build + solve [ms] | C++ Dijkstra [ms] "
        "| scipy / BF | C++ / BF | BF sweeps + queue updates | BF peak [B/cell] |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for kind, side, texture in cases:
        grid_kind = "square8" if kind == "square-8" else "hex"
        sc = random_areas(side, side, k=5, seed=0, grid=grid_kind, texture=texture)
        risk, grid = sc.risk, sc.grid
        o, t = sc.origin_cell, sc.target_cell
        w = link_weights(risk, args.c)
        plan_path(risk, o, t, c=args.c)  # compile / load the cache
        plan_path(risk, o, t, c=args.c, method="dijkstra")
        bf, dj, sb = [], [], []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            path = plan_path(risk, o, t, c=args.c)
            bf.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            pd = plan_path(risk, o, t, c=args.c, method="dijkstra")
            dj.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            dist = scipy_solve(scipy_build(grid, link_weights(risk, args.c)), t)
            sb.append(time.perf_counter() - t0)
        assert abs(path.cost - dist[o]) <= 1e-9 * max(1.0, dist[o]), (path.cost, dist[o])
        assert abs(pd.cost - dist[o]) <= 1e-9 * max(1.0, dist[o])
        cpp = "n/a"
        cpp_ratio = "n/a"
        if exe:
            secs, d_cpp = run_cpp(exe, grid, w, o, t, args.repeats)
            assert abs(d_cpp - dist[o]) <= 1e-9 * max(1.0, dist[o])
            cpp = f"{secs * 1e3:.1f}"
            cpp_ratio = f"{secs / statistics.median(bf):.2f}"
        mem = peak_bytes(lambda risk=risk, o=o, t=t: plan_path(risk, o, t, c=args.c)) / grid.n_cells
        lab = path.labels
        m_bf, m_dj, m_sp = (statistics.median(x) * 1e3 for x in (bf, dj, sb))
        print(
            f"| {kind} {side}x{side} {texture} | {m_bf:.2f} | {m_dj:.2f} | {m_sp:.1f} | {cpp} | {m_sp / m_bf:.1f} | {cpp_ratio} "
            f"| {lab.sweeps} + {lab.relaxations} | {mem:.0f} |"
        )
    if exe and args.seeds:
        hard_maps(exe, args.seeds, args.repeats)
    many_queries(args.repeats, args.before)
    imp, first_bf, first_dj = first_call_seconds()
    print()
    print(
        f"Fresh process, warm numba cache: imports + §8 map {imp * 1e3:.0f} ms, first plan_path "
        f"Bellman-Ford {first_bf * 1e3:.0f} ms, first Dijkstra {first_dj * 1e3:.0f} ms."
    )
    try:
        from bench_heading import bench_heading  # heading-aware planning

        print()
        bench_heading()
    except ImportError:
        pass


if __name__ == "__main__":
    main()
