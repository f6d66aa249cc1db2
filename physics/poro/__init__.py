"""Porohyperelastic (biphasic u-p) bodies: laws, the finite-strain formulation, time stepping.

The parts a model builds on: :class:`laws.Region` (a subdomain's effective-stress law and
fluid constants, e.g. :class:`laws.NeoHookean`), :class:`formulation.PoroKernel` (the
mesh, its regions and DOF layout, residual, tangent and fields),
:class:`conditions.PoroProblem` and :class:`conditions.Schedule` (conditions and
instants as functions of time) and :func:`stepping.run` (the time stepper). docs/model.md,
Porohyperelastic tissue.
"""

from tissuebench.physics.poro.conditions import (
    Fixed, Load, Plate, PorePressure, PoroProblem, Schedule,
)
from tissuebench.physics.poro.formulation import KINEMATICS, PoroKernel
from tissuebench.physics.poro.laws import (
    EffectiveStress, HolmesMow, NeoHookean, Region, ViscoNeoHookean, permeability,
    porosity,
)
from tissuebench.physics.poro.stepping import PoroRun, PoroSettings, PoroState, run

__all__ = ["EffectiveStress", "Fixed", "HolmesMow", "KINEMATICS", "Load", "NeoHookean",
           "Plate", "PorePressure", "PoroKernel", "PoroProblem", "PoroRun", "PoroSettings",
           "PoroState", "Region", "Schedule", "ViscoNeoHookean", "permeability", "porosity",
           "run"]
