"""Linear-algebra helpers used across the library.

The weighted minimum-norm right inverse (thesis eq. 2.12, DESIGN.md):

    B_W^+ = W B^T (B W B^T)^{-1},

with ``W`` symmetric positive definite (default identity). For ``B`` of full row
rank ``n``, ``u = B_W^+ y`` is the solution of ``B u = y`` that minimises
``u^T W^{-1} u``. It is computed from a QR factorisation of ``(B L)^T`` (``W = L L^T``),
never an explicit inverse or the normal equations. This is the one place in the library that computes it.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

from .errors import RankError
from .validation import as_matrix, check_spd


def check_weight(weight, m: int, name: str = "weight") -> np.ndarray | None:
    """Validate an m x m symmetric positive definite weight (``None`` is identity)."""
    if weight is None:
        return None
    w = as_matrix(name, weight, rows=m, cols=m)
    return check_spd(name, w)


def weighted_pinv(B, weight=None, *, rcond: float = 1e-12) -> np.ndarray:
    """Weighted minimum-norm right inverse ``B_W^+ = W B^T (B W B^T)^{-1}`` (eq. 2.12).

    Parameters
    ----------
    B : (n, m) array_like
        Control influence matrix of full row rank ``n``.
    weight : (m, m) array_like, optional
        Symmetric positive definite ``W``; identity if omitted.
    rcond : float
        ``B W B^T`` with a reciprocal condition number below ``rcond`` is
        rejected as rank deficient.

    Returns
    -------
    (m, n) ndarray

    Raises
    ------
    RankError
        If ``B`` does not have full row rank (numerically).
    """
    B = as_matrix("B", B)
    return weighted_solve(B, np.eye(B.shape[0]), weight, rcond=rcond)


def weighted_solve(B, Y, weight=None, *, rcond: float = 1e-12) -> np.ndarray:
    """Return ``B_W^+ Y = W B^T (B W B^T)^{-1} Y`` without forming an inverse.

    ``Y`` is (n,) or (n, k). See :func:`weighted_pinv`.

    With ``W = L L^T`` (Cholesky) and ``C = B L``, ``B_W^+ = L C^T (C C^T)^{-1}
    = L Q R^{-T}`` where ``C^T = Q R`` is a thin QR factorisation. Working with
    ``C`` rather than ``B W B^T`` keeps the condition number of ``B`` instead of
    squaring it (one triangular solve, no normal equations).
    """
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    W = check_weight(weight, m)
    L = None if W is None else np.linalg.cholesky(W)
    C = B if L is None else B @ L
    Q, R = sla.qr(C.T, mode="economic", check_finite=False)
    d = np.abs(np.diag(R))
    if n and (d.max() == 0 or (d.min() / d.max()) ** 2 < rcond):
        ratio = 0.0 if d.max() == 0 else (d.min() / d.max()) ** 2
        raise RankError(
            f"B must have full row rank {n}; B W B^T has reciprocal condition "
            f"number about {ratio:.2e} < {rcond:g}")
    X = Q @ sla.solve_triangular(R, Y, trans="T", check_finite=False)
    return X if L is None else L @ X


def orthonormal_columns(X: np.ndarray) -> np.ndarray:
    """Scale each column of ``X`` to unit 2-norm."""
    return X / np.linalg.norm(X, axis=0, keepdims=True)


def condition_number(X: np.ndarray) -> float:
    """2-norm condition number ``sigma_max / sigma_min`` (inf for singular ``X``)."""
    s = np.linalg.svd(X, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
