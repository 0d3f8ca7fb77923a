"""Reference maneuvers ``t -> (q, q', q'')``, in numpy (vectorised over t) and in CasADi."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError, ShapeError, describe
from ..validation import as_scalar, as_vector, numeric_array


class Reference(ABC):
    """A reference trajectory on ``n_dof`` coordinates.

    Subclasses give the numpy form :meth:`at` (vectorised over ``t``) and the CasADi
    form :meth:`casadi` (the same formulas on a symbolic ``t``), so that a
    simulation evaluates the reference inside its integration step.

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.dynamics import Harmonic
    >>> ref = Harmonic.slotine_li()
    >>> q, dq, ddq = ref.at(np.array([0.0, 0.5]))
    >>> np.rad2deg(q).round(6)                                  # 2 a at half a period
    array([[ 0.,  0.],
           [60., 90.]])
    """

    n_dof: int

    def at(self, t):
        """``(q, dq, ddq)`` at times ``t``: each ``(n,)`` for a scalar t, ``(N, n)`` for ``(N,)``."""
        tt = numeric_array("t", t, float, "time or array of times")
        if tt.ndim > 1 or tt.size == 0:
            raise ShapeError(f"t must be a scalar or a non-empty 1-D array of times; got {describe(tt)}")
        if not np.all(np.isfinite(tt)):
            raise InputError("t must be finite; it holds NaN or Inf")
        q, dq, ddq = self._numpy(np.atleast_1d(tt)[:, None])
        if tt.ndim == 0:
            return q[0], dq[0], ddq[0]
        return q, dq, ddq

    @abstractmethod
    def _numpy(self, t: np.ndarray):
        """Formulas on a column of times ``(N, 1)``, broadcasting to ``(N, n)``."""

    @abstractmethod
    def casadi(self, t):
        """``(q, dq, ddq)`` as CasADi column expressions of a symbolic scalar ``t`` (SX or MX)."""


@dataclass(frozen=True, eq=False, init=False)
class Harmonic(Reference):
    """``q = offset + a (1 - cos 2 pi f t)``: starts at rest at ``offset``.

    With ``a = [30, 45]`` deg and ``f = 1`` Hz this is the test trajectory of Slotine
    and Li (*Applied Nonlinear Control*, sec. 9.2), the one of thesis appendix B
    (:meth:`slotine_li`).

    Parameters
    ----------
    amplitude : array_like (n,)
        ``a`` (rad).
    frequency : float or array_like (n,)
        ``f`` (Hz), > 0.
    offset : array_like (n,), optional
        Starting configuration (default zero).

    Examples
    --------
    >>> ref = Harmonic.slotine_li()
    >>> q, dq, ddq = ref.at(0.5)
    >>> np.degrees(q).round(6).tolist()
    [60.0, 90.0]
    """

    amplitude: np.ndarray
    frequency: np.ndarray
    offset: np.ndarray

    def __init__(self, amplitude, frequency, *, offset=None):
        a = as_vector("amplitude", amplitude)
        f = as_vector("frequency", frequency)
        if f.size == 1:
            f = np.full(a.size, f[0])
        if f.size != a.size:
            raise ShapeError(f"frequency must be a scalar or have {a.size} entries like amplitude; "
                             f"got {f.size}")
        if np.any(f <= 0):
            raise InputError(f"frequency must be > 0 (Hz); got {f.tolist()}")
        off = np.zeros(a.size) if offset is None else as_vector("offset", offset, size=a.size)
        object.__setattr__(self, "amplitude", a)
        object.__setattr__(self, "frequency", f)
        object.__setattr__(self, "offset", off)

    @classmethod
    def slotine_li(cls) -> Harmonic:
        """The appendix-B / Slotine-Li trajectory: ``a = [30, 45]`` deg, ``f = 1`` Hz."""
        return cls(np.radians([30.0, 45.0]), 1.0)

    @property
    def n_dof(self) -> int:
        return self.amplitude.size

    def _numpy(self, t):
        w = 2 * np.pi * self.frequency
        c, s = np.cos(w * t), np.sin(w * t)
        a = self.amplitude
        return self.offset + a * (1 - c), a * w * s, a * w ** 2 * c

    def casadi(self, t):
        w = 2 * np.pi * self.frequency
        a = self.amplitude
        c, s = ca.cos(ca.DM(w) * t), ca.sin(ca.DM(w) * t)
        return ca.DM(self.offset) + ca.DM(a) * (1 - c), ca.DM(a * w) * s, ca.DM(a * w ** 2) * c


@dataclass(frozen=True, eq=False, init=False)
class RestToRest(Reference):
    """Quintic rest-to-rest maneuver from ``q0`` at ``t0`` to ``qf`` at ``tf`` (thesis eq. 3.14-3.16).

    ``q = q0 + (qf - q0) f(tau)``, ``tau = (t - t0) / (tf - t0)``,
    ``f(tau) = tau^3 (10 - 15 tau + 6 tau^2)``, so that ``q, q', q''`` are continuous,
    ``q' = q'' = 0`` at both ends; held at ``q0`` before ``t0`` and at ``qf`` after ``tf``.

    Parameters
    ----------
    q0, qf : array_like (n,)
    t0, tf : float
        ``tf > t0``.

    Examples
    --------
    >>> ref = RestToRest([0.0, 0.0], [1.0, -2.0], 0.0, 2.0)
    >>> [v.round(6).tolist() for v in ref.at(1.0)]
    [[0.5, -1.0], [0.9375, -1.875], [0.0, -0.0]]
    """

    q0: np.ndarray
    qf: np.ndarray
    t0: float
    tf: float

    def __init__(self, q0, qf, t0, tf):
        a = as_vector("q0", q0)
        b = as_vector("qf", qf, size=a.size)
        t0 = _real("t0", t0)
        tf = _real("tf", tf)
        as_scalar("tf - t0", tf - t0)
        object.__setattr__(self, "q0", a)
        object.__setattr__(self, "qf", b)
        object.__setattr__(self, "t0", t0)
        object.__setattr__(self, "tf", tf)

    @property
    def n_dof(self) -> int:
        return self.q0.size

    def _profile(self, tau, sqr):
        """``(f, f', f'')`` of the clipped ``tau``; f' and f'' vanish at both ends."""
        f = tau ** 3 * (10 - 15 * tau + 6 * tau ** 2)
        df = 30 * sqr(tau * (1 - tau))
        ddf = 60 * tau * (1 - tau) * (1 - 2 * tau)
        return f, df, ddf

    def _numpy(self, t):
        T = self.tf - self.t0
        tau = np.clip((t - self.t0) / T, 0.0, 1.0)
        f, df, ddf = self._profile(tau, np.square)
        d = self.qf - self.q0
        return self.q0 + d * f, d * df / T, d * ddf / T ** 2

    def casadi(self, t):
        T = self.tf - self.t0
        tau = ca.fmin(ca.fmax((t - self.t0) / T, 0.0), 1.0)
        f, df, ddf = self._profile(tau, lambda v: v * v)
        d = ca.DM(self.qf - self.q0)
        return ca.DM(self.q0) + d * f, d * (df / T), d * (ddf / T ** 2)


def _real(name: str, value) -> float:
    """A finite real number of any sign (a time)."""
    v = numeric_array(name, value, float, "number")
    if v.ndim != 0 and v.size != 1:
        raise InputError(f"{name} must be a real number; got {describe(value)}")
    v = float(v.reshape(-1)[0])
    if not np.isfinite(v):
        raise InputError(f"{name} must be finite; got {v}")
    return v
