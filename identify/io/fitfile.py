"""fit.json: the identification's record, what the tables and the report read.

Top-level keys (schema version ``SCHEMA_VERSION``):

- ``schema``, ``schema_version``, ``created``;
- ``parameters``: every parameter by id (``c_w[30C]``, ``F_c``, ``c_v[0.50A]``,
  ``c_v[1.000mm]``, ``c_v[1.000mm,30C]``; the spring's ``V_gas_main``, ``V_gas_sub``,
  ``m[7.1MPa,0.955Hz]``, ``F_c[7.1MPa,0.955Hz]``, ``gamma``, ``tau``) as ``{symbol, value,
  stderr, relative_stderr, ci95, unit, at_bound, initial, vary, labels, source, note}``, SI units;
- ``valve``: the valve fit (or the unit's table it fell back on), derating test, statistics;
- ``damper``: the model kept and its section's ``layout`` (``vane``: temperature bins, currents
  and their c_v, per-run results with the card read-off, Table 9's cells, the coefficients
  against temperature with the viscosity law, the coefficients at Table 4's temperatures, the
  separation's symmetry check; ``generic``: groups per setting and temperature), statistics,
  correlation matrix, identifiability, curves, cards, residual samples and their
  autocorrelation, and per group the ``engineering`` quantities (equivalent damping in N s/m,
  forces at stated speeds); every force in N, whatever the model;
- ``spring`` (null without stiffness runs): the shared gas volumes and the heights of
  Eq. (16), per condition (main pre-charge and frequency) m, F_c and the transition point
  with Eq. (11)'s reference state or the reason it is not identifiable, the stiffness table,
  the law m(f) with its chi-square test, statistics, correlation, identifiability, per-run
  results with the pressure check, force and stiffness curves, and ``loops`` (one per run:
  ``{stem, stroke_mm, force_kN}``, the model over its last cycle) for the report;
- ``method``: each model's definition (name, title, description, equation, parameters), how the
  forces were separated (in plain words), which data pinned the scale, which spring the damper
  fit took out, the solver;
- ``warnings``, ``notes``;
- ``provenance``: input files with SHA-256, the unit file, package versions, the command.

Reading is checked in three steps, each refusal one line that names the file, the place (a
JSON path such as ``$.damper.groups[0].setting``) and what would be valid:

1. the text before it is parsed: a regular file within the input size limit
   (:func:`isu_bench.rig.fileio.check_input`), UTF-8, nested at most
   ``MAX_DEPTH`` deep, no number literal longer than ``MAX_LITERAL`` characters, no NaN or
   Infinity (fit.json is strict JSON);
2. the shipped JSON Schema (``rig/data/schemas/fit.schema.json``), whose objects are all closed
   and whose numbers are all bounded;
3. what a schema cannot say: every parameter id that a section names is a parameter of the file,
   with the labels its readers use.

A file that passes all three is one the tables and the report can read.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
import re
from pathlib import Path

import numpy as np

from isu_bench.identify.errors import FitFileError
from isu_bench.rig.fileio import check_input, sha256_of
from isu_bench.rig.layout import load_schema

SCHEMA = "isu-bench-fit"
SCHEMA_VERSION = 3  # 3: every damper section in newtons, with its layout and engineering quantities
MAX_DEPTH = 64  # fit.json nests 9 deep
MAX_LITERAL = 40  # characters of one number literal (a float's repr is at most 24)
_VALID: set[bytes] = set()  # SHA-256 of the texts that passed every check
_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)


def read_fit(path) -> dict:
    """Read fit.json and check it against its schema; a refusal names the file, the JSON path and what is valid."""
    path = Path(path)
    text = _read_text(path)
    data = _parse(path, text)
    if not isinstance(data, dict):
        raise FitFileError(f"{path}: not an isu-bench fit file ($ is {_short(data)}, expected an object)")
    if data.get("schema") != SCHEMA:
        raise FitFileError(f"{path}: not an isu-bench fit file ($.schema is "
                           f"{_short(data['schema']) if 'schema' in data else 'missing'}, expected \"{SCHEMA}\")")
    if data.get("schema_version") != SCHEMA_VERSION:
        raise FitFileError(f"{path}: $.schema_version {json.dumps(data.get('schema_version'))[:40]}; this version reads "
                           f"{SCHEMA_VERSION} (refit the runs)")
    digest = hashlib.sha256(text.encode("utf-8")).digest()
    if digest in _VALID:  # these bytes passed already in this process (the report reads its fit.json twice)
        return data
    error = _first_error(data)
    if error is not None:
        raise FitFileError(f"{path}: {error}")
    for where, what in itertools.chain(_dangling(data), _unequal(data)):
        raise FitFileError(f"{path}: {where}: {what}")
    _VALID.add(digest)
    return data


def _read_text(path: Path) -> str:
    """The file's text: a regular file within the input size limit (a FIFO or a device is refused unopened), UTF-8."""
    if not path.exists():
        raise FitFileError(f"{path}: no such file (write one with `isu identify fit RUNS --out {path.name}`)")
    check_input(path, what="fit file")
    try:
        return path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise FitFileError(f"{path}: cannot read the fit file ({exc.strerror or exc})") from None
    except UnicodeDecodeError as exc:
        raise FitFileError(f"{path}: byte {exc.start}: not UTF-8 text (fit.json is UTF-8 JSON)") from None


def _line_col(text: str, offset: int) -> str:
    line = text.count("\n", 0, offset) + 1
    return f"line {line}, column {offset - (text.rfind(chr(10), 0, offset) + 1) + 1}"


def _depth_check(path: Path, text: str) -> None:
    """Refuse nesting deeper than MAX_DEPTH before the parser recurses into it (brackets inside strings do not count)."""
    blank = _STRING.sub(lambda m: " " * len(m.group()), text)  # same length: offsets stay
    raw = np.frombuffer(blank.encode("ascii", "replace"), dtype=np.uint8)  # one byte per character
    step = np.isin(raw, (ord("["), ord("{"))).astype(np.int32) - np.isin(raw, (ord("]"), ord("}"))).astype(np.int32)
    if step.size and int(np.cumsum(step).max()) > MAX_DEPTH:
        at = int(np.argmax(np.cumsum(step) > MAX_DEPTH))
        raise FitFileError(f"{path}: {_line_col(text, at)}: nested more than {MAX_DEPTH} levels deep "
                           "(a fit file nests fewer than 10)")


def _parse(path: Path, text: str):
    _depth_check(path, text)

    def literal(kind, convert):
        def parse(s):
            if len(s) > MAX_LITERAL:
                offset = text.find(s)
                raise FitFileError(f"{path}: {_line_col(text, offset)}: a number literal of {len(s):,} characters; a fit "
                                   f"file's numbers have at most {MAX_LITERAL}")
            return convert(s)
        return parse

    def constant(name):
        offset = re.search(rf"\b{name}\b", text)
        where = _line_col(text, offset.start()) if offset else "somewhere"
        raise FitFileError(f"{path}: {where}: {name} is not JSON (fit.json writes no NaN or infinity; a missing "
                           "number is null)")

    try:
        return json.loads(text, parse_int=literal("integer", int), parse_float=literal("float", float),
                          parse_constant=constant)
    except json.JSONDecodeError as exc:
        raise FitFileError(f"{path}: line {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})") from None
    except RecursionError:  # the depth check makes this unreachable; kept so that no input gives a traceback
        raise FitFileError(f"{path}: nested too deep to read (a fit file nests fewer than 10)") from None


# --- the schema ---------------------------------------------------------------------------------
def _numbers_within(items, nullable: bool, low: float, high: float) -> bool:
    for x in items:
        if x is None and nullable:
            continue
        if type(x) is bool or not isinstance(x, (int, float)) or not (low <= x <= high):
            return False
    return True


@functools.lru_cache(maxsize=1)
def _validator():
    """The schema's validator; arrays of plain numbers (the curves, cards and residuals) are checked in one pass.

    The fast path gives the same verdict as the schema's own ``items`` (it falls back to it for
    the error's details), only without a subschema evaluation per sample.
    """
    import jsonschema
    from jsonschema import validators

    schema = load_schema("fit")
    real = schema["$defs"]["real"]
    plain = {"$ref": "#/$defs/real"}
    nullable = {"anyOf": [{"type": "null"}, {"$ref": "#/$defs/real"}]}
    base = jsonschema.Draft202012Validator.VALIDATORS["items"]

    def items(validator, sub, instance, schema_):
        if isinstance(instance, list) and sub in (plain, nullable) and not schema_.get("prefixItems") and \
                _numbers_within(instance, sub == nullable, real["minimum"], real["maximum"]):
            return
        yield from base(validator, sub, instance, schema_)

    cls = validators.extend(jsonschema.Draft202012Validator, {"items": items})
    return cls(schema)


def json_path(parts) -> str:
    """``$.damper.groups[0].setting`` for the path (keys and indices) of a JSON value."""
    out = "$"
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", str(p))
                                                     else f"[{json.dumps(str(p))}]")
    return out


def _short(value, limit: int = 40) -> str:
    kind = {dict: "an object", list: "a list", str: "a string", bool: "a boolean", type(None): "null", int: "a number",
            float: "a number"}.get(type(value))
    if isinstance(value, (dict, list)):
        return f"{kind} of {len(value)} item(s)"
    text = json.dumps(value) if not isinstance(value, int) or abs(value) < 10 ** 30 else f"a {len(str(abs(value)))}-digit integer"
    text = text if len(text) <= limit else text[:limit] + "..."
    return f"{kind} {text}" if kind and kind != "null" else text


TYPE_WORDS = {"object": "an object", "array": "a list", "string": "a string", "number": "a number",
              "integer": "an integer", "boolean": "true or false", "null": "null"}


def _expected(schema: dict, resolver=None) -> list[str]:
    """What a subschema accepts, in words (its types, or its constant, or its options)."""
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        sub = _validator().schema["$defs"].get(name, {})
        return _expected(sub)
    if "const" in schema:
        return [json.dumps(schema["const"])]
    if "enum" in schema:
        return [", ".join(json.dumps(e) for e in schema["enum"])]
    if "type" in schema:
        types = schema["type"] if isinstance(schema["type"], list) else [schema["type"]]
        words = [TYPE_WORDS[t] for t in types]
        if "minimum" in schema and "maximum" in schema:
            words = [f"{w} from {schema['minimum']:g} to {schema['maximum']:g}" if t in ("number", "integer") else w
                     for w, t in zip(words, types)]
        return words
    for key in ("anyOf", "oneOf"):
        if key in schema:
            return [w for alt in schema[key] for w in _expected(alt)]
    return ["what the schema describes"]


def _describe(error) -> str:
    """One line for a schema error: where, what is there, what would be valid."""
    where = json_path(error.absolute_path)
    kind, value, instance = error.validator, error.validator_value, error.instance
    if kind in ("anyOf", "oneOf"):
        # descend into the one branch the value's type selects, where there is one
        branches = {}
        for sub in error.context:
            branches.setdefault(sub.schema_path[0], []).append(sub)
        typed = [b for b, errs in branches.items() if not any(e.validator == "type" and len(e.schema_path) == 2 for e in errs)]
        if kind == "oneOf" and len(branches) < len(value):
            return f"{where}: {_short(instance)} fits more than one of its forms ({' or '.join(_expected(error.schema))})"
        if len(typed) == 1:
            deepest = max(branches[typed[0]], key=lambda e: len(e.absolute_path))
            return _describe(deepest)
        return f"{where}: {_short(instance)}; valid: {' or '.join(dict.fromkeys(_expected(error.schema)))}"
    if kind == "required":
        missing = [k for k in value if k not in instance]
        return f"{where}: missing key {json.dumps(missing[0])} (required: {', '.join(value)})"
    if kind == "additionalProperties":
        allowed = list(error.schema.get("properties", {}))
        extra = [k for k in instance if k not in allowed]
        return (f"{where}: unexpected key {json.dumps(extra[0])[:60]}"
                + (f" (valid keys: {', '.join(allowed[:20])}{', ...' if len(allowed) > 20 else ''})" if allowed else ""))
    if kind == "type":
        return f"{where}: {_short(instance)} where {' or '.join(_expected(error.schema))} belongs"
    if kind in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        return f"{where}: {_short(instance)} is out of range; valid: {' '.join(_expected(error.schema)) or value}"
    if kind in ("const", "enum"):
        return f"{where}: {_short(instance)}; valid: {' or '.join(_expected(error.schema))}"
    if kind == "pattern":
        return f"{where}: {_short(instance)} does not match {value}"
    if kind in ("minItems", "maxItems", "minLength", "maxLength", "maxProperties"):
        return f"{where}: {_short(instance)}; valid: {kind.replace('Items', ' items').replace('Length', ' length').replace('Properties', ' keys')} {value}"
    if kind == "not":
        return f"{where}: a combination of keys that its forms exclude"
    return f"{where}: {error.message[:200]}"


def _first_error(data) -> str | None:
    from jsonschema.exceptions import best_match

    errors = list(itertools.islice(_validator().iter_errors(data), 64))
    return _describe(best_match(errors)) if errors else None


# --- what the schema cannot say -----------------------------------------------------------------
def _dangling(data: dict):
    """(JSON path, what is wrong) for every parameter id a section names that is not a parameter of the file."""
    params = data["parameters"]

    def refer(where, name, *labels):
        if name not in params:
            yield json_path(where), f"names the parameter {_short(name)}, which \"parameters\" does not hold"
            return
        for label in labels:
            value = params[name]["labels"].get(label)
            if type(value) is bool or not isinstance(value, (int, float)):
                yield json_path(["parameters", name, "labels", label]), \
                    f"{_short(value)} where the {label} it is read by belongs (a number)"
            if params[name]["value"] is None:
                yield json_path(["parameters", name, "value"]), "null where the value it is read by belongs (a number)"

    damper, valve, spring = data.get("damper"), data.get("valve"), data.get("spring")
    if damper and damper["layout"] == "generic":
        for i, g in enumerate(damper["groups"]):
            for j, name in enumerate(g["parameters"]):
                yield from refer(["damper", "groups", i, "parameters", j], name)
    if valve and valve["source"] == "valve runs":
        for j, name in enumerate(valve["parameters"]):
            yield from refer(["valve", "parameters", j], name, "opening_mm")
        for j, name in enumerate(valve.get("parameters_per_temperature", [])):
            yield from refer(["valve", "parameters_per_temperature", j], name, "opening_mm", "temperature_C")
            if name in params and isinstance(params[name]["labels"].get("opening_mm"), (int, float)):
                pooled = f"c_v[{params[name]['labels']['opening_mm']:.3f}mm]"
                if pooled not in params:
                    yield (json_path(["valve", "parameters_per_temperature", j]),
                           f"{_short(name)} has no pooled c_v at its opening ({pooled})")
    if spring:
        for j, name in enumerate(spring["unit"]["parameters"]):
            yield from refer(["spring", "unit", "parameters", j], name)
        for j, name in enumerate(spring["law"].get("parameters", [])):
            yield from refer(["spring", "law", "parameters", j], name)


# --- the fit's inputs ---------------------------------------------------------------------------
def locate_input(entry: dict, fit_path) -> tuple[Path | None, str]:
    """Where one of a fit's inputs (``provenance.inputs``) is now, inside fit.json's folder; else None and why.

    Looked for beside fit.json as it was (``from_fit``, so that a folder moved whole still finds
    its runs), else at its path as given. A path that leads outside fit.json's folder (``..``,
    an absolute path elsewhere, a symbolic link out) is not followed, whatever its hash: a
    fit.json can make the report read only what sits in its own folder. A file whose SHA-256 is
    no longer the one the fit read is not it.
    """
    folder = Path(fit_path).parent.resolve()
    relative = entry.get("from_fit")
    candidates = [folder / relative] if relative else []
    candidates.append(Path(entry["path"]))
    reason = "it is not where the fit read it"
    for candidate in candidates:
        try:
            resolved = candidate.resolve()
        except (OSError, RuntimeError):  # a loop of links, a name too long
            continue
        if not resolved.is_relative_to(folder):
            reason = "its path leads outside fit.json's folder, which the report does not read"
            continue
        if not resolved.is_file():
            continue
        if sha256_of(resolved) != entry["sha256"]:
            reason = "it has changed since the fit read it (its SHA-256 is not the fit's)"
            continue
        return resolved, ""
    return None, reason


def input_file(entry: dict, fit_path) -> Path | None:
    """:func:`locate_input`'s path alone."""
    return locate_input(entry, fit_path)[0]


def _unequal(data: dict):
    """(JSON path, what is wrong) for columns of one table, or one curve's series, of different lengths."""

    def same(where, obj, keys):
        lengths = {k: len(obj[k]) for k in keys if isinstance(obj.get(k), list)}
        if len(set(lengths.values())) > 1:
            yield (json_path(where), "its columns differ in length ("
                   + ", ".join(f"{k} {n}" for k, n in lengths.items()) + "); each row needs a value in every column")

    for name, table in (data.get("characterisation") or {}).items():
        yield from same(["characterisation", name], table, list(table))
    damper = data.get("damper") or {}
    for i, card in enumerate(damper.get("cards", [])):
        yield from same(["damper", "cards", i], card, ("stroke_mm", "force_N", "model_N", "force_std_N"))
    for i, curve in enumerate(damper.get("curves", [])):
        for part in ("binned", "model", "mid_stroke_model"):
            if isinstance(curve.get(part), dict):
                yield from same(["damper", "curves", i, part], curve[part], [k for k in curve[part] if k != "text"])
    for i, r in enumerate((damper.get("residuals") or {}).get("runs", [])):
        yield from same(["damper", "residuals", "runs", i], r, [k for k in r if k != "file" and isinstance(r[k], list)])
    for symbol, law in (damper.get("laws") or {}).items():
        yield from same(["damper", "laws", symbol], law, ("temperature_measured_C", "value", "stderr"))
        curve = (law.get("law") or {}).get("curve")
        if curve:
            yield from same(["damper", "laws", symbol, "law", "curve"], curve, list(curve))
    ac = damper.get("autocorrelation")
    if ac:
        yield from same(["damper", "autocorrelation"], ac, ("lags", "acf"))
    for section in ("damper", "spring"):
        corr = (data.get(section) or {}).get("correlation")
        if corr and (len(corr["matrix"]) != len(corr["parameters"])
                     or any(len(row) != len(corr["parameters"]) for row in corr["matrix"])):
            yield (json_path([section, "correlation", "matrix"]),
                   f"not a square matrix of the {len(corr['parameters'])} parameters it names")
    spring = data.get("spring") or {}
    for i, curve in enumerate(spring.get("curves", [])):
        yield from same(["spring", "curves", i], curve, [k for k in curve if isinstance(curve[k], list)])
    for i, loop in enumerate(spring.get("loops", [])):
        yield from same(["spring", "loops", i], loop, ("stroke_mm", "force_kN"))
    curve = (spring.get("law") or {}).get("curve")
    if curve:
        yield from same(["spring", "law", "curve"], curve, list(curve))
