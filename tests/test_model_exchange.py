"""CastorNative.fmu's Model Exchange under fmpy's CVode against its co-simulation interface.

CVode (BDF, the host's integrator, rtol 1e-8 with the FMU's nominals as absolute scales) integrates the
derivatives Model Exchange gives; co-simulation integrates the same model with the component's DOP853
(rtol 1e-9). They are two integrators of one model: each comparison allows both tolerances' global
error, measured on the Fig. 4 case at 5.6e-8 rad in delta (amplitude 0.01 rad) and stated per case.
The event times are checked against the co-simulation run's crossings, found on its 0.1 ms samples.
"""

from __future__ import annotations

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.validation import validate_fmu

RTOL = 1e-8
FREEPLAY = {"K_steer": 800.0, "freeplay": 0.004}


def _me(fmu, start_values=None, stop_time=1.0, output=("delta", "delta_dot", "F_normal", "F_support_y"),
        **kwargs):
    return simulate_fmu(str(fmu), fmi_type="ModelExchange", stop_time=stop_time, output_interval=0.01,
                        relative_tolerance=RTOL, start_values=start_values or {}, output=list(output), **kwargs)


def _cs(fmu, start_values=None, stop_time=1.0, output=("delta", "delta_dot", "F_normal", "F_support_y"),
        interval=0.01, **kwargs):
    return simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=stop_time, output_interval=interval,
                        start_values=start_values or {}, output=list(output), **kwargs)


def test_the_native_fmu_validates_with_both_interfaces(native_fmu):
    assert validate_fmu(str(native_fmu)) == []


CASES = {        # name: (start values, stop time [s])
    "Fig. 4": ({}, 1.0),
    "elastic tyre": ({"tyre": 1, "alpha_sat": 0.2}, 0.5),
    "yawing support": ({"r_support": 0.5}, 0.5),
    "elastic support": ({"rigid_lateral": False}, 0.5),
    "steer friction": ({"M_friction": 2.0}, 0.5),
}
AGREEMENT = 1e-4    # of each signal's peak-to-peak: CVode's rtol 1e-8 with its error growing over the cycles


@pytest.mark.parametrize("case", list(CASES))
def test_model_exchange_under_cvode_agrees_with_co_simulation(native_fmu, case):
    """At every 10 ms output point, delta, its rate, the normal force and the castor's lateral force on the
    support agree within 1e-4 of each one's peak-to-peak (measured on Fig. 4: 3e-6 in delta)."""
    start_values, stop = CASES[case]
    me, cs = _me(native_fmu, start_values, stop, record_events=False), _cs(native_fmu, start_values, stop)
    assert len(me) == len(cs) and np.allclose(me["time"], cs["time"], rtol=0, atol=1e-12)
    for name in ("delta", "delta_dot", "F_normal", "F_support_y"):
        error = np.max(np.abs(me[name] - cs[name])) / np.ptp(cs[name])
        assert error < AGREEMENT, (case, name, error)
    assert np.ptp(cs["delta"]) > 1e-3        # the comparison is of a moving castor


def _crossings(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The zeros of y(t) by linear interpolation between samples of opposite sign."""
    k = np.where(np.sign(y[:-1]) != np.sign(y[1:]))[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def test_freeplay_events_fall_on_the_band_edges_at_the_co_simulation_crossing_times(native_fmu):
    """The steer spring's freeplay band (K_steer 800 N m/rad, freeplay 4 mrad): CVode stops at each edge
    crossing (fmpy records the event), there delta is the edge within 1e-9 rad, and the event times are the
    co-simulation run's crossings (0.1 ms samples, linear interpolation: its error ~1e-8 s) within 1e-6 s
    (CVode's root finding and both integrators' error in delta over delta's rate)."""
    me = _me(native_fmu, FREEPLAY, 0.3, output=("delta",), record_events=True)
    t = me["time"]
    events = np.unique(t[np.where(np.diff(t) == 0)[0]])
    edges = np.abs(np.abs(np.interp(events, t, me["delta"])) - 0.002)
    assert len(events) >= 8 and np.max(edges) < 1e-9, edges
    cs = _cs(native_fmu, FREEPLAY, 0.3, output=("delta",), interval=1e-4)
    crossings = np.sort(np.concatenate([_crossings(cs["time"], cs["delta"] - 0.002),
                                        _crossings(cs["time"], cs["delta"] + 0.002)]))
    assert len(crossings) == len(events), (crossings, events)
    np.testing.assert_allclose(events, crossings, rtol=0, atol=1e-6)


def test_lift_off_is_an_event_where_the_normal_force_crosses_zero(native_fmu):
    """F_load = -262 N leaves about -0.3 to 2 N of normal force, which the shimmy's oscillation takes
    through 0: CVode stops where F_normal = 0 (within 1e-6 N of the ~200 N/s it changes at), at the
    co-simulation run's crossings (0.1 ms samples) within 1e-5 s. (That each transition is logged once is
    tests/test_continuous.py's: fmpy's logger proxy has one slot per process, which other tests' hosts hold.)"""
    start = {"F_load": -262.0}
    me = _me(native_fmu, start, 0.3, output=("F_normal",), record_events=True)
    t = me["time"]
    events = np.unique(t[np.where(np.diff(t) == 0)[0]])
    events = events[events > 0.0]
    assert np.max(np.abs(np.interp(events, t, me["F_normal"]))) < 1e-6
    cs = _cs(native_fmu, start, 0.3, output=("F_normal",), interval=1e-4)
    crossings = _crossings(cs["time"], cs["F_normal"])
    assert len(crossings) >= 4 and len(events) == len(crossings), (events, crossings)
    np.testing.assert_allclose(events, crossings, rtol=0, atol=1e-5)
    assert (me["F_normal"] < 0).any() and (me["F_normal"] > 0).any()
