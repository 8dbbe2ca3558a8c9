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

import pathlib
import zipfile
from dataclasses import dataclass

import numpy as np

from .runner import CastorFMU

__all__ = ["CosimResult", "cosimulate", "write_ssp", "simulate_ssp_consistent", "SSD_CONNECTIONS"]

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
        from castor.csv_files import write_columns
        names = ["time", *(f"castor.{n}" for n in self.castor), *(f"chassis.{n}" for n in self.chassis)]
        return write_columns(path, names, [self.t, *self.castor.values(), *self.chassis.values()])


def cosimulate(castor_fmu: str | pathlib.Path, chassis_fmu: str | pathlib.Path, step: float,
               stop_time: float = 0.5, scheme: str = "gauss-seidel",
               castor_parameters: dict | None = None, chassis_parameters: dict | None = None) -> CosimResult:
    """Co-simulate the castor on its chassis with a fixed communication step [s]."""
    if scheme not in ("jacobi", "gauss-seidel"):
        raise ValueError(f"scheme {scheme!r} is invalid: allowed 'jacobi' or 'gauss-seidel'")
    n = int(round(stop_time / step))
    if n < 1 or abs(n * step - stop_time) > 1e-9 * stop_time:
        raise ValueError(f"step {step} does not divide stop_time {stop_time}")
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
    """fmpy.ssp's fixed-step Jacobi run of an SSP, started from consistent connections.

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
    from fmpy.ssp.ssd import find_components, find_connectors, get_connections, read_ssd

    ssd = read_ssd(str(ssp))
    fs.add_path(ssd.system)
    components = find_components(ssd.system)
    connectors = find_connectors(ssd.system)
    connections = get_connections(ssd.system)
    unzipdir = extract(str(ssp))
    for connector in connectors:
        connector.value = 0.0
    for component in components:
        fs.instantiate_fmu(component, unzipdir, 0.0, stop_time, None)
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
