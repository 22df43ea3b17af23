"""A tampered fit.json: refused in one line naming the JSON path, or, when it validates, read by the tables and the report.

Two fits are made once (an ISU's, vane layout; a road damper's dyno file, generic layout). Each
case of a hostile user's tampering is checked as a plain command; then hypothesis mutates the
documents at random (deletions, nulls, strings for numbers, extreme numbers, empty and
shortened lists, extra keys): a document the reader accepts must give every table and the
report (exit 0); one it refuses is refused in one line that names the file and a JSON path.
"""

from __future__ import annotations

import copy
import io
import json
import random
from pathlib import Path

import pytest
from refusals import assert_names, refuses
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from isu_bench.cli import main
from isu_bench.identify.errors import FitFileError
from isu_bench.identify.io.fitfile import MAX_DEPTH, json_path, locate_input, read_fit
from isu_bench.rig.errors import RunFileError


@pytest.fixture(scope="module")
def fits(tiny_fits):
    return tiny_fits


def run(capsys, *argv) -> tuple[int, str]:
    code = main([str(a) for a in argv])
    return code, capsys.readouterr().err


def refused_in_one_line(capsys, fit: Path, out: Path) -> str:
    code, err = run(capsys, "identify", "tables", fit, "--out", out)
    assert code == 2 and err.count("\n") == 1 and err.startswith("isu: error: ") and str(fit) in err, err
    assert not out.exists()
    return err


def tampered(path: Path, doc) -> Path:
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return path


def without(doc, *keys):
    d = copy.deepcopy(doc)
    target = d
    for k in keys[:-1]:
        target = target[k]
    del target[keys[-1]]
    return d


def with_value(doc, value, *keys):
    d = copy.deepcopy(doc)
    target = d
    for k in keys[:-1]:
        target = target[k]
    target[keys[-1]] = value
    return d


# --- each case of the review, as a plain command ----------------------------------------------------------------
CASES = [
    (lambda d, p: without(d, "created"), '$: missing key "created"'),
    (lambda d, p: without(d, "unit"), '$: missing key "unit"'),
    (lambda d, p: without(d, "conditioning"), '$: missing key "conditioning"'),
    (lambda d, p: without(d, "notes"), '$: missing key "notes"'),
    (lambda d, p: without(d, "reading"), '$: missing key "reading"'),
    (lambda d, p: without(d, "spring"), '$: missing key "spring"'),
    (lambda d, p: with_value(d, None, "damper"), "$.unit"),  # a vane damper's unit stays: null damper is valid, see below
    (lambda d, p: with_value(d, "x", "damper"), "$.damper: a string"),
    (lambda d, p: with_value(d, [], "valve"), "$.valve: a list"),
    (lambda d, p: with_value(d, None, "context"), "$.context: null where an object belongs"),
    (lambda d, p: without(d, "parameters", p, "symbol"), f'$.parameters["{"{p}"}"]: missing key "symbol"'),
    (lambda d, p: with_value(d, "12", "parameters", p, "value"), f'$.parameters["{"{p}"}"].value: a string "12"'),
    (lambda d, p: with_value(d, 10 ** 400, "parameters", p, "value"), "a number literal of 401 characters"),
    (lambda d, p: without(d, "provenance", "inputs", 0, "sha256"), '$.provenance.inputs[0]: missing key "sha256"'),
    (lambda d, p: without(d, "provenance", "inputs", 0, "path"), '$.provenance.inputs[0]: missing key "path"'),
    (lambda d, p: with_value(d, "yesterday", "created"), '$.created: a string "yesterday" does not match'),
    (lambda d, p: with_value(d, 1e300, "damper", "statistics", "rmse"), "$.damper.statistics.rmse: a number 1e+300 is out of range"),
    (lambda d, p: with_value(d, {"surprise": 1}, "valve", "openings_mm") if d["valve"]["source"] != "valve runs"
     else with_value(d, 1, "valve", "surprise"), '$.valve: unexpected key "surprise"'),
    (lambda d, p: with_value(d, ["c_w[99C]"], "valve", "parameters"), "$.valve.parameters[0]: names the parameter"),
]


@pytest.mark.parametrize("k", range(len(CASES)))
def test_each_tampering_is_refused_in_one_line_naming_the_json_path(fits, tmp_path, capsys, k):
    change, said = CASES[k]
    doc = json.loads(fits["vane"].read_text())
    name = next(iter(doc["parameters"]))
    fit = tampered(tmp_path / "fit.json", change(doc, name))
    if "$.unit" == said:  # damper null: valid (a fit of valve runs alone); the tables and report read it
        assert run(capsys, "identify", "tables", fit, "--out", tmp_path / "t")[0] == 0
        return
    err = refused_in_one_line(capsys, fit, tmp_path / "t")
    assert said.replace('"{p}"', json.dumps(name)) in err, err


@pytest.mark.parametrize("text, said", [
    ("[" * 200_000 + "]" * 200_000, ("nested", f"{MAX_DEPTH} levels")),
    ('{"schema": "isu-bench-fit", "x": ' + "9" * 5000 + "}", ("number literal", "5,000 characters")),
    ('{"schema": "isu-bench-fit", "x": 1.' + "5" * 5000 + "}", ("number literal", "5,002 characters")),
    ('{"schema": "isu-bench-fit", "schema_version": 3, "x": NaN}', ("NaN",)),
    ('{"a": "' + "[" * 100_000 + '"}', ("isu-bench fit file",)),  # brackets inside a string are text
])
def test_deep_nesting_and_huge_literals_are_refused_before_parsing(tmp_path, capsys, text, said):
    fit = tampered(tmp_path / "fit.json", text)
    with refuses(FitFileError, str(fit), *said):
        read_fit(fit)
    assert_names(refused_in_one_line(capsys, fit, tmp_path / "t"), *said)


def test_a_fifo_is_refused_at_once(tmp_path, capsys):
    import os

    fifo = tmp_path / "fit.json"
    os.mkfifo(fifo)
    with refuses(RunFileError, str(fifo), "FIFO", "regular file"):
        read_fit(fifo)


def test_json_paths_are_written_as_jsonpath():
    assert json_path(["damper", "groups", 0, "setting"]) == "$.damper.groups[0].setting"
    assert json_path(["parameters", "c_w[30C]", "value"]) == '$.parameters["c_w[30C]"].value'


# --- an input outside fit.json's folder is not read, whatever its hash ----------------------------------------
def test_an_input_outside_the_fit_folder_is_not_read_even_when_its_hash_matches(fits, tmp_path, capsys):
    doc = json.loads(fits["generic"].read_text())
    entry = doc["provenance"]["inputs"][0]
    source = fits["generic"].parent / entry["from_fit"]
    outside = tmp_path / "elsewhere" / source.name
    outside.parent.mkdir()
    outside.write_bytes(source.read_bytes())  # the same bytes: the hash matches
    folder = tmp_path / "fitdir"
    folder.mkdir()
    entry["from_fit"] = f"../elsewhere/{source.name}"
    entry["path"] = str(outside)
    doc["reading"]["flags"] = [dict(f, path=str(outside)) for f in doc["reading"]["flags"]]
    for c in doc["conditioning"]["runs"]:
        c["path"] = str(outside)
    fit = tampered(folder / "fit.json", doc)
    found, why = locate_input(entry, fit)
    assert found is None and "outside fit.json's folder" in why
    assert run(capsys, "report", fit, "--out", folder / "report", "--quiet")[0] == 0
    html = (folder / "report" / "index.html").read_text()
    assert f"{source.name}: not drawn from its file (its path leads outside fit.json" in html
    assert not (folder / "report" / "figures" / "conditioning.png").exists()


# --- random tampering ---------------------------------------------------------------------------------------------
ODD = [None, "", "12", "<script>alert(1)</script>", 0, -1, 0.0, 1.5, -2.5e-300, 1e15, -1e15, 3e15, True, [], {},
       [None], ["x"], [1.0, None], {"x": 1}, 10 ** 20]
SAME_KIND = {  # values of the node's own JSON type: the mutations that keep a document valid as often as not
    "integer": [0, 1, 3, 10 ** 9],
    "number": [0.0, -1.0, 1e-300, -7.5, 1e14, -1e14, 2.0, 1e15],
    "string": ["", "x", "<script>alert(1)</script> | **b** [l](http://x)", "0A", "compression", "é" * 300],
    "bool": [True, False],
    "list": [[]],
}


def _kind(node) -> str | None:
    if isinstance(node, bool):
        return "bool"
    if isinstance(node, int):
        return "integer"
    if isinstance(node, float):
        return "number"
    return {str: "string", list: "list"}.get(type(node))


@st.composite
def mutations(draw, doc, *, gentle=False):
    """A document changed at 1 to 3 places, each found by walking down from the root to a random depth.

    The walk and the choices use a generator seeded by the number hypothesis draws (hypothesis'
    own choices favour the first key and the shallowest depth, which would leave most of the
    document unvisited). ``gentle`` keeps each value's JSON type (a document that stays valid
    more often than not: the report's property needs documents that the reader accepts).
    """
    rnd = random.Random(draw(st.integers(0, 2 ** 32 - 1)))
    doc = copy.deepcopy(doc)
    for _ in range(rnd.randint(1, 3)):
        parent, key, node = None, None, doc
        depth = rnd.randint(2, 10)
        while isinstance(node, (dict, list)) and node and depth:
            keys = list(node) if isinstance(node, dict) else list(range(len(node)))
            parent, key = node, rnd.choice(keys)
            node, depth = parent[key], depth - 1
        if parent is None:
            continue
        action = "same kind" if gentle else rnd.choice(["delete", "replace", "shorten", "extra", "same kind", "same kind",
                                                         "same kind"])
        if action == "same kind" and _kind(node):
            parent[key] = copy.deepcopy(rnd.choice(SAME_KIND[_kind(node)]))
        elif action == "delete" and isinstance(parent, dict):
            del parent[key]
        elif action == "shorten" and isinstance(node, list):
            parent[key] = node[: rnd.randint(0, max(0, len(node) - 1))]
        elif action == "extra" and isinstance(node, dict):
            node["unexpected"] = 1
        elif not gentle:
            parent[key] = copy.deepcopy(rnd.choice(ODD))
    return doc


def _check(fit_path: Path, doc, out: Path, capsys, *, report: bool):
    fit = tampered(fit_path, doc)
    try:
        read_fit(fit)
    except FitFileError as exc:  # refused: one line, naming the file and a place in it
        text = str(exc)
        assert "\n" not in text and str(fit) in text and ("$" in text or "line" in text), text
        code, err = run(capsys, "identify", "tables", fit, "--out", out / "tables")
        assert code == 2 and err.count("\n") == 1, err
        return "refused"
    code, err = run(capsys, "identify", "tables", fit, "--out", out / "tables", "--quiet")
    assert code == 0, err
    if report:
        code, err = run(capsys, "report", fit, "--out", out / "report", "--quiet")
        assert code == 0, err
    return "read"


def _quick_png(fig, path):
    """The figures drawn in full at a thumbnail's resolution (the property is that nothing raises)."""
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=12)
    plt.close(fig)
    return buf.getvalue()


@pytest.mark.parametrize("layout", ["vane", "generic"])
def test_a_randomly_tampered_fit_is_read_whole_or_refused_in_one_line(fits, tmp_path_factory, capsys, layout):
    doc = json.loads(fits[layout].read_text())
    seen = []

    @settings(max_examples=30, suppress_health_check=list(HealthCheck))
    @given(mutations(doc))
    def check(changed):
        out = tmp_path_factory.mktemp("t")
        seen.append(_check(fits[layout].parent / "fit.tampered.json", changed, out, capsys, report=False))

    check()
    assert {"read", "refused"} <= set(seen)  # the mutations reach both sides of the schema


@pytest.mark.parametrize("layout", ["vane", "generic"])
def test_a_randomly_tampered_fit_that_validates_gives_its_report(fits, tmp_path_factory, capsys, monkeypatch, layout):
    from isu_bench.reports import figures

    monkeypatch.setattr(figures, "save", _quick_png)
    doc = json.loads(fits[layout].read_text())
    seen = []

    @settings(max_examples=6, suppress_health_check=list(HealthCheck))
    @given(mutations(doc, gentle=True))
    def check(changed):
        out = tmp_path_factory.mktemp("r")
        seen.append(_check(fits[layout].parent / "fit.tampered.json", changed, out, capsys, report=True))

    check()
    assert seen.count("read") >= 2
