"""Offline campaigns: run a plan of test programs on the twin and write the run files.

A campaign folder keeps what it already holds: a run whose files are complete is not
simulated again (unless ``overwrite``), so an interrupted campaign resumes where it
stopped. Each run is written atomically; campaign.json lists the runs written (rewritten at most
every quarter second while runs finish, and when the campaign ends).
Whatever an earlier attempt at a run left is set aside (:func:`set_aside`) before the run
is done again: nothing recorded is overwritten. The CAN session resumes the same way.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import threading
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

from isu_bench import __version__
from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import json_bytes, make_folder, now_iso, read_bytes, sha256_of, write_bytes, write_json
from isu_bench.rig.layout import LOG_FORMATS
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.runfiles import formats
from isu_bench.rig.runfiles.schema import FORMAT_VERSION, REQUIRED_COLUMNS, run_schema
from isu_bench.rig.runfiles.sidecar import (check_data_format, check_recorded, confined_name, data_file_of, data_format_of,
                                            read_sidecar, sidecar_for, unit_keys)
from isu_bench.rig.runfiles.writer import write_run
from isu_bench.rig.runspec import RunSpec, check_noise, check_plan, check_rate, max_samples, sample_count

CAMPAIGN_FORMAT = "isu-bench-campaign"
CAMPAIGN_FILE = "campaign.json"
# a run's files: data, partial data (CSV lines, or an Arrow IPC stream on its way to Parquet), sidecar, CAN logs
RUN_SUFFIXES = (*(f.suffix for f in formats.FORMATS.values()), *(f.part_suffix for f in formats.FORMATS.values() if f.writes),
                ".json", *(f".{log}" for log in LOG_FORMATS))
# what a campaign writes: the written formats' data and partial data, the sidecar and campaign.json, the CAN logs
WRITTEN_SUFFIXES = (*(s for f in formats.FORMATS.values() if f.writes for s in (f.suffix, f.part_suffix)),
                    ".json", *(f".{log}" for log in LOG_FORMATS))
LOCK_FILE = ".isu.lock"


def written_here(relative: Path) -> bool:
    """Whether a campaign's writer may write at ``relative`` inside its folder: a name ending in one of
    :data:`WRITTEN_SUFFIXES`, or the folder's lock."""
    name = relative.name
    return len(relative.parts) == 1 and (name == LOCK_FILE or name.endswith(WRITTEN_SUFFIXES))
WRITERS = 4  # threads that encode and write finished runs (their fsyncs overlap)
RECORD_INTERVAL_S = 0.25  # campaign.json is rewritten at most this often while runs finish, and at the end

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
    file is what it recorded: :func:`isu_bench.rig.runfiles.sidecar.check_recorded`), ``"damaged"`` (the
    sidecar says complete but the data file is missing or not what it recorded; ``why``
    says how) or ``"incomplete"``.
    """
    sidecar = Path(directory) / f"{stem}.json"
    if not sidecar.exists():
        return None, None
    meta = read_sidecar(sidecar)
    if not meta.get("complete"):
        return "incomplete", None
    name = data_file_of(meta, sidecar)
    data = Path(directory) / (name or f"{stem}{formats.FORMATS[data_format_of(meta)].suffix}")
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
                 thermal_model="controlled", overwrite=False, command=None, progress=None,
                 data_format="csv") -> CampaignResult:
    """Simulate every run of ``plan`` into ``directory`` (see the module notes).

    The runs are simulated one after the other in the calling thread and written by
    :data:`WRITERS` threads as they come: a run's encoding and its fsyncs (which release the
    GIL) overlap the simulation of the next ones. A second simulating thread made both slower
    on a 2-core machine (the simulation holds the GIL between its numpy calls). Each run's
    noise is seeded by the run, so the order the writes finish in changes nothing, and
    campaign.json lists the runs in the plan's order.

    Parameters
    ----------
    progress : callable, optional
        Called with each run's stem when its files are written, in the plan's order.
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
                             overwrite=overwrite, command=command, progress=progress,
                             data_format=data_format)


def _run_campaign(isu, plan, directory, *, rate_hz, noise, seed, thermal_model, overwrite, command, progress, data_format):
    from isu_bench.rig.programs import simulate

    campaign = open_campaign(directory, unit=isu.unit, seed=seed, source="simulate", command=command, data_format=data_format)
    settings = {"seed": int(seed), "noise": float(noise), "rate_hz": float(rate_hz), "thermal_model": thermal_model,
                "unit_sha256": isu.unit.sha256, "data_format": data_format}
    kept, aside = [], []
    recorder = _Recorder(directory, campaign)
    budget = _Budget(max_samples())

    def write(index, run, meta, samples):
        try:
            path = write_run(directory, run.spec.stem, run.columns, meta, data_format=data_format)
            recorder.finished(index, path)
            return path
        finally:
            budget.release(samples)

    todo = []  # first what to keep and what to set aside (a run recorded otherwise is refused before any is simulated)
    for spec in plan:
        if not overwrite and keep_complete(directory, spec, settings):
            kept.append(spec.stem)
            if progress:
                progress(spec.stem)
            continue
        meta = _sidecar(isu, spec, directory, seed=seed, rate_hz=rate_hz, noise=noise, thermal_model=thermal_model,
                        command=command, data_format=data_format)
        moved = set_aside(directory, spec.stem, campaign, sidecar=meta)
        if moved:
            aside.append(moved)
        todo.append((spec, meta))
    try:
        simulated = _simulate_and_write(
            todo, lambda spec: simulate(isu, spec, rate_hz=rate_hz, noise=noise, seed=seed, thermal_model=thermal_model),
            write, budget, rate_hz=rate_hz, progress=progress)
    finally:
        recorder.flush()  # every run written is listed, whatever stopped the campaign
    for stem in kept:  # a folder written before campaign.json existed still gets listed
        if not any(r.get("stem") == stem for r in campaign["runs"]):
            campaign = record_run(directory, campaign, directory / f"{stem}.json")
    return CampaignResult(directory=directory, written=recorder.written, kept=kept, simulated_seconds=simulated,
                          set_aside=aside)


def _simulate_and_write(todo, simulate_run, write, budget, *, rate_hz, progress) -> float:
    """Simulate each run here and write it in :data:`WRITERS` threads; the seconds simulated.

    The samples simulated and not yet written are held below what the machine can hold
    (``budget``); ``progress`` hears of each run in the plan's order once its files are written.
    """
    simulated = 0.0
    with ThreadPoolExecutor(max_workers=WRITERS, thread_name_prefix="isu-write") as writers:
        pending: deque = deque()

        def report(future):
            sidecar_path = future.result()
            if progress:
                progress(sidecar_path.stem)

        try:
            for index, (spec, meta) in enumerate(todo):
                samples = sample_count(spec, rate_hz)
                budget.acquire(samples)
                try:
                    run = simulate_run(spec)
                except BaseException:
                    budget.release(samples)
                    raise
                simulated += len(run.columns["time_s"]) / rate_hz
                pending.append(writers.submit(write, index, run, meta, samples))
                del run
                while pending and pending[0].done():
                    report(pending.popleft())
            while pending:
                report(pending.popleft())
        except BaseException:
            for future in pending:
                future.cancel()
            raise
    return simulated


def _sidecar(isu, spec, directory, *, seed, rate_hz, noise, thermal_model, command, data_format) -> dict:
    return sidecar_for(spec.conditions(), unit=isu.unit, seed=seed, rate_hz=rate_hz, noise=noise, source="simulate",
                       extra={"thermal_model": thermal_model, "command": command}, directory=directory,
                       data_format=data_format)


class _Budget:
    """Samples simulated and not yet written, held below ``limit`` (one run always passes, however long)."""

    def __init__(self, limit: int):
        self.limit, self.held = limit, 0
        self._cond = threading.Condition()

    def acquire(self, samples: int) -> None:
        with self._cond:
            self._cond.wait_for(lambda: self.held == 0 or self.held + samples <= self.limit)
            self.held += samples

    def release(self, samples: int) -> None:
        with self._cond:
            self.held -= samples
            self._cond.notify_all()


class _Recorder:
    """campaign.json updated as runs finish, listing them in the plan's order.

    Runs finish in any order in the writer threads; each is entered once those before it are.
    campaign.json is rewritten by one thread at a time, at most every :data:`RECORD_INTERVAL_S`
    while runs finish faster than that (a 24-run campaign takes a tenth of a second: a rewrite
    and its fsync per run were a third of its writing), and once more when the campaign ends
    (:meth:`flush`). A campaign killed in between leaves the last runs' files complete on disk
    and out of campaign.json; the next attempt keeps them and lists them.
    """

    def __init__(self, directory: Path, campaign: dict):
        self.directory, self.campaign = Path(directory), campaign
        self.lock = threading.Lock()  # the campaign dict
        self._writing = threading.Lock()  # campaign.json
        self._finished: dict[int, Path] = {}
        self._dirty = False
        self._last = -math.inf
        self.written: list[str] = []

    def finished(self, index: int, sidecar_path: Path) -> None:
        with self.lock:
            self._finished[index] = sidecar_path
            while len(self.written) in self._finished:
                path = self._finished.pop(len(self.written))
                _enter_run(self.campaign, path)
                self.written.append(path.stem)
                self._dirty = True
        if time.monotonic() - self._last >= RECORD_INTERVAL_S:
            self.flush()

    def flush(self) -> None:
        """Rewrite campaign.json if a run was entered since its last rewrite (one thread at a time)."""
        while True:
            if not self._writing.acquire(blocking=False):
                return  # the thread writing now writes this update too (it checks again before it lets go)
            try:
                while True:
                    with self.lock:
                        if not self._dirty:
                            break
                        data = json_bytes(self.campaign)
                        self._dirty = False
                        self._last = time.monotonic()
                    write_bytes(campaign_path(self.directory), data)
            finally:
                self._writing.release()
            with self.lock:
                if not self._dirty:
                    return


def set_aside(directory: Path, stem: str, campaign: dict, *, sidecar: dict) -> str | None:
    """Move what an earlier attempt at ``stem`` left to ``STEM.TAG-N.*``; the new stem, or None when nothing was there.

    TAG is ``incomplete`` (the attempt was cut short), ``replaced`` (a complete run redone
    with ``overwrite``) or ``damaged`` (its sidecar says complete but the data file is not
    what it recorded; the set-aside sidecar's ``damaged`` says how). A ``.csv.part`` or
    ``.parquet.part`` without its data file is a session killed mid-run: it becomes the kept
    attempt's data file (made whole by its format: a CSV cut at its last whole line; the Arrow
    stream's whole batches written as Parquet) with a sidecar marked incomplete.
    """
    directory = Path(directory)
    names = _names_of(directory, stem)
    present = {s: directory / f"{stem}{s}" for s in RUN_SUFFIXES if f"{stem}{s}" in names}
    if not present:
        return None
    state, why = run_state(directory, stem)
    tag = {"complete": "replaced", "damaged": "damaged"}.get(state, "incomplete")
    n = 1
    while any(f"{stem}.{tag}-{n}{s}" in names for s in RUN_SUFFIXES):
        n += 1
    new = f"{stem}.{tag}-{n}"
    parts = [f for f in formats.FORMATS.values() if f.writes and f.part_suffix in present and f.suffix not in present]
    for suffix, path in present.items():
        target = suffix.removesuffix(formats.PART) if any(suffix == f.part_suffix for f in parts) else suffix
        os.replace(path, directory / f"{new}{target}")
    json_path = directory / f"{new}.json"
    own = json.loads(json_path.read_text(encoding="utf-8")) if json_path.exists() else None  # RunWriter's own
    meta = None
    if parts:
        fmt = parts[0]
        data_path = directory / f"{new}{fmt.suffix}"
        base = own or sidecar
        empty = run_schema(REQUIRED_COLUMNS.get(base.get("program") or programs.DEFAULT, REQUIRED_COLUMNS[programs.DEFAULT]))
        rows = fmt.module.recover(data_path, empty)
        why_cut = f"the process recording this run was killed; recovered from {stem}{fmt.part_suffix} by the next attempt"
        meta = {**base, "data_format": fmt.name, "complete": False, "samples": rows, fmt.name: data_path.name,
                f"{fmt.name}_sha256": sha256_of(data_path), "finished": None, "interrupted": why_cut}
        meta.pop("recording", None)
    elif own is not None:
        meta = own
        fmt = formats.FORMATS[data_format_of(meta)]
        data_path = directory / f"{new}{fmt.suffix}"
        meta[fmt.name] = data_path.name
        if meta.pop("recording", None) and data_path.exists():  # killed between its data file and its final sidecar
            rows = fmt.module.count_rows(data_path, read_bytes(data_path))
            meta.update({"complete": False, "samples": rows, f"{fmt.name}_sha256": sha256_of(data_path),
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


def _names_of(directory: Path, stem: str) -> set[str]:
    """The names in the folder that start with ``stem`` (one listing instead of a lookup per suffix and attempt)."""
    try:
        with os.scandir(directory) as entries:
            return {e.name for e in entries if e.name.startswith(stem)}
    except FileNotFoundError:
        return set()


# --- campaign.json ------------------------------------------------------------------------------
def campaign_path(directory: Path) -> Path:
    return Path(directory) / CAMPAIGN_FILE


def read_campaign(directory: Path) -> dict | None:
    """campaign.json of a folder, or None when there is none.

    Raises
    ------
    RunFileError
        campaign.json is not a campaign file, or names a file outside its folder.
    """
    path = campaign_path(directory)
    if not path.exists():
        return None
    try:
        data = json.loads(read_bytes(path, what="campaign file").decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise RunFileError(f"{path}: not a valid campaign file ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("runs"), list):
        raise RunFileError(f"{path}: a campaign file needs a list 'runs'")
    names = " or ".join(f"whose '{name}' names its {name} file" for name in formats.DATA_FORMATS)
    for i, entry in enumerate(data["runs"]):
        if not isinstance(entry, dict) or data_file_of(entry, path, f"runs[{i}]") is None:
            raise RunFileError(f"{path}: runs[{i}] must be an object {names}, found {entry!r}")
        if "sidecar" in entry:
            confined_name(entry["sidecar"], path, f"runs[{i}].sidecar")
    return data


def new_campaign(*, unit, seed, source, command=None, extra=None, directory=None, data_format: str = "csv") -> dict:
    """A new campaign.json's keys; ``directory`` is the campaign folder (see :func:`isu_bench.rig.runfiles.sidecar.sidecar_for`)."""
    camp = {
        "format": CAMPAIGN_FORMAT,
        "format_version": FORMAT_VERSION,
        "version": __version__,
        "created": now_iso(),
        "source": source,
        "data_format": check_data_format(data_format),
        **unit_keys(unit, directory),
        "seed": int(seed),
        "command": command,
        "runs": [],
    }
    camp.update(extra or {})
    return camp


def open_campaign(directory: Path, *, unit, seed, source, command=None, data_format: str = "csv") -> dict:
    """The folder's campaign.json, or a new one; a campaign holds runs of one data format.

    Raises
    ------
    RunFileError
        campaign.json is malformed (or names a file outside the folder), or records another
        data format than ``data_format``.
    """
    campaign = read_campaign(directory)
    if campaign is None:
        return new_campaign(unit=unit, seed=seed, source=source, command=command, directory=directory,
                            data_format=data_format)
    have = campaign.get("data_format", "csv")
    if have != data_format:
        raise RunFileError(f"{campaign_path(directory)}: this campaign's runs are {have} files and a campaign holds one "
                           f"data format; record --format {data_format} into another --out (or use --format {have})")
    return campaign


def _enter_run(campaign: dict, sidecar_path: Path) -> None:
    meta = json.loads(Path(sidecar_path).read_text(encoding="utf-8"))
    fmt = data_format_of(meta)
    entry = {
        "stem": Path(sidecar_path).stem,
        fmt: data_file_of(meta, Path(sidecar_path)) or Path(sidecar_path).with_suffix(formats.FORMATS[fmt].suffix).name,
        "sidecar": Path(sidecar_path).name,
        "program": meta.get("program"),
        "complete": bool(meta.get("complete")),
        "samples": meta.get("samples"),
    }
    campaign["runs"] = [r for r in campaign["runs"] if r.get("stem") != entry["stem"]]
    campaign["runs"].append(entry)
    campaign["updated"] = now_iso()


def record_run(directory: Path, campaign: dict, sidecar_path: Path) -> dict:
    """Add or replace a run's entry in the campaign and rewrite campaign.json atomically."""
    _enter_run(campaign, sidecar_path)
    write_json(campaign_path(directory), campaign)
    return campaign


def run_paths(paths) -> list[Path]:
    """Expand files, folders and campaign.json files into the run data files they name, in order.

    A folder with a campaign.json contributes the runs it lists; a folder without one, every
    file of a run-table format's suffix (:data:`isu_bench.rig.runfiles.formats.SUFFIXES`) in it.
    """
    out: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            camp = read_campaign(p)
            if camp is not None:
                out.extend(p / data_file_of(r) for r in camp["runs"])
            else:
                out.extend(sorted(f for suffix in formats.SUFFIXES for f in p.glob(f"*{suffix}")))
        elif p.name == CAMPAIGN_FILE:
            camp = read_campaign(p.parent)
            out.extend(p.parent / data_file_of(r) for r in camp["runs"])
        elif p.exists():
            out.append(p)
        else:
            raise RunFileError(f"{p}: no such file or folder")
    if not out:
        raise RunFileError(f"no run files found in {', '.join(map(str, paths))}")
    return list(dict.fromkeys(out))
