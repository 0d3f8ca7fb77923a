"""Linear-algebra helpers used across the library.

The weighted minimum-norm right inverse (thesis eq. 2.12, DESIGN.md):

    B_W^+ = W B^T (B W B^T)^{-1},

with ``W`` symmetric positive definite (default identity). For ``B`` of full row
rank ``n``, ``u = B_W^+ y`` is the solution of ``B u = y`` that minimises
``u^T W^{-1} u``. It is computed with a Cholesky solve of ``B W B^T``, never an
explicit inverse. This is the one place in the library that computes it.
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
    """
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    W = check_weight(weight, m)
    WBt = B.T if W is None else W @ B.T
    G = B @ WBt
    G = 0.5 * (G + G.T)
    try:
        c, low = sla.cho_factor(G, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        raise RankError(f"B must have full row rank {n}; B W B^T is not positive definite") from None
    d = np.diag(c)
    if n and (d.min() / d.max()) ** 2 < rcond:
        raise RankError(
            f"B must have full row rank {n}; B W B^T has reciprocal condition "
            f"number about {(d.min() / d.max()) ** 2:.2e} < {rcond:g}")
    return WBt @ sla.cho_solve((c, low), Y, check_finite=False)


def orthonormal_columns(X: np.ndarray) -> np.ndarray:
    """Scale each column of ``X`` to unit 2-norm."""
    return X / np.linalg.norm(X, axis=0, keepdims=True)


def condition_number(X: np.ndarray) -> float:
    """2-norm condition number ``sigma_max / sigma_min`` (inf for singular ``X``)."""
    s = np.linalg.svd(X, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
