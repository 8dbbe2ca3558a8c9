"""CastorNative.fmu's derivatives (castor_derivatives.c) through the FMI API, against finite differences
that a master takes itself: fmi2GetDirectionalDerivative against central differences of fmi2SetReal /
fmi2GetReal (with the FMU state restored between them), fmi2GetRealOutputDerivatives against central
differences of the outputs over small steps, and the refusals of bad arguments.

Tolerances (docs/fmu_interface.md, "Directional derivatives"): the FMU's central difference steps by
EPS3 = DBL_EPSILON^(1/3) of the input's size and errs by its truncation (h^2 / 6) |f'''| plus a rounding of
order EPS3^2 = 3.7e-11 of the output's scale per unit input. The references here are Richardson's
extrapolations of central differences (error O(h^4)), from which the FMU's truncation is also measured;
an output's scale is the largest magnitude among the outputs of its unit (a force that cancels to near
zero, F_A_z, is the difference of forces of hundreds of newtons). ABS_TOL = 1e-8 of that scale leaves a
margin of 100 over the rounding for the conditioning of the constrained forces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from castor.host.runner import CastorFMU

REF_STEP = 1e-5
EPS3 = float(np.finfo(float).eps) ** (1 / 3)      # the FMU's relative step
ABS_TOL, REL_TOL = 1e-8, 1e-6
# the constraint residuals are rounding (1e-16 m): their derivatives are noise, not the model's
NOISE_OUTPUTS = {"residual_contact", "residual_slip"}
SETTLE = 20                         # steps of 1 ms before the derivatives are taken

# parameters, and the inputs set at the point where the derivatives are taken
CASES = {
    "rigid": ({}, {}),
    "elastic support": (dict(rigid_lateral=False, K_lateral=3e5, y_0=0.001, sigma=500.0),
                        dict(y_support=0.002, vy_support=0.1)),
    "tyre": (dict(tyre=1, K_steer=2e3, y_tyre_0=0.001, alpha_sat=0.05, kappa_tyre=40.0, C_M_alpha=2.5),
             dict(M_steer=5.0)),
    "yawing support": ({}, dict(psi_support=0.3, r_support=0.5, rd_support=0.2, ay_support=20.0, ax_support=1.0,
                                vy_support=0.05, F_load=500.0, delta_command=0.01)),
}


@pytest.fixture(scope="module")
def at_points(native_fmu):
    """Per case: the FMU after SETTLE steps, its state with the case's inputs set anew and applied, and
    those inputs' values (the point where the derivatives are taken)."""
    fmus: dict[str, tuple] = {}
    for case, (parameters, inputs) in CASES.items():
        fmu = CastorFMU(native_fmu)
        fmu.initialize(parameters, inputs)
        for _ in range(SETTLE):
            fmu.step(1e-3)
        names = [n for n, v in fmu.variables.items() if v.causality == "input"]
        current = fmu.get(names)
        base = {n: float(inputs.get(n, current[n])) for n in names}
        fmu.set(base)
        fmu.get(["delta"])                  # the inputs applied (their jump), as a master's first read does
        state = fmu.get_state()
        fmus[case] = (fmu, state, base)
    yield fmus
    for fmu, _, _ in fmus.values():
        fmu.close()


def _outputs(fmu: CastorFMU) -> list[str]:
    return [n for n, v in fmu.variables.items() if v.causality == "output" and v.type == "Real"
            and not n.startswith("J_") and n not in NOISE_OUTPUTS]


def _scales(fmu: CastorFMU, names: list[str], values: np.ndarray) -> np.ndarray:
    """Each output's scale: the largest magnitude among the outputs of its unit (at least 1e-12)."""
    units = [fmu.variables[n].unit for n in names]
    largest = {u: max(abs(v) for w, v in zip(units, values) if w == u) for u in set(units)}
    return np.array([max(largest[u], 1e-12) for u in units])


def _outputs_with(fmu: CastorFMU, state, inputs: dict[str, float], names: list[str]) -> np.ndarray:
    fmu.set_state(state, fmu.time)
    fmu.set(inputs)
    return np.array(list(fmu.get(names).values()))


def _central(fmu: CastorFMU, state, base: dict[str, float], seed: dict[str, float], step: float,
             names: list[str]) -> np.ndarray:
    """(f(base + step seed) - f(base - step seed)) / (2 step) of the outputs through fmi2SetReal / GetReal."""
    ends = [_outputs_with(fmu, state, {n: base[n] + k * step * seed.get(n, 0.0) for n in base}, names)
            for k in (1.0, -1.0)]
    return (ends[0] - ends[1]) / (2 * step)


@pytest.mark.parametrize("case", CASES)
def test_directional_derivatives_equal_central_differences_through_set_and_get(at_points, case):
    """For each input alone and for one mixed seed: fmi2GetDirectionalDerivative of every output equals
    the derivative a master measures through fmi2SetReal of the inputs moved along the seed and fmi2GetReal
    (the input's jump, the velocities' least change, included in both), from the state where the inputs
    in effect are `base`: Richardson's extrapolation R of central differences D(h), D(h / 2) with
    h = REF_STEP of the input's size (error O(h^4)). The FMU's central difference with the step EPS3 of
    the input's size errs by c EPS3^2 (truncation, c measured here as (D(h) - D(h / 2)) / (3 h^2 / 4)) plus
    its rounding; the tolerance is twice that truncation plus ABS_TOL of the output's scale per unit
    input plus REL_TOL."""
    fmu, state, base = at_points[case]
    names = _outputs(fmu)
    unknown = [fmu.variables[n].valueReference for n in names]
    scale = _scales(fmu, names, _outputs_with(fmu, state, base, names))
    rng = np.random.default_rng(7)
    mixed = {n: float(rng.uniform(-1, 1)) for n in base}
    columns = {}
    for seed in [*({n: 1.0} for n in base), mixed]:
        unit = min(max(1.0, abs(base[n])) / abs(s) for n, s in seed.items())
        h = REF_STEP * unit
        coarse, fine = (_central(fmu, state, base, seed, step, names) for step in (h, h / 2))
        reference = (4 * fine - coarse) / 3
        curvature = np.abs(coarse - fine) / (0.75 * h * h)          # c of D(h) = f' + c h^2
        fmu.set_state(state, fmu.time)
        derivative = np.array(fmu._slave.getDirectionalDerivative(
            unknown, [fmu.variables[n].valueReference for n in seed], list(seed.values())))
        tolerance = 2 * curvature * (EPS3 * unit) ** 2 + ABS_TOL * scale / unit + REL_TOL * np.abs(reference)
        worst = int(np.argmax(np.abs(derivative - reference) - tolerance))
        assert np.all(np.abs(derivative - reference) <= tolerance), (
            f"{case}, seed {sorted(seed)[:3]}: d {names[worst]} = {derivative[worst]!r}, extrapolated central "
            f"difference {reference[worst]!r}, tolerance {tolerance[worst]:.3g}")
        if len(seed) == 1:
            columns[next(iter(seed))] = derivative
    # linear in the seed: the mixed direction is the sum of the columns (up to their truncation)
    combined = sum(mixed[n] * columns[n] for n in base)
    np.testing.assert_allclose(derivative, combined, rtol=1e-4, atol=1e-7 * float(np.max(scale)),
                               err_msg="the directional derivative is not linear in the seed")


@pytest.mark.parametrize("case", ["rigid", "yawing support"])
def test_output_derivatives_equal_central_differences_over_small_steps(at_points, case):
    """fmi2GetRealOutputDerivatives (order 1) after a step equals Richardson's extrapolation of the central
    differences (y(t + d) - y(t - d)) / (2 d) and the same over 2 d of the outputs along the run with the
    inputs held (d = 1e-5 s; the forces vary on a millisecond scale, so an unextrapolated difference errs by
    1e-3 at d = 1e-4 s): the extrapolation's error (d / 1 ms)^4 is below 1e-7, the integration's error is
    smooth along the run and cancels to rtol (1e-9) in the difference; 1e-5 of the derivative plus 1e-7 of
    the unit's scale per second holds both and the FMU's own (EPS3 of the state's rate scale)."""
    fmu, state, base = at_points[case]
    names = _outputs(fmu)
    refs = [fmu.variables[n].valueReference for n in names]
    d = 1e-5
    fmu.set_state(state, fmu.time)
    t0 = fmu.time
    ys = [np.array(list(fmu.get(names).values()))]
    for k in range(4):
        fmu.step(d)
        ys.append(np.array(list(fmu.get(names).values())))
        if k == 1:
            derivative = np.array(fmu._slave.getRealOutputDerivatives(refs, [1] * len(refs)))
    reference = (4 * (ys[3] - ys[1]) / (2 * d) - (ys[4] - ys[0]) / (4 * d)) / 3
    tolerance = 1e-5 * np.abs(reference) + 1e-7 * _scales(fmu, names, ys[2])
    worst = int(np.argmax(np.abs(derivative - reference) - tolerance))
    assert np.all(np.abs(derivative - reference) <= tolerance), (
        f"{case}: d{names[worst]}/dt = {derivative[worst]!r}, extrapolated central difference {reference[worst]!r}")
    fmu.set_state(state, t0)


def _refused(fmu: CastorFMU, call, *args) -> str:
    fmu.messages.clear()
    with pytest.raises(FMICallException) as raised:
        call(*args)
    assert raised.value.status == 3
    return fmu.messages[-1]


def test_bad_arguments_are_refused_naming_them(at_points):
    """An unknown value reference, a parameter as known, an input as unknown, a NaN seed and an output
    derivative of order 2 each give fmi2Error with a message that names it."""
    fmu, state, base = at_points["rigid"]
    fmu.set_state(state, fmu.time)
    vr = {n: v.valueReference for n, v in fmu.variables.items()}
    dd = fmu._slave.getDirectionalDerivative
    assert "valueReference 999" in _refused(fmu, dd, [vr["delta"]], [999], [1.0])
    assert "'m_arm'" in _refused(fmu, dd, [vr["delta"]], [vr["m_arm"]], [1.0])
    assert "'v'" in _refused(fmu, dd, [vr["v"]], [vr["F_load"]], [1.0])
    assert "'F_load'" in _refused(fmu, dd, [vr["delta"]], [vr["F_load"]], [math.nan])
    message = _refused(fmu, fmu._slave.getRealOutputDerivatives, [vr["delta"]], [2])
    assert "order 2" in message and "'delta'" in message
    assert "'J_A_x'" in _refused(fmu, fmu._slave.getRealOutputDerivatives, [vr["J_A_x"]], [1])
    # a refusal changes nothing: the next call succeeds
    assert fmu._slave.getDirectionalDerivative([vr["F_A_z"]], [vr["F_load"]], [1.0])[0] == pytest.approx(1.0)
