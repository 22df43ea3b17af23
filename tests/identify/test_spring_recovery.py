"""The gas spring from stiffness runs on the twin: noise-free recovery, the bench's noise and interval coverage.

The truth comes from the unit: the gas volumes (Isu.gas_volumes), m at each frequency
(Isu.polytropic_index), the transition and Eq. (11)'s reference state
(Isu.reference_state), the seal friction (unit.friction), Eq. (30) (Isu.spring_stiffness).
"""

import numpy as np
import pytest
from scipy.optimize import brentq

from isu_bench.identify.io.fitfile import read_fit
from isu_bench.identify.models.spring import SpringEstimator
from isu_bench.identify.models.spring_summary import SpringSummary, polytropic_law
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import gas_spring
from isu_bench.rig.programs.stiffness import stiffness_plan

from .conftest import assert_coverage, simulated_records
from .test_recovery import damper_parameters, truth

REL = 1e-6


@pytest.fixture(scope="session")
def stiffness_ideal_runs(tmp_path_factory, cli):
    """The paper's stiffness test (4 pre-charges x 4 frequencies) on ideal sensors, the fade-in and one cycle."""
    out = tmp_path_factory.mktemp("stiffness_ideal") / "stiffness"
    assert cli("rig", "simulate", "--program", "stiffness", "--out", out, "--noise", "0", "--cycles", "3") == 0
    return out


@pytest.fixture(scope="session")
def stiffness_ideal_fit(stiffness_ideal_runs, tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("stiffness_ideal_fit") / "fit.json"
    assert cli("identify", "fit", stiffness_ideal_runs, "--out", out, "--quiet") == 0
    return read_fit(out)


def true_reference(isu, condition):
    m = isu.polytropic_index(condition["frequency_Hz"])
    return isu.reference_state(precharge_main=condition["precharge_main_MPa"] * 1e6,
                               precharge_sub=condition["precharge_sub_MPa"] * 1e6, m=m)


def wheel_travel_at(isu, piston_travel):
    lo, hi = isu.unit.travel_range
    return brentq(lambda f: float(isu.piston_travel(f)) - piston_travel, lo, hi, xtol=1e-13)


@pytest.mark.calibration_regression
def test_noise_free_runs_give_the_units_spring_back(stiffness_ideal_fit, unit):
    isu = Isu(unit)
    fit, params = stiffness_ideal_fit, stiffness_ideal_fit["parameters"]
    v_main, v_sub = isu.gas_volumes()
    assert params["V_gas_main"]["value"] == pytest.approx(v_main, rel=REL)
    assert params["V_gas_sub"]["value"] == pytest.approx(v_sub, rel=REL)
    heights = fit["spring"]["unit"]
    assert heights["h_main_mm"]["value"] == pytest.approx(unit.gas_spring.h_main * 1e3, rel=REL)
    assert heights["h_f0_mm"]["value"] == pytest.approx(unit.gas_spring.h_f0 * 1e3, rel=REL)
    conditions = fit["spring"]["conditions"]
    assert len(conditions) == 16
    for c in conditions:
        assert params[c["parameters"]["m"]]["value"] == pytest.approx(isu.polytropic_index(c["frequency_Hz"]), rel=REL)
        # the seal friction's preload per condition and its pressure coefficient, shared; the load is read at the
        # runs' p_main column, as recorded
        assert params[c["parameters"]["F_c"]]["value"] == pytest.approx(unit.friction.coulomb_force, rel=10 * REL)
    assert params["mu_p[spring]"]["value"] == pytest.approx(unit.friction.pressure_coefficient, rel=10 * REL)
    assert params["gamma"]["value"] == pytest.approx(unit.gas_spring.gamma, rel=REL)
    # tau comes from the law fitted through the 16 m values (each within REL): its error is a few times theirs
    assert params["tau"]["value"] == pytest.approx(unit.gas_spring.thermal_time_constant, rel=5 * REL)
    # converged at the rounding floor, where the gradient cosine means nothing (identify/solver.py)
    assert fit["method"]["spring"]["solver"]["converged"] and fit["spring"]["law"]["solver"]["converged"]
    assert not [w for w in fit["warnings"] if "did not converge" in w]


@pytest.mark.calibration_regression
def test_noise_free_transitions_are_the_twins_and_beyond_the_stroke_none_is_given(stiffness_ideal_fit, unit):
    isu = Isu(unit)
    g = unit.gas_spring
    area_main = np.pi * g.d_qz**2 / 4
    identifiable = set()
    for c in stiffness_ideal_fit["spring"]["conditions"]:
        ref = true_reference(isu, c)
        t = c["transition"]
        amplitude = c["amplitude_mm"] * 1e-3
        inside = float(isu.piston_travel(-amplitude)) < ref.transition_travel < float(isu.piston_travel(amplitude))
        assert t["identifiable"] == inside, c["label"]
        if not inside:
            assert ref.transition_travel > float(isu.piston_travel(amplitude)) and t["beyond"] == "bump"
            assert "wheel_travel_mm" not in t and "p_f0_MPa" not in t and "not identifiable" in t["reason"]
            continue
        identifiable.add(c["precharge_main_MPa"])
        assert t["piston_travel_mm"] == pytest.approx(ref.transition_travel * 1e3, rel=REL)
        assert t["wheel_travel_mm"] == pytest.approx(wheel_travel_at(isu, ref.transition_travel) * 1e3, rel=REL)
        assert t["p_f0_MPa"] == pytest.approx(ref.p_f0 / 1e6, rel=REL)
        h_zf0 = ref.v_zf0 / area_main
        assert t["h_zf0_mm"] == pytest.approx(h_zf0 * 1e3, rel=REL)
        h_zf = gas_spring.combined_height(h_zf0, h_f0=g.h_f0, d_qf=g.d_qf, d_qz=g.d_qz)
        assert t["h_zf_mm"] == pytest.approx(h_zf * 1e3, rel=REL)
    assert identifiable == {8.8, 9.5}  # the unit's stated design: the sub chamber joins inside +-90 mm only there


@pytest.mark.calibration_regression
def test_noise_free_stiffness_table_is_eq30_of_the_unit(stiffness_ideal_fit, unit):
    isu = Isu(unit)
    rows = stiffness_ideal_fit["spring"]["table"]
    assert len(rows) == 16
    for row in rows:
        kw = dict(precharge_main=row["precharge_main_MPa"] * 1e6, precharge_sub=11e6,
                  m=isu.polytropic_index(row["frequency_Hz"]))
        f = np.array([row["stroke_rebound_mm"], 0.0, row["stroke_bump_mm"]]) * 1e-3
        force = isu.spring(f, **kw).wheel_force / 1e3
        # Eq. (30)'s stiffness is dF/df: checked by a central difference of the force, not by Eq. (30) itself
        h = 1e-6
        stiffness = (isu.spring(f + h, **kw).wheel_force - isu.spring(f - h, **kw).wheel_force) / (2 * h) / 1e3
        for k, where in enumerate(("rebound", "static", "bump")):
            assert row[f"force_{where}_kN"] == pytest.approx(force[k], rel=REL)
            assert row[f"stiffness_{where}_N_mm"] == pytest.approx(stiffness[k], rel=REL)
        speed = 2 * np.pi * row["frequency_Hz"] * row["stroke_bump_mm"] * 1e-3
        # the friction at the static position: preload and the load at the gas pressure there (the runs' pressure
        # within 5 % of the stroke around it, whose median is the elastic pressure at 0 to well within 0.1 %)
        p_static = float(isu.spring(np.zeros(1), **kw).p_main[0])
        true_friction = float(isu.friction(speed, f=0.0, pressure=p_static)) / 1e3
        assert row["friction_static_kN"] == pytest.approx(true_friction, rel=1e-3)
        # read off the loop: the mean of the two passes, where the load-dependent friction differs a little between
        # the compression pass (the gas's loss raises the pressure by dp) and the rebound pass (lowers it)
        dp = float(isu.spring_loss(np.zeros(1), np.full(1, speed), precharge_main=kw["precharge_main"],
                                   precharge_sub=11e6, frequency=row["frequency_Hz"]).pressure[0])
        lopsided = 0.5 * float(isu.friction(speed, f=0.0, pressure=p_static + dp) - isu.friction(speed, f=0.0,
                                                                                             pressure=p_static - dp))
        assert row["force_static_kN_measured"] == pytest.approx(force[1] + lopsided / 1e3, rel=1e-4)


def test_every_run_has_its_model_loop(stiffness_ideal_fit, stiffness_ideal_runs):
    loops = stiffness_ideal_fit["spring"]["loops"]
    assert sorted(loop["stem"] for loop in loops) == sorted(p.stem for p in stiffness_ideal_runs.glob("*.csv"))
    for loop in loops:
        model, measured = np.asarray(loop["force_kN"]), np.asarray(loop["force_kN_measured"])
        assert len(model) == len(loop["stroke_mm"]) > 100
        assert np.max(np.abs(model - measured) / np.abs(measured)) < 1e-5  # fit.json keeps 6 significant digits


@pytest.mark.calibration_regression
def test_the_damper_fit_takes_the_identified_spring_out(ideal_runs, stiffness_ideal_runs, tmp_path, cli, unit):
    out = tmp_path / "fit.json"
    assert cli("identify", "fit", *ideal_runs, stiffness_ideal_runs, "--out", out, "--quiet") == 0
    fit = read_fit(out)
    assert fit["method"]["damper"]["separation"]["spring"]["spring"] == "stiffness runs"
    count = 0
    for name, p, T in damper_parameters(fit):
        assert p["value"] == pytest.approx(truth(unit, p["symbol"], T), rel=REL), name
        count += 1
    assert count == 12 and fit["spring"]["law"]["parameters"] == ["gamma", "tau"]
    # the unit's spring on request
    assert cli("identify", "fit", *ideal_runs, stiffness_ideal_runs, "--out", out, "--quiet", "--spring", "unit") == 0
    assert read_fit(out)["method"]["damper"]["separation"]["spring"]["spring"] == "unit"


@pytest.mark.calibration_regression
def test_truth_inside_the_95_percent_interval_for_90_percent_of_20_seeds(unit):
    """20 noisy stiffness campaigns (the bench's sensors; 7.1 and 9.5 MPa x the four frequencies, 3 cycles at 200 Hz).

    Intervals checked: the gas volumes, m and F_c per condition, mu_p, the transition's wheel
    travel where it lies inside the stroke (9.5 MPa) and the law's gamma and tau: 25 per seed. Pooled,
    the truth must lie inside at least 90 % of them, and every estimate within 2 % of it; per
    interval 15 of 20 (with 25 intervals at once, 16 of 20 each would often fail by chance).
    The friction's preloads and its pressure coefficient trade off (rho about -0.99, their
    standard errors 1-2 %): for them the intervals are checked, and 5 % for the estimates.
    """
    isu = Isu(unit)
    v_main, v_sub = isu.gas_volumes()
    plan = stiffness_plan(precharges=[7.1, 9.5], cycles=3)
    inside, errors = {}, []

    def check(name, value, ci, true, share=1.0):
        inside.setdefault(name, []).append(ci[0] <= true <= ci[1])
        errors.append(abs(value / true - 1) * share)

    for seed in range(20):
        fit = SpringEstimator(unit).fit(simulated_records(unit, plan, seed=seed, rate_hz=200.0))
        assert fit.solution.report.converged, (seed, fit.solution.report.message)
        for e in fit.solution.estimates:
            labels = dict(e.labels)
            true = {"V_main": v_main, "V_sub": v_sub, "F_c": unit.friction.coulomb_force,
                    "mu_p": unit.friction.pressure_coefficient}.get(e.symbol)
            check(e.name, e.value, e.ci95, isu.polytropic_index(labels["frequency_Hz"]) if true is None else true,
                  share=0.4 if e.symbol in ("F_c", "mu_p") else 1.0)  # friction: 5 % against the 2 % bound
        law = polytropic_law(fit)
        assert law["solver"]["converged"], (seed, law["solver"]["message"])
        for e in law["estimates"]:
            check(e.name, e.value, e.ci95, {"gamma": unit.gas_spring.gamma, "tau": unit.gas_spring.thermal_time_constant}[e.name])
        summary = SpringSummary(fit)
        for g, cond in enumerate(fit.setup.conditions):
            t = summary.transition(g)
            if not t["identifiable"]:
                continue
            ref = true_reference(isu, dict(cond.labels()))
            true = wheel_travel_at(isu, ref.transition_travel) * 1e3
            half = 1.96 * t["wheel_travel_stderr_mm"]
            check(f"transition[{cond.label}]", t["wheel_travel_mm"], (t["wheel_travel_mm"] - half, t["wheel_travel_mm"] + half), true)
    assert_coverage(inside, errors, intervals=25, per_interval=15)
