"""The ``castor`` command line: build, simulate, sweep, paper figures, stability maps, planar model.

Errors a user can make (a bad option, a value out of range, an unwritable path, a file that is no
FMU) are one line on stderr and exit status 2, found before any work is done where they can be;
the project's own error types are caught (CliError, castor.spec.errors, FmuError, OutputError),
anything else is a bug and shows its traceback. Ctrl-C ends a command with ``castor: interrupted``
and exit status 130, leaving no partial file (every file is written under a temporary name and
renamed); SIGTERM takes the same path and ends with ``castor: terminated`` and exit status 143, its
temporary files removed too. Warnings are one line each, ``castor: warning: ...``, each once per command.
"""

from __future__ import annotations

import argparse
import math
import os
import pathlib
import re
import signal
import sys
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from castor.io.csv_files import OutputError, check_output_path, write_columns
from castor.version import __version__
from castor.spec.defaults import DEFAULT_EXPERIMENT, NATIVE_PATHS, REPORT_PATH

if TYPE_CHECKING:                  # the CLI imports its commands' modules lazily (a fast --help)
    from castor.cosim.systems import VehicleSystem

DEFAULT_FIGURE_SPEEDS = "0:40:41"
FIGURE_4_5_COLUMNS = ("time", "delta", "fit", "fit_error", "residual_contact", "residual_slip")
MAX_VALUES = 10_000          # --values of one sweep (each is a curve)
EPILOG = """\
examples:
  castor build                                    # build/Castor.fmu
  castor build --native                           # build/CastorNative.fmu (no Python needed in the host)
  castor build --native --fmi 3                   # build/CastorNative3.fmu (FMI 3.0)
  castor simulate --set sigma=60 --set v=30 --stop-time 2 --out run.csv --plot run.png
  castor figure 6 --method both --out out/fig6.csv --plot out/fig6.png
  castor figure all --method eig --out out/figs.csv --plot out/figs.png
  castor figure somieski --out out/somieski.csv --plot out/somieski.png
  castor sweep --param sigma --values 0,30 --set tyre=1 --set F_load=2000 --out out/tyre.csv
  castor sweep --param K_camber --values 22e3,45e3,60e3 --speeds 0:40:41 --method fit \\
               --out out/kc.csv --workers 2
  castor sweep --param sigma --values 30,60 --speeds 5:40:8 --method fit --out s.csv \\
               --scheduler tcp://127.0.0.1:8786
  castor map --speeds 1:40:40 --sigmas 0:150:31 --out out/map.csv --plot out/map.png
  castor planar --speeds 5,20,40
  castor atlas --vary sigma=10:120:30 --vary trail=0.05:0.2:30 --speeds 0:80:100 --out atlas.nc
  castor plot-atlas atlas.nc --x trail --y sigma --at v=40 --plot atlas_v40.png
  castor robust --gear gear.toml --tolerances examples/tolerances.toml --speeds 0:80:100 --samples 10000
  castor critical --set trail=0.12 --set m_arm=25 --set m_wheel=12 --set sigma=15 --fix sigma --up-to 80
  castor params damping                           # the catalogue: names, units, defaults, ranges
  castor params --set trail=0.12 --write gear.toml && castor critical --gear gear.toml
  castor report --out docs/reproduction.md
  castor limit-cycle --param v --range 5:80 --set tyre=1 --set rigid_camber=true ... --out lc.csv --plot lc.png
  castor cosim out/nose_gear_stable.ssp --write-system NoseGearStable      # write the SSP (FMUs in build/)
  castor cosim out/ngs_native.ssp --write-system NoseGearStable --native   # C FMUs only: no Python in the host
  castor cosim out/nose_gear_stable.ssp --master loop --step 1e-3 --out run.csv --plot run.png
"""
# options whose value may start with a minus sign but is no plain number: '--values -10,30'
LIST_OPTIONS = ("--values", "--speeds", "--sigmas", "--range")
NEGATIVE_VALUE = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage block): 'castor sweep: error: ... (see castor sweep -h)'."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} -h)\n")

    def parse_args(self, args: Sequence[str] | None = None,       # type: ignore[override]
                   namespace: argparse.Namespace | None = None) -> argparse.Namespace:
        """As argparse's, but an unrecognized argument is reported by its subcommand's parser, whose
        help lists the options it takes ('castor figure: error: ... (see castor figure -h)')."""
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            commands = next((a.choices for a in self._actions if isinstance(a, argparse._SubParsersAction)), {})
            parser = commands.get(str(getattr(parsed, "command", "")), self)
            parser.error(f"unrecognized arguments: {' '.join(extras)}")
        return parsed


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """'--values -10,30' as '--values=-10,30': argparse takes '-10,30' for an option (only plain
    negative numbers pass as values)."""
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        if args[i] in LIST_OPTIONS and i + 1 < len(args) and NEGATIVE_VALUE.match(args[i + 1]):
            out.append(f"{args[i]}={args[i + 1]}")
            i += 2
            continue
        out.append(args[i])
        i += 1
    return out


def _parse_sets(items: Sequence[str]) -> tuple[dict[str, float | bool], dict[str, float]]:
    """--set NAME=VALUE items split into (parameters, inputs)."""
    from castor.spec.parameters import Parameters
    from castor.spec.variables import INPUT_NAMES, by_name, closest_names, typed_value

    params: dict[str, float | bool] = {}
    inputs: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise CliError(f"--set {item!r} is malformed: allowed NAME=VALUE")
        if name in INPUT_NAMES:
            target = inputs
        elif name in Parameters.names():
            target = params
        else:
            raise CliError(f"--set {item!r}: unknown parameter or input '{name}'; "
                           f"{closest_names(name, Parameters.names() + INPUT_NAMES)}")
        try:
            target[name] = typed_value(by_name(name), text)
        except ValueError as exc:
            raise CliError(f"--set {item!r}: {exc}") from None
    return params, inputs


def _check_inputs(inputs: dict[str, float]) -> None:
    """The FMU's inputs in their catalogue ranges, refused before it starts, as parameters are (the FMU
    would refuse them at t = 0; a sweep checks its operating point instead)."""
    from castor.spec.variables import by_name, in_range, range_text
    for name, value in inputs.items():
        if not in_range(by_name(name), float(value)):
            raise CliError(f"input '{name}' = {value!r} is invalid: allowed {range_text(by_name(name))}")


def _parse_values(text: str, parameter: str | None = None) -> list[float]:
    """--values A,B,C: finite numbers, at most MAX_VALUES, each in the catalogue range of ``parameter``."""
    items = text.split(",")
    if not text.strip():
        raise CliError("--values is empty: allowed comma-separated numbers")
    if len(items) > MAX_VALUES:
        raise CliError(f"--values has {len(items)} values: allowed at most {MAX_VALUES} (each is a curve)")
    if any(not x.strip() for x in items):
        raise CliError(f"--values {text!r} is malformed: an empty item; allowed comma-separated numbers")
    try:
        values = [float(x) for x in items]
    except ValueError:
        raise CliError(f"--values {text!r} is malformed: allowed comma-separated numbers") from None
    if not all(math.isfinite(x) for x in values):
        raise CliError(f"--values {text!r} is invalid: allowed finite numbers")
    if parameter is not None:
        from castor.spec.variables import by_name, in_range, range_text
        var = by_name(parameter)
        for x in values:
            if not in_range(var, x):
                raise CliError(f"--values {text!r} is invalid: {parameter} = {x:g}; allowed {range_text(var)}")
    return values


def _param_name(name: str, option: str = "--param") -> str:
    """A parameter name, or CliError with the closest names (the speed v: where it is given instead)."""
    from castor.spec.parameters import Parameters
    from castor.spec.variables import closest_names
    if name == "v" and option == "--param":
        raise CliError("--param v: the speed is no parameter of a sweep; give the speeds with --speeds "
                       "START:STOP:COUNT or A,B,C [m/s]")
    if name == "v":
        raise CliError(f"{option} v: the speed is no parameter to solve for; the band edges are the critical "
                       "speeds, and --up-to V [m/s] the speed a --fix parameter must keep the gear stable to")
    if name not in Parameters.names():
        raise CliError(f"{option} {name}: unknown parameter '{name}'; {closest_names(name, Parameters.names())}")
    return name


def _sweep_load(inputs: dict[str, float]) -> float:
    """The vertical load F_load [N] of a sweep's --set items and gear file; the other inputs do not apply."""
    other = sorted(set(inputs) - {"F_load"})
    if other:
        raise CliError(f"the input {other[0]} (of --set or the --gear file) does not apply to a sweep: allowed "
                       "parameters and F_load (the speed is swept)")
    return float(inputs.get("F_load", 0.0))


def _settings(args: argparse.Namespace) -> tuple[dict[str, float | bool], dict[str, float]]:
    """(parameters, inputs) of --gear, a preset or a gear file (its changes from the defaults and its
    inputs, e.g. Somieski's normal force), with the --set items on top."""
    from castor.spec.errors import CastorError
    from castor.spec.presets import gear
    try:
        gear_parameters, gear_inputs = gear(getattr(args, "gear", "table1"))
    except ValueError as exc:       # an unknown preset; a gear file's errors are GearFileError (one line)
        if isinstance(exc, CastorError):
            raise
        raise CliError(str(exc)) from None
    params, inputs = _parse_sets(getattr(args, "set", []))
    return {**gear_parameters, **params}, {**gear_inputs, **inputs}


def _gear_title(args: argparse.Namespace) -> str:
    """The gear as the plots' titles name it (castor.analysis.labels.gear_label): the --gear preset and
    the parameters and inputs that --set changes from it, with their units."""
    from castor.analysis.labels import gear_changes, gear_label
    from castor.spec.presets import gear
    from castor.spec.variables import by_name
    name = getattr(args, "gear", "table1")
    params, inputs = _settings(args)            # the gear and the --set items checked (one-line errors)
    gear_parameters, gear_inputs = gear(name)
    reference = {**_base_parameters(gear_parameters).as_dict(), **{n: by_name(n).start for n in inputs},
                 **gear_inputs}
    current = {**_base_parameters(params).as_dict(), **inputs}
    order = [item.partition("=")[0].strip() for item in getattr(args, "set", [])]      # as the user gave them
    changes = gear_changes(reference, current)
    return gear_label(name, dict(sorted(changes.items(), key=lambda kv: order.index(kv[0]) if kv[0] in order
                                        else len(order))))


def _base_parameters(params: dict):
    from castor.spec.parameters import Parameters
    return Parameters().replace(**params)


def _fmu_path(args: argparse.Namespace) -> pathlib.Path:
    from castor.spec.defaults import DEFAULT_FMU_PATH
    from castor.host.runner import check_fmu_file
    from castor.spec.errors import ArgumentError
    path = pathlib.Path(args.fmu or DEFAULT_FMU_PATH)
    if not path.is_file():
        raise CliError(f"Castor.fmu not found at {path}: run 'castor build' first (or pass --fmu)")
    try:
        return check_fmu_file(path)
    except ArgumentError as exc:
        raise CliError(f"--fmu {path}: {exc}") from None


def _speeds(text: str, option: str = "--speeds") -> np.ndarray:
    from castor.analysis.sweep import parse_speeds
    return parse_speeds(text, option)


def _check_outputs(outs: Sequence[str | None], plots: Sequence[str | None] = (), csv: bool = False) -> None:
    """Check every --out (a .csv file when a metadata JSON goes beside it) and --plot before any work."""
    for out in outs:
        if out is not None:
            suffix = pathlib.Path(out).suffix.lower()
            if suffix not in ("", ".csv"):          # matplotlib's formats only then (a slow import)
                from castor.analysis.plots import plot_formats
                if suffix in plot_formats():
                    raise CliError(f"--out {out} is a plot's name: allowed a CSV file (the plot goes to --plot)")
            check_output_path(out, "--out", (".csv",) if csv else None)
    if any(plots):
        from castor.analysis.plots import plot_formats
        for plot in plots:
            if plot:
                check_output_path(plot, "--plot", plot_formats())


def _positive(value: float, option: str, unit: str = "s") -> float:
    if not (math.isfinite(value) and value > 0):
        raise CliError(f"{option} {value!r} is invalid: allowed a finite number > 0 [{unit}]")
    return value


def _workers(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise CliError(f"--workers {args.workers} is invalid: allowed >= 1")
    if hasattr(args, "connect_timeout"):
        _positive(args.connect_timeout, "--connect-timeout")


def _sweep_size(n_curves: int, n_speeds: int, method: str, what: str) -> None:
    from castor.analysis.sweep import check_sweep_size
    from castor.spec.errors import ArgumentError
    try:
        check_sweep_size(n_curves, n_speeds, method)
    except ArgumentError as exc:
        raise CliError(f"{what}: {exc}") from None


# ---------------------------------------------------------------- commands
def cmd_build(args: argparse.Namespace) -> int:
    from castor.build import builder
    from castor.native.toolchain import CompileError
    from castor.spec.defaults import DEFAULT_FMU_PATH
    if args.fmi != 2 and not args.native:
        raise CliError(f"--fmi {args.fmi} needs --native: Castor.fmu (pythonfmu) is FMI 2.0 only")
    if args.fmi != 2 and getattr(args, "vehicle", False):
        raise CliError(f"--vehicle with --fmi {args.fmi} is invalid: the vehicle's FMUs are FMI 2.0 only "
                       "(allowed with --fmi 2)")
    out = args.out or (NATIVE_PATHS[args.fmi] if args.native else DEFAULT_FMU_PATH)
    check_output_path(out, "--out")
    try:
        if args.native:
            path = builder.build_native_fmu3(out) if args.fmi == 3 else builder.build_native_fmu(out)
        else:
            path = builder.build_fmu(out)
        print(path)
        if args.chassis:
            print(builder.build_chassis_fmu(path.with_name("Chassis.fmu")))
        if getattr(args, "vehicle", False):       # (a Namespace built by a script may lack it)
            print(builder.build_vehicle_native_fmu(path.with_name("VehicleNative.fmu")) if args.native
                  else builder.build_vehicle_fmu(path.with_name("Vehicle.fmu")))
    except CompileError as exc:
        raise CliError(f"castor build: {exc}") from None
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from castor.host.runner import MAX_STEPS, CastorFMU, plan_steps
    params, inputs = _settings(args)
    base = _base_parameters(params)            # validate before starting the FMU
    _check_inputs(inputs)
    stop, step = _positive(args.stop_time, "--stop-time"), _positive(args.step, "--step")
    if step > stop:
        raise CliError(f"--step {step:g} is longer than --stop-time {stop:g}: allowed a step <= the stop time [s]")
    n_steps = stop / step                        # inf for a subnormal step
    if n_steps <= 2 * MAX_STEPS:
        n_full, last = plan_steps(0.0, stop, step)
        n_steps = n_full + (last > 0)
    if n_steps > MAX_STEPS:
        raise CliError(f"--stop-time {stop:g} with --step {step:g} is {n_steps:.3g} communication steps: "
                       f"allowed at most {MAX_STEPS:.0e} (about a minute, a 430 MB CSV); a longer step or a "
                       "shorter run")
    _check_outputs([args.out], [args.plot])
    fmu_path = _fmu_path(args)
    if base.tyre:
        from castor.physics.operating_point import low_speed_warning
        from castor.spec.variables import by_name
        speed = inputs.get("v", by_name("v").start)
        assert speed is not None        # an input's start value is a number
        low_speed_warning(base, [speed])
    from castor.progress import progress_bar
    # a bar for runs over a few seconds (~60 us per step), updated every 1 % of the steps
    chunk = max(1, n_steps // 100)
    with CastorFMU(fmu_path) as fmu, progress_bar(n_steps, not args.quiet and n_steps > 50_000, "simulate",
                                                   unit="step") as bar:
        result = fmu.run(parameters=params, inputs=inputs, stop_time=stop, step_size=step,
                         on_step=lambda k: bar.update(chunk) if k % chunk == 0 else None)
    names = list(result.data)
    out = write_columns(args.out, ["time", *names], [result.t, *(result.data[n] for n in names)])
    if args.plot:
        from castor.analysis.plots import plot_response_fit
        from castor.analysis.fit import fit_damped_sine
        fit = fit_damped_sine(result.t, result["delta"])
        stopped = None if result.error is None and result.ok else str(result.error or "the run did not finish")
        plot_response_fit(result.t, result["delta"], fit, (0.1, args.stop_time),
                          title=f"{_gear_title(args)}: steer response and eq. 23 fit", path=args.plot,
                          stopped=stopped.splitlines()[0] if stopped else None)
    if result.error is not None or not result.ok:
        raise CliError(f"the FMU stopped at t = {result.t[-1] if len(result.t) else 0:g} s: "
                       f"{result.error} (partial result written to {out})")
    print(out)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from castor.analysis.sweep import sweep
    params, inputs = _settings(args)
    base = _base_parameters(params)
    parameter = _param_name(args.param)
    speeds = _speeds(args.speeds)
    values = _parse_values(args.values, parameter)
    _workers(args)
    _sweep_size(len(values), len(speeds), args.method, "--values x --speeds")
    _check_outputs([args.out], [args.plot], csv=True)
    fmu = _fmu_path(args) if args.method == "fit" and args.fmu else None      # FMU-driven; else in process
    result = sweep(base, parameter, values, speeds, method=args.method, workers=args.workers,
                   scheduler=args.scheduler, fmu_path=fmu, progress=not args.quiet,
                   connect_timeout=args.connect_timeout, F_load=_sweep_load(inputs))
    print(result.to_csv(args.out))
    _print_refusals(result)
    if args.plot:
        from castor.analysis.plots import plot_stability_figure
        from castor.analysis.labels import symbol, unit_text
        unit = unit_text(parameter)
        plot_stability_figure(result, f"{_gear_title(args)}: shimmy mode against speed, one curve per "
                              f"{symbol(parameter)}" + (f" [{unit}]" if unit else ""), path=args.plot)
    return 0


def _figure_4_5(args: argparse.Namespace, number: int) -> None:
    from castor.analysis.fit import fit_damped_sine
    from castor.analysis.plots import plot_residuals, plot_response_fit
    from castor.host.runner import run_fmu
    params, inputs = _settings(args)
    result = run_fmu(_fmu_path(args), parameters=params, inputs=inputs, stop_time=1.0,
                     step_size=1e-3).raise_for_error()
    window = (0.1, 1.0)
    fit = fit_damped_sine(result.t, result["delta"], window=window)
    model = fit.model(result.t) if fit.ok else np.full_like(result.t, math.nan)
    out = write_columns(args.out, FIGURE_4_5_COLUMNS,
                        [result.t, result["delta"], model, result["delta"] - model, result["residual_contact"],
                         result["residual_slip"]])
    print(out)
    print(f"fit: omega_s = {fit.omega_s:.4f} rad/s, zeta = {fit.zeta:.5f}, omega_n = {fit.omega_n:.4f} "
          f"rad/s, misfit = {fit.misfit:.2e}" if fit.ok else f"fit refused: {fit.reason}")
    if args.plot:
        gear = f", {_gear_title(args)}"
        if number == 4:
            plot_response_fit(result.t, result["delta"], fit, window, path=args.plot,
                              title=f"Fig. 4: steer response and eq. 23 fit{gear}")
        else:
            plot_residuals(result.t, result["residual_contact"], result["residual_slip"], path=args.plot,
                           title=f"Fig. 5: constraint residuals{gear}")


SOMIESKI_COLUMNS = ("V", "k_critical_castor", "k_critical_reduced", "omega_critical")


def _figure_somieski(args: argparse.Namespace) -> int:
    """Somieski's nose-gear stability boundary: critical steer damping against speed, root-found on
    the 3D castor with the elastic tyre and on his 3-state model."""
    from castor.analysis.nose_gear import stability_boundary
    from castor.physics.operating_point import TYRE_MIN_SPEED
    speeds = _speeds(args.speeds if args.speeds != DEFAULT_FIGURE_SPEEDS else "10:80:36")
    if np.any(speeds < TYRE_MIN_SPEED):
        raise CliError(f"--speeds {args.speeds!r} is invalid for the nose gear: allowed speeds >= "
                       f"{TYRE_MIN_SPEED:g} m/s (the elastic tyre's minimum speed, docs/model.md section 8.5)")
    _sweep_size(1, len(speeds), "eig", "--speeds")
    _check_outputs([args.out], [args.plot], csv=True)
    points = stability_boundary(speeds)
    out = write_columns(args.out, SOMIESKI_COLUMNS, [[p.V for p in points], [p.k_castor for p in points],
                                                     [p.k_reduced for p in points], [p.omega for p in points]])
    print(out)
    worst = max(abs(p.k_castor - p.k_reduced) / max(abs(p.k_reduced), 1e-9) for p in points)
    print(f"critical damping {min(p.k_castor for p in points):.4g} ... {max(p.k_castor for p in points):.4g} "
          f"N m s/rad over V = {speeds[0]:g} ... {speeds[-1]:g} m/s; 3D castor vs 3-state model: "
          f"largest relative difference {worst:.2e}")
    if args.plot:
        from castor.analysis.plots import plot_somieski_boundary
        plot_somieski_boundary(points, path=args.plot)
    return 0


def _suffixed(path: str | None, number: int, many: bool) -> str | None:
    if path is None or not many:
        return path
    p = pathlib.Path(path)
    return str(p.with_name(f"{p.stem}_fig{number}{p.suffix}"))


def cmd_figure(args: argparse.Namespace) -> int:
    from castor.analysis.figures import FIGURE_NUMBERS
    from castor.analysis.sweep import process_pool
    _workers(args)
    if args.number == "somieski":
        if args.set or args.gear != "table1":
            raise CliError("figure somieski draws Somieski's own gear (docs/tyre.md): --gear and --set do not apply "
                           "(castor critical --gear somieski --set ... studies a changed one)")
        return _figure_somieski(args)
    if args.number == "all":
        numbers = [4, 5, *FIGURE_NUMBERS]
    else:
        try:
            numbers = [int(args.number)]
        except ValueError:
            raise CliError(f"figure {args.number!r} is invalid: allowed 4 to 13, all or somieski") from None
        if not 4 <= numbers[0] <= 13:
            raise CliError(f"figure {numbers[0]} is invalid: allowed 4 to 13, all or somieski")
    many = len(numbers) > 1
    _figure_settings(args, numbers)
    speeds = _speeds(args.speeds)
    methods = ["eig", "fit"] if args.method == "both" else [args.method]
    for method in methods:
        _sweep_size(4, len(speeds), method, "--speeds")          # at most 4 curves per figure
    _check_outputs([_suffixed(args.out, n, many) for n in numbers], [_suffixed(args.plot, n, many) for n in numbers],
                   csv=True)
    if any(n in (4, 5) for n in numbers):
        _fmu_path(args)                  # checked before any figure is drawn
    fmu = _fmu_path(args) if "fit" in methods and args.fmu else None      # FMU-driven fits; else in process
    import contextlib
    import os
    workers = args.workers or ((os.cpu_count() or 1) if "fit" in methods else 1)
    pool = process_pool(workers, fmu_free=fmu is None) if workers > 1 and not args.scheduler else None
    with pool if pool is not None else contextlib.nullcontext():     # an interrupt ends the workers at once
        _figures(args, numbers, many, speeds, methods, fmu, pool)
    return 0


def _figure_settings(args: argparse.Namespace, numbers: Sequence[int]) -> None:
    """The gear and --set checked before any figure is drawn: a --set of a parameter that a figure's
    curves set themselves (figure 6 varies sigma, 11 sets rake and trail) is refused, not overridden."""
    from castor.analysis.figures import figure_spec
    params, inputs = _settings(args)
    base = _base_parameters(params)
    named, _ = _parse_sets(args.set)
    for n in numbers:
        if n in (4, 5):
            continue
        spec = figure_spec(n, base)
        for name in named:
            if any(getattr(curve, name) != getattr(base, name) for curve in spec.curves):
                raise CliError(f"--set {name}: figure {n} sets {name} itself ({spec.parameter} = "
                               f"{', '.join(f'{x:g}' for x in spec.values)}; {spec.note}): allowed another parameter")
    if any(n not in (4, 5) for n in numbers):
        _sweep_load(inputs)              # a sweep: F_load only
    _check_inputs(inputs)


def _figures(args, numbers, many, speeds, methods, fmu, pool) -> None:
    from castor.analysis.figures import figure_spec, figure_sweep, plot_figure
    for n in numbers:
        sub = argparse.Namespace(**vars(args))
        sub.out, sub.plot = _suffixed(args.out, n, many), _suffixed(args.plot, n, many)
        if n in (4, 5):
            _figure_4_5(sub, n)
            continue
        params, inputs = _settings(sub)
        spec = figure_spec(n, _base_parameters(params))
        result = figure_sweep(spec, speeds, methods, workers=args.workers, scheduler=args.scheduler, fmu_path=fmu,
                              progress=not args.quiet, executor=pool, connect_timeout=args.connect_timeout,
                              F_load=_sweep_load(inputs))
        print(result.to_csv(sub.out))
        _print_refusals(result)
        if sub.plot:
            from castor.analysis.figures import figure_title
            plot_figure(spec, result, sub.plot, title=f"{figure_title(spec)}, {_gear_title(args)}")


def _print_refusals(result) -> None:
    """One line: how many points were refused, by reason (the CSV's reason column has the detail)."""
    counts = result.refusals()
    if counts:
        total = sum(counts.values())
        detail = ", ".join(f"{n} {reason}" for reason, n in sorted(counts.items(), key=lambda kv: -kv[1]))
        print(f"{total} of {len(result.rows)} points refused: {detail} (see the reason column)")


def _use_file_backend() -> None:
    """Plots go to files: a backend without a display (the CLI never shows a window)."""
    import matplotlib
    matplotlib.use("Agg")


def cmd_map(args: argparse.Namespace) -> int:
    from castor.analysis.stability_map import stability_map
    from castor.analysis.sweep import parse_grid
    params, inputs = _settings(args)
    base = _base_parameters(params)
    speeds = _speeds(args.speeds)
    sigmas = parse_grid(args.sigmas, "--sigmas", "sigma")
    F_load = _sweep_load(inputs)
    _workers(args)
    _sweep_size(len(sigmas), len(speeds), "eig", "--sigmas x --speeds")
    _check_outputs([args.out], [args.plot], csv=True)
    result = stability_map(base, speeds, sigmas, F_load=F_load, workers=args.workers, progress=not args.quiet)
    print(result.to_csv(args.out))
    _print_refusals(result)
    if args.plot:
        from castor.analysis.plots import plot_stability_map
        plot_stability_map(result.speeds, result.sigmas, result.zeta, result.critical_damping, result.planar_bound,
                           title=f"{_gear_title(args)}: ζ of the least damped mode over (v, σ), ζ = 0 contour",
                           path=args.plot)
    return 0


def cmd_planar(args: argparse.Namespace) -> int:
    from castor.physics.planar import planar_from_parameters
    params, _ = _settings(args)
    base = _base_parameters(params)
    speeds = _speeds(args.speeds)
    if args.k_lateral is not None:
        from castor.spec.variables import by_name, in_range, range_text
        if not in_range(by_name("K_lateral"), args.k_lateral):
            raise CliError(f"--k-lateral {args.k_lateral!r} is invalid: allowed {range_text(by_name('K_lateral'))}")
    pl = planar_from_parameters(base, K_lateral=args.k_lateral)
    print(f"planar castor: m = {pl.m:.4g} kg, J = {pl.J:.4g} kg m2, r^2 = {pl.r_squared:.4g} m2, "
          f"l1 = {pl.l1:.4g} m, l2 = {pl.l2:.4g} m, l = {pl.l:.4g} m, Ky = {pl.Ky:.4g} N/m, "
          f"sigma = {pl.sigma:.4g} N m s/rad")
    print("v [m/s], Routh-Hurwitz stable, minimal sigma eq. 3 [N m s/rad], max Re(root) [1/s]")
    for v in speeds:
        print(f"{v:g}, {pl.routh_hurwitz_stable(float(v))}, {pl.minimal_damping(float(v)):.6g}, "
              f"{pl.roots(float(v)).real.max():.6g}")
    return 0


def _parse_range(text: str, parameter: str) -> tuple[float, float]:
    """--range START:STOP of ``parameter`` (v or a parameter name), both in its catalogue range."""
    from castor.spec.variables import by_name, in_range, range_text
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise CliError(f"--range {text!r} is malformed: allowed START:STOP, e.g. 5:80") from None
    if not (math.isfinite(a) and math.isfinite(b) and a != b):
        raise CliError(f"--range {text!r} is invalid: allowed two different finite numbers")
    var = by_name(parameter)
    for x in (a, b):
        if not in_range(var, x):
            raise CliError(f"--range {text!r} is invalid: {parameter} = {x:g}; allowed {range_text(var)}")
    return a, b


def cmd_limit_cycle(args: argparse.Namespace) -> int:
    from castor.analysis.limit_cycles import ShootingError, brute_force, diagram, write_diagram_csv
    from castor.analysis.sweep import process_pool
    from castor.progress import progress_bar
    params, inputs = _settings(args)
    base = _base_parameters(params)
    F_load = _sweep_load(inputs)
    if args.param != "v":
        _param_name(args.param)
    start, stop = _parse_range(args.range, args.param)
    if args.param != "v" and args.speed is None:
        raise CliError(f"--param {args.param} needs --speed V [m/s] (the speed is held)")
    if args.speed is not None:
        from castor.spec.variables import by_name, in_range, range_text
        if not in_range(by_name("v"), args.speed):
            raise CliError(f"--speed {args.speed!r} is invalid: allowed {range_text(by_name('v'))}")
    if not 2 <= args.points <= 10_000:
        raise CliError(f"--points {args.points} is invalid: allowed 2 ... 10000")
    _positive(args.max_amplitude, "--max-amplitude", "rad")
    if not 0 <= args.brute_force <= 10_000:
        raise CliError(f"--brute-force {args.brute_force} is invalid: allowed 0 ... 10000 speeds")
    if not (math.isfinite(args.duration) and args.duration >= 1.0):     # brute_force's window: the last second
        raise CliError(f"--duration {args.duration!r} is invalid: allowed >= 1 s (the amplitude is max |delta| "
                       "over each run's last second)")
    brute = args.brute_force and args.param == "v"
    if brute and args.brute_force * args.duration > 2 * 3600:
        raise CliError(f"--brute-force {args.brute_force} x --duration {args.duration:g} s is "
                       f"{args.brute_force * args.duration:.3g} s of simulated time per direction: allowed at "
                       "most 7200 s")
    _check_outputs([args.out], [args.plot])
    fmu = _fmu_path(args) if brute else None
    try:
        with progress_bar(args.points + 3, not args.quiet, "limit cycles", unit="orbit") as bar:
            result = diagram(base, args.param, start, stop, v=args.speed, F_load=F_load, n_points=args.points,
                             max_amplitude=args.max_amplitude, seed=args.seed, on_point=lambda p: bar.update())
    except (ShootingError, ValueError) as exc:
        raise CliError(f"limit-cycle: {exc}") from None
    for note in result.notes:
        print(note)
    if fmu is not None:     # brute force
        speeds = np.linspace(min(start, stop), max(start, stop), args.brute_force)
        large = result.down_sweep_rate()    # on the largest stable orbit found, else brute_force's 20 rad/s
        # a bar of the speeds done, up and down; an interrupt closes it, then ends both workers at once
        with process_pool(2) as pool, progress_bar(2 * len(speeds), not args.quiet, "brute force",
                                                   unit="speed") as bar:
            result.brute_force = brute_force(fmu, base, speeds, F_load=F_load, duration=args.duration,
                                             executor=pool, large=large,
                                             on_speed=None if args.quiet else bar.update)
        print(f"brute force: {len(speeds)} speeds up and down through {fmu}, {args.duration:g} s each")
    print(write_diagram_csv(result, args.out))
    counted = f"{len(result.points)} orbits" + (f" and {len(result.brute_force)} brute-force points"
                                                 if result.brute_force else "")
    folds = ", ".join(f"{p.value:.6g}" for p in result.folds)
    print(f"{len(result.rows())} rows ({counted}); " + (f"folds at {folds}" if folds else "no fold") +
          f"; amplitude up to {max(p.amplitude for p in result.points):.4g} rad")
    if args.plot:
        from castor.analysis.labels import symbol
        from castor.analysis.plots import plot_bifurcation_diagram
        held = "" if args.speed is None else f" at v = {args.speed:g} m/s"
        plot_bifurcation_diagram(result, f"{_gear_title(args)}: limit cycles against {symbol(args.param)}{held}",
                                 path=args.plot)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from castor.analysis.report import main as report_main
    check_output_path(args.out, "--out", (".md",))
    if not args.no_figures:           # its figures go to a folder of the report's stem
        out = pathlib.Path(args.out)
        check_output_path(out.parent / out.stem / "fig6.png", "--out (its figure folder)")
    return report_main(["--out", args.out] + (["--no-figures"] if args.no_figures else [])
                       + (["--quiet"] if args.quiet else []))


# ---------------------------------------------------------------- castor params (the catalogue, gear files)
def cmd_params(args: argparse.Namespace) -> int:
    from castor.spec.gear_files import gear_file_text, unit_text
    from castor.spec.variables import INPUTS, PARAMETERS
    params, inputs = _settings(args)
    base = _base_parameters(params)             # the settings are a valid gear before anything is written
    _check_inputs(inputs)
    if args.write is not None:
        check_output_path(args.write, "--write", (".toml",))
        if pathlib.Path(args.write).exists() and not args.force:    # a gear file may hold the user's edits
            raise CliError(f"--write {args.write} exists: a gear file is not replaced unless --force is given")
        from castor.io.csv_files import replaced_atomically
        description = f"written by castor params from --gear {args.gear}" + (
            f" --set {' --set '.join(args.set)}" if args.set else "")
        with replaced_atomically(args.write, newline=None) as f:
            f.write(gear_file_text(base.as_dict(), inputs, description))
        print(args.write)
        return 0
    word = (args.word or "").lower()
    rows = []
    for var in (*PARAMETERS, *INPUTS):
        if word and word not in var.name.lower() and word not in var.description.lower():
            continue
        value = getattr(base, var.name) if var.causality == "parameter" else inputs.get(var.name, var.start)
        low = "" if var.low is None else f"{var.low:g}"
        high = "" if var.high is None else f"{var.high:g}"
        shown = str(value).lower() if isinstance(value, bool) else f"{value:g}"
        default = str(var.start).lower() if isinstance(var.start, bool) else f"{var.start:g}"
        rows.append((var.name, unit_text(var.unit) or "-", shown, default,
                     "true, false" if var.is_boolean else f"{low} ... {high}", var.description))
    if not rows:
        raise CliError(f"castor params {args.word}: no parameter or input has '{args.word}' in its name or "
                       "description")
    head = ("name", "unit", "value", "default", "range", "description")
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head[:-1])]

    def line(cells: Sequence[str]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(cells, [*widths, 0])).rstrip()
    print(line(head))
    for r in rows:
        print(line(r))
    return 0


def _add_params_parser(sub, gear_option) -> None:
    p = sub.add_parser("params", help="the parameters and inputs (name, unit, value, default, range, description); "
                       "--write a gear file of the current settings",
                       epilog="examples: castor params damping; castor params --set sigma=60 --write gear.toml; "
                              "castor critical --gear gear.toml")
    p.add_argument("word", nargs="?", default=None, help="show only the names or descriptions with this word")
    gear_option(p)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="parameter (or input) value; repeatable")
    p.add_argument("--write", default=None, metavar="FILE.toml",
                   help="write a gear file of the settings (--gear, --set): every parameter, and the inputs set")
    p.add_argument("--force", action="store_true",
                   help="let --write replace an existing file (e.g. --gear gear.toml --set ... --write gear.toml)")
    p.set_defaults(func=cmd_params)


# ---------------------------------------------------------------- castor critical (where a gear shimmies)
def _gear_line(args: argparse.Namespace, changes: dict) -> str:
    """'gear table1 with m_arm = 25 kg, trail = 0.12 m' (the changes from the defaults, with units)."""
    from castor.spec.variables import by_name
    def unit(name: str) -> str:
        u = by_name(name).unit
        return "" if u in ("1", "-") else " " + u.replace(".", " ")
    text = ", ".join(f"{k} = {v:g}{unit(k)}" if not isinstance(v, bool) else f"{k} = {str(v).lower()}"
                     for k, v in changes.items())
    return f"gear {getattr(args, 'gear', 'table1')}" + (f" with {text}" if text else " (the defaults)")


def _critical_table(report) -> list[str]:
    """The bands as an aligned table with units."""
    if not report.bands:
        return [f"stable over {report.v_min:g} ... {report.v_max:g} m/s: no unstable speed band"]
    head = ("onset [m/s]", "end [m/s]", "kind", "omega_s onset, end [rad/s]", "f onset, end [Hz]",
            "least zeta [-]", "at [m/s]")
    rows = []
    for b in report.bands:
        onset = f"{b.onset:.6f}" + (" (range start)" if b.open_below else "")
        end = f"{b.end:.6f}" + (" (range end)" if b.open_above else "")
        rows.append((onset, end, b.kind, f"{b.omega_onset:.4g}, {b.omega_end:.4g}",
                     f"{b.omega_onset / (2 * math.pi):.4g}, {b.omega_end / (2 * math.pi):.4g}",
                     f"{b.least_zeta:.4g}", f"{b.v_least_zeta:.4f}"))
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(head)]
    def line(cells: Sequence[str]) -> str:
        return ("  " + "   ".join(c.ljust(w) for c, w in zip(cells, widths))).rstrip()
    return [f"unstable speed bands ({len(rows)}):", line(head), *(line(r) for r in rows)]


def cmd_critical(args: argparse.Namespace) -> int:
    from castor.analysis.critical import (check_request, critical_report, default_speeds, required_value,
                                          verify_by_fit)
    params, inputs = _settings(args)
    base = _base_parameters(params)
    F_load = _sweep_load(inputs)
    speeds = default_speeds(base) if args.speeds is None else _speeds(args.speeds)
    if args.fix is None and (args.up_to is not None or args.margin is not None):
        raise CliError(f"{'--up-to' if args.up_to is not None else '--margin'} needs --fix NAME (the parameter "
                       "to solve for, e.g. --fix sigma)")
    up_to = float(np.max(speeds)) if args.up_to is None else args.up_to
    margin = 0.0 if args.margin is None else args.margin
    if args.fix is not None:
        _param_name(args.fix, "--fix")
        check_request(base, args.fix, up_to, margin, speeds)
    if args.out is not None:
        check_output_path(args.out, "--out", (".json",))
    verify = args.verify == "fit"
    fmu = _fmu_path(args) if verify and args.fmu else None      # FMU-driven fits; else in process (as sweep)
    report = critical_report(base, speeds, F_load=F_load)
    requirement = None if args.fix is None else required_value(base, args.fix, up_to, margin, speeds, F_load)
    checks = verify_by_fit(base, report, fmu, F_load) if verify else ()
    import dataclasses
    report = dataclasses.replace(report, requirement=requirement, fit_checks=checks)
    print(_gear_line(args, report.changes))
    print(f"speeds {report.v_min:g} ... {report.v_max:g} m/s (grid {report.grid_spacing:g} m/s, edges root-found), "
          f"F_load = {F_load:g} N; the linearization about straight rolling")
    for line in _critical_table(report):
        print(line)
    print(f"least zeta over {report.v_min:g} ... {report.v_max:g} m/s: {report.least_zeta:.4g} at "
          f"{report.v_least_zeta:.4f} m/s (dominant mode {report.omega_least_zeta:.4g} rad/s, "
          f"{report.omega_least_zeta / (2 * math.pi):.4g} Hz)")
    if requirement is not None:
        from castor.spec.variables import by_name
        unit = by_name(requirement.parameter).unit.replace(".", " ")
        now = "met" if requirement.met else "not met"
        print(f"for zeta >= {requirement.margin:g} up to {requirement.up_to:g} m/s: {requirement.text()}; now "
              f"{requirement.parameter} = {requirement.current:g} {unit} ({now})")
    if verify and not checks:
        print("fit check: no band edge inside the speeds to confirm (stable throughout, or unstable to the ends)")
    runs = f"{fmu.name} runs" if fmu is not None else "runs in process"
    for c in checks:
        if c.reason:
            print(f"fit check at {c.v_edge:.6f} m/s: refused ({c.reason})")
            continue
        verdict = "confirmed" if c.confirmed else "NOT confirmed"
        zero = f", the fitted zeta's zero at {c.v_fit:.4f} m/s" if c.v_fit is not None else ""
        print(f"fit check at {c.v_edge:.6f} m/s ({runs}, eq. 23): zeta = {c.zeta_fit_below:.4g} at "
              f"{c.v_below:.4g} m/s, {c.zeta_fit_above:.4g} at {c.v_above:.4g} m/s: {verdict}{zero}")
    if args.out is not None:
        from castor.io.csv_files import write_json
        print(write_json(args.out, {"command": "castor critical", "gear": getattr(args, "gear", "table1"),
                                    "set": list(args.set), "castor_version": __version__, **report.to_dict()}))
    return 0


def _add_critical_parser(sub, common) -> None:
    p = sub.add_parser("critical", help="where a gear shimmies: the unstable speed bands, the least damping, "
                       "and with --fix the value of a parameter that keeps it stable",
                       epilog="example: castor critical --set trail=0.12 --set m_arm=25 --set m_wheel=12 "
                              "--set sigma=15 --fix sigma --up-to 80 --out out/critical.json")
    common(p, fmu=False)
    p.add_argument("--fmu", default=None, help="with --verify fit: an FMU (Castor.fmu or CastorNative.fmu) that "
                   "the runs go through, by fmpy (default: the runs in process, on the compiled castor library "
                   "that both FMUs run: the same numbers, faster)")
    p.add_argument("--speeds", default=None, help="START:STOP:COUNT or A,B,C [m/s], increasing: the grid that "
                   "brackets the band edges (default 0:150:301, the catalogue's whole range of v; from 1 m/s with "
                   "tyre=1)")
    p.add_argument("--fix", default=None, metavar="NAME",
                   help="solve for this parameter (sigma, trail, K_lateral, K_steer, ...): the values that keep "
                        "zeta >= --margin up to --up-to")
    p.add_argument("--up-to", type=float, default=None, metavar="V",
                   help="with --fix: the highest speed [m/s] the margin must hold at (default: the top of --speeds)")
    p.add_argument("--margin", type=float, default=None, metavar="ZETA",
                   help="with --fix: the least damping ratio [-] to keep, 0 <= ZETA < 1 (default 0: stable)")
    p.add_argument("--verify", choices=("fit",), default=None,
                   help="fit: confirm each band edge by runs of the castor either side, fitted with eq. 23 (the "
                        "paper's method; in process, or through --fmu PATH)")
    p.add_argument("--out", default=None, help="JSON file of the results, with units")
    p.set_defaults(func=cmd_critical)


# ---------------------------------------------------------------- castor atlas, plot-atlas (design-space atlases)
def _atlas_extra(what: str) -> None:
    """CliError naming the [atlas] extra when its packages are missing."""
    import importlib.util
    missing = [m for m in ("xarray", "h5netcdf", "zarr") if importlib.util.find_spec(m) is None]
    if missing:
        raise CliError(f"{what} needs {', '.join(missing)}: pip install 'castor-shimmy[atlas]'")


def _parse_at(items: Sequence[str]) -> dict[str, float]:
    at: dict[str, float] = {}
    for item in items:
        name, sep, text = item.partition("=")
        try:
            if not sep or not name.strip():
                raise ValueError
            at[name.strip()] = float(text)
            if not math.isfinite(at[name.strip()]):
                raise CliError(f"--at {item!r} is invalid: allowed NAME=VALUE with a finite VALUE (the grid "
                               "value nearest it is taken)")
        except ValueError:
            raise CliError(f"--at {item!r} is malformed: allowed NAME=VALUE (a dimension of the atlas)") from None
    return at


def _plot_atlas(path, x: str | None, y: str | None, at: dict[str, float], quantity: str | None, plot: str) -> str:
    from castor.analysis.atlas import open_atlas
    from castor.analysis.atlas_plots import atlas_slice, plot_atlas_slice
    ds = open_atlas(path)
    dims = list(ds["zeta"].dims)
    x = x or dims[0]
    y = y or next((d for d in dims if d != x and d not in at), None)
    if y is None:
        raise CliError(f"--y: no dimension left for a 2-D slice: this atlas has {', '.join(dims)}, --x is {x} and "
                       f"--at holds {', '.join(at)}: allowed a --y among them (hold one fewer with --at)")
    plot_atlas_slice(atlas_slice(ds, x, y, at, quantity), path=plot)
    return plot


def cmd_atlas(args: argparse.Namespace) -> int:
    from castor.analysis.atlas import MAX_AXES, AtlasSpec, _check_output, check_axes, compute_atlas, parse_vary
    params, inputs = _settings(args)
    base = _base_parameters(params)
    F_load = _sweep_load(inputs)
    if not args.vary:
        raise CliError(f"--vary NAME=START:STOP:COUNT is needed: 1 to {MAX_AXES} parameters to vary (e.g. --vary "
                       "sigma=10:120:30)")
    if len(args.vary) > MAX_AXES:
        raise CliError(f"--vary given {len(args.vary)} times: allowed 1 to {MAX_AXES} parameters")
    axes = tuple(parse_vary(item) for item in args.vary)
    speeds = _speeds(args.speeds)
    check_axes(axes, len(speeds))
    for a in axes:
        if a.name in params and a.name in {i.partition("=")[0].strip() for i in args.set}:
            raise CliError(f"--set {a.name} and --vary {a.name}: allowed one of them")
    _workers(args)
    if args.chunk_points < 1:
        raise CliError(f"--chunk-points {args.chunk_points} is invalid: allowed >= 1")
    out = pathlib.Path(args.out)
    _check_output(out)
    if out.suffix.lower() == ".zarr":
        import importlib.util
        if importlib.util.find_spec("dask") is None:
            raise CliError("--out .zarr needs dask: pip install 'castor-shimmy[atlas]'")
        if out.exists() and not (out.is_dir() and ((out / "zarr.json").is_file() or (out / ".zgroup").is_file())):
            raise CliError(f"--out {out} exists and is no Zarr store: refusing to replace it")
    else:
        check_output_path(out, "--out", (".nc",))
    _check_outputs([], [args.plot])
    if args.at and not args.plot:
        raise CliError("--at needs --plot (the slice to draw)")
    _atlas_extra("castor atlas")
    spec = AtlasSpec(base, axes, speeds, F_load, getattr(args, "gear", "table1"), args.chunk_points)
    summary = compute_atlas(spec, out, workers=args.workers or 1, scheduler=args.scheduler,
                            connect_timeout=args.connect_timeout, progress=not args.quiet)
    print(out)
    print(f"{summary['points']} points in {summary['chunks']} chunks, {summary['wall_time_s']:.3g} s "
          f"({summary['execution']}); {summary['points_refused']} refused, "
          f"{summary['points_no_oscillatory_mode']} without an oscillatory mode")
    if args.plot:
        print(_plot_atlas(out, args.x, args.y, _parse_at(args.at), args.of, args.plot))
    return 0


def cmd_plot_atlas(args: argparse.Namespace) -> int:
    _atlas_extra("castor plot-atlas")
    path = pathlib.Path(args.atlas)
    if not path.exists():
        raise CliError(f"atlas {path} not found")
    _check_outputs([], [args.plot])
    print(_plot_atlas(path, args.x, args.y, _parse_at(args.at), args.of, args.plot))
    return 0


def _add_atlas_parsers(sub, common, parallel) -> None:
    from castor.analysis.atlas import CHUNK_POINTS, MAX_AXES, SLICE_QUANTITIES as QUANTITIES
    p = sub.add_parser("atlas", help=f"a design-space atlas: the dominant mode over 1 to {MAX_AXES} parameters and "
                       "speed, and the critical speeds, to netCDF or Zarr",
                       epilog="example: castor atlas --vary sigma=10:120:30 --vary trail=0.05:0.2:30 --speeds 0:80:100 "
                              "--out atlas.nc --plot atlas.png")
    common(p, fmu=False)
    p.add_argument("--vary", action="append", default=[], metavar="NAME=START:STOP:COUNT",
                   help=f"a parameter and its values (START:STOP:COUNT or A,B,C, increasing); 1 to {MAX_AXES} of them")
    p.add_argument("--speeds", default="0:80:81", help="START:STOP:COUNT or A,B,C [m/s], increasing (default 0:80:81)")
    p.add_argument("--out", required=True, help="the atlas: a .nc (netCDF-4) file or a .zarr folder")
    p.add_argument("--chunk-points", type=int, default=CHUNK_POINTS,
                   help=f"grid cells per chunk, computed and written at a time (default {CHUNK_POINTS})")
    p.add_argument("--plot", default=None, help="PNG of a 2-D slice (as castor plot-atlas draws it)")
    _slice_options(p, QUANTITIES)
    parallel(p)
    p.set_defaults(func=cmd_atlas)

    p = sub.add_parser("plot-atlas", help="a 2-D slice of an atlas: a map of zeta, of the least zeta, or the "
                       "critical-speed surface",
                       epilog="example: castor plot-atlas atlas.nc --x trail --y sigma --at v=40 --plot slice.png")
    p.add_argument("atlas", help="the atlas (.nc or .zarr) castor atlas wrote")
    p.add_argument("--plot", required=True, help="the PNG (or PDF, SVG) to write")
    _slice_options(p, QUANTITIES)
    p.set_defaults(func=cmd_plot_atlas)


def _slice_options(p: argparse.ArgumentParser, quantities) -> None:
    p.add_argument("--x", default=None, help="the slice's x axis: a varied parameter or v (default the first)")
    p.add_argument("--y", default=None, help="the slice's y axis (default the next dimension not held)")
    p.add_argument("--at", action="append", default=[], metavar="NAME=VALUE",
                   help="hold a dimension at its grid value nearest VALUE (v=40: zeta at 40 m/s); repeatable")
    p.add_argument("--of", default=None, choices=tuple(quantities),
                   help="zeta (default when v is held or an axis), least_zeta (default otherwise) or v_critical")


# ---------------------------------------------------------------- castor robust (shimmy risk under tolerances)
def _robust_table(result) -> list[str]:
    """The probabilities at (at most 21 of) the speeds, with their intervals."""
    n = len(result.speeds)
    rows = sorted(set(np.linspace(0, n - 1, min(n, 21)).round().astype(int)))
    out = ["v [m/s]   P(unstable at v) [95% CI]        P(unstable at some speed <= v) [95% CI]"]
    for k in rows:
        lo, hi = result.p_unstable_ci[k]
        lo2, hi2 = result.p_unstable_up_to_ci[k]
        out.append(f"{result.speeds[k]:7.4g}   {result.p_unstable[k]:.4f} [{lo:.4f}, {hi:.4f}]"
                   f"           {result.p_unstable_up_to[k]:.4f} [{lo2:.4f}, {hi2:.4f}]")
    return out


def cmd_robust(args: argparse.Namespace) -> int:
    import importlib.util
    from castor.analysis.robust import RobustSpec, check_salib, check_spec, robust
    from castor.spec.tolerances import read_tolerance_file
    params, inputs = _settings(args)
    base = _base_parameters(params)
    F_load = _sweep_load(inputs)
    tolerances = read_tolerance_file(args.tolerances)
    speeds = _speeds(args.speeds)
    _workers(args)
    suffix = pathlib.Path(args.out).suffix.lower() if args.out else ""
    if args.out is not None:
        check_output_path(args.out, "--out", (".json", ".nc"))
        if suffix == ".nc" and importlib.util.find_spec("xarray") is None:
            raise CliError("--out .nc needs xarray and h5netcdf: pip install 'castor-shimmy[atlas]'")
    # a missing package after the arguments: a bad gear file or range is named first, as by every command
    if args.sobol_samples != 0:
        try:
            check_salib()
        except ImportError as e:
            raise CliError(f"{e} (or --sobol-samples 0)") from None
    sobol = args.sobol_samples
    if sobol is None:                       # the largest power of 2 with n (d + 2) <= --samples, at least 16
        d = len([t for t in tolerances.tolerances if not t.fixed])
        sobol = max(16, 1 << max(0, int(math.floor(math.log2(max(1, args.samples // (d + 2)))))))
    spec = RobustSpec(base, tolerances, speeds, args.samples, args.seed, args.method, args.replicates, sobol,
                      args.zeta_at, F_load, getattr(args, "gear", "table1"))
    check_spec(spec)
    result = robust(spec, workers=args.workers or 1, scheduler=args.scheduler, connect_timeout=args.connect_timeout,
                    progress=not args.quiet)
    meta = result.metadata
    defaults = _base_parameters({})
    changes = {n: getattr(base, n) for n in base.names() if getattr(base, n) != getattr(defaults, n)}
    print(f"{_gear_line(args, changes)}, tolerances {tolerances.source.removeprefix('tolerance file ')}: "
          f"{result.samples} gears ({'quasi-Monte Carlo' if args.method == 'qmc' else 'Monte Carlo'}, "
          f"seed {args.seed}), "
          f"{len(speeds)} speeds, {meta['wall_time_s']:.3g} s")
    print(f"confidence intervals: {meta['confidence_interval']}")
    if meta["freeplay"]:
        print(f"freeplay: {meta['freeplay']}")
    for line in _robust_table(result):
        print(line)
    q = result.v_critical_quantiles
    print("critical speed over the fleet: " + ", ".join(
        f"{k} {v:.4g} m/s" if v is not None else f"{k} above {speeds[-1]:g} m/s" for k, v in q.items()
        if k != "fraction_stable_over_speeds") + f"; stable over the speeds: {q['fraction_stable_over_speeds']:.4f}")
    sens = result.sensitivity
    if sens:
        print(f"Sobol indices of {sens['output']} ({sens.get('evaluations', 0)} evaluations, 95% bootstrap CI):"
              + (f" {sens['note']}" if "note" in sens else ""))
        for name, ix in sens["indices"].items():
            print(f"  {name:12s} S1 = {ix['S1']:.3f} +- {ix['S1_conf']:.3f}   "
                  f"ST = {ix['ST']:.3f} +- {ix['ST_conf']:.3f}")
    if args.out is not None:
        document = {**result.to_dict(), "set": list(args.set)}
        if suffix == ".nc":
            from castor.analysis.robust import write_netcdf
            print(write_netcdf(args.out, document))
        else:
            from castor.io.csv_files import write_json
            print(write_json(args.out, document))
    return 0


def _add_robust_parser(sub, common, parallel) -> None:
    from castor.analysis.robust import METHODS, REPLICATES
    p = sub.add_parser("robust", help="shimmy risk under tolerances: the probability of instability over speed "
                       "and the Sobol sensitivities of the critical speed",
                       epilog="example: castor robust --gear gear.toml --tolerances examples/tolerances.toml "
                              "--speeds 0:80:100 --samples 10000 --seed 1 --out robust.json")
    common(p, fmu=False)
    p.add_argument("--tolerances", required=True, metavar="FILE.toml",
                   help="the tolerance file: a distribution per parameter, optionally correlations "
                        "(docs/robustness.md)")
    p.add_argument("--speeds", default="0:80:81", help="START:STOP:COUNT or A,B,C [m/s], increasing (default 0:80:81)")
    p.add_argument("--samples", type=int, default=4096, help="gears sampled from the tolerances (default 4096)")
    p.add_argument("--seed", type=int, default=0, help="the seed of the samples and of the design (default 0)")
    p.add_argument("--method", choices=METHODS, default="qmc",
                   help="qmc: scrambled Sobol points in replicates (default); mc: plain Monte Carlo")
    p.add_argument("--replicates", type=int, default=REPLICATES,
                   help=f"qmc: independent scramblings whose spread gives the interval (default {REPLICATES})")
    p.add_argument("--sobol-samples", type=int, default=None, metavar="N",
                   help="base samples of the Sobol-index design, a power of 2 (N (d + 2) gears; 0: no indices; "
                        "default the largest with N (d + 2) <= --samples)")
    p.add_argument("--zeta-at", type=float, default=None, metavar="V",
                   help="the indices of zeta at this speed [m/s] instead of the critical speed")
    p.add_argument("--out", default=None, help="the results: a .json or .nc file, with units")
    parallel(p)
    p.set_defaults(func=cmd_robust)


# ---------------------------------------------------------------- castor cosim (a vehicle with castors)
def _cosim_fmus(args: argparse.Namespace) -> tuple[pathlib.Path, pathlib.Path]:
    """The castor's and the vehicle's FMU for --write-system: the given ones, or build/'s (built when missing):
    Castor.fmu and Vehicle.fmu, or with --native CastorNative.fmu and VehicleNative.fmu (no Python in the host)."""
    from castor.build import builder
    from castor.spec.defaults import (DEFAULT_FMU_PATH, DEFAULT_NATIVE_PATH, DEFAULT_VEHICLE_NATIVE_PATH,
                                      DEFAULT_VEHICLE_PATH)
    native = getattr(args, "native", False)
    castor_fmu = pathlib.Path(args.fmu or (DEFAULT_NATIVE_PATH if native else DEFAULT_FMU_PATH))
    vehicle_fmu = pathlib.Path(args.vehicle_fmu or (DEFAULT_VEHICLE_NATIVE_PATH if native else DEFAULT_VEHICLE_PATH))
    build_castor = builder.build_native_fmu if native else builder.build_fmu
    build_vehicle = builder.build_vehicle_native_fmu if native else builder.build_vehicle_fmu
    for path, build, given in ((castor_fmu, build_castor, args.fmu), (vehicle_fmu, build_vehicle, args.vehicle_fmu)):
        if not path.is_file():
            if given:
                raise CliError(f"{path.name} not found at {path}")
            print(build(path))
    return castor_fmu, vehicle_fmu


def _cosim_run(args: argparse.Namespace, ssp: pathlib.Path, system: VehicleSystem | None) -> tuple[float, int]:
    """(stop time [s], communication steps) of the run, every option checked; the SSP's own stop time
    unless --stop-time (``system``: the one --write-system writes there)."""
    from castor.cosim.masters import ITERATIONS, MASTERS, communication_steps
    from castor.cosim.systems import SSP_STOP_TIME, SYSTEMS, ssp_times
    if args.master not in MASTERS:
        raise CliError(f"--master {args.master!r} is invalid: allowed {', '.join(MASTERS)}")
    if args.iteration not in ITERATIONS:
        raise CliError(f"--iteration {args.iteration!r} is invalid: allowed {', '.join(ITERATIONS)}")
    _positive(args.step, "--step")
    _positive(args.tolerance, "--tolerance", "relative")
    if args.max_iterations < 1:
        raise CliError(f"--max-iterations {args.max_iterations} is invalid: allowed >= 1")
    if system is not None:
        stop = system.stop_time
    elif ssp.is_file():
        stop = ssp_times(ssp)[1] or SSP_STOP_TIME           # ArgumentError: no SSP archive
    else:
        raise CliError(f"SSP not found at {ssp}: write one with --write-system NAME ({', '.join(SYSTEMS)})")
    if args.stop_time is not None:
        stop = _positive(args.stop_time, "--stop-time")
    return stop, communication_steps(args.step, stop)       # ArgumentError: the step does not divide it


def cmd_cosim(args: argparse.Namespace) -> int:
    from castor.cosim.masters import cosimulate_vehicle
    from castor.cosim.systems import SYSTEMS, write_vehicle_ssp
    ssp = pathlib.Path(args.ssp)
    if args.write_system and args.write_system not in SYSTEMS:
        raise CliError(f"--write-system {args.write_system!r} is invalid: allowed {', '.join(SYSTEMS)}")
    system = SYSTEMS[args.write_system] if args.write_system else None
    if system is None and not args.out:
        raise CliError("--out is required (the CSV of the run)")
    # every path written and every option, before any work (building the FMUs, writing the SSP, the run)
    if system is not None:
        check_output_path(ssp, "SSP")
    if args.out and pathlib.Path(args.out).resolve() == ssp.resolve():
        raise CliError(f"--out {args.out} is the SSP's path: allowed another file")
    _check_outputs([args.out], [args.plot] if args.out else [])
    stop, n_steps = _cosim_run(args, ssp, system) if args.out else (0.0, 0)
    if system is not None:
        castor_fmu, vehicle_fmu = _cosim_fmus(args)
        print(write_vehicle_ssp(ssp, system, castor_fmu, vehicle_fmu))
        if not args.out:
            return 0
    from castor.progress import progress_bar
    with progress_bar(n_steps, not args.quiet, "cosim", unit="step") as bar:
        result = cosimulate_vehicle(ssp, args.step, stop, args.master, tolerance=args.tolerance,
                                    max_iterations=args.max_iterations, on_step=lambda k: bar.update(),
                                    iteration=args.iteration)
    print(result.to_csv(args.out))
    label = f"{args.master} ({args.iteration})" if args.master == "loop" else args.master
    print(f"{label}: {len(result.t) - 1} steps of {args.step:g} s, {result.total_do_steps} doStep calls, "
          f"{result.iterations.mean():.2f} passes per step, loop gain {result.loop_gain:.3g}"
          + (f", {result.unconverged} steps unconverged" if result.unconverged else ""))
    if args.plot:
        from castor.analysis.vehicle_plots import plot_vehicle_run
        plot_vehicle_run(result, args.plot, title=f"{ssp.stem} ({args.master}, H = {args.step:g} s)")
        print(args.plot)
    return 0


def _add_cosim_parser(sub) -> None:
    from castor.cosim.masters import ITERATIONS, LOOP_MAX_ITERATIONS, LOOP_TOLERANCE, MASTERS
    p = sub.add_parser("cosim", help="co-simulate a vehicle with castors (an SSP of Vehicle.fmu and Castor.fmu) "
                       "with a chosen master")
    p.add_argument("ssp", help="the SSP (castor.cosim.systems); with --write-system, where to write it")
    p.add_argument("--master", default="loop", help=f"{' | '.join(MASTERS)} (default loop: the algebraic loop "
                   "solved in every step, with FMU state rollback; one-pass: its interpolation, one pass)")
    p.add_argument("--iteration", default="newton", help=f"loop master: {' | '.join(ITERATIONS)} (default newton: "
                   "a Newton step on the coupling residual, its Jacobian by finite differences through saved "
                   "FMU states; fixed-point diverges once the loop gain reaches 1)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step H [s] (default 1e-3)")
    p.add_argument("--stop-time", type=float, default=None, help="[s] (default: the SSP's DefaultExperiment)")
    p.add_argument("--out", default=None, help="CSV of the run: time, vehicle.*, castor*.*")
    p.add_argument("--plot", default=None, help="PNG: the path from above with the steer angle along it, and "
                   "delta(t)")
    p.add_argument("--tolerance", type=float, default=LOOP_TOLERANCE,
                   help=f"loop master: relative coupling residual (default {LOOP_TOLERANCE:g})")
    p.add_argument("--max-iterations", type=int, default=LOOP_MAX_ITERATIONS,
                   help=f"loop master: passes per step at most (default {LOOP_MAX_ITERATIONS})")
    p.add_argument("--write-system", default=None, metavar="NAME",
                   help="write this system's SSP at the ssp path first: NoseGearStable, NoseGearShimmy or Trolley")
    p.add_argument("--fmu", default=None, help="Castor.fmu for --write-system (default build/Castor.fmu, or "
                   "build/CastorNative.fmu with --native)")
    p.add_argument("--vehicle-fmu", default=None, help="Vehicle.fmu for --write-system (default build/Vehicle.fmu, or "
                   "build/VehicleNative.fmu with --native)")
    p.add_argument("--native", action="store_true", help="--write-system: the self-contained FMUs, CastorNative.fmu "
                   "and VehicleNative.fmu (C: the SSP runs in a host without Python)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_cosim)
# ---------------------------------------------------------------- end of castor cosim


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="castor", description="Castor shimmy dynamics: Castor.fmu and "
                     "stability analysis (de Falco, Di Massa & Pagano 2010).",
                     epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"castor {__version__}",
                        help="print the version of castor-shimmy and exit")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build Castor.fmu (pythonfmu) or, with --native, CastorNative.fmu (C)")
    p.add_argument("--out", default=None,
                   help="FMU path (default build/Castor.fmu, or build/CastorNative.fmu with --native, relative "
                        "to the working directory)")
    p.add_argument("--native", action="store_true",
                   help="the self-contained FMU: C binaries for linux64 and win64 (with mingw-w64) and sources/ "
                        "for other platforms; a host needs nothing but the FMU")
    p.add_argument("--fmi", type=int, choices=sorted(NATIVE_PATHS), default=2,
                   help="the FMI version of the --native FMU: 2 (build/CastorNative.fmu, co-simulation) or 3 "
                        "(build/CastorNative3.fmu, FMI 3.0 co-simulation of the same component); default 2")
    p.add_argument("--chassis", action="store_true",
                   help="also build Chassis.fmu beside it (lateral chassis for the co-simulation example)")
    p.add_argument("--vehicle", action="store_true",
                   help="also build the vehicle of castor cosim beside it: Vehicle.fmu, or with --native "
                        "VehicleNative.fmu (the same vehicle in C)")
    p.set_defaults(func=cmd_build)

    def gear_option(p: argparse.ArgumentParser) -> None:
        p.add_argument("--gear", default="table1", metavar="PRESET|FILE.toml",
                       help="the gear the parameters start from: a preset, table1 (the paper's castor, the "
                            "defaults) or somieski (Somieski's nose gear: elastic tyre, locked camber, his normal "
                            "force), or a gear file (castor params --write writes one); --set changes it "
                            "(default table1)")

    def common(p: argparse.ArgumentParser, fmu: bool = True) -> None:
        gear_option(p)
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="parameter (or input) value; repeatable")
        if fmu:
            p.add_argument("--fmu", default=None, help="Castor.fmu (default build/Castor.fmu)")

    p = sub.add_parser("simulate", help="one FMU run, CSV of all outputs")
    common(p)
    p.add_argument("--stop-time", type=float, default=DEFAULT_EXPERIMENT.stop_time,
                   help=f"[s] (default {DEFAULT_EXPERIMENT.stop_time:g})")
    p.add_argument("--step", type=float, default=DEFAULT_EXPERIMENT.step_size,
                   help=f"communication step [s] (default {DEFAULT_EXPERIMENT.step_size:g})")
    p.add_argument("--out", required=True, help="CSV file")
    p.add_argument("--plot", default=None, help="PNG of the steer response")
    p.add_argument("--quiet", action="store_true", help="no progress bar (shown for runs over 50000 steps)")
    p.set_defaults(func=cmd_simulate)

    def parallel(p: argparse.ArgumentParser) -> None:
        p.add_argument("--workers", type=int, default=None,
                       help="processes (default: one per core for the fit method, 1 for eig)")
        p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://127.0.0.1:8786")
        p.add_argument("--connect-timeout", type=float, default=10.0,
                       help="seconds to wait for the --scheduler (default 10)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")

    fit_fmu = ("an FMU (Castor.fmu or CastorNative.fmu) that --method fit drives through fmpy (default: the runs "
               "in process, on the compiled castor library that both FMUs run: the same numbers, faster)")
    p = sub.add_parser("sweep", help="stability over speed and one parameter")
    common(p, fmu=False)
    p.add_argument("--fmu", default=None, help=fit_fmu)
    p.add_argument("--param", required=True, help="parameter name (any of the variable table)")
    p.add_argument("--values", required=True, help="its values, A,B,C (one curve each)")
    p.add_argument("--speeds", default="0:40:41", help="START:STOP:COUNT or A,B,C [m/s], increasing (default 0:40:41)")
    p.add_argument("--method", choices=("eig", "fit"), default="eig",
                   help="eig: linearized eigenvalues (fast); fit: runs of the castor fitted with eq. 23 "
                        "(default eig)")
    p.add_argument("--out", required=True, help="CSV file (metadata JSON beside it)")
    p.add_argument("--plot", default=None, help="PNG with the omega_s and zeta panels")
    parallel(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("figure", help="a paper figure: 4-5 (response, residuals), 6-13 (sweeps) or all; "
                       "somieski: the nose-gear stability boundary with the elastic tyre")
    p.add_argument("number", help="4 ... 13, all or somieski")
    p.add_argument("--method", choices=("eig", "fit", "both"), default="eig",
                   help="eig: linearized eigenvalues; fit: runs of the castor fitted with eq. 23 (the "
                        "paper's method); both (default eig)")
    p.add_argument("--speeds", default=DEFAULT_FIGURE_SPEEDS,
                   help="START:STOP:COUNT or A,B,C [m/s], increasing (default 0:40:41; somieski: 10:80:36)")
    common(p, fmu=False)
    p.add_argument("--fmu", default=None, help="Castor.fmu for figures 4 and 5 (default build/Castor.fmu); given, "
                   f"also {fit_fmu}")
    p.add_argument("--out", required=True, help="CSV file (with 'all': one per figure, _figN suffix)")
    p.add_argument("--plot", default=None, help="PNG file (with 'all': one per figure)")
    parallel(p)
    p.set_defaults(func=cmd_figure)

    p = sub.add_parser("map", help="(v, sigma) stability map with the zeta = 0 contour")
    common(p, fmu=False)
    p.add_argument("--speeds", default="1:40:40", help="START:STOP:COUNT or A,B,C [m/s], increasing (default 1:40:40)")
    p.add_argument("--sigmas", default="0:150:31",
                   help="START:STOP:COUNT or A,B,C [N m s/rad] (default 0:150:31)")
    p.add_argument("--out", required=True, help="CSV file of zeta by linearization (metadata JSON beside it)")
    p.add_argument("--plot", default=None, help="PNG of the map with the zeta = 0 contour")
    p.add_argument("--workers", type=int, default=None,
                   help="processes for the linearized points (default 1: a point takes ~0.3 ms)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_map)

    p = sub.add_parser("planar", help="the planar model: Routh-Hurwitz and the damping of eq. 3")
    common(p, fmu=False)
    p.add_argument("--speeds", default="5,10,20,40",
                   help="START:STOP:COUNT or A,B,C [m/s], increasing (default 5,10,20,40)")
    p.add_argument("--k-lateral", type=float, default=None, help="lateral stiffness [N/m] (default K_lateral)")
    p.set_defaults(func=cmd_planar)

    p = sub.add_parser("limit-cycle", help="bifurcation diagram: limit-cycle amplitude against a parameter "
                       "(shooting, continuation, brute-force Castor.fmu runs)")
    p.add_argument("--param", default="v", help="v (the speed, default) or any parameter")
    p.add_argument("--range", required=True, help="START:STOP of the parameter")
    p.add_argument("--speed", type=float, default=None, help="the speed [m/s] when --param is not v")
    gear_option(p)
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                   help="a parameter or F_load (repeatable)")
    p.add_argument("--points", type=int, default=60, help="orbits along the branch (default 60)")
    p.add_argument("--max-amplitude", type=float, default=1.0, help="stop above this steer amplitude [rad]")
    p.add_argument("--seed", choices=("auto", "hopf", "run"), default="auto",
                   help="start at the Hopf point, or from a long run at the range's end (auto: Hopf if any)")
    p.add_argument("--brute-force", type=int, default=40, metavar="N",
                   help="speeds of the brute-force Castor.fmu runs, up and down (0: none; --param v only)")
    p.add_argument("--duration", type=float, default=5.0, help="seconds per brute-force speed (default 5)")
    p.add_argument("--fmu", default=None, help="Castor.fmu (default build/Castor.fmu)")
    p.add_argument("--out", required=True, help="CSV: parameter, value, amplitude, period, stable, "
                   "max_multiplier, kind")
    p.add_argument("--plot", default=None, help="PNG of the bifurcation diagram")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_limit_cycle)

    p = sub.add_parser("report", help="the reproduction report: the paper, figure by figure, beside this model")
    p.add_argument("--out", default=REPORT_PATH,
                   help=f"Markdown file; its figures go to a folder of the same stem (default {REPORT_PATH}; "
                        "docs/reproduction.md is the project's own)")
    p.add_argument("--no-figures", action="store_true", help="write the text only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_report)
    _add_critical_parser(sub, common)
    _add_atlas_parsers(sub, common, parallel)
    _add_robust_parser(sub, common, parallel)
    _add_params_parser(sub, gear_option)
    _add_cosim_parser(sub)
    return parser


def _warning_line(message, category, filename, lineno, file=None, line=None) -> None:
    """warnings.showwarning for the command line: 'castor: warning: ...', one line, each text once."""
    text = str(message).splitlines()[0] if str(message) else category.__name__
    if text in _SHOWN:
        return
    _SHOWN.add(text)
    print(f"castor: warning: {text}", file=sys.stderr, flush=True)


_SHOWN: set[str] = set()


class _Termination:
    """SIGTERM as an interrupt: the handler raises SIGINT, so that the command stops as on Ctrl-C, through
    every cleanup (a file being written loses its temporary, workers end) and the deferral of interrupts
    during FMI calls (castor.host.runner); ``received`` tells main to say 'terminated'."""

    def __init__(self) -> None:
        self.received = False

    def handle(self, signum: int, frame: object) -> None:
        self.received = True
        if callable(signal.getsignal(signal.SIGINT)):
            signal.raise_signal(signal.SIGINT)     # run by Python's SIGINT handler when this one returns
        else:                                      # SIGINT ignored (nohup): nothing would deliver it
            raise KeyboardInterrupt


_TERMINATION = _Termination()


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; the exit status: 0 done, 2 a user error (one line on stderr), 130 interrupted."""
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    if getattr(args, "plot", None):
        _use_file_backend()
    from castor.host.runner import FmuError
    from castor.spec.errors import CastorError
    previous = warnings.showwarning
    warnings.showwarning = _warning_line
    _SHOWN.clear()
    from castor.native import toolchain
    previous_announce = toolchain.announce
    _TERMINATION.received = False
    import threading
    in_main = threading.current_thread() is threading.main_thread()     # where a handler can be set
    previous_term = signal.signal(signal.SIGTERM, _TERMINATION.handle) if in_main else None
    if not getattr(args, "quiet", False):
        toolchain.announce = lambda message: print(f"castor: {message} ...", file=sys.stderr, flush=True)
    try:
        status = args.func(args)
        sys.stdout.flush()               # a reader gone away is met here, not in the interpreter's exit
        return status
    except BrokenPipeError:              # `castor params | head`: stop quietly, as a Unix filter does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 128 + signal.SIGPIPE
    except (CliError, CastorError, FmuError, OutputError) as exc:
        text = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"castor: error: {text}", file=sys.stderr)
        return 2
    except FileNotFoundError as exc:     # an input file named on the command line (the checks above say which)
        if exc.filename is not None:
            raise                        # an OS error from deep inside: a bug, with its traceback
        print(f"castor: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        sys.stdout.flush()
        if _TERMINATION.received:
            print("castor: terminated", file=sys.stderr, flush=True)
            return 128 + signal.SIGTERM
        print("castor: interrupted", file=sys.stderr, flush=True)
        return 130
    finally:
        warnings.showwarning = previous
        toolchain.announce = previous_announce
        if in_main:
            signal.signal(signal.SIGTERM, previous_term)


if __name__ == "__main__":
    sys.exit(main())
