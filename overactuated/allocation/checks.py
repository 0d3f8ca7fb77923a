"""Argument checks shared by the allocators (messages name the argument)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import BoundsError, NonFiniteError, ShapeError, describe
from ..validation import as_matrix, as_vector


def effectiveness(B) -> np.ndarray:
    """Validate the control effectiveness matrix ``B`` (n axes x m actuators)."""
    B = as_matrix("B", B)
    if B.shape[0] < 1 or B.shape[1] < 1:
        raise ShapeError(f"B must have at least one row and one column; got shape {B.shape}")
    return B


def limits(lower, upper, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate position limits: finite vectors of m entries with ``lower <= upper``.

    A scalar is broadcast to all actuators. ``lower == upper`` marks a failed
    (stuck) actuator.
    """
    out = []
    for name, val in (("lower", lower), ("upper", upper)):
        arr = np.asarray(val, dtype=float) if not isinstance(val, np.ndarray) else val.astype(float)
        if arr.ndim == 0:
            arr = np.full(m, float(arr))
        try:
            arr = as_vector(name, arr, size=m)
        except NonFiniteError:
            raise BoundsError(f"{name} must be finite limits; it holds NaN or Inf") from None
        except ShapeError as exc:
            raise BoundsError(str(exc)) from None
        out.append(arr)
    lo, hi = out
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise BoundsError(
            f"lower must not exceed upper; actuator {i} has lower = {lo[i]:.6g} > upper = {hi[i]:.6g}")
    return lo, hi


def demand(v, n: int, name: str = "v") -> np.ndarray:
    """Validate one demand (n,) quickly (this runs inside real-time loops)."""
    arr = np.asarray(v, dtype=float)
    if arr.shape != (n,):
        if arr.ndim == 0 and n == 1:
            arr = arr.reshape(1)
        else:
            raise ShapeError(f"{name} must be a vector of {n} entries; got {describe(arr)}")
    # One reduction instead of isfinite + all: a NaN or Inf entry makes the sum non-finite;
    # a finite sum that overflowed is re-checked entry by entry.
    if not math.isfinite(np.add.reduce(arr)) and not np.isfinite(arr).all():
        raise NonFiniteError(f"{name} must be finite; it holds NaN or Inf")
    return arr


def demands(V, n: int, name: str = "demands") -> np.ndarray:
    """Validate a batch of demands (N, n)."""
    return as_matrix(name, V, cols=n)


def rate_box(lower: np.ndarray, upper: np.ndarray, step, u_prev, fixed=None
             ) -> tuple[np.ndarray, np.ndarray]:
    """Position limits intersected with the rate limits from ``u_prev``.

    ``[max(lower, u_prev - step), min(upper, u_prev + step)]`` with ``step = rate_limit * dt``;
    actuators in the mask ``fixed`` (failed) keep their position limits. ``lower`` and
    ``upper`` must already be validated (:func:`limits`).

    Raises
    ------
    BoundsError
        If ``u_prev`` lies further than ``step`` outside the position limits (empty box).
    """
    if step is None or u_prev is None:
        return lower, upper
    up = demand(u_prev, lower.size, "u_prev")
    lo = np.maximum(lower, up - step)
    hi = np.minimum(upper, up + step)
    if fixed is not None:
        lo[fixed] = lower[fixed]
        hi[fixed] = upper[fixed]
    if np.any(lo > hi):
        i = int(np.flatnonzero(lo > hi)[0])
        raise BoundsError(
            f"u_prev must be within rate_limit * dt of the position limits; actuator {i} has "
            f"u_prev = {up[i]:.6g} outside [{lower[i] - step[i]:.6g}, {upper[i] + step[i]:.6g}]")
    return lo, hi
