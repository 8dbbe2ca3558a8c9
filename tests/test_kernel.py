"""The compiled C kernel and the numpy backend compute the same dynamics."""

import numpy as np
import pytest

import castor
from castor import Parameters
from castor.oracle.dynamics import CastorDynamics
from castor.spec.inputs import InputValues
from castor.native.library import library_error, load_library
from castor.physics.kernel import CKernel, NumpyKernel
from castor.oracle.manifold import Manifold


@pytest.fixture(scope="module")
def lib():
    library = load_library()
    assert library is not None, f"the C kernel must compile on the test machines: {library_error()}"
    return library


def _configurations() -> list[dict]:
    """wheel (rigid, tyre, saturated tyre) x support (rigid, elastic) x camber (free, locked) x steer
    (damper only, friction with a spring and its freeplay): 22 cases; the one impossible combination, a locked
    camber on a rigid wheel on a rigid support (no velocity freedom left), is left out."""
    configs = []
    for wheel in (dict(), dict(tyre=1), dict(tyre=1, alpha_sat=0.05)):
        for rigid in (True, False):
            for locked in (False, True):
                if locked and rigid and not wheel:
                    continue
                for steer in (dict(), dict(M_friction=3.0, friction_rate=0.05, K_steer=500.0, freeplay=0.02)):
                    configs.append(dict(rigid_lateral=rigid, rigid_camber=locked, **wheel, **steer))
    return configs


def _name(config: dict) -> str:
    return ",".join(f"{k}={v}" for k, v in config.items())


@pytest.mark.parametrize("config", _configurations(), ids=_name)
def test_backends_agree_at_random_states(lib, config):
    """The compiled library against its numpy oracle (castor.oracle.dynamics) at random states and
    inputs (a steering command delta_command among them), in every model configuration: the same
    expressions in another evaluation order, so the right-hand sides agree to rounding (1e-11) and every
    output to 1e-10 (forces and moments: of 1 kN)."""
    rng = np.random.default_rng(3)
    p = Parameters(rake=0.3, y_G0=0.01, I_wheel_x=0.2, **config)
    dyn = CastorDynamics(p)
    man = Manifold(dyn)
    c, py = CKernel(dyn, man, lib), NumpyKernel(dyn, man)
    reduced = man.reduced_coordinates()
    for k in range(25):
        s = np.concatenate([[rng.normal()], rng.normal(0, 0.01, 1) if not p.rigid_lateral else [],
                            rng.uniform(-0.5, 0.5, 1), [] if p.rigid_camber else rng.uniform(-0.05, 0.05, 1),
                            rng.uniform(0, 6, 1), rng.normal(0, 3, man.n_state - man.n_pos)])
        if p.tyre:
            s[-1] = rng.normal(0, 0.01)           # the tread deflection [m]
        command = rng.uniform(-0.3, 0.3)          # the steer spring's target [rad]
        if k % 3 == 0:     # inside the freeplay's dead band (centred on the command) and on the friction's tanh
            s[man.delta_index] = command + rng.uniform(-0.5, 0.5) * p.freeplay if p.freeplay else s[man.delta_index]
            s[reduced.keep[reduced.delta_dot_index]] = rng.uniform(-1.0, 1.0) * p.friction_rate
        u = InputValues(v=rng.uniform(1, 40), v_dot=rng.normal(), y_support=0.003, vy_support=rng.normal(0, 0.1),
                        vy_support_dot=rng.normal(), F_load=rng.uniform(0, 3e3), M_steer=rng.normal(0, 30),
                        delta_command=command)
        a, b = c.rhs(s, u), py.rhs(s, u)
        # same expressions, different evaluation order: rounding only
        np.testing.assert_allclose(a, b, rtol=1e-11, atol=1e-11 * np.abs(b).max())
        oc, on = c.outputs(s, u), py.outputs(s, u)
        for name in castor.OUTPUT_NAMES:
            scale = 1e-10 * (1.0 + abs(on[name]) + (1e3 if name.startswith(("F_", "M_")) else 0.0))
            assert oc[name] == pytest.approx(on[name], abs=scale), name


def test_simulations_agree_between_backends(lib):
    a = castor.simulate(Parameters(), t_end=0.5, backend="c")
    b = castor.simulate(Parameters(), t_end=0.5, backend="numpy")
    # the integrators take the same steps up to rounding: differences stay near rtol
    np.testing.assert_allclose(a["delta"], b["delta"], rtol=0, atol=1e-10)
    np.testing.assert_allclose(a["F_lat"], b["F_lat"], rtol=0, atol=1e-7)
