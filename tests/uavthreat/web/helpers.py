"""Shared helpers of the web API tests."""

from __future__ import annotations

from uavthreat_env.scenarios import make_scenario

MODELS = ("latent", "independent")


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
