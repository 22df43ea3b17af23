"""Offline campaigns: run a plan of test programs on the twin and write the run files.

A campaign folder keeps what it already holds: a run whose files are complete is not
simulated again (unless ``overwrite``), so an interrupted campaign resumes where it
stopped. Each run is written atomically and campaign.json is rewritten after each run.
Whatever an earlier attempt at a run left is set aside (:func:`set_aside`) before the run
is done again: nothing recorded is overwritten. The CAN session resumes the same way.
"""

from __future__ import annotations

import json
import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from rig.model import Isu
from rig.programs import RunSpec, check_spec, simulate
from rig.runfiles import (campaign_path, new_campaign, now_iso, read_campaign, read_sidecar, record_run, sha256_of,
                          sidecar_for, write_json, write_run)

RUN_SUFFIXES = (".csv", ".json", ".csv.part", ".blf", ".asc")  # a run's files: data, sidecar, partial data, CAN logs


@dataclass(frozen=True)
class CampaignResult:
    directory: Path
    written: list
    kept: list
    simulated_seconds: float


def is_complete(directory: Path, stem: str) -> bool:
    """True when the run's CSV and sidecar exist and the sidecar says complete."""
    csv = Path(directory) / f"{stem}.csv"
    return csv.exists() and bool(read_sidecar(csv).get("complete"))


def run_campaign(isu: Isu, plan: list[RunSpec], directory: Path, *, rate_hz=1000.0, noise=1.0, seed=0,
                 thermal_model="controlled", overwrite=False, command=None, progress=None, workers=2) -> CampaignResult:
    """Simulate every run of ``plan`` into ``directory`` (see the module notes).

    Parameters
    ----------
    progress : callable, optional
        Called with each run's stem when its files are written.
    workers : int, keyword-only
        Threads that write CSV files while the next run is simulated (pyarrow releases the GIL).
    """
    directory = Path(directory)
    for spec in plan:  # refuse bad conditions before anything is written
        check_spec(isu, spec)
    campaign = read_campaign(directory) or new_campaign(unit=isu.unit, seed=seed, source="simulate", command=command)
    written, kept, simulated = [], [], 0.0

    def sidecar(spec):
        return sidecar_for(
            spec.conditions(), unit=isu.unit, seed=seed, rate_hz=rate_hz, noise=noise, source="simulate",
            extra={"thermal_model": thermal_model, "command": command},
        )

    def write(run, meta):
        return write_run(directory, run.spec.stem, run.columns, meta)

    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = []
        for spec in plan:
            if not overwrite and is_complete(directory, spec.stem):
                kept.append(spec.stem)
                if progress:
                    progress(spec.stem)
                continue
            run = simulate(isu, spec, rate_hz=rate_hz, noise=noise, seed=seed, thermal_model=thermal_model)
            simulated += len(run.columns["time_s"]) / rate_hz
            meta = sidecar(spec)
            set_aside(directory, spec.stem, campaign, sidecar=meta)
            futures.append(pool.submit(write, run, meta))
        for future in futures:
            sidecar_path = future.result()
            campaign = record_run(directory, campaign, sidecar_path)
            written.append(sidecar_path.stem)
            if progress:
                progress(sidecar_path.stem)
    for stem in kept:  # a folder written before campaign.json existed still gets listed
        if not any(r.get("stem") == stem for r in campaign["runs"]):
            campaign = record_run(directory, campaign, directory / f"{stem}.json")
    return CampaignResult(directory=directory, written=written, kept=kept, simulated_seconds=simulated)


def set_aside(directory: Path, stem: str, campaign: dict, *, sidecar: dict) -> str | None:
    """Move what an earlier attempt at ``stem`` left to ``STEM.incomplete-N.*`` (or ``.replaced-N``); the new stem.

    A ``.csv.part`` without its ``.csv`` is a session killed mid-run: it becomes the kept
    attempt's CSV (cut at its last whole line) with a sidecar marked incomplete.
    """
    directory = Path(directory)
    present = {s: directory / f"{stem}{s}" for s in RUN_SUFFIXES if (directory / f"{stem}{s}").exists()}
    if not present:
        return None
    complete = is_complete(directory, stem)
    tag = "replaced" if complete else "incomplete"
    n = 1
    while any((directory / f"{stem}.{tag}-{n}{s}").exists() for s in RUN_SUFFIXES):
        n += 1
    new = f"{stem}.{tag}-{n}"
    recovered = ".csv.part" in present and ".csv" not in present
    for suffix, path in present.items():
        target = ".csv" if recovered and suffix == ".csv.part" else suffix
        os.replace(path, directory / f"{new}{target}")
    csv_path, json_path = directory / f"{new}.csv", directory / f"{new}.json"
    if recovered:
        rows = _cut_to_last_line(csv_path)
        why = f"the process recording this run was killed; recovered from {stem}.csv.part by the next attempt"
        meta = {**sidecar, "complete": False, "samples": rows, "csv": csv_path.name, "csv_sha256": sha256_of(csv_path),
                "finished": None, "interrupted": why}
    elif json_path.exists():
        meta = json.loads(json_path.read_text(encoding="utf-8"))
        meta["csv"] = csv_path.name
    else:
        meta = None
    if meta is not None:
        meta["set_aside"] = {"of": stem, "when": now_iso()}
        write_json(json_path, meta)
    campaign["runs"] = [r for r in campaign["runs"] if r.get("stem") != stem]
    campaign.setdefault("set_aside", []).append(
        {"stem": new, "of": stem, "complete": complete, "samples": None if meta is None else meta.get("samples"),
         "when": now_iso()})
    write_json(campaign_path(directory), campaign)
    return new


def _cut_to_last_line(path: Path) -> int:
    """Cut a CSV killed mid-write after its last whole line; the number of data rows left."""
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(end)
    return max(0, data[:end].count(b"\n") - 1)
