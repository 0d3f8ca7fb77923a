"""Loops that step from Python: the plant over one period with the input held, fast calls.

Constrained allocation runs from Python at the control rate (the allocator is a Python
object), so each period costs a few CasADi calls. They go through CasADi's zero-copy
evaluation buffers (``Function.buffer``): numpy arrays in and out, no DM conversion.
"""

from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..dynamics.controller import Controller
from ..dynamics.simulation import rk4_update


class HeldInput(Controller):
    """``u = z`` held over the step (``dz = 0``): a zero-order hold as a controller."""

    def __init__(self, robot):
        self.n_dof, self.n_inputs = robot.n_dof, robot.n_inputs
        self.state_size = robot.n_inputs

    def law(self, t, x, z, reference):
        return z, ca.SX.zeros(self.n_inputs)


class BufferedCall:
    """Evaluate a CasADi Function from numpy arrays into preallocated numpy outputs.

    A CasADi matrix is column-major, so an ``(r, c)`` input or output is a C-contiguous
    numpy array of shape ``(c, r)``; the outputs are reused by every call (copy them to keep).
    Every output must be dense (a sparse output fills only its nonzeros).
    """

    def __init__(self, f: ca.Function):
        if not all(f.sparsity_out(i).is_dense() for i in range(f.n_out())):
            raise ValueError(f"BufferedCall needs dense outputs; {f.name()} has a sparse one")
        self.f = f
        self._buf, self._eval = f.buffer()
        self.out = [np.empty((f.size2_out(i), f.size1_out(i))) for i in range(f.n_out())]
        for i, a in enumerate(self.out):
            self._buf.set_res(i, memoryview(a))

    def __call__(self, *args):
        self._inputs = [np.ascontiguousarray(a, dtype=float) for a in args]
        for i, a in enumerate(self._inputs):
            self._buf.set_arg(i, memoryview(a))
        self._eval()
        return self.out


@lru_cache(maxsize=8)
def plant_step(robot, dt: float) -> ca.Function:
    """SX Function ``(x, u) -> x_next``: one RK4 step with ``u`` held, then the robot's projection.

    The same step as :class:`overactuated.dynamics.Simulator` makes for a static law
    (classical RK4 on ``robot.casadi.ode``, then ``robot.casadi.project``).
    """
    n_x = 2 * robot.n_dof
    x, u = ca.SX.sym("x", n_x), ca.SX.sym("u", robot.n_inputs)
    f = robot.casadi.ode
    k1 = f(x, u)
    k2 = f(x + dt / 2 * k1, u)
    k3 = f(x + dt / 2 * k2, u)
    k4 = f(x + dt * k3, u)
    x_next = rk4_update(x, dt, k1, k2, k3, k4)
    if robot.casadi.project is not None:
        x_next = robot.casadi.project(x_next)
    return ca.Function("held_step", [x, u], [x_next], ["x", "u"], ["x_next"], {"cse": True})
