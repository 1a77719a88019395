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
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp.npz")
        meta = {"success": bool(self.success), "message": self.message, "scenario": self.scenario,
                "wall_time": self.wall_time, "timing": self.timing, "identified": self.identified,
                "format": "ftpf-result-1"}
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)),
                     **{name: getattr(self, name) for name in ARRAY_NAMES})
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path) -> "Result":
        """Read a result written by :meth:`save`."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                meta = json.loads(str(npz["meta"]))
                arrays = {name: npz[name] for name in ARRAY_NAMES}
        except (OSError, KeyError, ValueError) as exc:
            raise FtpfError(f"not an ftpf result file ({exc})", where=str(path),
                            hint="give a .npz written by Result.save / ftpf run") from None
        return cls(**arrays, success=meta["success"], message=meta["message"],
                   scenario=meta["scenario"], wall_time=meta.get("wall_time", float("nan")),
                   timing=meta.get("timing", {}), identified=meta.get("identified", {}))
