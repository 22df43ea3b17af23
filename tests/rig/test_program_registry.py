"""The bench programs are registry entries: the paper's tests at Section 4.1's conditions, and a new program one module.

The new program is the worked example of docs/adding-a-program.md, read from the page itself,
registered with its one table line and run through the twin, the read-off, the dyno sheet and
the fit, so that the page cannot drift from the code. Its numbers are checked against the speed
it was asked for and against a sinusoidal damping run through mid-stroke at the same speed.
"""

from __future__ import annotations

import importlib.util
import json
import math
import re
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from refusals import cli_refusal, refuses

from isu_bench.rig.can.codec import Codec
from isu_bench.rig.can.errors import ProtocolError
from isu_bench.rig.errors import ProgramError
from isu_bench.rig.programs import registry
from isu_bench.rig.readoff import mid_stroke_force
from isu_bench.rig.campaign import run_paths
from isu_bench.rig.runfiles.reader import read_run

DOC = Path(__file__).resolve().parents[2] / "docs" / "adding-a-program.md"


def test_the_paper_plans_hold_the_tests_of_section_4_1():
    # Section 4.1: 4 oil temperatures x 6 currents; 4 main pre-charges x 4 frequencies; a valve run per temperature
    assert registry.names() == ("damping", "stiffness", "valve")
    assert registry.plans() == ("damping", "stiffness", "valve", "paper")
    assert [len(registry.get(name).plan()) for name in registry.names()] == [24, 16, 4]
    paper = registry.plan_for("paper")
    assert len(paper) == 44 and len({spec.stem for spec in paper}) == 44
    assert [spec.program for spec in paper] == ["damping"] * 24 + ["stiffness"] * 16 + ["valve"] * 4


def test_what_each_program_measures_and_which_columns_mark_its_files():
    assert registry.measuring("damper") == ("damping",)
    assert registry.measuring("spring") == ("stiffness",)
    assert registry.measuring("valve") == ("valve",)
    assert registry.infer(["time_s", "opening_mm", "dp_MPa"]) == "valve"
    assert registry.infer(["time_s", "stroke_mm", "force_kN"]) == registry.DEFAULT == "damping"


def test_a_program_that_is_not_registered_is_refused_naming_the_valid_ones():
    with refuses(ProgramError, "'bogus'", "damping", "stiffness", "valve") as exc:
        registry.get("bogus")
    assert exc.value.condition == "program"
    with pytest.raises(ProgramError) as exc:
        registry.plan_for("valve", currents=[0.5])
    assert exc.value.condition == "currents"


def test_every_programs_sample_messages_carry_its_run_columns():
    codec = Codec()
    for name in registry.names():
        program = registry.get(name)
        carried = {c for frame in codec.sample_frames[name] for c in frame.signals}
        assert [f.message.name for f in codec.sample_frames[name]] == list(program.sample_frames)
        assert carried == set(program.columns) - {"time_s"}, name


@pytest.fixture
def constant_velocity(monkeypatch, tmp_path):
    """The page's example module, imported, and its one line in the registry's table."""
    code = re.search(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), re.S).group(1)
    path = tmp_path / "constant_velocity.py"
    path.write_text(code, encoding="utf-8")
    name = "isu_bench_docs_constant_velocity"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, name, module)
    spec.loader.exec_module(module)
    monkeypatch.setitem(registry.PROGRAMS, "constant-velocity", name)
    return module


def test_the_documented_constant_velocity_program_runs_through_twin_dyno_sheet_and_fit(constant_velocity, tmp_path, cli,
                                                                                     capsys):
    cv, sine = tmp_path / "cv", tmp_path / "sine"
    ideal = ("--noise", "0", "--thermal", "ideal", "--rate-hz", "500", "--temperature-c", "50")
    assert cli("rig", "simulate", "--program", "constant-velocity", *ideal, "--current-a", "0.5", "--current-a", "1",
               "--cycles", "4", "--out", cv) == 0
    runs = sorted((read_run(p) for p in run_paths([cv])), key=lambda r: r.meta["current_A"])
    assert [r.program for r in runs] == ["constant-velocity"] * 2
    f = runs[1].meta["frequency_Hz"]
    t, x = runs[1].data.time_s.to_numpy(), runs[1].data.stroke_mm.to_numpy() * 1e-3
    v = np.gradient(x, t)
    plateau = (t > 1 / f) & (np.abs(x) < 0.5 * 0.08)
    assert np.median(np.abs(v[plateau])) == pytest.approx(0.5, rel=2e-3)  # the plan's default speed, 0.5 m/s
    # through mid-stroke at 0.5 m/s the half difference is the damping run's at the same speed and frequency
    amplitude = 0.5 / (2 * math.pi * f) * 1e3
    assert cli("rig", "simulate", "--program", "damping", *ideal, "--current-a", "1", "--frequency-hz", repr(f),
               "--amplitude-mm", f"{amplitude:.6f}", "--cycles", "4", "--out", sine) == 0
    (reference,) = [read_run(p) for p in run_paths([sine])]
    readings = [mid_stroke_force(r.data.time_s, r.data.stroke_mm, r.data.force_kN, frequency=f).damping_force
                for r in (runs[1], reference)]
    assert readings[0] == pytest.approx(readings[1], rel=0.01)
    # Table 9's read-off is the sinusoidal test's: it reads none of these runs
    capsys.readouterr()
    cli_refusal(cli("rig", "readoff", cv), capsys.readouterr().err, "damping")
    # its runs measure the damper: the dyno sheet and every damper model take them unchanged
    assert cli("identify", "characterize", cv, "--out", tmp_path / "sheet") == 0
    peaks = pd.read_csv(tmp_path / "sheet" / "peak_force.csv")
    assert len(peaks) == 4 and set(peaks.direction) == {"compression", "rebound"}
    assert cli("identify", "fit", cv, "--out", tmp_path / "fit.json", "--quiet") == 0
    fit = json.loads((tmp_path / "fit.json").read_text())
    assert fit["damper"]["model"] == "isu-vane"
    cell = next(c for c in fit["damper"]["cells"] if c["current_A"] == 1.0)
    assert cell["peak_speed_m_s"] == pytest.approx(0.5, rel=1e-3)  # the program's centre speed, not 2 pi f A
    assert cell["force_N"] == pytest.approx(cell["force_N_measured"], rel=0.01)
    assert cell["force_N_measured"] == pytest.approx(readings[0] * 1e3, rel=1e-3)
    # over CAN a program is the DBC's value: this one is refused, naming those the bus carries
    with refuses(ProtocolError, "constant-velocity", "damping"):
        Codec().encode_setup(constant_velocity.PROGRAM.plan(temperatures=[50], currents=[1])[0])
