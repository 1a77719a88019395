"""The surface's handling in numpy: the oracle of ftpf.control.contact in tests/control/test_laws.py."""

from __future__ import annotations

import math

import numpy as np


class NormalDamping:
    """The stiffness estimate (force and Phi through 2 Hz backward-Euler low-passes), the flight
    flags (f_c < lost f_d, f_d > 0), the integral's share min(1, w / w_i), its decay off the
    surface (0.05 s), and the damping -J^T Lam (b_r J v): the flight rate off the surface, else
    b / (1 + (w / w_s)^8), 0 on a surface that reads as rigid."""

    def __init__(self, *, rate=0.0, corner=0.0, integral_corner=0.0, lost=0.0, flight_rate=0.0, k=1):
        tau = 2.0 * math.pi
        self.b, self.ws, self.wi, self.wk = rate, tau * corner, tau * integral_corner, tau * 2.0
        self.lost, self.bf = lost, flight_rate
        self.f_bar, self.d_bar, self.flight = np.zeros(k), np.zeros(k), np.zeros(k, dtype=bool)

    @staticmethod
    def leak(I, dt):
        return I / (1.0 + dt / 0.05)

    def read(self, f_c, f_d, phi, dt):
        """The estimate and the flight flags at this tick; whether any row is off the surface."""
        f_c, f_d = np.asarray(f_c, dtype=float), np.asarray(f_d, dtype=float)
        a = self.wk * dt / (1.0 + self.wk * dt)
        self.f_bar = self.f_bar + a * (f_c - self.f_bar)
        self.d_bar = self.d_bar + a * (np.asarray(phi, dtype=float) - self.d_bar)
        self.flight = (self.lost > 0.0) & (f_d > 0.0) & (f_c < self.lost * f_d)
        return bool(self.flight.any())

    def _w2(self, Lam, r):
        den = Lam[r, r] * self.d_bar[r]
        return self.f_bar[r] / den if den > 0.0 and self.f_bar[r] > 0.0 else None

    def scale(self, M, J):
        if self.wi <= 0.0:
            return 1.0
        Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        s = 1.0
        for r in range(J.shape[0]):
            w2 = self._w2(Lam, r)
            if w2 is not None:
                s = min(s, math.sqrt(w2) / self.wi)
        return s

    def torque(self, J, v, M):
        Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        rates = np.zeros(J.shape[0])
        for r in range(J.shape[0]):
            if self.flight[r]:
                rates[r] = self.bf
            elif self.b > 0.0:
                w2 = self._w2(Lam, r) if self.ws > 0.0 else 0.0
                rates[r] = 0.0 if w2 is None else self.b / (1.0 + (w2 / self.ws**2) ** 4)
        return -J.T @ (Lam @ (rates * (J @ v)))
