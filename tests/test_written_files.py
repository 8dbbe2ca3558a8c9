"""Every file the tool writes reads back: plain decimal numbers in CSV, plain JSON.

Each test writes a file, reads it with the csv module (``float()`` on every
numeric cell) and with the project's own reader, and compares with the
values in memory. The numbers are written as ``repr(float(x))``, which reads
back to the same double, so the comparisons are exact (tolerance 0).
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

import castor
from castor.analysis.sweep import CSV_COLUMNS, SweepResult, sweep
from castor.cli import FIGURE_4_5_COLUMNS, main
from castor.io.csv_files import read_columns

NUMERIC_SWEEP_COLUMNS = ("v", "value", "omega_s", "zeta", "omega_n")


def _strict_json(path) -> dict:
    """JSON that a strict parser accepts: no NaN/Infinity, only plain types."""
    def refuse(constant):
        raise AssertionError(f"{path.name} holds the non-JSON constant {constant}")
    return json.loads(path.read_text(), parse_constant=refuse)


def _assert_plain(value, where="") -> None:
    assert isinstance(value, (dict, list, str, int, float, bool, type(None))), (where, type(value))
    if isinstance(value, dict):
        for k, v in value.items():
            _assert_plain(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _assert_plain(v, f"{where}[{i}]")


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b


def _check_sweep_file(path, result: SweepResult | None = None) -> list[dict]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    assert rows and list(rows[0]) == list(CSV_COLUMNS)
    for row in rows:
        for name in NUMERIC_SWEEP_COLUMNS:
            float(row[name])      # raises on text like 'np.float64(25.7)'
        assert row["ok"] in ("True", "False")
    meta = _strict_json(path.with_suffix(".json"))
    _assert_plain(meta)
    back = SweepResult.read_csv(path)
    if result is not None:
        assert len(back.rows) == len(result.rows)
        for a, b in zip(back.rows, result.rows):
            assert a.parameter == b.parameter and a.method == b.method and a.ok == b.ok and a.reason == b.reason
            assert all(_same(getattr(a, n), getattr(b, n)) for n in NUMERIC_SWEEP_COLUMNS), (a, b)
    return rows


def test_eig_sweep_csv_reads_back_exactly(tmp_path):
    result = sweep(parameter="sigma", values=[0.0, 30.0], speeds=np.linspace(0, 40, 5), method="eig")
    path = result.to_csv(tmp_path / "s.csv")
    rows = _check_sweep_file(path, result)
    assert sum(r["ok"] == "True" for r in rows) >= 8          # v = 0 may be refused, the rest is not
    assert all(type(r.omega_s) is float and type(r.zeta) is float for r in result.rows)


def test_fit_sweep_csv_and_metadata_read_back(castor_fmu, tmp_path):
    result = sweep(parameter="sigma", values=[30.0], speeds=[10.0, 40.0], method="fit", fmu_path=castor_fmu,
                   workers=1)
    path = result.to_csv(tmp_path / "fit.csv")
    _check_sweep_file(path, result)
    meta = _strict_json(path.with_suffix(".json"))
    import hashlib
    assert meta["fit"]["fmu_sha256"] == hashlib.sha256(castor_fmu.read_bytes()).hexdigest()
    assert meta["fit"]["window_s"] == [0.1, 1.0]


@pytest.mark.parametrize("argv", [
    ["sweep", "--param", "K_camber", "--values", "22e3,60e3", "--speeds", "5:40:4", "--method", "eig"],
    ["map", "--speeds", "5:40:3", "--sigmas", "0:60:3"],
    ["figure", "6", "--method", "eig", "--speeds", "0:40:5"],
])
def test_cli_tables_read_back(argv, tmp_path):
    out = tmp_path / "t.csv"
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    rows = _check_sweep_file(out)
    assert len(rows) >= 6


def test_simulate_and_figure_4_csv_read_back(castor_fmu, tmp_path):
    from castor.host.runner import run_fmu
    out = tmp_path / "run.csv"
    assert main(["simulate", "--fmu", str(castor_fmu), "--set", "v=30", "--stop-time", "0.2",
                 "--out", str(out)]) == 0
    table = read_columns(out)
    reference = run_fmu(castor_fmu, inputs={"v": 30.0}, stop_time=0.2, step_size=1e-3)
    assert np.array_equal(table["time"], reference.t)
    for name in ("delta", "F_A_y", "energy", "residual_slip"):
        assert np.array_equal(table[name], reference[name]), name
    with open(out, newline="") as f:
        cells = [float(x) for row in list(csv.reader(f))[1:] for x in row]
    assert len(cells) == len(reference.t) * len(table)

    fig = tmp_path / "fig4.csv"
    assert main(["figure", "4", "--fmu", str(castor_fmu), "--out", str(fig)]) == 0
    f4 = read_columns(fig)
    assert tuple(f4) == FIGURE_4_5_COLUMNS
    run = run_fmu(castor_fmu, stop_time=1.0, step_size=1e-3)
    assert np.array_equal(f4["delta"], run["delta"])
    assert np.allclose(f4["fit_error"], f4["delta"] - f4["fit"], rtol=0, atol=0)


def test_simulation_result_csv_reads_back(tmp_path):
    result = castor.simulate(castor.Parameters(), t_end=0.1)
    path = tmp_path / "sim.csv"
    result.to_csv(str(path))
    table = read_columns(path)
    assert list(table) == ["time", *result.names]
    for name in result.names:
        assert np.array_equal(table[name], np.asarray(result[name], dtype=float)), name


def test_simulation_result_csv_replaces_a_file_whole(tmp_path):
    """SimulationResult.to_csv writes through castor.io: a temporary file renamed onto the path (a
    new inode, the old file never truncated in place), nothing else left in the folder."""
    import os
    result = castor.simulate(castor.Parameters(), t_end=0.01)
    path = tmp_path / "sim.csv"
    path.write_text("an older run\n")
    before = os.stat(path).st_ino
    assert result.to_csv(path) == path
    assert os.stat(path).st_ino != before and sorted(tmp_path.iterdir()) == [path]
    assert list(read_columns(path)) == ["time", *result.names]


def test_cosimulation_csv_reads_back(castor_fmu, chassis_fmu, tmp_path):
    from castor.cosim.masters import cosimulate
    result = cosimulate(castor_fmu, chassis_fmu, step=2e-3, stop_time=0.02)
    table = read_columns(result.to_csv(tmp_path / "cosim.csv"))
    assert np.array_equal(table["time"], result.t)
    for name, values in [*(("castor." + k, v) for k, v in result.castor.items()),
                         *(("chassis." + k, v) for k, v in result.chassis.items())]:
        assert np.array_equal(table[name], np.asarray(values, dtype=float)), name


def test_numpy_scalars_are_written_as_plain_decimals(tmp_path):
    """The numpy-2 repr trap itself: numpy scalars in, plain decimals out."""
    from castor.analysis.sweep import SweepRow
    from castor.io.csv_files import number_text, plain_json
    row = SweepRow(np.float64(10.0), "sigma", np.float32(30.0), "eig", np.float64(25.7343110551253),
                   np.float64(0.0123), np.float64(math.nan), np.bool_(True))
    path = SweepResult([row], {"x": np.float64(1.5), "n": np.int64(3), "a": np.arange(2.0)}).to_csv(tmp_path / "r.csv")
    line = path.read_text().splitlines()[1]
    assert line == "10.0,sigma,30.0,eig,25.7343110551253,0.0123,nan,True,"
    assert _strict_json(path.with_suffix(".json")) == {"x": 1.5, "n": 3, "a": [0.0, 1.0]}
    assert number_text(np.float64(0.1)) == "0.1" and plain_json(np.float64(math.inf)) is None
