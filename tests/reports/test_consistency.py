"""The report's paper-consistency section re-derives docs/paper-notes.md's facts from the printed tables."""

import re

import pytest

from isu_bench.reports.consistency import findings


def by_title(start):
    return next(f for f in findings() if f.title.startswith(start))


def numbers(text):
    return [float(x) for x in re.findall(r"-?\d+\.\d+", text)]


def test_table3_printed_column_is_q_over_dp():
    f = by_title("Table 3: the printed c_v column is Q/dp")
    assert f.agrees is True
    assert set(numbers(f.computed)[:7]) == {420.0}


def test_table3_eq38_coefficient_and_rounding():
    assert by_title("Table 3: Eq. (38)'s coefficient").agrees is False
    assert "3.175e-07" in by_title("Table 3: Eq. (38)'s coefficient").computed
    assert numbers(by_title("Table 3: rounding of the 0.1 mm").computed) == [0.0076]
    assert numbers(by_title("Table 3: rounding of the 0.5 mm").computed) == [0.0564]


def test_table9_adjustment_range_and_attenuation_as_notes_md():
    f = by_title("Table 9: adjustment range")
    assert numbers(f.computed) == pytest.approx([38.86, 28.93, 34.15, 27.45])
    assert f.agrees is True
    a = by_title("Section 4.2: temperature attenuation")
    assert numbers(a.computed)[:5] == pytest.approx([22.64, 20.86, 23.46, 19.15, 19.51])
    assert a.agrees is True


def test_table9_gaps_and_table4_scales():
    gaps = by_title("Table 9 against the test conditions")
    assert "1.5 A" in gaps.computed and "110 C" in gaps.computed and gaps.agrees is False
    assert by_title("Table 4: the rows are printed with different scales").agrees is False
    assert "0.480 m/s" in by_title("Damping test: peak stroke velocity").computed
