"""python/ is an installable package: ``pip install -e python/`` into a fresh venv gives
``modelfree_py`` (and nothing else of the tree) from any directory, with no PYTHONPATH; the
dependencies it declares are the ones pinned in requirements.txt; the project's .venv (made by
scripts/setup) imports the package from this checkout."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def clean_env() -> dict:
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}


def run_py(python: Path, code: str, cwd: Path) -> str:
    res = subprocess.run([str(python), "-c", code], cwd=cwd, env=clean_env(), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    return res.stdout.strip()


def pins(file: str = "requirements.txt") -> dict[str, str]:
    """The pins of ``file`` and of the files it includes (``-r requirements-demo.txt``); each
    package pinned once in all of them."""
    out = {}
    for line in (ROOT / file).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line.startswith("-r "):
            included = pins(line[3:].strip())
            assert not included.keys() & out.keys(), f"{file}: pinned twice: {included.keys() & out.keys()}"
            out.update(included)
        elif line:
            name, _, version = line.partition("==")
            assert version, f"{file}: {line!r} is not pinned"
            key = re.sub(r"[-_.]+", "-", name).lower()
            assert key not in out, f"{file}: {name} pinned twice"
            out[key] = version
    return out


def test_the_demo_pins_are_part_of_the_full_set():
    """scripts/setup --demo installs requirements-demo.txt; scripts/setup (the tests) installs
    requirements.txt, which includes it: one version of each package for both."""
    demo, full = pins("requirements-demo.txt"), pins()
    assert demo and all(full[k] == v for k, v in demo.items())
    assert "-r requirements-demo.txt" in (ROOT / "requirements.txt").read_text().splitlines()


def test_editable_install_in_a_fresh_venv(tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(with_pip=True).create(env_dir)
    py = env_dir / "bin" / "python"
    # --no-deps: the dependencies are checked against requirements.txt below, not downloaded
    res = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", "-e", str(ROOT / "python")],
                         cwd=tmp_path, env=clean_env(), capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    # what the build leaves in the tree (setuptools' egg-info) is ignored by git
    for left in (ROOT / "python").glob("*.egg-info"):
        assert subprocess.run(["git", "check-ignore", "-q", str(left)], cwd=ROOT).returncode == 0, left

    where = run_py(py, "import modelfree_py; print(modelfree_py.__file__)", tmp_path)
    assert Path(where) == ROOT / "python" / "modelfree_py" / "__init__.py"
    # only the package is installed: not the tests, benchmarks or anything else of the tree
    top = run_py(py, "from importlib.metadata import distribution as d; print(d('modelfree-py').read_text('top_level.txt'))",
                 tmp_path)
    assert top.split() == ["modelfree_py"]
    for other in ("tests", "benches", "fmubuild", "scripts"):
        assert run_py(py, f"import importlib.util as u; print(u.find_spec({other!r}))", tmp_path) == "None"
    # an editable install: a module added to the source tree is importable without re-installing
    probe = ROOT / "python" / "modelfree_py" / f"_probe_{os.getpid()}.py"
    probe.write_text("VALUE = 42\n")
    try:
        assert run_py(py, f"from modelfree_py import {probe.stem} as p; print(p.VALUE)", tmp_path) == "42"
    finally:
        probe.unlink()


def test_declared_dependencies_are_the_pinned_ones(tmp_path):
    requires = run_py(Path(sys.executable),
                      "from importlib.metadata import requires; print('\\n'.join(requires('modelfree-py')))", tmp_path)
    names = [re.sub(r"[-_.]+", "-", re.split(r"[ ;<>=!~\[]", r, maxsplit=1)[0]).lower() for r in requires.split()]
    assert names, "modelfree-py declares no dependencies"
    pinned = pins()
    missing = [n for n in names if n not in pinned]
    assert not missing, f"dependencies of python/pyproject.toml not pinned in requirements.txt: {missing}"


def test_project_venv_imports_the_checkout_without_pythonpath(tmp_path):
    """What scripts/demo and scripts/study rely on: the package of this checkout, imported by the
    .venv's python from another directory with no PYTHONPATH."""
    py = ROOT / ".venv" / "bin" / "python"
    out = run_py(py, "import modelfree_py.study, modelfree_py.demo, modelfree_py.closed_loop as c; print(c.__file__)",
                 tmp_path)
    assert Path(out) == ROOT / "python" / "modelfree_py" / "closed_loop.py"
