"""Exception types of overactuated.

Every bad input raises one of these, with a message that names the argument,
what was expected and what was given. Input errors subclass ``ValueError`` so
that ``except ValueError`` keeps working; failures of a computation on valid
input subclass ``RuntimeError``.
"""

from __future__ import annotations


class OveractuatedError(Exception):
    """Base class of every exception raised on purpose by overactuated."""


class InputError(OveractuatedError, ValueError):
    """An argument is not what the function documents."""


class ShapeError(InputError):
    """An array has the wrong number of dimensions or the wrong size."""


class NonFiniteError(InputError):
    """An array holds NaN or Inf."""


class NotPositiveDefiniteError(InputError):
    """A matrix that must be symmetric positive definite is not."""


class SpectrumError(InputError):
    """Poles of the wrong count, not closed under conjugation, or not assignable."""


class RankError(InputError):
    """A matrix lacks the rank the requested result needs."""


class UncontrollableError(InputError):
    """A pair (A, B) is not controllable where pole placement needs it."""


class SingularTargetError(InputError):
    """A target modal matrix is singular or too ill-conditioned to invert."""


class BoundsError(InputError):
    """Lower and upper limits are inconsistent (lower > upper, NaN, wrong size)."""


class InfeasibleError(InputError):
    """A demand or a set of constraints admits no solution."""


class ComputationError(OveractuatedError, RuntimeError):
    """A numerical method failed on valid input."""


class SolverError(ComputationError):
    """An optimisation solver failed or returned an unusable answer."""


class ConvergenceError(ComputationError):
    """An iterative method did not reach its tolerance."""


def describe(value) -> str:
    """Short description of a value for error messages (shape and dtype for arrays)."""
    shape = getattr(value, "shape", None)
    if shape is not None:
        return f"an array of shape {tuple(shape)} and dtype {getattr(value, 'dtype', '?')}"
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
