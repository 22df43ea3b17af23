import json
import sys
from pathlib import Path

import pytest

from isu_bench.cli import main


@pytest.fixture(scope="session")
def small_fit(tmp_path_factory):
    """A small campaign (2 temperatures x 3 currents, 3 cycles; valve runs at 2 temperatures), fitted."""
    root = tmp_path_factory.mktemp("report")
    runs = root / "runs"
    assert main(["rig", "simulate", "--program", "damping", "--out", str(runs), "--temperature-c", "30", "--temperature-c", "80",
                 "--current-a", "0", "--current-a", "0.8", "--current-a", "1.2", "--cycles", "3"]) == 0
    assert main(["rig", "simulate", "--program", "valve", "--out", str(runs), "--temperature-c", "30", "--temperature-c", "80"]) == 0
    fit = root / "fit.json"
    assert main(["identify", "fit", str(runs), "--out", str(fit)]) == 0
    return {"root": root, "runs": runs, "fit": fit, "data": json.loads(fit.read_text())}


@pytest.fixture(scope="session")
def tiny_fits(tmp_path_factory):
    """fit.json of an ISU (1 temperature, 2 currents, a valve run) and of one dyno file (generic layout), beside their runs.

    The dyno file's setting is markup (HTML, a table pipe, emphasis): the report must show it as text.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fixtures"))
    import dyno  # tests/fixtures/dyno.py

    root = tmp_path_factory.mktemp("tiny")
    isu = root / "isu"
    assert main(["rig", "simulate", "--program", "damping", "--out", str(isu / "runs"), "--temperature-c", "30",
                 "--current-a", "0", "--current-a", "1.2", "--cycles", "3", "--quiet"]) == 0
    assert main(["rig", "simulate", "--program", "valve", "--out", str(isu / "runs"), "--temperature-c", "30", "--quiet"]) == 0
    assert main(["identify", "fit", str(isu / "runs"), "--out", str(isu / "fit.json"), "--quiet"]) == 0
    bench = root / "dyno"
    f = dyno.make_file(dyno.DynoRun("dyno_2Hz", 2.0, steady_cycles=6), bench)
    assert main(["identify", "fit", str(f.path), *dyno.COLUMNS, "--flip", "stroke", "--setting", MARKUP,
                 "--model", "piecewise", "--out", str(bench / "fit.json"), "--quiet"]) == 0
    return {"vane": isu / "fit.json", "generic": bench / "fit.json"}


MARKUP = "<script>alert(1)</script> | **bold** _it_ `code` [link](http://example.com)"
