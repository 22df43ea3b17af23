import json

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
