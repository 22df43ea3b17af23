"""Eq. (10)-(19): the two-chamber spring by hand, its properties, and Fig. 22's trends."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from isu_bench.rig.model import Isu
from isu_bench.rig.physics import gas_spring as G
from isu_bench.rig.unit import load_unit


def test_pressure_eq12_and_eq17_by_hand():
    # s < 0: p = p_f0 (1 - s/h_zf0)^-m ; s > 0: p = p_f0 (1 - s/h_zf)^-m
    p = G.gas_pressure(np.array([-0.02, 0.0, 0.03]), p_f0=11e6, h_zf0=0.08, h_zf=0.16, m=1.3)
    assert p == pytest.approx([11e6 * (1.25) ** -1.3, 11e6, 11e6 * (1 - 0.03 / 0.16) ** -1.3], rel=1e-12)


def test_combined_height_eq16_by_hand():
    assert G.combined_height(0.08, h_f0=0.1, d_qf=0.09, d_qz=0.10) == pytest.approx(0.08 + 0.81 * 0.1)


def test_stiffness_eq15_eq19_is_the_derivative_of_the_pressure():
    s = np.linspace(-0.05, 0.06, 23)
    s = s[np.abs(s) > 1e-3]  # the slope changes at s = 0
    kw = dict(p_f0=11e6, h_zf0=0.08, h_zf=0.17, m=1.25)
    h = 1e-8
    numeric = (G.gas_pressure(s + h, **kw) - G.gas_pressure(s - h, **kw)) / (2 * h)
    assert G.gas_stiffness(s, **kw) == pytest.approx(numeric, rel=1e-6)


@given(
    p_f0=st.floats(1e6, 20e6), h_zf0=st.floats(0.02, 0.3), extra=st.floats(0.0, 0.3), m=st.floats(1.0, 1.67)
)
def test_pressure_continuous_at_zero_and_increasing(p_f0, h_zf0, extra, m):
    kw = dict(p_f0=p_f0, h_zf0=h_zf0, h_zf=h_zf0 + extra, m=m)
    eps = 1e-9
    below, at, above = G.gas_pressure(np.array([-eps, 0.0, eps]), **kw)
    assert below == pytest.approx(at, rel=1e-6) and above == pytest.approx(at, rel=1e-6)
    s = np.linspace(-0.5 * h_zf0, 0.9 * h_zf0, 200)
    assert np.all(np.diff(G.gas_pressure(s, **kw)) > 0)


def test_polytropic_index_limits_and_monotone():
    f = np.logspace(-4, 3, 50)
    m = G.polytropic_index(f, gamma=1.4, thermal_time_constant=2.5)
    assert m[0] == pytest.approx(1.0, abs=1e-4) and m[-1] == pytest.approx(1.4, rel=1e-5)
    assert np.all(np.diff(m) > 0)
    # the storage (real) part of (1 + i x gamma) / (1 + i x) at x = 1: (1 + gamma) / 2
    assert G.polytropic_index(1 / (2 * math.pi * 2.5), gamma=1.4, thermal_time_constant=2.5) == pytest.approx(1.2, rel=1e-12)


def test_complex_index_and_loss_time_by_hand():
    # x = 1: n* = (1 + 1.4i)/(1 + i) = (2.4 + 0.4i)/2; eta = Im / (w Re) = 0.2 / (w 1.2)
    tau = 2.5
    f = 1 / (2 * math.pi * tau)
    n = G.complex_polytropic_index(f, gamma=1.4, thermal_time_constant=tau)
    assert n == pytest.approx(1.2 + 0.2j, rel=1e-12)
    assert G.loss_time(f, gamma=1.4, thermal_time_constant=tau) == pytest.approx(0.2 / (2 * math.pi * f * 1.2), rel=1e-12)
    # quasi-static: (gamma - 1) tau; the loss tangent w eta at x = 2 pi 0.1 (tau = 1): 0.4 x / (1 + 1.4 x^2)
    assert G.loss_time(0.0, gamma=1.4, thermal_time_constant=tau) == pytest.approx(0.4 * tau)
    x = 2 * math.pi * 0.1
    assert 2 * math.pi * 0.1 * G.loss_time(0.1, gamma=1.4, thermal_time_constant=1.0) == pytest.approx(
        0.4 * x / (1 + 1.4 * x * x), rel=1e-12)


def test_loss_pressure_is_the_complex_index_linear_response():
    # s = S sin(w t), small: p_e + eta dp_e/dt = p0 + p0 S / h Im(n* e^{i w t}) to first order in S
    tau, gamma, freq, p0, h, S = 1.0, 1.4, 0.3, 8e6, 0.1, 1e-6
    w = 2 * math.pi * freq
    t = np.linspace(0, 1 / freq, 101)
    s, s_rate = S * np.sin(w * t), S * w * np.cos(w * t)
    m = float(G.polytropic_index(freq, gamma=gamma, thermal_time_constant=tau))
    eta = float(G.loss_time(freq, gamma=gamma, thermal_time_constant=tau))
    kw = dict(p_f0=p0, h_zf0=h, h_zf=h, m=m)
    p = G.gas_pressure(s, **kw) + G.loss_pressure(s, s_rate, **kw, loss_time=eta)
    n = (1 + 1j * w * tau * gamma) / (1 + 1j * w * tau)
    assert p - p0 == pytest.approx(p0 * S / h * np.imag(n * np.exp(1j * w * t)), rel=1e-4, abs=1e-3 * p0 * S / h)


@settings(max_examples=60)
@given(
    p_main=st.floats(2e6, 10e6), ratio=st.floats(1.05, 2.0), centre=st.floats(0.0, 0.08),
    volume_main=st.floats(0.5e-3, 1.5e-3), volume_sub=st.floats(0.2e-3, 1.0e-3),
)
def test_isothermal_reference_is_boyle_from_the_precharges(p_main, ratio, centre, volume_main, volume_sub):
    # with m = 1 the reference state must not depend on the centre: Boyle's law from the pre-charges
    p_sub = p_main * ratio
    area = 5e-3
    ref = G.reference_state(p_main, p_sub, 1.0, gas_volume_main=volume_main, gas_volume_sub=volume_sub,
                            piston_area=area, centre_travel=centre)
    assert ref.p_f0 == pytest.approx(p_sub)
    assert ref.v_zf0 == pytest.approx(volume_main * p_main / p_sub, rel=1e-9)
    assert ref.transition_travel == pytest.approx((volume_main - volume_main * p_main / p_sub) / area, rel=1e-9)


@pytest.fixture(scope="module")
def isu():
    return Isu(load_unit())


@pytest.mark.parametrize("m", [1.0, 1.2, 1.4])
@pytest.mark.parametrize("precharge", [5.5e6, 8.8e6, 9.5e6])
def test_spring_force_continuous_and_increasing_along_the_stroke(isu, m, precharge):
    f = np.linspace(-0.1, 0.1, 4001)
    state = isu.spring(f, precharge_main=precharge, precharge_sub=11e6, m=m)
    assert np.all(np.diff(state.wheel_force) > 0)
    jump = np.max(np.abs(np.diff(state.p_main)))
    assert jump < 0.01 * state.p_main.max()  # no step where the sub chamber joins
    # the default unit's sub chamber joins inside the travel for the two highest pre-charges only
    assert np.any(state.s < 0) and (np.any(state.s > 0) == (precharge > 8e6))
    # the loops of every frequency pass through the quasi-static point at the excitation centre
    static = isu.spring(0.0, precharge_main=precharge, precharge_sub=11e6, m=1.0)
    at_centre = isu.spring(0.0, precharge_main=precharge, precharge_sub=11e6, m=m)
    assert float(at_centre.p_main) == pytest.approx(float(static.p_main), rel=1e-9)


def test_fig22_stiffness_rises_with_frequency_and_precharge(isu):
    frequencies = [0.02, 0.1, 0.955, 1.952]
    precharges = [5.5e6, 7.1e6, 8.8e6, 9.5e6]
    k = np.array([
        [float(isu.spring_stiffness(0.0, precharge_main=p, precharge_sub=11e6, m=isu.polytropic_index(fr)))
         for fr in frequencies]
        for p in precharges
    ])
    assert np.all(np.diff(k, axis=1) > 0)  # with frequency
    assert np.all(np.diff(k, axis=0) > 0)  # with pre-charge


def test_spring_stiffness_is_the_derivative_of_the_spring_force(isu):
    f = np.linspace(-0.09, 0.09, 37)
    kw = dict(precharge_main=7.1e6, precharge_sub=11e6, m=1.3)
    state = isu.spring(f, **kw)
    keep = np.abs(state.s) > 1e-4
    h = 1e-6
    numeric = (isu.spring(f + h, **kw).wheel_force - isu.spring(f - h, **kw).wheel_force) / (2 * h)
    assert isu.spring_stiffness(f, **kw)[keep] == pytest.approx(numeric[keep], rel=1e-5)
