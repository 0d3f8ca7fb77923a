"""Control allocation: turn a virtual-control demand ``v`` (n axes) into commands ``u`` (m actuators).

* :class:`MinimumNorm` - weighted minimum-norm ``u = B_W^+ v`` (thesis eq. 2.12), rank-safe.
* :class:`Constrained` - SLS (lexicographic, priorities) and WLS within position and rate limits,
  real-time DAQP path with a CVXPY/Clarabel reference.
* :func:`direct`, :class:`Direct` - Durham's direct allocation (Bodson's LP).
* :func:`pseudo_inverse_clip`, :func:`redistributed_pseudo_inverse`, :func:`daisy_chain` - baselines.
* :func:`attainable_set`, :func:`coverage` - the attainable moment set (n = 3) and QCAT's coverage ratio.
* :func:`simulate` - a demand history through an allocator.
* :func:`admire`, :func:`multirotor_x8`, :func:`random_model` - test models (QCAT's ADMIRE data).
"""

from .attainable import AttainableSet, attainable_set, coverage
from .baselines import daisy_chain, pseudo_inverse_clip, redistributed_pseudo_inverse
from .constrained import Constrained
from .direct import Direct, direct
from .minimum_norm import MinimumNorm
from .models import AllocationModel, admire, multirotor_x8, random_model
from .result import AllocationResult
from .simulate import SimulationResult, simulate

__all__ = [
    "AllocationModel", "AllocationResult", "AttainableSet", "Constrained", "Direct", "MinimumNorm",
    "SimulationResult", "admire", "attainable_set", "coverage", "daisy_chain", "direct",
    "multirotor_x8", "pseudo_inverse_clip", "random_model", "redistributed_pseudo_inverse", "simulate",
]
