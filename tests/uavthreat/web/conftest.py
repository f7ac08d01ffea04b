"""Fixtures of the web tests: the API client, a live server in a thread and headless Chromium."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavthreat.web.app import create_app
from uavthreat.web.server import BackgroundServer

#: The address the test client sends (a name the server answers, as a browser would).
BASE_URL = "http://127.0.0.1:8000"


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """The server's directory (it may read and write only here)."""
    d = tmp_path / "root"
    d.mkdir()
    return d


def api_client(app):
    """Starlette's test client as the page: the server's address and its token."""
    from starlette.testclient import TestClient

    token = app.state.web.token
    return TestClient(
        app, base_url=BASE_URL, raise_server_exceptions=False, headers={"x-uavthreat-token": token}
    )


@pytest.fixture
def client(root: Path):
    with api_client(create_app(root, warmup=False)) as c:
        yield c


@pytest.fixture(scope="session")
def live_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("live-root")


@pytest.fixture(scope="session")
def live_server(live_root: Path) -> Iterator[BackgroundServer]:
    server = BackgroundServer(create_app(live_root)).start()
    try:
        yield server
    finally:
        server.stop()


def chromium_path() -> str:
    """Debian's chromium (Playwright's own browser download is not used)."""
    for name in (os.environ.get("UAVTHREAT_CHROMIUM"), "chromium", "chromium-browser"):
        if name and shutil.which(name):
            return shutil.which(name)  # type: ignore[return-value]
    pytest.fail(
        "no chromium found: install it (apt-get install -y chromium, as .ci/run does) or set "
        "UAVTHREAT_CHROMIUM to a Chromium binary"
    )


@pytest.fixture(scope="session")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=chromium_path(),
            # evil.example resolves to this machine: a DNS-rebinding page, as an attacker's
            args=[
                "--no-sandbox",
                "--disable-gpu",
                "--host-resolver-rules=MAP evil.example 127.0.0.1",
            ],
        )
        try:
            yield b
        finally:
            b.close()


def open_page(browser, url: str, viewport=(1400, 1000), **options):
    """A page of the planning page; Playwright's waits evaluate strings, which the page's
    Content-Security-Policy forbids, so the tests' contexts bypass it (one test does not)."""
    width, height = viewport
    context = browser.new_context(
        viewport={"width": width, "height": height},
        accept_downloads=True,
        bypass_csp=True,
        **options,
    )
    pg = context.new_page()
    pg.set_default_timeout(30_000)
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.goto(url)
    pg.wait_for_function("document.body.dataset.planned !== undefined")
    settle(pg)
    return context, pg, errors


def settle(pg) -> None:
    """Wait until the views have their final size (they follow the table's width)."""
    pg.wait_for_function("!app.layoutPending && performance.now() - app.layoutAt > 100")


@pytest.fixture(scope="session")
def shared_page(browser, live_server):
    """One page of the planning page for the tests, and its JavaScript errors (loading a page
    costs seconds on a busy machine; each test starts from ``app.reset()`` instead)."""
    context, pg, errors = open_page(browser, live_server.url)
    yield pg, errors
    context.close()


@pytest.fixture
def page(shared_page):
    """The planning page on the §8 map with every control at its default."""
    pg, errors = shared_page
    errors.clear()
    pg.keyboard.press("Escape")
    pg.mouse.move(0, 0)
    before = int(pg.evaluate("document.body.dataset.planned || 0"))
    pg.evaluate("app.reset()")
    pg.wait_for_function(
        f"Number(document.body.dataset.planned) > {before} && !app.inflight && app.pending === null"
    )
    settle(pg)
    pg.evaluate("document.activeElement && document.activeElement.blur()")
    yield pg
    assert not errors, f"JavaScript errors on the page: {errors}"
