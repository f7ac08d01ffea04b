"""The ``barrier`` scenario of the mission evaluation (§7).

``barrier``  :func:`barrier`, a threat band across the whole region that every route must
             cross: on a map with a threat-free route no team strategy loses anything, so
             this is where the §7 trade-off between same and diverse paths shows.
"""

from __future__ import annotations

import numpy as np

from ..risk import RiskMap
from ..scenario import Scenario, ScenarioError
from ..validation import check_int, check_probability
from .common import check_model, make_grid, scenario_rng

__all__ = ["barrier"]


# The parameters every factory shares (rows, cols, seed, grid, model, n_uavs) make this list
# alike in shape to others (random_areas, the networks'); they mean different things here.
def barrier(
    rows: int = 30,
    cols: int = 30,
    band_rows: int = 3,
    p_low: float = 0.05,
    p_high: float = 0.15,
    seed: int = 0,
    grid: str = "square8",
    model: str = "latent",
    n_uavs: int = 3,
) -> Scenario:
    """A band of ``band_rows`` full rows of threat cells across the middle of the region.

    Every cell of the band gets P(S_i) uniform in ``[p_low, p_high)`` (Eq. 2 via
    :meth:`RiskMap.from_kill_probability`), zero elsewhere, so every route enters at least
    ``band_rows`` band cells. The origin is the bottom-right cell ``(rows-1, cols-1)``, the
    target ``(0, 0)``.

    Examples
    --------
    >>> sc = barrier(seed=1)
    >>> sc.grid.shape, sc.origin, sc.target, bool((sc.risk.p_kill.reshape(30, 30)[13:16] > 0).all())
    ((30, 30), (29, 29), (0, 0), True)
    """
    g = make_grid(grid, rows, cols, 1.0)
    # alike in shape to Grid.neighbor's check of its direction, another check: kept apart
    band_rows = check_int(
        "band_rows",
        band_rows,
        lo=1,
        hi=g.rows - 2,
        hint=f"give the band's height in rows, in [1, rows - 2 = {g.rows - 2}]",
        error=ScenarioError,
    )
    p_low = check_probability("p_low", p_low, error=ScenarioError)
    p_high = check_probability("p_high", p_high, error=ScenarioError)
    if not p_low <= p_high < 1.0:
        raise ScenarioError(
            f"p_low={p_low!r}, p_high={p_high!r}: give 0 <= p_low <= p_high < 1 (a band of "
            "P(S) = 1 would be impassable)."
        )
    rng = scenario_rng(seed)
    p = np.zeros((g.rows, g.cols))
    top = (g.rows - band_rows) // 2
    p[top : top + band_rows] = rng.uniform(p_low, p_high, size=(band_rows, g.cols))
    risk = RiskMap.from_kill_probability(g, p.reshape(-1), check_model(model))
    return Scenario(
        g,
        risk,
        (g.rows - 1, g.cols - 1),
        (0, 0),
        n_uavs=n_uavs,
        time_limit=g.n_cells,
        name="barrier",
    )
