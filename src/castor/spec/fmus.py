"""Where the FMUs are written and looked for by default: relative to the working directory, in a
checkout as in an installed package. The builder writes there, the host and the command line read
there; neither imports the other for it."""

from __future__ import annotations

import pathlib

__all__ = ["DEFAULT_FMU_PATH", "DEFAULT_NATIVE_PATH", "DEFAULT_CHASSIS_PATH", "DEFAULT_VEHICLE_PATH"]

DEFAULT_FMU_PATH = pathlib.Path("build") / "Castor.fmu"
DEFAULT_NATIVE_PATH = pathlib.Path("build") / "CastorNative.fmu"
DEFAULT_CHASSIS_PATH = pathlib.Path("build") / "Chassis.fmu"
DEFAULT_VEHICLE_PATH = pathlib.Path("build") / "Vehicle.fmu"
