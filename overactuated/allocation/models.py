"""Small allocation models used by the study, the benchmark, the tests and examples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class AllocationModel:
    """Effectiveness ``B`` (n x m), position limits, rate limits and sample time.

    Compares by identity (``==`` never raises on the array fields).

    Attributes
    ----------
    name : str
        The model's name.
    B : (n, m) ndarray
        Control effectiveness, n axes x m actuators.
    lower, upper : (m,) ndarray
        Position limits.
    rate_limit : (m,) ndarray
        Rate limits (units of ``u`` per second).
    dt : float
        Sample time of the allocator (s).
    axes : tuple of str
        Names of the n axes (rows of ``B``).
    actuators : tuple of str
        Names of the m actuators (columns of ``B``).

    Examples
    --------
    >>> from overactuated.allocation import AllocationModel
    >>> import numpy as np
    >>> model = AllocationModel("pair", np.array([[1.0, 1.0]]), -np.ones(2), np.ones(2),
    ...                         np.full(2, 2.0), 0.01, ("force",), ("left", "right"))
    >>> model.B.shape, model.actuators
    ((1, 2), ('left', 'right'))
    """

    name: str
    B: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rate_limit: np.ndarray
    dt: float
    axes: tuple
    actuators: tuple

    def __repr__(self) -> str:
        n, m = self.B.shape
        return (f"AllocationModel({self.name!r}, {n} axes {list(self.axes)} x {m} actuators, "
                f"dt={self.dt:g})")


def admire() -> AllocationModel:
    """ADMIRE (QCAT's ``admiredata.mat``): rows Cl, Cm, Cn; canard, right elevons,
    left elevons, rudder; 50 Hz.

    Returns
    -------
    AllocationModel
        3 x 4, limits and rate limits in radians (per second).

    Examples
    --------
    >>> from overactuated.allocation import admire
    >>> model = admire()
    >>> model.B.shape, model.dt, model.actuators[3]
    ((3, 4), 0.02, 'rudder')
    """
    B = np.array([
        [0.0, -4.242344248183712, 4.242344248183714, 1.4871159870207167],
        [1.6532447372853825, -1.2734701485416406, -1.2734701485416406, 0.002388110302507935],
        [0.0, -0.280465276651772, 0.280465276651772, -0.8823276644517325]])
    lower = np.array([-0.9599, -0.5236, -0.5236, -0.5236])
    upper = np.array([0.4363, 0.5236, 0.5236, 0.5236])
    rate = np.array([0.8727, 2.618, 2.618, 1.7453])
    return AllocationModel("ADMIRE", B, lower, upper, rate, 0.02, ("Cl", "Cm", "Cn"),
                           ("canard", "right elevons", "left elevons", "rudder"))


def multirotor_x8(L: float = 0.25, kappa: float = 0.05) -> AllocationModel:
    """Coaxial-free octorotor, rotors at 45 deg spacing, alternating spin; rows roll, pitch,
    yaw; thrust commands in [0, 1] around a hover command of 0.5 (so u is the deviation).

    Parameters
    ----------
    L : float
        Arm length (m): the roll and pitch moment of a unit thrust change.
    kappa : float
        Yaw moment per unit thrust (the rotor's drag-to-thrust ratio).

    Returns
    -------
    AllocationModel
        3 x 8, commands in [-0.5, 0.5], 400 Hz.

    Examples
    --------
    >>> from overactuated.allocation import multirotor_x8
    >>> model = multirotor_x8()
    >>> model.B.shape, float(model.B[2].sum())     # spins alternate: no net yaw
    ((3, 8), 0.0)
    """
    th = np.deg2rad(22.5 + 45.0 * np.arange(8))
    spin = np.array([1, -1] * 4, float)
    B = np.vstack([L * np.sin(th), -L * np.cos(th), kappa * spin])
    return AllocationModel("octorotor", B, -0.5 * np.ones(8), 0.5 * np.ones(8), 10.0 * np.ones(8), 0.0025,
                           ("roll", "pitch", "yaw"), tuple(f"rotor {i}" for i in range(8)))


def random_model(n: int, m: int, seed: int = 0) -> AllocationModel:
    """A random ``n x m`` model with limits in [-1, 1] (for benchmarks and tests).

    Parameters
    ----------
    n, m : int
        Axes and actuators.
    seed : int
        Seed of ``numpy.random.default_rng``; ``B`` is standard normal.

    Returns
    -------
    AllocationModel

    Examples
    --------
    >>> from overactuated.allocation import random_model
    >>> model = random_model(3, 7, seed=1)
    >>> model.B.shape, float(model.upper[0])
    ((3, 7), 1.0)
    >>> bool((random_model(3, 7, seed=1).B == model.B).all())
    True
    """
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((n, m))
    return AllocationModel("random", B, -np.ones(m), np.ones(m), 5.0 * np.ones(m), 0.01,
                           tuple(f"axis {i}" for i in range(n)), tuple(f"u{i}" for i in range(m)))


def hexarotor(L: float = 0.25, kappa: float = 0.05) -> AllocationModel:
    """Hexarotor, rotors at 90 + 60 i degrees with alternating spin; rows roll, pitch, yaw and
    thrust; thrust commands in [0, 1]. With two opposite motors stopped, roll and yaw become
    collinear on the remaining four (a rank-deficient case).

    Parameters
    ----------
    L : float
        Arm length (m).
    kappa : float
        Yaw moment per unit thrust.

    Returns
    -------
    AllocationModel
        4 x 6, commands in [0, 1], 400 Hz.

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.allocation import hexarotor
    >>> model = hexarotor()
    >>> int(np.linalg.matrix_rank(model.B)), int(np.linalg.matrix_rank(model.B[:, [1, 2, 4, 5]]))
    (4, 3)
    """
    th = np.deg2rad(90.0 + 60.0 * np.arange(6))
    spin = np.array([1, -1, 1, -1, 1, -1], float)
    B = np.vstack([L * np.sin(th), -L * np.cos(th), kappa * spin, np.ones(6)])
    return AllocationModel("hexarotor", B, np.zeros(6), np.ones(6), 10.0 * np.ones(6), 0.0025,
                           ("roll", "pitch", "yaw", "thrust"), tuple(f"rotor {i}" for i in range(6)))


def fighter() -> AllocationModel:
    """An F/A-18-like layout of 8 surfaces: rows Cl, Cm, Cn per radian of deflection.

    Left/right stabilator, aileron, trailing-edge flap and rudder, with the deflection
    limits of that layout (stabilator -24/+10.5 deg, aileron and rudder +-30 deg, flap
    -8/+45 deg) and rates of 40-100 deg/s at 80 Hz. The derivative values are
    representative magnitudes chosen for this library (symmetric pairs, roll from the
    differential deflections, pitch mostly from the stabilators, yaw mostly from the
    rudders), not published flight data: use them for benchmarks and examples, not for a
    particular aircraft.

    Returns
    -------
    AllocationModel
        3 x 8, limits in radians, 80 Hz.

    Examples
    --------
    >>> from overactuated.allocation import fighter
    >>> model = fighter()
    >>> model.B.shape, model.actuators[:2]
    ((3, 8), ('stabilator L', 'stabilator R'))
    """
    B = np.array([
        # stab L, stab R, ail L, ail R, flap L, flap R, rud L, rud R
        [-0.040, 0.040, -0.080, 0.080, -0.050, 0.050, 0.010, 0.010],
        [-0.550, -0.550, 0.020, 0.020, -0.050, -0.050, 0.000, 0.000],
        [0.004, -0.004, 0.010, -0.010, 0.002, -0.002, -0.050, -0.050]])
    deg = np.pi / 180.0
    lower = deg * np.array([-24.0, -24.0, -30.0, -30.0, -8.0, -8.0, -30.0, -30.0])
    upper = deg * np.array([10.5, 10.5, 30.0, 30.0, 45.0, 45.0, 30.0, 30.0])
    rate = deg * np.array([40.0, 40.0, 100.0, 100.0, 18.0, 18.0, 82.0, 82.0])
    return AllocationModel("fighter", B, lower, upper, rate, 1.0 / 80.0, ("Cl", "Cm", "Cn"),
                           ("stabilator L", "stabilator R", "aileron L", "aileron R", "flap L", "flap R",
                            "rudder L", "rudder R"))
