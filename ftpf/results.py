"""Result of a closed-loop run: time-first arrays, success/message, save/load.

Arrays (T samples, one per control tick; ``k`` constraint rows, ``N`` critic weights):

====================  ===========  ==========================================================
name                  shape        meaning
====================  ===========  ==========================================================
``t``                 (T,)         time, s
``q``, ``q_d``        (T, nq)      measured and desired configuration, rad
``v``, ``v_d``        (T, nv)      measured and desired velocity, rad/s
``tau``               (T, nv)      commanded torque u, N·m (the joints apply u - fault)
``f_c``, ``f_d``      (T, k)       measured (f_c = -lambda) and desired contact force
``fault``             (T, nv)      true actuator fault F_a, N·m
``fault_hat``         (T, nv)      the controller's estimate (NaN where it has none)
``W_K``               (T, N)       critic weights (N = 0 for controllers without a critic)
``phi``               (T, k)       constraint value Phi(q)
====================  ===========  ==========================================================

``success`` is False when the run stopped early (divergence, a state or torque bound, an
error in the plant); ``message`` says when and why. The data up to that point is kept.
``identified`` holds what the controller identified by the end of the run (the ``ftc`` mode:
``fault_detected_at``, s, or None, and ``model_scale``, each body's fitted 1 + delta_i).
``Result.save`` writes an ``.npz`` with the resolved scenario as JSON, atomically.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._io import atomic_write
from .errors import FtpfError

__all__ = ["Result", "ARRAY_NAMES"]

ARRAY_NAMES = ("t", "q", "v", "q_d", "v_d", "tau", "f_c", "f_d", "fault", "fault_hat", "W_K", "phi")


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

    def __len__(self) -> int:
        return int(self.t.shape[0])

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
                "format": "ftpf-result-1"}
        arrays = {name: getattr(self, name) for name in ARRAY_NAMES}
        return atomic_write(path, lambda fh: np.savez(fh, meta=np.array(json.dumps(meta)), **arrays))

    @classmethod
    def load(cls, path) -> "Result":
        """Read a result written by :meth:`save`; a file that is not one (truncated, empty, a
        key or an array missing, arrays of mismatched length) raises
        :class:`~ftpf.errors.FtpfError` naming the file and what is wrong with it."""
        path = Path(path)
        hint = "give a .npz written by Result.save / ftpf run (run it again if the file was cut short)"
        if path.is_dir():
            raise FtpfError("is a folder, not a result file", where=str(path), hint=hint)
        if path.is_file():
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
        _check_arrays(arrays, str(path))
        return cls(**arrays, success=bool(meta["success"]), message=str(meta["message"]),
                   scenario=meta["scenario"], wall_time=meta.get("wall_time", float("nan")),
                   timing=meta.get("timing", {}), identified=meta.get("identified", {}))


def _check_arrays(arrays: dict, where: str) -> None:
    """The shapes :meth:`Result.save` writes: t (T,) finite and every other array (T, width),
    q_d like q, v_d, tau, fault and fault_hat like v, f_d and phi like f_c."""
    hint = "the file is damaged or was not written by Result.save; run it again"
    t = arrays["t"]
    if t.ndim != 1 or not np.issubdtype(t.dtype, np.floating):
        raise FtpfError(f"t has shape {t.shape} and dtype {t.dtype}, expected (T,) floats", where=where, hint=hint)
    if not np.all(np.isfinite(t)):
        raise FtpfError("t holds non-finite times", where=where, hint=hint)
    like = {"q_d": "q", "v_d": "v", "tau": "v", "fault": "v", "fault_hat": "v", "f_d": "f_c", "phi": "f_c"}
    for name in ARRAY_NAMES[1:]:
        a = arrays[name]
        if a.ndim != 2 or a.shape[0] != t.shape[0] or not np.issubdtype(a.dtype, np.number):
            raise FtpfError(f"{name} has shape {a.shape}, expected ({t.shape[0]}, width): one row per "
                            "sample of t", where=where, hint=hint)
        if name in like and a.shape[1] != arrays[like[name]].shape[1]:
            raise FtpfError(f"{name} has {a.shape[1]} columns, {like[name]} has "
                            f"{arrays[like[name]].shape[1]}", where=where, hint=hint)
    if len(t) and (np.all(np.isnan(arrays["q"])) or np.all(np.isnan(arrays["v"]))):
        raise FtpfError("q or v is NaN at every sample: no state was recorded", where=where, hint=hint)
