"""./scripts/demo's numbers are the release build's. To be quick on a fresh machine the demo builds
its FMUs with ``scripts/build-fmus --demo``: the ``ci`` profile (release without fat LTO, 16
codegen units) and no cross build. Rust's float arithmetic is IEEE 754 to the bit at every
optimisation level, so the FMUs must compute the very same numbers: run on both builds, the demo
writes the same results.csv to the last bit (its cells are Python's shortest round-trip form),
and its table is the committed reports/demo/results.md, byte for byte.

Each build is the one its script makes: ``scripts/build-fmus [--demo] --out DIR``, then
``python -m modelfree_py.demo --out OUT --fmus DIR`` (what ./scripts/demo runs), into temporary
directories, so that target/fmus, which the other tests use, is left as it is."""

from __future__ import annotations

import ast
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def build_and_run(tmp: Path, *flags: str) -> Path:
    fmus, out = tmp / "fmus", tmp / "out"
    subprocess.run([str(ROOT / "scripts" / "build-fmus"), *flags, "--out", str(fmus)], cwd=ROOT, check=True,
                   capture_output=True)
    res = subprocess.run([sys.executable, "-m", "modelfree_py.demo", "--out", str(out), "--fmus", str(fmus)],
                         cwd=tmp, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    return tmp


@pytest.fixture(scope="module")
def demo_build(tmp_path_factory) -> Path:
    return build_and_run(tmp_path_factory.mktemp("demo"), "--demo")


@pytest.fixture(scope="module")
def release_build(tmp_path_factory) -> Path:
    return build_and_run(tmp_path_factory.mktemp("release"))


def test_the_demo_imports_only_what_setup_demo_installs():
    """scripts/setup --demo installs requirements-demo.txt only: every third-party module that the
    demo's code imports (modelfree_py.demo and the modules of the package it imports) is pinned
    there."""
    pinned = set()
    for line in (ROOT / "requirements-demo.txt").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            pinned.add(re.split(r"[=<>]", line, maxsplit=1)[0].lower())
    pkg = ROOT / "python" / "modelfree_py"
    todo, seen, third_party = ["demo"], set(), set()
    while todo:
        mod = todo.pop()
        if mod in seen:
            continue
        seen.add(mod)
        for node in ast.walk(ast.parse((pkg / f"{mod}.py").read_text())):
            own = isinstance(node, ast.ImportFrom) and (node.level == 1 or (node.module or "").split(".")[0] == "modelfree_py")
            if own and node.module not in (None, "modelfree_py"):  # from .closed_loop / modelfree_py.closed_loop import run
                todo.append(node.module.removeprefix("modelfree_py."))
            elif own:  # from . import names, from modelfree_py import names
                todo.extend(a.name for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                third_party.add(node.module.split(".")[0])
            elif isinstance(node, ast.Import):
                third_party.update(a.name.split(".")[0] for a in node.names)
    third_party -= set(sys.stdlib_module_names) | {"modelfree_py"}
    assert {"closed_loop", "examples", "names", "fmi3_component"} <= seen and third_party
    missing = {m for m in third_party if m.lower() not in pinned}
    assert not missing, f"the demo imports {missing}, not in requirements-demo.txt"


def linux64_binary(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        [name] = [n for n in z.namelist() if n.startswith("binaries/linux64/") and n.endswith(".so")]
        return z.read(name)


def test_the_demo_table_is_the_committed_one(demo_build):
    assert (demo_build / "out" / "results.md").read_text() == (ROOT / "reports" / "demo" / "results.md").read_text()


def test_the_demo_build_gives_the_release_builds_numbers_to_the_last_bit(demo_build, release_build):
    # Two different builds (else the comparison below would prove nothing) ...
    for fmu in ("controller_linear2x2.fmu", "controller_three_tanks.fmu", "linear2x2.fmu", "three_tanks.fmu"):
        assert linux64_binary(demo_build / "fmus" / fmu) != linux64_binary(release_build / "fmus" / fmu), fmu
    # ... the same numbers: every metric of every run, in full.
    demo_csv = (demo_build / "out" / "results.csv").read_text()
    assert demo_csv == (release_build / "out" / "results.csv").read_text()
    assert (release_build / "out" / "results.md").read_text() == (demo_build / "out" / "results.md").read_text()
