"""The live view: a run shown in a meshcat viewer while it is simulated (``ftpf run --view``)."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..results import Result
from ..scenario import scenario_to_dict
from .scene import build_scene, set_state


class LiveView:
    """A ``simulate(..., monitor=)`` callback that shows the run in a live meshcat viewer at
    ``rate`` Hz of simulated time, paced to real time."""

    def __init__(self, vis, scenario, *, rate: float = 30.0):
        # deferred: the run layer loads only when a live view is made
        from ..run.build import build

        built = build(scenario)
        nv, k = built.robot.nv, built.constraint.k
        r0 = built.reference.evaluate(0.0)
        # a Result of the reference seeds the scene: the desired path, the camera and the readout's
        # digit places (room for +-100 |f_d|: f_c is 10 f_d, one sample -10 f_d, plus a spare place)
        ts = np.linspace(0.0, scenario.simulation.duration, 200)
        q_d = np.array([built.reference.evaluate(float(t)).q_d for t in ts])
        fault = built.faults.profile(ts)
        f_d = np.tile(np.atleast_1d(r0.f_d), (len(ts), 1))
        seed = Result(t=ts, q=q_d, v=np.zeros((len(ts), nv)), q_d=q_d, v_d=np.zeros((len(ts), nv)),
                      tau=np.zeros((len(ts), nv)), f_c=f_d * np.where(np.arange(len(ts)) == 1, -10.0, 10.0)[:, None],
                      f_d=f_d, fault=fault,
                      fault_hat=np.zeros((len(ts), nv)), W_K=np.zeros((len(ts), 0)), phi=np.zeros((len(ts), k)),
                      scenario=scenario_to_dict(scenario))
        self.scene = build_scene(seed, vis, constraint=built.constraint)
        self._f_d = np.atleast_1d(r0.f_d)
        self.rate = rate
        self._start = None

    def __call__(self, t, q, f_c, fault):
        if self._start is None:
            self._start = time.perf_counter() - t
        one = _OneSample(float(t), q, f_c, self._f_d, fault)
        set_state(self.scene, one, 0)
        lag = t - (time.perf_counter() - self._start)
        if lag > 0:
            time.sleep(lag)


@dataclass
class _OneSample:
    """The arrays :func:`set_state` reads, for one instant."""

    t1: float
    q1: np.ndarray
    f1: np.ndarray
    fd1: np.ndarray
    fault1: np.ndarray

    @property
    def t(self):
        return np.array([self.t1])

    @property
    def q(self):
        return self.q1[None, :]

    @property
    def f_c(self):
        return np.atleast_1d(self.f1)[None, :]

    @property
    def f_d(self):
        return np.atleast_1d(self.fd1)[None, :]

    @property
    def fault(self):
        return self.fault1[None, :]
