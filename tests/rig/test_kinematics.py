"""Eq. (1)-(9) and (21)-(30): each equation against a hand or independent computation."""

import math

import numpy as np
import pytest

from isu_bench.rig.physics import kinematics as K

R1 = 0.45
ALPHA_I = math.radians(-15.0)
GEOMETRY = dict(l_E=0.05, theta_EO=math.radians(120.0), l_OA=0.22, theta_A=math.radians(90.0), l_AD=0.30)
F = np.linspace(-0.1, 0.1, 21)


def test_elbow_angle_eq1_by_hand():
    # Eq. (1): alpha = asin(sin(alpha_i) + f / R1); sin(-15 deg) = -0.258819
    assert K.elbow_angle(0.1, r1=R1, alpha_i=ALPHA_I) == pytest.approx(math.asin(-0.2588190451 + 0.1 / 0.45), rel=1e-9)
    assert K.elbow_angle(0.0, r1=R1, alpha_i=ALPHA_I) == pytest.approx(ALPHA_I, rel=1e-12)


def test_elbow_angle_rate_is_the_derivative_of_eq1():
    h = 1e-7
    numeric = (K.elbow_angle(F + h, r1=R1, alpha_i=ALPHA_I) - K.elbow_angle(F - h, r1=R1, alpha_i=ALPHA_I)) / (2 * h)
    assert K.elbow_angle_rate(K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I), r1=R1) == pytest.approx(numeric, rel=1e-7)


def test_points_c_and_e_by_hand():
    x_C, y_C = K.wheel_point(math.radians(30), r1=0.5)
    assert (x_C, y_C) == pytest.approx((0.5 * math.sqrt(3) / 2, 0.25))
    x_E, y_E = K.cylinder_point(math.radians(-30), l_E=0.1, theta_EO=math.radians(120))
    assert (x_E, y_E) == pytest.approx((0.0, 0.1), abs=1e-15)


def test_point_b_lies_on_both_lines():
    alpha = K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I)
    x_B, y_B = K.elbow_cylinder_intersection(alpha, l_E=GEOMETRY["l_E"], theta_EO=GEOMETRY["theta_EO"])
    x_E, y_E = K.cylinder_point(alpha, l_E=GEOMETRY["l_E"], theta_EO=GEOMETRY["theta_EO"])
    theta_E = GEOMETRY["theta_EO"] + alpha
    # on the elbow line through O at angle alpha, and on the centreline (through E, perpendicular to OE)
    assert np.allclose(y_B * np.cos(alpha) - x_B * np.sin(alpha), 0, atol=1e-15)
    assert np.allclose((x_B - x_E) * np.cos(theta_E) + (y_B - y_E) * np.sin(theta_E), 0, atol=1e-15)


def test_point_d_is_on_the_centreline_at_rod_length_from_a():
    alpha = K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I)
    x_D, y_D = K.piston_point(alpha, **GEOMETRY)
    x_A, y_A = K.hinge_point(l_OA=GEOMETRY["l_OA"], theta_A=GEOMETRY["theta_A"])
    x_E, y_E = K.cylinder_point(alpha, l_E=GEOMETRY["l_E"], theta_EO=GEOMETRY["theta_EO"])
    theta_E = GEOMETRY["theta_EO"] + alpha
    assert np.allclose(np.hypot(x_D - x_A, y_D - y_A), GEOMETRY["l_AD"], rtol=1e-12)
    assert np.allclose((x_D - x_E) * np.cos(theta_E) + (y_D - y_E) * np.sin(theta_E), 0, atol=1e-15)


def _numeric(fn, h=1e-7):
    return (fn(F + h) - fn(F - h)) / (2 * h)


def test_derivatives_eq7_eq8_eq9_against_finite_differences():
    alpha = lambda f: K.elbow_angle(f, r1=R1, alpha_i=ALPHA_I)  # noqa: E731
    a = alpha(F)
    dxD, dyD = K.piston_point_derivative(a, r1=R1, **GEOMETRY)
    assert dxD == pytest.approx(_numeric(lambda f: K.piston_point(alpha(f), **GEOMETRY)[0]), rel=1e-6)
    assert dyD == pytest.approx(_numeric(lambda f: K.piston_point(alpha(f), **GEOMETRY)[1]), rel=1e-6)
    ge = dict(l_E=GEOMETRY["l_E"], theta_EO=GEOMETRY["theta_EO"])
    dxE, dyE = K.cylinder_point_derivative(a, r1=R1, **ge)
    assert dxE == pytest.approx(_numeric(lambda f: K.cylinder_point(alpha(f), **ge)[0]), rel=1e-6)
    assert dyE == pytest.approx(_numeric(lambda f: K.cylinder_point(alpha(f), **ge)[1]), rel=1e-6)
    dxB, dyB = K.elbow_cylinder_intersection_derivative(a, r1=R1, **ge)
    assert dxB == pytest.approx(_numeric(lambda f: K.elbow_cylinder_intersection(alpha(f), **ge)[0]), rel=1e-6)
    assert dyB == pytest.approx(_numeric(lambda f: K.elbow_cylinder_intersection(alpha(f), **ge)[1]), rel=1e-6)


def test_eq9_as_printed_misses_the_da_term():
    # Eq. (9) keeps only d/db and d/dc; the da/df term we add is not negligible for this geometry
    alpha = K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I)
    a, b, c, cot, k, x_A, y_A, x_E, y_E = K._quadratic(alpha, *GEOMETRY.values())
    root = np.sqrt(b * b - 4 * a * c)
    dk = -cot * k
    db = -2.0 * (-a * (k - y_A) + cot * dk)
    dc = 2.0 * (k - y_A) * dk
    printed = ((b / root - 1.0) * db - 2.0 * a / root * dc) / (2.0 * a)
    per_f, _ = K.piston_point_derivative(alpha, r1=R1, **GEOMETRY)
    full = per_f * R1 * np.cos(alpha)  # per radian of elbow angle, as `printed`
    assert np.max(np.abs(printed - full) / np.abs(full)) > 0.05


def test_wheel_force_eq27_equals_virtual_work():
    # Eq. (22), (23), (27) against an independent route: F df = F_s dL_ED
    alpha = K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I)
    F_s = 40e3
    dL = _numeric(lambda f: K.piston_position(K.elbow_angle(f, r1=R1, alpha_i=ALPHA_I), **GEOMETRY))
    assert K.wheel_force(F_s, alpha, r1=R1, **GEOMETRY) == pytest.approx(F_s * dL, rel=1e-6)


def test_lateral_force_eq24_is_the_rod_force_across_the_cylinder():
    alpha = K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I)
    x_A, y_A = K.hinge_point(l_OA=GEOMETRY["l_OA"], theta_A=GEOMETRY["theta_A"])
    x_D, y_D = K.piston_point(alpha, **GEOMETRY)
    theta_E = GEOMETRY["theta_EO"] + alpha
    rod = np.stack([x_D - x_A, y_D - y_A]) / GEOMETRY["l_AD"]
    normal = np.stack([np.cos(theta_E), np.sin(theta_E)])  # across the centreline
    F_g = K.rod_force(10e3, alpha, **GEOMETRY)
    assert K.lateral_force(10e3, alpha, **GEOMETRY) == pytest.approx(np.abs(F_g * np.sum(rod * normal, axis=0)), rel=1e-9)


def test_wheel_stiffness_eq30_against_the_derivative_of_the_force():
    # a cylinder force that varies with piston travel like a gas spring: F_s = p0 A / (1 - L/H)
    p0A, H = 40e3, 0.5

    def travel(f):
        return K.piston_position(K.elbow_angle(f, r1=R1, alpha_i=ALPHA_I), **GEOMETRY)

    def force(f):
        return K.wheel_force(p0A / (1 - travel(f) / H), K.elbow_angle(f, r1=R1, alpha_i=ALPHA_I), r1=R1, **GEOMETRY)

    L = travel(F)
    F_s = p0A / (1 - L / H)
    k_s = p0A / H / (1 - L / H) ** 2
    k = K.wheel_stiffness(F_s, k_s, K.elbow_angle(F, r1=R1, alpha_i=ALPHA_I), r1=R1, **GEOMETRY)
    assert k == pytest.approx(_numeric(force, h=1e-6), rel=1e-5)


def test_the_linkage_state_is_the_separate_functions_at_once():
    """kinematics.state shares the pieces of piston_position, its derivative, rod_force and wheel_force: same numbers."""
    alpha = K.elbow_angle(np.linspace(-0.12, 0.1, 301), r1=R1, alpha_i=ALPHA_I)
    st = K.state(alpha, r1=R1, **GEOMETRY)
    F_s = np.linspace(5e4, 3e5, alpha.size)
    np.testing.assert_allclose(st.piston_position, K.piston_position(alpha, **GEOMETRY), rtol=1e-13)
    np.testing.assert_allclose(st.motion_ratio, K.piston_position_derivative(alpha, r1=R1, **GEOMETRY), rtol=1e-12)
    np.testing.assert_allclose(st.wheel_force(F_s), K.wheel_force(F_s, alpha, r1=R1, **GEOMETRY), rtol=1e-13)
    np.testing.assert_allclose(st.lateral_force(F_s), K.lateral_force(F_s, alpha, **GEOMETRY), rtol=1e-12)
    np.testing.assert_allclose(st.angle_rate, K.elbow_angle_rate(alpha, r1=R1), rtol=1e-15)


def test_a_read_only_travel_is_kept_and_a_writable_one_never():
    from isu_bench.rig.model import Isu
    from isu_bench.rig.unit import load_unit

    isu = Isu(load_unit())
    f = np.linspace(-0.08, 0.08, 101)
    first = isu.motion_ratio(f)
    f *= 0.5  # a writable array changed in place: computed again, never a stale state
    np.testing.assert_allclose(isu.motion_ratio(f), isu.motion_ratio(f.copy()), rtol=0)
    assert not np.allclose(isu.motion_ratio(f), first)
    f.setflags(write=False)
    assert isu.linkage(f) is isu.linkage(f)  # kept for the same read-only array
    g = f.copy()
    g.setflags(write=False)
    assert isu.linkage(g) is not isu.linkage(f)  # equal values, another array: not taken for it


def test_the_linkage_table_reads_the_formulas_back_within_1e_10():
    """A run's travel history is read from the table (linear interpolation on 65,537 nodes): the formulas' values."""
    f = np.random.default_rng(4).uniform(-0.1, 0.1, 20_000)
    table = K.Table.build(-0.15, 0.15, alpha_i=ALPHA_I, r1=R1, **GEOMETRY)
    exact = K.state(K.elbow_angle(f, r1=R1, alpha_i=ALPHA_I), r1=R1, **GEOMETRY)
    read = table.at(f)
    for name in ("alpha", "angle_rate", "piston_position", "motion_ratio", "rod_factor", "wheel_factor"):
        np.testing.assert_allclose(getattr(read, name), getattr(exact, name), rtol=1e-10, err_msg=name)
    assert table.covers(f) and not table.covers(np.array([0.0, 0.2]))
