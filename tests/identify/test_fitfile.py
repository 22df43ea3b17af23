"""fit.json: schema, parameter records, statistics, residuals, provenance."""

import hashlib
import json
from pathlib import Path

import numpy as np

from isu_bench.identify.io.fitfile import SCHEMA_VERSION


def test_every_parameter_is_a_full_record(bench_fit):
    assert bench_fit["schema"] == "isu-bench-fit" and bench_fit["schema_version"] == SCHEMA_VERSION
    params = bench_fit["parameters"]
    assert len(params) == 12 + 2 + 1 + 6 + 10 + 40  # damper, friction (F_c, mu_p), offset, c_v per current, valve per opening and per T
    for name, p in params.items():
        assert {"value", "stderr", "ci95", "unit", "at_bound"} <= set(p), name
        if p["stderr"] is not None:
            lo, hi = p["ci95"]
            assert lo < p["value"] < hi and abs((hi - lo) / 2 - 1.96 * p["stderr"]) < 1e-3 * p["stderr"]
        else:
            assert p["ci95"] is None and p["note"]
    assert params["c_w[30C]"]["unit"] == "m^3/(s Pa)" and params["K_w[30C]"]["unit"] == "m^2"
    assert params["c_v[0.50A]"]["vary"] is False and "valve runs" in params["c_v[0.50A]"]["source"]


def test_statistics_correlation_and_residuals_are_kept(bench_fit):
    d = bench_fit["damper"]
    st = d["statistics"]
    assert {"rmse", "nrmse_pct", "fit_pct", "r2", "aic", "bic", "observations"} <= set(st)
    assert st["observations"] == sum(r["samples_used"] for r in d["runs"])
    # the residual RMSE is the bench's force noise (20 N), its quantisation and what the drift leaves
    assert st["unit"] == "N" and 19 < st["rmse"] < 30
    rho = np.array(d["correlation"]["matrix"], dtype=float)
    np.testing.assert_allclose(np.diag(rho), 1.0, atol=1e-9)
    np.testing.assert_allclose(rho, rho.T, atol=1e-9)
    assert len(d["residuals"]["runs"]) == 24
    assert all(len(r["residual_N"]) <= 400 for r in d["residuals"]["runs"])
    assert len(d["cards"]) == 24 and len(d["curves"]) == 24
    assert d["autocorrelation"]["acf"][0] == 1.0
    sym = d["symmetry"]["per_temperature"]
    assert all(row["even_rms_N"] < 10 for row in sym)  # the unit's spring is the twin's: nothing even is left


def test_provenance_names_inputs_with_their_hashes(bench_fit, bench_runs):
    prov = bench_fit["provenance"]
    assert isinstance(prov["command"], str)
    assert prov["packages"]["casadi"] and prov["packages"]["numpy"]
    assert len(prov["inputs"]) == 28
    for item in prov["inputs"]:
        assert item["sha256"] == hashlib.sha256(Path(item["path"]).read_bytes()).hexdigest()
    assert bench_fit["method"]["damper"]["scale"].startswith("c_v per control current from c_v against opening fitted to 4 valve run")
    json.dumps(bench_fit, allow_nan=False)  # strict JSON, no NaN


def test_every_fit_json_validates_against_its_shipped_schema(bench_fit, ideal_fit):
    import jsonschema

    from isu_bench.rig.layout import load_schema

    validator = jsonschema.Draft202012Validator(load_schema("fit"))
    for fit in (bench_fit, ideal_fit):
        errors = [f"{list(e.path)}: {e.message}" for e in validator.iter_errors(fit)]
        assert errors == []
    broken = dict(bench_fit, unit=dict(bench_fit["unit"], file="/home/someone/unit.toml"))
    assert not validator.is_valid(broken)  # never a machine's absolute path
    assert not validator.is_valid(dict(bench_fit, schema_version=1))
