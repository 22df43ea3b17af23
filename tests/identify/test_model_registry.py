"""The model registry's contract: every entry is complete, and a new damper model is one module and one table line.

The new model here is a linear damper per direction (F = c v), written as the registry's notes
say a generic damper law is written, registered with its one line, and fitted to a damper whose
force is known: 2 kN s/m, a 40 N gas force and a 25 N Coulomb friction, sampled as a dyno would.
"""

from __future__ import annotations

import json
import math
import sys
import types

import numpy as np
import pandas as pd
import pytest
from refusals import refuses

from isu_bench.identify.fit import FitSettings, fit_runs
from isu_bench.identify.models import registry
from isu_bench.identify.models.generic import DamperLaw, GenericDamperEstimator, all_parameters, residual_for
from isu_bench.identify.models.generic_summary import generic_section

C, GAS, FRICTION = 2000.0, 40.0, 25.0  # N s/m, N, N


def test_every_entry_keeps_the_contract():
    for name in registry.names():
        model = registry.get(name)
        kind, _ = registry.MODULES[name]
        assert model.name == name and model.kind == kind and model.kind in registry.KINDS
        assert model.program_names() and hasattr(model.estimator, "from_context") and callable(model.summary)
        definition = model.definition()
        json.dumps(definition, allow_nan=False)  # plain JSON
        assert [p["symbol"] for p in definition["parameters"]] == [p.symbol for p in model.parameters]
        for text in (definition["title"], definition["description"], definition["equation"]):
            assert not any(mark in text for mark in (":meth:", ":class:", ":func:", ":mod:", "``", "**")), name
    assert registry.model_choices() == ("auto", "isu-vane", "piecewise", "digressive", "lag", "maxwell", "bouc-wen",
                                        "spencer")
    assert [n for n in registry.names("damper") if registry.get(n).dynamic] == ["lag", "maxwell", "bouc-wen", "spencer"]


def test_a_model_that_needs_a_unit_is_refused_without_one_naming_those_that_do_not():
    with refuses(LookupError, "--model isu-vane", "--unit", "piecewise", "digressive", "auto"):
        registry.dampers("isu-vane", unit_given=False)
    assert [m.name for m in registry.dampers(None, unit_given=False)] == ["piecewise", "digressive"]
    assert [m.name for m in registry.dampers("auto", unit_given=False)] == ["piecewise", "digressive", "lag", "maxwell",
                                                                            "bouc-wen", "spencer"]
    assert [m.name for m in registry.dampers(None, unit_given=True)] == ["isu-vane"]


def _linear_module() -> types.ModuleType:
    law = DamperLaw(
        parameters=(registry.ParameterInfo("c", "N s/m", "linear damping coefficient", 0.0, 1e7),),
        force=lambda u, p: p["c"] * u, candidates=lambda u_max: [{}],
        basis=lambda u, nonlinear: (np.column_stack([u]), ("c",)),
    )
    residual = residual_for(law)

    class LinearEstimator(GenericDamperEstimator):
        def __init__(self, **settings):
            super().__init__("linear", law, residual, **settings)

    module = types.ModuleType("isu_bench_test_linear_model")
    module.MODEL = registry.Model(name="linear", kind="damper", title="linear damper per direction",
                                  description="A damper whose force is proportional to the stroke velocity.",
                                  equation="f(|v|) = c |v| per direction; + F_0 + k x + F_c tanh(v/v_s)",
                                  parameters=all_parameters(law), estimator=LinearEstimator, summary=generic_section)
    return module


@pytest.fixture
def linear(monkeypatch):
    module = _linear_module()
    monkeypatch.setitem(sys.modules, module.__name__, module)
    monkeypatch.setitem(registry.MODULES, "linear", ("damper", module.__name__))
    return module


@pytest.fixture(scope="module")
def dyno_file(tmp_path_factory):
    """A 1 Hz, +-20 mm run at 500 Hz: F = C v + GAS + FRICTION tanh(v / 5 mm/s), 3 N of load cell noise."""
    t = np.arange(0, 12, 1 / 500)
    x = 0.02 * np.sin(2 * np.pi * t)
    v = 0.02 * 2 * np.pi * np.cos(2 * np.pi * t)
    F = C * v + GAS + FRICTION * np.tanh(v / 0.005) + np.random.default_rng(1).normal(0, 3.0, t.size)
    path = tmp_path_factory.mktemp("linear") / "run.csv"
    pd.DataFrame({"time_s": t, "stroke_mm": x * 1e3, "force_kN": F / 1e3}).to_csv(path, index=False)
    return path


def test_a_new_model_is_one_module_and_one_line_and_the_fit_treats_it_like_every_other(linear, dyno_file):
    result = fit_runs([dyno_file], unit=None, settings=FitSettings(model="linear"))
    params = result.parameters
    assert result["damper"]["model"] == "linear" and result["damper"]["layout"] == "generic"
    for direction in ("c", "r"):
        assert params[f"c_{direction}"].value == pytest.approx(C, rel=0.01)
    assert params["F_0"].value == pytest.approx(GAS, abs=2.0) and params["F_c"].value == pytest.approx(FRICTION, rel=0.1)
    assert result["method"]["damper"]["title"] == "linear damper per direction"
    # the engineering quantities of a linear damper with Coulomb friction: c + 4 F_c / (pi V)
    (group,) = result["damper"]["engineering"]["groups"]
    V = group["peak_speed_m_s"]
    assert V == pytest.approx(0.04 * math.pi, rel=0.01)
    assert group["equivalent_damping"]["value"] == pytest.approx(C + 4 * FRICTION / (math.pi * V), rel=0.01)
    # auto compares it with the registry's other damper models
    auto = fit_runs([dyno_file], unit=None, settings=FitSettings(model="auto"))
    assert {m["name"] for m in auto["models"]} == {"piecewise", "digressive", "linear"}
