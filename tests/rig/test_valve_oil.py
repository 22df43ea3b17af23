"""Eq. (38) and Table 3; the viscosity law and the coefficient law."""

import numpy as np
import pytest
from refusals import refuses

from isu_bench.rig import paper
from isu_bench.rig.physics import oil, valve
from isu_bench.rig.unit import damper_coefficients, load_unit, valve_coefficient, valve_opening


def test_table3_printed_column_is_flow_over_dp_not_eq38():
    # docs/paper-notes.md: for 1-4 mm the printed c_v equals Q/dp at 7 MPa (420 l/min per 1e-9)
    t3 = paper.table3()
    big = t3[t3.opening_mm >= 1.0]
    q = big.flow_l_min.to_numpy() / 60e3
    assert valve.printed_coefficient(q, 7e6) * 1e9 == pytest.approx(big.c_v_printed_e9.to_numpy(), rel=1e-9)
    # Eq. (38)'s coefficient for the same flows: 3.175e-7 at 1 mm
    assert valve.coefficient_from_flow(50.4 / 60e3, 7e6) == pytest.approx(3.1749e-7, rel=1e-4)


def test_unit_valve_table_gives_table3_flows_at_7mpa():
    unit = load_unit()
    t3 = paper.table3()
    flow = valve.valve_flow(7e6, c_v=valve_coefficient(unit, t3.opening_mm.to_numpy() * 1e-3)) * 60e3
    assert flow == pytest.approx(t3.flow_l_min.to_numpy(), rel=1e-12, abs=1e-12)


def test_valve_flow_eq38_by_hand_and_odd():
    assert valve.valve_flow(np.array([4e6, -4e6]), c_v=3e-7) == pytest.approx([6e-4, -6e-4])


def test_current_closes_the_valve_monotonically():
    unit = load_unit()
    i = np.linspace(0, unit.valve.max_current, 151)
    opening = valve_opening(unit, i)
    assert np.all(np.diff(opening) < 0)
    c_v = valve_coefficient(unit, opening)
    assert np.all(np.diff(c_v) < 0)


def test_table_interpolation_refuses_outside_its_range():
    with refuses(ValueError, "[0, 0.004] m"):
        valve.flow_coefficient(5e-3, openings=[0, 1e-3, 4e-3], coefficients=[0, 1e-7, 3e-7])


def test_walther_equation_returns_its_datasheet_points():
    nu = oil.kinematic_viscosity(np.array([40.0, 100.0]), nu40=32e-6, nu100=5.4e-6)
    assert nu == pytest.approx([32e-6, 5.4e-6], rel=1e-12)
    # ASTM D341 by hand at 60 C for this oil: log log (nu + 0.7) is linear in log T
    T = np.log10(np.array([313.15, 373.15, 333.15]))
    w = np.log10(np.log10(np.array([32.7, 6.1])))
    w60 = w[0] + (w[1] - w[0]) * (T[2] - T[0]) / (T[1] - T[0])
    assert oil.kinematic_viscosity(60.0, nu40=32e-6, nu100=5.4e-6) * 1e6 == pytest.approx(10 ** 10**w60 - 0.7, rel=1e-12)


def test_coefficient_law_fits_points_on_it_exactly_and_laminar_is_one_over_nu():
    kw = dict(nu40=32e-6, nu100=5.4e-6, reference_temperature=80.0)
    T = np.array([30.0, 50.0, 80.0, 140.0])
    laminar = 1e-10 * oil.kinematic_viscosity(80.0, nu40=32e-6, nu100=5.4e-6) / oil.kinematic_viscosity(T, nu40=32e-6, nu100=5.4e-6)
    law = oil.fit_coefficient_law(T, laminar, **kw)
    assert law == pytest.approx([np.log(1e-10), 1.0, 0.0], abs=1e-9)
    assert oil.law_deviation(T, laminar, law, **kw) < 1e-12


def test_default_unit_coefficients_follow_its_table_and_never_fall_with_temperature():
    unit = load_unit()
    c = unit.damper.coefficients
    for name, values in zip(("c_w", "K_w", "c_h"), damper_coefficients(unit, np.array(c.temperature))):
        assert values == pytest.approx(getattr(c, name), rel=1e-9)
    T = np.linspace(20, 150, 131)
    for values in damper_coefficients(unit, T):
        assert np.all(np.diff(values) >= -1e-12 * values[:-1])
