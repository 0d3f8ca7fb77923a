"""The result object every allocator returns, and the one rule for its ``status``.

The status rule (docs/concepts/conventions.rst, "Scale-aware tolerances"): a
command meets its demand when ``max |B u - v| <= EXACT_RTOL * (max (|B| |u|) + max |v|)``,
so that a problem and its copy with ``B`` and ``v`` scaled together get the same
status at any scale.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: Relative tolerance of :func:`status_of`: the residual ``B u - v`` against ``|B| |u| + |v|``.
EXACT_RTOL = 1e-8
#: Relative tolerance (to the width of the box) within which an actuator counts as
#: sitting on a limit in :attr:`AllocationResult.saturation`.
SATURATION_TOL = 1e-9
_new = object.__new__
_setattr = object.__setattr__


@dataclass(frozen=True, eq=False)
class AllocationResult:
    """Actuator commands for one demand, and how well they meet it.

    Results compare by identity (``==`` never raises; compare ``u`` to compare answers).

    Attributes
    ----------
    u : (m,) ndarray
        Actuator commands, always within the box of the call.
    status : str
        ``"exact"`` when ``B u = v`` to :data:`EXACT_RTOL` relative to
        ``|B| |u| + |v|`` (:func:`status_of`), ``"saturated"`` when the limits do not
        allow it (v outside the attainable set, or with a component along an axis no
        actuator reaches).
    iterations : int
        Solver iterations (active-set changes for DAQP, so 0 when the call was
        answered on a certified working set without a DAQP solve; interior-point
        iterations for the CVXPY reference; 0 for closed-form allocators).
    solver : str
        What produced ``u`` (e.g. ``"daqp"``, ``"cvxpy-clarabel"``, ``"pinv-clip"``).
    B, v : ndarray
        The effectiveness matrix and the demand of the call.
    lower, upper : (m,) ndarray
        Position limits of the allocator.
    box_lower, box_upper : (m,) ndarray
        The box of this call (position limits intersected with the rate limits).
    achieved, unallocated, saturation
        ``B u``, ``v - B u`` and the per-actuator limit flags, computed on first access
        (a real-time loop does not need them, so the call does not pay for them).
        ``saturation[i]`` is ``+2``/``-2`` at the upper/lower position limit, ``+1``/``-1``
        at an upper/lower rate limit that is tighter than the position limit, ``0``
        otherwise; a failed (fixed) actuator reads ``0``.

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.allocation import PinvClip
    >>> res = PinvClip(np.array([[1.0, 1.0, 2.0]]), -1.0, 1.0)(np.array([3.6]))
    >>> res.u, res.status
    (array([0.6, 0.6, 1. ]), 'saturated')
    >>> res.achieved, res.unallocated, res.saturation
    (array([3.2]), array([0.4]), array([0, 0, 2], dtype=int8))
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
    """Flags of :attr:`AllocationResult.saturation` (vectorised over actuators).

    Infinite limits (an allocator without limits) never flag.
    """
    with np.errstate(invalid="ignore"):
        width = np.where(np.isfinite(upper - lower), upper - lower, 0.0)
        tol = SATURATION_TOL * np.maximum(width, np.maximum(np.abs(np.where(np.isfinite(lower), lower, 0.0)),
                                                            np.abs(np.where(np.isfinite(upper), upper, 0.0))))
        at_hi = np.isfinite(box_upper) & (u >= box_upper - tol)
        at_lo = np.isfinite(box_lower) & (u <= box_lower + tol)
        pos_hi = box_upper >= upper - tol
        pos_lo = box_lower <= lower + tol
    flags = np.where(at_hi, np.where(pos_hi, 2, 1), 0) - np.where(at_lo, np.where(pos_lo, 2, 1), 0)
    fixed = upper - lower <= tol
    return np.where(fixed, 0, flags).astype(np.int8)


def status_of(B, u, v) -> str:
    """``"exact"`` when ``max |B u - v| <= EXACT_RTOL (max (|B| |u|) + max |v|)``, else ``"saturated"``.

    The one status rule of the allocators (docs/concepts/conventions.rst,
    "Scale-aware tolerances"): the residual is judged relative to the sizes of the
    terms that make it, so a problem and its scaled copy get the same status.

    Parameters
    ----------
    B : (n, m) ndarray
        Effectiveness.
    u : (m,) ndarray
        Command.
    v : (n,) ndarray
        Demand.

    Returns
    -------
    str

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.allocation import status_of
    >>> B = np.array([[1.0, 2.0]])
    >>> u = np.array([1.0, 1.0])
    >>> status_of(B, u, np.array([3.0])), status_of(B, u, np.array([3.1]))
    ('exact', 'saturated')
    >>> status_of(1e-9 * B, u, np.array([3e-9]))   # scale-free
    'exact'
    """
    r = np.max(np.abs(B @ u - v), initial=0.0)
    scale = np.max(np.abs(B) @ np.abs(u), initial=0.0) + np.max(np.abs(v), initial=0.0)
    return "exact" if r <= EXACT_RTOL * scale else "saturated"


def build_result(u, status, iterations, solver, B, v, lower, upper, box_lower, box_upper):
    """An :class:`AllocationResult` without the frozen-dataclass ``__init__``.

    For real-time loops: the dataclass ``__init__`` costs microseconds; the fields set
    here are exactly those of the dataclass, in the same ``__dict__``.
    """
    obj = _new(AllocationResult)
    _setattr(obj, "__dict__", {"u": u, "status": status, "iterations": iterations, "solver": solver,
                               "B": B, "v": v, "lower": lower, "upper": upper,
                               "box_lower": box_lower, "box_upper": box_upper})
    return obj


def make_result(u, iterations, solver, B, v, lower, upper, box_lower=None, box_upper=None,
                status=None) -> AllocationResult:
    """An :class:`AllocationResult` whose status is computed from ``u`` (:func:`status_of`)."""
    return build_result(u, status_of(B, u, v) if status is None else status, int(iterations), solver, B, v,
                        lower, upper, lower if box_lower is None else box_lower,
                        upper if box_upper is None else box_upper)
