"""Every sidecar and campaign.json the tool writes validates against the shipped JSON Schemas, whose every key is documented."""

import json
import re
from pathlib import Path

import jsonschema
import pytest
from refusals import refuses

from isu_bench.rig.campaign import set_aside
from isu_bench.rig.can.client import RigClient
from isu_bench.rig.can.errors import RigFault
from isu_bench.rig.can.node import Interlocks, RigNode
from isu_bench.rig.can.session import run_session
from isu_bench.rig.can.transport import in_process_rig
from isu_bench.rig.errors import RunFileError
from isu_bench.rig.model import Isu
from isu_bench.rig.campaign import new_campaign
from isu_bench.rig.layout import load_schema
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.runfiles.sidecar import sidecar_for
from isu_bench.rig.runfiles.writer import RunWriter
from isu_bench.rig.unit import load_unit

REPO = Path(__file__).resolve().parents[2]
SIDECAR, CAMPAIGN = load_schema("run-sidecar"), load_schema("campaign")


def validator(schema):
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


def check_folder(folder: Path) -> int:
    """Validate every JSON file of a campaign folder; how many were checked."""
    files = sorted(folder.glob("*.json"))
    for path in files:
        doc = json.loads(path.read_text())
        errors = list(validator(CAMPAIGN if path.name == "campaign.json" else SIDECAR).iter_errors(doc))
        assert not errors, f"{path.name}: " + "; ".join(f"{list(e.absolute_path)}: {e.message}" for e in errors[:3])
    return len(files)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """Folders of everything the tool writes: simulate (both formats, every program), CAN sessions, resumes."""
    from isu_bench.cli import main

    root = tmp_path_factory.mktemp("written")
    cli = lambda *a: main([str(x) for x in a])  # noqa: E731
    small = ("--temperature-c", "30", "--cycles", "2")
    assert cli("rig", "simulate", "--program", "valve", "--temperature-c", "30", "--out", root / "sim") == 0
    assert cli("rig", "simulate", "--program", "stiffness", "--precharge-main-mpa", "7.1", "--frequency-hz", "1.952", "--cycles", "2",
               "--out", root / "sim") == 0
    assert cli("rig", "simulate", "--program", "damping", *small, "--current-a", "0", "--current-a", "1.2", "--format", "parquet",
               "--out", root / "sim_parquet") == 0
    # a resume: one run cut (set aside as damaged), one marked incomplete (set aside as incomplete)
    parquet = sorted((root / "sim_parquet").glob("*.parquet"))
    parquet[0].write_bytes(parquet[0].read_bytes()[:-10])
    side = parquet[1].with_suffix(".json")
    side.write_text(json.dumps({**json.loads(side.read_text()), "complete": False}))
    assert cli("rig", "simulate", "--program", "damping", *small, "--current-a", "0", "--current-a", "1.2", "--format", "parquet",
               "--out", root / "sim_parquet") == 0
    for fmt in ("csv", "parquet"):
        assert cli("rig", "session", "--program", "damping", *small, "--current-a", "0", "--fast", "--format", fmt,
                   "--out", root / f"can_{fmt}") == 0
    assert cli("rig", "session", "--program", "valve", "--temperature-c", "30", "--fast", "--out", root / "can_csv") == 0
    # a run stopped by the rig's over-travel trip, then the session resumed without it
    isu, plan = Isu(load_unit()), damping_plan(temperatures=[30], currents=[0.5], cycles=2)
    with in_process_rig(RigNode(isu, interlocks=Interlocks(-40.0, 40.0, 30.0))) as bus:
        with pytest.raises(RigFault):
            run_session(RigClient(bus, rig_timeout_s=0.5), isu.unit, plan, root / "can_fault", fast=True, progress=False)
    with in_process_rig(RigNode(isu)) as bus:
        run_session(RigClient(bus, rig_timeout_s=0.5), isu.unit, plan, root / "can_fault", fast=True, progress=False)
    # a recording killed mid-run (its .part and its first sidecar), recovered by the next attempt
    for fmt in ("csv", "parquet"):
        folder = root / f"killed_{fmt}"
        meta = sidecar_for(plan[0].conditions(), unit=isu.unit, seed=0, rate_hz=1000, noise=1, source="simulate",
                           directory=folder, data_format=fmt)
        w = RunWriter(folder, plan[0].stem, ["time_s", "stroke_mm", "force_kN", "temperature_C", "current_A"], meta)
        w.append({c: [0.0, 0.001] if c == "time_s" else [1.0, 2.0] for c in w.columns})
        w.flush()
        check_folder(folder)  # the sidecar written before the first sample
        campaign = new_campaign(unit=isu.unit, seed=0, source="simulate", directory=folder, data_format=fmt)
        set_aside(folder, plan[0].stem, campaign, sidecar=meta)
    return root


def test_everything_written_validates(written):
    checked = {d.name: check_folder(d) for d in sorted(written.iterdir()) if d.is_dir()}
    # campaign.json and the sidecars: of the runs, and of the attempts set aside
    assert checked == {"can_csv": 3, "can_fault": 3, "can_parquet": 2, "killed_csv": 2, "killed_parquet": 2, "sim": 3,
                       "sim_parquet": 5}
    camp = json.loads((written / "can_fault" / "campaign.json").read_text())
    assert len(camp["can_sessions"]) >= 1 and camp["set_aside"][0]["stem"].endswith(".incomplete-1")
    fault = json.loads(next((written / "can_fault").glob("*.incomplete-1.json")).read_text())["can"]["fault"]
    assert fault["code"] == "OVER_TRAVEL"
    tags = sorted(a["stem"].rsplit(".", 1)[1] for a in json.loads((written / "sim_parquet" / "campaign.json").read_text())["set_aside"])
    assert tags == ["damaged-1", "incomplete-1"]


@pytest.mark.parametrize("change, where", [
    (lambda m: m.update(unit_file="/home/someone/units/mine.toml"), "unit_file"),
    (lambda m: m.update(samples=-1), "samples"),
    (lambda m: m.pop("csv_sha256"), ""),
    (lambda m: m.update(parquet="x.parquet"), ""),
    (lambda m: m.update(surprise=1), ""),
    (lambda m: m["can"].update(frames_lost="many"), "can"),
])
def test_the_sidecar_schema_refuses_what_the_format_forbids(written, change, where):
    meta = json.loads(next((written / "can_csv").glob("damping_*.json")).read_text())
    assert validator(SIDECAR).is_valid(meta)
    change(meta)
    errors = list(validator(SIDECAR).iter_errors(meta))
    assert errors and (not where or any(where in map(str, e.absolute_path) for e in errors))


def test_the_campaign_schema_refuses_an_absolute_unit_path_and_a_run_without_its_file(written):
    camp = json.loads((written / "can_csv" / "campaign.json").read_text())
    assert validator(CAMPAIGN).is_valid(camp)
    assert not validator(CAMPAIGN).is_valid({**camp, "unit_file": "C:\\units\\mine.toml"})
    bad = json.loads(json.dumps(camp))
    del bad["runs"][0]["csv"]
    assert not validator(CAMPAIGN).is_valid(bad)


def _properties(schema, prefix=""):
    """Every (dotted key, its schema) the schema defines, $defs' objects included."""
    for key, sub in schema.get("properties", {}).items():
        yield f"{prefix}{key}", sub
        yield from _properties(sub, f"{prefix}{key}.")
        yield from _properties(sub.get("items", {}), f"{prefix}{key}[].")
    for name, sub in schema.get("$defs", {}).items():
        yield from _properties(sub, f"{prefix}{name}.")


@pytest.mark.parametrize("schema", [SIDECAR, CAMPAIGN], ids=["run-sidecar", "campaign"])
def test_every_key_is_described_in_the_schema_and_in_docs_formats(schema):
    doc = (REPO / "docs" / "formats.md").read_text()
    documented = set(re.findall(r"`([A-Za-z_0-9]+)`", doc))
    for dotted, sub in _properties(schema):
        key = dotted.rsplit(".", 1)[-1].removesuffix("[]")
        assert key in documented, f"{dotted} is not in docs/formats.md"
        assert sub.get("description"), f"{dotted} has no description in the schema"


def test_an_unknown_schema_is_named():
    with refuses(RunFileError, "'calibration'", "campaign, fit, run-sidecar"):
        load_schema("calibration")
