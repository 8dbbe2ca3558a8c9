"""Nonlinear shimmy: periodic orbits, their Floquet multipliers, continuation and a brute-force check.

Linear stability says where shimmy starts; this module says how large it
gets and whether it is reached gently (a supercritical Hopf bifurcation) or
by a jump with hysteresis (subcritical, a fold of limit cycles).

* `shoot` finds a periodic orbit by shooting on the in-process model:
  the state on the Poincare section delta = 0 (delta rising) and the period T
  solve phi_T(r) = r, Newton with a finite-difference Jacobian of the flow
  (each column one compiled integration of one period). The Floquet
  multipliers are the eigenvalues of the monodromy matrix d phi_T / d r.
* `continue_branch` follows the branch of orbits born at a Hopf point
  in any parameter (the speed ``v`` or a field of `Parameters`) by
  pseudo-arclength continuation, so that it turns at folds. It starts at the
  Hopf point root-found from the eigenvalues, reports the branch's direction
  (supercritical or subcritical) and its amplitude relation p - p_c ~ c A^2,
  and marks folds (a multiplier through +1, where the parameter turns) and
  period doublings (a multiplier through -1).
* `brute_force` is the cross-check through Castor.fmu: long runs stepped
  up and down in speed, each starting from the FMU state the previous one
  ended in (fmi2GetFMUstate / fmi2SetFMUstate). Two amplitudes at one speed
  are hysteresis.

Coordinates are those of the linearization (`castor.physics.linearization`):
the integrator state without the ignorable x and theta.

This module is the public face of four: `castor.analysis.orbits` (shooting,
Floquet multipliers), `castor.analysis.continuation` (Hopf points,
pseudo-arclength continuation, folds, period doubling),
`castor.analysis.brute_force` (the Castor.fmu runs) and
`castor.analysis.bifurcation` (the diagram and its CSV). Its names are
theirs, re-exported.
"""

from __future__ import annotations

from .bifurcation import BRANCH_COLUMNS, Diagram, diagram, write_diagram_csv
from .brute_force import brute_force
from .continuation import Branch, BranchPoint, HopfPoint, continue_branch, continue_from_orbit, hopf_point
from .orbits import PeriodicOrbit, ReducedSystem, ShootingError, floquet_multipliers, shoot, steady_orbit
from .orbits import AMPLITUDE_SAMPLES, FD_STEP, INTEGRATOR_ATOL, INTEGRATOR_RTOL, SHOOT_TOL  # noqa: F401 (as before)

__all__ = ["ReducedSystem", "PeriodicOrbit", "BranchPoint", "Branch", "shoot", "floquet_multipliers",
           "hopf_point", "continue_branch", "continue_from_orbit", "brute_force", "BRANCH_COLUMNS",
           "steady_orbit", "Diagram", "diagram", "write_diagram_csv",
           "ShootingError", "HopfPoint"]
