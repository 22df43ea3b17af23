"""The committed default unit is the calibration's output (reproducible, not hand-tuned)."""

import pytest

from rig.calibrate import calibrate, differences
from rig.unit import DEFAULT_UNIT


@pytest.mark.slow
def test_default_unit_is_the_output_of_isu_rig_calibrate():
    result, text = calibrate()
    assert differences(DEFAULT_UNIT.read_text(), text) == []
    # and what it reports is what the paper printed, within 2 % in every cell of Table 9
    assert abs(result.deviation).max() < 0.02


def test_differences_sees_a_changed_table_value():
    text = DEFAULT_UNIT.read_text()
    changed = text.replace("[damper.coefficients]", "[damper.coefficients]", 1)
    assert differences(text, changed) == []
    line = next(l for l in text.splitlines() if l.startswith("c_h = "))
    first = line.split("[")[1].split(",")[0]
    bumped = text.replace(line, line.replace(first, repr(float(first) * 1.001), 1))
    assert any("c_h" in d for d in differences(text, bumped))
