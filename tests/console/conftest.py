"""Browser tests drive Debian's chromium headless through its chromedriver (Selenium) and Debian's
firefox-esr headless through its own remote protocol, Marionette (``marionette_driver``, Mozilla's
client of the protocol geckodriver speaks to Firefox; geckodriver itself is packaged neither by
Debian nor, for Linux, by PyPI or npm).  Where a browser or its driver is missing its tests skip,
except under CI (``CI`` set), where they fail: .ci/run installs them."""

import os
import shutil
import tempfile

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
FIREFOX = shutil.which("firefox-esr") or shutil.which("firefox")
BROWSERS = ("chromium", "firefox")


def _need(ok: bool, msg: str):
    if ok:
        return
    if os.environ.get("CI"):
        pytest.fail(msg)
    pytest.skip(msg)


class FirefoxPage:
    """The part of Selenium's WebDriver the console tests use, over Marionette: ``get``,
    ``find_element(s)`` (W3C locator strategies: ``"id"``, ``"css selector"``, ``"tag name"``),
    ``execute_script`` and ``quit``; the elements are Marionette's (``text``, ``click``,
    ``clear``, ``send_keys``, ``get_attribute``)."""

    name = "firefox"

    def __init__(self):
        from marionette_driver.marionette import Marionette

        from ironbird.console.launch import free_tcp_port

        log = os.path.join(tempfile.gettempdir(), f"ironbird-gecko-{os.getpid()}.log")  # not the cwd
        self.m = Marionette(host="127.0.0.1", port=free_tcp_port(), bin=FIREFOX, headless=True,
                            startup_timeout=180, gecko_log=log)  # fmt: skip
        self.m.start_session()
        self.m.set_window_rect(width=1400, height=1900)

    def get(self, url):
        self.m.navigate(url)

    def find_element(self, by, value):
        return self.m.find_element(by, value)

    def find_elements(self, by, value):
        return self.m.find_elements(by, value)

    def execute_script(self, script):
        return self.m.execute_script(script, new_sandbox=False)

    def quit(self):
        try:
            self.m.delete_session()
        finally:
            self.m.cleanup()


def _chromium():
    _need(bool(CHROMIUM and CHROMEDRIVER),
          "chromium and chromium-driver are needed (apt-get install chromium chromium-driver)")  # fmt: skip
    pytest.importorskip("selenium")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1400,1900"):  # fmt: skip
        opts.add_argument(a)
    opts.binary_location = CHROMIUM
    d = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    return d


def _firefox():
    _need(bool(FIREFOX), "firefox-esr is needed (apt-get install firefox-esr)")
    try:
        import marionette_driver  # noqa: F401
    except ImportError:
        _need(False, "marionette-driver is needed (pip install marionette-driver, in the test extra)")
    return FirefoxPage()


@pytest.fixture(scope="module")
def browser_factory():
    """``make(kind)`` starts a headless ``"chromium"`` or ``"firefox"``; all are closed at the end
    of the module."""
    made = []

    def make(kind="chromium"):
        d = _chromium() if kind == "chromium" else _firefox()
        made.append(d)
        return d

    yield make
    for d in made:
        try:
            d.quit()
        except Exception:
            pass
