"""The compiled closed loop: constrained plant (KKT + Baumgarte, RK4 or semi-implicit Euler,
faults), the ADP controller law (40) with its observer, identifier and critic or the robust
baseline, and the digital loop, in one numba kernel. It mirrors ``ftpf.simulator``,
``ftpf.controllers``, ``ftpf.baselines`` and ``ftpf.closed_loop`` line by line (the Python path is the reference: ``tests/test_compiled.py``
checks that both give the same run); ``ftpf.compiled.backend`` packs a built scenario into
its arrays.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .chain import mass_and_bias, mass_matrix, point_kinematics
from .linalg import chol_solve, cholesky, dot, eigh_warm, mtv, mv, solve_lower

# constraint kinds
C_PAPER_A, C_PAPER_B, C_PAPER_B_LITERAL, C_PLANE, C_RADIAL_DISTANCE, C_RADIAL_SQUARED = range(6)
# fault kinds
F_CONST, F_RAMP, F_SINUSOID, F_INTERMITTENT, F_LOE = range(5)
# status of a run
OK, DIVERGED_TORQUE, DIVERGED_VELOCITY, NONFINITE_TORQUE, NONFINITE_VELOCITY, RANK_LOSS, \
    NONFINITE_ACCEL, NONFINITE_STATE, RADIAL_CENTRE = range(9)


# ---------------------------------------------------------------------------- constraint
@njit(cache=True)
def constraint(kind, cf, cP, ci, q, v, chain):
    """(phi, J (n,), Jdot v) of the scalar constraint ``kind``."""
    parent, Xp_R, Xp_p, axis, body, point_R, point_p = chain
    n = q.shape[0]
    J = np.zeros(n)
    if kind == C_PAPER_A:
        j = ci[1]
        l2, off = cf[1], cf[2]
        J[j] = -l2 * np.sin(q[j])
        return cf[0] + l2 * np.cos(q[j]) - off, J, -l2 * np.cos(q[j]) * v[j] ** 2
    if kind == C_PAPER_B or kind == C_PAPER_B_LITERAL:
        i, j = ci[0], ci[1]
        l1, l2, wall = cf[0], cf[1], cf[2]
        rel = kind == C_PAPER_B
        a = q[i]
        b = q[i] + q[j] if rel else q[j]
        J[i] = -l1 * np.sin(a) - (l2 * np.sin(b) if rel else 0.0)
        J[j] = -l2 * np.sin(b)
        da = v[i]
        db = v[i] + v[j] if rel else v[j]
        return l1 * np.cos(a) + l2 * np.cos(b) - wall, J, -l1 * np.cos(a) * da ** 2 - l2 * np.cos(b) * db ** 2
    pos, Jl, vel, acc = point_kinematics(q, v, parent, Xp_R, Xp_p, axis, body, point_R, point_p)
    if kind == C_PLANE:
        nrm = cf[:3]
        for c in range(n):
            J[c] = nrm[0] * Jl[0, c] + nrm[1] * Jl[1, c] + nrm[2] * Jl[2, c]
        return dot(nrm, pos) - cf[3], J, dot(nrm, acc)
    # radial: d = P (p - c), sphere (P = I) or cylinder (P = I - a a^T)
    centre, r = cf[:3], cf[3]
    d = mv(cP, pos - centre)
    dd = mv(cP, vel)
    Pa = mv(cP, acc)
    if kind == C_RADIAL_SQUARED:
        dP = mtv(cP, d)
        for c in range(n):
            J[c] = dP[0] * Jl[0, c] + dP[1] * Jl[1, c] + dP[2] * Jl[2, c]
        return 0.5 * (dot(d, d) - r * r), J, dot(d, Pa) + dot(dd, dd)
    dist = np.sqrt(dot(d, d))
    u = d / dist
    uP = mtv(cP, u)
    for c in range(n):
        J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
    return dist - r, J, dot(u, Pa) + (dot(dd, dd) - dot(u, dd) ** 2) / dist


# ---------------------------------------------------------------------------- faults
@njit(cache=True)
def fault_torque(t, u, fk, fj, ff):
    """F_a(t, u) (n,): rows of ff are (onset, end, p0, p1, p2, p3); end = inf never clears."""
    out = np.zeros(u.shape[0])
    for s in range(fk.shape[0]):
        onset, end = ff[s, 0], ff[s, 1]
        if not (onset <= t and t < end):
            continue
        j, k = fj[s], fk[s]
        if k == F_CONST:
            val = ff[s, 2]
        elif k == F_RAMP:
            val = ff[s, 2] * (t - onset)
            if ff[s, 3] >= 0.0:
                val = min(max(val, -ff[s, 3]), ff[s, 3])
        elif k == F_SINUSOID:
            val = ff[s, 2] * np.sin(ff[s, 3] * t + ff[s, 4]) + ff[s, 5]
        elif k == F_INTERMITTENT:
            period = ff[s, 3] + ff[s, 4]
            phase = np.mod(t - onset, period)
            val = ff[s, 2] if phase < ff[s, 3] else 0.0
        else:
            val = ff[s, 2] * u[j]
        out[j] += val
    return out


# ---------------------------------------------------------------------------- plant
@njit(cache=True)
def plant_terms(q, v, dyn, chain, ckind, cf, cP, ci, alpha, beta, rank_tol):
    """What the constrained dynamics at (q, v) needs whatever the torque: (L (Cholesky of M),
    h, M^-1 J^T, J M^-1 J^T, gamma, phi, J, status, smin)."""
    parent, Xp_R, Xp_p, axis, mass, com, inertia, gravity = dyn
    M, h = mass_and_bias(q, v, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia)
    phi, J, jdv = constraint(ckind, cf, cP, ci, q, v, chain)
    n = q.shape[0]
    JJ = Jv = 0.0
    for c in range(n):
        JJ += J[c] * J[c]
        Jv += J[c] * v[c]
    smin = np.sqrt(JJ)
    L = cholesky(M)
    MinvJ = chol_solve(L, J)
    JMJ = 0.0
    for c in range(n):
        JMJ += J[c] * MinvJ[c]
    status = OK
    if not np.isfinite(smin) or smin < rank_tol * max(1.0, smin):
        status = RANK_LOSS
    gamma = jdv + 2.0 * alpha * Jv + beta * beta * phi
    return L, h, MinvJ, JMJ, gamma, phi, J, status, smin


@njit(cache=True)
def plant_solve(terms, t, u, fk, fj, ff):
    """Constrained forward dynamics under the commanded torque u at time t (faults applied):
    (a, lam, phi, status, smin) from :func:`plant_terms`."""
    L, h, MinvJ, JMJ, gamma, phi, J, status, smin = terms
    if status != OK:
        return np.zeros_like(h), 0.0, phi, status, smin
    tau = u - fault_torque(t, u, fk, fj, ff)
    a = chol_solve(L, tau - h)
    Ja0 = 0.0
    for c in range(a.shape[0]):
        Ja0 += J[c] * a[c]
    lam = (-gamma - Ja0) / JMJ
    for c in range(a.shape[0]):
        a[c] += lam * MinvJ[c]
    if not np.isfinite(a.sum() + lam):
        return a, lam, phi, NONFINITE_ACCEL, smin
    return a, lam, phi, OK, smin


@njit(cache=True)
def plant_eval(t, q, v, u, dyn, chain, ckind, cf, cP, ci, fk, fj, ff, alpha, beta, rank_tol):
    """Constrained forward dynamics at (t, q, v) under u: (a, lam, phi, status, smin)."""
    return plant_solve(plant_terms(q, v, dyn, chain, ckind, cf, cP, ci, alpha, beta, rank_tol), t, u, fk, fj, ff)


# ---------------------------------------------------------------------------- ADP controller
@njit(cache=True)
def _P_of_W(W, n):
    P = np.zeros((n, n))
    r = 0
    for i in range(n):
        for j in range(i, n):
            if i == j:
                P[i, i] = 2.0 * W[r]
            else:
                P[i, j] = W[r]
                P[j, i] = W[r]
            r += 1
    return P


@njit(cache=True)
def _band(W, n, V0):
    w, _ = eigh_warm(_P_of_W(W, n), V0)
    return w[0], w[n - 1]


@njit(cache=True)
def _gershgorin(W, n):
    """Bounds (lo, hi) on the eigenvalues of P(W): every eigenvalue lies in [lo, hi]."""
    P = _P_of_W(W, n)
    lo, hi = np.inf, -np.inf
    for i in range(n):
        r = 0.0
        for j in range(n):
            if j != i:
                r += abs(P[i, j])
        lo = min(lo, P[i, i] - r)
        hi = max(hi, P[i, i] + r)
    return lo, hi


@njit(cache=True)
def _critic_update(W, Vc, m, u, F, Mdot, dt, Q, R, rho, alpha_K, band, p_min, p_max):
    """(35) with the band projection of ``ftpf.critic.update``; Vc (n, n) holds the last
    eigenvectors of P(W) to warm-start the next eigendecomposition."""
    n = m.shape[0]
    N = W.shape[0]
    h = np.empty(N)
    r = 0
    for i in range(n):
        for j in range(i, n):
            h[r] = m[j] * Mdot[i] + m[i] * Mdot[j]
            r += 1
    e = rho * dot(F, F) + Q * dot(m, m) + R * dot(u, u) + dot(W, h)
    dW = -alpha_K * e * h
    W_new = W + dt * dW
    if band:
        # Gershgorin discs strictly inside the band decide both tests of the Python path
        # without an eigendecomposition (the usual case); near the band, the exact test
        g_lo, g_hi = _gershgorin(W, n)
        n_lo, n_hi = _gershgorin(W_new, n)
        if g_lo > p_min and g_hi < p_max and n_lo >= p_min and n_hi <= p_max:
            W[:] = W_new
            return
        w, V = eigh_warm(_P_of_W(W, n), Vc)
        Vc[:, :] = V
        dP = _P_of_W(dW, n)
        lo, hi = V[:, 0], V[:, n - 1]
        if (w[0] <= p_min and dot(lo, mv(dP, lo)) < 0.0) or (w[n - 1] >= p_max and dot(hi, mv(dP, hi)) > 0.0):
            dW[:] = 0.0
    W_new = W + dt * dW
    if band:
        lo0, hi0 = w[0], w[n - 1]
        lo1, hi1 = _band(W_new, n, Vc)
        if (lo1 < p_min and lo1 < lo0) or (hi1 > p_max and hi1 > hi0):
            return
    W[:] = W_new


@njit(cache=True)
def adp_step(st, q, v, f_c, q_d, v_d, a_d, f_d, dt, cdyn, chain, ckind, cf, cP, ci, kd, ke, kt, centres,
             fp, ip):
    """One tick of ``ftpf.controllers.ADPController.step`` on the state ``st`` = (I, x1, x2,
    F_hat, Wf, Wg, W, Vc), updated in place; returns u.

    fp = (R, Q, rho, alpha_K, p_min, p_max, alpha1, alpha2, alpha_F, gamma_F, width, alpha_f,
    alpha_g, g_min, g_max, m_ref); ip = (scalar force integral, physical contact sign,
    inertia observer gain, rigid observer model, g mode (0 adapt, 1 frozen, 2 projected),
    critic band, fault feedforward, inertia gain scaling)."""
    I, x1, x2, F_hat, Wf, Wg, W, Vc = st
    parent, Xp_R, Xp_p, axis, mass, com, inertia, gravity = cdyn
    R, Q, rho, alpha_K, p_min, p_max = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    alpha1, alpha2, alpha_F, gamma_F, width = fp[6], fp[7], fp[8], fp[9], fp[10]
    alpha_f, alpha_g, g_min, g_max, m_ref = fp[11], fp[12], fp[13], fp[14], fp[15]
    scalar, physical, obs_inertia, rigid, g_mode, band, ff, scaling = \
        ip[0], ip[1], ip[2], ip[3], ip[4], ip[5], ip[6], ip[7]
    n = q.shape[0]
    e = q - q_d
    de = v - v_d
    _, J, _ = constraint(ckind, cf, cP, ci, q, v, chain)
    f_seen = f_c if physical else -f_c
    Nc = centres.shape[0]
    D = np.empty((n, Nc))
    for i in range(n):
        for j in range(Nc):
            D[i, j] = np.exp(-((q[i] - centres[j]) ** 2) / (2.0 * width * width))
    f_hat = np.sum(Wf * D, axis=1)
    g_hat = np.sum(Wg * D, axis=1)
    m_motion = kd * de + ke * e
    if scalar:
        m_force = kt * (J * I[0])
    else:
        m_force = kt * I
    tau_ext = -(J * f_c[0])
    e_tau = J * (f_seen[0] - f_d[0])
    v_motion = -kd * a_d + ke * de
    v_force = kt * e_tau
    if scalar:  # k_tau Jdot^T I by the same central difference as the Python path
        hh = 1e-6
        _, Jp, _ = constraint(ckind, cf, cP, ci, q + hh * v, v, chain)
        _, Jm, _ = constraint(ckind, cf, cP, ci, q - hh * v, v, chain)
        v_force = v_force + kt * ((Jp - Jm) / (2.0 * hh) * I[0])
    gain = -kd / (2.0 * R)
    P = _P_of_W(W, n)
    if scaling:
        L = cholesky(mass_matrix(q, parent, Xp_R, Xp_p, axis, mass, com, inertia) / m_ref)
        m_z = mtv(L, m_motion) + solve_lower(L, m_force)
        ext_z = solve_lower(L, tau_ext)
        F_z = solve_lower(L, F_hat)
        v_z = mtv(L, v_motion) + solve_lower(L, v_force)
        u_z = gain * g_hat * mv(P, m_z)
        u = mv(L, u_z)
        if ff:
            u = u + F_hat
            u_z = u_z + F_z
    else:
        m_z = m_motion + m_force
        ext_z = tau_ext
        F_z = F_hat.copy()
        v_z = v_motion + v_force
        u = gain * g_hat * mv(P, m_z)
        if ff:
            u = u + F_hat
        u_z = u
    Mdot = kd * (f_hat + g_hat * (u_z + ext_z) - g_hat * F_z) + v_z
    _critic_update(W, Vc, m_z, u_z, F_z, Mdot, dt, Q, R, rho, alpha_K, band, p_min, p_max)
    # identifier (22)-(23)
    km = kd * m_z
    Wf_new = Wf + dt * alpha_f * np.expand_dims(km, 1) * D
    if not (g_mode == 1 or alpha_g == 0.0):
        Wg_new = Wg + dt * alpha_g * np.expand_dims(km * (u_z + ext_z - F_z), 1) * D
        if g_mode == 2:
            g_old = np.sum(Wg * D, axis=1)
            g_new = np.sum(Wg_new * D, axis=1)
            for i in range(n):
                if (g_new[i] < g_min and g_new[i] < g_old[i]) or (g_new[i] > g_max and g_new[i] > g_old[i]):
                    Wg_new[i, :] = Wg[i, :]
        Wg[:, :] = Wg_new
    Wf[:, :] = Wf_new
    # observer (11)-(12)
    E2 = v - x2
    drive = u + tau_ext - F_hat
    if rigid:
        Mo, ho = mass_and_bias(x1, x2, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia)
        Lo = cholesky(Mo)
        acc = chol_solve(Lo, drive - ho)
        dF = -gamma_F * mv(Mo, E2) if obs_inertia else -alpha_F * chol_solve(Lo, E2)
    else:
        acc = f_hat + g_hat * drive
        dF = -(gamma_F / g_hat) * E2 if obs_inertia else -(alpha_F * g_hat) * E2
    dx1 = x2 + alpha1 * (q - x1)
    x1 += dt * dx1
    x2 += dt * (acc + alpha2 * E2)
    F_hat += dt * dF
    # force integral
    if scalar:
        I[0] += dt * (f_seen[0] - f_d[0])
    else:
        I += dt * (J * (f_seen[0] - f_d[0]))
    return u


@njit(cache=True)
def baseline_step(st, q, v, f_c, q_d, v_d, a_d, f_d, dt, cdyn, chain, ckind, cf, cP, ci, fp, ip):
    """One tick of ``ftpf.baselines.RobustHybridController.step``; st[0] is the force integral.
    fp = (Lambda, K_s, k_r, phi, k_i, m_ref); ip[7] = inertia gain scaling."""
    parent, Xp_R, Xp_p, axis, mass, com, inertia, gravity = cdyn
    Lam_s, K_s, k_r, phi_b, k_i, m_ref = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    I = st[0]
    n = q.shape[0]
    e = q - q_d
    de = v - v_d
    s_ = de + Lam_s * e
    M, h = mass_and_bias(q, v, gravity, parent, Xp_R, Xp_p, axis, mass, com, inertia)
    feedback = np.empty(n)
    for c in range(n):
        feedback[c] = K_s * s_[c] + k_r * min(max(s_[c] / phi_b, -1.0), 1.0)
    if ip[7]:
        feedback = mv(M, feedback) / m_ref
    tau_m = mv(M, a_d - Lam_s * de) + h - feedback
    _, J, jdv = constraint(ckind, cf, cP, ci, q, v, chain)
    L = cholesky(M)
    MinvJ = chol_solve(L, J)
    Lam = 1.0 / dot(J, MinvJ)
    Pc_tau = tau_m - J * (Lam * dot(MinvJ, tau_m))
    f_u = f_d[0] + Lam * (dot(MinvJ, h) - jdv) + k_i * I[0]
    I[0] += dt * (f_d[0] - f_c[0])
    return Pc_tau + J * f_u


@njit(cache=True)
def controller_step(st, q, v, f_c, q_d, v_d, a_d, f_d, dt, cdyn, chain, ckind, cf, cP, ci, kd, ke, kt, centres,
                    fp, ip):
    """The ADP law (ip[8] = 0) or the baseline (ip[8] = 1)."""
    if ip[8] == 1:
        return baseline_step(st, q, v, f_c, q_d, v_d, a_d, f_d, dt, cdyn, chain, ckind, cf, cP, ci, fp, ip)
    return adp_step(st, q, v, f_c, q_d, v_d, a_d, f_d, dt, cdyn, chain, ckind, cf, cP, ci, kd, ke, kt, centres,
                    fp, ip)


# ---------------------------------------------------------------------------- the loop
@njit(cache=True)
def run(i0, i1, n_ticks, Tc, substeps, euler, x, dyn, cdyn, chain, ckind, cf, cP, ci, fk, fj, ff,
        alpha, beta, rank_tol, ref_q, ref_v, ref_a, ref_f, noise, st, kd, ke, kt, centres, fp, ip,
        max_torque, max_velocity, log_q, log_v, log_tau, log_fc, log_fault, log_Fh, log_W, log_phi):
    """Ticks i0 .. i1 - 1 of the digital loop of ``ftpf.closed_loop.simulate``, from the plant
    record x = (q, v, f_c, phi, t_plant) (updated in place, so that the loop runs in chunks; the
    plant's time is accumulated step by step as the Python simulator does); fills the
    logs and returns (next tick, status, t of the failure, a value for the message). The run
    is over when the next tick exceeds n_ticks or the status is not OK."""
    n = dyn[0].shape[0]
    q, v = x[:n].copy(), x[n:2 * n].copy()
    f_c = np.array([x[2 * n]])
    phi = x[2 * n + 1]
    tp = x[2 * n + 2]
    h = Tc / substeps
    have_terms = False
    terms = plant_terms(q, v, dyn, chain, ckind, cf, cP, ci, alpha, beta, rank_tol)
    for i in range(i0, i1):
        t = i * Tc
        q_m, v_m, f_m = q, v, f_c
        if noise.shape[0] > 0:
            q_m = q + noise[i, :n]
            v_m = v + noise[i, n:2 * n]
            f_m = f_c + noise[i, 2 * n:]
        u = controller_step(st, q_m, v_m, f_m, ref_q[i], ref_v[i], ref_a[i], ref_f[i], Tc, cdyn, chain, ckind,
                            cf, cP, ci, kd, ke, kt, centres, fp, ip)
        log_q[i], log_v[i], log_fc[i, 0], log_phi[i, 0] = q, v, f_c[0], phi
        log_fault[i] = fault_torque(t, u, fk, fj, ff)
        log_tau[i] = u
        log_Fh[i] = st[3]
        log_W[i] = st[6]
        if not np.all(np.isfinite(u)):
            return i + 1, NONFINITE_TORQUE, t, 0.0
        if not np.all(np.isfinite(v)):
            return i + 1, NONFINITE_VELOCITY, t, 0.0
        umax = np.max(np.abs(u))
        if umax > max_torque:
            return i + 1, DIVERGED_TORQUE, t, umax
        vmax = np.max(np.abs(v))
        if vmax > max_velocity:
            return i + 1, DIVERGED_VELOCITY, t, vmax
        if i == n_ticks:
            return i + 1, OK, t, 0.0
        for _s in range(substeps):
            ts = tp
            if not have_terms:  # the record's terms at (q, v) serve the first stage too
                terms = plant_terms(q, v, dyn, chain, ckind, cf, cP, ci, alpha, beta, rank_tol)
            have_terms = False
            a1, _, _, s1, sm = plant_solve(terms, ts, u, fk, fj, ff)
            if s1 != OK:
                return i + 1, s1, ts, sm
            if euler:
                v_new = v + h * a1
                q_new = q + h * v_new
            else:
                v2 = v + 0.5 * h * a1
                a2, _, _, s2, sm = plant_eval(ts + 0.5 * h, q + 0.5 * h * v, v2, u, dyn, chain, ckind, cf, cP,
                                              ci, fk, fj, ff, alpha, beta, rank_tol)
                if s2 != OK:
                    return i + 1, s2, ts + 0.5 * h, sm
                v3 = v + 0.5 * h * a2
                a3, _, _, s3, sm = plant_eval(ts + 0.5 * h, q + 0.5 * h * v2, v3, u, dyn, chain, ckind, cf, cP,
                                              ci, fk, fj, ff, alpha, beta, rank_tol)
                if s3 != OK:
                    return i + 1, s3, ts + 0.5 * h, sm
                v4 = v + h * a3
                a4, _, _, s4, sm = plant_eval(ts + h, q + h * v3, v4, u, dyn, chain, ckind, cf, cP, ci, fk, fj,
                                              ff, alpha, beta, rank_tol)
                if s4 != OK:
                    return i + 1, s4, ts + h, sm
                q_new = q + (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4)
                v_new = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            if not np.isfinite(q_new.sum() + v_new.sum()):
                return i + 1, NONFINITE_STATE, ts + h, 0.0
            q, v = q_new, v_new
            tp = ts + h
            terms = plant_terms(q, v, dyn, chain, ckind, cf, cP, ci, alpha, beta, rank_tol)
            have_terms = True
            _, lam, phi, s5, sm = plant_solve(terms, tp, u, fk, fj, ff)
            if s5 != OK:
                return i + 1, s5, ts + h, sm
            f_c[0] = -lam
        x[:n], x[n:2 * n], x[2 * n], x[2 * n + 1], x[2 * n + 2] = q, v, f_c[0], phi, tp
    return i1, OK, (i1 - 1) * Tc, 0.0


@njit(cache=True)
def time_controller(n, st, q, v, f_c, ref_q, ref_v, ref_a, ref_f, Tc, cdyn, chain, ckind, cf, cP, ci, kd, ke, kt,
                    centres, fp, ip):
    """Run :func:`controller_step` on n recorded measurements (for the benchmark)."""
    s = 0.0
    for i in range(n):
        u = controller_step(st, q[i], v[i], f_c[i], ref_q[i], ref_v[i], ref_a[i], ref_f[i], Tc, cdyn, chain,
                            ckind, cf, cP, ci, kd, ke, kt, centres, fp, ip)
        s += u[0]
    return s
