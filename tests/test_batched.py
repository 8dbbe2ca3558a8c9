"""The batched linearization (castor.physics.batched) against the scalar path, castor.eigenvalues:
the same eigenvalues on random gears in every configuration, the same refusals in the same words,
and one clear error for a bad array."""

from __future__ import annotations

import math

import numpy as np
import pytest

import castor
from castor.physics.batched import eigenvalues_batch, state_matrices_batch
from castor.spec.errors import ArgumentError, ParameterError
from castor.spec.variables import by_name, range_text

# The batch evaluates the same C right-hand side at the same states as castor.state_matrix, with the same
# central differences and the same Newton iterations, so that it is mostly bit-identical; the start of a
# turn's iterations comes from C (castor_initial_state) where the scalar path's comes from numpy, and
# rounding there moves the matrices by ~1e-12 (the differences' step 1e-6 amplifies it).
RTOL = 1e-10

# (name, the base gear, speeds [m/s], radius [m], delta_command [rad])
CONFIGURATIONS = [
    ("rigid support, free camber", {}, (2.0, 25.0, 60.0), math.inf, 0.0),
    ("elastic support", {"rigid_lateral": False}, (0.0, 15.0, 40.0), math.inf, 0.0),
    ("elastic support, rigid camber", {"rigid_lateral": False, "rigid_camber": True}, (5.0, 40.0), math.inf, 0.0),
    ("tyre", {"tyre": 1}, (1.0, 20.0, 50.0), math.inf, 0.0),
    ("tyre, elastic support", {"tyre": 1, "rigid_lateral": False}, (3.0, 30.0), math.inf, 0.0),
    ("tyre, rigid camber", {"tyre": 1, "rigid_camber": True}, (10.0, 35.0), math.inf, 0.0),
    ("yawing turn, tyre", {"tyre": 1, "alpha_sat": 0.2}, (8.0, 20.0), 60.0, 0.0),
    ("yawing right turn, elastic support", {"rigid_lateral": False}, (10.0, 25.0), -80.0, 0.0),
    ("steering command, tyre", {"tyre": 1, "K_steer": 2000.0, "rigid_lateral": False}, (5.0, 30.0), math.inf, 0.05),
]


def random_gears(rng: np.random.Generator, n: int, tyre: bool) -> dict[str, np.ndarray]:
    """n gears around Table 1's: the parameters that move the linear boundary, spread widely."""
    gears = {"sigma": rng.uniform(0.0, 80.0, n), "trail": rng.uniform(0.03, 0.2, n),
             "K_lateral": rng.uniform(2e4, 3e5, n), "K_camber": rng.uniform(1e4, 1e5, n),
             "I_arm_z": rng.uniform(0.1, 0.5, n), "m_arm": rng.uniform(10.0, 30.0, n),
             "rake": rng.uniform(-0.1, 0.4, n)}
    if tyre:
        gears |= {"sigma_tyre": rng.uniform(0.15, 0.5, n), "C_F_alpha": rng.uniform(8.0, 30.0, n),
                  "C_M_alpha": rng.uniform(0.3, 3.0, n), "a_contact": rng.uniform(0.03, 0.12, n),
                  "kappa_tyre": rng.uniform(0.0, 3.0, n)}
    return gears


@pytest.mark.parametrize("name, base, speeds, radius, command", CONFIGURATIONS, ids=[c[0] for c in CONFIGURATIONS])
def test_the_batch_equals_castor_eigenvalues(name, base, speeds, radius, command):
    rng = np.random.default_rng(sum(map(ord, name)))
    p = castor.Parameters(**base)
    gears = random_gears(rng, 3, bool(p.tyre))
    matrices = state_matrices_batch(p, speeds, radius=radius, delta_command=command, vary=gears)
    batch = matrices.eigenvalues()
    assert batch.shape == (3, len(speeds))
    for c in range(3):
        gear = p.replace(**{k: float(x[c]) for k, x in gears.items()})
        for k, v in enumerate(speeds):
            A = castor.state_matrix(gear, v, radius=radius, delta_command=command)
            np.testing.assert_allclose(matrices.matrices[c, k, :len(A), :len(A)], A, rtol=0,
                                       atol=RTOL * np.abs(A).max(), err_msg=f"{name}: gear {c} at v = {v} m/s")
            expected = castor.eigenvalues(gear, v, radius=radius, delta_command=command)
            got = batch.eigenvalues[c, k]
            n = len(expected)
            assert batch.ok[c, k] and batch.size[c] == n, (name, c, v, batch.reason[c, k])
            assert np.all(np.isnan(got[n:]))
            scale = np.abs(expected).max()
            np.testing.assert_allclose(got[:n], expected, rtol=0, atol=RTOL * scale,
                                       err_msg=f"{name}: gear {c} at v = {v} m/s, batch vs castor.eigenvalues")


def test_the_dominant_modes_are_castor_dominant_modes():
    """The shimmy mode of every point as castor.dominant_mode picks it, or its refusal in its words."""
    p = castor.Parameters()
    sigmas, speeds = [0.0, 30.0, 400.0], np.linspace(0.0, 40.0, 9)
    modes = eigenvalues_batch(p, speeds, vary={"sigma": sigmas}).dominant()
    for c, sigma in enumerate(sigmas):
        for k, v in enumerate(speeds):
            try:
                m = castor.dominant_mode(p.replace(sigma=sigma), float(v))
            except ValueError as exc:
                assert not modes.ok[c, k] and modes.reason[c, k] == str(exc)
                continue
            assert modes.ok[c, k]
            assert (modes.zeta[c, k], modes.omega_s[c, k], modes.omega_n[c, k]) == pytest.approx(
                (m.zeta, m.omega_s, m.omega_n), rel=RTOL), (sigma, v)


def test_the_refusals_are_the_scalar_paths():
    """Every operating point castor.eigenvalues refuses is refused, with its message; the others are not."""
    gears = [castor.Parameters(), castor.Parameters(tyre=1)]
    v = np.array([-1.0, math.nan, 0.5, 20.0, 20.0, 20.0, 20.0, 20.0, 200.0, 20.0])
    F_load = np.array([0.0, 0.0, 0.0, -1e4, 0.0, 0.0, 0.0, 0.0, 0.0, 100.0])
    radius = np.array([math.inf, math.inf, math.inf, math.inf, 0.0, math.nan, 1.0, math.inf, math.inf, 40.0])
    command = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0])
    batch = state_matrices_batch(gears, v, F_load, radius, command)
    for c, gear in enumerate(gears):
        for k in range(len(v)):
            try:
                castor.state_matrix(gear, float(v[k]), F_load=float(F_load[k]), radius=float(radius[k]),
                                    delta_command=float(command[k]))
                expected = ""
            except ValueError as exc:
                expected = str(exc)
            assert batch.ok[c, k] == (not expected) and batch.reason[c, k] == expected, (c, k)
            assert np.isnan(batch.matrices[c, k]).all() != batch.ok[c, k]
    assert batch.ok.sum() == 3          # v = 0.5 m/s the rigid wheel's only, the turn at 40 m both gears'


def test_a_bad_array_is_one_error_naming_it():
    p = castor.Parameters()
    with pytest.raises(ParameterError, match=r"parameter 'sigma' = -1.0 is invalid: allowed 0 <= sigma .*"
                                             r"\(configuration 1\)"):
        eigenvalues_batch(p, [10.0], vary={"sigma": [1.0, -1.0, 2.0]})
    with pytest.raises(ParameterError, match=r"parameter 'trail' = nan is invalid"):
        eigenvalues_batch(p, [10.0], vary={"trail": [math.nan]})
    with pytest.raises(ParameterError, match=r"parameter 'psi_0' = 0.1 is invalid: allowed 0 with rigid_camber"):
        eigenvalues_batch(p.replace(rigid_lateral=False, rigid_camber=True), [10.0], vary={"psi_0": [0.0, 0.1]})
    with pytest.raises(ParameterError, match=r"parameter 'sigmaa' .* allowed a parameter name \(did you mean"):
        eigenvalues_batch(p, [10.0], vary={"sigmaa": [1.0]})
    with pytest.raises(ArgumentError, match=r"vary's arrays and params do not broadcast: 1 Parameters, sigma: 3, "
                                            r"trail: 2"):
        eigenvalues_batch(p, [10.0], vary={"sigma": [1.0, 2.0, 3.0], "trail": [0.1, 0.2]})
    with pytest.raises(ArgumentError, match=r"F_load has shape \(1, 2\), which does not broadcast to the grid "
                                            r"\(1, 3\)"):
        eigenvalues_batch(p, [10.0, 20.0, 30.0], F_load=[0.0, 1.0])
    with pytest.raises(ArgumentError, match=r"v is invalid: allowed a number or an array of numbers"):
        eigenvalues_batch(p, ["fast"])


def test_without_the_library_the_batch_is_numpys(monkeypatch):
    """CASTOR_KERNEL=numpy: the batch runs castor.state_matrix on the numpy model, which agrees with the
    compiled one to rounding (1e-10 of the largest eigenvalue, as above)."""
    p = castor.Parameters(rigid_lateral=False)
    compiled = eigenvalues_batch(p, [10.0, 30.0], vary={"sigma": [5.0, 50.0]})
    monkeypatch.setenv("CASTOR_KERNEL", "numpy")
    numpy_path = eigenvalues_batch(p, [10.0, 30.0], vary={"sigma": [5.0, 50.0]})
    assert numpy_path.ok.all() and (numpy_path.size == compiled.size).all()
    scale = np.nanmax(np.abs(compiled.eigenvalues))
    np.testing.assert_allclose(numpy_path.eigenvalues, compiled.eigenvalues, rtol=0, atol=RTOL * scale)


@pytest.mark.parametrize("kernel", ["c", "numpy"])
def test_an_invalid_configuration_can_be_refused_instead(monkeypatch, kernel):
    """invalid="refuse": a configuration Parameters refuses is refused at all its points with its error's
    message; the others are as they are alone."""
    monkeypatch.setenv("CASTOR_KERNEL", kernel)
    p = castor.Parameters()
    batch = eigenvalues_batch(p, [10.0, 20.0], vary={"sigma": [5.0, -1.0, 50.0, math.nan]}, invalid="refuse")
    assert batch.ok.tolist() == [[True, True], [False, False], [True, True], [False, False]]
    allowed = range_text(by_name("sigma"))
    assert batch.reason[1, 0] == batch.reason[1, 1] == \
        f"parameter 'sigma' = -1.0 is invalid: allowed {allowed} (configuration 1)"
    assert batch.reason[3, 0].startswith("parameter 'sigma' = nan is invalid") and np.isnan(batch.eigenvalues[3]).all()
    alone = eigenvalues_batch(p, [10.0, 20.0], vary={"sigma": [5.0, 50.0]})
    np.testing.assert_array_equal(batch.eigenvalues[[0, 2]], alone.eigenvalues)
    assert not batch.dominant().ok[1].any()


def test_slices_of_a_large_batch_are_the_whole_batch(monkeypatch):
    """eigenvalues_batch takes a large grid a slice of configurations at a time (bounded memory): with
    slices of one configuration, gears of different state sizes and a refused one, the same result."""
    import castor.physics.batched as batched
    p = castor.Parameters()
    vary = {"rigid_lateral": [1, 0, 1, 0], "sigma": [5.0, 10.0, -1.0, 40.0]}
    whole = eigenvalues_batch(p, [2.0, 30.0], vary=vary, invalid="refuse")
    monkeypatch.setattr(batched, "EIGENVALUE_ROWS", 2)
    sliced = eigenvalues_batch(p, [2.0, 30.0], vary=vary, invalid="refuse")
    np.testing.assert_array_equal(sliced.eigenvalues, whole.eigenvalues)
    assert sliced.size.tolist() == whole.size.tolist() == [3, 5, 3, 5]
    assert (sliced.ok == whole.ok).all() and (sliced.reason == whole.reason).all() and not whole.ok[2].any()
    assert whole.reason[2, 0].endswith("(configuration 2)") and sliced.reason[2, 0] == whole.reason[2, 0]
