"""The compiled DOP853 loop: scipy's algorithm, the same coefficients, the same steps."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

import castor
from castor.native.coefficients import COEFFICIENTS_HEADER, coefficients_header_text
from castor.native.library import abi_version, load_library


def test_coefficients_header_is_scipys():
    assert COEFFICIENTS_HEADER.read_text() == coefficients_header_text(), \
        "dop853_coefficients.h is stale: python -m castor.native.coefficients"


CASES = {
    "fig4": dict(params=castor.Parameters(), kwargs={}),
    "tilted, steer moment": dict(params=castor.Parameters.tilted_axis(sigma=60.0),
                                 kwargs={"M_steer": castor.Steps(0.0, {0.3: 15.0})}),
    "elastic, moving support": dict(params=castor.Parameters(rigid_lateral=False), kwargs={"v": 15.0,
                                                                                          "vy_support": 0.02}),
    "speed step": dict(params=castor.Parameters(), kwargs={"v": castor.Steps(40.0, {0.5: 25.0})}),
    # friction's tanh and the freeplay's kinks: rounding moves a few step rejections (6704 against 6707
    # right-hand sides without the freeplay, measured), so the runs agree to the integrator's error
    # (rtol 1e-9 over 1 s of a rate-sensitive moment: 2.6e-8 measured on the steer rate), not step by step
    "saturated tyre, friction, freeplay": dict(
        params=castor.Parameters(tyre=1, alpha_sat=0.05, M_friction=2.0, friction_rate=0.05, K_steer=500.0,
                                 freeplay=0.02, delta_dot_0=3.0), kwargs={"v": 20.0, "F_load": 1000.0},
        same_steps=False, relative=1e-7),
    "tyre, locked camber, elastic support": dict(
        params=castor.Parameters(tyre=1, rigid_camber=True, rigid_lateral=False), kwargs={"v": 15.0,
                                                                                         "F_load": 1000.0}),
}


@pytest.mark.slow
@pytest.mark.parametrize("case", list(CASES))
def test_compiled_loop_takes_scipys_steps(case):
    """Same method and tolerances: the compiled loop and scipy's DOP853 (numpy backend) take the
    same steps (same RHS count) and agree to 1e-9 relative; only rounding differs (on the non-smooth
    steer moments, to the integrator's error: see the case)."""
    c = CASES[case]
    a = castor.simulate(c["params"], t_end=1.0, backend="c", **c["kwargs"])
    b = castor.simulate(c["params"], t_end=1.0, backend="numpy", **c["kwargs"])
    if c.get("same_steps", True):
        assert a.n_rhs == b.n_rhs
    else:
        assert abs(a.n_rhs - b.n_rhs) <= 0.05 * b.n_rhs
    for name in ("delta", "psi", "delta_dot", "x", "F_A_y", "energy"):
        scale = 1.0 + np.abs(b[name]).max()
        assert np.abs(a[name] - b[name]).max() <= c.get("relative", 1e-9) * scale, name


@pytest.mark.slow
def test_compiled_fmu_step_matches_scipy_step_by_step():
    """doStep semantics (one bounded advance per communication step) in both backends."""
    from castor.spec.inputs import PiecewiseInputs
    sims = [castor.Simulator(castor.Parameters(sigma=45.0), PiecewiseInputs(0.0, 40.0, 0, 0, 0, 0), backend=b)
            for b in ("c", "numpy")]
    for k in range(1, 301):
        for sim in sims:
            sim.advance(k * 1e-3, bounded=True)
    assert sims[0].n_rhs == sims[1].n_rhs
    np.testing.assert_allclose(sims[0].s, sims[1].s, rtol=1e-10, atol=1e-12)


@pytest.mark.c_host
def test_a_library_of_another_layout_is_refused(tmp_path):
    """The ABI check: a library whose layout version differs is refused with a clear message before
    any other call."""
    from castor.native.component import ComponentLibrary
    src = tmp_path / "other.c"
    src.write_text("unsigned castor_abi_version(void) { return 12345u; }\n")
    lib = tmp_path / "other.so"
    subprocess.run(["cc", "-shared", "-fPIC", "-o", str(lib), str(src)], check=True, capture_output=True)
    with pytest.raises(OSError, match="ABI version 12345 is not this package's"):
        ComponentLibrary(lib, abi_version())


def test_the_loaded_library_has_this_packages_layout():
    """The library's ABI version is the hash of the generated layout (castor_layout.h), which a test
    keeps current: a catalogue or schema change without a rebuild cannot go unnoticed."""
    from castor.native import layout
    lib = load_library()
    assert lib.castor_abi_version() == abi_version() == layout.abi_version()


SCIPY_OVER_C = """
import os, sys, numpy as np, castor
a = castor.simulate(castor.Parameters(sigma=45.0), t_end=0.5, backend="c")
os.environ["CASTOR_INTEGRATOR"] = "scipy"
b = castor.simulate(castor.Parameters(sigma=45.0), t_end=0.5, backend="c")
print(a.n_rhs, b.n_rhs, float(np.abs(a["delta"] - b["delta"]).max()), float(np.abs(b["delta"]).max()))
"""


@pytest.mark.parametrize("blas_kernel,relative", [
    # scipy's stage sums are numpy dot products, which OpenBLAS computes with FMA on CPUs that have it
    # (its Haswell and Zen kernels): one rounding per multiply-add instead of two. Over the 0.5 s run
    # that moves the interpolated steer angle by 2.6e-10 of its largest value (measured on an AMD EPYC;
    # 0 with the SSE3 kernel below); 1e-9 bounds it, far below the 1e-6 of rtol's truncation error.
    (None, 1e-9),
    # OpenBLAS's SSE3 kernel (no FMA) rounds as the compiled loop does: the same numbers, bit for bit
    ("Prescott", 0.0),
])
@pytest.mark.slow
def test_the_scipy_stepper_over_the_compiled_dynamics_takes_the_same_steps(blas_kernel, relative):
    """CASTOR_INTEGRATOR=scipy: scipy's DOP853 over the C dynamics against the compiled DOP853 over
    the same dynamics: the same right-hand side count, and the same steer angle up to BLAS's rounding
    (run in a subprocess: OpenBLAS picks its kernel when numpy loads)."""
    import os
    import sys
    env = dict(os.environ, CASTOR_INTEGRATOR="")
    env.pop("CASTOR_INTEGRATOR")
    if blas_kernel:
        import platform
        blas = np.__config__.CONFIG["Build Dependencies"]["blas"]["name"]
        if "openblas" not in blas or platform.machine() not in ("x86_64", "AMD64"):
            pytest.skip(f"numpy's BLAS is {blas} on {platform.machine()}: OpenBLAS's x86-64 SSE3 kernel cannot be "
                        "chosen")
        env["OPENBLAS_CORETYPE"] = blas_kernel
    proc = subprocess.run([sys.executable, "-c", SCIPY_OVER_C], env=env, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout.split()
    n_compiled, n_scipy, difference, largest = int(out[0]), int(out[1]), float(out[2]), float(out[3])
    assert n_compiled == n_scipy
    assert difference <= relative * largest, (difference, largest)


@pytest.mark.parametrize("params", [castor.Parameters(), castor.Parameters(tyre=1, rigid_lateral=False, rake=0.2),
                                    castor.Parameters(M_friction=3.0, K_steer=500.0, freeplay=0.01)])
def test_advance_with_outputs_equals_advance_then_outputs(params):
    """The FMU's doStep path (one compiled call for the step and the outputs) gives the same state and
    outputs, bit for bit, as advancing and then evaluating the outputs, over 200 communication steps,
    with a moving support over part of them."""
    from castor.spec.inputs import PiecewiseInputs
    from castor.physics.simulation import Simulator
    inputs = PiecewiseInputs(0.0, 35.0, 0.0, 0.02, 500.0, 1.0, 0.0)
    a, b = Simulator(params, inputs), Simulator(params, inputs)
    for k in range(1, 201):
        t = k * 1e-3
        out_a = list(a.advance_with_outputs(t, max_steps=100_000))
        b.advance(t, max_steps=100_000)
        out_b = b.output_list()
        assert out_a == out_b and np.array_equal(a.s, b.s), k
