"""The planning page in a real browser: Playwright driving headless Chromium (Debian's package).

Each test takes a screenshot of the state it checks (into its tmp dir, and into
``$UAVTHREAT_SCREENSHOTS`` when set). With ``UAVTHREAT_UPDATE_SCREENSHOT=1`` the side-by-side
view of the §8 map is also written to ``docs/web.png`` (the README's picture).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import uavthreat_env
from baselines import ReferencePolicy
from planners.team.strategies import STRATEGIES, team_paths
from uavthreat_env import RiskMap
from uavthreat_env.evaluation import exact_outcome
from uavthreat_env.scenarios import load_scenario, make_scenario

from .helpers import shot

DOCS_PNG = Path(__file__).resolve().parents[3] / "docs" / "web.png"
MODELS = ("latent", "independent")


def planned(page) -> int:
    return int(page.evaluate("document.body.dataset.planned"))


def wait_replanned(page, before: int) -> int:
    page.wait_for_function(
        f"Number(document.body.dataset.planned) > {before} && !window.app.inflight "
        "&& window.app.pending === null"
    )
    return planned(page)


def set_value(page, testid: str, value: object) -> None:
    """Fill an input and fire its change event (as leaving the field does)."""
    page.fill(f"[data-testid={testid}]", str(value))
    page.dispatch_event(f"[data-testid={testid}]", "change")


def click_cell(page, cell: int) -> None:
    x, y = page.evaluate(f"window.app.cellToClient({cell})")
    page.mouse.click(x, y)


def table_values(page) -> dict:
    """{(strategy, model, method, kind, j): float} from the drawn table's cells."""
    return page.evaluate(
        """() => {
        const out = {};
        for (const tr of document.querySelectorAll('#table tbody tr[data-strategy]')) {
          for (const td of tr.querySelectorAll('td[data-kind]')) {
            out[[tr.dataset.strategy, tr.dataset.model, tr.dataset.method, td.dataset.kind,
                 td.dataset.j].join('|')] = [Number(td.dataset.value), td.textContent];
          }
        }
        return out;
    }"""
    )


def check_table(page, risk_p: np.ndarray, grid, strategies, paths_by_strategy, m: int) -> None:
    values = table_values(page)
    for strategy in strategies:
        paths = paths_by_strategy[strategy]
        for model in MODELS:
            want = exact_outcome(RiskMap.from_kill_probability(grid, risk_p, model), paths)
            for j in range(m + 1):
                value, text = values[f"{strategy}|{model}|exact|exactly|{j}"]
                assert value == pytest.approx(want[j], abs=1e-15)
                assert text == f"{want[j]:.6f}"
            for k in range(1, m + 1):
                value, _ = values[f"{strategy}|{model}|exact|at-least|{k}"]
                assert value == pytest.approx(min(1.0, want[k:].sum()), abs=1e-15)


def test_page__paper_table_equals_exact_outcome(page, tmp_path):
    sc = make_scenario("paper")
    # the page opens on §8 with 3 UAVs, c = 0.1, penalty 1, k = 1
    plans = {
        s: team_paths(
            sc.risk,
            sc.origin,
            sc.target,
            3,
            s,
            c=0.1,
            penalty=1.0 if s == "sequential-penalty" else None,
            k=1,
        )
        for s in STRATEGIES
    }
    check_table(page, sc.risk.p_kill, sc.grid, ["sequential-penalty"], plans, 3)
    shot(page, tmp_path, "paper.png")
    before = planned(page)
    page.select_option("[data-testid=strategy]", "all")
    wait_replanned(page, before)
    assert page.locator("canvas[data-strategy]").count() == len(STRATEGIES)
    check_table(page, sc.risk.p_kill, sc.grid, STRATEGIES, plans, 3)
    assert page.locator("#chart svg rect").count() == len(STRATEGIES) * 2 * 3
    shot(page, tmp_path, "paper-all.png", full_page=True)
    if os.environ.get("UAVTHREAT_UPDATE_SCREENSHOT"):
        page.screenshot(path=DOCS_PNG)


def test_page__painting_a_threat_across_the_path_moves_the_plan(page, tmp_path):
    before = planned(page)
    set_value(page, "n_uavs", 1)
    before = wait_replanned(page, before)
    path = page.evaluate("window.app.plan.plans['sequential-penalty'].paths[0]")
    cell = path[len(path) // 2]
    page.check("[data-testid=tool-paint]")
    page.fill("[data-testid=brush]", "1")
    page.fill("[data-testid=pvalue]", "0.95")
    click_cell(page, cell)
    wait_replanned(page, before)
    p = np.array(page.evaluate("Array.from(window.app.mission.p_kill)"))
    assert p[cell] == 0.95
    new = page.evaluate("window.app.plan.plans['sequential-penalty'].paths[0]")
    assert cell not in new and new != path
    sc = make_scenario("paper")
    assert new[0] == sc.origin_cell and new[-1] == sc.target_cell
    changed = np.flatnonzero(p != sc.risk.p_kill)
    assert cell in changed and np.all(p[changed] == 0.95)
    check_table(page, p, sc.grid, ["sequential-penalty"], {"sequential-penalty": [new]}, 1)
    shot(page, tmp_path, "painted.png")


def test_page__origin_and_target_are_set_by_clicking(page, tmp_path):
    cols = 30
    before = planned(page)
    page.check("[data-testid=tool-origin]")
    click_cell(page, 5 * cols + 25)
    before = wait_replanned(page, before)
    page.check("[data-testid=tool-target]")
    click_cell(page, 25 * cols + 3)
    wait_replanned(page, before)
    assert page.evaluate("window.app.mission.origin") == [5, 25]
    assert page.evaluate("window.app.mission.target") == [25, 3]
    for path in page.evaluate("window.app.plan.plans['sequential-penalty'].paths"):
        assert path[0] == 5 * cols + 25 and path[-1] == 25 * cols + 3
    shot(page, tmp_path, "endpoints.png")


def test_page__replay_of_the_dynamic_scenario_runs_to_the_end(page, tmp_path):
    before = planned(page)
    page.select_option("[data-testid=scenario]", "paper-dynamic")
    page.click("[data-testid=load]")
    before = wait_replanned(page, before)
    set_value(page, "n_uavs", 2)
    wait_replanned(page, before)
    page.fill("[data-testid=sim-seed]", "3")
    page.click("[data-testid=fly]")
    page.wait_for_function("window.app.replay !== null")
    page.click("[data-testid=step]")
    assert page.evaluate("window.app.replay.index") == 1
    page.evaluate("window.app.replayInterval = 5")
    page.click("[data-testid=play]")
    page.wait_for_function("document.body.dataset.replayEnd === 'true'")
    assert "(end)" in page.inner_text("[data-testid=replay-info]")
    frames = page.evaluate(
        "window.app.replay.frames.map(f => ({p: f.positions, b: !!(f.belief || f.belief_changes), r: f.report}))"
    )
    # the same episode on the library (the pilot takes the page's c = 0.1 and penalty 1):
    # the page shows the simulator's real steps
    env = uavthreat_env.parallel_env(scenario="paper-dynamic", n_uavs=2, show_truth=True)
    policy = ReferencePolicy("sequential-penalty", penalty=1.0, c=0.1)
    obs, _ = env.reset(seed=3)
    positions = [env.sim.position[0].tolist()]
    while env.agents:
        actions, _ = policy.predict({a: obs[a] for a in env.agents})
        obs, *_ = env.step(actions)
        positions.append(env.sim.position[0].tolist())
    assert [f["p"] for f in frames] == positions
    step = make_scenario("paper-dynamic").events[0].step
    assert frames[step]["b"] and frames[step]["r"]
    shot(page, tmp_path, "replay-end.png")
    page.fill("[data-testid=frame]", str(step))
    page.dispatch_event("[data-testid=frame]", "input")
    assert "report: the map changed" in page.inner_text("[data-testid=replay-info]")
    shot(page, tmp_path, "replay-event.png")


def test_page__save_and_reload_a_painted_map(page, live_root, tmp_path):
    before = planned(page)
    page.check("[data-testid=tool-paint]")
    page.fill("[data-testid=brush]", "2")
    page.fill("[data-testid=pvalue]", "0.6")
    click_cell(page, 15 * 30 + 10)
    wait_replanned(page, before)
    painted = np.array(page.evaluate("Array.from(window.app.mission.p_kill)"))
    page.fill("[data-testid=file]", "maps/browser.npz")
    page.click("[data-testid=save]")
    page.wait_for_function("document.body.dataset.saved === 'maps/browser.npz'")
    np.testing.assert_array_equal(
        load_scenario(live_root / "maps" / "browser.npz").risk.p_kill, painted
    )
    before = planned(page)
    page.select_option("[data-testid=scenario]", "tiny")
    page.click("[data-testid=load]")
    before = wait_replanned(page, before)
    assert page.evaluate("window.app.mission.grid.rows") == 5
    page.click("[data-testid=load-file]")
    wait_replanned(page, before)
    np.testing.assert_array_equal(
        np.array(page.evaluate("Array.from(window.app.mission.p_kill)")), painted
    )
    shot(page, tmp_path, "reloaded.png")
    # the same file uploaded from the user's disk, and downloaded back
    before = planned(page)
    page.set_input_files("[data-testid=upload]", str(live_root / "maps" / "browser.npz"))
    wait_replanned(page, before)
    np.testing.assert_array_equal(
        np.array(page.evaluate("Array.from(window.app.mission.p_kill)")), painted
    )
    with page.expect_download() as info:
        page.click("[data-testid=download]")
    np.testing.assert_array_equal(load_scenario(info.value.path()).risk.p_kill, painted)
    with page.expect_download() as info:
        page.click("[data-testid=export]")
    html = Path(info.value.path()).read_text()
    assert "data:image/png;base64," in html and "https://" not in html


def test_page__readings_go_through_eq1_and_bad_input_is_shown(page, tmp_path):
    from uavthreat_env import occupancy_posterior

    page.check("[data-testid=tool-readings]")
    set_value(page, "readings", "0.9, 0.8")
    set_value(page, "prior", "0.2")
    set_value(page, "lethality", "0.5")
    want = 0.5 * float(occupancy_posterior([[0.9], [0.8]], 0.2)[0])
    page.wait_for_function(f"Math.abs(window.app.fused - {want}) < 1e-12")
    before = planned(page)
    page.fill("[data-testid=brush]", "0")
    click_cell(page, 10 * 30 + 10)
    wait_replanned(page, before)
    assert page.evaluate("window.app.mission.p_kill[310]") == pytest.approx(want, abs=1e-15)
    page.fill("[data-testid=params]", "rows=900")
    page.click("[data-testid=load]")
    page.wait_for_function("document.getElementById('status').classList.contains('error')")
    assert "rows=900" in page.inner_text("[data-testid=status]")
    shot(page, tmp_path, "error.png")


def test_page__monte_carlo_check_shows_progress_and_the_library_numbers(page, tmp_path):
    from uavthreat_env.evaluation import monte_carlo

    page.fill("[data-testid=episodes]", "3000")
    page.fill("[data-testid=mc-seed]", "7")
    page.click("[data-testid=mc]")
    page.wait_for_function("!document.getElementById('mc-progress').hidden")
    page.wait_for_function("window.app.mc !== null")
    # progress per simulator batch: 3000 episodes are one batch per model here
    assert page.evaluate("document.getElementById('mc-progress').value") == 2
    assert page.evaluate("document.getElementById('mc-progress').max") == 2
    assert "done: 3000 episodes per strategy and model" in page.inner_text("[data-testid=mc-text]")
    paths = page.evaluate("window.app.plan.plans['sequential-penalty'].paths")
    chunk = page.evaluate("window.app.mcSettings.chunk_size")
    sc = make_scenario("paper")
    values = table_values(page)
    for model in MODELS:
        risk = RiskMap.from_kill_probability(sc.grid, sc.risk.p_kill, model)
        rep = monte_carlo(risk, paths, 3000, seed=7, chunk_size=chunk)
        for j in range(4):
            value, _ = values[f"sequential-penalty|{model}|monte-carlo|exactly|{j}"]
            assert value == rep.distribution[j]
    shot(page, tmp_path, "monte-carlo.png", full_page=True)


@pytest.mark.parametrize(
    "params", [{"grid": "hex", "rows": 13, "cols": 17}, {"rows": 8, "cols": 11, "cell_size": 2.5}]
)
def test_page__click_geometry_is_the_grid_of_uavthreat_env(page, params):
    """The page's cell under a point and cell centres are those of ``Grid.locate``/``centers``."""
    sc = make_scenario("random-areas", **params)
    grid = sc.grid
    rng = np.random.default_rng(0)
    xmin, xmax, ymin, ymax = grid.extent
    pts = np.column_stack(
        [rng.uniform(xmin - 1, xmax + 1, 400), rng.uniform(ymin - 1, ymax + 1, 400)]
    )
    spec = grid.spec()
    got = page.evaluate(
        "([g, pts]) => pts.map(([x, y]) => window.app.geometry.locate(g, x, y))",
        [spec, pts.tolist()],
    )
    np.testing.assert_array_equal(got, grid.locate(pts))
    centers = page.evaluate(
        "([g, n]) => Array.from({length: n}, (_, i) => window.app.geometry.center(g, i))",
        [spec, grid.n_cells],
    )
    np.testing.assert_allclose(centers, grid.centers, atol=1e-12)
    assert page.evaluate("(g) => window.app.geometry.extent(g)", spec) == pytest.approx(
        list(grid.extent)
    )
    # and a click on a cell of the drawn map sets the origin there
    before = planned(page)
    page.fill("[data-testid=params]", " ".join(f"{k}={v}" for k, v in params.items()))
    page.select_option("[data-testid=scenario]", "random-areas")
    page.click("[data-testid=load]")
    before = wait_replanned(page, before)
    page.check("[data-testid=tool-origin]")
    cell = grid.index(grid.rows // 2, grid.cols // 3)
    click_cell(page, cell)
    wait_replanned(page, before)
    assert page.evaluate("window.app.mission.origin") == list(grid.row_col(cell))
