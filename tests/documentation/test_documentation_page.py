"""The FMUs' documentation page (``documentation/index.html``) in a real browser: headless
Chromium at a window 1024 px wide shows it without a horizontal scroll bar (the document's
scrollWidth is at most the window's innerWidth), it loads nothing from outside, and the
controller's variables come in groups a reader looks for.

Skipped, saying why, only when Chromium is not installed; MODELFREE_REQUIRE_BROWSER=1 makes that
a failure. The screenshots are left in target/documentation-pages/ to look at."""

from __future__ import annotations

import os
import re
import struct
import subprocess
import zipfile
from pathlib import Path

import pytest

import browser
from fmubuild import ROOT, _executable, cargo_build
from modelfree_build import controller_fmu

WIDTH = 1024
SHOTS = ROOT / "target" / "documentation-pages"


# Session scope, so that it comes before the session's FMU builds.
@pytest.fixture(scope="session", autouse=True)
def chromium_present():
    if browser.chromium() is None:
        why = "chromium is not installed (Debian package chromium): the documentation page was not rendered"
        if os.environ.get("MODELFREE_REQUIRE_BROWSER") == "1":
            pytest.fail(f"MODELFREE_REQUIRE_BROWSER=1 and {why}")
        pytest.skip(why)


@pytest.fixture(scope="module")
def plant_fmus(tmp_path_factory) -> Path:
    """The two plant FMUs (linux64 only), packaged into a fresh folder."""
    exe = _executable(cargo_build(["--release", "-p", "modelfree-plants", "--lib", "--bin",
                                   "package-plant-fmus"]), "package-plant-fmus", "bin")
    out = tmp_path_factory.mktemp("plants")
    subprocess.run([str(exe), "--out", str(out)], cwd=ROOT, check=True, capture_output=True)
    return out


def fmu_of(name: str, plant_fmus: Path, passthrough_fmu: Path) -> Path:
    kind, _, example = name.partition(":")
    if kind == "controller":
        return controller_fmu(example)
    if kind == "plant":
        return plant_fmus / f"{example}.fmu"
    return passthrough_fmu


def page_of(fmu: Path, into: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        html = z.read("documentation/index.html")
    page = into / "index.html"
    page.write_bytes(html)
    return page


def png_size(png: bytes) -> tuple[int, int]:
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    return struct.unpack(">II", png[16:24])


PAGES = ["controller:linear2x2", "controller:three_tanks", "plant:linear2x2", "plant:three_tanks", "passthrough"]


@pytest.mark.parametrize("name", PAGES)
def test_the_page_fits_a_1024_px_window(name, plant_fmus, passthrough_fmu, tmp_path):
    fmu = fmu_of(name, plant_fmus, passthrough_fmu)
    r = browser.render(page_of(fmu, tmp_path), WIDTH)
    SHOTS.mkdir(parents=True, exist_ok=True)
    (SHOTS / f"{name.replace(':', '_')}.png").write_bytes(r.png)
    assert r.inner_width == WIDTH
    assert r.scroll_width <= r.inner_width, f"{name}: {r.scroll_width} px wide; too wide: {r.wide}"
    assert r.wide == []
    # Self-contained: no style sheet, script, image or frame from anywhere.
    assert r.external == []
    # The screenshot is the whole page at the window's width.
    assert png_size(r.png) == (WIDTH, r.scroll_height)
    assert "Inputs" in " ".join(r.headings)


@pytest.mark.parametrize("example", ["linear2x2", "three_tanks"])
def test_the_controller_page_groups_its_variables(example, tmp_path):
    r = browser.render(page_of(controller_fmu(example), tmp_path), WIDTH)
    # Each group's heading ends with its count, e.g. "Inputs (6)".
    titles = [re.sub(r" \(\d+\)$", "", h) for h in r.headings]
    assert titles == ["What this FMU does", "Inputs", "Outputs", "Tunable parameters", "Fixed parameters",
                      "Calculated parameters", "Tuning experiment: settings", "Tuning experiment: outputs",
                      "Settings", "Configuration (resources/config.toml)"]


def test_the_measure_sees_a_page_too_wide(tmp_path):
    """The check above can fail: a table wider than the window is measured as such."""
    page = tmp_path / "wide.html"
    page.write_text("<!DOCTYPE html><html><body><h2>Inputs</h2><table><tr>"
                    + "<td>a_long_unbreakable_variable_name_here</td>" * 40 + "</tr></table></body></html>")
    r = browser.render(page, WIDTH)
    assert r.inner_width == WIDTH and r.scroll_width > 2 * WIDTH
    assert r.wide and r.wide[0].startswith("TABLE")
