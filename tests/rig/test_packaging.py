"""The installed package: shipped data found by importlib.resources, units by name, no machine paths in what is written."""

import fnmatch
import json
import shutil
import subprocess
import sys
import tomllib
from importlib import metadata
from pathlib import Path

import pytest
from refusals import cli_refusal, refuses

import isu_bench
from isu_bench.rig import layout
from isu_bench.rig.errors import UnitFileError
from isu_bench.rig.unit import load_unit, unit_reference

REPO = Path(__file__).resolve().parents[2]


def run_isu(*args, cwd):
    return subprocess.run([sys.executable, "-m", "isu_bench", *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=120)


def _setuptools_config() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]


def _folder_of(package: str, package_dir: dict) -> Path:
    """The repository folder setuptools takes a package from (the longest package-dir prefix wins)."""
    head = max((k for k in package_dir if package == k or package.startswith(k + ".")), key=len)
    return REPO / package_dir[head] / Path(*package[len(head):].lstrip(".").split(".")) if package != head \
        else REPO / package_dir[head]


def test_one_import_package_and_every_folder_of_it_is_listed():
    config = _setuptools_config()
    packages, package_dir = config["packages"], config["package-dir"]
    assert {p.split(".")[0] for p in packages} == {"isu_bench"}
    listed = {_folder_of(p, package_dir) for p in packages}
    roots = {REPO / d for d in package_dir.values()}
    folders = {d for r in roots for d in [r, *r.rglob("*")] if d.is_dir() and "__pycache__" not in d.parts}
    assert listed == folders


def test_every_shipped_data_file_is_declared_package_data():
    config = _setuptools_config()
    patterns, package_dir = config["package-data"], config["package-dir"]
    by_folder = {_folder_of(p, package_dir): p for p in config["packages"]}
    files = [p for p in (REPO / "rig" / "data").rglob("*") if p.is_file() and "__pycache__" not in p.parts]
    assert {p.parent.name for p in files} == {"paper", "units", "schemas"}
    for path in files:
        package = by_folder[path.parent]
        globs = patterns.get(package, []) + patterns.get("*", [])
        assert any(fnmatch.fnmatch(path.name, g) for g in globs), f"{path.relative_to(REPO)} would not ship"


def test_rig_and_the_cli_name_no_top_level_datasets_folder():
    for path in [*(REPO / "rig").rglob("*.py"), *(REPO / "isu_bench").rglob("*.py")]:
        text = path.read_text()
        assert "datasets/paper" not in text and "datasets/units" not in text and '"datasets"' not in text, path


def test_shipped_units_load_by_name():
    assert layout.shipped_units() == ("yang2016", "yang2016-base", "yang2016-physical")
    assert load_unit("yang2016-physical").shipped == "yang2016-physical"
    unit = load_unit("yang2016")
    assert unit.shipped == "yang2016" and unit.sha256 == load_unit().sha256
    assert unit.sha256 == __import__("hashlib").sha256((REPO / "rig/data/units/yang2016.toml").read_bytes()).hexdigest()
    # the same file named by its path is the shipped unit too
    assert load_unit(REPO / "rig/data/units/yang2016.toml").shipped == "yang2016"
    with refuses(UnitFileError, "yang2016-base", "[damper.coefficients]"):  # the calibration's input, by name
        load_unit("yang2016-base")


@pytest.mark.parametrize("given, named", [("yang2017", "'yang2017'"), ("nope.toml", "nope.toml")])
def test_a_bad_unit_is_one_line_listing_the_shipped_names(tmp_path, isu_at, given, named):
    code, _, err = isu_at(tmp_path, "rig", "simulate", "--program", "valve", "--temperature-c", "30", "--unit", given,
                          "--out", "x")
    cli_refusal(code, err, named, "yang2016, yang2016-base, yang2016-physical")
    assert not (tmp_path / "x").exists()


def test_unit_reference_names_a_users_file_relative_to_the_folder(tmp_path):
    (tmp_path / "units").mkdir()
    shutil.copy(REPO / "rig/data/units/yang2016.toml", tmp_path / "units" / "mine.toml")
    unit = load_unit(tmp_path / "units" / "mine.toml")
    assert unit.shipped is None
    assert unit_reference(unit, tmp_path / "runs" / "a") == {"name": "yang2016", "sha256": unit.sha256,
                                                             "file": "../../units/mine.toml"}
    assert unit_reference(load_unit(), tmp_path) == {"name": "yang2016", "sha256": unit.sha256, "file": None}


def test_version_prints_the_installed_version(tmp_path):
    result = run_isu("--version", cwd=tmp_path)
    assert result.returncode == 0 and result.stdout.strip() == f"isu-bench {metadata.version('isu-bench')}"
    assert metadata.version("isu-bench") == isu_bench.__version__


def test_nothing_written_holds_an_absolute_path_of_the_machine(tmp_path, isu_at):
    """Runs simulated and recorded over CAN with a user's unit file, from relative paths: no absolute path in any file."""
    (tmp_path / "units").mkdir()
    shutil.copy(REPO / "rig/data/units/yang2016.toml", tmp_path / "units" / "mine.toml")
    steps = [
        ("rig", "simulate", "--program", "valve", "--temperature-c", "30", "--unit", "units/mine.toml", "--out", "sim"),
        ("rig", "simulate", "--program", "damping", "--temperature-c", "30", "--current-a", "0", "--cycles", "2",
         "--format", "parquet", "--out", "sim_p"),
        ("rig", "session", "--program", "damping", "--temperature-c", "30", "--current-a", "0", "--cycles", "2", "--fast",
         "--unit", "units/mine.toml", "--out", "can"),
    ]
    for argv in steps:
        code, _, err = isu_at(tmp_path, *argv)
        assert code == 0, err
    machine = {str(tmp_path), str(tmp_path.resolve()), str(Path.home()), str(REPO), sys.prefix}
    written = [p for d in ("sim", "sim_p", "can") for p in (tmp_path / d).iterdir() if p.is_file()]
    assert len(written) >= 9
    for path in written:
        text = path.read_bytes().decode("latin-1")
        for prefix in machine:
            assert prefix not in text, f"{path.name} holds {prefix}"
    meta = json.loads((tmp_path / "sim" / "valve_T030C.json").read_text())
    assert (meta["unit_name"], meta["unit_file"]) == ("yang2016", "../units/mine.toml")
    camp = json.loads((tmp_path / "can" / "campaign.json").read_text())
    assert camp["unit_file"] == "../units/mine.toml" and camp["unit_sha256"] == meta["unit_sha256"]
    shipped = json.loads((tmp_path / "sim_p" / "campaign.json").read_text())
    assert (shipped["unit_name"], shipped["unit_file"]) == ("yang2016", None)
