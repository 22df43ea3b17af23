"""The spring fit's model pieces against the twin's: Eq. (12)/(17), the wheel force, the chain rule, the lags."""

import casadi as ca
import numpy as np
import pytest

from isu_bench.identify.core.problem import MappedProblem, Problem, Segment, Structure, point_function
from isu_bench.identify.models.separation import load_basis
from isu_bench.identify.models.spring_model import LOCAL, loss_time_of_index, reference_locals, spring_structure, spring_unit
from isu_bench.identify.core.stats import long_run_scores
from isu_bench.rig.model import Isu
from isu_bench.rig.physics import gas_spring


def test_eq12_and_17_take_casadi_symbols_and_give_the_arrays_values():
    # the spring fit builds its casadi residual from the twin's gas_pressure itself
    rng = np.random.default_rng(1)
    s = rng.uniform(-0.08, 0.05, 200)
    kw = dict(p_f0=11e6, h_zf0=0.12, h_zf=0.17, m=1.31)
    twin = gas_spring.gas_pressure(s, **kw)
    sym = ca.SX.sym("s")
    f = ca.Function("p", [sym], [gas_spring.gas_pressure(sym, **kw)])
    assert np.allclose([float(f(x)) for x in s], twin, rtol=1e-14, atol=0)
    by_hand = 11e6 * (1 - s / np.where(s < 0, 0.12, 0.17)) ** -1.31
    assert np.allclose(twin, by_hand, rtol=1e-14, atol=0)


@pytest.mark.parametrize("precharge, frequency", [(7.1, 0.1), (9.5, 1.952)])
def test_the_residual_at_the_units_values_is_the_twins_wheel_force(unit, precharge, frequency):
    """The twin's force (elastic spring, its loss from the thermal law, load-dependent friction) leaves no residual."""
    isu = Isu(unit)
    t = np.linspace(0.0, 1.0 / frequency, 181)
    w = 2 * np.pi * frequency
    f, v = 0.09 * np.sin(w * t), 0.09 * w * np.cos(w * t)
    charges = dict(precharge_main=precharge * 1e6, precharge_sub=11e6)
    m = isu.polytropic_index(frequency)
    state = isu.spring(f, m=m, **charges)
    loss = isu.spring_loss(f, v, frequency=frequency, state=state, **charges)
    pressure = state.p_main + loss.pressure
    force = state.wheel_force + loss.wheel_force + isu.friction(v, f=f, pressure=pressure)
    assert np.max(np.abs(loss.wheel_force)) > 1e-3 * np.max(force)  # the loss is there to be matched
    v_main, v_sub = isu.gas_volumes()
    fr = unit.friction
    local = reference_locals((v_main, v_sub, m, fr.coulomb_force, fr.pressure_coefficient), **charges,
                             piston_area=unit.piston_area, centre_travel=float(isu.piston_travel(0.0)))
    shape = np.tanh(v / fr.smoothing_speed)
    data = {"travel": isu.piston_travel(f), "ratio": isu.motion_ratio(f), "speed": v, "omega": np.full(f.size, w),
            "friction": shape, "load": load_basis(isu, f, pressure, shape), "target": force}
    residual = spring_structure(unit).evaluate(dict(zip(LOCAL, local)), data)
    assert np.max(np.abs(residual)) < 1e-9 * np.max(force)
    # and the sub chamber joins inside this stroke at 9.5 MPa only
    assert (data["travel"].min() < local[3] < data["travel"].max()) == (precharge == 9.5)


def test_the_loss_time_of_an_index_inverts_the_thermal_law():
    for frequency in (0.02, 0.1, 0.5, 1.952, 10.0):
        kw = dict(gamma=1.4, thermal_time_constant=0.6)
        m = float(gas_spring.polytropic_index(frequency, **kw))
        eta = float(gas_spring.loss_time(frequency, **kw))
        assert loss_time_of_index(m, 2 * np.pi * frequency, gamma=1.4) == pytest.approx(eta, rel=1e-9)
    # by hand at w tau = 1 (tau 0.6 s, gamma 1.4): m = (1 + 1.4) / 2 = 1.2, eta = (1.4 - 1) 0.6 / (1 + 1.4) = 0.1 s
    assert loss_time_of_index(1.2, 1 / 0.6, gamma=1.4) == pytest.approx(0.1, rel=1e-12)
    assert loss_time_of_index(1.0, 1.0, gamma=1.4) < 1e-8  # isothermal: no loss


def test_the_identified_units_spring_is_boyles_law_on_the_identified_volumes(unit):
    """Isothermal (m = 1), the main gas alone holds p V = 9.5 MPa x 2.0 l, both gases together 9.5 x 2.0 + 11 x 1.1."""
    u = spring_unit(unit, gas_volume_main=2.0e-3, gas_volume_sub=1.1e-3, gamma=1.3, thermal_time_constant=0.5)
    isu = Isu(u)
    f = np.linspace(-0.1, 0.1, 41)
    p = isu.spring(f, precharge_main=9.5e6, precharge_sub=11e6, m=1.0).p_main
    swept = isu.piston_area * isu.piston_travel(f)  # the piston's swept volume from full rebound [m^3]
    main_alone = 9.5e6 * 2.0e-3 / (2.0e-3 - swept)
    joined = (9.5e6 * 2.0e-3 + 11e6 * 1.1e-3) / (3.1e-3 - swept)
    by_hand = np.where(main_alone < 11e6, main_alone, joined)
    assert np.any(main_alone < 11e6) and np.any(main_alone > 11e6)  # both regimes inside the stroke
    assert np.allclose(p, by_hand, rtol=1e-12, atol=0)
    # Re n* at 1 Hz, x = 2 pi 1 Hz 0.5 s = pi: (1 + 1.3 pi^2) / (1 + pi^2), typed in
    assert isu.polytropic_index(1.0) == pytest.approx(1.2724001, rel=1e-7)
    assert Isu(unit).gas_volumes() != isu.gas_volumes()  # the unit itself is untouched


def _linear_structure():
    return Structure("line", ("a", "b"), ("x", "y"), (), lambda p, d, c: d["y"] - (p["a"] + p["b"] * d["x"]))


def test_mapped_problem_is_the_chain_rule_through_the_map():
    """Two segments whose (a, b) are nonlinear functions of three global parameters: J'J and J'r by hand."""
    rng = np.random.default_rng(3)
    x1, x2 = rng.uniform(-1, 1, 300), rng.uniform(-1, 1, 200)
    y1, y2 = 1 + 2 * x1 + rng.normal(0, 0.1, 300), 0.5 - x2 + rng.normal(0, 0.1, 200)
    inner = Problem(_linear_structure(), [Segment((0, 1), {"x": x1, "y": y1}), Segment((2, 3), {"x": x2, "y": y2})], 4,
                    chunk=64)
    maps = [((0, 1), lambda t: np.array([np.exp(t[0]), t[0] * t[1]])),
            ((0, 2), lambda t: np.array([t[0] ** 2, np.sin(t[1])]))]
    problem = MappedProblem(inner, maps, 3, scale=[1.0, 1.0, 1.0])
    theta = np.array([0.3, 1.7, -0.4])

    def residuals(t):
        a1, b1 = np.exp(t[0]), t[0] * t[1]
        a2, b2 = t[0] ** 2, np.sin(t[2])
        return np.concatenate([y1 - a1 - b1 * x1, y2 - a2 - b2 * x2])

    r = residuals(theta)
    J = np.column_stack([(residuals(theta + h) - residuals(theta - h)) / 2e-7 for h in np.eye(3) * 1e-7])
    cost, g, H = problem.normal_equations(theta)
    assert cost == pytest.approx(0.5 * r @ r, rel=1e-12)
    assert np.allclose(g, J.T @ r, rtol=1e-6)
    assert np.allclose(H, J.T @ J, rtol=1e-6)
    pieces = problem.residuals_and_jacobians(theta)
    assert np.allclose(pieces[1][1], J[300:, [0, 2]], rtol=1e-6, atol=1e-9)
    assert problem.local_index() == [(0, 1), (0, 2)]


def test_newey_west_lags_per_segment_are_each_segments_own():
    rng = np.random.default_rng(5)
    pieces = [(rng.normal(size=500), rng.normal(size=(500, 2)), (0, 1)),
              (rng.normal(size=300), rng.normal(size=(300, 2)), (1, 2))]
    both = long_run_scores(pieces, 3, [4, 30])
    apart = long_run_scores(pieces[:1], 3, 4) + long_run_scores(pieces[1:], 3, 30)
    assert np.allclose(both, apart, rtol=1e-14)
    assert not np.allclose(both, long_run_scores(pieces, 3, 4))


def test_the_point_function_holds_the_same_residual(unit):
    structure = spring_structure(unit)
    p = np.array([11e6, 1.8e-3, 0.9e-3, 0.09, 1.2, 900.0, 0.05])
    d = np.array([0.1, 0.56, 0.2, 2 * np.pi, 0.3, 4e3, 30e3])  # travel, ratio, speed, omega, friction, load, target
    r, _ = point_function(structure)(p, d)
    numpy = structure.evaluate(dict(zip(LOCAL, p)), {k: np.array([v]) for k, v in zip(structure.data, d)})
    assert float(r) == pytest.approx(float(numpy[0]), rel=1e-12)
