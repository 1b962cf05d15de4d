"""An FMI 3.0 co-simulation FMU driven through fmpy's FMU3Slave, addressed as the FMI 2.0
components of closed_loop.py are: by element name (``u[1]``, ``alpha[1,2]``), so that the same
master loop runs an FMI 2.0 or an FMI 3.0 FMU.

FMI 3.0 declares ``u`` once, as an array with ``<Dimension>``; its elements are named here as the
2.0 description of the same table names them (row-major, 1-based). Reading an element reads its
whole array; setting elements writes whole arrays, the other elements with their current values.
"""

from __future__ import annotations

import itertools
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

from fmpy import read_model_description
from fmpy.fmi3 import FMU3Slave

from modelfree_py import names

#: The FMI 2.0 type name of each FMI 3.0 type this project declares.
TYPE_2_0 = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


@dataclass(frozen=True)
class Element:
    """One scalar of an FMI 3.0 variable."""

    valueReference: int  # the array's value reference (noqa: N815, fmpy's spelling)
    index: int  # row-major position in the array
    size: int  # the array's number of values
    causality: str
    type: str  # the FMI 2.0 type name


def elements_of(md) -> dict[str, Element]:
    """Every scalar of the description by its element name."""
    out: dict[str, Element] = {}
    for v in md.modelVariables:
        if v.causality == "independent":
            continue
        kind = TYPE_2_0.get(v.type)
        if kind is None:
            raise ValueError(f"{v.name}: type {v.type} is not one this project declares")
        dims = [int(d.start) for d in (v.dimensions or [])]
        size = 1
        for d in dims:
            size *= d
        if not dims:
            out[v.name] = Element(v.valueReference, 0, 1, v.causality, kind)
            continue
        for k, idx in enumerate(itertools.product(*(range(1, d + 1) for d in dims))):
            name = f"{v.name}[{','.join(map(str, idx))}]"
            out[name] = Element(v.valueReference, k, size, v.causality, kind)
    return out


class Fmu3Component:
    """closed_loop.FmuComponent's interface over an FMI 3.0 FMU."""

    def __init__(self, path: Path | str, instance: str, start_values: dict | None = None, start_time: float = 0.0):
        self.path = Path(path)
        self.md = read_model_description(str(self.path))
        self._dir = tempfile.mkdtemp(prefix=f"mf3_{instance}_")
        with zipfile.ZipFile(self.path) as z:
            z.extractall(self._dir)
        self.vars = elements_of(self.md)
        self.slave = FMU3Slave(guid=self.md.instantiationToken, unzipDirectory=self._dir,
                               modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=instance)
        self.slave.instantiate()
        try:
            self.slave.enterInitializationMode(startTime=start_time)
            self.set(names.expand(self.vars, start_values or {}))  # arrays given whole, once
            self.slave.exitInitializationMode()
        except Exception:
            self.slave.freeInstance()
            shutil.rmtree(self._dir, ignore_errors=True)
            raise

    def elements(self, base: str, causality: str | None = None) -> list[str]:
        """1-D array ``base``'s element names in index order (``u`` -> ``["u[1]", "u[2]"]``), and
        scalars named ``base[i]``; only those of ``causality`` when given (``names``)."""
        return names.elements(self.vars, base, causality)

    def _read(self, vr: int, kind: str, size: int) -> list:
        get = {"Real": self.slave.getFloat64, "Integer": self.slave.getInt32, "Boolean": self.slave.getBoolean,
               "String": self.slave.getString}[kind]
        return list(get([vr], nValues=size))

    def get(self, names: Sequence[str]) -> list:
        arrays: dict[int, list] = {}
        out = []
        for n in names:
            e = self.vars[n]
            if e.valueReference not in arrays:
                arrays[e.valueReference] = self._read(e.valueReference, e.type, e.size)
            out.append(arrays[e.valueReference][e.index])
        return out

    def set(self, values: dict) -> None:
        arrays: dict[int, tuple[Element, list]] = {}
        for n, x in values.items():
            e = self.vars[n]
            if e.valueReference not in arrays:
                current = self._read(e.valueReference, e.type, e.size) if e.size > 1 else [None]
                arrays[e.valueReference] = (e, current)
            arrays[e.valueReference][1][e.index] = x
        put = {"Real": (self.slave.setFloat64, float), "Integer": (self.slave.setInt32, int),
               "Boolean": (self.slave.setBoolean, bool), "String": (self.slave.setString, str)}
        for vr, (e, vals) in arrays.items():
            setter, conv = put[e.type]
            setter([vr], [conv(v) for v in vals])

    def do_step(self, t: float, h: float) -> None:
        self.slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        try:
            self.slave.terminate()
        finally:
            self.slave.freeInstance()
            shutil.rmtree(self._dir, ignore_errors=True)
