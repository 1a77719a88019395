"""The fault observer, eqs. (11)-(12), in numpy and Pinocchio, over the settings of
ftpf.control.observer.ObserverParams."""

from __future__ import annotations

import pinocchio as pin

from ftpf.model.dynamics import symmetric_from_upper


def update(p, s, model, pdata, q, v, u, tau_ext, *, dt, f_hat, g_hat) -> None:
    """Explicit-Euler step of (11)-(12) on the state s (x1, x2, F_hat)."""
    x1, x2, F = s.x1, s.x2, s.F_hat
    E2 = v - x2
    drive = u + tau_ext - F
    if p.model == "rigid":
        acc = pin.aba(model, pdata, x1, x2, drive)
        if p.gain == "inertia":
            dF = -p.gamma_F * (symmetric_from_upper(pin.crba(model, pdata, x1)) @ E2)
        else:
            dF = -p.alpha_F * (symmetric_from_upper(pin.computeMinverse(model, pdata, x1)) @ E2)
    else:
        acc = f_hat + g_hat * drive
        dF = -(p.gamma_F / g_hat if p.gain == "inertia" else p.alpha_F * g_hat) * E2
    dx1 = x2 + p.alpha1 * pin.difference(model, x1, q)
    s.x1 = pin.integrate(model, x1, dt * dx1)
    s.x2 = x2 + dt * (acc + p.alpha2 * E2)
    s.F_hat = F + dt * dF
