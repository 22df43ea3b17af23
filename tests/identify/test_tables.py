"""Tables 3, 4 and 9 in the paper's layout: the derived columns against the paper's facts."""

import math

import numpy as np
import pandas as pd
import pytest
from refusals import assert_names

from isu_bench.identify.io.fitfile import read_fit
from isu_bench.identify.tables import writer as tables_module
from isu_bench.identify.tables.paper import MAPPING_TEXT
from isu_bench.rig import paper
from isu_bench.rig.errors import RunFileError


def test_tables_command_writes_csv_and_markdown(bench_fit_path, tmp_path, cli):
    assert cli("identify", "tables", bench_fit_path, "--out", tmp_path) == 0
    for name in ("table3", "table4", "table9"):
        assert (tmp_path / f"{name}.csv").stat().st_size > 0
        assert (tmp_path / f"{name}.md").read_text().startswith(f"# Table {name[-1]}")
    t9 = pd.read_csv(tmp_path / "table9.csv")
    assert list(t9.columns[:7]) == ["temperature_C", "current_A", "force_kN", "force_stderr_kN", "force_kN_measured",
                                    "paper_force_kN", "deviation_pct"]
    t3 = pd.read_csv(tmp_path / "table3.csv")
    assert {"opening_mm", "c_v", "c_v_printed_equivalent", "flow_l_min_at_7MPa", "paper_c_v_e9", "paper_flow_l_min",
            "deviation_pct"} <= set(t3.columns)


def _folder_with_earlier_tables(tmp_path):
    out = tmp_path / "tables"
    out.mkdir()
    (out / "table3.csv").write_text("earlier table 3\n")
    return out, sorted(p.name for p in out.iterdir())


def _refused(cli, capsys, out, before, *argv):
    assert cli(*argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("isu: error: ") and err.count("\n") == 1 and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == before  # nothing written, no staged file left
    assert (out / "table3.csv").read_text() == "earlier table 3\n"
    return err


def test_tables_write_all_their_files_or_none_when_one_is_a_folder(bench_fit_path, tmp_path, cli, capsys):
    out, _ = _folder_with_earlier_tables(tmp_path)
    (out / "table4.md").mkdir()  # the last file written: every other one would be there before it fails
    before = sorted(p.name for p in out.iterdir())
    err = _refused(cli, capsys, out, before, "identify", "tables", bench_fit_path, "--out", out)
    assert_names(err, "table4.md", "folder")


def test_tables_write_all_their_files_or_none_when_a_write_fails(bench_fit_path, tmp_path, cli, capsys, monkeypatch):
    out, before = _folder_with_earlier_tables(tmp_path)
    written = []
    real = tables_module.write_bytes

    def failing_third(path, data):
        if len(written) == 2:
            raise RunFileError(f"{path}: cannot write (No space left on device)")
        written.append(path)
        real(path, data)

    monkeypatch.setattr(tables_module, "write_bytes", failing_third)
    err = _refused(cli, capsys, out, before, "identify", "tables", bench_fit_path, "--out", out)
    assert_names(err, "No space left on device")
    assert len(written) == 2


def test_printed_adjustment_ranges_and_attenuation_ratios_are_rederived(bench_tables):
    adj = bench_tables.frames["table9_adjustment_range"].set_index("temperature_C")
    # docs/paper-notes.md: 38.86, 28.93, 34.15, 27.45 % from the printed forces; printed 38.9, 28.9, 34.1, 27.5 %
    np.testing.assert_allclose(adj.paper_rederived_pct.loc[[30, 50, 80, 140]], [38.86, 28.93, 34.15, 27.45], atol=0.006)
    np.testing.assert_allclose(adj.paper_printed_pct.loc[[30, 50, 80, 140]], [38.9, 28.9, 34.1, 27.5])
    att = bench_tables.frames["table9_attenuation"].set_index("current_A")
    np.testing.assert_allclose(att.paper_pct.loc[[0, 0.5, 0.8, 1.0, 1.2]], [22.6, 20.9, 23.5, 19.1, 19.5], atol=0.06)
    # ours, by hand from the table's own forces
    t9 = bench_tables.frames["table9"].set_index(["temperature_C", "current_A"]).force_kN
    for T in (30, 50, 80, 140):
        assert adj.model_pct.loc[T] == pytest.approx(100 * (t9[T, 1.2] / t9[T, 0.0] - 1), rel=1e-9)
    for i in (0.0, 0.5, 0.8, 1.0, 1.2, 1.5):
        assert att.model_pct.loc[i] == pytest.approx(100 * (1 - t9[80, i] / t9[50, i]), rel=1e-9)


def test_table3_states_the_printed_columns_meaning(bench_tables):
    t3 = bench_tables.frames["table3"].set_index("opening_mm")
    big = t3.loc[t3.index >= 1.0]
    # Q/dp at 7 MPa is what the printed c_v column holds (docs/paper-notes.md: 420 l/min per 1e-9 from 1 mm on)
    np.testing.assert_allclose(big.c_v_printed_equivalent * 1e9, big.paper_c_v_e9, rtol=0.01)
    np.testing.assert_allclose(big.paper_flow_l_min / big.paper_c_v_e9, 420.0, rtol=1e-9)
    # docs/paper-notes.md: 3.2 l/min gives 0.0076 (printed 0.01), 23.7 l/min gives 0.0564 (printed 0.059)
    assert t3.loc[0.1, "c_v_printed_equivalent"] * 1e9 == pytest.approx(0.0076, abs=5e-5)
    assert t3.loc[0.5, "c_v_printed_equivalent"] * 1e9 == pytest.approx(0.0564, abs=5e-5)
    assert "rounds these two columns inconsistently" in bench_tables.markdown["table3"]


def walther_viscosity_mm2_s(T_C, nu40_mm2_s, nu100_mm2_s):
    """ASTM D341 (Walther), typed in: log10(log10(nu + 0.7)) = A - B log10(T), nu in mm^2/s, T in kelvin."""
    def w(nu):
        return math.log10(math.log10(nu + 0.7))
    B = (w(nu40_mm2_s) - w(nu100_mm2_s)) / (math.log10(373.15) - math.log10(313.15))
    A = w(nu40_mm2_s) + B * math.log10(313.15)
    return 10.0 ** (10.0 ** (A - B * math.log10(T_C + 273.15))) - 0.7


def test_table4_rows_mapping_and_the_110_C_row_from_the_viscosity_law(bench_tables, bench_fit, unit):
    t4 = bench_tables.frames["table4"].set_index("temperature_C")
    assert list(t4.index) == [30, 50, 80, 110, 140]
    assert t4.loc[110, "source"].startswith("viscosity law, interpolated")
    printed = paper.table4().set_index("temperature_C")
    np.testing.assert_allclose(t4.paper_c_w1, printed.c_w1 * printed.scale)
    np.testing.assert_allclose(t4.paper_K_w, printed.K_w * printed.scale)
    params = bench_fit["parameters"]
    bins = bench_fit["damper"]["temperatures"]
    T = [b["temperature_measured_C"] for b in bins]
    m = unit.model
    # the law by hand: ln c = a0 + a1 L + a2 L^2 with L = ln(nu(T_ref)/nu(T)), least squares over the bins
    nu = lambda t: walther_viscosity_mm2_s(t, m.oil.nu40 * 1e6, m.oil.nu100 * 1e6)  # noqa: E731
    L = np.array([math.log(nu(m.damper.law_reference_temperature) / nu(t)) for t in [*T, 110.0]])
    V = np.vander(L, 3, increasing=True)
    for symbol in ("c_w", "K_w", "c_h"):
        values = [params[f"{symbol}[{b['temperature_C']:g}C]"]["value"] for b in bins]
        a = np.linalg.lstsq(V[:-1], np.log(values), rcond=None)[0]
        assert t4.loc[110, symbol] == pytest.approx(math.exp(V[-1] @ a), rel=1e-6)
        assert t4.loc[110, f"{symbol}_stderr"] > 0
        for b in bins:
            p = params[f"{symbol}[{b['temperature_C']:g}C]"]
            assert t4.loc[b["temperature_C"], f"{symbol}_stderr"] == pytest.approx(p["stderr"], rel=1e-5)
    md = bench_tables.markdown["table4"]
    assert MAPPING_TEXT in md and "cannot be compared number for number" in md
    assert "Negative printed values: c_w1 5 of 5" in md and "K_w 5 of 5" in md


def test_a_valve_only_fit_gives_table3_and_says_why_not_the_others(ideal_runs, tmp_path, cli, capsys):
    out = tmp_path / "fit.json"
    assert cli("identify", "fit", ideal_runs[1], "--out", out, "--quiet") == 0
    fit = read_fit(out)
    assert fit["damper"] is None and fit["valve"]["derating"]["tests"] == 9  # the 0 mm opening is not tested
    capsys.readouterr()
    assert cli("identify", "tables", out, "--out", tmp_path / "t") == 0
    said = capsys.readouterr().out
    assert "table9: not written (fit.json holds no damper fit" in said
    assert (tmp_path / "t" / "table3.csv").exists() and not (tmp_path / "t" / "table9.csv").exists()


def test_valve_per_temperature_and_the_derating_test(bench_tables, bench_fit):
    per_t = bench_tables.frames["table3_temperature"]
    assert sorted(per_t.temperature_C.unique()) == [30, 50, 80, 140]
    params = bench_fit["parameters"]
    for opening, g in per_t.groupby("opening_mm"):
        if params[f"c_v[{opening:.3f}mm]"]["at_bound"]:  # a closed valve's noise-only flow may fit below 0: no stderr
            assert opening == 0.0 and params[f"c_v[{opening:.3f}mm]"]["value"] == 0.0
            continue
        pooled = params[f"c_v[{opening:.3f}mm]"]["value"]
        w = 1 / g.c_v_stderr.to_numpy() ** 2
        # least squares over all temperatures = the inverse-variance mean of the per-temperature fits
        assert pooled == pytest.approx(np.sum(w * g.c_v) / np.sum(w), rel=1e-9, abs=1e-18)
    # the twin's valve has no derating: no opening flags one
    assert bench_fit["valve"]["derating"]["significant_openings_mm"] == []
    assert "consistent with no temperature derating" in bench_tables.markdown["table3"]
