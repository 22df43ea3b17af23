"""Calibration regressions: the committed units are the calibration's output and reproduce what they were fitted to.

Both units are fitted to Table 9 by the card read-off, so their in-sample deviation checks the
calibration, not the twin: what the twin predicts out of sample is in test_validation.py. The
tests marked ``calibration_regression`` compare the committed files with calibrate()'s output;
the valve's table and the current map are also checked against Table 3's printed flows and the
paper's statement that current closes the valve, numbers calibrate() did not produce.
"""

import numpy as np
import pytest

from isu_bench.rig.calibrate import PHYSICAL_UNIT, calibrate, differences
from isu_bench.rig.unit import DEFAULT_UNIT, load_unit

# Table 3 of Yang et al. (2016) as printed: valve opening [mm] and flow [l/min] at 7 MPa
TABLE3_OPENING_MM = (0.0, 0.1, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0)
TABLE3_FLOW_L_MIN = (0.0, 3.2, 23.7, 50.4, 71.4, 79.8, 88.2, 92.4, 96.6, 100.8)


@pytest.mark.slow
@pytest.mark.calibration_regression
def test_calibration_regression_yang2016_is_the_output_of_isu_rig_calibrate_and_within_1_78_percent():
    result, text = calibrate()
    assert differences(DEFAULT_UNIT.read_text(), text) == []
    # measured 1.765 %; no model with one current map shared by all rows does better than 1.46 % (docs/twin-validation.md)
    assert result.in_sample <= 0.0178


@pytest.mark.calibration_regression
def test_calibration_regression_yang2016_physical_is_the_output_of_isu_rig_calibrate_and_within_5_percent():
    result, text = calibrate(law="physical")
    assert differences(PHYSICAL_UNIT.read_text(), text) == []
    assert result.in_sample <= 0.050  # measured 4.92 %


def test_differences_sees_a_changed_table_value():
    text = DEFAULT_UNIT.read_text()
    # a comment and blank lines change the text, not a value: no difference
    changed = text.replace("[damper.coefficients]", "# checked by hand\n\n[damper.coefficients]", 1)
    assert changed != text and differences(text, changed) == []
    line = next(l for l in text.splitlines() if l.startswith("c_h = "))
    first = line.split("[")[1].split(",")[0]
    bumped = text.replace(line, line.replace(first, repr(float(first) * 1.001), 1))
    assert any("c_h" in d for d in differences(text, bumped))


@pytest.mark.parametrize("name", ["yang2016", "yang2016-physical"])
def test_the_committed_valve_table_is_table3s_printed_flows_under_the_square_root_law(name):
    """Eq. (38): c_v = Q / sqrt(dp) at dp = 7 MPa; 1 mm: 50.4 l/min = 8.4e-4 m^3/s, c_v = 3.175e-7 m^3/(s Pa^0.5)."""
    valve = load_unit(name).valve
    assert np.allclose(valve.flow_table.opening, np.array(TABLE3_OPENING_MM) * 1e-3, rtol=1e-12, atol=0)
    by_hand = np.array(TABLE3_FLOW_L_MIN) / 60e3 / np.sqrt(7e6)
    assert np.allclose(valve.flow_table.c_v, by_hand, rtol=1e-9, atol=0)
    assert valve.flow_table.c_v[3] == pytest.approx(3.175e-7, rel=2e-4)
    # the damping force rises with the current (Table 9), so the current closes the valve: openings fall
    map_ = valve.current_map
    assert map_.current[0] == 0.0 and np.all(np.diff(map_.opening) < 0) and map_.opening[-1] > 0
