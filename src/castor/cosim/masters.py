"""A fixed-step co-simulation master for Castor.fmu and Chassis.fmu (fmpy), and its SSP.

The nose gear: Chassis.fmu (lateral mass, spring, damper) carries Castor.fmu
on a rigid lateral support (rigid_lateral = true). Per communication step H:

    chassis -> castor: y -> y_support, vy -> vy_support, ay -> ay_support, v -> v
    castor -> chassis: F_A_y -> F, J_A_y -> J (the impulse of a support-velocity jump)

Jacobi: both FMUs step from the values at t_n. Gauss-Seidel: the castor
steps first (support motion from the chassis state at t_n), then the
chassis steps with the castor's fresh force at t_(n+1). Both are explicit
zero-order-hold couplings with errors of first order in H.
"""

from __future__ import annotations

import math
import pathlib
import zipfile
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from castor.spec.errors import ArgumentError, CastorError

from castor.host.runner import CastorFMU, FmuError, deferred_interrupts, interrupt_pending

__all__ = ["CosimResult", "cosimulate", "write_ssp", "simulate_ssp_consistent", "SSD_CONNECTIONS",
           "cosimulate_vehicle", "VehicleCosimResult", "CouplingError", "loop_gain", "error_table", "MASTERS",
           "ITERATIONS"]

OMS_NAMESPACE = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"

SSD_CONNECTIONS = (("chassis", "y", "castor", "y_support"), ("chassis", "vy", "castor", "vy_support"),
                   ("chassis", "ay", "castor", "ay_support"), ("castor", "F_A_y", "chassis", "F"),
                   ("castor", "J_A_y", "chassis", "J"))
RECORDED = ("delta", "psi", "F_A_y", "F_lat", "J_A_y")


@dataclass
class CosimResult:
    """Time histories of a co-simulation: castor outputs and chassis states."""

    t: np.ndarray
    castor: dict[str, np.ndarray]
    chassis: dict[str, np.ndarray]

    def to_csv(self, path: str | pathlib.Path) -> pathlib.Path:
        """Write the histories as CSV: time, castor.NAME ..., chassis.NAME ... (SI units)."""
        from castor.io.csv_files import write_columns
        names = ["time", *(f"castor.{n}" for n in self.castor), *(f"chassis.{n}" for n in self.chassis)]
        return write_columns(path, names, [self.t, *self.castor.values(), *self.chassis.values()])


def cosimulate(castor_fmu: str | pathlib.Path, chassis_fmu: str | pathlib.Path, step: float,
               stop_time: float = 0.5, scheme: str = "gauss-seidel",
               castor_parameters: dict | None = None, chassis_parameters: dict | None = None) -> CosimResult:
    """Co-simulate the castor on its chassis with a fixed communication step [s]."""
    if scheme not in ("jacobi", "gauss-seidel"):
        raise ValueError(f"scheme {scheme!r} is invalid: allowed 'jacobi' or 'gauss-seidel'")
    n = communication_steps(step, stop_time)
    castor_params = dict(castor_parameters or {}, rigid_lateral=True)
    with CastorFMU(castor_fmu, "castor") as castor, CastorFMU(chassis_fmu, "chassis") as chassis:
        chassis.initialize(dict(chassis_parameters or {}), {"F": 0.0})
        ch = chassis.get(("y", "vy", "ay", "v"))
        castor.initialize(castor_params, {"v": ch["v"], "y_support": ch["y"], "vy_support": ch["vy"],
                                          "ay_support": ch["ay"]})
        ca = castor.get(RECORDED)
        # the chassis starts in equilibrium with the castor's initial force
        chassis.initialize(dict(chassis_parameters or {}), {"F": ca["F_A_y"]})
        ch = chassis.get(("y", "vy", "ay", "v"))
        t = np.linspace(0.0, n * step, n + 1)
        rec_castor = {k: [ca[k]] for k in RECORDED}
        rec_chassis = {k: [ch[k]] for k in ("y", "vy", "ay")}
        for _ in range(n):
            support = {"v": ch["v"], "y_support": ch["y"], "vy_support": ch["vy"], "ay_support": ch["ay"]}
            force, impulse = ca["F_A_y"], ca["J_A_y"]
            castor.step(step, support)
            ca = castor.get(RECORDED)
            if scheme == "jacobi":
                chassis.step(step, {"F": force, "J": impulse})
            else:
                chassis.step(step, {"F": ca["F_A_y"], "J": ca["J_A_y"]})
            ch = chassis.get(("y", "vy", "ay", "v"))
            for k in RECORDED:
                rec_castor[k].append(ca[k])
            for k in ("y", "vy", "ay"):
                rec_chassis[k].append(ch[k])
    return CosimResult(t, {k: np.array(v) for k, v in rec_castor.items()},
                       {k: np.array(v) for k, v in rec_chassis.items()})


def write_ssp(path: str | pathlib.Path, castor_fmu: str | pathlib.Path, chassis_fmu: str | pathlib.Path,
              step_size: float = 1e-3, stop_time: float = 0.5) -> pathlib.Path:
    """An SSP 1.0 archive of the nose gear (SystemStructure.ssd plus both FMUs).

    The system carries OMSimulator's annotation (``org.openmodelica``, a
    fixed-step master with ``step_size`` [s]), which that importer requires,
    and a DefaultExperiment to ``stop_time`` [s]; the SSP standard allows
    tool annotations, and other importers ignore it. ``v`` is left
    unconnected: the castor's start value of v (40 m/s) equals the chassis's
    forward speed.
    """
    def connectors(kind_of: dict[str, str]) -> str:
        return "".join(f'<ssd:Connector name="{n}" kind="{k}"><ssc:Real/></ssd:Connector>'
                       for n, k in kind_of.items())

    castor_conn = {"y_support": "input", "vy_support": "input", "ay_support": "input", "F_A_y": "output",
                   "J_A_y": "output", "delta": "output"}
    chassis_conn = {"F": "input", "J": "input", "y": "output", "vy": "output", "ay": "output"}
    links = "".join(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" '
                    f'endConnector="{d}"/>' for a, b, c, d in SSD_CONNECTIONS)
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           '<ssd:SystemStructureDescription xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
           f'xmlns:oms="{OMS_NAMESPACE}" name="NoseGear" version="1.0">'
           '<ssd:System name="NoseGear"><ssd:Elements>'
           f'<ssd:Component name="castor" source="resources/Castor.fmu" type="application/x-fmu-sharedlibrary">'
           f'<ssd:Connectors>{connectors(castor_conn)}</ssd:Connectors></ssd:Component>'
           f'<ssd:Component name="chassis" source="resources/Chassis.fmu" type="application/x-fmu-sharedlibrary">'
           f'<ssd:Connectors>{connectors(chassis_conn)}</ssd:Connectors></ssd:Component>'
           f'</ssd:Elements><ssd:Connections>{links}</ssd:Connections>'
           '<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations><oms:SimulationInformation>'
           f'<oms:FixedStepMaster description="oms-ma" stepSize="{step_size:.6f}" absoluteTolerance="0.000100" '
           'relativeTolerance="0.000100"/></oms:SimulationInformation></oms:Annotations></ssc:Annotation>'
           '</ssd:Annotations></ssd:System>'
           f'<ssd:DefaultExperiment startTime="0.0" stopTime="{stop_time!r}"/>'
           '</ssd:SystemStructureDescription>')
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(castor_fmu, "resources/Castor.fmu")
        z.write(chassis_fmu, "resources/Chassis.fmu")
    return path


def simulate_ssp_consistent(ssp: str | pathlib.Path, stop_time: float, step_size: float) -> np.ndarray:
    """fmpy.ssp's fixed-step Jacobi run of an SSP, started from consistent connections, its components'
    parameter bindings applied.

    fmpy.ssp starts every connector at 0.0, so at the first step the chassis
    sees no castor force and the castor no support motion. Here the
    components are instantiated and initialized by fmpy.ssp's own functions,
    then the outputs are propagated to the connected inputs until they agree
    (the FMUs apply inputs at once: direct feedthrough), and the run goes on
    as fmpy.ssp's. Returns fmpy.ssp's structured array, rows labelled with
    the start time of their step.
    """
    import shutil
    from fmpy import extract
    from fmpy.ssp import simulation as fs
    from fmpy.ssp.ssd import Parameter, ParameterSet, find_components, find_connectors, get_connections, read_ssd

    ssd = read_ssd(str(ssp))
    fs.add_path(ssd.system)
    components = find_components(ssd.system)
    connectors = find_connectors(ssd.system)
    connections = get_connections(ssd.system)
    unzipdir = extract(str(ssp))
    for connector in connectors:
        connector.value = 0.0
    for component in components:
        # the component's inline parameter bindings (fmpy.ssp reads them, simulate_ssp does not apply them),
        # as the parameter set fmpy.ssp's instantiate_fmu takes: names prefixed with the component's
        bound = ParameterSet(name=component.name)
        for binding in component.parameterBindings:
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    entry = Parameter(name=f"{component.name}.{parameter.name}")
                    entry.type, entry.value = parameter.type, parameter.value
                    bound.parameters.append(entry)
        fs.instantiate_fmu(component, unzipdir, 0.0, stop_time, bound if bound.parameters else None)
    try:
        for _ in range(10):        # Gauss-Seidel passes over the initial connections
            for component in components:
                for connector in component.connectors:
                    if connector.kind == "input":
                        fs.set_value(component, connector.name, connector.value)
                for connector in component.connectors:
                    if connector.kind == "output":
                        connector.value = fs.get_value(component, connector.name)
            changed = 0.0
            for start, end in connections:
                changed = max(changed, abs(end.value - start.value) / (1.0 + abs(start.value)))
                end.value = start.value
            if changed < 1e-14:
                break
        rows, time = [], 0.0
        n = int(round(stop_time / step_size))
        for k in range(n):
            time = k * step_size
            for component in components:
                fs.do_step(component, time, step_size)
            for start, end in connections:
                end.value = start.value
            rows.append((time, *(c.value for c in connectors)))
    finally:
        for component in components:
            fs.free_fmu(component)
        shutil.rmtree(unzipdir, ignore_errors=True)
    dtype = [("time", np.float64)] + [(c.path, np.float64) for c in connectors]
    return np.array(rows, dtype=np.dtype(dtype))


# ------------------------------------------------------------------ a vehicle with castors (issue 20)
MASTERS = ("jacobi", "gauss-seidel", "one-pass", "loop")
ITERATIONS = ("newton", "fixed-point")      # the loop master's iteration on the algebraic loop
LOOP_TOLERANCE = 1e-10          # relative: the loop master's coupling residual at convergence
LOOP_MAX_ITERATIONS = 20        # passes per step, the Jacobian's included
# forward-difference step of the coupling map's Jacobian, relative to 1 + |value|: the map is affine up to
# O(step) (the castors' wrenches are affine in the support's accelerations), and a pass's rounding and
# integrator error (rtol 1e-9 of a 1 m/s velocity change over H) stays 1e-3 of a column
JACOBIAN_STEP = 1e-6
NEWTON_CONTRACTION = 0.1        # a Newton step that shrinks the residual less than this measures J anew
DIVERGING_PASSES = 3            # fixed-point: a residual that grows this many passes in a row diverges
# communication steps of one run: ~1.3 ms each with the loop master (NoseGearStable, Trolley), so about
# two minutes, and the recorded values as Python floats (~30 columns: ~100 MB)
MAX_COSIM_STEPS = 100_000
VEHICLE_RECORDED = ("X", "Y", "psi", "u", "w", "r")


@dataclass
class VehicleCosimResult:
    """A co-simulation of a vehicle and its castors at the communication points."""

    t: np.ndarray
    vehicle: dict[str, np.ndarray]              # VEHICLE_RECORDED and each mount's x_k, y_k
    castors: list[dict[str, np.ndarray]]        # castor.cosim.systems.CASTOR_RECORDED, per castor
    master: str
    step: float
    do_steps: dict[str, int]                    # doStep calls per component
    iterations: np.ndarray                      # passes per communication step (1 for all but the loop master)
    unconverged: int = 0                        # loop master: steps that hit the iteration cap
    loop_gain_at_start: float = math.nan        # loop_gain at t = 0 (measured for every master, uncounted)
    loop_gain: float = math.nan                 # the largest measured (Newton: at each Jacobian it measured)
    iteration: str = ""                         # the loop master's: newton or fixed-point

    @property
    def total_do_steps(self) -> int:
        return int(sum(self.do_steps.values()))

    def to_csv(self, path: str | pathlib.Path) -> pathlib.Path:
        """time, vehicle.NAME ..., castor[_k].NAME ... (SI units)."""
        from castor.io.csv_files import write_columns
        names, columns = ["time"], [self.t]
        for name, values in self.vehicle.items():
            names.append(f"vehicle.{name}")
            columns.append(values)
        prefixes = ["castor"] if len(self.castors) == 1 else [f"castor_{k}" for k in range(1, len(self.castors) + 1)]
        for prefix, rec in zip(prefixes, self.castors):
            for name, values in rec.items():
                names.append(f"{prefix}.{name}")
                columns.append(values)
        return write_columns(path, names, columns)


class _VehicleRun:
    """The FMU instances of an SSP (read by castor.cosim.systems.read_vehicle_ssp) and their wiring."""

    def __init__(self, ssd) -> None:
        from .systems import CASTOR_TO_VEHICLE, VEHICLE_TO_CASTOR
        self.ssd = ssd
        self.system = ssd.system
        self.names = self.system.component_names
        self.fmus: dict[str, CastorFMU] = {}
        try:
            self.fmus["vehicle"] = CastorFMU(ssd.fmus["vehicle"], "vehicle")
            for name in self.names:
                self.fmus[name] = CastorFMU(ssd.fmus[name], name)
        except Exception:
            self.close()
            raise
        self.do_steps = {name: 0 for name in self.fmus}
        mounts = range(1, len(self.names) + 1)
        self.to_castor = [[(out.format(k=k), inp) for out, inp in VEHICLE_TO_CASTOR] for k in mounts]
        self.to_vehicle = [[(out, inp.format(k=k)) for out, inp in CASTOR_TO_VEHICLE] for k in mounts]
        self.vehicle_outputs = sorted({o for links in self.to_castor for o, _ in links}
                                      | set(VEHICLE_RECORDED)
                                      | {f"{c}_{k}" for k in mounts for c in ("x", "y")})
        from .systems import CASTOR_RECORDED
        self.castor_outputs = sorted(set(CASTOR_RECORDED) | {o for o, _ in CASTOR_TO_VEHICLE[:]})

    def close(self) -> None:
        for fmu in self.fmus.values():
            fmu.close()

    @staticmethod
    def _typed(fmu: CastorFMU, values: dict[str, str | float]) -> dict[str, float]:
        out = {}
        for name, value in values.items():
            kind = fmu.variables[name].type
            out[name] = int(float(value)) if kind == "Integer" else float(value)
        return out

    def initialize(self) -> tuple[dict, list[dict]]:
        """Initialize every FMU and make the connections at t = 0 consistent (the algebraic loop
        iterated to 1e-13); the vehicle's and the castors' outputs there."""
        vehicle = self.fmus["vehicle"]
        vehicle.initialize(self._typed(vehicle, self.ssd.parameters["vehicle"]), {})
        V = vehicle.get(self.vehicle_outputs)
        for k, name in enumerate(self.names):
            fmu = self.fmus[name]
            fmu.initialize(self._typed(fmu, self.ssd.parameters[name]), {inp: V[out] for out, inp in self.to_castor[k]})
        C = [self.fmus[n].get(self.castor_outputs) for n in self.names]
        for _ in range(30):
            for k, name in enumerate(self.names):
                self.fmus[name]._set({inp: V[out] for out, inp in self.to_castor[k]})
                C[k] = self.fmus[name].get(self.castor_outputs)
            vehicle._set({inp: C[k][out] for k in range(len(self.names)) for out, inp in self.to_vehicle[k]})
            new = vehicle.get(self.vehicle_outputs)
            change = max(abs(new[n] - V[n]) / (1.0 + abs(V[n])) for n in V)
            V = new
            if change < 1e-13:
                break
        return V, C

    def step(self, name: str, h: float, inputs: dict[str, float] | None = None, counted: bool = True) -> None:
        self.fmus[name].step(h, inputs)
        self.do_steps[name] += counted


def _extrapolate(history: list[np.ndarray]) -> np.ndarray:
    """The next value of a sequence at equal steps: quadratic from the last three, linear from two."""
    if len(history) >= 3:
        return 3.0 * history[-1] - 3.0 * history[-2] + history[-3]
    if len(history) == 2:
        return 2.0 * history[-1] - history[-2]
    return history[-1].copy()


def communication_steps(step: float, stop_time: float) -> int:
    """The number of communication steps of ``step`` [s] in a run of ``stop_time`` [s]; ArgumentError
    unless both are finite and > 0, the step divides the stop time and there are at most
    MAX_COSIM_STEPS."""
    if not (math.isfinite(step) and step > 0):
        raise ArgumentError(f"step = {step!r} is invalid: allowed a finite step > 0 s")
    if not (math.isfinite(stop_time) and stop_time > 0):
        raise ArgumentError(f"stop_time = {stop_time!r} is invalid: allowed a finite time > 0 s")
    ratio = stop_time / step
    if not ratio < MAX_COSIM_STEPS + 0.5:        # an infinite ratio (a subnormal step) included
        raise ArgumentError(f"stop_time = {stop_time:g} s in steps of {step:g} s is {ratio:.3g} communication "
                            f"steps: allowed at most {MAX_COSIM_STEPS:.0e} (about two minutes); a longer step or "
                            "a shorter run")
    n = int(round(ratio))
    if n < 1 or abs(n * step - stop_time) > 1e-9 * stop_time:
        raise ArgumentError(f"step = {step!r} s is invalid for stop_time = {stop_time!r} s: allowed a step that "
                            "divides it")
    return n


def cosimulate_vehicle(ssp: str | pathlib.Path, step: float, stop_time: float | None = None, master: str = "loop",
                       tolerance: float = LOOP_TOLERANCE, max_iterations: int = LOOP_MAX_ITERATIONS,
                       on_step: Callable[[int], None] | None = None, iteration: str = "newton"
                       ) -> VehicleCosimResult:
    """Co-simulate a vehicle and its castors (an SSP of castor.cosim.systems) with a fixed
    communication step [s] (docs/cosimulation.md).

    ``master``: "jacobi" (every FMU steps from the values at t_n, held), "gauss-seidel" (the castors
    first, then the vehicle with their fresh wrenches, held), or "loop": the algebraic loop solved in
    every step. The loop master saves every FMU's state (fmi2GetFMUstate) and iterates the step: the
    castors' inputs start at the vehicle's values at t_n and move linearly to its guessed values at
    t_n+1 (v, vy and the yaw rate; their rates are the inputs ax_support, ay_support, rd_support), the
    vehicle's wrench inputs move linearly from the castors' values at t_n (after their inputs were set)
    to those at t_n+1 (Vehicle.fmu's dFx_k ... inputs); after each pass the vehicle's values at t_n+1
    are the next guess and every FMU is set back (fmi2SetFMUstate), until the guess changes by less
    than ``tolerance`` relative (1 + |value|), or ``max_iterations`` passes (counted in
    ``unconverged``). The first guess extrapolates the last three steps' values (quadratic).

    ``stop_time`` [s] defaults to the SSP's; ``on_step`` is called with the number of communication
    steps done after each (of `communication_steps`). SIGINT is held during the FMI calls and
    raised between steps. ArgumentError (a ValueError) for an invalid argument, found before any FMU
    is instantiated.
    """
    from .systems import read_vehicle_ssp
    if master not in MASTERS:
        raise ArgumentError(f"master {master!r} is invalid: allowed {', '.join(MASTERS)}")
    if iteration not in ITERATIONS:
        raise ArgumentError(f"iteration {iteration!r} is invalid: allowed {', '.join(ITERATIONS)}")
    if not (math.isfinite(step) and step > 0):
        raise ArgumentError(f"step = {step!r} is invalid: allowed a finite step > 0 s")
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ArgumentError(f"tolerance = {tolerance!r} is invalid: allowed > 0")
    if int(max_iterations) != max_iterations or max_iterations < 1:
        raise ArgumentError(f"max_iterations = {max_iterations!r} is invalid: allowed a whole number >= 1")
    ssd = read_vehicle_ssp(ssp)
    run = None
    try:
        n = communication_steps(step, ssd.system.stop_time if stop_time is None else stop_time)
        run = _VehicleRun(ssd)
        # SIGINT held during the FMI calls (inside a pythonfmu slave it becomes fmi2Fatal), raised between steps
        with deferred_interrupts():
            return _run_vehicle(run, step, n, master, tolerance, int(max_iterations), on_step, iteration)
    finally:
        if run is not None:
            run.close()
        ssd.close()


class CouplingError(CastorError, RuntimeError):
    """A master could not couple the FMUs. The message names the master, the time, the cause (the FMU's
    refusal or the iteration's divergence) and the measured loop gain (`loop_gain`).

    Attributes: master, t [s] (the start of the failing step), loop_gain (nan when unmeasured).
    """

    def __init__(self, master: str, t: float, cause: str, gain: float, where: str) -> None:
        self.master, self.t, self.loop_gain = master, t, gain
        if not math.isfinite(gain):
            verdict = "the loop gain could not be measured"
        elif gain >= 1.0:
            verdict = (f"the loop gain (the spectral radius of the coupling map's Jacobian, {where}) is {gain:.3g} "
                       ">= 1: fixed-point iteration and explicit coupling amplify the loop's error; the loop "
                       "master with iteration 'newton' solves such a loop")
        else:
            verdict = (f"the loop gain (the spectral radius of the coupling map's Jacobian, {where}) is {gain:.3g} "
                       "< 1: the coupling is not the cause")
        super().__init__(f"the {master} master failed at t = {t:.6g} s: {cause}; {verdict}")


def loop_gain(jacobian: np.ndarray) -> float:
    """The loop gain: the spectral radius of the Jacobian of the coupling map (the vehicle's values at
    t_n+1 that a pass gives, against the guessed ones it started from). Fixed-point iteration converges
    when it is below 1, and its error shrinks by this factor per pass."""
    return float(np.max(np.abs(np.linalg.eigvals(jacobian))))


def _run_vehicle(run: _VehicleRun, h: float, n: int, master: str, tolerance: float, max_iterations: int,
                 on_step: Callable[[int], None] | None = None, iteration: str = "newton") -> VehicleCosimResult:
    V, C = run.initialize()
    names, vehicle = run.names, run.fmus["vehicle"]
    n_c = len(names)
    v_rec = {k: [V[k]] for k in (*VEHICLE_RECORDED, *(f"{c}_{j}" for j in range(1, n_c + 1) for c in ("x", "y")))}
    from .systems import CASTOR_RECORDED
    c_rec = [{k: [C[j][k]] for k in CASTOR_RECORDED} for j in range(n_c)]
    iterations, unconverged = [], 0
    signals = [(f"v_{k}", f"vy_{k}") for k in range(1, n_c + 1)]
    history: list[np.ndarray] = []
    label = f"loop ({iteration})" if master == "loop" else master

    def ends(values: dict) -> np.ndarray:      # the values the loop iterates on: v_k, vy_k, r
        return np.array([values[a] for pair in signals for a in pair] + [values["r"]])

    def wrench_inputs(Cs: list[dict]) -> dict[str, float]:
        return {inp: Cs[j][out] for j in range(n_c) for out, inp in run.to_vehicle[j]}

    class Step:
        """One communication step from saved FMU states: a pass takes a guess of the vehicle's values at
        t_n+1 (``ends``) and returns the values the vehicle reaches with the castors' inputs moving
        linearly to it (docs/cosimulation.md, section 4); every pass after the first starts from the
        saved states (fmi2SetFMUstate)."""

        def __init__(self) -> None:
            self.saved = {name: fmu.get_state() for name, fmu in run.fmus.items()}
            self.t0 = vehicle.time
            self.passes = 0         # counted passes
            self.used = False

        def __call__(self, guess: np.ndarray, counted: bool = True) -> np.ndarray:
            if self.used:
                self.restore()
            self.used = True
            self.passes += counted
            rd = (guess[-1] - V["r"]) / h
            starts, finals = [], []
            for j, name in enumerate(names):
                v0, vy0 = V[signals[j][0]], V[signals[j][1]]
                v1, vy1 = guess[2 * j], guess[2 * j + 1]
                inputs = {inp: V[out] for out, inp in run.to_castor[j]}
                inputs.update(rd_support=rd, ax_support=(v1 - v0) / h - V["r"] * vy0,
                              ay_support=(vy1 - vy0) / h + V["r"] * v0)
                fmu = run.fmus[name]
                fmu.set(inputs)
                starts.append(fmu.get(run.castor_outputs))     # the wrench at t_n with these inputs
                run.step(name, h, counted=counted)
                finals.append(fmu.get(run.castor_outputs))
            forces = wrench_inputs(starts)
            ends_f = wrench_inputs(finals)
            forces.update({f"d{k}": (ends_f[k] - forces[k]) / h for k in list(forces)})
            run.step("vehicle", h, forces, counted=counted)
            return ends(vehicle.get(run.vehicle_outputs))

        def jacobian(self, x: np.ndarray, fx: np.ndarray, counted: bool = True) -> np.ndarray:
            """dF/dx by forward differences (a pass per column)."""
            J = np.empty((len(x), len(x)))
            for j in range(len(x)):
                e = JACOBIAN_STEP * (1.0 + abs(x[j]))
                xp = x.copy()
                xp[j] += e
                J[:, j] = (self(xp, counted) - fx) / e
            return J

        def gain_here(self, x: np.ndarray) -> float:
            """The loop gain measured at this step's start (uncounted passes; nan when a pass fails)."""
            try:
                return loop_gain(self.jacobian(x, self(x, False), False))
            except FmuError:
                return math.nan

        def restore(self) -> None:
            for name, fmu in run.fmus.items():
                fmu.set_state(self.saved[name], self.t0)

        def free(self) -> None:
            for name in self.saved:
                run.fmus[name].free_state(self.saved[name])

    def residual(x: np.ndarray, fx: np.ndarray) -> float:
        return float(np.max(np.abs(fx - x) / (1.0 + np.abs(fx))))

    # the loop gain at t = 0, measured for every master (passes not counted as its doSteps)
    first = Step()
    gain0 = first.gain_here(ends(V))
    first.restore()
    first.free()
    measured_gain = gain0
    B: np.ndarray | None = None      # Newton: J - I, kept across steps (Broyden updates), None: to measure

    for done in range(1, n + 1):
        t_n = vehicle.time
        if master in ("jacobi", "gauss-seidel"):
            try:
                if master == "jacobi":
                    forces = wrench_inputs(C)
                    for j, name in enumerate(names):
                        run.step(name, h, {inp: V[out] for out, inp in run.to_castor[j]})
                    run.step("vehicle", h, forces)
                else:
                    for j, name in enumerate(names):
                        run.step(name, h, {inp: V[out] for out, inp in run.to_castor[j]})
                    C = [run.fmus[nm].get(run.castor_outputs) for nm in names]
                    run.step("vehicle", h, wrench_inputs(C))
            except FmuError as exc:
                raise CouplingError(master, t_n, str(exc), gain0, "measured at t = 0") from None
            iterations.append(1)
        else:
            start = ends(V)
            history.append(start)
            guess = _extrapolate(history[-3:]) if len(history) >= 2 else start.copy()
            step = Step()
            try:
                x = guess
                fx = step(x)
                if master == "one-pass":
                    pass
                elif iteration == "fixed-point":
                    previous = math.inf
                    growing = 0
                    while True:
                        res = residual(x, fx)
                        if res <= tolerance:
                            break
                        growing = growing + 1 if res > previous else 0
                        if growing >= DIVERGING_PASSES:
                            gain = step.gain_here(start)
                            raise CouplingError(label, t_n, f"the fixed-point iteration diverges (the coupling "
                                                f"residual grew {growing} passes in a row, to {res:.3g})", gain,
                                                f"measured at t = {t_n:.6g} s")
                        if step.passes >= max_iterations:
                            unconverged += 1
                            break
                        previous = res
                        x, fx = fx, step(fx)
                else:
                    r = fx - x
                    while residual(x, fx) > tolerance:
                        if B is None:
                            if step.passes + len(x) >= max_iterations:
                                unconverged += 1
                                break
                            J = step.jacobian(x, fx)
                            measured_gain = max(measured_gain, loop_gain(J)) if math.isfinite(measured_gain) \
                                else loop_gain(J)
                            B = J - np.eye(len(x))
                        if step.passes >= max_iterations:
                            unconverged += 1
                            break
                        dx = np.linalg.solve(B, -r)
                        x1 = x + dx
                        f1 = step(x1)
                        r1 = f1 - x1
                        if np.max(np.abs(r1)) > NEWTON_CONTRACTION * np.max(np.abs(r)):
                            B = None        # a poor step: the Jacobian is measured anew
                        else:               # Broyden's update: B dx = r1 - r
                            B = B + np.outer(r1 - r - B @ dx, dx) / float(dx @ dx)
                        x, fx, r = x1, f1, r1
            except FmuError as exc:
                cause = str(exc)
                step.restore()
                gain = step.gain_here(start)
                raise CouplingError(label, t_n, cause, gain, f"measured at t = {t_n:.6g} s") from None
            finally:
                iterations.append(step.passes)
                step.free()
        V = vehicle.get(run.vehicle_outputs)
        C = [run.fmus[nm].get(run.castor_outputs) for nm in names]
        for k in v_rec:
            v_rec[k].append(V[k])
        for j in range(n_c):
            for k in CASTOR_RECORDED:
                c_rec[j][k].append(C[j][k])
        if on_step is not None:
            on_step(done)
        interrupt_pending()
    t = np.linspace(0.0, n * h, n + 1)
    return VehicleCosimResult(t, {k: np.array(v) for k, v in v_rec.items()},
                              [{k: np.array(v) for k, v in rec.items()} for rec in c_rec], master, h,
                              dict(run.do_steps), np.array(iterations), unconverged, gain0, measured_gain,
                              iteration if master == "loop" else "")


@dataclass
class ErrorRow:
    """One master at one communication step against the monolithic reference."""

    master: str
    step: float
    delta_error: float          # max |delta - delta_ref| over the run, relative to max |delta_ref|
    heading_error: float        # max |psi - psi_ref| of the vehicle [rad]
    do_steps: int               # doStep calls of all FMUs
    iterations: float           # mean passes per communication step


@dataclass
class ErrorTable:
    """The co-simulation errors of each master at each step, their observed orders, and the reference."""

    system: str
    rows: list[ErrorRow]
    reference_rhs: int
    delta_max: float            # max |delta_ref| [rad]
    loop_gain: float = math.nan     # at t = 0 (VehicleCosimResult.loop_gain_at_start)

    def errors(self, master: str) -> list[float]:
        return [r.delta_error for r in self.rows if r.master == master]

    def steps(self, master: str) -> list[float]:
        return [r.step for r in self.rows if r.master == master]

    def orders(self, master: str) -> list[float]:
        """log2 of the error ratio between consecutive steps (halved each time)."""
        e, h = self.errors(master), self.steps(master)
        return [math.log(a / b) / math.log(h1 / h2) for a, b, h1, h2 in zip(e, e[1:], h, h[1:])]

    def row(self, master: str, step: float) -> ErrorRow:
        return next(r for r in self.rows if r.master == master and abs(r.step - step) <= 1e-12)

    def markdown(self) -> str:
        """The table: one line per master and step, with the observed order from the previous step."""
        lines = ["| master | H [ms] | max abs delta error / max abs delta | max heading error [rad] | observed order "
                 "| doStep calls | passes per step |", "|---|---|---|---|---|---|---|"]
        for master in dict.fromkeys(r.master for r in self.rows):
            orders = [None, *self.orders(master)]
            for r, order in zip([r for r in self.rows if r.master == master], orders):
                lines.append(f"| {master} | {r.step * 1e3:g} | {r.delta_error:.3g} | {r.heading_error:.3g} | "
                             f"{'' if order is None else f'{order:.2f}'} | {r.do_steps} | {r.iterations:.2f} |")
        return "\n".join(lines)


def error_table(ssp: str | pathlib.Path, steps: tuple[float, ...] = (4e-3, 2e-3, 1e-3, 5e-4),
                masters: tuple[str, ...] = MASTERS, stop_time: float | None = None,
                reference_rtol: float = 1e-11) -> ErrorTable:
    """Every master at every step against the monolithic reference (castor.cosim.systems.monolithic)
    of the SSP's system, compared at the communication points of each step; the reference is sampled at
    the finest step, of which the others must be whole multiples."""
    from .systems import monolithic, read_vehicle_ssp
    ssd = read_vehicle_ssp(ssp)
    system = ssd.system
    ssd.close()
    stop = system.stop_time if stop_time is None else stop_time
    fine = min(steps)
    ratios = [h / fine for h in steps]
    if any(abs(q - round(q)) > 1e-9 for q in ratios):
        raise ValueError(f"steps {steps} are invalid: allowed whole multiples of the finest ({fine:g} s)")
    n = int(round(stop / fine))
    times = np.linspace(0.0, n * fine, n + 1)
    ref = monolithic(system, times, rtol=reference_rtol)
    delta_max = max(float(np.abs(c["delta"]).max()) for c in ref.castors)
    rows, gain = [], math.nan
    for master in masters:
        for h, q in zip(steps, ratios):
            r = cosimulate_vehicle(ssp, h, stop, master)
            gain = r.loop_gain_at_start
            k = int(round(q))
            d = max(float(np.abs(c["delta"] - rc["delta"][::k]).max()) for c, rc in zip(r.castors, ref.castors))
            p = float(np.abs(r.vehicle["psi"] - ref.vehicle["psi"][::k]).max())
            rows.append(ErrorRow(master, h, d / delta_max, p, r.total_do_steps, float(r.iterations.mean())))
    return ErrorTable(system.name, rows, ref.n_rhs, delta_max, gain)
