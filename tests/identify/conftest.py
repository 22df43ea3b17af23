"""Twin campaigns simulated once per session, and their fits."""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from isu_bench.identify.io.records import record_from_frame
from isu_bench.identify.io.fitfile import read_fit
from isu_bench.identify.tables import build_tables
from isu_bench.cli import main
from isu_bench.rig.model import Isu
from isu_bench.rig.programs import simulate
from isu_bench.rig.unit import load_unit


@pytest.fixture
def out(tmp_path):
    """An --out fit.json with a previous fit in it: what was there must survive a refusal."""
    path = tmp_path / "out" / "fit.json"
    path.parent.mkdir()
    path.write_text("previous fit\n")
    return path


@pytest.fixture(scope="session")
def unit():
    return load_unit()


@pytest.fixture(scope="session")
def cli():
    """Run ``isu`` in-process; returns its exit code."""
    return lambda *argv: main([str(a) for a in argv])


def _simulate(cli, out, program, *extra):
    assert cli("rig", "simulate", "--program", program, "--out", out, *extra) == 0
    return out


@pytest.fixture(scope="session")
def ideal_runs(tmp_path_factory, cli):
    """The paper's damping and valve programs on ideal sensors with the oil held at its set point (3 cycles a run)."""
    root = tmp_path_factory.mktemp("ideal")
    ideal = ("--noise", "0", "--thermal", "ideal")
    return (_simulate(cli, root / "damping", "damping", *ideal, "--cycles", "3"),
            _simulate(cli, root / "valve", "valve", *ideal))


@pytest.fixture(scope="session")
def ideal_fit(ideal_runs, tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("ideal_fit") / "fit.json"
    assert cli("identify", "fit", *ideal_runs, "--out", out, "--quiet") == 0
    return read_fit(out)


@pytest.fixture(scope="session")
def bench_runs(tmp_path_factory, cli):
    """The paper's campaigns as the bench records them: sensor noise, oil heating under control, 10 cycles."""
    root = tmp_path_factory.mktemp("bench")
    return _simulate(cli, root / "damping", "damping"), _simulate(cli, root / "valve", "valve")


@pytest.fixture(scope="session")
def bench_fit_path(bench_runs, tmp_path_factory, cli):
    out = tmp_path_factory.mktemp("bench_fit") / "fit.json"
    assert cli("identify", "fit", *bench_runs, "--out", out, "--quiet") == 0
    return out


@pytest.fixture(scope="session")
def bench_fit(bench_fit_path):
    return read_fit(bench_fit_path)


@pytest.fixture(scope="session")
def bench_tables(bench_fit):
    return build_tables(bench_fit)


def simulated_records(unit, plan, *, seed, noise=1.0, thermal="ideal", rate_hz=1000.0):
    """Runs simulated in memory and read through the same checks as files (no CSV round trip)."""
    isu = Isu(unit)
    records = []
    for spec in plan:
        run = simulate(isu, spec, noise=noise, seed=seed, thermal_model=thermal, rate_hz=rate_hz)
        meta = {"program": spec.program, **spec.conditions()}
        records.append(record_from_frame(pd.DataFrame(run.columns), path=f"{spec.stem}.csv", sha256="", meta=meta,
                                         program=spec.program, unit=unit))
    return records


def assert_coverage(inside: dict, errors: list, *, intervals: int, per_interval: int, seeds: int = 20):
    """Every estimate within 2 % of the truth; the truth inside 90 % of the 95 % intervals pooled, and per interval."""
    assert len(inside) == intervals
    assert max(errors) < 0.02
    pooled = np.mean([hit for hits in inside.values() for hit in hits])
    assert pooled >= 0.90, f"truth inside the 95 % interval in {100 * pooled:.1f} % of the intervals"
    for name, hits in inside.items():
        assert sum(hits) >= per_interval, f"{name}: truth inside the 95 % interval for {sum(hits)} of {seeds} seeds"


def benchmark_module(name: str):
    """A module of benchmarks/ (not an installed package), imported from its file."""
    key = f"isu_benchmarks_{name}"
    if key not in sys.modules:
        path = Path(__file__).resolve().parents[2] / "benchmarks" / f"{name}.py"
        spec = importlib.util.spec_from_file_location(key, path)
        module = importlib.util.module_from_spec(spec)
        sys.modules[key] = module
        spec.loader.exec_module(module)
    return sys.modules[key]
