"""Bad inputs that used to give a wrong number or a misleading message: a path that reaches its
target and flies on (exact evaluation), a Monte Carlo report whose distribution contradicts
its counts, and unsigned ids or counts above 2**63 reported as their int64 wrap."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import uavthreat_env  # noqa: F401  (registers the environments)
from uavthreat_env.errors import SimError
from uavthreat_env.evaluation import (
    EvaluationError,
    MissionReport,
    check_flyable,
    combine_reports,
    conditional_presence,
    exact_outcome,
    exact_report,
    monte_carlo,
)
from uavthreat_env.grid import SquareGrid
from uavthreat_env.risk import RiskMap
from uavthreat_env.validation import check_cell_ids

from .evaluation_cases import LOWER, SEC7, UPPER

LINE = SquareGrid(1, 4)
REVISIT = [0, 1, 2, 3, 2, 3]  # arrives at its first visit of cell 3


@pytest.mark.parametrize("model", ["latent", "independent"])
@pytest.mark.parametrize(
    "evaluate",
    [
        exact_outcome,
        exact_report,
        lambda r, p: conditional_presence(r, p, 0),
        lambda r, p: monte_carlo(r, p, 10, seed=0, progress=False),
    ],
    ids=["exact_outcome", "exact_report", "conditional_presence", "monte_carlo"],
)
def test_evaluations__refuse_a_path_that_revisits_its_target(evaluate, model):
    risk = RiskMap.from_kill_probability(LINE, [0.0, 0.5, 0.5, 0.0], model=model)
    with pytest.raises(EvaluationError, match=r"paths\[1\] enters the target 3 before its last"):
        evaluate(risk, [[0, 1, 2, 3], REVISIT])


def test_exact_outcome__path_cut_at_its_first_visit_of_the_target_is_the_truth():
    risk = RiskMap.from_kill_probability(LINE, [0.0, 0.5, 0.5, 0.0], model="independent")
    assert exact_outcome(risk, [REVISIT[:4]]).tolist() == pytest.approx([0.75, 0.25])


def test_check_flyable__endpoints_and_impassable_cells_only_when_given():
    cells = [np.array(p, dtype=np.int64) for p in ([0, 1, 2], [1, 2])]
    check_flyable(cells)  # no mission given: any endpoints
    with pytest.raises(EvaluationError, match=r"paths\[1\] runs from cell 1 to 2"):
        check_flyable(cells, origin=0, target=2)
    with pytest.raises(EvaluationError, match=r"team\[0\] enters cell 1, which has P\(S\) = 1"):
        check_flyable(cells, p_kill=np.array([0.0, 1.0, 0.0]), name="team")
    with pytest.raises(EvaluationError, match=r"paths\[0\] enters the target 0 before"):
        check_flyable([np.array([0, 1, 0])])  # starts where it ends: arrived at take-off


# ----------------------------------------------------------------------------- MissionReport
def test_mission_report__refuses_a_distribution_that_contradicts_its_counts():
    with pytest.raises(
        EvaluationError, match=r"distribution\[0\]=0.5 is not counts\[0\] / episodes"
    ):
        MissionReport([0.5, 0.5], episodes=10, counts=[10, 0], method="monte-carlo")


def test_mission_report__counts_frequencies_and_exact_reports_are_accepted():
    counts = np.array([1, 2, 4])
    rep = MissionReport(counts / 7, episodes=7, counts=counts, method="monte-carlo")
    assert rep.interval(1)[0] <= rep.p_at_least(1) <= rep.interval(1)[1]
    MissionReport([0.25, 0.75])  # exact: no counts to agree with
    pooled = combine_reports([rep, monte_carlo(SEC7, [UPPER, LOWER], 50, seed=0)])
    assert pooled.distribution.tolist() == (pooled.counts / pooled.episodes).tolist()


def test_mission_report__counts_above_int64_are_reported_as_given():
    with pytest.raises(EvaluationError, match="9223372036854775808 above 2\\*\\*63 - 1"):
        MissionReport([0.5, 0.5], episodes=2**64, counts=[2**63, 2**63])


# ----------------------------------------------------------------------------- uint64 values
def test_exact_outcome__a_uint64_id_is_reported_as_given():
    risk = RiskMap.from_kill_probability(SquareGrid(3, 3), np.zeros(9))
    with pytest.raises(EvaluationError, match=f"cell id {2**64 - 1}, outside"):
        exact_outcome(risk, [np.array([0, 2**64 - 1], dtype=np.uint64)])


def test_check_cell_ids__a_uint64_id_is_reported_as_given():
    with pytest.raises(ValueError, match=f"cell id {2**63} outside"):
        check_cell_ids("cells", np.array([[1, 2**63]], dtype=np.uint64), 4, ndim=None)


def test_vector_env_step__a_uint64_action_is_reported_as_given():
    v = gymnasium.make_vec(
        "uavthreat/UAVThreat-v0",
        num_envs=2,
        vectorization_mode="vector_entry_point",
        scenario="tiny",
    )
    v.reset(seed=0)
    with pytest.raises(SimError, match=f"actions\\[0\\]={2**64 - 1} is outside"):
        v.step(np.array([2**64 - 1, 0], dtype=np.uint64))
    v.close()
