"""overactuated: robust control of redundantly actuated dynamical systems.

Subpackages: :mod:`overactuated.esa` (eigenstructure assignment),
:mod:`overactuated.fem` (finite element models), :mod:`overactuated.allocation`
(control allocation), :mod:`overactuated.aggregation` (actuator placement),
:mod:`overactuated.studies` (the thesis' reproductions, ``overactuated reproduce``).
"""

from . import errors
from .linalg import weighted_pinv
from .systems import LinearSystem, MechanicalSystem

__all__ = ["LinearSystem", "MechanicalSystem", "errors", "weighted_pinv"]
__version__ = "0.1.0"
