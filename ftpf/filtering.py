"""A first-order low-pass filter on what the controller measures (scenario ``[filter]``).

Each channel (q, v, f_c) has a cutoff f (Hz; 0 = not filtered). At control tick k, with
Tc the control period and ``a = 1 - exp(-2 pi f Tc)``::

    y_0 = x_0,    y_k = y_{k-1} (+) a (x_k (-) y_{k-1})

(for q on the configuration manifold: ``pin.integrate`` / ``pin.difference``). The filter
sits after the measurement noise (ftpf.noise) and before the controller; the logged states
stay the true ones. It costs phase lag: about ``1 / (2 pi f)`` s of delay at low frequency.
Model/Data split: :class:`FilterParams` (the coefficients, frozen) and :class:`FilterData`
(the last outputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .arrays import per_channel
from .errors import ScenarioError

__all__ = ["FilterParams", "FilterData", "coefficient"]

_WHERE = "scenario [filter]"


def coefficient(cutoff, size: int, rate: float, name: str) -> np.ndarray:
    """``a`` per channel (1.0 = not filtered) of the cutoff(s) in Hz at ``rate`` Hz."""
    f = per_channel(cutoff, size, f"filter.{name}", where=_WHERE, hint="a cutoff in Hz, or one per channel")
    if np.any(~np.isfinite(f)) or np.any(f < 0):
        raise ScenarioError(f"filter.{name} = {cutoff!r}: cutoffs are finite and >= 0 Hz", where=_WHERE,
                            hint="0 leaves the channel unfiltered")
    return np.where(f > 0, -np.expm1(-2.0 * math.pi * f / rate), 1.0)


@dataclass(frozen=True)
class FilterParams:
    """The filter's coefficients per channel: a_q (nv,), a_v (nv,), a_f (k,); 1.0 passes the
    channel through unchanged."""

    model: pin.Model
    a_q: np.ndarray
    a_v: np.ndarray
    a_f: np.ndarray

    @classmethod
    def from_spec(cls, spec, model: pin.Model, k: int, rate: float) -> "FilterParams | None":
        """The filter of a FilterSpec at the control rate, or None when no channel is filtered."""
        a = (coefficient(spec.q, model.nv, rate, "q"), coefficient(spec.v, model.nv, rate, "v"),
             coefficient(spec.f_c, k, rate, "f_c"))
        if all(np.all(x == 1.0) for x in a):
            return None
        return cls(model, *a)

    def create_data(self) -> "FilterData":
        return FilterData()

    def step(self, data: "FilterData", q, v, f_c):
        """The filtered (q, v, f_c) of this tick's measurements; ``data`` advances."""
        if data.q is None:
            data.q, data.v, data.f_c = np.array(q, dtype=float), np.array(v, dtype=float), np.array(f_c, dtype=float)
        else:
            step = self.a_q * pin.difference(self.model, data.q, q)
            if self.model.nq == self.model.nv:  # an unfiltered joint passes through exactly
                data.q = np.where(self.a_q == 1.0, q, pin.integrate(self.model, data.q, step))
            else:
                data.q = pin.integrate(self.model, data.q, step)
            data.v = np.where(self.a_v == 1.0, v, data.v + self.a_v * (v - data.v))
            data.f_c = np.where(self.a_f == 1.0, f_c, data.f_c + self.a_f * (f_c - data.f_c))
        return data.q.copy(), data.v.copy(), data.f_c.copy()


@dataclass
class FilterData:
    """The filter's last outputs (None before the first tick)."""

    q: np.ndarray | None = None
    v: np.ndarray | None = None
    f_c: np.ndarray | None = None
