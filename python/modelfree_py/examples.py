"""The paper's two experiments, as the demo, the studies and the tests run them: plant and
controller FMU, horizon, step, setpoint schedule, the plant's start values, output noise."""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Sequence

#: Standard deviation of the measurement noise on every plant output (the plant FMUs' noise_std).
NOISE_STD = 0.01


@dataclass(frozen=True)
class Example:
    """One experiment: plant FMU, controller FMU, horizon, step, setpoints, plant start values."""

    key: str
    title: str
    plant: str
    controller: str
    t_end: float
    h: float
    plant_start: dict
    unit: str
    #: |y| beyond which a run counts as diverged (the references are of order 1 and 0.5 m).
    limit: float
    #: The setpoint schedule: rows (time, setpoint of each channel), each held from its time
    #: until the next row's (piecewise constant): what ``setpoints`` returns, and the input
    #: table the Rust master (``modelfree simulate``) applies.
    schedule: tuple = ()

    def setpoints(self, t: float) -> list[float]:
        i = max(bisect.bisect_right(self._times, t) - 1, 0)
        return list(self.schedule[i][1])

    @property
    def _times(self) -> list[float]:
        return [row[0] for row in self.schedule]

    def setpoint_columns(self, setpoints: Sequence[str]) -> dict[str, list[float]]:
        """The schedule as columns (an input table): ``time``, then channel j's setpoints under
        ``setpoints[j]``, the name the controller FMU declares for it (``names.elements``)."""
        width = len(self.schedule[0][1])
        if len(setpoints) != width:
            raise ValueError(f"{self.key}: the schedule has {width} channels, the controller declares {len(setpoints)} setpoints: {list(setpoints)}")
        cols = {"time": [float(t) for t, _ in self.schedule]}
        for j, name in enumerate(setpoints):
            cols[name] = [float(v[j]) for _, v in self.schedule]
        return cols


LINEAR = Example("linear", "Linear 2x2 system (paper, example 1)", "linear2x2.fmu", "controller_linear2x2.fmu", 20.0, 0.01, {}, "", 100.0,
                 ((0.0, (0.0, 0.0)), (1.0, (1.0, 0.0)), (4.0, (1.0, 0.5)), (11.0, (0.0, 0.5)), (14.0, (0.0, 0.0))))
TANKS = Example("tanks", "Three tanks, pumps limited to [0, 1e-4] m3/s (paper, example 2)", "three_tanks.fmu", "controller_three_tanks.fmu",
                1000.0, 0.1, {"x0": [0.2, 0.1, 0.15]}, " m", 10.0,
                ((0.0, (0.2, 0.1)), (100.0, (0.45, 0.1)), (400.0, (0.45, 0.3))))
