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

__all__ = ["CosimResult", "cosimulate", "write_ssp", "SSD_CONNECTIONS"]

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


def write_ssp(path: str | pathlib.Path, castor_fmu: str | pathlib.Path, chassis_fmu: str | pathlib.Path) -> pathlib.Path:
    """An SSP 1.0 archive of the nose gear (SystemStructure.ssd plus both FMUs).

    ``v`` is left unconnected: fmpy.ssp starts every connector at 0.0, which
    would stop the castor for the first step; the castor's start value of
    v (40 m/s) equals the chassis's forward speed.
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
           'xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" name="NoseGear" version="1.0">'
           '<ssd:System name="NoseGear"><ssd:Elements>'
           f'<ssd:Component name="castor" source="resources/Castor.fmu" type="application/x-fmu-sharedlibrary">'
           f'<ssd:Connectors>{connectors(castor_conn)}</ssd:Connectors></ssd:Component>'
           f'<ssd:Component name="chassis" source="resources/Chassis.fmu" type="application/x-fmu-sharedlibrary">'
           f'<ssd:Connectors>{connectors(chassis_conn)}</ssd:Connectors></ssd:Component>'
           f'</ssd:Elements><ssd:Connections>{links}</ssd:Connections></ssd:System>'
           '</ssd:SystemStructureDescription>')
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(castor_fmu, "resources/Castor.fmu")
        z.write(chassis_fmu, "resources/Chassis.fmu")
    return path
