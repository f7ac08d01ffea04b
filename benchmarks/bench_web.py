"""Edit-to-redraw latency of the planning page (``uavthreat serve``) on 30x30, 100x100, 300x300.

Two measurements per map size (``random-areas``, square-8, seed 0, the page's default team:
3 UAVs, sequential-penalty, penalty 1, c = 0.1, r_min = 0.2 refined curves, exact numbers under
both models):

* **API**: a paint edit (a disk of radius 2 cells set to P(S) = 0.8 at a random cell of the
  current first path) applied to the mission, then ``POST /api/plan`` with the whole mission
  over real HTTP to a uvicorn server on 127.0.0.1: JSON encoding, transfer, validation,
  planning, refinement, exact evaluation and decoding of the answer.
* **browser**: the same kind of edit (P(S) drawn in [0.7, 0.9]) made with the mouse in headless Chromium (Playwright, Debian's
  ``chromium``): the page's own measurement from the pointer event to the next animation
  frame after the plan and the table are drawn (``window.app.latency``).

Run: ``python benchmarks/bench_web.py [--edits 20] [--sizes 30 100 300] [--no-browser]
[--all-strategies 30 100]`` (the last adds API rows with all four strategies planned and
evaluated side by side, the page's small multiples).
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
import urllib.request

import numpy as np

from uavthreat.web.app import create_app
from uavthreat.web.server import BackgroundServer
from uavthreat_env.scenarios import make_scenario

TEAM = {
    "n_uavs": 3,
    "strategy": "sequential-penalty",
    "penalty": 1.0,
    "c": 0.1,
    "k": 1,
    "r_min": 0.2,
}


def post(url: str, body: dict) -> dict:
    req = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"content-type": "application/json"}
    )
    with urllib.request.urlopen(req, timeout=120) as res:
        return json.loads(res.read())


def mission_of(n: int) -> dict:
    sc = make_scenario("random-areas", rows=n, cols=n, seed=0)
    return {
        "name": sc.name,
        "grid": sc.grid.spec(),
        "p_kill": sc.risk.p_kill.tolist(),
        "origin": list(sc.origin),
        "target": list(sc.target),
        "model": "latent",
        "source": {"scenario": "random-areas", "params": {"rows": n, "cols": n, "seed": 0}},
    }


def paint(mission: dict, cell: int, radius: float = 2.0, value: float = 0.8) -> None:
    g = mission["grid"]
    rows, cols = g["rows"], g["cols"]
    r0, c0 = divmod(cell, cols)
    rr, cc = np.mgrid[0:rows, 0:cols]
    disk = np.hypot(rr - r0, cc - c0) <= radius
    p = np.asarray(mission["p_kill"], dtype=np.float64).reshape(rows, cols)
    p[disk] = value
    for end in ("origin", "target"):
        r, c = mission[end]
        p[r, c] = 0.0
    mission["p_kill"] = p.ravel().tolist()


def api_latency(
    url: str, n: int, edits: int, rng: np.random.Generator, team: dict = TEAM
) -> list[float]:
    mission = mission_of(n)
    out = post(url + "api/plan", {"mission": mission, "team": team})  # warm-up (numba, caches)
    times = []
    for _ in range(edits):
        plan = next(p for p in out["plans"].values() if "paths" in p)
        path = plan["paths"][0]
        cell = int(path[rng.integers(1, len(path) - 1)])
        t0 = time.perf_counter()
        paint(mission, cell)
        out = post(url + "api/plan", {"mission": mission, "team": team})
        times.append(1000.0 * (time.perf_counter() - t0))
    return times


def browser_latency(
    url: str, n: int, edits: int, rng: np.random.Generator, strategy: str = "sequential-penalty"
) -> list[float]:
    from playwright.sync_api import sync_playwright

    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        raise SystemExit("no chromium: apt-get install -y chromium, or pass --no-browser")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1400, "height": 1000})
        page.set_default_timeout(60_000)
        page.goto(url)
        page.wait_for_function("document.body.dataset.planned !== undefined")

        def wait_after(before: int) -> int:
            try:
                page.wait_for_function(
                    f"Number(document.body.dataset.planned) > {before} && !window.app.inflight "
                    "&& window.app.pending === null"
                )
            except Exception:
                print(
                    before,
                    page.evaluate(
                        "[document.body.dataset.planned, window.app.inflight, window.app.pending, document.getElementById('status').textContent]"
                    ),
                )
                raise
            return int(page.evaluate("document.body.dataset.planned"))

        before = int(page.evaluate("document.body.dataset.planned"))
        page.select_option("#scenario", "random-areas")
        page.fill("#params", f"rows={n} cols={n} seed=0")
        page.click("#load")
        before = wait_after(before)
        if strategy != "sequential-penalty":
            page.select_option("#strategy", strategy)
            before = wait_after(before)
        page.fill("#brush", "2")
        page.check("input[name=tool][value=paint]")
        start = len(page.evaluate("window.app.latency"))
        for _ in range(edits):
            # a fresh value each time, so the edit changes the map even where the new path
            # runs through an earlier brush stroke
            page.fill("#pvalue", f"{rng.uniform(0.7, 0.9):.6f}")
            path = page.evaluate("window.app.plan.plans['sequential-penalty'].paths[0]")
            cell = int(path[rng.integers(1, len(path) - 1)])
            x, y = page.evaluate(f"window.app.cellToClient({cell})")
            page.mouse.click(x, y)
            before = wait_after(before)
        times = page.evaluate("window.app.latency")[start:]
        browser.close()
    return times


def summary(times: list[float]) -> str:
    q = np.percentile(times, [50, 90])
    return f"{q[0]:.0f} | {q[1]:.0f} | {max(times):.0f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--edits", type=int, default=20)
    parser.add_argument("--sizes", type=int, nargs="+", default=[30, 100, 300])
    parser.add_argument("--no-browser", action="store_true")
    parser.add_argument(
        "--all-strategies",
        type=int,
        nargs="*",
        default=[],
        metavar="N",
        help="also time the four strategies side by side (API) on these map sizes",
    )
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rows = []
    with tempfile.TemporaryDirectory() as root, BackgroundServer(create_app(root)) as server:
        for n in args.sizes:
            api = api_latency(server.url, n, args.edits, rng)
            rows.append((f"{n}x{n}", "API: paint + POST /api/plan", api))
            if not args.no_browser:
                web = browser_latency(server.url, n, args.edits, rng)
                rows.append((f"{n}x{n}", "browser: pointer event to redraw", web))
            if n in args.all_strategies:
                # the page's small multiples: the fast strategies are drawn first, then the others
                for phase in (["same", "sequential-penalty"], ["disjoint"], ["optimize"]):
                    times = api_latency(server.url, n, args.edits, rng, {**TEAM, "strategy": phase})
                    rows.append((f"{n}x{n}", f"API, side by side: {' + '.join(phase)}", times))
                if not args.no_browser:
                    times = browser_latency(server.url, n, args.edits, rng, "all")
                    what = "browser, side by side: to the first redraw (optimize follows)"
                    rows.append((f"{n}x{n}", what, times))
    print(f"edits per row: {args.edits}; team: {TEAM}")
    print("| map | measured | median [ms] | p90 [ms] | max [ms] |")
    print("|---|---|---|---|---|")
    for size, what, times in rows:
        print(f"| {size} | {what} | {summary(times)} |")
    print("(one row per map size and measurement; warm caches: the first plan is not counted)")


if __name__ == "__main__":
    main()
