"""Design-space atlases: the shimmy mode over one to four parameters and speed (``castor atlas``).

An atlas varies 1 ... `MAX_AXES` design parameters of a gear over grids of their values and, at
every combination, the speed over a grid. Per grid cell it holds the dominant (least damped
oscillatory) mode's damping ratio ``zeta`` [-] and damped frequency ``omega_s`` [rad/s], with a
``status`` (0 ok, 1 refused, 2 no oscillatory mode: `castor.analysis.chunks`). Per parameter
combination it holds the critical speed ``v_critical`` [m/s] (the lowest speed at which the gear
turns unstable, interpolated between the grid speeds: `castor.analysis.chunks.critical_speed`) and
the least zeta over the speeds ``least_zeta`` [-].

The result is an N-dimensional labelled dataset (xarray's data model: one dimension per varied
parameter, then ``v``), written as netCDF-4 (a ``.nc`` path, through h5netcdf) or Zarr (a ``.zarr``
path), with units on every variable and the gear (every parameter's value, the load, the castor
version) in the attributes. It is computed and written chunk by chunk (`Layout`): a chunk is a
block of parameter combinations with all their speeds, about `CHUNK_POINTS` points, written into
its region of the file as soon as it is done, so memory stays bounded whatever the grid's size.
The chunks are the same whichever way they run (serially, on local processes or on a Dask
cluster), and each is computed on its own, so the file's values are bit-identical.

Needs the ``[atlas]`` extra (xarray, h5netcdf, zarr; Zarr output also dask): docs/robustness.md.
"""

from __future__ import annotations

import json
import math
import os
import pathlib
import shutil
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np

from castor.io.csv_files import OutputError
from castor.physics.operating_point import check_contact, check_input
from castor.spec.errors import ArgumentError
from castor.spec.parameters import Parameters
from castor.spec.variables import INPUT_NAMES, PARAMETER_NAMES, by_name, closest_names

from .chunks import STATUS_MEANINGS, Chunk, ChunkResult, critical_speed, run_chunks

__all__ = ["Axis", "Layout", "AtlasSpec", "parse_vary", "check_axes", "compute_atlas", "open_atlas",
           "ATLAS_SUFFIXES", "SLICE_QUANTITIES", "MAX_AXES", "MAX_ATLAS_POINTS", "CHUNK_POINTS", "ATLAS_VARIABLES"]

MAX_AXES = 4                 # varied parameters of one atlas
MAX_ATLAS_POINTS = 10**9     # grid cells of one atlas (about 4 h at ~14 us a point: split larger studies)
CHUNK_POINTS = 50_000        # grid cells per chunk: ~1.3 MB of results, a task of about a second
ATLAS_SUFFIXES = (".nc", ".zarr")
SLICE_QUANTITIES = ("zeta", "least_zeta", "v_critical")      # what a slice (castor plot-atlas) shows
# the dataset's variables: (dimensions "grid" (parameters and v) or "combination" (parameters), unit, meaning)
ATLAS_VARIABLES = {
    "zeta": ("grid", "1", "damping ratio of the dominant (least damped oscillatory) mode"),
    "omega_s": ("grid", "rad/s", "damped natural frequency of the dominant mode"),
    "status": ("grid", "1", "0 ok, 1 refused (no valid gear, no contact, the tyre below its minimum speed), "
                            "2 no oscillatory mode"),
    "v_critical": ("combination", "m/s", "lowest speed at which zeta < 0: the first grid speed with zeta < 0, "
                                         "or zeta's crossing of 0 interpolated linearly from the grid speed below "
                                         "where zeta >= 0 there (not where it is undefined); NaN if zeta is "
                                         "nowhere < 0 over the speeds"),
    "least_zeta": ("combination", "1", "least zeta of the dominant mode over the speeds (NaN: none defined)"),
}


@dataclass(frozen=True)
class Axis:
    """One varied parameter: its catalogue ``name`` and its ``values`` (catalogue unit)."""

    name: str
    values: np.ndarray


def _check_name(name: str, option: str) -> str:
    from .critical import NOT_DESIGN_PARAMETERS
    if name == "v":
        raise ArgumentError(f"{option} v: the speed is the atlas's last axis, not a --vary: give it with "
                            "--speeds START:STOP:COUNT [m/s]")
    if name in INPUT_NAMES:
        raise ArgumentError(f"{option} {name}: an input, not a parameter: an atlas varies parameters (hold "
                            f"{name} with --set {name}=VALUE)")
    if name not in PARAMETER_NAMES:
        raise ArgumentError(f"{option} {name}: unknown parameter '{name}'; {closest_names(name, PARAMETER_NAMES)}")
    var = by_name(name)
    if var.kind != "Real":
        raise ArgumentError(f"{option} {name}: a switch ({var.kind}): allowed a real design parameter (sigma, "
                            f"trail, K_lateral, K_steer, ...; castor params); hold {name} with --set")
    if name in NOT_DESIGN_PARAMETERS:
        raise ArgumentError(f"{option} {name}: an initial condition, a tolerance or a nonlinearity, which does not "
                            "move the linear stability boundary: allowed a real design parameter (sigma, trail, "
                            "K_lateral, K_steer, ...; castor params)")
    return name


def parse_vary(text: str, option: str = "--vary") -> Axis:
    """``NAME=START:STOP:COUNT`` or ``NAME=A,B,C`` as an Axis, every value in the catalogue range of NAME;
    ArgumentError naming ``option``, the parameter and the allowed range otherwise."""
    from .sweep import parse_grid
    name, sep, grid = text.partition("=")
    name = name.strip()
    if not sep or not name or not grid.strip():
        raise ArgumentError(f"{option} {text!r} is malformed: allowed NAME=START:STOP:COUNT or NAME=A,B,C")
    _check_name(name, option)
    values = np.asarray(parse_grid(grid.strip(), f"{option} {name}", name), dtype=float)
    if np.any(np.diff(values) <= 0):                # a coordinate xarray selects in and plots draw
        raise ArgumentError(f"{option} {name} {grid.strip()!r} is invalid: allowed increasing values, "
                            "START:STOP:COUNT with START < STOP (e.g. 10:120:30) or a comma-separated list in "
                            "increasing order")
    return Axis(name, values)


def check_axes(axes: Sequence[Axis], n_speeds: int) -> None:
    """1 ... MAX_AXES axes, each parameter once, at most MAX_ATLAS_POINTS cells; ArgumentError otherwise."""
    if not 1 <= len(axes) <= MAX_AXES:
        raise ArgumentError(f"--vary given {len(axes)} times: allowed 1 to {MAX_AXES} parameters")
    names = [a.name for a in axes]
    for name in names:
        _check_name(name, "--vary")
        if names.count(name) > 1:
            raise ArgumentError(f"--vary {name} given twice: allowed each parameter once")
    points = math.prod(len(a.values) for a in axes) * n_speeds
    if points > MAX_ATLAS_POINTS:
        raise ArgumentError(f"atlas too large: {' x '.join(str(len(a.values)) for a in axes)} values x {n_speeds} "
                            f"speeds = {points:.4g} points; allowed at most {MAX_ATLAS_POINTS:.0e}: split it")


@dataclass(frozen=True)
class Layout:
    """How the grid (axes' sizes, then the speeds) is cut into chunks: the leading axes one index at a
    time, the axis ``split`` in blocks of ``block`` indices, the axes after it whole, all speeds.

    Chosen so a chunk holds at most ``chunk_points`` cells where the speeds and the trailing axes
    allow it (one combination with all its speeds is the least a chunk holds)."""

    shape: tuple[int, ...]           # the parameter axes' sizes
    n_speeds: int
    chunk_points: int = CHUNK_POINTS
    split: int = field(init=False)
    block: int = field(init=False)

    def __post_init__(self) -> None:
        d = len(self.shape)
        split, block = 0, self.shape[0] if d else 1
        for j in range(d, 0, -1):                       # the smallest trailing set that still fits
            tail = math.prod(self.shape[j:]) * self.n_speeds
            if tail * self.shape[j - 1] <= self.chunk_points:
                continue
            split, block = j - 1, max(1, self.chunk_points // tail)
            break
        object.__setattr__(self, "split", split)
        object.__setattr__(self, "block", min(block, self.shape[split]))

    @property
    def chunk_shape(self) -> tuple[int, ...]:
        """The chunk's extent along each parameter axis (the file's chunking too)."""
        return tuple([1] * self.split + [self.block] + list(self.shape[self.split + 1:]))

    def regions(self) -> Iterator[tuple[slice, ...]]:
        """Each chunk's region of the parameter axes, in C order."""
        lead = self.shape[:self.split]
        for index in np.ndindex(*lead) if lead else [()]:
            for start in range(0, self.shape[self.split], self.block):
                stop = min(start + self.block, self.shape[self.split])
                yield (tuple(slice(i, i + 1) for i in index) + (slice(start, stop),)
                       + tuple(slice(0, n) for n in self.shape[self.split + 1:]))

    @property
    def n_chunks(self) -> int:
        return math.prod(self.shape[:self.split]) * math.ceil(self.shape[self.split] / self.block)


@dataclass(frozen=True)
class AtlasSpec:
    """An atlas to compute: the gear ``base``, its ``axes``, the ``speeds`` [m/s] and the load ``F_load`` [N];
    ``gear`` names it (a preset or a gear file) in the attributes."""

    base: Parameters
    axes: tuple[Axis, ...]
    speeds: np.ndarray
    F_load: float = 0.0
    gear: str = "table1"
    chunk_points: int = CHUNK_POINTS

    @property
    def layout(self) -> Layout:
        return Layout(tuple(len(a.values) for a in self.axes), len(self.speeds), self.chunk_points)

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    def chunks(self) -> Iterator[tuple[tuple[slice, ...], Chunk]]:
        """(region, Chunk) of every chunk in order: the chunk's combinations in C order of the region."""
        base = self.base.as_dict()
        for region in self.layout.regions():
            grids = np.meshgrid(*(a.values[r] for a, r in zip(self.axes, region)), indexing="ij")
            values = np.stack([g.ravel() for g in grids], axis=1)
            yield region, Chunk(base, self.dims, values, self.speeds, self.F_load)

    def attributes(self) -> dict[str, str | float | int]:
        """The dataset's global attributes: the gear (every parameter), the load, versions, definitions."""
        from castor.version import __version__
        from .sweep import _versions
        return {"title": f"castor atlas of gear {self.gear}: the dominant mode over "
                         f"{', '.join(self.dims)} and speed v",
                "Conventions": "CF-1.8", "source": f"castor-shimmy {__version__}, castor atlas",
                "castor_version": __version__, "gear": self.gear,
                "gear_parameters": json.dumps(self.base.as_dict()),
                "gear_units": json.dumps({n: by_name(n).unit for n in PARAMETER_NAMES}),
                "F_load": float(self.F_load), "F_load_units": "N",
                "varied": json.dumps(list(self.dims)),
                "method": "linearization about straight rolling (castor.eigenvalues); the dominant mode is the "
                          "least damped oscillatory one",
                "chunk_points": int(self.chunk_points), "versions": json.dumps(_versions())}


def _check_output(path: pathlib.Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in ATLAS_SUFFIXES:
        raise OutputError(f"--out {path} is invalid: allowed a .nc (netCDF) or .zarr (Zarr) path "
                          f"(here {path.suffix or 'no suffix'})")
    return suffix


def _temporary(path: pathlib.Path) -> pathlib.Path:
    import secrets
    return path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.part")


class _Netcdf:
    """netCDF-4 through h5netcdf: dimensions, coordinates and attributes first, then each chunk's region."""

    def __init__(self, tmp: pathlib.Path, spec: AtlasSpec) -> None:
        import h5netcdf
        self.file = f = h5netcdf.File(tmp, "w")
        dims = spec.dims + ("v",)
        f.dimensions = {**{a.name: len(a.values) for a in spec.axes}, "v": len(spec.speeds)}
        for name, values in [*((a.name, a.values) for a in spec.axes), ("v", spec.speeds)]:
            var = f.create_variable(name, (name,), "f8", data=np.asarray(values, dtype=float))
            var.attrs.update({"units": by_name(name).unit, "long_name": by_name(name).description})
        chunk = spec.layout.chunk_shape
        for name, (kind, unit, meaning) in ATLAS_VARIABLES.items():
            grid = kind == "grid"
            dtype = "i1" if name == "status" else "f8"
            fill = None if name == "status" else math.nan          # an integer fill value would be masked
            var = f.create_variable(name, dims if grid else spec.dims, dtype,
                                    chunks=chunk + ((len(spec.speeds),) if grid else ()), fillvalue=fill)
            var.attrs.update({"units": unit, "long_name": meaning})
            if name == "status":
                var.attrs.update({"flag_values": np.arange(len(STATUS_MEANINGS), dtype="i1"),
                                  "flag_meanings": " ".join(STATUS_MEANINGS)})
        f.attrs.update(spec.attributes())

    def write(self, region: tuple[slice, ...], arrays: dict[str, np.ndarray]) -> None:
        for name, data in arrays.items():
            grid = ATLAS_VARIABLES[name][0] == "grid"
            self.file.variables[name][region + ((slice(None),) if grid else ())] = data

    def close(self) -> None:
        self.file.close()


class _Zarr:
    """Zarr through xarray: the whole dataset's metadata first (dask arrays, not computed), then each
    chunk's region (``to_zarr(region=...)``)."""

    def __init__(self, tmp: pathlib.Path, spec: AtlasSpec) -> None:
        import dask.array as da
        import xarray as xr
        self.path, self.dims = tmp, spec.dims
        dims = spec.dims + ("v",)
        shape, chunk = spec.layout.shape, spec.layout.chunk_shape
        nv = len(spec.speeds)
        data = {}
        for name, (kind, unit, meaning) in ATLAS_VARIABLES.items():
            grid = kind == "grid"
            dtype = np.int8 if name == "status" else np.float64
            fill = 0 if name == "status" else math.nan               # not written: the template's metadata
            array = da.full(shape + ((nv,) if grid else ()), fill, dtype=dtype,
                            chunks=chunk + ((nv,) if grid else ()))
            attrs: dict[str, object] = {"units": unit, "long_name": meaning}
            if name == "status":
                attrs.update({"flag_values": list(range(len(STATUS_MEANINGS))),
                              "flag_meanings": " ".join(STATUS_MEANINGS)})
            data[name] = xr.Variable(dims if grid else spec.dims, array, attrs)
        coords = {name: xr.Variable((name,), np.asarray(values, dtype=float),
                                    {"units": by_name(name).unit, "long_name": by_name(name).description})
                  for name, values in [*((a.name, a.values) for a in spec.axes), ("v", spec.speeds)]}
        ds = xr.Dataset(data, coords=coords, attrs=spec.attributes())
        ds.to_zarr(tmp, mode="w", compute=False, consolidated=False)
        self.nv = nv

    def write(self, region: tuple[slice, ...], arrays: dict[str, np.ndarray]) -> None:
        import xarray as xr
        dims = self.dims + ("v",)
        block = xr.Dataset({name: ((dims if ATLAS_VARIABLES[name][0] == "grid" else self.dims), data)
                            for name, data in arrays.items()})
        block.to_zarr(self.path, mode="r+", consolidated=False,
                      region={**dict(zip(self.dims, region)), "v": slice(0, self.nv)})

    def close(self) -> None:
        """Nothing to finish: every region is on disk when its write returns."""


def _arrays(result: ChunkResult, speeds: np.ndarray, region: tuple[slice, ...]) -> dict[str, np.ndarray]:
    """A chunk's result shaped as its region: the cells (region, speeds) and the combinations (region)."""
    shape = tuple(r.stop - r.start for r in region)
    least = np.where(np.isnan(result.zeta), np.inf, result.zeta).min(axis=1)
    least[~np.isfinite(least)] = math.nan          # no speed with a dominant mode
    return {"zeta": result.zeta.reshape(shape + (-1,)), "omega_s": result.omega_s.reshape(shape + (-1,)),
            "status": result.status.reshape(shape + (-1,)),
            "v_critical": critical_speed(speeds, result.zeta).reshape(shape), "least_zeta": least.reshape(shape)}


def compute_atlas(spec: AtlasSpec, path: str | pathlib.Path, workers: int = 1, scheduler: str | None = None,
                  connect_timeout: float = 10.0, progress: bool = False) -> dict:
    """Compute the atlas ``spec`` chunk by chunk and write it to ``path`` (.nc: netCDF-4; .zarr: Zarr),
    serially (``workers`` 1), on ``workers`` local processes or on the Dask cluster at ``scheduler``.

    The file is written under a temporary name and renamed when complete (an interrupt leaves no
    partial atlas). Returns a summary: points, chunks, wall time [s], refused and no-mode counts.
    """
    from castor.progress import progress_bar
    path = pathlib.Path(path)
    suffix = _check_output(path)
    speeds = np.asarray(spec.speeds, dtype=float)
    check_axes(spec.axes, len(speeds))
    for v in speeds:
        check_input("v", float(v))
    check_input("F_load", spec.F_load)
    check_contact(spec.base, spec.F_load)
    if workers < 1:
        raise ArgumentError(f"workers = {workers} is invalid: allowed >= 1")
    if spec.chunk_points < 1:
        raise ArgumentError(f"chunk_points = {spec.chunk_points} is invalid: allowed >= 1")
    tmp = _temporary(path)
    layout = spec.layout
    t0 = time.perf_counter()
    counts = np.zeros(len(STATUS_MEANINGS), dtype=np.int64)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        writer = _Netcdf(tmp, spec) if suffix == ".nc" else _Zarr(tmp, spec)
        closed = False
        try:
            regions: deque = deque()

            def feed() -> Iterator[Chunk]:
                for region, chunk in spec.chunks():      # run_chunks takes a few ahead: their regions wait here
                    regions.append(region)
                    yield chunk
            with progress_bar(layout.n_chunks, progress, "atlas", unit="chunk") as bar:
                for result in run_chunks(feed(), workers, scheduler, connect_timeout):
                    region = regions.popleft()
                    writer.write(region, _arrays(result, speeds, region))
                    counts += np.bincount(result.status.ravel(), minlength=len(STATUS_MEANINGS))
                    bar.update()
            wall = time.perf_counter() - t0
            summary = {"points": int(counts.sum()), "chunks": layout.n_chunks, "wall_time_s": wall,
                       **{f"points_{m}": int(c) for m, c in zip(STATUS_MEANINGS, counts)},
                       "execution": f"dask ({scheduler})" if scheduler else
                       (f"process pool ({workers} workers)" if workers > 1 else "serial")}
            writer.close()
            closed = True
        finally:
            if not closed and isinstance(writer, _Netcdf):
                writer.file.close()
        _replace(tmp, path)
    except BaseException:
        if tmp.is_dir():
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            tmp.unlink(missing_ok=True)
        raise
    return summary


def _replace(tmp: pathlib.Path, path: pathlib.Path) -> None:
    """``tmp`` renamed to ``path``, a previous atlas there (file or Zarr folder) removed."""
    if path.is_dir() and not path.is_symlink():
        old = _temporary(path)
        path.rename(old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(tmp, path)


def open_atlas(path: str | pathlib.Path):
    """The atlas at ``path`` as an xarray Dataset (netCDF through h5netcdf, or Zarr)."""
    import xarray as xr
    path = pathlib.Path(path)
    if not path.exists():
        raise FileNotFoundError(f"atlas {path} not found")
    if path.suffix.lower() == ".zarr":
        return xr.open_zarr(path, consolidated=False)
    return xr.open_dataset(path, engine="h5netcdf")
