"""Accuracy on the twin: noise-free recovery, the bench's noise, coverage, Tables 3 and 9."""

import numpy as np
import pytest

from isu_bench.identify.models.vane import DamperEstimator
from isu_bench.identify.models.valve import ValveEstimator
from isu_bench.rig import paper
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs.valve import valve_plan
from isu_bench.rig.unit import damper_coefficients, valve_coefficient, valve_opening

from .conftest import assert_coverage, simulated_records

SYMBOLS = ("c_w", "K_w", "c_h")


def truth(unit, symbol, temperature):
    return float(dict(zip(SYMBOLS, damper_coefficients(unit, temperature)))[symbol])


def damper_parameters(fit):
    for b in fit["damper"]["temperatures"]:
        for name in b["parameters"]:
            yield name, fit["parameters"][name], b["temperature_measured_C"]


@pytest.mark.calibration_regression
def test_noise_free_runs_give_the_units_parameters_back(ideal_fit, unit):
    count = 0
    for name, p, T in damper_parameters(ideal_fit):
        assert p["value"] == pytest.approx(truth(unit, p["symbol"], T), rel=1e-6), name
        count += 1
    assert count == 12  # c_w, K_w, c_h at 30, 50, 80, 140 C
    # the seal friction's preload and pressure coefficient, the side load's at the unit's ratio (0.02 / 0.06)
    assert ideal_fit["parameters"]["F_c"]["value"] == pytest.approx(unit.friction.coulomb_force, rel=1e-4)
    assert ideal_fit["parameters"]["mu_p"]["value"] == pytest.approx(unit.friction.pressure_coefficient, rel=1e-4)
    assert ideal_fit["damper"]["friction"]["side_load_ratio"] == pytest.approx(0.02 / 0.06, rel=1e-12)
    assert abs(ideal_fit["parameters"]["F_0"]["value"]) < 0.01  # no offset: 1e-6 of the 12 kN forces [N]


@pytest.mark.calibration_regression
def test_noise_free_valve_runs_give_the_units_valve_table_back(ideal_fit, unit):
    table = unit.valve.flow_table
    for opening, c_v in zip(table.opening, table.c_v):
        p = ideal_fit["parameters"][f"c_v[{opening * 1e3:.3f}mm]"]
        if c_v == 0:
            assert abs(p["value"]) < 1e-15
        else:
            assert p["value"] == pytest.approx(c_v, rel=1e-6)
    for c in ideal_fit["damper"]["currents"]:  # and c_v per current through the current-to-opening map
        expected = float(valve_coefficient(unit, valve_opening(unit, c["current_A"])))
        assert ideal_fit["parameters"][c["parameter"]]["value"] == pytest.approx(expected, rel=1e-6)


@pytest.mark.calibration_regression
def test_with_the_benchs_noise_every_parameter_is_within_2_percent(bench_fit, unit):
    for name, p, T in damper_parameters(bench_fit):
        assert p["value"] == pytest.approx(truth(unit, p["symbol"], T), rel=0.02), name
        assert p["stderr"] > 0 and p["ci95"][0] < p["value"] < p["ci95"][1]
    # the friction at mid-stroke (preload and load together) is what the runs hold best
    mid = bench_fit["damper"]["friction"]["mid_stroke_load_N"]
    fitted = bench_fit["parameters"]["F_c"]["value"] + bench_fit["parameters"]["mu_p"]["value"] * mid
    true = unit.friction.coulomb_force + unit.friction.pressure_coefficient * mid
    assert fitted == pytest.approx(true, rel=0.02)


@pytest.mark.calibration_regression
def test_calibration_regression_table9_from_the_fit_within_2_percent_of_the_paper(bench_tables):
    """The unit is calibrated to Table 9: this guards the round trip twin -> fit -> Table 9, not the physics."""
    t9 = bench_tables.frames["table9"].dropna(subset=["paper_force_kN"])
    assert len(t9) == 20  # every printed cell
    assert np.all(np.abs(t9.force_kN / t9.paper_force_kN - 1) < 0.02)
    # the model's mid-stroke force and the cards' read-off agree (they are two readings of one bench)
    assert np.allclose(t9.force_kN, t9.force_kN_measured, rtol=2e-3)


@pytest.mark.calibration_regression
def test_calibration_regression_table3_from_the_fit_within_1_percent_for_openings_from_1_mm(bench_tables):
    """The unit's valve table is computed from Table 3's flows: this guards the round trip, not the physics."""
    t3 = bench_tables.frames["table3"]
    big = t3[t3.opening_mm >= 1.0]
    assert len(big) == 7
    printed = paper.table3().set_index("opening_mm").loc[big.opening_mm]
    flow = big.c_v.to_numpy() * np.sqrt(paper.TABLE3_DP) * 60e3  # Eq. (38) at 7 MPa, l/min
    assert np.all(np.abs(flow / printed.flow_l_min.to_numpy() - 1) < 0.01)
    assert np.all(np.abs(big.deviation_pct) < 1.0)


@pytest.mark.calibration_regression
def test_truth_inside_the_95_percent_interval_for_90_percent_of_20_seeds(unit):
    """20 noisy campaigns (the bench's sensors, the oil held at its set point, 5 cycles a run).

    The truth must lie inside the 95 % interval in at least 90 % of the 15 x 20 intervals.
    Per parameter we ask 16 of 20: with exactly calibrated intervals, 18 of 20 for each of
    15 parameters at once would hold only about a third of the time (0.925^15), so a
    per-parameter 90 % would test luck; 16 of 20 still catches any parameter whose interval
    is off.
    """
    plan = damping_plan(cycles=5)
    inside, errors = {}, []
    for seed in range(20):
        valve = simulated_records(unit, valve_plan(), seed=seed)
        damping = simulated_records(unit, plan, seed=seed)
        characteristic = ValveEstimator().fit(valve).characteristic()
        solution = DamperEstimator(unit).fit(damping, characteristic).solution
        assert solution.report.converged, (seed, solution.report.message)
        for e in solution.estimates:
            if not e.vary:
                continue
            labels = dict(e.labels)
            if e.symbol == "F_0":  # the twin's load cell has no offset: within 2 % of a kilonewton of 0
                inside.setdefault(e.name, []).append(e.ci95[0] <= 0.0 <= e.ci95[1])
                errors.append(abs(e.value) / 1e3)
                continue
            friction = {"F_c": unit.friction.coulomb_force, "mu_p": unit.friction.pressure_coefficient}
            true = friction[e.symbol] if e.symbol in friction else truth(unit, e.symbol, labels["temperature_C"])
            inside.setdefault(e.name, []).append(e.ci95[0] <= true <= e.ci95[1])
            errors.append(abs(e.value / true - 1))
    assert_coverage(inside, errors, intervals=15, per_interval=16)
