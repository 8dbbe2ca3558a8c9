"""Which outputs of Castor.fmu depend on which inputs and parameters, found from the model.

FMI 2.0's ModelStructure declares, for each output, the inputs it depends on
directly (``<Outputs>``), and for each initial unknown the parameters and
inputs it is computed from (``<InitialUnknowns>``). A master uses the first to
find algebraic loops, the second to order initialization. Both are measured
here on the model itself, with the FMU's own semantics: an input change at a
communication point is applied at once (the velocities take the least
change, an impulse) and the outputs are those of the new state. Each input
or parameter is perturbed at generic states (rigid and elastic support,
tilted axis, off-centre masses, a moving support), and an output depends on
it when it changes by more than rounding.
"""

from __future__ import annotations

import math

import numpy as np

from castor.physics.errors import CastorError
from castor.physics.inputs import PiecewiseInputs
from castor.physics.parameters import Parameters
from castor.physics.simulation import OUTPUT_NAMES, Simulator
from castor.physics.variables import INPUT_NAMES

__all__ = ["INPUT_ORDER", "direct_feedthrough", "initial_dependencies"]

INPUT_ORDER = INPUT_NAMES     # PiecewiseInputs order
BASE_INPUTS = (35.0, 0.002, 0.05, 800.0, 3.0, 0.4)
GENERIC = dict(rake=0.2, y_G0=0.004, delta_0=0.05, psi_0=0.01, delta_dot_0=1.0, y_0=0.001, K_lateral=3e5)
REL_CHANGE = 1e-7     # far above rounding (~1e-15), far below any physical dependency


TYRE = dict(tyre=1, y_tyre_0=0.001, K_steer=2e3, kappa_tyre=40.0, alpha_sat=0.3)


def _configurations() -> list[Parameters]:
    """Generic states: rigid and elastic support with the rigid wheel, and the elastic tyre with its
    side force linear (elastic support) and saturated (rigid support)."""
    return [Parameters(rigid_lateral=rigid, **GENERIC) for rigid in (True, False)] + [
        Parameters(rigid_lateral=False, **GENERIC, **TYRE),
        Parameters(rigid_lateral=True, **GENERIC, **dict(TYRE, alpha_sat=0.002))]


def _toggled(params: Parameters, name: str) -> Parameters:
    """params with one parameter changed: a Boolean or Integer flipped (0 <-> 1; a locked camber
    starts at psi_0 = 0), a Real perturbed. Raises CastorError for a combination that is refused."""
    value = getattr(params, name)
    if isinstance(value, bool):
        changes = {name: not value}
        if name == "rigid_camber" and not value:
            changes["psi_0"] = 0.0
        return params.replace(**changes)
    if isinstance(value, int):
        return params.replace(**{name: 1 - value})
    return params.replace(**{name: _perturbed(value)})


def _changed(a: dict, b: dict) -> set[str]:
    out = set()
    for name in OUTPUT_NAMES:
        x, y = float(a[name]), float(b[name])
        if not (math.isfinite(x) and math.isfinite(y)) or abs(x - y) > REL_CHANGE * (1.0 + abs(x)):
            out.add(name)
    return out


def _perturbed(value: float) -> float:
    if 0.0 < value < 1e-3:        # tolerances: stay inside their range
        return 2.0 * value
    return value * 1.05 + 0.01


def direct_feedthrough() -> dict[str, list[str]]:
    """Output name -> the inputs it depends on directly (at a communication point)."""
    deps: dict[str, set[str]] = {name: set() for name in OUTPUT_NAMES}
    for params in _configurations():
        sim = Simulator(params, PiecewiseInputs(0.0, *BASE_INPUTS), t0=0.0)
        sim.advance(0.02)
        snapshot = sim.get_state()
        u = sim.inputs.at(sim.t)       # the inputs held at t, continued (no jump)
        held = (u.v, u.y_s, u.vy_s, u.F_load, u.M_steer, u.ay_s)
        reference = Simulator.from_state(snapshot)
        reference.set_inputs(PiecewiseInputs(sim.t, *held))
        ref_out = reference.outputs()
        for i, name in enumerate(INPUT_ORDER):
            trial = Simulator.from_state(snapshot)
            values = list(held)
            values[i] = _perturbed(values[i])
            trial.set_inputs(PiecewiseInputs(sim.t, *values))
            for out in _changed(ref_out, trial.outputs()):
                deps[out].add(name)
    deps["contact_ok"] |= deps["F_normal"]      # its sign: a boolean that flips with the normal force
    return {name: sorted(d, key=INPUT_ORDER.index) for name, d in deps.items()}


def initial_dependencies() -> dict[str, list[str]]:
    """Output name (and ``offset``) -> the parameters and inputs its initial value depends on."""
    names = Parameters.names()
    deps: dict[str, set[str]] = {name: set() for name in (*OUTPUT_NAMES, "offset")}
    unmeasured: dict[str, int] = {}
    configurations = _configurations()
    for params in configurations:
        base = Simulator(params, PiecewiseInputs(0.0, *BASE_INPUTS), t0=0.0).outputs()
        base_offset = params.offset
        for name in (*names, *INPUT_ORDER):
            inputs = list(BASE_INPUTS)
            if name in INPUT_ORDER:
                i = INPUT_ORDER.index(name)
                inputs[i] = _perturbed(inputs[i])
                trial_params = params
            else:
                try:
                    trial_params = _toggled(params, name)
                except CastorError:
                    unmeasured[name] = unmeasured.get(name, 0) + 1    # a refused combination here
                    continue
            try:
                trial = Simulator(trial_params, PiecewiseInputs(0.0, *inputs), t0=0.0).outputs()
            except (CastorError, np.linalg.LinAlgError):
                changed = set(OUTPUT_NAMES) | {"offset"}    # cannot tell: declare the dependency
            else:
                changed = _changed(base, trial)
                if name not in INPUT_ORDER and abs(trial_params.offset - base_offset) > 0.0:
                    changed.add("offset")
            for out in changed:
                deps[out].add(name)
    for name, count in unmeasured.items():
        if count == len(configurations):      # no configuration could tell: declare the dependency
            for out in deps:
                deps[out].add(name)
    deps["contact_ok"] |= deps["F_normal"]
    order = (*names, *INPUT_ORDER)
    return {name: sorted(d, key=order.index) for name, d in deps.items()}
