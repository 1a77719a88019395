"""Result of a closed-loop run: time-first arrays, success/message, save/load.

Arrays (T samples, one per control tick; ``k`` constraint rows, ``N`` critic weights):

====================  ===========  ==========================================================
name                  shape        meaning
====================  ===========  ==========================================================
``t``                 (T,)         time, s
``q``, ``q_d``        (T, nq)      the plant's and the desired configuration, rad
``v``, ``v_d``        (T, nv)      the plant's and the desired velocity, rad/s
``tau``               (T, nv)      commanded torque u, N·m (the joints apply u - fault)
``f_c``, ``f_d``      (T, k)       the plant's (f_c = -lambda) and the desired contact force
``fault``             (T, nv)      true actuator fault F_a, N·m
``fault_hat``         (T, nv)      the controller's estimate (NaN where it has none)
``W_K``               (T, N)       critic weights (N = 0 for controllers without a critic)
``phi``               (T, k)       constraint value Phi(q)
====================  ===========  ==========================================================

The logged q, v and f_c are the plant's true values: the controller sees them with the
scenario's ``[noise]`` (and ``[filter]``), which the log does not keep (the diagnosis,
``ftpf.analysis.diagnosis.residual``, draws it again from the run's seed and stream).

``success`` is False when the run stopped early (divergence, a state or torque bound, an
error in the plant); ``message`` says when and why. The data up to that point is kept.
``identified`` holds what the controller identified by the end of the run (the ``ftc`` mode:
``fault_detected_at``, s, or None, and ``model_scale``, each body's fitted 1 + delta_i).
``contact`` says what happened to a unilateral or compliant contact (:func:`ftpf.plant.contact.contact_summary`:
the model, the numbers of separations and impacts, the total impulse and the first events,
each ``[t, kind, impulse]``; empty for the bilateral contact).
``e_q_manifold`` (T, nv) is the joint error on the configuration manifold, stored by the run
when nq != nv (a continuous joint). ``Result.save`` writes an ``.npz`` with the resolved
scenario as JSON, atomically; :func:`ftpf.scenario.from_result` gives the scenario back, to
replay or re-run it from any folder. This module is a leaf: it imports numpy and ftpf's
errors and file helpers only (``plot`` imports the figures when called).
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._io import atomic_write
from .errors import DimensionError, FtpfError

__all__ = ["Result", "ARRAY_NAMES"]

ARRAY_NAMES = ("t", "q", "v", "q_d", "v_d", "tau", "f_c", "f_d", "fault", "fault_hat", "W_K", "phi")
#: the sections of a saved scenario and the JSON type each is (the fields of
#: ftpf.scenario.Scenario, which tests/scenario checks against this table: the leaf cannot import it)
SCENARIO_SECTIONS = {"name": str, "robot": dict, "environment": dict, "reference": dict, "faults": list,
                     "controller": dict, "simulation": dict, "noise": dict, "filter": dict,
                     "sensor": dict}


@dataclass
class Result:
    """A closed-loop run (see the module docstring for the arrays)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_d: np.ndarray
    v_d: np.ndarray
    tau: np.ndarray
    f_c: np.ndarray
    f_d: np.ndarray
    fault: np.ndarray
    fault_hat: np.ndarray
    W_K: np.ndarray
    phi: np.ndarray
    success: bool = True
    message: str = ""
    scenario: dict = field(default_factory=dict)
    wall_time: float = float("nan")  # s, how long the run took
    timing: dict = field(default_factory=dict)  # s spent in the controller and in the plant
    identified: dict = field(default_factory=dict)  # what the controller identified, at the end of the run
    contact: dict = field(default_factory=dict)  # separations and impacts (ftpf.plant.contact.contact_summary)
    robot_urdf: str = ""  # the URDF of a robot read from a user's file (shipped and example robots go by name)
    e_q_manifold: np.ndarray | None = None  # (T, nv) rad, q - q_d on the manifold, stored when nq != nv

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def e_q(self) -> np.ndarray:
        """The joint error q - q_d, (T, nv) rad, on the configuration manifold: when nq != nv
        (a continuous joint's (cos, sin)) the run's ``pin.difference(model, q_d, q)`` per
        sample, which the run stores (:attr:`e_q_manifold`)."""
        if self.q.shape[1] == self.v.shape[1]:
            return self.q - self.q_d
        if self.e_q_manifold is not None:
            return self.e_q_manifold
        nq, nv = self.q.shape[1], self.v.shape[1]
        raise DimensionError(f"joint errors on robots with nq != nv (here nq = {nq}, nv = {nv}) need "
                             "pin.difference and the robot's model, and this result holds no e_q_manifold",
                             where="Result.e_q", hint="run it again (ftpf run RUN.npz), or compute "
                                                      "ftpf.model.dynamics.manifold_error(model, q_d, q)")

    @property
    def e_f(self) -> np.ndarray:
        """The force error f_c - f_d, (T, k)."""
        return self.f_c - self.f_d

    def plot(self, path=None, *, title: str | None = None):
        """The one-page overview of this run (joint and force errors, the fault and its
        estimate, the faulty joint's torque): saved as a PNG at ``path`` (returned), or the
        matplotlib Figure without one."""
        # deferred: matplotlib and the figures load when a plot is asked for (the one import up a layer)
        from .analysis.plots import overview_figure

        name = title or self.scenario.get("name", "")
        onsets = [f.get("onset") for f in self.scenario.get("faults", []) if isinstance(f, dict)]
        onset = min((float(t) for t in onsets if isinstance(t, (int, float))), default=None)
        return overview_figure({name or "run": self}, path, scenario_name=name, fault_onset=onset)

    def window(self, t0: float = -np.inf, t1: float = np.inf) -> np.ndarray:
        """Bool mask (T,) of the samples with t0 <= t <= t1."""
        return (self.t >= t0) & (self.t <= t1)

    def save(self, path) -> Path:
        """Write ``path`` (``.npz``) atomically: a temporary file in the same folder, then a rename."""
        path = Path(path)
        if path.suffix != ".npz":
            path = path.with_suffix(".npz")
        meta = {"success": bool(self.success), "message": self.message, "scenario": self.scenario,
                "wall_time": self.wall_time, "timing": self.timing, "identified": self.identified,
                "contact": self.contact, "robot_urdf": self.robot_urdf, "format": "ftpf-result-1"}
        arrays = {name: getattr(self, name) for name in ARRAY_NAMES}
        if self.e_q_manifold is not None:
            arrays["e_q_manifold"] = self.e_q_manifold
        return atomic_write(path, lambda fh: np.savez(fh, meta=np.array(json.dumps(meta)), **arrays))

    @classmethod
    def load(cls, path) -> "Result":
        """Read a result written by :meth:`save`; a file that is not one (truncated, empty, a
        key or an array missing, arrays of mismatched length) raises
        :class:`~ftpf.errors.FtpfError` naming the file and what is wrong with it."""
        if not isinstance(path, (str, os.PathLike)):
            raise FtpfError(f"expected the path of a result file, got {type(path).__name__} {path!r:.60}",
                            where="Result.load", hint="Result.load('runs/paper-a/adp-ftc.npz')")
        path = Path(path)
        hint = "give a .npz written by Result.save / ftpf run (run it again if the file was cut short)"
        if os.path.isdir(path):  # os.path never raises (a name too long is no file)
            raise FtpfError("is a folder, not a result file", where=str(path), hint=hint)
        if os.path.isfile(path):
            with open(path, "rb") as fh:
                if fh.read(4) != b"PK\x03\x04":  # every .npz is a zip archive
                    raise FtpfError("not an ftpf result file: not an .npz (zip) archive at all",
                                    where=str(path), hint=hint)
        try:
            with np.load(path, allow_pickle=False) as npz:
                missing = [name for name in ("meta", *ARRAY_NAMES) if name not in npz.files]
                if missing:
                    raise FtpfError(f"not an ftpf result file: no {', '.join(missing)} in it",
                                    where=str(path), hint=hint)
                meta = json.loads(str(npz["meta"]))
                arrays = {name: np.asarray(npz[name]) for name in ARRAY_NAMES}
                e_q = np.asarray(npz["e_q_manifold"]) if "e_q_manifold" in npz.files else None
        except FtpfError:
            raise
        except FileNotFoundError:
            raise FtpfError("no such file", where=str(path), hint=hint) from None
        except Exception as exc:  # a damaged zip: BadZipFile, EOFError, zlib and JSON errors
            raise FtpfError(f"not a readable ftpf result file ({type(exc).__name__}: {exc})",
                            where=str(path), hint=hint) from None
        if not isinstance(meta, dict) or not {"success", "message", "scenario"} <= set(meta):
            raise FtpfError("not an ftpf result file: its metadata lacks success, message or scenario",
                            where=str(path), hint=hint)
        for key, kind, what in (("success", bool, "true or false"), ("message", str, "a string"),
                                ("scenario", dict, "a table of the scenario")):
            if not isinstance(meta[key], kind):
                raise FtpfError(f"not an ftpf result file: its metadata's {key} = {meta[key]!r:.60} is not {what}",
                                where=str(path), hint=hint)
        _check_scenario(meta["scenario"], str(path))
        _check_arrays(arrays, str(path))
        if e_q is not None and e_q.shape != arrays["v"].shape:
            raise FtpfError(f"e_q_manifold has shape {e_q.shape}, expected {arrays['v'].shape} like v", where=str(path),
                            hint="the file is damaged or was not written by Result.save; run it again")
        return cls(**arrays, e_q_manifold=e_q, success=bool(meta["success"]), message=str(meta["message"]),
                   scenario=meta["scenario"], wall_time=meta.get("wall_time", float("nan")),
                   timing=meta.get("timing", {}), identified=meta.get("identified", {}),
                   contact=meta.get("contact", {}) if isinstance(meta.get("contact", {}), dict) else {},
                   robot_urdf=str(meta.get("robot_urdf", "")))



def _check_scenario(scenario: dict, where: str) -> None:
    """The form :func:`ftpf.scenario.scenario_to_dict` writes: known sections only, each of its
    JSON type, the faults tables (the values are checked when the scenario is rebuilt,
    :func:`ftpf.scenario.from_result`)."""
    hint = "the file is damaged or was not written by Result.save; run it again"
    unknown = sorted(set(scenario) - set(SCENARIO_SECTIONS))
    if unknown:
        raise FtpfError(f"its saved scenario has unknown sections {unknown} (known: {list(SCENARIO_SECTIONS)})",
                        where=where, hint=hint)
    names = {str: "a string", dict: "a table", list: "a list of fault tables"}
    for key, kind in SCENARIO_SECTIONS.items():
        value = scenario.get(key, kind())
        if not isinstance(value, kind) or (kind is list and not all(isinstance(f, dict) for f in value)):
            raise FtpfError(f"its saved scenario's {key} = {value!r:.60} is not {names[kind]}", where=where, hint=hint)


def _check_arrays(arrays: dict, where: str) -> None:
    """The shapes :meth:`Result.save` writes: t (T,) finite and every other array (T, width),
    q_d like q, v_d, tau, fault and fault_hat like v, f_d and phi like f_c."""
    hint = "the file is damaged or was not written by Result.save; run it again"
    t = arrays["t"]
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.floating):
        raise FtpfError(f"t has shape {t.shape} and dtype {t.dtype}, expected (T,) floats", where=where, hint=hint)
    if not np.all(np.isfinite(t)):
        raise FtpfError("t holds non-finite times", where=where, hint=hint)
    if t.size > 1 and not np.all(np.diff(t) > 0):
        k = int(np.argmax(~(np.diff(t) > 0)))
        raise FtpfError(f"t is not increasing: t[{k}] = {t[k]:g} s, t[{k + 1}] = {t[k + 1]:g} s (one sample per "
                        "control tick, in time order)", where=where, hint=hint)
    like = {"q_d": "q", "v_d": "v", "tau": "v", "fault": "v", "fault_hat": "v", "f_d": "f_c", "phi": "f_c"}
    for name in ARRAY_NAMES[1:]:
        a = arrays[name]
        if a.ndim != 2 or a.shape[0] != t.shape[0] or not (np.issubdtype(a.dtype, np.floating)
                                                           or np.issubdtype(a.dtype, np.integer)):
            raise FtpfError(f"{name} has shape {a.shape} and dtype {a.dtype}, expected ({t.shape[0]}, width) "
                            "real numbers: one row per sample of t", where=where, hint=hint)
        if name in like and a.shape[1] != arrays[like[name]].shape[1]:
            raise FtpfError(f"{name} has {a.shape[1]} columns, {like[name]} has "
                            f"{arrays[like[name]].shape[1]}", where=where, hint=hint)
    if len(t) and (np.all(np.isnan(arrays["q"])) or np.all(np.isnan(arrays["v"]))):
        raise FtpfError("q or v is NaN at every sample: no state was recorded", where=where, hint=hint)
