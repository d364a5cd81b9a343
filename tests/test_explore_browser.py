"""The explorer's page in a real headless browser (Debian's chromium and chromium-driver, through
selenium): it loads with nothing from outside the machine, renders, follows a control, and its
screenshot is README's docs/images/explorer.png: rewritten only by
`python -m pytest tests/test_explore_browser.py --regen-golden` (look at it before committing); a
plain run saves it in the test's temporary folder.

Skipped, with the reason, only where no browser can be had: selenium not installed, or no
chromium / chromedriver binary (.ci/run installs both: apt-get install chromium chromium-driver).
"""
import base64
import shutil
import threading
from pathlib import Path

import pytest

webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is not installed (pip install selenium)")

from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402

from polyshade.explore import Explorer, make_server  # noqa: E402

SCREENSHOT = Path(__file__).resolve().parents[1] / "docs" / "images" / "explorer.png"


def _binary(*names):
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def server():
    srv = make_server(Explorer(), "127.0.0.1", 0, warm=True)
    thread = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    thread.start()
    yield srv
    srv.shutdown()
    srv.server_close()


@pytest.fixture(scope="module")
def browser():
    chromium = _binary("chromium", "chromium-browser", "google-chrome")
    driver_path = _binary("chromedriver")
    if chromium is None or driver_path is None:
        pytest.skip("no headless browser: install Debian's chromium and chromium-driver "
                    "(apt-get install chromium chromium-driver)")
    options = webdriver.ChromeOptions()
    options.binary_location = chromium
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--disable-gpu",
                     "--window-size=1600,1000", "--hide-scrollbars", "--force-device-scale-factor=1"):
        options.add_argument(argument)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=webdriver.ChromeService(executable_path=driver_path))
    driver.set_page_load_timeout(30)
    yield driver
    driver.quit()


def _frames(driver):
    return int(driver.find_element(By.TAG_NAME, "body").get_attribute("data-frames") or 0)


def _wait_for_frame(driver, after, timeout=30):
    """Wait until the page has shown more than `after` frames and no request is pending."""
    WebDriverWait(driver, timeout).until(
        lambda d: _frames(d) > after and d.execute_script("return !inflight && pending === null;"))
    return _frames(driver)


def _png(driver, element_id):
    src = driver.find_element(By.ID, element_id).get_attribute("src")
    assert src.startswith("data:image/png;base64,")
    return base64.b64decode(src.split(",", 1)[1])


def test_page_renders_follows_a_control_and_is_screenshotted(server, browser, regen_golden, tmp_path):
    browser.get(server.url)
    count = _wait_for_frame(browser, 0)
    status = browser.find_element(By.ID, "status").text
    assert "server" in status and "ms" in status, status
    left, right, error = (_png(browser, f"img-{side}") for side in ("left", "right", "error"))
    captions = browser.find_element(By.ID, "cap-left").text
    assert "gouraud" in captions and "MAE" in captions and "PSNR" in captions
    assert "phong" in browser.find_element(By.ID, "cap-right").text

    # Move a slider with the keyboard, as a user would: ks goes up, both panes change.
    ks = browser.find_element(By.ID, "p-ks")
    before = ks.get_attribute("value")
    ks.send_keys(Keys.ARROW_RIGHT * 20)
    assert float(ks.get_attribute("value")) > float(before)
    count = _wait_for_frame(browser, count)
    assert _png(browser, "img-left") != left
    assert _png(browser, "img-right") != right

    # Another mode in the right pane: its image and its caption follow.
    right = _png(browser, "img-right")
    Select(browser.find_element(By.ID, "p-right")).select_by_value("flat")
    count = _wait_for_frame(browser, count)
    assert _png(browser, "img-right") != right
    assert "flat" in browser.find_element(By.ID, "cap-right").text

    # Pick a scanline by clicking the left pane: the row moves, the plot is redrawn from new data.
    image = browser.find_element(By.ID, "img-left")
    webdriver.ActionChains(browser).move_to_element_with_offset(image, 0, -image.size["height"] // 4).click().perform()
    count = _wait_for_frame(browser, count)
    row = browser.execute_script("return lastFrame.profile.row;")
    assert 100 < row < 160, row
    assert "row %d" % row in browser.find_element(By.ID, "row-label").text

    # Nothing was refused by the page's Content-Security-Policy, and no script error happened.
    problems = [entry for entry in browser.get_log("browser") if entry["level"] in ("SEVERE", "WARNING")]
    assert not problems, problems

    # The screenshot of README: back to the default Gouraud | Phong pair.
    Select(browser.find_element(By.ID, "p-right")).select_by_value("phong")
    _wait_for_frame(browser, count)
    screenshot = SCREENSHOT if regen_golden else tmp_path / "explorer.png"
    height = browser.execute_script("return document.documentElement.scrollHeight;")
    browser.execute_cdp_cmd("Emulation.setDeviceMetricsOverride",
                            {"width": 1600, "height": int(height), "deviceScaleFactor": 1, "mobile": False})
    assert browser.save_screenshot(str(screenshot))
    assert screenshot.stat().st_size > 10_000
