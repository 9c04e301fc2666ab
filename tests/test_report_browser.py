"""report.html in a real browser: headless Chromium loads it, every image decodes, no console error,
and a screenshot is taken (Debian package ``chromium``; ``.ci/run`` installs it and sets
``FLEXJOINT_REQUIRE_BROWSER=1`` so that in CI this test runs instead of skipping)."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import textwrap

import numpy as np
import pytest

from flexjoint.cli import main

_PROBE = """<script>
window.__errors = [];
window.addEventListener('error', function (e) {
  var t = e.target && e.target !== window ? ('resource ' + (e.target.alt || e.target.tagName)) : e.message;
  window.__errors.push('error: ' + t);
}, true);
(function () {
  var oe = console.error;
  console.error = function () { window.__errors.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
                                return oe.apply(console, arguments); };
})();
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).map(function (i) { return i.alt; });
  var r = {images: imgs.length, broken: broken, errors: window.__errors,
           first_h2: (document.querySelector('h2') || {}).id || null,
           details: document.querySelectorAll('details').length,
           rows_with_table: document.querySelectorAll('.row .tab table').length};
  var pre = document.createElement('pre'); pre.id = '__probe'; pre.textContent = JSON.stringify(r);
  document.body.appendChild(pre);
});
</script>"""


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        p = shutil.which(name)
        if p:
            return p
    return None


def _browser_or_skip():
    exe = _chromium()
    if exe is None:
        if os.environ.get("FLEXJOINT_REQUIRE_BROWSER") == "1":
            pytest.fail("FLEXJOINT_REQUIRE_BROWSER=1 but no chromium on PATH (.ci/run installs Debian's chromium)")
        pytest.skip("headless Chromium not installed (Debian: apt-get install chromium; CI installs it)")
    return exe


def _flags(tmp_path):
    return ["--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
            "--hide-scrollbars", f"--user-data-dir={tmp_path / 'chrome-profile'}", "--enable-logging=stderr", "--v=0"]


@pytest.fixture(scope="module")
def report_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("browser") / "r"
    assert main(["reproduce", "--out", str(out), "--only", "fig3,fig8", "--horizon", "0.3", "--jobs", "1",
                 "--no-progress"]) == 0
    return out


def test_report_renders_in_headless_chromium(report_dir, tmp_path):
    exe = _browser_or_skip()
    html = (report_dir / "report.html").read_text()
    probe = tmp_path / "probe.html"
    probe.write_text(html.replace("<head>", "<head>" + _PROBE, 1))
    r = subprocess.run([exe, *_flags(tmp_path), "--virtual-time-budget=10000", "--dump-dom", probe.as_uri()],
                       capture_output=True, text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-2000:]
    m = re.search(r'<pre id="__probe">(.*?)</pre>', r.stdout, re.S)
    assert m, f"the page did not finish loading; stderr: {r.stderr[-2000:]}"
    res = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))
    n_png = len(list((report_dir / "figures").glob("*.png")))
    assert res["images"] == n_png > 0
    assert res["broken"] == [], res
    assert res["errors"] == [], res
    assert not re.search(r"Uncaught|CONSOLE\(\d+\).*[Ee]rror", r.stderr), r.stderr[-2000:]
    # layout: findings first, every figure with its table beside it, long tables folded
    assert res["first_h2"] == "findings"
    assert res["rows_with_table"] == n_png
    assert res["details"] >= 4
    assert html.index("<img") < html.index("Further numbers") if "Further numbers" in html else True

    shot = tmp_path / "report.png"
    r = subprocess.run([exe, *_flags(tmp_path), "--window-size=1600,2400", f"--screenshot={shot}",
                        (report_dir / "report.html").as_uri()], capture_output=True, text=True, timeout=180)
    assert r.returncode == 0 and shot.exists(), r.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[0] == 2400 and img.shape[1] == 1600
    assert float(np.std(img[..., :3])) > 0.05  # not a blank page: text and figures are drawn
