"""The spellings converted without pint (rig/quantities.py's table) convert as pint converts them."""

import pytest

from isu_bench.rig import quantities
from isu_bench.rig.quantities import _SI_TABLE


@pytest.mark.parametrize("spelling, dimension", sorted(_SI_TABLE))
def test_the_tables_map_is_pints(spelling, dimension):
    q = quantities.registry().Quantity
    units, si = quantities.registry().parse_units(spelling), quantities.registry().parse_units(quantities.DIMENSIONS[dimension])
    assert units.dimensionality == si.dimensionality
    zero = float(q(0.0, units).to(si).magnitude)
    factor = (float(q(100.0, units).to(si).magnitude) - zero) / 100.0
    got = quantities.conversion(spelling, dimension)
    assert got.factor == pytest.approx(factor, rel=1e-14)
    assert got.offset == pytest.approx(zero, rel=1e-14, abs=1e-12)
    assert got.to_si(2.5) == pytest.approx(float(q(2.5, units).to(si).magnitude), rel=1e-13)
