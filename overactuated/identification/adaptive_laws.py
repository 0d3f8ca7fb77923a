"""Robust modifications of gradient adaptive laws, as CasADi expressions.

Each keeps the Lyapunov property of the plain law it modifies: for any true parameter
``theta*`` inside the stated set, the term it adds to ``theta_hat'`` makes
``(theta_hat - theta*)^T Gamma^-1 (added term) <= 0``, so the derivative of
``V = |eps|^2 / 2 + |theta_hat - theta*|^2_(Gamma^-1) / 2`` is no larger than the plain
law's (Ioannou and Sun, *Robust Adaptive Control*, ch. 8; Krstic, Kanellakopoulos and
Kokotovic, *Nonlinear and Adaptive Control Design*, app. E).
"""

from __future__ import annotations

import casadi as ca

#: Width of the projection's boundary layer, relative to the squared radius: the
#: estimate stays within ``radius * sqrt(1 + PROJECTION_LAYER)`` of the centre.
PROJECTION_LAYER = 0.1


def project_ball(theta, center, update, radius):
    """Smooth projection of an update onto the ball ``|theta - center|_F <= radius``.

    The Pomet-Praly projection: inside the ball (and whenever the update points
    inwards) the update is unchanged; across a boundary layer of relative width
    :data:`PROJECTION_LAYER` its outward component is removed progressively, so the
    estimate never leaves ``radius * sqrt(1 + PROJECTION_LAYER)`` (continuous in
    ``theta``, which the RK4 integration needs). ``theta``, ``center`` and ``update`` are
    matrices of one shape; the gain of this block must be a scalar.
    """
    D = theta - center
    s = ca.sumsqr(D)
    r2 = radius ** 2
    layer = ca.fmin(1, ca.fmax(0, (s - r2) / (PROJECTION_LAYER * r2)))
    outward = ca.dot(ca.vec(D), ca.vec(update))
    scale = ca.if_else(outward > 0, layer * outward / ca.fmax(s, r2), 0)
    return update - scale * D


def switching_leakage(theta, center, bound, rate):
    """Switching sigma-modification ``-sigma_s (theta - center)``, zero inside the ball.

    ``sigma_s = rate * clip(|theta - center|^2 / bound^2 - 1, 0, 1)``: no leakage while
    the estimate is within ``bound`` of ``center`` (so the ideal law is untouched),
    full ``rate`` (1/s) from ``sqrt(2) bound`` on. With ``|theta* - center| <= bound``,
    ``(theta - theta*)^T (theta - center) >= 0`` wherever ``sigma_s > 0``
    (Ioannou and Sun, sec. 8.5.2).
    """
    D = theta - center
    sigma = rate * ca.fmin(1, ca.fmax(0, ca.sumsqr(D) / bound ** 2 - 1))
    return -sigma * D, sigma


def normalisation(phi, gamma, rate_bound):
    """``m^2 = max(1, gamma |phi|^2 / rate_bound^2)`` for the law ``theta' = -gamma eps phi^T / m^2``.

    Caps the squared natural frequency ``gamma |phi|^2 / m^2`` of the identifier loop
    ``eps' = -a eps + theta_tilde phi`` at ``rate_bound^2``, so that large signals (a
    torque of 100 Nm in the regressor of ``B``) cannot drive the adaptation faster than
    the integration step resolves; with ``m = 1`` (small signals) the law is the plain
    one and the Lyapunov function is non-increasing exactly. ``gamma`` is the group's
    scalar gain (``|phi|^2`` is then the same expression the nonlinear damping uses).
    """
    return ca.fmax(1, (float(gamma) / rate_bound ** 2) * ca.dot(phi, phi))
