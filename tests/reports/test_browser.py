"""The report in a real browser: headless Chromium opens it from disk (the report's browser test).

Checks: no console messages, every image decoded (naturalWidth > 0), the three tables
present, and a screenshot of the first screen that is not blank. Chromium is Debian's
package; ``.ci/run`` installs it and sets ``ISU_REQUIRE_BROWSER=1`` so that CI cannot skip.
"""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from isu_bench.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", "--no-first-run", "--disable-quic"]
CHECK = """<script>
window.addEventListener("load", () => {
  const images = Array.from(document.images).map(i => ({w: i.naturalWidth, complete: i.complete}));
  const tables = ["table3", "table4", "table9"].filter(id => document.getElementById(id) !== null);
  document.body.setAttribute("data-check", JSON.stringify({images, tables}));
});
</script>
</body>"""

pytestmark = pytest.mark.skipif(
    CHROMIUM is None and os.environ.get("ISU_REQUIRE_BROWSER") != "1",
    reason="chromium is not installed (apt-get install chromium); .ci/run installs it",
)


def chromium(tmp_path, *args):
    profile = tmp_path / "profile"
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.fixture(scope="module")
def report(small_fit):
    out = small_fit["root"] / "browser-report"
    assert main(["report", str(small_fit["fit"]), "--run", str(small_fit["runs"]), "--out", str(out), "--quiet"]) == 0
    return out / "index.html"


def test_report_opens_without_console_errors(report, tmp_path):
    result = chromium(tmp_path, "--enable-logging=stderr", "--v=0", "--virtual-time-budget=5000", "--dump-dom",
                      report.as_uri())
    assert result.returncode == 0, result.stderr[-2000:]
    console = [line for line in result.stderr.splitlines() if ":CONSOLE" in line]
    assert console == []
    assert 'id="table9"' in result.stdout


def test_every_image_is_decoded_and_the_three_tables_are_there(report, tmp_path):
    probe = tmp_path / "probe.html"
    probe.write_text(report.read_text().replace("</body>", CHECK))
    result = chromium(tmp_path, "--virtual-time-budget=5000", "--dump-dom", probe.as_uri())
    found = re.search(r'data-check="([^"]*)"', result.stdout)
    assert found, result.stderr[-2000:]
    check = json.loads(found.group(1).replace("&quot;", '"'))
    assert sorted(check["tables"]) == ["table3", "table4", "table9"]
    assert len(check["images"]) >= 7
    assert all(i["complete"] and i["w"] > 0 for i in check["images"])


def test_first_screen_screenshot_shows_the_results(report, tmp_path):
    from matplotlib.image import imread

    shot = report.parent / "screenshot.png"
    result = chromium(tmp_path, "--window-size=1400,1000", "--hide-scrollbars", f"--screenshot={shot}", report.as_uri())
    assert result.returncode == 0, result.stderr[-2000:]
    pixels = imread(shot)
    assert pixels.shape[:2] == (1000, 1400)
    assert np.std(pixels[..., :3]) > 0.1  # not a blank page: header, tiles and tables drawn
