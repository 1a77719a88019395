"""A first-order low-pass filter on what the controller measures (scenario ``[filter]``).

Each channel (q, v, f_c) has a cutoff f (Hz; 0 = not filtered). At control tick k, with
Tc the control period and ``a = 1 - exp(-2 pi f Tc)``::

    y_0 = x_0,    y_k = y_{k-1} (+) a (x_k (-) y_{k-1})

(for q on the configuration manifold: ``pin.integrate`` / ``pin.difference``). The filter
sits after the measurement noise (ftpf.run.noise) and before the controller; the logged states
stay the true ones. It costs phase lag: about ``1 / (2 pi f)`` s of delay at low frequency.
Model/Data split: :class:`FilterParams` (the coefficients, frozen) and :class:`FilterData`
(the last outputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .._kernels.jit import kernel
from ..errors import ScenarioError
from ..settings.fields import check_array
from ..settings.shapes import per_channel

__all__ = ["FilterParams", "FilterData", "coefficient", "low_pass", "low_pass_tangent"]

_WHERE = "scenario [filter]"


def coefficient(cutoff, size: int, rate: float, name: str) -> np.ndarray:
    """``a`` per channel (1.0 = not filtered) of the cutoff(s) in Hz at ``rate`` Hz."""
    f = per_channel(cutoff, size, f"filter.{name}", where=_WHERE, hint="a cutoff in Hz, or one per channel")
    if np.any(~np.isfinite(f)) or np.any(f < 0):
        raise ScenarioError(f"filter.{name} = {cutoff!r}: cutoffs are finite and >= 0 Hz", where=_WHERE,
                            hint="0 leaves the channel unfiltered")
    return np.where(f > 0, -np.expm1(-2.0 * math.pi * f / rate), 1.0)


@kernel
def low_pass(first, a, y, x):
    """y_k = y_{k-1} + a (x_k - y_{k-1}) per channel, in place on y (nv,) or (k,); y_0 = x_0,
    and a channel with a = 1 passes x through exactly. Both backends call it for v and f_c, and
    for q when nq = nv."""
    for c in range(y.shape[0]):
        if first or a[c] == 1.0:
            y[c] = x[c]
        else:
            y[c] = y[c] + a[c] * (x[c] - y[c])


@kernel
def low_pass_tangent(a, dq):
    """The step of q on the configuration manifold, in place: a (x_k (-) y_{k-1}); the caller
    forms the difference and integrates (``pin`` or the compiled chain's operations)."""
    for c in range(dq.shape[0]):
        dq[c] = a[c] * dq[c]


@dataclass(frozen=True)
class FilterParams:
    """The filter's coefficients per channel: a_q (nv,), a_v (nv,), a_f (k,), each in (0, 1];
    1.0 passes the channel through unchanged. Checked when made, with the messages of
    :class:`~ftpf.settings.fields.Checked` (a ScenarioError naming ``FilterParams.a_q``, ...);
    the arrays are kept as read-only copies."""

    model: pin.Model
    a_q: np.ndarray
    a_v: np.ndarray
    a_f: np.ndarray

    def __post_init__(self):
        nv = self.model.nv
        for name, size in (("a_q", nv), ("a_v", nv), ("a_f", None)):
            object.__setattr__(self, name, check_array(getattr(self, name), f"FilterParams.{name}", size=size,
                                                       gt=0.0, le=1.0))
        if self.a_f.size < 1:
            raise ScenarioError("FilterParams.a_f = [] has 0 value(s), expected at least 1", where="scenario",
                                hint="one coefficient per contact row")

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
        first = data.q is None
        if first:
            data.q, data.v, data.f_c = np.array(q, dtype=float), np.zeros(len(v)), np.zeros(len(f_c))
        elif self.model.nq == self.model.nv:  # an unfiltered joint passes through exactly
            low_pass(first, self.a_q, data.q, np.asarray(q, dtype=float))
        else:
            step = pin.difference(self.model, data.q, q)
            low_pass_tangent(self.a_q, step)
            data.q = pin.integrate(self.model, data.q, step)
        low_pass(first, self.a_v, data.v, np.asarray(v, dtype=float))
        low_pass(first, self.a_f, data.f_c, np.asarray(f_c, dtype=float))
        return data.q.copy(), data.v.copy(), data.f_c.copy()


@dataclass
class FilterData:
    """The filter's last outputs (None before the first tick)."""

    q: np.ndarray | None = None
    v: np.ndarray | None = None
    f_c: np.ndarray | None = None
