"""The compiled team loops give the public calls' answers bit for bit.

``penalty_sweep`` and ``optimize_paths`` plan and score teams in compiled loops
(:mod:`planners.team.search`, :func:`uavthreat_env.exact.team_outcome`). Their results must be
what a user gets by writing the same algorithm with the public calls (a cold ``plan_path``
per vehicle, ``p_at_least`` per team, ``conditional_presence`` and ``disjoint_paths``), and a
first call on a map must equal a repeated one (the map cache).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import NoPathError, buckets, plan_path
from planners.team.scores import clear_map_cache, p_at_least
from planners.team.strategies import (
    DEFAULT_PENALTIES,
    disjoint_paths,
    optimize_paths,
    penalty_sweep,
)
from tests.fuzzing import examples
from uavthreat_env import HexGrid, RiskMap, SquareGrid
from uavthreat_env.exact import (
    MAX_EXACT_STATES,
    EvaluationError,
    at_least,
    conditional_presence,
    entry_survival,
    exact_outcome,
    pairwise_sum,
    team_conditioned,
    team_outcome,
)
from uavthreat_env.scenarios import paper_section8

GRIDS = [lambda: SquareGrid(8, 9), lambda: SquareGrid(7, 7, connectivity=4), lambda: HexGrid(7, 8)]


def random_risk(seed: int, model: str | None = None) -> RiskMap:
    rng = np.random.default_rng(seed)
    grid = GRIDS[seed % 3]()
    p = rng.uniform(0, 0.6, grid.n_cells) * (rng.random(grid.n_cells) < 0.6)
    p[rng.random(grid.n_cells) < 0.08] = 1.0
    p[[0, grid.n_cells - 1]] = 0.0
    if model is None:  # a general map: four probabilities per cell
        n = grid.n_cells
        return RiskMap(
            grid, rng.random(n), rng.random(n), 0.3 * rng.random(n), np.minimum(p * 2, 1)
        )
    return RiskMap.from_kill_probability(grid, p, model)


def cells(paths) -> list[list[int]]:
    return [p.cells.tolist() for p in paths]


def public_team(risk, o, t, m, pen, c):
    """§7 with public calls: a cold plan_path per vehicle, penalties accumulating."""
    extra, team = np.zeros(risk.grid.n_cells), []
    for _ in range(m):
        team.append(plan_path(risk, o, t, c, penalty=extra if extra.any() else None))
        extra[team[-1].cells[1:-1]] += pen
    return team


def public_sweep(risk, o, t, m, k, c, pens):
    scores = [p_at_least(risk, public_team(risk, o, t, m, pen, c), k) for pen in pens]
    best = 0
    for i in range(1, len(pens)):
        if scores[i] > scores[best] + 1e-12:
            best = i
    return public_team(risk, o, t, m, pens[best], c), scores, pens[best]


def public_optimize(risk, o, t, m, k, c, pens, max_rounds):
    """The §9 local search of optimize_paths written with public calls only."""
    cand = {"same": [plan_path(risk, o, t, c)] * m}
    if m > 1:
        cand["sequential-penalty"] = public_sweep(risk, o, t, m, k, c, pens)[0]
        try:
            cand["disjoint"] = disjoint_paths(risk, o, t, m, c=c)
        except NoPathError:
            pass
    seed_scores = {name: p_at_least(risk, ps, k) for name, ps in cand.items()}
    best = max(seed_scores, key=lambda nm: seed_scores[nm])
    team, score = [p.cells for p in cand[best]], seed_scores[best]
    rounds = 0
    for rounds in range(1, max_rounds + 1 if m > 1 else 1):  # noqa: B007
        improved = False
        for u in range(m):
            others = team[:u] + team[u + 1 :]
            pool = []
            try:
                post = conditional_presence(risk, others, k - 1)
                pool.append(plan_path(risk.replace(p_occupied=post), o, t, c).cells)
            except (EvaluationError, NoPathError):
                pass
            used = np.zeros(risk.grid.n_cells)
            for p in others:
                used[p[1:-1]] = 1.0
            avoid = []
            for pen in pens:
                if pen > 0:
                    try:
                        avoid.append(plan_path(risk, o, t, c, penalty=pen * used).cells)
                    except NoPathError:
                        pass
            for p in others + avoid:
                if all(p.tobytes() != q.tobytes() for q in pool):
                    pool.append(p)
            for p in pool:
                if p.tobytes() == team[u].tobytes():
                    continue
                trial = team[:u] + [p] + team[u + 1 :]
                s = p_at_least(risk, trial, k)
                if s > score + 1e-12:
                    team, score, improved = trial, s, True
        if not improved:
            break
    return [t.tolist() for t in team], score, seed_scores, rounds if m > 1 else 0


# --------------------------------------------------------------------------- exact DP
def test_pairwise_sum__is_numpy_sum_bit_for_bit():
    rng = np.random.default_rng(0)
    for n in [*range(1, 300), 1000, 1031, 4097]:
        x = rng.random(n) * rng.choice([1e-6, 1.0, 1e6], n)
        assert pairwise_sum(x) == x.sum(), n


@settings(max_examples=examples(40), deadline=None)
@given(
    seed=st.integers(0, 2**31),
    m=st.integers(1, 5),
    model=st.sampled_from(["latent", "independent", None]),
)
def test_team_outcome__is_exact_outcome_bit_for_bit(seed, m, model):
    risk = random_risk(seed, model)
    rng = np.random.default_rng(seed + 1)
    n = risk.grid.n_cells
    team = []
    for _ in range(m):
        if team and rng.random() < 0.3:
            team.append(team[int(rng.integers(len(team)))])  # identical paths form groups
        else:
            team.append(plan_path(risk, 0, n - 1, 0.05, penalty=rng.uniform(0, 1, n)).cells)
    flat = np.concatenate(team)
    bounds = np.cumsum([0] + [len(p) for p in team])
    out = np.empty(m + 1)
    assert team_outcome(flat, bounds, *entry_survival(risk), MAX_EXACT_STATES, out) == 0
    want = exact_outcome(risk, team)
    assert out.tolist() == want.tolist()
    for k in range(1, m + 1):
        assert at_least(out, k) == p_at_least(risk, team, k)
    for arrivals in range(m):
        post = np.array(risk.p_occupied, dtype=float)
        st_ = team_conditioned(
            flat, bounds, *entry_survival(risk), MAX_EXACT_STATES, arrivals, post
        )
        if st_ == 3:
            with pytest.raises(EvaluationError, match="probability 0"):
                conditional_presence(risk, team, arrivals)
        else:
            assert st_ == 0
            assert post.tolist() == conditional_presence(risk, team, arrivals).tolist()


def test_team_outcome__declines_revisits_and_too_many_states():
    risk = RiskMap.from_kill_probability(SquareGrid(3, 3), 0.1)
    tables = entry_survival(risk)
    out = np.empty(2)
    assert (
        team_outcome(np.array([0, 1, 0, 1, 2]), np.array([0, 5]), *tables, MAX_EXACT_STATES, out)
        == 1
    )
    team = [np.array([0, 1, 2]), np.array([0, 4, 2]), np.array([0, 3, 4, 5, 2])]
    flat = np.concatenate(team)
    bounds = np.cumsum([0, 3, 3, 5])
    assert team_outcome(flat, bounds, *tables, 7, np.empty(4)) == 2  # 2**3 states > 7


# --------------------------------------------------------------------------- sweep
@settings(max_examples=examples(25), deadline=None)
@given(
    seed=st.integers(0, 2**31),
    m=st.integers(1, 4),
    k=st.integers(1, 4),
    c=st.sampled_from([0.0, 0.1]),
    model=st.sampled_from(["latent", "independent", None]),
)
def test_penalty_sweep__is_the_public_loop_and_the_same_when_repeated(seed, m, k, c, model):
    k = min(k, m)
    risk = random_risk(seed, model)
    o, t = 0, risk.grid.n_cells - 1
    pens = [0.0, 0.01, 0.2, 1.0, 5.0]
    clear_map_cache()
    try:
        want_paths, want_scores, want_pen = public_sweep(risk, o, t, m, k, c, pens)
    except NoPathError:
        with pytest.raises(NoPathError):
            penalty_sweep(risk, o, t, m, k, c=c, penalties=pens)
        return
    for _ in range(2):  # the first call, then from the map cache
        got = penalty_sweep(risk, o, t, m, k, c=c, penalties=pens)
        assert cells(got.paths) == cells(want_paths)
        assert got.scores.tolist() == want_scores and got.best_penalty == want_pen
        for a, b in zip(got.paths, want_paths, strict=True):
            assert (a.cost, a.survival, a.length) == (b.cost, b.survival, b.length)
            assert a.labels is not None


@pytest.mark.parametrize("hand_back", ["sweeps", "pool"])
def test_strategies__searches_the_compiled_loop_hands_back_are_the_public_calls(
    monkeypatch, hand_back
):
    # No re-takes allowed: every bucket search gives up and the labels come from the sweeps;
    # a one-chunk pool: the compiled loop runs out and the solver restarts with a larger one.
    if hand_back == "sweeps":
        monkeypatch.setattr(buckets, "MAX_TAKES_PER_CELL", 0)
    else:
        monkeypatch.setattr(buckets, "_initial_chunks", lambda n, nb: 1)
    risk = random_risk(11, "latent")
    o, t = 0, risk.grid.n_cells - 1
    pens = [0.0, 0.05, 0.5, 3.0]
    clear_map_cache()
    want_paths, want_scores, _ = public_sweep(risk, o, t, 3, 2, 0.0, pens)
    got = penalty_sweep(risk, o, t, 3, 2, c=0.0, penalties=pens)
    assert cells(got.paths) == cells(want_paths) and got.scores.tolist() == want_scores
    want = public_optimize(risk, o, t, 3, 2, 0.0, pens, 3)
    got = optimize_paths(risk, o, t, 3, 2, c=0.0, penalties=pens, max_rounds=3)
    assert (cells(got.paths), got.score, got.seed_scores, got.rounds) == want
    clear_map_cache()


def test_penalty_sweep__a_penalty_that_could_overflow_is_refused_as_plan_team():
    # 1e308 on a cell of two earlier paths would overflow to inf (impassable, blamed on
    # P(S) = 1): both loops refuse a penalty above MAX_PENALTY instead, by name.
    grid = SquareGrid(3, 3, connectivity=4)
    risk = RiskMap.from_kill_probability(grid, 0.1)
    with pytest.raises(ValueError, match="MAX_PENALTY"):
        public_sweep(risk, 0, 8, 4, 1, 0.0, [1e308])
    with pytest.raises(ValueError, match=r"penalties=.*MAX_PENALTY"):
        penalty_sweep(risk, 0, 8, 4, 1, penalties=[0.0, 1e308])


# --------------------------------------------------------------------------- optimize
@settings(max_examples=examples(20), deadline=None)
@given(
    seed=st.integers(0, 2**31),
    m=st.integers(1, 4),
    k=st.integers(1, 4),
    c=st.sampled_from([0.0, 0.1]),
    model=st.sampled_from(["latent", "independent", None]),
)
def test_optimize__is_the_public_local_search_and_the_same_when_repeated(seed, m, k, c, model):
    k = min(k, m)
    risk = random_risk(seed, model)
    o, t = 0, risk.grid.n_cells - 1
    pens = [0.05, 0.5, 3.0]
    clear_map_cache()
    try:
        want = public_optimize(risk, o, t, m, k, c, pens, 4)
    except NoPathError:
        with pytest.raises(NoPathError):
            optimize_paths(risk, o, t, m, k, c=c, penalties=pens, max_rounds=4)
        return
    for _ in range(2):  # the first call, then from the map cache
        got = optimize_paths(risk, o, t, m, k, c=c, penalties=pens, max_rounds=4)
        assert (cells(got.paths), got.score, got.seed_scores, got.rounds) == want
        for p in got.paths:  # numbers on the plain map
            assert p.cost == plan_path_cost(risk, p.cells, c)
            assert p.survival == risk.survival(p.cells)


def plan_path_cost(risk, cells_, c):
    from planners import path_from_cells

    return path_from_cells(risk, cells_, c).cost


def test_optimize__a_seed_that_revisits_a_cell_is_scored_by_the_public_evaluator():
    risk = random_risk(4, "latent")
    n = risk.grid.n_cells
    safest = plan_path(risk, 0, n - 1).cells.tolist()
    loop = [0, 1, 0, *safest[1:]] if risk.grid.adjacent(0, 1) else safest
    res = optimize_paths(risk, 0, n - 1, 2, 1, seeds=[[loop, safest]], penalties=[0.5])
    assert res.seed_scores["given-0"] == p_at_least(risk, [np.array(loop), np.array(safest)], 1)
    assert res.score == p_at_least(risk, res.paths, 1) >= max(res.seed_scores.values())


@pytest.mark.parametrize(
    ("model", "c", "m", "k"),
    [("latent", 0.1, 3, 1), ("latent", 0.1, 3, 2), ("latent", 0.1, 5, 2),
     ("independent", 0.1, 3, 2), ("latent", 0.0, 3, 2)],
)  # fmt: skip
def test_strategies__the_section8_rows_are_the_public_calls(model, c, m, k):
    # The benchmark's map, where the compiled loops copy plans of larger penalties and take
    # the sweep's last vehicles as avoiding candidates: still the public calls' answers.
    sc = paper_section8()
    risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
    o, t = sc.grid.cell_of("origin", sc.origin), sc.grid.cell_of("target", sc.target)
    pens = list(DEFAULT_PENALTIES)
    clear_map_cache()
    want_paths, want_scores, want_pen = public_sweep(risk, o, t, m, k, c, pens)
    got = penalty_sweep(risk, o, t, m, k, c=c)
    assert cells(got.paths) == cells(want_paths)
    assert got.scores.tolist() == want_scores and got.best_penalty == want_pen
    clear_map_cache()
    want = public_optimize(risk, o, t, m, k, c, pens, 10)
    got = optimize_paths(risk, o, t, m, k, c=c)
    assert (cells(got.paths), got.score, got.seed_scores, got.rounds) == want
