"""The HTML reports of validate and joint folders, opened in a real browser (headless Chromium).

Every image must have decoded (``naturalWidth > 0``) and no resource may have failed to
load. A probe script, inserted at the top of ``<head>`` of a copy of ``report.html``,
records every element's load error from the start and, on the page's load event, writes
its findings into the DOM; Chromium's ``--dump-dom`` prints them. Skipped, with the
reason, where Chromium is not installed (``.ci/run`` installs Debian's package).
"""

from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from wbwarp.cli.main import main

PROBE = """<script>
window.__failed = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  if (t && t !== window) { window.__failed.push((t.tagName || '?') + ' ' + String(t.src || t.href || '').slice(0, 300)); }
}, true);
window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  var broken = images.filter(function (i) { return !i.complete || i.naturalWidth === 0; })
                     .map(function (i) { return i.alt || String(i.src).slice(0, 80); });
  var out = document.createElement('pre');
  out.id = 'wbwarp-probe';
  out.textContent = JSON.stringify({images: images.length, widths: images.map(function (i) { return i.naturalWidth; }),
                                    broken: broken, failed: window.__failed});
  document.body.appendChild(out);
});
</script>"""

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--virtual-time-budget=10000"]


def chromium() -> str | None:
    """The Chromium executable ($WBWARP_CHROMIUM, or chromium / chromium-browser on PATH)."""
    return os.environ.get("WBWARP_CHROMIUM") or shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.fixture(scope="module")
def browser() -> str:
    path = chromium()
    if path is None:
        pytest.skip("Chromium not found (apt-get install chromium, or set WBWARP_CHROMIUM); .ci/run installs it")
    return path


def probe(browser: str, page: Path, work: Path) -> dict:
    """Open a probed copy of ``page`` (beside it, so relative links resolve alike) and return the probe's findings."""
    text = page.read_text()
    assert "<head>" in text
    probed = page.with_name("probed-" + page.name)
    probed.write_text(text.replace("<head>", "<head>" + PROBE, 1))
    profile = work / f"chromium-profile-{page.parent.parent.name}-{page.stem}"
    try:
        done = subprocess.run([browser, *FLAGS, f"--user-data-dir={profile}", "--dump-dom", probed.as_uri()],
                              capture_output=True, text=True, timeout=120, check=False)
    finally:
        probed.unlink()
    found = re.search(r'<pre id="wbwarp-probe">(.*?)</pre>', done.stdout, re.S)
    assert found, f"no probe result from Chromium (exit {done.returncode}): {done.stderr[-500:]}"
    return json.loads(html.unescape(found.group(1)))


@pytest.fixture(scope="module")
def reports(lab_dir: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    base = tmp_path_factory.mktemp("browser")
    small = ["--nx", "400", "--particles", "2", "--iters", "1", "--seeds", "0", "--device", "cpu", "--quiet"]
    assert main(["validate", "--replicas", "1", str(lab_dir), "--speeds", "0.78,2.08", "--objectives", "direct,logpsd", "--fit", "L0,b",
                 *small, "--out", str(base / "validate")]) == 0
    assert main(["joint", "--replicas", "1", str(lab_dir), "--speeds", "0.78,1.29,2.08", "--shared", "b", *small,
                 "--out", str(base / "joint")]) == 0
    for kind in ("validate", "joint"):
        assert main(["report", str(base / kind), "--device", "cpu"]) == 0
    return base


EXPECTED = {
    "validate": ["heldout_profiles.png", "heldout_spectra.png", "costs.png", "objectives.png"],
    "joint": ["law.png", "amplitude_speed.png", "joint_profiles.png", "joint_spectra.png"],
}


@pytest.mark.slow
@pytest.mark.parametrize("kind", sorted(EXPECTED))
def test_report_renders_in_chromium(browser: str, reports: Path, kind: str, tmp_path: Path) -> None:
    page = reports / kind / "report" / "report.html"
    assert sorted(p.name for p in page.parent.iterdir()) == sorted([*EXPECTED[kind], "report.html", "report.json"])
    found = probe(browser, page, tmp_path)
    assert found["images"] == len(EXPECTED[kind])
    assert found["broken"] == [] and found["failed"] == []
    assert all(w >= 500 for w in found["widths"]), found["widths"]


def test_probe_catches_broken_and_missing_images(browser: str, tmp_path: Path) -> None:
    """The check can fail: an undecodable embedded PNG and a missing file are both reported."""
    page = tmp_path / "report" / "report.html"
    page.parent.mkdir()
    page.write_text('<!DOCTYPE html><html><head><meta charset="utf-8"></head><body>'
                    '<img alt="undecodable" src="data:image/png;base64,iVBORw0KGgoAAAA">'
                    '<img alt="missing" src="missing.png"></body></html>')
    found = probe(browser, page, tmp_path)
    assert found["images"] == 2 and sorted(found["broken"]) == ["missing", "undecodable"]
    assert len(found["failed"]) == 2 and any("missing.png" in f for f in found["failed"])
