"""Adaptive local linear error model plus backstepping (thesis appendix B, eq. B.3-B.8).

The tracking error ``e = x - x_ref = [e1; e2]`` (``e1 = q - q_ref``, ``e2 = q' - q_ref'``)
is modelled on each window as ``e' = A e + B u + d`` (eq. B.3), with ``B = [0; B2]``:
the inputs enter the velocity rows only. A series-parallel identifier

    e_hat' = -a (e_hat - e) + A_hat e + B_hat u + d_hat,      eps = e_hat - e,

with the gradient laws of eq. B.5-B.7 (``A_hat' = -g1 eps e^T``, ``B2_hat' = -g2 eps2 u^T``,
``d_hat' = -g3 eps``) makes ``V = |eps|^2 / 2 + |A~|^2 / (2 g1) + |B~|^2 / (2 g2) +
|d~|^2 / (2 g3)`` (eq. B.4 with ``P = I``; ``A_m = -a I``) non-increasing whenever the
error really obeys a linear model: ``V' = -a |eps|^2``. The plain laws are fragile on
the arm (an estimate of B2 turns singular; large gains outrun the integration step;
measurement noise makes the estimates drift), so the laws carry the textbook remedies
(:mod:`overactuated.identification.adaptive_laws`), each of which keeps
``V' <= -a |eps|^2`` for a true model inside its set:

- normalisation of each column group (A, B2, d): ``m^2 = max(1, gamma |phi|^2 / rate^2)``
  caps the identifier loop's natural frequency at ``rate_bound`` (it is inactive, and
  the law plain, for ordinary signal sizes);
- smooth projection of ``A12_hat`` and ``B2_hat`` onto balls around their initial values
  of radius ``projection * sigma_min``: both stay invertible (the backstepping inverts
  them);
- switching sigma-modification of the other blocks of ``A_hat`` and of ``d_hat``: no
  leakage within ``bounds`` of the initial estimates, full ``leakage`` rate beyond
  ``sqrt(2) bounds``, which keeps them bounded when noise makes the gradient laws drift;
- nonlinear damping ``kappa (1 + |e1|^2)`` and ``kappa (1 + |e|^2)`` in the two steps of
  the backstepping.

Backstepping on the identified model (eq. B.8; the kinematic rows carry the disturbance
``d1_hat``, which the first step rejects): with ``z1 = e1``,
``alpha1 = A12_hat^-1 (-(K1 + kappa (1 + |e1|^2)) e1 - A11_hat e1 - d1_hat)``, ``z2 = e2 - alpha1``,

    u = B2_hat^-1 (-A21_hat e1 - A22_hat e2 - d2_hat + alpha1' - A12_hat^T z1 - (K2 + kappa (1 + |e|^2)) z2),

where ``alpha1' = (d alpha1 / d e1) e2`` (``e1' = e2`` by the definition of the state). With
the estimates frozen this makes ``d/dt (|z1|^2 + |z2|^2) / 2 = -(K1 + kappa (1 + |e1|^2)) |z1|^2
- (K2 + kappa (1 + |e|^2)) |z2|^2`` on the identified model. As in the modular design of
Krstic, Kanellakopoulos and Kokotovic (*Nonlinear and Adaptive Control Design*, ch. 5-6)
the update laws are not differentiated into the control: certainty equivalence that
cancels ``(d alpha1 / d theta) theta_hat'`` feeds the fast ``d1_hat`` law (gain g3) and so the
measurement noise on ``q`` straight into the torque. No plant equation enters: only the
measured state, the reference and the structure ``[0; B2]``. The estimates start from
``A = [[0, I], [0, 0]]`` (the kinematic identity of the state, not physics), ``d = 0``
and ``B2`` as given, and carry over between windows. What the thesis leaves open (no
numbers, the window length, a known ``B``) is listed in docs/concepts/thesis-errata.rst,
erratum 15; the identified model is an effective local model, not the linearisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..dynamics.controller import Controller, gain_vector
from ..errors import InputError, RankError, ShapeError, describe
from ..linalg import RANK_RTOL
from ..validation import as_matrix, as_scalar, as_vector, numeric_array
from .adaptive_laws import normalisation, project_ball, switching_leakage


@dataclass(frozen=True, eq=False)
class LocalModel:
    """Identified error models ``e' = A e + B u + d``, one per sample or window.

    Attributes
    ----------
    A : (K, 2n, 2n) ndarray
    B : (K, 2n, n) ndarray
    d : (K, 2n) ndarray

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.dynamics import Harmonic, two_link_arm
    >>> from overactuated.identification import adaptive_tracking
    >>> res = adaptive_tracking(two_link_arm(payload=0.5), Harmonic.slotine_li(), np.zeros(4),
    ...                         t_final=4.0)
    >>> res.estimates.A.shape, res.estimates.B.shape, res.estimates.d.shape     # one per window
    ((2, 4, 4), (2, 4, 2), (2, 4))
    """

    A: np.ndarray
    B: np.ndarray
    d: np.ndarray


class AdaptiveBackstepping(Controller):
    """The appendix-B controller: an adaptive local linear error model and backstepping.

    Parameters
    ----------
    input_matrix : array_like (2n, n)
        The known structure ``[0; B2]`` of eq. B.8 (``B2`` square and invertible),
        e.g. ``[[0, 0], [0, 0], [1, 0], [0, 1]]`` for torques on a two-link arm.
    window : float
        Length (s) of the identification windows at whose ends
        :func:`~overactuated.identification.adaptive_tracking` records the local model.
    gamma : (g1, g2, g3)
        Adaptation gains of ``A``, ``B2`` and ``d`` (eq. B.5-B.7), >= 0; g2 is used only
        with ``learn_input_matrix``.
    gains : (K1, K2)
        Backstepping gains, scalars or one per axis, > 0.
    learn_input_matrix : bool
        Adapt ``B2`` too (eq. B.6); the thesis keeps it known.
    estimator_pole : float
        ``a`` in ``A_m = -a I`` of the series-parallel estimator (1/s), > 0.
    damping : float
        Nonlinear damping ``kappa >= 0``.
    leakage : float
        Full rate (1/s) of the switching sigma-modification, >= 0 (0: off).
    bounds : (M_A, M_d)
        Radii (Frobenius) around the initial estimates within which ``A_hat`` (the
        blocks other than A12) and ``d_hat`` leak nothing.
    projection : float or None
        Radius of the projection balls of ``A12_hat`` and ``B2_hat``, relative to the
        smallest singular value of their initial values, in ``(0, 0.9]``; None turns
        projection off (then an estimate can turn singular).
    rate_bound : float or (w_A, w_B, w_d)
        Cap (rad/s) on each column group's contribution to the identifier loop's natural
        frequency (normalisation); ``np.inf`` turns it off. Each ``rate * dt`` must stay
        below 2.5; the loop through the plant is faster by the square root of the ratio
        of the true to the modelled input gain (``|M^-1|`` against ``|B2|`` for an arm),
        so the default ``w_d = 400`` leaves room for a tenfold mismatch at 1 ms.

    Examples
    --------
    >>> import numpy as np
    >>> ctrl = AdaptiveBackstepping(np.vstack([np.zeros((2, 2)), np.eye(2)]))
    >>> ctrl.state_size, ctrl.n_dof, ctrl.n_inputs
    (24, 2, 2)
    """

    def __init__(self, input_matrix, *, window=2.0, gamma=(1e3, 1e2, 1e5), gains=(30.0, 30.0),
                 learn_input_matrix=False, estimator_pole=50.0, damping=1.0, leakage=10.0,
                 bounds=(1e2, 1e3), projection=0.5, rate_bound=(1e2, 1e2, 4e2)):
        B = as_matrix("input_matrix", input_matrix)
        nx, m = B.shape
        if nx % 2 or m != nx // 2:
            raise ShapeError(f"input_matrix must be [0; B2] of shape (2n, n); got shape {B.shape}")
        n = m
        scale = max(np.abs(B).max(), 1e-300)
        if np.abs(B[:n]).max() > 1e-12 * scale:
            raise InputError("input_matrix must have zero position rows (the inputs enter the velocity "
                             f"rows only, eq. B.8); its first {n} rows have max |entry| "
                             f"{np.abs(B[:n]).max():.3g}")
        B2 = B[n:]
        sv = np.linalg.svd(B2, compute_uv=False)
        if sv[-1] <= RANK_RTOL * sv[0]:          # the library's one rank rule
            raise RankError(f"input_matrix: B2 must be invertible; its singular values are {sv.tolist()}")
        g = as_vector("gamma", gamma, size=3)
        if np.any(g < 0):
            raise InputError(f"gamma must be >= 0; got {g.tolist()}")
        if learn_input_matrix and g[1] <= 0:
            raise InputError(f"gamma[1] (g2) must be > 0 with learn_input_matrix=True; got {g[1]}")
        if isinstance(gains, (str, bytes)) or not hasattr(gains, "__len__") or len(gains) != 2:
            raise ShapeError(f"gains must be a pair (K1, K2); got {describe(gains)}")
        K = list(gains)
        self.window = as_scalar("window", window)
        self.input_matrix = B
        self.gamma = g
        self.gains = (gain_vector("gains[0] (K1)", K[0], n), gain_vector("gains[1] (K2)", K[1], n))
        self.learn_input_matrix = bool(learn_input_matrix)
        self.estimator_pole = as_scalar("estimator_pole", estimator_pole)
        self.damping = as_scalar("damping", damping, strict=False)
        self.leakage = as_scalar("leakage", leakage, strict=False)
        bd = as_vector("bounds", bounds, size=2)
        self.bounds = (as_scalar("bounds[0] (M_A)", bd[0]), as_scalar("bounds[1] (M_d)", bd[1]))
        if projection is not None:
            projection = as_scalar("projection", projection)
            if projection > 0.9:
                raise InputError(f"projection must be in (0, 0.9] (the ball must exclude singular "
                                 f"matrices); got {projection}")
        self.projection = projection
        rb = numeric_array("rate_bound", rate_bound, float, "number or triple")
        rb = np.full(3, float(rb)) if rb.ndim == 0 else rb
        if rb.shape != (3,) or np.any(np.isnan(rb)) or np.any(rb <= 0):
            raise InputError("rate_bound must be > 0, a scalar or one per group (A, B2, d) "
                             f"(np.inf: no normalisation); got {rate_bound!r}")
        self.rate_bound = tuple(float(v) for v in rb)
        self.n_dof = n
        self.n_inputs = n
        self.reference_dof = n
        self._p1 = 2 * n + 1
        self._p2 = 2 * n + (n if self.learn_input_matrix else 0) + 1
        self.state_size = 2 * n + n * self._p1 + n * self._p2
        A0 = np.zeros((2 * n, 2 * n))
        A0[:n, n:] = np.eye(n)
        self._A0 = A0
        self._B20 = B2
        self._alpha = self._alpha_function()

    # --------------------------------------------------------------- layout
    def initial_state(self, t0, x0, reference):
        """``e_hat = e(t0)`` (zero prediction error), ``A = [[0, I], [0, 0]]``, ``d = 0``, ``B2`` given."""
        n = self.n_dof
        if reference is None:
            raise InputError("reference is required by AdaptiveBackstepping; got None")
        q, dq, _ = reference.at(t0)
        e = np.asarray(x0, float) - np.r_[q, dq]
        P1 = np.hstack([self._A0[:n], np.zeros((n, 1))])
        P2 = np.hstack([self._A0[n:], self._B20, np.zeros((n, 1))]) if self.learn_input_matrix else \
            np.hstack([self._A0[n:], np.zeros((n, 1))])
        return np.r_[e, P1.ravel(order="F"), P2.ravel(order="F")]

    def unpack(self, z) -> tuple[np.ndarray, LocalModel]:
        """``(e_hat, LocalModel)`` from internal states ``z`` of shape ``(K, state_size)``."""
        z = np.atleast_2d(np.asarray(z, dtype=float))
        n, K = self.n_dof, z.shape[0]
        eh = z[:, :2 * n]
        P1 = z[:, 2 * n:2 * n + n * self._p1].reshape(K, self._p1, n).transpose(0, 2, 1)
        P2 = z[:, 2 * n + n * self._p1:].reshape(K, self._p2, n).transpose(0, 2, 1)
        A = np.concatenate([P1[:, :, :2 * n], P2[:, :, :2 * n]], axis=1)
        d = np.concatenate([P1[:, :, -1], P2[:, :, -1]], axis=1)
        B = np.zeros((K, 2 * n, n))
        B[:, n:] = P2[:, :, 2 * n:3 * n] if self.learn_input_matrix else self._B20
        return eh, LocalModel(A=A, B=B, d=d)

    def lyapunov(self, z, e, model: LocalModel) -> np.ndarray:
        """Eq. B.4 along a run: ``|eps|^2 / 2 + sum_j |Theta_j - Theta_j*|^2 / (2 g_j)``.

        ``z`` ``(K, state_size)`` and ``e`` ``(K, 2n)`` are the samples of the run, ``model``
        the true local model (one ``A, B, d``, arrays of shape ``(2n, 2n)``, ``(2n, n)``,
        ``(2n,)``, or one per sample). Groups with a zero gain (not adapted) are left out.
        """
        eh, est = self.unpack(z)
        eps = eh - np.atleast_2d(e)
        V = 0.5 * np.sum(eps ** 2, axis=1)
        g1, g2, g3 = self.gamma
        if g1 > 0:
            V += np.sum((est.A - model.A) ** 2, axis=(1, 2)) / (2 * g1)
        if g3 > 0:
            V += np.sum((est.d - model.d) ** 2, axis=1) / (2 * g3)
        if self.learn_input_matrix:
            V += np.sum((est.B - model.B) ** 2, axis=(1, 2)) / (2 * g2)
        return V

    def check(self, *, dt, sampled=False):
        checks = [("rate_bound", r) for r in self.rate_bound] + [("estimator_pole", self.estimator_pole)]
        for name, rate in checks:
            if np.isfinite(rate) and rate * dt > 2.5:
                raise InputError(f"dt must resolve {name} = {rate:g} 1/s: {name} * dt must be <= 2.5 "
                                 f"(RK4 stability); got dt = {dt:g}")
        if sampled:
            # Forward Euler of the identifier loop eps' = -a eps + theta~ phi, theta~' = -gamma eps phi
            # (natural frequency^2 omega^2 = gamma |phi|^2 / m^2, damping 2 zeta omega = a) is stable
            # only for dt <= a / omega^2; the d group has phi = 1, the others are capped by rate_bound.
            a = self.estimator_pole
            g1, g2, g3 = self.gamma
            wA, wB, wd = self.rate_bound
            loops = [("d (gamma[2], rate_bound[2])", min(g3, wd ** 2))]
            if g1 > 0:
                loops.append(("A (rate_bound[0])", wA ** 2))
            if self.learn_input_matrix:
                loops.append(("B2 (rate_bound[1])", wB ** 2))
            for name, w2 in loops:
                if w2 * dt > a:
                    raise InputError(f"dt must be <= estimator_pole / omega^2 = {a / w2:.3g} s "
                                     f"with sampled=True "
                                     f"(forward Euler of the identifier loop of {name}, omega^2 = {w2:.3g}); "
                                     f"got dt = {dt:g}: run the identifier as a continuous law "
                                     f"(sampled=False) or at a higher rate")

    # ----------------------------------------------------------------- law
    def _alpha_function(self) -> ca.Function:
        """``(e1, P1, e2) -> (alpha1, d alpha1/d e1 e2)``: the virtual control and its rate.

        The rate holds ``theta_hat`` fixed (the modular design): the update laws' output is
        not fed into the control, where the fast ``d1_hat`` law (gain g3) would put
        measurement noise on ``q`` straight into the torque. Noise-free the first-row
        estimates do not move (``e1' = e2`` holds exactly), so nothing is lost.
        """
        n = self.n_dof
        e1 = ca.SX.sym("e1", n)
        P1 = ca.SX.sym("P1", n, self._p1)
        e2 = ca.SX.sym("e2", n)
        K1 = ca.DM(self.gains[0])
        kappa = self.damping
        A11, A12, d1 = P1[:, :n], P1[:, n:2 * n], P1[:, -1]
        gain = K1 + kappa * (1 + ca.dot(e1, e1))
        alpha = ca.solve(A12, -gain * e1 - ca.mtimes(A11, e1) - d1)
        dalpha = ca.solve(A12, -gain * e2 - 2 * kappa * ca.dot(e1, e2) * e1 - ca.mtimes(A11, e2))
        return ca.Function("alpha1", [e1, P1, e2], [alpha, dalpha], {"cse": True})

    def law(self, t, x, z, reference):
        n = self.n_dof
        g1, g2, g3 = (float(v) for v in self.gamma)
        wA, wB, wd = self.rate_bound
        MA, Md = self.bounds
        e = x - ca.vertcat(reference.q, reference.dq)
        e1, e2 = e[:n], e[n:]
        eh = z[:2 * n]
        P1 = ca.reshape(z[2 * n:2 * n + n * self._p1], n, self._p1)
        P2 = ca.reshape(z[2 * n + n * self._p1:], n, self._p2)
        # -eps: the gradient laws move against the prediction error (written with the sign
        # folded in, which saves a negation per estimate in every RK4 stage)
        neps = e - eh
        A = ca.vertcat(P1[:, :2 * n], P2[:, :2 * n])
        d = ca.vertcat(P1[:, -1], P2[:, -1])
        A12 = A[:n, n:]
        # eq. B.5 and B.7 with normalisation (the regressors e and 1 do not involve u)
        dA = ca.mtimes(neps / _norm(e, g1, wA), (g1 * e).T) if g1 > 0 else ca.SX.zeros(2 * n, 2 * n)
        dd = (g3 / _norm(ca.DM(1.0), g3, wd)) * neps if g3 > 0 else ca.SX.zeros(2 * n)
        if g1 > 0:
            # A12 (the position-from-velocity gain the backstepping inverts): projection
            dA12 = dA[:n, n:]
            if self.projection is not None:
                dA12 = project_ball(A12, np.eye(n), dA12, self.projection)
            # the other blocks: switching leakage outside the ball of radius M_A
            mask = np.ones((2 * n, 2 * n))
            mask[:n, n:] = 0.0
            dR = dA * mask
            if self.leakage > 0:
                dR = dR + switching_leakage((A - self._A0) * mask, 0, MA, self.leakage)[0]
            dA = dR + ca.vertcat(ca.horzcat(ca.SX.zeros(n, n), dA12), ca.SX.zeros(n, 2 * n))
        if g3 > 0 and self.leakage > 0:
            dd = dd + switching_leakage(d, 0, Md, self.leakage)[0]
        dP1 = ca.horzcat(dA[:n, :], dd[:n])
        # eq. B.8 by backstepping on the identified model
        alpha, dalpha = self._alpha(e1, P1, e2)
        z1, z2 = e1, e2 - alpha
        K2 = ca.DM(self.gains[1])
        Ae = ca.mtimes(A, e)
        v = (dalpha - Ae[n:] - d[n:] - ca.mtimes(A12.T, z1)
             - (K2 + self.damping * (1 + ca.dot(e, e))) * z2)
        blocks = [dA[n:, :]]
        if self.learn_input_matrix:
            B2 = P2[:, 2 * n:3 * n]
            u = ca.solve(B2, v)
            dB = ca.mtimes(neps[n:] / _norm(u, g2, wB), (g2 * u).T)     # eq. B.6
            if self.projection is not None:
                radius = self.projection * np.linalg.svd(self._B20, compute_uv=False)[-1]
                dB = project_ball(B2, self._B20, dB, radius)
            blocks.append(dB)
        else:
            B2 = ca.DM(self._B20)
            u = v if np.array_equal(self._B20, np.eye(n)) else ca.solve(B2, v)
        blocks.append(dd[n:])
        dP2 = ca.horzcat(*blocks)
        pred = Ae + d + ca.vertcat(ca.SX.zeros(n), ca.mtimes(B2, u))
        deh = self.estimator_pole * neps + pred
        return u, ca.vertcat(deh, ca.vec(dP1), ca.vec(dP2))


def _norm(phi, gamma, rate):
    """Normalisation of one column group (1 when off: ``rate = inf``)."""
    return normalisation(phi, gamma, rate) if np.isfinite(rate) else 1.0
