"""What the dynamic models are for, measured on bench files of families the tool does not fit exactly.

Small versions of the measured goals (``benchmarks/bench_dynamic.py`` measures the full ones, on
several seeds): a dyno's damper behind a 4 ms force lag with Dahl friction (the lag model's R^2
and its backbone against the true curve), a stiff passive valving behind a compressible column at
1 Hz (the Maxwell model's NRMSE where the static curve leaves over 10 %), and an MR damper from
Spencer's model with saturating current laws (pooled fit, a held-out amplitude and frequency, a
held-out current). Files are written as the benches export them and read through the reader's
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
from isu_bench.identify.models.maxwell import MaxwellEstimator
from isu_bench.identify.models.spencer import SpencerEstimator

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


@pytest.mark.slow
def test_a_stiff_valving_behind_a_compressible_column_is_fitted_to_3_percent_nrmse(tmp_path):
    file = db.compressibility_file(tmp_path, seed=4)
    records = read([file.path], DYNO_MAPPING, (Flip("stroke"),))
    fit = MaxwellEstimator().fit(records)
    assert fit.setup.static[0]["nrmse_pct"] > 10.0
    assert fit.solution.report.converged and fit.scores["pooled"]["nrmse_pct"] <= 3.0


@pytest.mark.slow
def test_an_mr_damper_is_fitted_and_predicts_a_held_out_condition_and_current(tmp_path):
    conditions = ((2.0, 5.0), (1.0, 10.0), (0.5, 12.0))
    paths = db.mr_campaign(tmp_path, rate_hz=500.0, steady_cycles=2, conditions=conditions,
                           currents=(0.0, 0.25, 0.5, 1.0), seed=3)
    held_condition = [p for p in paths if "_0.5Hz_" in p.name and "_0.25A" not in p.name]
    held_current = [p for p in paths if "_0.25A" in p.name and "_0.5Hz_" not in p.name]
    train = [p for p in paths if p not in held_condition and p not in held_current and "_0.25A" not in p.name]
    mapping = db.column_mapping()
    fit = SpencerEstimator(laws={s: "interpolate" for s in ("F_y", "x_y", "n", "b", "c0", "c1", "k0", "k", "F_0")}
                           ).fit(read(train, mapping))
    pooled = fit.scores["pooled"]
    assert pooled["r2"] >= 0.99 and pooled["nrmse_pct"] <= 9.0
    assert fit.predict(read(held_condition, mapping))["pooled"]["nrmse_pct"] <= 13.0
    assert fit.predict(read(held_current, mapping))["pooled"]["nrmse_pct"] <= 13.0
