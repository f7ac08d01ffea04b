"""Fixtures of the web tests: the API client, a live server in a thread and headless Chromium."""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from uavthreat.web.app import create_app
from uavthreat.web.server import BackgroundServer


@pytest.fixture
def root(tmp_path: Path) -> Path:
    """The server's directory (it may read and write only here)."""
    d = tmp_path / "root"
    d.mkdir()
    return d


@pytest.fixture
def client(root: Path):
    from starlette.testclient import TestClient

    with TestClient(create_app(root), raise_server_exceptions=False) as c:
        yield c


@pytest.fixture(scope="module")
def live_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("live-root")


@pytest.fixture(scope="module")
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


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=chromium_path(), args=["--no-sandbox", "--disable-gpu"]
        )
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser, live_server):
    context = browser.new_context(viewport={"width": 1400, "height": 1000}, accept_downloads=True)
    pg = context.new_page()
    pg.set_default_timeout(20_000)
    errors: list[str] = []
    pg.on("pageerror", lambda exc: errors.append(str(exc)))
    pg.goto(live_server.url)
    pg.wait_for_function("document.body.dataset.planned !== undefined")
    yield pg
    context.close()
    assert not errors, f"JavaScript errors on the page: {errors}"
