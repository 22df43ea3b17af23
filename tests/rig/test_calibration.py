"""Calibration regressions: the committed units are the calibration's output and reproduce what they were fitted to.

Both units are fitted to Table 9 by the card read-off, so their in-sample deviation checks the
calibration, not the twin: what the twin predicts out of sample is in test_validation.py.
"""

import pytest

from isu_bench.rig.calibrate import PHYSICAL_UNIT, calibrate, differences
from isu_bench.rig.unit import DEFAULT_UNIT


@pytest.mark.slow
def test_calibration_regression_yang2016_is_the_output_of_isu_rig_calibrate_and_within_1_78_percent():
    result, text = calibrate()
    assert differences(DEFAULT_UNIT.read_text(), text) == []
    # measured 1.765 %; no model with one current map shared by all rows does better than 1.46 % (docs/twin-validation.md)
    assert result.in_sample <= 0.0178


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
