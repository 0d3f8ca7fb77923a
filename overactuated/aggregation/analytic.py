"""Closed-form Euler-Bernoulli cantilever modes: the FE-independent reference.

For a uniform cantilever (clamped at x = 0, free at x = L) the modes are

    phi_n(x) = cosh(b x) - cos(b x) - s_n (sinh(b x) - sin(b x)),
    s_n = (cosh bL + cos bL) / (sinh bL + sin bL),   cos(bL) cosh(bL) = -1,

with ``int_0^L phi_n^2 dx = L`` and ``|phi_n(L)| = 2``; divided by
``sqrt(rho A L)`` they are mass-normalised, and ``omega_n = b_n^2 sqrt(E I / (rho A))``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq


def cantilever_roots(count: int) -> np.ndarray:
    """The first ``count`` roots ``b_n L`` of ``cos(bL) cosh(bL) = -1``."""
    # cos(t) + 1/cosh(t) has the same roots and stays bounded.
    f = lambda t: np.cos(t) + 1.0 / np.cosh(t)  # noqa: E731
    return np.array([brentq(f, (n - 0.5) * np.pi - 1.4, (n - 0.5) * np.pi + 1.4, xtol=1e-15)
                     if n > 1 else brentq(f, 1.0, 3.0, xtol=1e-15) for n in range(1, count + 1)])


def cantilever_modes(x, count: int, *, length: float = 1.0, mass: float = 1.0) -> np.ndarray:
    """Mass-normalised cantilever mode shapes at positions ``x``: (len(x), count).

    ``mass`` is the total mass ``rho A L``. The form avoids the cancellation of
    ``cosh - s sinh`` at large arguments by writing it with ``exp(-b x)`` and ``1 - s``.
    """
    x = np.asarray(x, dtype=float)
    bl = cantilever_roots(count)
    b = bl / length
    bx = np.outer(x, b)
    sh, sn, ch, cs = np.sinh(bl), np.sin(bl), np.cosh(bl), np.cos(bl)
    s = (ch + cs) / (sh + sn)
    one_minus_s = (-np.exp(-bl) + sn - cs) / (sh + sn)
    # cosh(bx) - s sinh(bx) = ((1 + s) e^{-bx} + (1 - s) e^{bx}) / 2
    hyper = 0.5 * ((1.0 + s) * np.exp(-bx) + one_minus_s * np.exp(bx))
    phi = hyper - np.cos(bx) + s * np.sin(bx)
    return phi / np.sqrt(mass)


def cantilever_frequencies(count: int, *, length: float, E: float, I: float, rho: float,
                           area: float) -> np.ndarray:
    """``omega_n = (b_n L)^2 / L^2 sqrt(E I / (rho A))`` in rad/s."""
    return cantilever_roots(count) ** 2 / length ** 2 * np.sqrt(E * I / (rho * area))
