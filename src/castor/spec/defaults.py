"""Where castor writes and looks for its files by default: relative to the working directory, in a
checkout as in an installed package. The builder writes the FMUs there, the host and the command line
read them there; neither imports the other for it."""

from __future__ import annotations

import pathlib
from typing import NamedTuple

__all__ = ["DEFAULT_FMU_PATH", "DEFAULT_NATIVE_PATH", "DEFAULT_CHASSIS_PATH", "DEFAULT_VEHICLE_PATH", "REPORT_PATH",
           "Experiment", "DEFAULT_EXPERIMENT", "DEFAULT_NATIVE3_PATH", "NATIVE_PATHS", "DEFAULT_VEHICLE_NATIVE_PATH"]

DEFAULT_FMU_PATH = pathlib.Path("build") / "Castor.fmu"
DEFAULT_NATIVE_PATH = pathlib.Path("build") / "CastorNative.fmu"
DEFAULT_NATIVE3_PATH = pathlib.Path("build") / "CastorNative3.fmu"     # the FMI 3.0 build of the same component
NATIVE_PATHS = {2: DEFAULT_NATIVE_PATH, 3: DEFAULT_NATIVE3_PATH}         # the FMI versions castor build --native writes
DEFAULT_CHASSIS_PATH = pathlib.Path("build") / "Chassis.fmu"
DEFAULT_VEHICLE_PATH = pathlib.Path("build") / "Vehicle.fmu"
DEFAULT_VEHICLE_NATIVE_PATH = pathlib.Path("build") / "VehicleNative.fmu"
# castor report's default: the user's out/, not the checkout's docs/
REPORT_PATH = "out/reproduction.md"


class Experiment(NamedTuple):
    """An experiment's times [s]: as an FMU's DefaultExperiment declares them."""

    start_time: float
    stop_time: float
    step_size: float


# The castor FMUs' DefaultExperiment, and so the defaults of one run: castor simulate, CastorFMU.run,
# castor.simulate (whose output interval is the step).
DEFAULT_EXPERIMENT = Experiment(start_time=0.0, stop_time=1.0, step_size=1e-3)
