"""Shimmy risk under tolerances (``castor robust``): how likely a fleet of gears shimmies, and why.

A gear's parameters spread as a tolerance file says (`castor.spec.tolerances`: normal truncated to
the catalogue's range, or uniform; optionally correlated through a Gaussian copula, whose Cholesky
factor correlates the normal scores of the ranks). `robust` samples that fleet and evaluates every
gear at every speed by the batched linearization (`castor.analysis.chunks`); a gear is unstable at
a speed when its dominant (least damped oscillatory) mode has zeta < 0 there.

Estimates, each with a 95 % confidence interval:

* ``p_unstable[v]``: the probability that a gear is unstable at v; ``p_unstable_up_to[v]``: that it
  is unstable at some grid speed up to v (the first speeds' union).
* Quasi-Monte Carlo (default): `REPLICATES` independently scrambled Sobol sequences
  (scipy.stats.qmc.Sobol, seeded), each of samples / replicates points; the estimate is the
  replicates' mean and its interval Student's t over them (randomized QMC: the replicates are
  independent and unbiased, so the interval is exact in its assumptions, not asymptotic in the
  Sobol sequence's). Plain Monte Carlo (``method="mc"``): the Wilson score interval. When no
  tolerance spreads, every sample is the nominal gear: the exact value, an interval of zero width.
* Sensitivities: the Sobol first-order and total indices (S1, ST) of the critical speed (the lowest
  speed of instability, interpolated between grid speeds; a gear stable over the speeds counts as
  the top speed, and the censored fraction is reported), or of zeta at one speed, for each
  spreading parameter, with SALib (Saltelli's design with scrambled Sobol points, its estimators and
  bootstrap intervals). Sobol indices are defined for independent inputs: a correlation of the
  tolerance file is left out of this design (the risk estimates keep it), and the result says so.

With every tolerance zero each sample is the gear itself: the probabilities are 0 or 1, the
deterministic answer. A tolerance of ``freeplay`` takes the describing-function path
(`castor.analysis.freeplay`): a gear with freeplay counts as unstable where any of the equivalent
stiffnesses ``K_steer g`` (g in DF_GAINS) is, and the result names that path.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from castor.physics.operating_point import check_contact, check_input
from castor.spec.errors import ArgumentError
from castor.spec.parameters import Parameters
from castor.spec.tolerances import Tolerance, Tolerances
from castor.spec.variables import by_name, in_range, range_text

from .chunks import STATUS_OK, Chunk, ChunkRunner, critical_speed

__all__ = ["RobustSpec", "RobustResult", "robust", "unit_to_values", "sobol_indices", "wilson_interval",
           "replicate_interval", "write_netcdf", "METHODS", "REPLICATES", "CONFIDENCE", "MAX_SAMPLES", "CHUNK_GEARS"]

METHODS = ("qmc", "mc")
REPLICATES = 16           # independently scrambled Sobol sequences of a QMC estimate
CONFIDENCE = 0.95         # every interval's level
MAX_SAMPLES = 10**7       # gears of one study (10^9 points at 100 speeds: hours; split larger studies)
CHUNK_GEARS = 500         # gears per chunk (x speeds: the points of a task)
EDGE = 1e-12              # unit-cube points kept inside (0, 1): a normal score stays finite
FREEPLAY_PATH = ("describing function (castor.analysis.freeplay): a gear with freeplay counts as unstable "
                 "where the linear gear with any of the equivalent spring stiffnesses K_steer g, "
                 "g in {gains}, is; the verdict does not depend on the band's width")


@dataclass(frozen=True)
class RobustSpec:
    """A tolerance study: the gear ``base``, its ``tolerances``, the ``speeds`` [m/s] and the load
    ``F_load`` [N]; ``samples`` gears by ``method`` ("qmc" in ``replicates`` replicates, or "mc") from
    ``seed``; ``sobol_samples`` base samples of the sensitivity design (0: none; a power of 2) of the
    critical speed, or of zeta at ``zeta_at`` [m/s] when given; ``gear`` names the gear."""

    base: Parameters
    tolerances: Tolerances
    speeds: np.ndarray
    samples: int
    seed: int = 0
    method: str = "qmc"
    replicates: int = REPLICATES
    sobol_samples: int = 0
    zeta_at: float | None = None
    F_load: float = 0.0
    gear: str = "table1"
    chunk_gears: int = CHUNK_GEARS


@dataclass
class RobustResult:
    """The estimates (module docstring), every array over ``speeds``; ``to_dict`` is the JSON."""

    speeds: np.ndarray
    p_unstable: np.ndarray
    p_unstable_ci: np.ndarray          # (speeds, 2)
    p_unstable_up_to: np.ndarray
    p_unstable_up_to_ci: np.ndarray
    p_no_mode: np.ndarray              # no oscillatory mode, or refused: counted stable
    v_critical_quantiles: dict[str, float | None]
    samples: int
    sensitivity: dict | None
    metadata: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {**self.metadata, "speeds": self.speeds.tolist(), "p_unstable": self.p_unstable.tolist(),
                "p_unstable_ci": self.p_unstable_ci.tolist(), "p_unstable_up_to": self.p_unstable_up_to.tolist(),
                "p_unstable_up_to_ci": self.p_unstable_up_to_ci.tolist(), "p_no_mode": self.p_no_mode.tolist(),
                "v_critical_quantiles": self.v_critical_quantiles, "samples": self.samples,
                "sensitivity": self.sensitivity,
                "units": {"speeds": "m/s", "p_unstable": "1", "v_critical_quantiles": "m/s",
                          "sensitivity.indices": "1"}}


# ---------------------------------------------------------------- the fleet's parameters
def _marginal(t: Tolerance, nominal: float, u: np.ndarray) -> np.ndarray:
    """The values of one tolerance at the unit-interval points ``u`` (its inverse distribution function)."""
    if t.distribution == "uniform":
        assert t.low is not None and t.high is not None
        return t.low + u * (t.high - t.low)
    mean = nominal if t.mean is None else t.mean
    if t.sd == 0.0:
        return np.full(u.shape, mean)
    from scipy.stats import truncnorm
    var = by_name(t.name)
    lo = -math.inf if var.low is None else (var.low - mean) / t.sd
    hi = math.inf if var.high is None else (var.high - mean) / t.sd
    return np.clip(truncnorm.ppf(u, lo, hi, loc=mean, scale=t.sd), var.low, var.high)


def unit_to_values(tolerances: Tolerances, base: Parameters, u: np.ndarray, correlated: bool = True) -> np.ndarray:
    """Points ``u`` of the unit cube (n x len(tolerances)) as parameter values: through the Gaussian
    copula of the correlation (when ``correlated``), then each marginal's inverse distribution function."""
    from scipy.stats import norm
    u = np.clip(np.asarray(u, dtype=float), EDGE, 1.0 - EDGE)
    names = list(tolerances.names)
    if correlated and tolerances.correlated:
        idx = [names.index(n) for n in tolerances.correlated]
        chol = np.linalg.cholesky(np.array(tolerances.correlation))
        u = u.copy()
        u[:, idx] = norm.cdf(norm.ppf(u[:, idx]) @ chol.T)
        u = np.clip(u, EDGE, 1.0 - EDGE)
    return np.column_stack([_marginal(t, float(getattr(base, t.name)), u[:, k])
                            for k, t in enumerate(tolerances.tolerances)])


def _unit_samples(method: str, n: int, d: int, seed: int, replicates: int) -> list[np.ndarray]:
    """The unit-cube samples, one array per replicate (one for MC)."""
    if method == "mc":
        return [np.random.default_rng(seed).random((n, d))]
    from scipy.stats import qmc
    per = math.ceil(n / replicates)
    out = []
    for child in np.random.SeedSequence(seed).spawn(replicates):
        engine = qmc.Sobol(d, scramble=True, seed=np.random.default_rng(child))
        with warnings.catch_warnings():           # n not a power of 2: still an unbiased scrambled estimate
            warnings.simplefilter("ignore", UserWarning)
            out.append(engine.random(per))
    return out


# ---------------------------------------------------------------- the verdicts of many gears
def _freeplay_rows(spec: RobustSpec, names: list[str], values: np.ndarray) -> tuple[list[str], np.ndarray, dict, int]:
    """The rows the describing-function path evaluates: each gear once per gain of DF_GAINS, with freeplay 0
    and K_steer scaled (a gear without freeplay: every gain 1); (names, rows, base, gains)."""
    from .freeplay import DF_GAINS
    base = spec.base.replace(freeplay=0.0).as_dict()
    k_steer = values[:, names.index("K_steer")] if "K_steer" in names else np.full(len(values), spec.base.K_steer)
    freeplay = values[:, names.index("freeplay")]
    gains = np.array(DF_GAINS)
    effective = np.where(freeplay[:, None] > 0.0, gains[None, :], 1.0)          # (gears, gains)
    keep = [i for i, n in enumerate(names) if n not in ("freeplay", "K_steer")]
    rows = np.repeat(values[:, keep], len(gains), axis=0)
    rows = np.column_stack([rows, (k_steer[:, None] * effective).ravel()])
    return [names[i] for i in keep] + ["K_steer"], rows, base, len(gains)


def _zetas(spec: RobustSpec, names: list[str], values: np.ndarray, speeds: np.ndarray,
           runner: ChunkRunner) -> Iterator[tuple[slice, np.ndarray]]:
    """(gear rows, zeta over speeds with NaN where no dominant mode) in chunks of ``spec.chunk_gears``."""
    from .freeplay import DF_GAINS
    freeplay = "freeplay" in names
    step = spec.chunk_gears

    def chunks() -> Iterator[Chunk]:
        for start in range(0, len(values), step):
            block = values[start:start + step]
            if freeplay:
                n, rows, base, _ = _freeplay_rows(spec, names, block)
                yield Chunk(base, tuple(n), rows, speeds, spec.F_load)
            else:
                yield Chunk(spec.base.as_dict(), tuple(names), block, speeds, spec.F_load)
    for k, result in enumerate(runner.map(chunks())):
        z = np.where(result.status == STATUS_OK, result.zeta, np.nan)
        if freeplay:                      # the least zeta over the gains (NaN only when no gain has a mode)
            z = z.reshape(-1, len(DF_GAINS), len(speeds))
            z = np.where(np.isnan(z), np.inf, z).min(axis=1)
            z[np.isinf(z)] = np.nan
        start = k * step
        yield slice(start, start + len(z)), z


# ---------------------------------------------------------------- intervals
def wilson_interval(successes: np.ndarray, n: int, level: float = CONFIDENCE) -> np.ndarray:
    """The Wilson score interval of a binomial proportion, (..., 2)."""
    from scipy.stats import norm
    z = norm.ppf(0.5 + level / 2)
    p = np.asarray(successes, dtype=float) / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return np.stack([np.clip(centre - half, 0, 1), np.clip(centre + half, 0, 1)], axis=-1)


def replicate_interval(estimates: np.ndarray, size: int, level: float = CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
    """(mean, interval (..., 2)) of independent replicate estimates (axis 0) of proportions over ``size``
    points each: Student's t, at least +-1 / size wide, clipped to [0, 1].

    The floor is the estimates' resolution: scrambled Sobol points stratify, so an indicator of a
    half-space of one parameter is counted to within one point in every replicate, and replicates
    that all agree would otherwise give an interval of zero width that misses the probability."""
    from scipy.stats import t as student
    r = estimates.shape[0]
    mean = estimates.mean(axis=0)
    half = student.ppf(0.5 + level / 2, r - 1) * estimates.std(axis=0, ddof=1) / math.sqrt(r)
    half = np.maximum(half, 1.0 / size)
    return mean, np.stack([np.clip(mean - half, 0, 1), np.clip(mean + half, 0, 1)], axis=-1)


# ---------------------------------------------------------------- sensitivities
def check_salib() -> None:
    """Raise ImportError, with the remedy, when SALib is missing or cannot run beside this pandas:
    SALib 1.5 (the last for numpy 1.26) calls pd.unique on a list, which pandas 3 refuses."""
    from importlib import metadata
    try:
        salib = metadata.version("SALib")
    except metadata.PackageNotFoundError:
        raise ImportError("castor robust's sensitivities need SALib: pip install 'castor-shimmy[atlas]'") from None
    try:
        pandas = metadata.version("pandas")
    except metadata.PackageNotFoundError:
        return
    if _major_minor(salib) < (1, 6) and _major_minor(pandas) >= (3, 0):
        raise ImportError(f"SALib {salib} does not run with pandas {pandas} (it needs pandas < 3): "
                          "pip install 'pandas<3', or SALib >= 1.6 (which needs numpy 2)")


def _major_minor(version: str) -> tuple[int, ...]:
    return tuple(int("".join(ch for ch in part if ch.isdigit()) or 0) for part in version.split(".")[:2])


def sobol_indices(names: Sequence[str], model: Callable[[np.ndarray], np.ndarray], n: int, seed: int = 0,
                  level: float = CONFIDENCE) -> dict[str, dict[str, float]]:
    """Sobol first-order and total indices of ``model`` (unit-cube points (m, d) -> outputs (m,)) for
    independent uniform inputs ``names``, with SALib: Saltelli's design of ``n`` (a power of 2) scrambled
    Sobol base points, n (d + 2) evaluations, and its estimators with bootstrap intervals at ``level``."""
    check_salib()
    from SALib.analyze import sobol as analyze
    from SALib.sample import sobol as sample
    problem = {"num_vars": len(names), "names": list(names), "bounds": [[0.0, 1.0]] * len(names)}
    X = sample.sample(problem, n, calc_second_order=False, scramble=True, seed=seed)
    Y = np.asarray(model(X), dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        si = analyze.analyze(problem, Y, calc_second_order=False, conf_level=level, seed=seed)
    return {name: {"S1": float(si["S1"][k]), "S1_conf": float(si["S1_conf"][k]), "ST": float(si["ST"][k]),
                   "ST_conf": float(si["ST_conf"][k])} for k, name in enumerate(names)}


def _sensitivity(spec: RobustSpec, runner: ChunkRunner) -> dict | None:
    spread = [t.name for t in spec.tolerances.tolerances if not t.fixed]
    if spec.sobol_samples == 0:
        return None
    output = "v_critical" if spec.zeta_at is None else f"zeta at {spec.zeta_at:g} m/s"
    result: dict = {"output": output, "base_samples": spec.sobol_samples, "confidence": CONFIDENCE,
                    "method": "SALib: Saltelli's design with scrambled Sobol points (SALib.sample.sobol), "
                              "Saltelli's and Jansen's estimators with bootstrap intervals (SALib.analyze.sobol)"}
    if not spread:
        return {**result, "indices": {}, "note": "no tolerance spreads: no sensitivities"}
    if spec.tolerances.correlated:
        result["note"] = ("Sobol indices assume independent inputs: the correlation of the tolerance file is left "
                          "out of this design (the probabilities keep it)")
    speeds = spec.speeds if spec.zeta_at is None else np.array([spec.zeta_at])
    names = list(spec.tolerances.names)
    held = np.array([0.5] * len(names))
    censored = [0]

    def model(u: np.ndarray) -> np.ndarray:
        full = np.tile(held, (len(u), 1))
        full[:, [names.index(n) for n in spread]] = u
        values = unit_to_values(spec.tolerances, spec.base, full, correlated=False)
        y = np.empty(len(u))
        for rows, z in _zetas(spec, names, values, speeds, runner):
            if spec.zeta_at is None:
                v = critical_speed(speeds, z)
                censored[0] += int(np.isnan(v).sum())
                y[rows] = np.where(np.isnan(v), speeds[-1], v)
            else:
                y[rows] = z[:, 0]
        bad = int(np.isnan(y).sum())
        if bad:
            raise ArgumentError(f"--zeta-at {spec.zeta_at:g}: {bad} gears of the sensitivity design have no "
                                "oscillatory mode there: choose another speed, or the critical speed (default)")
        result["evaluations"] = len(u)
        result["variance"] = float(np.var(y))
        return y

    held_fixed = [t for t in spec.tolerances.tolerances if t.fixed]
    indices = sobol_indices(spread, model, spec.sobol_samples, spec.seed)
    if spec.zeta_at is None:
        result["censored"] = censored[0] / result["evaluations"]
    if result["variance"] == 0.0:
        indices = {n: dict.fromkeys(("S1", "S1_conf", "ST", "ST_conf"), 0.0) for n in spread}
        result["note"] = (result.get("note", "") + "; " if "note" in result else "") + \
            "the output does not vary over the design: every index 0"
    result["indices"] = indices
    result["fixed"] = [t.name for t in held_fixed]
    return result


# ---------------------------------------------------------------- the study
def check_spec(spec: RobustSpec) -> None:
    """ArgumentError (or OperatingPointError) naming the argument, before any work."""
    if spec.method not in METHODS:
        raise ArgumentError(f"--method {spec.method!r} is invalid: allowed {', '.join(METHODS)}")
    if not 1 <= spec.samples <= MAX_SAMPLES:
        raise ArgumentError(f"--samples {spec.samples} is invalid: allowed 1 to {MAX_SAMPLES}")
    if spec.method == "qmc" and not 2 <= spec.replicates <= spec.samples:
        raise ArgumentError(f"--replicates {spec.replicates} is invalid: allowed 2 to --samples ({spec.samples}): "
                            "the interval is Student's t over the replicates")
    n = spec.sobol_samples
    if n < 0 or (n and (n & (n - 1) or n < 16)):
        raise ArgumentError(f"--sobol-samples {n} is invalid: allowed 0 (none) or a power of 2 >= 16 (Saltelli's "
                            "design of scrambled Sobol points)")
    if spec.seed < 0:
        raise ArgumentError(f"--seed {spec.seed} is invalid: allowed an integer >= 0")
    if spec.chunk_gears < 1:
        raise ArgumentError(f"chunk_gears = {spec.chunk_gears} is invalid: allowed >= 1")
    if len(spec.speeds) < 1:
        raise ArgumentError("--speeds is empty: allowed at least one speed [m/s]")
    for v in spec.speeds:
        check_input("v", float(v))
    if spec.zeta_at is not None:
        if not in_range(by_name("v"), float(spec.zeta_at)):
            raise ArgumentError(f"--zeta-at {spec.zeta_at:g} is invalid: allowed a speed [m/s], "
                                f"{range_text(by_name('v'))}")
    check_input("F_load", spec.F_load)
    check_contact(spec.base, spec.F_load)


def robust(spec: RobustSpec, workers: int = 1, scheduler: str | None = None, connect_timeout: float = 10.0,
           progress: bool = False) -> RobustResult:
    """The tolerance study ``spec`` (module docstring), serially, on ``workers`` processes or on Dask."""
    from castor.progress import progress_bar
    from castor.version import __version__
    from .sweep import _versions
    check_spec(spec)
    t0 = time.perf_counter()
    speeds = np.asarray(spec.speeds, dtype=float)
    names = list(spec.tolerances.names)
    units = _unit_samples(spec.method, spec.samples, len(names), spec.seed, spec.replicates)
    unstable = np.zeros((len(units), len(speeds)))
    up_to = np.zeros((len(units), len(speeds)))
    no_mode = np.zeros(len(speeds))
    replicate = np.concatenate([np.full(len(u), r) for r, u in enumerate(units)])
    values = unit_to_values(spec.tolerances, spec.base, np.concatenate(units))
    v_crit = np.empty(len(values))
    total = len(values)
    with ChunkRunner(workers, scheduler, connect_timeout) as runner:
        with progress_bar(total, progress, "robust", unit="gear") as bar:
            for rows, z in _zetas(spec, names, values, speeds, runner):
                with np.errstate(invalid="ignore"):
                    neg = z < 0
                np.add.at(unstable, replicate[rows], neg)
                np.add.at(up_to, replicate[rows], np.logical_or.accumulate(neg, axis=1))
                no_mode += np.isnan(z).sum(axis=0)
                v_crit[rows] = critical_speed(speeds, z)
                bar.update(rows.stop - rows.start)
        sensitivity = _sensitivity(spec, runner)
    sizes = np.array([len(u) for u in units], dtype=float)
    if all(t.fixed for t in spec.tolerances.tolerances):    # every sample the nominal gear: no uncertainty
        p, q = unstable.sum(axis=0) / total, up_to.sum(axis=0) / total
        p_ci, q_ci = np.stack([p, p], axis=-1), np.stack([q, q], axis=-1)
        interval = "none: no tolerance spreads, every sample is the nominal gear: the exact value, zero width"
    elif spec.method == "mc":
        p, p_ci = unstable[0] / total, wilson_interval(unstable[0], total)
        q, q_ci = up_to[0] / total, wilson_interval(up_to[0], total)
        interval = f"Wilson score interval, {CONFIDENCE:.0%}, over {total} Monte Carlo samples"
    else:
        p, p_ci = replicate_interval(unstable / sizes[:, None], int(sizes[0]))
        q, q_ci = replicate_interval(up_to / sizes[:, None], int(sizes[0]))
        interval = (f"randomized QMC, {CONFIDENCE:.0%}: Student's t over {len(units)} independently scrambled Sobol "
                    f"replicates of {int(sizes[0])} samples each, at least +-1/{int(sizes[0])} (one sample of a "
                    "replicate) wide")
    vc = v_crit
    stable = np.isnan(vc)
    quantiles: dict[str, float | None] = {"fraction_stable_over_speeds": float(stable.mean())}
    for level in (0.05, 0.5, 0.95):            # a gear stable over the speeds: above every critical speed
        x = float(np.quantile(np.where(stable, np.inf, vc), level, method="inverted_cdf"))
        quantiles[f"q{round(level * 100):02d}"] = x if math.isfinite(x) else None
    from .freeplay import DF_GAINS
    metadata = {
        "command": "castor robust", "gear": spec.gear, "gear_parameters": spec.base.as_dict(),
        "tolerances": spec.tolerances.source,
        "toleranced": [{k: v for k, v in vars(t).items() if v is not None} for t in spec.tolerances.tolerances],
        "correlation": {"parameters": list(spec.tolerances.correlated),
                        "matrix": [list(r) for r in spec.tolerances.correlation]}
        if spec.tolerances.correlated else None,
        "F_load": spec.F_load, "method": spec.method, "seed": spec.seed,
        "replicates": len(units) if spec.method == "qmc" else None, "confidence_interval": interval,
        "unstable": "the dominant (least damped oscillatory) mode has zeta < 0 (linearization about straight "
                    "rolling); a gear without an oscillatory mode at a speed, or refused there, counts as stable",
        "freeplay": FREEPLAY_PATH.format(gains=", ".join(f"{g:g}" for g in DF_GAINS)) if "freeplay" in names
        else None,
        "castor_version": __version__, "versions": _versions(), "wall_time_s": time.perf_counter() - t0,
    }
    return RobustResult(speeds, p, p_ci, q, q_ci, no_mode / total, quantiles, total, sensitivity, metadata)


def write_netcdf(path, document: dict):
    """The results as a netCDF-4 file (h5netcdf): the probabilities over v, the indices over the parameters,
    everything else as JSON in the attributes. Written whole or not at all."""
    import json
    import xarray as xr
    from castor.io.csv_files import replaced_atomically
    v = np.asarray(document["speeds"])
    data = {}
    for name, what in (("p_unstable", "probability that a gear is unstable (zeta < 0) at v"),
                       ("p_unstable_up_to", "probability that a gear is unstable at some grid speed <= v")):
        ci = np.asarray(document[f"{name}_ci"])
        data[name] = (("v",), np.asarray(document[name]), {"units": "1", "long_name": what})
        for end, k in (("low", 0), ("high", 1)):
            data[f"{name}_ci_{end}"] = (("v",), ci[:, k], {"units": "1", "long_name": f"{end} end of the 95 % "
                                                          f"confidence interval of {name}"})
    data["p_no_mode"] = (("v",), np.asarray(document["p_no_mode"]),
                         {"units": "1", "long_name": "fraction of the gears without an oscillatory mode at v"})
    coords = {"v": ("v", v, {"units": "m/s", "long_name": "forward speed"})}
    sens = document.get("sensitivity") or {}
    indices = sens.get("indices") or {}
    if indices:
        names = list(indices)
        coords["parameter"] = ("parameter", np.array(names, dtype=object),
                               {"units": "-", "long_name": "toleranced parameter (catalogue name)"})
        output = sens.get("output", "the output")
        for key, what in (("S1", "first-order Sobol index"), ("S1_conf", "half-width of the 95 % interval of S1"),
                          ("ST", "total Sobol index"), ("ST_conf", "half-width of the 95 % interval of ST")):
            data[key] = (("parameter",), np.array([indices[n][key] for n in names]),
                         {"units": "1", "long_name": f"{what} of {output}"})
    rest = {k: v for k, v in document.items() if k not in data and k not in ("speeds", "p_unstable_ci",
                                                                              "p_unstable_up_to_ci")}
    ds = xr.Dataset(data, coords=coords, attrs={"title": "castor robust: shimmy risk under tolerances",
                                                "document": json.dumps(rest, default=float)})
    with replaced_atomically(path, "wb") as f:
        f.write(ds.to_netcdf(engine="h5netcdf"))
    return path
