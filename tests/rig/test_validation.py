"""Validation: the twin on data it was not fitted to, and the physical set's laws against their flow regimes.

The held-out tests calibrate yang2016-physical without one of Table 9's rows, simulate the
left-out runs as the bench records them (sensor noise, the oil under the bench's control),
write their CSV files, read the cards back with the card read-off and compare with the row
the calibration never saw. Floors are set from what was measured (docs/twin-validation.md).
"""

import numpy as np
import pandas as pd
import pytest
from refusals import cli_refusal

from isu_bench.rig import paper
from isu_bench.rig.calibrate import PHYSICAL_UNIT, calibrate
from isu_bench.rig.campaign import run_campaign
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import oil
from isu_bench.rig.readoff import mid_stroke_force
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.unit import load_unit, unit_from_bytes


def read_off_row(unit, temperature, directory):
    """Table 9's row at one temperature, read off written CSVs of the unit's runs: deviations per current [-]."""
    _, currents, _ = paper.table9_grid()
    plan = damping_plan(temperatures=[temperature], currents=list(currents))
    run_campaign(Isu(unit), plan, directory, noise=1.0, seed=0)
    out = []
    for spec in plan:
        run = read_run(directory / f"{spec.stem}.csv")
        d = run.data
        force = mid_stroke_force(d.time_s, d.stroke_mm, d.force_kN, frequency=run.meta["frequency_Hz"]).damping_force
        out.append(force / paper.table9_force(temperature, spec.current_A) - 1.0)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("temperature, floor", [(50.0, 0.056), (80.0, 0.092)])  # measured 5.4 %, 9.0 %
def test_physical_set_predicts_a_table9_row_it_was_not_fitted_to(tmp_path, temperature, floor):
    result, text = calibrate(law="physical", leave_out_temperature=temperature)
    T, _, _ = paper.table9_grid()
    assert not result.used[list(T).index(temperature)].any() and result.used.sum() == 15
    unit = unit_from_bytes(text.encode(), tmp_path / "unit.toml")
    assert unit.name == f"yang2016-physical-without-{temperature:g}C"
    deviation = read_off_row(unit, temperature, tmp_path / "runs")
    assert np.max(np.abs(deviation)) <= floor
    # the CSVs' read-off is the calibration's own noise-free one, within the bench's noise
    row = result.deviation[list(T).index(temperature)]
    assert deviation == pytest.approx(row, abs=2e-3)


def test_physical_set_laws_are_bounded_by_their_flow_regimes():
    unit = load_unit(PHYSICAL_UNIT)
    c = unit.damper.coefficients
    nu = oil.kinematic_viscosity(np.array(c.temperature), nu40=unit.oil.nu40, nu100=unit.oil.nu100)
    fluidity = np.log(nu[:-1] / nu[1:])

    def exponents(values):
        return np.log(np.array(values[1:]) / np.array(values[:-1])) / fluidity

    laminar, orifice = exponents(c.c_w), exponents(c.c_h)
    assert np.all((laminar >= 0.9 - 1e-9) & (laminar <= 1.1 + 1e-9))  # Poiseuille: 1, density +0.03, entrance -
    assert np.all((orifice >= -1e-9) & (orifice <= 0.08 + 1e-9))  # Reynolds-dependent discharge coefficient
    assert np.ptp(laminar) < 1e-9 and np.ptp(orifice) < 1e-9  # one exponent per coefficient
    # K_w is Couette drag: the same at every temperature, within the drag of 5-200 um moving gaps,
    # K_w / A_e = h (1 / ((D_w - D_n) / 2) + 1 / b)
    d = unit.damper
    per_gap = 1 / ((d.outer_diameter - d.inner_diameter) / 2) + 1 / d.vane_height
    K = np.array(c.K_w) / unit.damper_area
    assert np.ptp(K) < 1e-12 and 5e-6 * per_gap * (1 - 1e-9) <= K[0] <= 200e-6 * per_gap * (1 + 1e-9)
    assert "no share floors" in c.source


def test_the_two_sets_differ_where_the_issue_said_the_calibrated_one_is_unphysical():
    # calibrated: c_w flat against an 18.5x fall of viscosity, c_h rising tenfold; physical: the other way round
    cal, phys = (load_unit(p).damper.coefficients for p in (PHYSICAL_UNIT.with_name("yang2016.toml"), PHYSICAL_UNIT))
    assert cal.c_w[-1] / cal.c_w[0] == pytest.approx(1.0, abs=0.01) and cal.c_h[-1] / cal.c_h[0] > 9.5
    assert phys.c_w[-1] / phys.c_w[0] > 13 and phys.c_h[-1] / phys.c_h[0] < 1.3


@pytest.mark.slow
def test_identification_on_the_physical_sets_runs_sees_c_w_rise_with_temperature(tmp_path, cli):
    # the floor's own command line: simulate, fit, tables; c_w(140 C) / c_w(30 C) >= 4.3
    unit = str(PHYSICAL_UNIT)
    assert cli("rig", "simulate", "--program", "damping", "--unit", unit, "--out", tmp_path / "d") == 0
    assert cli("rig", "simulate", "--program", "valve", "--unit", unit, "--out", tmp_path / "v") == 0
    assert cli("identify", "fit", tmp_path / "d", tmp_path / "v", "--out", tmp_path / "f.json", "--unit", unit, "--quiet") == 0
    assert cli("identify", "tables", tmp_path / "f.json", "--out", tmp_path / "t") == 0
    t4 = pd.read_csv(tmp_path / "t" / "table4.csv").set_index("temperature_C")
    ratio = t4.loc[140, "c_w"] / t4.loc[30, "c_w"]
    truth = load_unit(PHYSICAL_UNIT).damper.coefficients
    assert ratio >= 4.3
    # measured 11.3 against the unit's 13.8: what the fit does not yet subtract (the spring's loss, the
    # friction's load part) it lends to c_w
    assert ratio == pytest.approx(truth.c_w[-1] / truth.c_w[0], rel=0.25)


def test_a_left_out_current_is_interpolated_and_named(tmp_path, cli, capsys):
    out = tmp_path / "u.toml"
    assert cli("rig", "calibrate", "--law", "physical", "--leave-out-current-a", "0.8", "--out", out) == 0
    assert "over the cells left out" in capsys.readouterr().out
    unit = load_unit(out)
    assert unit.name == "yang2016-physical-without-0.8A"
    cm = unit.valve.current_map
    o = np.array(cm.opening)
    assert o[2] == pytest.approx(o[1] + (o[3] - o[1]) * (0.8 - 0.5) / (1.0 - 0.5), rel=1e-12)  # 0.5 and 1.0 A's, linearly
    assert "0.8 A column left out of the fit" in cm.source and "0.8 A column left out" in unit.damper.coefficients.source


@pytest.mark.parametrize(
    "args, message",
    [
        (["--leave-out-temperature-c", "60", "--out", "u.toml"], ("60 C", "Table 9", "30, 50, 80, 140")),
        (["--leave-out-current-a", "1.5", "--out", "u.toml"], ("1.5 A", "Table 9", "0, 0.5, 0.8, 1, 1.2")),
        (["--leave-out-temperature-c", "80"], ("--out FILE", "--check")),
        (["--leave-out-temperature-c", "80", "--check"], ("--check", "--leave-out-*")),
    ],
)
def test_bad_calibration_values_are_one_line_and_exit_2(tmp_path, monkeypatch, cli, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    cli_refusal(cli("rig", "calibrate", *args), capsys.readouterr().err, *message)
    assert not (tmp_path / "u.toml").exists()


@pytest.mark.parametrize("args, message", [(["--law", "smooth"], ("--law", "'smooth'")),
                                           (["--leave-out-current-a", "x"], ("--leave-out-current-a", "'x'"))])
def test_bad_calibration_flags_are_refused_by_the_parser(cli, capsys, args, message):
    with pytest.raises(SystemExit) as info:
        cli("rig", "calibrate", *args)
    cli_refusal(info.value.code, capsys.readouterr().err, *message)
