"""Fault tests for every command's ``--out``: it never names an input, nothing, or a special file.

Each refusal is one line naming ``--out`` and the path, exit 2, before anything is read or written:
every input keeps its bytes, a special file stays what it was.
"""

import hashlib
import os
import shutil
import stat
from pathlib import Path

import pytest
from refusals import refuses

from isu_bench.commands.outputs import check_out_file, check_out_folder, in_campaign
from isu_bench.rig.errors import OutputError
from isu_bench.rig.layout import UNITS_DATA

DAMPING = "damping_T080C_I1.20A_F0.955Hz"


@pytest.fixture
def work(small, tmp_path, monkeypatch):
    """A copy of the small campaign to run commands in (relative paths, as a user types them)."""
    for name in ("valve", "damping"):
        shutil.copytree(small / name, tmp_path / name)
    shutil.copy(small / "fit.json", tmp_path / "fit.json")
    shutil.copy(UNITS_DATA / "yang2016.toml", tmp_path / "unit.toml")
    shutil.copy(UNITS_DATA / "yang2016-base.toml", tmp_path / "base.toml")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _fingerprint(root):
    """Every file under ``root``: its kind and its bytes' hash (a FIFO is never opened)."""
    out = {}
    for dirpath, _, names in os.walk(root):
        for name in names:
            path = os.path.join(dirpath, name)
            st = os.lstat(path)
            if stat.S_ISREG(st.st_mode):
                out[path] = hashlib.sha256(open(path, "rb").read()).hexdigest()
            else:
                out[path] = stat.S_IFMT(st.st_mode)
    return out


def _refused(isu, root, *argv, names):
    before = _fingerprint(root)
    code, out, err = isu(*argv)
    assert code == 2, err
    assert err.startswith("isu: error: --out") and err.count("\n") == 1, err
    assert names in err, err
    assert _fingerprint(root) == before  # no input changed, nothing written
    return err


# every command with --out, and how it is given its inputs; {out} is what --out names
COMMANDS = {
    "rig simulate": ("rig", "simulate", "--program", "valve", "--temperature-c", "30", "--unit", "unit.toml"),
    "rig session": ("rig", "session", "--program", "valve", "--temperature-c", "30", "--fast", "--unit", "unit.toml"),
    "rig readoff": ("rig", "readoff", "damping"),
    "rig calibrate": ("rig", "calibrate", "--base", "base.toml", "--starts", "1"),
    "identify fit": ("identify", "fit", "valve", "--unit", "unit.toml"),
    "identify characterize": ("identify", "characterize", "damping"),
    "identify tables": ("identify", "tables", "fit.json"),
    "report": ("report", "fit.json", "--run", "valve"),
    "demo": ("demo",),
}
FILE_OUTPUTS = {"rig readoff", "rig calibrate", "identify fit"}


# --out naming an input: the same path, another name of the same file, a file the command reads from a folder
NAMES_AN_INPUT = [
    ("rig simulate", "unit.toml"),
    ("rig session", "unit.toml"),
    ("rig readoff", f"damping/{DAMPING}.csv"),
    ("rig readoff", f"damping/{DAMPING}.json"),  # the run's sidecar
    ("rig readoff", "damping/campaign.json"),
    ("rig calibrate", "base.toml"),
    ("identify fit", "valve/valve_T030C.csv"),
    ("identify fit", "valve/campaign.json"),
    ("identify fit", "unit.toml"),
    ("identify characterize", f"damping/{DAMPING}.csv"),
    ("identify tables", "fit.json"),
    ("report", "fit.json"),
    ("report", "valve/valve_T030C.json"),
]


@pytest.mark.parametrize("command, out", NAMES_AN_INPUT)
def test_out_naming_an_input_is_refused(isu, work, command, out):
    _refused(isu, work, *COMMANDS[command], "--out", out, names=out)


@pytest.mark.parametrize("command", ["rig readoff", "identify fit"])
@pytest.mark.parametrize("link", ["hard", "symbolic"])
def test_out_naming_an_input_by_another_name_is_refused(isu, work, command, link):
    source = work / ("damping" if command == "rig readoff" else "valve") / "campaign.json"
    (os.link if link == "hard" else os.symlink)(source, work / "other.json")
    _refused(isu, work, *COMMANDS[command], "--out", "other.json", names=str(source.relative_to(work)))


@pytest.mark.parametrize("command, placed, out", [
    ("identify characterize", "peak_force.csv", "."),  # an input where the dyno sheet writes its table
    ("identify tables", "table3.csv", "."),  # a fit.json named as a table it would write
    ("report", "report.md", "."),
    ("report", "figures/fit.png", "."),
])
def test_an_output_folder_that_would_overwrite_an_input_is_refused(isu, work, command, placed, out):
    source = work / placed
    source.parent.mkdir(exist_ok=True)
    shutil.copy(work / "damping" / f"{DAMPING}.csv" if command == "identify characterize" else work / "fit.json", source)
    argv = {"identify characterize": ("identify", "characterize", placed),
            "identify tables": ("identify", "tables", placed),
            "report": ("report", placed, "--run", "valve")}[command]
    _refused(isu, work, *argv, "--out", out, names=placed)


def test_an_output_folder_that_holds_the_inputs_is_fine_when_nothing_is_replaced(isu, work):
    before = _fingerprint(work / "damping")
    code, _, err = isu("identify", "characterize", "damping", "--out", "damping/sheet", "--quiet")
    assert code == 0, err
    code, _, err = isu("identify", "tables", "fit.json", "--out", ".", "--quiet")
    assert code == 0, err
    after = _fingerprint(work / "damping")
    assert {k: v for k, v in after.items() if "/sheet/" not in k} == before


def _special(kind, work, *, file_output: bool) -> str:
    """What ``--out`` names: nothing, a character device, a FIFO, or a folder where a file goes (a file where a folder
    goes)."""
    if kind == "device":  # a device node of the test's own (as /dev/full: 1, 7), so that a regression can harm no other
        try:
            os.mknod(work / "full", stat.S_IFCHR | 0o600, os.makedev(1, 7))
        except (PermissionError, AttributeError):
            pytest.skip("making a device node needs root here")
        return "full"
    if kind == "fifo":
        os.mkfifo(work / "pipe")
        return "pipe"
    if kind == "wrong kind":
        (work / "here").mkdir() if file_output else (work / "here").write_text("mine\n")
        return "here"
    return ""


@pytest.mark.parametrize("kind", ["empty", "device", "fifo", "wrong kind"])
@pytest.mark.parametrize("command", list(COMMANDS))
def test_out_naming_nothing_or_a_special_file_is_refused(isu, work, command, kind):
    out = _special(kind, work, file_output=command in FILE_OUTPUTS)
    err = _refused(isu, work, *COMMANDS[command], "--out", out, names=f"--out {out}" if out else "''")
    if kind == "device":
        assert stat.S_ISCHR(os.stat(work / "full").st_mode) and "character device" in err
    if kind == "fifo":
        assert stat.S_ISFIFO(os.stat(work / "pipe").st_mode) and "FIFO" in err


def test_the_checks_raise_the_projects_error_type(tmp_path):
    data = tmp_path / "a.csv"
    data.write_text("x\n")
    with refuses(OutputError, str(data)):
        check_out_file(data, [data])
    with refuses(OutputError, str(tmp_path), "folder"):
        check_out_file(tmp_path, [])
    with refuses(OutputError, str(data), "folder"):
        check_out_folder(data, [])
    with refuses(OutputError, f"({data})", "folder"):
        check_out_file(data / "x.json", [])
    assert check_out_file(tmp_path / "new.json", [data]) == tmp_path / "new.json"
    assert check_out_folder(tmp_path, [data], writes=lambda rel: rel.name == "b.csv") == tmp_path


@pytest.mark.parametrize("name, written", [
    ("damping_T050C.csv", True), ("damping_T050C.parquet", True), ("damping_T050C.csv.part", True),
    ("damping_T050C.parquet.part", True), ("damping_T050C.json", True), ("campaign.json", True),
    ("damping_T050C.blf", True), ("damping_T050C.asc", True), ("damping_T050C.mf4", True), (".isu.lock", True),
    ("archive.xlsx", False), ("notes.txt", False), ("sub/damping_T050C.csv", False),
])
def test_a_campaign_folder_is_written_only_where_a_campaign_writes(name, written):
    # what a campaign folder holds, typed in: run data in each written format and its partial file, the
    # sidecar, the three CAN logs, campaign.json and the lock; a workbook (read, never written) is not among them
    assert in_campaign(Path(name)) is written
