"""The RL benchmark protocol end to end on the ``smoke`` suite (uavthreat.rlbench)."""

from __future__ import annotations

import dataclasses
import json
import shutil

import pytest

from baselines.agents import reference_policy
from tests.uavthreat.rlbench.test_marl_eval import check_marl_eval
from uavthreat.cli.parser import main
from uavthreat.rlbench import SuiteChecksumError, get_suite, run_benchmark, verify_suite
from uavthreat.rlbench.suites import maps_checksum
from uavthreat_env.scenarios import register_scenario, unregister_scenario
from uavthreat_env.scenarios.catalog import BUILTIN_SCENARIOS

SMOKE_AGENTS = ["random", "greedy", "reference", "ppo"]


class ScriptedReference:
    """A user policy for --policy: the planner behind a plain predict(observation)."""

    team_policy = True

    def __init__(self) -> None:
        self.inner = reference_policy()

    def reset(self) -> None:
        self.inner.reset()

    def predict(self, observation):
        return self.inner.predict(observation)


def scripted_policy():
    return ScriptedReference()


class FirstLegalMove:
    def predict(self, observation):
        return int(observation["action_mask"].argmax())


def first_legal_move(seed=0):
    return FirstLegalMove()


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    out = tmp_path_factory.mktemp("rlbench") / "smoke"
    result = run_benchmark("smoke", SMOKE_AGENTS, 2, out)
    return out, result


def test_rlbench__smoke_end_to_end(smoke):
    out, result = smoke
    assert result.ran == len(SMOKE_AGENTS) * 2 * 2
    doc = json.loads((out / "results.json").read_text())
    assert doc == json.loads(json.dumps(result))
    assert set(doc) == {"suite", "version", "tasks", "agents"}
    assert set(doc["tasks"]) == {"tiny", "random-8x8"}
    for name, task in doc["tasks"].items():  # the reference, its ceiling and the headroom
        assert set(task) >= {"reference", "ceiling", "headroom", "match_only", "bound"}
        ref_p = doc["agents"]["reference"]["tasks"][name]["p_success"]
        assert task["reference"]["mean"] == pytest.approx(ref_p)
        assert task["ceiling"]["mean"] >= ref_p
        assert task["headroom"]["mean"] == pytest.approx(task["ceiling"]["mean"] - ref_p)
        assert task["headroom"]["ci"][0] <= task["headroom"]["mean"] <= task["headroom"]["ci"][1]
        assert task["match_only"] == (task["headroom"]["mean"] < 0.02)
        assert (out / "ceiling" / f"{name}.json").is_file()
    assert (doc["suite"], doc["version"]) == ("smoke", 1)
    assert list(doc["agents"]) == SMOKE_AGENTS
    for agent in doc["agents"].values():
        assert set(agent) == {"tasks", "aggregate"}
        assert set(agent["aggregate"]) == {
            "iqm",
            "iqm_ci",
            "mean",
            "mean_ci",
            "median",
            "optimality_gap",
            "optimality_gap_ci",
        }
        assert set(agent["tasks"]) == {"tiny", "random-8x8"}
        for task in agent["tasks"].values():
            assert set(task) == {"normalised", "p_success", "p_all", "runs"}
            assert set(task["normalised"]) == {"mean", "ci", "mean_ci_t"}
            lo, hi = task["normalised"]["mean_ci_t"]
            assert lo <= task["normalised"]["mean"] <= hi
            assert [r["seed"] for r in task["runs"]] == [0, 1]
    ref = doc["agents"]["reference"]
    for task in ref["tasks"].values():
        assert task["normalised"]["mean"] == 1.0
        assert all(r["normalised"] == 1.0 for r in task["runs"])
    assert ref["aggregate"]["iqm"] == 1.0 and ref["aggregate"]["optimality_gap"] == 0.0
    rand = doc["agents"]["random"]
    assert rand["aggregate"]["mean"] < 0.15
    assert rand["aggregate"]["mean_ci"][1] < 0.2
    assert rand["tasks"]["tiny"]["p_success"] < 0.1
    board = (out / "leaderboard.md").read_text()
    for name in SMOKE_AGENTS:
        assert f"| {name} |" in board
    assert maps_checksum(get_suite("smoke").tasks[0])[:16] in board
    assert "## Reference, clairvoyant ceiling and headroom per task" in board
    assert "| *ceiling (clairvoyant)* |" in board
    marl = json.loads((out / "marl_eval.json").read_text())  # marl-eval's format, all agents
    assert list(marl) == ["uavthreat-smoke-v1"]
    assert all(all(v.values()) for v in check_marl_eval(marl).values())
    assert sorted(marl["uavthreat-smoke-v1"]["tiny"]) == sorted(SMOKE_AGENTS)
    stats = json.loads((out / "statistics.json").read_text())
    assert stats["probability_of_improvement"]["reference"]["random"]["p"] > 0.9
    assert "ppo" in stats["learning_curves"]
    for name in ("aggregates.png", "profiles.png", "learning_curves.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    for task in ("tiny", "random-8x8"):
        assert (out / "animations" / f"{task}.gif").read_bytes()[:6] == b"GIF89a"
    run = json.loads((out / "runs" / "ppo" / "tiny" / "seed_1.json").read_text())
    assert run["budget"] == get_suite("smoke").task("tiny").budget
    assert run["learning_curve"] and run["learning_curve"][-1][0] >= run["budget"]


def test_rlbench__resume_skips_done_runs(smoke, tmp_path):
    out, _ = smoke
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    done = copy / "runs" / "ppo" / "tiny" / "seed_0.json"
    before = done.read_text()
    (copy / "runs" / "random" / "tiny" / "seed_1.json").unlink()  # as if interrupted
    lines = []
    result = run_benchmark("smoke", SMOKE_AGENTS, 2, copy, progress=lines.append, figures=False)
    assert result.ran == 1 and result.skipped == len(SMOKE_AGENTS) * 4 - 1
    assert any("1 runs to do" in line for line in lines)
    assert done.read_text() == before
    assert (copy / "runs" / "random" / "tiny" / "seed_1.json").is_file()
    # a third seed: only the new runs
    result = run_benchmark("smoke", ["random"], 3, copy, figures=False)
    assert result.ran == 2 and result.skipped == 4


def test_rlbench__changed_generator_fails_the_checksum(tmp_path, capsys):
    original = BUILTIN_SCENARIOS["tiny"]

    def changed(**kwargs):
        sc = original(**kwargs)
        return dataclasses.replace(sc, time_limit=(sc.time_limit or 20) + 1)

    suite = get_suite("smoke")
    verify_suite(suite)  # the frozen maps
    unregister_scenario("tiny")
    register_scenario("tiny", changed)
    try:
        with pytest.raises(SuiteChecksumError, match=r"task 'tiny' of suite 'smoke' version 1"):
            verify_suite(suite)
        out = tmp_path / "o"
        assert (
            main(["benchmark-rl", "--suite", "smoke", "--agents", "random", "--out", str(out)]) == 2
        )
        err = capsys.readouterr().err
        assert err.startswith("uavthreat: error: task 'tiny' of suite 'smoke' version 1")
        assert err.count("\n") == 1
        assert not out.exists()  # refused before anything ran
    finally:
        register_scenario("tiny", original, overwrite=True)
    verify_suite(suite)


def test_rlbench__user_policy_on_the_same_test_maps(smoke, tmp_path, capsys):
    out, _ = smoke
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    argv = ["benchmark-rl", "--suite", "smoke", "--seeds", "2", "--out", str(copy), "--no-figures"]
    argv += ["--policy", f"{__name__}:scripted_policy", "--name", "my-planner"]
    argv += ["--policy", f"{__file__}:first_legal_move", "--name", "first-move"]
    assert main(argv) == 0
    doc = json.loads((copy / "results.json").read_text())
    assert list(doc["agents"]) == [*SMOKE_AGENTS, "first-move", "my-planner"]
    mine = doc["agents"]["my-planner"]
    # the planner behind a user predict() flies the reference's episodes: exactly 1
    for task in mine["tasks"].values():
        assert task["normalised"]["mean"] == 1.0
        assert len(task["runs"]) == 2
    assert doc["agents"]["first-move"]["aggregate"]["mean"] < 0.5
    assert "| my-planner |" in (copy / "leaderboard.md").read_text()
    # nothing of the earlier agents was run again
    assert "0 runs to do" in capsys.readouterr().out
    assert doc["agents"]["ppo"] == json.loads((out / "results.json").read_text())["agents"]["ppo"]


@pytest.mark.parametrize(
    "extra, flag",
    [
        (["--suite", "nope", "--agents", "random"], "--suite"),
        (["--suite", "smoke", "--agents", "random,robot"], "--agents"),
        (["--suite", "smoke", "--agents", ","], "--agents"),
        (["--suite", "smoke", "--agents", "random", "--seeds", "0"], "--seeds"),
        (["--suite", "smoke", "--agents", "random", "--seeds", "x"], "--seeds"),
        (["--suite", "smoke", "--agents", "random", "--episodes", "5"], "--episodes"),
        (["--suite", "smoke", "--agents", "random", "--model", "m"], "--model"),
        (["--suite", "smoke", "--agents", "random", "--tasks", "huge"], "--tasks"),
        (["--suite", "smoke", "--policy", "mod:fn"], "--name"),
        (["--suite", "smoke", "--policy", "nomodule_xyz:fn", "--name", "x"], "--policy"),
        (["--suite", "smoke", "--policy", "no_colon", "--name", "x"], "--policy"),
        (["--suite", "smoke", "--policy", f"{__name__}:nothing", "--name", "x"], "--policy"),
        (
            ["--suite", "smoke", "--policy", f"{__name__}:scripted_policy", "--name", "a b"],
            "--name",
        ),
        (
            ["--suite", "smoke", "--policy", f"{__name__}:scripted_policy", "--name", "ppo"],
            "--name",
        ),
        (["--suite", "smoke"], "--agents"),
        (["--agents", "random"], "--agents"),
        (["--policy", "mod:fn", "--name", "x"], "--policy"),
    ],
)
def test_rlbench__bad_flags_are_one_line_errors(extra, flag, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["benchmark-rl", *extra, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("uavthreat: error: ") and err.count("\n") == 1, err
    assert flag in err, err
    assert not out.exists()


def test_rlbench__print_checksums(capsys):
    assert main(["benchmark-rl", "--suite", "smoke", "--print-checksums"]) == 0
    lines = capsys.readouterr().out.split()
    suite = get_suite("smoke")
    assert lines == [x for t in suite.tasks for x in (t.name, t.checksum)]


def test_rlbench__turn_limited_recipes():
    from uavthreat.rlbench.runs import run_one
    from uavthreat.rlbench.suites import Suite, Task

    task = Task("tl", "tiny", sim={"kinematics": "turn-limited"}, episodes_per_map=2, budget=512)
    suite = Suite("test", 1, (task,))
    # PPO trains on the turn-limited local observation (the heading is part of it)
    ppo = run_one(suite, task, "ppo", 0)
    assert ppo["episodes"] == 2 and ppo["learning_curve"] and "unsupported" not in ppo
    # the imitation recipes label from the heading-aware planner: they train and fly here
    for agent in ("dagger", "dagger-vin"):
        rec = run_one(suite, task, agent, 0)
        assert "unsupported" not in rec and rec["episodes"] == 2, rec


@pytest.mark.parametrize(
    ("address", "words"),
    [("nonsense", "is not auto or HOST:PORT"), ("127.0.0.1:1", "cannot reach the Ray cluster")],
)
def test_protocol__an_unreachable_address_is_refused_before_anything_is_written(
    tmp_path, address, words
):
    """A Ray address that is not one, or where nothing listens, is a ValueError naming it and
    what to do, at once (not Ray's minutes of waiting), and leaves no output directory."""
    out = tmp_path / "o"
    with pytest.raises(ValueError, match=words) as exc:
        run_benchmark("smoke", ["random"], 1, out, address=address)
    assert repr(address) in str(exc.value) and "--address local" in str(exc.value)
    assert not out.exists()
