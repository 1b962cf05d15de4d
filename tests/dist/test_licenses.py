"""Licences: every FMU carries both licence texts and the third-party notices under
documentation/licenses/ (the folder FMI 3.0 names), and the notices' generator (scripts/licenses,
cargo-about) refuses a crate whose licence is not on the allow-list."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
from modelfree_build import cli  # noqa: E402

FILES = ["LICENSE-APACHE", "LICENSE-MIT", "THIRD-PARTY-NOTICES.md"]
CONFIG = ROOT / "tools" / "licenses" / "about.toml"


def carried(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as z:
        return {n.removeprefix("documentation/licenses/"): z.read(n) for n in z.namelist()
                if n.startswith("documentation/licenses/") and not n.endswith("/")}


def test_the_controller_fmu_carries_the_licences(tmp_path):
    out = tmp_path / "c.fmu"
    subprocess.run([cli(), "package", ROOT / "examples" / "linear2x2.toml", "-o", out], check=True, capture_output=True)
    assert carried(out) == {f: (ROOT / f).read_bytes() for f in FILES}


def test_the_plant_fmus_carry_the_licences(tmp_path):
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "modelfree-plants"], cwd=ROOT, check=True)
    subprocess.run([ROOT / "target" / "release" / "package-plant-fmus", "--out", tmp_path], check=True, capture_output=True)
    fmus = sorted(tmp_path.glob("*.fmu"))
    assert [f.name for f in fmus] == ["linear2x2.fmu", "three_tanks.fmu"]
    for fmu in fmus:
        assert carried(fmu) == {f: (ROOT / f).read_bytes() for f in FILES}, fmu.name


def test_the_notices_name_the_crates_linked_in():
    text = (ROOT / "THIRD-PARTY-NOTICES.md").read_text()
    # a few crates each binary links, and the standard library's section
    for crate in ("nalgebra", "serde", "libm", "postcard", "clap", "libloading", "zip"):
        assert re.search(rf"^- {crate} \d", text, re.M), crate
    assert "## The Rust standard library" in text
    assert re.search(r"^- std 0\.0\.0", text, re.M)


def test_a_licence_off_the_allow_list_fails_the_generation(tmp_path):
    if shutil.which("cargo-about") is None:
        if os.environ.get("MODELFREE_REQUIRE_WHEELS"):
            pytest.fail("cargo-about not installed (scripts/setup installs it)")
        pytest.skip("cargo-about not installed (scripts/setup installs it)")
    # The allow-list without ISC, the licence of libloading (linked into modelfree).
    cfg = tmp_path / "about.toml"
    text = CONFIG.read_text()
    assert '    "ISC",\n' in text
    cfg.write_text(text.replace('    "ISC",\n', ""))
    res = subprocess.run(
        ["cargo", "about", "generate", "--frozen", "--fail", "--workspace", "-c", cfg,
         ROOT / "tools" / "licenses" / "about.hbs", "-o", tmp_path / "out.md"],
        cwd=ROOT, capture_output=True, text=True)
    assert res.returncode != 0
    assert "libloading" in res.stderr and "failed to satisfy license requirements" in res.stderr, res.stderr[-2000:]
    assert not (tmp_path / "out.md").exists()
    # and the real allow-list passes on the same tree
    ok = subprocess.run(
        ["cargo", "about", "generate", "--frozen", "--fail", "--workspace", "-c", CONFIG,
         ROOT / "tools" / "licenses" / "about.hbs", "-o", tmp_path / "ok.md"],
        cwd=ROOT, capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr[-2000:]
