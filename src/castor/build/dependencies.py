"""Which outputs of the castor FMUs depend on which inputs and parameters, measured on the FMU's code.

FMI 2.0's ModelStructure declares, for each output, the inputs it depends on directly
(``<Outputs>``), and for each initial unknown the parameters and inputs it is computed
from (``<InitialUnknowns>``). A master uses the first to find algebraic loops, the
second to order initialization; with Model Exchange, each output and each state derivative
lists the continuous states and inputs it depends on (``<Outputs>``, ``<Derivatives>``). All are
measured here on the co-simulation component
itself (castor.native.component, the code both FMUs run), with its own semantics: an
input set at a communication point applies at once (the velocities take the least
change, an impulse) and the outputs are those of the new state. Each input or
parameter is perturbed at generic states (rigid and elastic support, the rigid wheel
and the elastic tyre with its side force linear and saturated, tilted axis, off-centre
masses, a moving, accelerating and yawing support), and an output depends on it when it
changes by more than rounding.
"""

from __future__ import annotations

import math
from typing import Any

from castor.native.component import Component, Interface, Status
from castor.spec.continuous import CONTINUOUS_STATES
from castor.native.library import component_library
from castor.spec.errors import CastorError
from castor.spec.inputs import PiecewiseInputs
from castor.spec.parameters import Parameters
from castor.spec.variables import CATALOGUE, INPUT_NAMES, INPUTS, OUTPUT_NAMES, PARAMETER_NAMES

__all__ = ["direct_feedthrough", "initial_dependencies", "continuous_dependencies", "CONFIGURATIONS"]

# every input of the catalogue at a generic value: its start value, else a small part of its range (nonzero, so
# that every product of inputs in the model shows)
GENERIC_SHARE = 1e-5
BASE_INPUTS: dict[str, float] = {v.name: float(v.start or GENERIC_SHARE * (v.high or 1.0)) for v in INPUTS}
# changes of Parameters (typed Any: Parameters(**GENERIC) is checked against every field, Booleans too)
GENERIC: dict[str, Any] = dict(rake=0.2, y_G0=0.004, delta_0=0.05, psi_0=0.03, delta_dot_0=1.0, y_0=0.001,
                               K_lateral=3e5)
TYRE: dict[str, Any] = dict(tyre=1, y_tyre_0=0.001, K_steer=2e3, kappa_tyre=40.0, C_M_alpha=2.5)
# far above rounding (the outputs of equal inputs are equal bit for bit), far below any physical effect
REL_CHANGE = 1e-10
SETTLE_STEPS, STEP = 20, 1e-3       # the state the feedthrough is measured at: 20 ms into a run
_VR = {v.name: i for i, v in enumerate(CATALOGUE)}


def _configurations() -> list[Parameters]:
    """Generic states: rigid and elastic support, each with the rigid wheel and the elastic tyre,
    the tyre's side force linear (alpha_sat = 0) and saturated inside its range (alpha_sat above
    the initial slip angle, so that the saturation's slope and the aligning moment both act)."""
    configurations = []
    for rigid in (True, False):
        configurations.append(Parameters(rigid_lateral=rigid, **GENERIC))
        configurations.append(Parameters(rigid_lateral=rigid, **GENERIC, **TYRE))
        configurations.append(Parameters(rigid_lateral=rigid, **GENERIC, **dict(TYRE, alpha_sat=0.01)))
    return configurations


CONFIGURATIONS = _configurations()


class _Logged(Component):
    """A component that keeps its log messages (``messages``)."""

    def __init__(self) -> None:
        messages: list[str] = []
        super().__init__(component_library(), lambda status, category, text: messages.append(text))
        self.messages = messages


def _component(params: Parameters, inputs: dict[str, float]) -> _Logged:
    """A component in initialization mode with these parameters and inputs (CastorError if refused)."""
    c = _Logged()
    c.setup_experiment(0.0)
    c.enter_initialization_mode()
    reals: list[tuple[str, Any]] = []
    integers: list[tuple[str, Any]] = []
    booleans: list[tuple[str, Any]] = []
    for name in PARAMETER_NAMES:
        value = getattr(params, name)
        (booleans if isinstance(value, bool) else integers if isinstance(value, int) else reals).append((name, value))
    reals += list(inputs.items())
    for setter, pairs in ((c.set_real, reals), (c.set_integer, integers), (c.set_boolean, booleans)):
        if setter([_VR[n] for n, _ in pairs], [v for _, v in pairs]) != Status.OK:
            raise CastorError("; ".join(c.messages))
    return c


def _outputs(c: Component) -> dict[str, float] | None:
    """The outputs, or None when the component refuses to compute them (a refused combination)."""
    status, values = c.get_real([_VR[n] for n in OUTPUT_NAMES if n != "contact_ok"])
    if status != Status.OK:
        return None
    return dict(zip([n for n in OUTPUT_NAMES if n != "contact_ok"], values))


def _measured(c: _Logged) -> dict[str, float]:
    """The outputs, which the component must compute here (CastorError naming its message if it refuses)."""
    outputs = _outputs(c)
    if outputs is None:
        raise CastorError(f"the dependency run's outputs were refused: {'; '.join(c.messages)}")
    return outputs


def _changed(a: dict[str, float], b: dict[str, float]) -> set[str]:
    out = set()
    for name, x in a.items():
        y = b[name]
        if not (math.isfinite(x) and math.isfinite(y)) or abs(x - y) > REL_CHANGE * (1.0 + abs(x)):
            out.add(name)
    return out


def _perturbed(value: float) -> float:
    if 0.0 < value < 1e-3:        # tolerances: stay inside their range
        return 2.0 * value
    return value * 1.05 + 0.01


def _toggled(params: Parameters, name: str) -> Parameters:
    """params with one parameter changed: a Boolean or Integer flipped (0 <-> 1; a locked camber
    starts at psi_0 = 0), a Real perturbed. Raises CastorError for a combination that is refused."""
    value = getattr(params, name)
    if isinstance(value, bool):
        changes: dict[str, float | bool] = {name: not value}
        if name == "rigid_camber" and not value:
            changes["psi_0"] = 0.0
        return params.replace(**changes)
    if isinstance(value, int):
        return params.replace(**{name: 1 - value})
    return params.replace(**{name: _perturbed(value)})


def direct_feedthrough() -> dict[str, list[str]]:
    """Output name -> the inputs it depends on directly (at a communication point)."""
    deps: dict[str, set[str]] = {name: set() for name in OUTPUT_NAMES}
    for params in CONFIGURATIONS:
        c = _component(params, BASE_INPUTS)
        c.exit_initialization_mode()
        for k in range(SETTLE_STEPS):
            if c.do_step(k * STEP, STEP) != Status.OK:
                raise CastorError(f"the dependency run failed: {c.messages[-1]}")
        t = SETTLE_STEPS * STEP
        # one input set at a time (the others hold: the moving and yawing support carries on), perturbed from
        # the held signal's value at t
        u = PiecewiseInputs(0.0, **BASE_INPUTS).at(t)
        held = {n: getattr(u, n) for n in INPUT_NAMES}
        _, snapshot = c.save_state()
        reference = _measured(c)
        for name in INPUT_NAMES:
            c.restore_state(snapshot)
            c.set_real([_VR[name]], [_perturbed(held[name])])
            for out in _changed(reference, _measured(c)):
                deps[out].add(name)
    deps["contact_ok"] |= deps["F_normal"]      # its sign: a Boolean that flips with the normal force
    return {name: sorted(d, key=INPUT_NAMES.index) for name, d in deps.items()}


def initial_dependencies() -> dict[str, list[str]]:
    """Output name (and ``offset``) -> the parameters and inputs its initial value depends on."""
    deps: dict[str, set[str]] = {name: set() for name in (*OUTPUT_NAMES, "offset")}
    unmeasured: dict[str, int] = {}
    for params in CONFIGURATIONS:
        base = _measured(_component(params, BASE_INPUTS))
        for name in (*PARAMETER_NAMES, *INPUT_NAMES):
            inputs = dict(BASE_INPUTS)
            trial_params = params
            if name in INPUT_NAMES:
                inputs[name] = _perturbed(inputs[name])
            else:
                try:
                    trial_params = _toggled(params, name)
                except CastorError:
                    unmeasured[name] = unmeasured.get(name, 0) + 1    # a refused combination here
                    continue
            trial = _outputs(_component(trial_params, inputs))
            changed = set(deps) if trial is None else _changed(base, trial)   # cannot tell: declare it
            if abs(trial_params.offset - params.offset) > 0.0:
                changed.add("offset")
            for out in changed:
                deps[out].add(name)
    for name, count in unmeasured.items():
        if count == len(CONFIGURATIONS):      # no configuration could tell: declare the dependency
            for out in deps:
                deps[out].add(name)
    deps["contact_ok"] |= deps["F_normal"]
    order = (*PARAMETER_NAMES, *INPUT_NAMES)
    return {name: sorted(d, key=order.index) for name, d in deps.items()}


def continuous_dependencies() -> dict[str, dict[str, list[str]]]:
    """Model Exchange's dependencies: {"outputs": {output: [the slots of castor.spec.continuous and the inputs
    its value depends on]}, "derivatives": {slot: [the slots and inputs its derivative depends on]}}. Each active
    slot and each input is perturbed in continuous-time mode at the initial state of every configuration
    (an input set there is continuous: no impulse); a model description is static, so a dependency in
    any configuration is declared."""
    slots = [s.name for s in CONTINUOUS_STATES]
    outputs: dict[str, set[str]] = {name: set() for name in OUTPUT_NAMES}
    derivatives: dict[str, set[str]] = {name: set() for name in slots}
    for params in CONFIGURATIONS:
        c = _Logged()
        c.set_interface(Interface.MODEL_EXCHANGE)
        c.setup_experiment(0.0)
        c.enter_initialization_mode()
        for name, value in BASE_INPUTS.items():
            c.set_real([_VR[name]], [value])
        for name in PARAMETER_NAMES:
            value = getattr(params, name)
            setter = c.set_boolean if isinstance(value, bool) else c.set_integer if isinstance(value, int) \
                else c.set_real
            setter([_VR[name]], [value])
        if c.exit_initialization_mode() != Status.OK or c.new_discrete_states()[0] != Status.OK \
                or c.enter_continuous_time_mode() != Status.OK:
            raise CastorError(f"the dependency run failed: {'; '.join(c.messages)}")
        _, snapshot = c.save_state()
        _, x = c.get_continuous_states()
        reference, reference_dx = _measured(c), dict(zip(slots, c.get_derivatives()[1]))
        trials: list[tuple[str, Any]] = [(slots[k], k) for k in c.continuous_slots()]
        trials += [(name, name) for name in INPUT_NAMES]
        for known, what in trials:
            c.restore_state(snapshot)
            if isinstance(what, int):
                moved = list(x)
                moved[what] = _perturbed(moved[what])
                c.set_continuous_states(moved)
            else:
                c.set_real([_VR[what]], [_perturbed(BASE_INPUTS[what])])
            status, dx = c.get_derivatives()
            if status != Status.OK:
                raise CastorError(f"the dependency run's derivatives were refused: {'; '.join(c.messages)}")
            for name in _changed(reference_dx, dict(zip(slots, dx))):
                derivatives[name].add(known)
            for name in _changed(reference, _measured(c)):
                outputs[name].add(known)
    outputs["contact_ok"] |= outputs["F_normal"]
    order = (*slots, *INPUT_NAMES)
    return {"outputs": {name: sorted(d, key=order.index) for name, d in outputs.items()},
            "derivatives": {name: sorted(d, key=order.index) for name, d in derivatives.items()}}
