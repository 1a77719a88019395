"""Checks of arrays at API boundaries: shape and finiteness, with "expected N, got M" errors."""

from __future__ import annotations

import numpy as np

from ..errors import DimensionError, ScenarioError

__all__ = ["as_vector", "as_matrix", "per_channel"]


def as_vector(x, n: int, name: str, *, where: str | None = None, finite: bool = True) -> np.ndarray:
    """``x`` as a float vector of shape ``(n,)``; a :class:`DimensionError` otherwise."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != (n,):
        raise DimensionError(f"{name} has shape {arr.shape}, expected ({n},)", where=where,
                             hint=f"{name} is sized from the robot model")
    if finite and not np.all(np.isfinite(arr)):
        bad = np.flatnonzero(~np.isfinite(arr)).tolist()
        raise DimensionError(f"{name} has non-finite entries at indices {bad}: "
                             f"{np.array2string(arr, precision=4)}", where=where,
                             hint="NaN or Inf in the state or input")
    return arr


def as_matrix(x, shape: tuple[int, int], name: str, *, where: str | None = None) -> np.ndarray:
    """``x`` as a finite float matrix of the given shape; a :class:`DimensionError` otherwise."""
    arr = np.asarray(x, dtype=float)
    if arr.shape != shape:
        raise DimensionError(f"{name} has shape {arr.shape}, expected {shape}", where=where,
                             hint=f"{name} is sized from the robot model")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name} has non-finite entries", where=where, hint="NaN or Inf")
    return arr


def per_channel(value, size: int, name: str, *, where: str, hint: str) -> np.ndarray:
    """A scenario setting given as a scalar or one value per channel, as a float vector of
    ``size``; a :class:`ScenarioError` naming ``name`` otherwise."""
    arr = np.asarray(value, dtype=float).ravel()
    if arr.size == 1:
        arr = np.full(size, arr[0])
    if arr.size != size:
        raise ScenarioError(f"{name} has {arr.size} values, expected 1 or {size}", where=where, hint=hint)
    return arr
