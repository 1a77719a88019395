"""Fault diagnosis of a finished run: detection, isolation, kind and size, independent of the controller.

The residual
------------
A generalized-momentum observer (De Luca and Mattone) on the run's *nominal* model (the model
the controllers get, :func:`ftpf.run.build.nominal_robot`: the plant's with its link masses off
by ``controller.model_mass_error``; the plant's own only with ``controller.model = "exact"``),
fed with the logged measurements only. With the plant of :mod:`ftpf.plant.simulator`,

    M(q) a + C(q, v) v + g(q) = tau_s - F_a + J_Phi(q)^T lambda,   lambda = -f_c,

where tau_s is the commanded torque u saturated at the model's effort limits (when
``simulation.effort_limits = "saturate"``; u itself otherwise), F_a the actuator fault and f_c
the measured contact force; with p = M(q) v and Mdot = C + C^T,

    dp/dt = tau_s - J_Phi^T f_c + C^T v - g - F_a .

The residual is

    r(t) = K_O [ int_0^t (tau_s - J_Phi^T f_c + C^T v - g - r) ds - (p(t) - p(0)) ],

so that dr/dt = K_O (F_a - r): r is F_a through the first-order lag K_O / (s + K_O), per joint,
without accelerations (r > 0 where the joint loses torque, the sign of F_a). On the log's grid
t_k (spacing dt, a = exp(-K_O dt)) it is the exact discretisation of that lag under the zero-order
hold of the torque,

    r_k = a r_{k-1} + (1 - a) [ b_{k-1} - (p_k - p_{k-1}) / dt ],   b = tau_s - J_Phi^T f_c + C^T v - g,

with M and C^T v - g (the Lagrangian's gradient) of the nominal model at every sample (the
compiled chain kernels, :mod:`ftpf.analysis.momentum`) and J_Phi of the run's environment
(evaluated every ``jacobian_period`` and interpolated: it changes slowly with q). The log holds
the plant's true states; the diagnosis first adds the scenario's measurement noise
(``[noise]``: q, v, f_c, drawn from the run's seed) so that it sees what the sensors would.

Model error
-----------
With the nominal model the residual of a fault-free run is not zero: the fair protocol's model
scales each body's mass and rotational inertia by s_i, and the inverse dynamics is linear in
each body's inertial parameters, so

    r = K_O/(s + K_O) [ F_a + sum_i c_i tau_i(q, v, a) ] + noise,   c_i = 1/s_i - 1,

with tau_i the joint torque body i's own motion needs on the nominal model (:func:`ftpf.model.chain.body_torques`,
Pinocchio's joint-torque regressor times body i's parameters). The c_i are fitted by ridge least squares (the
prior c_i ~ N(0, 0.3^2)) on a window taken as fault-free, [arm_time, arm_time + fit_duration)
(the start-up transient left out), with the regressors evaluated on a zero-phase low-pass of v
(an instrument: on the noisy v their noise M_i dv/dt is the residual's own, and the fit would
cancel noise instead of model error); the compensated residual r - sum_i c_i H[tau_i], the
regressors on the measured v (a from its forward difference), is what the detector and the fits
see; ``Diagnosis.model_scale`` gives 1 + c_i. After a joint is found faulty the c_i are fitted
again without that joint's data from its onset (:func:`refit`). The fit's posterior covariance
S gives each joint's deviation of the model error's remainder, sqrt(phi_j^T S phi_j), which the
detector's level adds (``BAND_SIGMAS`` of it): it grows where a body the fit window hardly moved
is excited later. A fault already active in the fit window is taken for model error.

Detection, isolation, kind and size
-----------------------------------
Detection: |r_f,j| > h_j + 3 sqrt(phi_j^T S phi_j) for ``persistence`` seconds, r_f the compensated residual through a
first-order low-pass at ``filter_cutoff``, armed at the end of the fit window; h_j from a
calibration on fault-free runs (:func:`calibrate`: the Rice rate of up-crossings of a Gaussian
process, nu(h) = sigma' / (pi sigma) exp(-h^2 / (2 sigma^2)), set to the target false-alarm rate
shared by the joints, and at least ``margin`` times the largest fault-free |r_f|), or, without
one, the same Rice level from this run's fit window times ``uncalibrated_margin``. The momentum
residual is decoupled (r_j is F_a,j alone): each joint whose residual crosses is one finding
(isolation), listed by detection time; the strongest crossing is taken first and the model error
refitted without it, and a crossing no fault profile explains (its best fit below the threshold)
or one that comes with a stronger one and then stays below its threshold is a transient, said
in the notes and never reported as a fault; the joint's detector then looks on, from where its
residual is back under its level (a lost contact's transient does not hide a later fault).
Onset: the last time before the crossing where |r_f,j| was inside the noise band (2 sigma_j),
then refined as a parameter of the kind's fit.
Kind: each candidate profile (constant, ramp with or without its saturation, sinusoid,
intermittent, loss of effectiveness kappa u_j), passed through the same lag, is fitted by least
squares to r_j on [onset - 0.2 s, onset + kind_window]; the Bayesian information criterion
BIC = n_e ln(RSS / n) + k ln(n_e) (n_e = n K_O dt / 2 independent samples of the lag's coloured
noise) picks the kind, and the BIC weights give the confidence; standard uncertainties come from
the fit's covariance s^2 (J^T J)^-1 n / n_e. A lock holds the joint by a constraint of the plant
(its reaction is not in f_c, so the residual shows it): it is told by its kinematics, v_j at the
noise level and q_j constant after the detection while the reference moves, and its size is the
held angle.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from .._io import atomic_write_text
from ..errors import DiagnosisError, FtpfError

__all__ = [
    "KINDS",
    "Calibration",
    "Diagnosis",
    "DiagnosisError",
    "DiagnosisSettings",
    "Finding",
    "Residual",
    "calibrate",
    "calibrate_diagnosis",
    "calibration_from_dict",
    "detector_scores",
    "diagnose",
    "diagnose_run",
    "is_fault_free",
    "load_calibration",
    "refit",
    "residual",
]

log = logging.getLogger(__name__)

#: the kinds a finding can have (the fault specs' kinds; bias and step are "constant")
KINDS = ("constant", "ramp", "sinusoid", "intermittent", "loss_of_effectiveness", "lock")

#: the fault specs' kinds as the diagnosis names them
SPEC_KIND = {"bias": "constant", "step": "constant", "ramp": "ramp", "sinusoid": "sinusoid",
             "intermittent": "intermittent", "loss_of_effectiveness": "loss_of_effectiveness", "lock": "lock"}

CALIBRATION_FORMAT = "ftpf-diagnosis-calibration-1"

#: s of data before the change-point estimate that the kind fits include (the onset is fitted)
PRE_ONSET = 0.2
#: the noise band of the change-point estimate, in standard deviations of r_f
ONSET_BAND = 2.0
#: a lock: RMS of the measured v_j below this many velocity-noise deviations plus LOCK_V_FLOOR
LOCK_V_SIGMAS = 4.0
LOCK_V_FLOOR = 1e-3  # rad/s
#: ... while the reference, or the joint before the onset, moves at least this many times faster (RMS)
LOCK_REF_RATIO = 2.0
#: at most about this many samples of the residual enter a kind's least squares
FIT_SAMPLES = 2000
#: s, the shortest rise of a ramp to its limit the fits consider (a faster one is a step)
MIN_RAMP_TIME = 0.1
#: s after the detection left out of the lock's velocity test (the impact and the lag)
LOCK_SETTLE = 0.05


# ---------------------------------------------------------------------------- settings
@dataclass(frozen=True)
class DiagnosisSettings:
    """How a run is diagnosed (every field checked when made; units in the comments)."""

    observer_gain: float = 50.0       # 1/s, K_O of the momentum observer
    filter_cutoff: float = 10.0       # Hz, low-pass of the residual before its threshold
    arm_time: float = 0.5             # s, start of the model-error fit (the start-up transient left out)
    fit_duration: float = 2.5         # s, the fault-free window of the model-error fit; armed at its end
    false_alarm_rate: float = 1.0     # per hour, all joints together (calibration)
    persistence: float = 0.005        # s, how long |r_f| stays above its threshold to detect
    margin: float = 1.25              # a calibrated threshold is at least this x the largest fault-free |r_f|
    uncalibrated_margin: float = 2.0  # without a calibration: this x the Rice level of the run's fit window
    kind_window: float = 10.0         # s after the onset, the data the kind and size are fitted on
    measurement_noise: bool = True    # add the scenario's [noise] to the logged (true) states
    jacobian_period: float = 0.01     # s, J_Phi evaluated this often, interpolated between
    basis_cutoff: float = 5.0         # Hz, zero-phase low-pass of v for the model-error regressors
    lost_tracking: float = 1.0        # rad, a |q - q_d| beyond which the controller has lost the arm: a
                                      # detector firing later is a note, unless it is the first to fire

    #: the fields a calibration's thresholds depend on (a diagnosis with a calibration uses its values)
    DETECTION = ("observer_gain", "filter_cutoff", "arm_time", "fit_duration", "persistence", "measurement_noise",
                 "jacobian_period", "basis_cutoff")

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "measurement_noise":
                if not isinstance(value, bool):
                    raise DiagnosisError(f"measurement_noise = {value!r} is not true or false",
                                         where="DiagnosisSettings", hint="True adds the scenario's [noise]")
                continue
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            low = 0.0 if f.name in ("arm_time",) else None
            if not ok or (value < 0 if low is not None else value <= 0):
                raise DiagnosisError(f"{f.name} = {value!r} must be a finite number "
                                     f"{'>= 0' if low is not None else '> 0'}", where="DiagnosisSettings",
                                     hint=f"the default is {f.default!r}")
            object.__setattr__(self, f.name, float(value))
        if self.margin < 1.0 or self.uncalibrated_margin < 1.0:
            raise DiagnosisError(f"margin = {self.margin:g} and uncalibrated_margin = {self.uncalibrated_margin:g} "
                                 "must be >= 1", where="DiagnosisSettings", hint="a factor above the measured level")

    @property
    def armed_at(self) -> float:
        """s, when the detector is armed: the end of the model-error fit window."""
        return self.arm_time + self.fit_duration

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict, where: str = "DiagnosisSettings") -> DiagnosisSettings:
        allowed = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - allowed)
        if unknown:
            raise DiagnosisError(f"unknown settings {unknown}", where=where, hint=f"allowed: {sorted(allowed)}")
        return cls(**data)


# ---------------------------------------------------------------------------- the residual
@dataclass(frozen=True)
class Residual:
    """The momentum residual of a run (time first, (T, nv) arrays in N·m)."""

    t: np.ndarray            # (T,) s
    raw: np.ndarray          # the nominal model's residual, before the model-error compensation
    phi: np.ndarray          # (T, nv, n_bodies) each body's nominal inverse dynamics through the lag, N·m
    phi_fit: np.ndarray      # the same from the low-passed v: what the body scales are fitted on
    r: np.ndarray            # compensated: F_a through the observer's lag, plus noise
    r_f: np.ndarray          # r through the detection low-pass
    q: np.ndarray            # (T, nq) what the diagnosis measured (true states plus the scenario's noise)
    v: np.ndarray            # (T, nv)
    v_d: np.ndarray          # (T, nv) the reference's velocity
    u: np.ndarray            # (T, nv) the saturated commanded torque tau_s
    model_scale: np.ndarray  # (n_bodies,) fitted true / nominal scale of each body, 1 + c_i
    band: np.ndarray         # (T, nv) N·m, the deviation of the model error's remainder (the fit's uncertainty)
    joint_names: tuple
    q_index: tuple           # the q column of each joint's angle (-1 for a joint of several coordinates)
    noise_v: np.ndarray      # (nv,) rad/s, the velocity-noise deviation added (0 without)
    fit_window: tuple        # (t0, t1) s of the model-error fit
    robot_id: dict           # name, nv, hash of the plant's robot
    settings: DiagnosisSettings

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t)))

    @property
    def lag(self) -> float:
        """a = exp(-K_O dt), the observer's pole on the log's grid."""
        return math.exp(-self.settings.observer_gain * self.dt)


def _observe(x: np.ndarray, a: float) -> np.ndarray:
    """x (T, ...) through the observer's lag as the residual sees it: y_k = a y_{k-1} + (1 - a) x_{k-1}, y_0 = 0."""
    # the kernels are imported here and below, with the first residual: not with the module
    from . import momentum

    shifted = np.concatenate([np.zeros_like(x[:1]), x[:-1]], axis=0)
    return momentum.lfilter([1.0 - a], [1.0, -a], shifted)


def _smooth(x: np.ndarray, cutoff: float, dt: float) -> np.ndarray:
    """x (T, ...) through a zero-phase second-order Butterworth low-pass at ``cutoff`` Hz (x itself
    when the cutoff is at or above the log's Nyquist frequency or the log is too short)."""
    from . import momentum

    nyquist = 0.5 / dt
    if cutoff >= 0.95 * nyquist or len(x) < 16:
        return x.copy()
    b, a = momentum.butter2(cutoff / nyquist)
    return momentum.filtfilt(b, a, x, padlen=min(len(x) - 1, 3 * max(len(a), len(b))))


def _low_pass(x: np.ndarray, cutoff: float, dt: float) -> np.ndarray:
    from . import momentum

    b = math.exp(-2.0 * math.pi * cutoff * dt)
    zi = (x[:1] * b)  # start at the first sample's value
    return momentum.lfilter([1.0 - b], [1.0, -b], x, zi=zi)


def robot_identity(robot, constraint) -> dict:
    """The robot a calibration is tied to: its name, nq, nv, joint names and a hash of the
    plant's model (joint kinds and placements, masses, levers, inertias, effort limits, gravity)
    and of the environment's kind."""
    model = robot.model
    h = hashlib.sha256()
    h.update(f"{model.nq} {model.nv} {type(constraint).__name__} {getattr(constraint, 'name', '')}".encode())
    for j in range(1, model.njoints):
        h.update(f"{model.names[j]} {model.joints[j].shortname()}".encode())
        h.update(np.round(model.jointPlacements[j].homogeneous, 9).tobytes())
        inertia = model.inertias[j]
        h.update(np.round(np.r_[inertia.mass, inertia.lever, inertia.inertia.ravel()], 9).tobytes())
    h.update(np.round(np.asarray(model.gravity.linear, dtype=float), 9).tobytes())
    return {"name": robot.name, "nq": int(model.nq), "nv": int(model.nv),
            "joints": [model.names[j] for j in range(1, model.njoints)], "hash": h.hexdigest()[:16]}


def _check_result(result) -> None:
    from ..results import ARRAY_NAMES

    where = f"run '{result.scenario.get('name', '?')}'" if isinstance(result.scenario, dict) else "run"
    missing = [n for n in ARRAY_NAMES if not isinstance(getattr(result, n, None), np.ndarray)]
    if missing or not isinstance(result.scenario, dict) or not result.scenario:
        what = f"no {', '.join(missing)} arrays" if missing else "no scenario"
        raise DiagnosisError(f"cannot diagnose this run: {what}", where=where,
                             hint="give a Result from ftpf.simulate or a .npz written by ftpf run")
    if len(result.t) < 3:
        raise DiagnosisError(f"the run has {len(result.t)} samples", where=where,
                             hint="a run of several seconds is needed")


def _finite_prefix(result) -> int:
    """Samples up to the first non-finite q, v, tau or f_c (a diverged run's tail)."""
    ok = np.ones(len(result.t), dtype=bool)
    for name in ("q", "v", "tau", "f_c", "v_d"):
        a = getattr(result, name)
        ok &= np.all(np.isfinite(a), axis=1) if a.shape[1] else True
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else len(result.t)


def residual(result, settings: DiagnosisSettings | None = None) -> Residual:
    """The compensated momentum residual of ``result`` (see the module docstring)."""
    import pinocchio as pin

    from ..model.chain import unsupported_joint
    from ..run.build import build_environment, nominal_robot
    from ..run.noise import MeasurementNoise
    from ..run.violations import effort_limit
    from ..scenario.schema import from_result
    from . import momentum

    settings = settings or DiagnosisSettings()
    _check_result(result)
    name = result.scenario.get("name", "?")
    where = f"run '{name}'"
    try:
        scenario = from_result(result)
    except FtpfError as exc:
        raise DiagnosisError(f"its scenario cannot be rebuilt: {exc.what}", where=where, hint=exc.hint) from None
    robot, constraint = build_environment(scenario)
    nominal = nominal_robot(scenario, robot)
    model = nominal.model
    reason = unsupported_joint(model, continuous=True)
    if reason:
        raise DiagnosisError(f"the residual's kernels cannot take the robot '{robot.name}': {reason}", where=where,
                             hint="the diagnosis takes chains and trees of 1-DoF joints, as the compiled backend")
    nq, nv = model.nq, model.nv
    if result.q.shape[1] != nq or result.v.shape[1] != nv:
        raise DiagnosisError(f"q has {result.q.shape[1]} and v {result.v.shape[1]} columns, the scenario's robot "
                             f"'{robot.name}' has nq = {nq}, nv = {nv}", where=where,
                             hint="the file's scenario and arrays do not belong together; run it again")
    n = _finite_prefix(result)
    t = np.asarray(result.t[:n], dtype=float)
    if n < 3 or t[-1] < settings.armed_at + settings.persistence:
        raise DiagnosisError(f"the run lasts {t[-1] if n else 0:g} s, the detector is armed at "
                             f"{settings.armed_at:g} s (arm_time {settings.arm_time:g} s + fit_duration "
                             f"{settings.fit_duration:g} s of model-error fit)", where=where,
                             hint="a longer run, or shorter DiagnosisSettings(arm_time=..., fit_duration=...)")
    q, v = np.array(result.q[:n], dtype=float), np.array(result.v[:n], dtype=float)
    f_c, u_cmd = np.array(result.f_c[:n], dtype=float), np.array(result.tau[:n], dtype=float)
    k = f_c.shape[1]
    noise_v = np.zeros(nv)
    if settings.measurement_noise:
        noise = MeasurementNoise.from_spec(scenario.noise, robot.model, constraint.k, scenario.simulation.seed)
        if noise is not None and k == constraint.k:
            draw = noise.draws(n)  # the draws of the loop's ticks, in order
            dq = draw[:, :nv]
            q = q + dq if nq == nv else np.array([pin.integrate(robot.model, a, b) for a, b in zip(q, dq)])
            v = v + draw[:, nv:2 * nv]
            f_c = f_c + draw[:, 2 * nv:]
            noise_v = np.asarray(noise.std_v, dtype=float).copy()
    limit = effort_limit(robot.model)
    u = np.clip(u_cmd, -limit, limit) if scenario.simulation.effort_limits == "saturate" else u_cmd
    dt = float(np.median(np.diff(t)))
    a_lag = math.exp(-settings.observer_gain * dt)

    # J_Phi every jacobian_period, interpolated (it changes slowly with q)
    every = max(1, round(settings.jacobian_period / dt))
    idx = np.unique(np.r_[np.arange(0, n, every), n - 1])
    if k and getattr(constraint, "record", None) is not None:  # a scalar kind: one kernel call
        frame = getattr(constraint, "frame_id", robot.tool_frame_id)
        Js = momentum.sample_jacobians(robot.model, frame, constraint.record, q[idx], v[idx])[:, None, :]
    elif k:
        cdata = robot.create_data()
        Js = np.array([np.asarray(constraint.calc(cdata, q[i], v[i]).J, dtype=float).reshape(constraint.k, nv)
                       for i in idx])
    else:
        Js = np.zeros((len(idx), 0, nv))
    J = np.empty((n, k, nv))
    for r_ in range(k):
        for c_ in range(nv):
            J[:, r_, c_] = np.interp(t, t[idx], Js[:, r_, c_])
    # f_c at t_k is measured under the torque held since t_{k-1}: the interval's contact force
    f_held = np.concatenate([f_c[1:], f_c[-1:]], axis=0)
    ext = u - np.einsum("tkv,tk->tv", J, f_held)

    # the nominal model's momentum and b = C^T v - g, and each body's inverse dynamics
    # each body's inverse dynamics twice: on the measured v (a from its forward difference, as the
    # momentum's), which is subtracted, and on a zero-phase low-pass of v, on which the c_i are fitted
    # (an instrument: on the noisy v the regressors' noise M_i dv / dt is the residual's own, and the
    # fit would cancel noise instead of model error; the low-pass alone would smear a lock's impact
    # to before its onset)
    v_s = _smooth(v, settings.basis_cutoff, dt)
    acc_s = np.gradient(v_s, t, axis=0)
    acc = np.zeros((n, nv))
    acc[:-1] = np.diff(v, axis=0) / np.diff(t)[:, None]
    # the nominal model's M, b = C^T v - g and body torques at every sample, in one kernel call
    M, b, tau_body, tau_smooth = momentum.sample_terms(model, q, v, acc, v_s, acc_s)
    p = np.einsum("tij,tj->ti", M, v)  # the momentum M(q) v
    x = np.empty((n, nv))
    x[:-1] = ext[:-1] + b[:-1] - np.diff(p, axis=0) / np.diff(t)[:, None]
    x[-1] = x[-2] if n > 1 else 0.0
    raw = _observe(x, a_lag)  # _observe shifts by one sample: x[k-1] drives r[k]
    phi = _observe(tau_body, a_lag)  # (n, nv, nb)
    phi_fit = _observe(tau_smooth, a_lag)

    fit = np.zeros((n, nv), dtype=bool)
    fit[(t >= settings.arm_time) & (t < settings.armed_at)] = True
    c, cov = _fit_model_error(raw, phi_fit, fit, a_lag)
    r = raw - phi @ c
    r_f = _low_pass(r, settings.filter_cutoff, dt)
    q_index = tuple(int(model.joints[j].idx_q) if model.joints[j].nq == 1 else -1 for j in range(1, model.njoints)
                    for _ in range(model.joints[j].nv))
    joint_names = tuple(model.names[j] for j in range(1, model.njoints) for _ in range(model.joints[j].nv))
    return Residual(t=t, raw=raw, phi=phi, phi_fit=phi_fit, r=r, r_f=r_f, q=q, v=v, v_d=np.array(result.v_d[:n], dtype=float), u=u,
                    model_scale=1.0 + c, band=_band(phi_fit, cov), joint_names=joint_names, q_index=q_index, noise_v=noise_v,
                    fit_window=(settings.arm_time, settings.armed_at), robot_id=robot_identity(robot, constraint),
                    settings=settings)


#: the prior deviation of a body's scale correction c_i (the fair protocol's model is off by
#: 20 % plus the seeded 5 %): a ridge that keeps a body the data hardly moves near c = 0
MODEL_ERROR_PRIOR = 0.3


def _fit_model_error(raw: np.ndarray, phi: np.ndarray, mask: np.ndarray, ar: float) -> tuple[np.ndarray, np.ndarray]:
    """(c, its covariance) of the model error, (n_bodies,) and (n_bodies, n_bodies): the
    least-squares fit of raw ~ phi c over the (T, nv) ``mask`` with the Gaussian prior
    c_i ~ N(0, MODEL_ERROR_PRIOR^2), i.e. the ridge lambda = s^2 / prior^2 n / n_e (s^2 the
    misfit per sample, n / n_e = 2 / (K_O dt) = 2 / (1 - ar) the samples per independent one
    of the lag's coloured noise); the covariance is the posterior's, s^2 n / n_e (G + lambda)^-1."""
    bodies = phi.shape[2]
    A, y = phi[mask], raw[mask]
    if len(y) <= bodies:
        return np.zeros(bodies), MODEL_ERROR_PRIOR ** 2 * np.eye(bodies)
    G, Ay = A.T @ A, A.T @ y
    c = np.linalg.solve(G + 1e-9 * max(float(np.trace(G)), 1e-12) * np.eye(bodies), Ay)
    per = 2.0 / max(1.0 - ar, 1e-9)
    s2 = float(np.mean((y - A @ c) ** 2))
    lam = s2 / MODEL_ERROR_PRIOR ** 2 * per
    inv = np.linalg.inv(G + lam * np.eye(bodies))
    c = inv @ Ay
    s2 = float(np.mean((y - A @ c) ** 2))
    return c, s2 * per * inv


def _band(phi: np.ndarray, cov: np.ndarray) -> np.ndarray:
    """(T, nv) the deviation of the model error's remainder, sqrt(phi_j^T cov phi_j): where the
    body scales are uncertain (a body the fit window hardly moved) and the motion excites them."""
    return np.sqrt(np.maximum(np.einsum("tjb,bc,tjc->tj", phi, cov, phi), 0.0))


def refit(res: Residual, faulty: dict) -> Residual:
    """``res`` with the model error fitted again on every sample from ``arm_time`` on except
    those of the faulty joints from their onsets (``faulty``: joint -> s): the fault enters its
    own joint's residual only, so the other joints' data after the onset, where the motion
    differs, fixes the body scales better than the fault-free window alone."""
    mask = np.zeros(res.r.shape, dtype=bool)
    mask[res.t >= res.settings.arm_time] = True
    for j, t0 in faulty.items():
        mask[res.t >= t0, j] = False
    c, cov = _fit_model_error(res.raw, res.phi_fit, mask, res.lag)
    r = res.raw - res.phi @ c
    return replace(res, r=r, r_f=_low_pass(r, res.settings.filter_cutoff, res.dt), model_scale=1.0 + c,
                   band=_band(res.phi_fit, cov))


# ---------------------------------------------------------------------------- thresholds
def _rice_level(sigma: np.ndarray, sigma_dot: np.ndarray, rate_per_s: float) -> np.ndarray:
    """The level h whose two-sided up-crossing rate nu(h) = sigma' / (pi sigma) exp(-h^2 / (2 sigma^2))
    of a Gaussian process is ``rate_per_s`` (at least sigma)."""
    sigma = np.maximum(sigma, 1e-12)
    ratio = np.maximum(sigma_dot, 1e-12) / (math.pi * sigma * rate_per_s)
    return sigma * np.sqrt(2.0 * np.log(np.maximum(ratio, math.e)))


def _stats(res: Residual, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sigma, sigma', max |r_f|) per joint of r_f over ``mask``."""
    rf = res.r_f[mask]
    d = np.diff(rf, axis=0) / res.dt
    return rf.std(axis=0), d.std(axis=0), np.abs(rf).max(axis=0)


# ---------------------------------------------------------------------------- calibration
@dataclass(frozen=True)
class Calibration:
    """Per-joint thresholds from fault-free runs (:func:`calibrate`); JSON with :meth:`save`."""

    thresholds: tuple        # N·m, one per joint
    sigma: tuple             # N·m, the fault-free r_f's deviation per joint
    sigma_dot: tuple         # N·m/s, of its derivative
    max_abs: tuple           # N·m, the largest fault-free |r_f| seen per joint
    false_alarm_rate: float  # per hour, the target
    hours: float             # h of fault-free residual the calibration saw (armed windows)
    runs: tuple              # where the runs came from
    robot: dict              # robot_identity of the runs
    settings: DiagnosisSettings
    source: str = ""         # the file it was read from (empty when made in this process)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("settings", "source")}
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}
        return {"format": CALIBRATION_FORMAT, **d, "settings": self.settings.to_dict()}

    def save(self, path) -> Path:
        """Write the calibration as JSON, atomically."""
        path = Path(path)
        atomic_write_text(path, json.dumps(self.to_dict(), indent=2) + "\n")
        return path

    def check_robot(self, robot_id: dict, where: str) -> None:
        """A DiagnosisError unless ``robot_id`` is the robot the calibration was made on."""
        mine = self.robot
        if robot_id.get("hash") != mine.get("hash") or robot_id.get("nv") != mine.get("nv"):
            raise DiagnosisError(f"the calibration{' ' + self.source if self.source else ''} was made on robot "
                                 f"'{mine.get('name')}' (nv = {mine.get('nv')}, model hash {mine.get('hash')}), "
                                 f"this run's robot is '{robot_id.get('name')}' (nv = {robot_id.get('nv')}, model "
                                 f"hash {robot_id.get('hash')})", where=where,
                                 hint="calibrate on fault-free runs of this robot and environment: "
                                      "ftpf diagnose --calibrate FOLDER")


def load_calibration(path) -> Calibration:
    """Read a calibration written by :meth:`Calibration.save`."""
    path = Path(path)
    hint = "give a file written by ftpf diagnose --calibrate"
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise DiagnosisError("no such calibration file", where=str(path), hint=hint) from None
    except (OSError, ValueError) as exc:
        raise DiagnosisError(f"not a readable calibration ({type(exc).__name__}: {exc})", where=str(path),
                             hint=hint) from None
    return calibration_from_dict(data, str(path))


def calibration_from_dict(data, source: str = "calibration") -> Calibration:
    """The calibration of :meth:`Calibration.to_dict`'s ``data`` (the file's JSON), checked;
    ``source`` names it in errors and in the diagnoses made with it."""
    path = source
    hint = "give a file written by ftpf diagnose --calibrate"
    if not isinstance(data, dict) or data.get("format") != CALIBRATION_FORMAT:
        raise DiagnosisError(f"not a diagnosis calibration (format {data.get('format') if isinstance(data, dict) else None!r}, "
                             f"expected {CALIBRATION_FORMAT!r})", where=str(path), hint=hint)
    try:
        settings = DiagnosisSettings.from_dict(data["settings"], where=f"{path} [settings]")
        nv = int(data["robot"]["nv"])
        arrays = {name: tuple(float(x) for x in data[name]) for name in ("thresholds", "sigma", "sigma_dot", "max_abs")}
        cal = Calibration(**arrays, false_alarm_rate=float(data["false_alarm_rate"]), hours=float(data["hours"]),
                          runs=tuple(data["runs"]), robot=dict(data["robot"]), settings=settings, source=str(path))
    except (KeyError, TypeError, ValueError) as exc:
        if isinstance(exc, DiagnosisError):
            raise
        raise DiagnosisError(f"a calibration field is missing or malformed ({exc!r})", where=str(path),
                             hint=hint) from None
    bad = [name for name, a in arrays.items() if len(a) != nv or not all(math.isfinite(x) and x >= 0 for x in a)]
    if bad:
        raise DiagnosisError(f"{', '.join(bad)} must hold nv = {nv} finite values >= 0", where=str(path), hint=hint)
    return cal


def is_fault_free(result) -> bool:
    """True when the run's scenario has no fault and its logged fault is zero throughout."""
    faults = result.scenario.get("faults", []) if isinstance(result.scenario, dict) else []
    return not faults and not np.any(np.asarray(result.fault) != 0)


def calibrate(results, *, settings: DiagnosisSettings | None = None, false_alarm_rate: float | None = None,
              sources=None) -> Calibration:
    """Thresholds for ``false_alarm_rate`` false alarms per hour (all joints together) from
    fault-free runs of one robot (``results``: Results; ``sources`` names them).

    Per joint, the level of the Rice formula for the pooled deviation of r_f and of its
    derivative over the runs' armed windows, at least ``settings.margin`` times the largest
    |r_f| any run showed."""
    settings = settings or DiagnosisSettings()
    if false_alarm_rate is not None:
        settings = replace(settings, false_alarm_rate=false_alarm_rate)
    results = list(results)
    sources = [str(s) for s in sources] if sources is not None else [f"run {i}" for i in range(len(results))]
    if not results:
        raise DiagnosisError("no runs to calibrate on", where="calibrate",
                             hint="give fault-free runs (a campaign folder or .npz files)")
    faulty = [s for r, s in zip(results, sources) if not is_fault_free(r)]
    if faulty:
        raise DiagnosisError(f"{len(faulty)} of the runs have faults: {', '.join(faulty[:3])}"
                             f"{' ...' if len(faulty) > 3 else ''}", where="calibrate",
                             hint="a calibration is made on fault-free runs only (scenario faults = [])")
    robot, seconds = None, 0.0
    sq, sqd, count, count_d, peak = 0.0, 0.0, 0, 0, 0.0
    for res_, src in zip(results, sources):
        rr = residual(res_, settings)
        if robot is None:
            robot = rr.robot_id
        elif rr.robot_id["hash"] != robot["hash"]:
            raise DiagnosisError(f"{src} is robot '{rr.robot_id['name']}' (hash {rr.robot_id['hash']}), the first run "
                                 f"is '{robot['name']}' (hash {robot['hash']})", where="calibrate",
                                 hint="calibrate one robot and environment at a time")
        mask = rr.t >= settings.armed_at
        rf = rr.r_f[mask]
        d = np.diff(rf, axis=0) / rr.dt
        sq = sq + (rf ** 2).sum(axis=0)
        sqd = sqd + (d ** 2).sum(axis=0)
        count += len(rf)
        count_d += len(d)
        peak = np.maximum(peak, np.abs(rf).max(axis=0))
        seconds += float(rr.t[-1] - settings.armed_at)
    sigma, sigma_dot = np.sqrt(sq / count), np.sqrt(sqd / max(count_d, 1))
    nv = robot["nv"]
    level = _rice_level(sigma, sigma_dot, settings.false_alarm_rate / 3600.0 / nv)
    thresholds = np.maximum(level, settings.margin * peak)
    return Calibration(thresholds=tuple(float(x) for x in thresholds), sigma=tuple(float(x) for x in sigma),
                       sigma_dot=tuple(float(x) for x in sigma_dot), max_abs=tuple(float(x) for x in peak),
                       false_alarm_rate=settings.false_alarm_rate, hours=seconds / 3600.0, runs=tuple(sources),
                       robot=robot, settings=settings)


#: ``ftpf.calibrate_diagnosis``: :func:`calibrate` under the name it has at the package's top
calibrate_diagnosis = calibrate


# ---------------------------------------------------------------------------- the diagnosis
@dataclass(frozen=True)
class Finding:
    """One fault found on one joint."""

    joint: int                 # 0-based velocity index
    joint_name: str
    detected_at: float         # s, when the detector fired
    onset: float               # s, the estimated onset
    kind: str                  # one of KINDS
    parameters: dict           # name -> (value, standard uncertainty), the kind's fields (N·m, N·m/s, rad/s, s, rad, 1)
    confidence: float          # 0..1, the kind's BIC weight (a lock: its kinematic test)
    peak_ratio: float          # the largest |r_f| / threshold after the detection
    kind_weights: dict = field(default_factory=dict)  # kind -> BIC weight
    notes: tuple = ()

    def to_dict(self) -> dict:
        d = asdict(self)
        d["parameters"] = {k: [float(v[0]), float(v[1])] for k, v in self.parameters.items()}
        d["notes"] = list(self.notes)
        return d


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`diagnose` found in a run."""

    detected: bool
    faults: tuple              # Findings, by detection time
    thresholds: tuple          # N·m per joint, on r_f
    noise_level: tuple         # N·m per joint, the deviation of r_f where it was measured
    calibrated: bool
    calibration_source: str    # the calibration file, or where the default threshold came from
    armed_at: float            # s
    model_scale: tuple         # fitted true / nominal scale of each body's mass and inertia
    joint_names: tuple
    robot: dict
    settings: DiagnosisSettings
    notes: tuple = ()

    def to_dict(self) -> dict:
        return {"detected": self.detected, "faults": [f.to_dict() for f in self.faults],
                "thresholds": list(self.thresholds), "noise_level": list(self.noise_level),
                "calibrated": self.calibrated, "calibration_source": self.calibration_source,
                "armed_at": self.armed_at, "model_scale": list(self.model_scale),
                "joint_names": list(self.joint_names), "robot": dict(self.robot),
                "settings": self.settings.to_dict(), "notes": list(self.notes)}

    def table(self) -> str:
        """A short human-readable table."""
        lines = [f"calibration: {self.calibration_source if self.calibrated else 'none (' + self.calibration_source + ')'}",
                 "thresholds [N·m]: " + ", ".join(f"{n} {h:.3g}" for n, h in zip(self.joint_names, self.thresholds)),
                 "noise level [N·m]: " + ", ".join(f"{s:.3g}" for s in self.noise_level)]
        if not self.detected:
            lines.append(f"no fault detected (armed from {self.armed_at:g} s)")
        else:
            lines.append("joint | detected at [s] | onset [s] | kind | parameters | confidence")
            for f in self.faults:
                par = ", ".join(f"{k} {v[0]:.4g} ± {v[1]:.2g}" for k, v in f.parameters.items())
                lines.append(f"{f.joint_name} ({f.joint}) | {f.detected_at:.3f} | {f.onset:.3f} | {f.kind} | {par} | "
                             f"{f.confidence:.2f}")
        lines += [f"note: {n}" for n in self.notes] + [f"note ({f.joint_name}): {n}" for f in self.faults for n in f.notes]
        return "\n".join(lines)


def _next_hit(res: Residual, thresholds: np.ndarray, j: int, hit: int) -> int | None:
    """Joint j's next crossing after the one at ``hit``: once |r_f,j| has been back under its
    level for ``persistence``, the first persistent crossing again (None if there is none)."""
    count = _persistence(res)
    above = np.abs(res.r_f[:, j]) > _level(res, thresholds)[:, j]
    quiet = _first_persistent(~above, hit, count)
    return None if quiet is None else _first_persistent(above, quiet + 1, count)


def _first_persistent(above: np.ndarray, start: int, count: int) -> int | None:
    """The first index i >= start where above[i - count + 1 .. i] all hold, or None."""
    a = above[start:].astype(np.int64)
    c = np.concatenate([[0], np.cumsum(a)])
    window = c[count:] - c[:-count] if count <= len(a) else np.zeros(0)
    hits = np.flatnonzero(window == count)
    return None if hits.size == 0 else int(start + hits[0] + count - 1)


def diagnose(result, *, calibration=None, settings: DiagnosisSettings | None = None) -> Diagnosis:
    """Detect, isolate, classify and size the actuator faults of a finished run.

    Parameters
    ----------
    result : Result or path
        A run (``ftpf.simulate``'s Result, or a ``.npz`` written by ``ftpf run``).
    calibration : Calibration or path, optional
        Thresholds from fault-free runs of the same robot (:func:`calibrate`); without one the
        threshold comes from this run's fit window and the Diagnosis says it is uncalibrated.
    settings : DiagnosisSettings, optional
        With a calibration, its detection settings are used (others raise DiagnosisError).
    """
    return diagnose_run(result, calibration=calibration, settings=settings)[0]


def diagnose_run(result, *, calibration=None, settings: DiagnosisSettings | None = None):
    """:func:`diagnose`, and what it saw: (Diagnosis, the first pass's Residual, the thresholds (nv,))."""
    from ..results import Result

    if isinstance(result, (str, Path)):
        result = Result.load(result)
    if calibration is not None and not isinstance(calibration, Calibration):
        calibration = load_calibration(calibration)
    if calibration is not None:
        if settings is not None:
            differ = [n for n in DiagnosisSettings.DETECTION if getattr(settings, n) != getattr(calibration.settings, n)]
            if differ:
                raise DiagnosisError(f"settings {differ} differ from the calibration's", where="diagnose",
                                     hint="the thresholds hold only for the settings they were made with: "
                                          "leave them out or calibrate again")
        else:
            settings = calibration.settings
    settings = settings or DiagnosisSettings()
    res = residual(result, settings)
    where = f"run '{result.scenario.get('name', '?')}'"
    notes = []
    if not result.success:
        notes.append(f"the run stopped early: {result.message}")
    if len(res.t) < len(result.t):
        notes.append(f"diagnosed up to t = {res.t[-1]:g} s, where the log stops being finite")
    fit = (res.t >= settings.arm_time) & (res.t < settings.armed_at)
    sigma, sigma_dot, peak_fit = _stats(res, fit)
    nv = len(sigma)
    if calibration is not None:
        calibration.check_robot(res.robot_id, where)
        thresholds = np.asarray(calibration.thresholds, dtype=float)
        noise = np.asarray(calibration.sigma, dtype=float)
        source = calibration.source or f"calibration of {len(calibration.runs)} runs ({calibration.hours * 60:.3g} min)"
    else:
        level = _rice_level(sigma, sigma_dot, settings.false_alarm_rate / 3600.0 / nv)
        thresholds = settings.uncalibrated_margin * np.maximum(level, peak_fit)
        noise = sigma
        source = (f"uncalibrated: {settings.uncalibrated_margin:g} x the level of this run's residual in "
                  f"t = [{settings.arm_time:g}, {settings.armed_at:g}) s")
    first_pass = res
    res, hits = _isolate(res, thresholds, noise)
    lost = _lost_at(result, res, settings)
    first = min(hits.values(), default=None)
    findings = []
    for j, hit in hits.items():
        while hit is not None:
            if lost is not None and hit >= lost and hit != first:
                notes.append(f"{res.joint_names[j]}: its detector fired at {res.t[hit]:.4g} s, after the controller "
                             f"lost the arm at {res.t[lost]:.4g} s and after another joint's: not reported (the "
                             "residual there is the arm's own violent motion)")
                break
            f = _finding(res, j, hit, float(thresholds[j]), float(max(noise[j], 1e-12)), settings, lost=lost)
            if f is not None:
                findings.append(f)
                break
            notes.append(f"{res.joint_names[j]}: the crossing at {res.t[hit]:.4g} s is explained by no fault "
                         "profile (a transient of another joint's fault, a lost contact, or noise): not reported")
            hit = _next_hit(res, thresholds, j, hit)  # a transient does not hide a later fault
    findings.sort(key=lambda f: f.detected_at)
    d = Diagnosis(detected=bool(findings), faults=tuple(findings), thresholds=tuple(float(x) for x in thresholds),
                  noise_level=tuple(float(x) for x in noise), calibrated=calibration is not None,
                  calibration_source=source, armed_at=settings.armed_at,
                  model_scale=tuple(float(x) for x in res.model_scale), joint_names=res.joint_names,
                  robot=res.robot_id, settings=settings, notes=tuple(notes))
    return d, first_pass, thresholds


def _lost_at(result, res: Residual, settings: DiagnosisSettings) -> int | None:
    """The first sample, once armed, where the arm is more than ``settings.lost_tracking`` from
    its reference (|q - q_d|, any joint), or None: from there the fault (or the run's divergence)
    has overwhelmed the controller, the arm moves violently, and the observer's error on the
    log's grid grows with its accelerations (docs/diagnosis.md, Limits)."""
    n = len(res.t)
    q, q_d = np.asarray(result.q[:n], dtype=float), np.asarray(result.q_d[:n], dtype=float)
    if q_d.shape != q.shape:
        return None
    off = np.max(np.abs(q - q_d), axis=1) > settings.lost_tracking
    off &= res.t >= settings.armed_at
    first = np.flatnonzero(off)
    return int(first[0]) if first.size else None


def detector_scores(res: Residual, thresholds, onset: float) -> tuple[float, float]:
    """The detector's largest ratio of |r_f| to its level (threshold plus the model error's band),
    over all joints, in the armed window before ``onset`` and from it on (0 for an empty window):
    scaling the thresholds by x detects a window whose score exceeds x (a ROC's scores)."""
    ratio = np.max(np.abs(res.r_f) / np.maximum(_level(res, thresholds), 1e-300), axis=1)
    armed = res.t >= res.settings.armed_at
    pre, post = armed & (res.t < onset), res.t >= max(onset, res.settings.armed_at)
    return (float(ratio[pre].max()) if pre.any() else 0.0, float(ratio[post].max()) if post.any() else 0.0)


def _level(res: Residual, thresholds) -> np.ndarray:
    """The detector's level (n, nv): each joint's threshold plus BAND_SIGMAS deviations of the
    model error's remainder."""
    return np.asarray(thresholds, dtype=float)[None, :] + BAND_SIGMAS * res.band


def _persistence(res: Residual) -> int:
    """The samples a crossing must last (``persistence``, at least one)."""
    return max(1, round(res.settings.persistence / res.dt))


def _hits(res: Residual, thresholds: np.ndarray, after: float = -math.inf) -> dict:
    """joint -> the sample where its detector fires: |r_f| above the threshold plus BAND_SIGMAS
    deviations of the model error's remainder, for ``persistence``, from the arming (or ``after``)."""
    armed = int(np.searchsorted(res.t, max(res.settings.armed_at, after)))
    count = _persistence(res)
    out = {}
    level = _level(res, thresholds)
    for j in range(res.r_f.shape[1]):
        hit = _first_persistent(np.abs(res.r_f[:, j]) > level[:, j], armed, count)
        if hit is not None:
            out[j] = hit
    return out


def _change_point(res: Residual, j: int, hit: int, sigma: float) -> int:
    """The last sample before the crossing that fires at ``hit`` where |r_f,j| was inside the noise band."""
    first = hit - _persistence(res) + 1
    inside = np.flatnonzero(np.abs(res.r_f[:first, j]) <= ONSET_BAND * sigma)
    return int(inside[-1]) if inside.size else 0


#: the detector's level is the threshold plus this many deviations of the model error's remainder
BAND_SIGMAS = 3.0
#: s after a detection over which the detectors' peaks are compared (isolation)
ISOLATION_WINDOW = 0.2
#: a joint firing within ISOLATION_WINDOW of a stronger one and above its threshold less than this
#: share of the time after is that fault's transient (a lock's impact through the model error)
TRANSIENT_DUTY = 0.1


def _isolate(res: Residual, thresholds: np.ndarray, noise: np.ndarray) -> tuple[Residual, dict]:
    """(the residual refitted without the faulty joints' data, joint -> detection sample of the
    faulty joints). The strongest detector (largest |r_f| / h
    over ISOLATION_WINDOW after it fires) is taken as faulty, the model error is fitted again
    without its data from its onset (:func:`refit`) and the others are tested again, until no
    new one fires: a fault's transient leaks into the other joints' residuals only through the
    model error, which the refit removes."""
    base, faulty, hits = res, {}, {}
    span = max(1, round(ISOLATION_WINDOW / res.dt))
    for _ in range(res.r_f.shape[1]):
        # the refitted residual tests the other joints from the first onset on (before it, the first pass did)
        after = min(faulty.values(), default=-math.inf)
        new = {j: h for j, h in _hits(res, thresholds, after).items() if j not in faulty}
        if not new:
            break
        j = max(new, key=lambda i: float(np.max(np.abs(res.r_f[new[i]:new[i] + span, i]))) / thresholds[i])
        cp = _change_point(res, j, new[j], float(max(noise[j], 1e-12)))
        faulty[j] = float(res.t[cp]) - PRE_ONSET
        res = refit(base, faulty)
    final = _hits(res, thresholds, min(faulty.values())) if faulty else {}
    hits = {j: final[j] for j in faulty if j in final}
    # a joint that fires with a stronger one and then stays below its threshold is its transient
    order = list(faulty)  # strongest first, in the order they were taken
    window = round(res.settings.kind_window / res.dt)
    for j in order[1:]:
        if j not in hits:
            continue
        h = hits[j]
        with_stronger = any(i in hits and abs(hits[i] - h) <= span for i in order[:order.index(j)])
        after = np.abs(res.r_f[h + span:h + window, j]) > thresholds[j]
        if with_stronger and after.size and after.mean() < TRANSIENT_DUTY:
            del hits[j]
    return res, hits


# ---------------------------------------------------------------------------- kinds and sizes
def _step(t: np.ndarray, t0: float, dt: float) -> np.ndarray:
    """1 after t0, 0 before, linear over the sample that holds t0 (so that fits can move t0)."""
    return np.clip((t - t0) / dt + 1.0, 0.0, 1.0)


def _profile(kind: str, theta: np.ndarray, t: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
    """F_a of a kind with parameters theta (the first is the onset) at times t."""
    t0 = theta[0]
    on = _step(t, t0, dt)
    if kind == "constant":
        return theta[1] * on
    if kind == "ramp":
        return theta[1] * np.maximum(t - t0, 0.0)
    if kind == "ramp_limited":  # rate, the time from the onset to the limit
        return theta[1] * np.minimum(np.maximum(t - t0, 0.0), theta[2])
    if kind == "sinusoid":  # amplitude, omega, phase, bias (absolute time, as the fault spec)
        return (theta[1] * np.sin(theta[2] * t + theta[3]) + theta[4]) * on
    if kind == "intermittent":  # value, on_time, off_time
        on_t, off_t = abs(theta[2]), abs(theta[3])
        phase = np.mod(np.maximum(t - t0, 0.0), on_t + off_t)
        gate = np.clip(np.minimum(phase, on_t - phase) / dt + 0.5, 0.0, 1.0)
        return theta[1] * gate * on
    if kind == "loss_of_effectiveness":
        return theta[1] * u * on
    raise ValueError(kind)


#: the fitted parameters of each kind after the onset, as the fault specs name them
PARAMETERS = {"constant": ("value",), "ramp": ("rate",), "ramp_limited": ("rate", "limit"),
              "sinusoid": ("amplitude", "omega", "phase", "offset"), "intermittent": ("value", "on_time", "off_time"),
              "loss_of_effectiveness": ("kappa",)}


def _fit(kind, theta0, t, y, u, dt, a, bounds):
    from scipy.optimize import least_squares

    every = max(1, len(t) // FIT_SAMPLES)  # the lag makes r smooth: a subset of its samples fixes the fit

    def fun(theta):
        return (_observe(_profile(kind, theta, t, u, dt), a) - y)[::every]

    try:
        sol = least_squares(fun, theta0, bounds=bounds, x_scale="jac", max_nfev=200 * (len(theta0) + 1))
    except ValueError:
        return None
    return sol


def _intermittent_guess(t, y, t0, value):
    """(on_time, off_time) from the filtered residual's switching after t0 (on above 0.6 of the
    value, off below 0.4: a hysteresis against the noise), or None without a full on and off."""
    if value == 0:
        return None
    x = y / value
    state, edges = 0, []
    for k in np.flatnonzero(t >= t0):
        if state == 0 and x[k] > 0.6:
            state = 1
            edges.append((t[k], 1))
        elif state == 1 and x[k] < 0.4:
            state = 0
            edges.append((t[k], 0))
    ons = [b[0] - a[0] for a, b in itertools.pairwise(edges) if a[1] == 1]
    offs = [b[0] - a[0] for a, b in itertools.pairwise(edges) if a[1] == 0]
    if not ons:
        return None
    if not offs:  # one pulse: off at least until the window's end
        return float(np.median(ons)), float(t[-1] - edges[-1][0]) + 1e-3, True
    return float(np.median(ons)), float(np.median(offs)), False


def _finding(res: Residual, j: int, hit: int, threshold: float, sigma: float,
             settings: DiagnosisSettings, lost: int | None = None) -> Finding | None:
    """The finding of joint j's detector firing at sample ``hit``: a lock from the kinematics,
    else the kind of the best BIC; None when the best profile stays below the threshold (the
    crossing was a transient no fault explains: never reported as a finding). ``lost``: the
    sample where the controller lost the arm, said in a note when it falls in the fitted data
    (cutting the data there made the kinds worse: 83 % right against 88 % on spatial-6-circle)."""
    t, dt, a = res.t, res.dt, res.lag
    rf, r = res.r_f[:, j], res.r[:, j]
    notes = []
    cp = _change_point(res, j, hit, sigma)
    t_cp = float(t[cp])
    t_det = float(t[hit])
    lo = max(0, int(np.searchsorted(t, t_cp - PRE_ONSET)))
    hi = int(np.searchsorted(t, t_cp + settings.kind_window, side="right"))
    if lost is not None and lost < hi:
        notes.append(f"the controller lost the arm at t = {t[lost]:.4g} s (|q - q_d| > {settings.lost_tracking:g} rad), "
                     "within the data the kind and size are fitted on: they may be the arm's own violent motion")
    tw, yw, uw = t[lo:hi], r[lo:hi], res.u[lo:hi, j]
    # the lag's zero state at the window's start: subtract the free response of what came before
    yw = yw - r[lo] * a ** np.arange(len(yw))
    n = len(yw)
    n_eff = max(2.0, n * settings.observer_gain * dt / 2.0)
    peak_ratio = float(np.max(np.abs(rf[hit:hi])) / threshold) if hi > hit else float(abs(rf[hit]) / threshold)

    # a lock: the joint stands still after the detection while its reference moves
    settle = int(np.searchsorted(t, t_det + LOCK_SETTLE))
    v_after = res.v[settle:hi, j]
    lock_v = LOCK_V_SIGMAS * float(res.noise_v[j]) + LOCK_V_FLOOR
    if v_after.size >= 10:
        v_rms = float(np.sqrt(np.mean(v_after ** 2)))
        vd_rms = float(np.sqrt(np.mean(res.v_d[settle:hi, j] ** 2)))
        before = res.v[int(np.searchsorted(t, t_cp - 0.5)):cp + 1, j]
        v_before = float(np.sqrt(np.mean(before ** 2))) if before.size else 0.0
        moves = max(vd_rms, v_before) > LOCK_REF_RATIO * lock_v
        if v_rms < lock_v and not moves:
            notes.append("the joint stood still before and after the detection: a lock could not be seen")
        if v_rms < lock_v and moves:
            iq = res.q_index[j]
            moving = np.flatnonzero(np.abs(res.v[:settle, j]) > lock_v)
            onset = float(t[moving[-1] + 1]) if moving.size else t_cp
            if iq >= 0:
                held = res.q[settle:hi, iq]
                value, spread = float(np.mean(held)), float(np.std(held))
                par = {"angle": (value, max(spread, 1e-12))}
            else:
                par = {}
                notes.append("the held angle of a joint of several coordinates is not reported")
            conf = 0.99 if vd_rms > LOCK_REF_RATIO * lock_v else 0.8
            if conf < 0.9:
                notes.append("the reference of this joint hardly moves: a lock is not told from a stop")
            return Finding(joint=j, joint_name=res.joint_names[j], detected_at=t_det, onset=onset, kind="lock",
                           parameters=par, confidence=conf, peak_ratio=peak_ratio, kind_weights={"lock": conf},
                           notes=tuple(notes))

    # every other kind: least squares through the observer's lag, chosen by BIC
    post = tw >= t_cp
    scale = float(np.median(yw[post][-max(1, post.sum() // 4):])) if post.any() else 0.0
    peak = float(yw[np.argmax(np.abs(yw))])
    t_lo, t_hi = t_cp - PRE_ONSET, t_det
    fits = {}
    inf = np.inf

    def keep(kind, sol, extra=0):
        if sol is not None and np.all(np.isfinite(sol.x)):
            fits[kind] = sol

    val0 = scale if scale != 0 else peak
    keep("constant", _fit("constant", np.array([t_cp, val0]), tw, yw, uw, dt, a, ([t_lo, -inf], [t_hi, inf])))
    span = max(float(tw[-1] - t_cp), dt)
    rate0 = (float(yw[-1]) if abs(yw[-1]) > 0 else peak) / span
    keep("ramp", _fit("ramp", np.array([t_cp, rate0]), tw, yw, uw, dt, a, ([t_lo, -inf], [t_hi, inf])))
    # a ramp that reaches its limit sooner than MIN_RAMP_TIME is a step
    rise = max(span / 2, 2 * MIN_RAMP_TIME)
    sol = _fit("ramp_limited", np.array([t_cp, peak / rise, rise]), tw, yw, uw, dt, a,
               ([t_lo, -inf, MIN_RAMP_TIME], [t_hi, inf, inf]))
    if sol is not None and sol.x[2] > 1.5 * MIN_RAMP_TIME:  # at the bound it is a step, not a ramp
        keep("ramp_limited", sol)
    # sinusoid: the best frequency of a grid (linear least squares for the rest), then all together
    w_lo, w_hi = 2 * math.pi / (4 * span), 2 * math.pi * settings.filter_cutoff
    best = None
    for w in np.geomspace(w_lo, w_hi, 120):
        on = _step(tw, t_cp, dt)
        cols = _observe(np.column_stack([np.sin(w * tw) * on, np.cos(w * tw) * on, on]), a)
        coef, *_ = np.linalg.lstsq(cols, yw, rcond=None)
        rss = float(np.sum((cols @ coef - yw) ** 2))
        if best is None or rss < best[0]:
            best = (rss, w, coef)
    _, w0, (cs, cc, bias0) = best
    sol = _fit("sinusoid", np.array([t_cp, math.hypot(cs, cc), w0, math.atan2(cc, cs), bias0]), tw, yw, uw,
               dt, a, ([t_lo, 0.0, 0.2 * w_lo, -inf, -inf], [t_hi, inf, 2 * w_hi, inf, inf]))
    if sol is not None and sol.x[1] >= threshold:  # an oscillation below the threshold is no fault's
        keep("sinusoid", sol)
    guess = _intermittent_guess(tw, res.r_f[lo:hi, j], t_cp, peak)
    open_off = False
    if guess is not None:
        on0, off0, open_off = guess
        off_lo = off0 - 1e-3 if open_off else 2 * dt  # one pulse seen: the off time is only bounded below
        keep("intermittent", _fit("intermittent", np.array([t_cp, peak, on0, off0 + (1e-3 if open_off else 0.0)]),
                                  tw, yw, uw, dt, a, ([t_lo, -inf, 2 * dt, off_lo], [t_hi, inf, inf, inf])))
    uu = _observe(uw * (tw >= t_cp), a)
    kappa0 = float(uu @ yw / max(uu @ uu, 1e-12))
    keep("loss_of_effectiveness", _fit("loss_of_effectiveness", np.array([t_cp, min(max(kappa0, 1e-6), 1.0 - 1e-6)]), tw, yw,
                                       uw, dt, a, ([t_lo, 0.0], [t_hi, 1.0])))
    if not fits:
        raise DiagnosisError("no fault profile could be fitted", where=f"joint {res.joint_names[j]}",
                             hint="report this run: the residual holds non-finite values")
    bic = {}
    for kind, sol in fits.items():
        rss = max(float(np.sum(sol.fun ** 2)), 1e-300)
        m = len(sol.fun)  # the samples the fit used
        bic[kind] = min(n_eff, m) * math.log(rss / m) + len(sol.x) * math.log(min(n_eff, m))
    # a ramp with and without its saturation is one kind
    kinds = {}
    for kind, b in bic.items():
        name = "ramp" if kind.startswith("ramp") else kind
        kinds[name] = min(b, kinds.get(name, inf))
    low = min(kinds.values())
    weights = {k: math.exp(-(b - low) / 2.0) for k, b in kinds.items()}
    total = sum(weights.values())
    weights = {k: w / total for k, w in sorted(weights.items(), key=lambda kv: -kv[1])}
    kind = next(iter(weights))
    variant = min((k for k in bic if (k.startswith("ramp") if kind == "ramp" else k == kind)), key=bic.get)
    sol = fits[variant]
    if variant == "ramp_limited" and sol.x[0] + sol.x[2] > tw[-1] - 0.1 * span:
        variant, sol = "ramp", fits.get("ramp", sol)
    if variant == "ramp":
        notes.append(f"the ramp had not reached a limit by t = {tw[-1]:g} s")
    std = _uncertainty(sol, len(sol.fun), min(n_eff, len(sol.fun)))
    names = ("onset",) + PARAMETERS[variant]
    values = dict(zip(names, zip(sol.x, std)))
    onset = float(values.pop("onset")[0])
    if variant == "ramp_limited":  # limit = |rate| t_s, its uncertainty to first order
        (rate, s_rate), (t_s, s_t) = values["rate"], values.pop("limit")
        values["limit"] = (abs(rate) * t_s, math.hypot(s_rate * t_s, rate * s_t))
    if kind == "intermittent":
        for key in ("on_time", "off_time"):
            values[key] = (abs(values[key][0]), values[key][1])
        if open_off:
            off = values.pop("off_time")[0]
            notes.append(f"one pulse seen: off_time at least {off:.3g} s (the fault had not come back by "
                         f"t = {tw[-1]:g} s)")
    if kind == "sinusoid":
        values["phase"] = (float(np.mod(values["phase"][0] + math.pi, 2 * math.pi) - math.pi), values["phase"][1])
    if tw[-1] - onset < settings.kind_window:
        notes.append(f"kind and size from {tw[-1] - onset:.3g} s of data after the onset")
    parameters = {k: (float(v), float(s)) for k, (v, s) in values.items()}
    fitted = _observe(_profile(variant, sol.x, tw, uw, dt), a)
    if float(np.max(np.abs(fitted))) < threshold:  # no fault profile explains the crossing
        return None
    return Finding(joint=j, joint_name=res.joint_names[j], detected_at=t_det, onset=onset, kind=kind,
                   parameters=parameters, confidence=float(weights[kind]), peak_ratio=peak_ratio,
                   kind_weights={k: float(w) for k, w in weights.items()}, notes=tuple(notes))


def _uncertainty(sol, n: int, n_eff: float) -> np.ndarray:
    """Standard uncertainties of a least-squares fit: s^2 (J^T J)^-1, inflated by n / n_eff for
    the coloured noise; a direction the data does not fix gets its pseudo-inverse's value."""
    Jm = sol.jac
    dof = max(n - len(sol.x), 1)
    s2 = float(np.sum(sol.fun ** 2)) / dof
    cov = np.linalg.pinv(Jm.T @ Jm) * s2 * (n / n_eff)
    return np.sqrt(np.maximum(np.diag(cov), 0.0))
