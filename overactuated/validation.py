"""Argument checks shared by every module.

Each check takes the argument's public name so that the message of the raised
exception (from :mod:`overactuated.errors`) names it, says what was expected
and what was given.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .errors import (
    InputError,
    NonFiniteError,
    NotPositiveDefiniteError,
    ShapeError,
    SpectrumError,
    describe,
)


def as_matrix(name: str, value, *, rows: int | None = None, cols: int | None = None,
              square: bool = False, allow_sparse: bool = False, allow_empty: bool = False, dtype=float):
    """Return ``value`` as a finite 2-D array (or sparse matrix if allowed).

    Parameters
    ----------
    name : str
        The argument's public name (the error messages use it).
    value : array_like or sparse matrix
        What the caller passed.
    rows, cols : int, optional
        Required numbers of rows and columns.
    square : bool
        Require a square matrix.
    allow_sparse : bool
        Return a sparse ``value`` as CSR instead of rejecting it.
    allow_empty : bool
        Accept a matrix with no rows or no columns.
    dtype : numpy dtype
        Result dtype (``float`` by default; complex input must then be real).

    Returns
    -------
    ndarray or scipy.sparse.csr_matrix

    Raises
    ------
    ShapeError
        If ``value`` is not a numeric 2-D array (strings, ragged lists, objects), its
        size differs from ``rows``/``cols``/square, or it is empty (unless ``allow_empty``).
    NonFiniteError
        If it holds NaN or Inf.
    InputError
        If it is complex with a nonzero imaginary part (and ``dtype`` is real).

    Examples
    --------
    >>> as_matrix("B", [[1, 2], [3, 4]], rows=2)
    array([[1., 2.],
           [3., 4.]])
    >>> as_matrix("B", [[1, 2], [3]])
    Traceback (most recent call last):
    ...
    overactuated.errors.ShapeError: B must be a numeric matrix; got [[1, 2], [3]]
    """
    if allow_sparse and sp.issparse(value):
        try:
            mat = sp.csr_matrix(value, dtype=dtype)
        except (TypeError, ValueError) as exc:
            raise ShapeError(f"{name} must be a numeric matrix; got {describe(value)}") from exc
        data = mat.data
    else:
        mat = numeric_array(name, value, dtype, "matrix")
        data = mat
    if mat.ndim != 2:
        raise ShapeError(f"{name} must be a 2-D matrix; got {describe(mat)}")
    r, c = mat.shape
    if square and r != c:
        raise ShapeError(f"{name} must be square; got shape {mat.shape}")
    if rows is not None and r != rows:
        raise ShapeError(f"{name} must have {rows} rows; got shape {mat.shape}")
    if cols is not None and c != cols:
        raise ShapeError(f"{name} must have {cols} columns; got shape {mat.shape}")
    if not allow_empty and (r == 0 or c == 0):
        raise ShapeError(f"{name} must not be empty; got shape {mat.shape}")
    if not np.all(np.isfinite(data)):
        raise NonFiniteError(f"{name} must be finite; it holds NaN or Inf")
    return mat


def numeric_array(name: str, value, dtype, what: str) -> np.ndarray:
    """``np.asarray(value, dtype)`` for numbers only, with named errors.

    Strings, ragged nested lists and other objects become :class:`ShapeError`;
    complex values with a nonzero imaginary part become :class:`InputError` (for a
    real ``dtype``), since ``np.asarray(complex, float)`` would silently drop it.

    Parameters
    ----------
    name : str
        The argument's public name.
    value : array_like
        What the caller passed.
    dtype : numpy dtype
        Result dtype.
    what : str
        What the argument is, for the message (``"matrix"``, ``"vector"``, ...).

    Returns
    -------
    ndarray

    Examples
    --------
    >>> numeric_array("v", [1, 2], float, "vector")
    array([1., 2.])
    >>> numeric_array("v", [1 + 2j], float, "vector")
    Traceback (most recent call last):
    ...
    overactuated.errors.InputError: v must be real; got a complex array with nonzero imaginary part
    """
    try:
        arr = np.asarray(value)
    except (TypeError, ValueError) as exc:  # ragged nested sequences
        raise ShapeError(f"{name} must be a numeric {what}; got {describe(value)}") from exc
    if arr.dtype.kind not in "biufc":
        raise ShapeError(f"{name} must be a numeric {what}; got {describe(value)}")
    if np.dtype(dtype).kind != "c" and arr.dtype.kind == "c":
        if np.any(arr.imag):
            raise InputError(f"{name} must be real; got a complex array with nonzero imaginary part")
        arr = arr.real
    return arr.astype(dtype, copy=False)


def as_scalar(name: str, value, *, strict: bool = True) -> float:
    """Return ``value`` as a finite real number that is > 0 (``strict``) or >= 0.

    Parameters
    ----------
    name : str
        The argument's public name.
    value : float
        What the caller passed.
    strict : bool
        Require > 0 (default) rather than >= 0.

    Returns
    -------
    float

    Raises
    ------
    InputError
        If it is not a real number, not finite, or out of range.

    Examples
    --------
    >>> as_scalar("dt", 0.01)
    0.01
    >>> as_scalar("gamma", 0, strict=False)
    0.0
    >>> as_scalar("dt", 0)
    Traceback (most recent call last):
    ...
    overactuated.errors.InputError: dt must be finite and > 0; got 0.0
    """
    rel = "> 0" if strict else ">= 0"
    # float("1e-3") would accept a string, float(True) a flag
    if isinstance(value, (str, bytes, bool, np.bool_)):
        raise InputError(f"{name} must be a real number {rel}; got {describe(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} must be a real number {rel}; got {describe(value)}") from exc
    if not (np.isfinite(v) and (v > 0 if strict else v >= 0)):
        raise InputError(f"{name} must be finite and {rel}; got {v}")
    return v


def as_integer(name: str, value, *, minimum: int = 0) -> int:
    """Return ``value`` as a Python int >= ``minimum`` (bools and floats are rejected).

    Parameters
    ----------
    name : str
        The argument's public name.
    value : int
        What the caller passed.
    minimum : int
        Smallest accepted value.

    Returns
    -------
    int

    Raises
    ------
    InputError
        If it is not an integer, or is below ``minimum``.

    Examples
    --------
    >>> as_integer("workers", 2, minimum=1)
    2
    >>> as_integer("workers", 0, minimum=1)
    Traceback (most recent call last):
    ...
    overactuated.errors.InputError: workers must be an integer >= 1; got 0
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}; got {describe(value)}")
    return int(value)


def as_vector(name: str, value, *, size: int | None = None, allow_empty: bool = False,
              dtype=float) -> np.ndarray:
    """Return ``value`` as a finite 1-D array of the given size (a scalar is one entry).

    Raises the errors of :func:`as_matrix`, for a vector.

    Parameters
    ----------
    name : str
        The argument's public name.
    value : array_like or float
        What the caller passed.
    size : int, optional
        Required number of entries.
    allow_empty : bool
        Accept an empty vector.
    dtype : numpy dtype
        Result dtype.

    Returns
    -------
    (size,) ndarray

    Examples
    --------
    >>> as_vector("lower", -1.0)
    array([-1.])
    >>> as_vector("u0", [0.0, 0.0], size=3)
    Traceback (most recent call last):
    ...
    overactuated.errors.ShapeError: u0 must have 3 entries; got 2
    """
    vec = numeric_array(name, value, dtype, "vector")
    if vec.ndim == 0:
        vec = vec.reshape(1)
    if vec.ndim != 1:
        raise ShapeError(f"{name} must be a 1-D vector; got {describe(vec)}")
    if size is not None and vec.size != size:
        raise ShapeError(f"{name} must have {size} entries; got {vec.size}")
    if not allow_empty and vec.size == 0:
        raise ShapeError(f"{name} must not be empty")
    if not np.all(np.isfinite(vec)):
        raise NonFiniteError(f"{name} must be finite; it holds NaN or Inf")
    return vec


def check_spd(name: str, mat, *, rtol: float = 1e-10) -> np.ndarray:
    """Check that a dense or sparse matrix is symmetric positive definite.

    Symmetry is checked to ``rtol`` relative to the largest entry; definiteness
    by a Cholesky factorisation (dense) or the pivots of a symmetric LDL^T
    factorisation (sparse). Returns the matrix, symmetrised.

    Parameters
    ----------
    name : str
        The argument's public name.
    mat : (n, n) ndarray or sparse matrix
        The matrix.
    rtol : float
        Largest asymmetry accepted, relative to the largest entry.

    Returns
    -------
    ndarray or scipy.sparse.csr_matrix
        ``(mat + mat^T) / 2``.

    Examples
    --------
    >>> import numpy as np
    >>> check_spd("M", np.array([[2.0, 1.0], [1.0, 2.0]]))
    array([[2., 1.],
           [1., 2.]])
    >>> check_spd("M", np.array([[1.0, 0.0], [1.0, 1.0]]))
    Traceback (most recent call last):
    ...
    overactuated.errors.NotPositiveDefiniteError: M must be symmetric positive definite; it is not ...
    """
    scale = abs(mat).max() if mat.size else 1.0
    asym = abs(mat - mat.T).max() if mat.size else 0.0
    if asym > rtol * max(scale, 1e-300):
        raise NotPositiveDefiniteError(
            f"{name} must be symmetric positive definite; it is not symmetric "
            f"(max |{name} - {name}^T| = {asym:.3g}, max |{name}| = {scale:.3g})")
    if sp.issparse(mat):
        sym = sp.csc_matrix((mat + mat.T) * 0.5)
        pivots = _symmetric_pivots(sym)
        if pivots is None or not np.all(pivots > 0):
            worst = float("nan") if pivots is None else float(pivots.min())
            raise NotPositiveDefiniteError(
                f"{name} must be symmetric positive definite; a symmetric LDL^T factorisation "
                f"has a non-positive pivot ({worst:.3g})")
        return sp.csr_matrix(sym)
    sym = 0.5 * (mat + mat.T)
    try:
        np.linalg.cholesky(sym)
    except np.linalg.LinAlgError:
        lam_min = float(np.linalg.eigvalsh(sym)[0])
        raise NotPositiveDefiniteError(
            f"{name} must be symmetric positive definite; its smallest eigenvalue is {lam_min:.3g}"
        ) from None
    return sym


def _symmetric_pivots(sym) -> np.ndarray | None:
    """Pivots of ``P A P^T = L D L^T`` (sparse, symmetric ordering, no pivoting).

    A symmetric matrix is positive definite exactly when all these pivots are
    positive (Sylvester's criterion on the leading minors of ``P A P^T``).
    SuperLU in symmetric mode with a zero pivot threshold keeps the diagonal
    pivots, so ``diag(U) = D``. Returns None when a pivot is exactly zero.
    """
    from scipy.sparse.linalg import splu

    try:
        lu = splu(sym, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                  options={"SymmetricMode": True})
    except RuntimeError:  # "Factor is exactly singular"
        return None
    return lu.U.diagonal()


def as_poles(name: str, value, *, count: int, tol: float = 1e-10) -> np.ndarray:
    """Return ``value`` as a complex vector of ``count`` poles closed under conjugation.

    Tolerances are relative to the spectrum's scale ``max |pole|``
    (docs/concepts/conventions.rst, "Scale-aware tolerances"), so a spectrum and
    its copy times any factor are read alike: poles whose imaginary part is at
    most ``tol`` times that scale are made exactly real, and conjugate partners
    (matched to ``1e-8`` times it) are made exact conjugates.

    Parameters
    ----------
    name : str
        The argument's public name.
    value : (count,) array_like
        The poles.
    count : int
        Required number of poles.
    tol : float
        Relative size (to ``max |pole|``) below which an imaginary part is dropped.

    Returns
    -------
    (count,) complex ndarray

    Raises
    ------
    SpectrumError
        Wrong count, not numbers (strings, ragged lists), or a complex pole
        without its conjugate.
    NonFiniteError
        NaN or Inf.

    Examples
    --------
    >>> as_poles("poles", [-1 + 2j, -1 - 2j, -3], count=3)
    array([-1.+2.j, -1.-2.j, -3.+0.j])
    >>> as_poles("poles", [-1 + 2j, -3], count=2)
    Traceback (most recent call last):
    ...
    overactuated.errors.SpectrumError: poles must be closed under complex conjugation; -1+2j has no conjugate
    """
    try:
        poles = numeric_array(name, value, complex, "vector of poles").ravel()
    except ShapeError as exc:
        raise SpectrumError(str(exc)) from None
    if not np.all(np.isfinite(poles)):
        raise NonFiniteError(f"{name} must be finite; it holds NaN or Inf")
    if poles.size != count:
        raise SpectrumError(f"{name} must hold {count} poles; got {poles.size}")
    poles = poles.copy()
    scale = float(np.max(np.abs(poles))) if poles.size else 0.0
    real = np.abs(poles.imag) <= tol * scale
    poles[real] = poles[real].real
    unmatched = list(np.flatnonzero(~real))
    while unmatched:
        i = unmatched.pop(0)
        target = np.conj(poles[i])
        if not unmatched:
            raise SpectrumError(
                f"{name} must be closed under complex conjugation; {poles[i]:.6g} has no conjugate")
        dist = np.abs(poles[unmatched] - target)
        k = int(np.argmin(dist))
        if dist[k] > 1e-8 * scale:
            raise SpectrumError(
                f"{name} must be closed under complex conjugation; {poles[i]:.6g} has no conjugate")
        j = unmatched.pop(k)
        poles[j] = np.conj(poles[i])
    return poles


def conjugate_pairs(poles: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Split poles (closed under conjugation) into real ones and conjugate pairs.

    Returns the indices of the real poles and a list of ``(i, j)`` index pairs with
    ``Im poles[i] > 0`` and ``poles[j] == conj(poles[i])``.

    Parameters
    ----------
    poles : (n,) complex ndarray
        Closed under conjugation, as :func:`as_poles` returns them.

    Returns
    -------
    real : ndarray of int
    pairs : list of (int, int)

    Examples
    --------
    >>> import numpy as np
    >>> conjugate_pairs(np.array([-1 - 2j, -3 + 0j, -1 + 2j]))
    (array([1]), [(2, 0)])
    """
    real_idx = np.flatnonzero(poles.imag == 0)
    pairs = []
    used = set()
    for i in np.flatnonzero(poles.imag > 0):
        cands = [j for j in np.flatnonzero(poles.imag < 0) if j not in used]
        j = min(cands, key=lambda k: abs(poles[k] - np.conj(poles[i])))
        used.add(j)
        pairs.append((int(i), int(j)))
    return real_idx, pairs
