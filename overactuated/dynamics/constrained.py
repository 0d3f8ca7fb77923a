"""Manipulators with holonomic (closed-chain) constraints: thesis eq. 3.1-3.3 and 3.8-3.12.

A :class:`ConstrainedManipulator` is a :class:`~overactuated.dynamics.Manipulator`
``M(q) q'' + h(q, q') = B(q) u + J(q)^T lambda`` with ``k`` holonomic constraints
``Phi(q) = 0`` and Jacobian ``J = dPhi/dq``. Its coordinates split into *independent*
ones (the payload of the dual-arm robot) and *dependent* ones, whose constraint
Jacobian block ``J_a`` is square and invertible away from singular configurations.

Accelerations (the ``acceleration`` and ``ode`` of the model)
    With ``S = -J_a^{-1} J_p`` (dependent rates per unit independent rate) and
    ``T = [S; I]``, which spans the null space of ``J``, the constraint forces
    ``J^T lambda`` are annihilated by ``T^T`` and

    ``M_r q_p'' = T^T (B u - h - M k)``,  ``M_r = T^T M T``,
    ``q_a'' = S q_p'' + k_a``,  ``k_a = -J_a^{-1} J' q'``,

    so ``J q'' + J' q' = 0`` holds exactly at every state (not only on the manifold).
    This is the multiplier solution of eq. 3.1-3.3 computed with a k x k block
    solve of ``J_a`` and an n_p x n_p SPD solve instead of the k x k Schur complement
    ``J M^{-1} J^T``; :meth:`ConstrainedManipulator.constrained_terms` evaluates the
    printed form (eq. 3.8-3.9) itself, and the tests compare the two.

Constraint drift: projection by coordinate partitioning
    The simulation (:func:`overactuated.dynamics.simulate`) applies
    :attr:`ManipulatorFunctions.project` after every RK4 step: the independent
    coordinates and rates are kept, the dependent coordinates take one Newton step on
    ``Phi(q) = 0`` (the step's error is ``O(dt^5)``, so one quadratically convergent
    step reaches rounding) and the dependent rates are re-solved from ``J q' = 0``.
    This is a projection (Wehage and Haug's generalised coordinate partitioning),
    not a Baumgarte stabilisation: the drift stays at rounding level, about 1e-15,
    instead of growing with time.

Payload form (eq. 3.12)
    The rows of the independent coordinates of ``M q'' + G_tilde = B_tilde u`` are
    ``M_p q_p'' + G_p = B_p u`` with ``M_p`` the independent block of ``M`` (``M`` is
    block diagonal in the independent/dependent split for the dual-arm robot),
    ``B_p = M_p M_r^{-1} T^T B`` and ``G_p = M_p M_r^{-1} T^T (h + M k)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from ..errors import InputError, ShapeError, describe
from ..validation import as_matrix, as_vector, numeric_array
from .manipulator import Manipulator, _evaluate

#: A pose whose elbow cosine is within this of +-1 is a singular (stretched or folded) configuration.
SINGULAR_TOL = 1e-10


def spd_solve(A, B):
    """``A^{-1} B`` for a small symmetric positive definite SX matrix ``A`` (unrolled Cholesky).

    A non-positive pivot gives ``sqrt`` of a negative number, i.e. NaN, which the
    simulation reports as a divergence: the caller checks the conditioning it needs.
    """
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = ca.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s / L[j][j]
    cols = []
    for c in range(B.shape[1]):
        y = [None] * n
        for i in range(n):
            s = B[i, c]
            for k in range(i):
                s = s - L[i][k] * y[k]
            y[i] = s / L[i][i]
        x = [None] * n
        for i in reversed(range(n)):
            s = y[i]
            for k in range(i + 1, n):
                s = s - L[k][i] * x[k]
            x[i] = s / L[i][i]
        cols.append(ca.vertcat(*x))
    return ca.horzcat(*cols)


@dataclass(frozen=True, eq=False)
class ConstraintFunctions:
    """CasADi ``SX`` Functions of the constraints, each with the parameter vector ``p`` last.

    Attributes
    ----------
    constraint : ``(q, p) -> Phi`` (k,)
    jacobian : ``(q, p) -> J`` (k, n)
    jacobian_rate : ``(q, dq, p) -> J'`` (k, n)
    constrained_terms : ``(q, dq, p) -> (G_tilde, B_tilde)`` by eq. 3.8-3.9
    payload_terms : ``(q, dq, p) -> (M_p, G_p, B_p)`` by the reduced form (module notes)
    configuration : ``(pose, dpose, branch, p) -> (q, dq, reach)``: the closed chain
        solved for the dependent coordinates; ``reach`` holds one number per
        sub-chain that lies in ``(-1, 1)`` exactly when the pose is reachable
        (for the dual-arm robot, the cosines of the elbow angles).
    reduced_terms : ``(pose, dpose, branch, p) -> (M_r, r, B_r, M_p)``: the reduced form
        ``M_r q_p'' + r = B_r u`` (module notes) at the configuration solved from the
        payload state alone, with the payload block ``M_p`` of ``M``; a controller that
        measures only the payload evaluates eq. 3.12 from it
        (``B_p = M_p M_r^-1 B_r``, ``G_p = M_p M_r^-1 r``).

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.dynamics import dual_arm_payload
    >>> robot = dual_arm_payload()
    >>> q, dq = robot.configuration(np.array([1.0, 1.2, 0.0]), np.zeros(3))
    >>> phi = robot.constraints.constraint(q, robot.parameters)
    >>> bool(np.abs(np.asarray(phi)).max() < 1e-9)          # the solved chain closes
    True
    """

    constraint: ca.Function
    jacobian: ca.Function
    jacobian_rate: ca.Function
    constrained_terms: ca.Function
    payload_terms: ca.Function
    configuration: ca.Function
    reduced_terms: ca.Function


@dataclass(frozen=True, eq=False, repr=False)
class ConstrainedManipulator(Manipulator):
    """A :class:`Manipulator` with holonomic constraints (thesis eq. 3.1-3.12).

    It has the whole :class:`Manipulator` interface (``mass``, ``bias``,
    ``input_matrix``, ``acceleration``, ``casadi``, ``parametric``); its
    ``acceleration`` satisfies ``J q'' + J' q' = 0`` and its ``casadi.project`` keeps
    simulations on the constraint manifold (module notes). Build one with a model
    function such as :func:`overactuated.dynamics.dual_arm_payload`.

    Examples
    --------
    >>> from overactuated.dynamics import dual_arm_payload
    >>> robot = dual_arm_payload()
    >>> robot.n_dof, robot.n_inputs, robot.n_constraints, robot.payload_index
    (7, 7, 4, (4, 5, 6))
    >>> robot.input_names
    ('u1', 'u2', 'u6', 'u5', 'u3', 'f_x', 'f_y')

    Attributes
    ----------
    n_constraints : int
        ``k``, the number of constraints.
    payload_index : tuple of int
        Positions of the independent (payload) coordinates in ``q``.
    constraints : ConstraintFunctions
        Parametric SX Functions of the constraint quantities.
    branch : tuple of int
        Default branch of :meth:`configuration` (one sign per sub-chain).
    coordinate_names, input_names : tuple of str
    limits : tuple of two (m,) ndarrays, or None
        Actuator limits ``(lower, upper)`` (used by constrained allocation).
    error_names : tuple of str
        Names of the model-error parameters (controller copies carry nonzero ones:
        :meth:`with_model_error`).
    n_dof, n_inputs, parameters, parameter_names, casadi : as in Manipulator
        With the entry below: the fields of :class:`Manipulator`, same meaning.
    parametric, linear_in_parameters, name, physical : as in Manipulator
    """

    n_constraints: int = 0
    payload_index: tuple = ()
    constraints: ConstraintFunctions | None = field(default=None, repr=False)
    branch: tuple = ()
    coordinate_names: tuple = ()
    input_names: tuple = ()
    limits: tuple | None = None
    error_names: tuple = ()

    # -------------------------------------------------------------- numpy API
    @property
    def n_payload(self) -> int:
        """Number of independent (payload) coordinates."""
        return len(self.payload_index)

    def _fixed(self, name: str, output: int = 0) -> ca.Function:
        """Output ``output`` of ``constraints.name`` at this model's parameters (cached)."""
        key = f"_fixed_{name}_{output}"
        f = self.__dict__.get(key)
        if f is None:
            fp = getattr(self.constraints, name)
            names = fp.name_in()[:-1]
            args = [ca.SX.sym(a, fp.size_in(i)) for i, a in enumerate(names)]
            out = fp.call([*args, ca.DM(self.parameters)])[output]
            f = ca.Function(f"{name}_{output}", args, [out], names, [fp.name_out(output)])
            object.__setattr__(self, key, f)
        return f

    def constraint(self, q) -> np.ndarray:
        """``Phi(q)`` (eq. 3.5): ``(k,)``, or ``(N, k)`` for a batch."""
        return _evaluate(self._fixed("constraint"), (("q", q, self.n_dof),), (self.n_constraints,))

    def constraint_jacobian(self, q) -> np.ndarray:
        """``J(q) = dPhi/dq`` (eq. 3.6): ``(k, n)``."""
        return _evaluate(self._fixed("jacobian"), (("q", q, self.n_dof),), (self.n_constraints, self.n_dof))

    def constraint_jacobian_rate(self, q, dq) -> np.ndarray:
        """``J'(q, q')`` (eq. 3.7, with erratum 7 corrected): ``(k, n)``."""
        return _evaluate(self._fixed("jacobian_rate"), (("q", q, self.n_dof), ("dq", dq, self.n_dof)),
                         (self.n_constraints, self.n_dof))

    def constrained_terms(self, q, dq) -> tuple[np.ndarray, np.ndarray]:
        """``(G_tilde, B_tilde)`` of ``M q'' + G_tilde = B_tilde u`` (eq. 3.1-3.3, 3.8-3.9).

        ``G_tilde = h - F_1``, ``F_1 = J^T (J M^-1 J^T)^-1 (J M^-1 h - J' q')`` and
        ``B_tilde = B + F_2``, ``F_2 = -J^T (J M^-1 J^T)^-1 J M^-1 B``, evaluated as
        printed (a k x k solve of the Schur complement). A controller copy with a
        gravity error (:meth:`with_model_error`) returns its scaled ``G_tilde``.
        """
        args = (("q", q, self.n_dof), ("dq", dq, self.n_dof))
        n, m = self.n_dof, self.n_inputs
        return (_evaluate(self._fixed("constrained_terms", 0), args, (n,)),
                _evaluate(self._fixed("constrained_terms", 1), args, (n, m)))

    def payload_terms(self, q, dq) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(M_p, G_p, B_p)`` of the payload rows ``M_p q_p'' + G_p = B_p u`` (eq. 3.12).

        ``B_p`` is ``n_payload x n_inputs`` (3 x 7 for the dual-arm robot). Computed by
        the reduced form of the module notes; equal to the payload rows of
        :meth:`constrained_terms` (tested).
        """
        args = (("q", q, self.n_dof), ("dq", dq, self.n_dof))
        k, m = self.n_payload, self.n_inputs
        return (_evaluate(self._fixed("payload_terms", 0), args, (k, k)),
                _evaluate(self._fixed("payload_terms", 1), args, (k,)),
                _evaluate(self._fixed("payload_terms", 2), args, (k, m)))

    def configuration(self, payload_pose, dq_payload=None, *, branch=None) -> tuple[np.ndarray, np.ndarray]:
        """Solve the closed chain for ``(q, q')`` given the payload pose (and rates).

        Parameters
        ----------
        payload_pose : (n_p,) or (N, n_p) array_like
            Independent coordinates (``[theta3, x_c3, y_c3]`` for the dual-arm robot).
        dq_payload : array_like like ``payload_pose``, optional
            Their rates (default zero).
        branch : tuple of int, optional
            One sign per sub-chain (default :attr:`branch`); for the dual-arm robot the
            signs of ``sin(theta2 - theta1)`` and ``sin(theta5 - theta6)``.

        Returns
        -------
        q, dq : ndarrays (n,) or (N, n)
            A consistent state: ``constraint(q) = 0`` and ``J(q) q' = 0``.

        Raises
        ------
        InputError
            A pose that no arm configuration reaches, or one at a singular
            configuration (an arm stretched or folded), naming ``payload_pose``.

        Examples
        --------
        >>> from overactuated.dynamics import dual_arm_payload
        >>> robot = dual_arm_payload()
        >>> q, dq = robot.configuration([0.0, 0.8, 1.3])
        >>> bool(abs(robot.constraint(q)).max() < 1e-12)
        True
        """
        k = self.n_payload
        P = _rows("payload_pose", payload_pose, k)
        single = np.ndim(payload_pose) == 1
        V = np.zeros_like(P) if dq_payload is None else _rows("dq_payload", dq_payload, k)
        if V.shape != P.shape:
            raise ShapeError(f"dq_payload must have the shape of payload_pose {P.shape}; got {V.shape}")
        br = self.branch if branch is None else branch
        br = branch_signs(br, len(self.branch))
        f = self.constraints.configuration
        N = P.shape[0]
        Q, DQ, reach = (np.array(a, dtype=float) for a in
                        f(P.T, V.T, ca.repmat(ca.DM(br), 1, N), ca.repmat(ca.DM(self.parameters), 1, N)))
        reach = reach.T
        # |reach| = 1 is the stretched / folded boundary; within SINGULAR_TOL of it counts as singular
        bad = ~(np.abs(reach) <= 1.0 + SINGULAR_TOL)
        if bad.any():
            i, j = np.argwhere(bad)[0]
            raise InputError(f"payload_pose {P[i].tolist()} is out of reach of sub-chain {j} "
                             f"(cosine of its elbow angle {reach[i, j]:.6g}, must lie in (-1, 1))")
        sing = 1.0 - np.abs(reach) < SINGULAR_TOL
        if sing.any():
            i, j = np.argwhere(sing)[0]
            raise InputError(f"payload_pose {P[i].tolist()} puts sub-chain {j} at a singular configuration "
                             f"(stretched or folded: cosine of its elbow angle {reach[i, j]:.12g})")
        Q, DQ = Q.T, DQ.T
        return (Q[0], DQ[0]) if single else (Q, DQ)

    # ---------------------------------------------------------------- copies
    def with_model_error(self, *, mass=None, gravity=None) -> ConstrainedManipulator:
        """A controller's copy of the robot with the model errors of Table I.

        Parameters
        ----------
        mass : (n_p, n_p) array_like, optional
            Additive error of the payload mass matrix ``M_p`` (symmetric); the copy's
            mass matrix, and everything derived from it, uses ``M_p + mass``.
        gravity : (n,) array_like, optional
            Relative error ``gamma`` of the ``G_tilde`` model: the copy's
            :meth:`constrained_terms` and :meth:`payload_terms` return
            ``(1 + gamma) * G_tilde`` (its motion, :meth:`acceleration`, is unchanged).

        Returns
        -------
        ConstrainedManipulator
            With every other parameter of this robot.

        Examples
        --------
        >>> from overactuated.dynamics import dual_arm_payload
        >>> robot = dual_arm_payload()
        >>> q, dq = robot.configuration([0.0, 0.8, 1.3])
        >>> model = robot.with_model_error(gravity=[0.5] * 7)
        >>> bool(np.allclose(model.payload_terms(q, dq)[1], 1.5 * robot.payload_terms(q, dq)[1]))
        True
        """
        k = self.n_payload
        values = self.parameters.copy()
        names = self.parameter_names
        if mass is not None:
            dM = as_matrix("mass", mass, rows=k, cols=k)
            if np.abs(dM - dM.T).max() > 1e-12 * max(np.abs(dM).max(), 1e-300):
                raise InputError(f"mass must be a symmetric {k} x {k} error of M_p; it is not symmetric")
            for i in range(k):
                for j in range(i, k):
                    values[names.index(f"dMp_{i}{j}")] = dM[i, j]
        if gravity is not None:
            gam = as_vector("gravity", gravity, size=self.n_dof)
            for i in range(self.n_dof):
                values[names.index(f"gamma_{i}")] = gam[i]
        model = self.with_parameters(values)
        Mp = model.mass(np.zeros(self.n_dof))[np.ix_(self.payload_index, self.payload_index)]
        try:
            np.linalg.cholesky(Mp)
        except np.linalg.LinAlgError:
            raise InputError(f"mass: M_p + mass must be positive definite; its eigenvalues are "
                             f"{np.linalg.eigvalsh(Mp).round(6).tolist()}") from None
        return model

    @property
    def model_error(self) -> tuple[np.ndarray, np.ndarray]:
        """``(mass, gravity)``: this copy's errors of ``M_p`` (n_p x n_p) and ``G_tilde`` (n,)."""
        k, names = self.n_payload, self.parameter_names
        dM = np.zeros((k, k))
        for i in range(k):
            for j in range(i, k):
                dM[i, j] = dM[j, i] = self.parameters[names.index(f"dMp_{i}{j}")]
        gam = np.array([self.parameters[names.index(f"gamma_{i}")] for i in range(self.n_dof)])
        return dM, gam

    def with_limits(self, lower, upper) -> ConstrainedManipulator:
        """The same robot with actuator limits ``lower <= u <= upper`` (for constrained allocation).

        Examples
        --------
        >>> from overactuated.dynamics import dual_arm_payload
        >>> robot = dual_arm_payload().with_limits(-50.0, 50.0)
        >>> robot.limits[1].tolist()
        [50.0, 50.0, 50.0, 50.0, 50.0, 50.0, 50.0]
        """
        return replace(self, limits=input_limits(lower, upper, self.n_inputs))


def input_limits(lower, upper, m: int) -> tuple[np.ndarray, np.ndarray]:
    """Validated actuator limits: two (m,) arrays with ``lower < 0 < upper`` (a scalar broadcasts)."""
    lo, hi = (np.full(m, as_vector(name, v)[0]) if np.ndim(v) == 0 else as_vector(name, v, size=m)
              for name, v in (("lower", lower), ("upper", upper)))
    if not (np.all(lo < 0) and np.all(hi > 0)):
        raise InputError(f"lower, upper must satisfy lower < 0 < upper for every actuator (u = 0 "
                         f"must be allowed); got lower {lo.tolist()}, upper {hi.tolist()}")
    return lo, hi


def _rows(name, value, k):
    a = numeric_array(name, value, float, "array")
    if a.ndim == 1 and a.size == k:
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != k or a.shape[0] == 0:
        raise ShapeError(f"{name} must have shape ({k},) or (N, {k}); got {describe(a)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name} must be finite; it holds NaN or Inf")
    return a


def branch_signs(branch, count: int) -> np.ndarray:
    """``branch`` as ``count`` signs (+1 or -1), one per sub-chain."""
    try:
        b = np.asarray(branch, dtype=float).ravel()
    except (TypeError, ValueError):
        b = None
    if b is None or b.size != count or not np.all(np.abs(b) == 1):
        raise InputError(f"branch must be {count} signs (+1 or -1), one per sub-chain; "
                         f"got {describe(branch)}")
    return b
