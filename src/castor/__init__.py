"""castor: shimmy dynamics of a 3D castor (de Falco, Di Massa & Pagano, 2010).

Public API::

    import castor
    p = castor.Parameters()                      # paper Table 1, sigma = 30, rake = 0
    r = castor.simulate(p, v=40.0, t_end=1.0)    # time histories, r["delta"], r.t
    castor.eigenvalues(p, v=40.0)                # linearized eigenvalues [1/s]
    castor.dominant_mode(p, 40.0).zeta           # shimmy-mode damping ratio
    castor.planar_from_parameters(p).routh_hurwitz_stable(40.0)
"""

from importlib import metadata as _metadata

from .physics.inputs import Steps
from .physics.errors import CastorError, InputError, IntegrationError, ParameterError
from .physics.linearization import Mode, dominant_mode, eigenvalues, modes, state_matrix
from .physics.parameters import Parameters, offset_from_trail, trail_from_offset
from .physics.planar import PlanarCastor, planar_from_parameters
from .physics.simulation import OUTPUT_NAMES, SimulationResult, Simulator, simulate

try:    # one version: the package's metadata (pyproject.toml)
    __version__ = _metadata.version("castor-shimmy")
except _metadata.PackageNotFoundError:      # a source tree that is not installed
    __version__ = "0+unknown"

__all__ = [
    "CastorError", "InputError", "IntegrationError", "ParameterError",
    "Mode", "dominant_mode", "eigenvalues", "modes", "state_matrix",
    "Parameters", "offset_from_trail", "trail_from_offset",
    "PlanarCastor", "planar_from_parameters",
    "OUTPUT_NAMES", "SimulationResult", "Simulator", "simulate", "Steps",
    "__version__",
]
