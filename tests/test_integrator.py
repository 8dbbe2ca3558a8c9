"""The compiled DOP853 loop: scipy's algorithm, the same coefficients, the same steps."""

from __future__ import annotations

import ctypes
import subprocess

import numpy as np
import pytest

import castor
from castor.physics.integrator import COEFFICIENTS_HEADER, coefficients_header_text
from castor.physics.kernel import load_library


def test_coefficients_header_is_scipys():
    assert COEFFICIENTS_HEADER.read_text() == coefficients_header_text(), \
        "_dop853_coefficients.h is stale: python -m castor.physics.integrator"


CASES = {
    "fig4": dict(params=castor.Parameters(), kwargs={}),
    "tilted, steer moment": dict(params=castor.Parameters.tilted_axis(sigma=60.0),
                                 kwargs={"M_steer": castor.Steps(0.0, {0.3: 15.0})}),
    "elastic, moving support": dict(params=castor.Parameters(rigid_lateral=False), kwargs={"v": 15.0,
                                                                                          "vy_support": 0.02}),
    "speed step": dict(params=castor.Parameters(), kwargs={"v": castor.Steps(40.0, {0.5: 25.0})}),
}


@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_takes_scipys_steps(case):
    """Same method and tolerances: the compiled loop and scipy's DOP853 (numpy backend) take the
    same steps (same RHS count) and agree to 1e-9 relative; only rounding differs."""
    c = CASES[case]
    a = castor.simulate(c["params"], t_end=1.0, backend="c", **c["kwargs"])
    b = castor.simulate(c["params"], t_end=1.0, backend="numpy", **c["kwargs"])
    assert a.n_rhs == b.n_rhs
    for name in ("delta", "psi", "delta_dot", "x", "F_A_y", "energy"):
        scale = 1.0 + np.abs(b[name]).max()
        assert np.abs(a[name] - b[name]).max() <= 1e-9 * scale, name


def test_compiled_fmu_step_matches_scipy_step_by_step():
    """doStep semantics (one bounded advance per communication step) in both backends."""
    from castor.physics.inputs import PiecewiseInputs
    sims = [castor.Simulator(castor.Parameters(sigma=45.0), PiecewiseInputs(0.0, 40.0, 0, 0, 0, 0), backend=b)
            for b in ("c", "numpy")]
    for k in range(1, 301):
        for sim in sims:
            sim.advance(k * 1e-3, bounded=True)
    assert sims[0].n_rhs == sims[1].n_rhs
    np.testing.assert_allclose(sims[0].s, sims[1].s, rtol=1e-10, atol=1e-12)


def test_a_library_with_other_buffer_sizes_is_refused(tmp_path):
    """The ABI check: a kernel whose buffers differ is refused with a clear message, never called."""
    from castor.physics.kernel import _configure
    src = tmp_path / "other.c"
    src.write_text("int castor_abi_version(void) { return 2; }\n"
                   "void castor_abi_sizes(int *s) { for (int i = 0; i < 8; ++i) s[i] = 24; }\n")
    lib = tmp_path / "other.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True, capture_output=True)
    with pytest.raises(OSError, match="ABI .* is not this package's"):
        _configure(ctypes.CDLL(str(lib)))


def test_the_loaded_kernel_reports_this_packages_abi():
    from castor.physics.kernel import ABI_SIZES, ABI_VERSION
    lib = load_library()
    sizes = (ctypes.c_int * 8)()
    lib.castor_abi_sizes(sizes)
    # version 5: the elastic tyre's state and configuration (27 outputs, state <= 10), friction and
    # freeplay (16 cfg entries), the advance that also computes the outputs
    assert lib.castor_abi_version() == ABI_VERSION == 5
    assert tuple(sizes) == ABI_SIZES and ABI_SIZES[0] == 27 and ABI_SIZES[6] == 16


@pytest.mark.parametrize("params", [castor.Parameters(), castor.Parameters(tyre=1, rigid_lateral=False, rake=0.2),
                                    castor.Parameters(M_friction=3.0, K_steer=500.0, freeplay=0.01)])
def test_advance_with_outputs_equals_advance_then_outputs(params):
    """The FMU's doStep path (one compiled call for the step and the outputs) gives the same state and
    outputs, bit for bit, as advancing and then evaluating the outputs, over 200 communication steps,
    with a moving support over part of them."""
    from castor.physics.inputs import PiecewiseInputs
    from castor.physics.simulation import Simulator
    inputs = PiecewiseInputs(0.0, 35.0, 0.0, 0.02, 500.0, 1.0, 0.0)
    a, b = Simulator(params, inputs), Simulator(params, inputs)
    for k in range(1, 201):
        t = k * 1e-3
        out_a = list(a.advance_with_outputs(t, max_steps=100_000))
        b.advance(t, max_steps=100_000)
        out_b = b.output_list()
        assert out_a == out_b and np.array_equal(a.s, b.s), k
