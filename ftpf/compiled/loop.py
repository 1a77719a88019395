"""The compiled closed loop: constrained plant (KKT + Baumgarte, RK4 or semi-implicit Euler,
faults), the ADP controller law (40) with its observer, identifier and critic or the robust
baseline, and the digital loop, in one numba kernel. It mirrors ``ftpf.simulator``,
``ftpf.controllers``, ``ftpf.baselines`` and ``ftpf.closed_loop`` line by line (the Python
path is the reference: ``tests/test_compiled.py`` checks that both give the same run);
``ftpf.compiled.backend`` packs a built scenario into its arrays.

Nothing here allocates per tick: every kernel writes into work arrays (``..._data``) that
:func:`run` allocates once per call, as Pinocchio's Model/Data split does (at these sizes an
allocation costs as much as the arithmetic it serves).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .jit import kernel

from .chain import chain_data, dynamics, forward_kinematics, tool_point
from .linalg import chol_solve_to, cholesky_to, dot, eigh_to, mtv_to, mv_to, solve_lower_to

# constraint kinds
C_PAPER_A, C_PAPER_B, C_PAPER_B_LITERAL, C_PLANE, C_RADIAL_DISTANCE, C_RADIAL_SQUARED = range(6)
# fault kinds
F_CONST, F_RAMP, F_SINUSOID, F_INTERMITTENT, F_LOE = range(5)
# status of a run
OK, DIVERGED_TORQUE, DIVERGED_VELOCITY, NONFINITE_TORQUE, NONFINITE_VELOCITY, RANK_LOSS, \
    NONFINITE_ACCEL, NONFINITE_STATE, RADIAL_CENTRE = range(9)


# ---------------------------------------------------------------------------- constraint
@kernel
def constraint(kind, cf, cP, ci, q, v, model, cd, J, need_fk):
    """(phi, Jdot v) of the scalar constraint ``kind`` at (q, v), its Jacobian row into J (n,).
    The point kinds read the tool point of ``model`` from the chain data ``cd``, whose
    kinematics must be at q unless ``need_fk`` (then they are computed here)."""
    n = q.shape[0]
    if kind == C_PAPER_A:
        J[:] = 0.0
        j = ci[1]
        l2, off = cf[1], cf[2]
        J[j] = -l2 * np.sin(q[j])
        return cf[0] + l2 * np.cos(q[j]) - off, -l2 * np.cos(q[j]) * v[j] ** 2
    if kind == C_PAPER_B or kind == C_PAPER_B_LITERAL:
        J[:] = 0.0
        i, j = ci[0], ci[1]
        l1, l2, wall = cf[0], cf[1], cf[2]
        rel = kind == C_PAPER_B
        a = q[i]
        b = q[i] + q[j] if rel else q[j]
        J[i] = -l1 * np.sin(a) - (l2 * np.sin(b) if rel else 0.0)
        J[j] = -l2 * np.sin(b)
        da = v[i]
        db = v[i] + v[j] if rel else v[j]
        return l1 * np.cos(a) + l2 * np.cos(b) - wall, -l1 * np.cos(a) * da ** 2 - l2 * np.cos(b) * db ** 2
    if need_fk:
        forward_kinematics(q, model, cd)
    tool_point(v, model, cd)
    Jl, pos, vel, acc = cd[16], cd[17][0], cd[17][1], cd[17][2]
    if kind == C_PLANE:
        for c in range(n):
            J[c] = cf[0] * Jl[0, c] + cf[1] * Jl[1, c] + cf[2] * Jl[2, c]
        return (cf[0] * pos[0] + cf[1] * pos[1] + cf[2] * pos[2]) - cf[3], \
            cf[0] * acc[0] + cf[1] * acc[1] + cf[2] * acc[2]
    # radial: d = P (p - c), sphere (P = I) or cylinder (P = I - a a^T)
    s3 = cd[18]
    d, dd, Pa, un, uP = s3[0], s3[1], s3[2], s3[3], s3[4]
    r = cf[3]
    for k in range(3):
        sd = sv = sa = 0.0
        for m in range(3):
            sd += cP[k, m] * (pos[m] - cf[m])
            sv += cP[k, m] * vel[m]
            sa += cP[k, m] * acc[m]
        d[k], dd[k], Pa[k] = sd, sv, sa
    if kind == C_RADIAL_SQUARED:
        mtv_to(cP, d, uP)
        for c in range(n):
            J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
        return 0.5 * (dot(d, d) - r * r), dot(d, Pa) + dot(dd, dd)
    dist = np.sqrt(dot(d, d))
    for k in range(3):
        un[k] = d[k] / dist
    mtv_to(cP, un, uP)
    for c in range(n):
        J[c] = uP[0] * Jl[0, c] + uP[1] * Jl[1, c] + uP[2] * Jl[2, c]
    return dist - r, dot(un, Pa) + (dot(dd, dd) - dot(un, dd) ** 2) / dist


# ---------------------------------------------------------------------------- faults
@kernel
def fault_torque(t, u, fk, fj, ff, out):
    """F_a(t, u) into out (n,): rows of ff are (onset, end, p0, p1, p2, p3); end = inf never
    clears."""
    out[:] = 0.0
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


# ---------------------------------------------------------------------------- plant
@njit(cache=True)
def plant_data(n):
    """Work arrays of the plant: (chain data, L (Cholesky of M), M^-1 J^T, J, work (2, n):
    torque and fault, zero (n,))."""
    return chain_data(n), np.zeros((n, n)), np.zeros(n), np.zeros(n), np.zeros((2, n)), np.zeros(n)


@kernel
def plant_terms(q, v, model, pd, ckind, cf, cP, ci, alpha, beta, rank_tol):
    """What the constrained dynamics at (q, v) needs whatever the torque: L, h, M^-1 J^T and J
    into ``pd``; returns (J M^-1 J^T, gamma, phi, status, smin)."""
    cd, L, MinvJ, J, _, zero = pd
    dynamics(q, v, zero, model, cd, True)
    phi, jdv = constraint(ckind, cf, cP, ci, q, v, model, cd, J, False)
    n = q.shape[0]
    JJ = Jv = 0.0
    for c in range(n):
        JJ += J[c] * J[c]
        Jv += J[c] * v[c]
    smin = np.sqrt(JJ)
    cholesky_to(cd[14], L)
    chol_solve_to(L, J, MinvJ)
    JMJ = 0.0
    for c in range(n):
        JMJ += J[c] * MinvJ[c]
    status = OK
    if not np.isfinite(smin) or smin < rank_tol * max(1.0, smin):
        status = RANK_LOSS
    gamma = jdv + 2.0 * alpha * Jv + beta * beta * phi
    return JMJ, gamma, phi, status, smin


@kernel
def plant_solve(pd, terms, t, u, fk, fj, ff, a):
    """Constrained forward dynamics under the commanded torque u at time t (faults applied),
    from :func:`plant_terms`: the acceleration into a; returns (lam, status)."""
    cd, L, MinvJ, J, work, _ = pd
    JMJ, gamma, phi, status, smin = terms
    n = a.shape[0]
    if status != OK:
        a[:] = 0.0
        return 0.0, status
    h, tau, Fa = cd[15], work[0], work[1]
    fault_torque(t, u, fk, fj, ff, Fa)
    for c in range(n):
        tau[c] = (u[c] - Fa[c]) - h[c]
    chol_solve_to(L, tau, a)
    Ja0 = 0.0
    for c in range(n):
        Ja0 += J[c] * a[c]
    lam = (-gamma - Ja0) / JMJ
    total = lam
    for c in range(n):
        a[c] += lam * MinvJ[c]
        total += a[c]
    if not np.isfinite(total):
        return lam, NONFINITE_ACCEL
    return lam, OK


# ---------------------------------------------------------------------------- ADP controller
_ZERO = 26  # the row of controller_data's vec that stays zero


@njit(cache=True)
def controller_data(n, N, Nc):
    """Work arrays of a controller: (chain data, vec (27, n), mat (7, n, n), crit (3, N),
    rbf (2, n, Nc), w (2, n)). The rows are named where they are used; vec[_ZERO] stays 0."""
    return (chain_data(n), np.zeros((_ZERO + 1, n)), np.zeros((7, n, n)), np.zeros((3, N)), np.zeros((2, n, Nc)),
            np.zeros((2, n)))


@kernel
def _P_of_W(W, n, P):
    r = 0
    for i in range(n):
        for j in range(i, n):
            if i == j:
                P[i, i] = 2.0 * W[r]
            else:
                P[i, j] = W[r]
                P[j, i] = W[r]
            r += 1


@kernel
def _copy(src, dst):
    for i in range(src.shape[0]):
        dst[i] = src[i]


@kernel
def _gershgorin(P):
    """Bounds (lo, hi) on the eigenvalues of the symmetric P: every eigenvalue lies in [lo, hi]."""
    n = P.shape[0]
    lo, hi = np.inf, -np.inf
    for i in range(n):
        r = 0.0
        for j in range(n):
            if j != i:
                r += abs(P[i, j])
        lo = min(lo, P[i, i] - r)
        hi = max(hi, P[i, i] + r)
    return lo, hi


@kernel
def _critic_update(W, Vc, P, m, u, F, Mdot, dt, Q, R, rho, alpha_K, band, p_min, p_max, crit, mat, wv):
    """(35) with the band projection of ``ftpf.critic.update``, in place on W. P is P(W); Vc
    (n, n) holds the last eigenvectors of P(W) to warm-start the next eigendecomposition."""
    n = m.shape[0]
    N = W.shape[0]
    h, dW, W_new = crit[0], crit[1], crit[2]
    P_new, V2, dP, ea, eb = mat[2], mat[3], mat[4], mat[5], mat[6]
    w, w2 = wv[0], wv[1]
    r = 0
    for i in range(n):
        for j in range(i, n):
            h[r] = m[j] * Mdot[i] + m[i] * Mdot[j]
            r += 1
    e = rho * dot(F, F) + Q * dot(m, m) + R * dot(u, u) + dot(W, h)
    for r in range(N):
        dW[r] = -alpha_K * e * h[r]
        W_new[r] = W[r] + dt * dW[r]
    if not band:
        _copy(W_new, W)
        return
    # Gershgorin discs strictly inside the band decide both tests of the Python path without
    # an eigendecomposition (the usual case); near the band, the exact test
    g_lo, g_hi = _gershgorin(P)
    _P_of_W(W_new, n, P_new)
    n_lo, n_hi = _gershgorin(P_new)
    if g_lo > p_min and g_hi < p_max and n_lo >= p_min and n_hi <= p_max:
        _copy(W_new, W)
        return
    eigh_to(P, Vc, w, ea, eb)
    _P_of_W(dW, n, dP)
    qlo = qhi = 0.0  # lo^T dP lo and hi^T dP hi, summed as the Python path does
    for i in range(n):
        slo = shi = 0.0
        for j in range(n):
            slo += dP[i, j] * Vc[j, 0]
            shi += dP[i, j] * Vc[j, n - 1]
        qlo += Vc[i, 0] * slo
        qhi += Vc[i, n - 1] * shi
    if (w[0] <= p_min and qlo < 0.0) or (w[n - 1] >= p_max and qhi > 0.0):
        return  # dW = 0: W stays
    if n_lo > p_min and n_hi < p_max:
        _copy(W_new, W)  # the new band is inside: the second test cannot fail
        return
    for i in range(n):
        for j in range(n):
            V2[i, j] = Vc[i, j]
    eigh_to(P_new, V2, w2, ea, eb)
    if (w2[0] < p_min and w2[0] < w[0]) or (w2[n - 1] > p_max and w2[n - 1] > w[n - 1]):
        return
    _copy(W_new, W)


@kernel
def adp_step(st, cw, u, q, v, f_c, q_d, v_d, a_d, f_d, dt, cmodel, ckind, cf, cP, ci, kd, ke, kt, centres,
             fp, ip):
    """One tick of ``ftpf.controllers.ADPController.step`` on the state ``st`` = (I, x1, x2,
    F_hat, Wf, Wg, W, Vc), updated in place, with the work arrays cw
    (:func:`controller_data`); the torque into u.

    fp = (R, Q, rho, alpha_K, p_min, p_max, alpha1, alpha2, alpha_F, gamma_F, width, alpha_f,
    alpha_g, g_min, g_max, m_ref); ip = (scalar force integral, physical contact sign,
    inertia observer gain, rigid observer model, g mode (0 adapt, 1 frozen, 2 projected),
    critic band, fault feedforward, inertia gain scaling)."""
    I, x1, x2, F_hat, Wf, Wg, W, Vc = st
    cd, vec, mat, crit, rbf, wv = cw
    R, Q, rho, alpha_K, p_min, p_max = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    alpha1, alpha2, alpha_F, gamma_F, width = fp[6], fp[7], fp[8], fp[9], fp[10]
    alpha_f, alpha_g, g_min, g_max, m_ref = fp[11], fp[12], fp[13], fp[14], fp[15]
    scalar, physical, obs_inertia, rigid, g_mode, band, ff, scaling = \
        ip[0], ip[1], ip[2], ip[3], ip[4], ip[5], ip[6], ip[7]
    n = q.shape[0]
    Nc = centres.shape[0]
    e, de, J, f_hat, g_hat, m_motion, m_force, tau_ext, e_tau = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], \
        vec[6], vec[7], vec[8]
    v_motion, v_force, Jp, Jm, m_z, ext_z, F_z, v_z, u_z = vec[9], vec[10], vec[11], vec[12], vec[13], vec[14], \
        vec[15], vec[16], vec[17]
    Mdot, km, E2, drive, acc, dF, qs, t1, zero = vec[18], vec[19], vec[20], vec[21], vec[22], vec[23], vec[24], \
        vec[25], vec[_ZERO]
    P, L = mat[0], mat[1]
    D, Wg_new = rbf[0], rbf[1]
    for c in range(n):
        e[c] = q[c] - q_d[c]
        de[c] = v[c] - v_d[c]
    if scaling:  # L L^T = M(q) / m_ref; the kinematics at q stay in cd for the constraint
        dynamics(q, zero, zero, cmodel, cd, False)
        M = cd[14]
        Ms = mat[2]
        for i in range(n):
            for j in range(n):
                Ms[i, j] = M[i, j] / m_ref
        cholesky_to(Ms, L)
    constraint(ckind, cf, cP, ci, q, v, cmodel, cd, J, not scaling)
    f_seen = f_c[0] if physical else -f_c[0]
    for i in range(n):
        sf = sg = 0.0
        for j in range(Nc):
            D[i, j] = np.exp(-((q[i] - centres[j]) ** 2) / (2.0 * width * width))
            sf += Wf[i, j] * D[i, j]
            sg += Wg[i, j] * D[i, j]
        f_hat[i], g_hat[i] = sf, sg
    for c in range(n):
        m_motion[c] = kd[c] * de[c] + ke[c] * e[c]
        m_force[c] = kt[c] * (J[c] * I[0]) if scalar else kt[c] * I[c]
        tau_ext[c] = -(J[c] * f_c[0])
        e_tau[c] = J[c] * (f_seen - f_d[0])
        v_motion[c] = -kd[c] * a_d[c] + ke[c] * de[c]
        v_force[c] = kt[c] * e_tau[c]
    if scalar:  # k_tau Jdot^T I by the same central difference as the Python path
        hh = 1e-6
        for c in range(n):
            qs[c] = q[c] + hh * v[c]
        constraint(ckind, cf, cP, ci, qs, v, cmodel, cd, Jp, True)
        for c in range(n):
            qs[c] = q[c] - hh * v[c]
        constraint(ckind, cf, cP, ci, qs, v, cmodel, cd, Jm, True)
        for c in range(n):
            v_force[c] = v_force[c] + kt[c] * ((Jp[c] - Jm[c]) / (2.0 * hh) * I[0])
    _P_of_W(W, n, P)
    if scaling:
        mtv_to(L, m_motion, m_z)
        solve_lower_to(L, m_force, t1)
        for c in range(n):
            m_z[c] += t1[c]
        solve_lower_to(L, tau_ext, ext_z)
        solve_lower_to(L, F_hat, F_z)
        mtv_to(L, v_motion, v_z)
        solve_lower_to(L, v_force, t1)
        for c in range(n):
            v_z[c] += t1[c]
        mv_to(P, m_z, t1)
        for c in range(n):
            u_z[c] = -kd[c] / (2.0 * R) * g_hat[c] * t1[c]
        mv_to(L, u_z, u)
        if ff:
            for c in range(n):
                u[c] = u[c] + F_hat[c]
                u_z[c] = u_z[c] + F_z[c]
    else:
        for c in range(n):
            m_z[c] = m_motion[c] + m_force[c]
            ext_z[c] = tau_ext[c]
            F_z[c] = F_hat[c]
            v_z[c] = v_motion[c] + v_force[c]
        mv_to(P, m_z, t1)
        for c in range(n):
            u[c] = -kd[c] / (2.0 * R) * g_hat[c] * t1[c]
            if ff:
                u[c] = u[c] + F_hat[c]
            u_z[c] = u[c]
    for c in range(n):
        Mdot[c] = kd[c] * (f_hat[c] + g_hat[c] * (u_z[c] + ext_z[c]) - g_hat[c] * F_z[c]) + v_z[c]
    _critic_update(W, Vc, P, m_z, u_z, F_z, Mdot, dt, Q, R, rho, alpha_K, band, p_min, p_max, crit, mat, wv)
    # identifier (22)-(23)
    for c in range(n):
        km[c] = kd[c] * m_z[c]
    if not (g_mode == 1 or alpha_g == 0.0):
        for i in range(n):
            x = km[i] * (u_z[i] + ext_z[i] - F_z[i])
            so = sn = 0.0
            for j in range(Nc):
                Wg_new[i, j] = Wg[i, j] + dt * alpha_g * x * D[i, j]
                so += Wg[i, j] * D[i, j]
                sn += Wg_new[i, j] * D[i, j]
            keep = g_mode == 2 and ((sn < g_min and sn < so) or (sn > g_max and sn > so))
            if not keep:
                for j in range(Nc):
                    Wg[i, j] = Wg_new[i, j]
    for i in range(n):
        for j in range(Nc):
            Wf[i, j] = Wf[i, j] + dt * alpha_f * km[i] * D[i, j]
    # observer (11)-(12)
    for c in range(n):
        E2[c] = v[c] - x2[c]
        drive[c] = u[c] + tau_ext[c] - F_hat[c]
    if rigid:
        dynamics(x1, x2, zero, cmodel, cd, True)
        Mo, ho, Lo = cd[14], cd[15], mat[1]
        cholesky_to(Mo, Lo)
        for c in range(n):
            t1[c] = drive[c] - ho[c]
        chol_solve_to(Lo, t1, acc)
        if obs_inertia:
            mv_to(Mo, E2, dF)
            for c in range(n):
                dF[c] = -gamma_F * dF[c]
        else:
            chol_solve_to(Lo, E2, dF)
            for c in range(n):
                dF[c] = -alpha_F * dF[c]
    else:
        for c in range(n):
            acc[c] = f_hat[c] + g_hat[c] * drive[c]
            dF[c] = -(gamma_F / g_hat[c]) * E2[c] if obs_inertia else -(alpha_F * g_hat[c]) * E2[c]
    for c in range(n):
        dx1 = x2[c] + alpha1 * (q[c] - x1[c])
        x1[c] += dt * dx1
        x2[c] += dt * (acc[c] + alpha2 * E2[c])
        F_hat[c] += dt * dF[c]
    # force integral
    if scalar:
        I[0] += dt * (f_seen - f_d[0])
    else:
        for c in range(n):
            I[c] += dt * (J[c] * (f_seen - f_d[0]))


@kernel
def baseline_step(st, cw, u, q, v, f_c, q_d, v_d, a_d, f_d, dt, cmodel, ckind, cf, cP, ci, fp, ip):
    """One tick of ``ftpf.baselines.RobustHybridController.step``; st[0] is the force integral;
    the torque into u. fp = (Lambda, K_s, k_r, phi, k_i, m_ref); ip[7] = inertia gain scaling."""
    cd, vec, mat = cw[0], cw[1], cw[2]
    Lam_s, K_s, k_r, phi_b, k_i, m_ref = fp[0], fp[1], fp[2], fp[3], fp[4], fp[5]
    I = st[0]
    n = q.shape[0]
    s_, feedback, J, MinvJ, t1, tau_m, zero = vec[0], vec[1], vec[2], vec[3], vec[4], vec[5], vec[_ZERO]
    L = mat[1]
    dynamics(q, v, zero, cmodel, cd, True)
    M, h = cd[14], cd[15]
    for c in range(n):
        s_[c] = (v[c] - v_d[c]) + Lam_s * (q[c] - q_d[c])
        feedback[c] = K_s * s_[c] + k_r * min(max(s_[c] / phi_b, -1.0), 1.0)
    if ip[7]:
        mv_to(M, feedback, t1)
        for c in range(n):
            feedback[c] = t1[c] / m_ref
    for c in range(n):
        t1[c] = a_d[c] - Lam_s * (v[c] - v_d[c])
    mv_to(M, t1, tau_m)
    for c in range(n):
        tau_m[c] = tau_m[c] + h[c] - feedback[c]
    _, jdv = constraint(ckind, cf, cP, ci, q, v, cmodel, cd, J, False)
    cholesky_to(M, L)
    chol_solve_to(L, J, MinvJ)
    Lam = 1.0 / dot(J, MinvJ)
    proj = Lam * dot(MinvJ, tau_m)
    f_u = f_d[0] + Lam * (dot(MinvJ, h) - jdv) + k_i * I[0]
    I[0] += dt * (f_d[0] - f_c[0])
    for c in range(n):
        u[c] = (tau_m[c] - J[c] * proj) + J[c] * f_u


@kernel
def controller_step(st, cw, u, q, v, f_c, q_d, v_d, a_d, f_d, dt, cmodel, ckind, cf, cP, ci, kd, ke, kt,
                    centres, fp, ip):
    """The ADP law (ip[8] = 0) or the baseline (ip[8] = 1), the torque into u."""
    if ip[8] == 1:
        baseline_step(st, cw, u, q, v, f_c, q_d, v_d, a_d, f_d, dt, cmodel, ckind, cf, cP, ci, fp, ip)
    else:
        adp_step(st, cw, u, q, v, f_c, q_d, v_d, a_d, f_d, dt, cmodel, ckind, cf, cP, ci, kd, ke, kt, centres,
                 fp, ip)


@kernel
def _finite(x):
    for c in range(x.shape[0]):
        if not np.isfinite(x[c]):
            return False
    return True


@kernel
def _absmax(x):
    m = 0.0
    for c in range(x.shape[0]):
        m = max(m, abs(x[c]))
    return m


@kernel
def _filter_channel(first, a, y, x):
    if first or a == 1.0:
        return x
    return y + a * (x - y)


@kernel
def _filter(first, fa, fy, q_m, v_m, f_m):
    """The first-order low-pass of ``ftpf.filtering.FilterParams.step`` on the measurements, in
    place (fy holds the last outputs: q, v, f_c)."""
    n = q_m.shape[0]
    for c in range(n):
        fy[c] = q_m[c] = _filter_channel(first, fa[c], fy[c], q_m[c])
        fy[n + c] = v_m[c] = _filter_channel(first, fa[n + c], fy[n + c], v_m[c])
    fy[2 * n] = f_m[0] = _filter_channel(first, fa[2 * n], fy[2 * n], f_m[0])


@kernel
def _rk4_stage(ch, t, q, v, a_prev, v_prev, qs, v_k, a_k, u, model, pd, ckind, cf, cP, ci, alpha, beta, rank_tol,
               fk, fj, ff):
    """One RK4 stage at time t: v_k = v + ch a_prev at q + ch v_prev, its acceleration into a_k;
    returns (status, smin)."""
    for c in range(q.shape[0]):
        v_k[c] = v[c] + ch * a_prev[c]
        qs[c] = q[c] + ch * v_prev[c]
    terms = plant_terms(qs, v_k, model, pd, ckind, cf, cP, ci, alpha, beta, rank_tol)
    _, status = plant_solve(pd, terms, t, u, fk, fj, ff, a_k)
    return status, terms[4]


# ---------------------------------------------------------------------------- the loop
@njit(cache=True)
def run(i0, i1, n_ticks, Tc, substeps, euler, x, model, cmodel, ckind, cf, cP, ci, fk, fj, ff,
        alpha, beta, rank_tol, ref_q, ref_v, ref_a, ref_f, noise, fa, fy, st, kd, ke, kt, centres, fp, ip,
        effort, max_torque, max_velocity, log_q, log_v, log_tau, log_fc, log_fault, log_Fh, log_W, log_phi):
    """Ticks i0 .. i1 - 1 of the digital loop of ``ftpf.closed_loop.simulate``, from the plant
    record x = (q, v, f_c, phi, t_plant) (updated in place, so that the loop runs in chunks; the
    plant's time is accumulated step by step as the Python simulator does); fills the
    logs and returns (next tick, status, t of the failure, a value for the message). The run
    is over when the next tick exceeds n_ticks or the status is not OK. The measurement filter
    of ``ftpf.filtering``: coefficients fa (q, v, f_c; 1 = unfiltered; empty: no filter) and
    its last outputs fy, kept across chunks. ``effort`` (empty: none) saturates the commanded
    torque before the fault and the plant, as ``Simulator.saturate``."""
    n = model[0].shape[0]
    pd = plant_data(n)
    cw = controller_data(n, st[6].shape[0], centres.shape[0])
    buf = np.zeros((15, n))
    q, v, q_m, v_m, u, qs, v2, v3, v4, a1, a2, a3, a4, v_new = buf[0], buf[1], buf[2], buf[3], buf[4], buf[5], \
        buf[6], buf[7], buf[8], buf[9], buf[10], buf[11], buf[12], buf[13]
    u_app = buf[14]  # what the actuators deliver: u saturated at the effort limits
    q[:], v[:] = x[:n], x[n:2 * n]
    f_c = np.array([x[2 * n]])
    f_m = np.zeros(1)
    phi = x[2 * n + 1]
    tp = x[2 * n + 2]
    h = Tc / substeps
    terms = plant_terms(q, v, model, pd, ckind, cf, cP, ci, alpha, beta, rank_tol)
    have_terms = True
    for i in range(i0, i1):
        t = i * Tc
        if noise.shape[0] > 0:
            for c in range(n):
                q_m[c] = q[c] + noise[i, c]
                v_m[c] = v[c] + noise[i, n + c]
            f_m[0] = f_c[0] + noise[i, 2 * n]
        else:
            q_m[:], v_m[:], f_m[0] = q, v, f_c[0]
        if fa.shape[0] > 0:
            _filter(i == 0, fa, fy, q_m, v_m, f_m)
        controller_step(st, cw, u, q_m, v_m, f_m, ref_q[i], ref_v[i], ref_a[i], ref_f[i], Tc, cmodel, ckind,
                        cf, cP, ci, kd, ke, kt, centres, fp, ip)
        log_q[i], log_v[i], log_fc[i, 0], log_phi[i, 0] = q, v, f_c[0], phi
        for c in range(n):
            u_app[c] = min(max(u[c], -effort[c]), effort[c]) if effort.shape[0] > 0 else u[c]
        fault_torque(t, u_app, fk, fj, ff, log_fault[i])
        log_tau[i] = u
        log_Fh[i] = st[3]
        log_W[i] = st[6]
        if not _finite(u):
            return i + 1, NONFINITE_TORQUE, t, 0.0
        if not _finite(v):
            return i + 1, NONFINITE_VELOCITY, t, 0.0
        umax = _absmax(u)
        if umax > max_torque:
            return i + 1, DIVERGED_TORQUE, t, umax
        vmax = _absmax(v)
        if vmax > max_velocity:
            return i + 1, DIVERGED_VELOCITY, t, vmax
        if i == n_ticks:
            return i + 1, OK, t, 0.0
        for _s in range(substeps):
            ts = tp
            if not have_terms:  # the record's terms at (q, v) serve the first stage too
                terms = plant_terms(q, v, model, pd, ckind, cf, cP, ci, alpha, beta, rank_tol)
            have_terms = False
            _, s1 = plant_solve(pd, terms, ts, u_app, fk, fj, ff, a1)
            if s1 != OK:
                return i + 1, s1, ts, terms[4]
            if euler:
                for c in range(n):
                    v_new[c] = v[c] + h * a1[c]
                    q[c] = q[c] + h * v_new[c]
            else:
                for c_k, a_prev, v_prev, v_k, a_k in ((0.5, a1, v, v2, a2), (0.5, a2, v2, v3, a3),
                                                      (1.0, a3, v3, v4, a4)):
                    sk, sm = _rk4_stage(c_k * h, ts + c_k * h, q, v, a_prev, v_prev, qs, v_k, a_k, u_app, model, pd,
                                        ckind, cf, cP, ci, alpha, beta, rank_tol, fk, fj, ff)
                    if sk != OK:
                        return i + 1, sk, ts + c_k * h, sm
                for c in range(n):
                    q[c] = q[c] + (h / 6.0) * (v[c] + 2.0 * v2[c] + 2.0 * v3[c] + v4[c])
                    v_new[c] = v[c] + (h / 6.0) * (a1[c] + 2.0 * a2[c] + 2.0 * a3[c] + a4[c])
            v[:] = v_new
            if not (_finite(q) and _finite(v)):
                return i + 1, NONFINITE_STATE, ts + h, 0.0
            tp = ts + h
            terms = plant_terms(q, v, model, pd, ckind, cf, cP, ci, alpha, beta, rank_tol)
            have_terms = True
            lam, s5 = plant_solve(pd, terms, tp, u_app, fk, fj, ff, a1)
            if s5 != OK:
                return i + 1, s5, ts + h, terms[4]
            phi = terms[2]
            f_c[0] = -lam
        x[:n], x[n:2 * n], x[2 * n], x[2 * n + 1], x[2 * n + 2] = q, v, f_c[0], phi, tp
    return i1, OK, (i1 - 1) * Tc, 0.0


@njit(cache=True)
def time_controller(n, st, q, v, f_c, ref_q, ref_v, ref_a, ref_f, Tc, cmodel, ckind, cf, cP, ci, kd, ke, kt,
                    centres, fp, ip):
    """Run :func:`controller_step` on n recorded measurements (for the benchmark)."""
    cw = controller_data(q.shape[1], st[6].shape[0], centres.shape[0])
    u = np.zeros(q.shape[1])
    s = 0.0
    for i in range(n):
        controller_step(st, cw, u, q[i], v[i], f_c[i], ref_q[i], ref_v[i], ref_a[i], ref_f[i], Tc, cmodel, ckind,
                        cf, cP, ci, kd, ke, kt, centres, fp, ip)
        s += u[0]
    return s
