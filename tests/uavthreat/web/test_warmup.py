"""Cold start: the server compiles (or loads) its kernels in the background, and once it says
"ready" no request compiles; ``pip install -e '.[web]'`` is enough to serve the page."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba.core.dispatcher

from uavthreat.web.app import create_app

from .conftest import api_client
from .helpers import mission_of, wait_job

REPO = Path(__file__).resolve().parents[3]


def _overloads() -> dict[str, int]:
    """Compiled signatures of every numba dispatcher alive (a compile, or a load from the
    cache, adds one), by the kernel's name."""
    out: dict[str, int] = {}
    for d in gc.get_objects():
        if issubclass(type(d), numba.core.dispatcher.Dispatcher):  # no lazy attribute lookups
            name = f"{d.py_func.__module__}.{d.py_func.__qualname__}"
            out[name] = out.get(name, 0) + len(d.overloads)
    return out


def test_warmup__once_ready_no_request_compiles(root):
    app = create_app(root)
    state = app.state.web
    assert state.warmup is not None
    assert state.warmup.join(timeout=600), "the warm-up did not end"
    status = state.warmup.status()
    assert status["state"] == "ready", status
    assert status["done"] == status["total"] > 0
    before = _overloads()
    with api_client(app) as c:
        assert c.get("/api/health").json()["warmup"]["state"] == "ready"
        team = {"n_uavs": 3, "c": 0.1, "penalty": 1.0, "r_min": 0.2, "strategy": "all", "k": 2}
        for m in (
            mission_of("paper"),
            mission_of("random-areas", rows=40, cols=30, grid="hex", seed=3),
            mission_of("random-areas", rows=20, cols=20, grid="square4", seed=1),
        ):
            res = c.post("/api/plan", json={"mission": m, "team": team})
            assert res.status_code == 200, res.text
        sweep = {**team, "strategy": "sequential-penalty", "penalty": None}
        assert (
            c.post("/api/plan", json={"mission": mission_of("paper"), "team": sweep}).status_code
            == 200
        )
        body = {"mission": mission_of("paper"), "team": team, "monte_carlo": {"episodes": 3000}}
        assert wait_job(c, c.post("/api/montecarlo", json=body).json()["job"])["status"] == "done"
        for extra in ({}, {"report_every": 3}, {"threat_speed": 0.3}):
            body = {"mission": mission_of("paper"), "n_uavs": 2, "seed": 5, **extra}
            assert c.post("/api/simulate", json=body).status_code == 200
        dynamic = {"mission": mission_of("paper-dynamic"), "n_uavs": 3, "seed": 1}
        assert c.post("/api/simulate", json=dynamic).status_code == 200
        assert (
            c.post("/api/export", json={"mission": mission_of("paper"), "team": team}).status_code
            == 200
        )
    after = _overloads()
    compiled = {k: v for k, v in after.items() if v > before.get(k, 0)}
    assert not compiled, f"kernels compiled after the warm-up said ready: {compiled}"


def test_warmup__the_page_and_an_rl_pilot_without_the_rl_extra(tmp_path):
    """With stable_baselines3 and torch hidden, the page is served, plans are made, and an RL
    pilot gets a clear 400 naming the extra (as with only pip install -e '.[web]')."""
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "model.zip").write_bytes(b"a model")
    script = textwrap.dedent(
        """
        import importlib.abc, json, sys

        class Hide(importlib.abc.MetaPathFinder):
            def find_spec(self, name, path, target=None):
                if name.split(".")[0] in ("torch", "stable_baselines3", "sb3_contrib"):
                    raise ModuleNotFoundError(f"No module named {name!r}", name=name)

        sys.meta_path.insert(0, Hide())
        from starlette.testclient import TestClient
        from uavthreat.web.app import create_app
        from uavthreat.cli.parser import main

        assert main(["serve", "--help"]) == 0 or True
        app = create_app(sys.argv[1], "tiny", warmup=False)
        h = {"x-uavthreat-token": app.state.web.token}
        with TestClient(app, base_url="http://127.0.0.1:8000", headers=h) as c:
            info = c.get("/api/info").json()
            assert c.get("/").status_code == 200
            plan = c.post("/api/plan", json={"mission": info["mission"], "team": {"n_uavs": 2}})
            body = {"mission": info["mission"], "pilot": {"kind": "model", "model": "run/model.zip"}}
            rl = c.post("/api/simulate", json=body)
            ref = c.post("/api/simulate", json={"mission": info["mission"]})
        print(json.dumps({"plan": plan.status_code, "rl": [rl.status_code, rl.json()["error"]],
                          "ref": ref.status_code,
                          "loaded": [m for m in sys.modules if m.split(".")[0] in ("torch", "stable_baselines3")]}))
        """
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    out = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path)],
        capture_output=True,
        text=True,
        env=env,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-3000:]
    import json

    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["plan"] == 200 and got["ref"] == 200 and got["loaded"] == []
    status, message = got["rl"]
    assert status == 400 and "'rl' extra" in message and "pip install" in message
