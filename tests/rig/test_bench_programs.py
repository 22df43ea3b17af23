"""The bench programs against the paper: Table 9 and Table 3 from the CSV files, Fig. 22's trends.

The default unit (yang2016) is calibrated to Table 9 by the same card read-off, so every test
here that compares its damping runs with Table 9 is a calibration regression (named so): it
checks that the committed unit still reproduces what it was fitted to, not that the twin
predicts anything. What it predicts out of sample is in test_validation.py.
"""

import json

import numpy as np
import pandas as pd
import pytest

from isu_bench.rig.readoff import readoff_table
from isu_bench.rig import paper
from isu_bench.rig.model import Isu
from isu_bench.rig.campaign import read_campaign
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.unit import load_unit


def test_damping_campaign_is_the_papers_24_runs(damping_dir):
    camp = read_campaign(damping_dir)
    assert len(camp["runs"]) == 24 and all(r["complete"] for r in camp["runs"])
    conditions = {(json.loads((damping_dir / r["sidecar"]).read_text())["temperature_C"],
                   json.loads((damping_dir / r["sidecar"]).read_text())["current_A"]) for r in camp["runs"]}
    assert conditions == {(t, i) for t in (30.0, 50.0, 80.0, 140.0) for i in (0.0, 0.5, 0.8, 1.0, 1.2, 1.5)}


@pytest.mark.calibration_regression
def test_calibration_regression_table9_from_the_csv_files_within_2_percent_in_every_cell(damping_dir):
    table = readoff_table([damping_dir]).dropna(subset=["paper_force_kN"])
    assert len(table) == 20
    assert np.max(np.abs(table.deviation_pct)) < 2.0


@pytest.mark.calibration_regression
def test_calibration_regression_table9_read_off_by_an_independent_crossing_interpolation(damping_dir):
    # a second, simpler read-off: linear interpolation of the force where the stroke crosses zero
    t9 = paper.table9()
    worst = 0.0
    for _, cell in t9.iterrows():
        stem = f"damping_T{cell.temperature_C:03.0f}C_I{cell.current_A:.2f}A_F0.955Hz"
        d = pd.read_csv(damping_dir / f"{stem}.csv")
        t, x, F = d.time_s.to_numpy(), d.stroke_mm.to_numpy(), d.force_kN.to_numpy()
        up = np.flatnonzero((x[:-1] < 0) & (x[1:] >= 0) & (t[:-1] > 1 / 0.955 - 0.1))
        down = np.flatnonzero((x[:-1] > 0) & (x[1:] <= 0) & (t[:-1] > 1 / 0.955))
        at = lambda i: F[i] + (F[i + 1] - F[i]) * (0 - x[i]) / (x[i + 1] - x[i])  # noqa: E731
        comp = np.mean([at(i) for i in up[: len(down)]])
        reb = np.mean([at(i) for i in down])
        worst = max(worst, abs((comp - reb) / 2 / cell.force_kN - 1))
    assert worst < 0.02


@pytest.mark.calibration_regression
def test_calibration_regression_adjustment_range_and_attenuation_follow_table9(damping_dir):
    table = readoff_table([damping_dir])
    grid = table.pivot(index="temperature_C", columns="current_A", values="force_kN")
    ours = paper.adjustment_range(grid.to_numpy(), grid.columns.to_numpy())
    T, I, F = paper.table9_grid()
    printed = paper.adjustment_range(F, I)
    assert ours == pytest.approx(printed, abs=0.05)  # within 5 points of the paper's 27-39 %
    assert np.all(paper.attenuation_ratio(grid.loc[50.0].to_numpy(), grid.loc[80.0].to_numpy()) < 0.30)


def test_oil_heats_under_the_bench_control_by_less_than_a_kelvin(damping_dir):
    run = read_run(damping_dir / "damping_T030C_I1.50A_F0.955Hz.csv")
    T = run.data.temperature_C.to_numpy()
    assert T[-500:].mean() > T[:500].mean() + 0.05  # heated by the dissipated power
    assert T.max() < 31.0


def test_noise_is_seeded(tmp_path, cli, damping_dir):
    args = ["rig", "simulate", "--program", "damping", "--temperature-c", "30", "--current-a", "1.0", "--cycles", "2"]
    assert cli(*args, "--out", tmp_path / "a") == 0
    assert cli(*args, "--out", tmp_path / "b") == 0
    assert cli(*args, "--out", tmp_path / "c", "--seed", "7") == 0
    name = "damping_T030C_I1.00A_F0.955Hz.csv"
    a, b, c = ((tmp_path / d / name).read_bytes() for d in "abc")
    assert a == b and a != c


def test_valve_runs_reproduce_table3_within_1_percent(valve_dir):
    t3 = paper.table3().set_index("opening_mm")
    for run_file in sorted(valve_dir.glob("valve_*.csv")):
        d = read_run(run_file).data
        at7 = d[np.isclose(d.dp_MPa, 7.0, atol=0.05)]
        flows = at7.groupby(at7.opening_mm.round(3)).flow_l_min.mean()
        for opening, flow in flows.items():
            if opening >= 1.0:
                assert flow == pytest.approx(t3.loc[opening, "flow_l_min"], rel=0.01)


def _secant_stiffness(run):
    """Slope of the loop's mid-line (mean of compression and rebound) over +-30 mm [kN/mm]."""
    d = run.data[run.data.time_s > 1 / run.meta["frequency_Hz"]]
    x, F, v = d.stroke_mm.to_numpy(), d.force_kN.to_numpy(), d.velocity_mm_s.to_numpy()
    mid = []
    for sign in (1, -1):
        sel = (np.sign(v) == sign) & (np.abs(x) <= 30)
        mid.append(np.polyfit(x[sel], F[sel], 1))
    return 0.5 * (mid[0][0] + mid[1][0]), 0.5 * (mid[0][1] - mid[1][1])


def test_fig22_stiffness_rises_with_frequency_and_precharge_and_friction_opens_the_loop(stiffness_dir):
    isu = Isu(load_unit())
    fr = isu.unit.friction
    rows = []
    for run_file in sorted(stiffness_dir.glob("stiffness_*.csv")):
        run = read_run(run_file)
        k, gap = _secant_stiffness(run)
        rows.append((run.meta["precharge_main_MPa"], run.meta["frequency_Hz"], k, gap, run))
    df = pd.DataFrame([r[:4] for r in rows], columns=["p", "f", "k", "gap"])
    stiffness = df.pivot(index="p", columns="f", values="k")
    assert stiffness.shape == (4, 4)
    assert np.all(np.diff(stiffness.to_numpy(), axis=1) > 0)  # with frequency
    assert np.all(np.diff(stiffness.to_numpy(), axis=0) > 0)  # with pre-charge
    # the friction's pressure part opens the loop wider at a higher pre-charge, at every frequency
    assert np.all(np.diff(df.pivot(index="p", columns="f", values="gap").to_numpy(), axis=0) > 0)
    # half the loop's opening at mid-stroke: the seal friction at the recorded pressure, written out,
    # plus the gas's loss, eta dF/dt with eta = (gamma - 1) tau / (1 + gamma x^2) and dF/dt = k v (k at the centre)
    g = isu.unit.gas_spring
    for p, f, k, gap, run in rows:
        d = run.data
        centre = d[(d.time_s > 1 / f) & (d.stroke_mm.abs() < 2.0)]
        pressure = float(centre.p_main_MPa.mean()) * 1e6  # the loss's part cancels between the two passes
        speed = 2 * np.pi * f * 0.090  # m/s at mid-stroke
        load = fr.pressure_coefficient * fr.seal_area * pressure + fr.side_load_coefficient * float(isu.side_load(0.0, pressure))
        friction = (fr.coulomb_force + float(isu.motion_ratio(0.0)) * load) * np.tanh(speed / fr.smoothing_speed)
        x = 2 * np.pi * f * g.thermal_time_constant
        eta = (g.gamma - 1) * g.thermal_time_constant / (1 + g.gamma * x * x)
        loss = eta * k * 1e6 * speed  # k in kN/mm -> N/m
        assert gap * 1e3 == pytest.approx(friction + loss, rel=0.03), (p, f)
