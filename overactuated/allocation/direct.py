"""Durham's direct allocation, solved as Bodson's linear program.

Direct allocation keeps the direction of the demand and scales it onto the
attainable moment set (Durham 1993). Bodson (2002) writes it as the LP

    maximise a  subject to  B u = a v,  lower <= u <= upper,  a >= 0.

If ``a* >= 1`` the demand is attainable and ``u = u*/a*`` meets it (with ``0``
within the limits the scaled command stays inside them). If ``a* < 1``, ``u*``
reaches the boundary point ``a* v`` of the attainable set. With a rate-limited box
that excludes ``0`` the reachable scales are an interval ``[a_min, a_max]``: the
scale nearest 1 is used, and if the ray misses the set, the l1-closest attainable
moment. Solved with HiGHS
(``scipy.optimize.linprog``).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from ..errors import SolverError
from . import checks
from .result import AllocationResult, status_of


def _lp(c, A_eq, b_eq, bounds):
    res = linprog(c, A_eq=A_eq, b_eq=b_eq, bounds=bounds, method="highs")
    if res.status != 0:
        raise SolverError(f"HiGHS failed on the direct-allocation LP: {res.message}")
    return res


def _l1_closest(B, v, bounds):
    """u within the box minimising ``||B u - v||_1`` (LP with slacks)."""
    n, m = B.shape
    c = np.r_[np.zeros(m), np.ones(2 * n)]
    A = np.hstack([B, -np.eye(n), np.eye(n)])
    res = _lp(c, A, v, list(bounds) + [(0.0, None)] * (2 * n))
    return res.x[:m]


class Direct:
    """Direct allocation with the problem data validated once: ``alloc(v, lower=None, upper=None)``.

    Parameters
    ----------
    B : (n, m) array_like
    lower, upper : (m,) array_like
        Position limits; ``lower``/``upper`` at the call override them (rate-limited box).
    """

    def __init__(self, B, lower, upper):
        self.B = checks.effectiveness(B)
        self.lower, self.upper = checks.limits(lower, upper, self.B.shape[1])

    def __call__(self, v, lower=None, upper=None) -> AllocationResult:
        B = self.B
        n, m = B.shape
        v = checks.demand(v, n)
        if lower is None and upper is None:
            lo, hi = self.lower, self.upper
        else:
            lo, hi = checks.limits(self.lower if lower is None else lower,
                                   self.upper if upper is None else upper, m)
        zero_inside = bool(np.all(lo <= 0) and np.all(hi >= 0))
        bounds = list(zip(lo, hi))
        if not np.any(v):
            u = np.zeros(m) if zero_inside else _l1_closest(B, v, bounds)
        else:
            A = np.hstack([B, -v[:, None]])
            ray = bounds + [(0.0, None)]
            c = np.zeros(m + 1)
            c[-1] = -1.0
            res = linprog(c, A_eq=A, b_eq=np.zeros(n), bounds=ray, method="highs")
            if res.status == 2:
                # The ray from 0 misses the (rate-limited) box's image: direct allocation is
                # undefined there; take the l1-closest attainable moment instead.
                u = _l1_closest(B, v, bounds)
            elif res.status != 0:
                raise SolverError(f"HiGHS failed on the direct-allocation LP: {res.message}")
            else:
                a_max = float(res.x[-1])
                if a_max < 1.0:
                    u = res.x[:m]
                elif zero_inside:
                    u = res.x[:m] / a_max
                else:
                    # 0 outside the box (rate limits): the reachable scales form [a_min, a_max].
                    c[-1] = 1.0
                    low = _lp(c, A, np.zeros(n), ray)
                    u = low.x[:m] if low.x[-1] > 1.0 else _lp(np.zeros(m), B, v, bounds).x
        u = np.clip(u, lo, hi)
        return AllocationResult(u=u, status=status_of(B, u, v), iterations=0, solver="direct-lp", B=B, v=v,
                                lower=self.lower, upper=self.upper, box_lower=lo, box_upper=hi)


def direct(B, v, lower, upper) -> AllocationResult:
    """Direct allocation of one demand (see :class:`Direct`)."""
    return Direct(B, lower, upper)(v)
