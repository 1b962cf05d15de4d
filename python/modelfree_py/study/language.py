"""The study mini-language and the study definition: values (absolute or ``%`` of the nominal),
grids, distributions, noise seeds, and ``Study``, which expands a definition into its runs (the
package doc describes the runs, their order and the study file)."""

from __future__ import annotations

import json
import math
import re
import zlib
from dataclasses import dataclass, field
from itertools import product
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .. import names
from ..examples import LINEAR, NOISE_STD, TANKS, Example

if TYPE_CHECKING:
    from .fmus import StudyFmus

EXAMPLES: dict[str, Example] = {"linear": LINEAR, "tanks": TANKS}
ALIASES = {"linear2x2": "linear", "three_tanks": "tanks"}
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
        parameter) before the sweep: the example's plant start values, noise_std = examples.NOISE_STD
        and the fixed (``set``) values. A ``%`` value is relative to this nominal, which is
        otherwise the FMU's start value."""
        seen: dict[tuple[str, str], str] = {}
        for name in list(self.fixed) + list(self.grid) + list(self.random):
            key = fmus.resolve(name)
            if key in seen:
                raise StudyError(f"{seen[key]} and {name} are the same parameter")
            seen[key] = name
        ctrl: dict[str, Any] = {}
        # The example's arrays given whole (x0) as the plant's element names, which a study may set one by one.
        plant: dict[str, Any] = dict(names.expand(fmus.params["plant"], self.ex.plant_start), noise_std=NOISE_STD)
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
