"""The planning page (``uavthreat serve``) under an analyst's hands: edit-to-redraw latency,
the server under load, and its cold start.

**Latency** (default), per map size (``random-areas``, square-8, seed 0, origin and target in
opposite corners; the page's default team: 3 UAVs, sequential-penalty, penalty 1, c = 0.1,
r_min = 0.2 refined curves, exact numbers under both models):

* **API**: a paint edit (a disk of radius 2 cells set to P(S) in [0.7, 0.9] at a random cell
  of the current first path) applied to the mission, then ``POST /api/plan`` with the whole
  mission as a JSON list over real HTTP to the server (uvicorn on 127.0.0.1, in a thread): JSON
  encoding, transfer, validation, planning, refinement, exact evaluation and decoding of the
  answer (the page itself sends only the changed cells).
* **browser**: the same kind of edit (P(S) drawn in [0.7, 0.9]) made with the mouse in
  headless Chromium (Playwright, Debian's ``chromium``): the page's own measurement from the
  pointer event (its timestamp) to the next animation frame after the plan and the table are
  drawn (``window.app.latency``).

**Load** (``--load``): a server process (``uavthreat serve``); 50 threads send 200 plan
requests for 200 distinct variants of the §8 map, then of a 100x100 map (3 UAVs; once the
page's strategy, once all four, so ``optimize`` runs as jobs) while one thread times ``GET /api/info`` every 50 ms; then
3 concurrent uploads of a small file declaring a 4096x4096 map. Every answer is checked
against the library's ``team_paths`` (``optimize`` on 10 of them); the server's resident
memory is sampled from ``/proc``.

**Cold start** (``--cold``): a server process with an empty numba cache: the time until the
page says "ready", then the time of a first request of each kind.

Run: ``python benchmarks/bench_web.py [--edits 20] [--sizes 30 100 300] [--no-browser]
[--all-strategies 100] [--load] [--cold]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

from uavthreat.web.app import create_app
from uavthreat.web.server import BackgroundServer
from uavthreat_env.scenarios import make_scenario, save_scenario

TEAM = {
    "n_uavs": 3,
    "strategy": "sequential-penalty",
    "penalty": 1.0,
    "c": 0.1,
    "k": 1,
    "r_min": 0.2,
}
_TOKEN: dict[str, str] = {}
#: Edits made in the browser before the measured ones (not counted).
WARM_EDITS = 5
#: Where the browser's time went, per row: (map, strategy, medians of the steps)
BREAKDOWN: list[tuple[str, str, np.ndarray]] = []


def request(url: str, body: dict | bytes | None = None, timeout: float = 300.0):
    """GET (``body`` None) or POST JSON / bytes with the page's token; the decoded answer."""
    headers = {"x-uavthreat-token": _TOKEN.get("token", "")}
    data = None
    if isinstance(body, bytes):
        data, headers["content-type"] = body, "application/octet-stream"
    elif body is not None:
        data, headers["content-type"] = json.dumps(body).encode(), "application/json"
    req = urllib.request.Request(url, data=data, headers=headers)
    try:
        with urllib.request.urlopen(req, timeout=timeout) as res:
            return res.status, json.loads(res.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"{}")


def post(url: str, body: dict) -> dict:
    status, out = request(url, body)
    if status != 200:
        raise RuntimeError(f"{url}: {status} {out}")
    return out


def mission_of(n: int) -> dict:
    sc = make_scenario("random-areas", rows=n, cols=n, seed=0, origin=[n - 1, n - 1])
    return {
        "name": sc.name,
        "grid": sc.grid.spec(),
        "p_kill": sc.risk.p_kill.tolist(),
        "origin": list(sc.origin),
        "target": list(sc.target),
        "model": "latent",
        "source": {
            "scenario": "random-areas",
            "params": {"rows": n, "cols": n, "seed": 0, "origin": [n - 1, n - 1]},
        },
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


# ------------------------------------------------------------------------------ latency
def api_latency(
    url: str, n: int, edits: int, rng: np.random.Generator, team: dict = TEAM
) -> list[float]:
    mission = mission_of(n)
    out = post(url + "api/plan", {"mission": mission, "team": team})  # warm-up (caches)
    times = []
    for _ in range(edits):
        plan = next(p for p in out["plans"].values() if "paths" in p)
        path = plan["paths"][0]
        cell = int(path[rng.integers(1, len(path) - 1)])
        t0 = time.perf_counter()
        paint(mission, cell, value=float(rng.uniform(0.7, 0.9)))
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
        # Playwright's waits evaluate strings, which the page's CSP forbids
        page = browser.new_page(viewport={"width": 1400, "height": 1000}, bypass_csp=True)
        page.set_default_timeout(120_000)
        page.goto(url)
        page.wait_for_function("document.body.dataset.planned !== undefined")
        page.wait_for_function("document.body.dataset.ready === 'true'")

        def wait_after(before: int) -> int:
            # a promise the page resolves when it has planned (a MutationObserver): Playwright's
            # wait_for_function would run its check at every animation frame, keeping the
            # renderer busy on a machine with no core to spare
            page.evaluate(
                """(before) => new Promise((resolve) => {
                  const done = () => Number(document.body.dataset.planned) > before
                    && !app.inflight && app.pending === null && !app.layoutPending;
                  const check = () => { if (done()) { observer.disconnect(); clearInterval(t); resolve(); } };
                  const observer = new MutationObserver(check);
                  observer.observe(document.body, {attributes: true});
                  const t = setInterval(check, 250);  // layoutPending is no attribute
                  check();
                })""",
                before,
            )
            return int(page.evaluate("document.body.dataset.planned"))

        before = int(page.evaluate("document.body.dataset.planned"))
        page.select_option("#scenario", "random-areas")
        page.fill("#params", f"rows={n} cols={n} seed=0 origin=[{n - 1},{n - 1}]")
        page.click("#load")
        before = wait_after(before)
        if strategy != "sequential-penalty":
            page.select_option("#strategy", strategy)
            before = wait_after(before)
        page.wait_for_timeout(300)
        page.fill("#brush", "2")
        page.check("input[name=tool][value=paint]")
        start = len(page.evaluate("window.app.latency")) + WARM_EDITS
        for _ in range(WARM_EDITS + edits):  # the first ones warm V8's JIT and the browser
            # a fresh value each time, so the edit changes the map even where the new path
            # runs through an earlier brush stroke
            page.fill("#pvalue", f"{rng.uniform(0.7, 0.9):.6f}")
            path = page.evaluate("window.app.plan.plans['sequential-penalty'].paths[0]")
            cell = int(path[rng.integers(1, len(path) - 1)])
            x, y = page.evaluate(f"window.app.cellToClient({cell})")
            page.mouse.click(x, y)
            before = wait_after(before)
        times = page.evaluate("window.app.latency")[start:]
        parts = page.evaluate("window.app.timing")[-len(times) :]
        browser.close()
    steps = np.array(
        [
            [
                t["sent"] - t["edit"],
                t["server"],
                t["answered"] - t["sent"],
                t["drawn"] - t["answered"],
                t["frame"] - t["drawn"],
            ]
            for t in parts
        ]
    )
    BREAKDOWN.append((f"{n}x{n}", strategy, np.median(steps, axis=0)))
    return times


def summary(times: list[float]) -> str:
    q = np.percentile(times, [50, 90])
    return f"{q[0]:.0f} | {q[1]:.0f} | {max(times):.0f}"


def latency_table(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(0)
    rows = []
    root = tempfile.TemporaryDirectory()
    app = create_app(root.name)  # in this process, as the tests' live server
    _TOKEN["token"] = app.state.web.token
    app.state.web.warmup.join()
    server = BackgroundServer(app).start()
    try:
        for n in args.sizes:
            api = api_latency(server.url, n, args.edits, rng)
            rows.append((f"{n}x{n}", "API: paint + POST /api/plan", api))
            if not args.no_browser:
                web = browser_latency(server.url, n, args.edits, rng)
                rows.append((f"{n}x{n}", "browser: pointer event to redraw", web))
            if n in args.all_strategies:
                # small multiples: the fast strategies are drawn first, then the others
                for phase in (["same", "sequential-penalty"], ["disjoint"], ["optimize"]):
                    times = api_latency(server.url, n, args.edits, rng, {**TEAM, "strategy": phase})
                    rows.append((f"{n}x{n}", f"API, side by side: {' + '.join(phase)}", times))
                if not args.no_browser:
                    times = browser_latency(server.url, n, args.edits, rng, "all")
                    what = "browser, side by side: to the first redraw (optimize follows)"
                    rows.append((f"{n}x{n}", what, times))
    finally:
        server.stop()
        root.cleanup()
    print(f"edits per row: {args.edits}; team: {TEAM}")
    print("| map | measured | median [ms] | p90 [ms] | max [ms] |")
    print("|---|---|---|---|---|")
    for size, what, times in rows:
        print(f"| {size} | {what} | {summary(times)} |")
    print(
        "(one row per map size and measurement; warm caches: the first plan, and in the "
        f"browser the first {WARM_EDITS} edits, are not counted)"
    )
    if BREAKDOWN:
        print(
            "\nbrowser rows, medians [ms]: edit to request | server | request to answer | answer to drawn | drawn to next frame"
        )
        for size, strategy, m in BREAKDOWN:
            print(f"  {size} {strategy}: " + " | ".join(f"{x:.0f}" for x in m))


# ------------------------------------------------------------------------------ a server process
class ServerProcess:
    """``uavthreat serve --port 0`` in a temporary directory, its URL, token and memory."""

    def __init__(self, env: dict[str, str] | None = None) -> None:
        self.dir = tempfile.TemporaryDirectory()
        repo = Path(__file__).resolve().parents[1]
        self.log = open(Path(self.dir.name) / "server.log", "w+")  # noqa: SIM115
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "uavthreat", "serve", "--port", "0"],
            cwd=self.dir.name,
            stdout=subprocess.PIPE,
            stderr=self.log,
            text=True,
            env={**os.environ, "PYTHONPATH": str(repo), **(env or {})},
        )
        line = self.proc.stdout.readline()
        if not line.startswith("uavthreat serve: "):
            self.log.seek(0)
            raise RuntimeError(line + self.log.read())
        self.url = line.split()[2]
        self.started = time.monotonic()
        _TOKEN["token"] = request(self.url + "api/info")[1]["token"]
        self.samples: list[int] = []
        self._stop = threading.Event()
        self._sampler = threading.Thread(target=self._sample, daemon=True)
        self._sampler.start()

    def rss(self) -> int:
        """Resident memory [bytes]."""
        with open(f"/proc/{self.proc.pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
        return 0

    def _sample(self) -> None:
        while not self._stop.is_set():
            self.samples.append(self.rss())
            time.sleep(0.05)

    def wait_ready(self, timeout: float = 900.0) -> float:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            warm = request(self.url + "api/health")[1]["warmup"]
            if warm["state"] != "running":
                return time.monotonic() - self.started
            time.sleep(0.2)
        raise RuntimeError("the server did not get ready")

    def close(self) -> None:
        self._stop.set()
        self.proc.terminate()
        self.proc.wait(timeout=60)
        self.log.close()
        self.dir.cleanup()


def _mb(n: float) -> str:
    return f"{n / 2**20:.0f} MB"


def _load_missions(mission: dict, count: int) -> list[dict]:
    """``count`` distinct maps: ``mission`` with one more cell painted each (no plan is kept)."""
    rng = np.random.default_rng(7)
    cols = mission["grid"]["cols"]
    ends = [r * cols + c for r, c in (mission["origin"], mission["target"])]
    out = []
    for _ in range(count):
        p = np.array(mission["p_kill"])
        p[rng.integers(0, p.size)] = float(rng.uniform(0.3, 0.9))
        p[ends] = 0.0  # origin and target stay free
        out.append({**mission, "p_kill": p.tolist()})
    return out


def _wrong(missions: list[dict], answers: list[dict], team: dict, check_optimize: int) -> list[str]:
    """Answers that differ from the library's team_paths (optimize checked on a sample)."""
    from planners.team.strategies import team_paths
    from uavthreat.web.mission import parse_mission

    bad = []
    for i, (m, out) in enumerate(zip(missions, answers, strict=True)):
        risk = parse_mission(m).risk()
        for s, plan in out["plans"].items():
            if s == "optimize" and i >= check_optimize:
                continue
            penalty = team["penalty"] if s == "sequential-penalty" else None
            want = team_paths(
                risk,
                tuple(m["origin"]),
                tuple(m["target"]),
                team["n_uavs"],
                s,
                c=team["c"],
                penalty=penalty,
                k=team["k"],
            )
            if plan.get("paths") != [p.cells.tolist() for p in want]:
                bad.append(f"{s} of map {i}")
    return bad


# GET the URL every 50 ms until a line arrives on stdin; print the times [ms] as JSON
_INFO_POLLER = """
import json, sys, threading, time, urllib.request
stop = threading.Event()
threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
out = []
while not stop.is_set():
    t0 = time.perf_counter()
    urllib.request.urlopen(sys.argv[1], timeout=60).read()
    out.append(1000 * (time.perf_counter() - t0))
    time.sleep(0.05)
print(json.dumps(out))
"""


def _plan_load(server: ServerProcess, mission: dict, team: dict) -> None:
    missions = _load_missions(mission, 200)
    answers: list[dict | None] = [None] * 200
    errors: list[str] = []

    def planner(k: int) -> None:
        for i in range(k * 4, k * 4 + 4):
            status, out = request(server.url + "api/plan", {"mission": missions[i], "team": team})
            if status == 200:
                answers[i] = out
            else:
                errors.append(f"{status}: {out.get('error')}")

    server.samples.clear()
    # GET /api/info is timed from another process: 50 client threads share this one's GIL
    watcher = subprocess.Popen(
        [sys.executable, "-c", _INFO_POLLER, server.url + "api/info"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    time.sleep(0.3)
    t0 = time.perf_counter()
    threads = [threading.Thread(target=planner, args=(k,)) for k in range(50)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    elapsed = time.perf_counter() - t0
    info_ms = json.loads(watcher.communicate("stop\n")[0])
    got = [(m, a) for m, a in zip(missions, answers, strict=True) if a is not None]
    wrong = _wrong([m for m, _ in got], [a for _, a in got], team, check_optimize=10)
    q = np.percentile(info_ms, [50, 90, 100])
    g = mission["grid"]
    print(
        f"50 threads x 4 plan requests, strategy {team['strategy']!r}, 200 distinct "
        f"{g['rows']}x{g['cols']} maps: "
        f"{elapsed:.1f} s; {len(got)}/200 answered, {len(got) - len(wrong)} right "
        f"({errors[:2] or 'no errors'}{'; wrong: ' + ', '.join(wrong[:3]) if wrong else ''})"
    )
    print(
        f"  GET /api/info meanwhile ({len(info_ms)} requests): median {q[0]:.0f} ms, "
        f"p90 {q[1]:.0f} ms, max {q[2]:.0f} ms; server memory peak {_mb(max(server.samples))}"
    )


def load_test(args: argparse.Namespace) -> None:
    server = ServerProcess()
    try:
        server.wait_ready()
        mission = request(server.url + "api/info")[1]["mission"]
        post(server.url + "api/plan", {"mission": mission, "team": TEAM})
        print(f"server at rest after warm-up: {_mb(server.rss())}")
        for m in (mission, mission_of(100)):
            _plan_load(server, m, TEAM)
            _plan_load(server, m, {**TEAM, "strategy": "all"})
        # three uploads declaring 4096 x 4096 maps at once
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "huge.npz"
            save_scenario(make_scenario("random-areas", rows=4096, cols=4096, k=0), path)
            raw = path.read_bytes()
        server.samples.clear()
        answers: list[tuple[int, str]] = []

        def upload() -> None:
            status, out = request(server.url + "api/upload", raw)
            answers.append((status, out.get("error", "")[:60]))

        ups = [threading.Thread(target=upload) for _ in range(3)]
        for t in ups:
            t.start()
        for t in ups:
            t.join()
        time.sleep(1.0)
        print(
            f"3 concurrent uploads of a {len(raw) / 1e6:.1f} MB file declaring 4096x4096: "
            f"{[a[0] for a in answers]}, memory peak {_mb(max(server.samples))}, "
            f"after {_mb(server.rss())}"
        )
    finally:
        server.close()


def cold_start(args: argparse.Namespace) -> None:
    with tempfile.TemporaryDirectory() as cache:
        server = ServerProcess(env={"NUMBA_CACHE_DIR": cache})
        try:
            t_page = time.monotonic() - server.started
            ready = server.wait_ready()
            mission = request(server.url + "api/info")[1]["mission"]
            print(
                f"empty numba cache: the page answers after {t_page:.1f} s, ready after {ready:.1f} s"
            )
            team = {**TEAM, "strategy": "all"}
            for what, body, path in (
                ("first plan", {"mission": mission, "team": TEAM}, "api/plan"),
                ("first side-by-side view", {"mission": mission, "team": team}, "api/plan"),
                ("first replay", {"mission": mission, "n_uavs": 3, "seed": 0}, "api/simulate"),
            ):
                t0 = time.perf_counter()
                status, _ = request(server.url + path, body)
                print(f"{what} after ready: {1000 * (time.perf_counter() - t0):.0f} ms ({status})")
            t0 = time.perf_counter()
            job = post(
                server.url + "api/montecarlo",
                {"mission": mission, "team": TEAM, "monte_carlo": {"episodes": 20000}},
            )
            while request(server.url + f"api/jobs/{job['job']}")[1]["status"] in (
                "queued",
                "running",
            ):
                time.sleep(0.05)
            print(
                f"first Monte Carlo (20,000 episodes) after ready: {1000 * (time.perf_counter() - t0):.0f} ms"
            )
        finally:
            server.close()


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
        help="also time the four strategies side by side on these map sizes",
    )
    parser.add_argument("--load", action="store_true", help="the load test instead")
    parser.add_argument("--cold", action="store_true", help="the cold start instead")
    args = parser.parse_args()
    print("load average before: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))
    if args.load:
        load_test(args)
    elif args.cold:
        cold_start(args)
    else:
        latency_table(args)
    print("load average after: {:.1f} {:.1f} {:.1f}".format(*os.getloadavg()))


if __name__ == "__main__":
    main()
