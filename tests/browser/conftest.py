"""A real Cadence server on loopback and Debian's headless chromium.

The server is a subprocess (``python -m uvicorn --factory service.app:create_app``)
with its own temporary data directory, so the browser talks to exactly what a
user would run. Playwright's own browser download does not work on these
machines, so the tests drive ``/usr/bin/chromium`` (``CADENCE_CHROMIUM``
overrides) and skip cleanly when it, or playwright, is absent.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from tests.distributed.servers import free_port, terminate

ROOT = Path(__file__).resolve().parents[2]
HERE = Path(__file__).resolve().parent
CHROMIUM = Path(os.environ.get("CADENCE_CHROMIUM", "/usr/bin/chromium"))
SCREENSHOTS = ROOT / "artifacts" / "screenshots"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking"]


@pytest.fixture(scope="session")
def walk_bvh() -> Path:
    """360 frames of CMU 12_01 (a straight walk, about 2.4 strides: the fewest in which
    the whole-skeleton fundamental is found), as the corpus has it."""
    return HERE / "fixtures" / "cmu_walk_short.bvh"


@pytest.fixture(scope="session")
def server(tmp_path_factory: pytest.TempPathFactory):
    """Base URL of a uvicorn running the app factory on a free loopback port."""
    data_dir = tmp_path_factory.mktemp("cadence-data")
    port = free_port()
    env = dict(os.environ, CADENCE_DATA_DIR=str(data_dir), CADENCE_WORKERS="1")
    log_path = data_dir / "server.log"
    log = open(log_path, "wb")
    proc = subprocess.Popen(
        [sys.executable, "-m", "uvicorn", "--factory", "service.app:create_app",
         "--host", "127.0.0.1", "--port", str(port), "--log-level", "warning"],
        cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    try:
        while True:
            if proc.poll() is not None:
                log.flush()
                pytest.fail(f"the server exited with {proc.returncode}:\n{log_path.read_text(errors='replace')[-3000:]}")
            try:
                if httpx.get(f"{base}/readyz", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"the server was not ready in 60 s:\n{log_path.read_text(errors='replace')[-3000:]}")
            time.sleep(0.2)
        yield base
    finally:
        terminate(proc, timeout_s=15)
        log.close()


@pytest.fixture(scope="package")  # playwright runs an event loop in this thread: stop it with the browser tests
def browser():
    if not CHROMIUM.exists():
        pytest.skip(f"no chromium at {CHROMIUM} (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True, args=CHROMIUM_ARGS)
        try:
            yield b
        finally:
            b.close()


@pytest.fixture
def page(browser, server, request):
    """A fresh 1280×800 page on the server's front page; console errors are collected."""
    context = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True,
                                  base_url=server)
    pg = context.new_page()
    pg.console_errors = []  # type: ignore[attr-defined]
    pg.on("console", lambda m: m.type == "error" and pg.console_errors.append(m.text))
    pg.on("pageerror", lambda e: pg.console_errors.append(str(e)))
    pg.goto("/")
    pg.wait_for_selector("body[data-ready='true']")
    yield pg
    if request.node.rep_call.failed if hasattr(request.node, "rep_call") else False:
        save_screenshot(pg, f"FAILED-{request.node.name}")
    context.close()


@pytest.fixture
def screenshot():
    """save(page, name): a full-page PNG under artifacts/screenshots/ (gitignored)."""
    return save_screenshot


def save_screenshot(pg, name: str, *, full_page: bool = True) -> Path:
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    pg.screenshot(path=str(path), full_page=full_page)
    return path


@pytest.hookimpl(tryfirst=True, hookwrapper=True)
def pytest_runtest_makereport(item, call):
    # Lets the page fixture know whether the test failed, to keep a screenshot of it.
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)
