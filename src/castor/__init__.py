"""castor: shimmy dynamics of a 3D castor (de Falco, Di Massa & Pagano, 2010).

Public API::

    import castor
    p = castor.Parameters()                      # paper Table 1, sigma = 30, rake = 0
    r = castor.simulate(p, v=40.0, t_end=1.0)    # time histories, r["delta"], r.t
    castor.eigenvalues(p, v=40.0)                # linearized eigenvalues [1/s]
    castor.dominant_mode(p, 40.0).zeta           # shimmy-mode damping ratio
    castor.eigenvalues_batch(p, [20.0, 40.0], vary={"sigma": [10.0, 30.0]})   # many gears x speeds at once
    castor.planar_from_parameters(p).routh_hurwitz_stable(40.0)

The names are imported on first use (PEP 562), so that ``import castor`` and the
command line's argument checks do not load scipy's integrators until needed.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:   # what _LAZY imports on first use, spelt out for type checkers and the API reference
    from .spec.errors import CastorError, InputError, IntegrationError, ParameterError
    from .spec.inputs import Steps
    from .physics.linearization import Mode, dominant_mode, eigenvalues, modes, state_matrix
    from .physics.batched import EigenvalueBatch, eigenvalues_batch, state_matrices_batch
    from .spec.parameters import Parameters, offset_from_trail, trail_from_offset
    from .physics.planar import PlanarCastor, planar_from_parameters
    from .physics.simulation import OUTPUT_NAMES, SimulationResult, Simulator, simulate

from .version import __version__      # one version: the package's metadata (pyproject.toml)

# public name -> the module that defines it
_LAZY = {
    "Steps": ".spec.inputs",
    **dict.fromkeys(("CastorError", "InputError", "IntegrationError", "ParameterError"), ".spec.errors"),
    **dict.fromkeys(("Mode", "dominant_mode", "eigenvalues", "modes", "state_matrix"), ".physics.linearization"),
    **dict.fromkeys(("EigenvalueBatch", "eigenvalues_batch", "state_matrices_batch"), ".physics.batched"),
    **dict.fromkeys(("Parameters", "offset_from_trail", "trail_from_offset"), ".spec.parameters"),
    **dict.fromkeys(("PlanarCastor", "planar_from_parameters"), ".physics.planar"),
    **dict.fromkeys(("OUTPUT_NAMES", "SimulationResult", "Simulator", "simulate"), ".physics.simulation"),
}

__all__ = [
    "CastorError", "InputError", "IntegrationError", "ParameterError",
    "Mode", "dominant_mode", "eigenvalues", "modes", "state_matrix",
    "EigenvalueBatch", "eigenvalues_batch", "state_matrices_batch",
    "Parameters", "offset_from_trail", "trail_from_offset",
    "PlanarCastor", "planar_from_parameters",
    "OUTPUT_NAMES", "SimulationResult", "Simulator", "simulate", "Steps",
    "__version__",
]


def __getattr__(name: str) -> Any:
    if name in ("physics", "spec"):
        # the packages of the public names, as when these were imported eagerly: castor.physics.simulation,
        # castor.spec.parameters etc. after 'import castor'
        for sub in sorted(set(_LAZY.values())):
            importlib.import_module(sub, __name__)
        return importlib.import_module(f".{name}", __name__)
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'castor' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value          # once: later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
