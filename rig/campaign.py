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
import threading
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runspec import RunSpec, check_noise, check_plan, check_rate
from isu_bench.rig.runfiles import (SUFFIXES, REQUIRED_COLUMNS, campaign_path, check_data_format, check_recorded, data_file_of,
                          data_format_of, encode_table, make_folder, now_iso, open_campaign, read_ipc_stream, read_sidecar,
                          record_run, sha256_of, sidecar_for, write_bytes, write_json, write_run, run_schema)

# a run's files: data, sidecar, partial data (CSV lines, or an Arrow IPC stream on its way to Parquet), CAN logs
RUN_SUFFIXES = (".csv", ".parquet", ".json", ".csv.part", ".parquet.part", ".blf", ".asc", ".mf4")
LOCK_FILE = ".isu.lock"

if TYPE_CHECKING:  # the CAN host side resumes with this module and must not load the twin
    from isu_bench.rig.model import Isu


@dataclass(frozen=True)
class CampaignResult:
    directory: Path
    written: list
    kept: list
    simulated_seconds: float
    set_aside: list = field(default_factory=list)


# besides the conditions, what makes a run; a sidecar of format version 1 recorded CSV
SETTINGS = ("seed", "noise", "rate_hz", "thermal_model", "unit_sha256", "data_format")
_RECORDED_DEFAULTS = {"data_format": "csv"}


def run_state(directory: Path, stem: str) -> tuple[str | None, str | None]:
    """What the folder holds of run ``stem``: ``(state, why)``.

    ``state`` is None (no sidecar), ``"complete"`` (the sidecar says complete and its data
    file is what it recorded: :func:`isu_bench.rig.runfiles.check_recorded`), ``"damaged"`` (the
    sidecar says complete but the data file is missing or not what it recorded; ``why``
    says how) or ``"incomplete"``.
    """
    sidecar = Path(directory) / f"{stem}.json"
    if not sidecar.exists():
        return None, None
    meta = read_sidecar(sidecar)
    if not meta.get("complete"):
        return "incomplete", None
    name = data_file_of(meta)
    data = Path(directory) / (name or f"{stem}{SUFFIXES[data_format_of(meta)]}")
    if not data.exists():
        return "damaged", f"{data.name}: the sidecar says complete but the data file is missing"
    try:
        check_recorded(data, meta)
    except RunFileError as exc:
        return "damaged", str(exc)
    return "complete", None


def is_complete(directory: Path, stem: str) -> bool:
    """True when the run's data file and sidecar exist, the sidecar says complete and the file is what it recorded."""
    return run_state(directory, stem)[0] == "complete"


def _same(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def keep_complete(directory: Path, spec: RunSpec, settings: dict) -> bool:
    """True when a complete earlier run of ``spec`` is in the folder and may be kept.

    A complete run recorded with other conditions or settings (seed, noise, rate, thermal
    model, unit file, data format) is not what was asked for: that is refused, naming the
    key, rather than kept silently or overwritten. A run whose data file is not what its
    sidecar recorded (cut or changed since) is not complete: it is redone.

    Raises
    ------
    RunFileError
        When the earlier complete run differs from the request.
    """
    if not is_complete(directory, spec.stem):
        return False
    meta = read_sidecar(Path(directory) / f"{spec.stem}.json")
    wanted = {**spec.conditions(), **{k: settings[k] for k in SETTINGS if k in settings}}
    for key, value in wanted.items():
        recorded = meta.get(key, _RECORDED_DEFAULTS.get(key))
        if recorded is None or not _same(recorded, value):
            raise RunFileError(
                f"{Path(directory) / spec.stem}.json: this complete run was recorded with {key} = {recorded!r}, "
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
                 thermal_model="controlled", overwrite=False, command=None, progress=None, workers=2,
                 data_format="csv") -> CampaignResult:
    """Simulate every run of ``plan`` into ``directory`` (see the module notes).

    Parameters
    ----------
    progress : callable, optional
        Called with each run's stem when its files are written.
    workers : int, keyword-only
        Threads that simulate and write the runs, each run whole in one of them (numpy and pyarrow
        release the GIL); each run's noise is seeded by the run, so the order they finish in
        changes nothing, and campaign.json lists them in the plan's order.
    data_format : {"csv", "parquet"}, keyword-only
        The runs' data files (a campaign holds one format).
    """
    directory = Path(directory)
    # refuse bad conditions and settings before anything is written
    check_data_format(data_format)
    check_rate(rate_hz)
    check_noise(noise)
    check_plan(isu.unit, plan, rate_hz=rate_hz)
    with campaign_lock(directory):
        return _run_campaign(isu, plan, directory, rate_hz=rate_hz, noise=noise, seed=seed, thermal_model=thermal_model,
                             overwrite=overwrite, command=command, progress=progress, workers=workers,
                             data_format=data_format)


def _run_campaign(isu, plan, directory, *, rate_hz, noise, seed, thermal_model, overwrite, command, progress, workers,
                  data_format):
    from isu_bench.rig.programs import simulate

    campaign = open_campaign(directory, unit=isu.unit, seed=seed, source="simulate", command=command, data_format=data_format)
    settings = {"seed": int(seed), "noise": float(noise), "rate_hz": float(rate_hz), "thermal_model": thermal_model,
                "unit_sha256": isu.unit.sha256, "data_format": data_format}
    written, kept, aside, simulated = [], [], [], 0.0

    def sidecar(spec):
        return sidecar_for(
            spec.conditions(), unit=isu.unit, seed=seed, rate_hz=rate_hz, noise=noise, source="simulate",
            extra={"thermal_model": thermal_model, "command": command}, directory=directory, data_format=data_format,
        )

    lock = threading.Lock()  # campaign.json is updated by the writer threads, in the plan's order
    finished: dict[int, Path] = {}

    def write(index, run, meta):
        sidecar_path = write_run(directory, run.spec.stem, run.columns, meta, data_format=data_format)
        with lock:
            finished[index] = sidecar_path
            while len(written) in finished:
                path = finished.pop(len(written))
                record_run(directory, campaign, path)
                written.append(path.stem)
        return sidecar_path

    def simulate_and_write(index, spec, meta):
        run = simulate(isu, spec, rate_hz=rate_hz, noise=noise, seed=seed, thermal_model=thermal_model)
        return write(index, run, meta), len(run.columns["time_s"]) / rate_hz

    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = []
        for spec in plan:
            if not overwrite and keep_complete(directory, spec, settings):
                kept.append(spec.stem)
                if progress:
                    progress(spec.stem)
                continue
            meta = sidecar(spec)
            with lock:
                moved = set_aside(directory, spec.stem, campaign, sidecar=meta)
            if moved:
                aside.append(moved)
            futures.append(pool.submit(simulate_and_write, len(futures), spec, meta))
        for future in futures:
            sidecar_path, seconds = future.result()
            simulated += seconds
            if progress:
                progress(sidecar_path.stem)
    for stem in kept:  # a folder written before campaign.json existed still gets listed
        if not any(r.get("stem") == stem for r in campaign["runs"]):
            campaign = record_run(directory, campaign, directory / f"{stem}.json")
    return CampaignResult(directory=directory, written=written, kept=kept, simulated_seconds=simulated, set_aside=aside)


def set_aside(directory: Path, stem: str, campaign: dict, *, sidecar: dict) -> str | None:
    """Move what an earlier attempt at ``stem`` left to ``STEM.TAG-N.*``; the new stem, or None when nothing was there.

    TAG is ``incomplete`` (the attempt was cut short), ``replaced`` (a complete run redone
    with ``overwrite``) or ``damaged`` (its sidecar says complete but the data file is not
    what it recorded; the set-aside sidecar's ``damaged`` says how). A ``.csv.part`` or
    ``.parquet.part`` without its data file is a session killed mid-run: it becomes the kept
    attempt's data file (a CSV cut at its last whole line; the Arrow stream's whole batches
    written as Parquet) with a sidecar marked incomplete.
    """
    directory = Path(directory)
    present = {s: directory / f"{stem}{s}" for s in RUN_SUFFIXES if (directory / f"{stem}{s}").exists()}
    if not present:
        return None
    state, why = run_state(directory, stem)
    tag = {"complete": "replaced", "damaged": "damaged"}.get(state, "incomplete")
    n = 1
    while any((directory / f"{stem}.{tag}-{n}{s}").exists() for s in RUN_SUFFIXES):
        n += 1
    new = f"{stem}.{tag}-{n}"
    parts = [s for s in (".csv.part", ".parquet.part") if s in present and s.removesuffix(".part") not in present]
    for suffix, path in present.items():
        target = suffix.removesuffix(".part") if suffix in parts else suffix
        os.replace(path, directory / f"{new}{target}")
    json_path = directory / f"{new}.json"
    own = json.loads(json_path.read_text(encoding="utf-8")) if json_path.exists() else None  # RunWriter's own
    meta = None
    if parts:
        fmt = parts[0].removesuffix(".part").lstrip(".")
        data_path = directory / f"{new}.{fmt}"
        base = own or sidecar
        rows = _cut_to_last_line(data_path) if fmt == "csv" else _stream_to_parquet(data_path, base.get("program"))
        why_cut = f"the process recording this run was killed; recovered from {stem}.{fmt}.part by the next attempt"
        meta = {**base, "data_format": fmt, "complete": False, "samples": rows, fmt: data_path.name,
                f"{fmt}_sha256": sha256_of(data_path), "finished": None, "interrupted": why_cut}
        meta.pop("recording", None)
    elif own is not None:
        meta = own
        fmt = data_format_of(meta)
        data_path = directory / f"{new}.{fmt}"
        meta[fmt] = data_path.name
        if meta.pop("recording", None) and data_path.exists():  # killed between its data file and its final sidecar
            meta.update({"complete": False, "samples": _rows(data_path, fmt), f"{fmt}_sha256": sha256_of(data_path),
                         "finished": None, "interrupted": "the process recording this run was killed before it wrote "
                                                          "the final sidecar; recovered by the next attempt"})
        if state == "damaged":
            meta["damaged"] = why
    if meta is not None:
        meta["set_aside"] = {"of": stem, "when": now_iso()}
        write_json(json_path, meta)
    campaign["runs"] = [r for r in campaign["runs"] if r.get("stem") != stem]
    campaign.setdefault("set_aside", []).append(
        {"stem": new, "of": stem, "complete": state == "complete", "samples": None if meta is None else meta.get("samples"),
         "when": now_iso()})
    write_json(campaign_path(directory), campaign)
    return new


def _rows(path: Path, fmt: str) -> int:
    if fmt == "parquet":
        import pyarrow.parquet as pq

        return pq.ParquetFile(path).metadata.num_rows
    data = path.read_bytes()
    return max(0, sum(1 for line in data.split(b"\n") if line.strip()) - 1)


def _stream_to_parquet(path: Path, program: str | None) -> int:
    """Rewrite a killed Parquet run's Arrow IPC stream as a Parquet file; the rows it kept."""
    empty = run_schema(REQUIRED_COLUMNS.get(program or programs.DEFAULT, REQUIRED_COLUMNS[programs.DEFAULT]))
    table = read_ipc_stream(path, empty)
    write_bytes(path, encode_table(table, "parquet"))
    return table.num_rows


def _cut_to_last_line(path: Path) -> int:
    """Cut a CSV killed mid-write after its last whole line; the number of data rows left."""
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as fh:
            fh.truncate(end)
    return max(0, data[:end].count(b"\n") - 1)
