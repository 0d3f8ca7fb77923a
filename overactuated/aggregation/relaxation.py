"""Joshi-Boyd convex relaxation of actuator selection and its certified bound.

Selection of k of N candidates maximising ``log det(sum_{j in S} A_j)`` is relaxed
(Joshi and Boyd, "Sensor selection via convex optimization", IEEE TSP 57(2), 2009)
to

    maximise  log det(sum_j z_j A_j)
    s.t.      0 <= z <= 1,  sum z = k,
              sum of z over [x_i, x_i + d) <= 1 for every candidate i   (min spacing d).

The window (clique) constraints are exactly the minimum-spacing condition for
0/1 points; pairwise ``z_i + z_j <= 1`` would admit ``z = 1/2`` everywhere and a
looser bound. Every feasible k-subset is a feasible z, so the optimum bounds the
measure of every strategy under the same constraints.

The reported bound is certified independently of the solver's accuracy: for any
``Y > 0``, concavity of log det gives ``log det X <= log det Y + tr(Y^-1 X) - d``,
so with ``g_j = tr(Y^-1 A_j)``

    max over feasible z of log det A(z) <= log det Y - d + max over feasible z of g^T z,

and the last maximum is a linear programme over an interval (totally unimodular)
polytope, solved exactly by the dynamic programme
:func:`~overactuated.aggregation.candidates.max_weight_spaced`. With ``Y = A(z*)``
at the relaxation's optimum the two sides agree (KKT), so the certificate is tight.

Large candidate sets are solved by column generation: the relaxation on a coarse
subset, then the subset grown by the candidates the certificate's linear
programme selects and the neighbours of the support, until the certified gap is
below ``tol`` (the same bound, several times faster than a full solve).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cvxpy as cp
import numpy as np

from ..errors import SolverError
from .atoms import Atoms, log_det_psd
from .candidates import free_mask, max_spaced_count, max_weight_spaced, window_ends


@dataclass(frozen=True)
class Relaxation:
    """Outcome of :func:`relax`.

    Attributes
    ----------
    z : (N,) ndarray
        Relaxed weights on all candidates (feasible to solver accuracy).
    value : float
        ``log det A(z)`` at the returned weights.
    bound : float
        Certified upper bound of the measure of any feasible k-subset (the smallest
        certificate over the rounds; >= value up to the solver's feasibility tolerance).
    iterations : int
        Relaxations solved (column-generation rounds).
    active : int
        Candidates in the last relaxation solved.
    solve_time : float
        Wall time, seconds.
    """

    z: np.ndarray
    value: float
    bound: float
    iterations: int
    active: int
    solve_time: float


def certified_bound(atoms: Atoms, Y: np.ndarray, x: np.ndarray, k: int,
                    spacing: float | None) -> float:
    """Upper bound ``log det Y - d + max_{feasible z} tr(Y^-1 A(z))`` (module docstring).

    Valid for any symmetric positive definite ``Y``; tightest at the relaxation's optimum.
    """
    g = atoms.tangent_weights(Y)
    lp, _ = max_weight_spaced(g, x, k, spacing)
    return log_det_psd(Y) - atoms.d + lp


def _solve_restricted(atoms: Atoms, idx: np.ndarray, x: np.ndarray, k: int,
                      spacing: float | None) -> np.ndarray:
    """Solve the relaxation on the candidates ``idx`` (sorted) and return their z.

    Built anew per call on purpose (DESIGN prefers build-once Parameters): what
    changes between column-generation rounds is the structure, not data. The active
    set has a different size every round, and the window constraints depend on
    which candidates are active (their number and their index pairs). A cached tier
    would need a dense ``n x n`` Parameter for the windows (2e6 entries at n = 1500,
    slower to canonicalise than the sparse cumulative-sum form built here) and
    padding with variables fixed at zero, which slows the interior-point solve and
    can break Clarabel on this log det cone. Measured: compiling a round takes
    about a fifth of its solve (0.16 s of 1.0 s at 1500 candidates, 8 modes,
    spacing 0.03), and there are 1-4 rounds.
    """
    n, d = idx.size, atoms.d
    # Diagonal congruence scaling (log det shifts by a constant): the Gramian's position
    # and velocity states differ in scale by omega^2, which an interior-point solver
    # would otherwise see as ill-conditioning.
    mats = atoms.mats[idx]
    dg = np.sqrt(np.maximum(np.einsum("nii->i", mats) / n, 1e-300))
    Af = (mats / np.outer(dg, dg)[None]).reshape(n, d * d).T
    z = cp.Variable(n)
    A = cp.reshape(Af @ z, (d, d), order="F")
    cons = [z >= 0, z <= 1, cp.sum(z) == k]
    if spacing:
        xs = x[idx]
        ends = window_ends(xs, spacing)
        starts = np.arange(n)
        # Only maximal windows with at least two candidates constrain anything.
        keep = np.concatenate([[True], ends[1:] > ends[:-1]]) & (ends - starts >= 2)
        if keep.any():
            # Window sums as differences of a cumulative sum: O(N) nonzeros instead of
            # O(N * window length).
            c = cp.Variable(n + 1)
            cons += [c[0] == 0, c[1:] - c[:-1] == z, c[ends[keep]] - c[starts[keep]] <= 1]
    prob = cp.Problem(cp.Maximize(cp.log_det(0.5 * (A + A.T))), cons)
    errors = []
    for solver, opts in (("CLARABEL", {"chordal_decomposition_enable": False}), ("SCS", {"eps": 1e-7})):
        try:
            prob.solve(solver=solver, **opts)
        except cp.error.SolverError as exc:
            errors.append(f"{solver}: {exc}")
            continue
        if prob.status in ("optimal", "optimal_inaccurate") and z.value is not None:
            return np.clip(np.asarray(z.value), 0.0, 1.0)
        errors.append(f"{solver}: status {prob.status}")
    raise SolverError(f"the log det relaxation failed with every solver: {'; '.join(errors)}")


def relax(atoms: Atoms, x: np.ndarray, k: int, spacing: float | None = None, *,
          tol: float = 1e-4, max_active: int = 1500, max_rounds: int = 12) -> Relaxation:
    """Solve the relaxation (module docstring) and certify its bound.

    Parameters
    ----------
    atoms : Atoms
        Atoms of the measure on the N candidates.
    x : (N,) ndarray
        Candidate positions, strictly increasing.
    k : int
        Number of actuators.
    spacing : float, optional
        Minimum spacing.
    tol : float
        Stop when the certified bound exceeds the relaxation value by at most tol nats.
    max_active : int
        Above this many candidates, start from a coarse subset (column generation).
    """
    t0 = time.perf_counter()
    n = atoms.n
    if n <= max_active:
        active = np.arange(n)
    else:
        active = np.unique(np.linspace(0, n - 1, max_active // 2).round().astype(int))
        # The coarse subset must still admit k spaced positions.
        while max_spaced_count(x[active], spacing) < k:
            active = np.unique(np.concatenate([active, np.arange(n)[::max(1, n // (2 * active.size))]]))
    best = None
    rounds = 0
    while rounds < max_rounds:
        rounds += 1
        za = _solve_restricted(atoms, active, x, k, spacing)
        z = np.zeros(n)
        z[active] = za
        Y = atoms.weighted(z)
        value = log_det_psd(Y)
        g = atoms.tangent_weights(Y)
        lp, sel = max_weight_spaced(g, x, k, spacing)
        bound = value - atoms.d + lp
        if best is None or bound < best[2]:
            best = (z, value, bound)
        if bound - value <= tol or active.size == n:
            break
        # Column generation: add what the certificate's LP picks, the best tangent
        # weights, and the neighbourhood of the current support.
        support = active[za > 1e-6]
        width = max(2, int(np.ceil(n / max(active.size, 1))) + 1)
        near = (support[:, None] + np.arange(-width, width + 1)[None, :]).ravel()
        top = np.argsort(g)[-4 * k:]
        active = np.unique(np.clip(np.concatenate([active[za > 1e-6], near, sel, top,
                                                   active[:: max(1, active.size // 200)]]), 0, n - 1))
    z, value, bound = best
    return Relaxation(z, value, bound, rounds, int(active.size), time.perf_counter() - t0)


def round_relaxation(z: np.ndarray, atoms: Atoms, x: np.ndarray, k: int,
                     spacing: float | None) -> np.ndarray:
    """Round relaxed weights to k spaced candidates (largest weights first).

    A candidate is taken only if the rest can still be completed under the spacing;
    when weights run out, the largest marginal log det gain fills the set.
    """
    chosen: list[int] = []
    order = np.argsort(-z, kind="stable")
    for j in order:
        if len(chosen) == k or z[j] <= 1e-9:
            break
        if not free_mask(x, chosen, spacing)[j]:
            continue
        trial = chosen + [int(j)]
        if max_spaced_count(x, spacing, free_mask(x, trial, spacing)) >= k - len(trial):
            chosen = trial
    while len(chosen) < k:
        from .swaps import best_addition

        chosen.append(best_addition(atoms, chosen, x, k, spacing))
    return np.array(chosen, dtype=int)
