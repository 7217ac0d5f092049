"""The HTML report: table of contents, captions, status text, nothing fetched from the
network, and a page that renders in headless Chromium (not blank)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess

import matplotlib.pyplot as plt
import numpy as np
import pytest
from PIL import Image

from stewart_dyn.studies.report import section, write_report


@pytest.fixture()
def report(tmp_path):
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot(np.arange(10), np.arange(10) ** 2, "r-", lw=3)
    png = tmp_path / "fig7_simulation_smcspo.png"
    fig.savefig(png)
    plt.close(fig)
    rows = [{"plant": "simulation", "controller": "SMCSPO", "rms_error_mm": 2.15, "status": 0.0},
            {"plant": "experiment", "controller": "SMC", "rms_error_mm": 3.17, "status": 2.0}]
    sections = [section("Fig. 7: simulation, SMCSPO", "fig7", [png], [rows], notes="measured: 2.15 mm",
                        captions=["Fig. 7 (ours): SMCSPO"]),
                section("Table 2: parameters (Eq. 18)", "table2", tables=[rows[:1]])]
    (tmp_path / "animation.html").write_text("<html></html>")
    return write_report(tmp_path / "report.html", "test report", sections, "preamble",
                        links={"Animation": "animation.html"})


def test_contents_captions_status_and_links(report):
    text = report.read_text()
    anchors = re.findall(r'<h2 id="([^"]+)">', text)
    assert "fig-7-simulation-smcspo" in anchors and "table-2-parameters-eq-18" in anchors
    for a in anchors:
        assert f'href="#{a}"' in text                    # every section is in the contents
    assert "<figcaption>Fig. 7 (ours): SMCSPO</figcaption>" in text
    assert "<td>ok</td>" in text and "<td>stroke exceeded</td>" in text
    assert '<a href="animation.html">Animation</a>' in text
    assert "Paper:" in text and "Ours:" in text


def test_nothing_is_fetched_from_the_network(report):
    text = report.read_text()
    for url in re.findall(r'(?:src|href)="([^"]+)"', text):
        assert url.startswith(("data:", "#")) or not re.match(r"^[a-z]+://", url), url


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


def test_report_renders_in_headless_chromium(report, tmp_path):
    browser = _chromium()
    if browser is None:
        if os.environ.get("CI"):
            pytest.fail("chromium is not installed (.ci/run installs the Debian package)")
        pytest.skip("chromium not installed")
    shot = tmp_path / "shot.png"
    subprocess.run([browser, "--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1200,1600",
                    f"--screenshot={shot}", report.as_uri()], capture_output=True, timeout=120, check=True)
    pixels = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
    assert pixels.shape[0] >= 1000 and pixels.std() > 10.0          # not a blank page
    red = (pixels[..., 0] > 200) & (pixels[..., 1] < 80) & (pixels[..., 2] < 80)
    assert red.sum() > 100                                          # the embedded figure is drawn
