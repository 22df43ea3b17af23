"""What the dynamic models are for, measured on bench files of families the tool does not fit exactly.

Small versions of the measured goals (``benchmarks/bench_dynamic.py`` measures the full ones, on
several seeds): a dyno's damper behind a 4 ms force lag with Dahl friction (the lag model's R^2,
its tau and its backbone against the true curve). The stiff valving and the MR campaign are
checked from the command line (``test_dynamic_cli.py``). Files are written as the benches export them and read through the reader's
column mapping and conditioning (signs flipped, the ramp-up dropped, the stroke zeroed).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from isu_bench.identify.io.columns import ColumnMapping
from isu_bench.identify.io.conditioning import ConditioningSettings, Flip, condition_records
from isu_bench.identify.io.records import load_records
from isu_bench.identify.models.dynamic import backbone_force
from isu_bench.identify.models.lag import LagEstimator

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dynamic_benches as db  # noqa: E402
import dyno  # noqa: E402

DYNO_MAPPING = ColumnMapping.parse([dyno.COLUMNS[i + 1] for i in range(0, len(dyno.COLUMNS), 2)])


def read(paths, mapping, flips=()):
    records = load_records(paths, unit=None, mapping=mapping)
    return condition_records(records, ConditioningSettings(flips=tuple(flips)), smoothing_speed=0.005)[0]


@pytest.fixture(scope="module")
def lag_dyno(tmp_path_factory):
    root = tmp_path_factory.mktemp("lag_dyno")
    files = db.lag_dyno_campaign(root, steady_cycles=6)
    return files, read([f.path for f in files], DYNO_MAPPING, (Flip("stroke"), Flip("force", root / "b")))


def test_a_lagged_dyno_damper_is_fitted_to_r2_0998_and_its_curve_within_3_percent(lag_dyno):
    files, records = lag_dyno
    fit = LagEstimator().fit(records)
    static = fit.setup.static[0]
    assert fit.scores["pooled"]["r2"] >= 0.998 > static["r2"]
    assert fit.solution.estimate(next(s.name for s in fit.setup.specs if s.symbol == "tau")).value == pytest.approx(
        db.LAG_S, rel=0.15)
    p = {s.symbol: x for s, x in zip(fit.setup.specs, fit.solution.x)}
    top = min(f.peak_velocity[d] for f in files[-1:] for d in ("compression", "rebound"))
    v = dyno.TABLE_V[(np.abs(dyno.TABLE_V) >= 0.04) & (np.abs(dyno.TABLE_V) <= top)]
    assert v.size >= 6
    model = backbone_force("piecewise", v, p) + p["F_c"] * np.tanh(v / 0.005)
    truth = db.lag_truth_curve(v)
    assert np.max(np.abs(model / truth - 1)) <= 0.03
