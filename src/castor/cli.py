"""The ``castor`` command line: build, simulate, sweep, paper figures, stability maps, planar model."""

from __future__ import annotations

import argparse
import math
import pathlib
import sys
from typing import Sequence

import numpy as np

from castor.csv_files import write_columns

DEFAULT_FIGURE_SPEEDS = "0:40:41"
FIGURE_4_5_COLUMNS = ("time", "delta", "fit", "fit_error", "residual_contact", "residual_slip")
EPILOG = """\
examples:
  castor build                                    # build/Castor.fmu
  castor build --native                           # build/CastorNative.fmu (no Python needed in the host)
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
  castor report --out docs/reproduction.md
  castor limit-cycle --param v --range 5:80 --set tyre=1 --set rigid_camber=true ... --out lc.csv --plot lc.png
  castor cosim out/nose_gear_stable.ssp --write-system NoseGearStable      # write the SSP (FMUs in build/)
  castor cosim out/nose_gear_stable.ssp --master loop --step 1e-3 --out run.csv --plot run.png
"""


class CliError(Exception):
    """A user error: printed as one line, exit status 2."""


def _parse_sets(items: Sequence[str]) -> tuple[dict[str, float | bool], dict[str, float]]:
    """--set NAME=VALUE items split into (parameters, inputs)."""
    from castor.fmu.runner import INPUT_NAMES
    from castor.physics.parameters import Parameters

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
            raise CliError(f"unknown parameter or input '{name}': allowed "
                           f"{', '.join(Parameters.names() + INPUT_NAMES)}")
        from castor.physics.variables import by_name, typed_value
        try:
            target[name] = typed_value(by_name(name), text)
        except ValueError as exc:
            raise CliError(f"--set {item!r}: {exc}") from None
    return params, inputs


def _parse_values(text: str) -> list[float]:
    items = text.split(",")
    if not text.strip():
        raise CliError("--values is empty: allowed comma-separated numbers")
    if any(not x.strip() for x in items):
        raise CliError(f"--values {text!r} is malformed: an empty item; allowed comma-separated numbers")
    try:
        values = [float(x) for x in items]
    except ValueError:
        raise CliError(f"--values {text!r} is malformed: allowed comma-separated numbers") from None
    if not all(math.isfinite(x) for x in values):
        raise CliError(f"--values {text!r} is invalid: allowed finite numbers")
    return values


def _sweep_load(inputs: dict[str, float]) -> float:
    """The vertical load F_load [N] of a sweep's --set items; the other inputs do not apply to a sweep."""
    other = sorted(set(inputs) - {"F_load"})
    if other:
        raise CliError(f"--set {other[0]} does not apply to a sweep: allowed parameters and F_load "
                       "(the speed is swept)")
    return float(inputs.get("F_load", 0.0))


def _base_parameters(params: dict):
    from castor.physics.parameters import Parameters
    return Parameters().replace(**params)


def _fmu_path(args: argparse.Namespace) -> pathlib.Path:
    from castor.fmu.builder import DEFAULT_FMU_PATH
    path = pathlib.Path(args.fmu or DEFAULT_FMU_PATH)
    if not path.is_file():
        raise CliError(f"Castor.fmu not found at {path}: run 'castor build' first (or pass --fmu)")
    return path


# ---------------------------------------------------------------- commands
def cmd_build(args: argparse.Namespace) -> int:
    from castor.fmu import builder
    from castor.native.toolchain import CompileError
    try:
        if args.native:
            path = builder.build_native_fmu(args.out or builder.DEFAULT_NATIVE_PATH)
        else:
            path = builder.build_fmu(args.out or builder.DEFAULT_FMU_PATH)
        print(path)
        if args.chassis:
            print(builder.build_chassis_fmu(path.with_name("Chassis.fmu")))
    except CompileError as exc:
        raise CliError(f"castor build: {exc}") from None
    return 0


def cmd_simulate(args: argparse.Namespace) -> int:
    from castor.fmu.runner import run_fmu
    params, inputs = _parse_sets(args.set)
    _base_parameters(params)                   # validate before starting the FMU
    result = run_fmu(_fmu_path(args), parameters=params, inputs=inputs, stop_time=args.stop_time,
                     step_size=args.step)
    names = list(result.data)
    out = write_columns(args.out, ["time", *names], [result.t, *(result.data[n] for n in names)])
    if args.plot:
        from castor.analysis.plots import plot_response_fit
        from castor.analysis.fit import fit_damped_sine
        fit = fit_damped_sine(result.t, result["delta"])
        plot_response_fit(result.t, result["delta"], fit, (0.1, args.stop_time),
                          title="castor simulate: steer response", path=args.plot)
    if result.error is not None or not result.ok:
        raise CliError(f"the FMU stopped at t = {result.t[-1] if len(result.t) else 0:g} s: "
                       f"{result.error} (partial result written to {out})")
    print(out)
    return 0


def cmd_sweep(args: argparse.Namespace) -> int:
    from castor.analysis.sweep import parse_speeds, sweep
    params, inputs = _parse_sets(args.set)
    base = _base_parameters(params)
    speeds = parse_speeds(args.speeds)
    values = _parse_values(args.values)
    fmu = _fmu_path(args) if args.method == "fit" else None
    result = sweep(base, args.param, values, speeds, method=args.method, workers=args.workers,
                   scheduler=args.scheduler, fmu_path=fmu, progress=not args.quiet,
                   connect_timeout=args.connect_timeout, F_load=_sweep_load(inputs))
    print(result.to_csv(args.out))
    _print_refusals(result)
    if args.plot:
        from castor.analysis.plots import plot_stability_figure
        plot_stability_figure(result, f"sweep of {args.param}", path=args.plot)
    return 0


def _figure_4_5(args: argparse.Namespace, number: int) -> None:
    from castor.analysis.fit import fit_damped_sine
    from castor.analysis.plots import plot_residuals, plot_response_fit
    from castor.fmu.runner import run_fmu
    result = run_fmu(_fmu_path(args), stop_time=1.0, step_size=1e-3).raise_for_error()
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
        if number == 4:
            plot_response_fit(result.t, result["delta"], fit, window, path=args.plot)
        else:
            plot_residuals(result.t, result["residual_contact"], result["residual_slip"], path=args.plot)


SOMIESKI_COLUMNS = ("V", "k_critical_castor", "k_critical_reduced", "omega_critical")


def _figure_somieski(args: argparse.Namespace) -> int:
    """Somieski's nose-gear stability boundary: critical steer damping against speed, root-found on
    the 3D castor with the elastic tyre and on his 3-state model."""
    from castor.analysis.nose_gear import stability_boundary
    from castor.analysis.sweep import parse_speeds
    speeds = parse_speeds(args.speeds if args.speeds != DEFAULT_FIGURE_SPEEDS else "10:80:36")
    if np.any(speeds <= 0):
        raise CliError(f"--speeds {args.speeds!r} is invalid for the nose gear: allowed speeds > 0 m/s "
                       "(the tread-width damping is kappa / V)")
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
    from castor.analysis.sweep import parse_speeds, process_pool
    if args.number == "somieski":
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
    speeds = parse_speeds(args.speeds)
    methods = ["eig", "fit"] if args.method == "both" else [args.method]
    fmu = _fmu_path(args) if ("fit" in methods or any(n in (4, 5) for n in numbers)) else None
    import os
    workers = args.workers or ((os.cpu_count() or 1) if "fit" in methods else 1)
    pool = process_pool(workers) if workers > 1 and not args.scheduler else None
    try:
        _figures(args, numbers, many, speeds, methods, fmu, pool)
    finally:
        if pool is not None:
            pool.shutdown()
    return 0


def _figures(args, numbers, many, speeds, methods, fmu, pool) -> None:
    from castor.analysis.figures import figure_spec
    from castor.analysis.plots import plot_stability_figure
    from castor.analysis.sweep import SweepResult, sweep
    for n in numbers:
        sub = argparse.Namespace(**vars(args))
        sub.out, sub.plot = _suffixed(args.out, n, many), _suffixed(args.plot, n, many)
        if n in (4, 5):
            _figure_4_5(sub, n)
            continue
        spec = figure_spec(n)
        rows, meta = [], {}
        for method in methods:
            r = sweep(parameter=spec.parameter, values=spec.values, speeds=speeds, method=method,
                      workers=args.workers, scheduler=args.scheduler, fmu_path=fmu, curves=spec.curves,
                      progress=not args.quiet, executor=pool, curve_names=spec.curve_names,
                      connect_timeout=args.connect_timeout)
            rows += r.rows
            meta[method] = r.metadata
        result = SweepResult(rows, {"figure": n, "note": spec.note, "parameter": spec.parameter, **meta})
        print(result.to_csv(sub.out))
        _print_refusals(result)
        if sub.plot:
            plot_stability_figure(result, f"Fig. {n}: influence of {spec.parameter} ({spec.note})",
                                  labels=spec.labels, path=sub.plot)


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
    from castor.analysis.plots import plot_stability_map
    from castor.analysis.stability import minimal_damping
    from castor.analysis.sweep import parse_speeds, sweep
    from castor.physics.planar import planar_from_parameters
    params, inputs = _parse_sets(args.set)
    base = _base_parameters(params)
    speeds = parse_speeds(args.speeds)
    sigmas = parse_speeds(args.sigmas)
    F_load = _sweep_load(inputs)
    result = sweep(base, "sigma", list(sigmas), speeds, method="eig", workers=args.workers,
                   progress=not args.quiet, F_load=F_load)
    print(result.to_csv(args.out))
    _print_refusals(result)
    if args.plot:
        zeta = np.array([[r.zeta if r.ok else math.nan for r in result.rows if r.value == s] for s in sigmas]).T
        crit_v, crit_s = [], []
        for v in speeds:
            try:
                crit_s.append(minimal_damping(base, float(v), sigma_max=float(sigmas[-1]), F_load=F_load))
                crit_v.append(float(v))
            except ValueError:
                pass
        planar = None
        if base.rake == 0.0 and not base.tyre:
            pl = planar_from_parameters(base.replace(rigid_lateral=False))
            planar = (speeds, np.array([pl.minimal_damping(float(v)) for v in speeds]))
        plot_stability_map(speeds, sigmas, zeta, (np.array(crit_v), np.array(crit_s)), planar,
                           title="(v, sigma) stability map, zeta = 0 contour", path=args.plot)
    return 0


def cmd_planar(args: argparse.Namespace) -> int:
    from castor.analysis.sweep import parse_speeds
    from castor.physics.planar import planar_from_parameters
    params, _ = _parse_sets(args.set)
    base = _base_parameters(params)
    pl = planar_from_parameters(base, K_lateral=args.k_lateral)
    print(f"planar castor: m = {pl.m:.4g} kg, J = {pl.J:.4g} kg m2, r^2 = {pl.r_squared:.4g} m2, "
          f"l1 = {pl.l1:.4g} m, l2 = {pl.l2:.4g} m, l = {pl.l:.4g} m, Ky = {pl.Ky:.4g} N/m, "
          f"sigma = {pl.sigma:.4g} N m s/rad")
    print("v [m/s], Routh-Hurwitz stable, minimal sigma eq. 3 [N m s/rad], max Re(root) [1/s]")
    for v in parse_speeds(args.speeds):
        print(f"{v:g}, {pl.routh_hurwitz_stable(float(v))}, {pl.minimal_damping(float(v)):.6g}, "
              f"{pl.roots(float(v)).real.max():.6g}")
    return 0


def _parse_range(text: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in text.split(":"))
    except ValueError:
        raise CliError(f"--range {text!r} is malformed: allowed START:STOP, e.g. 5:80") from None
    if not (math.isfinite(a) and math.isfinite(b) and a != b):
        raise CliError(f"--range {text!r} is invalid: allowed two different finite numbers")
    return a, b


def cmd_limit_cycle(args: argparse.Namespace) -> int:
    from castor.analysis.limit_cycles import ShootingError, brute_force, diagram, write_diagram_csv
    from castor.analysis.sweep import process_pool
    params, inputs = _parse_sets(args.set)
    base = _base_parameters(params)
    F_load = _sweep_load(inputs)
    start, stop = _parse_range(args.range)
    if args.param != "v" and args.speed is None:
        raise CliError(f"--param {args.param} needs --speed V [m/s] (the speed is held)")
    if args.points < 2:
        raise CliError(f"--points {args.points} is invalid: allowed >= 2")
    try:
        result = diagram(base, args.param, start, stop, v=args.speed, F_load=F_load, n_points=args.points,
                         max_amplitude=args.max_amplitude, seed=args.seed)
    except (ShootingError, ValueError) as exc:
        raise CliError(f"limit-cycle: {exc}") from None
    for note in result.notes:
        print(note)
    if args.brute_force and args.param == "v":
        fmu = _fmu_path(args)
        speeds = np.linspace(min(start, stop), max(start, stop), args.brute_force)
        # the down sweep starts on the largest stable orbit found (20 % above it), else at 20 rad/s
        stable = [p for p in result.points if p.stable and p.amplitude > 0]
        large = 1.2 * max(2 * math.pi * p.amplitude / p.period for p in stable) if stable else None
        with process_pool(2) as pool:
            result.brute_force = brute_force(fmu, base, speeds, F_load=F_load, duration=args.duration,
                                             executor=pool, large=large)
        print(f"brute force: {len(speeds)} speeds up and down through {fmu}, {args.duration:g} s each")
    print(write_diagram_csv(result, args.out))
    folds = [p for p in result.points if p.kind == "fold"]
    print(f"{len(result.points)} rows; folds at {', '.join(f'{p.value:.6g}' for p in folds) or 'none'}; "
          f"amplitude up to {max(p.amplitude for p in result.points):.4g} rad")
    if args.plot:
        from castor.analysis.plots import plot_bifurcation_diagram
        plot_bifurcation_diagram(result, f"limit cycles against {args.param}" +
                                 (f" ({', '.join(args.set)})" if args.set else ""), path=args.plot)
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from castor.analysis.report import main as report_main
    return report_main(["--out", args.out] + (["--no-figures"] if args.no_figures else []))


# ---------------------------------------------------------------- castor cosim (a vehicle with castors)
def _cosim_fmus(args: argparse.Namespace) -> tuple[pathlib.Path, pathlib.Path]:
    """Castor.fmu and Vehicle.fmu for --write-system: the given ones, or build/'s (built when missing)."""
    from castor.fmu import builder
    castor_fmu = pathlib.Path(args.fmu or builder.DEFAULT_FMU_PATH)
    vehicle_fmu = pathlib.Path(args.vehicle_fmu or builder.DEFAULT_VEHICLE_PATH)
    for path, build, given in ((castor_fmu, builder.build_fmu, args.fmu),
                               (vehicle_fmu, builder.build_vehicle_fmu, args.vehicle_fmu)):
        if not path.is_file():
            if given:
                raise CliError(f"{path.name} not found at {path}")
            print(build(path))
    return castor_fmu, vehicle_fmu


def cmd_cosim(args: argparse.Namespace) -> int:
    from castor.fmu.cosim import MASTERS, cosimulate_vehicle
    from castor.fmu.vehicle_system import SYSTEMS, write_vehicle_ssp
    ssp = pathlib.Path(args.ssp)
    if args.write_system:
        if args.write_system not in SYSTEMS:
            raise CliError(f"--write-system {args.write_system!r} is invalid: allowed {', '.join(SYSTEMS)}")
        castor_fmu, vehicle_fmu = _cosim_fmus(args)
        print(write_vehicle_ssp(ssp, SYSTEMS[args.write_system], castor_fmu, vehicle_fmu))
        if not args.out:
            return 0
    if not args.out:
        raise CliError("--out is required (the CSV of the run)")
    if not ssp.is_file():
        raise CliError(f"SSP not found at {ssp}: write one with --write-system NAME ({', '.join(SYSTEMS)})")
    if args.master not in MASTERS:
        raise CliError(f"--master {args.master!r} is invalid: allowed {', '.join(MASTERS)}")
    result = cosimulate_vehicle(ssp, args.step, args.stop_time, args.master, tolerance=args.tolerance,
                                max_iterations=args.max_iterations)
    print(result.to_csv(args.out))
    print(f"{args.master}: {len(result.t) - 1} steps of {args.step:g} s, {result.total_do_steps} doStep calls, "
          f"{result.iterations.mean():.2f} passes per step" + (f", {result.unconverged} steps unconverged"
                                                              if result.unconverged else ""))
    if args.plot:
        from castor.analysis.vehicle_plots import plot_vehicle_run
        plot_vehicle_run(result, args.plot, title=f"{ssp.stem} ({args.master}, H = {args.step:g} s)")
        print(args.plot)
    return 0


def _add_cosim_parser(sub) -> None:
    from castor.fmu.cosim import LOOP_MAX_ITERATIONS, LOOP_TOLERANCE, MASTERS
    p = sub.add_parser("cosim", help="co-simulate a vehicle with castors (an SSP of Vehicle.fmu and Castor.fmu) "
                       "with a chosen master")
    p.add_argument("ssp", help="the SSP (castor.fmu.vehicle_system); with --write-system, where to write it")
    p.add_argument("--master", default="loop", help=f"{' | '.join(MASTERS)} (default loop: the algebraic loop "
                   "solved in every step, with FMU state rollback)")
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
    p.add_argument("--fmu", default=None, help="Castor.fmu for --write-system (default build/Castor.fmu)")
    p.add_argument("--vehicle-fmu", default=None, help="Vehicle.fmu for --write-system (default build/Vehicle.fmu)")
    p.set_defaults(func=cmd_cosim)
# ---------------------------------------------------------------- end of castor cosim


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="castor", description="Castor shimmy dynamics: Castor.fmu and "
                                     "stability analysis (de Falco, Di Massa & Pagano 2010).",
                                     epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="build Castor.fmu (pythonfmu) or, with --native, CastorNative.fmu (C)")
    p.add_argument("--out", default=None,
                   help="FMU path (default build/Castor.fmu, or build/CastorNative.fmu with --native, relative "
                        "to the working directory)")
    p.add_argument("--native", action="store_true",
                   help="the self-contained FMU: C binaries for linux64 and win64 (with mingw-w64) and sources/ "
                        "for other platforms; a host needs nothing but the FMU")
    p.add_argument("--chassis", action="store_true",
                   help="also build Chassis.fmu beside it (lateral chassis for the co-simulation example)")
    p.set_defaults(func=cmd_build)

    def common(p: argparse.ArgumentParser, fmu: bool = True) -> None:
        p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                       help="parameter (or input) value; repeatable")
        if fmu:
            p.add_argument("--fmu", default=None, help="Castor.fmu (default build/Castor.fmu)")

    p = sub.add_parser("simulate", help="one FMU run, CSV of all outputs")
    common(p)
    p.add_argument("--stop-time", type=float, default=1.0, help="[s] (default 1)")
    p.add_argument("--step", type=float, default=1e-3, help="communication step [s] (default 1e-3)")
    p.add_argument("--out", required=True, help="CSV file")
    p.add_argument("--plot", default=None, help="PNG of the steer response")
    p.set_defaults(func=cmd_simulate)

    def parallel(p: argparse.ArgumentParser) -> None:
        p.add_argument("--workers", type=int, default=None,
                       help="processes (default: one per core for the fit method, 1 for eig)")
        p.add_argument("--scheduler", default=None, help="Dask scheduler address, e.g. tcp://127.0.0.1:8786")
        p.add_argument("--connect-timeout", type=float, default=10.0,
                       help="seconds to wait for the --scheduler (default 10)")
        p.add_argument("--quiet", action="store_true", help="no progress bar")

    p = sub.add_parser("sweep", help="stability over speed and one parameter")
    common(p)
    p.add_argument("--param", required=True, help="parameter name (any of the variable table)")
    p.add_argument("--values", required=True, help="its values, A,B,C (one curve each)")
    p.add_argument("--speeds", default="0:40:41", help="START:STOP:COUNT or A,B,C [m/s] (default 0:40:41)")
    p.add_argument("--method", choices=("eig", "fit"), default="eig",
                   help="eig: linearized eigenvalues (fast); fit: Castor.fmu runs fitted with eq. 23 "
                        "(default eig)")
    p.add_argument("--out", required=True, help="CSV file (metadata JSON beside it)")
    p.add_argument("--plot", default=None, help="PNG with the omega_s and zeta panels")
    parallel(p)
    p.set_defaults(func=cmd_sweep)

    p = sub.add_parser("figure", help="a paper figure: 4-5 (response, residuals), 6-13 (sweeps) or all; "
                       "somieski: the nose-gear stability boundary with the elastic tyre")
    p.add_argument("number", help="4 ... 13, all or somieski")
    p.add_argument("--method", choices=("eig", "fit", "both"), default="eig",
                   help="eig: linearized eigenvalues; fit: Castor.fmu runs fitted with eq. 23 (the "
                        "paper's method); both (default eig)")
    p.add_argument("--speeds", default=DEFAULT_FIGURE_SPEEDS,
                   help="START:STOP:COUNT or A,B,C [m/s] (default 0:40:41; somieski: 10:80:36)")
    p.add_argument("--fmu", default=None, help="Castor.fmu (default build/Castor.fmu)")
    p.add_argument("--out", required=True, help="CSV file (with 'all': one per figure, _figN suffix)")
    p.add_argument("--plot", default=None, help="PNG file (with 'all': one per figure)")
    parallel(p)
    p.set_defaults(func=cmd_figure)

    p = sub.add_parser("map", help="(v, sigma) stability map with the zeta = 0 contour")
    common(p, fmu=False)
    p.add_argument("--speeds", default="1:40:40", help="START:STOP:COUNT or A,B,C [m/s] (default 1:40:40)")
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
    p.add_argument("--speeds", default="5,10,20,40", help="START:STOP:COUNT or A,B,C [m/s] (default 5,10,20,40)")
    p.add_argument("--k-lateral", type=float, default=None, help="lateral stiffness [N/m] (default K_lateral)")
    p.set_defaults(func=cmd_planar)

    p = sub.add_parser("limit-cycle", help="bifurcation diagram: limit-cycle amplitude against a parameter "
                       "(shooting, continuation, brute-force Castor.fmu runs)")
    p.add_argument("--param", default="v", help="v (the speed, default) or any parameter")
    p.add_argument("--range", required=True, help="START:STOP of the parameter")
    p.add_argument("--speed", type=float, default=None, help="the speed [m/s] when --param is not v")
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
    p.set_defaults(func=cmd_limit_cycle)

    p = sub.add_parser("report", help="the reproduction report: the paper, figure by figure, beside this model")
    p.add_argument("--out", default="docs/reproduction.md",
                   help="Markdown file; its figures go to a folder of the same stem (default docs/reproduction.md)")
    p.add_argument("--no-figures", action="store_true", help="write the text only")
    p.set_defaults(func=cmd_report)
    _add_cosim_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "plot", None):
        _use_file_backend()
    from castor.fmu.runner import FmuError
    from castor.physics.errors import CastorError
    try:
        return args.func(args)
    except (CliError, CastorError, FmuError, FileNotFoundError, ValueError, RuntimeError) as exc:
        print(f"castor: error: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("castor: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
