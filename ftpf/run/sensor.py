"""The force sensor between the contact and what the controller measures (scenario ``[sensor]``).

A real force sensor does not read the contact force f as it is: its reading at control tick
i, with Tc the control period, is::

    y_0 = f_0,    y_i = y_{i-1} + a (f_i - y_{i-1})          a = 1 - exp(-2 pi B Tc)
    s_i = y_i + bias + drift * i Tc
    reading_i = s_{i - D}   (s_0 before tick D)

a first-order bandwidth B (Hz; 0: none), a constant bias, a drift that grows linearly in time
and a delay of D control ticks, in that order. The white noise of ``[noise] f_c``
(:mod:`ftpf.run.noise`) is added to the reading, and what follows is the same for every
channel: the measurement delay (``simulation.measurement_delay``) and the filter
(:mod:`ftpf.run.filtering`). The logged f_c stays the true contact force. Every part is off
by default, and an ideal sensor is not evaluated at all: the run is the one without it.

Both backends call :func:`sense` every tick. Model/Data split: :class:`SensorParams` (the
constants, frozen) and :class:`SensorData` (the low-pass state and the delay line).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._kernels.jit import kernel
from ..errors import ScenarioError
from ..settings.shapes import per_channel
from .digital import delayed_tick
from .filtering import low_pass

__all__ = ["SensorParams", "SensorData", "sense"]

_WHERE = "scenario [sensor]"


@kernel
def sense(i, t, f, a, bias, drift, y, line, out):
    """The sensor's reading at tick i (time t) of the contact force f (k,) into out (k,): the
    low-pass a (k,) into y (k,), then the bias and drift (k,), then the delay line (D + 1, k),
    which holds the last D + 1 readings (see the module docstring). y and ``line`` change in
    place, so consecutive ticks must be fed in order."""
    low_pass(i == 0, a, y, f)
    slots = line.shape[0]
    slot = i % slots
    for c in range(f.shape[0]):
        line[slot, c] = y[c] + bias[c] + drift[c] * t
    src = delayed_tick(i, slots - 1) % slots
    for c in range(f.shape[0]):
        out[c] = line[src, c]


@dataclass(frozen=True)
class SensorData:
    """The sensor's state: the low-pass output y (k,) and the delay line (D + 1, k)."""

    y: np.ndarray
    line: np.ndarray


@dataclass(frozen=True)
class SensorParams:
    """The sensor's constants per contact row: the low-pass coefficient a (1.0: no bandwidth
    limit), the bias and the drift (per s), and the delay in control ticks."""

    a: np.ndarray
    bias: np.ndarray
    drift: np.ndarray
    delay: int

    @classmethod
    def from_spec(cls, spec, k: int, rate: float) -> SensorParams | None:
        """The sensor of a SensorSpec for k contact rows at the control rate (Hz), or None for
        the ideal sensor (every part off)."""
        hint = "a scalar, or one value per contact row"
        band = per_channel(spec.bandwidth, k, "sensor.bandwidth", where=_WHERE, hint=hint)
        bias = per_channel(spec.bias, k, "sensor.bias", where=_WHERE, hint=hint)
        drift = per_channel(spec.drift, k, "sensor.drift", where=_WHERE, hint=hint)
        for name, x in (("bandwidth", band), ("bias", bias), ("drift", drift)):
            if not np.all(np.isfinite(x)):
                raise ScenarioError(f"sensor.{name} = {getattr(spec, name)!r} is not finite", where=_WHERE, hint=hint)
        if np.any(band >= rate / 2):
            raise ScenarioError(f"sensor.bandwidth = {spec.bandwidth!r} Hz is not below the Nyquist frequency "
                                f"{rate / 2:g} Hz of the control rate", where=_WHERE,
                                hint="a bandwidth below half the control rate, or 0 for an unlimited one")
        a = np.where(band > 0, -np.expm1(-2.0 * math.pi * band / rate), 1.0)
        if np.all(a == 1.0) and not bias.any() and not drift.any() and spec.delay == 0:
            return None
        return cls(a, bias, drift, int(spec.delay))

    def create_data(self) -> SensorData:
        k = self.a.shape[0]
        return SensorData(np.zeros(k), np.zeros((self.delay + 1, k)))

    def read(self, data: SensorData, i: int, t: float, f: np.ndarray) -> np.ndarray:
        """The reading at tick i of the force f (k,), a new array (the Python loop's call)."""
        out = np.empty(self.a.shape[0])
        sense(i, t, np.ascontiguousarray(f, dtype=float), self.a, self.bias, self.drift, data.y, data.line, out)
        return out
