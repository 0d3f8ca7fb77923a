"""The log det objective over candidate subsets: ``f(S) = log det(sum_{j in S} A_j)``.

Both measures are of this form with positive semidefinite atoms ``A_j`` (d x d):
``measure="static"`` has rank-one atoms ``A_j = s_j s_j^T`` (d = r, ``s_j`` the modal
influence of candidate j) and ``measure="gramian"`` the per-actuator Gramians
(d = 2r). ``f`` is concave in the relaxed weights ``z`` of
``A(z) = sum_j z_j A_j``, which is what the relaxation, the certified bound, the
marginal gains of the spread QP and the swaps all use.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla


@dataclass(frozen=True, eq=False)
class Atoms:
    """Atoms ``A_j`` of the log det measure over N candidates.

    Attributes
    ----------
    mats : (N, d, d) ndarray
        The atoms, symmetric positive semidefinite.
    vectors : (d, N) ndarray or None
        ``A_j = vectors[:, j] vectors[:, j]^T`` when the atoms have rank one (static).
    scale : float
        Typical size of an atom (mean trace / d): regularisations are relative to it.
    """

    mats: np.ndarray
    vectors: np.ndarray | None
    scale: float

    @classmethod
    def rank_one(cls, S: np.ndarray) -> Atoms:
        S = np.asarray(S, dtype=float)
        mats = np.einsum("in,jn->nij", S, S)
        return cls(mats, S, _scale(mats))

    @classmethod
    def from_matrices(cls, mats: np.ndarray) -> Atoms:
        mats = np.asarray(mats, dtype=float)
        return cls(mats, None, _scale(mats))

    @property
    def n(self) -> int:
        return self.mats.shape[0]

    @property
    def d(self) -> int:
        return self.mats.shape[1]

    def total(self, idx) -> np.ndarray:
        """``sum_{j in idx} A_j`` (d x d)."""
        idx = np.asarray(idx, dtype=int)
        if self.vectors is not None:
            V = self.vectors[:, idx]
            return V @ V.T
        return self.mats[idx].sum(axis=0) if idx.size else np.zeros((self.d, self.d))

    def weighted(self, z: np.ndarray) -> np.ndarray:
        """``A(z) = sum_j z_j A_j`` (d x d)."""
        if self.vectors is not None:
            return (self.vectors * z) @ self.vectors.T
        return np.einsum("n,nij->ij", z, self.mats)

    def log_det(self, idx) -> float:
        """``log det(sum_{j in idx} A_j)`` (-inf when singular)."""
        return log_det_psd(self.total(idx))

    def log_det_many(self, subsets: np.ndarray) -> np.ndarray:
        """log det for each row of an (n_subsets, k) index array (vectorised)."""
        if self.vectors is not None:
            V = self.vectors[:, subsets]  # d x n_sub x k
            T = np.einsum("isk,jsk->sij", V, V)
        else:
            T = self.mats[subsets].sum(axis=1)
        sign, ld = np.linalg.slogdet(T)
        return np.where(sign > 0, ld, -np.inf)

    def gains(self, base: np.ndarray, eps: float = 0.0) -> np.ndarray:
        """Marginal gains ``log det(B + A_j) - log det(B)`` for every candidate j.

        ``B = base + eps * scale * I`` must be positive definite: with a small ``eps``
        this is the linearisation of the log det at a (regularised) current set,
        ``log(1 + s_j^T B^-1 s_j)`` for rank-one atoms.
        """
        B = base + eps * self.scale * np.eye(self.d)
        L = sla.cholesky(0.5 * (B + B.T), lower=True, check_finite=False)
        if self.vectors is not None:
            G = sla.solve_triangular(L, self.vectors, lower=True, check_finite=False)
            return np.log1p(np.einsum("ij,ij->j", G, G))
        # L^-1 A_j L^-T for all j at once (batched matmul).
        Linv = sla.solve_triangular(L, np.eye(self.d), lower=True, check_finite=False)
        Y = Linv[None] @ self.mats @ Linv.T[None]
        d = self.d
        sign, ld = np.linalg.slogdet(np.eye(d)[None] + 0.5 * (Y + Y.transpose(0, 2, 1)))
        return ld

    def tangent_weights(self, Y: np.ndarray) -> np.ndarray:
        """``g_j = tr(Y^-1 A_j)``: gradient of ``log det A(z)`` at ``A(z) = Y``."""
        L = sla.cholesky(0.5 * (Y + Y.T), lower=True, check_finite=False)
        if self.vectors is not None:
            G = sla.solve_triangular(L, self.vectors, lower=True, check_finite=False)
            return np.einsum("ij,ij->j", G, G)
        Yinv = sla.cho_solve((L, True), np.eye(self.d), check_finite=False)
        return np.einsum("ij,nji->n", Yinv, self.mats)


def log_det_psd(A: np.ndarray) -> float:
    """log det of a symmetric positive semidefinite matrix (-inf when singular)."""
    sign, ld = np.linalg.slogdet(A)
    return float(ld) if sign > 0 else float("-inf")


def _scale(mats: np.ndarray) -> float:
    tr = np.trace(mats, axis1=1, axis2=2)
    s = float(np.mean(tr)) / mats.shape[1] if mats.size else 1.0
    return s if s > 0 else 1.0
