"""Bad inputs that used to give a wrong number or a misleading message: a path that reaches its
target and flies on (exact evaluation), a Monte Carlo report whose distribution contradicts
its counts, and unsigned ids or counts above 2**63 reported as their int64 wrap."""

from __future__ import annotations

import numpy as np
import pytest

from uavthreat_env.evaluation import (
    EvaluationError,
    check_flyable,
    conditional_presence,
    exact_outcome,
    exact_report,
    monte_carlo,
)
from uavthreat_env.grid import SquareGrid
from uavthreat_env.risk import RiskMap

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
