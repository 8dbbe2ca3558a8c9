"""Gear files (castor.spec.gear_files): the presets are the shipped files, a file round-trips through
castor params --write, units are checked and never converted, and every mistake is one line naming the
file, the line and the name; --gear FILE works on every command that takes --set."""

import importlib.resources
import subprocess
import sys

import pytest

from castor.cli import build_parser, main
from castor.spec import presets
from castor.spec.gear_files import GearFileError, gear_file_text, parse_gear_text, read_gear_file
from castor.spec.parameters import Parameters
from castor.spec.variables import PARAMETERS


def test_the_shipped_presets_are_what_their_sources_write():
    """gears/*.toml is written by python -m castor.spec.presets from PRESET_SOURCES (Somieski's data,
    the catalogue's defaults): stale files fail here."""
    folder = importlib.resources.files("castor.spec") / presets.GEAR_FOLDER
    shipped = sorted(f.name for f in folder.iterdir() if f.name.endswith(".toml"))
    assert shipped == sorted(f"{name}.toml" for name in presets.GEARS)
    for name in presets.GEARS:
        assert (folder / f"{name}.toml").read_text() == presets.preset_text(name), (
            f"gears/{name}.toml is stale: python -m castor.spec.presets")


def test_the_presets_load_from_their_files_as_their_sources_give_them():
    """gear() reads the files; the values equal Somieski's gear built from his data (to the bit: the file
    holds each float's repr) and Table 1's defaults."""
    p = presets.somieski_parameters()
    assert presets.gear("somieski") == (presets._differences(p), {"F_load": presets.somieski_load(p)})
    assert presets.gear("table1") == ({}, {})
    assert presets.gear_file("table1").parameters == Parameters().as_dict()      # every parameter listed


def test_a_gear_file_round_trips_with_every_kind_of_value():
    """Reals (with units), a Boolean, an Integer and inputs written by gear_file_text read back to the same
    values, bit for bit (repr)."""
    values = dict(Parameters().replace(trail=0.1234567890123, m_arm=25.0, rigid_lateral=False, K_lateral=2.5e4,
                                       tyre=1, C_M_alpha=-1.5, rtol=1e-10).as_dict())
    inputs = {"F_load": 2000.0, "v": 33.3}
    spec = parse_gear_text(gear_file_text(values, inputs, 'a "quoted" description\twith a tab'))
    assert spec.parameters == values and spec.inputs == inputs
    assert spec.description == 'a "quoted" description\twith a tab'
    assert isinstance(spec.parameters["tyre"], int) and spec.parameters["rigid_lateral"] is False


def test_castor_params_write_round_trips(tmp_path, capsys):
    """castor params --gear somieski --set ... --write a.toml, then --gear a.toml --write b.toml: the same
    gear (every value), and the gear file works as --gear of another command."""
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    assert main(["params", "--gear", "somieski", "--set", "sigma=42.5", "--set", "rigid_lateral=false",
                 "--write", str(a)]) == 0
    assert main(["params", "--gear", str(a), "--write", str(b)]) == 0
    first, second = read_gear_file(a), read_gear_file(b)
    assert first.parameters == second.parameters and first.inputs == second.inputs
    expected, inputs = presets.gear("somieski")
    assert first.parameters == Parameters().replace(**{**expected, "sigma": 42.5, "rigid_lateral": False}).as_dict()
    assert first.inputs == inputs
    capsys.readouterr()
    assert main(["planar", "--gear", str(a), "--speeds", "10"]) == 0
    assert "Ky = 1e+05 N/m, sigma = 42.5 N m s/rad" in capsys.readouterr().out    # the file's spring and damper


def test_params_write_replaces_a_file_only_with_force(tmp_path, capsys):
    """An existing gear file (maybe edited by hand) is not overwritten: one line naming --write and
    --force, exit 2, the file's bytes unchanged; with --force it is replaced by the new settings (the
    usual update in place, --gear FILE --set ... --write FILE)."""
    gear = tmp_path / "g.toml"
    assert main(["params", "--set", "sigma=42.5", "--write", str(gear)]) == 0
    gear.write_text(gear.read_text() + "# my note\n")
    before = gear.read_bytes()
    capsys.readouterr()
    assert main(["params", "--gear", str(gear), "--set", "sigma=50", "--write", str(gear)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"castor: error: --write {gear} exists: a gear file is not replaced unless --force is given", err
    assert gear.read_bytes() == before
    assert main(["params", "--gear", str(gear), "--set", "sigma=50", "--write", str(gear), "--force"]) == 0
    assert read_gear_file(gear).parameters["sigma"] == 50.0 and b"# my note" not in gear.read_bytes()


def test_units_are_checked_with_dots_or_spaces():
    spec = parse_gear_text('sigma = "15 N m s/rad"\nK_steer = "1e3 N.m/rad"\ng = "9.81 m / s2"\ntrail = 0.12\n'
                           'C_F_alpha = "20 1/rad"\nrtol = 1e-8\n')
    assert spec.parameters == dict(sigma=15.0, K_steer=1000.0, g=9.81, trail=0.12, C_F_alpha=20.0, rtol=1e-8)


@pytest.mark.parametrize("text,message", [
    ('# my gear\ntrial = 0.1', "g.toml line 2: unknown parameter or input 'trial'; did you mean trail?"),
    ('\n\ntrail = "12 cm"', "g.toml line 3: trail = '12 cm': the unit 'cm' is not trail's 'm'"),
    ('sigma = "15 N m/rad"', "g.toml line 1: sigma = '15 N m/rad': the unit 'N m/rad' is not sigma's 'N m s/rad'"),
    ('trail = 20', "g.toml line 1: trail = 20.0 is invalid: allowed -10 <= trail <= 10 m"),
    ('m_arm = true', "g.toml line 1: m_arm = true is invalid: m_arm is a Real, not a Boolean"),
    ('rigid_lateral = "true m"', "a Boolean takes no unit"),
    ('tyre = 0.5', "g.toml line 1: Integer 'tyre' = 0.5 is invalid: allowed a whole number"),
    ('sigma = "fifteen N m s/rad"', "g.toml line 1: Real 'sigma' = 'fifteen' is invalid: allowed a number"),
    ('sigma = [1, 2]', "g.toml line 1: sigma = [1, 2] is invalid: allowed a number"),
    ('delta = 0.1', "g.toml line 1: 'delta' is an output, not a parameter or input"),
    ('offset = 0.1', "'offset' is an calculatedParameter"),
    ('[gear]\nsigma = 1', "g.toml: [gear] is a table"),
    ('sigma = ', "g.toml: not TOML: "),
    ('sigma = 1\nsigma = 2', "g.toml: not TOML: "),
    ('description = 3', "g.toml line 1: description = 3 is invalid: allowed a string"),
])
def test_gear_file_mistakes_are_one_line_naming_file_line_and_name(text, message):
    with pytest.raises(GearFileError) as info:
        parse_gear_text(text, "g.toml")
    assert message in str(info.value) and len(str(info.value).splitlines()) == 1, str(info.value)


def test_an_unknown_base_and_an_unknown_preset_are_refused(tmp_path, capsys):
    bad = tmp_path / "b.toml"
    bad.write_text('base = "tabel1"\n')
    assert main(["params", "--gear", str(bad)]) == 2
    assert main(["params", "--gear", "tabel1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "base = 'tabel1' is invalid: allowed table1, somieski" in err[0]
    assert "gear 'tabel1' is invalid: allowed table1, somieski or a gear file NAME.toml" in err[1]


def test_a_gear_file_on_a_base_applies_on_top_of_it(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "somieski"\nsigma = "20 N m s/rad"\n')
    params, inputs = presets.gear(str(path))
    expected, expected_inputs = presets.gear("somieski")
    assert params == {**expected, "sigma": 20.0} and inputs == expected_inputs


def _commands_with_set() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return [name for name, p in sub.choices.items() if any("--set" in a.option_strings for a in p._actions)]


def test_every_command_that_takes_set_takes_a_gear_file(tmp_path, capsys, monkeypatch):
    """--gear FILE.toml on each: a bad file is refused by name and line before any work (figure included)."""
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.toml"
    bad.write_text('trail = "12 cm"\n')
    commands = _commands_with_set()
    assert {"simulate", "sweep", "figure", "map", "planar", "limit-cycle", "critical", "params"} <= set(commands)
    required = {"simulate": ["--out", "x.csv"], "sweep": ["--param", "sigma", "--values", "1", "--out", "x.csv"],
                "figure": ["6", "--out", "x.csv"], "map": ["--out", "x.csv"], "limit-cycle": ["--range", "5:10",
                                                                                                "--out", "x.csv"],
                "atlas": ["--vary", "sigma=1:2:2", "--out", "x.nc"], "robust": ["--tolerances", "x.toml"]}
    for command in commands:
        assert main([command, *required.get(command, []), "--gear", str(bad)]) == 2, command
        err = capsys.readouterr().err.strip()
        assert err == f"castor: error: gear file {bad} line 1: trail = '12 cm': the unit 'cm' is not trail's 'm': " \
                      "values are in the catalogue's units and are not converted", (command, err)
    assert not list(tmp_path.glob("x*"))                 # nothing written


def test_figure_takes_set_unless_the_figure_sets_that_parameter(tmp_path, capsys):
    out = tmp_path / "f7.csv"
    assert main(["figure", "7", "--set", "sigma=10", "--speeds", "10,20", "--out", str(out), "--quiet"]) == 0
    assert out.is_file()
    assert main(["figure", "6", "--set", "sigma=10", "--out", str(tmp_path / "f6.csv")]) == 2
    assert main(["figure", "11", "--set", "trail=0.2", "--out", str(tmp_path / "f11.csv")]) == 2
    assert main(["figure", "somieski", "--set", "sigma=1", "--out", str(tmp_path / "fs.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3
    assert "--set sigma: figure 6 sets sigma itself (sigma = 0, 30, 60" in err[0]
    assert "--set trail: figure 11 sets trail itself" in err[1]
    assert "figure somieski draws Somieski's own gear" in err[2]
    assert not (tmp_path / "f6.csv").exists()


def test_castor_params_lists_the_catalogue_filtered_by_a_word(capsys):
    assert main(["params", "stiffness"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "unit", "value", "default", "range", "description"]
    names = [line.split()[0] for line in lines[1:]]
    expected = [v.name for v in PARAMETERS if "stiffness" in v.name.lower() or "stiffness" in v.description.lower()]
    assert names == expected and "K_camber" in names
    row = next(line for line in lines if line.startswith("K_camber"))
    assert row.split()[:5] == ["K_camber", "N", "m/rad", "45000", "45000"]


@pytest.mark.slow
def test_castor_params_write_round_trips_through_the_command_line(tmp_path):
    """The installed command, in a fresh process: --write, then --gear of it and --write again: the same file
    but for its description line (which names the --gear it was written from)."""
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    for argv in (["--set", "trail=0.12", "--set", "m_arm=25", "--set", "tyre=1", "--write", str(a)],
                 ["--gear", str(a), "--write", str(b)]):
        proc = subprocess.run([sys.executable, "-m", "castor", "params", *argv], capture_output=True, text=True,
                              timeout=120)
        assert proc.returncode == 0, proc.stderr
    strip = [line for line in a.read_text().splitlines() if not line.startswith("description")]
    assert strip == [line for line in b.read_text().splitlines() if not line.startswith("description")]
    proc = subprocess.run([sys.executable, "-m", "castor", "critical", "--gear", str(a), "--speeds", "1:40:40"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0 and f"gear {a}" in proc.stdout, proc.stderr
