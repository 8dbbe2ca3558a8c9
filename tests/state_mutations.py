"""Structure-aware mutations of a saved castor FMU state (docs/fmu_interface.md, "Saved states").

A record is parsed into its fields (index, dtype byte, pad byte, declared count, values), one
field is altered (its values, count, dtype, index, position, or several fields together so that
they disagree), and the record is written again with a valid CRC-32: the component's decoder,
not the checksum, has to refuse it. Each mutation says which field names a refusal must quote.

Shared by tests/fuzz_worker.py (which applies the mutations inside the host process) and
tests/test_fuzz.py (which lists the cases). Standard library plus castor.spec.schema only.
"""

from __future__ import annotations

import math
import random
import struct
import zlib
from dataclasses import dataclass, field, replace

from castor.spec import schema
from castor.spec.variables import INPUTS, PARAMETERS

HEADER = struct.Struct("<16sIII")
FIELD = struct.Struct("<HBBI")
DTYPES = ("f64", "i32", "u8")
FORMATS = {0: "d", 1: "i", 2: "B"}
NAMES = [f.name for f in schema.STATE_FIELDS]
INDEX = {name: i for i, name in enumerate(NAMES)}
PARAMETER_INDEX = {v.name: i for i, v in enumerate(PARAMETERS)}
INPUT_INDEX = {v.name: i for i, v in enumerate(INPUTS)}

F64_VALUES = (math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324, -0.0,
              1e-300, -1.0, 0.0, 1e150, -1e150, 1e20, -1e20)
I32_VALUES = (-1, 6, 7, 100, 2**31 - 1, -2**31, 0, 1, 2, 3, 4, 5)
U8_VALUES = (2, 3, 127, 128, 255)


@dataclass
class Field:
    index: int
    dtype: int
    pad: int
    count: int
    values: list
    raw: bytes | None = None          # bytes written instead of the packed values

    def data(self) -> bytes:
        if self.raw is not None:
            return self.raw
        code = FORMATS.get(self.dtype, "B")
        return b"".join(_pack_value(code, x) for x in self.values)


def _pack_value(code: str, x) -> bytes:
    if code == "d":
        return struct.pack("<d", float(x))
    if code == "i":
        x = int(x) if isinstance(x, (int, float)) and math.isfinite(x) else 0
        return struct.pack("<i", ((x + 2**31) % 2**32) - 2**31)
    x = int(x) if isinstance(x, (int, float)) and math.isfinite(x) else 0
    return struct.pack("<B", x % 256)


@dataclass
class Record:
    version: int
    fields: list[Field]
    extra: bytes = b""                 # bytes after the last field
    size: int | None = None            # the header's payload size (None: the true size)
    crc: int | None = None             # the header's CRC (None: the true CRC)
    magic: bytes = schema.STATE_MAGIC

    def get(self, name: str) -> Field:
        return next(f for f in self.fields if f.index == INDEX[name])

    def encode(self) -> bytes:
        payload = b"".join(FIELD.pack(f.index, f.dtype, f.pad, f.count & 0xFFFFFFFF) + f.data()
                           for f in self.fields) + self.extra
        size = len(payload) if self.size is None else self.size
        crc = zlib.crc32(payload) if self.crc is None else self.crc
        return HEADER.pack(self.magic, self.version, size & 0xFFFFFFFF, crc & 0xFFFFFFFF) + payload


def parse(blob: bytes) -> Record:
    """The record of a valid saved state (castor.native.state.decode checks it first)."""
    from castor.native import state
    version, values = state.decode(blob)
    fields = [Field(i, DTYPES.index(f.dtype), 0, len(values[f.name]), list(values[f.name]))
              for i, f in enumerate(schema.STATE_FIELDS)]
    return Record(version, fields)


def field_offsets(record: Record) -> list[tuple[int, int, str]]:
    """(start, end, name) of each field (header and values) in the encoded payload."""
    at, out = 0, []
    for f in record.fields:
        end = at + FIELD.size + len(f.data())
        out.append((at, end, NAMES[f.index] if 0 <= f.index < len(NAMES) else "?"))
        at = end
    return out


# ------------------------------------------------------------------ mutations

@dataclass
class Mutation:
    """One crafted record: its bytes, what was done, and the names a refusal may quote."""

    label: str
    blob: bytes
    names: tuple[str, ...]                      # a refusal must quote one of these (as 'name')
    phrases: tuple[str, ...] = ()               # or contain one of these (header-level refusals)
    record: Record | None = field(default=None, repr=False)


def _n(record: Record) -> int:
    return int(record.get("n_state").values[0])


def _resize_arrays(record: Record, n: int) -> None:
    """The integrator arrays and n_state sized for n states (values padded with zeros)."""
    record.get("n_state").values = [n]
    for spec in schema.STATE_FIELDS:
        if spec.count == "n":
            f = record.get(spec.name)
            want = n * spec.per_state
            f.values = (f.values + [0.0] * want)[:want]
            f.count = want


def _value_mutation(record: Record, rng: random.Random, name: str) -> str:
    f = record.get(name)
    if not f.values:
        f.values, f.count = [0.0 if f.dtype == 0 else 0], 1
        return "count 0 -> 1"
    k = rng.randrange(len(f.values))
    if f.dtype == 0:
        x = rng.choice(F64_VALUES + ("scale", "scale", "random"))
        if x == "scale":
            factor = rng.choice((-1.0, 1e3, 1e-3, 1 + 1e-9, 1e100, 2.0))
            x = f.values[k] * factor
        elif x == "random":
            x = rng.uniform(-1e6, 1e6)
    elif f.dtype == 1:
        x = rng.choice(I32_VALUES + (f.values[k] + 1, f.values[k] - 1))
    else:
        x = rng.choice(U8_VALUES + (1 - f.values[k],))
    f.values[k] = x
    return f"[{k}] = {x!r}"


def _structural_mutation(record: Record, rng: random.Random, name: str, kind: str) -> tuple[str, tuple[str, ...]]:
    i = INDEX[name]
    f = record.fields[i]
    nxt = NAMES[i + 1] if i + 1 < len(NAMES) else NAMES[-1]
    if kind == "count+1":
        f.values.append(f.values[-1] if f.values else 0)
        f.count += 1
    elif kind == "count-1":
        if f.values:
            f.values.pop()
        f.count = len(f.values)
    elif kind == "count0":
        f.values, f.count = [], 0
    elif kind == "count_double":
        f.values = f.values * 2 or [0, 0]
        f.count = len(f.values)
    elif kind == "declared_huge":
        f.count = rng.choice((0xFFFFFFFF, 0x7FFFFFFF, 0x20000000, len(f.values) + 1000))
    elif kind == "declared_off":
        f.count = max(0, len(f.values) + rng.choice((-1, 1)))
    elif kind == "dtype":
        f.dtype = rng.choice([d for d in range(3) if d != f.dtype])
    elif kind == "dtype_byte":
        f.dtype = rng.choice((3, 7, 128, 255))
    elif kind == "index":
        f.index = rng.choice([j for j in (0, i - 1, i + 1, 29, 30, 31, 255, 65535) if j != i and j >= 0])
    elif kind == "pad":
        f.pad = rng.choice((1, 0x80, 0xFF))
    elif kind == "swap":
        j = i + 1 if i + 1 < len(record.fields) else i - 1
        record.fields[i], record.fields[j] = record.fields[j], record.fields[i]
        return kind, (name, NAMES[j])
    elif kind == "drop":
        del record.fields[i]
        return kind, (name, nxt)
    elif kind == "duplicate":
        record.fields.insert(i + 1, replace(f, values=list(f.values)))
        return kind, (name, nxt)
    else:
        raise ValueError(kind)
    return kind, (name, nxt) if kind.startswith("count") or kind.startswith("declared") else (name,)


STRUCTURAL = ("count+1", "count-1", "count0", "count_double", "declared_huge", "declared_off", "dtype",
              "dtype_byte", "index", "pad", "swap", "drop", "duplicate")


def _semantic(record: Record, rng: random.Random, kind: str) -> tuple[str, tuple[str, ...]]:
    """Several fields altered together, each value plausible alone: the fields must disagree or the
    record must stay a state the model can run."""
    g = record.get
    n = _n(record)
    if kind == "time_after_solver":
        g("time").values = [g("solver_t").values[0] + rng.choice((1e-9, 1e-3, 1.0))]
        return kind, ("time", "solver_t")
    if kind == "solver_old_after_solver":
        g("solver_t_old").values = [g("solver_t").values[0] + rng.choice((1e-12, 1e-3))]
        return kind, ("solver_t_old", "solver_t")
    if kind == "held_t0_after_time":
        g("held_t0").values = [g("time").values[0] + rng.choice((1e-12, 1e-3, 10.0))]
        return kind, ("held_t0", "time")
    if kind == "held_t0_far_back":
        g("held_t0").values = [g("time").values[0] - rng.choice((1e3, 1e100, 1e200, 1e300))]
        g("held_inputs").values[INPUT_INDEX["vy_support"]] = rng.choice((0.0, 1.0, 100.0))
        g("held_inputs").values[INPUT_INDEX["ay_support"]] = rng.choice((0.0, 1.0, 1e4))
        return kind, ("held_t0", "held_inputs", "time", "state")
    if kind == "bound_before_solver":
        g("t_bound").values = [g("solver_t").values[0] - rng.choice((1e-12, 1e-3, 1.0))]
        return kind, ("t_bound", "solver_t")
    if kind == "start_after_time":
        g("start_time").values = [g("time").values[0] + rng.choice((1e-9, 1.0, 1e10))]
        return kind, ("start_time", "time", "held_t0")
    if kind == "solver_far_ahead":
        g("solver_t").values = [g("time").values[0] + rng.choice((1.0, 1e6, 1e300))]
        return kind, ("solver_t", "solver_t_old", "time", "t_bound")
    if kind == "times_shifted":
        # every time moved by the same offset: a consistent record at another time (accepted)
        shift = rng.choice((-1e6, 1e3, 1e9, 1e15))
        for name in ("start_time", "time", "held_t0", "solver_t", "solver_t_old"):
            g(name).values = [g(name).values[0] + shift]
        return kind, ("start_time", "time", "held_t0", "solver_t", "solver_t_old", "t_bound")
    if kind == "flags":
        for name in ("solver_started", "solver_stepped", "dense_valid"):
            g(name).values = [rng.randrange(2)]
        return kind, ("solver_started", "solver_stepped", "dense_valid", "h_previous", "h_abs")
    if kind == "step_sizes":
        g("h_abs").values = [rng.choice((0.0, 5e-324, 1e-300, 1e300, 1.7e308, -1e-3))]
        g("h_previous").values = [rng.choice((0.0, 5e-324, 1e-300, 1e300, -1e-3, 1e-3))]
        return kind, ("h_abs", "h_previous", "solver_started", "solver_stepped")
    if kind == "phase":
        value = rng.randrange(6)
        g("phase").values = [value]
        g("failed").values = [rng.randrange(2)]
        return kind, ("phase", "failed", "n_state")
    if kind == "n_state_consistent":
        # n_state and every integrator array resized together: the parameters decide n
        _resize_arrays(record, rng.choice([m for m in (0, 1, n - 1, n + 1, 10, 11) if m != n and m >= 0]))
        return kind, ("n_state", "parameters", "phase")
    if kind == "n_state_only":
        g("n_state").values = [rng.choice((n - 1, n + 1, 0, -1, 10, 11, 2**31 - 1, -2**31))]
        return kind, ("n_state", "state")
    if kind == "parameter_out_of_range":
        var = rng.choice(PARAMETERS)
        if var.kind == "Real":
            low, high = var.low, var.high
            x = rng.choice([v for v in (low - abs(low) * 1e-9 - 1e-300 if low is not None else None,
                                        high * (1 + 1e-9) + 1e-300 if high is not None else None,
                                        math.nan, math.inf, -math.inf) if v is not None])
        else:
            x = rng.choice((-1.0, 2.0, 0.5, math.nan))
        g("parameters").values[PARAMETER_INDEX[var.name]] = x
        return kind, ("parameters",)
    if kind == "parameter_combination":
        p = g("parameters").values
        choice = rng.randrange(3)
        if choice == 0:      # rigid camber on a rigid wheel on a rigid support: no velocity freedom
            p[PARAMETER_INDEX["rigid_camber"]], p[PARAMETER_INDEX["tyre"]] = 1.0, 0.0
            p[PARAMETER_INDEX["rigid_lateral"]] = 1.0
        elif choice == 1:    # a camber start with the camber locked
            p[PARAMETER_INDEX["rigid_camber"]], p[PARAMETER_INDEX["psi_0"]] = 1.0, 0.1
        else:                # the hinge below the ground
            p[PARAMETER_INDEX["h_arm"]], p[PARAMETER_INDEX["rake"]] = 0.0, -1.5
            p[PARAMETER_INDEX["R_wheel"]], p[PARAMETER_INDEX["trail"]] = 0.001, 10.0
        return kind, ("parameters", "n_state")
    if kind == "parameter_in_range":
        # a valid value of the same size of state: accepted, the model must run or discard
        var = rng.choice([v for v in PARAMETERS if v.kind == "Real" and v.name not in ("psi_0",)])
        low = var.low if var.low is not None else -1e3
        high = var.high if var.high is not None else 1e3
        x = rng.choice((low, high, rng.uniform(low, high)))     # ranges are inclusive
        g("parameters").values[PARAMETER_INDEX[var.name]] = x
        return kind, ("parameters",)
    if kind == "parameter_changes_n":
        p = g("parameters").values
        name = rng.choice(("tyre", "rigid_lateral", "rigid_camber"))
        p[PARAMETER_INDEX[name]] = 1.0 - p[PARAMETER_INDEX[name]]
        return kind, ("parameters", "n_state")
    if kind == "input_out_of_range":
        var = rng.choice(INPUTS)
        fieldname = rng.choice(("inputs", "last_inputs", "held_inputs"))
        g(fieldname).values[INPUT_INDEX[var.name]] = rng.choice(
            (var.high * 1.5 + 1, (var.low or 0.0) - abs(var.high) - 1, math.nan, math.inf))
        return kind, (fieldname,)
    if kind == "input_edges":
        # every input at an end of its range, as set, held and last taken: the solver's last step was
        # taken with other inputs, so refused (the reachable way there, fmi2SetReal, is reachable_inputs)
        for var in INPUTS:
            x = rng.choice((var.low, var.high))
            for fieldname in ("inputs", "last_inputs", "held_inputs"):
                g(fieldname).values[INPUT_INDEX[var.name]] = x
        g("inputs_set").values = [rng.randrange(2) for _ in g("inputs_set").values]
        return kind, ("inputs", "last_inputs", "held_inputs", "state")
    if kind == "state_range":
        s = g("state").values
        if s:     # an angle near the model's range |delta|, |psi| <= 1.3 rad, in any component
            s[rng.randrange(len(s))] = rng.choice((1.29, -1.29, 1.31, -1.31, 1.3, math.pi))
        return kind, ("state",)
    if kind == "state_huge":
        s = g("state").values
        k = rng.randrange(len(s)) if s else 0
        if s:
            s[k] = rng.choice((1e10, 1e100, 1e150, 1e200, 1e300, -1e300))
        return kind, ("state", "time", "held_t0", "held_inputs")
    if kind == "solver_arrays_huge":
        name = rng.choice(("y", "f", "y_old", "K", "F"))
        arr = g(name).values
        if arr:
            for _ in range(rng.randrange(1, 4)):
                arr[rng.randrange(len(arr))] = rng.choice((1e10, 1e100, 1e300, -1e300, 1.7e308))
        return kind, (name,)
    if kind == "impulses":
        for name in ("impulse", "pending_impulse"):
            g(name).values = [rng.choice((0.0, 1e308, -1e308, 1.0)), rng.choice((0.0, 1e308, -1.0))]
        return kind, ("impulse", "pending_impulse")
    if kind == "counters":
        g("n_rhs").values = [rng.choice((-1.0, 1e299, 1e300, 2**53, math.nan, 0.5))]
        return kind, ("n_rhs",)
    if kind == "reachable_inputs":
        # a master set inputs within their ranges since the last step: a state the model is in
        # (after initialization each is marked set; before, the integrator will start from them)
        stepping = g("phase").values[0] in (2, 3, 4)
        for var in rng.sample(INPUTS, rng.randrange(1, 4)):
            g("inputs").values[INPUT_INDEX[var.name]] = rng.uniform(var.low, var.high) / rng.choice((1, 10, 1000))
            g("inputs_set").values[INPUT_INDEX[var.name]] = int(stepping)
        return kind, ()
    if kind == "reachable_bookkeeping":
        # what only says how the state was reached: a parameter set to its own value, more evaluations
        # so far, a lift-off message pending, an earlier start of a run that came to the same state
        stepping = g("phase").values[0] in (2, 3, 4)     # counts and lift-off exist only after initialization
        choice = rng.choice((0, 1, 2, 3) if stepping else (0, 3))
        if choice == 0:
            g("changed").values[rng.randrange(len(PARAMETERS))] = 1
        elif choice == 1:
            g("n_rhs").values = [g("n_rhs").values[0] + rng.choice((1.0, 12.0, 1e6, 2.0**40))]
        elif choice == 2:
            g("lifted_off").values = [1 - g("lifted_off").values[0]]
        else:
            g("start_time").values = [g("start_time").values[0] - rng.choice((1e-3, 1.0, 100.0))]
        return kind, ()
    if kind == "reachable_stale":
        # the dense-output stages and the interpolant of an earlier step, unread until the next dense
        # output recomputes them (dense_valid = 0)
        n = _n(record)
        if n and g("dense_valid").values[0] == 0:
            k = rng.randrange(13 * n, 16 * n)
            g("K").values[k] = rng.choice((1.0, -1e3, 1e10))
            g("F").values[rng.randrange(7 * n)] = rng.choice((1.0, -1e3, 1e10))
        return kind, ()
    raise ValueError(kind)


# the records an independent review found accepted and then failing (issue 30) and those the
# accepted-then-Discard detector found: each a deterministic edit of a scenario's record, which the
# decoder must refuse naming one of the fields (fixtures of tests/test_fuzz.py)
CRAFTED: dict[str, tuple[str, tuple[str, ...]]] = {      # name: (scenario, a refusal quotes one of)
    "h_abs 1e300, t_bound = solver_t": ("rigid", ("h_abs", "t_bound")),
    "impulse 1e300": ("rigid", ("impulse",)),
    "input_edges 531304337": ("rigid", ("K", "held_inputs", "last_inputs", "inputs")),
    "parameter_in_range 1875055876": ("tyre", ("K", "parameters")),
    "input_edges 220138285": ("tyre", ("K", "held_inputs", "last_inputs", "inputs")),
    "input_edges 457495900": ("elastic", ("K", "held_inputs", "last_inputs", "inputs")),
    "input_edges 768510971": ("moving", ("K", "held_inputs", "last_inputs", "inputs")),
}


def crafted(blob: bytes, name: str) -> Mutation:
    """The crafted record ``name`` of CRAFTED from its scenario's record."""
    names = CRAFTED[name][1]
    if name == "h_abs 1e300, t_bound = solver_t":
        record = parse(blob)
        record.get("h_abs").values = [1e300]
        record.get("t_bound").values = list(record.get("solver_t").values)
        return Mutation(name, record.encode(), names, record=record)
    if name == "impulse 1e300":
        record = parse(blob)
        record.get("impulse").values = [1e300, 0.0]
        return Mutation(name, record.encode(), names, record=record)
    kind, seed = name.split()
    return replace(mutate(blob, kind, None, int(seed)), label=name, names=names)


SEMANTIC = ("time_after_solver", "solver_old_after_solver", "held_t0_after_time", "held_t0_far_back",
            "bound_before_solver", "start_after_time", "solver_far_ahead", "times_shifted", "flags", "step_sizes",
            "phase", "n_state_consistent", "n_state_only", "parameter_out_of_range", "parameter_combination",
            "parameter_in_range", "parameter_changes_n", "input_out_of_range", "input_edges", "state_range",
            "state_huge", "solver_arrays_huge", "impulses", "counters", "reachable_inputs",
            "reachable_bookkeeping", "reachable_stale")
REACHABLE = tuple(kind for kind in SEMANTIC if kind.startswith("reachable"))   # must be accepted
RECORD_LEVEL = ("append_bytes", "append_field", "truncate_resigned", "version", "size_header", "magic")


def mutate(blob: bytes, kind: str, target: str | None, seed: int) -> Mutation:
    """The mutation ``kind`` of a valid record (on field ``target`` where it takes one), seeded."""
    rng = random.Random(seed)
    record = parse(blob)
    if kind == "value":
        what = _value_mutation(record, rng, target)
        return Mutation(f"{target} {what}", record.encode(), (target,), record=record)
    if kind in STRUCTURAL:
        what, names = _structural_mutation(record, rng, target, kind)
        return Mutation(f"{target} {what}", record.encode(), names, record=record)
    if kind == "crafted":
        return crafted(blob, target)
    if kind in SEMANTIC:
        what, names = _semantic(record, rng, kind)
        return Mutation(what, record.encode(), names, record=record)
    last = NAMES[-1]
    if kind == "append_bytes":
        record.extra = bytes(rng.randrange(256) for _ in range(rng.choice((1, 7, 8, 64))))
        return Mutation(kind, record.encode(), (last,), record=record)
    if kind == "append_field":
        record.fields.append(Field(len(NAMES), 0, 0, 1, [1.0]))
        return Mutation(kind, record.encode(), (last,), record=record)
    if kind == "truncate_resigned":
        payload_size = sum(FIELD.size + len(f.data()) for f in record.fields)
        cut = rng.randrange(payload_size)
        spans = field_offsets(record)
        names = tuple(name for start, end, name in spans if start <= cut <= end)
        full = record.encode()
        payload = full[HEADER.size:HEADER.size + cut]
        data = HEADER.pack(record.magic, record.version, len(payload), zlib.crc32(payload)) + payload
        return Mutation(f"{kind} at {cut}", data, names, record=record)
    if kind == "version":
        record.version = rng.choice((0, 1, record.version ^ 1, 0xFFFFFFFF, record.version + 1))
        return Mutation(kind, record.encode(), (), ("format version",), record=record)
    if kind == "size_header":
        true = sum(FIELD.size + len(f.data()) for f in record.fields)
        record.size = rng.choice((0, true - 1, true + 1, 0xFFFFFFFF, 0x7FFFFFFF))
        return Mutation(kind, record.encode(), (), ("truncated or padded",), record=record)
    if kind == "magic":
        record.magic = bytearray(record.magic)
        record.magic[rng.randrange(16)] ^= 1 << rng.randrange(8)
        record.magic = bytes(record.magic)
        return Mutation(kind, record.encode(), (), ("not a serialized Castor FMU state",), record=record)
    raise ValueError(kind)


def structured_cases(scenarios: tuple[str, ...], seed: int) -> list[dict]:
    """Every (field, value or structural mutation) on the first scenario, the semantic and
    record-level mutations several times on each, and a seeded sample of the rest on the others."""
    rng = random.Random(seed)
    cases: list[dict] = []
    first, *others = scenarios
    for name in NAMES:
        for kind in ("value", "value", "value", *STRUCTURAL):
            cases.append({"scenario": first, "mutation": kind, "target": name, "seed": rng.randrange(2**31)})
    for scenario in scenarios:
        for kind in SEMANTIC:
            for _ in range(3 if scenario == first else 2):
                cases.append({"scenario": scenario, "mutation": kind, "target": None, "seed": rng.randrange(2**31)})
        for kind in RECORD_LEVEL:
            cases.append({"scenario": scenario, "mutation": kind, "target": None, "seed": rng.randrange(2**31)})
    for scenario in others:
        for _ in range(40):
            kind = rng.choice(("value", "value", *STRUCTURAL))
            cases.append({"scenario": scenario, "mutation": kind, "target": rng.choice(NAMES),
                          "seed": rng.randrange(2**31)})
    return cases


def raw_corruptions(blob: bytes, count: int, seed: int) -> list[tuple[str, bytes]]:
    """Truncations and bit flips of a real record, not re-signed: the header or the CRC refuses them."""
    rng = random.Random(seed)
    out = []
    for _ in range(count):
        how = rng.choice(("truncate", "bitflip", "bitflips", "byte", "append"))
        if how == "truncate":
            cut = rng.randrange(len(blob))
            out.append((f"truncate {cut}", blob[:cut]))
        elif how == "append":
            out.append(("append", blob + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))))
        else:
            data = bytearray(blob)
            for _ in range(1 if how == "bitflip" else rng.randrange(2, 9)):
                k = rng.randrange(len(data))
                if how == "byte":
                    data[k] = (data[k] + rng.randrange(1, 256)) % 256
                else:
                    data[k] ^= 1 << rng.randrange(8)
            out.append((f"{how}", bytes(data)))
    return out
