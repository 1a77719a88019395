"""What a controller is, for the closed loop (:func:`ftpf.simulate`): the ADP controller
(:class:`~ftpf.control.adp.ADPController`) and the baseline
(:class:`~ftpf.control.baseline.RobustHybridController`) both satisfy :class:`Controller`.

A controller sees only the measurements q, v, f_c, the reference and its own models (a
nominal robot model and the known environment); it never sees the plant.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["Controller"]


@runtime_checkable
class Controller(Protocol):
    """A position-force controller (Model/Data: the controller is constant, its states live in
    the data it makes)."""

    #: the number of critic weights it logs (0 without a critic)
    n_critic: int

    def create_data(self, q0: np.ndarray, v0: np.ndarray) -> Any:
        """Its states at the first tick, from the initial measurement (q0 (nq,), v0 (nv,))."""

    def step(self, data: Any, t: float, q: np.ndarray, v: np.ndarray, f_c: np.ndarray, ref: Any, *,
             dt: float) -> np.ndarray:
        """The torque u (nv,) N·m for the next control period from the measurements at ``t`` and
        the reference ``ref`` (q_d, v_d, a_d, f_d at ``t``); its states advance by ``dt``."""

    def fault_estimate(self, data: Any) -> np.ndarray:
        """(nv,) its estimate of the actuator fault F_a, N·m; NaN without an observer."""

    def critic_weights(self, data: Any) -> np.ndarray:
        """(n_critic,) the critic weights; empty without a critic."""
