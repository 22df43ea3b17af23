"""Eq. (31)-(43): the damper's area by hand and the closed-form dp solver's properties."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from isu_bench.rig.physics import vane_damper as V

AREA = 9.333e-3

coefficients = st.fixed_dictionaries(
    {
        "c_w": st.floats(0.0, 1e-9),
        "K_w": st.floats(0.0, 0.5 * AREA),
        "c_h": st.floats(0.0, 1e-6),
        "c_v": st.floats(1e-8, 1e-6),  # Table 3: 2e-8 at 0.1 mm
    }
)
speeds = st.floats(-2.0, 2.0, allow_nan=False)


def test_effective_area_eq31_by_hand():
    # b (D_w^2 - D_n^2) / (4 r_b) = 0.07 (0.09 - 0.01) / 0.6
    assert V.effective_area(vane_height=0.07, outer_diameter=0.3, inner_diameter=0.1, arm_radius=0.15) == pytest.approx(
        0.07 * 0.08 / 0.6
    )


def test_pressure_drop_by_hand_in_the_two_limits():
    # orifice only: dp = (q / C)^2 ; laminar only: dp = q / c_w, with q = (A_e - K_w) ds/dt
    q = (AREA - 1e-3) * 0.5
    assert V.pressure_drop(0.5, area=AREA, c_w=0.0, K_w=1e-3, c_h=2e-7, c_v=3e-7) == pytest.approx((q / 5e-7) ** 2)
    assert V.pressure_drop(0.5, area=AREA, c_w=2e-10, K_w=1e-3, c_h=0.0, c_v=0.0) == pytest.approx(q / 2e-10)


@settings(max_examples=200)
@given(v=speeds, c=coefficients)
def test_pressure_drop_solves_the_flow_balance_like_a_root_finder(v, c):
    dp = V.pressure_drop(v, area=AREA, **c)
    assert abs(V.flow_balance_residual(dp, v, area=AREA, **c)) <= 1e-9 * max(abs(AREA * v), 1e-12)
    if abs(v) > 1e-6:
        root = brentq(lambda p: float(V.flow_balance_residual(p, v, area=AREA, **c)), -1e15, 1e15, xtol=1e-300, rtol=1e-14)
        assert dp == pytest.approx(root, rel=1e-8)


@given(v=speeds, c=coefficients)
def test_pressure_drop_is_odd(v, c):
    assert V.pressure_drop(-v, area=AREA, **c) == pytest.approx(-V.pressure_drop(v, area=AREA, **c), rel=1e-12, abs=0)


@given(c=coefficients)
def test_pressure_drop_monotone_and_continuous_through_zero(c):
    v = np.linspace(-1.0, 1.0, 2001)
    dp = V.pressure_drop(v, area=AREA, **c)
    assert np.all(np.diff(dp) > 0)
    assert V.pressure_drop(0.0, area=AREA, **c) == 0.0
    tiny = V.pressure_drop(np.array([-1e-12, 1e-12]), area=AREA, **c)
    assert np.all(np.abs(tiny) < 1e-3)  # Pa: no step at ds/dt = 0


def test_pressure_drop_accepts_casadi_symbols():
    casadi = pytest.importorskip("casadi")
    try:
        casadi.GlobalOptions.setNumpyMode(1)
    except AttributeError:
        pass
    x = casadi.SX.sym("c", 4)
    expr = V.pressure_drop(0.4, area=AREA, c_w=x[0], K_w=x[1], c_h=x[2], c_v=x[3])
    f = casadi.Function("dp", [x], [expr])
    args = [1e-10, 1e-3, 2e-7, 3e-7]
    assert float(f(args)) == pytest.approx(V.pressure_drop(0.4, area=AREA, c_w=1e-10, K_w=1e-3, c_h=2e-7, c_v=3e-7))


def test_force_eq42():
    assert V.damper_force(7e6, area=AREA) == pytest.approx(7e6 * AREA)
