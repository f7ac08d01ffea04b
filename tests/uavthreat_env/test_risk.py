"""The probability map: Eq. 1 posterior, Eq. 2 kill probability, the two risk models, errors."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.fuzzing import examples
from uavthreat_env import RiskMap, RiskMapError, SquareGrid, occupancy_posterior
from uavthreat_env.exact import exact_outcome
from uavthreat_env.risk import check_risk_map


def eq1_literal(readings, prior):
    """Eq. 1 exactly as printed in the paper."""
    r = np.asarray(readings, dtype=float)
    odds = r[0] / (1 - r[0])
    for rj in r[1:]:
        odds = odds * (rj / (1 - rj)) * ((1 - prior) / prior)
    return 1 - 1 / (1 + odds)


@settings(max_examples=examples(200), deadline=None)
@given(
    st.lists(st.floats(0.01, 0.99), min_size=1, max_size=6),
    st.floats(0.05, 0.95),
)
def test_occupancy_posterior__equals_eq1_as_printed(readings, prior):
    got = occupancy_posterior(np.array(readings)[:, None], prior)
    assert got.shape == (1,)
    assert got[0] == pytest.approx(eq1_literal(readings, prior), rel=1e-9, abs=1e-12)


def test_occupancy_posterior__vectorised_over_cells_and_stable():
    rng = np.random.default_rng(0)
    readings = rng.uniform(0.01, 0.99, size=(5, 4, 3))
    got = occupancy_posterior(readings, prior=0.3)
    assert got.shape == (4, 3)
    for i in range(4):
        for j in range(3):
            assert got[i, j] == pytest.approx(eq1_literal(readings[:, i, j], 0.3))
    # many confident readings: the literal product overflows to nan, log-odds does not
    many = np.full((2000, 1), 0.999)
    assert occupancy_posterior(many, 0.5)[0] == 1.0 or occupancy_posterior(many, 0.5)[0] > 1 - 1e-12
    assert occupancy_posterior(np.full((2000, 1), 0.001), 0.5)[0] < 1e-12


def test_occupancy_posterior__prior_reading_is_uninformative_and_no_reading_gives_prior():
    assert occupancy_posterior([[0.7], [0.2], [0.2]], prior=0.2)[0] == pytest.approx(0.7)
    np.testing.assert_allclose(
        occupancy_posterior(np.empty((0, 3)), prior=[0.1, 0.2, 0.3]), [0.1, 0.2, 0.3]
    )


def test_occupancy_posterior__certain_readings_are_exact():
    got = occupancy_posterior([[1.0, 0.0, 0.4], [0.3, 0.6, 0.4]], prior=0.4)
    assert got[0] == 1.0 and got[1] == 0.0 and got[2] == pytest.approx(0.4)


@pytest.mark.parametrize(
    "readings, prior, match",
    [
        ([[0.5]], 0.0, "prior has value 0.0"),
        ([[0.5]], 1.0, "prior has value 1.0"),
        ([[1.2]], 0.5, r"readings\[0, 0\] is 1.2"),
        ([[0.2, np.nan]], 0.5, r"readings\[0, 1\] is nan"),
        ([[1.0], [0.0]], 0.5, r"contradict each other at cell \[0\]"),
        (0.3, 0.5, "readings is a scalar"),
    ],
)
def test_occupancy_posterior__bad_input(readings, prior, match):
    with pytest.raises(RiskMapError, match=match):
        occupancy_posterior(readings, prior)


def test_riskmap__eq2_and_per_entry_kill_probabilities():
    grid = SquareGrid(2, 2)
    p = np.array([[0.0, 0.5], [1.0, 0.2]])
    risk = RiskMap(
        grid, p, p_detect_given_threat=0.9, p_detect_given_clear=0.05, p_kill_given_detect=0.6
    )
    expected = 0.6 * (0.9 * p.reshape(-1) + 0.05 * (1 - p.reshape(-1)))
    np.testing.assert_allclose(risk.p_kill, expected)
    np.testing.assert_allclose(risk.p_kill_if_threat, 0.54)
    np.testing.assert_allclose(risk.p_kill_if_clear, 0.03)
    assert risk.p_kill.flags.writeable is False
    assert risk.model is None


@pytest.mark.parametrize("model", ["latent", "independent"])
def test_riskmap__from_kill_probability_models(model):
    grid = SquareGrid(3, 4)
    p = np.linspace(0, 1, 12).reshape(3, 4)
    risk = RiskMap.from_kill_probability(grid, p, model=model)
    np.testing.assert_allclose(risk.p_kill, p.reshape(-1))
    assert risk.model == model
    if model == "latent":  # the adversary is there with P(S) and kills surely
        np.testing.assert_allclose(risk.p_occupied, p.reshape(-1))
        np.testing.assert_allclose(risk.p_kill_if_threat, 1.0)
    else:  # every entry kills independently with P(S)
        np.testing.assert_allclose(risk.p_occupied, 1.0)
        np.testing.assert_allclose(risk.p_kill_if_threat, p.reshape(-1))
    assert risk.impassable.tolist() == [False] * 11 + [True]
    flat = RiskMap.from_kill_probability(grid, p.reshape(-1), model=model)
    assert flat.equals(risk)


def test_riskmap__survival_is_eq3_and_with_p_kill_keeps_model():
    grid = SquareGrid(1, 4)
    risk = RiskMap.from_kill_probability(grid, [0.1, 0.2, 0.0, 0.5], model="independent")
    assert risk.survival([0, 1, 2, 3]) == pytest.approx(0.9 * 0.8 * 1.0 * 0.5)
    changed = risk.with_p_kill([2], 0.3)
    assert changed.model == "independent"
    assert changed.p_kill.tolist() == pytest.approx([0.1, 0.2, 0.3, 0.5])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (
            {"p_occupied": [[0.1, 0.2], [np.nan, 0.1]]},
            r"p_occupied at cell 2 \(row 1, col 0\) is nan",
        ),
        (
            {"p_detect_given_threat": [0.5, 0.5, 1.5, 0.5]},
            r"p_detect_given_threat at cell 2 \(row 1, col 0\) is 1.5",
        ),
        ({"p_kill_given_detect": -0.1}, "p_kill_given_detect at cell 0 .* is -0.1"),
        ({"p_detect_given_clear": np.zeros(5)}, r"p_detect_given_clear has shape \(5,\)"),
        ({"p_occupied": "high"}, "p_occupied='high' is not numeric"),
    ],
)
def test_riskmap__bad_input_names_argument_and_first_bad_cell(kwargs, match):
    args = {
        "p_occupied": 0.1,
        "p_detect_given_threat": 0.9,
        "p_detect_given_clear": 0.0,
        "p_kill_given_detect": 1.0,
    }
    args.update(kwargs)
    with pytest.raises(RiskMapError, match=match):
        RiskMap(SquareGrid(2, 2), **args)


def test_riskmap__from_kill_probability_bad_model_and_values():
    with pytest.raises(RiskMapError, match="model='both' is unknown"):
        RiskMap.from_kill_probability(SquareGrid(2, 2), 0.1, model="both")
    with pytest.raises(RiskMapError, match=r"p_kill at cell 3 \(row 1, col 1\) is 2.0"):
        RiskMap.from_kill_probability(SquareGrid(2, 2), [0, 0, 0, 2.0])


# --------------------------------------------------------------------------- argument checks
GRID_2x2 = SquareGrid(2, 2)


@pytest.mark.parametrize(
    "cells, match",
    [
        ([0, 1.7], "cells has entries of type float64"),
        (np.array([1.0, 2.0]), "floats are not truncated"),
        ([True, False], "cells has entries of type bool"),
        ([0, 4], "cell id 4 outside"),
        ([-1], "cell id -1 outside"),
    ],
)
def test_riskmap__survival_and_with_p_kill_refuse_bad_cell_ids(cells, match):
    risk = RiskMap.from_kill_probability(GRID_2x2, [0.1, 0.2, 0.3, 0.4])
    with pytest.raises(RiskMapError, match=match):
        risk.survival(cells)
    with pytest.raises(RiskMapError, match=match):
        risk.with_p_kill(cells, 0.5)


def test_riskmap__survival_accepts_numpy_ints_ranges_and_empty():
    risk = RiskMap.from_kill_probability(GRID_2x2, [0.1, 0.2, 0.3, 0.4])
    assert risk.survival(np.array([0, 3], dtype=np.int32)) == pytest.approx(0.9 * 0.6)
    assert risk.survival(range(2)) == pytest.approx(0.9 * 0.8)
    assert risk.survival(np.int64(1)) == pytest.approx(0.8)
    assert risk.survival([]) == 1.0


@pytest.mark.parametrize(
    "p_kill, match",
    [
        (0.3 + 0.1j, "p_kill has dtype complex128"),
        (1.5, "outside"),
        ([0.1, 0.2, 0.3], "p_kill has shape"),
        ("x", "p_kill has dtype"),
    ],
)
def test_riskmap__with_p_kill_refuses_bad_values(p_kill, match):
    risk = RiskMap.from_kill_probability(GRID_2x2, 0.1)
    with pytest.raises(RiskMapError, match=match):
        risk.with_p_kill([0, 1], p_kill)


def test_riskmap__with_p_kill_sets_one_value_per_cell():
    risk = RiskMap.from_kill_probability(GRID_2x2, 0.1).with_p_kill([3, 0], [0.4, 0.2])
    assert risk.p_kill.tolist() == pytest.approx([0.2, 0.1, 0.1, 0.4])


@pytest.mark.parametrize(
    "values, match",
    [
        (np.array([0.1, 0.2, 0.3, 0.4], dtype=complex), "p_occupied has dtype complex128"),
        ([0.1, 0.2j, 0.3, 0.4], "p_occupied has dtype complex128"),
        (np.array([True, False, True, False]), "p_occupied has dtype bool"),
        (True, "p_occupied has dtype bool"),
        ([0.1, None, 0.3, 0.4], r"p_occupied at cell 1 \(row 0, col 1\) is nan"),
        ("0.5", "p_occupied='0.5' is not numeric"),
        ([0.1, "0.2", 0.3, 0.4], "is not numeric"),
        ([0.1, [0.2], 0.3, 0.4], "is not numeric"),
    ],
)
def test_riskmap__refuses_complex_and_bool_probabilities(values, match):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # refused outright, not converted with a ComplexWarning
        with pytest.raises(RiskMapError, match=match):
            RiskMap(GRID_2x2, values, 1.0, 0.0, 1.0)


def test_riskmap__from_kill_probability_and_posterior_refuse_complex():
    with pytest.raises(RiskMapError, match="p_kill has dtype complex"):
        RiskMap.from_kill_probability(GRID_2x2, [0.1, 0.2, 0.3, 0.4 + 0j])
    with pytest.raises(RiskMapError, match="readings has dtype complex"):
        occupancy_posterior([[0.5 + 0.1j]], prior=0.5)
    with pytest.raises(RiskMapError, match="prior has dtype complex"):
        occupancy_posterior([[0.5]], prior=0.5 + 0j)


def test_check_risk_map__names_the_argument_and_raises_the_given_error():
    risk = RiskMap.from_kill_probability(GRID_2x2, 0.1)
    assert check_risk_map(risk) is risk
    with pytest.raises(RiskMapError, match=r"belief=3 is not a RiskMap"):
        check_risk_map(3, "belief")

    class PlanError(ValueError):
        pass

    with pytest.raises(PlanError, match="risk=None is not a RiskMap"):
        check_risk_map(None, error=PlanError)


def test_risk_map__a_numpy_string_names_the_model():
    """``numpy.str_`` (what indexing an array of names gives) is a string: it names the model as
    the plain string does (it was refused as unknown); ``True`` still does not pass for 1."""
    from uavthreat_env.validation import check_choice

    g = SquareGrid(2, 2)
    for model in ("latent", "independent"):
        risk = RiskMap.from_kill_probability(g, [0.1] * 4, model=np.array([model])[0])
        assert risk.model == model and type(risk.model) is str
    assert check_choice("k", np.str_("a"), ["a", 1]) == "a"
    with pytest.raises(ValueError, match="k=True is unknown"):
        check_choice("k", True, ["a", 1])


@pytest.mark.parametrize("model", ["latent", "independent", "general"])
def test_survival__a_cell_entered_twice_counts_its_presence_once(model):
    """A walk back into a cell: presence drawn once, each entry detected again given it."""
    grid = SquareGrid(2, 2)
    if model == "general":
        risk = RiskMap(grid, [0.4, 0.2, 0.3, 0.0], 0.7, 0.1, 0.8)
    else:
        risk = RiskMap.from_kill_probability(grid, [0.4, 0.2, 0.3, 0.0], model)
    walk = [0, 1, 0, 1, 0, 3]  # cell 0 entered 3 times, cell 1 twice
    by_cell = {
        u: risk.p_occupied[u] * (1 - risk.p_kill_if_threat[u]) ** m
        + (1 - risk.p_occupied[u]) * (1 - risk.p_kill_if_clear[u]) ** m
        for u, m in [(0, 3), (1, 2), (3, 1)]
    }
    assert risk.survival(walk) == pytest.approx(math.prod(by_cell.values()), rel=1e-13)
    assert risk.survival(walk) == pytest.approx(exact_outcome(risk, [walk])[1], rel=1e-12)
    once = (1 - risk.p_kill[[0, 1, 3]]).prod()
    if model == "latent":  # a second entry adds no risk
        assert risk.survival(walk) == pytest.approx(once, rel=1e-13)
    elif model == "independent":  # every entry is a new draw
        assert risk.survival(walk) == pytest.approx(0.6**3 * 0.8**2, rel=1e-13)
    else:  # between one draw per cell and a fresh draw per entry (Jensen)
        each_entry = (1 - risk.p_kill[[0, 1, 3]]) ** np.array([3, 2, 1])
        assert each_entry.prod() < risk.survival(walk) < once


def test_riskmap__a_bool_among_probabilities_is_refused():
    """numpy reads [True, 0.1] as float64 [1.0, 0.1]: the check looks at the entries."""
    with pytest.raises(RiskMapError, match="p_kill holds a bool"):
        RiskMap.from_kill_probability(SquareGrid(1, 2), [True, 0.1])
    with pytest.raises(RiskMapError, match="holds a bool"):
        RiskMap(SquareGrid(1, 2), [[0.5, False]], 1.0, 0.0, 1.0)


def test_occupancy_posterior__a_prior_may_not_stretch_the_readings_cells():
    """The result has the cell shape of readings[0]: a (4, 1) prior for (3,) cells is refused."""
    with pytest.raises(RiskMapError, match=r"prior has shape \(4, 1\) and readings \(2, 3\)"):
        occupancy_posterior(np.full((2, 3), 0.7), prior=np.full((4, 1), 0.5))
    with pytest.raises(RiskMapError, match=r"prior has shape \(3,\) and readings \(2,\)"):
        occupancy_posterior([0.7, 0.6], prior=[0.5, 0.5, 0.5])  # one cell, two readings
    assert occupancy_posterior(np.full((2, 3), 0.7), prior=np.full(3, 0.5)).shape == (3,)
    assert occupancy_posterior(np.zeros((0,)), prior=np.full(3, 0.2)).tolist() == [0.2] * 3
