"""The settings' choices are written once (identify/choices.py) and the command line offers them without numpy."""

import subprocess
import sys

import pytest
from refusals import refuses

from isu_bench.identify.fit import FitSettings
from isu_bench.identify.models.vane import DamperEstimator
from isu_bench.cli import build_parser
from isu_bench.rig.unit import load_unit

# the documented choices (docs/identification.md), typed in
OFFERED = {"cv_source": ("auto", "valve-runs", "unit", "none"), "spring": ("auto", "stiffness-runs", "unit"),
           "friction": ("fit", "unit", "none")}


@pytest.mark.parametrize("setting", sorted(OFFERED))
def test_every_choice_the_command_line_offers_the_fit_accepts_and_nothing_else(setting, capsys):
    parser = build_parser()
    flag = "--" + setting.replace("_", "-")
    for value in OFFERED[setting]:
        args = parser.parse_args(["identify", "fit", "r.csv", "--out", "f.json", flag, value])
        assert getattr(args, setting) == value
        FitSettings(**{setting: value})
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["identify", "fit", "r.csv", "--out", "f.json", flag, "bogus"])
    assert exc.value.code == 2 and "'bogus'" in capsys.readouterr().err
    with refuses(ValueError, setting, "'bogus'", *OFFERED[setting]):
        FitSettings(**{setting: "bogus"})


def test_the_damper_estimator_takes_every_friction_mode_the_command_line_offers():
    unit = load_unit()
    for mode in OFFERED["friction"]:
        assert DamperEstimator(unit, friction=mode).friction == mode
    with refuses(ValueError, "friction", *OFFERED["friction"]):
        DamperEstimator(unit, friction="coulomb")


def test_help_loads_neither_numpy_nor_casadi():
    code = ("import sys\n"
            "from isu_bench.cli import main\n"
            "try:\n    main(['identify', 'fit', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'casadi', 'pandas', 'isu_bench.identify.fit') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    *help_lines, loaded = result.stdout.strip().splitlines()
    assert loaded == "[]"
    assert "{auto,valve-runs,unit,none}" in "\n".join(help_lines) and "{fit,unit,none}" in "\n".join(help_lines)


def test_the_model_choices_are_the_registrys_damper_models(capsys):
    """One list of names: --model takes the registry's damper entries and auto, and no model of another kind."""
    from isu_bench.identify.models import registry

    dampers = {name for name in registry.MODULES if registry.get(name).kind == "damper"}
    assert dampers == {"isu-vane", "piecewise", "digressive", "lag", "maxwell", "bouc-wen", "spencer"}
    parser = build_parser()
    for name in ("auto", *dampers):
        assert parser.parse_args(["identify", "fit", "r.csv", "--out", "f.json", "--model", name]).model == name
    for name in ("valve", "gas-spring"):
        with pytest.raises(SystemExit) as exc:
            parser.parse_args(["identify", "fit", "r.csv", "--out", "f.json", "--model", name])
        assert exc.value.code == 2 and f"'{name}'" in capsys.readouterr().err
