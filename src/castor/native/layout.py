"""The C layer's layout, generated from the variable catalogue: ``csrc/castor_layout.h``.

One table drives Python and C alike (``python -m castor.native.layout`` rewrites the
header; a test keeps it current). The header holds:

- value references, and the index of every parameter, input and output in the
  component's arrays, as named enumerators (``CASTOR_VR_sigma``, ``CASTOR_P_sigma``,
  ``CASTOR_IN_v``, ``CASTOR_OUT_delta``): no positional index is written by hand;
- the variable table (name, unit, causality, type, range, start, and what a refusal
  says is allowed, castor.spec.variables.allowed_text) that the C component
  validates with and that its messages quote;
- the choices of each model selector (``CASTOR_TYRE_RIGID``, ``CASTOR_TYRE_ELASTIC``,
  ``CASTOR_N_TYRE``), the cases of the C model's switch;
- the parameter order of the generated model terms (``castor_terms.h``);
- the instantaneous inputs ``castor_inputs`` (every input under its catalogue name, then the
  support motion's terms), the map of the held inputs that stay constant over a step
  (``castor_inputs_held``) and the rule that tells a continued input signal from a jump
  (``castor_inputs_continue``); the same fields as Python's ``InputValues`` and
  ``PiecewiseInputs``, which this generator writes too (``castor/spec/input_fields.py``);
- Model Exchange's continuous-state slots (``CASTOR_X_``, their value references after the
  catalogue's, ``CASTOR_STATE_SLOTS``) and event indicators (``CASTOR_Z_``), from
  `castor.spec.continuous`, and the coordinates of q (``CASTOR_QX`` ...);
- the shared enumerations of `castor.spec.schema` (statuses, the component's phases and interfaces),
  the saved state's field list and its format version, the ABI version (a hash of
  all of it), and the CRC-32 table of the saved state's checksum.
"""

from __future__ import annotations

import hashlib
import pathlib
import zlib

from castor.spec import schema
from castor.spec.defaults import DEFAULT_EXPERIMENT
from castor.spec.continuous import CONTINUOUS_STATES, EVENT_INDICATORS, derivative_name, state_name
from castor.spec.schema import TERMS_PARAMETERS        # the parameter order of the generated terms (castor_terms.h)
from castor.spec.variables import (CATALOGUE, IMPULSE_OUTPUTS, INPUTS, MOTION_TERMS, OUTPUTS, PARAMETERS, Variable,
                                   allowed_text)

__all__ = ["HEADER", "TABLES", "PYTHON_FIELDS", "header_text", "tables_text", "python_fields_text", "abi_version",
           "state_format_version", "CSRC"]

CSRC = pathlib.Path(__file__).resolve().parent / "csrc"
HEADER = CSRC / "castor_layout.h"
TABLES = CSRC / "castor_layout.c"
PYTHON_FIELDS = CSRC.parent.parent / "spec" / "input_fields.py"
_CAUSALITY = {"parameter": "CASTOR_PARAMETER", "calculatedParameter": "CASTOR_CALCULATED",
              "input": "CASTOR_INPUT", "output": "CASTOR_OUTPUT"}
_DTYPE = {"f64": "CASTOR_F64", "i32": "CASTOR_I32", "u8": "CASTOR_U8"}


def _c_double(x: float | None) -> str:
    if x is None:
        return "0.0"
    text = repr(float(x))
    return text if any(c in text for c in ".en") else text + ".0"


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _group_and_index(var: Variable) -> str:
    """The array a variable lives in and its index there."""
    for group, prefix, members in (("PARAMETERS", "P", PARAMETERS), ("INPUTS", "IN", INPUTS),
                                   ("OUTPUTS", "OUT", OUTPUTS), ("IMPULSES", "IMPULSE", IMPULSE_OUTPUTS)):
        if var in members:
            return f"CASTOR_IN_{group}, CASTOR_{prefix}_{var.name}"
    return "CASTOR_IN_CALCULATED, 0"


def _enum(prefix: str, names: list[str], comment: str) -> list[str]:
    lines = [f"/* {comment} */", "enum {"]
    lines += [f"    {prefix}{name} = {i}," for i, name in enumerate(names)]
    return lines + ["};", ""]


def state_format_version() -> int:
    return schema.state_format_version(tuple(v.name for v in PARAMETERS), tuple(v.name for v in INPUTS))


def _body() -> list[str]:
    """Everything but the ABI version line (which hashes the rest)."""
    lines: list[str] = []
    lines += [f"#define CASTOR_N_VARIABLES {len(CATALOGUE)}", f"#define CASTOR_N_PARAMETERS {len(PARAMETERS)}",
              f"#define CASTOR_N_INPUTS {len(INPUTS)}", f"#define CASTOR_N_OUTPUTS {len(OUTPUTS)}",
              f"#define CASTOR_N_IMPULSES {len(IMPULSE_OUTPUTS)}", f"#define CASTOR_MAX_STATE {schema.MAX_STATE}",
              f"#define CASTOR_MAX_ANGLE {schema.MAX_ANGLE!r}   /* rad: the model's range of |delta|, |psi| */",
              f"#define CASTOR_MAX_STEPS_PER_DO_STEP {float(schema.MAX_STEPS_PER_DO_STEP)!r}",
              f"#define CASTOR_DEFAULT_STEP_SIZE {DEFAULT_EXPERIMENT.step_size!r}   /* s: the DefaultExperiment's */",
              f"#define CASTOR_N_TERMS_PARAMETERS {len(TERMS_PARAMETERS)}", ""]
    lines += _enum("CASTOR_VR_", [v.name for v in CATALOGUE], "value references (FMI), in catalogue order")
    lines += _enum("CASTOR_P_", [v.name for v in PARAMETERS], "index of each parameter in par[]")
    lines += _enum("CASTOR_IN_", [v.name for v in INPUTS], "index of each input in in[]")
    lines += _enum("CASTOR_OUT_", [v.name for v in OUTPUTS], "index of each output in out[]")
    lines += _enum("CASTOR_IMPULSE_", [v.name for v in IMPULSE_OUTPUTS], "index of each impulse output")
    lines += _enum("CASTOR_TP_", list(TERMS_PARAMETERS), "index of each parameter of the generated terms")
    for v in CATALOGUE:
        if v.choices:
            prefix = f"CASTOR_{v.name.upper()}_"
            lines += _enum(prefix, [c.upper() for c in v.choices], f"the choices of the model selector '{v.name}'")
            lines[-2:-1] = [f"    CASTOR_N_{v.name.upper()} = {len(v.choices)}", "};"]
    lines += ["/* castor_outputs' second buffer (castor.spec.schema.FULL_LAYOUT): where each part starts */",
              "enum {"]
    lines += [f"    CASTOR_FULL_{name.upper()} = {schema.FULL[name].start}," for name, _ in schema.FULL_LAYOUT]
    lines += [f"    CASTOR_N_FULL = {schema.N_FULL}", "};", ""]
    for enum_class, prefix in ((schema.Status, "CASTOR_STATUS_"), (schema.StepStatus, "CASTOR_STEP_"),
                               (schema.Phase, "CASTOR_PHASE_"), (schema.Interface, "CASTOR_INTERFACE_")):
        lines += [f"/* castor.spec.schema.{enum_class.__name__} */", "enum {"]
        lines += [f"    {prefix}{member.name} = {int(member)}," for member in enum_class]
        lines += ["};", ""]
    lines += ["enum { CASTOR_PARAMETER, CASTOR_CALCULATED, CASTOR_INPUT, CASTOR_OUTPUT };",
              "enum { CASTOR_REAL, CASTOR_INTEGER, CASTOR_BOOLEAN };",
              "enum { CASTOR_F64, CASTOR_I32, CASTOR_U8 };",
              "/* the array a variable's index refers to */",
              "enum { CASTOR_IN_PARAMETERS, CASTOR_IN_CALCULATED, CASTOR_IN_INPUTS, CASTOR_IN_OUTPUTS, "
              "CASTOR_IN_IMPULSES };", "",
              "typedef struct {",
              "    const char *name, *unit;",
              "    int causality, kind;",
              "    int group, index;             /* index in par[], in[], out[] or the impulses */",
              "    int has_low, has_high;        /* the range [low, high] is inclusive, as FMI's min and max */",
              "    double low, high, start;",
              "    int n_choices;                /* a model selector: its values are 0 to n_choices - 1 */",
              "    const char *allowed;          /* what a refusal says is allowed (variables.allowed_text) */",
              "} castor_variable;", "",
              "typedef struct {",
              "    const char *name;",
              "    int dtype, count;      /* count: a fixed number, or (count = 0) per_state times n */",
              "    int per_state;",
              "} castor_state_field;", "",
              f"#define CASTOR_STATE_MAGIC {_c_string(schema.STATE_MAGIC.decode())}",
              f"#define CASTOR_STATE_MAGIC_SIZE {len(schema.STATE_MAGIC)}",
              f"#define CASTOR_STATE_FORMAT_VERSION {state_format_version()}u",
              f"#define CASTOR_N_STATE_FIELDS {len(schema.STATE_FIELDS)}", ""]
    lines += _enum("CASTOR_FIELD_", [f.name for f in schema.STATE_FIELDS], "index of each saved-state field")
    lines += _continuous_layout()
    lines += ["/* the inputs at one instant (castor.spec.inputs.InputValues, the same fields in the same order):",
              " * every input under its catalogue name, then the support motion's terms */", "typedef struct {"]
    lines += [f"    double {v.name};{' ' * max(1, 16 - len(v.name))}/* [{v.unit}] */" for v in (*INPUTS, *MOTION_TERMS)]
    lines += ["} castor_inputs;", "",
              "/* what holds over a step: 1 for each input of the support's motion (it evolves, castor_sim.h), 0 for",
              " * one held constant */",
              "#define CASTOR_INPUT_IS_MOTION {" + ", ".join(str(int(v.hold == "motion")) for v in INPUTS) + "}",
              ""]
    lines += ["/* internal to the library that includes them (never bound across libraries) */",
              "#if defined(__GNUC__) && !defined(_WIN32)",
              "#define CASTOR_HIDDEN __attribute__((visibility(\"hidden\")))",
              "#else", "#define CASTOR_HIDDEN", "#endif", "",
              "/* the tables, in castor_layout.c */",
              "CASTOR_HIDDEN extern const castor_variable CASTOR_VARIABLES[CASTOR_N_VARIABLES];",
              "CASTOR_HIDDEN extern const castor_state_slot CASTOR_STATE_SLOTS[CASTOR_N_CONTINUOUS_STATES];",
              "CASTOR_HIDDEN extern const char *const CASTOR_EVENT_INDICATOR_NAMES[CASTOR_N_EVENT_INDICATORS];",
              "/* the parameter order of castor_terms.h as indices of par[]; -1: the offset d (eq. 1) */",
              "CASTOR_HIDDEN extern const int CASTOR_TERMS_PARAMETER[CASTOR_N_TERMS_PARAMETERS];",
              "CASTOR_HIDDEN extern const castor_state_field CASTOR_STATE_FIELDS[CASTOR_N_STATE_FIELDS];",
              "/* CRC-32 (IEEE 802.3, zlib's) of the saved state's payload */",
              "CASTOR_HIDDEN extern const uint32_t CASTOR_CRC32_TABLE[256];",
              "/* u's inputs that hold constant over a step, from the held inputs in[CASTOR_N_INPUTS] */",
              "CASTOR_HIDDEN void castor_inputs_held(const double *in, castor_inputs *u);",
              "/* u's inputs that hold constant over a step ramped at rate[CASTOR_N_INPUTS] per second over tau [s]",
              " * (the input derivatives of a step, fmi2SetRealInputDerivatives) */",
              "CASTOR_HIDDEN void castor_inputs_ramp(const double *rate, double tau, castor_inputs *u);",
              "/* the held inputs in[CASTOR_N_INPUTS] that continue the signal whose instantaneous inputs are u */",
              "CASTOR_HIDDEN void castor_inputs_continued(const castor_inputs *u, double *in);",
              "/* 1 when b continues a (the same signal at one instant: the inputs held constant equal, the motion's",
              " * within rel_tol relative, x_support not compared), else 0 */",
              "CASTOR_HIDDEN int castor_inputs_continue(const castor_inputs *a, const castor_inputs *b,",
              "                                         double rel_tol);",
              ""]
    return lines


_ORDERS = {"position": "CASTOR_SLOT_POSITION", "velocity": "CASTOR_SLOT_VELOCITY", "tyre": "CASTOR_SLOT_TYRE"}


def _continuous_layout() -> list[str]:
    """Model Exchange's layout (castor.spec.continuous): the coordinates of q, the continuous-state
    slots with their value references, the event indicators."""
    lines = _enum("CASTOR_Q", [name.upper() for name in schema.COORDINATES],
                  "the generalized coordinates q (castor.spec.schema.COORDINATES)")
    lines += [f"#define CASTOR_N_CONTINUOUS_STATES {len(CONTINUOUS_STATES)}",
              f"#define CASTOR_N_EVENT_INDICATORS {len(EVENT_INDICATORS)}",
              "/* value references of the continuous states (Model Exchange) after the catalogue's, then of their",
              " * derivatives: state.<slot> is CASTOR_VR_FIRST_STATE + CASTOR_X_<slot>, der(state.<slot>)",
              " * CASTOR_VR_FIRST_DERIVATIVE + CASTOR_X_<slot> */",
              "#define CASTOR_VR_FIRST_STATE CASTOR_N_VARIABLES",
              "#define CASTOR_VR_FIRST_DERIVATIVE (CASTOR_N_VARIABLES + CASTOR_N_CONTINUOUS_STATES)",
              "#define CASTOR_VR_END_OF_STATES (CASTOR_N_VARIABLES + 2 * CASTOR_N_CONTINUOUS_STATES)", ""]
    lines += _enum("CASTOR_X_", [s.name for s in CONTINUOUS_STATES],
                   "the continuous-state slots (castor.spec.continuous.CONTINUOUS_STATES)")
    lines += _enum("CASTOR_Z_", [z.name for z in EVENT_INDICATORS],
                   "the event indicators (castor.spec.continuous.EVENT_INDICATORS)")
    lines += ["/* what a slot holds: a coordinate of q, the rate of one, or the tyre's deflection */",
              "enum { CASTOR_SLOT_POSITION, CASTOR_SLOT_VELOCITY, CASTOR_SLOT_TYRE };", "",
              "typedef struct {",
              "    const char *name, *derivative_name, *unit, *derivative_unit;",
              "    int order;                    /* CASTOR_SLOT_ */",
              "    int coordinate;               /* CASTOR_Q of q; -1 for the tyre's deflection */",
              "    double nominal;",
              "} castor_state_slot;", ""]
    return lines


def _continuous_tables() -> list[str]:
    lines = ["const castor_state_slot CASTOR_STATE_SLOTS[CASTOR_N_CONTINUOUS_STATES] = {"]
    for s in CONTINUOUS_STATES:
        coordinate = f"CASTOR_Q{s.coordinate.upper()}" if s.coordinate in schema.COORDINATES else "-1"
        lines.append(f"    {{{_c_string(state_name(s))}, {_c_string(derivative_name(s))}, {_c_string(s.unit)}, "
                     f"{_c_string(s.derivative_unit)}, {_ORDERS[s.order]}, {coordinate}, {_c_double(s.nominal)}}},")
    lines += ["};", "", "const char *const CASTOR_EVENT_INDICATOR_NAMES[CASTOR_N_EVENT_INDICATORS] = {"]
    lines += [f"    {_c_string(z.name)}," for z in EVENT_INDICATORS]
    return lines + ["};", ""]


def _tables() -> list[str]:
    lines: list[str] = []
    lines += ["const castor_variable CASTOR_VARIABLES[CASTOR_N_VARIABLES] = {"]
    for v in CATALOGUE:
        kind = {"Real": "CASTOR_REAL", "Integer": "CASTOR_INTEGER", "Boolean": "CASTOR_BOOLEAN"}[v.kind]
        start = 0.0 if v.start is None else float(v.start)
        lines.append(f"    {{{_c_string(v.name)}, {_c_string(v.unit)}, {_CAUSALITY[v.causality]}, {kind}, "
                     f"{_group_and_index(v)}, {int(v.low is not None)}, {int(v.high is not None)}, "
                     f"{_c_double(v.low)}, {_c_double(v.high)}, {_c_double(start)}, {len(v.choices)}, "
                     f"{_c_string(allowed_text(v))}}},")
    lines += ["};", ""]
    lines += _continuous_tables()
    lines += ["const int CASTOR_TERMS_PARAMETER[CASTOR_N_TERMS_PARAMETERS] = {"]
    lines += ["    " + ", ".join("-1" if n == "offset" else f"CASTOR_P_{n}" for n in TERMS_PARAMETERS), "};", ""]
    sizes = {"parameters": "CASTOR_N_PARAMETERS", "inputs": "CASTOR_N_INPUTS"}
    lines += ["const castor_state_field CASTOR_STATE_FIELDS[CASTOR_N_STATE_FIELDS] = {"]
    for f in schema.STATE_FIELDS:
        count = "0" if f.count == "n" else sizes.get(str(f.count), str(f.count))
        lines.append(f"    {{{_c_string(f.name)}, {_DTYPE[f.dtype]}, {count}, {f.per_state}}},")
    lines += ["};", "",
              "const uint32_t CASTOR_CRC32_TABLE[256] = {"]
    table = []
    for n in range(256):
        c = n
        for _ in range(8):
            c = (c >> 1) ^ 0xEDB88320 if c & 1 else c >> 1
        table.append(f"0x{c:08x}u")
    assert zlib.crc32(b"castor") == _crc32_reference(b"castor", table)
    lines += ["    " + ", ".join(table[i:i + 6]) + "," for i in range(0, 256, 6)]
    lines += ["};", ""]
    lines += ["void castor_inputs_held(const double *in, castor_inputs *u)", "{"]
    lines += [f"    u->{v.name} = in[CASTOR_IN_{v.name}];" for v in INPUTS if v.hold == "constant"]
    lines += ["}", "", "void castor_inputs_ramp(const double *rate, double tau, castor_inputs *u)", "{"]
    lines += [f"    u->{v.name} += rate[CASTOR_IN_{v.name}] * tau;" for v in INPUTS if v.hold == "constant"]
    lines += ["}", "", "void castor_inputs_continued(const castor_inputs *u, double *in)", "{"]
    lines += [f"    in[CASTOR_IN_{v.name}] = u->{v.name};" for v in INPUTS]
    lines += ["}", "",
              "static int close_to(double a, double b, double rel_tol)", "{",
              "    return fabs(a - b) <= rel_tol * fmax(1.0, fabs(a));", "}", "",
              "int castor_inputs_continue(const castor_inputs *a, const castor_inputs *b, double rel_tol)", "{"]
    checks = [f"a->{v.name} == b->{v.name}" for v in INPUTS if v.hold == "constant"]
    checks += [f"close_to(a->{v.name}, b->{v.name}, rel_tol)" for v in (*INPUTS, *MOTION_TERMS) if v.hold == "motion"]
    lines += ["    return " + "\n           && ".join(checks) + ";", "}", ""]
    return lines


def _crc32_reference(data: bytes, table: list[str]) -> int:
    crc = 0xFFFFFFFF
    for byte in data:
        crc = int(table[(crc ^ byte) & 0xFF][:-1], 16) ^ (crc >> 8)
    return crc ^ 0xFFFFFFFF


def abi_version() -> int:
    """The layout's ABI version (31 bits): a hash of the whole generated layout and tables, so a
    library built from another catalogue or schema is refused by the Python bindings, never called."""
    text = "\n".join(_body() + _tables())
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF


def header_text() -> str:
    lines = ["/* Generated by castor.native.layout from the variable catalogue (castor.spec.variables)",
             " * and castor.spec.schema: do not edit; python -m castor.native.layout rewrites it. */",
             "#ifndef CASTOR_LAYOUT_H", "#define CASTOR_LAYOUT_H", "", "#include <stdint.h>", "",
             f"#define CASTOR_ABI_VERSION {abi_version()}", ""]
    return "\n".join(lines + _body() + ["#endif", ""])


def tables_text() -> str:
    lines = ["/* Generated by castor.native.layout: do not edit; python -m castor.native.layout rewrites it. */",
             "#include <math.h>", '#include "castor_layout.h"', ""]
    return "\n".join(lines + _tables())


def _py_float(x: float | bool | None) -> str:
    return repr(float(x or 0.0))


def python_fields_text() -> str:
    """``castor/spec/input_fields.py``: the fields of InputValues and PiecewiseInputs (dataclass
    bases that castor.spec.inputs completes with the methods), from the catalogue."""
    lines = ['"""The fields of the inputs, generated by castor.native.layout from the variable catalogue',
             "(castor.spec.variables): do not edit; python -m castor.native.layout rewrites it.",
             "",
             "castor.spec.inputs adds the methods (InputValues, PiecewiseInputs); castor_layout.h holds the",
             'same fields for C (castor_inputs)."""', "",
             "from __future__ import annotations", "",
             "from dataclasses import dataclass", "",
             '__all__ = ["InstantFields", "HeldFields"]', "", "",
             "@dataclass(frozen=True, kw_only=True)",
             "class InstantFields:",
             '    """The inputs at one instant (SI units): every input, then the support motion\'s terms',
             '    (castor.spec.variables.MOTION_TERMS)."""', ""]
    for v in (*INPUTS, *MOTION_TERMS):
        lines.append(f"    {v.name}: float = 0.0  # [{v.unit}]")
    lines += ["", "",
              "@dataclass(frozen=True)",
              "class HeldFields:",
              '    """Inputs held from t0 [s] on (the values set at a communication point; defaults: the FMU\'s start',
              '    values), in catalogue order, and x_support, the support point\'s ground-frame x at t0 [m]."""', "",
              "    t0: float"]
    for v in INPUTS:
        lines.append(f"    {v.name}: float = {_py_float(v.start)}  # [{v.unit}]")
    lines += ["    x_support: float = 0.0  # [m]", ""]
    return "\n".join(lines)


def main() -> int:
    for path, text in ((HEADER, header_text()), (TABLES, tables_text()), (PYTHON_FIELDS, python_fields_text())):
        path.write_text(text)
        print(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
