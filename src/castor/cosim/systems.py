"""A vehicle that carries castors, as an SSP and as one ODE (docs/cosimulation.md).

`VehicleSystem` describes one system: Vehicle.fmu's parameters and, per mount, Castor.fmu's.
`write_vehicle_ssp` writes it as an SSP 1.0 archive (the FMUs, their connections, the
parameter bindings inline, OMSimulator's fixed-step annotation and a DefaultExperiment);
`read_vehicle_ssp` reads such an archive back. `monolithic` integrates the same
vehicle and castors together as one ODE, the reference every co-simulation is measured against:
the vehicle's equations (castor.vehicle) and each castor's compiled dynamics (CKernel.rhs), one
DOP853 at a tight tolerance. The castors' wrenches are affine in the vehicle's accelerations (the
support's accelerations enter the constraint equations linearly), so the algebraic loop that the
masters iterate on is solved exactly at each evaluation: the castors' outputs at zero and at unit
accelerations give the affine map, and a 3 x 3 solve the accelerations.

Connections, per castor k on mount k:

    vehicle psi, r, rd        -> castor psi_support, r_support, rd_support
    vehicle v_k, vy_k         -> castor v, vy_support
    vehicle ax_k, ay_k        -> castor ax_support, ay_support
    vehicle y_k, F_load_k     -> castor y_support, F_load
    castor F_support_x, F_support_y, M_support_z -> vehicle Fx_k, Fy_k, Mz_k
"""

from __future__ import annotations

import math
import pathlib
import re
import shutil
import tempfile
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any
from xml.sax.saxutils import quoteattr

import numpy as np

from castor import vehicle as veh
from castor.io.csv_files import replaced_atomically
from castor.spec.errors import ArgumentError, IntegrationError
from castor.spec.schema import MAX_ANGLE
from castor.spec.variables import PARAMETERS as CASTOR_PARAMETERS
from castor.spec.variables import by_name, typed_value

__all__ = ["VehicleSystem", "NOSE_GEAR_STABLE", "NOSE_GEAR_SHIMMY", "TROLLEY", "SYSTEMS", "connections",
           "write_vehicle_ssp", "read_vehicle_ssp", "monolithic", "MonolithicResult", "CASTOR_TO_VEHICLE",
           "VEHICLE_TO_CASTOR", "SsdSystem", "ssp_times", "SSP_STOP_TIME"]

OMS_NAMESPACE = "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
SSC = "http://ssp-standard.org/SSP1/SystemStructureCommon"
SSD = "http://ssp-standard.org/SSP1/SystemStructureDescription"
SSV = "http://ssp-standard.org/SSP1/SystemStructureParameterValues"
SSP_STOP_TIME = 1.0         # s: the stop time of an SSP without a DefaultExperiment's

# (vehicle output, castor input); "{k}" is the mount
VEHICLE_TO_CASTOR = (("psi", "psi_support"), ("r", "r_support"), ("rd", "rd_support"), ("v_{k}", "v"),
                     ("vy_{k}", "vy_support"), ("ax_{k}", "ax_support"), ("ay_{k}", "ay_support"),
                     ("y_{k}", "y_support"), ("F_load_{k}", "F_load"))
CASTOR_TO_VEHICLE = (("F_support_x", "Fx_{k}"), ("F_support_y", "Fy_{k}"), ("M_support_z", "Mz_{k}"))
CASTOR_RECORDED = ("delta", "delta_dot", "psi", "x_P", "y_P", "x", "y", "F_support_x", "F_support_y", "M_support_z")


@dataclass(frozen=True)
class VehicleSystem:
    """A vehicle and its castors: the parameters each FMU is given (the others keep their defaults)."""

    name: str
    vehicle: Mapping[str, float] = field(default_factory=dict)        # Vehicle.fmu parameters
    castors: tuple[Mapping[str, float], ...] = ({},)                  # Castor.fmu parameters, one per mount
    stop_time: float = 8.0
    step_size: float = 1e-3                 # s: the SSP's fixed communication step (OMSimulator's annotation)
    description: str = ""

    def __post_init__(self) -> None:
        if len(self.castors) not in (1, 2):
            raise ValueError(f"castors: {len(self.castors)} is invalid: allowed 1 or 2")
        if not (math.isfinite(self.stop_time) and self.stop_time > 0):
            raise ValueError(f"stop_time = {self.stop_time!r} is invalid: allowed a finite time > 0 s")
        if not (math.isfinite(self.step_size) and 0 < self.step_size <= self.stop_time):
            raise ValueError(f"step_size = {self.step_size!r} is invalid: allowed 0 < step_size <= stop_time")
        self.vehicle_parameters()           # ValueError naming a bad vehicle parameter
        names = {v.name for v in CASTOR_PARAMETERS}
        for k, castor in enumerate(self.castors, start=1):
            for name in castor:
                if name not in names:
                    raise ValueError(f"castor {k}: unknown parameter '{name}': allowed {', '.join(sorted(names))}")

    @property
    def component_names(self) -> tuple[str, ...]:
        """The castors' component names in the SSP ("castor", or "castor_1", "castor_2")."""
        return ("castor",) if len(self.castors) == 1 else tuple(f"castor_{k}" for k in range(1, len(self.castors) + 1))

    def vehicle_parameters(self) -> veh.VehicleParameters:
        values = dict(self.vehicle)
        values.setdefault("n_castors", len(self.castors))
        known = {f.name for f in veh.VehicleParameters.__dataclass_fields__.values()}
        for name in values:
            if name not in known:
                raise ValueError(f"vehicle: unknown parameter '{name}': allowed {', '.join(sorted(known))}")
        typed: dict[str, Any] = {k: (int(v) if k == "n_castors" else float(v)) for k, v in values.items()}
        return veh.VehicleParameters(**typed)

    def castor_parameters(self, k: int):
        """castor.Parameters of mount k (1 or 2)."""
        from castor.spec.parameters import Parameters
        values: dict[str, Any] = {name: typed_value(by_name(name), value)
                                  for name, value in self.castors[k - 1].items()}
        return Parameters(**values)


# Table 1's castor as an aircraft's nose wheel (sigma 30 N m s/rad, rake 0) under a 5000 kg aircraft: the
# straight-running castor is stable below 5.82 m/s at its load (5450 N), and shimmies above. The S-turn:
# a yaw moment of differential braking, left then right (about 0.2 rad/s of yaw rate at its peaks).
_AIRCRAFT = dict(m_vehicle=5000.0, I_vehicle=2.0e4, x_main=-0.5, C_main=2.0e5, x_mount_1=4.0, y_mount_1=0.0,
                 k_speed=5.0e3, t_turn=0.5, T_turn=6.0)
# The nose wheel starts with a small steer rate (0.2 rad/s, a bump): it dies out at 4 m/s and grows at 6.5 m/s.
NOSE_GEAR_STABLE = VehicleSystem(
    "NoseGearStable", dict(_AIRCRAFT, v_0=4.0, M_turn=1.2e4), ({"delta_dot_0": 0.2},), stop_time=7.0,
    description="aircraft taxiing through an S-turn at 4 m/s: the castoring nose wheel is stable")
NOSE_GEAR_SHIMMY = VehicleSystem(
    "NoseGearShimmy", dict(_AIRCRAFT, v_0=6.5, M_turn=1.2e4), ({"delta_dot_0": 0.2},), stop_time=7.0,
    description="the same S-turn at 6.5 m/s: the nose wheel shimmies (growth 0.34 1/s)")
# A hospital trolley: two fixed rear wheels, two small castors at the front corners.
_SMALL_CASTOR = dict(m_arm=0.5, m_wheel=0.4, I_arm_x=2e-3, I_arm_y=2e-3, I_arm_z=1e-3, I_wheel_x=3e-4,
                     I_wheel_y=5e-4, I_wheel_z=3e-4, R_wheel=0.05, trail=0.04, h_arm=0.12, x_G0=-0.01, z_G0=-0.07,
                     K_camber=2000.0, sigma=0.3, delta_dot_0=0.0)
TROLLEY = VehicleSystem(
    "Trolley", dict(m_vehicle=150.0, I_vehicle=40.0, x_main=-0.5, C_main=3000.0, n_castors=2, x_mount_1=0.5,
                    y_mount_1=0.3, x_mount_2=0.5, y_mount_2=-0.3, v_0=1.5, k_speed=300.0, M_turn=60.0, t_turn=0.3,
                    T_turn=3.0), (_SMALL_CASTOR, _SMALL_CASTOR), stop_time=4.0, step_size=5e-4,
    description="a hospital trolley pushed through an S-turn at 1.5 m/s on two castors")
SYSTEMS = {s.name: s for s in (NOSE_GEAR_STABLE, NOSE_GEAR_SHIMMY, TROLLEY)}


def connections(system: VehicleSystem) -> list[tuple[str, str, str, str]]:
    """(start element, start connector, end element, end connector) of every connection."""
    links = []
    for k, name in enumerate(system.component_names, start=1):
        links += [("vehicle", out.format(k=k), name, inp) for out, inp in VEHICLE_TO_CASTOR]
        links += [(name, out, "vehicle", inp.format(k=k)) for out, inp in CASTOR_TO_VEHICLE]
    return links


def _ssv_value(value: float) -> str:
    if isinstance(value, bool):
        return f'<ssv:Boolean value="{str(value).lower()}"/>'
    if isinstance(value, int):
        return f'<ssv:Integer value="{value}"/>'
    return f'<ssv:Real value="{float(value)!r}"/>'


def _bindings(name: str, values: Mapping[str, float]) -> str:
    if not values:
        return ""
    params = "".join(f'<ssv:Parameter name={quoteattr(k)}>{_ssv_value(v)}</ssv:Parameter>' for k, v in values.items())
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name={quoteattr(name)}><ssv:Parameters>{params}</ssv:Parameters>'
            '</ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>')


def write_vehicle_ssp(path: str | pathlib.Path, system: VehicleSystem, castor_fmu: str | pathlib.Path,
                      vehicle_fmu: str | pathlib.Path) -> pathlib.Path:
    """The SSP 1.0 archive of ``system``: SystemStructure.ssd with the two FMUs under resources/ by their
    file names (Castor.fmu and Vehicle.fmu, or the self-contained CastorNative.fmu and VehicleNative.fmu:
    the same variables, so either pair makes the same system).

    Parameters are bound inline (ssv), Booleans excepted (fmpy.ssp sets any Boolean binding true: the
    systems here use the castor's default rigid_lateral = true). The system carries OMSimulator's
    fixed-step annotation with the system's step size and a DefaultExperiment to its stop time.
    """
    def connectors(kinds: dict[str, str]) -> str:
        return "".join(f'<ssd:Connector name="{n}" kind="{k}"><ssc:Real/></ssd:Connector>' for n, k in kinds.items())

    for name, values in (("vehicle", system.vehicle), *zip(system.component_names, system.castors)):
        for key, value in values.items():
            if isinstance(value, bool):
                raise ValueError(f"{name}: Boolean parameter '{key}' cannot be bound (fmpy.ssp sets every Boolean "
                                 "binding true): allowed Real and Integer parameters")
    castor_name, vehicle_name = pathlib.Path(castor_fmu).name, pathlib.Path(vehicle_fmu).name
    if castor_name == vehicle_name:
        raise ValueError(f"the castor's and the vehicle's FMU are both named {castor_name!r}: allowed two file names "
                         "(the SSP holds both under resources/)")
    links = connections(system)
    vehicle_kinds: dict[str, str] = {}
    castor_kinds: dict[str, dict[str, str]] = {n: {} for n in system.component_names}
    for a, b, c, d in links:
        for element, connector, kind in ((a, b, "output"), (c, d, "input")):
            (vehicle_kinds if element == "vehicle" else castor_kinds[element])[connector] = kind
    for extra in ("X", "Y", "u", "w"):
        vehicle_kinds[extra] = "output"
    for kinds in castor_kinds.values():
        kinds.update({"delta": "output", "x_P": "output", "y_P": "output"})
    vehicle_values = dict(system.vehicle)
    vehicle_values.setdefault("n_castors", len(system.castors))
    elements = (f'<ssd:Component name="vehicle" source={quoteattr("resources/" + vehicle_name)} '
                'type="application/x-fmu-sharedlibrary">'
                f'<ssd:Connectors>{connectors(vehicle_kinds)}</ssd:Connectors>'
                f'{_bindings("vehicle", vehicle_values)}</ssd:Component>')
    for name, values in zip(system.component_names, system.castors):
        elements += (f'<ssd:Component name="{name}" source={quoteattr("resources/" + castor_name)} '
                     f'type="application/x-fmu-sharedlibrary"><ssd:Connectors>{connectors(castor_kinds[name])}'
                     f'</ssd:Connectors>{_bindings(name, values)}</ssd:Component>')
    wires = "".join(f'<ssd:Connection startElement="{a}" startConnector="{b}" endElement="{c}" endConnector="{d}"/>'
                    for a, b, c, d in links)
    description = f' description={quoteattr(system.description)}' if system.description else ""
    ssd = ('<?xml version="1.0" encoding="UTF-8"?>'
           f'<ssd:SystemStructureDescription xmlns:ssc="{SSC}" xmlns:ssd="{SSD}" xmlns:ssv="{SSV}" '
           f'xmlns:oms="{OMS_NAMESPACE}" name="{system.name}" version="1.0">'
           f'<ssd:System name="{system.name}"{description}><ssd:Elements>{elements}</ssd:Elements>'
           f'<ssd:Connections>{wires}</ssd:Connections>'
           '<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations><oms:SimulationInformation>'
           f'<oms:FixedStepMaster description="oms-ma" stepSize="{system.step_size:.6f}" '
           'absoluteTolerance="0.000100" relativeTolerance="0.000100"/></oms:SimulationInformation>'
           '</oms:Annotations></ssc:Annotation></ssd:Annotations></ssd:System>'
           f'<ssd:DefaultExperiment startTime="0.0" stopTime="{system.stop_time!r}"/>'
           '</ssd:SystemStructureDescription>')
    path = pathlib.Path(path)
    # whole or not at all: a temporary name, renamed when complete
    with replaced_atomically(path, "wb") as f, zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ssd)
        z.write(castor_fmu, f"resources/{castor_name}")
        z.write(vehicle_fmu, f"resources/{vehicle_name}")
    return path


@dataclass
class SsdSystem:
    """An SSP read back: its components (name -> FMU path in ``folder``, and parameter values), the
    connections, its step size and stop time; ``system`` is the VehicleSystem it describes."""

    folder: pathlib.Path
    fmus: dict[str, pathlib.Path]
    parameters: dict[str, dict[str, str]]
    links: list[tuple[str, str, str, str]]
    step_size: float | None
    stop_time: float | None
    system: VehicleSystem

    def close(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


def ssp_times(path: str | pathlib.Path) -> tuple[float | None, float | None]:
    """(step size, stop time) [s] of an SSP: OMSimulator's fixed-step annotation and the
    DefaultExperiment's stop time, None where it has none; read from SystemStructure.ssd without
    extracting the archive. FileNotFoundError (no such file) or ArgumentError (no SSP archive)."""
    path = pathlib.Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"SSP not found: {path}")
    try:
        with zipfile.ZipFile(path) as z:
            text = z.read("SystemStructure.ssd").decode("utf-8", "replace")
    except (zipfile.BadZipFile, OSError):
        raise ArgumentError(f"{path} is not an SSP: not a zip archive") from None
    except KeyError:
        raise ArgumentError(f"{path} is not an SSP: the archive has no SystemStructure.ssd") from None
    # fmpy.ssp reads neither OMSimulator's annotation nor the DefaultExperiment's times: the SSD's text
    def number(pattern: str, name: str) -> float | None:
        m = re.search(pattern, text)
        if m is None:
            return None
        try:
            value = float(m.group(1))
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ArgumentError(f"{path}: its {name} {m.group(1)!r} is invalid: allowed a finite time > 0 s")
        return value

    step = number(r'<oms:FixedStepMaster[^>]*\bstepSize="([^"]+)"', "stepSize")
    stop = number(r'<ssd:DefaultExperiment[^>]*\bstopTime="([^"]+)"', "stopTime")
    return step, stop


def read_vehicle_ssp(path: str | pathlib.Path) -> SsdSystem:
    """Read an SSP of a vehicle and its castors (fmpy.ssp's reader, schema-validated): extracted to a
    temporary folder (`SsdSystem.close` removes it). FileNotFoundError when there is no such
    file, ArgumentError (a ValueError) when it is no such system. Without a stop time, the system's
    is SSP_STOP_TIME."""
    from castor.host.runner import deferred_interrupts
    path = pathlib.Path(path)
    step, stop = ssp_times(path)
    # SIGINT held: a KeyboardInterrupt raised early in the first import of lxml (fmpy.ssp's parser) is lost
    with deferred_interrupts():
        from fmpy.ssp.ssd import read_ssd
        ssd = read_ssd(str(path))
    folder = pathlib.Path(tempfile.mkdtemp(prefix="castor_ssp_"))
    with zipfile.ZipFile(path) as z:
        z.extractall(folder)
    fmus, parameters = {}, {}
    for element in ssd.system.elements:
        fmus[element.name] = folder / element.source
        values = {}
        for binding in element.parameterBindings:
            for parameter_set in binding.parameterValues:
                for parameter in parameter_set.parameters:
                    values[parameter.name] = parameter.value
        parameters[element.name] = values
    links = [(c.startElement, c.startConnector, c.endElement, c.endConnector) for c in ssd.system.connections]
    if "vehicle" not in fmus:
        shutil.rmtree(folder, ignore_errors=True)
        raise ArgumentError(f"{path}: no component 'vehicle': castor cosim runs a Vehicle.fmu with its castors "
                         "(castor.cosim.systems.write_vehicle_ssp)")
    castors = sorted((n for n in fmus if n != "vehicle"), key=lambda n: n)
    vehicle_values = {k: (int(float(v)) if k == "n_castors" else float(v)) for k, v in parameters["vehicle"].items()}
    castor_values = tuple({k: typed_value(by_name(k), v) for k, v in parameters[n].items()} for n in castors)
    system = VehicleSystem(ssd.system.name or path.stem, vehicle_values, castor_values, stop or SSP_STOP_TIME,
                           step or 1e-3)
    if tuple(castors) != system.component_names or sorted(links) != sorted(connections(system)):
        shutil.rmtree(folder, ignore_errors=True)
        raise ArgumentError(f"{path}: its components or connections are not those of a vehicle with castors "
                         "(castor.cosim.systems.connections)")
    return SsdSystem(folder, fmus, parameters, links, step, stop, system)


# ------------------------------------------------------------------ the monolithic reference
@dataclass
class MonolithicResult:
    """The monolithic reference at the given times: the vehicle's state and each castor's outputs."""

    t: np.ndarray
    vehicle: dict[str, np.ndarray]
    castors: list[dict[str, np.ndarray]]
    n_rhs: int


class _Coupled:
    """The vehicle and its castors as one ODE: z = [X, Y, psi, u, w, r, s_1, (s_2)]."""

    def __init__(self, system: VehicleSystem, backend: str | None = "c") -> None:
        from castor.oracle.dynamics import CastorDynamics
        from castor.physics.kernel import make_kernel
        from castor.oracle.manifold import Manifold
        self.vp = system.vehicle_parameters()
        self.loads = veh.static_loads(self.vp)
        self.kernels, self.sizes = [], []
        for k in range(1, len(system.castors) + 1):
            dyn = CastorDynamics(system.castor_parameters(k))
            man = Manifold(dyn)
            self.kernels.append(make_kernel(dyn, man, backend))
            self.sizes.append(man.n_state)
        self.n_rhs = 0

    def castor_inputs(self, z: np.ndarray, k: int, acc: tuple[float, float, float]):
        """castor k's instantaneous inputs for vehicle accelerations acc = (du, dw, dr)."""
        from castor.spec.inputs import InputValues
        X, Y, psi, u, w, r = z[:6]
        x_k, y_k = self.vp.mounts[k - 1]
        du, dw, dr = acc
        c, s = math.cos(psi), math.sin(psi)
        # the support-frame velocity components and their rates (InputValues' v_dot and vy_support_dot)
        v, vy, v_dot, vy_dot = u - r * y_k, w + r * x_k, du - dr * y_k, dw + dr * x_k
        return InputValues(v=v, v_dot=v_dot, y_support=Y + s * x_k + c * y_k, vy_support=vy, vy_support_dot=vy_dot,
                           F_load=self.loads[k - 1], x_support=X + c * x_k - s * y_k, psi_support=psi, r_support=r,
                           rd_support=dr, ax_support=v_dot - r * vy, ay_support=vy_dot + r * v)

    def split(self, z: np.ndarray) -> list[np.ndarray]:
        out, at = [], 6
        for n in self.sizes:
            out.append(z[at:at + n])
            at += n
        return out

    def wrench(self, kernel, s: np.ndarray, u) -> np.ndarray:
        out = kernel.outputs(s, u)
        return np.array([out["F_support_x"], out["F_support_y"], out["M_support_z"]])

    def solve(self, t: float, z: np.ndarray) -> tuple[tuple[float, float, float], list]:
        """The vehicle's accelerations and each castor's inputs, the algebraic loop solved exactly."""
        states = self.split(z)
        x = z[:6]
        # the wrenches are affine in acc: W(acc) = W0 + J acc
        W0, J = [], []
        for k, (kernel, s) in enumerate(zip(self.kernels, states), start=1):
            base = self.wrench(kernel, s, self.castor_inputs(z, k, (0.0, 0.0, 0.0)))
            cols = [self.wrench(kernel, s, self.castor_inputs(z, k, tuple(np.eye(3)[j]))) - base for j in range(3)]
            W0.append(base)
            J.append(np.column_stack(cols))
        # acc = f(W): vehicle Newton-Euler, affine in the wrenches too: a = a0 + G W (W stacked)
        zero = [[0.0, 0.0, 0.0]] * 2
        a0 = np.array(veh.accelerations(self.vp, x, t, zero))
        G = []
        for k in range(len(self.kernels)):
            cols = []
            for j in range(3):
                wr = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
                wr[k][j] = 1.0
                cols.append(np.array(veh.accelerations(self.vp, x, t, wr)) - a0)
            G.append(np.column_stack(cols))
        # a = a0 + sum G_k (W0_k + J_k a)
        A = np.eye(3) - sum(Gk @ Jk for Gk, Jk in zip(G, J))
        rhs = a0 + sum(Gk @ Wk for Gk, Wk in zip(G, W0))
        du, dw, dr = (float(a) for a in np.linalg.solve(A, rhs))
        acc = (du, dw, dr)
        inputs = [self.castor_inputs(z, k, acc) for k in range(1, len(self.kernels) + 1)]
        return acc, inputs

    def __call__(self, t: float, z: np.ndarray) -> np.ndarray:
        self.n_rhs += 1
        acc, inputs = self.solve(t, z)
        states = self.split(z)
        wrenches = [self.wrench(kernel, s, u).tolist() for kernel, s, u in zip(self.kernels, states, inputs)]
        wrenches += [[0.0, 0.0, 0.0]] * (2 - len(wrenches))
        dz = veh.derivatives(self.vp, z[:6], t, wrenches)
        parts = [np.array(dz)] + [kernel.rhs(s, u) for kernel, s, u in zip(self.kernels, states, inputs)]
        return np.concatenate(parts)


def monolithic(system: VehicleSystem, times: np.ndarray, rtol: float = 1e-11, atol: float = 1e-12,
               backend: str | None = "c") -> MonolithicResult:
    """The vehicle and its castors integrated together (one DOP853, ``rtol``/``atol``) from the castors'
    consistent initial states; the vehicle's state and the castors' outputs at ``times`` [s].

    The model's range is checked as the FMUs check it (an event of the integration): a castor's |delta|
    or |psi| reaching castor.spec.schema.MAX_ANGLE, or the vehicle's forward speed reaching 0, ends the
    run with an IntegrationError naming the time and the quantity; no values past it are returned."""
    from scipy.integrate import solve_ivp
    times = np.asarray(times, dtype=float)
    f = _Coupled(system, backend)
    x0 = np.array([0.0, 0.0, 0.0, f.vp.v_0, 0.0, 0.0])
    states = []
    for k, kernel in enumerate(f.kernels, start=1):
        # at rest on the support: the initial state's velocities do not depend on the accelerations
        states.append(kernel.initial_state(f.castor_inputs(x0, k, (0.0, 0.0, 0.0))))
    z = np.concatenate([x0, *states])

    def in_range(t: float, zt: np.ndarray) -> float:
        """> 0 while every castor's |delta|, |psi| is below MAX_ANGLE and the vehicle's u above 0."""
        _, inputs = f.solve(t, zt)
        margins = [float(zt[3])]
        for kernel, s, u in zip(f.kernels, f.split(zt), inputs):
            out = kernel.outputs(s, u)
            margins += [MAX_ANGLE - abs(out["delta"]), MAX_ANGLE - abs(out["psi"])]
        return min(margins)

    in_range.terminal = True        # type: ignore[attr-defined]
    sol = solve_ivp(f, (float(times[0]), float(times[-1])), z, method="DOP853", t_eval=times, rtol=rtol, atol=atol,
                    events=in_range)
    if sol.status == 1:             # the model's range left: no values past it
        t_out = float(sol.t_events[0][0])
        z_out = sol.y_events[0][0]
        _, inputs = f.solve(t_out, z_out)
        where = f"the vehicle's forward speed u = {z_out[3]:.4g} m/s at t = {t_out:.6g} s left its range (u > 0)"
        for k, (kernel, s, u) in enumerate(zip(f.kernels, f.split(z_out), inputs), start=1):
            out = kernel.outputs(s, u)
            for name in ("delta", "psi"):
                if abs(out[name]) >= MAX_ANGLE * (1.0 - 1e-9):
                    where = (f"castor {k}'s {name} = {out[name]:.4g} rad at t = {t_out:.6g} s left the model's range "
                             f"(|{name}| <= {MAX_ANGLE:g} rad): the castor diverged")
        raise IntegrationError(f"the monolithic reference of {system.name}: {where}; it returns no values past it")
    if not sol.success:
        raise RuntimeError(f"the monolithic reference failed: {sol.message}")
    vehicle = {name: sol.y[i] for i, name in enumerate(veh.STATE_NAMES)}
    castors = [{name: np.empty(len(times)) for name in CASTOR_RECORDED} for _ in f.kernels]
    for j, t in enumerate(sol.t):
        zj = sol.y[:, j]
        _, inputs = f.solve(t, zj)
        for k, (kernel, s, u) in enumerate(zip(f.kernels, f.split(zj), inputs)):
            out = kernel.outputs(s, u)
            for name in CASTOR_RECORDED:
                castors[k][name][j] = out[name]
    return MonolithicResult(sol.t, vehicle, castors, f.n_rhs)
