"""The engineering quantities of a damper fit (identify/models/engineering.py) against closed forms and independent sums.

The energy-equivalent viscous damping of a sinusoidal stroke with peak velocity V has textbook
closed forms: a linear damper c v gives c; a Coulomb friction F_c sgn(v) gives 4 F_c / (pi V); a
quadratic damper k v|v| gives 8 k V / (3 pi) (e.g. Chopra, Dynamics of Structures, on
equivalent viscous damping). The forces at the reference speeds are the curve's own values, and
their standard errors the delta method's, which for a curve linear in its parameters is exact.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.interpolate import PchipInterpolator

from isu_bench.identify.models import engineering


def _linear(x, v):
    return x[0] * v


def test_a_linear_damper_is_its_own_equivalent_damping_with_the_delta_method_exact():
    c, sd = 2500.0, 40.0  # N s/m
    out = engineering.engineering(_linear, np.array([c]), np.array([[sd**2]]), [0], [c], peak_speed=0.4,
                                  reach=(0.4, 0.35))
    eq = out["equivalent_damping"]
    assert eq["value"] == pytest.approx(c, rel=1e-9) and eq["unit"] == "N s/m" and eq["speed_m_s"] == 0.4
    assert eq["stderr"] == pytest.approx(sd, rel=1e-6) and eq["relative_stderr"] == pytest.approx(sd / c, rel=1e-3)
    forces = {(f["speed_m_s"], f["direction"]): f for f in out["forces"]}
    assert set(forces) == {(s, d) for s in (0.1, 0.3, 0.4, 0.5) for d in ("compression", "rebound")}
    assert forces[(0.3, "compression")]["value"] == pytest.approx(750.0, rel=1e-9)
    assert forces[(0.3, "rebound")]["value"] == pytest.approx(-750.0, rel=1e-9)
    assert forces[(0.3, "compression")]["stderr"] == pytest.approx(0.3 * sd, rel=1e-6)
    # the runs reached 0.4 m/s in compression and 0.35 in rebound: beyond is the model's extrapolation
    assert forces[(0.4, "compression")]["within_data"] and not forces[(0.4, "rebound")]["within_data"]
    assert not forces[(0.5, "compression")]["within_data"] and forces[(0.3, "rebound")]["within_data"]


@pytest.mark.parametrize("V", [0.05, 0.48, 1.2])
def test_coulomb_friction_and_a_quadratic_damper_meet_their_closed_forms(V):
    F_c, k = 150.0, 900.0  # N, N s^2/m^2
    coulomb = engineering.engineering(lambda x, v: x[0] * np.sign(v), np.array([F_c]), None, [0], [F_c],
                                      peak_speed=V, reach=(V, V))
    assert coulomb["equivalent_damping"]["value"] == pytest.approx(4 * F_c / (math.pi * V), rel=1e-4)
    assert coulomb["equivalent_damping"]["stderr"] is None  # no covariance given: no standard error, not zero
    quadratic = engineering.engineering(lambda x, v: x[0] * v * np.abs(v), np.array([k]), None, [0], [k],
                                        peak_speed=V, reach=(V, V))
    assert quadratic["equivalent_damping"]["value"] == pytest.approx(8 * k * V / (3 * math.pi), rel=1e-6)
    assert sorted(f["value"] for f in quadratic["forces"] if f["speed_m_s"] == 0.5) == pytest.approx([-k * 0.25, k * 0.25])


def test_the_vane_dampers_force_at_the_tests_peak_speed_is_the_card_read_off_the_measured_runs(bench_fit):
    """The model's mid-stroke force at the paper's peak speed against the half difference read off the measured cards."""
    d = bench_fit["damper"]
    assert d["layout"] == "vane" and d["engineering"]["reference_speeds_m_s"] == [0.1, 0.3, 0.5]
    cells = {(c["temperature_C"], c["current_A"]): c for c in d["cells"]}
    curves = {(c["temperature_C"], c["current_A"]): c for c in d["curves"]}
    groups = d["engineering"]["groups"]
    assert len(groups) == len(cells) == 24
    for g in groups:
        cell = cells[(g["temperature_C"], g["current_A"])]
        peak = next(f for f in g["forces"] if f["direction"] == "compression" and abs(f["speed_m_s"] - cell["peak_speed_m_s"]) < 1e-5)
        assert peak["within_data"] and peak["unit"] == "N"
        assert peak["value"] == pytest.approx(cell["force_N_measured"], rel=3e-3), g["label"]
        rebound = next(f for f in g["forces"] if f["direction"] == "rebound" and f["speed_m_s"] == peak["speed_m_s"])
        assert rebound["value"] == pytest.approx(-peak["value"], rel=1e-6)  # Eq. (43) and the friction are odd in v
        # c_eq by an independent quadrature (scipy's adaptive quad) of the model's curve fit.json tabulates per cell
        m = curves[(g["temperature_C"], g["current_A"])]["mid_stroke_model"]
        F = PchipInterpolator(m["speed_m_s"], m["force_N"])
        V = cell["peak_speed_m_s"]
        c_eq = 4 / (math.pi * V) * quad(lambda t: F(V * math.cos(t)) * math.cos(t), 0.0, math.pi / 2, limit=200)[0]
        eq = g["equivalent_damping"]
        assert eq["value"] == pytest.approx(c_eq, rel=2e-3) and eq["speed_m_s"] == pytest.approx(V)
        assert eq["stderr"] is not None and eq["relative_stderr"] == pytest.approx(eq["stderr"] / eq["value"], rel=1e-3)


def test_every_parameter_record_carries_its_relative_standard_error(bench_fit):
    for name, p in bench_fit["parameters"].items():
        if p["stderr"] is None or not p["value"]:
            assert p["relative_stderr"] is None, name
        else:
            assert p["relative_stderr"] == pytest.approx(abs(p["stderr"] / p["value"]), rel=1e-9), name


def test_the_vane_dampers_equivalent_damping_is_the_energy_the_measured_loops_dissipate(bench_fit):
    """c_eq against the loop energy of the measured cards (the model-free dyno sheet): E = c_eq pi V A per cycle.

    The model's curve is the one at mid-stroke; along the stroke the linkage's lever and the friction's load change, which
    the measured loop holds and the mid-stroke curve does not: about 1 %.
    """
    loops = bench_fit["characterisation"]["loop_energy"]
    energy = {}
    for file, e in zip(loops["file"], loops["energy_j"]):
        energy.setdefault(file, []).append(e)
    groups = {(g["temperature_C"], g["current_A"]): g for g in bench_fit["damper"]["engineering"]["groups"]}
    assert len(energy) == 24
    for run in bench_fit["damper"]["runs"]:
        g = groups[(run["temperature_C"], run["current_A"])]
        measured = float(np.mean(energy[run["file"]])) / (math.pi * g["peak_speed_m_s"] * run["amplitude_mm"] * 1e-3)
        assert g["equivalent_damping"]["value"] == pytest.approx(measured, rel=0.02), run["file"]


def test_the_force_at_a_groups_own_peak_speed_is_within_its_data():
    # 0.123456789 m/s rounded to 4 places would be 0.1235, above the runs' reach of 0.123456789
    V = 0.123456789
    out = engineering.engineering(_linear, np.array([2500.0]), None, [0], [2500.0], peak_speed=V, reach=(V, V))
    (at_peak,) = [f for f in out["forces"] if f["speed_m_s"] not in (0.1, 0.3, 0.5) and f["direction"] == "compression"]
    assert at_peak["within_data"] and at_peak["value"] == pytest.approx(2500.0 * V, rel=1e-6)
