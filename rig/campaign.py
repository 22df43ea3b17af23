"""Offline campaigns: run a plan of test programs on the twin and write the run files.

A campaign folder keeps what it already holds: a run whose files are complete is not
simulated again (unless ``overwrite``), so an interrupted campaign resumes where it
stopped. Each run is written atomically and campaign.json is rewritten after each run.
Whatever an earlier attempt at a run left is set aside (:func:`set_aside`) before the run
is done again: nothing recorded is overwritten. The CAN session resumes the same way.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from typing import TYPE_CHECKING

from rig.errors import RunFileError
from rig.runspec import RunSpec, check_plan
from rig.runfiles import (campaign_path, make_folder, new_campaign, now_iso, read_campaign, read_sidecar, record_run, sha256_of,
                          sidecar_for, write_json, write_run)

RUN_SUFFIXES = (".csv", ".json", ".csv.part", ".blf", ".asc")  # a run's files: data, sidecar, partial data, CAN logs
LOCK_FILE = ".isu.lock"

if TYPE_CHECKING:  # the CAN host side resumes with this module and must not load the twin
    from rig.model import Isu


@dataclass(frozen=True)
class CampaignResult:
    directory: Path
    written: list
    kept: list
    simulated_seconds: float


SETTINGS = ("seed", "noise", "rate_hz", "thermal_model", "unit_sha256")  # besides the conditions, what makes a run


def is_complete(directory: Path, stem: str) -> bool:
    """True when the run's CSV and sidecar exist and the sidecar says complete."""
    csv = Path(directory) / f"{stem}.csv"
    return csv.exists() and bool(read_sidecar(csv).get("complete"))


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def keep_complete(directory: Path, spec: RunSpec, settings: dict) -> bool:
    """True when a complete earlier run of ``spec`` is in the folder and may be kept.

    A complete run recorded with other conditions or settings (seed, noise, rate, thermal
    model, unit file) is not what was asked for: that is refused, naming the key, rather
    than kept silently or overwritten.

    Raises
    ------
    RunFileError
        When the earlier complete run differs from the request.
    """
    if not is_complete(directory, spec.stem):
        return False
    meta = read_sidecar(Path(directory) / f"{spec.stem}.csv")
    wanted = {**spec.conditions(), **{k: settings[k] for k in SETTINGS if k in settings}}
    for key, value in wanted.items():
        if key not in meta or not _same(meta[key], value):
            raise RunFileError(
                f"{Path(directory) / spec.stem}.json: this complete run was recorded with {key} = {meta.get(key)!r}, "
                f"the request is {value!r}; record into another --out, or give --overwrite to record it again "
                "(the earlier run is kept aside)"
            )
    return True


@contextmanager
def campaign_lock(directory: Path):
    """Hold the folder for one recording process at a time (two would move and cut each other's files)."""
    directory = make_folder(directory)
    try:
        fh = open(directory / LOCK_FILE, "a+")
    except OSError as exc:
        raise RunFileError(f"{directory}: cannot use the folder ({exc.strerror})") from None
    try:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunFileError(
                f"{directory}: another isu process is recording into this folder; wait for it to end or use another --out"
            ) from None
        yield
    finally:
        fh.close()  # closing releases the lock


def run_campaign(isu: "Isu", plan: list[RunSpec], directory: Path, *, rate_hz=1000.0, noise=1.0, seed=0,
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
    check_plan(isu.unit, plan)  # refuse bad conditions before anything is written
    with campaign_lock(directory):
        return _run_campaign(isu, plan, directory, rate_hz=rate_hz, noise=noise, seed=seed, thermal_model=thermal_model,
                             overwrite=overwrite, command=command, progress=progress, workers=workers)


def _run_campaign(isu, plan, directory, *, rate_hz, noise, seed, thermal_model, overwrite, command, progress, workers):
    from rig.programs import simulate

    campaign = read_campaign(directory) or new_campaign(unit=isu.unit, seed=seed, source="simulate", command=command)
    settings = {"seed": int(seed), "noise": float(noise), "rate_hz": float(rate_hz), "thermal_model": thermal_model,
                "unit_sha256": isu.unit.sha256}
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
            if not overwrite and keep_complete(directory, spec, settings):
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
        own = json.loads(json_path.read_text(encoding="utf-8")) if json_path.exists() else sidecar  # RunWriter's own
        meta = {**own, "complete": False, "samples": rows, "csv": csv_path.name, "csv_sha256": sha256_of(csv_path),
                "finished": None, "interrupted": why}
        meta.pop("recording", None)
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
