"""fit.json: the identification's record, what the tables and the report read.

Top-level keys (schema version :data:`SCHEMA_VERSION`):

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
"""

from __future__ import annotations

import json
from pathlib import Path

from isu_bench.identify.errors import FitFileError
from isu_bench.rig.fileio import sha256_of

SCHEMA = "isu-bench-fit"
SCHEMA_VERSION = 3  # 3: every damper section in newtons, with its layout and engineering quantities
REQUIRED = ("schema", "schema_version", "context", "parameters", "valve", "damper", "method", "provenance", "warnings")


def read_fit(path) -> dict:
    """Read and check a fit.json; errors name the file and what is wrong."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FitFileError(f"{path}: no such file (write one with `isu identify fit RUNS --out {path.name}`)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FitFileError(f"{path}: cannot read the fit file ({exc})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise FitFileError(f"{path}: line {exc.lineno}, column {exc.colno}: not valid JSON ({exc.msg})") from None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        raise FitFileError(f"{path}: not an isu-bench fit file (expected \"schema\": \"{SCHEMA}\")")
    if data.get("schema_version") != SCHEMA_VERSION:
        raise FitFileError(
            f"{path}: schema_version {data.get('schema_version')!r}; this version reads {SCHEMA_VERSION} (refit the runs)"
        )
    missing = [k for k in REQUIRED if k not in data]
    if missing:
        raise FitFileError(f"{path}: missing key(s) {', '.join(missing)}")
    if not isinstance(data["parameters"], dict):
        raise FitFileError(f"{path}: \"parameters\" must be an object of parameter records")
    for name, rec in data["parameters"].items():
        for key in ("value", "stderr", "ci95", "unit", "at_bound"):
            if not isinstance(rec, dict) or key not in rec:
                raise FitFileError(f"{path}: parameter {name!r} lacks {key!r} (every parameter is {{value, stderr, ci95, unit, at_bound}})")
    return data


def input_file(entry: dict, fit_path) -> Path | None:
    """Where one of a fit's inputs (``provenance.inputs``) is now, or None if it is gone or has changed.

    Beside fit.json as it was (``from_fit``, so that a folder moved whole still finds its runs),
    else at its path as given; a file whose SHA-256 is no longer the one the fit read is not it.
    """
    relative = entry.get("from_fit")
    for candidate in ((Path(fit_path).parent / relative) if relative else None, Path(entry["path"])):
        if candidate is not None and candidate.is_file():
            if entry.get("sha256") and sha256_of(candidate) != entry["sha256"]:
                continue
            return candidate
    return None
