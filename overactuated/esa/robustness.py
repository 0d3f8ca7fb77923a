"""Robustness measures of a closed loop (thesis II.A.1, Theorem II.1)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..linalg import condition_number, orthonormal_columns
from ..validation import as_matrix


def match_poles(requested: np.ndarray, achieved: np.ndarray) -> np.ndarray:
    """``achieved`` reordered so that entry k is the one paired with ``requested[k]``.

    A minimum-cost one-to-one matching (Hungarian algorithm) on ``|requested_i -
    achieved_j|``, so repeated and clustered poles are paired without reuse.
    """
    cost = np.abs(requested[:, None] - achieved[None, :])
    rows, cols = linear_sum_assignment(cost)
    out = np.empty(requested.shape, dtype=complex)
    out[rows] = achieved[cols]
    return out


def margin(poles: np.ndarray, kappa: float) -> float:
    """Patel-Toda bound ``min(-Re lambda) / kappa`` (Theorem II.1) from poles and kappa.

    For an infinite kappa (defective closed loop) nothing is guaranteed: the
    result is 0 for a stable spectrum and ``min(-Re lambda) <= 0`` otherwise.
    """
    decay = float(np.min(-np.real(poles))) if np.size(poles) else np.inf
    if not np.isfinite(kappa):
        return min(decay, 0.0)
    return decay / kappa


def patel_toda_bound(A_cl, modes=None) -> float:
    """Patel-Toda stability-robustness bound ``min(-Re lambda_i) / kappa(Phi)``.

    Theorem II.1 (Patel and Toda 1980, via Bauer-Fike): if ``A_cl`` is
    diagonalisable with eigenvector matrix ``Phi`` and is stable, then
    ``A_cl + Delta`` stays asymptotically stable for every *unstructured*
    perturbation with spectral norm ``||Delta||_2 < min(-Re lambda_i) / kappa_2(Phi)``.
    ``Phi`` has unit columns here (any column scaling gives a valid bound; unit
    columns is the convention of :func:`overactuated.esa.assign`). For a normal
    ``A_cl`` (kappa = 1) this is the distance of the spectrum to the imaginary
    axis (Theorem II.2).

    Parameters
    ----------
    A_cl : (n, n) array_like
        Closed-loop matrix.
    modes : (n, n) array_like, optional
        Its eigenvectors, if known exactly (e.g. the unitary modes of a normal
        closed loop); otherwise ``numpy.linalg.eig`` is used.

    Returns
    -------
    float
        The bound; zero or negative when ``A_cl`` is not stable (then it bounds
        nothing), and 0 for a defective ``A_cl`` (kappa = inf).
    """
    A_cl = as_matrix("A_cl", A_cl, square=True)
    if modes is None:
        lam, modes = np.linalg.eig(A_cl)
    else:
        modes = np.asarray(modes, dtype=complex)
        lam = np.linalg.eigvals(A_cl)
    return margin(lam, condition_number(orthonormal_columns(modes)))
