"""VehicleNative.fmu's C layout, generated from the vehicle's variable catalogue: ``csrc/vehicle_layout.h``
and ``csrc/vehicle_layout.c``.

One table drives Python and C alike: castor.vehicle's PARAMETERS, INPUTS, OUTPUTS and RANGES (which
Vehicle.fmu's slave and its model description use too), with VehicleParameters' defaults as the start
values. ``python -m castor.native.vehicle_layout`` rewrites both files; a test keeps them current. The
header holds:

- value references (``VEHICLE_VR_m_vehicle`` ...: the catalogue's order, as Vehicle.fmu numbers them; then
  Model Exchange's derivatives, ``VEHICLE_VR_der_X`` for der(X) ...) and
  the index of every parameter, input and output in the component's arrays (``VEHICLE_P_``,
  ``VEHICLE_IN_``, ``VEHICLE_OUT_``): no positional index is written by hand;
- the variable table (name, unit, causality, type, range, start, and what a refusal says is allowed,
  castor.vehicle.allowed_text) that the component validates with and its messages quote;
- the model's constants (SUBSTEP, U_MIN, the x_main rule's text, the indices of the state X ... r);
- the shared enumerations of `castor.spec.schema` (statuses, the component's phases);
- the saved state's fields, its size and its format version (a hash of the fields and the catalogue).
"""

from __future__ import annotations

import hashlib
import pathlib
from dataclasses import fields

from castor import vehicle
from castor.spec import schema

__all__ = ["HEADER", "TABLES", "STATE_FIELDS", "header_text", "tables_text", "state_format_version", "start_values"]

CSRC = pathlib.Path(__file__).resolve().parent / "csrc"
HEADER = CSRC / "vehicle_layout.h"
TABLES = CSRC / "vehicle_layout.c"
STATE_MAGIC = b"VEHICLE-FMUSTATE"      # 16 bytes
# the saved state's payload, in order: (name, dtype, count); counts by name are the catalogue's sizes
STATE_FIELDS = (("phase", "i32", 1), ("start_time", "f64", 1), ("parameters", "f64", "parameters"),
                ("inputs", "f64", "inputs"), ("time", "f64", 1), ("state", "f64", len(vehicle.STATE_NAMES)),
                ("since", "f64", 1), ("failed", "u8", 1))
_SIZES = {"f64": 8, "i32": 4, "u8": 1}


def _c_double(x: float | None) -> str:
    if x is None:
        return "0.0"
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def start_values() -> dict[str, float]:
    """Every parameter's and input's start value: VehicleParameters' defaults, the inputs 0."""
    defaults = vehicle.VehicleParameters()
    values = {f.name: float(getattr(defaults, f.name)) for f in fields(defaults)}
    if list(values) != list(vehicle.PARAMETERS):
        raise RuntimeError("castor.vehicle: VehicleParameters' fields and PARAMETERS differ in names or order")
    values.update({name: 0.0 for name in vehicle.INPUTS})
    return values


def _count(count: int | str) -> int:
    return {"parameters": len(vehicle.PARAMETERS), "inputs": len(vehicle.INPUTS)}.get(str(count), count)  # type: ignore


def state_payload_size() -> int:
    return sum(_SIZES[dtype] * _count(count) for _, dtype, count in STATE_FIELDS)


def state_format_version() -> int:
    """The saved state's format version: a hash of its fields and the catalogue's names (31 bits)."""
    text = repr((STATE_FIELDS, vehicle.variable_names()))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF


def _c_name(name: str) -> str:
    """A variable's name as a C identifier: der(X) -> der_X."""
    return name.replace("der(", "der_").replace(")", "")


def _enum(prefix: str, names: list[str], comment: str) -> list[str]:
    lines = [f"/* {comment} */", "enum {"]
    lines += [f"    {prefix}{_c_name(name)} = {i}," for i, name in enumerate(names)]
    return lines + ["};", ""]


def _body() -> list[str]:
    lines = [f"#define VEHICLE_N_VARIABLES {len(vehicle.variable_names())}",
             f"#define VEHICLE_N_PARAMETERS {len(vehicle.PARAMETERS)}",
             f"#define VEHICLE_N_INPUTS {len(vehicle.INPUTS)}", f"#define VEHICLE_N_OUTPUTS {len(vehicle.OUTPUTS)}",
             f"#define VEHICLE_N_DERIVATIVES {len(vehicle.DERIVATIVES)}   /* Model Exchange: der(X) ... der(r) */",
             "#define VEHICLE_N_OUT_BUFFER (VEHICLE_N_OUTPUTS + VEHICLE_N_DERIVATIVES)   /* out[]: the outputs, then "
             "the derivatives */",
             f"#define VEHICLE_N_STATE {len(vehicle.STATE_NAMES)}",
             f"#define VEHICLE_SUBSTEP {vehicle.SUBSTEP!r}   /* s: the longest Runge-Kutta substep */",
             f"#define VEHICLE_U_MIN {vehicle.U_MIN!r}   /* m/s: the main gear's slip angle uses max(u, U_MIN) */",
             f"#define VEHICLE_X_MAIN_ALLOWED {_c_string(vehicle.X_MAIN_ALLOWED)}   /* %g: the mounts' mean x */", ""]
    lines += _enum("VEHICLE_VR_", vehicle.variable_names(), "value references (FMI), in catalogue order")
    lines += _enum("VEHICLE_P_", list(vehicle.PARAMETERS), "index of each parameter in par[]")
    lines += _enum("VEHICLE_IN_", list(vehicle.INPUTS), "index of each input in in[]")
    lines += _enum("VEHICLE_OUT_", list(vehicle.OUTPUTS), "index of each output in out[]")
    lines += _enum("VEHICLE_X_", list(vehicle.STATE_NAMES), "index of each state in x[] (castor.vehicle.STATE_NAMES)")
    for enum_class, prefix in ((schema.Status, "VEHICLE_STATUS_"), (schema.Phase, "VEHICLE_PHASE_")):
        lines += [f"/* castor.spec.schema.{enum_class.__name__} */", "enum {"]
        lines += [f"    {prefix}{member.name} = {int(member)}," for member in enum_class]
        lines += ["};", ""]
    lines += ["enum { VEHICLE_PARAMETER, VEHICLE_INPUT, VEHICLE_OUTPUT, VEHICLE_LOCAL };",
              "enum { VEHICLE_CO_SIMULATION, VEHICLE_MODEL_EXCHANGE };   /* the interface of an instance */",
              "enum { VEHICLE_REAL, VEHICLE_INTEGER };", "",
              "typedef struct {",
              "    const char *name, *unit;",
              "    int causality, kind;",
              "    int index;                    /* in par[], in[] or out[] (outputs, then the derivatives) */",
              "    int has_low, has_high;        /* the range [low, high] is inclusive, as FMI's min and max */",
              "    double low, high, start;",
              "    const char *allowed;          /* what a refusal says is allowed (castor.vehicle.allowed_text) */",
              "} vehicle_variable;", "",
              "/* the saved state: header (magic, format version u32, payload size u32, CRC-32 u32), then the",
              " * payload's fields in this order, little-endian: "
              + ", ".join(f"{n} ({t} x {c})" for n, t, c in STATE_FIELDS) + " */",
              f"#define VEHICLE_STATE_MAGIC {_c_string(STATE_MAGIC.decode())}",
              f"#define VEHICLE_STATE_MAGIC_SIZE {len(STATE_MAGIC)}",
              f"#define VEHICLE_STATE_FORMAT_VERSION {state_format_version()}u",
              f"#define VEHICLE_STATE_PAYLOAD_SIZE {state_payload_size()}",
              f"#define VEHICLE_STATE_SIZE {len(STATE_MAGIC) + 12 + state_payload_size()}", "",
              "/* internal to the library that includes them */",
              "#if defined(__GNUC__) && !defined(_WIN32)",
              "#define VEHICLE_HIDDEN __attribute__((visibility(\"hidden\")))",
              "#else", "#define VEHICLE_HIDDEN", "#endif", "",
              "VEHICLE_HIDDEN extern const vehicle_variable VEHICLE_VARIABLES[VEHICLE_N_VARIABLES];", ""]
    return lines


def _tables() -> list[str]:
    starts = start_values()
    causality = {**{n: "VEHICLE_PARAMETER" for n in vehicle.PARAMETERS}, **{n: "VEHICLE_INPUT" for n in vehicle.INPUTS},
                 **{n: "VEHICLE_OUTPUT" for n in vehicle.OUTPUTS}, **{n: "VEHICLE_LOCAL" for n in vehicle.DERIVATIVES}}
    index = {**{n: i for group in (vehicle.PARAMETERS, vehicle.INPUTS, vehicle.OUTPUTS) for i, n in enumerate(group)}}
    index.update({n: len(vehicle.OUTPUTS) + i for i, n in enumerate(vehicle.DERIVATIVES)})
    lines = ["const vehicle_variable VEHICLE_VARIABLES[VEHICLE_N_VARIABLES] = {"]
    for name in vehicle.variable_names():
        if name in vehicle.PARAMETERS:
            unit, kind = vehicle.PARAMETERS[name][0], vehicle.PARAMETERS[name][2]
            allowed = vehicle.allowed_text(name)
        else:
            unit, kind, allowed = ({**vehicle.INPUTS, **vehicle.OUTPUTS, **vehicle.DERIVATIVES}[name][0], "Real",
                                   "a finite number")
        low, high = vehicle.RANGES.get(name, (None, None))
        lines.append(f"    {{{_c_string(name)}, {_c_string(unit)}, {causality[name]}, "
                     f"{'VEHICLE_INTEGER' if kind == 'Integer' else 'VEHICLE_REAL'}, {index[name]}, "
                     f"{int(low is not None)}, {int(high is not None)}, {_c_double(low)}, {_c_double(high)}, "
                     f"{_c_double(starts.get(name))}, {_c_string(allowed)}}},")
    return lines + ["};", ""]


def header_text() -> str:
    lines = ["/* Generated by castor.native.vehicle_layout from the vehicle's variable catalogue (castor.vehicle)",
             " * and castor.spec.schema: do not edit; python -m castor.native.vehicle_layout rewrites it. */",
             "#ifndef VEHICLE_LAYOUT_H", "#define VEHICLE_LAYOUT_H", ""]
    return "\n".join(lines + _body() + ["#endif", ""])


def tables_text() -> str:
    lines = ["/* Generated by castor.native.vehicle_layout: do not edit; python -m castor.native.vehicle_layout "
             "rewrites it. */", '#include "vehicle_layout.h"', ""]
    return "\n".join(lines + _tables())


def main() -> int:
    for path, text in ((HEADER, header_text()), (TABLES, tables_text())):
        path.write_text(text)
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
