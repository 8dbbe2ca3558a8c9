"""A sweep's arguments: lists of speeds or values, sizes that cannot finish, file names; refused up
front with ArgumentError (a ValueError and a CastorError) naming the option and its range."""

import math

import numpy as np
import pytest

import castor
from castor.analysis.sweep import MAX_GRID, MAX_POINTS, SweepResult, parse_grid, parse_speeds, sweep
from castor.spec.errors import ArgumentError, CastorError


def test_a_million_value_sweep_is_refused_with_its_size_before_any_point():
    with pytest.raises(ArgumentError) as info:
        sweep(parameter="sigma", values=np.linspace(0.0, 100.0, 1_000_000), speeds=np.linspace(0, 40, 41))
    text = str(info.value)
    assert "1000000 curves x 41 speeds = 41000000 points" in text and f"at most {MAX_POINTS['eig']}" in text
    assert isinstance(info.value, ValueError) and isinstance(info.value, CastorError)


def test_lists_are_checked_before_they_are_allocated_and_name_their_option():
    with pytest.raises(ArgumentError, match=r"--speeds '0:40:100000000000' is too large: 100000000000 values"):
        parse_speeds("0:40:100000000000")
    assert len(parse_speeds(f"0:40:{MAX_GRID}")) == MAX_GRID
    with pytest.raises(ArgumentError, match=r"^--sigmas '0:150:0' is malformed"):
        parse_grid("0:150:0", "--sigmas", "sigma")
    with pytest.raises(ArgumentError, match=r"200000 N m s/rad is outside the allowed 0 <= sigma <= 100000"):
        parse_grid("0,200000", "--sigmas", "sigma")
    with pytest.raises(ArgumentError, match=r"-1 m/s is outside the allowed 0 <= v <= 150 m/s"):
        parse_speeds("-1,5")
    assert parse_speeds("0:40:5").tolist() == [0.0, 10.0, 20.0, 30.0, 40.0]


def test_connect_timeout_and_workers_are_checked():
    for bad in (math.nan, -1.0, 0.0, math.inf):
        with pytest.raises(ArgumentError, match="connect_timeout"):
            sweep(parameter="sigma", values=[30.0], speeds=[10.0], connect_timeout=bad)
    with pytest.raises(ArgumentError, match="workers = 0"):
        sweep(parameter="sigma", values=[30.0], speeds=[10.0], workers=0)


def test_to_csv_refuses_to_overwrite_its_rows_with_the_metadata(tmp_path):
    result = sweep(parameter="sigma", values=[30.0], speeds=[10.0])
    with pytest.raises(ArgumentError, match=r"allowed a \.csv file"):
        result.to_csv(tmp_path / "results.json")
    assert list(tmp_path.iterdir()) == []
    path = result.to_csv(tmp_path / "results.csv")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.csv", "results.json"]
    assert SweepResult.read_csv(path).rows == result.rows


def test_a_bad_geometry_names_a_parameter_the_caller_set():
    """h cos(rake) - d sin(rake) + R < 0 blamed h_arm = 0.67, the default, whatever was changed."""
    with pytest.raises(castor.ParameterError) as info:
        castor.Parameters().replace(rake=1.0, trail=-5.0)
    assert info.value.name in ("rake", "trail") and "h_arm = 0.67" in str(info.value)
    with pytest.raises(castor.ParameterError) as info:
        castor.Parameters(rake=1.0).replace(trail=-5.0)
    assert info.value.name == "trail"
    with pytest.raises(castor.ParameterError) as info:
        castor.Parameters(trail=-5.0).replace(rake=1.0)
    assert info.value.name == "rake"
