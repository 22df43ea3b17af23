"""Free-run prediction, as ``isu identify predict`` does it: a fitted dynamic damper model run on other runs.

The model is rebuilt from fit.json's damper section alone
(:class:`~isu_bench.identify.models.dynamic.DynamicPredictor`), the runs are read and
conditioned as the fit reads them (the same reading plan: column mapping, flags, manifest), and
the model is simulated from each run's measured stroke and speed (and control current), never
corrected by the measured force. The scores are those of the fit's held-out runs: R^2,
NRMSE = RMSE / std(F), RMSE [N], RMSE / max|F|, per run and pooled over every sample.

Written (:func:`write_prediction`, each file atomically): ``predict.csv`` (one row per run, then
the ``pooled`` row: ``file``, ``setting``, ``current_A``, ``samples``, ``r2``, ``nrmse_pct``,
``rmse_n``, ``rmse_over_max_pct``) and one CSV per run (``time_s``, ``force_measured_n``,
``force_model_n``), named after the run.
"""

from __future__ import annotations

import io
import re
from pathlib import Path

import numpy as np

from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.conditioning import ConditioningSettings, condition_records
from isu_bench.identify.io.fitfile import read_fit
from isu_bench.identify.io.records import load_records
from isu_bench.identify.models import registry
from isu_bench.identify.models.dynamic import SMOOTHING_SPEED, DynamicPredictor
from isu_bench.rig.fileio import write_bytes
from isu_bench.rig.programs import registry as programs

COLUMNS = ("file", "setting", "current_A", "samples", "r2", "nrmse_pct", "rmse_n", "rmse_over_max_pct")
SUMMARY = "predict.csv"


def predictor_of(fit: dict, fit_path) -> DynamicPredictor:
    """The dynamic model of a fit record; an ``IdentifiabilityError`` when its damper model is not dynamic."""
    damper = fit.get("damper")
    if not damper:
        raise IdentifiabilityError(f"{fit_path}: holds no damper fit to predict with")
    name = damper.get("model")
    if damper.get("layout") != "dynamic":
        dynamic = [n for n in registry.names("damper") if registry.get(n).dynamic]
        raise IdentifiabilityError(f"{fit_path}: its damper model {name} is a static curve; predict runs a dynamic "
                                   f"model (--model {', '.join(dynamic)} or auto in the fit)")
    return DynamicPredictor.from_dict(damper)


def predict_runs(fit_path, *, plan, unit=None, conditioning: ConditioningSettings | None = None) -> dict:
    """Read the runs of ``plan`` as the fit does and run fit.json's dynamic model on them free.

    Returns the predictor's result (``runs``, ``pooled``, ``series``, ``notes``) with ``model``.
    """
    fit = read_fit(fit_path)
    predictor = predictor_of(fit, fit_path)
    records = load_records(unit=unit, plan=plan)
    smoothing = SMOOTHING_SPEED if unit is None else unit.friction.smoothing_speed
    conditioned, _ = condition_records(records, conditioning or ConditioningSettings(), smoothing_speed=smoothing,
                                       travel=None if unit is None else unit.travel_range)
    damping = programs.runs_of(conditioned, programs.measuring("damper"))
    if not damping:
        raise IdentifiabilityError("no damping runs among the inputs to predict")
    out = predictor.predict(damping)
    return {**out, "model": fit["damper"]["model"], "fit": str(fit_path)}


def _csv(columns, rows) -> bytes:
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    for row in rows:
        buf.write(",".join(_cell(v) for v in row) + "\n")
    return buf.getvalue().encode("utf-8")


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return "" if not np.isfinite(value) else f"{value:.10g}"
    text = str(value)
    return f'"{text}"' if any(c in text for c in ',"\n') else text


def run_file_names(names) -> list[str]:
    """A CSV name per run: its name's stem with a part's ``[k]`` as ``_part_k``, unique, never ``predict.csv``."""
    out, seen = [], {SUMMARY}
    for name in names:
        stem = re.sub(r"\[(\d+)\]$", r"_part_\1", str(name))
        stem = re.sub(r"\.(csv|parquet|xlsx|txt|dat)(?=_part_|$)", "", stem, flags=re.IGNORECASE)
        stem = re.sub(r"[^\w.+-]", "_", stem) or "run"
        candidate, k = f"{stem}.csv", 2
        while candidate.lower() in seen:
            candidate, k = f"{stem}_{k}.csv", k + 1
        seen.add(candidate.lower())
        out.append(candidate)
    return out


def prediction_paths(prediction: dict, directory) -> list[Path]:
    directory = Path(directory)
    return [directory / SUMMARY, *(directory / n for n in run_file_names(s["file"] for s in prediction["series"]))]


def write_prediction(prediction: dict, directory) -> list[Path]:
    """Write predict.csv and one CSV per run into ``directory`` (see the module notes); the paths written."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    rows = [[r[c] for c in COLUMNS] for r in prediction["runs"]]
    pooled = prediction["pooled"]
    rows.append(["pooled", None, None, *(pooled[c] for c in COLUMNS[3:])])
    paths = prediction_paths(prediction, directory)
    write_bytes(paths[0], _csv(COLUMNS, rows))
    for path, s in zip(paths[1:], prediction["series"]):
        write_bytes(path, _csv(("time_s", "force_measured_n", "force_model_n"),
                               zip(map(float, s["time_s"]), map(float, s["force_measured_n"]),
                                   map(float, s["force_model_n"]))))
    return paths
