"""Design-space atlases (castor.analysis.atlas, castor atlas, castor plot-atlas): the cells against
castor.dominant_mode, the critical speeds against the grid's own interpolation, the chunking (a grid
cut in many chunks writes what one chunk writes; serial, a process pool and Dask write the same
bits), the two file formats and the one-line refusals."""

import math

import numpy as np
import pytest

import castor
from castor import Parameters
from castor.analysis.atlas import AtlasSpec, Axis, Layout, compute_atlas, open_atlas
from castor.analysis.chunks import STATUS_NO_MODE, STATUS_OK, critical_speed
from castor.cli import main

# sigma x trail of Table 1 over speed: unstable bands at low damping, none at high; 4 x 3 x 6 = 72 cells
AXES = (Axis("sigma", np.array([5.0, 30.0, 70.0, 120.0])), Axis("trail", np.array([0.05, 0.1, 0.2])))
SPEEDS = np.array([0.0, 5.0, 12.0, 20.0, 30.0, 40.0])
VARIABLES = ("zeta", "omega_s", "status", "v_critical", "least_zeta")


def _needs_the_atlas_extra() -> None:
    """Skip without xarray and h5netcdf (the [atlas] extra; CI installs it). In the test, not the module:
    the suite's collection, and docs/development.md's marker counts, are the same in every venv."""
    pytest.importorskip("xarray")
    pytest.importorskip("h5netcdf")


def _values(ds) -> dict[str, np.ndarray]:
    return {name: np.asarray(ds[name].values) for name in VARIABLES}


def _same_bits(a: dict, b: dict) -> bool:
    return all(a[k].dtype == b[k].dtype and a[k].tobytes() == b[k].tobytes() for k in VARIABLES)


@pytest.fixture(scope="module")
def atlases(tmp_path_factory):
    """The atlas in chunks of at most 2 combinations (8 chunks) to netCDF and Zarr, and in one chunk to netCDF."""
    _needs_the_atlas_extra()
    pytest.importorskip("dask")
    folder = tmp_path_factory.mktemp("atlas")
    many = AtlasSpec(Parameters(), AXES, SPEEDS, chunk_points=12)
    one = AtlasSpec(Parameters(), AXES, SPEEDS, chunk_points=10**6)
    assert many.layout.n_chunks == 8 and one.layout.n_chunks == 1       # 4 sigmas x (2 + 1) trails
    out = {}
    for name, spec, suffix in (("many", many, ".nc"), ("zarr", many, ".zarr"), ("one", one, ".nc")):
        compute_atlas(spec, folder / f"{name}{suffix}")
        out[name] = open_atlas(folder / f"{name}{suffix}")
    return out


@pytest.mark.slow
def test_atlas_cells_are_castor_eigenvalues_at_random_cells(atlases):
    """Ten random cells: zeta and omega_s equal castor.dominant_mode's to 1e-10 relative (the batched
    linearization's promise), status 2 exactly where castor.dominant_mode finds no oscillatory mode."""
    ds = atlases["many"]
    rng = np.random.default_rng(7)
    for _ in range(10):
        i, j, k = rng.integers(4), rng.integers(3), rng.integers(len(SPEEDS))
        p = Parameters(sigma=float(AXES[0].values[i]), trail=float(AXES[1].values[j]))
        cell = ds.isel(sigma=i, trail=j, v=k)
        try:
            mode = castor.dominant_mode(p, float(SPEEDS[k]))
        except ValueError:
            assert int(cell.status) == STATUS_NO_MODE and math.isnan(float(cell.zeta))
            continue
        assert int(cell.status) == STATUS_OK
        assert float(cell.zeta) == pytest.approx(mode.zeta, rel=1e-10, abs=1e-14)
        assert float(cell.omega_s) == pytest.approx(mode.omega_s, rel=1e-10)


@pytest.mark.slow
def test_critical_speeds_interpolate_the_first_crossing(atlases):
    """v_critical: the lowest speed where zeta < 0, zeta's first sign change interpolated linearly (a
    closed form on the grid); NaN for the gears stable over the speeds (sigma 120 is)."""
    ds = atlases["many"]
    zeta = ds.zeta.values
    for i in range(4):
        for j in range(3):
            z, v_c = zeta[i, j], float(ds.v_critical.values[i, j])
            first = [k for k in range(len(SPEEDS)) if z[k] < 0]
            if not first:
                assert math.isnan(v_c)
            elif first[0] == 0 or not z[first[0] - 1] >= 0:
                assert v_c == SPEEDS[first[0]]
            else:
                k = first[0] - 1
                assert SPEEDS[k] <= v_c < SPEEDS[k + 1]
                assert np.interp(v_c, SPEEDS[k:k + 2], z[k:k + 2]) == pytest.approx(0.0, abs=1e-12)
            assert float(ds.least_zeta.values[i, j]) == np.nanmin(z)
    assert np.isnan(ds.v_critical.values[-1]).all() and np.isfinite(ds.v_critical.values[0]).all()
    assert critical_speed(np.array([0.0, 1.0]), np.array([[1.0, -1.0]]))[0] == 0.5


@pytest.mark.parametrize("zeta,expected", [
    ([1.0, -1.0, -2.0, 1.0], 0.5),           # the first crossing, interpolated
    ([-1.0, 1.0, 1.0, 1.0], 0.0),            # unstable at the lowest speed
    ([0.0, -1.0, 1.0, 1.0], 0.0),            # zeta = 0 at a grid speed: the crossing is there
    ([math.nan, -1.0, -2.0, 1.0], 1.0),      # no mode at the lowest speed, then unstable (once NaN)
    ([1.0, math.nan, -1.0, 1.0], 2.0),       # a gap below the first unstable speed (once NaN)
    ([2.0, 1.0, -1.0, math.nan], 1.5),
    ([1.0, math.nan, 1.0, 0.0], math.nan),   # never < 0
])
def test_critical_speed_is_the_first_unstable_grid_speed_or_the_crossing_below_it(zeta, expected):
    """v_critical on the grid 0, 1, 2, 3 m/s by hand: a gear unstable after speeds without an
    oscillatory mode is unstable there, not stable over the speeds (it was NaN)."""
    got = critical_speed(np.array([0.0, 1.0, 2.0, 3.0]), np.array([zeta]))[0]
    assert got == pytest.approx(expected, abs=1e-15, nan_ok=True)


def test_a_gear_without_a_mode_at_rest_shimmies_in_the_atlas_where_critical_speeds_finds_it():
    """Table 1 with sigma 25.71, trail 0.05 (a cell of a sigma x trail atlas) has no oscillatory mode at
    0 m/s and shimmies from 2.85 m/s (castor.analysis.stability.critical_speeds, root-found): its
    v_critical lies within one grid step above that onset (it was NaN, "stable over the speeds")."""
    from castor.analysis.chunks import Chunk, evaluate_chunk
    from castor.analysis.stability import critical_speeds
    speeds = np.linspace(0.0, 80.0, 20)
    base = Parameters()
    result = evaluate_chunk(Chunk(base.as_dict(), ("sigma", "trail"), np.array([[180.0 / 7.0, 0.05]]), speeds))
    assert result.status[0, 0] == STATUS_NO_MODE
    onset = critical_speeds(base.replace(sigma=180.0 / 7.0, trail=0.05), v_min=0.5, v_max=80.0)[0]
    assert onset.becomes_unstable
    v_c = critical_speed(speeds, result.zeta)[0]
    assert onset.v <= v_c <= onset.v + speeds[1], f"v_critical {v_c} against the onset {onset.v} m/s"


@pytest.mark.slow
def test_chunked_files_hold_what_one_chunk_writes(atlases):
    """8 chunks to netCDF, 8 to Zarr and 1 to netCDF: the same bits, the same labels, units and gear."""
    many, zarr, one = (_values(atlases[k]) for k in ("many", "zarr", "one"))
    assert _same_bits(many, one) and _same_bits(many, zarr)
    ds = atlases["zarr"]
    assert ds.zeta.dims == ("sigma", "trail", "v") and ds.v_critical.dims == ("sigma", "trail")
    assert ds.sigma.attrs["units"] == "N.m.s/rad" and ds.v.attrs["units"] == "m/s"
    assert ds.omega_s.attrs["units"] == "rad/s" and ds.attrs["gear"] == "table1"
    assert '"m_arm": 18.0' in ds.attrs["gear_parameters"] and ds.attrs["castor_version"]


def test_layout_covers_the_grid_once():
    """Every cell in exactly one chunk, chunks within chunk_points where one combination's speeds fit."""
    for shape, nv, cp in [((7, 5, 3), 11, 100), ((4,), 50, 10), ((3, 2, 2, 2), 2, 5), ((30, 30), 100, 50_000)]:
        layout = Layout(shape, nv, cp)
        seen = np.zeros(shape, dtype=int)
        for region in layout.regions():
            seen[region] += 1
            cells = math.prod(r.stop - r.start for r in region) * nv
            assert cells <= max(cp, nv), (shape, region)
        assert (seen == 1).all() and layout.n_chunks == len(list(layout.regions()))


@pytest.mark.slow
def test_serial_pool_and_dask_write_the_same_bits(tmp_path):
    """A small grid serially, on 2 local processes and on a Dask LocalCluster: bit-identical files."""
    _needs_the_atlas_extra()
    distributed = pytest.importorskip("distributed")
    spec = AtlasSpec(Parameters(), (Axis("sigma", np.array([10.0, 40.0])), Axis("K_camber", np.array([3e4, 6e4]))),
                     np.array([5.0, 20.0, 35.0]), chunk_points=3)
    compute_atlas(spec, tmp_path / "serial.nc")
    compute_atlas(spec, tmp_path / "pool.nc", workers=2)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        summary = compute_atlas(spec, tmp_path / "dask.nc", scheduler=cluster.scheduler_address)
    assert summary["execution"].startswith("dask")
    serial, pool, dask = (_values(open_atlas(tmp_path / f"{k}.nc")) for k in ("serial", "pool", "dask"))
    assert _same_bits(serial, pool) and _same_bits(serial, dask)


@pytest.mark.slow
def test_castor_atlas_and_plot_atlas_write_the_file_and_the_slices(tmp_path, capsys):
    _needs_the_atlas_extra()
    out = tmp_path / "a.nc"
    assert main(["atlas", "--vary", "sigma=10:120:3", "--vary", "trail=0.05,0.2", "--speeds", "5:35:3",
                 "--out", str(out), "--plot", str(tmp_path / "a.png"), "--quiet"]) == 0
    assert "18 points" in capsys.readouterr().out
    ds = open_atlas(out)
    assert dict(ds.sizes) == {"sigma": 3, "trail": 2, "v": 3}
    for extra in (["--x", "trail", "--y", "sigma", "--at", "v=20"], ["--x", "v", "--y", "sigma", "--at", "trail=0.2"]):
        png = tmp_path / f"{extra[1]}.png"
        assert main(["plot-atlas", str(out), *extra, "--plot", str(png)]) == 0
        assert png.stat().st_size > 10_000
    assert main(["plot-atlas", str(out), "--x", "trail", "--y", "sigma", "--of", "zeta", "--plot",
                 str(tmp_path / "x.png")]) == 2
    assert "--at v=VALUE is needed" in capsys.readouterr().err


@pytest.mark.parametrize("vary,message", [
    (["v=0:1:2"], "--vary v: the speed is the atlas's last axis"),
    (["F_load=0:1:2"], "--vary F_load: an input, not a parameter"),
    (["sigmaa=1:2:3"], "unknown parameter 'sigmaa'; did you mean sigma"),
    (["sigma=-1:2:3"], "-1 N m s/rad is outside the allowed 0 <= sigma <= 100000 N m s/rad"),
    (["tyre=0,1"], "--vary tyre: a switch"),
    (["freeplay=0:0.1:3"], "does not move the linear stability boundary"),
    (["sigma=1:2:3", "sigma=1:2:2"], "--vary sigma given twice"),
    ([f"{n}=1:2:2" for n in ("sigma", "trail", "K_camber", "K_lateral", "m_arm")], "allowed 1 to 4 parameters"),
    (["sigma"], "--vary 'sigma' is malformed"),
    (["sigma=120:10:3"], "--vary sigma '120:10:3' is invalid: allowed increasing values"),
    (["sigma=10,5,20"], "--vary sigma '10,5,20' is invalid: allowed increasing values"),
    (["sigma=10,10,20"], "--vary sigma '10,10,20' is invalid: allowed increasing values"),
])
def test_bad_atlas_arguments_are_one_line(vary, message, tmp_path, capsys):
    argv = ["atlas", *[x for v in vary for x in ("--vary", v)], "--out", str(tmp_path / "x.nc")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not list(tmp_path.iterdir())


def test_bad_slices_of_an_atlas_are_one_line(tmp_path, capsys):
    """plot-atlas --at v=nan, and a 1-D atlas with its only other dimension held (no --y left), were
    tracebacks (a KeyError of xarray, a StopIteration)."""
    _needs_the_atlas_extra()
    out = tmp_path / "a.nc"
    compute_atlas(AtlasSpec(Parameters(), (Axis("sigma", np.array([10.0, 60.0])),), np.array([5.0, 20.0])), out)
    for extra, message in ((["--x", "sigma", "--y", "v", "--at", "v=nan"], "--at 'v=nan' is invalid: allowed"),
                           (["--x", "sigma", "--at", "v=20"], "--y: no dimension left for a 2-D slice")):
        assert main(["plot-atlas", str(out), *extra, "--plot", str(tmp_path / "x.png")]) == 2
        err = capsys.readouterr().err.strip()
        assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "x.png").exists()
