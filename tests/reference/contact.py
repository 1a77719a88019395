"""The normal damping in numpy: the oracle of ftpf.control.contact in tests/control/test_laws.py."""

from __future__ import annotations

import math

import numpy as np


class NormalDamping:
    """-J^T Lam (b_r J v), the rate of each row b_r = b / (1 + (w_r / w_s)^8) with
    w_r^2 = LP(f_c)_r / (Lam_rr LP(Phi)_r), the low-passes 2 Hz backward Euler; 0 without
    penetration or force, b with no corner or off the surface (:meth:`read` first)."""

    def __init__(self, rate: float, corner_hz: float, lost: float, k: int):
        self.b, self.ws, self.wk, self.lost = rate, 2.0 * math.pi * corner_hz, 2.0 * math.pi * 2.0, lost
        self.f_bar, self.d_bar, self.flight = np.zeros(k), np.zeros(k), np.zeros(k, dtype=bool)

    @staticmethod
    def leak(I, dt):
        """The force integral's decay off the surface, time constant 0.05 s, backward Euler."""
        return I / (1.0 + dt / 0.05)

    def read(self, f_c, f_d):
        """Rows off the surface (f_c < lost f_d, f_d > 0); whether any is."""
        f_c, f_d = np.asarray(f_c, dtype=float), np.asarray(f_d, dtype=float)
        self.flight = (self.lost > 0.0) & (f_d > 0.0) & (f_c < self.lost * f_d)
        return bool(self.flight.any())

    def torque(self, J, v, phi, f_c, M, dt):
        if self.b <= 0.0:
            return np.zeros(J.shape[1])
        Lam = np.linalg.inv(J @ np.linalg.solve(M, J.T))
        a = self.wk * dt / (1.0 + self.wk * dt)
        self.f_bar = self.f_bar + a * (np.asarray(f_c) - self.f_bar)
        self.d_bar = self.d_bar + a * (np.asarray(phi) - self.d_bar)
        rates = np.full(J.shape[0], self.b)
        if self.ws > 0.0:
            for r in range(J.shape[0]):
                if self.flight[r]:
                    continue
                if self.d_bar[r] <= 0.0 or self.f_bar[r] <= 0.0:
                    rates[r] = 0.0
                else:
                    rates[r] = self.b / (1.0 + (self.f_bar[r] / (Lam[r, r] * self.ws**2 * self.d_bar[r])) ** 4)
        return -J.T @ (Lam @ (rates * (J @ v)))
