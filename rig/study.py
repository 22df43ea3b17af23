"""A Monte-Carlo study of the twin: a unit's tolerances sampled, a program simulated per sample, its results read off.

What do the tolerances of a unit do to its characteristic? A study (``isu rig study STUDY.toml``)
states the unit's values (and the program's conditions) that vary, each with its distribution,
the program whose runs every sample simulates, and what is read off each run; it returns one row
per sample, the quantiles of every output, and the variance-based (Sobol') sensitivity of each
output to each parameter: which tolerance matters most.

The study file (TOML)::

    program = "damping"        # the program every sample runs: damping or stiffness
    samples = 200              # at least this many samples (see below)
    seed = 1                   # the study's seed: the samples' values and every sample's sensor noise
    unit = "yang2016"          # optional: a shipped unit's name or a TOML file (relative to the study file)
    rate_hz = 500.0            # optional: sample rate (default 500 Hz), noise (default 1), thermal
    [conditions]               # optional: the plan, as `isu rig simulate`'s sweep flags without dashes
    temperature-c = [50.0]
    current-a = [0.0, 0.8]
    cycles = 4
    [[parameter]]
    name = "c_w"               # the output tables' name of it
    value = "damper.coefficients.c_w"   # a value of the unit (every entry of a table is moved alike) ...
    distribution = "normal"    # normal or uniform
    relative = 0.10            # normal: standard deviation; uniform: half-width; a fraction of the value
    [[parameter]]
    name = "precharge"
    condition = "precharge-main-mpa"    # ... or a condition of every run (the pre-charge, amplitude, frequency)
    distribution = "uniform"
    relative = 0.03
    [[parameter]]
    name = "gap"
    value = "valve.current_map.opening" # the valve's opening at every current: a gap tolerance
    distribution = "normal"
    absolute = 0.005           # in the unit of the value as the unit file writes it (mm): added

A ``relative`` spread multiplies the value by a factor of mean 1; an ``absolute`` one adds an
offset of mean 0. The samples are Saltelli's design for first-order and total Sobol' indices
(SALib's ``sobol`` sampler, a scrambled Sobol' sequence from the study's seed, and its
``analyze``): ``N (D + 2)`` samples for D parameters, N the smallest that gives at least
``samples`` (a power of two keeps the sequence's balance best: 2^k (D + 2) samples). Each sample's sensor noise has its own seed, drawn from the study's seed and the
sample's number, so that a sample is the same on any worker of any cluster, in any order; the
D + 2 samples of one base sample (its A, B and AB rows) share it, so that the indices measure the
parameters and not the noise (a parameter that moves nothing has indices of exactly 0).

Per run of the plan (its stem names it), the outputs are the peak forces in compression and
rebound [kN] and, for the damping test, Table 9's mid-stroke damping force [kN]
(:func:`isu_bench.rig.readoff.mid_stroke_force`). Quantiles (5, 25, 50, 75, 95 %), mean and
standard deviation are over the Sobol' sequence's own draws (the A and B matrices, 2N samples);
the indices come with their 95 % bootstrap intervals.
"""

from __future__ import annotations

import math
import tomllib
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from isu_bench.rig.errors import IsuError
from isu_bench.rig.programs.registry import plan_for
from isu_bench.rig.readoff import mid_stroke_force

DISTRIBUTIONS = ("normal", "uniform")
PROGRAMS = ("damping", "stiffness")
CONDITIONS = {  # a study's [conditions] key -> plan_for's keyword, and whether it takes a list
    "temperature-c": ("temperatures", True), "current-a": ("currents", True), "precharge-main-mpa": ("precharges", True),
    "frequency-hz": ("frequencies", True), "amplitude-mm": ("amplitude_mm", False), "cycles": ("cycles", False),
}
VARIED_CONDITIONS = {"precharge-main-mpa": "precharge_main_MPa", "amplitude-mm": "amplitude_mm",
                     "frequency-hz": "frequency_Hz"}  # a parameter's condition -> the run's field
QUANTILES = (0.05, 0.25, 0.5, 0.75, 0.95)
KEYS = {"program", "samples", "seed", "unit", "rate_hz", "noise", "thermal", "conditions", "parameter"}
PARAMETER_KEYS = {"name", "value", "condition", "distribution", "relative", "absolute"}


class StudyError(IsuError):
    """A study file that cannot be run as written."""


@dataclass(frozen=True)
class Parameter:
    """One varied quantity: a unit's value (``value``, a dotted key) or a condition of every run (``condition``)."""

    name: str
    distribution: str
    spread: float
    relative: bool
    value: str | None = None
    condition: str | None = None

    def salib_bounds(self) -> list[float]:
        """SALib's bounds: ``[mean, sd]`` for a normal, ``[low, high]`` for a uniform, of the factor or the offset."""
        centre = 1.0 if self.relative else 0.0
        return [centre, self.spread] if self.distribution == "normal" else [centre - self.spread, centre + self.spread]

    def moved(self, nominal: float, draw: float) -> float:
        return nominal * draw if self.relative else nominal + draw


@dataclass(frozen=True)
class Study:
    """A study file, read and checked (see the module notes)."""

    path: Path
    program: str
    samples: int
    seed: int
    unit: str | None
    rate_hz: float
    noise: float
    thermal: str
    conditions: dict  # plan_for's keywords
    parameters: tuple

    @property
    def base_samples(self) -> int:
        """Saltelli's N: the smallest with N (D + 2) at least :attr:`samples` (and at least 2)."""
        return max(2, math.ceil(self.samples / (len(self.parameters) + 2)))

    def problem(self) -> dict:
        return {"num_vars": len(self.parameters), "names": [p.name for p in self.parameters],
                "bounds": [p.salib_bounds() for p in self.parameters],
                "dists": ["norm" if p.distribution == "normal" else "unif" for p in self.parameters]}

    def plan(self) -> list:
        try:
            return plan_for(self.program, **self.conditions)
        except ValueError as exc:  # pragma: no cover - CONDITIONS maps onto plan_for's keywords
            raise StudyError(f"{self.path}: [conditions]: {exc}") from None


def _number(path, where: str, value, *, positive: bool = False, whole: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise StudyError(f"{path}: {where}: {value!r} is not a number")
    if whole and value != int(value):
        raise StudyError(f"{path}: {where}: {value!r} must be a whole number")
    if positive and value <= 0:
        raise StudyError(f"{path}: {where}: {value!r} must be positive")
    return value


def read_study(path) -> Study:
    """Read and check a study file; a mistake is one :class:`StudyError` line naming the key and what would be valid."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise StudyError(f"{path}: cannot read the study file ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise StudyError(f"{path}: not a valid TOML file ({exc})") from None
    unknown = sorted(set(raw) - KEYS)
    if unknown:
        raise StudyError(f"{path}: unknown key {unknown[0]!r}; a study takes {', '.join(sorted(KEYS))}")
    program = raw.get("program")
    if program not in PROGRAMS:
        raise StudyError(f"{path}: program = {program!r}: a study simulates one of {', '.join(PROGRAMS)}")
    samples = int(_number(path, "samples", raw.get("samples", 64), positive=True, whole=True))
    seed = int(_number(path, "seed", raw.get("seed", 0), whole=True))
    if not 0 <= seed < 2**32:
        raise StudyError(f"{path}: seed = {seed}: give 0 to 4294967295")
    conditions = {}
    table = raw.get("conditions", {})
    if not isinstance(table, dict):
        raise StudyError(f"{path}: conditions must be a table ([conditions])")
    for key, value in table.items():
        if key not in CONDITIONS:
            raise StudyError(f"{path}: [conditions] {key!r}: give {', '.join(CONDITIONS)}")
        name, listed = CONDITIONS[key]
        if listed:
            values = value if isinstance(value, list) else [value]
            conditions[name] = [float(_number(path, f"[conditions] {key}", v)) for v in values]
        else:
            conditions[name] = int(_number(path, f"[conditions] {key}", value, positive=True, whole=True)) \
                if key == "cycles" else float(_number(path, f"[conditions] {key}", value, positive=True))
    params = raw.get("parameter", [])
    if not isinstance(params, list) or not params:
        raise StudyError(f"{path}: no [[parameter]]: a study varies at least one (see `isu rig study --help`)")
    parameters, names = [], set()
    for k, p in enumerate(params, 1):
        where = f"[[parameter]] {k}"
        extra = sorted(set(p) - PARAMETER_KEYS)
        if extra:
            raise StudyError(f"{path}: {where}: unknown key {extra[0]!r}; a parameter takes {', '.join(sorted(PARAMETER_KEYS))}")
        name = str(p.get("name") or p.get("value") or p.get("condition") or "")
        if not name or name in names:
            raise StudyError(f"{path}: {where}: give it a name of its own (name = ...)")
        names.add(name)
        if ("value" in p) == ("condition" in p):
            raise StudyError(f"{path}: {where} ({name}): give either value = 'section.key' (the unit's) or condition = "
                             f"one of {', '.join(VARIED_CONDITIONS)}")
        if "condition" in p and p["condition"] not in VARIED_CONDITIONS:
            raise StudyError(f"{path}: {where} ({name}): condition = {p['condition']!r}: give one of "
                             f"{', '.join(VARIED_CONDITIONS)}")
        if p.get("distribution") not in DISTRIBUTIONS:
            raise StudyError(f"{path}: {where} ({name}): distribution = {p.get('distribution')!r}: give one of "
                             f"{', '.join(DISTRIBUTIONS)}")
        if ("relative" in p) == ("absolute" in p):
            raise StudyError(f"{path}: {where} ({name}): give its spread as relative = 0.1 (a fraction) or absolute = "
                             f"0.005 (in the value's unit), one of them")
        relative = "relative" in p
        spread = float(_number(path, f"{where} ({name}) {'relative' if relative else 'absolute'}",
                               p["relative" if relative else "absolute"], positive=True))
        if relative and spread >= (0.5 if p["distribution"] == "normal" else 1.0):
            raise StudyError(f"{path}: {where} ({name}): relative = {spread:g} would make the value change sign; give "
                             f"less than {0.5 if p['distribution'] == 'normal' else 1.0:g}")
        parameters.append(Parameter(name, p["distribution"], spread, relative, p.get("value"), p.get("condition")))
    unit = raw.get("unit")
    if unit is not None and (Path(str(unit)).suffix or "/" in str(unit)):
        unit = str((path.parent / str(unit)))
    study = Study(path=path, program=program, samples=samples, seed=seed, unit=None if unit is None else str(unit),
                  rate_hz=float(_number(path, "rate_hz", raw.get("rate_hz", 500.0), positive=True)),
                  noise=float(_number(path, "noise", raw.get("noise", 1.0))), thermal=str(raw.get("thermal", "controlled")),
                  conditions=conditions, parameters=tuple(parameters))
    study.plan()  # the conditions checked before anything runs
    return study


# --- the unit of a sample -------------------------------------------------------------------------
def unit_table(unit) -> dict:
    """The unit file's TOML table (what a sample moves values of)."""
    return tomllib.loads(Path(unit.path).read_text(encoding="utf-8"))


def check_values(study: Study, table: dict) -> None:
    """Every parameter's ``value`` names a number (or a table's values) of the unit file."""
    for p in study.parameters:
        if p.value is not None:
            _entry(table, p, study.path)


def _entry(table: dict, p: Parameter, where) -> dict:
    node = table
    for part in p.value.split("."):
        if not isinstance(node, dict) or part not in node:
            raise StudyError(f"{where}: parameter {p.name}: the unit has no value {p.value!r} (give 'section.key' as the "
                             f"unit file writes it, e.g. damper.coefficients.c_w or gas_spring.precharge_main)")
        node = node[part]
    if not isinstance(node, dict) or not ("value" in node or "values" in node):
        raise StudyError(f"{where}: parameter {p.name}: {p.value!r} is a section, not a value of the unit")
    return node


def sample_unit(table: dict, study: Study, draws, k: int):
    """The unit of sample ``k``: the study's unit with every ``value`` parameter moved by its draw."""
    from copy import deepcopy

    from isu_bench.rig.unit import unit_from_raw

    table = deepcopy(table)
    for p, draw in zip(study.parameters, draws):
        if p.value is None:
            continue
        node = _entry(table, p, study.path)
        if "values" in node:
            node["values"] = [p.moved(float(v), float(draw)) for v in node["values"]]
        else:
            node["value"] = p.moved(float(node["value"]), float(draw))
    try:
        return unit_from_raw(table, study.path.with_name(f"{study.path.stem}.sample-{k}.toml"), sha256="")
    except IsuError as exc:
        raise StudyError(f"sample {k}: the unit its draws make is refused: {exc}") from None


# --- a sample -------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SampleTask:
    """Sample ``k`` of a study: its draws, its seed, and what it needs to run anywhere."""

    k: int
    draws: tuple
    seed: int
    study: Study
    table: dict  # the unit file's table


def sample_seed(study_seed: int, k: int) -> int:
    """Base sample ``k``'s sensor-noise seed: from the study's seed and its number alone."""
    return int(np.random.SeedSequence(entropy=study_seed, spawn_key=(k,)).generate_state(1)[0])


def output_names(study: Study) -> list[str]:
    out = []
    for spec in study.plan():
        out += [f"peak_compression_kN[{spec.stem}]", f"peak_rebound_kN[{spec.stem}]"]
        if spec.program == "damping":
            out.append(f"damping_force_kN[{spec.stem}]")
    return out


def run_sample(task: SampleTask) -> dict:
    """One sample: its unit, every run of the plan simulated, the outputs read off (see the module notes)."""
    from isu_bench.rig.model import Isu
    from isu_bench.rig.programs.simulation import simulate

    study = task.study
    isu = Isu(sample_unit(task.table, study, task.draws, task.k))
    row = {"sample": task.k, "seed": task.seed}
    row.update({p.name: float(d) for p, d in zip(study.parameters, task.draws)})
    for spec in study.plan():
        moved = {VARIED_CONDITIONS[p.condition]: p.moved(float(getattr(spec, VARIED_CONDITIONS[p.condition])), float(d))
                 for p, d in zip(study.parameters, task.draws) if p.condition is not None}
        run = simulate(isu, replace(spec, **moved), rate_hz=study.rate_hz, noise=study.noise, seed=task.seed,
                       thermal_model=study.thermal)
        c = run.columns
        F, t = np.asarray(c["force_kN"], float), np.asarray(c["time_s"], float)
        steady = t >= 1.0 / spec.frequency_Hz  # after the fade-in cycle
        row[f"peak_compression_kN[{spec.stem}]"] = float(np.max(F[steady]))
        row[f"peak_rebound_kN[{spec.stem}]"] = float(np.min(F[steady]))
        if spec.program == "damping":
            reading = mid_stroke_force(t, c["stroke_mm"], F, frequency=moved.get("frequency_Hz", spec.frequency_Hz))
            row[f"damping_force_kN[{spec.stem}]"] = reading.damping_force
    return row


# --- the study --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StudyResult:
    """What :func:`run_study` made: one row per sample, quantiles per output, Sobol' indices."""

    samples: "object"  # pandas.DataFrame: sample, seed, matrix, the parameters' draws, the outputs
    quantiles: "object"  # output, mean, std, q05 ... q95
    sensitivity: "object"  # output, parameter, S1, S1_conf, ST, ST_conf
    outputs: tuple
    base_samples: int


def draws(study: Study) -> np.ndarray:
    """Saltelli's design: ``N (D + 2)`` rows of draws, one column per parameter (see the module notes)."""
    from SALib.sample import sobol

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # SALib's note that N is not a power of two (see the module notes)
        return sobol.sample(study.problem(), study.base_samples, calc_second_order=False, seed=study.seed)


def matrices(study: Study) -> list[str]:
    """Each row's place in Saltelli's design: A, AB_1 ... AB_D, B per base sample (SALib's order)."""
    block = ["A", *(f"AB_{p.name}" for p in study.parameters), "B"]
    return block * study.base_samples


def run_study(study: Study, unit, *, runner) -> StudyResult:
    """Every sample of ``study`` on the ``unit`` (a :class:`~isu_bench.rig.unit.Unit`) as tasks of ``runner``."""
    import pandas as pd

    table = unit_table(unit)
    check_values(study, table)
    X = draws(study)
    block = len(study.parameters) + 2  # the rows of one base sample share its noise (see the module notes)
    tasks = [SampleTask(k, tuple(float(v) for v in row), sample_seed(study.seed, k // block), study, table)
             for k, row in enumerate(X)]
    rows = runner.map(run_sample, tasks, what="samples")
    frame = pd.DataFrame(rows)
    frame.insert(2, "matrix", matrices(study))
    outputs = tuple(output_names(study))
    return StudyResult(samples=frame, quantiles=quantile_table(frame, outputs),
                       sensitivity=sobol_table(study, frame, outputs), outputs=outputs, base_samples=study.base_samples)


def quantile_table(frame, outputs):
    import pandas as pd

    own = frame[frame["matrix"].isin(("A", "B"))]
    rows = []
    for name in outputs:
        y = own[name].to_numpy(float)
        rows.append({"output": name, "mean": float(np.mean(y)), "std": float(np.std(y, ddof=1)),
                     **{f"q{round(q * 100):02d}": float(np.quantile(y, q)) for q in QUANTILES}})
    return pd.DataFrame(rows)


def sobol_table(study: Study, frame, outputs):
    import pandas as pd
    from SALib.analyze import sobol

    rows = []
    for name in outputs:
        y = frame[name].to_numpy(float)
        if np.ptp(y) == 0:  # an output no parameter moves: every index is 0, not SALib's 0/0
            s = {"S1": np.zeros(len(study.parameters)), "S1_conf": np.zeros(len(study.parameters)),
                 "ST": np.zeros(len(study.parameters)), "ST_conf": np.zeros(len(study.parameters))}
        else:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                s = sobol.analyze(study.problem(), y, calc_second_order=False, seed=study.seed)
        for j, p in enumerate(study.parameters):
            rows.append({"output": name, "parameter": p.name, "S1": float(s["S1"][j]), "S1_conf": float(s["S1_conf"][j]),
                         "ST": float(s["ST"][j]), "ST_conf": float(s["ST_conf"][j])})
    return pd.DataFrame(rows)


def study_paths(study: Study, out: Path) -> list[Path]:
    """The files :func:`write_study` writes into ``out``."""
    out = Path(out)
    parts = [out / "samples" / f"matrix={m}" / "part-0.parquet" for m in dict.fromkeys(matrices(study)[: len(study.parameters) + 2])]
    return [*parts, out / "quantiles.csv", out / "sensitivity.csv", out / "study.json"]


def write_study(result: StudyResult, study: Study, unit, out: Path) -> list[Path]:
    """The study's files (atomically, each): the samples as a Parquet dataset partitioned by the design's matrix
    (``samples/matrix=A/part-0.parquet``: pandas and dask.dataframe read the folder), the quantiles and the indices
    as CSV, and study.json (what was run)."""
    import io

    from isu_bench.rig.fileio import write_bytes, write_json, write_text

    out = Path(out)
    written = []
    for matrix, rows in result.samples.groupby("matrix", sort=False):
        buffer = io.BytesIO()
        rows.drop(columns="matrix").sort_values("sample").to_parquet(buffer, index=False)
        path = out / "samples" / f"matrix={matrix}" / "part-0.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_bytes(path, buffer.getvalue())
        written.append(path)
    for name, frame in (("quantiles", result.quantiles), ("sensitivity", result.sensitivity)):
        write_text(out / f"{name}.csv", frame.to_csv(index=False, float_format="%.8g"))
        written.append(out / f"{name}.csv")
    write_json(out / "study.json", {
        "name": study.path.stem, "program": study.program, "samples": int(len(result.samples)),
        "samples_asked": study.samples, "base_samples": result.base_samples, "seed": study.seed,
        "unit": unit.shipped or unit.path.name, "unit_sha256": unit.sha256, "rate_hz": study.rate_hz,
        "noise": study.noise, "thermal": study.thermal, "conditions": study.conditions,
        "parameters": [{"name": p.name, "value": p.value, "condition": p.condition, "distribution": p.distribution,
                        "spread": p.spread, "relative": p.relative} for p in study.parameters],
        "outputs": list(result.outputs), "sampler": "SALib sobol (Saltelli), first-order and total indices",
    })
    written.append(out / "study.json")
    return written


__all__ = ["Parameter", "Study", "StudyError", "StudyResult", "read_study", "run_study", "study_paths", "write_study"]
