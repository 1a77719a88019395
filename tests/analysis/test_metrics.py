"""Metrics of ftpf.analysis.metrics against closed forms on hand-built Results (no simulation)."""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path

import numpy as np
import pytest

from ftpf.analysis import metrics
from ftpf.errors import DimensionError
from ftpf.results import Result

# Sums of a few thousand squares of O(1) numbers: round-off well below this.
TOL_EXACT = 1e-12

SIZES = [(1, 1), (2, 1), (2, 2), (7, 2)]  # (nv, k)


def make_result(t, nv: int, k: int, *, N: int = 0, e_q=None, e_f=None, fault=None,
                fault_hat=None, tau=None, phi=None, W_K=None, success=True, message="",
                seed: int = 0) -> Result:
    """A Result on the time grid ``t`` with the given errors; unspecified arrays are zero.

    ``q_d`` and ``f_d`` are random offsets so that a metric that ignored them would fail;
    ``q = q_d + e_q`` and ``f_c = f_d + e_f``.
    """
    t = np.asarray(t, dtype=float)
    T = t.shape[0]
    rng = np.random.default_rng(seed)

    def arr(x, n):
        return np.zeros((T, n)) if x is None else np.asarray(x, dtype=float).reshape(T, n)

    q_d = rng.normal(size=(T, nv))
    f_d = rng.normal(size=(T, k))
    return Result(t=t, q=q_d + arr(e_q, nv), v=np.zeros((T, nv)), q_d=q_d,
                  v_d=np.zeros((T, nv)), tau=arr(tau, nv), f_c=f_d + arr(e_f, k), f_d=f_d,
                  fault=arr(fault, nv), fault_hat=arr(fault_hat, nv), W_K=arr(W_K, N),
                  phi=arr(phi, k), success=success, message=message)


def period_grid(n_per_period: int = 400, periods: int = 3):
    """Uniform grid over ``periods`` periods of sin t, and the (t0, t1) of the first period.

    The window holds exactly ``n_per_period`` samples t_i = i dt, i = 0..n-1, over which the
    mean of sin^2(t + c) is exactly 1/2 (n > 2), and sin t_i reaches 1 at i = n/4.
    """
    dt = 2 * np.pi / n_per_period
    t = dt * np.arange(periods * n_per_period)
    return t, (0.0, (n_per_period - 0.5) * dt)


# --------------------------------------------------------------------------- tracking errors
@pytest.mark.parametrize("nv,k", SIZES)
def test_rms_and_max_joint_error_of_a_sine(nv, k):
    t, (t0, t1) = period_grid()
    amp = 0.1 * (1 + np.arange(nv))
    e = amp * np.sin(t[:, None] + np.arange(nv))
    e[t > t1] = 10.0  # outside the window: must not count
    r = make_result(t, nv, k, e_q=e)
    np.testing.assert_allclose(metrics.joint_error(r), e, atol=TOL_EXACT)
    rms = metrics.rms_joint_error(r, t0, t1)
    assert rms.shape == (nv,)
    np.testing.assert_allclose(rms, amp / np.sqrt(2), rtol=TOL_EXACT)
    # max of |a sin t| over the window: the sample at t = pi/2 (no phase on joint 0)
    r0 = make_result(t, nv, k, e_q=np.where(t[:, None] <= t1, amp * np.sin(t)[:, None], 10.0))
    np.testing.assert_allclose(metrics.max_joint_error(r0, t0, t1), amp, rtol=TOL_EXACT)
    # the whole run includes the 10.0 samples
    np.testing.assert_allclose(metrics.max_joint_error(r), 10.0)


@pytest.mark.parametrize("nv,k", SIZES)
def test_rms_and_max_force_error_of_a_sine(nv, k):
    t, (t0, t1) = period_grid()
    amp = 2.0 + np.arange(k)
    e = amp * np.sin(t[:, None] + 0.3 * np.arange(k))
    r = make_result(t, nv, k, e_f=e)
    np.testing.assert_allclose(metrics.force_error(r), e, atol=TOL_EXACT)
    np.testing.assert_allclose(metrics.rms_force_error(r, t0, t1), amp / np.sqrt(2),
                               rtol=TOL_EXACT)
    r0 = make_result(t, nv, k, e_f=amp * np.sin(t)[:, None])
    np.testing.assert_allclose(metrics.max_force_error(r0, t0, t1), amp, rtol=TOL_EXACT)


@pytest.mark.parametrize("nv,k", SIZES)
def test_force_overshoot_against_a_plain_loop(nv, k):
    """max (f_c - f_d) / |f_d| over the window and the samples where f_d is not 0, per row; a
    window without such a sample is NaN, and a force that never exceeds f_d is negative."""
    rng = np.random.default_rng(nv + 10 * k)
    T = 50
    t = np.linspace(0.0, 5.0, T)
    r = make_result(t, nv, k, e_f=rng.normal(scale=0.3, size=(T, k)), seed=nv)
    r.f_d[::7] = 0.0  # samples without a reference force are left out
    t0, t1 = 1.0, 4.0
    got = metrics.force_overshoot(r, t0, t1)
    assert got.shape == (k,)
    for row in range(k):
        ratios = [(r.f_c[i, row] - r.f_d[i, row]) / abs(r.f_d[i, row]) for i in range(T)
                  if t0 <= t[i] <= t1 and r.f_d[i, row] != 0.0]
        np.testing.assert_allclose(got[row], max(ratios), rtol=1e-12)
    assert np.all(np.isnan(metrics.force_overshoot(r, 10.0, 11.0)))
    under = make_result(t, nv, k, e_f=-np.ones((T, k)) * 1e-3)
    assert np.all(metrics.force_overshoot(under) < 0)


def test_rms_matches_a_plain_loop_on_random_sizes():
    rng = np.random.default_rng(3)
    for _ in range(5):
        nv, k, T = int(rng.integers(1, 8)), int(rng.integers(1, 3)), int(rng.integers(5, 60))
        t = np.sort(rng.uniform(0, 10, T))
        r = make_result(t, nv, k, e_q=rng.normal(size=(T, nv)), e_f=rng.normal(size=(T, k)))
        t0, t1 = sorted(rng.uniform(0, 10, 2))
        e_q, e_f = r.q - r.q_d, r.f_c - r.f_d
        inside = [i for i in range(T) if t0 <= t[i] <= t1]
        for j in range(nv):
            ref = math.sqrt(sum(e_q[i, j] ** 2 for i in inside) / len(inside)) if inside else np.nan
            np.testing.assert_allclose(metrics.rms_joint_error(r, t0, t1)[j], ref, rtol=1e-12)
        for c in range(k):
            ref = max((abs(e_f[i, c]) for i in inside), default=np.nan)
            np.testing.assert_allclose(metrics.max_force_error(r, t0, t1)[c], ref, rtol=1e-12)


def test_empty_window_gives_nan_not_an_error():
    t = np.linspace(0, 1, 11)
    r = make_result(t, 3, 2, e_q=np.ones((11, 3)))
    assert np.all(np.isnan(metrics.rms_joint_error(r, 5.0, 6.0)))
    assert metrics.max_force_error(r, 5.0, 6.0).shape == (2,)
    assert np.all(np.isnan(metrics.peak_torque(r, 2.0)))


def test_nq_different_from_nv_is_refused():
    t = np.linspace(0, 1, 5)
    r = make_result(t, 2, 1)
    r.q = np.zeros((5, 3))
    r.q_d = np.zeros((5, 3))
    with pytest.raises(DimensionError, match="nq != nv.*pin.difference"):
        metrics.joint_error(r)


def test_array_not_time_first_is_refused():
    t = np.linspace(0, 1, 5)
    r = make_result(t, 2, 1)
    r.tau = r.tau.T
    with pytest.raises(DimensionError, match=r"result.tau has shape \(2, 5\), expected \(5, n\)"):
        metrics.peak_torque(r)


# --------------------------------------------------------------------------- fault estimate
DT = 1e-3
ONSET_INDEX = 2000


def exp_converging(nv: int, *, A=2.0, tau=0.3, fault_value=3.0, T=6000):
    """Fault step on the last joint at t = 2 s; the estimate error there decays as A e^{-s/tau}."""
    t = DT * np.arange(T)
    onset = t[ONSET_INDEX]
    j = nv - 1
    fault = np.zeros((T, nv))
    fault[ONSET_INDEX:, j] = fault_value
    fault_hat = fault.copy()
    s = t[ONSET_INDEX:] - onset
    fault_hat[ONSET_INDEX:, j] += A * np.exp(-s / tau)
    return t, onset, j, fault, fault_hat


@pytest.mark.parametrize("nv", [1, 2, 7])
def test_lock_time_of_an_exponential_estimate(nv):
    A, tau, tol = 2.0, 0.3, 0.05
    t, onset, j, fault, fault_hat = exp_converging(nv, A=A, tau=tau)
    r = make_result(t, nv, 1, fault=fault, fault_hat=fault_hat)
    np.testing.assert_allclose(metrics.fault_estimate_error(r), fault_hat - fault)
    expected = tau * math.log(A / tol)
    lock = metrics.fault_lock_time(r, j, tol=tol)
    assert lock is not None and abs(lock - expected) <= DT
    # monotone convergence: the first entry into the band is the lock
    assert metrics.first_within_time(r, j, tol=tol) == lock
    # explicit onset, the same one
    assert metrics.fault_lock_time(r, j, tol=tol, onset=onset) == lock
    assert metrics.fault_onset(r) == onset == metrics.fault_onset(r, j)
    assert metrics.faulty_joints(r) == [j]


def test_lock_time_differs_from_first_within_time():
    t = DT * np.arange(4000)
    s = t - t[1000]
    err = np.where((s >= 0.5) & (s < 1.0), 0.0, 1.0)
    err[s >= 2.0] = 0.0
    fault = np.where(s >= 0, 1.0, 0.0)[:, None]
    r = make_result(t, 1, 1, fault=fault, fault_hat=fault + err[:, None])
    assert metrics.first_within_time(r, 0, tol=0.1) == pytest.approx(0.5, abs=1e-9)
    assert metrics.fault_lock_time(r, 0, tol=0.1) == pytest.approx(2.0, abs=1e-9)


def test_within_tolerance_from_the_onset_gives_zero():
    t = DT * np.arange(3000)
    fault = np.where(t >= 1.0, 5.0, 0.0)[:, None]
    r = make_result(t, 1, 1, fault=fault, fault_hat=fault + 0.1)
    assert metrics.fault_lock_time(r, 0, tol=0.5) == 0.0
    assert metrics.first_within_time(r, 0, tol=0.5) == 0.0


def test_never_locking_nan_and_fault_free_give_none():
    t = DT * np.arange(3000)
    fault = np.where(t >= 1.0, 5.0, 0.0)[:, None] * np.ones((1, 2))
    # constant offset larger than tol
    r = make_result(t, 2, 1, fault=fault, fault_hat=fault + 1.0)
    assert metrics.fault_lock_time(r, 1, tol=0.5) is None
    assert metrics.first_within_time(r, 1, tol=0.5) is None
    # leaves the band on the very last sample: not locked
    fh = fault.copy()
    fh[-1, 0] += 1.0
    r = make_result(t, 2, 1, fault=fault, fault_hat=fh)
    assert metrics.fault_lock_time(r, 0, tol=0.5) is None
    assert metrics.first_within_time(r, 0, tol=0.5) == 0.0
    # a controller without an observer
    r = make_result(t, 2, 1, fault=fault, fault_hat=np.full_like(fault, np.nan))
    assert metrics.fault_lock_time(r, 0, tol=0.5) is None
    assert metrics.first_within_time(r, 0, tol=0.5) is None
    # no fault on the joint and no onset given
    r = make_result(t, 2, 1)
    assert metrics.fault_lock_time(r, 0, tol=0.5) is None
    assert metrics.fault_onset(r) is None and metrics.faulty_joints(r) == []
    # an onset after the end of the run
    assert metrics.fault_lock_time(r, 0, tol=0.5, onset=100.0) is None


# --------------------------------------------------------------------------- other metrics
def test_final_weights_peak_torque_and_phi():
    t = np.linspace(0, 1, 101)
    W = np.outer(t, [1.0, -2.0, 3.0])
    tau = np.outer(np.sin(2 * np.pi * t), [1.0, 2.0])
    tau[5] = [100.0, -100.0]  # t = 0.05: a start-up spike, outside the default window
    phi = np.outer(t, [0.01, -0.03])
    r = make_result(t, 2, 2, N=3, W_K=W, tau=tau, phi=phi)
    np.testing.assert_allclose(metrics.final_critic_weights(r), [1.0, -2.0, 3.0])
    np.testing.assert_allclose(metrics.peak_torque(r), [1.0, 2.0], rtol=TOL_EXACT)
    np.testing.assert_allclose(metrics.peak_torque(r, 0.0), [100.0, 100.0])
    assert metrics.max_abs_phi(r) == pytest.approx(0.03)
    r0 = make_result(t, 2, 0)
    assert metrics.final_critic_weights(r0).shape == (0,)
    assert metrics.max_abs_phi(r0) == 0.0


# --------------------------------------------------------------------------- summary
@pytest.mark.parametrize("nv,k", SIZES)
def test_summary_with_a_fault(nv, k):
    T = 12001
    t = DT * np.arange(T)
    rng = np.random.default_rng(nv)
    t_on, j = 8.0, nv - 1
    fault = np.zeros((T, nv))
    fault[t >= t_on, j] = 2.0
    fault_hat = fault.copy()
    fault_hat[t >= t_on, j] += 1.5 * np.exp(-(t[t >= t_on] - t_on) / 0.2)
    r = make_result(t, nv, k, N=4, e_q=0.01 * rng.normal(size=(T, nv)),
                    e_f=rng.normal(size=(T, k)), fault=fault, fault_hat=fault_hat,
                    tau=rng.normal(size=(T, nv)), phi=1e-4 * rng.normal(size=(T, k)),
                    W_K=rng.normal(size=(T, 4)))
    s = metrics.summary(r)
    json.dumps(s)
    assert s["success"] is True and s["duration"] == pytest.approx(12.0)
    assert (s["nv"], s["k"], s["N"]) == (nv, k, 4)
    assert s["fault_onset"] == pytest.approx(t_on) and s["faulty_joints"] == [j]
    assert set(s["windows"]) == {"pre", "post"}
    pre, post = s["windows"]["pre"], s["windows"]["post"]
    np.testing.assert_allclose(pre["rms_joint_error"], metrics.rms_joint_error(r, 5.0, t_on))
    np.testing.assert_allclose(post["max_force_error"], metrics.max_force_error(r, t_on + 1.0))
    assert len(pre["rms_joint_error"]) == nv and len(post["rms_force_error"]) == k
    assert s["lock_time"][0] == pytest.approx(0.2 * math.log(1.5 / 0.5), abs=DT)
    post_err = metrics.fault_estimate_error(r)[t >= t_on + 1.0, j]
    assert s["rms_fault_estimate_error"][0] == pytest.approx(np.sqrt(np.mean(post_err ** 2)))
    np.testing.assert_allclose(s["final_W_K"], r.W_K[-1])
    np.testing.assert_allclose(s["peak_torque"], metrics.peak_torque(r))
    assert s["max_abs_phi"] == metrics.max_abs_phi(r)
    assert all(type(x) is float for x in s["peak_torque"] + s["final_W_K"])


def test_summary_without_a_fault_uses_one_window():
    t = np.linspace(0, 3, 301)
    r = make_result(t, 7, 1, e_q=0.1 * np.ones((301, 7)))
    s = metrics.summary(r)
    json.dumps(s)
    assert list(s["windows"]) == ["all"] and s["fault_onset"] is None
    np.testing.assert_allclose(s["windows"]["all"]["rms_joint_error"], 0.1)
    assert s["faulty_joints"] == [] and s["lock_time"] == [] and s["final_W_K"] == []


def test_summary_of_a_diverged_run_and_empty_windows():
    t = np.linspace(0, 3, 301)  # stopped at 3 s, before both default windows open
    r = make_result(t, 2, 2, success=False, message="diverged at t = 3 s")
    s = metrics.summary(r, fault_onset=8.0)
    text = json.dumps(s)
    assert "NaN" in text and s["success"] is False and "diverged" in s["message"]
    for w in ("pre", "post"):
        assert s["windows"][w]["samples"] == 0
        assert all(math.isnan(x) for x in s["windows"][w]["rms_joint_error"])
    s = metrics.summary(r, windows={"late": (10.0, 20.0), "early": (0.0, 1.0)})
    assert all(math.isnan(x) for x in s["windows"]["late"]["max_force_error"])
    assert s["windows"]["early"]["samples"] == 101
    # a run with no sample at all
    r0 = make_result(np.zeros(0), 2, 1, N=2)
    s0 = metrics.summary(r0)
    json.dumps(s0)
    assert math.isnan(s0["duration"]) and all(math.isnan(x) for x in s0["final_W_K"])


def test_summary_fault_before_pre_window_start_gives_empty_pre():
    t = DT * np.arange(4000)
    fault = np.where(t >= 2.0, 1.0, 0.0)[:, None]
    r = make_result(t, 1, 1, fault=fault, fault_hat=fault)
    s = metrics.summary(r)
    assert s["windows"]["pre"]["samples"] == 0 and s["lock_time"] == [0.0]


# --------------------------------------------------------------------------- bad input
def test_bad_joint_index_names_the_value_and_range():
    t = np.linspace(0, 1, 11)
    r = make_result(t, 2, 1)
    for bad in (2, -1):
        with pytest.raises(DimensionError, match=rf"joint index {bad} .*0 <= joint < 2"):
            metrics.fault_lock_time(r, bad, tol=0.1)
    with pytest.raises(DimensionError, match="joint index 1.5 is not an integer"):
        metrics.first_within_time(r, 1.5, tol=0.1)
    with pytest.raises(ValueError, match="tol=-1"):
        metrics.fault_lock_time(r, 0, tol=-1.0)


def test_inverted_window_names_the_bounds():
    t = np.linspace(0, 1, 11)
    r = make_result(t, 2, 1)
    with pytest.raises(DimensionError, match=r"t0=3 s > t1=2 s"):
        metrics.rms_joint_error(r, 3.0, 2.0)
    with pytest.raises(DimensionError, match="t1 is NaN"):
        metrics.max_force_error(r, 0.0, float("nan"))
    with pytest.raises(DimensionError, match=r"t0=3 s > t1=2 s"):
        metrics.summary(r, windows={"bad": (3.0, 2.0)})


def test_metrics_module_needs_only_numpy():
    tree = ast.parse(Path(metrics.__file__).read_text())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, ast.Import) for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module and node.level == 0}
    assert imported <= {"__future__", "math", "collections", "numpy"}
    assert set(metrics.__all__) <= set(dir(metrics))
