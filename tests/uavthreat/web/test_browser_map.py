"""Map interaction in headless Chromium: zoom and pan, hover readout, dragging origin and target,
undo and redo, layer toggles, keyboard-only planning, and numbers that belong to their plan."""

from __future__ import annotations

import numpy as np
import pytest

from planners.team.strategies import team_paths
from uavthreat_env.scenarios import make_scenario

from .helpers import shot
from .test_browser import check_table, click_cell, planned, set_value, table_values, wait_replanned

COLS = 30  # the §8 map


def viewport(page) -> dict:
    return page.evaluate(
        "({zoom: app.views.viewport.zoom, cx: app.views.viewport.cx, cy: app.views.viewport.cy})"
    )


#: RGBA of the first view's canvas at a cell's centre.
PIXEL = """(cell) => {
    const v = app.views.list[0], [x, y] = app.cellToClient(cell), r = v.canvas.getBoundingClientRect();
    const px = Math.round((x - r.left) * v.dpr), py = Math.round((y - r.top) * v.dpr);
    return Array.from(v.canvas.getContext('2d').getImageData(px, py, 1, 1).data);
}"""


def pixel(page, cell: int) -> list[int]:
    """RGBA of the first view's canvas at a cell's centre."""
    return page.evaluate(PIXEL, cell)


def redrawn(page, cell: int, *, other_than=None, rgb=None) -> list[int]:
    """The pixel at ``cell`` once the view is redrawn: once it differs from ``other_than``
    (RGBA), or once its RGB is ``rgb`` (up to 10 s: a redraw waits for a frame, later under
    load); the pixel as it is then, for the caller's assertion."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    if other_than is not None:
        test = "JSON.stringify(now) !== JSON.stringify(want)"
        want = other_than
    else:
        test = "JSON.stringify(now.slice(0, 3)) === JSON.stringify(want)"
        want = rgb
    try:
        page.wait_for_function(
            f"([cell, want]) => {{ const now = ({PIXEL})(cell); return {test}; }}",
            arg=[cell, want],
            timeout=10_000,
        )
    except PlaywrightTimeout:
        pass  # the caller's assertion says what the pixel is
    return pixel(page, cell)


def test_map__wheel_zooms_about_the_pointer_and_right_drag_pans(page, tmp_path):
    # the readout names the cell under the pointer, its P(S), and the end points
    sc = make_scenario("paper")
    cell = 7 * COLS + 9
    x, y = page.evaluate(f"app.cellToClient({cell})")
    page.mouse.move(x, y)
    text = page.inner_text("[data-testid=readout]")
    assert text.startswith(f"row 7, col 9 · P(S) {sc.risk.p_kill[cell]:.6f}")
    ox, oy = page.evaluate(f"app.cellToClient({sc.origin_cell})")
    page.mouse.move(ox, oy)
    assert "origin" in page.inner_text("[data-testid=readout]")
    cell = 12 * COLS + 17
    x, y = page.evaluate(f"app.cellToClient({cell})")
    page.mouse.move(x, y)
    page.mouse.wheel(0, -600)
    page.wait_for_function("app.views.viewport.zoom > 2")
    # the cell under the pointer stays under it
    x2, y2 = page.evaluate(f"app.cellToClient({cell})")
    assert abs(x2 - x) < 2 and abs(y2 - y) < 2
    assert page.evaluate("document.body.dataset.hover") == str(cell)
    shot(page, tmp_path, "zoomed")
    before = viewport(page)
    page.mouse.move(x, y)
    page.mouse.down(button="right")
    page.mouse.move(x + 80, y + 40, steps=4)
    page.mouse.up(button="right")
    after = viewport(page)
    assert (
        after["cx"] < before["cx"]
        and after["cy"] < before["cy"]
        and after["zoom"] == before["zoom"]
    )
    # a click on the zoomed map still lands on the right cell
    b = planned(page)
    page.check("[data-testid=tool-origin]")
    click_cell(page, 14 * COLS + 18)
    wait_replanned(page, b)
    assert page.evaluate("app.mission.origin") == [14, 18]
    page.click("[data-testid=zoom-fit]")
    assert viewport(page)["zoom"] == 1
    page.click("[data-testid=zoom-in]")
    assert viewport(page)["zoom"] == pytest.approx(1.5)
    shot(page, tmp_path, "panned")


def test_map__origin_and_target_are_dragged_and_undone(page, tmp_path):
    sc = make_scenario("paper")
    b = planned(page)
    ox, oy = page.evaluate(f"app.cellToClient({sc.origin_cell})")
    tx, ty = page.evaluate(f"app.cellToClient({20 * COLS + 24})")
    page.mouse.move(ox, oy)
    page.mouse.down()
    page.mouse.move(tx, ty, steps=6)
    shot(page, tmp_path, "dragging-origin")
    page.mouse.up()
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.origin") == [20, 24]
    assert page.input_value("[data-testid=origin-row]") == "20"
    p = np.array(page.evaluate("Array.from(app.mission.p_kill)"))
    np.testing.assert_array_equal(p, sc.risk.p_kill)  # a drag paints nothing
    for path in page.evaluate("app.plan.plans['sequential-penalty'].paths"):
        assert path[0] == 20 * COLS + 24
    gx, gy = page.evaluate(f"app.cellToClient({sc.target_cell})")
    nx, ny = page.evaluate(f"app.cellToClient({3 * COLS + 20})")
    page.mouse.move(gx, gy)
    page.mouse.down()
    page.mouse.move(nx, ny, steps=6)
    page.mouse.up()
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.target") == [3, 20]
    shot(page, tmp_path, "dragged")
    page.click("[data-testid=undo]")
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.target") == [2, 4]
    page.keyboard.press("Control+z")
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.origin") == [29, 29]
    page.keyboard.press("Control+y")
    wait_replanned(page, b)
    assert page.evaluate("app.mission.origin") == [20, 24]


def test_map__undo_and_redo_of_a_brush_stroke_give_back_the_exact_numbers(page, tmp_path):
    sc = make_scenario("paper")
    first = table_values(page)
    # the numbers are marked stale from the edit until the edit's plan arrives
    page.evaluate(
        "window.__stale = []; new MutationObserver(() => window.__stale.push("
        "document.body.dataset.stale)).observe(document.body, {attributes: true, "
        "attributeFilter: ['data-stale']})"
    )
    path = page.evaluate("app.plan.plans['sequential-penalty'].paths[0]")
    b = planned(page)
    page.fill("[data-testid=pvalue]", "0.95")
    a = page.evaluate(f"app.cellToClient({path[8]})")
    z = page.evaluate(f"app.cellToClient({path[14]})")
    page.mouse.move(*a)
    page.mouse.down()
    page.mouse.move(*z, steps=5)
    page.mouse.up()
    b = wait_replanned(page, b)
    seen = page.evaluate("window.__stale")
    assert seen[0] == "true" and seen[-1] == "false"
    painted = np.array(page.evaluate("Array.from(app.mission.p_kill)"))
    assert (painted == 0.95).sum() > 10
    assert page.evaluate("app.history.undo.length") == 1  # one stroke, one step
    page.click("[data-testid=undo]")
    b = wait_replanned(page, b)
    np.testing.assert_array_equal(
        np.array(page.evaluate("Array.from(app.mission.p_kill)")), sc.risk.p_kill
    )
    assert table_values(page) == first
    shot(page, tmp_path, "undone")
    page.click("[data-testid=redo]")
    wait_replanned(page, b)
    np.testing.assert_array_equal(
        np.array(page.evaluate("Array.from(app.mission.p_kill)")), painted
    )
    assert page.is_disabled("[data-testid=redo]") and not page.is_disabled("[data-testid=undo]")


def test_map__layers_toggle_paths_curves_and_the_map(page, tmp_path):
    path = page.evaluate("app.plan.plans['sequential-penalty'].paths[0]")
    cell = path[len(path) // 3]
    on = pixel(page, cell)
    page.uncheck("[data-testid=layer-paths]")
    page.uncheck("[data-testid=layer-curves]")
    off = redrawn(page, cell, other_than=on)
    assert on != off
    page.uncheck("[data-testid=layer-belief]")
    # a red cell, without the map
    assert redrawn(page, 4 * COLS + 12, rgb=[255, 255, 255])[:3] == [255, 255, 255]
    shot(page, tmp_path, "layers-off")
    page.check("[data-testid=layer-belief]")
    page.check("[data-testid=layer-paths]")
    page.check("[data-testid=layer-curves]")


def test_map__keyboard_only_planning(page, tmp_path):
    canvas = page.locator("canvas[data-testid=view]").first
    assert canvas.get_attribute("tabindex") == "0"
    label = canvas.get_attribute("aria-label")
    assert "Threat map" in label and "Arrow keys" in label
    # Tab from the zoom buttons reaches the map
    page.focus("[data-testid=redo]") if not page.is_disabled("[data-testid=redo]") else page.focus(
        "[data-testid=layer-threats]"
    )
    page.focus("[data-testid=layer-curves]")
    for _ in range(4):
        page.keyboard.press("Tab")
        if page.evaluate("document.activeElement.dataset.testid") == "view":
            break
    assert page.evaluate("document.activeElement.dataset.testid") == "view"
    b = planned(page)
    # the cursor starts at the origin (29, 29): to (20, 25), set the origin there
    for _ in range(9):
        page.keyboard.press("ArrowUp")
    for _ in range(4):
        page.keyboard.press("ArrowLeft")
    assert "row 20, col 25" in page.inner_text("[data-testid=readout]")
    page.keyboard.press("o")
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.origin") == [20, 25]
    # Shift+arrows: 5 cells; T sets the target
    page.keyboard.press("Shift+ArrowUp")
    page.keyboard.press("Shift+ArrowUp")
    page.keyboard.press("Shift+ArrowLeft")
    page.keyboard.press("t")
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.target") == [10, 20]
    # paint with P, erase with E, under the cursor (brush radius 2 cells)
    page.keyboard.press("ArrowDown")
    page.keyboard.press("ArrowDown")
    page.keyboard.press("p")
    b = wait_replanned(page, b)
    p = np.array(page.evaluate("Array.from(app.mission.p_kill)"))
    assert p[12 * COLS + 20] == 0.8 and p[12 * COLS + 22] == 0.8 and p[12 * COLS + 23] != 0.8
    page.keyboard.press("e")
    b = wait_replanned(page, b)
    assert page.evaluate(f"app.mission.p_kill[{12 * COLS + 20}]") == 0
    # zoom with + and back with 0
    page.keyboard.press("+")
    assert viewport(page)["zoom"] == pytest.approx(1.5)
    page.keyboard.press("0")
    assert viewport(page)["zoom"] == 1
    shot(page, tmp_path, "keyboard")
    # coordinate fields
    page.fill("[data-testid=origin-row]", "28")
    page.keyboard.press("Tab")
    b = wait_replanned(page, b)
    assert page.evaluate("app.mission.origin") == [28, 25]
    page.fill("[data-testid=target-col]", "99")
    page.keyboard.press("Tab")
    page.wait_for_function("document.getElementById('status').classList.contains('error')")
    assert "target must be a cell" in page.inner_text("[data-testid=status]")
    assert page.evaluate("app.mission.target") == [10, 20]
    for path in page.evaluate("app.plan.plans['sequential-penalty'].paths"):
        assert path[0] == 28 * COLS + 25 and path[-1] == 10 * COLS + 20


# ------------------------------------------------------------------------------ stale numbers
def _mc_rows(page) -> list:
    return page.evaluate(
        "Array.from(document.querySelectorAll('#table tr.mc')).map(tr => tr.dataset.strategy + '|' + tr.dataset.model)"
    )


def test_numbers__a_running_monte_carlo_never_shows_beside_a_new_plan(page, tmp_path):
    """The analyst's case: §8 map, 3 UAVs, 1,000,000 episodes, paint P(S) = 0.95 on the path
    while Monte Carlo runs."""
    page.fill("[data-testid=episodes]", "1000000")
    page.click("[data-testid=mc]")
    page.wait_for_function("app.mcJob !== null && document.getElementById('mc-progress').value > 0")
    b = planned(page)
    path = page.evaluate("app.plan.plans['sequential-penalty'].paths[0]")
    page.fill("[data-testid=pvalue]", "0.95")
    page.fill("[data-testid=brush]", "1")
    click_cell(page, path[len(path) // 2])
    wait_replanned(page, b)
    page.wait_for_function("document.body.dataset.mc === 'cancelled'")
    assert "the map changed" in page.inner_text("[data-testid=mc-text]")
    assert _mc_rows(page) == []
    new = page.evaluate("app.plan.plans['sequential-penalty'].paths")
    p = np.array(page.evaluate("Array.from(app.mission.p_kill)"))
    check_table(
        page, p, make_scenario("paper").grid, ["sequential-penalty"], {"sequential-penalty": new}, 3
    )
    with page.expect_download() as info:
        page.click("[data-testid=export]")
    html = open(info.value.path()).read()
    assert "Monte Carlo (" not in html and "not run" in html
    shot(page, tmp_path, "mc-cancelled-by-edit")


def test_numbers__monte_carlo_rows_follow_their_plan_through_undo(page, tmp_path):
    page.fill("[data-testid=episodes]", "2000")
    page.click("[data-testid=mc]")
    page.wait_for_function("document.body.dataset.mc === 'shown'")
    assert len(_mc_rows(page)) == 2
    assert page.locator("#chart g.errorbar").count() == 2 * 3  # both models, k = 1..3
    shot(page, tmp_path, "mc-shown")
    b = planned(page)
    path = page.evaluate("app.plan.plans['sequential-penalty'].paths[0]")
    page.fill("[data-testid=pvalue]", "0.9")
    click_cell(page, path[len(path) // 2])
    b = wait_replanned(page, b)
    assert _mc_rows(page) == [] and page.locator("#chart g.errorbar").count() == 0
    page.click("[data-testid=undo]")
    wait_replanned(page, b)
    assert len(_mc_rows(page)) == 2  # the same plan again: its Monte Carlo again
    with page.expect_download() as info:
        page.click("[data-testid=export]")
    assert "Monte Carlo (2000 episodes, seed 0" in open(info.value.path()).read()


def test_numbers__the_team_size_survives_loading_a_scenario(page):
    b = planned(page)
    set_value(page, "n_uavs", 3)
    # the 3-UAV replan first: counted late, it would pass for the load's plan below
    b = wait_replanned(page, b)
    page.select_option("[data-testid=scenario]", "paper")
    page.click("[data-testid=load]")
    b = wait_replanned(page, b)
    assert page.input_value("[data-testid=n_uavs]") == "3"
    assert page.evaluate("app.plan.team.n_uavs") == 3
    page.fill("[data-testid=params]", "n_uavs=2")
    page.click("[data-testid=load]")
    # the plan of the 2-UAV team itself (a late phase of the first load can also count as a
    # replan, so the counter alone may be passed before this load is planned)
    page.wait_for_function(
        "window.app.plan && window.app.plan.team.n_uavs === 2 && !window.app.inflight "
        "&& window.app.pending === null"
    )
    assert page.input_value("[data-testid=n_uavs]") == "2"
    sc = make_scenario("paper")
    want = team_paths(sc.risk, sc.origin, sc.target, 2, "sequential-penalty", c=0.1, penalty=1.0)
    assert page.evaluate("app.plan.plans['sequential-penalty'].paths") == [
        p.cells.tolist() for p in want
    ]


def test_replay__a_large_replay_keeps_updating_its_belief(page, tmp_path, monkeypatch):
    import uavthreat.web.replay as replay

    n = 80 * 80
    monkeypatch.setattr(replay, "BELIEF_BUDGET", n + 8000)  # the live server is in this process
    b = planned(page)
    page.select_option("[data-testid=scenario]", "random-areas")
    page.fill("[data-testid=params]", "rows=80 cols=80 seed=2 origin=[79,79]")
    page.click("[data-testid=load]")
    b = wait_replanned(page, b)
    set_value(page, "n_uavs", 1)
    wait_replanned(page, b)
    page.fill("[data-testid=report-every]", "1")
    page.click("[data-testid=fly]")
    page.wait_for_function("window.app.replay !== null", timeout=120_000)
    summary = page.evaluate("app.replay.summary")
    assert summary["belief_truncated"] and summary["belief_stride"] > 1
    sent = page.evaluate(
        "app.replay.frames.map((f, i) => (f.belief || f.belief_changes) ? i : -1).filter(i => i >= 0)"
    )
    flagged = page.evaluate(
        "app.replay.frames.map((f, i) => f.belief_changed ? i : -1).filter(i => i >= 0)"
    )
    changes = sorted(sent + flagged)
    length = page.evaluate("app.replay.length")
    assert sent[0] == 0 and flagged  # thinned, and spread over every change, not the first few
    assert sent[-1] >= changes[int(0.6 * len(changes))]
    last = length - 1
    page.fill("[data-testid=frame]", str(last))
    page.dispatch_event("[data-testid=frame]", "input")
    changed = page.evaluate(
        "(() => { const a = app.replay.beliefAt(), p = app.mission.p_kill; let k = 0; for (let i = 0; i < p.length; i++) if (a[i] !== p[i]) k++; return k; })()"
    )
    assert changed > 0
    page.fill("[data-testid=frame]", str(flagged[0]))
    page.dispatch_event("[data-testid=frame]", "input")
    assert "belief shown every" in page.inner_text("[data-testid=replay-info]")
    shot(page, tmp_path, "replay-large")
