"""A run's data file must be what its sidecar recorded (samples, SHA-256): checked on every read and on resume."""

import hashlib
import json

import pytest
from refusals import cli_refusal, refuses

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.runfiles.reader import read_run
from isu_bench.rig.runfiles.sidecar import check_recorded, read_sidecar

STEMS = ("damping_T080C_I0.00A_F0.955Hz", "damping_T080C_I1.20A_F0.955Hz")
ARGS = ("rig", "simulate", "--program", "damping", "--temperature-c", "80", "--current-a", "0", "--current-a", "1.2", "--cycles", "3")


@pytest.fixture
def campaign(tmp_path, cli):
    out = tmp_path / "camp"
    assert cli(*ARGS, "--out", out) == 0
    return out


def cut(path, rows):
    """Keep the header and the first ``rows`` data lines, whole (a valid CSV, only shorter)."""
    lines = path.read_bytes().splitlines(keepends=True)
    path.write_bytes(b"".join(lines[: rows + 1]))


def test_a_cut_csv_is_an_error_naming_the_file_and_both_counts(campaign):
    path = campaign / f"{STEMS[1]}.csv"
    assert read_sidecar(path)["samples"] == 3142  # 3 cycles at 0.955 Hz and 1 kHz: round(3141.4) + 1
    cut(path, 1499)
    with pytest.raises(RunFileError) as err:
        read_run(path)
    assert str(err.value).startswith(f"{path}: holds 1499 sample row(s), its sidecar {STEMS[1]}.json records "
                                      "samples = 3142")


def test_an_edited_value_is_an_error_by_its_hash(campaign):
    path = campaign / f"{STEMS[0]}.csv"
    lines = path.read_text().splitlines(keepends=True)
    fields = lines[500].split(",")
    fields[2] = "99.99"  # force_kN of one sample, the row count unchanged
    lines[500] = ",".join(fields)
    path.write_text("".join(lines))
    with refuses(RunFileError, path.name, "SHA-256", "csv_sha256"):
        read_run(path)


def test_the_readoff_refuses_a_cut_run_in_one_line(campaign, tmp_path, isu_at):
    cut(campaign / f"{STEMS[1]}.csv", 1499)
    code, _, err = isu_at(tmp_path, "rig", "readoff", campaign)
    cli_refusal(code, err, f"{STEMS[1]}.csv", "1499 sample row(s)", "3142")


def test_resume_redoes_a_cut_run_and_keeps_it_aside_as_damaged(campaign, cli, capsys):
    original = {s: (campaign / f"{s}.csv").read_bytes() for s in STEMS}
    cut(campaign / f"{STEMS[1]}.csv", 1499)
    capsys.readouterr()
    assert cli(*ARGS, "--out", campaign) == 0
    assert "1 run(s) written, 1 complete run(s) kept, 1 earlier attempt(s) set aside" in capsys.readouterr().out
    # the redone run is the original, byte for byte (the twin is seeded per run)
    assert (campaign / f"{STEMS[1]}.csv").read_bytes() == original[STEMS[1]]
    assert read_run(campaign / f"{STEMS[1]}.csv").meta["samples"] == 3142
    damaged = f"{STEMS[1]}.damaged-1"
    meta = json.loads((campaign / f"{damaged}.json").read_text())
    assert meta["set_aside"]["of"] == STEMS[1] and "holds 1499 sample row(s)" in meta["damaged"]
    assert len((campaign / f"{damaged}.csv").read_bytes().splitlines()) == 1500  # kept as it was found
    camp = json.loads((campaign / "campaign.json").read_text())
    assert [a["stem"] for a in camp["set_aside"]] == [damaged]
    assert sorted(r["stem"] for r in camp["runs"]) == sorted(STEMS)


def test_a_missing_data_file_of_a_complete_run_is_redone(campaign, cli):
    (campaign / f"{STEMS[0]}.csv").unlink()
    assert cli(*ARGS, "--out", campaign) == 0
    assert read_run(campaign / f"{STEMS[0]}.csv").complete
    assert "data file is missing" in json.loads((campaign / f"{STEMS[0]}.damaged-1.json").read_text())["damaged"]


@pytest.mark.parametrize("key, value, message", [
    ("samples", "3142", ("[samples]", "'3142'")),
    ("samples", -1, ("[samples]", "-1")),
    ("samples", True, ("[samples]", "True")),
    ("csv_sha256", "abc", ("[csv_sha256]", "'abc'", "64 hex digits")),
    ("csv_sha256", 7, ("[csv_sha256]", "7")),
])
def test_malformed_recorded_keys_are_named(campaign, key, value, message):
    path = campaign / f"{STEMS[0]}.csv"
    meta = read_sidecar(path)
    meta[key] = value
    with refuses(RunFileError, str(path.with_suffix(".json")), *message):
        check_recorded(path, meta)


def test_a_sidecar_that_records_nothing_checks_nothing(tmp_path):
    path = tmp_path / "bench.csv"
    path.write_text("time_s,stroke_mm,force_kN,temperature_C,current_A\n0,1,2,30,1\n0.001,1,2,30,1\n")
    check_recorded(path, {})  # a bench's CSV without a sidecar
    check_recorded(path, {"program": "damping", "frequency_Hz": 1.0})  # a hand-written sidecar
    check_recorded(path, {"samples": 0, "recording": True, "complete": False})  # a run still being recorded
    check_recorded(path, {"samples": 2, "csv_sha256": hashlib.sha256(path.read_bytes()).hexdigest()})
    with refuses(RunFileError, "bench.csv", "2 sample row", "3"):
        check_recorded(path, {"samples": 3})


def test_a_session_resume_redoes_a_cut_run_too(tmp_path, cli):
    args = ("rig", "session", "--program", "damping", "--temperature-c", "30", "--current-a", "0", "--cycles", "2", "--fast",
            "--out", tmp_path)
    assert cli(*args) == 0
    stem = "damping_T030C_I0.00A_F0.955Hz"
    original = (tmp_path / f"{stem}.csv").read_bytes()
    cut(tmp_path / f"{stem}.csv", 100)
    assert cli(*args) == 0
    assert (tmp_path / f"{stem}.csv").read_bytes() == original  # recorded again, sample for sample
    assert "holds 100 sample row(s)" in json.loads((tmp_path / f"{stem}.damaged-1.json").read_text())["damaged"]
    assert (tmp_path / f"{stem}.damaged-1.blf").exists()  # the earlier attempt's raw frames are kept with it
