"""``isu rig study``: a unit's tolerances sampled, the damping test simulated per sample, Sobol' indices; refusals."""

import json

import pandas as pd
import pytest

from isu_bench.cli import main
from isu_bench.rig import paper

STUDY = """program = "damping"
samples = 8
seed = 2
rate_hz = 300.0
[conditions]
temperature-c = [50.0]
current-a = [0.8]
cycles = 3
[[parameter]]
name = "c_w"
value = "damper.coefficients.c_w"
distribution = "normal"
relative = 0.10
[[parameter]]
name = "stop damping"
value = "stops.damping"
distribution = "uniform"
relative = 0.5
"""
STEM = "damping_T050C_I0.80A_F0.955Hz"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("study")
    (folder / "tol.toml").write_text(STUDY)
    assert main([str(a) for a in ("rig", "study", folder / "tol.toml", "--out", folder / "out", "--quiet")]) == 0
    return folder / "out"


def test_a_study_writes_one_row_per_sample_as_a_partitioned_dataset_with_its_draws_and_seeds(study):
    samples = pd.read_parquet(study / "samples")  # the folder, as pandas (and dask.dataframe) read a dataset
    assert len(samples) == 8 and sorted(samples["sample"]) == list(range(8))  # N = 2 for 2 parameters: 2 (2 + 2)
    assert set(samples["matrix"].astype(str)) == {"A", "B", "AB_c_w", "AB_stop damping"}
    # a seed of its own per base sample, shared by its A, B and AB rows
    assert samples.groupby(samples["sample"] // 4)["seed"].nunique().eq(1).all() and samples["seed"].nunique() == 2
    assert samples["c_w"].between(0.6, 1.4).all() and samples["stop damping"].between(0.5, 1.5).all()
    meta = json.loads((study / "study.json").read_text())
    assert meta["samples"] == 8 and meta["base_samples"] == 2 and meta["unit"] == "yang2016"
    assert (study / "index.html").read_text().count("data:image/png;base64,") == 1


def test_a_value_the_program_never_reaches_has_no_sensitivity_and_the_damping_force_is_table_9s(study):
    sens = pd.read_csv(study / "sensitivity.csv").set_index(["output", "parameter"])
    # the stops are not reached by the +-80 mm test: moving their damping changes no output by a bit
    for output in (f"damping_force_kN[{STEM}]", f"peak_compression_kN[{STEM}]"):
        assert sens.loc[(output, "stop damping"), "ST"] == 0.0
        assert sens.loc[(output, "stop damping"), "S1"] == pytest.approx(0.0, abs=1e-12)
    q = pd.read_csv(study / "quantiles.csv").set_index("output")
    printed = paper.table9_force(50.0, 0.8)  # the unit is calibrated to it; c_w +-10 % spreads it
    assert q.loc[f"damping_force_kN[{STEM}]", "q50"] == pytest.approx(printed, rel=0.08)
    assert 0 < q.loc[f"damping_force_kN[{STEM}]", "std"] < 0.2 * printed


@pytest.mark.parametrize("change, fact", [
    (("distribution = \"normal\"\nrelative = 0.10", "distribution = \"gauss\"\nrelative = 0.10"), "gauss"),
    (("value = \"stops.damping\"", "value = \"stops.nothing\""), "stops.nothing"),
    (("value = \"stops.damping\"", "value = \"stops\""), "'stops' is a section"),
    (("relative = 0.5", "relative = 1.5"), "relative = 1.5"),
    (("program = \"damping\"", "program = \"valve\""), "'valve'"),
    (("seed = 2", "seed = 2\ncolour = 3"), "'colour'"),
    (("cycles = 3", "cycles = 2.5"), "cycles"),
])
def test_a_study_file_that_cannot_run_is_refused_in_one_line_naming_the_key(tmp_path, capsys, change, fact):
    (tmp_path / "bad.toml").write_text(STUDY.replace(*change, 1))
    assert main([str(a) for a in ("rig", "study", tmp_path / "bad.toml", "--out", tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("isu: error: ") and err.count("\n") == 1 and fact in err, err
    assert "bad.toml" in err and not (tmp_path / "out").exists()


def test_the_parameter_that_matters_most_is_named_only_when_its_interval_clears_the_runner_ups():
    from isu_bench.reports.study import dominant_parameters

    # typed-in indices: c_w clearly first for one output; for the other c_w's interval reaches gap's
    sensitivity = pd.DataFrame({
        "output": ["peak", "peak", "peak", "force", "force"],
        "parameter": ["c_w", "gap", "precharge", "c_w", "gap"],
        "S1": [0.7, 0.1, 0.0, 0.5, 0.4], "S1_conf": [0.05, 0.02, 0.01, 0.3, 0.3],
        "ST": [0.8, 0.15, 0.01, 0.55, 0.45], "ST_conf": [0.05, 0.03, 0.01, 0.06, 0.06],
    })
    dominant = dominant_parameters(sensitivity)
    assert dominant["peak"] == "c_w"
    assert dominant["force"].startswith("not resolved") and "c_w" in dominant["force"] and "gap" in dominant["force"]
