"""Screenshots of the web page for docs/ (README, docs/web.md), and the viewer's frame rate at
2048 x 2048 in this browser. Run by bench/web.sh:

    HBAKED=build/release/server/hbaked /usr/bin/python3 tests/web/screenshots.py docs/

A daemon on loopback with one finished viewer job (the bundled rocks), a long job running and a
few queued behind it; then the dashboard, the job page, the viewer (torus) and the viewer in
compare mode. Prints the frame rates as JSON on its last line.
"""
import json
import math
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from test_web import EXAMPLES, VIEWER_SPEC, Client, Daemon, make_browser, png16, wait_for  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402


def fps_of(driver, seconds=4.0):
    """Frames per second of the spinning viewer (every frame redraws all five panes)."""
    driver.execute_script("hbakeViewer.setAnimate(true)")
    time.sleep(seconds)
    fps = driver.execute_script("return hbakeViewer.fps()")
    driver.execute_script("hbakeViewer.setAnimate(false)")
    return fps


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        data = Path(tmp) / "data"
        data.mkdir()
        d = Daemon(data).start()
        driver = make_browser()
        figures = {}
        try:
            client = Client(d.url)
            rocks = client.submit(str(EXAMPLES / "rocks.png"), VIEWER_SPEC).wait(timeout=300)
            big = png16(2048, 2048, lambda x, y: 0.5 + 0.25 * math.sin(x / 23.0) * math.cos(y / 31.0)
                        + 0.1 * math.sin((x + 2 * y) / 7.0))
            large = client.submit(big, {**VIEWER_SPEC, "quality": "draft"}).wait(timeout=900)
            waves = png16(1024, 1024, lambda x, y: 0.5 + 0.4 * math.sin(x / 17.0) * math.sin(y / 11.0))
            running = client.submit(waves, {"quality": "custom", "horizon": {"directions": 1024},
                                            "outputs": ["shadowed_normal", "ao"]})
            waiting = [client.submit(str(EXAMPLES / "rocks.png"), {"outputs": ["ao", "normal"], "priority": 40 + i})
                       for i in range(6)]
            driver.get(d.url + "/")
            wait_for(driver, lambda b: b.find_elements(By.CSS_SELECTOR, f'tr[data-job="{running.id}"] .bar')
                     and "running" in b.find_element(By.CSS_SELECTOR, f'tr[data-job="{running.id}"]').text,
                     seconds=120, what="the running job")
            eta = f"return document.querySelector('tr[data-job=\"{running.id}\"]').cells[6].textContent"
            wait_for(driver, lambda b: b.execute_script(eta) != "", seconds=120, what="an ETA")
            driver.save_screenshot(str(out / "web-dashboard.png"))
            for job in [running] + waiting:  # the frame rates below get the CPU to themselves
                job.cancel()
            driver.get(d.url + f"/#/jobs/{rocks.id}")
            wait_for(driver, lambda b: len(b.find_elements(By.CSS_SELECTOR, "#maps img")) == 5, what="maps")
            time.sleep(1)
            driver.save_screenshot(str(out / "web-job.png"))
            driver.get(d.url + f"/#/view/{rocks.id}")
            driver.execute_async_script("const done = arguments[0]; hbakeViewer.ready.then(done, done)")
            driver.execute_script("hbakeViewer.setShape('torus'); hbakeViewer.setLight(35, 135)")
            time.sleep(1)
            driver.save_screenshot(str(out / "web-viewer.png"))
            driver.execute_script("hbakeViewer.setCompare(true); hbakeViewer.setLight(25, 60)")
            wait_for(driver, lambda b: b.execute_script("return hbakeViewer.truthReady()"), what="truth")
            time.sleep(0.5)
            driver.save_screenshot(str(out / "web-compare.png"))
            driver.execute_script("hbakeViewer.setCompare(false)")
            figures["fps_256_torus"] = round(fps_of(driver), 1)
            driver.get(d.url + f"/#/view/{large.id}")
            started = time.monotonic()
            driver.execute_async_script("const done = arguments[0]; hbakeViewer.ready.then(done, done)")
            figures["load_2048_first_s"] = round(time.monotonic() - started, 2)
            driver.get(d.url + "/")
            driver.get(d.url + f"/#/view/{large.id}")
            started = time.monotonic()
            driver.execute_async_script("const done = arguments[0]; hbakeViewer.ready.then(done, done)")
            figures["load_2048_again_s"] = round(time.monotonic() - started, 2)
            for shape in ("plane", "torus"):
                driver.execute_script(f"hbakeViewer.setShape('{shape}')")
                figures[f"fps_2048_{shape}"] = round(fps_of(driver), 1)
            figures["renderer"] = driver.execute_script(
                "const gl = document.createElement('canvas').getContext('webgl2');"
                "const x = gl.getExtension('WEBGL_debug_renderer_info');"
                "return x ? gl.getParameter(x.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER)")
        finally:
            driver.quit()
            d.stop()
        print(json.dumps(figures))


if __name__ == "__main__":
    main(Path(sys.argv[1] if len(sys.argv) > 1 else "docs"))
