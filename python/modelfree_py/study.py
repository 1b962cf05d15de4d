"""Studies at scale: parameter sweeps and Monte Carlo samples of the closed loop (controller FMU +
plant FMU, ``closed_loop.run``), run on a Dask cluster, results in one table.

A study is a set of runs: the cartesian product of

* a grid over any FMU parameters (controller or plant, by variable name, e.g. ``alpha[1,1]``),
* a random sample of ``samples`` draws over other parameters (e.g. ``mu1=uniform(-20%,20%)``:
  a value ending in ``%`` is a perturbation relative to the nominal value), and
* the plant's noise seeds (``noise_seed``).

Each run gets a run id (its index in that product: grid points outermost, then the sample index,
then the seed), and the table, sorted by run id, has the parameters of each run and its metrics:
RMS and maximum tracking error per channel (against the controller's reference ``y_ref_used``
and the plant's noise-free ``y_true``), RMS control effort, ``status`` (ok / diverged / error),
``diverged``, ``error`` (the exception and the FMU's own error messages) and ``fmu_log`` (the
FMU's other messages, e.g. the controller's stability-margin warnings). Nothing in the table
depends on where or when a run ran, so a study re-run with the same definition (random-sample
seed included) reproduces the table exactly, serially or on any cluster.

The FMUs travel with the job: their bytes are scattered to the workers, and each worker process
writes them once to a temporary directory of its own.

    python -m modelfree_py.study --example linear --grid 'alpha[1,1]=5,10,20' \\
        --grid 'window[1]=0.05,0.1,0.2' --seeds 3 --out out/study/sweep.parquet \\
        --map 'window[1]' 'alpha[1,1]'
    python -m modelfree_py.study --example tanks --random 'mu1=uniform(-20%,20%)' \\
        --samples 200 --seed 1 --out out/study/mc.parquet --hist
    python -m modelfree_py.study --study study.toml [--scheduler tcp://HOST:8786 | --serial]
    python -m modelfree_py.study --from out/study/sweep.parquet --map 'window[1]' 'alpha[1,1]'

A study file (TOML or JSON) has the same fields as the options::

    example = "linear"          # or "tanks"
    t_end = 20.0                # optional, default: the example's horizon (h likewise)
    seeds = 3                   # noise seeds 1..3; or a list [4, 5, 6]
    seed = 0                    # seed of the random sample
    samples = 200
    [set]                       # fixed values, e.g. noise_std = 0.0, "Kp[1]" = 3.0
    [grid]
    "alpha[1,1]" = [5, 10, 20]  # or "linspace(5, 20, 4)", "geomspace(...)", ["-20%", "0%"]
    [random]
    mu1 = "uniform(-20%, 20%)"  # uniform(a,b), loguniform(a,b), normal(mean,std), choice(v,...)
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import hashlib
import io
import json
import math
import os
import re
import shutil
import sys
import tempfile
import time
import zlib
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import Any, Iterable, Sequence

import numpy as np

from .closed_loop import ControllerFmu, PlantFmu, run
from .demo import LINEAR, NOISE_STD, TANKS, Example

EXAMPLES: dict[str, Example] = {"linear": LINEAR, "tanks": TANKS}
ALIASES = {"linear2x2": "linear", "three_tanks": "tanks"}
METRICS = ["rms_e1", "max_e1", "rms_e2", "max_e2", "rms_e", "rms_u1", "rms_u2"]
STATUS_COLUMNS = ["status", "diverged", "t_stop", "error", "fmu_log"]
DISTRIBUTIONS = ("uniform", "loguniform", "normal", "choice")


class StudyError(ValueError):
    """A study definition that cannot be run (unknown parameter, bad value, ...)."""


# --------------------------------------------------------------------------------------------
# Values, grids and distributions


@dataclass(frozen=True)
class Value:
    """A number, absolute or (``rel``) a perturbation in percent of the nominal value."""

    x: float
    rel: bool = False

    def resolve(self, nominal: float | None, name: str) -> float:
        if not self.rel:
            return self.x
        if nominal is None:
            raise StudyError(f"{name}: a relative value ({self.x:g}%) needs a nominal value")
        return nominal * (1.0 + self.x / 100.0)

    def __str__(self) -> str:
        return f"{self.x:g}%" if self.rel else repr(self.x)


def parse_value(text: Any) -> Value:
    if isinstance(text, bool):
        raise StudyError(f"not a number: {text!r}")
    if isinstance(text, (int, float)):
        return Value(float(text))
    s = str(text).strip()
    rel = s.endswith("%")
    try:
        return Value(float(s[:-1] if rel else s), rel)
    except ValueError:
        raise StudyError(f"not a number: {text!r}") from None


def _call(text: str) -> tuple[str, list[str]] | None:
    m = re.fullmatch(r"\s*([A-Za-z_]\w*)\s*\((.*)\)\s*", text)
    if not m:
        return None
    args = [a.strip() for a in m.group(2).split(",") if a.strip()]
    return m.group(1), args


def parse_grid_values(spec: Any) -> list[Value]:
    """``5,10,20`` (or a list), ``linspace(a,b,n)``, ``geomspace(a,b,n)``; ``%`` = relative."""
    if isinstance(spec, (list, tuple)):
        values = [parse_value(v) for v in spec]
    else:
        call = _call(str(spec))
        if call and call[0] in ("linspace", "geomspace"):
            fn, args = call
            if len(args) != 3:
                raise StudyError(f"{spec!r}: {fn}(start, stop, n)")
            a, b = parse_value(args[0]), parse_value(args[1])
            n = int(args[2])
            if a.rel != b.rel:
                raise StudyError(f"{spec!r}: both bounds absolute or both in %")
            if fn == "geomspace" and (a.x <= 0 or b.x <= 0):
                raise StudyError(f"{spec!r}: geomspace needs positive bounds")
            xs = (np.linspace if fn == "linspace" else np.geomspace)(a.x, b.x, n)
            values = [Value(float(x), a.rel) for x in xs]
        else:
            values = [parse_value(v) for v in str(spec).split(",") if v.strip()]
    if not values:
        raise StudyError(f"empty grid: {spec!r}")
    return values


@dataclass(frozen=True)
class Distribution:
    """``kind(args)``: uniform(a,b), loguniform(a,b), normal(mean,std), choice(v1,v2,...)."""

    kind: str
    args: tuple[Value, ...]

    @staticmethod
    def parse(spec: str) -> "Distribution":
        call = _call(str(spec))
        if not call or call[0] not in DISTRIBUTIONS:
            raise StudyError(f"{spec!r}: expected one of {', '.join(d + '(...)' for d in DISTRIBUTIONS)}")
        kind, raw = call
        args = tuple(parse_value(a) for a in raw)
        need = {"uniform": 2, "loguniform": 2, "normal": 2}.get(kind)
        if need is not None and len(args) != need:
            raise StudyError(f"{spec!r}: {kind} takes {need} arguments")
        if not args:
            raise StudyError(f"{spec!r}: no values")
        if len({a.rel for a in args}) != 1:
            raise StudyError(f"{spec!r}: all arguments absolute or all in %")
        if kind == "loguniform" and any(a.x <= 0 for a in args):
            raise StudyError(f"{spec!r}: loguniform needs positive bounds")
        if kind == "normal" and args[1].x < 0:
            raise StudyError(f"{spec!r}: negative standard deviation")
        return Distribution(kind, args)

    @property
    def rel(self) -> bool:
        return self.args[0].rel

    def draw(self, rng: np.random.Generator, n: int) -> np.ndarray:
        a = [v.x for v in self.args]
        if self.kind == "uniform":
            return rng.uniform(a[0], a[1], n)
        if self.kind == "loguniform":
            return np.exp(rng.uniform(math.log(a[0]), math.log(a[1]), n))
        if self.kind == "normal":
            return rng.normal(a[0], a[1], n)
        return np.asarray(a)[rng.integers(0, len(a), n)]

    def __str__(self) -> str:
        return f"{self.kind}({', '.join(str(v) for v in self.args)})"


def parse_seeds(spec: Any) -> list[int]:
    """An integer N (seeds 1..N), a range ``a:b`` (inclusive) or a list ``4,8,15``."""
    if isinstance(spec, bool):
        raise StudyError(f"bad seeds: {spec!r}")
    if isinstance(spec, int):
        seeds = list(range(1, spec + 1))
    elif isinstance(spec, (list, tuple)):
        seeds = [int(s) for s in spec]
    else:
        s = str(spec).strip()
        try:
            if ":" in s:
                a, b = s.split(":")
                seeds = list(range(int(a), int(b) + 1))
            elif "," in s:
                seeds = [int(v) for v in s.split(",") if v.strip()]
            else:
                seeds = list(range(1, int(s) + 1))
        except ValueError:
            raise StudyError(f"bad seeds: {spec!r}") from None
    if not seeds:
        raise StudyError(f"no seeds: {spec!r}")
    if len(set(seeds)) != len(seeds):
        raise StudyError(f"repeated seeds: {spec!r}")
    return seeds


def _assignment(text: str) -> tuple[str, str]:
    name, sep, value = str(text).partition("=")
    if not sep or not name.strip():
        raise StudyError(f"expected NAME=VALUE, got {text!r}")
    return name.strip(), value.strip()


# --------------------------------------------------------------------------------------------
# The study definition


@dataclass
class Study:
    """A study definition; ``runs(fmus)`` expands it into the runs (see the module doc)."""

    example: str = "linear"
    grid: dict[str, list[Value]] = field(default_factory=dict)
    random: dict[str, Distribution] = field(default_factory=dict)
    samples: int = 0
    seed: int = 0
    seeds: list[int] = field(default_factory=lambda: [1])
    fixed: dict[str, Value] = field(default_factory=dict)
    t_end: float | None = None
    h: float | None = None

    def __post_init__(self) -> None:
        self.example = ALIASES.get(self.example, self.example)
        if self.example not in EXAMPLES:
            raise StudyError(f"unknown example {self.example!r}: one of {', '.join(EXAMPLES)}")
        names = list(self.grid) + list(self.random) + list(self.fixed)
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise StudyError(f"parameter given twice (grid/random/set): {', '.join(sorted(dup))}")
        if self.random and self.samples <= 0:
            raise StudyError("random parameters need --samples N > 0")
        if self.samples and not self.random:
            raise StudyError("--samples without any --random parameter")
        for n in names:
            if _bare(n) == "noise_seed":
                raise StudyError("noise_seed is set by --seeds")
        if self.t_end is not None and self.t_end <= 0 or self.h is not None and self.h <= 0:
            raise StudyError("t_end and h must be positive")

    @property
    def ex(self) -> Example:
        return EXAMPLES[self.example]

    @property
    def horizon(self) -> tuple[float, float]:
        return (self.t_end if self.t_end is not None else self.ex.t_end, self.h if self.h is not None else self.ex.h)

    @classmethod
    def from_mapping(cls, d: dict) -> "Study":
        known = {"example", "grid", "random", "samples", "seed", "seeds", "set", "t_end", "h"}
        extra = set(d) - known
        if extra:
            raise StudyError(f"unknown study fields: {', '.join(sorted(extra))} (known: {', '.join(sorted(known))})")
        return cls(
            example=str(d.get("example", "linear")),
            grid={str(k): parse_grid_values(v) for k, v in (d.get("grid") or {}).items()},
            random={str(k): Distribution.parse(v) for k, v in (d.get("random") or {}).items()},
            samples=int(d.get("samples", 0)),
            seed=int(d.get("seed", 0)),
            seeds=parse_seeds(d.get("seeds", 1)),
            fixed={str(k): parse_value(v) for k, v in (d.get("set") or {}).items()},
            t_end=None if d.get("t_end") is None else float(d["t_end"]),
            h=None if d.get("h") is None else float(d["h"]),
        )

    @classmethod
    def load(cls, path: Path | str) -> dict:
        """The mapping of a TOML or JSON study file (``from_mapping`` makes the Study)."""
        path = Path(path)
        text = path.read_text()
        if path.suffix.lower() == ".json":
            return json.loads(text)
        import tomllib

        return tomllib.loads(text)

    def to_mapping(self) -> dict:
        d: dict[str, Any] = {"example": self.example}
        if self.t_end is not None:
            d["t_end"] = self.t_end
        if self.h is not None:
            d["h"] = self.h
        d["seeds"] = list(self.seeds)
        if self.random:
            d["seed"] = self.seed
            d["samples"] = self.samples
        if self.fixed:
            d["set"] = {k: str(v) for k, v in self.fixed.items()}
        if self.grid:
            d["grid"] = {k: [str(v) for v in vs] for k, vs in self.grid.items()}
        if self.random:
            d["random"] = {k: str(v) for k, v in self.random.items()}
        return d

    @property
    def n_runs(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) * max(self.samples, 1) * len(self.seeds)

    def draws(self) -> dict[str, np.ndarray]:
        """The random sample: for each parameter, ``samples`` draws from a generator seeded by
        (seed, crc32(name)), so a parameter's draws do not depend on the other parameters."""
        return {name: dist.draw(np.random.default_rng([self.seed, zlib.crc32(name.encode())]), self.samples)
                for name, dist in self.random.items()}

    def bases(self, fmus: "StudyFmus") -> tuple[dict, dict, dict]:
        """(controller start values, plant start values, nominal value of each swept/sampled
        parameter) before the sweep: the example's plant start values, noise_std = demo.NOISE_STD
        and the fixed (``set``) values. A ``%`` value is relative to this nominal, which is
        otherwise the FMU's start value."""
        seen: dict[tuple[str, str], str] = {}
        for name in list(self.fixed) + list(self.grid) + list(self.random):
            key = fmus.resolve(name)
            if key in seen:
                raise StudyError(f"{seen[key]} and {name} are the same parameter")
            seen[key] = name
        ctrl: dict[str, Any] = {}
        plant: dict[str, Any] = dict(self.ex.plant_start, noise_std=NOISE_STD)
        for name, v in self.fixed.items():
            target, var = fmus.resolve(name)
            base = ctrl if target == "controller" else plant
            base[var] = fmus.cast(target, var, v.resolve(fmus.nominal(target, var, ctrl, plant), name))
        nominal = {n: fmus.nominal(*fmus.resolve(n), ctrl, plant) for n in list(self.grid) + list(self.random)}
        return ctrl, plant, nominal

    def runs(self, fmus: "StudyFmus") -> list[dict]:
        """The runs, in run-id order: ``{run_id, sample, noise_seed, params, controller, plant}``
        (``params``: the column values of the swept/sampled parameters; ``controller``/``plant``:
        the start values given to each FMU)."""
        ctrl_base, plant_base, nominal = self.bases(fmus)
        grid_names = list(self.grid)
        rand_names = list(self.random)
        targets = {n: fmus.resolve(n) for n in grid_names + rand_names}
        draws = self.draws()
        grid_points = list(product(*(self.grid[n] for n in grid_names))) if grid_names else [()]
        samples = range(self.samples) if self.random else [-1]
        out = []
        for point, s, seed in product(grid_points, samples, self.seeds):
            ctrl, plant, params = dict(ctrl_base), dict(plant_base, noise_seed=seed), {}
            values = [(n, v.resolve(nominal[n], n)) for n, v in zip(grid_names, point)]
            values += [(n, Value(float(draws[n][s]), self.random[n].rel).resolve(nominal[n], n)) for n in rand_names]
            for n, x in values:
                target, var = targets[n]
                x = fmus.cast(target, var, x)
                (ctrl if target == "controller" else plant)[var] = x
                params[n] = x
            out.append({"run_id": len(out), "sample": s, "noise_seed": seed, "params": params, "controller": ctrl, "plant": plant})
        return out


def _bare(name: str) -> str:
    for prefix in ("controller.", "plant."):
        if name.startswith(prefix):
            return name[len(prefix):]
    return name


# --------------------------------------------------------------------------------------------
# The FMUs: bytes that travel with the job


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


@contextlib.contextmanager
def _scratch():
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
            self.params[k] = {v.name: (v.type, None if v.start is None else float(v.start))
                              for v in md.modelVariables if v.causality == "parameter"}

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


# --------------------------------------------------------------------------------------------
# One run (on a worker or in-process)


def _fmu_messages(text: str) -> tuple[list[str], list[str]]:
    errors, other = [], []
    for line in text.splitlines():
        line = line.strip()
        if not line:
            continue
        (errors if line.startswith(("[ERROR]", "[FATAL]")) else other).append(line)
    return errors, other


def _unique(lines: Iterable[str]) -> list[str]:
    return list(dict.fromkeys(lines))


def execute(spec: dict, controller: FmuBlob, plant: FmuBlob, example: str, t_end: float, h: float) -> dict:
    """Run one closed loop; never raises: a failure is returned as ``status = error``."""
    row: dict[str, Any] = {"run_id": spec["run_id"]}
    res, error = None, ""
    log = io.StringIO()
    try:
        ex = EXAMPLES[example]
        ctrl_path, plant_path = local_fmu(controller), local_fmu(plant)
        with _scratch(), contextlib.redirect_stdout(log):
            c = ControllerFmu(ctrl_path, spec["controller"])
            try:
                p = PlantFmu(plant_path, spec["plant"])
            except BaseException:
                c.close()
                raise
            res = run(f"run {spec['run_id']}", c, p, t_end, h, ex.setpoints)
        error = res.error
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
    errors, other = _fmu_messages(log.getvalue())
    if error and errors:
        error = error + " | " + " | ".join(_unique(errors))
    row["error"] = error
    row["fmu_log"] = " | ".join(_unique(other))[:4000]
    if res is None or error:
        row.update({m: math.nan for m in METRICS})
        row.update(status="error", diverged=False, t_stop=float(len(res.t)) * h if res is not None else 0.0)
        return row
    m = res.metrics
    row.update({k: float(m[k]) for k in METRICS if k in m})
    row["rms_e"] = float(math.sqrt((m["rms_e1"] ** 2 + m["rms_e2"] ** 2) / 2))
    row.update(status="diverged" if res.diverged else "ok", diverged=bool(res.diverged), t_stop=float(len(res.t)) * h)
    return row


def failed_row(run_id: int, exc: BaseException) -> dict:
    """The row of a run whose task itself failed (e.g. its worker died)."""
    row = {"run_id": run_id, **{m: math.nan for m in METRICS}}
    row.update(status="error", diverged=False, t_stop=0.0, error=f"task failed: {type(exc).__name__}: {exc}", fmu_log="")
    return row


# --------------------------------------------------------------------------------------------
# Running a study


def default_workers() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover
        return os.cpu_count() or 1


def _progress(total: int, enabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, disable=not enabled, desc=desc, unit="run", file=sys.stderr, dynamic_ncols=True)


def _ensure_code(client) -> None:
    """Upload modelfree_py (zipped) to workers that cannot import it (a remote cluster)."""

    def has_module() -> bool:
        try:
            import modelfree_py.study  # noqa: F401
        except ImportError:
            return False
        return True

    if all(client.run(has_module).values()):
        return
    pkg = Path(__file__).resolve().parent
    with tempfile.TemporaryDirectory() as d:
        archive = Path(d) / "modelfree_py.zip"
        import zipfile

        with zipfile.ZipFile(archive, "w") as z:
            for f in sorted(pkg.glob("*.py")):
                z.write(f, f"modelfree_py/{f.name}")
        client.upload_file(str(archive))


def run_study(study: Study, fmus_dir: Path | str = "target/fmus", *, serial: bool = False, scheduler: str | None = None,
              workers: int | None = None, progress: bool = True, client=None):
    """Run every run of the study; returns the results as a pyarrow Table sorted by run id.

    ``serial``: in this process, one run after the other. Otherwise on a Dask cluster: the given
    ``client``, the scheduler at ``scheduler``, or a LocalCluster started here with ``workers``
    worker processes (default: one per core) of one thread each, closed at the end."""
    fmus = StudyFmus(study.ex, fmus_dir)
    runs = study.runs(fmus)
    t_end, h = study.horizon
    rows: dict[int, dict] = {}
    ctrl_blob, plant_blob = fmus.blobs["controller"], fmus.blobs["plant"]
    if serial:
        with _progress(len(runs), progress, "study (serial)") as bar:
            for spec in runs:
                rows[spec["run_id"]] = execute(spec, ctrl_blob, plant_blob, study.example, t_end, h)
                bar.update()
    else:
        with contextlib.ExitStack() as stack:
            if client is None:
                from dask.distributed import Client, LocalCluster

                if scheduler:
                    client = stack.enter_context(Client(scheduler))
                else:
                    cluster = stack.enter_context(LocalCluster(n_workers=workers or default_workers(), threads_per_worker=1,
                                                               processes=True, dashboard_address=None))
                    client = stack.enter_context(Client(cluster))
            _ensure_code(client)
            from dask.distributed import as_completed

            ctrl_f, plant_f = client.scatter([ctrl_blob, plant_blob], broadcast=True, hash=True)
            token = hashlib.sha256(json.dumps([study.to_mapping(), time.time_ns()]).encode()).hexdigest()[:10]
            futures = {}
            for spec in runs:
                f = client.submit(execute, spec, ctrl_f, plant_f, study.example, t_end, h, pure=False,
                                  key=f"modelfree-run-{spec['run_id']}-{token}")
                futures[f] = spec["run_id"]
            with _progress(len(runs), progress, "study") as bar:
                for f in as_completed(list(futures)):
                    rid = futures.pop(f)
                    try:
                        rows[rid] = f.result()
                    except Exception as exc:  # the task itself failed: recorded, the study goes on
                        rows[rid] = failed_row(rid, exc)
                    f.release()
                    bar.update()
    return make_table(study, fmus, runs, rows)


def make_table(study: Study, fmus: StudyFmus, runs: list[dict], rows: dict[int, dict]):
    import pyarrow as pa

    names = list(study.grid) + list(study.random)
    cols: dict[str, list] = {"run_id": [], "example": [], "sample": [], "noise_seed": []}
    cols.update({n: [] for n in names})
    cols.update({m: [] for m in METRICS + STATUS_COLUMNS})
    for spec in sorted(runs, key=lambda r: r["run_id"]):
        row = rows.get(spec["run_id"]) or failed_row(spec["run_id"], RuntimeError("no result"))
        cols["run_id"].append(spec["run_id"])
        cols["example"].append(study.example)
        cols["sample"].append(spec["sample"])
        cols["noise_seed"].append(spec["noise_seed"])
        for n in names:
            cols[n].append(spec["params"][n])
        for m in METRICS + STATUS_COLUMNS:
            cols[m].append(row[m])
    types = {"run_id": pa.int64(), "example": pa.string(), "sample": pa.int64(), "noise_seed": pa.int64(),
             "status": pa.string(), "diverged": pa.bool_(), "t_stop": pa.float64(), "error": pa.string(), "fmu_log": pa.string()}
    for n in names:
        target, var = fmus.resolve(n)
        types[n] = pa.int64() if fmus.params[target][var][0] == "Integer" else pa.float64()
    for m in METRICS:
        types[m] = pa.float64()
    table = pa.table({k: pa.array(v, type=types[k]) for k, v in cols.items()})
    nominal = study.bases(fmus)[2]
    meta = {"study": study.to_mapping(), "nominal": nominal, "t_end": study.horizon[0], "h": study.horizon[1],
            "fmus": {k: b.sha256 for k, b in fmus.blobs.items()}, "types": {f.name: str(f.type) for f in table.schema}}
    return table.replace_schema_metadata({"modelfree.study": json.dumps(meta, sort_keys=True)})


def study_meta(table) -> dict:
    raw = (table.schema.metadata or {}).get(b"modelfree.study")
    return json.loads(raw) if raw else {}


def write_table(table, path: Path | str) -> Path:
    """Parquet for ``.parquet``, else CSV (the study definition goes in ``<path>.study.json``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        pq.write_table(table, path)
    else:
        import pyarrow.csv as pcsv

        pcsv.write_csv(table, path)
        meta = study_meta(table)
        if meta:
            Path(str(path) + ".study.json").write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
    return path


def read_table(path: Path | str):
    path = Path(path)
    if path.suffix.lower() == ".parquet":
        import pyarrow.parquet as pq

        return pq.read_table(path)
    import pyarrow as pa
    import pyarrow.csv as pcsv

    side = Path(str(path) + ".study.json")
    meta = json.loads(side.read_text()) if side.exists() else {}
    types = {c: pa.string() for c in ("example", "status", "error", "fmu_log")}
    types.update({c: pa.type_for_alias(t) for c, t in meta.get("types", {}).items()})
    table = pcsv.read_csv(path, convert_options=pcsv.ConvertOptions(column_types=types, strings_can_be_null=False, null_values=[]))
    if meta:
        table = table.replace_schema_metadata({"modelfree.study": json.dumps(meta, sort_keys=True)})
    return table


def summary(table) -> dict:
    status = table.column("status").to_pylist()
    return {s: status.count(s) for s in ("ok", "diverged", "error")}


# --------------------------------------------------------------------------------------------
# Command line


def build_study(args: argparse.Namespace) -> Study:
    d: dict[str, Any] = Study.load(args.study) if args.study else {}
    if args.example:
        d["example"] = args.example
    for key, attr in (("t_end", "t_end"), ("h", "h"), ("samples", "samples"), ("seed", "seed"), ("seeds", "seeds")):
        if getattr(args, attr) is not None:
            d[key] = getattr(args, attr)
    for key, items in (("grid", args.grid), ("random", args.random), ("set", args.set)):
        if items:
            d.setdefault(key, {})
            for item in items:
                name, value = _assignment(item)
                d[key][name] = value
    return Study.from_mapping(d)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scripts/study", description="Parameter sweeps and Monte Carlo studies of the closed loop on Dask.",
                                 formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__.split("\n\n", 1)[1])
    g = ap.add_argument_group("study definition")
    g.add_argument("--study", type=Path, help="study file (TOML or JSON); the options below add to it")
    g.add_argument("--example", choices=sorted(EXAMPLES) + sorted(ALIASES), help="linear (default) or tanks")
    g.add_argument("--grid", action="append", metavar="NAME=VALUES", help="swept parameter: 'alpha[1,1]=5,10,20', 'window[1]=geomspace(0.03,1,6)', 'mu1=-20%%,0%%,20%%'")
    g.add_argument("--random", action="append", metavar="NAME=DIST", help="sampled parameter: 'mu1=uniform(0.4,0.6)', 'mu2=uniform(-20%%,20%%)', normal(m,s), loguniform(a,b), choice(a,b,..)")
    g.add_argument("--samples", type=int, help="number of random draws")
    g.add_argument("--seed", type=int, help="seed of the random sample (default 0)")
    g.add_argument("--seeds", help="noise seeds: N (1..N), a:b, or 4,8,15 (default 1)")
    g.add_argument("--set", action="append", metavar="NAME=VALUE", help="a fixed parameter value, e.g. noise_std=0 or 'Kp[1]=3'")
    g.add_argument("--t-end", type=float, dest="t_end", help="horizon (default: the example's)")
    g.add_argument("--h", type=float, help="communication step (default: the example's)")
    r = ap.add_argument_group("running")
    r.add_argument("--fmus", type=Path, default=Path("target/fmus"), help="directory of the FMUs (default target/fmus)")
    r.add_argument("--out", type=Path, default=Path("out/study/study.parquet"), help="results table: .parquet or .csv")
    r.add_argument("--scheduler", help="address of a running Dask scheduler (default: a LocalCluster started here)")
    r.add_argument("--workers", type=int, help="LocalCluster worker processes (default: one per core)")
    r.add_argument("--serial", action="store_true", help="run in this process, no Dask")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")
    r.add_argument("--dry-run", action="store_true", help="print the runs and stop")
    p = ap.add_argument_group("plots (PNG next to the table)")
    p.add_argument("--from", dest="from_table", type=Path, help="plot an existing table instead of running a study")
    p.add_argument("--map", nargs=2, metavar=("X", "Y"), help="map of --metric over two grid parameters (diverged cells marked)")
    p.add_argument("--hist", action="store_true", help="robustness histogram of --metric over the random sample")
    p.add_argument("--metric", default="rms_e", help="metric of the plots (default rms_e, RMS of both tracking errors)")
    return ap


def main(argv: Sequence[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        if args.from_table:
            table, out = read_table(args.from_table), args.from_table
        else:
            study = build_study(args)
            if args.dry_run:
                fmus = StudyFmus(study.ex, args.fmus)
                for spec in study.runs(fmus):
                    print(json.dumps({k: spec[k] for k in ("run_id", "sample", "noise_seed", "params")}))
                print(f"{study.n_runs} runs, t_end {study.horizon[0]:g} s, h {study.horizon[1]:g} s", file=sys.stderr)
                return 0
            t0 = time.perf_counter()
            where = "in-process (serial)" if args.serial else (args.scheduler or f"LocalCluster, {args.workers or default_workers()} workers")
            print(f"study: {study.n_runs} runs of the {study.example} example, t_end {study.horizon[0]:g} s, h {study.horizon[1]:g} s, on {where}", file=sys.stderr)
            table = run_study(study, args.fmus, serial=args.serial, scheduler=args.scheduler, workers=args.workers, progress=not args.no_progress)
            out = write_table(table, args.out)
            s = summary(table)
            print(f"{table.num_rows} runs in {time.perf_counter() - t0:.1f} s: {s['ok']} ok, {s['diverged']} diverged, {s['error']} error; table: {out}")
        if args.map or args.hist:
            from . import study_plots

            if args.map:
                png = out.with_name(out.stem + "_map.png")
                study_plots.plot_map(table, args.map[0], args.map[1], args.metric, png)
                print(f"map: {png}")
            if args.hist:
                png = out.with_name(out.stem + "_hist.png")
                study_plots.plot_robustness(table, args.metric, png)
                print(f"histogram: {png}")
    except StudyError as exc:
        print(f"study: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
