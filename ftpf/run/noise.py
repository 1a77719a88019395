"""Seeded randomness of a run: measurement noise and an uncertain set-up (scenario ``[noise]``).

One seed (``simulation.seed``) gives three independent streams (``numpy.random.SeedSequence``
spawned in a fixed order), so that changing one standard deviation does not change what the
others draw:

0. the extra initial offset, ``N(0, noise.initial_offset)`` rad on ``reference.offset_joint``;
1. the nominal-model error, ``N(0, noise.mass_error)`` added to the relative error of each
   moving body of the controller's model;
2. the measurement noise: at every control tick the controller sees ``q (+) n_q`` (on the
   configuration manifold, ``pin.integrate``), ``v + n_v`` and ``f_c + n_f``; the logged
   states stay the true ones.

With every standard deviation zero nothing is drawn and the run is deterministic.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..settings.shapes import per_channel

__all__ = ["streams", "initial_offset", "mass_errors", "MeasurementNoise"]

_WHERE = "scenario [noise]"


def streams(seed: int) -> list[np.random.Generator]:
    """The run's three generators: set-up offset, model error, measurement noise."""
    return [np.random.default_rng(s) for s in np.random.SeedSequence(int(seed)).spawn(3)]


def _std(value, size: int, name: str) -> np.ndarray:
    # the sign is the schema's to check (NoiseSpec: >= 0)
    return per_channel(value, size, f"noise.{name}", where=_WHERE,
                       hint="a scalar, or one standard deviation per channel")


def initial_offset(std: float, seed: int) -> float:
    """The random extra initial offset, rad (0 when ``std`` is 0)."""
    std = float(_std(std, 1, "initial_offset")[0])
    return float(streams(seed)[0].normal(0.0, std)) if std > 0 else 0.0


def mass_errors(base, std: float, n_bodies: int, seed: int):
    """The relative mass error of each moving body: the fixed ``base`` pattern (a scalar e
    gives +e, -e, ... as in :func:`ftpf.control.baseline.nominal_model`) plus ``N(0, std)``; the
    scalar ``base`` itself when ``std`` is 0. Draws are clipped at -0.9 (no negative mass)."""
    std = float(_std(std, 1, "mass_error")[0])
    if std == 0:
        return base
    pattern = np.atleast_1d(np.asarray(base, dtype=float))
    if pattern.size == 1:
        pattern = np.array([pattern[0], -pattern[0]])
    fixed = pattern[np.arange(n_bodies) % pattern.size]
    return tuple(np.maximum(fixed + streams(seed)[1].normal(0.0, std, n_bodies), -0.9))


@dataclass
class MeasurementNoise:
    """What the controller measures: the true q, v, f_c plus seeded Gaussian noise."""

    model: pin.Model
    std_q: np.ndarray
    std_v: np.ndarray
    std_f: np.ndarray
    rng: np.random.Generator

    @classmethod
    def from_spec(cls, spec, model: pin.Model, k: int, seed: int) -> "MeasurementNoise | None":
        """None when every standard deviation is zero (no noise, nothing drawn)."""
        std_q, std_v = _std(spec.q, model.nv, "q"), _std(spec.v, model.nv, "v")
        std_f = _std(spec.f_c, k, "f_c")
        if not (std_q.any() or std_v.any() or std_f.any()):
            return None
        return cls(model, std_q, std_v, std_f, streams(seed)[2])

    def draws(self, count: int) -> np.ndarray:
        """The noise of the next ``count`` ticks, (count, 2 nv + k): the tangent noise of q, then
        v's, then f_c's, from the run's stream in tick order (what every reader of the stream
        takes: this call per tick, the compiled loop per chunk, the diagnosis per log)."""
        z = self.rng.standard_normal((count, 2 * self.model.nv + self.std_f.size))
        return z * np.concatenate([self.std_q, self.std_v, self.std_f])

    def __call__(self, q: np.ndarray, v: np.ndarray, f_c: np.ndarray):
        d, nv = self.draws(1)[0], self.model.nv
        return pin.integrate(self.model, q, d[:nv]), v + d[nv:2 * nv], f_c + d[2 * nv:]
