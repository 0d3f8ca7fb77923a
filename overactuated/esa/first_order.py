"""First-order eigenstructure assignment ``u = -K x`` (thesis II.A-II.B).

rank(B) = n (square or redundant actuation, Lemma II.1 and Theorem II.2): the
closed loop is chosen as ``A_cl = X T X^{-1}`` with ``T`` the real normal form of
the poles (:func:`~overactuated.esa.targets.real_block_form`) and ``X`` the target
(orthogonal for the built-in targets, so ``A_cl = Q T Q^T`` is normal and
kappa = 1), and the gain is the weighted minimum-norm solution of ``B K = A - A_cl``,

    K = B_W^+ (A - A_cl),   B_W^+ = W B^T (B W B^T)^{-1}     (eq. 2.12),

so ``A - B K = A_cl`` exactly (``B B_W^+ = I``). Any spectrum closed under
conjugation is assignable this way, repeated poles included (a normal matrix
with a repeated eigenvalue is still diagonalisable by a unitary matrix).

rank(B) < n: each mode can only be chosen in its allowable subspace; the work
is done by :func:`overactuated.esa.underactuated.place_underactuated`, started
from the target's modes; ``exact`` is False.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, SingularTargetError, SpectrumError, describe
from ..linalg import (
    check_weight,
    condition_number,
    orthonormal_columns,
    row_rank,
    weighted_norm,
    weighted_solve,
)
from ..systems import LinearSystem, _is_statespace, as_linear_pair
from ..validation import as_matrix, as_poles, conjugate_pairs
from .robustness import margin, match_poles
from .targets import min_gain_target, nearest_open_loop, range_of_b, real_block_form

TARGETS = ("min-gain", "range-of-b", "nearest-open-loop")
_SINGULAR_KAPPA = 1e12


@dataclass(frozen=True, eq=False)
class AssignmentResult:
    """Outcome of :func:`assign`.

    Attributes
    ----------
    gain : (m, n) ndarray
        ``K`` with ``u = -K x``.
    closed_loop : (n, n) ndarray
        ``A - B K`` (computed from the returned gain).
    poles : (n,) complex ndarray
        Eigenvalues of ``closed_loop``, matched one to one to the requested poles
        (``poles[i]`` is the achieved pole closest to the requested ``poles[i]``).
    modes : (n, n) complex ndarray
        Unit eigenvectors; column i belongs to ``poles[i]``. For rank(B) = n these
        are ``X V`` (V the unitary eigenvectors of T), not a numerical
        eigen-solve, so an orthogonal target gives kappa = 1 to rounding even for
        clustered or repeated poles.
    kappa : float
        2-norm condition number of ``modes``.
    stability_margin : float
        Patel-Toda bound ``min(-Re poles) / kappa`` (Theorem II.1); <= 0 if unstable.
    exact : bool
        True when the target modes are assigned exactly (rank(B) = n).
    target : (n, n) ndarray
        The real target ``X`` used (orthogonal for the built-in targets). Column k
        carries pole k; a pair ``(i, j)`` (``Im poles[i] > 0``) has mode
        ``(X[:, i] + 1j X[:, j]) / sqrt(2)``.
    target_name : str
        ``"min-gain"``, ``"range-of-b"``, ``"nearest-open-loop"`` or ``"user"``.
    gain_norm : float
        ``||K||_F``.
    weighted_gain_norm : float
        ``||W^{-1/2} K||_F``, the norm that the min-gain target minimises
        (equal to ``gain_norm`` without a weight).
    method : str
        ``"normal-form"`` (rank(B) = n, exact) or ``"underactuated"``.
    iterations : int
        Optimiser iterations (min-gain target or under-actuated improvement).
    start_gains : dict
        For the min-gain target: ``||W^{-1/2} K||_F`` of each heuristic start.
    target_gradient : float
        For the min-gain target: relative Riemannian gradient norm of the
        objective at ``target`` (see :class:`~overactuated.esa.targets.MinGainTarget`);
        NaN otherwise.
    """

    gain: np.ndarray
    closed_loop: np.ndarray
    poles: np.ndarray
    modes: np.ndarray
    kappa: float
    stability_margin: float
    exact: bool
    target: np.ndarray
    target_name: str
    gain_norm: float
    weighted_gain_norm: float
    method: str
    iterations: int = 0
    start_gains: dict = field(default_factory=dict)
    target_gradient: float = float("nan")


def assign(A, B=None, poles=None, *, target="min-gain", weight=None) -> AssignmentResult:
    """Assign the poles and (as nearly as possible) the target modes of ``x' = A x + B u``.

    Parameters
    ----------
    A : (n, n) array_like, LinearSystem or control.StateSpace
        State matrix, or a system (then ``B`` is None, or ``B`` is taken as the
        poles when ``poles`` is omitted).
    B : (n, m) array_like, optional
        Input matrix.
    poles : (n,) array_like
        Closed-loop poles, closed under conjugation.
    target : str or (n, n) array_like
        ``"min-gain"`` (default): the orthogonal target minimising
        ``||W^{-1/2} K||_F`` over O(n), pole order included (thesis erratum 4;
        :func:`~overactuated.esa.targets.min_gain_target`); never larger than
        the heuristics'. ``"range-of-b"``: ``U`` of the SVD of B (thesis II.B.1).
        ``"nearest-open-loop"``: polar factor of the open-loop modal matrix
        (Juang and Maghami). For these two, pole ``k`` is put on column ``k``,
        in the order given. A user matrix ``X`` (n x n, real, or complex with
        column i the mode of ``poles[i]`` and conjugate columns for conjugate
        poles) is assigned exactly as given: ``A_cl = X T X^{-1}``, so kappa is
        its (unit-column) condition number; a non-orthogonal X is not replaced.
        With rank(B) < n the target only seeds the under-actuated solver with
        its modes ``X V`` ("min-gain", defined through ``B_W^+``, seeds it with
        the range of B).
    weight : (m, m) array_like, optional
        Symmetric positive definite ``W`` of ``B_W^+`` (default identity); the
        gain minimises ``u^T W^{-1} u`` column by column.

    Returns
    -------
    AssignmentResult

    Raises
    ------
    ShapeError, NonFiniteError
        A not square, B with the wrong number of rows, a target of the wrong
        size, NaN or Inf.
    SpectrumError
        Wrong number of poles, poles not closed under conjugation, or (rank(B) < n)
        a pole repeated more than rank(B) times.
    NotPositiveDefiniteError
        ``weight`` not symmetric positive definite.
    SingularTargetError
        A user target that is singular (condition number above 1e12).
    UncontrollableError
        rank(B) < n and (A, B) not controllable (from the under-actuated solver).
    """
    if poles is None and B is not None and (isinstance(A, LinearSystem) or _is_statespace(A)):
        B, poles = None, B
    if poles is None:
        raise SpectrumError("poles must be given; got None")
    A, B = as_linear_pair(A, B)
    n, m = B.shape
    W = check_weight(weight, m)
    poles = as_poles("poles", poles, count=n)
    T, V = real_block_form(poles)
    user = _user_target(target, n, poles)
    rank = row_rank(B, W)
    if rank == n:
        return _assign_exact(A, B, poles, T, V, target, user, W)
    return _assign_underactuated(A, B, poles, T, V, target, user, W, rank)


def _user_target(target, n: int, poles: np.ndarray) -> np.ndarray | None:
    """Validate ``target``; return the real target matrix for a user matrix, else None."""
    if isinstance(target, str):
        if target not in TARGETS:
            raise InputError(f"target must be one of {TARGETS} or an n x n matrix; got {target!r}")
        return None
    if np.iscomplexobj(target):
        Z = as_matrix("target", target, rows=n, cols=n, dtype=complex)
        X = _real_basis(Z, poles)
    else:
        X = as_matrix("target", target, rows=n, cols=n)
    norms = np.linalg.norm(X, axis=0)
    kappa = condition_number(X / np.where(norms > 0, norms, 1.0)) if norms.min() > 0 else np.inf
    if not kappa < _SINGULAR_KAPPA:
        raise SingularTargetError(
            f"target must be an invertible n x n matrix; its condition number (unit columns) "
            f"is {kappa:.3g} >= {_SINGULAR_KAPPA:g}")
    return X


def _real_basis(Z: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Real target from complex modes: ``[Re z_i, Im z_i]`` on a pair's columns (i, j)."""
    real_idx, pairs = conjugate_pairs(poles)
    scale = np.maximum(np.linalg.norm(Z, axis=0), np.finfo(float).tiny)
    bad = [int(k) for k in real_idx if np.linalg.norm(Z[:, k].imag) > 1e-8 * scale[k]]
    if bad:
        raise InputError(f"target column {bad[0]} belongs to a real pole and must be real; "
                         f"got {describe(Z)} with a complex column")
    X = Z.real.copy()
    for i, j in pairs:
        if np.linalg.norm(Z[:, j] - np.conj(Z[:, i])) > 1e-8 * scale[i]:
            raise InputError(f"target columns {i} and {j} belong to conjugate poles and must "
                             f"be complex conjugates")
        X[:, i] = np.sqrt(2.0) * Z[:, i].real
        X[:, j] = np.sqrt(2.0) * Z[:, i].imag
    return X


def _heuristic(target: str, A: np.ndarray, B: np.ndarray) -> np.ndarray:
    return range_of_b(B) if target in ("range-of-b", "min-gain") else nearest_open_loop(A)


def _finish(A, B, K, poles, modes, W, target_X, name, exact, method, iterations, start_gains,
            target_gradient=float("nan")):
    closed = A - B @ K
    achieved = match_poles(poles, np.linalg.eigvals(closed))
    modes = orthonormal_columns(modes)
    kappa = condition_number(modes)
    wnorm = weighted_norm(K, W)
    return AssignmentResult(
        gain=K, closed_loop=closed, poles=achieved, modes=modes, kappa=kappa,
        stability_margin=margin(achieved, kappa), exact=exact, target=target_X, target_name=name,
        gain_norm=float(np.linalg.norm(K)), weighted_gain_norm=wnorm, method=method,
        iterations=int(iterations), start_gains=dict(start_gains),
        target_gradient=float(target_gradient))


def _assign_exact(A, B, poles, T, V, target, user, W) -> AssignmentResult:
    iterations, start_gains, grad = 0, {}, float("nan")
    if user is not None:
        X, name = user, "user"
        A_cl = np.linalg.solve(X.T, (X @ T).T).T  # X T X^{-1}
    else:
        name = target
        if target == "min-gain":
            opt = min_gain_target(A, B, poles, W, T=T)
            X, iterations, start_gains, grad = opt.Q, opt.iterations, opt.start_values, opt.gradient
        else:
            X = _heuristic(target, A, B)
        A_cl = X @ T @ X.T
    K = weighted_solve(B, A - A_cl, W)
    return _finish(A, B, K, poles, X @ V, W, X, name, True, "normal-form", iterations, start_gains,
                   grad)


def _assign_underactuated(A, B, poles, T, V, target, user, W, rank) -> AssignmentResult:
    # With a diagonalisable closed loop a pole of multiplicity k needs k
    # independent eigenvectors; rank(A - lambda I - B K) >= n - rank(B) for a
    # controllable pair, so k <= rank(B).
    scale = np.maximum(np.abs(poles), 1.0)
    close = np.abs(poles[:, None] - poles[None, :]) <= 1e-10 * np.maximum(scale[:, None], scale[None, :])
    mult = close.sum(axis=1)
    if mult.max() > rank:
        k = int(np.argmax(mult))
        raise SpectrumError(
            f"poles: with rank(B) = {rank} < n = {A.shape[0]} a pole can be repeated at most "
            f"{rank} times; {poles[k]:.6g} appears {int(mult[k])} times")
    # min-gain is defined through B_W^+, which needs rank(B) = n: start from range of B.
    X = user if user is not None else _heuristic(target, A, B)
    name = "user" if user is not None else target
    from .underactuated import place_underactuated

    X0 = orthonormal_columns(X @ V)
    res = place_underactuated(A, B, poles, X0, weight=W)
    K = np.asarray(res.gain, dtype=float)
    return _finish(A, B, K, poles, np.asarray(res.modes, dtype=complex), W, X, name, False,
                   "underactuated", getattr(res, "iterations", 0), {})
