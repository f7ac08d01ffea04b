"""The page fits the screen and reads well, in headless Chromium: map and numbers visible at
1280x800, a collapsible sidebar at 800 px, no horizontal overflow at any team size, titles and
legends beside the map, a UAV key, haloed paths with contrast on every P(S); and it is safe
to keep open on a shared desktop (other sites cannot drive it, nothing loads from outside)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from uavthreat.web.export import STRATEGY_COLORS, UAV_COLORS, page_rgb

from .conftest import open_page, settle
from .helpers import shot
from .test_browser import planned, set_value, wait_replanned


def overflow(page) -> int:
    return page.evaluate(
        "document.documentElement.scrollWidth - document.documentElement.clientWidth"
    )


def rect(page, selector: str) -> dict:
    return page.evaluate(
        f"JSON.parse(JSON.stringify(document.querySelector({selector!r}).getBoundingClientRect()))"
    )


def inside(r: dict, width: int, height: int) -> bool:
    return (
        r["left"] >= 0
        and r["top"] >= 0
        and r["right"] <= width + 0.5
        and r["bottom"] <= height + 0.5
    )


def no_overlap(a: dict, b: dict) -> bool:
    return (
        a["right"] <= b["left"]
        or b["right"] <= a["left"]
        or a["bottom"] <= b["top"]
        or b["bottom"] <= a["top"]
    )


def check_layout(page, width: int, height: int) -> None:
    assert overflow(page) <= 0, overflow(page)
    canvas = rect(page, "canvas[data-testid=view]")
    table = rect(page, "#table table")
    assert inside(canvas, width, height), canvas
    assert inside(table, width, height), table
    assert no_overlap(canvas, table)
    # titles and legends never cover the map
    for sel in ("figure.view figcaption", "#legend", "#readout", "#chart svg"):
        assert no_overlap(canvas, rect(page, sel)), sel


@pytest.mark.parametrize(("width", "height"), [(1280, 800), (800, 900)])
def test_layout__map_and_numbers_in_view_without_scrolling(
    browser, live_server, tmp_path, width, height
):
    context, page, errors = open_page(browser, live_server.url, viewport=(width, height))
    try:
        check_layout(page, width, height)
        origin, target = page.evaluate("[app.cellToClient(899), app.cellToClient(64)]")
        for x, y in (origin, target):
            assert 0 <= x <= width and 0 <= y <= height
        shot(page, tmp_path, f"layout-{width}x{height}")
        sidebar = page.is_visible("#controls")
        assert sidebar == (width >= 1000)
        page.click("[data-testid=toggle-controls]")
        assert page.is_visible("#controls") != sidebar
        assert (
            page.get_attribute("[data-testid=toggle-controls]", "aria-expanded")
            == str(not sidebar).lower()
        )
        settle(page)
        assert overflow(page) <= 0
        shot(page, tmp_path, f"layout-{width}x{height}-controls-{'hidden' if sidebar else 'shown'}")
        # side by side with the largest team: still no horizontal overflow
        if not page.is_visible("#controls"):
            page.click("[data-testid=toggle-controls]")
        b = planned(page)
        page.select_option("[data-testid=strategy]", "all")
        b = wait_replanned(page, b)
        set_value(page, "n_uavs", 8)
        wait_replanned(page, b)
        settle(page)
        assert overflow(page) <= 0, overflow(page)
        views = page.evaluate(
            "Array.from(document.querySelectorAll('canvas[data-testid=view]')).map(c => JSON.parse(JSON.stringify(c.getBoundingClientRect())))"
        )
        numbers = rect(page, "#numbers")
        for v in views:
            assert v["right"] <= width + 0.5 and (no_overlap(v, numbers)), (v, numbers)
        shot(page, tmp_path, f"layout-{width}x{height}-all-8")
    finally:
        context.close()
    assert not errors


def test_layout__colours_a_uav_key_distinct_strategies_and_contrast_on_every_p_s(page, tmp_path):
    keys = page.evaluate(
        "Array.from(document.querySelectorAll('#uav-key .key')).map(k => k.textContent)"
    )
    assert keys == ["UAV 1", "UAV 2", "UAV 3"]
    set_value(page, "n_uavs", 5)
    page.wait_for_function("document.querySelectorAll('#uav-key .key').length === 5")
    colours = page.evaluate("app.colours.COLORS")
    assert colours == list(UAV_COLORS)  # the report's too
    fills = page.evaluate(
        "Array.from(new Set(Array.from(document.querySelectorAll('#chart rect')).map(r => r.getAttribute('fill'))))"
    )
    assert fills and not set(fills) & set(colours)
    assert set(fills) <= set(STRATEGY_COLORS.values())
    shot(page, tmp_path, "uav-key")
    # paths have contrast on every P(S), and the report uses the page's colour scale
    ps = np.linspace(0, 1, 101).tolist()
    got = page.evaluate(
        "(ps) => ps.map(p => [app.colours.color(p), app.colours.haloContrast(p)])", ps
    )
    np.testing.assert_array_equal([c for c, _ in got], page_rgb(np.array(ps)))
    assert min(h for _, h in got) >= 3.0, min(got, key=lambda g: g[1])
    white = [255, 255, 255]
    for c in UAV_COLORS:  # the core on its white halo
        assert (
            page.evaluate("([a, b]) => app.colours.contrast(app.colours.hexRGB(a), b)", [c, white])
            >= 4.5
        ), c


#: The colours of the 21 x 21 pixels of the first view around a cell's centre.
SAMPLE_BAND = """(cell) => {
    const v = app.views.list[0], [x, y] = app.cellToClient(cell), r = v.canvas.getBoundingClientRect();
    const ctx = v.canvas.getContext('2d'), out = new Set();
    for (let d = -10; d <= 10; d++) for (let e = -10; e <= 10; e++) {
      const px = Math.round((x - r.left + d) * v.dpr), py = Math.round((y - r.top + e) * v.dpr);
      const [R, G, B] = ctx.getImageData(px, py, 1, 1).data;
      out.add('#' + [R, G, B].map(c => c.toString(16).padStart(2, '0')).join(''));
    }
    return Array.from(out);
}"""


def test_layout__paths_of_the_same_strategy_are_drawn_side_by_side(page, tmp_path):
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    b = planned(page)
    page.select_option("[data-testid=strategy]", "same")
    wait_replanned(page, b)
    path = page.evaluate("app.plan.plans['same'].paths[0]")
    assert page.evaluate(
        "app.plan.plans['same'].paths.every(p => JSON.stringify(p) === JSON.stringify(app.plan.plans['same'].paths[0]))"
    )
    # along a straight stretch, each UAV's colour shows across the band (once the plan's frame
    # is drawn: under load it can come a few frames after the plan)
    cell = path[len(path) // 2]
    want = list(UAV_COLORS[:3])
    # the colours are read in the same call that finds them all, so a later redraw cannot race it
    try:
        seen = page.wait_for_function(
            f"([cell, want]) => {{ const seen = ({SAMPLE_BAND})(cell); "
            "return want.every(c => seen.includes(c)) && seen; }",
            arg=[cell, want],
            timeout=30_000,
        ).json_value()
    except PlaywrightTimeout:
        seen = page.evaluate(SAMPLE_BAND, cell)  # the assertion below says which colour is missing
    for c in UAV_COLORS[:3]:
        assert c in seen, (c, len(seen))
    shot(page, tmp_path, "same-side-by-side")


def test_layout__a_new_layout_is_drawn_before_anything_else_runs(browser, live_server):
    """A relayout replaces the canvases; the code that runs next (a MutationObserver's callback
    here, as a pixel read or an export would) finds them drawn, not blank."""
    context, page, errors = open_page(browser, live_server.url, viewport=(1400, 1000))
    try:
        page.evaluate(
            """() => {
              window.blankAfterLayout = [];
              new MutationObserver(() => {
                for (const v of app.views.list) {
                  const c = v.canvas, px = c.getContext('2d').getImageData(c.width >> 1, c.height >> 1, 1, 1).data;
                  window.blankAfterLayout.push(px[3] === 0);
                }
              }).observe(app.views.box, {childList: true});
            }"""
        )
        before = page.evaluate("app.layoutAt")
        page.set_viewport_size({"width": 1200, "height": 900})  # the views follow the workspace
        page.wait_for_function(f"app.layoutAt > {before} && !app.layoutPending")
        seen = page.evaluate("window.blankAfterLayout")
        assert seen, "no relayout was observed"
        assert not any(seen), seen
        assert not errors, errors
    finally:
        context.close()


# ------------------------------------------------------------------------------ shared desktop
EVIL_PAGE = """<!DOCTYPE html><html><body><script>
const target = %r;
fetch(target + "api/save", {method: "POST", mode: "no-cors", headers: {"content-type": "text/plain"},
  body: JSON.stringify({mission: %s, path: "mission.npz"})}).then(() => { document.title = "sent"; },
  () => { document.title = "sent"; });
</script></body></html>"""


def test_security__another_site_cannot_write_files_through_the_page(
    browser, live_server, live_root
):
    import json

    from .helpers import mission_of

    context = browser.new_context()
    page = context.new_page()
    page.route(
        "http://attacker.test/",
        lambda route: route.fulfill(
            content_type="text/html",
            body=EVIL_PAGE % (live_server.url, json.dumps(mission_of("tiny"))),
        ),
    )
    page.goto("http://attacker.test/")
    page.wait_for_function("document.title === 'sent'")
    page.wait_for_timeout(300)
    context.close()
    assert not (live_root / "mission.npz").exists()


def test_security__a_rebound_name_gets_no_page(browser, live_server):
    port = live_server.url.rsplit(":", 1)[1].strip("/")
    context = browser.new_context()
    page = context.new_page()
    res = page.goto(f"http://evil.example:{port}/")  # resolves to 127.0.0.1 (conftest)
    assert res.status == 421
    assert "not a name of this server" in page.content() and "uavthreat-token" not in page.content()
    context.close()


def test_security__the_page_runs_under_its_content_security_policy(browser, live_server, tmp_path):
    context = browser.new_context(viewport={"width": 1280, "height": 800})
    page = context.new_page()
    problems: list[str] = []
    page.on("console", lambda m: problems.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: problems.append(str(e)))
    requests: list[str] = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(live_server.url)
    page.wait_for_selector("body[data-planned]")
    page.wait_for_selector("body[data-ready]")
    page.click("[data-testid=mc]")
    page.wait_for_selector("body[data-mc=shown]")
    assert not problems, problems
    assert all(u.startswith(live_server.url) or u.startswith("data:") for u in requests), requests
    shot(page, tmp_path, "csp-ready")
    context.close()


def test_report__opens_without_overflow_and_has_the_chart(page, tmp_path, live_root):
    b = planned(page)
    page.select_option("[data-testid=strategy]", "all")
    wait_replanned(page, b)
    with page.expect_download() as info:
        page.click("[data-testid=export]")
    html = Path(info.value.path()).read_text()
    report = page.context.new_page()
    report.set_viewport_size({"width": 1280, "height": 800})
    report.set_content(html)
    assert report.evaluate("document.documentElement.scrollWidth") <= 1280
    report.click("details:last-of-type summary")  # the mission JSON, opened
    assert report.evaluate("document.documentElement.scrollWidth") <= 1280
    assert report.locator("svg rect").count() == 4 * 2 * 3
    assert report.locator("img").count() == 4
    shot(report, tmp_path, "report")
    report.close()
