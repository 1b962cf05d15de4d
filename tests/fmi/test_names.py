"""The Python side takes every variable name from the FMUs' descriptions (modelfree_py.names):
the same names from the 2.0 and the 3.0 FMU, from `modelfree model-description`, and no
element name spelled out in the product's Python."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

from modelfree_py import names

ROOT = Path(__file__).resolve().parents[2]
EXE = ROOT / "target" / "release" / "modelfree"


@pytest.fixture(scope="module")
def fmus() -> Path:
    subprocess.run([str(ROOT / "scripts" / "build-fmus")], check=True, capture_output=True)
    return ROOT / "target" / "fmus"


@pytest.mark.parametrize("name", ["controller_linear2x2", "controller_three_tanks", "linear2x2", "three_tanks"])
def test_the_2_0_and_3_0_builds_declare_the_same_element_names(fmus, name):
    two, three = names.of_fmu(fmus / f"{name}.fmu"), names.of_fmu(fmus / "fmi3" / f"{name}.fmu")
    assert two == three
    assert len(two) > 10


def test_model_description_of_a_config_gives_the_packaged_fmus_names(fmus):
    assert names.of_config(EXE, ROOT / "examples" / "linear2x2.toml") == names.of_fmu(fmus / "controller_linear2x2.fmu")


def test_elements_in_index_order_by_causality_and_among_recorded_columns(fmus):
    ctrl = names.of_fmu(fmus / "controller_linear2x2.fmu")
    assert names.elements(ctrl, "u", "output") == ["u[1]", "u[2]"]
    assert names.elements(ctrl, "u", "input") == []
    assert names.elements(ctrl, "setpoint", "input") == ["setpoint[1]", "setpoint[2]"]
    # alpha is a matrix: not a 1-D array's elements.
    assert names.elements(ctrl, "alpha") == []
    # Channel 1 has order 1: the controller declares ddy for channel 2 only.
    assert names.element(ctrl, "ddy", 1) is None
    assert names.element(ctrl, "ddy", 2) == "ddy[2]"
    columns = ["time", "controller.u[10]", "controller.u[2]", "controller.u[1]", "plant.u[1]"]
    assert names.elements(columns, "controller.u") == ["controller.u[1]", "controller.u[2]", "controller.u[10]"]
    assert names.qualified("plant", ["y[1]"]) == ["plant.y[1]"]


def test_a_config_the_cli_refuses_is_an_error_naming_it(fmus, tmp_path):  # fmus: builds the CLI too
    bad = tmp_path / "bad.toml"
    bad.write_text("sample_period = -1\n")
    with pytest.raises(RuntimeError, match="bad.toml"):
        names.of_config(EXE, bad)


#: A string that is a whole element name (`u[1]`, `controller.alpha[1,2]`), or an f-string that
#: formats one (`f"u[{j + 1}]"`).
ELEMENT = re.compile(r"^[A-Za-z_][\w.]*\[\d+(,\d+)*\]$")


def literal_element_names(path: Path) -> list[str]:
    """The element names a Python file spells out, docstrings aside."""
    tree = ast.parse(path.read_text())
    docstrings = {id(n.body[0].value) for n in ast.walk(tree)
                  if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
                  and n.body and isinstance(n.body[0], ast.Expr) and isinstance(n.body[0].value, ast.Constant)}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docstrings:
            if ELEMENT.match(node.value):
                found.append(f"{path.name}:{node.lineno}: {node.value!r}")
        elif isinstance(node, ast.JoinedStr):
            text = "".join(v.value if isinstance(v, ast.Constant) else "{}" for v in node.values)
            if re.search(r"[A-Za-z_]\[\{\}(,\{\})*\]", text):
                found.append(f"{path.name}:{node.lineno}: f{text!r}")
    return found


def test_the_product_python_spells_out_no_element_name():
    """Outside the variable tables (Rust) and the tests that check them, a name comes from a
    description."""
    files = sorted((ROOT / "python" / "modelfree_py").rglob("*.py"))
    assert len(files) > 5
    found = [hit for f in files for hit in literal_element_names(f)]
    assert found == []


def test_the_scan_finds_what_it_looks_for(tmp_path):
    sample = tmp_path / "sample.py"
    sample.write_text('"""Docstring: u[1] is fine here."""\nA = "u[1]"\nB = f"plant.y_true[{j + 1}]"\nC = "alpha[1,2]"\nD = "u"\n')
    assert [h.split(": ", 1)[1] for h in literal_element_names(sample)] == ["'u[1]'", "f'plant.y_true[{}]'", "'alpha[1,2]'"]


def test_an_array_start_value_given_whole_goes_to_its_declared_elements(fmus):
    plant = names.of_fmu(fmus / "three_tanks.fmu")
    assert names.expand(plant, {"noise_std": 0.01, "x0": [0.2, 0.1, 0.15]}) == {"noise_std": 0.01, "x0[1]": 0.2, "x0[2]": 0.1, "x0[3]": 0.15}
    with pytest.raises(ValueError, match=r"x0: 2 values given, the FMU declares 3 elements"):
        names.expand(plant, {"x0": [0.2, 0.1]})
    with pytest.raises(ValueError, match=r"level: 1 values given, the FMU declares 0 elements"):
        names.expand(plant, {"level": [0.2]})
