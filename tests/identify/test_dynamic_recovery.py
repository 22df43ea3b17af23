"""Recovery where the family matches: a textbook Bouc-Wen model integrated by scipy, fitted by the casadi path.

The files are a press's CSV export (read through the column mapping, an LVDT's offset taken off
by the conditioning, the current from its column); the truth is typed in
(``tests/fixtures/dynamic_benches.py``) in the textbook parametrisation (A = 1.6, alpha, beta,
gamma), which the tool's normalised one (A = 1) must give back within 1 %. Then free-run
prediction of runs the fit was not given: another amplitude and frequency, and a current between
the fitted ones through a law.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.conditioning import ConditioningSettings, condition_records
from isu_bench.identify.io.records import load_records
from isu_bench.identify.models.bouc_wen import BoucWenEstimator
from isu_bench.identify.models.dynamic import DynamicPredictor

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dynamic_benches as db  # noqa: E402

NOISE_N = 0.5
SLACK = 1.5  # the floor is the force's noise alone; the speed comes from a noisy stroke, differentiated


def conditioned(paths):
    records = load_records(paths, unit=None, mapping=db.column_mapping())
    return condition_records(records, ConditioningSettings(), smoothing_speed=0.005)[0]


@pytest.fixture(scope="module")
def bouc_wen_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("bouc_wen")
    train = [db.bouc_wen_file(root, frequency_hz=1.0, amplitude_mm=10.0, seed=1, noise_n=NOISE_N),
             db.bouc_wen_file(root, frequency_hz=3.0, amplitude_mm=5.0, seed=2, noise_n=NOISE_N)]
    held = [db.bouc_wen_file(root / "held", frequency_hz=2.0, amplitude_mm=7.0, seed=3, noise_n=NOISE_N)]
    return conditioned(train), conditioned(held)


@pytest.fixture(scope="module")
def bouc_wen_fit(bouc_wen_runs):
    train, held = bouc_wen_runs
    return BoucWenEstimator(backbone="linear").fit(train, validate=held)


def test_the_textbook_bouc_wen_parameters_come_back_within_one_percent(bouc_wen_fit):
    fit = bouc_wen_fit
    assert fit.solution.report.converged
    got = {s.symbol: x for s, x in zip(fit.setup.specs, fit.solution.x)}
    for symbol, truth in db.BOUC_WEN_TRUTH.items():
        assert got[symbol] == pytest.approx(truth, rel=0.01), symbol
    # the classical parameters at A = 1: z -> A z maps (A, alpha, beta, gamma) to (1, alpha A, beta A^(n-1), ...)
    bw, A = db.BOUC_WEN, db.BOUC_WEN.A
    derived = fit.to_dict()["derived"][0]
    assert derived["A"] == 1.0
    assert derived["alpha"] == pytest.approx(bw.alpha * A, rel=0.01)
    beta, gamma = bw.beta * A ** (bw.n - 1), bw.gamma * A ** (bw.n - 1)
    assert derived["beta"] / (derived["beta"] + derived["gamma"]) == pytest.approx(beta / (beta + gamma), rel=0.01)
    # beta and gamma alone carry x_y^n (a 0.5 % error in n moves them by 4 %): their sum through z_max = x_y
    assert (1.0 / (derived["beta"] + derived["gamma"])) ** (1.0 / derived["n"]) == pytest.approx(
        (1.0 / (beta + gamma)) ** (1.0 / bw.n), rel=0.01)


def test_the_record_says_what_is_fixed_and_why(bouc_wen_fit):
    record = bouc_wen_fit.to_dict()
    fixed = " ".join(record["fixed"])
    assert "A = 1" in fixed and "trade off exactly" in fixed and "F_c" in fixed
    assert record["units"].startswith("SI") and record["model"] == "bouc-wen"


def test_a_held_out_run_is_predicted_free_run_to_the_noise(bouc_wen_runs, bouc_wen_fit):
    _, held = bouc_wen_runs
    score = bouc_wen_fit.validation["pooled"]
    floor = 100.0 * NOISE_N / float(np.std(held[0].data["force"]))  # what white noise alone leaves
    assert score["nrmse_pct"] <= SLACK * floor and score["r2"] > 0.9999
    # from the record alone, through JSON, as `isu identify predict` will
    record = json.loads(json.dumps(bouc_wen_fit.to_dict()))
    prediction = DynamicPredictor.from_dict(record).predict(held)
    series = prediction["series"][0]
    assert series["force_model_n"].shape == series["force_measured_n"].shape == series["time_s"].shape
    assert prediction["runs"][0]["nrmse_pct"] <= SLACK * floor


@pytest.fixture(scope="module")
def current_runs(tmp_path_factory):
    """F_y a straight line of the current (200 + 300 I N); the rest the same at every current."""
    root = tmp_path_factory.mktemp("bouc_wen_currents")

    def at(current, folder, seed):
        model = db.BoucWen.from_normalised(F_y=200.0 + 300.0 * current, x_y=0.8e-3, n=1.6, b=0.3, c0=1800.0,
                                           k=2500.0, F_0=60.0)
        return db.bouc_wen_file(root / folder, frequency_hz=2.0, amplitude_mm=8.0, seed=seed, noise_n=NOISE_N,
                                model=model, current_a=current, rate_hz=400.0, steady_cycles=3)

    train = [at(i, "fit", k) for k, i in enumerate((0.0, 0.5, 1.0))]
    return conditioned(train), conditioned([at(0.25, "held", 9)])


def test_a_law_of_the_current_predicts_a_current_it_was_not_given(current_runs):
    train, held = current_runs
    laws = {s: "shared" for s in ("C_c", "C_r", "x_y", "n", "b", "k", "F_0")} | {"F_y": "linear"}
    fit = BoucWenEstimator(backbone="linear", laws=laws).fit(train, validate=held)
    nodes = {s.name: x for s, x in zip(fit.setup.specs, fit.solution.x) if s.symbol == "F_y"}
    assert nodes["F_y[0 A]"] == pytest.approx(200.0, rel=0.01) and nodes["F_y[1 A]"] == pytest.approx(500.0, rel=0.01)
    floor = 100.0 * NOISE_N / float(np.std(held[0].data["force"]))
    assert fit.validation["pooled"]["nrmse_pct"] <= SLACK * floor


def test_an_independent_parameter_refuses_a_current_it_was_not_fitted_at(current_runs):
    train, held = current_runs
    fit = BoucWenEstimator(backbone="linear", max_iterations=3).fit(train)
    with pytest.raises(IdentifiabilityError, match="0.25 A"):
        fit.predict(held)
