"""Seal friction with its load-dependent part, and where its heat goes."""

import re

import numpy as np
import pytest

from isu_bench.rig.model import Isu
from isu_bench.rig.physics import friction as Fr
from isu_bench.rig.physics import kinematics as K
from isu_bench.rig.programs import simulate
from isu_bench.rig.runspec import RunSpec
from isu_bench.rig.unit import DEFAULT_UNIT, load_unit


@pytest.fixture(scope="module")
def isu():
    return Isu(load_unit())


def test_load_friction_by_hand():
    # 0.06 * 1000 mm^2 * 8 MPa + 0.02 * |-20 kN| = 480 + 400 N
    assert Fr.load_friction(8e6, -20e3, seal_area=1e-3, pressure_coefficient=0.06, side_load_coefficient=0.02) == (
        pytest.approx(880.0))


def test_side_load_is_55_to_69_percent_of_the_axial_force_over_the_travel(isu):
    # Eq. (24) on this geometry: the rod meets the piston 29-35 degrees off the cylinder axis
    f = np.linspace(-0.1, 0.1, 41)
    ratio = isu.side_load(f, 8e6) / (8e6 * isu.piston_area)
    assert ratio.min() == pytest.approx(0.55, abs=0.01) and ratio.max() == pytest.approx(0.69, abs=0.01)
    assert np.all(np.diff(ratio) < 0)  # the rod straightens as the wheel rises


def test_friction_at_the_wheel_is_the_law_written_out(isu):
    fr = isu.unit.friction
    f = np.array([-0.08, 0.0, 0.05])
    v = np.array([0.3, -0.002, 0.01])
    p = np.array([7e6, 8e6, 9.5e6])
    # the side load from the rod's angle to the cylinder axis: F_s tan(phi), phi between DA and DE
    k = isu.unit.kinematics
    alpha = isu.elbow_angle(f)
    x_A, y_A = K.hinge_point(l_OA=k.l_OA, theta_A=k.theta_A)
    x_D, y_D = K.piston_point(alpha, l_E=k.l_E, theta_EO=k.theta_EO, l_OA=k.l_OA, theta_A=k.theta_A, l_AD=k.l_AD)
    x_E, y_E = K.cylinder_point(alpha, l_E=k.l_E, theta_EO=k.theta_EO)
    cos_phi = ((x_D - x_A) * (x_D - x_E) + (y_D - y_A) * (y_D - y_E)) / (np.hypot(x_D - x_A, y_D - y_A) * np.hypot(x_D - x_E, y_D - y_E))
    side = p * isu.piston_area * np.tan(np.arccos(cos_phi))
    expected = (fr.coulomb_force + isu.motion_ratio(f) * (fr.pressure_coefficient * fr.seal_area * p
                                                          + fr.side_load_coefficient * side)) * np.tanh(v / fr.smoothing_speed)
    assert isu.friction(v, f=f, pressure=p) == pytest.approx(expected, rel=1e-12)
    # at the damping test's mid-stroke (7.1 MPa, 8.0 MPa there) the three parts add to about 1 kN, 60 % of it load-dependent
    at_mid = float(isu.friction(1.0, f=0.0, pressure=8.0e6))
    assert at_mid == pytest.approx(974.0, rel=0.01)
    assert fr.coulomb_force / at_mid == pytest.approx(0.41, abs=0.01)


def test_friction_parts_are_what_a_fit_needs(isu):
    fr = isu.unit.friction
    f = np.linspace(-0.09, 0.09, 7)
    v = np.linspace(-0.4, 0.4, 7)
    p = np.linspace(6e6, 10e6, 7)
    parts = isu.friction_parts(v, f=f, pressure=p)
    total = sum(getattr(fr, name) * part for name, part in parts.items())
    assert total == pytest.approx(isu.friction(v, f=f, pressure=p), rel=1e-12)
    assert parts["coulomb_force"] == pytest.approx(np.tanh(v / fr.smoothing_speed))
    assert parts["pressure_coefficient"] == pytest.approx(isu.motion_ratio(f) * p * fr.seal_area * np.tanh(v / fr.smoothing_speed))


def test_a_unit_file_without_the_load_dependent_part_keeps_a_constant_coulomb_friction(tmp_path):
    text = DEFAULT_UNIT.read_text()
    for key in ("pressure_coefficient", "seal_area", "side_load_coefficient"):
        text = re.sub(rf"^{key} = .*\n", "", text, flags=re.M)
    path = tmp_path / "old.toml"
    path.write_text(text)
    isu = Isu(load_unit(path))
    v = np.array([-0.2, 0.001, 0.3])
    fr = isu.unit.friction
    for p in (5e6, 12e6):
        assert isu.friction(v, f=0.02, pressure=p) == pytest.approx(fr.coulomb_force * np.tanh(v / fr.smoothing_speed))


def test_the_seal_frictions_heat_stays_out_of_the_damper_oil(tmp_path):
    # two units that differ only in their seal friction (2 kN more preload): the damper's oil heats the same
    text = DEFAULT_UNIT.read_text()
    more = re.sub(r'^coulomb_force = \{ value = [0-9.]+,', "coulomb_force = { value = 2.4,", text, flags=re.M)
    assert more != text
    (tmp_path / "more.toml").write_text(more)
    spec = RunSpec("damping", 30.0, current_A=1.5, amplitude_mm=80.0, frequency_Hz=0.955, cycles=4)
    runs = [simulate(Isu(load_unit(path)), spec, noise=0.0) for path in (DEFAULT_UNIT, tmp_path / "more.toml")]
    T = [r.columns["temperature_C"] for r in runs]
    assert T[0][-1] > 30.05  # the damper's own power heats it
    np.testing.assert_array_equal(T[0], T[1])
    assert np.max(np.abs(runs[1].columns["force_kN"] - runs[0].columns["force_kN"])) == pytest.approx(2.0, rel=1e-3)
