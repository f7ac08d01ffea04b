"""Suite v2 (tiers, test sets, frozen checksums), its pinned configs, and v1 left as it was."""

from __future__ import annotations

import copy
import dataclasses
import json

import pytest

from baselines.training.ppo_config import PPOConfig
from uavthreat.rlbench import get_suite, run_benchmark, verify_suite
from uavthreat.rlbench.intervals import intervals_markdown, task_intervals
from uavthreat.rlbench.pinned import load_configs, parse_configs, ppo_config, suite_configs
from uavthreat.rlbench.pinned_runs import run_pinned
from uavthreat.rlbench.runs import run_header, run_matches
from uavthreat.rlbench.suites import TIERS, Task, episode_half_width

#: sha256 (first 16) of every v1 task's definition, as v1 was frozen: a change is a new suite.
V1_FINGERPRINTS = {
    "tiny": "726041085545cf89",
    "paper-1uav": "f7f7a011a1245abf",
    "random15-1uav": "aff6dc46c8af7166",
    "random30-1uav": "666554c8d767d9e0",
    "random30-3uav-k2": "a40fb4cc21f27365",
    "paper-dynamic": "6336c8466b5ef696",
    "moving-reports": "70db339d41b328e3",
    "turn-limited": "243d217b1f937ba7",
    "closed-loop": "3af3d2b83feb007b",
}


def test_v1__definition_unchanged():
    v1 = get_suite("v1")
    assert {t.name: t.fingerprint()[:16] for t in v1.tasks} == V1_FINGERPRINTS
    assert v1.configs is None and not v1.batched_evaluation
    assert all(t.tier == "" and "tier" not in t.to_dict() for t in v1.tasks)


def test_v2__tiers_and_budgets():
    v2 = get_suite("v2")
    assert {t.tier for t in v2.tasks} == set(TIERS)
    for tier in TIERS:
        assert v2.tier_tasks(tier), tier
    for t in v2.tier_tasks("easy"):
        assert t.budget == 1_000_000
    for t in v2.tier_tasks("hard"):
        assert 5_000_000 <= t.budget <= 20_000_000
    assert any(t.team for t in v2.tasks)


def test_v2__test_sets_give_a_half_width_of_at_most_0_01():
    for t in get_suite("v2").tasks:
        if t.test_seeds is not None:  # a task that draws its maps
            assert len(t.test_map_seeds()) >= 200, t.name
        assert episode_half_width(t.test_episodes) <= 0.01, t.name
        # validation and test maps are disjoint, and both disjoint from training
        if t.test_seeds is not None:
            assert not set(t.val_map_seeds()) & set(t.test_map_seeds())


def test_episode_half_width():
    assert episode_half_width(9_604) == pytest.approx(0.01, rel=1e-4)
    assert episode_half_width(100, p=0.0) == 0.0


def test_v2__checksums_frozen():
    verify_suite(get_suite("v2"))  # raises SuiteChecksumError naming a task that differs
    verify_suite(get_suite("v1"))


def test_task__bad_tier_is_refused():
    with pytest.raises(ValueError, match="tier 'extreme'"):
        Task("t", "tiny", tier="extreme")


def test_configs__loaded_and_used():
    v2 = get_suite("v2")
    pinned = suite_configs(v2)
    assert pinned is load_configs("v2") and pinned.suite == "v2"
    assert {"random", "greedy", "reference", "ppo", "mappo", "dagger-vin"} <= set(pinned.agents)
    task = v2.task("random15-3uav-k2")
    assert pinned.agent("mappo").applies_to(task)
    assert not pinned.agent("mappo").applies_to(v2.task("tiny"))
    cfg = ppo_config(pinned.agent("mappo"), task, 3)
    assert isinstance(cfg, PPOConfig) and cfg.algo == "mappo"
    assert cfg.timesteps == task.budget and cfg.seed == 3 and cfg.sim.n_uavs == 3
    assert cfg.eval_seeds == task.val_seeds and cfg.train_seeds == task.train_seeds
    want = pinned.document["agents"]["mappo"]
    assert cfg.learning_rate == want["hyperparameters"]["learning_rate"]
    assert dict(cfg.sim.reward_weights) == want["sim"]["reward_weights"]


def _doc():
    return copy.deepcopy(load_configs("v2").document)


@pytest.mark.parametrize(
    "tasks, flies",
    [
        ("all", None),
        ("team", lambda t: t.team),
        ("easy", lambda t: t.tier == "easy"),
        ("hard", lambda t: t.tier == "hard"),
    ],
)
def test_configs__tasks_names_all_the_team_or_a_tier(tasks, flies):
    doc = _doc()
    doc["agents"]["ppo"]["tasks"] = tasks
    cfg = parse_configs(doc).agent("ppo")
    v2 = get_suite("v2")
    got = {t.name for t in v2.tasks if cfg.applies_to(t)}
    want = {t.name for t in v2.tasks if flies is None or flies(t)}
    assert got == want and got


@pytest.mark.parametrize(
    "edit, key",
    [
        (lambda d: d["agents"]["ppo"]["hyperparameters"].update(learning_rate=-1), "learning_rate"),
        (lambda d: d["agents"]["ppo"]["hyperparameters"].update(lr=0.1), "hyperparameters.lr"),
        (lambda d: d["agents"]["ppo"]["hyperparameters"].update(timesteps=5), "timesteps"),
        (lambda d: d["agents"]["mappo"].update(tasks="some"), "agents.mappo.tasks"),
        (lambda d: d["agents"]["ppo"].update(tasks="Easy"), "agents.ppo.tasks: 'Easy' is not"),
        (lambda d: d["agents"]["ppo"]["sim"].update(reward="x"), "agents.ppo.sim.reward"),
        # the discount has one name, the hyperparameter gamma
        (lambda d: d["agents"]["ppo"]["sim"].update(gamma=0.9), "agents.ppo.sim.gamma"),
        (lambda d: d["agents"]["dagger-vin"].update(max_timesteps=0), "max_timesteps"),
        (lambda d: d["agents"].update(oracle={"kind": "baseline"}), "agents.oracle"),
        (lambda d: d["agents"]["reference"].update(algo="ppo"), "agents.reference.algo"),
        (
            lambda d: d["agents"]["reference-optimize"].update(tasks="k2"),
            "reference-optimize.tasks",
        ),
        (lambda d: d["agents"]["ppo"].pop("algo"), "agents.ppo.algo"),
        (lambda d: d.update(format="other"), "format"),
        (lambda d: d.update(extra=1), "extra"),
    ],
)
def test_configs__bad_file_refused_naming_the_key(edit, key):
    doc = _doc()
    edit(doc)
    with pytest.raises(ValueError, match=key.replace(".", r"\.")) as exc:
        parse_configs(doc, "configs/v2.json")
    assert str(exc.value).startswith("configs/v2.json: ")


def test_v2__reference_optimize_is_the_second_reference_of_the_team_tasks():
    """The §9 `optimize` reference flies the team tasks only, and on the k-of-m task's test maps
    it beats the §7 reference (the normaliser) on the same episodes."""
    v2 = get_suite("v2")
    cfg = suite_configs(v2).agent("reference-optimize")
    assert cfg.kind == "baseline" and cfg.flies == "grid"
    assert cfg.applies_to(v2.task("random15-3uav-k2")) and not cfg.applies_to(v2.task("tiny"))
    task = v2.task("random15-3uav-k2")
    lo = task.test_seeds[0]
    few = dataclasses.replace(task, test_seeds=(lo, lo + 6), episodes_per_map=50)
    ref, opt = (run_pinned(v2, few, a, 0) for a in ("reference", "reference-optimize"))
    assert ref["k"] == opt["k"] == 2 and ref["episodes"] == opt["episodes"] == 300
    assert opt["p_success"] > ref["p_success"] + 0.05


def test_v2__a_pinned_window_is_the_one_flown(monkeypatch):
    """A pinned ``local_size`` is the window the agent trains with and the test episodes show it
    (a 7x7 test window would not even fit the network's input)."""
    doc = copy.deepcopy(load_configs("v2").document)
    doc["agents"]["ppo"]["sim"]["local_size"] = 9
    edited = parse_configs(doc)
    assert edited.agent("ppo").local_size == 9 and edited.agent("greedy").local_size is None
    monkeypatch.setattr("uavthreat.rlbench.pinned.suite_configs", lambda s: edited)
    monkeypatch.setattr("uavthreat.rlbench.pinned_runs.suite_configs", lambda s: edited)
    v2 = get_suite("v2")
    tiny = dataclasses.replace(v2.task("tiny"), budget=4_096, episodes_per_map=20)
    assert ppo_config(edited.agent("ppo"), tiny, 0).sim.local_size == 9
    rec = run_pinned(v2, tiny, "ppo", 0)
    assert rec["episodes"] == rec["sampled"]["episodes"] == 20
    assert rec["config_sha256"] == edited.agent_sha256("ppo", tiny)


def test_v2__learned_runs_report_sampled_actions_apart():
    """A learned agent's run flies the test episodes with its deterministic actions (the score)
    and its sampled ones; the task's intervals and the leaderboard table carry both, each with
    its worst seed, and a baseline has no sampled entry."""
    v2 = get_suite("v2")
    tiny = dataclasses.replace(v2.task("tiny"), budget=8_192, episodes_per_map=300)
    ppo = [run_pinned(v2, tiny, "ppo", seed) for seed in (0, 1)]
    for rec in ppo:
        assert rec["sampled"]["episodes"] == rec["episodes"] == 300
        assert 0.0 <= rec["sampled"]["p_success"] <= 1.0
    assert "sampled" not in run_pinned(v2, tiny, "greedy", 0)
    iv = task_intervals(ppo, 1.0)
    assert iv["worst_seed"] == min(r["p_success"] for r in ppo)
    sm = [r["sampled"]["p_success"] for r in ppo]
    assert iv["sampled"]["worst_seed"] == min(sm)
    assert iv["sampled"]["p_success"] == pytest.approx(sum(sm) / 2)
    results = {"agents": {"ppo": {"tasks": {"tiny": {"intervals": iv}}}}}
    row = next(x for x in intervals_markdown(v2, results) if x.startswith("| tiny "))
    assert row.endswith(
        f"| {iv['sampled']['p_success']:.3f} | [{iv['sampled']['seeds_ci'][0]:.3f}, "
        f"{iv['sampled']['seeds_ci'][1]:.3f}] | {min(sm):.3f} |"
    )


def test_configs__unknown_file_refused():
    with pytest.raises(ValueError, match="configs/v9.json"):
        load_configs("v9")


def test_configs__unpinned_agent_refused(tmp_path):
    with pytest.raises(ValueError, match="no pinned config for suite 'v2'"):
        run_benchmark("v2", ["dqn"], 1, tmp_path / "o")


def test_configs__a_record_names_its_agents_config_alone(monkeypatch):
    """Editing one agent's entry re-runs that agent only: the other records still match."""
    from uavthreat.rlbench.ceiling import CEILING_AGENT

    suite = get_suite("v2")
    task = suite.task("tiny")
    pinned = load_configs("v2")
    records = {a: run_header(suite, task, a, 0) for a in ("ppo", "greedy", CEILING_AGENT)}
    assert all(run_matches(r, suite, task) for r in records.values())
    assert records["ppo"]["config_sha256"] == pinned.agent_sha256("ppo", task)
    assert records[CEILING_AGENT]["config_sha256"] is None  # not pinned: the task alone
    doc = copy.deepcopy(pinned.document)
    doc["agents"]["ppo"]["hyperparameters"]["n_epochs"] += 1
    edited = parse_configs(doc)
    assert edited.sha256 != pinned.sha256
    assert edited.agent_sha256("greedy") == pinned.agent_sha256("greedy")
    assert edited.agent_sha256("ppo") != pinned.agent_sha256("ppo")
    monkeypatch.setattr("uavthreat.rlbench.pinned.suite_configs", lambda s: edited)
    assert run_matches(records["greedy"], suite, task)
    assert run_matches(records[CEILING_AGENT], suite, task)
    assert not run_matches(records["ppo"], suite, task)
    assert run_matches(run_header(suite, task, "ppo", 0), suite, task)


def test_v2__leaderboard_prints_configs_and_episode_interval(tmp_path):
    out = tmp_path / "v2"
    run_benchmark("v2", ["random", "greedy", "reference"], 2, out, tasks=["tiny"], figures=False)
    doc = json.loads((out / "results.json").read_text())
    pinned = load_configs("v2")
    assert doc["configs"]["sha256"] == pinned.sha256
    assert doc["configs"]["agents"] == pinned.document["agents"]
    greedy = doc["agents"]["greedy"]["tasks"]["tiny"]
    iv = greedy["intervals"]
    assert iv["episodes"] == 9_800 and greedy["runs"][0]["episodes"] == 9_800
    assert 0 <= iv["episode_half_width"] <= 0.01
    assert iv["seeds_ci"][0] <= iv["p_success"] <= iv["seeds_ci"][1]
    board = (out / "leaderboard.md").read_text()
    assert "## P(>= k): the interval over seeds beside the episode interval" in board
    assert f"| tiny | easy | greedy | {iv['p_success']:.3f} |" in board
    assert f"± {iv['episode_half_width']:.4f} | 9800 |" in board
    assert "## Pinned agent configs (`configs/v2.json`" in board
    assert '"learning_rate": 0.001' in board
    assert json.loads((out / "configs.json").read_text())["sha256"] == pinned.sha256


def _with_easy_tier(pinned, **hyperparameters):
    doc = copy.deepcopy(pinned.document)
    doc["agents"]["ppo"]["tiers"] = {"easy": {"hyperparameters": hyperparameters}}
    return parse_configs(doc)


def test_configs__a_tier_sets_its_own_runs(monkeypatch):
    """A tier's settings are the config of that tier's tasks only, and re-run only them."""
    suite = get_suite("v2")
    pinned = load_configs("v2")
    entry = pinned.document["agents"]["ppo"]
    entry = {k: v for k, v in entry.items() if k not in ("tiers", "per_task")}
    pinned = parse_configs({**pinned.document, "agents": {"ppo": entry}})  # whatever the file pins
    base_epochs = pinned.agent("ppo").hyperparameters["n_epochs"]
    easy, medium = suite.task("random15-1uav"), suite.task("random30-1uav")
    edited = _with_easy_tier(pinned, n_epochs=base_epochs + 6, ent_coef=0.003)
    cfg = edited.agent("ppo", easy)
    assert cfg.hyperparameters["n_epochs"] == base_epochs + 6
    assert cfg.hyperparameters["ent_coef"] == 0.003
    # the tier's keys are merged into the entry's: the other hyperparameters are the entry's
    assert cfg.hyperparameters["batch_size"] == pinned.agent("ppo").hyperparameters["batch_size"]
    assert ppo_config(cfg, easy, 0).n_epochs == base_epochs + 6
    assert ppo_config(edited.agent("ppo", medium), medium, 0).n_epochs == base_epochs
    assert edited.agent("ppo").hyperparameters["n_epochs"] == base_epochs
    # an entry without tiers keeps its digest on every task; with them, the other tiers keep it
    assert pinned.agent_sha256("ppo", easy) == pinned.agent_sha256("ppo")
    assert edited.agent_sha256("ppo", medium) == pinned.agent_sha256("ppo", medium)
    assert edited.agent_sha256("ppo", easy) != pinned.agent_sha256("ppo", easy)
    monkeypatch.setattr("uavthreat.rlbench.pinned.suite_configs", lambda s: pinned)
    old = {t.name: run_header(suite, t, "ppo", 0) for t in (easy, medium)}
    assert all(run_matches(old[t.name], suite, t) for t in (easy, medium))
    monkeypatch.setattr("uavthreat.rlbench.pinned.suite_configs", lambda s: edited)
    assert run_matches(old[medium.name], suite, medium)
    assert not run_matches(old[easy.name], suite, easy)
    assert run_matches(run_header(suite, easy, "ppo", 0), suite, easy)


def test_configs__a_task_sets_its_own_runs_over_its_tier(monkeypatch):
    """``per_task`` settings are the config of that task alone, merged over its tier's; the
    other tasks of the tier keep the tier's config and their digests."""
    suite = get_suite("v2")
    doc = _doc()
    entry = doc["agents"]["ppo"]
    entry.pop("per_task", None)
    entry.pop("tiers", None)
    plain = parse_configs(doc)
    entry["tiers"] = {"easy": {"hyperparameters": {"n_epochs": 7}}}
    entry["per_task"] = {
        "random15-1uav": {
            "hyperparameters": {"policy": "planner-vin", "gamma": 0.999},
            "sim": {"observation": "grid"},
        }
    }
    edited = parse_configs(doc)
    r15, tiny, medium = (suite.task(n) for n in ("random15-1uav", "tiny", "random30-1uav"))
    cfg = ppo_config(edited.agent("ppo", r15), r15, 0)
    assert (cfg.policy, cfg.gamma, cfg.sim.observation, cfg.n_epochs) == (
        "planner-vin",
        0.999,
        "grid",
        7,  # the tier's setting under the task's
    )
    assert edited.agent("ppo", r15).flies == "grid"
    other = ppo_config(edited.agent("ppo", tiny), tiny, 0)
    assert (other.policy, other.gamma, other.n_epochs) == ("mlp", 0.99, 7)
    assert edited.agent_sha256("ppo", medium) == plain.agent_sha256("ppo", medium)
    assert edited.agent_sha256("ppo", r15) != edited.agent_sha256("ppo", tiny)
    monkeypatch.setattr("uavthreat.rlbench.pinned.suite_configs", lambda s: edited)
    assert run_header(suite, r15, "ppo", 0)["config_sha256"] == edited.agent_sha256("ppo", r15)


@pytest.mark.parametrize(
    "per_task, match",
    [
        ({"random99": {}}, r"agents\.ppo\.per_task\.random99: unknown task of the suite"),
        ({"tiny": {"algo": "mappo"}}, r"agents\.ppo\.per_task\.tiny\.algo: unknown key"),
        (
            {"tiny": {"hyperparameters": {"policy": "planner-vin"}}},
            r"agents\.ppo\.per_task\.tiny\.hyperparameters: .*planner-vin",
        ),
        ([], r"agents\.ppo\.per_task: \[\] is not an object"),
    ],
)
def test_configs__bad_per_task_refused(per_task, match):
    doc = _doc()
    doc["agents"]["ppo"]["per_task"] = per_task
    with pytest.raises(ValueError, match=match):
        parse_configs(doc, "configs/v2.json")


@pytest.mark.parametrize(
    "tiers, match",
    [
        ({"trivial": {}}, r"agents\.ppo\.tiers\.trivial: unknown tier"),
        ({"easy": {"algo": "mappo"}}, r"agents\.ppo\.tiers\.easy\.algo: unknown key"),
        ({"easy": {"hyperparameters": [1]}}, r"agents\.ppo\.tiers\.easy\.hyperparameters: "),
        (
            {"easy": {"hyperparameters": {"seed": 3}}},
            r"agents\.ppo\.tiers\.easy\.hyperparameters\.seed: is set by the task",
        ),
        (
            {"easy": {"hyperparameters": {"n_epochs": 0}}},
            r"agents\.ppo\.tiers\.easy\.hyperparameters: .*n_epochs",
        ),
        ({"easy": {"sim": {"local_size": 4}}}, r"agents\.ppo\.tiers\.easy\.hyperparameters: "),
        ([], r"agents\.ppo\.tiers: \[\] is not an object"),
    ],
)
def test_configs__bad_tiers_refused(tiers, match):
    doc = copy.deepcopy(load_configs("v2").document)
    doc["agents"]["ppo"]["tiers"] = tiers
    with pytest.raises(ValueError, match=match):
        parse_configs(doc, "configs/v2.json")


def test_configs__a_baseline_has_no_tiers():
    doc = copy.deepcopy(load_configs("v2").document)
    doc["agents"]["greedy"]["tiers"] = {"easy": {}}
    with pytest.raises(ValueError, match=r"agents\.greedy\.tiers: unknown key"):
        parse_configs(doc)
