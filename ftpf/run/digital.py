"""The digital loop's common parts, shared by the Python loop (``ftpf.closed_loop``) and the
compiled one (``ftpf.compiled``): the control grid (period, tick count, plant sub-step and
the log's decimation, computed once) and the divergence test on a tick's torque and velocity.

Decimated logging (``simulation.log_every = N``): the log keeps ticks 0, N, 2N, ... and the
last tick run (the end, or the failure), in row ``ceil(i / N)`` for tick i; the controller and
the plant run every tick. A loop may write every tick into its row: the next multiple of N
overwrites a row, so each row ends up with its multiple of N, or with the last tick run."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._kernels.jit import kernel
from ..errors import ScenarioError

__all__ = ["CHUNK", "ControlGrid", "divergence", "delayed_tick", "delay_buffers"]

#: Ticks per call of the compiled kernel at most: the reference, the noise and the log are
#: streamed in chunks of this many rows, so that a run's memory is its decimated log.
CHUNK = 1 << 15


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
    log_every : int
        One logged row every ``log_every`` ticks (and the last tick run).
    """

    Tc: float
    n_ticks: int
    substeps: int
    log_every: int = 1

    @classmethod
    def of(cls, spec, substeps: int | None = None) -> "ControlGrid":
        """The grid of a scenario's ``[simulation]`` section, with the run's ``substeps`` (the
        built run's, ``Built.substeps``: ``spec.substeps`` = 0 chooses them from the contact)."""
        substeps = int(spec.substeps if substeps is None else substeps)
        if substeps < 1:
            raise ScenarioError(f"a grid of {substeps} plant steps per tick (simulation.substeps = 0 is chosen by "
                                "ftpf.build)", where="ControlGrid.of",
                                hint="pass the built run's: ControlGrid.of(spec, built.substeps)")
        return cls(1.0 / spec.control_rate, int(round(spec.duration * spec.control_rate)), substeps,
                   int(spec.log_every))

    @property
    def h(self) -> float:
        """The plant step, s."""
        return self.Tc / self.substeps

    @property
    def times(self) -> np.ndarray:
        """t_i, shape (n_ticks + 1,)."""
        return np.arange(self.n_ticks + 1) * self.Tc

    def log_row(self, i):
        """The log row of tick i (an int or an integer array): ceil(i / log_every)."""
        return -(-i // self.log_every)

    @property
    def log_rows(self) -> int:
        """Rows of the log of a whole run."""
        return self.log_row(self.n_ticks) + 1

    def logged(self, ticks: np.ndarray) -> np.ndarray:
        """Which of the consecutive ``ticks`` (the run's, in order) keep a log row: the multiples
        of ``log_every`` and the last one."""
        keep = ticks % self.log_every == 0
        if keep.size:
            keep[-1] = True
        return keep


@kernel
def delayed_tick(i, delay):
    """The tick whose measurement the controller receives at tick i under a measurement delay
    of ``delay`` ticks (``simulation.measurement_delay``): i - delay, and tick 0's before that
    (the controller starts from the first measurement)."""
    return i - delay if i >= delay else 0


def delay_buffers(delay: int, nq: int, nv: int, k: int) -> tuple:
    """The ring buffers of the last ``delay + 1`` measurements (q, v, f_c) of the compiled
    loop (one row: no delay)."""
    return np.zeros((delay + 1, nq)), np.zeros((delay + 1, nv)), np.zeros((delay + 1, k))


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
