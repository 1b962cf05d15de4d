"""The FMUs of a study: bytes that travel with the job (scattered to the workers, written once
per worker process to a directory of its own), and their parameters, to route a study
parameter to the controller or the plant FMU."""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import io
import os
import shutil
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..examples import Example
from .language import StudyError

@dataclass(frozen=True)
class FmuBlob:
    """An FMU's file name, SHA-256 and bytes: what a worker needs to run it."""

    name: str
    sha256: str
    data: bytes

    @classmethod
    def read(cls, path: Path | str) -> "FmuBlob":
        data = Path(path).read_bytes()
        return cls(Path(path).name, hashlib.sha256(data).hexdigest(), data)

    def __repr__(self) -> str:  # keep logs and task reprs short
        return f"FmuBlob({self.name!r}, {self.sha256[:12]}, {len(self.data)} bytes)"


_LOCAL: dict[str, Path] = {}
_LOCAL_DIR: list[Path] = []


def _own_directory() -> Path:
    """This process's directory for the FMUs: on a Dask worker, in the worker's own local
    directory (removed with the worker); elsewhere a temporary directory removed at exit."""
    if not _LOCAL_DIR:
        try:
            from distributed import get_worker

            d = Path(get_worker().local_directory) / "modelfree_fmus"
            d.mkdir(parents=True, exist_ok=True)
        except (ImportError, ValueError):
            d = Path(tempfile.mkdtemp(prefix=f"mf_study_fmus_{os.getpid()}_"))
            atexit.register(shutil.rmtree, d, True)
        _LOCAL_DIR.append(d)
    return _LOCAL_DIR[0]


def local_fmu(blob: FmuBlob) -> Path:
    """The FMU written to this process's own directory (once per process and FMU)."""
    path = _LOCAL.get(blob.sha256)
    if path is not None and path.exists():
        return path
    path = _own_directory() / blob.sha256[:16] / blob.name
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + f".{os.getpid()}.part")
    tmp.write_bytes(blob.data)
    os.replace(tmp, path)
    _LOCAL[blob.sha256] = path
    return path


_EXTRACTED: dict[str, Path] = {}


def local_fmu_dir(blob: FmuBlob) -> Path:
    """The FMU extracted into this process's own directory (once per process and FMU), for a
    master that loads an extracted FMU in place: ``modelfree simulate`` then neither unzips
    nor deletes it for every batch (that was 25 of the 30 ms a batch cost besides its runs)."""
    path = _EXTRACTED.get(blob.sha256)
    if path is not None and path.is_dir():
        return path
    path = _own_directory() / blob.sha256[:16] / (Path(blob.name).stem + ".extracted")
    if not path.is_dir():
        tmp = path.with_name(path.name + f".{os.getpid()}.part")
        shutil.rmtree(tmp, ignore_errors=True)
        with zipfile.ZipFile(io.BytesIO(blob.data)) as z:
            z.extractall(tmp)  # zipfile drops absolute and ".." parts of member names
        try:
            os.replace(tmp, path)
        except OSError:  # another process of this directory got there first
            shutil.rmtree(tmp, ignore_errors=True)
    _EXTRACTED[blob.sha256] = path
    return path


@contextlib.contextmanager
def scratch():
    """A temporary directory of the run's own as ``tempfile``'s default, removed afterwards:
    the FMUs' unzip directories go there, even those of an instance that failed to start."""
    saved = tempfile.tempdir
    d = tempfile.mkdtemp(prefix="mf_study_run_")
    tempfile.tempdir = d
    try:
        yield d
    finally:
        tempfile.tempdir = saved
        shutil.rmtree(d, ignore_errors=True)


def _start(v) -> float | None:
    """A parameter's declared start as a number (fmpy gives a Boolean's as "true"/"false")."""
    if v.start is None:
        return None
    if v.type == "Boolean":
        return 1.0 if str(v.start).lower() in ("true", "1") else 0.0
    return float(v.start)


class StudyFmus:
    """The controller and plant FMUs of an example: their bytes, and their parameters (name,
    type, start value) from the model descriptions, to route a parameter name to its FMU."""

    def __init__(self, example: Example, fmus_dir: Path | str):
        from fmpy import read_model_description

        fmus_dir = Path(fmus_dir)
        self.paths = {"controller": fmus_dir / example.controller, "plant": fmus_dir / example.plant}
        for p in self.paths.values():
            if not p.exists():
                raise StudyError(f"{p} not found: build the FMUs first (./scripts/build-fmus)")
        self.blobs = {k: FmuBlob.read(p) for k, p in self.paths.items()}
        self.params: dict[str, dict[str, tuple[str, float | None]]] = {}
        for k, p in self.paths.items():
            md = read_model_description(str(p))
            self.params[k] = {v.name: (v.type, _start(v)) for v in md.modelVariables if v.causality == "parameter"}

    def resolve(self, name: str) -> tuple[str, str]:
        """(``controller`` | ``plant``, variable name) of a study parameter; ``controller.`` or
        ``plant.`` in front of a name picks the FMU explicitly."""
        for prefix in ("controller", "plant"):
            if name.startswith(prefix + "."):
                var = name[len(prefix) + 1:]
                if var not in self.params[prefix]:
                    raise StudyError(f"{name}: the {prefix} FMU has no parameter {var!r}")
                return prefix, self._check(prefix, var)
        found = [k for k in ("controller", "plant") if name in self.params[k]]
        if not found:
            close = sorted(set(self.params["controller"]) | set(self.params["plant"]))
            raise StudyError(f"unknown parameter {name!r}; the parameters are: {', '.join(close)}")
        if len(found) > 1:
            raise StudyError(f"{name!r} is a parameter of both FMUs: write controller.{name} or plant.{name}")
        return found[0], self._check(found[0], name)

    def _check(self, target: str, var: str) -> str:
        typ = self.params[target][var][0]
        if typ not in ("Real", "Integer"):
            raise StudyError(f"{var}: {typ} parameters are not supported (Real and Integer are)")
        return var

    def cast(self, target: str, var: str, x: float) -> float | int:
        if self.params[target][var][0] == "Integer":
            if not float(x).is_integer():
                raise StudyError(f"{var} is an Integer parameter: {x!r}")
            return int(x)
        return float(x)

    def nominal(self, target: str, var: str, ctrl: dict, plant: dict) -> float | None:
        given = (ctrl if target == "controller" else plant).get(var)
        return float(given) if given is not None else self.params[target][var][1]
