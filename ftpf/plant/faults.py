"""Actuator-fault specs and their profiles.

This module owns the actuator faults :math:`F_a(t)` of eq. (1),
``M(q) a + C(q, v) v + G(q) = u + J^T f - F_a``, so the torque the joints really apply is
``tau_applied = u - F_a``. One frozen dataclass per kind describes a fault on one joint
(``joint`` is a 0-based velocity index) over the window ``[onset, end)``; a :class:`FaultSet`
sums the specs of a robot with ``nv`` velocities. A ``lock`` adds no torque: it only reports
its joint as locked, and the simulator turns it into a velocity constraint.

F_a itself is written once, as the kernel :func:`fault_torque` over the set's
:class:`FaultTable` (one row per spec, named columns): :meth:`FaultSet.torque` and
:meth:`FaultSet.profile` call it, and so does the compiled plant.

Specs round-trip through plain dicts (``{"kind": ..., **fields}``, ``None`` fields left out
so TOML can hold them) with :meth:`FaultSet.to_dict` / :meth:`FaultSet.from_dict`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import MISSING, dataclass, field, fields, replace
from enum import IntEnum
from functools import cached_property
from types import MappingProxyType
from typing import ClassVar, NamedTuple

import numpy as np
from numba import njit

from .._kernels.jit import kernel
from ..errors import DimensionError, FaultError

__all__ = [
    "FaultSpec", "BiasFault", "StepFault", "RampFault", "SinusoidFault", "IntermittentFault",
    "LossOfEffectivenessFault", "LockFault", "FaultSet", "FAULT_KINDS",
    "make_fault", "fault_set", "paper_fault_a", "paper_fault_b", "FaultKind", "FaultTable", "fault_torque",
]


class FaultKind(IntEnum):
    """How a row of a :class:`FaultTable` makes its torque."""

    CONSTANT = 0           # bias, step: value
    RAMP = 1               # rate (t - onset), saturated at +-limit (limit < 0: none)
    SINUSOID = 2           # amplitude sin(omega t + phase) + bias, absolute time t
    INTERMITTENT = 3       # value for on_time, 0 for off_time, repeating from onset
    LOSS_OF_EFFECTIVENESS = 4  # kappa u_joint
    LOCK = 5               # no torque: the plant holds the joint (a constraint row)


class FaultTable(NamedTuple):
    """The faults of a :class:`FaultSet` as columns, one row per fault (the form the kernels
    read); a column a kind does not use is 0, ``end`` = inf never clears."""

    kind: np.ndarray      # (F,) int: a FaultKind
    joint: np.ndarray     # (F,) int
    onset: np.ndarray     # s
    end: np.ndarray       # s
    value: np.ndarray     # N·m: bias, step, intermittent
    rate: np.ndarray      # N·m/s: ramp
    limit: np.ndarray     # N·m: ramp's saturation (< 0: none)
    amplitude: np.ndarray
    omega: np.ndarray     # rad/s
    phase: np.ndarray     # rad
    bias: np.ndarray      # N·m: the sinusoid's offset
    on_time: np.ndarray   # s
    off_time: np.ndarray  # s
    kappa: np.ndarray     # loss of effectiveness, 1


@kernel
def fault_torque(t, u, faults, out):
    """F_a(t, u) of eq. (1) into out (nv,): the sum of the rows of the :class:`FaultTable`
    ``faults`` active at t (onset <= t < end); u (nv,) is the commanded torque."""
    out[:] = 0.0
    f = faults
    for s in range(f.kind.shape[0]):
        onset = f.onset[s]
        if not (onset <= t and t < f.end[s]):
            continue
        kind = f.kind[s]
        if kind == FaultKind.LOCK:
            continue
        if kind == FaultKind.CONSTANT:
            val = f.value[s]
        elif kind == FaultKind.RAMP:
            val = f.rate[s] * (t - onset)
            if f.limit[s] >= 0.0:
                val = min(max(val, -f.limit[s]), f.limit[s])
        elif kind == FaultKind.SINUSOID:
            val = f.amplitude[s] * np.sin(f.omega[s] * t + f.phase[s]) + f.bias[s]
        elif kind == FaultKind.INTERMITTENT:
            phase = np.mod(t - onset, f.on_time[s] + f.off_time[s])
            val = f.value[s] if phase < f.on_time[s] else 0.0
        else:
            val = f.kappa[s] * u[f.joint[s]]
        out[f.joint[s]] += val


@njit(cache=True)
def _profile(times, u, faults, out):
    """:func:`fault_torque` at every time: out[k] = F_a(times[k], u[k])."""
    for k in range(times.shape[0]):
        fault_torque(times[k], u[k], faults, out[k])


_KIND_OF = {"bias": FaultKind.CONSTANT, "step": FaultKind.CONSTANT, "ramp": FaultKind.RAMP,
            "sinusoid": FaultKind.SINUSOID, "intermittent": FaultKind.INTERMITTENT,
            "loss_of_effectiveness": FaultKind.LOSS_OF_EFFECTIVENESS, "lock": FaultKind.LOCK}


@dataclass(frozen=True)
class FaultSpec:
    """Base of every fault spec: a joint and an active window ``[onset, end)``.

    Every float field is coerced to ``float`` and must be finite; a field whose default is
    ``None`` (``end``, ``limit``) may stay ``None``.
    """

    kind: ClassVar[str] = ""
    joint: int | str  # the faulty joint: its 0-based velocity index, or its name in the model
                      # (resolved by FaultSet.for_robot)
    onset: float = field(default=0.0, kw_only=True)  # s, first instant the fault is active
    end: float | None = field(default=None, kw_only=True)  # s, exclusive; None = never clears

    def _fail(self, what: str, hint: str) -> None:
        raise FaultError(what, where=f"{self.kind} fault", hint=hint)

    def __post_init__(self) -> None:
        j = self.joint
        if isinstance(j, str) and j:
            pass  # a joint name, resolved against the robot by FaultSet.for_robot
        elif isinstance(j, bool) or not isinstance(j, (int, np.integer)) or j < 0:
            self._fail(f"joint must be an int >= 0 or a joint name, got {j!r}",
                       "joint is the 0-based velocity index of the faulty joint, or its name in the model")
        else:
            object.__setattr__(self, "joint", int(j))
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name == "joint" or (val is None and f.default is None):
                continue
            try:
                num = float(val) if not isinstance(val, bool) else math.nan
            except (TypeError, ValueError):
                num = math.nan
            if not math.isfinite(num):
                extra = " (end=None: the fault never clears)" if f.name == "end" else ""
                self._fail(f"{f.name} must be a finite number, got {val!r}",
                           f"give {f.name} as a finite float{extra}")
            object.__setattr__(self, f.name, num)
        if self.onset < 0.0:
            self._fail(f"onset must be finite and >= 0 s, got {self.onset!r}",
                       "simulations start at t = 0; use onset=0 for a fault present from the start")
        if self.end is not None and self.end <= self.onset:
            self._fail(f"end must be > onset = {self.onset!r} s, got end = {self.end!r}",
                       "end is exclusive; use end=None for a fault that never clears")
        self._check()

    def _check(self) -> None:
        """Kind-specific validation (after coercion)."""

    def window(self, times: np.ndarray) -> np.ndarray:
        """Bool mask, shape (T,), of the instants ``times`` (s) in ``[onset, end)``."""
        t = np.asarray(times, dtype=float)
        on = t >= self.onset
        return on if self.end is None else on & (t < self.end)

    def profile(self, times: np.ndarray, u_joint: np.ndarray | None = None) -> np.ndarray:
        """F_a of this joint, shape (T,) in N·m, at ``times`` (s, shape (T,)).

        ``u_joint`` (shape (T,), N·m) is the commanded torque of the joint, used only by
        loss of effectiveness; ``None`` means zeros. Zero outside the active window.
        """
        t = np.asarray(times, dtype=float)
        u = None if u_joint is None else np.asarray(u_joint, dtype=float).reshape(-1, 1)
        return FaultSet((replace(self, joint=0),), 1).profile(t, u)[:, 0]

    def to_dict(self) -> dict:
        """``{"kind": kind, **fields}``, with ``None`` fields left out (TOML has no null)."""
        d = {"kind": self.kind}
        d.update({f.name: getattr(self, f.name) for f in fields(self)
                  if getattr(self, f.name) is not None})
        return d


@dataclass(frozen=True)
class BiasFault(FaultSpec):
    """Constant torque over the window; active from t = 0 by default (a standing bias)."""

    kind: ClassVar[str] = "bias"
    value: float  # N·m



@dataclass(frozen=True)
class StepFault(BiasFault):
    """Abrupt failure: 0 before ``onset``, ``value`` after, the paper's "F_a1 = 5 for t >= 30 s".

    Same profile as :class:`BiasFault`; the kind says the fault appears during the run.
    """

    kind: ClassVar[str] = "step"


@dataclass(frozen=True)
class RampFault(FaultSpec):
    """``rate * (t - onset)``, saturated at ``limit`` in magnitude (sign of ``rate``)."""

    kind: ClassVar[str] = "ramp"
    rate: float  # N·m/s
    limit: float | None = None  # N·m, magnitude >= 0; None = no saturation

    def _check(self):
        if self.limit is not None and self.limit < 0.0:
            self._fail(f"limit must be >= 0 N·m, got {self.limit!r}",
                       "limit is a magnitude; the sign follows rate")



@dataclass(frozen=True)
class SinusoidFault(FaultSpec):
    """``amplitude * sin(omega * t + phase) + offset`` with ABSOLUTE time t, in the window."""

    kind: ClassVar[str] = "sinusoid"
    amplitude: float  # N·m
    omega: float  # rad/s
    phase: float = 0.0  # rad
    offset: float = 0.0  # N·m



@dataclass(frozen=True)
class IntermittentFault(FaultSpec):
    """``value`` for ``on_time`` s, then 0 for ``off_time`` s, repeating from ``onset``."""

    kind: ClassVar[str] = "intermittent"
    value: float  # N·m
    on_time: float  # s, > 0
    off_time: float  # s, > 0

    def _check(self):
        for name in ("on_time", "off_time"):
            if getattr(self, name) <= 0.0:
                self._fail(f"{name} must be > 0 s, got {getattr(self, name)!r}",
                           "use a step fault for a fault that stays on")



@dataclass(frozen=True)
class LossOfEffectivenessFault(FaultSpec):
    """The joint applies ``(1 - kappa) u``, i.e. ``F_a = kappa * u_joint``."""

    kind: ClassVar[str] = "loss_of_effectiveness"
    kappa: float  # dimensionless, in [0, 1]; 0 = healthy, 1 = no torque at all

    def _check(self):
        if not 0.0 <= self.kappa <= 1.0:
            self._fail(f"kappa must be in [0, 1], got {self.kappa!r}",
                       "kappa is the lost fraction of the commanded torque")



@dataclass(frozen=True)
class LockFault(FaultSpec):
    """The joint is held at its position while active; F_a = 0 from it (see module doc)."""

    kind: ClassVar[str] = "lock"


#: The fault kinds by their public name.
FAULT_KINDS: Mapping[str, type[FaultSpec]] = MappingProxyType({
    cls.kind: cls for cls in (BiasFault, StepFault, RampFault, SinusoidFault,
                              IntermittentFault, LossOfEffectivenessFault, LockFault)})


def make_fault(kind: str, **fields_: object) -> FaultSpec:
    """Build the spec of fault ``kind`` from its fields (``make_fault("step", joint=0, ...)``).

    Raises
    ------
    FaultError
        Unknown kind (the known kinds are listed), unknown or missing fields (the allowed
        fields are listed), or any invalid value.
    """
    cls = FAULT_KINDS.get(kind)
    if cls is None:
        raise FaultError(f"unknown fault kind {kind!r}", where="make_fault",
                         hint=f"known kinds are {sorted(FAULT_KINDS)}")
    allowed = [f.name for f in fields(cls)]
    unknown = sorted(set(fields_) - set(allowed))
    if unknown:
        raise FaultError(f"unknown field(s) {unknown} for a {kind} fault", where="make_fault",
                         hint=f"allowed fields of {kind} are {allowed}")
    missing = [f.name for f in fields(cls) if f.name not in fields_
               and f.default is MISSING and f.default_factory is MISSING]
    if missing:
        raise FaultError(f"missing field(s) {missing} for a {kind} fault", where="make_fault",
                         hint=f"allowed fields of {kind} are {allowed}")
    return cls(**fields_)


@dataclass(frozen=True)
class FaultSet:
    """The actuator faults of a robot with ``nv`` velocities: F_a(t) of eq. (1), shape (nv,).

    Parameters
    ----------
    specs : sequence of FaultSpec
        The faults; several on one joint add.
    nv : int
        Size of the velocity vector; every ``spec.joint`` must be < nv.
    """

    specs: tuple[FaultSpec, ...]
    nv: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "specs", tuple(self.specs))
        nv = self.nv
        if isinstance(nv, bool) or not isinstance(nv, (int, np.integer)) or nv < 1:
            raise FaultError(f"nv must be an int >= 1, got {nv!r}", where="FaultSet",
                             hint="pass robot.model.nv")
        object.__setattr__(self, "nv", int(nv))
        for i, s in enumerate(self.specs):
            if not isinstance(s, FaultSpec):
                raise FaultError(f"expected a FaultSpec, got {type(s).__name__}",
                                 where=f"FaultSet, fault {i}", hint="build specs with make_fault")
            if isinstance(s.joint, str):
                raise FaultError(f"joint {s.joint!r} is a name: the fault set needs the robot to resolve it",
                                 where=f"FaultSet, fault {i} ({s.kind})",
                                 hint="FaultSet.for_robot(specs, robot), or give the 0-based velocity index")
            if s.joint >= self.nv:
                raise FaultError(f"joint index {s.joint} is out of range for nv = {self.nv}",
                                 where=f"FaultSet, fault {i} ({s.kind})",
                                 hint=f"joint is a 0-based velocity index in [0, {self.nv - 1}]")

    @property
    def onset(self) -> float | None:
        """Earliest onset (s), ``None`` if the set is empty."""
        return min((s.onset for s in self.specs), default=None)

    @property
    def faulty_joints(self) -> tuple[int, ...]:
        """Sorted velocity indices of the joints with at least one fault."""
        return tuple(sorted({s.joint for s in self.specs}))

    def _time(self, t: float, where: str) -> float:
        try:
            t = float(t)
        except (TypeError, ValueError):
            t = math.nan
        if not math.isfinite(t):
            raise FaultError(f"t must be a finite time in s, got {t!r}", where=where,
                             hint="check the integrator for a diverged time")
        return t

    def torque(self, t: float, u: np.ndarray) -> np.ndarray:
        """F_a(t) of eq. (1), shape (nv,) in N·m; ``u`` (nv,) is the commanded torque (N·m)."""
        t = self._time(t, "FaultSet.torque")
        u = np.asarray(u, dtype=float)
        if u.shape != (self.nv,):
            raise DimensionError(f"u: expected ({self.nv},), got {u.shape}",
                                 where="FaultSet.torque", hint="u is the commanded joint torque")
        out = np.zeros(self.nv)
        fault_torque(t, np.ascontiguousarray(u), self.table, out)
        return out

    def locked(self, t: float) -> np.ndarray:
        """Bool mask (nv,) of the joints locked at ``t`` (s)."""
        t = self._time(t, "FaultSet.locked")
        return self._mask(t, lambda s: isinstance(s, LockFault))

    def active(self, t: float) -> np.ndarray:
        """Bool mask (nv,) of the joints with any fault active at ``t`` (s)."""
        t = self._time(t, "FaultSet.active")
        return self._mask(t, lambda s: True)

    def _mask(self, t: float, keep) -> np.ndarray:
        m = np.zeros(self.nv, dtype=bool)
        for s in self.specs:
            if keep(s) and s.window(np.array([t]))[0]:
                m[s.joint] = True
        return m

    def profile(self, times: np.ndarray, u: np.ndarray | None = None) -> np.ndarray:
        """F_a at every instant, shape (T, nv) in N·m.

        Parameters
        ----------
        times : ndarray, shape (T,)
            Times in s, finite.
        u : ndarray, shape (T, nv), optional
            Commanded torques (N·m), used by loss of effectiveness; ``None`` means zeros.
        """
        t = np.asarray(times, dtype=float)
        if t.ndim != 1 or not np.all(np.isfinite(t)):
            raise DimensionError(f"times: expected finite (T,), got shape {t.shape}",
                                 where="FaultSet.profile", hint="pass a 1-D time grid in s")
        u = np.zeros((t.size, self.nv)) if u is None else np.asarray(u, dtype=float)
        if u.shape != (t.size, self.nv):
            raise DimensionError(f"u: expected ({t.size}, {self.nv}), got {u.shape}",
                                 where="FaultSet.profile", hint="time first: u[k] is u(times[k])")
        out = np.zeros((t.size, self.nv))
        _profile(np.ascontiguousarray(t), np.ascontiguousarray(u), self.table, out)
        return out

    @cached_property
    def table(self) -> FaultTable:
        """The specs as a :class:`FaultTable` (what :func:`fault_torque` reads)."""
        F = len(self.specs)
        col = {name: np.zeros(F) for name in FaultTable._fields}
        col["kind"] = np.array([int(_KIND_OF[s.kind]) for s in self.specs], dtype=np.int64)
        col["joint"] = np.array([s.joint for s in self.specs], dtype=np.int64)
        for r, s in enumerate(self.specs):
            col["onset"][r] = s.onset
            col["end"][r] = math.inf if s.end is None else s.end
            if s.kind in ("bias", "step", "intermittent"):
                col["value"][r] = s.value
            if s.kind == "ramp":
                col["rate"][r], col["limit"][r] = s.rate, (-1.0 if s.limit is None else s.limit)
            elif s.kind == "sinusoid":
                col["amplitude"][r], col["omega"][r], col["phase"][r], col["bias"][r] = \
                    s.amplitude, s.omega, s.phase, s.offset
            elif s.kind == "intermittent":
                col["on_time"][r], col["off_time"][r] = s.on_time, s.off_time
            elif s.kind == "loss_of_effectiveness":
                col["kappa"][r] = s.kappa
        return FaultTable(**col)

    def to_dict(self) -> list[dict]:
        """The specs as a list of ``{"kind": ..., **fields}`` dicts (``nv`` is not stored)."""
        return [s.to_dict() for s in self.specs]

    @classmethod
    def from_dict(cls, d: Sequence[Mapping], nv: int) -> FaultSet:
        """Inverse of :meth:`to_dict`; errors name the entry ``faults[i]``."""
        if isinstance(d, (str, bytes, Mapping)) or not isinstance(d, Iterable):
            raise FaultError(f"expected a list of fault tables, got {type(d).__name__}",
                             where="faults", hint="write faults as [[faults]] tables")
        return cls(tuple(_from_entry(i, entry) for i, entry in enumerate(d)), nv)


    @classmethod
    def for_robot(cls, specs: Iterable[FaultSpec | Mapping], robot) -> FaultSet:
        """The faults on ``robot`` from specs or ``{"kind": ..., **fields}`` tables, each joint
        an index or a joint name of the model (resolved to its velocity index)."""
        if isinstance(specs, (str, bytes, Mapping)) or not isinstance(specs, Iterable):
            raise FaultError(f"expected a list of fault tables, got {type(specs).__name__}",
                             where="faults", hint="write faults as [[faults]] tables")
        out = []
        for i, s in enumerate(specs):
            spec = _from_entry(i, s) if isinstance(s, Mapping) else s
            if isinstance(spec, FaultSpec):
                spec = replace(spec, joint=robot.dof_index(spec.joint, key=f"faults[{i}].joint", error=FaultError))
            out.append(spec)
        return cls(tuple(out), robot.nv)


def _from_entry(i: int, entry: Mapping) -> FaultSpec:
    """One ``{"kind": ..., **fields}`` table, errors naming ``faults[i]``."""
    if not isinstance(entry, Mapping) or "kind" not in entry:
        raise FaultError("expected a table with a 'kind' key", where=f"faults[{i}]",
                         hint=f"known kinds are {sorted(FAULT_KINDS)}")
    try:
        return make_fault(entry["kind"], **{k: v for k, v in entry.items() if k != "kind"})
    except FaultError as e:
        raise FaultError(e.what, where=f"faults[{i}] ({e.where})", hint=e.hint) from None


def fault_set(specs: Iterable[FaultSpec | Mapping], nv: int) -> FaultSet:
    """A :class:`FaultSet` from specs or ``{"kind": ..., **fields}`` dicts (mixed allowed)."""
    return FaultSet(tuple(_from_entry(i, s) if isinstance(s, Mapping) else s
                          for i, s in enumerate(specs)), nv)


def paper_fault_a(*, joint: int = 1, onset: float = 30.0) -> list[FaultSpec]:
    """Fault A of the paper: F_a2 = 3 sin(0.2 t) + cos t for t >= 30 s (cos t = sin(t + π/2))."""
    return [SinusoidFault(joint, amplitude=3.0, omega=0.2, onset=onset),
            SinusoidFault(joint, amplitude=1.0, omega=1.0, phase=math.pi / 2, onset=onset)]


def paper_fault_b(*, joint: int = 0, onset: float = 30.0) -> list[FaultSpec]:
    """Fault B of the paper: F_a1 = 5 N·m for t >= 30 s (a step)."""
    return [StepFault(joint, value=5.0, onset=onset)]
