"""The local server is safe on a shared desktop: only its own page may drive it, and every
error is a JSON 4xx with a clear message and no internals (a 500 is a bug, logged)."""

from __future__ import annotations

import json
import logging
import socket
import time

import numpy as np
import pytest

from uavthreat.web.app import create_app
from uavthreat.web.bodies import public_message
from uavthreat.web.guard import allowed_hosts
from uavthreat.web.server import BackgroundServer

from .conftest import api_client
from .helpers import BYTES, JSON, assert_refused, mission_of


# ------------------------------------------------------------------------------ who may ask
def test_guard__a_foreign_host_is_refused_everywhere(client):
    for path in ("/", "/api/info", "/static/app.js"):
        res = client.get(path, headers={"host": "evil.example"})
        assert_refused(res, 421, "not a name of this server")
    res = client.post(
        "/api/save",
        json={"mission": mission_of(), "path": "x.npz"},
        headers={"host": "evil.example:8000"},
    )
    assert_refused(res, 421, "evil.example")
    for host in ("127.0.0.1:8000", "localhost:8000", "[::1]:8000", "LOCALHOST"):
        assert client.get("/api/info", headers={"host": host}).status_code == 200, host


def test_guard__cross_origin_requests_are_refused(client, root):
    m = mission_of("tiny")
    evil = {"origin": "http://evil.example"}
    res = client.post(
        "/api/save",
        content=json.dumps({"mission": m, "path": "mission.npz"}),
        headers={**evil, "content-type": "text/plain"},
    )
    assert_refused(res, 403, "cross-origin")
    for headers in (
        evil,
        {"origin": "http://localhost:3000"},
        {"origin": "null"},
        {"sec-fetch-site": "cross-site"},
        {"sec-fetch-site": "same-site"},
    ):
        res = client.post("/api/save", json={"mission": m, "path": "mission.npz"}, headers=headers)
        assert res.status_code == 403, (headers, res.text)
        assert client.get("/api/info", headers=headers).status_code == 403
    assert not (root / "mission.npz").exists()
    # the page itself: same origin
    ok = {"origin": "http://127.0.0.1:8000", "sec-fetch-site": "same-origin"}
    assert (
        client.post("/api/save", json={"mission": m, "path": "mission.npz"}, headers=ok).status_code
        == 200
    )


def test_guard__a_post_needs_the_token_and_a_json_body(client, root):
    body = json.dumps({"mission": mission_of("tiny"), "path": "m.npz"})
    res = client.post("/api/save", content=body, headers={**JSON, "x-uavthreat-token": "guess"})
    assert_refused(res, 403, "x-uavthreat-token")
    res = client.post("/api/save", content=body, headers={**JSON, "x-uavthreat-token": ""})
    assert_refused(res, 403, "token")
    for kind in (
        "text/plain",
        "application/x-www-form-urlencoded",
        "multipart/form-data; boundary=x",
        "",
    ):
        res = client.post("/api/save", content=body, headers={"content-type": kind})
        assert_refused(res, 415, "application/json")
    assert_refused(client.post("/api/upload", content=b"PK", headers=JSON), 415, "octet-stream")
    assert not (root / "m.npz").exists()
    assert (
        client.post(
            "/api/save", content=body, headers={"content-type": "application/json; charset=utf-8"}
        ).status_code
        == 200
    )


def test_guard__the_page_carries_its_token_and_protective_headers(client):
    page = client.get("/")
    token = client.get("/api/info").json()["token"]
    assert f'<meta name="uavthreat-token" content="{token}">' in page.text
    assert "__UAVTHREAT_TOKEN__" not in page.text
    csp = page.headers["content-security-policy"]
    assert (
        "default-src 'self'" in csp
        and "frame-ancestors 'none'" in csp
        and "script-src 'self'" in csp
    )
    assert page.headers["x-frame-options"] == "DENY"
    assert page.headers["x-content-type-options"] == "nosniff"
    assert page.headers["cache-control"] == "no-store"


def test_guard__hosts_of_a_server_bound_beyond_loopback():
    assert allowed_hosts("127.0.0.1") == {"127.0.0.1", "localhost", "::1"}
    every = allowed_hosts("0.0.0.0")
    assert {"127.0.0.1", "localhost", socket.gethostname().lower(), "*ip"} <= every
    app = create_app(None, "tiny", allowed_hosts=every, warmup=False)
    with api_client(app) as c:
        assert c.get("/api/info", headers={"host": "192.168.1.20:8000"}).status_code == 200
        assert c.get("/api/info", headers={"host": "[fe80::1]:8000"}).status_code == 200
        assert_refused(c.get("/api/info", headers={"host": "evil.example:8000"}), 421)


# ------------------------------------------------------------------------------ errors
@pytest.mark.parametrize(
    "endpoint", ["plan", "evaluate", "save", "export", "simulate", "montecarlo", "load", "fuse"]
)
@pytest.mark.parametrize(
    "body",
    [
        b"[" * 100_000,
        b'{"a":' * 50_000 + b"1" + b"}" * 50_000,
        b'{"mission": ' + b"[" * 40 + b"]" * 40 + b"}",
    ],
)
def test_errors__deeply_nested_json_is_a_400(client, endpoint, body):
    assert_refused(client.post(f"/api/{endpoint}", content=body, headers=JSON), 400, "nests deeper")


@pytest.mark.parametrize("endpoint", ["plan", "load", "fuse"])
def test_errors__an_integer_of_5000_digits_is_a_400_in_words(client, endpoint):
    # Python's own message came through: "Exceeds the limit (4300 digits) for integer string
    # conversion ... use sys.set_int_max_str_digits()", advice for the server's code
    body = b'{"seed": ' + b"9" * 5000 + b"}"
    res = client.post(f"/api/{endpoint}", content=body, headers=JSON)
    assert_refused(res, 400, "an integer of more than 4300 digits")
    assert "set_int_max_str_digits" not in res.json()["error"]


def test_errors__unknown_paths_and_methods_are_json(client):
    assert_refused(client.get("/api/nope"), 404, "/api/nope")
    assert_refused(client.get("/api/plan"), 405, "GET /api/plan")
    assert_refused(client.post("/api/jobs/nope/cancel"), 404, "unknown")


def test_errors__messages_carry_no_internals(root):
    assert public_message("c=np.float64(1.7) and k=np.int64(3)", root) == "c=1.7 and k=3"
    assert public_message(f"cannot write {root}/maps/a.npz", root) == "cannot write maps/a.npz"
    assert "tmp" not in public_message("scenario file '/tmp/tmpab12cd/upload.npz': bad", root)
    assert len(public_message("x" * 5000, root)) <= 600


def test_errors__a_bug_is_a_logged_500(client, monkeypatch, caplog):
    import uavthreat.web.app as web_app

    def broken(*args, **kwargs):
        raise KeyError("internal detail")

    monkeypatch.setattr(web_app, "occupancy_posterior", broken)
    with caplog.at_level(logging.ERROR, logger="uavthreat.web"):
        res = client.post("/api/fuse", json={"readings": [0.5]})
    assert_refused(res, 500, "a bug")
    assert "internal detail" not in res.text and "KeyError" not in res.text
    assert any(r.exc_info and r.exc_info[0] is KeyError for r in caplog.records)


def test_errors__a_client_leaving_mid_upload_logs_nothing(live_root, caplog):
    app = create_app(live_root, "tiny", warmup=False)
    token = app.state.web.token
    server = BackgroundServer(app)  # configures uvicorn's loggers, which do not propagate
    loggers = [logging.getLogger(name) for name in ("uvicorn", "uvicorn.error", "uavthreat.web")]
    for logger in loggers:
        logger.addHandler(caplog.handler)
    try:
        with caplog.at_level(logging.DEBUG), server:
            port = int(server.url.rsplit(":", 1)[1].strip("/"))
            for _ in range(30):
                s = socket.create_connection(("127.0.0.1", port))
                s.sendall(
                    f"POST /api/upload HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: "
                    f"application/octet-stream\r\nX-Uavthreat-Token: {token}\r\n"
                    "Content-Length: 1000000\r\n\r\n".encode()
                    + b"PK" * 1000
                )
                s.close()
            time.sleep(0.5)
    finally:
        for logger in loggers:
            logger.removeHandler(caplog.handler)
    tracebacks = [r for r in caplog.records if r.exc_info or "Traceback" in r.getMessage()]
    assert not tracebacks, [r.getMessage() for r in tracebacks]


def test_errors__a_job_error_is_sanitised(client):
    m = mission_of("tiny")
    body = {"mission": m, "n_uavs": 1, "pilot": {"kind": "model", "model": "nowhere/model.zip"}}
    res = client.post("/api/simulate", json=body)
    assert_refused(res, 404, "model")
    assert str(client.app.state.web.root) not in res.text


# ------------------------------------------------------------------------------ export bodies
@pytest.mark.parametrize(
    ("result", "status", "words"),
    [
        ({"sequential-penalty": 3}, 400, "must be an object"),
        ({"sequential-penalty": {"latent": None}}, 400, "report object"),
        ({"sequential-penalty": {"latent": {"episodes": "many"}}}, 400, "episodes"),
        ({"sequential-penalty": {"latent": {"episodes": 10, "seed": 1.5}}}, 400, "seed"),
        ({"sequential-penalty": {"quantum": {}}}, 400, "model 'quantum'"),
        (
            {"sequential-penalty": {"latent": {"episodes": 10, "seed": 0, "chunk_size": 64}}},
            409,
            "not a Monte Carlo run",
        ),
        ({"optimize": {"latent": {}}}, 409, "no plan of strategy"),
        (
            {"sequential-penalty": {"latent": {"distribution": [1.0], "p_at_least": {}}}},
            409,
            "not a Monte Carlo run",
        ),
        ([{"latent": {}}], 400, "monte_carlo_result"),
        ("stale", 400, "monte_carlo_result"),
    ],
)
def test_export__malformed_monte_carlo_results_are_4xx(client, result, status, words):
    body = {"mission": mission_of("tiny"), "team": {"n_uavs": 1}, "monte_carlo_result": result}
    assert_refused(client.post("/api/export", json=body), status, words)


@pytest.mark.parametrize(
    ("body", "words"),
    [
        ({"seed": -1}, "seed"),
        ({"seed": 2**60}, "seed"),
        ({"seed": "x"}, "seed"),
        ({"monte_carlo_job": "nope"}, "unknown"),
        ({"monte_carlo_job": 3}, "finished Monte Carlo job"),
        ({"team": {"n_uavs": 99}}, "n_uavs"),
    ],
)
def test_export__bad_parameters_are_4xx(client, body, words):
    res = client.post("/api/export", json={"mission": mission_of("tiny"), **body})
    assert 400 <= res.status_code < 500 and words.lower() in res.json()["error"].lower(), res.text


def test_fuzz__numpy_values_never_leak_into_messages(client):
    m = mission_of("tiny")
    p = np.array(m["p_kill"])
    for team in ({"c": 1e9}, {"penalty": -1.0}, {"r_min": 1e12}, {"k": 0}):
        res = client.post("/api/plan", json={"mission": m, "team": team})
        assert res.status_code == 400 and "np." not in res.text, res.text
    m["p_kill"] = (p + 1.7).tolist()
    res = client.post("/api/plan", json={"mission": m})
    assert res.status_code == 400 and "np." not in res.text, res.text
    assert client.post("/api/upload", content=b"x", headers=BYTES).status_code == 400
