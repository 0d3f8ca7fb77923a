"""Element matrices and their vectorised assembly.

Euler-Bernoulli beam: Hermite cubic element, DOF ``(w_1, theta_1, w_2, theta_2)``
(deflection and rotation ``theta = dw/dx`` at both nodes), consistent mass
(Przemieniecki, *Theory of Matrix Structural Analysis*, 1968, eq. 11.33; the
standard ``rho A h / 420 [156, 22h, 54, -13h; ...]``).

Torsion shaft: linear element, DOF ``(phi_1, phi_2)`` (twist), consistent mass
``rho I_p h / 6 [2, 1; 1, 2]``.

All functions take per-element arrays (length ``n_elements``) and return stacks of
element matrices of shape ``(n_elements, d, d)``, so assembly is a single COO
build with no Python loop over elements.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp


def beam_stiffness(h: np.ndarray, EI: np.ndarray) -> np.ndarray:
    """Hermite beam element stiffness ``EI/h^3 [[12, 6h, -12, 6h], ...]``, shape (ne, 4, 4)."""
    h = np.asarray(h, float)
    c = (EI / h**3)[:, None, None]
    h1 = h[:, None, None]
    base = np.array([[12.0, 6.0, -12.0, 6.0],
                     [6.0, 4.0, -6.0, 2.0],
                     [-12.0, -6.0, 12.0, -6.0],
                     [6.0, 2.0, -6.0, 4.0]])
    # powers of h carried by each entry: rotation DOF (index 1, 3) bring one h each
    powers = np.array([0, 1, 0, 1])
    p = powers[:, None] + powers[None, :]
    return c * base[None] * h1 ** p[None]


def beam_mass(h: np.ndarray, rhoA: np.ndarray) -> np.ndarray:
    """Consistent Hermite beam element mass ``rho A h / 420 [[156, 22h, 54, -13h], ...]``."""
    h = np.asarray(h, float)
    c = (rhoA * h / 420.0)[:, None, None]
    h1 = h[:, None, None]
    base = np.array([[156.0, 22.0, 54.0, -13.0],
                     [22.0, 4.0, 13.0, -3.0],
                     [54.0, 13.0, 156.0, -22.0],
                     [-13.0, -3.0, -22.0, 4.0]])
    powers = np.array([0, 1, 0, 1])
    p = powers[:, None] + powers[None, :]
    return c * base[None] * h1 ** p[None]


def beam_flexibility(h: np.ndarray, EI: np.ndarray) -> np.ndarray:
    """Inverse of the element's right-node stiffness block (cantilever flexibility).

    With the left node held, the element's right-node stiffness is
    ``EI/h^3 [[12, -6h], [-6h, 4h^2]]``; its inverse is the textbook cantilever
    flexibility ``[[h^3/(3EI), h^2/(2EI)], [h^2/(2EI), h/EI]]``, computed here in
    closed form (no cancellation), which is what keeps the modal solution accurate.
    """
    h = np.asarray(h, float)
    out = np.empty((h.size, 2, 2))
    out[:, 0, 0] = h**3 / (3.0 * EI)
    out[:, 0, 1] = out[:, 1, 0] = h**2 / (2.0 * EI)
    out[:, 1, 1] = h / EI
    return out


def shaft_stiffness(h: np.ndarray, GJ: np.ndarray) -> np.ndarray:
    """Linear torsion element stiffness ``GJ/h [[1, -1], [-1, 1]]``, shape (ne, 2, 2)."""
    c = (GJ / np.asarray(h, float))[:, None, None]
    return c * np.array([[1.0, -1.0], [-1.0, 1.0]])[None]


def shaft_mass(h: np.ndarray, rhoIp: np.ndarray) -> np.ndarray:
    """Consistent torsion element mass ``rho I_p h / 6 [[2, 1], [1, 2]]``."""
    c = (rhoIp * np.asarray(h, float) / 6.0)[:, None, None]
    return c * np.array([[2.0, 1.0], [1.0, 2.0]])[None]


def hermite(xi: np.ndarray, h: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Hermite cubic shape functions (or their x-derivatives) at local ``xi`` in [0, 1].

    Returns shape ``(len(xi), 4)`` for DOF ``(w_1, theta_1, w_2, theta_2)``.
    """
    xi = np.asarray(xi, float)
    h = np.broadcast_to(np.asarray(h, float), xi.shape)
    if derivative == 0:
        return np.stack([1 - 3 * xi**2 + 2 * xi**3,
                         h * (xi - 2 * xi**2 + xi**3),
                         3 * xi**2 - 2 * xi**3,
                         h * (-xi**2 + xi**3)], axis=-1)
    if derivative == 1:
        return np.stack([(-6 * xi + 6 * xi**2) / h,
                         1 - 4 * xi + 3 * xi**2,
                         (6 * xi - 6 * xi**2) / h,
                         -2 * xi + 3 * xi**2], axis=-1)
    raise ValueError("derivative must be 0 or 1")


def linear(xi: np.ndarray, h: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Linear shape functions (or x-derivatives) at local ``xi``, shape (len(xi), 2)."""
    xi = np.asarray(xi, float)
    if derivative == 0:
        return np.stack([1 - xi, xi], axis=-1)
    h = np.broadcast_to(np.asarray(h, float), xi.shape)
    return np.stack([-1 / h, 1 / h], axis=-1)


def element_dofs(n_elements: int, dof_per_node: int) -> np.ndarray:
    """Global DOF indices of each element (node-major numbering), shape (ne, 2 d)."""
    d = dof_per_node
    first = np.arange(n_elements)[:, None] * d
    return first + np.arange(2 * d)[None, :]


def assemble(element_matrices: np.ndarray, dofs: np.ndarray, n: int) -> sp.csr_matrix:
    """Sum element matrices into an ``n x n`` CSR matrix (one vectorised COO build).

    ``dofs[e, i]`` is the global index of local DOF ``i`` of element ``e``; a negative
    index marks a constrained DOF, whose rows and columns are dropped.
    """
    ne, p, _ = element_matrices.shape
    rows = np.repeat(dofs, p, axis=1).ravel()
    cols = np.tile(dofs, (1, p)).ravel()
    vals = element_matrices.ravel()
    if dofs.min() < 0:
        keep = (rows >= 0) & (cols >= 0)
        rows, cols, vals = rows[keep], cols[keep], vals[keep]
    mat = sp.coo_matrix((vals, (rows, cols)), shape=(n, n))
    return mat.tocsr()
