"""The result object every allocator returns."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: Relative tolerance (to the limit range, plus an absolute floor) within which an
#: actuator counts as sitting on a limit in :attr:`AllocationResult.saturation`.
SATURATION_TOL = 1e-9
_new = object.__new__
_setattr = object.__setattr__


@dataclass(frozen=True)
class AllocationResult:
    """Actuator commands for one demand, and how well they meet it.

    Attributes
    ----------
    u : (m,) ndarray
        Actuator commands, always within the limits of the call.
    status : str
        ``"exact"`` when ``B u = v`` (to ``1e-8`` relative to ``max(1, |v|)``),
        ``"saturated"`` when the limits do not allow it (v outside the attainable set,
        or with a component along an axis no actuator reaches).
    iterations : int
        Solver iterations (active-set changes for DAQP, so 0 when the real-time path
        answered on the working set kept from the previous call; interior-point
        iterations for the CVXPY reference; 0 for closed-form allocators).
    solver : str
        What produced ``u`` (e.g. ``"daqp"``, ``"cvxpy-clarabel"``, ``"pinv-clip"``).
    achieved, unallocated, saturation
        ``B u``, ``v - B u`` and the per-actuator limit flags, computed on first access
        (they are not needed inside a real-time loop, so the call does not pay for them).
        ``saturation[i]`` is ``+2``/``-2`` at the upper/lower position limit, ``+1``/``-1``
        at an upper/lower rate limit that is tighter than the position limit, ``0``
        otherwise; a failed (fixed) actuator reads ``0``.
    """

    u: np.ndarray
    status: str
    iterations: int
    solver: str
    B: np.ndarray = field(repr=False)
    v: np.ndarray = field(repr=False)
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    box_lower: np.ndarray = field(repr=False)
    box_upper: np.ndarray = field(repr=False)

    @classmethod
    def build(cls, u, status, iterations, solver, B, v, lower, upper, box_lower, box_upper):
        """Positional constructor for real-time loops (skips the frozen-dataclass ``__init__``,
        which costs several microseconds; the fields are the same)."""
        obj = _new(cls)
        _setattr(obj, "__dict__", {"u": u, "status": status, "iterations": iterations, "solver": solver,
                                   "B": B, "v": v, "lower": lower, "upper": upper,
                                   "box_lower": box_lower, "box_upper": box_upper})
        return obj

    @cached_property
    def achieved(self) -> np.ndarray:
        """Achieved virtual control ``B u``."""
        return self.B @ self.u

    @cached_property
    def unallocated(self) -> np.ndarray:
        """Demand not met, ``v - B u``."""
        return self.v - self.achieved

    @cached_property
    def saturation(self) -> np.ndarray:
        """Per-actuator flags: +-2 position limit, +-1 rate limit, 0 free or failed."""
        return saturation_flags(self.u, self.lower, self.upper, self.box_lower, self.box_upper)


def saturation_flags(u, lower, upper, box_lower, box_upper) -> np.ndarray:
    """Flags of :attr:`AllocationResult.saturation` (vectorised over actuators)."""
    tol = SATURATION_TOL * (1.0 + np.abs(upper - lower))
    at_hi = u >= box_upper - tol
    at_lo = u <= box_lower + tol
    pos_hi = box_upper >= upper - tol
    pos_lo = box_lower <= lower + tol
    flags = np.where(at_hi, np.where(pos_hi, 2, 1), 0) - np.where(at_lo, np.where(pos_lo, 2, 1), 0)
    fixed = upper - lower <= tol
    return np.where(fixed, 0, flags).astype(np.int8)


def exact_tolerance(v: np.ndarray) -> float:
    """Largest ``max |v - B u|`` still reported as ``"exact"``."""
    return 1e-8 * max(1.0, float(np.max(np.abs(v)))) if v.size else 1e-8


def make_result(u, status, iterations, solver, B, v, lower, upper, box_lower=None, box_upper=None):
    """Build an :class:`AllocationResult` (box defaults to the position limits)."""
    return AllocationResult(
        u=u, status=status, iterations=int(iterations), solver=solver, B=B, v=v,
        lower=lower, upper=upper,
        box_lower=lower if box_lower is None else box_lower,
        box_upper=upper if box_upper is None else box_upper)


def status_of(B, u, v) -> str:
    """``"exact"`` when ``B u`` meets ``v`` to :func:`exact_tolerance`, else ``"saturated"``."""
    return "exact" if np.max(np.abs(B @ u - v), initial=0.0) <= exact_tolerance(v) else "saturated"


def build_result(u, status, iterations, solver, B, v, lower, upper, box_lower, box_upper):
    """:meth:`AllocationResult.build` as a plain function (one attribute lookup less per call)."""
    obj = _new(AllocationResult)
    _setattr(obj, "__dict__", {"u": u, "status": status, "iterations": iterations, "solver": solver,
                               "B": B, "v": v, "lower": lower, "upper": upper,
                               "box_lower": box_lower, "box_upper": box_upper})
    return obj
