"""The dynamic models from the command line: --model auto, --law, --validate, the current's sources, predict, the report.

Bench files of model families the tool does not fit exactly (``tests/fixtures/dynamic_benches.py``,
integrated by scipy), written as the benches export them and read through ``--column`` and
``--flip``. The Done-when goals at full size are measured in ``benchmarks/bench_dynamic.py``;
here small versions of them (marked slow) and the commands' contracts (lean).
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from isu_bench.identify.io.fitfile import read_fit

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dynamic_benches as db  # noqa: E402
import dyno  # noqa: E402

PRESS = db.PRESS_COLUMNS
PRESS_NO_CURRENT = PRESS[:6]  # the export without its current column


def flips(root: Path) -> tuple:
    return ("--flip", "stroke", "--flip", f"force={root / 'b'}")


def run(cli, capsys, *argv):
    try:
        code = cli(*argv)
    except SystemExit as exc:  # the parser's refusals
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def fit(cli, capsys, out: Path, *argv) -> dict:
    code, _, err = run(cli, capsys, "identify", "fit", *argv, "--out", out, "--quiet")
    assert code == 0, err
    return read_fit(out)


def independent_scores(measured, model) -> dict:
    """R^2, NRMSE (RMSE / std F), RMSE and RMSE / max|F| computed here, apart from the tool's."""
    r = measured - model
    rmse = float(np.sqrt(np.mean(r ** 2)))
    return {"r2": 1 - float(np.sum(r ** 2)) / float(np.sum((measured - measured.mean()) ** 2)),
            "nrmse_pct": 100 * rmse / float(np.std(measured)), "rmse_n": rmse,
            "rmse_over_max_pct": 100 * rmse / float(np.max(np.abs(measured)))}


# --- a lagged dyno damper: --model lag, --validate, predict, the report ------------------------------
@pytest.fixture(scope="module")
def lag_bench(tmp_path_factory):
    root = tmp_path_factory.mktemp("lag_cli")
    files = db.lag_dyno_campaign(root, frequencies=(1.0, 2.0, 3.5), steady_cycles=4)
    return root, files


@pytest.fixture(scope="module")
def lag_fit(lag_bench, tmp_path_factory):
    from isu_bench.cli import main

    root, files = lag_bench
    held = files[1].path  # 2 Hz, folder b
    out = root / "fit.json"
    assert main([str(a) for a in ("identify", "fit", *(f.path for f in files), *dyno.COLUMNS, *flips(root),
                                  "--model", "lag", "--validate", held, "--out", out, "--quiet")]) == 0
    return out, held


def test_a_held_out_run_is_scored_free_run_in_fit_json_and_predict_writes_the_same(lag_bench, lag_fit, cli, capsys,
                                                                                  tmp_path):
    root, files = lag_bench
    out, held = lag_fit
    record = read_fit(out)
    damper = record["damper"]
    assert damper["layout"] == "dynamic" and damper["model"] == "lag"
    assert held.name not in damper["groups"][0]["runs"] and len(damper["groups"][0]["runs"]) == 2
    (row,) = damper["validation"]["runs"]
    assert row["file"] == held.name and row["nrmse_pct"] < 4.0
    code, _, err = run(cli, capsys, "identify", "predict", out, held, files[2].path, *dyno.COLUMNS, *flips(root),
                       "--out", tmp_path / "pred")
    assert code == 0, err
    with open(tmp_path / "pred" / "predict.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["file", "setting", "current_A", "samples", "r2", "nrmse_pct", "rmse_n", "rmse_over_max_pct"]
    assert [r["file"] for r in rows] == [held.name, files[2].path.name, "pooled"]
    assert float(rows[0]["nrmse_pct"]) == pytest.approx(row["nrmse_pct"], rel=1e-6)  # the fit's held-out score
    series = [pd.read_csv(tmp_path / "pred" / f"{Path(r['file']).stem}.csv") for r in rows[:2]]
    for r, s in zip(rows, series):
        assert list(s.columns) == ["time_s", "force_measured_n", "force_model_n"] and int(r["samples"]) == len(s)
        mine = independent_scores(s["force_measured_n"].to_numpy(), s["force_model_n"].to_numpy())
        for key, value in mine.items():
            assert float(r[key]) == pytest.approx(value, rel=1e-6), key
    pooled = independent_scores(np.concatenate([s["force_measured_n"] for s in series]),
                                np.concatenate([s["force_model_n"] for s in series]))
    assert int(rows[2]["samples"]) == sum(len(s) for s in series)
    for key, value in pooled.items():
        assert float(rows[2][key]) == pytest.approx(value, rel=1e-6), key


def test_the_report_of_a_dynamic_fit_draws_its_loops_and_the_held_out_scores(lag_fit, cli, capsys, tmp_path):
    out, held = lag_fit
    code, _, err = run(cli, capsys, "report", out, "--out", tmp_path / "report", "--quiet")
    assert code == 0, err
    html = (tmp_path / "report" / "index.html").read_text()
    md = (tmp_path / "report" / "report.md").read_text()
    for name in ("loops_stroke", "loops_velocity", "backbones", "residuals"):
        assert (tmp_path / "report" / "figures" / f"{name}.png").is_file(), name
    assert 'id="held-out-table"' in html and held.name in html
    assert "## Held-out runs, predicted free-run" in md and "How to read them" in md


def test_predict_refuses_a_static_fit_and_a_fit_refuses_what_it_cannot_use(lag_bench, lag_fit, cli, capsys, tmp_path):
    root, files = lag_bench
    out, _ = lag_fit
    static = tmp_path / "static.json"
    fit(cli, capsys, static, files[0].path, *dyno.COLUMNS, "--flip", "stroke", "--model", "piecewise")
    code, _, err = run(cli, capsys, "identify", "predict", static, files[0].path, *dyno.COLUMNS, "--flip", "stroke",
                       "--out", tmp_path / "p")
    assert code == 2 and "piecewise" in err and err.count("\n") == 1
    code, _, err = run(cli, capsys, "identify", "fit", files[0].path, *dyno.COLUMNS, "--flip", "stroke", "--model", "lag",
                       "--law", "F_y=linear", "--out", tmp_path / "f.json")
    assert code == 2 and "F_y" in err and "tau" in err
    code, _, err = run(cli, capsys, "identify", "fit", files[0].path, *dyno.COLUMNS, "--flip", "stroke", "--law", "tau=linear",
                       "--out", tmp_path / "f.json")
    assert code == 2 and "--model auto" in err
    code, _, err = run(cli, capsys, "identify", "fit", files[0].path, *dyno.COLUMNS, "--flip", "stroke", "--model", "lag",
                       "--validate", files[1].path, "--out", tmp_path / "f.json")
    assert code == 2 and files[1].path.name in err
    code, _, err = run(cli, capsys, "identify", "fit", files[0].path, "--law", "tau", "--out", tmp_path / "f.json")
    assert code == 2 and "SYMBOL=LAW" in err
    assert not (tmp_path / "f.json").exists()


def test_without_model_another_damper_gets_the_static_comparison_and_a_note_naming_auto(lag_bench, cli, capsys,
                                                                                         tmp_path):
    root, files = lag_bench
    record = fit(cli, capsys, tmp_path / "default.json", *(f.path for f in files), *dyno.COLUMNS, *flips(root))
    assert {m["name"] for m in record["models"]} == {"piecewise", "digressive"}
    assert record["damper"]["layout"] == "generic"
    assert any("holds a loop" in n and "--model auto" in n for n in record["notes"])


# --- the current: a column, --current-a per file, a manifest's current-a; --law and predict -------------
@pytest.fixture(scope="module")
def press(tmp_path_factory):
    root = tmp_path_factory.mktemp("press")
    paths = db.mr_campaign(root / "with", rate_hz=200.0, steady_cycles=2, conditions=((1.0, 10.0), (0.5, 12.0)),
                           currents=(0.0, 0.5, 1.0), seed=5)
    bare = root / "bare"
    bare.mkdir()
    for p in paths:
        pd.read_csv(p).drop(columns=["Current (A)"]).to_csv(bare / p.name, index=False)
    return root, paths, [bare / p.name for p in paths]


def _current(path: Path) -> float:
    return float(path.stem.rsplit("_", 1)[1].rstrip("A"))


def test_a_runs_current_comes_from_its_column_a_flag_per_file_or_a_manifest(press, cli, capsys, tmp_path):
    root, with_column, bare = press
    train = [p for p in with_column if _current(p) != 0.5]
    train_bare = [p for p in bare if _current(p) != 0.5]
    by_column = fit(cli, capsys, tmp_path / "a.json", *train, *PRESS, "--model", "lag")
    flags = [a for p in train_bare for a in ("--current-a", f"{_current(p):g}")]
    by_flag = fit(cli, capsys, tmp_path / "b.json", *train_bare, *PRESS_NO_CURRENT, *flags, "--model", "lag")
    manifest = root / "bare" / "manifest.csv"
    manifest.write_text("file,current-a\n" + "".join(f"{p.name},{_current(p):g}\n" for p in train_bare))
    by_manifest = fit(cli, capsys, tmp_path / "c.json", "--manifest", manifest, *PRESS_NO_CURRENT, "--model", "lag")
    for record in (by_column, by_flag, by_manifest):
        (group,) = record["damper"]["groups"]
        assert group["currents_A"] == [0.0, 1.0]
        assert {"tau[0 A]", "tau[1 A]"} <= set(record["parameters"])
    tau = [by_flag["parameters"][f"tau[{c} A]"]["value"] for c in (0, 1)]
    assert [by_manifest["parameters"][f"tau[{c} A]"]["value"] for c in (0, 1)] == pytest.approx(tau, rel=1e-9)
    # an independent parameter predicts no other current; a law does
    held = [p for p in with_column if _current(p) == 0.5]
    code, _, err = run(cli, capsys, "identify", "predict", tmp_path / "a.json", *held, *PRESS, "--out", tmp_path / "p")
    assert code == 2 and "0.5 A" in err
    laws = [a for s in ("C_LS_c", "C_HS_c", "v_knee_c", "C_LS_r", "C_HS_r", "v_knee_r", "k", "F_c")
            for a in ("--law", f"{s}=interpolate")]
    linear = fit(cli, capsys, tmp_path / "e.json", *train, *PRESS, "--model", "lag", *laws, "--law", "tau=linear",
                 "--law", "F_0=shared")
    assert linear["damper"]["groups"][0]["laws"]["tau"]["law"] == "linear"
    assert "F_0[0 A]" in linear["parameters"] and "F_0[1 A]" not in linear["parameters"]  # shared: one node
    code, _, err = run(cli, capsys, "identify", "predict", tmp_path / "e.json", *held, *PRESS, "--out", tmp_path / "p")
    assert code == 0, err
    with open(tmp_path / "p" / "predict.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["current_A"]) for r in rows[:-1]] == [0.5, 0.5] and rows[-1]["file"] == "pooled"


def test_a_manifests_validate_column_holds_runs_out(press, cli, capsys, tmp_path):
    root, _, bare = press
    chosen = bare[:4]
    manifest = root / "bare" / "validate.csv"
    manifest.write_text("file,current-a,validate\n" + "".join(
        f"{p.name},{_current(p):g},{'yes' if k == 3 else 'no'}\n" for k, p in enumerate(chosen)))
    record = fit(cli, capsys, tmp_path / "v.json", "--manifest", manifest, *PRESS_NO_CURRENT, "--model", "lag",
                 "--law", "tau=shared")
    assert [r["file"] for r in record["damper"]["validation"]["runs"]] == [chosen[3].name]
    manifest.write_text("file,validate\n" + f"{chosen[0].name},perhaps\n")
    code, _, err = run(cli, capsys, "identify", "fit", "--manifest", manifest, *PRESS_NO_CURRENT, "--current-a", "0",
                       "--model", "lag", "--out", tmp_path / "w.json")
    assert code == 2 and "perhaps" in err and "validate.csv" in err


# --- the Done-when goals, small ------------------------------------------------------------------------
@pytest.mark.slow
def test_auto_keeps_a_dynamic_model_on_a_lagged_dyno_with_its_backbone_on_the_table(cli, capsys, tmp_path):
    from isu_bench.identify.models.dynamic import backbone_force

    root = tmp_path / "bench"
    files = db.lag_dyno_campaign(root, steady_cycles=5)  # 0.5 to 3.5 Hz: the table's low speeds covered
    record = fit(cli, capsys, tmp_path / "auto.json", *(f.path for f in files), *dyno.COLUMNS, *flips(root),
                 "--model", "auto")
    models = {m["name"]: m for m in record["models"]}
    assert {"piecewise", "digressive", "lag", "maxwell", "bouc-wen", "spencer"} <= set(models)
    kept = record["damper"]["model"]
    assert models[kept]["chosen"] and kept in ("lag", "maxwell")
    static = min((models[n] for n in ("piecewise", "digressive")), key=lambda m: m["bic"])
    assert models[kept]["r2"] >= 0.998 > static["r2"]
    assert models[kept]["nrmse_pct"] <= static["nrmse_pct"] - 1.0
    assert any("kept the dynamic" in n for n in record["notes"])
    (group,) = record["damper"]["groups"]
    p = {record["parameters"][n]["symbol"]: record["parameters"][n]["value"] for n in record["damper"]["order"]}
    top = min(files[-1].peak_velocity.values())  # the fastest file's, in its slower direction
    v = dyno.TABLE_V[(np.abs(dyno.TABLE_V) >= 0.04) & (np.abs(dyno.TABLE_V) <= top)]
    assert v.size >= 6
    curve = backbone_force("piecewise", v, p) + p["F_c"] * np.tanh(v / record["damper"]["smoothing_speed_m_s"])
    assert np.max(np.abs(curve / db.lag_truth_curve(v) - 1)) <= 0.03


@pytest.mark.slow
def test_auto_keeps_a_dynamic_model_on_a_stiff_valvings_single_1_hz_file(cli, capsys, tmp_path):
    file = db.compressibility_file(tmp_path / "stiff", seed=4, steady_cycles=6)
    record = fit(cli, capsys, tmp_path / "fit.json", file.path, *dyno.COLUMNS, "--flip", "stroke", "--model", "auto")
    models = {m["name"]: m for m in record["models"] if not m["failed"]}
    static = min((models[n] for n in ("piecewise", "digressive")), key=lambda m: m["bic"])
    kept = models[record["damper"]["model"]]
    assert static["nrmse_pct"] > 10.0 and kept["name"] in ("lag", "maxwell", "bouc-wen", "spencer")
    assert kept["nrmse_pct"] <= 3.0


@pytest.mark.slow
def test_an_mr_campaign_is_fitted_and_predicts_a_held_out_condition_and_current(cli, capsys, tmp_path):
    paths = db.mr_campaign(tmp_path / "mr", rate_hz=400.0, steady_cycles=2,
                           conditions=((2.0, 5.0), (1.0, 10.0), (0.5, 12.0)), currents=(0.0, 0.25, 0.5, 1.0), seed=3)
    held_condition = [p for p in paths if "_0.5Hz_" in p.name and "_0.25A" not in p.name]
    held_current = [p for p in paths if "_0.25A" in p.name and "_0.5Hz_" not in p.name]
    train = [p for p in paths if p not in held_current and "_0.25A" not in p.name]
    laws = [a for s in ("F_y", "x_y", "n", "b", "c0", "c1", "k0", "k", "F_0") for a in ("--law", f"{s}=interpolate")]
    record = fit(cli, capsys, tmp_path / "fit.json", *train, *PRESS, "--model", "spencer", *laws,
                 *(a for p in held_condition for a in ("--validate", p)))
    pooled = record["damper"]["scores"]["pooled"]
    assert pooled["r2"] >= 0.99 and pooled["nrmse_pct"] <= 9.0
    assert record["damper"]["validation"]["pooled"]["nrmse_pct"] <= 13.0
    assert sorted(r["file"] for r in record["damper"]["validation"]["runs"]) == sorted(p.name for p in held_condition)
    code, _, err = run(cli, capsys, "identify", "predict", tmp_path / "fit.json", *held_current, *PRESS,
                       "--out", tmp_path / "pred")
    assert code == 0, err
    with open(tmp_path / "pred" / "predict.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert rows[-1]["file"] == "pooled" and float(rows[-1]["nrmse_pct"]) <= 13.0
    assert json.loads(json.dumps(record["damper"]["fixed"]))  # what is fixed, and why, in the record
