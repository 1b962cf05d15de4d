"""Variable names as the FMUs declare them.

The controller's and the plants' variable tables (Rust, ``fmu/controller/src/variables`` and
``fmu/plants``) are the one place a name is written. Python reads the names from an FMU's
``modelDescription.xml`` (FMI 2.0, or 3.0 with its arrays named element by element as the 2.0
description names them), from ``modelfree model-description``, or from the columns a run
recorded, and never spells an element name such as ``u[1]`` out.
"""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path
from typing import Iterable, Mapping

from fmpy import read_model_description


def declared(md) -> dict[str, str]:
    """Each scalar of an fmpy model description by its element name, with its causality."""
    if md.fmiVersion.startswith("3"):
        from modelfree_py.fmi3_component import elements_of

        return {name: e.causality for name, e in elements_of(md).items()}
    return {v.name: v.causality for v in md.modelVariables}


def of_fmu(path: Path | str) -> dict[str, str]:
    """``declared`` of the FMU (or modelDescription.xml) at ``path``."""
    return declared(read_model_description(str(path)))


def of_config(exe: Path | str, config: Path | str) -> dict[str, str]:
    """``declared`` of the controller FMU that ``modelfree package CONFIG`` would write, from
    ``modelfree model-description CONFIG`` (nothing is packaged)."""
    res = subprocess.run([str(exe), "model-description", str(config)], capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"modelfree model-description {config}: {res.stderr.strip()}")
    with tempfile.TemporaryDirectory(prefix="mf_names_") as d:
        xml = Path(d) / "modelDescription.xml"
        xml.write_text(res.stdout)
        return of_fmu(xml)


def _causality(value) -> str | None:
    return value if isinstance(value, str) else getattr(value, "causality", None)


def elements(names: Iterable[str] | Mapping, base: str, causality: str | None = None) -> list[str]:
    """The names of 1-D array ``base``'s elements in index order: ``u`` -> ``["u[1]", "u[2]"]``,
    ``controller.u`` -> ``["controller.u[1]", ...]`` among recorded columns. ``names`` is any
    collection of names; when it maps each name to a causality (``declared``) or to something
    with a ``causality`` (fmpy's variables), only those of ``causality`` count when it is given."""
    found = []
    for name in names:
        head, _, rest = name.partition("[")
        if head != base or not rest.endswith("]") or not rest[:-1].isdigit():
            continue
        if causality is not None and _causality(names[name]) != causality:
            continue
        found.append((int(rest[:-1]), name))
    return [name for _, name in sorted(found)]


def qualified(instance: str, names: Iterable[str]) -> list[str]:
    """The names as ``modelfree simulate`` addresses them: ``controller.u[1]``."""
    return [f"{instance}.{n}" for n in names]


def element(names: Iterable[str], base: str, index: int) -> str | None:
    """The name of array ``base``'s element ``index`` (1-based) among ``names``, or None when
    there is none (the controller declares ``ddy[j]`` only for channels of order 2)."""
    return next((n for n in elements(names, base) if n.partition("[")[2][:-1] == str(index)), None)


def expand(declared: Iterable[str], values: Mapping) -> dict:
    """Start values with a 1-D array given whole, ``{"x0": [0.2, 0.1, 0.15]}``, as its elements
    under their declared names (``{"x0[1]": 0.2, ...}``), in order; other values as they are."""
    out = {}
    for key, value in values.items():
        if not isinstance(value, (list, tuple)):
            out[key] = value
            continue
        found = elements(declared, key)
        if len(found) != len(value):
            raise ValueError(f"{key}: {len(value)} values given, the FMU declares {len(found)} elements {found}")
        out.update(zip(found, value))
    return out
