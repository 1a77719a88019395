"""The shell of a closed-loop run, written once for both backends (``ftpf.closed_loop`` and
``ftpf.compiled.backend``): the log's layout (one row per logged tick, time first, NaN where
no tick wrote) and the :class:`~ftpf.results.Result` it becomes, with the run's message, the
notes of the plant (redundant locks) and the contact summary (:func:`ftpf.plant.contact.contact_summary`).
"""

from __future__ import annotations

import numpy as np

from ..plant.contact import contact_summary
from ..results import Result
from ..scenario import scenario_to_dict
from .digital import ControlGrid

__all__ = ["log_sizes", "new_log", "run_result"]


def log_sizes(nq: int, nv: int, k: int, n_critic: int) -> dict[str, int]:
    """The width of each logged array (all but ``t``, which has one value a row)."""
    return dict(q=nq, v=nv, tau=nv, f_c=k, fault=nv, fault_hat=nv, W_K=n_critic, phi=k, q_d=nq, v_d=nv, f_d=k)


def new_log(grid: ControlGrid, sizes: dict[str, int]) -> dict[str, np.ndarray]:
    """The log of a whole run: (log rows, width) per array and ``t``, NaN until written."""
    log = {name: np.full((grid.log_rows, size), np.nan) for name, size in sizes.items()}
    log["t"] = np.full(grid.log_rows, np.nan)
    return log


def run_result(scenario, sim_params, log: dict, rows: int, *, success: bool, message: str, notes, events, counts=None,
               wall_time: float, timing: dict, identified: dict) -> Result:
    """The run's :class:`~ftpf.results.Result`: the first ``rows`` rows of ``log``, the message
    with the plant's ``notes`` and the contact's sentence appended, the contact summary of
    ``events`` (and ``counts``, see :func:`~ftpf.plant.contact.contact_summary`) under the plant's
    ``sim_params`` (:class:`~ftpf.plant.simulator.SimulatorParams`)."""
    contact, note = contact_summary(sim_params.contact, sim_params.joint_stops, events, counts)
    notes = list(notes) + ([note] if note else [])
    if notes:
        message += "; " + "; ".join(notes)
    return Result(**{name: a[:rows] for name, a in log.items()}, success=success, message=message,
                  scenario=scenario_to_dict(scenario), wall_time=wall_time, timing=timing, contact=contact,
                  identified=identified)
