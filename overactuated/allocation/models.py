"""Small allocation models used by the study, the benchmark and examples."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AllocationModel:
    """Effectiveness ``B`` (n x m), position limits, rate limits and sample time."""

    name: str
    B: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rate_limit: np.ndarray
    dt: float
    axes: tuple
    actuators: tuple


def admire() -> AllocationModel:
    """ADMIRE (QCAT's ``admiredata.mat``): rows Cl, Cm, Cn; canard, right elevons,
    left elevons, rudder; 50 Hz."""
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
    yaw; thrust commands in [0, 1] around a hover command of 0.5 (so u is the deviation)."""
    th = np.deg2rad(22.5 + 45.0 * np.arange(8))
    spin = np.array([1, -1] * 4, float)
    B = np.vstack([L * np.sin(th), -L * np.cos(th), kappa * spin])
    return AllocationModel("octorotor", B, -0.5 * np.ones(8), 0.5 * np.ones(8), 10.0 * np.ones(8), 0.0025,
                           ("roll", "pitch", "yaw"), tuple(f"rotor {i}" for i in range(8)))


def random_model(n: int, m: int, seed: int = 0) -> AllocationModel:
    """A random well-conditioned ``n x m`` model with limits in [-1, 1] (for benchmarks)."""
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((n, m))
    return AllocationModel("random", B, -np.ones(m), np.ones(m), 5.0 * np.ones(m), 0.01,
                           tuple(f"axis {i}" for i in range(n)), tuple(f"u{i}" for i in range(m)))
