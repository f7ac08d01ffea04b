"""``marl_eval.json`` (uavthreat.rlbench.marl_eval) against marl-eval's checks of its input."""

from __future__ import annotations

import json
import math
from typing import Any

import pytest

from uavthreat.rlbench import get_suite
from uavthreat.rlbench.marl_eval import METRICS, environment_name, marl_eval_document
from uavthreat.rlbench.outputs import write_outputs


def _lower_keys(d: Any) -> Any:
    # marl_eval.utils.data_processing_utils.lower_case_dictionary_keys
    return {k.lower(): _lower_keys(v) for k, v in d.items()} if isinstance(d, dict) else d


def check_marl_eval(doc: dict[str, Any]) -> dict[str, dict[str, bool]]:
    """What marl-eval's ``DiagnoseData.check_data`` (marl_eval/utils/diagnose_data_errors.py,
    instadeepai/marl-eval) checks, environment by environment, on lower-cased keys: the same
    algorithms on every task, the same number of runs of every (algorithm, task), the same
    number of steps (keys) in every run, the same metrics at every step with ``step_count``
    aside, no comma in an algorithm name. Beside it, what ``data_process_pipeline`` and
    ``create_matrices_for_rliable`` of data_processing_utils.py need to run: an
    ``absolute_metrics`` key in every run, an int ``step_count`` at every other step, and
    every metric a non-empty list of finite numbers (they take its ``np.mean``)."""
    out = {}
    for env, tasks in _lower_keys(doc).items():
        algos = [sorted(algorithms) for algorithms in tasks.values()]
        n_runs, n_steps, metrics, readable = [], [], [], True
        for algorithms in tasks.values():
            for runs in algorithms.values():
                n_runs.append(len(runs))
                for steps in runs.values():
                    n_steps.append(len(steps))
                    readable &= "absolute_metrics" in steps
                    for name, step in steps.items():
                        metrics.append(sorted(m for m in step if m != "step_count"))
                        if name != "absolute_metrics":
                            readable &= type(step.get("step_count")) is int
                        for m, v in step.items():
                            if m != "step_count":
                                readable &= isinstance(v, list) and len(v) > 0
                                readable &= all(math.isfinite(x) for x in v)
        out[env] = {
            "valid_algorithms": all(a == algos[0] for a in algos),
            "valid_algorithm_names": all("," not in a for a in algos[0]),
            "valid_runs": len(set(n_runs)) == 1,
            "valid_steps": len(set(n_steps)) == 1,
            "valid_metrics": all(m == metrics[0] for m in metrics),
            "readable": readable,
        }
    return out


def _valid(doc: dict[str, Any]) -> bool:
    return bool(doc) and all(all(v.values()) for v in check_marl_eval(doc).values())


SMOKE = get_suite("smoke")
TINY, SMALL = (t.name for t in SMOKE.tasks)
REF = {TINY: 0.8, SMALL: 0.5}


def _rec(seed: int, p: float, curve: list | None = None) -> dict[str, Any]:
    return {
        "seed": seed,
        "p_success": p,
        "p_all": p,
        "mean_steps": 10.0,
        "exposure": 0.1,
        "episodes": 20,
        "budget": 0 if curve is None else 1024,
        "train_seconds": 0.0,
        "eval_seconds": 0.0,
        "learning_curve": curve or [],
    }


def _runs(ppo_curve: list, *, seeds: int = 2) -> dict:
    return {
        "greedy": {t: [_rec(s, 0.4) for s in range(seeds)] for t in REF},
        "ppo": {t: [_rec(s, 0.2 + 0.1 * s, ppo_curve) for s in range(seeds)] for t in REF},
    }


def test_marl_eval__learning_curves_as_steps():
    curve = [[512, 0.1, 0.5], [1024, 0.3, 0.6]]
    doc = marl_eval_document(SMOKE, REF, _runs(curve))
    assert _valid(doc)
    env = environment_name(SMOKE)
    assert list(doc) == [env] == ["uavthreat-smoke-v1"]
    run = doc[env][SMALL]["ppo"]["RUN_1"]
    assert list(run) == ["step_0", "step_1", "absolute_metrics"]
    assert run["step_1"] == {"step_count": 1024, "success_rate": [0.3], "normalised_score": [0.5]}
    assert run["absolute_metrics"]["success_rate"] == [pytest.approx(0.3)]
    assert run["absolute_metrics"]["normalised_score"] == [pytest.approx(0.3 / 0.5)]
    # a fixed policy: its test scores at the learning runs' step counts
    greedy = doc[env][TINY]["greedy"]["RUN_0"]
    assert [greedy[f"step_{i}"]["step_count"] for i in (0, 1)] == [512, 1024]
    assert greedy["step_0"]["normalised_score"] == [pytest.approx(0.4 / 0.8)]
    assert set(greedy["absolute_metrics"]) == set(METRICS)


def test_marl_eval__curves_that_do_not_align_give_one_step():
    runs = _runs([[512, 0.1, 0.5], [1024, 0.3, 0.6]])
    runs["dagger"] = {t: [_rec(s, 0.5, [[1100, 0.4, 0.5]]) for s in (0, 1)] for t in REF}
    runs["bad-curve"] = {
        t: [_rec(s, 0.5, [[1024, 0.4, float("nan")]]) for s in (0, 1)] for t in REF
    }
    doc = marl_eval_document(SMOKE, REF, runs)
    assert _valid(doc)
    env = doc[environment_name(SMOKE)]
    assert list(env[TINY]["dagger"]["RUN_0"]) == ["step_0", "absolute_metrics"]
    assert env[TINY]["dagger"]["RUN_0"]["step_0"]["step_count"] == 1100
    assert env[TINY]["greedy"]["RUN_0"]["step_0"]["step_count"] == 0
    assert env[TINY]["ppo"]["RUN_1"]["step_0"]["success_rate"] == [pytest.approx(0.3)]


def test_marl_eval__agents_missing_a_task_and_seeds_missing_a_run():
    runs = _runs([], seeds=3)
    runs["mappo"] = {SMALL: [_rec(s, 0.6) for s in range(3)]}  # one task only
    runs["mine"] = {t: [_rec(s, 0.3) for s in (0, 2)] for t in REF}  # seed 1 failed
    doc = marl_eval_document(SMOKE, REF, runs)
    assert _valid(doc)
    assert set(doc) == {"uavthreat-smoke-v1", "uavthreat-smoke-v1-without-mappo"}
    assert list(doc["uavthreat-smoke-v1"]) == [SMALL]
    assert sorted(doc["uavthreat-smoke-v1"][SMALL]) == ["greedy", "mappo", "mine", "ppo"]
    assert list(doc["uavthreat-smoke-v1-without-mappo"]) == [TINY]
    for env in doc.values():
        for algorithms in env.values():
            assert all(list(r) == ["RUN_0", "RUN_2"] for r in algorithms.values())


def test_marl_eval__the_check_catches_what_marl_eval_refuses():
    doc = marl_eval_document(SMOKE, REF, _runs([[512, 0.1, 0.5]]))
    env = environment_name(SMOKE)
    broken = json.loads(json.dumps(doc))
    del broken[env][TINY]["greedy"]["RUN_1"]
    assert check_marl_eval(broken)[env]["valid_runs"] is False
    broken = json.loads(json.dumps(doc))
    del broken[env][TINY]["greedy"]
    assert check_marl_eval(broken)[env]["valid_algorithms"] is False
    broken = json.loads(json.dumps(doc))
    broken[env][TINY]["ppo"]["RUN_0"]["step_0"]["return"] = [1.0]
    assert check_marl_eval(broken)[env]["valid_metrics"] is False


def test_marl_eval__written_beside_results(tmp_path):
    # records of the smoke suite on disk, as the protocol leaves them, without training
    from uavthreat.rlbench.runs import reference_path, run_header, run_path, write_run

    for t in SMOKE.tasks:
        base = {**run_header(SMOKE, t, "reference", 0), "k": t.success_k}
        write_run(reference_path(tmp_path, t.name), {**_rec(0, REF[t.name]), **base})
        for agent, p in (("greedy", 0.4), ("random", 0.0)):
            for s in (0, 1):
                head = {**run_header(SMOKE, t, agent, s), "k": t.success_k}
                write_run(run_path(tmp_path, agent, t.name, s), {**_rec(s, p), **head})
    write_outputs(tmp_path, SMOKE, figures=False)
    doc = json.loads((tmp_path / "marl_eval.json").read_text())
    assert _valid(doc)
    env = doc["uavthreat-smoke-v1"]
    assert env[TINY]["greedy"]["RUN_1"]["absolute_metrics"]["normalised_score"] == [
        pytest.approx(0.4 / 0.8)
    ]
    assert sorted(env[SMALL]) == ["greedy", "random"]
