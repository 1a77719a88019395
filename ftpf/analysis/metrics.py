"""Metrics of a closed-loop run: error windows, peak values, fault-estimate lock time.

Every function here is a pure numpy function of a :class:`ftpf.results.Result`; nothing is
modified and no robot model is needed. Sizes (``T`` samples, ``nv`` joints, ``k`` constraint
rows, ``N`` critic weights) are read from the arrays.

A *window* ``[t0, t1]`` selects the samples with ``t0 <= t <= t1`` (both ends inclusive, s).
A window that holds no sample gives NaN for the metrics computed on it (never an exception),
so a run that diverged before a window opened still has a summary. A window with ``t0 > t1``
or a NaN bound is a usage error and raises :class:`ftpf.errors.DimensionError`.

Fault metrics compare the controller's estimate ``fault_hat`` with the true fault ``fault``.
The *onset* of a fault on a joint is the first sample at which the true fault on that joint is
non-zero (exactly: a profile is zero before its onset). Times returned by
:func:`fault_lock_time` and :func:`first_within_time` are relative to the onset, in s.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..errors import DimensionError

__all__ = [
    "PRE_FAULT_START",
    "POST_FAULT_DELAY",
    "PEAK_TORQUE_START",
    "joint_error",
    "rms_joint_error",
    "max_joint_error",
    "force_error",
    "rms_force_error",
    "max_force_error",
    "force_overshoot",
    "fault_estimate_error",
    "fault_lock_time",
    "first_within_time",
    "final_critic_weights",
    "peak_torque",
    "max_abs_phi",
    "fault_onset",
    "faulty_joints",
    "summary",
]

#: Start of the pre-fault window of :func:`summary`, s: the start-up transient is left out.
PRE_FAULT_START = 5.0
#: Delay after the fault onset before the post-fault window of :func:`summary` opens, s: the
#: observer's transient right after the onset is left out of the steady post-fault errors.
POST_FAULT_DELAY = 1.0
#: Default start of the peak-torque window, s: the first control ticks, where the initial
#: tracking error meets the gains, are left out.
PEAK_TORQUE_START = 0.2

_WHERE = "ftpf.analysis.metrics"


# --------------------------------------------------------------------------- array access
def _time(result) -> np.ndarray:
    t = np.asarray(result.t, dtype=float)
    if t.ndim != 1:
        raise DimensionError(f"result.t has shape {t.shape}, expected (T,)", where=_WHERE,
                             hint="time is a 1-D array, one entry per control tick")
    return t


def _series(result, name: str) -> np.ndarray:
    """``result.<name>`` as a float array (T, n), T checked against ``result.t``."""
    T = _time(result).shape[0]
    arr = np.asarray(getattr(result, name), dtype=float)
    if arr.ndim != 2 or arr.shape[0] != T:
        raise DimensionError(f"result.{name} has shape {arr.shape}, expected ({T}, n)",
                             where=_WHERE,
                             hint="Result arrays are time-first: one row per sample of result.t")
    return arr


def _check_bound(value, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise DimensionError(f"{name}={value!r} is not a number", where=_WHERE,
                             hint=f"give {name} in s") from None
    if math.isnan(x):
        raise DimensionError(f"{name} is NaN", where=_WHERE, hint=f"give {name} in s")
    return x


def _window(result, t0, t1) -> np.ndarray:
    """Bool mask (T,) of ``t0 <= t <= t1``; bounds validated."""
    t0 = _check_bound(t0, "t0")
    t1 = _check_bound(t1, "t1")
    if t0 > t1:
        raise DimensionError(f"window t0={t0:g} s > t1={t1:g} s", where=_WHERE,
                             hint="give a window with t0 <= t1")
    t = _time(result)
    return (t >= t0) & (t <= t1)


def _rms(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Column RMS of ``x[mask]``; NaN columns when the window is empty."""
    if not np.any(mask):
        return np.full(x.shape[1], np.nan)
    return np.sqrt(np.mean(np.square(x[mask]), axis=0))


def _max_abs(x: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Column max of ``|x[mask]|``; NaN columns when the window is empty."""
    if not np.any(mask):
        return np.full(x.shape[1], np.nan)
    return np.max(np.abs(x[mask]), axis=0)


def _check_joint(joint, nv: int) -> int:
    if isinstance(joint, (bool, np.bool_)) or not isinstance(joint, (int, np.integer)):
        raise DimensionError(f"joint index {joint!r} is not an integer", where=_WHERE,
                             hint=f"give a joint index in 0..{nv - 1} (nv = {nv})")
    if not 0 <= int(joint) < nv:
        raise DimensionError(f"joint index {int(joint)} is out of range, expected 0 <= joint < "
                             f"{nv}", where=_WHERE,
                             hint=f"give a joint index in 0..{nv - 1} (nv = {nv})")
    return int(joint)


def _check_tol(tol) -> float:
    try:
        x = float(tol)
    except (TypeError, ValueError):
        raise DimensionError(f"tol={tol!r} is not a number", where=_WHERE,
                             hint="give the tolerance in N·m") from None
    if not (math.isfinite(x) and x >= 0.0):
        raise DimensionError(f"tol={x!r} is not a finite non-negative number", where=_WHERE,
                             hint="give the tolerance in N·m, tol >= 0")
    return x


# --------------------------------------------------------------------------- tracking errors
def joint_error(result) -> np.ndarray:
    """Joint-space tracking error ``e = q - q_d``.

    Parameters
    ----------
    result : Result
        A run with ``q``, ``q_d`` of shape (T, nq) and ``v`` of shape (T, nv).

    Returns
    -------
    numpy.ndarray
        (T, nv) error, rad.

    On a robot with nq != nv (a continuous joint's (cos, sin)) the error lives on the
    configuration manifold and needs the robot's model: a :class:`~ftpf.results.Result` gives
    it (:attr:`~ftpf.results.Result.e_q`, ``pin.difference`` with the model of the run's
    scenario); this module itself needs numpy only.

    Raises
    ------
    DimensionError
        If the arrays are not time-first with T rows, or nq != nv and ``result`` cannot give
        its error on the manifold.
    """
    q = _series(result, "q")
    q_d = _series(result, "q_d")
    v = _series(result, "v")
    if q_d.shape != q.shape:
        raise DimensionError(f"result.q_d has shape {q_d.shape}, expected {q.shape} like "
                             "result.q", where=f"{_WHERE}.joint_error",
                             hint="q and q_d are sampled on the same ticks")
    if q.shape[1] == v.shape[1]:
        return q - q_d
    if isinstance(getattr(type(result), "e_q", None), property):  # a Result: it has the robot
        return result.e_q
    raise DimensionError(f"joint errors on robots with nq != nv (here nq = {q.shape[1]}, nv = {v.shape[1]}) "
                         "need pin.difference and the robot's model", where=f"{_WHERE}.joint_error",
                         hint="pass the Result (its e_q uses the model of its scenario), or compute "
                              "pin.difference(model, q_d, q) per sample")


def rms_joint_error(result, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
    """RMS of the joint error per joint over the window ``[t0, t1]``.

    Parameters
    ----------
    result : Result
        The run.
    t0, t1 : float
        Window bounds, s, inclusive.

    Returns
    -------
    numpy.ndarray
        (nv,) RMS error, rad; NaN if the window holds no sample.
    """
    mask = _window(result, t0, t1)
    return _rms(joint_error(result), mask)


def max_joint_error(result, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
    """Maximum ``|q - q_d|`` per joint over the window ``[t0, t1]``.

    Returns
    -------
    numpy.ndarray
        (nv,) maximum absolute error, rad; NaN if the window holds no sample.
    """
    mask = _window(result, t0, t1)
    return _max_abs(joint_error(result), mask)


def force_error(result) -> np.ndarray:
    """Contact-force tracking error ``f_c - f_d``.

    Returns
    -------
    numpy.ndarray
        (T, k) error, N (or N·m for joint-space constraints); k = 0 without constraints.
    """
    f_c = _series(result, "f_c")
    f_d = _series(result, "f_d")
    if f_c.shape != f_d.shape:
        raise DimensionError(f"result.f_d has shape {f_d.shape}, expected {f_c.shape} like "
                             "result.f_c", where=f"{_WHERE}.force_error",
                             hint="f_c and f_d have one column per constraint row")
    return f_c - f_d


def rms_force_error(result, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
    """RMS of the force error per constraint row over ``[t0, t1]``.

    Returns
    -------
    numpy.ndarray
        (k,) RMS error, N; NaN if the window holds no sample.
    """
    mask = _window(result, t0, t1)
    return _rms(force_error(result), mask)


def max_force_error(result, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
    """Maximum ``|f_c - f_d|`` per constraint row over ``[t0, t1]``.

    Returns
    -------
    numpy.ndarray
        (k,) maximum absolute error, N; NaN if the window holds no sample.
    """
    mask = _window(result, t0, t1)
    return _max_abs(force_error(result), mask)


def force_overshoot(result, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
    """The largest force overshoot per constraint row over ``[t0, t1]``: ``max (f_c - f_d) /
    |f_d|`` over the samples where ``|f_d| > 0`` (0.2 is 20 % above the reference force; a run
    that never pushes more than asked gives a negative number).

    Returns
    -------
    numpy.ndarray
        (k,) overshoot, a fraction of f_d; NaN if the window holds no sample with f_d ≠ 0.
    """
    e, f_d = force_error(result), _series(result, "f_d")
    mask = _window(result, t0, t1)[:, None] & (np.abs(f_d) > 0.0) & np.isfinite(e)
    ratio = np.where(mask, e / np.where(mask, np.abs(f_d), 1.0), -np.inf)
    out = np.max(ratio, axis=0, initial=-np.inf)
    return np.where(np.isfinite(out), out, np.nan)


# --------------------------------------------------------------------------- fault estimate
def fault_estimate_error(result) -> np.ndarray:
    """Fault-estimate error ``fault_hat - fault``.

    Returns
    -------
    numpy.ndarray
        (T, nv) error, N·m; NaN where the controller has no estimate.
    """
    fault = _series(result, "fault")
    fault_hat = _series(result, "fault_hat")
    if fault_hat.shape != fault.shape:
        raise DimensionError(f"result.fault_hat has shape {fault_hat.shape}, expected "
                             f"{fault.shape} like result.fault",
                             where=f"{_WHERE}.fault_estimate_error",
                             hint="both have one column per velocity coordinate")
    return fault_hat - fault


def fault_onset(result, joint: int | None = None) -> float | None:
    """First time the true fault is non-zero, s.

    Parameters
    ----------
    result : Result
        The run.
    joint : int, optional
        Joint index in ``0..nv-1``; all joints when omitted (the earliest onset).

    Returns
    -------
    float or None
        The onset, s, or None if the true fault is zero throughout.
    """
    return _onset(result, joint)


def _onset(result, joint: int | None) -> float | None:
    t = _time(result)
    fault = _series(result, "fault")
    if joint is not None:
        fault = fault[:, [_check_joint(joint, fault.shape[1])]]
    rows = np.flatnonzero(np.any(fault != 0.0, axis=1))
    return float(t[rows[0]]) if rows.size else None


def faulty_joints(result) -> list[int]:
    """Indices of the joints whose true fault is non-zero at some sample."""
    fault = _series(result, "fault")
    return [int(j) for j in np.flatnonzero(np.any(fault != 0.0, axis=0))]


def _after_onset(result, joint, tol, onset):
    """(times since onset, |error| after onset), or None when there is no onset/no sample."""
    tol = _check_tol(tol)
    err = fault_estimate_error(result)
    j = _check_joint(joint, err.shape[1])
    if onset is None:
        onset = _onset(result, j)
        if onset is None:
            return None
    onset = _check_bound(onset, "onset")
    t = _time(result)
    after = t >= onset
    if not np.any(after):
        return None
    # NaN (no estimate) compares False with <=, so it counts as "not within tol".
    within = np.abs(err[after, j]) <= tol
    return t[after] - onset, within


def fault_lock_time(result, joint: int, *, tol: float, onset: float | None = None) -> float | None:
    """Time after the onset from which the fault estimate stays within ``tol`` to the end.

    The estimate is *locked* from the first sample ``s`` after which every sample (``s``
    included) has ``|fault_hat - fault| <= tol`` on ``joint``.

    Parameters
    ----------
    result : Result
        The run.
    joint : int
        Joint index in ``0..nv-1``.
    tol : float
        Tolerance on the estimate error, N·m, ``>= 0``.
    onset : float, optional
        Fault onset, s. Default: the first time the true fault on ``joint`` is non-zero.

    Returns
    -------
    float or None
        Lock time relative to the onset, s; ``0.0`` if the estimate is within ``tol`` from the
        first sample at or after the onset on. None if it never locks (the last sample is out
        of tolerance, or NaN: a controller without an observer), if the true fault on
        ``joint`` is never non-zero and no ``onset`` is given, or if no sample lies at or
        after the onset.

    Raises
    ------
    DimensionError
        For a joint index out of range, a negative or non-finite ``tol``, or a NaN onset.
    """
    found = _after_onset(result, joint, tol, onset)
    if found is None:
        return None
    since, within = found
    bad = np.flatnonzero(~within)
    if bad.size == 0:
        return 0.0
    if bad[-1] == within.size - 1:
        return None
    return float(since[bad[-1] + 1])


def first_within_time(result, joint: int, *, tol: float,
                      onset: float | None = None) -> float | None:
    """First time after the onset at which the fault estimate is within ``tol``.

    Unlike :func:`fault_lock_time` the estimate need not stay within ``tol`` afterwards.

    Parameters
    ----------
    result : Result
        The run.
    joint : int
        Joint index in ``0..nv-1``.
    tol : float
        Tolerance on ``|fault_hat - fault|``, N·m, ``>= 0``.
    onset : float, optional
        Fault onset, s. Default: the first time the true fault on ``joint`` is non-zero.

    Returns
    -------
    float or None
        Time relative to the onset, s; None if the estimate is never within ``tol`` after the
        onset (or is NaN), or if there is no onset (see :func:`fault_lock_time`).
    """
    found = _after_onset(result, joint, tol, onset)
    if found is None:
        return None
    since, within = found
    good = np.flatnonzero(within)
    return float(since[good[0]]) if good.size else None


# --------------------------------------------------------------------------- other metrics
def final_critic_weights(result) -> np.ndarray:
    """Critic weights at the last sample.

    Returns
    -------
    numpy.ndarray
        (N,) weights; empty if the controller has no critic (N = 0), NaN if the run has no
        sample.
    """
    W_K = _series(result, "W_K")
    if W_K.shape[0] == 0:
        return np.full(W_K.shape[1], np.nan)
    return W_K[-1].copy()


def peak_torque(result, t0: float = PEAK_TORQUE_START, t1: float = np.inf) -> np.ndarray:
    """Maximum ``|tau|`` per joint over ``[t0, t1]``.

    Parameters
    ----------
    result : Result
        The run.
    t0, t1 : float
        Window bounds, s, inclusive; by default the first :data:`PEAK_TORQUE_START` s are left
        out.

    Returns
    -------
    numpy.ndarray
        (nv,) peak commanded torque, N·m; NaN if the window holds no sample.
    """
    mask = _window(result, t0, t1)
    return _max_abs(_series(result, "tau"), mask)


def max_abs_phi(result) -> float:
    """Largest constraint violation ``max |Phi(q)|`` over all samples and rows.

    Returns
    -------
    float
        The violation (m, or rad for joint-space constraints); 0.0 if there is no constraint
        (k = 0), NaN if the run has no sample.
    """
    phi = _series(result, "phi")
    if phi.shape[1] == 0:
        return 0.0
    if phi.shape[0] == 0:
        return float("nan")
    return float(np.max(np.abs(phi)))


# --------------------------------------------------------------------------- summary
def _floats(x) -> list[float]:
    return [float(v) for v in np.asarray(x, dtype=float).ravel()]


def _window_metrics(result, e_q, e_f, t0: float, t1: float) -> dict:
    """Tracking metrics over [t0, t1]; an inverted window is treated as empty."""
    t = _time(result)
    mask = (t >= t0) & (t <= t1)
    return {
        "t0": float(t0), "t1": float(t1), "samples": int(np.count_nonzero(mask)),
        "rms_joint_error": _floats(_rms(e_q, mask)),
        "max_joint_error": _floats(_max_abs(e_q, mask)),
        "rms_force_error": _floats(_rms(e_f, mask)),
        "max_force_error": _floats(_max_abs(e_f, mask)),
    }


def summary(result, *, fault_onset: float | None = None,
            windows: Mapping[str, tuple[float, float]] | None = None,
            fault_tol: float = 0.5) -> dict:
    """The metrics of a run as a JSON-serialisable dict of plain floats, ints, lists.

    Parameters
    ----------
    result : Result
        The run (a short, diverged run is fine: windows it never reached give NaN).
    fault_onset : float, optional
        Fault onset, s. Default: the first time any joint's true fault is non-zero.
    windows : mapping of str to (float, float), optional
        Named windows ``{name: (t0, t1)}`` (s) for the tracking metrics, replacing the
        defaults: ``"pre"`` = [:data:`PRE_FAULT_START`, onset] and ``"post"`` =
        [onset + :data:`POST_FAULT_DELAY`, end] when an onset is known, else ``"all"``.
        A default window that is inverted (a fault before :data:`PRE_FAULT_START`) is empty.
    fault_tol : float
        Tolerance of the lock time, N·m.

    Returns
    -------
    dict
        ``success`` (bool), ``message`` (str), ``duration`` (last t, s; NaN if no sample),
        ``nv``, ``k``, ``N`` (ints), ``fault_onset`` (s or None), ``faulty_joints`` (list of
        int), ``windows`` ({name: {t0, t1, samples, rms_joint_error, max_joint_error,
        rms_force_error, max_force_error}}, lists of nv or k floats), ``fault_tol``,
        ``rms_fault_estimate_error`` and ``lock_time`` (one entry per faulty joint: RMS of
        ``fault_hat - fault`` over [onset + :data:`POST_FAULT_DELAY`, end], and the
        :func:`fault_lock_time` with ``fault_tol``, s after that joint's onset or None),
        ``final_W_K`` (N floats), ``peak_torque`` (nv floats, after :data:`PEAK_TORQUE_START`
        s), ``max_abs_phi`` (float). NaN marks a metric with no sample; ``json.dumps``
        writes it as ``NaN``.

    Raises
    ------
    DimensionError
        For a user window with ``t0 > t1`` or a NaN bound, a NaN ``fault_onset`` or a bad
        ``fault_tol``.
    """
    t = _time(result)
    e_q = joint_error(result)
    e_f = force_error(result)
    e_fault = fault_estimate_error(result)
    fault_tol = _check_tol(fault_tol)
    W_K = _series(result, "W_K")
    nv, k, N = e_q.shape[1], e_f.shape[1], W_K.shape[1]

    joints = faulty_joints(result)
    given_onset = fault_onset is not None
    onset = _check_bound(fault_onset, "fault_onset") if given_onset else _onset(result, None)

    if windows is None:
        if onset is None:
            bounds = {"all": (-np.inf, np.inf)}
        else:
            bounds = {"pre": (PRE_FAULT_START, onset), "post": (onset + POST_FAULT_DELAY, np.inf)}
    else:
        if not isinstance(windows, Mapping):
            raise DimensionError(f"windows is a {type(windows).__name__}, expected a mapping "
                                 "{name: (t0, t1)}", where=f"{_WHERE}.summary",
                                 hint="e.g. windows={'steady': (5.0, 10.0)}")
        bounds = {}
        for name, pair in windows.items():
            try:
                t0, t1 = pair
            except (TypeError, ValueError):
                raise DimensionError(f"window {name!r} is {pair!r}, expected (t0, t1)",
                                     where=f"{_WHERE}.summary", hint="bounds in s") from None
            _window(result, t0, t1)  # validates the bounds
            bounds[str(name)] = (float(t0), float(t1))

    out_windows = {name: _window_metrics(result, e_q, e_f, t0, t1)
                   for name, (t0, t1) in bounds.items()}

    rms_fault, lock = [], []
    for j in joints:
        j_onset = onset if given_onset else _onset(result, j)
        post = t >= j_onset + POST_FAULT_DELAY
        rms_fault.append(float(_rms(e_fault[:, [j]], post)[0]))
        lock.append(fault_lock_time(result, j, tol=fault_tol, onset=j_onset))

    return {
        "success": bool(result.success),
        "message": str(result.message),
        "duration": float(t[-1]) if t.size else float("nan"),
        "nv": int(nv), "k": int(k), "N": int(N),
        "fault_onset": None if onset is None else float(onset),
        "faulty_joints": joints,
        "windows": out_windows,
        "fault_tol": fault_tol,
        "rms_fault_estimate_error": rms_fault,
        "lock_time": lock,
        "final_W_K": _floats(final_critic_weights(result)),
        "peak_torque": _floats(_max_abs(_series(result, "tau"), t >= PEAK_TORQUE_START)),
        "max_abs_phi": max_abs_phi(result),
    }
