"""Shared helpers of the web API tests."""

from __future__ import annotations

from uavthreat_env.scenarios import make_scenario

MODELS = ("latent", "independent")
#: Body types of the API's POSTs (raw bodies need them spelled out).
JSON = {"content-type": "application/json"}
BYTES = {"content-type": "application/octet-stream"}


def mission_of(name: str = "paper", **params) -> dict:
    sc = make_scenario(name, **params)
    return {
        "name": sc.name,
        "grid": sc.grid.spec(),
        "p_kill": sc.risk.p_kill.tolist(),
        "origin": list(sc.origin),
        "target": list(sc.target),
        "model": sc.risk.model,
        "source": {"scenario": name, "params": params},
    }


def assert_refused(res, status: int = 400, words: str = "") -> None:
    assert res.status_code == status, (res.status_code, res.text)
    msg = res.json()["error"]
    assert msg and words.lower() in msg.lower(), msg


def beliefs_of(frames: list[dict], n: int) -> list:
    """The belief of every frame of a replay, rebuilt from what was sent (maps or changes)."""
    import numpy as np

    belief = np.full(n, np.nan)
    out = []
    for f in frames:
        if "belief" in f:
            belief = np.array(f["belief"], dtype=float)
        elif "belief_changes" in f:
            belief = belief.copy()
            belief[f["belief_changes"]["cells"]] = f["belief_changes"]["values"]
        out.append(belief)
    return out


def wait_job(client, job_id: str, timeout: float = 120.0) -> dict:
    """Poll a job until it ends."""
    import time

    deadline = time.monotonic() + timeout
    while True:
        state = client.get(f"/api/jobs/{job_id}").json()
        assert 0 <= state["done"] <= state["total"], state
        if state["status"] not in ("queued", "running") or time.monotonic() > deadline:
            return state
        time.sleep(0.05)


def shot(page, tmp_path, name: str, **options) -> None:
    """A screenshot of the page's state into the test's tmp dir (and $UAVTHREAT_SCREENSHOTS)."""
    import os
    import shutil
    from pathlib import Path

    name = name if name.endswith(".png") else f"{name}.png"
    path = Path(tmp_path) / name
    page.screenshot(path=path, **options)
    extra = os.environ.get("UAVTHREAT_SCREENSHOTS")
    if extra:
        Path(extra).mkdir(parents=True, exist_ok=True)
        shutil.copy(path, Path(extra) / name)
