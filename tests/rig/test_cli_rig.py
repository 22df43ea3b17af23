"""``isu rig``: bad flags exit 2 with one line, campaigns resume without losing runs."""

import json
import subprocess
import sys

import pytest
from refusals import cli_refusal


def run_isu(*args):
    return subprocess.run([sys.executable, "-m", "isu_bench", *map(str, args)], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "args, message",
    [
        (["rig", "simulate", "--program", "shock", "--out", "x"], "invalid choice: 'shock'"),
        (["rig", "simulate", "--program", "damping"], "the following arguments are required: --out"),
        (["rig", "simulate", "--program", "damping", "--out", "x", "--current-a", "abc"], "'abc' is not a number"),
        (["rig", "simulate", "--program", "damping", "--out", "x", "--rate-hz", "-5"], "must be a positive number"),
        (["rig", "simulate", "--program", "damping", "--out", "x", "--current-a", "2.0"], "current 2 A is outside 0 to 1.5 A"),
        (["rig", "simulate", "--program", "damping", "--out", "x", "--temperature-c", "300"],
         "temperature 300 C is outside the unit's range 20 to 150 C"),
        (["rig", "simulate", "--program", "damping", "--out", "x", "--amplitude-mm", "150"], "amplitude 150 mm is outside 0 to 100 mm"),
        (["rig", "simulate", "--program", "stiffness", "--out", "x", "--precharge-main-mpa", "12"], "precharge_main 12 MPa is outside"),
        (["rig", "simulate", "--program", "damping", "--out", "x", "--unit", "nope.toml"], "cannot read the unit file"),
        (["rig", "readoff", "nowhere"], "nowhere: no such file or folder"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, message):
    result = subprocess.run([sys.executable, "-m", "isu_bench", *args], capture_output=True, text=True, cwd=tmp_path, timeout=60)
    assert result.returncode == 2
    assert message in result.stderr and result.stderr.count("\n") == 1, result.stderr
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "x").exists()  # refused before anything was written


def test_simulate_resumes_and_keeps_complete_runs(tmp_path, cli):
    out = tmp_path / "camp"
    args = ["rig", "simulate", "--program", "damping", "--out", out, "--temperature-c", "80", "--current-a", "0", "--current-a", "1.2", "--cycles", "3"]
    assert cli(*args) == 0
    first = (out / "damping_T080C_I0.00A_F0.955Hz.csv").stat().st_mtime_ns
    # a run cut short earlier is redone; the complete one is kept untouched
    meta_path = out / "damping_T080C_I1.20A_F0.955Hz.json"
    meta = json.loads(meta_path.read_text())
    meta["complete"] = False
    meta_path.write_text(json.dumps(meta))
    assert cli(*args) == 0
    assert (out / "damping_T080C_I0.00A_F0.955Hz.csv").stat().st_mtime_ns == first
    assert json.loads(meta_path.read_text())["complete"] is True
    camp = json.loads((out / "campaign.json").read_text())
    assert sorted(r["stem"] for r in camp["runs"]) == ["damping_T080C_I0.00A_F0.955Hz", "damping_T080C_I1.20A_F0.955Hz"]
    # the earlier, incomplete attempt is kept aside, not overwritten
    aside = "damping_T080C_I1.20A_F0.955Hz.incomplete-1"
    assert [a["stem"] for a in camp["set_aside"]] == [aside]
    assert json.loads((out / f"{aside}.json").read_text())["complete"] is False and (out / f"{aside}.csv").exists()


def test_readoff_prints_table9_comparison(damping_dir):
    result = run_isu("rig", "readoff", damping_dir)
    assert result.returncode == 0, result.stderr
    assert "largest deviation from Table 9" in result.stdout
    assert result.stdout.count("True") == 24


def test_readoff_names_a_bad_sidecar_key(tmp_path, damping_dir):
    import shutil

    stem = "damping_T030C_I0.00A_F0.955Hz"
    for suffix in (".csv", ".json"):
        shutil.copy(damping_dir / f"{stem}{suffix}", tmp_path / f"{stem}{suffix}")
    meta = json.loads((tmp_path / f"{stem}.json").read_text())
    meta["frequency_Hz"] = "fast"
    (tmp_path / f"{stem}.json").write_text(json.dumps(meta))
    result = run_isu("rig", "readoff", tmp_path / f"{stem}.csv")
    cli_refusal(result.returncode, result.stderr, f"{stem}.json", "[frequency_Hz]", "'fast'")
    del meta["frequency_Hz"], meta["temperature_C"]
    (tmp_path / f"{stem}.json").write_text(json.dumps(meta))
    result = run_isu("rig", "readoff", tmp_path / f"{stem}.csv")
    cli_refusal(result.returncode, result.stderr, f"{stem}.json", "[frequency_Hz]", "None")


@pytest.mark.parametrize("runs", ['[{"stem": "x"}]', '["a.csv"]'])
def test_malformed_campaign_entries_are_named(tmp_path, runs):
    (tmp_path / "campaign.json").write_text('{"runs": %s}' % runs)
    result = run_isu("rig", "readoff", tmp_path)
    cli_refusal(result.returncode, result.stderr, "campaign.json", "runs[0]", "'csv'")


@pytest.mark.parametrize("args, message", [
    (["rig", "simulate", "--program", "valve", "--temperature-c", "30", "--out", "{file}"], ("afile", "folder")),
    (["rig", "readoff", "{runs}", "--out", "{file}/x.csv"], ("afile", "folder")),
    (["rig", "simulate", "--program", "damping", "--current-a", "0.5", "--current-a", "0.5", "--out", "{dir}"],
     ("damping_T030C_I0.50A_F0.955Hz",)),
])
def test_unwritable_outputs_and_duplicate_runs_are_one_line(tmp_path, damping_dir, args, message):
    (tmp_path / "afile").write_text("x")
    argv = [a.format(file=tmp_path / "afile", runs=damping_dir, dir=tmp_path / "new") for a in args]
    result = run_isu(*argv)
    cli_refusal(result.returncode, result.stderr, *message)


def test_a_complete_run_with_other_conditions_is_not_kept_silently(tmp_path, cli):
    out = tmp_path / "camp"
    args = ["rig", "simulate", "--program", "damping", "--temperature-c", "80", "--current-a", "0", "--cycles", "2", "--out", out]
    assert cli(*args) == 0
    result = run_isu(*args[:-2], "--seed", "5", "--out", out)
    cli_refusal(result.returncode, result.stderr, "damping_T080C_I0.00A_F0.955Hz.json", "seed = 0", "5", "--overwrite")
    assert cli(*args, "--seed", "5", "--overwrite") == 0
    assert json.loads((out / "damping_T080C_I0.00A_F0.955Hz.json").read_text())["seed"] == 5
    assert (out / "damping_T080C_I0.00A_F0.955Hz.replaced-1.json").exists()
