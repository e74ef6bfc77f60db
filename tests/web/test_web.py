"""The web page in a real browser: headless Chromium (Debian's, SwiftShader for WebGL2) driven by
Selenium against daemons these tests start on loopback.

- the dashboard, the submit page and a job page load with no console errors;
- a submission through the page (file input, the viewer preset, Submit) shows its progress
  reaching 100 % and its maps;
- the viewer's plane panes, read back from the canvas at set lights, match the server's
  render.png of the same light (server/bake/render) within 2/255 RMS per method, for a +Y and a
  -Y (Unreal) bake, and the ground truth pane shows the server's exact render;
- sign-in with a token works, a wrong token is refused, the token never enters a URL;
- the dashboard pages through 1,000 queued jobs;
- without WebGL2 the viewer says so.

HBAKED names the daemon (ctest passes it), HBAKE_EXAMPLES the examples, HBAKE_SCREENSHOTS a folder
for the dashboard's and the viewer's screenshots (default: the pytest temp folder).
"""
import json
import math
import os
import struct
import subprocess
import sys
import time
import urllib.request
import zlib
from pathlib import Path

import pytest
from selenium import webdriver
from selenium.common.exceptions import TimeoutException
from selenium.webdriver.chrome.service import Service as ChromeService
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "client" / "python" / "tests"))
sys.path.insert(0, str(REPO / "client" / "python"))

from daemon import EXAMPLES, HBAKED, Daemon  # noqa: E402
from hbake import Client  # noqa: E402

VIEWER_SPEC = {"outputs": ["normal", "shadowed_normal", "ao", "bent_normal", "rnm"],
               "bent_normal": {"weighting": "uniform"}}
METHODS = ["normal", "bent_normal", "rnm", "shadowed_normal"]
CHROMIUM_FLAGS = ["--headless=new", "--no-sandbox", "--use-angle=swiftshader",
                  "--enable-unsafe-swiftshader", "--window-size=1700,1000",
                  "--disable-dev-shm-usage"]


def png16(width, height, value):
    """A 16-bit grayscale PNG of value(x, y) in [0, 1]."""
    rows = bytearray()
    for y in range(height):
        rows.append(0)
        for x in range(width):
            rows += struct.pack(">H", max(0, min(65535, round(value(x, y) * 65535))))

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(bytes(rows))) + chunk(b"IEND", b""))


def read_png(data):
    """(width, height, first channel as floats in [0, 1], rows top first) of an 8/16-bit PNG."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    at, idat = 8, b""
    while at < len(data):
        (n,) = struct.unpack(">I", data[at:at + 4])
        kind, body = data[at + 4:at + 8], data[at + 8:at + 8 + n]
        if kind == b"IHDR":
            width, height, depth, colour = struct.unpack(">IIBB", body[:10])
        elif kind == b"IDAT":
            idat += body
        at += 12 + n
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[colour]
    bpp = channels * depth // 8
    stride = width * bpp
    raw = zlib.decompress(idat)
    prev = bytearray(stride)
    out = []
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + ((a + b) >> 1)) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        for x in range(width):
            o = x * bpp
            out.append(((line[o] << 8) | line[o + 1]) / 65535 if depth == 16 else line[o] / 255)
        prev = line
    return width, height, out


def screenshot_dir(tmp_path_factory):
    d = os.environ.get("HBAKE_SCREENSHOTS")
    if not d:
        return tmp_path_factory.mktemp("screenshots")
    Path(d).mkdir(parents=True, exist_ok=True)
    return Path(d)


def make_browser(*extra_flags):
    options = webdriver.ChromeOptions()
    options.binary_location = "/usr/bin/chromium"
    for flag in CHROMIUM_FLAGS + list(extra_flags):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=ChromeService("/usr/bin/chromedriver"), options=options)
    driver.set_script_timeout(120)
    driver.set_page_load_timeout(60)
    return driver


def console_errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def wait_for(driver, condition, seconds=60, what="condition"):
    try:
        return WebDriverWait(driver, seconds, poll_frequency=0.1).until(lambda d: condition(d))
    except TimeoutException:
        pytest.fail(f"waited {seconds} s for {what}; console: {driver.get_log('browser')}")


@pytest.fixture(scope="module")
def daemon(tmp_path_factory):
    d = Daemon(tmp_path_factory.mktemp("web") / "data")
    d.data_dir.mkdir()
    d.start()
    yield d
    d.stop()


@pytest.fixture(scope="module")
def browser():
    driver = make_browser()
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def viewer_job(daemon):
    """A succeeded job with every map the viewer's panes read (the bundled rocks, 256 x 256)."""
    job = Client(daemon.url).submit(str(EXAMPLES / "rocks.png"), VIEWER_SPEC).wait(timeout=300)
    assert job.state == "succeeded", job.error
    return job.id


@pytest.fixture(scope="module")
def viewer_job_minus_y(daemon):
    """The same bake for an engine that wants -Y normal maps (Unreal): every vector map's y is
    negated in its files and the radiosity basis mirrored (its weights 1 and 2 trade places)."""
    spec = {**VIEWER_SPEC, "format": {"preset": "unreal"}}
    job = Client(daemon.url).submit(str(EXAMPLES / "rocks.png"), spec).wait(timeout=300)
    assert job.state == "succeeded", job.error
    assert job.data["spec"]["format"]["normal_y"] == "-Y"
    return job.id


def test_dashboard_submit_and_job_pages_load_with_no_console_errors(daemon, browser, viewer_job,
                                                                    tmp_path_factory):
    browser.get(daemon.url + "/")
    wait_for(browser, lambda d: d.find_elements(By.CSS_SELECTOR, f'tr[data-job="{viewer_job}"]'),
             what="the job's row")
    wait_for(browser, lambda d: "pocl" in d.find_element(By.ID, "devices").text, what="devices")
    assert "succeeded" in browser.find_element(By.ID, "counts").text
    browser.save_screenshot(str(screenshot_dir(tmp_path_factory) / "web-dashboard.png"))
    browser.get(daemon.url + "/#/submit")
    wait_for(browser, lambda d: d.find_elements(By.CSS_SELECTOR, '[data-path="outputs"] input'),
             what="the spec form")
    # The form is the schema's: one checkbox per map of the map table.
    schema = json.load(urllib.request.urlopen(daemon.url + "/v1/spec-schema"))
    boxes = browser.find_elements(By.CSS_SELECTOR, '[data-path="outputs"] input')
    assert [b.get_attribute("value") for b in boxes] == schema["properties"]["outputs"]["items"]["enum"]
    browser.get(daemon.url + f"/#/jobs/{viewer_job}")
    wait_for(browser, lambda d: len([i for i in d.find_elements(By.CSS_SELECTOR, "#maps img")
                                     if d.execute_script("return arguments[0].naturalWidth", i) > 0]) == 5,
             what="the five map previews")
    browser.execute_script("document.getElementById('manifest-box').open = true")
    wait_for(browser, lambda d: "hbake_version" in d.find_element(By.ID, "manifest").text, what="the manifest")
    assert console_errors(browser) == []


def test_a_submission_through_the_page_shows_progress_reaching_100_percent(daemon, browser, tmp_path):
    height = tmp_path / "waves.png"
    height.write_bytes(png16(192, 192, lambda x, y: 0.5 + 0.3 * math.sin(x / 9.0) * math.cos(y / 13.0)))
    browser.get(daemon.url + "/#/submit")
    wait_for(browser, lambda d: d.find_elements(By.CSS_SELECTOR, '[data-path="outputs"] input'),
             what="the spec form")
    picker = browser.find_element(By.ID, "file")
    browser.execute_script("arguments[0].hidden = false", picker)
    picker.send_keys(str(height))
    browser.find_element(By.ID, "viewer-preset").click()
    wait_for(browser, lambda d: d.find_element(By.ID, "submit").is_enabled(), what="Submit enabled")
    browser.find_element(By.ID, "submit").click()
    wait_for(browser, lambda d: "#/jobs/" in d.current_url, what="the job page")
    job_id = browser.current_url.rsplit("/", 1)[1]

    def done(d):
        text = d.find_element(By.ID, "job-progress").text
        return "succeeded" in text and "100 %" in d.find_element(By.ID, "percent").text

    wait_for(browser, done, seconds=240, what="100 % and succeeded")
    job = Client(daemon.url).job(job_id)
    assert job.state == "succeeded"
    assert sorted(o["map"] for o in job.outputs) == sorted(VIEWER_SPEC["outputs"])
    assert job.data["spec"]["bent_normal"]["weighting"] == "uniform"
    wait_for(browser, lambda d: len(d.find_elements(By.CSS_SELECTOR, "#maps figure")) == 5, what="maps")
    assert console_errors(browser) == []


def test_the_job_page_shows_the_inputs_warnings_and_the_channel_read(daemon, browser):
    client = Client(daemon.url)
    doubtful = client.submit(png16(3, 3, lambda x, y: 0.5), {"outputs": ["normal"]})
    assert len(doubtful.warnings) == 2, doubtful.data
    browser.get(daemon.url + f"/#/jobs/{doubtful.id}")
    wait_for(browser, lambda d: d.find_elements(By.CSS_SELECTOR, "#warnings li"), what="the warnings")
    items = [li.text for li in browser.find_elements(By.CSS_SELECTOR, "#warnings li")]
    assert items == doubtful.warnings
    assert browser.find_element(By.ID, "job-input").text.endswith(", channel Y")
    # A job with nothing doubtful has no warnings card.
    plain = client.submit(EXAMPLES / "rocks.png", {"outputs": ["normal"]})
    assert plain.warnings == []
    browser.get(daemon.url + f"/#/jobs/{plain.id}")
    wait_for(browser, lambda d: "rocks.png" in d.find_element(By.ID, "job-input").text, what="the job")
    assert browser.find_elements(By.ID, "warnings") == []
    assert console_errors(browser) == []


def test_the_header_shows_the_devices_and_a_finished_job_resubmits_and_purges(daemon, browser):
    client = Client(daemon.url)
    devices = client.devices()
    job = client.submit(EXAMPLES / "rocks.png", {"outputs": ["normal"]})
    assert job.wait(timeout=120).state == "succeeded"
    for page in ("/#/submit", f"/#/jobs/{job.id}"):
        browser.get(daemon.url + page)
        wait_for(browser, lambda d: d.find_elements(By.CSS_SELECTOR, "#device-bar .chip"), what="device chips")
        chips = browser.find_elements(By.CSS_SELECTOR, "#device-bar .chip")
        assert [c.get_attribute("data-device") for c in chips] == [d.qualified_id or d.id for d in devices]
        assert all(c.text.split()[-1] in ("idle", "busy", "starting", "quarantined") for c in chips)
    # The devices come before the jobs on the dashboard.
    browser.get(daemon.url + "/#/")
    wait_for(browser, lambda d: d.find_elements(By.CSS_SELECTOR, "#devices tr"), what="the devices card")
    cards = [c.find_element(By.TAG_NAME, "h2").text for c in browser.find_elements(By.CSS_SELECTOR, "main > section.card")]
    assert cards[:2] == ["Devices", "Jobs"], cards
    # Resubmit: a new job, the same upload and spec, and its page.
    browser.get(daemon.url + f"/#/jobs/{job.id}")
    wait_for(browser, lambda d: d.find_element(By.ID, "resubmit").is_enabled(), what="Resubmit enabled")
    browser.find_element(By.ID, "resubmit").click()
    wait_for(browser, lambda d: "#/jobs/" in d.current_url and not d.current_url.endswith(job.id),
             what="the new job's page")
    again = client.job(browser.current_url.rsplit("/", 1)[1])
    assert again.id != job.id
    assert again.data["spec"] == job.data["spec"]
    assert again.data["input"]["sha256"] == job.data["input"]["sha256"]
    assert again.data["input"]["filename"] == "rocks.png"
    assert again.wait(timeout=120).state == "succeeded"
    # Purge: confirmed, the job and its files are gone and the page returns to the dashboard.
    browser.get(daemon.url + f"/#/jobs/{job.id}")
    wait_for(browser, lambda d: d.find_element(By.ID, "purge").is_enabled(), what="Purge enabled")
    browser.execute_script("window.confirm = () => true")
    browser.find_element(By.ID, "purge").click()
    wait_for(browser, lambda d: d.current_url.endswith("#/"), what="back to the dashboard")
    with pytest.raises(Exception) as gone:
        client.job(job.id)
    assert getattr(gone.value, "status", None) == 404
    assert console_errors(browser) == []


def open_viewer(browser, daemon, job_id):
    browser.get(daemon.url + f"/#/view/{job_id}")
    wait_for(browser, lambda d: d.execute_script("return !!window.hbakeViewer && !!window.hbakeViewer.ready"),
             what="the viewer")
    result = browser.execute_async_script(
        "const done = arguments[0];"
        "window.hbakeViewer.ready.then(() => done('ok'), (e) => done('error: ' + e.message));")
    assert result == "ok"


@pytest.mark.parametrize("elevation,azimuth,frame", [(30, 60, "+Y"), (12, 250, "+Y"), (40, 300, "-Y")])
def test_viewer_plane_panes_match_the_servers_render(daemon, browser, viewer_job, viewer_job_minus_y,
                                                     elevation, azimuth, frame, tmp_path_factory):
    job_id = viewer_job if frame == "+Y" else viewer_job_minus_y
    open_viewer(browser, daemon, job_id)
    if elevation == 30:  # the default view, for the README
        browser.execute_script("hbakeViewer.setShape('torus'); hbakeViewer.setLight(35, 135)")
        time.sleep(0.5)
        browser.save_screenshot(str(screenshot_dir(tmp_path_factory) / "web-viewer.png"))
        browser.execute_script("hbakeViewer.setShape('plane')")
    browser.execute_script(f"hbakeViewer.setCompare(true); hbakeViewer.setLight({elevation}, {azimuth})")
    wait_for(browser, lambda d: d.execute_script("return hbakeViewer.truthReady()"), what="the ground truth")
    for method in METHODS + ["ground_truth"]:
        pane = browser.execute_script(f"return hbakeViewer.readPane('{method}')")
        assert pane["ok"], method
        url = (f"{daemon.url}/v1/jobs/{job_id}/render.png?method={method}"
               f"&elevation={elevation}&azimuth={azimuth}")
        width, height, server = read_png(urllib.request.urlopen(url).read())
        assert (pane["width"], pane["height"]) == (width, height) == (256, 256)
        diff = [p / 255 - s for p, s in zip(pane["pixels"], server)]
        rms = math.sqrt(sum(x * x for x in diff) / len(diff))
        print(f"{method} ({frame}) at ({elevation}, {azimuth}): RMS {rms * 255:.3f}/255, "
              f"max {max(map(abs, diff)) * 255:.2f}/255")
        assert rms <= 2 / 255, f"{method}: RMS {rms * 255:.2f}/255"
    # The shading does move with the light: the panes are not a fixed picture.
    browser.execute_script(f"hbakeViewer.setLight({90 - elevation}, {azimuth + 90})")
    moved = browser.execute_script("return hbakeViewer.readPane('shadowed_normal')")["pixels"]
    assert sum(abs(a - b) for a, b in zip(moved, pane["pixels"])) > 0
    assert console_errors(browser) == []


def test_sign_in_with_a_token_and_a_wrong_one_is_refused(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    token = subprocess.run([HBAKED, "token", "create", "--data-dir", str(data), "--name", "web",
                            "--scope", "submit"], check=True, capture_output=True, text=True).stdout.strip()
    token = next(w for w in token.split() if w.startswith("hbk_"))
    d = Daemon(data, "--auth", "token").start()
    driver = make_browser()
    try:
        driver.get(d.url + "/")
        wait_for(driver, lambda b: b.find_element(By.ID, "sign-in").is_displayed(), what="the sign-in form")
        field = driver.find_element(By.ID, "token")
        field.send_keys("hbk_" + "0" * 48)
        driver.find_element(By.CSS_SELECTOR, "#sign-in-form button").click()
        wait_for(driver, lambda b: "refused" in b.find_element(By.ID, "sign-in-error").text,
                 what="the refusal")
        assert driver.execute_script("return sessionStorage.getItem('hbake-token')") is None
        field.clear()
        field.send_keys(token)
        driver.find_element(By.CSS_SELECTOR, "#sign-in-form button").click()
        wait_for(driver, lambda b: not b.find_element(By.ID, "sign-in").is_displayed()
                 and b.find_elements(By.ID, "jobs"), what="the dashboard after sign-in")
        assert "signed in" in driver.find_element(By.ID, "who").text
        assert driver.execute_script("return sessionStorage.getItem('hbake-token')") == token
        # The token works for what the page does next (a submission) and is never in a URL.
        Client(d.url, token=token).submit(str(EXAMPLES / "rocks.png"), {"outputs": ["ao"]})
        wait_for(driver, lambda b: b.find_elements(By.CSS_SELECTOR, "tr[data-job]"), what="a job row")
        assert token not in driver.current_url
        urls = driver.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
        assert urls and not any(token in u for u in urls)
        # Signing out forgets it.
        driver.find_element(By.ID, "sign-out").click()
        wait_for(driver, lambda b: b.find_element(By.ID, "sign-in").is_displayed(), what="signed out")
        assert driver.execute_script("return sessionStorage.getItem('hbake-token')") is None
        # The only console errors are the refused requests themselves (401 answers).
        assert all("401" in e["message"] for e in console_errors(driver)), console_errors(driver)
    finally:
        driver.quit()
        d.stop()


def test_the_dashboard_pages_through_a_thousand_queued_jobs(tmp_path):
    data = tmp_path / "data"
    data.mkdir()
    d = Daemon(data, "--devices", "none", "--max-queue", "2000").start()
    driver = make_browser()
    try:
        client = Client(d.url)
        tiny = png16(8, 8, lambda x, y: (x * y) / 64)
        for i in range(1000):
            client.submit(tiny, {"outputs": ["ao"], "priority": i % 101})
        started = time.monotonic()
        driver.get(d.url + "/")
        wait_for(driver, lambda b: len(b.find_elements(By.CSS_SELECTOR, "tr[data-job]")) == 50,
                 what="the first page of 50")
        first_page = time.monotonic() - started
        wait_for(driver, lambda b: "queued 1000" in b.find_element(By.ID, "counts").text, what="counts")
        ids = set()
        pages = 0
        shown = "return [...document.querySelectorAll('tr[data-job]')].map((r) => r.dataset.job)"
        while True:
            rows = driver.execute_script(shown)
            ids.update(rows)
            pages += 1
            if not driver.execute_script("return !document.getElementById('next').disabled"):
                break
            driver.find_element(By.ID, "next").click()
            wait_for(driver, lambda b: (b.execute_script(shown) or [rows[0]])[0] != rows[0],
                     what=f"page {pages + 1}")
        assert pages == 20 and len(ids) == 1000
        # The page stays responsive: a script turn takes little time with the list live.
        lag = driver.execute_async_script(
            "const done = arguments[0], t = performance.now(); setTimeout(() => done(performance.now() - t), 0);")
        print(f"first page of 1000 queued jobs shown in {first_page:.2f} s; timer lag {lag:.1f} ms")
        assert console_errors(driver) == []
    finally:
        driver.quit()
        d.stop()


def test_the_viewer_says_so_when_webgl2_is_missing(daemon, viewer_job):
    driver = make_browser("--disable-3d-apis")
    try:
        driver.get(daemon.url + f"/#/view/{viewer_job}")
        wait_for(driver, lambda b: "no WebGL2" in b.find_element(By.ID, "viewer-status").text,
                 what="the missing-WebGL2 message")
        # The rest of the page still works.
        driver.get(daemon.url + f"/#/jobs/{viewer_job}")
        wait_for(driver, lambda b: b.find_elements(By.CSS_SELECTOR, "#maps figure"), what="the job page")
    finally:
        driver.quit()
