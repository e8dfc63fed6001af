"""A real headless Chromium (Debian's ``chromium`` + ``chromium-driver``) driven by Selenium.

One browser per test module: starting Chromium costs a second or two on a small machine.
Outside CI a machine without the packages skips these tests; in CI (``CI`` set) it fails,
because the view's browser tests are part of what CI promises.
"""
from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--window-size=1280,860")


def browser_or_skip() -> None:
    missing = [p for p in (CHROMIUM, CHROMEDRIVER) if not os.path.exists(p)]
    if missing:
        message = f"headless Chromium needed ({', '.join(missing)} missing: apt-get install chromium chromium-driver)"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)


def start_browser() -> Any:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser_or_skip()
    options = webdriver.ChromeOptions()
    profile = tempfile.mkdtemp(prefix="dgf-view-chromium-")
    # The browser runs niced: on a 2-core machine its rendering must not starve the flight under
    # test (the control loop stops streaming after a stall, as it should on a real ground station).
    wrapper = os.path.join(profile, "chromium-niced")
    with open(wrapper, "w") as f:
        f.write(f'#!/bin/sh\nexec nice -n 10 "{CHROMIUM}" "$@"\n')
    os.chmod(wrapper, 0o755)
    profile_dir = os.path.join(profile, "profile")
    options.binary_location = wrapper
    for flag in (*FLAGS, f"--user-data-dir={profile_dir}"):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(executable_path=CHROMEDRIVER), options=options)
    driver.set_page_load_timeout(30)
    driver.set_script_timeout(30)
    driver._dgf_profile = profile  # noqa: SLF001 - removed in close_browser
    return driver


def close_browser(driver: Any) -> None:
    try:
        driver.quit()
    finally:
        shutil.rmtree(getattr(driver, "_dgf_profile", ""), ignore_errors=True)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    driver = start_browser()
    try:
        yield driver
    finally:
        close_browser(driver)


def js(driver: Any, expr: str) -> Any:
    """The value of a JavaScript expression in the page (``dgfView`` is the page's state)."""
    return driver.execute_script(f"return ({expr});")


def wait_for(cond: Callable[[], Any], timeout: float, what: str, *, every: float = 0.1,
             detail: Callable[[], Any] | None = None) -> Any:
    deadline = time.monotonic() + timeout
    last_error: Exception | None = None
    while time.monotonic() < deadline:
        try:
            value = cond()
            if value:
                return value
        except Exception as err:  # the page may be between loads
            last_error = err
        time.sleep(every)
    shown = ""
    if detail is not None:
        try:
            shown = f"; {detail()}"
        except Exception as err:  # noqa: BLE001 - the detail is only for the message
            shown = f"; (no detail: {err!r})"
    raise AssertionError(f"timed out after {timeout:g} s waiting for {what}" +
                         (f" (last error: {last_error!r})" if last_error else "") + shown)


def pixel(driver: Any, x: float, y: float) -> tuple[int, int, int]:
    """The map canvas's colour at CSS pixel (x, y): what the operator actually sees there."""
    rgb = driver.execute_script("""
        const c = document.getElementById('map'), d = window.devicePixelRatio || 1;
        const g = c.getContext('2d');
        const p = g.getImageData(Math.round(arguments[0] * d), Math.round(arguments[1] * d), 1, 1).data;
        return [p[0], p[1], p[2]];""", x, y)
    return tuple(rgb)  # type: ignore[return-value]
