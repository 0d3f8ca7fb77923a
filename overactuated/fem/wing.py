"""The three-section torsional morphing wing of thesis V.B (Table II).

The thesis approximates the wing by three members in torsion (fixed at the root,
free at the tip), a three-element FE model with five force distributions as inputs.
Three elements with the root held have 3 degrees of freedom, hence 6 states and the
6 eigenvalues of Table II, not the "four state variables" the text mentions
(docs/concepts/thesis-errata.rst, erratum 9). The thesis prints neither the
properties nor the input matrix. This module documents one model and
identifies its properties from Table II's open-loop frequencies by model updating.

Nominal wing (the regularisation target)
----------------------------------------
Span 0.9 m in three 0.3 m sections (root, mid, tip), an aluminium torsion skeleton
(G = 26 GPa, rho = 2700 kg/m^3) with torsion constants J = (2.0, 1.5, 1.0) 1e-9 m^4,
and effective polar moments of the section (skeleton, ribs and elastomeric skin)
I_p = (2.2, 1.65, 1.1) 1e-6 m^4, tapering linearly from root to tip. Its frequencies
are 198.3, 540.2, 942.6 rad/s (ratios 1 : 2.72 : 4.75).

Identification
--------------
Table II needs 163.3, 247.21, 341.01 rad/s (ratios 1 : 1.514 : 2.088). With equal
section inertias no stiffness distribution reaches omega_2 / omega_1 < ~2.7, so both
J and I_p of each section are updated (6 multipliers, bounded to [0.02, 50]) by
:func:`~overactuated.fem.updating.fit_properties`, regularised toward the nominal
wing and polished to match the three frequencies to round-off. The identified wing
is stiff and heavy at the root and light at the tip (see ``MorphingWing.fit``).

Inputs (5 force distributions)
------------------------------
Uniform unit torque per length over: the root section [0, 0.3], the mid section
[0.3, 0.6], the tip section [0.6, 0.9], and two patches straddling the section
joints, [0.15, 0.45] and [0.45, 0.75] (overlapping actuators, as on a smart skin).
B is 3 x 5 of full row rank, so partial EsA is exact.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..systems import MechanicalSystem
from .actuators import DistributedTorque
from .structures import TorsionShaft
from .updating import PropertyFit, fit_properties

TABLE_II_FREQUENCIES = np.array([163.3, 247.21, 341.01])
SPAN = 0.9
NOMINAL = dict(G=26e9, J=np.array([2.0, 1.5, 1.0]) * 1e-9, rho=2700.0,
               polar_inertia=np.array([2.2, 1.65, 1.1]) * 1e-6)
ACTUATORS = (DistributedTorque(0.0, 0.3), DistributedTorque(0.3, 0.6), DistributedTorque(0.6, 0.9),
             DistributedTorque(0.15, 0.45), DistributedTorque(0.45, 0.75))
BOUNDS = (0.02, 50.0)


@dataclass(frozen=True, eq=False)
class MorphingWing:
    """The identified morphing-wing model.

    Attributes
    ----------
    system : MechanicalSystem
        ``M q'' + C q' + K q = B u``, 3 DOF (section-end twists), 5 inputs, C = 0.
    structure : TorsionShaft
        The identified three-element shaft (``structure.properties`` holds the
        fitted J and polar_inertia per section).
    nominal : TorsionShaft
        The nominal wing the identification started from.
    fit : PropertyFit
        The model-updating result (multipliers, residuals, success).
    actuators : tuple
        The five DistributedTorque inputs (columns of B in this order).
    frequencies : (3,) ndarray
        Open-loop natural frequencies of ``system`` (rad/s).

    Examples
    --------
    >>> from overactuated.fem import morphing_wing_model
    >>> model = morphing_wing_model()
    >>> model.fit.success, model.system.B.shape
    (True, (3, 5))
    """

    system: MechanicalSystem
    structure: TorsionShaft
    nominal: TorsionShaft
    fit: PropertyFit
    actuators: tuple
    frequencies: np.ndarray


@functools.lru_cache(maxsize=1)
def morphing_wing_model() -> MorphingWing:
    """Build (once) and return the identified wing of thesis V.B (module docstring).

    Returns
    -------
    MorphingWing

    Examples
    --------
    >>> from overactuated.fem import morphing_wing_model
    >>> model = morphing_wing_model()
    >>> model.frequencies.round(2), model.structure.n_elements, len(model.actuators)
    (array([163.3 , 247.21, 341.01]), 3, 5)
    """
    nominal = TorsionShaft(SPAN, 3, bc=("fixed", "free"), **NOMINAL)
    fit = fit_properties(nominal, TABLE_II_FREQUENCIES, vary=["J", "polar_inertia"],
                         bounds=BOUNDS)
    shaft = fit.structure
    system = shaft.system(list(ACTUATORS))
    return MorphingWing(system=system, structure=shaft, nominal=nominal, fit=fit,
                        actuators=ACTUATORS, frequencies=shaft.modes(3).frequencies)


def morphing_wing() -> MechanicalSystem:
    """The morphing-wing ``MechanicalSystem`` (3 DOF, 5 inputs, undamped).

    Its open-loop eigenvalues are ``+-163.3i, +-247.21i, +-341.01i`` (Table II) to
    round-off; see :func:`morphing_wing_model` for the fitted properties.

    Returns
    -------
    MechanicalSystem

    Examples
    --------
    >>> import numpy as np
    >>> from overactuated.fem import morphing_wing
    >>> wing = morphing_wing()
    >>> wing.B.shape
    (3, 5)
    >>> np.sort(np.sqrt(np.linalg.eigvals(np.linalg.solve(wing.M, wing.K)).real)).round(2).tolist()
    [163.3, 247.21, 341.01]
    """
    return morphing_wing_model().system
