"""Unit description: the default loads; every kind of bad file names the key and what is valid."""

import re

import pytest
from refusals import refuses

from isu_bench.rig.errors import UnitFileError
from isu_bench.rig.unit import DEFAULT_UNIT, load_unit


@pytest.fixture
def text():
    return DEFAULT_UNIT.read_text()


def write(tmp_path, content):
    path = tmp_path / "unit.toml"
    path.write_text(content)
    return path


def test_default_unit_loads_in_si_with_sources():
    unit = load_unit()
    assert unit.kinematics.r1 == pytest.approx(0.45)
    assert unit.gas_spring.precharge_sub == pytest.approx(11e6)
    assert unit.oil.nu40 == pytest.approx(32e-6)
    assert unit.damper_area == pytest.approx(0.07 * (0.3**2 - 0.1**2) / (4 * 0.15))
    value, spelled, source = unit.sources["kinematics.r1"]
    assert (value, spelled) == (450.0, "mm") and source.startswith("representative")
    assert len(unit.sha256) == 64


@pytest.mark.parametrize(
    "old, new, expected",
    [
        ('r1 = { value = 450.0, unit = "mm"', 'r1 = { value = 4500.0, unit = "mm"',
         ("[kinematics.r1]", "4500 mm", "100 to 2000 mm")),
        ('r1 = { value = 450.0, unit = "mm"', 'r1 = { value = 450.0, unit = "kN"',
         ("[kinematics.r1]", "'kN'", "m, mm, um")),
        ('r1 = { value = 450.0, unit = "mm", source = "representative: Table 1 gives the radius of gyration of the balance elbow r_1 by symbol only" }',
         "r1 = 0.45", ("[kinematics.r1]", "{ value = 0.45")),
        ('max_pressure = { value = 30.0, unit = "MPa"', 'max_pressure = { value = "thirty", unit = "MPa"',
         ("[gas_spring.max_pressure]", "number")),
        ('[friction]\n', '[friction]\nlubricant = { value = 1, unit = "1", source = "x" }\n',
         ("[friction.lubricant]", "unknown key")),
        ('nu100 = { value = 5.4,', 'nu100 = { value = 50.0,',
         ("[oil]", "nu100", "nu40")),
        ('current = { unit = "A", values = [0.0,', 'current = { unit = "A", values = [0.1,',
         ("[valve.current_map.current]", "max_current = 1.5 A")),
    ],
)
def test_bad_values_name_the_key_and_the_valid_range(tmp_path, text, old, new, expected):
    assert old in text
    with refuses(UnitFileError, str(tmp_path / "unit.toml"), *expected):
        load_unit(write(tmp_path, text.replace(old, new, 1)))


def test_missing_key_is_named(tmp_path, text):
    bad = re.sub(r"^l_AD = .*\n", "", text, flags=re.M)
    with refuses(UnitFileError, "unit.toml", "[kinematics.l_AD]", "missing"):
        load_unit(write(tmp_path, bad))


def test_k_w_at_or_above_the_effective_area_is_refused(tmp_path, text):
    bad = re.sub(r"^K_w = \{ unit = \"m\^2\", values = \[[^\]]*\] \}", 'K_w = { unit = "m^2", values = [0.01, 0.01, 0.01, 0.01] }',
                 text, flags=re.M)
    with refuses(UnitFileError, "unit.toml", "K_w]", "effective area"):
        load_unit(write(tmp_path, bad))


def test_not_toml_and_missing_file(tmp_path):
    with refuses(UnitFileError, "unit.toml", "TOML"):
        load_unit(write(tmp_path, "this is = = not toml"))
    with refuses(UnitFileError, "absent.toml"):
        load_unit(tmp_path / "absent.toml")


def test_wrong_schema_version(tmp_path, text):
    with refuses(UnitFileError, "unit.toml", "[schema_version]", "1"):
        load_unit(write(tmp_path, text.replace("schema_version = 1", "schema_version = 7")))
