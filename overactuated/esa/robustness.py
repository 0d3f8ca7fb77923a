"""Robustness measures of a closed loop (thesis II.A.1, Theorem II.1)."""

from __future__ import annotations

import numpy as np

from ..linalg import condition_number, orthonormal_columns
from ..validation import as_matrix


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
    margin = float(np.min(-lam.real)) if lam.size else np.inf
    kappa = condition_number(orthonormal_columns(modes))
    if not np.isfinite(kappa):
        return min(margin, 0.0)
    return margin / kappa
