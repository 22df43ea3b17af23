"""A batch's independent fits apart and joined, against one joint fit; the batch summary table of an archive."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from isu_bench.identify.core.least_squares import ParameterSpec, Segment, joined, least_squares
from isu_bench.identify.core.problem import Structure
from isu_bench.identify.io.fitfile import read_fit

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
import dyno  # noqa: E402
import exports  # noqa: E402


def _line(p, d, c):
    return d["y"] - (p["a"] + p["b"] * d["x"] + p["q"] * d["x"] ** 2)


LINE = Structure("line", ("a", "b", "q"), ("x", "y"), (), _line)


def test_groups_fitted_apart_and_joined_equal_one_joint_fit_of_all_groups():
    rng = np.random.default_rng(7)
    segments, truths = [], [(1.0, -2.0, 0.5), (30.0, 4.0, -1.5)]
    for g, (a, b, q) in enumerate(truths):
        for _ in range(2):  # two runs a group
            x = rng.uniform(-2, 2, 300)
            noise = np.convolve(rng.normal(scale=0.2 * (g + 1), size=304), np.ones(5) / 5, "valid")  # correlated
            segments.append(Segment(index=(3 * g, 3 * g + 1, 3 * g + 2), data={"x": x, "y": a + b * x + q * x**2 + noise}))
    specs = [ParameterSpec(f"{s}[{g}]", s, "1", 0.1, -100.0, 100.0, True, 1.0) for g in range(2) for s in "abq"]
    joint = least_squares(LINE, segments, specs, hac_lags=4)
    apart = [least_squares(LINE, [Segment((0, 1, 2), s.data) for s in segments[2 * g : 2 * g + 2]], specs[3 * g : 3 * g + 3],
                           hac_lags=4) for g in range(2)]
    whole = joined(apart)
    assert whole.names == joint.names and whole.n_observations == joint.n_observations == 1200
    np.testing.assert_allclose(whole.x, joint.x, rtol=1e-7)
    se = np.array([e.stderr for e in whole.estimates])
    np.testing.assert_allclose(se, [e.stderr for e in joint.estimates], rtol=2e-3)  # dof: n_g - k_g against N - K
    cov = whole.uncertainty.covariance
    assert np.all(cov[:3, 3:] == 0.0) and np.all(cov[3:, :3] == 0.0)  # nothing shared between the groups
    np.testing.assert_allclose(np.concatenate(whole.residuals), np.concatenate(joint.residuals), atol=1e-6)
    assert whole.report.converged and whole.report.evaluations == sum(s.report.evaluations for s in apart)


@pytest.fixture(scope="module")
def archive_fit(tmp_path_factory):
    from isu_bench.cli import main

    folder = tmp_path_factory.mktemp("batch")
    files = exports.archive(folder / "dyno", files=6)
    rows = ["file,setting,setting-gas,flip"] + [
        f"dyno/{f.path.name},{f.clicks},{f.psi}psi,{'force' if f.reversed_force else ''}" for f in files]
    (folder / "archive.csv").write_text("\n".join(rows) + "\n")
    argv = ("identify", "fit", "--manifest", folder / "archive.csv", "--column", "time_s=Time", "--column",
            "force_kN=Force (N)", "--column", "stroke_mm=Travel (mm)", "--flip", "stroke", "--model", "piecewise",
            "--out", folder / "fit.json", "--quiet")
    assert main([str(a) for a in argv]) == 0
    assert main([str(a) for a in ("identify", "tables", folder / "fit.json", "--out", folder / "tables", "--quiet")]) == 0
    return folder, files


def test_the_batch_summary_has_one_row_per_setting_with_its_fit_its_peak_forces_and_its_coefficients(archive_fit):
    folder, files = archive_fit
    summary = pd.read_csv(folder / "tables" / "summary.csv")
    parquet = pd.read_parquet(folder / "tables" / "summary.parquet")
    pd.testing.assert_frame_equal(summary, parquet, check_dtype=False, rtol=1e-5)
    assert len(summary) == 6 and set(summary["setting"]) == {exports.setting_of(f) for f in files}
    assert (summary["model"] == "piecewise").all() and (summary["runs"] == 1).all()
    fit = read_fit(folder / "fit.json")
    for f in files:
        row = summary.set_index("setting").loc[exports.setting_of(f)]
        gas = f.psi * 6894.757 * exports.ROD_AREA_M2  # the force at the peak speed is the table's plus the gas force
        v = row["peak_compression_velocity_m_s"]
        assert v == pytest.approx(2 * np.pi * f.frequency_hz * 0.018, rel=0.02)  # 18 mm at the file's frequency
        assert row["peak_compression_n"] == pytest.approx(exports.VALVINGS[f.clicks] * dyno.truth_force(v) + gas, rel=0.02)
        assert row["peak_rebound_n"] == pytest.approx(
            exports.VALVINGS[f.clicks] * dyno.truth_force(row["peak_rebound_velocity_m_s"]) + gas, rel=0.03)
        group = next(g for g in fit["damper"]["groups"] if g["setting"] == exports.setting_of(f))
        assert row["r2"] == pytest.approx(group["statistics"]["r2"], rel=1e-6) and row["r2"] > 0.99
        for name in group["parameters"]:
            p = fit["parameters"][name]
            if p["symbol"] not in ("F_0", "k"):
                assert row[p["symbol"]] == pytest.approx(p["value"], rel=1e-5)
    assert {"C_LS_c", "C_HS_c", "v_knee_c", "C_LS_r", "C_HS_r", "v_knee_r", "F_c"} <= set(summary.columns)
