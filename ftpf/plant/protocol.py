"""What a plant is, for the closed loop (:func:`ftpf.simulate`): ftpf's constrained dynamics
(:class:`~ftpf.plant.simulator.Simulator`) and MuJoCo's
(:class:`~ftpf.plant.mujoco_engine.MujocoSimulator`) both satisfy :class:`Plant`.

The plant owns the true robot (faults, parameter errors, friction, the contact); the loop
hands it a torque and reads back the measured state.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from .config import SimulatorParams

__all__ = ["Plant"]


@runtime_checkable
class Plant(Protocol):
    """The simulated arm against its environment."""

    #: its settings (integrator, contact model, stops, ...)
    params: SimulatorParams
    #: sentences for the run's message (a redundant lock, ...)
    notes: list
    #: the contact's events, each (t, kind, impulse, joint)
    contact_events: list

    def reset(self, q: np.ndarray, v: np.ndarray, *, t: float = 0.0, u: np.ndarray | None = None) -> Any:
        """Start at (q, v) at time ``t``; the returned record holds the measured state and f_c."""

    def saturate(self, u: np.ndarray) -> np.ndarray:
        """The torque the actuators apply for the command ``u`` (nv,) (the effort limits)."""

    def hold(self, u: np.ndarray, duration: float, substeps: int) -> Any:
        """Apply ``u`` for ``duration`` s (one control period, in ``substeps`` integration
        steps); the record of the end of it."""
