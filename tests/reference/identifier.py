"""RBF neural-network "identifier" of f(x) and g(x), eqs. (16)-(23).

One 1-N_c-1 RBF net per joint on the input q_i (docs/corrections.md): ``D_ij =
exp(-(q_i - c_j)^2 / (2 b^2))``, ``f_hat_i = sum_j Wf_ij D_ij`` and a diagonal
``g_hat = diag_i(sum_j Wg_ij D_ij)``. Weight laws (22)-(23):

``dWf_ij/dt = alpha_f k_deq m_i D_ij`` and ``dWg_ij/dt = alpha_g k_deq m_i D_ij (u_i + tau_ext_i - F_hat_i)``.

``g_mode`` (docs/corrections.md): ``"adapt"`` (the paper; drives g_hat through zero), ``"frozen"``
(no update of Wg) or ``"projected"`` (an update that takes g_hat_i out of [g_min, g_max] is
dropped for that joint).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ftpf.errors import ScenarioError

__all__ = ["IdentifierParams", "IdentifierData", "G_MODES"]

G_MODES = ("adapt", "frozen", "projected")


@dataclass(frozen=True)
class IdentifierParams:
    """Constants of the RBF nets.

    Attributes
    ----------
    nv : int
    centres : ndarray (N_c,)
        RBF centres c_j, rad (default [-1, 0, 1]).
    width : float
        b, rad (Table 1: 1.5).
    alpha_f, alpha_g : float
        Learning rates of (22) and (23) (Table 1: 0.48, 2.3).
    g_mode : str
        ``"adapt"``, ``"frozen"`` or ``"projected"``.
    g_min, g_max : float
        The band of g_hat_i for ``"projected"``.
    W0 : float
        Initial value of every weight (Table 1: 1).
    """

    nv: int
    centres: tuple = (-1.0, 0.0, 1.0)
    width: float = 1.5
    alpha_f: float = 0.48
    alpha_g: float = 2.3
    g_mode: str = "adapt"
    g_min: float = 0.5
    g_max: float = 10.0
    W0: float = 1.0

    def __post_init__(self):
        if self.g_mode not in G_MODES:
            raise ScenarioError(f"g_mode '{self.g_mode}'", where="identifier", hint=f"use one of {G_MODES}")
        c = np.asarray(self.centres, dtype=float)
        if c.ndim != 1 or c.size < 1 or not np.all(np.isfinite(c)):
            raise ScenarioError(f"centres {self.centres!r} must be a non-empty list of finite angles",
                                where="identifier", hint="e.g. [-1, 0, 1] rad")
        if not (self.width > 0 and np.isfinite(self.width)):
            raise ScenarioError(f"width {self.width} must be > 0", where="identifier", hint="rad")
        object.__setattr__(self, "centres", tuple(float(x) for x in c))
        object.__setattr__(self, "_c", c)

    def create_data(self) -> "IdentifierData":
        shape = (self.nv, len(self.centres))
        return IdentifierData(Wf=np.full(shape, self.W0), Wg=np.full(shape, self.W0))

    def activations(self, q: np.ndarray) -> np.ndarray:
        """D, shape (nv, N_c): D_ij = exp(-(q_i - c_j)^2 / (2 b^2))."""
        d = q[:, None] - self._c[None, :]
        return np.exp(-(d * d) / (2.0 * self.width**2))

    def estimates(self, data: "IdentifierData", D: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f_hat (nv,), diagonal of g_hat (nv,))."""
        return np.sum(data.Wf * D, axis=1), np.sum(data.Wg * D, axis=1)

    def update(self, data: "IdentifierData", D, m, k_deq, u, tau_ext, F_hat, *, dt: float) -> None:
        """Explicit-Euler step of (22)-(23)."""
        data.Wf = data.Wf + dt * self.alpha_f * (k_deq * m)[:, None] * D
        if self.g_mode == "frozen" or self.alpha_g == 0.0:
            return
        Wg = data.Wg + dt * self.alpha_g * (k_deq * m * (u + tau_ext - F_hat))[:, None] * D
        if self.g_mode == "projected":
            g_old, g_new = np.sum(data.Wg * D, axis=1), np.sum(Wg * D, axis=1)
            out = ((g_new < self.g_min) & (g_new < g_old)) | ((g_new > self.g_max) & (g_new > g_old))
            Wg[out] = data.Wg[out]
        data.Wg = Wg


@dataclass
class IdentifierData:
    """RBF weights Wf, Wg, each (nv, N_c)."""

    Wf: np.ndarray
    Wg: np.ndarray
