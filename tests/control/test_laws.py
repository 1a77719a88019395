"""The controller kernels (ftpf.control.adp.law, ftpf.control.baseline.law and the components they
compose) against the plain-numpy references of tests/reference, for every switch combination
and n = 1..7, with one and two constraint rows, on revolute and continuous-joint robots."""

from __future__ import annotations

import itertools
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest

import ftpf
from ftpf.control.adp import MODES, ADPController, ADPParams, ADPSwitches
from ftpf.control.baseline import BaselineParams, RobustHybridController
from ftpf.control.regressor import RegressorParams
from ftpf.model.dynamics import nominal_model
from ftpf.plant.constraints import ConstraintStack, Plane

from ..conftest import random_chain
from ..reference import adp as ref_adp
from ..reference import baseline as ref_baseline

#: The kernels and the references differ only in the order of floating-point sums (loops
#: against BLAS and LAPACK) and in the eigen- and Cholesky solvers: a few ulps of each
#: quantity's scale, amplified by the conditioning of M_hat on light distal links.
RTOL = 1e-9
TICKS = 6

SWITCHES = [ADPSwitches(contact_sign=cs, observer_gain=og, g_hat=g, force_integral=fi, critic_band=band,
                        observer_model=om, fault_ff=ff)
            for cs, og, g, fi, band, om, ff in itertools.product(
                ("physical", "literal"), ("inertia", "paper"), ("frozen", "projected", "adapt"), ("scalar", "joint"),
                (True, False), ("rigid", "nn"), (False, True))]


def _robot(n: int):
    """A random kit chain of n joints whose tool point moves in min(n, 2) directions (a
    straight chain along its first axis has a tool Jacobian of rank 0 and no contact to make)."""
    rng = np.random.default_rng(100 + n)
    while True:
        robot = ftpf.assemble(random_chain(rng, n))
        d = robot.create_data()
        q = pin.neutral(robot.model) + 0.3
        pin.framesForwardKinematics(robot.model, d, q)
        Jt = pin.computeFrameJacobian(robot.model, d, q, robot.tool_frame_id,
                                      pin.LOCAL_WORLD_ALIGNED).reshape(6, robot.nv)[:3]
        if np.linalg.matrix_rank(Jt, tol=1e-3) >= min(n, 2):
            return robot


def _environment(robot, q0, k: int):
    """k planes through the tool at q0 whose normals are the first k left singular vectors of
    the tool's translational Jacobian, so that J_Phi has full row rank k."""
    d = robot.create_data()
    pin.framesForwardKinematics(robot.model, d, q0)
    p = d.oMf[robot.tool_frame_id].translation
    Jt = pin.computeFrameJacobian(robot.model, d, q0, robot.tool_frame_id,
                                  pin.LOCAL_WORLD_ALIGNED).reshape(6, robot.nv)[:3]
    U = np.linalg.svd(Jt)[0]
    planes = [Plane(robot, normal=U[:, r], offset=float(U[:, r] @ p)) for r in range(k)]
    return planes[0] if k == 1 else ConstraintStack(planes)


def _same_random_state(ctrl, d_k, d_r, robot, rng, q0):
    """The same random controller state in the kernel's data and the reference's: the initial
    state, each entry moved by up to +-50 %."""
    init = ctrl.create_data(q0, np.zeros(robot.nv))
    if hasattr(d_r, "observer"):
        pairs = [(d_k.state.observer.x2, "observer", "x2"), (d_k.state.observer.F_hat, "observer", "F_hat"),
                 (d_k.state.identifier.Wf, "identifier", "Wf"), (d_k.state.identifier.Wg, "identifier", "Wg"),
                 (d_k.state.critic.W, "critic", "W"), (d_k.state.fusion.I, "fusion", "I")]
        start = [init.state.observer.x2, init.state.observer.F_hat, init.state.identifier.Wf,
                 init.state.identifier.Wg, init.state.critic.W, init.state.fusion.I]
        for (arr, part, name), a0 in zip(pairs, start):
            arr[...] = a0 + rng.uniform(-0.5, 0.5, arr.shape) * np.maximum(1.0, np.abs(a0))
            setattr(getattr(d_r, part), name, arr.copy())
        x1 = pin.integrate(robot.model, q0, 0.05 * rng.standard_normal(robot.nv))
        d_k.state.observer.x1[:] = x1
        d_r.observer.x1 = x1.copy()
        rk, rr, n = d_k.state.regressor, d_r.regressor, robot.nv  # the model-error identifier's state
        A = rng.standard_normal((n, n))
        values = {"delta": 0.3 * rng.standard_normal(n), "P": A @ A.T / n + 0.1 * np.eye(n),
                  "y": 0.01 * rng.standard_normal((n, n)), "HY": rng.standard_normal((n, n)),
                  "F_fault": rng.standard_normal(n)}
        for name, value in values.items():
            getattr(rk, name)[...] = value
            setattr(rr, name, value.copy())
        t = rng.uniform(0.0, 5.0)  # before and after t_start, t_warmup; detected or not
        detected = t if rng.uniform() < 0.3 else np.nan
        rk.clock[:] = (t, detected)
        rr.t, rr.t_detect = t, detected
    else:
        d_k.state.I[:] = rng.standard_normal(d_k.state.I.shape)
        d_r.I = d_k.state.I.copy()


def _drive(ctrl, oracle, robot, k, rng, q0):
    """TICKS independent ticks: each from the same random state in both controllers, under the
    same random measurements and references (near q0); every torque and every new state is
    compared. One tick at a time: a state the random inputs drive away would amplify
    round-off, and the comparison is of the equations, not of a trajectory."""
    d_k, d_r = ctrl.create_data(q0, np.zeros(robot.nv)), oracle.create_data(q0, np.zeros(robot.nv))
    for _ in range(TICKS):
        _same_random_state(ctrl, d_k, d_r, robot, rng, q0)
        q = pin.integrate(robot.model, q0, 0.05 * rng.standard_normal(robot.nv))
        v = 0.2 * rng.standard_normal(robot.nv)
        f_c = 5.0 + 0.5 * rng.standard_normal(k)
        ref = SimpleNamespace(q_d=pin.integrate(robot.model, q0, 0.05 * rng.standard_normal(robot.nv)),
                              v_d=0.2 * rng.standard_normal(robot.nv), a_d=rng.standard_normal(robot.nv),
                              f_d=np.full(k, 5.0))
        u_k = ctrl.step(d_k, 0.0, q, v, f_c, ref, dt=1e-3)
        u_r = oracle.step(d_r, 0.0, q, v, f_c, ref, dt=1e-3)
        yield u_k, u_r, d_k, d_r


def _close(a, b, what):
    scale = max(1.0, float(np.max(np.abs(b)))) if np.size(b) else 1.0
    np.testing.assert_allclose(a, b, rtol=0, atol=RTOL * scale, err_msg=what)


@pytest.mark.parametrize("n", range(1, 8))
def test_adp_law_is_the_reference_for_every_switch(n):
    robot = _robot(n)
    rng = np.random.default_rng(n)
    q0 = pin.integrate(robot.model, pin.neutral(robot.model), 0.5 * rng.standard_normal(robot.nv))
    for c, sw in enumerate(SWITCHES):
        k = 1 + (c % 2) if n > 2 else 1  # every other combination on a two-row stack
        env = _environment(robot, q0, k)
        scaling = ("none", "inertia")[(c // 2) % 2]
        params = ADPParams(switches=sw, gain_scaling=scaling)
        for u_k, u_r, d_k, d_r in _drive(ADPController(robot, env, params), ref_adp.ADPController(robot, env, params),
                                         robot, k, rng, q0):
            what = f"n={n} k={k} {sw} {scaling}"
            _close(u_k, u_r, "u " + what)
            s = d_k.state
            _close(s.observer.F_hat, d_r.observer.F_hat, "F_hat " + what)
            _close(s.observer.x1, d_r.observer.x1, "x1 " + what)
            _close(s.observer.x2, d_r.observer.x2, "x2 " + what)
            _close(s.critic.W, d_r.critic.W, "W " + what)
            _close(s.identifier.Wf, d_r.identifier.Wf, "Wf " + what)
            _close(s.identifier.Wg, d_r.identifier.Wg, "Wg " + what)
            _close(s.fusion.I, d_r.fusion.I, "I " + what)


#: The ftc mode, and the ftc mode with each of its switches set back alone.
FTC = MODES["ftc"]
FTC_SWITCHES = [FTC] + [replace(FTC, **{name: value}) for name, value in (
    ("motion_ff", "nominal"), ("motion_ff", "none"), ("contact_ff", False), ("fault_ff", False),
    ("fresh_force", False), ("critic_cost", "paper"), ("feedback_projection", False), ("observer_velocity", True),
    ("g_hat", "frozen"))] + [replace(FTC, motion_ff="nominal", model_error="none")]


@pytest.mark.parametrize("n", range(1, 8))
def test_ftc_law_is_the_reference_for_each_switch(n):
    robot = _robot(n)
    rng = np.random.default_rng(50 + n)
    q0 = pin.integrate(robot.model, pin.neutral(robot.model), 0.5 * rng.standard_normal(robot.nv))
    for c, sw in enumerate(FTC_SWITCHES):
        k = 1 + (c % 2) if n > 2 else 1
        env = _environment(robot, q0, k)
        for scaling in ("none", "inertia"):
            params = ADPParams(switches=sw, gain_scaling=scaling, Q=45000.0, R=4.5, k_tau=2.0, alpha_K=5.0,
                               p_max=5000.0, alpha2=60.0, gamma_F=900.0,
                               regressor=RegressorParams(t_start=0.5, t_warmup=2.0, threshold=0.5))
            for u_k, u_r, d_k, d_r in _drive(ADPController(robot, env, params),
                                             ref_adp.ADPController(robot, env, params), robot, k, rng, q0):
                what = f"n={n} k={k} {sw} {scaling}"
                _close(u_k, u_r, "u " + what)
                s, r = d_k.state, d_r
                _close(s.observer.x2, r.observer.x2, "x2 " + what)
                _close(s.observer.F_hat, r.observer.F_hat, "F_hat " + what)
                _close(s.critic.W, r.critic.W, "W " + what)
                _close(s.fusion.I, r.fusion.I, "I " + what)
                for name in ("delta", "P", "HY", "F_fault"):
                    _close(getattr(s.regressor, name), getattr(r.regressor, name), f"{name} " + what)
                assert (np.isnan(s.regressor.clock[1]) and np.isnan(r.regressor.t_detect)) or \
                    s.regressor.clock[1] == r.regressor.t_detect, what


@pytest.mark.parametrize("n", range(1, 8))
@pytest.mark.parametrize("scaling", ["none", "inertia"])
def test_baseline_law_is_the_reference(n, scaling):
    robot = _robot(n)
    rng = np.random.default_rng(10 + n)
    q0 = pin.integrate(robot.model, pin.neutral(robot.model), 0.5 * rng.standard_normal(robot.nv))
    for k in ((1, 2) if n > 2 else (1,)):
        env = _environment(robot, q0, k)
        params = BaselineParams(gain_scaling=scaling)
        nominal = SimpleNamespace(model=nominal_model(robot.model, 0.15), nv=robot.nv)  # the fair protocol's model
        for u_k, u_r, d_k, d_r in _drive(RobustHybridController(nominal, env, params),
                                         ref_baseline.RobustHybridController(nominal, env, params), robot, k, rng, q0):
            _close(u_k, u_r, f"u n={n} k={k}")
            _close(d_k.state.I, d_r.I, f"I n={n} k={k}")


@pytest.mark.parametrize("name", ["double_pendulum_continuous", "kinova"])
def test_laws_on_continuous_joints(name):
    """nq != nv: the tangent-coordinate inputs (e, the RBF input, the observer innovation) and
    the observer's x1 integrated on the manifold."""
    robot = ftpf.Robot.from_example(name)
    rng = np.random.default_rng(7)
    q0 = pin.integrate(robot.model, pin.neutral(robot.model), 0.5 * rng.standard_normal(robot.nv))
    env = _environment(robot, q0, 1)
    for sw in (ADPSwitches(), ADPSwitches(observer_model="nn", g_hat="adapt", force_integral="joint")):
        params = ADPParams(switches=sw)
        for u_k, u_r, d_k, d_r in _drive(ADPController(robot, env, params), ref_adp.ADPController(robot, env, params),
                                         robot, 1, rng, q0):
            _close(u_k, u_r, f"u {name}")
            _close(d_k.state.observer.x1, d_r.observer.x1, f"x1 {name}")
    params = BaselineParams()
    for u_k, u_r, _, _ in _drive(RobustHybridController(robot, env, params),
                                 ref_baseline.RobustHybridController(robot, env, params), robot, 1, rng, q0):
        _close(u_k, u_r, f"baseline u {name}")
