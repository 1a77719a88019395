"""The digital loop's common parts, shared by the Python loop (``ftpf.closed_loop``) and the
compiled one (``ftpf.compiled``): the control grid (period, tick count, plant sub-step,
computed once) and the divergence test on a tick's torque and velocity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["ControlGrid", "divergence"]


@dataclass(frozen=True)
class ControlGrid:
    """The ticks t_i = i Tc, i = 0 .. n_ticks, of a run.

    Attributes
    ----------
    Tc : float
        Control period, s.
    n_ticks : int
        Index of the last tick (duration x rate, rounded).
    substeps : int
        Plant steps per period.
    """

    Tc: float
    n_ticks: int
    substeps: int

    @classmethod
    def of(cls, spec) -> "ControlGrid":
        """The grid of a scenario's ``[simulation]`` section."""
        return cls(1.0 / spec.control_rate, int(round(spec.duration * spec.control_rate)), int(spec.substeps))

    @property
    def h(self) -> float:
        """The plant step, s."""
        return self.Tc / self.substeps

    @property
    def times(self) -> np.ndarray:
        """t_i, shape (n_ticks + 1,)."""
        return np.arange(self.n_ticks + 1) * self.Tc


def divergence(u: np.ndarray, v: np.ndarray, spec) -> str:
    """Why a tick with torque u and velocity v ends the run ('' when it does not): a non-finite
    value, or |u|, |v| above the ``[simulation]`` bounds."""
    if not np.all(np.isfinite(u)):
        return "non-finite torque"
    if not np.all(np.isfinite(v)):
        return "non-finite velocity"
    umax = float(np.max(np.abs(u)))
    if umax > spec.max_torque:
        return f"|u| = {umax:.3g} N·m above the bound {spec.max_torque:g}"
    vmax = float(np.max(np.abs(v)))
    if vmax > spec.max_velocity:
        return f"|v| = {vmax:.3g} rad/s above the bound {spec.max_velocity:g}"
    return ""
