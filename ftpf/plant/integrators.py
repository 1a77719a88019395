"""The plant's fixed-step integrators and the constraint stabilisation: one kernel each, which
both backends call (the Python simulator with Pinocchio's terms and ``pin.integrate``, the
compiled loop with its chain kernels), so each law is written once.

* Baumgarte stabilisation: a constraint row's acceleration equation J a = -gamma with
  ``gamma = Jdot v + 2 alpha J v + beta^2 Phi``, so that Phi'' + 2 alpha Phi' + beta^2 Phi = 0
  (:func:`baumgarte`, and :func:`baumgarte_rows` over a stack of rows).
* Classical RK4 on the configuration manifold: stage k evaluates the plant at
  ``q ⊕ c_k h v_{k-1}`` with velocity ``v + c_k h a_{k-1}`` (:func:`rk4_stage`, c = 1/2, 1/2,
  1), and the step is ``q ⊕ h/6 (v + 2 v_2 + 2 v_3 + v_4)``, ``v + h/6 (a_1 + 2 a_2 + 2 a_3 +
  a_4)`` (:func:`rk4_increment`).
* Semi-implicit Euler: ``v+ = v + h a``, then ``q ⊕ h v+`` (:func:`euler_increment`).

The tangent increments (dq) are applied by the caller's ``integrate`` (Pinocchio's or the
chain's), since a continuous joint's q has two entries per velocity.
"""

from __future__ import annotations

from .._kernels.jit import kernel

__all__ = ["baumgarte", "baumgarte_rows", "rk4_stage", "rk4_increment", "euler_increment"]


@kernel
def baumgarte(jdv, Jv, phi, alpha, beta):
    """gamma of one constraint row: Jdot v + 2 alpha J v + beta^2 Phi (alpha, beta in 1/s)."""
    return jdv + 2.0 * alpha * Jv + beta * beta * phi


@kernel
def baumgarte_rows(jdv, Jv, phi, alpha, beta, out):
    """:func:`baumgarte` of each row of a stack (jdv, Jv, phi (k,)) into out (k,)."""
    for r in range(out.shape[0]):
        out[r] = baumgarte(jdv[r], Jv[r], phi[r], alpha, beta)


@kernel
def rk4_stage(ch, v, a_prev, v_prev, v_k, dq):
    """The state of an RK4 stage at the fraction ``ch`` = c_k h of the step: its velocity
    v + ch a_prev into v_k, its configuration's tangent increment ch v_prev into dq (the
    caller evaluates the plant at q ⊕ dq)."""
    for c in range(v.shape[0]):
        v_k[c] = v[c] + ch * a_prev[c]
        dq[c] = ch * v_prev[c]


@kernel
def rk4_increment(h, v, v2, v3, v4, a1, a2, a3, a4, dq, v_new):
    """The RK4 step of length h from its four stages: the tangent increment of q into dq (the
    caller applies q ⊕ dq) and the new velocity into v_new."""
    for c in range(v.shape[0]):
        dq[c] = (h / 6.0) * (v[c] + 2.0 * v2[c] + 2.0 * v3[c] + v4[c])
        v_new[c] = v[c] + (h / 6.0) * (a1[c] + 2.0 * a2[c] + 2.0 * a3[c] + a4[c])


@kernel
def euler_increment(h, v, a, dq, v_new):
    """The semi-implicit Euler step: v_new = v + h a, then the increment h v_new of q into dq."""
    for c in range(v.shape[0]):
        v_new[c] = v[c] + h * a[c]
        dq[c] = h * v_new[c]
