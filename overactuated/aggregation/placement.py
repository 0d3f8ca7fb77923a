"""Adaptive actuator aggregation on an FE structure: :func:`aggregate` (thesis V.A).

The loop of thesis Fig. 9 inserts actuators one at a time on a model. Here each
strategy works on the modal influence of the candidates, ``S_cand = Phi_r^T B_cand``
(r x N, mass-normalised modes), with the measure

- ``"static"``: ``log det(S S^T)`` of the chosen columns (needs k >= r);
- ``"gramian"``: ``log det`` of the modal controllability Gramian (closed form,
  damping ratio :data:`NOMINAL_DAMPING` in every mode);

and every result carries the certified bound of the same measure under the same
constraints from the convex relaxation
(:mod:`~overactuated.aggregation.relaxation`), so each strategy shows its gap.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError, ShapeError, describe
from ..systems import MechanicalSystem
from .atoms import Atoms
from .candidates import as_candidates, check_spacing_admits, default_candidates, min_pairwise_spacing
from .greedy import greedy_hamdan_nayfeh
from .measures import gramian_atoms, gramian_authority, hamdan_nayfeh, static_authority
from .relaxation import Relaxation, relax, round_relaxation
from .spread_qp import SpreadQP
from .swaps import swap_refine

#: Damping ratio used by the Gramian measure (the ranking of sets hardly depends on it
#: for light damping: the Gramian scales as 1 / zeta).
NOMINAL_DAMPING = 0.01
#: Default candidate grid: this many candidates per element, and at least MIN_CANDIDATES.
CANDIDATES_PER_ELEMENT = 8
MIN_CANDIDATES = 400
#: Default penalty of the spread QP (relative to the spread of the gains) when a hard
#: ``min_spacing`` is given: the spacing keeps the actuators apart, so the penalty only
#: breaks ties and the QP follows the marginal gain (0.02-0.06 nats from the bound).
DEFAULT_PENALTY = 0.01
#: Default penalty without a hard spacing. The gains are scaled to [0, 1] per insertion,
#: so a penalty comparable to the whole range of the gains is needed to outweigh the
#: gain of a second actuator next to the best spot: the unconstrained log det optimum
#: duplicates its support points (D-optimal designs have at most r(r+1)/2 of them), and
#: 0.01 reproduces those pairs. 1.0 with the kernel width ``length / (2 k)`` keeps the
#: actuators 0.65-1.0 ``length / k`` apart on cantilevers with 3-8 modes, 6-20 actuators,
#: 200-10000 candidates (the kernel and the gains do not depend on the
#: candidate density or the scale of the measure).
SOFT_PENALTY = 1.0

STRATEGIES = ("greedy", "spread-qp", "relax")
MEASURES = ("static", "gramian")
ACTUATORS = ("force", "moment")


@dataclass(frozen=True)
class Insertion:
    """One step of the aggregation history (the set after this insertion).

    Attributes
    ----------
    step : int
        1-based insertion number; the final entry of a polished result has
        ``stage="swaps"`` and describes the refined set.
    position : float
        Position inserted (nan for the swap entry).
    condition_number, smallest_singular_value, log_det : float
        Static authority of the modal influence of the set so far (thesis Fig. 11).
    gramian_log_det : float
        log det of the modal Gramian of the set (nominal damping; nan with rigid modes).
    min_spacing : float
        Smallest distance between two actuators of the set (inf for one).
    objective : float
        The strategy's own objective at this step: the Hamdan-Nayfeh index of the pick
        (greedy), the QP's optimal value (spread-qp), the relaxed weight of the pick
        (relax), the final measure (swaps).
    solve_time : float
        Seconds spent on this step.
    stage : str
        ``"insert"`` or ``"swaps"``.
    """

    step: int
    position: float
    condition_number: float
    smallest_singular_value: float
    log_det: float
    gramian_log_det: float
    min_spacing: float
    objective: float
    solve_time: float
    stage: str = "insert"


@dataclass(frozen=True, eq=False)
class AggregationResult:
    """Outcome of :func:`aggregate`.

    Attributes
    ----------
    positions : (k,) ndarray
        Actuator positions in insertion order (a swap puts its new position in the
        slot of the one it replaced).
    history : tuple of Insertion
        Per insertion, plus a final ``stage="swaps"`` entry when the set was polished.
    bound : float
        Certified upper bound of the measure over every feasible k-subset of the
        candidates (same spacing), from the relaxation.
    system : MechanicalSystem
        Full-order FE model with the chosen actuators (``structure.system``, C = 0).
    value : float
        The measure of the final set (``history[-1]``'s log det or Gramian log det).
    gap : float
        ``bound - value`` (nats), >= 0.
    strategy, measure : str
    indices : (k,) ndarray
        Indices of the chosen candidates, insertion order.
    candidates : (N,) ndarray
        The candidate positions.
    modal_influence : (r, k) ndarray
        ``S`` of the chosen set (columns in insertion order).
    frequencies : (r,) ndarray
        Natural frequencies of the r modes (rad/s).
    swaps : int
        Exchanges made by the polish.
    relaxation : Relaxation
        The relaxation behind the bound.
    actuators : list
        The fem actuator objects, insertion order.
    """

    positions: np.ndarray
    history: tuple
    bound: float
    system: MechanicalSystem
    value: float
    gap: float
    strategy: str
    measure: str
    indices: np.ndarray
    candidates: np.ndarray
    modal_influence: np.ndarray
    frequencies: np.ndarray
    swaps: int
    relaxation: Relaxation
    actuators: list


def candidate_influence(structure, candidates: np.ndarray, n_modes: int, actuator: str):
    """Modal influence ``Phi_r^T B`` of unit actuators at the candidates, and the modes.

    ``"force"``: point forces (beams), ``S = modes.at(x).T``; ``"moment"``: point
    moments (beam bending moment, ``modes.slope_at(x).T``; shaft torque,
    ``modes.at(x).T``). These equal ``modes.shapes.T @ structure.influence(...)``.
    """
    modes = structure.modes(n_modes)
    if actuator == "force":
        if getattr(structure, "dof_per_node", 2) != 2:
            raise InputError("actuator = 'force' needs a Beam; a TorsionShaft takes actuator = 'moment' "
                             "(point torques)")
        S = modes.at(candidates).T
    elif getattr(structure, "dof_per_node", 2) == 2:
        S = modes.slope_at(candidates).T
    else:
        S = modes.at(candidates).T
    return np.asarray(S, dtype=float), modes


def _actuator_objects(positions, actuator):
    from ..fem import PointForce, PointMoment

    cls = PointForce if actuator == "force" else PointMoment
    return [cls(float(p)) for p in positions]


def _history_entry(step, pos, S_set, freqs, objective, solve_time, stage="insert"):
    st = static_authority(S_set)
    if np.all(freqs > 0):
        gld = gramian_authority(S_set, freqs, NOMINAL_DAMPING).log_det
    else:
        gld = float("nan")
    return Insertion(step, float(pos), st.condition_number, st.smallest_singular_value, st.log_det,
                     gld, float("nan"), float(objective), float(solve_time), stage)


def _check_int(name, value, low):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"{name} must be an integer >= {low}; got {describe(value)}")
    return int(value)


def aggregate(structure, n_actuators, *, modes, strategy="spread-qp", measure="static",
              candidates=None, min_spacing=None, spread=None, penalty=None, actuator="force",
              polish=None, batch=1) -> AggregationResult:
    """Place ``n_actuators`` actuators on a structure by an effectiveness measure.

    Parameters
    ----------
    structure : overactuated.fem.Beam or TorsionShaft
    n_actuators : int
        Number k of actuators (k >= modes for ``measure="static"``).
    modes : int
        Number r of modes to control (at most the structure's DOF).
    strategy : {"greedy", "spread-qp", "relax"}
        ``"greedy"``: the thesis' Hamdan-Nayfeh rule (:mod:`.greedy`), no polish;
        ``"spread-qp"``: one convex QP per insertion (:mod:`.spread_qp`), then swaps;
        ``"relax"``: Joshi-Boyd relaxation rounded (largest weights), then swaps.
    measure : {"static", "gramian"}
    candidates : array_like, optional
        Candidate positions in ``[0, length]`` (sorted and de-duplicated here);
        default a uniform grid of ``max(8 n_elements, 400)`` positions without the
        clamped/fixed ends.
    min_spacing : float, optional
        Hard minimum distance between actuators (all strategies and the bound).
    spread : float, optional
        Kernel width of the spread QP (default ``min_spacing``, else
        ``length / (2 k)``).
    penalty : float, optional
        Spread penalty ``lambda`` relative to the spread of the gains (default
        :data:`DEFAULT_PENALTY` with a ``min_spacing``, :data:`SOFT_PENALTY` without:
        then the penalty alone has to spread the actuators, and the unconstrained
        log det optimum would pair them up).
    actuator : {"force", "moment"}
        Point forces (beams) or point moments (beam bending moments, shaft torques).
    polish : bool, optional
        Swap refinement at the end (default: True for spread-qp and relax, False
        for greedy). For spread-qp without ``min_spacing`` the swaps keep the
        smallest spacing the QP insertions reached (pure log det swaps would undo the
        spread and pair the actuators again); the bound stays the unconstrained one,
        so ``gap`` shows what the spread costs.
    batch : int
        Actuators per QP for spread-qp.

    Returns
    -------
    AggregationResult

    Raises
    ------
    InputError
        Unknown strategy/measure/actuator, ``modes`` beyond the model's DOF, more
        actuators than candidates, fewer actuators than modes for the static measure,
        no candidates (``ShapeError``), a spacing admitting fewer than k positions
        (``InfeasibleError``).
    """
    if strategy not in STRATEGIES:
        raise InputError(f"strategy must be one of {STRATEGIES}; got {strategy!r}")
    if measure not in MEASURES:
        raise InputError(f"measure must be one of {MEASURES}; got {measure!r}")
    if actuator not in ACTUATORS:
        raise InputError(f"actuator must be one of {ACTUATORS}; got {actuator!r}")
    k = _check_int("n_actuators", n_actuators, 1)
    r = _check_int("modes", modes, 1)
    n_dof = int(structure.n_dof)
    if r > n_dof:
        raise ShapeError(f"modes must be at most the model's {n_dof} DOF; got {r}")
    if measure == "static" and k < r:
        raise InputError(f"n_actuators must be >= modes = {r} for measure='static' "
                         f"(log det(S S^T) is -inf with fewer actuators than modes); got {k}")
    batch = _check_int("batch", batch, 1)
    length = float(structure.length)
    if candidates is None:
        count = max(CANDIDATES_PER_ELEMENT * int(structure.n_elements), MIN_CANDIDATES)
        # Ends where the actuator does no work: zero deflection (force) or zero slope/twist.
        dead = ("clamped", "pinned", "fixed") if actuator == "force" else ("clamped", "fixed")
        ends = [e for e, bc in zip((0.0, length), structure.bc) if bc in dead]
        x = default_candidates(length, count, exclude=tuple(ends))
    else:
        raw = np.asarray(candidates, dtype=float).ravel() if np.size(candidates) else np.zeros(0)
        x = as_candidates("candidates", np.unique(raw), length=length)
    if x.size == 0:
        raise ShapeError("candidates must hold at least one position; got none")
    if k > x.size:
        raise InputError(f"n_actuators must be at most the number of candidates ({x.size}); got {k}")
    if min_spacing is not None:
        min_spacing = float(min_spacing)
    check_spacing_admits(x, k, min_spacing)
    if spread is not None and not (np.isfinite(spread) and spread > 0):
        raise InputError(f"spread must be a positive length; got {describe(spread)}")
    if penalty is not None and not (np.isfinite(penalty) and penalty >= 0):
        raise InputError(f"penalty must be a non-negative number; got {describe(penalty)}")

    S_cand, md = candidate_influence(structure, x, r, actuator)
    freqs = np.asarray(md.frequencies, dtype=float)
    if measure == "gramian":
        if np.any(freqs <= 0):
            raise InputError("measure='gramian' needs elastic modes only (positive frequencies); "
                             f"the structure has {int(np.sum(freqs <= 0))} rigid-body mode(s)")
        atoms = Atoms.from_matrices(gramian_atoms(S_cand, freqs, NOMINAL_DAMPING))
    else:
        atoms = Atoms.rank_one(S_cand)
    if np.linalg.matrix_rank(atoms.weighted(np.ones(x.size))) < atoms.d:
        raise InputError("the candidates cannot control all requested modes (the modal influence of "
                         "all candidates together is rank deficient); add candidates or reduce modes")

    rel = relax(atoms, x, k, min_spacing)
    polish = strategy != "greedy" if polish is None else bool(polish)

    history: list[Insertion] = []
    chosen: list[int] = []

    def record(j, objective, dt):
        chosen.append(int(j))
        history.append(_history_entry(len(chosen), x[j], S_cand[:, chosen], freqs, objective, dt))

    if strategy == "greedy":
        picks, times, served = greedy_hamdan_nayfeh(S_cand, x, k, min_spacing)
        cos = hamdan_nayfeh(S_cand)
        for j, dt, m in zip(picks, times, served):
            record(j, cos[m, j], dt)
    elif strategy == "spread-qp":
        width = spread if spread is not None else (min_spacing or length / (2 * k))
        if penalty is None:
            penalty = DEFAULT_PENALTY if min_spacing else SOFT_PENALTY
        qp = SpreadQP(x, width, penalty, batch=batch)
        while len(chosen) < k:
            step = qp.step(atoms, chosen, k, min_spacing)
            for j in step.chosen:
                record(j, step.objective, step.solve_time / step.chosen.size)
    else:
        t0 = time.perf_counter()
        picks = round_relaxation(rel.z, atoms, x, k, min_spacing)
        dt = (time.perf_counter() - t0 + rel.solve_time) / k
        for j in picks:
            record(j, rel.z[j], dt)

    idx = np.array(chosen, dtype=int)
    n_swaps = 0
    if polish:
        t0 = time.perf_counter()
        keep = min_spacing
        if strategy == "spread-qp" and not min_spacing and idx.size > 1:
            # The spread came from the penalty: the polish must not undo it.
            keep = min_pairwise_spacing(x[idx])
        idx, n_swaps = swap_refine(atoms, idx, x, keep)
        history.append(_history_entry(len(idx), np.nan, S_cand[:, idx], freqs, atoms.log_det(idx),
                                      time.perf_counter() - t0, stage="swaps"))
    # Minimum spacing of each recorded set.
    prefix_sets = [idx] if polish else []
    spacings = [min_pairwise_spacing(x[chosen[: h.step]]) for h in history if h.stage == "insert"]
    spacings += [min_pairwise_spacing(x[s]) for s in prefix_sets]
    history = [replace(h, min_spacing=s) for h, s in zip(history, spacings)]

    value = atoms.log_det(idx)
    positions = x[idx]
    acts = _actuator_objects(positions, actuator)
    system = structure.system(acts)
    return AggregationResult(
        positions=positions, history=tuple(history), bound=float(rel.bound), system=system,
        value=float(value), gap=float(rel.bound - value), strategy=strategy, measure=measure,
        indices=idx, candidates=x, modal_influence=S_cand[:, idx], frequencies=freqs,
        swaps=int(n_swaps), relaxation=rel, actuators=acts)
