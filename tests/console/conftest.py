"""Browser tests drive Debian's chromium headless through its chromedriver (Selenium); where they
are missing the tests skip, except under CI (``CI`` set), where they fail: .ci/run installs them."""

import os
import shutil

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


def _need_browser():
    if CHROMIUM and CHROMEDRIVER:
        return
    msg = "chromium and chromium-driver are needed (apt-get install chromium chromium-driver)"
    if os.environ.get("CI"):
        pytest.fail(msg)
    pytest.skip(msg)


@pytest.fixture(scope="module")
def browser_factory():
    _need_browser()
    pytest.importorskip("selenium")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    made = []

    def make():
        opts = webdriver.ChromeOptions()
        for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                  "--window-size=1400,1900"):  # fmt: skip
            opts.add_argument(a)
        opts.binary_location = CHROMIUM
        d = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
        made.append(d)
        return d

    yield make
    for d in made:
        try:
            d.quit()
        except Exception:
            pass
