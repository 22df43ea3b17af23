"""A campaign over CAN: command each run of a plan, record it in the run file format, resume.

Each run gets the twin's files (``STEM.csv``, ``STEM.json``, campaign.json) written by
:class:`isu_bench.rig.runfiles.writer.RunWriter`, plus the raw frames in a python-can log (``STEM.blf``,
``STEM.asc`` or ``STEM.mf4``) stamped with the rig's sample time (:mod:`isu_bench.rig.can.rawlog`). The sidecar's ``can`` section holds the frame counts of
:mod:`isu_bench.rig.can.recorder`; ``complete`` is true only when the rig finished the run and every
sample arrived.

Resuming follows :mod:`isu_bench.rig.campaign`: a complete run is kept (unless ``overwrite``) when it
was recorded with the same conditions and the rig's same settings (seed, noise, rate,
thermal model, unit file; :func:`isu_bench.rig.campaign.keep_complete`), and refused, naming the key,
when it was not; a run that is not complete gets done again, and whatever an earlier
attempt left (an incomplete run, or the ``.csv.part`` of a session that was killed) is
first set aside under ``STEM.incomplete-N.*`` (``STEM.replaced-N.*`` for a complete run
redone with ``overwrite``), listed in campaign.json's ``set_aside``. Nothing recorded is
overwritten, and one process at a time records into a folder
(:func:`isu_bench.rig.campaign.campaign_lock`).

The session needs the unit file (:class:`isu_bench.rig.unit.Unit`: the conditions it allows, its
hash), never the twin: against a real bench nothing here computes physics.
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from tqdm import tqdm

from isu_bench.rig.campaign import SETTINGS, campaign_lock, campaign_path, keep_complete, open_campaign, record_run, set_aside
from isu_bench.rig.can.client import RigClient, RigInfo
from isu_bench.rig.can.codec import CSV_COLUMNS, PROTOCOL_VERSION
from isu_bench.rig.can.errors import ProtocolError, RigLost
from isu_bench.rig.can.rawlog import LOG_FORMATS, SampleTimeLog, check_format, open_writer
from isu_bench.rig.can.recorder import RunRecorder
from isu_bench.rig.errors import IsuError
from isu_bench.rig.runspec import RunSpec, check_plan, sample_times
from isu_bench.rig.fileio import make_folder, now_iso, write_json
from isu_bench.rig.runfiles.sidecar import check_data_format, read_sidecar, sidecar_for
from isu_bench.rig.runfiles.writer import RunWriter

if TYPE_CHECKING:
    from isu_bench.rig.unit import Unit  # loading a unit file validates it with the physics; the session only reads it

SOURCE = "can-session"
RIG_FLAGS = {"seed": "--seed", "noise": "--noise", "rate_hz": "--rate-hz", "thermal_model": "--thermal"}


@dataclass
class SessionResult:
    """What a session did: runs recorded (with their ``can`` counts), runs kept, runs set aside."""

    directory: Path
    runs: list = field(default_factory=list)
    kept: list = field(default_factory=list)
    set_aside: list = field(default_factory=list)

    def totals(self) -> dict:
        keys = ("samples_written", "frames_received", "frames_lost", "frames_duplicated", "frames_crc_failed",
                "frames_out_of_sequence", "frames_malformed")
        out = {k: sum(r[k] or 0 for r in self.runs) for k in keys}
        out["wall_s"] = round(sum(r["wall_s"] for r in self.runs), 3)
        out["frames_per_s"] = round(out["frames_received"] / out["wall_s"]) if out["wall_s"] > 0 else None
        return out


def check_rig(info: RigInfo, unit, expect: dict | None = None) -> None:
    """The rig must speak our protocol, run our unit and, where asked, our seed, noise, rate and thermal model."""
    if info.protocol_version != PROTOCOL_VERSION:
        raise ProtocolError(f"the rig speaks protocol version {info.protocol_version}; this client speaks {PROTOCOL_VERSION}")
    if info.unit_sha_prefix != unit.sha256[:12]:
        raise ProtocolError(f"the rig runs a unit whose SHA-256 starts {info.unit_sha_prefix}; this session's unit "
                            f"{unit.path} has {unit.sha256[:12]}: give `isu rig serve` and `isu rig session` the same --unit")
    for key, wanted in (expect or {}).items():
        have = getattr(info, key)
        if wanted is not None and have != wanted:
            flag = RIG_FLAGS[key]
            raise ProtocolError(f"the rig runs {key} = {have}, this session asked for {wanted}: start the rig with "
                                f"`isu rig serve {flag} {wanted}` or drop {flag}")


def run_session(client: RigClient, unit: Unit, plan: list[RunSpec], directory: Path, *, fast: bool = False,
                log_format: str = "blf", overwrite: bool = False, command: str | None = None,
                transport: str = "virtual", expect: dict | None = None, progress: bool = True,
                data_format: str = "csv") -> SessionResult:
    """Record every run of ``plan`` for ``unit`` into ``directory`` over ``client``'s bus (see the module notes).

    Raises
    ------
    ProgramError, ProtocolError
        Before anything is written: a condition the unit cannot run, two runs sharing a
        file stem, a value the protocol cannot command, a rig that is not the one asked for.
    RunFileError
        Before anything is recorded: a complete earlier run with other conditions or
        settings, another process recording into the folder, a folder that cannot be made.
    RigLost, RigFault
        After closing the run in progress as incomplete (every sample received kept) and
        updating campaign.json; the next session with the same folder resumes.

    The client's heartbeat stops when the session returns or raises (:meth:`RigClient.close`):
    a host that is done no longer keeps the rig's watchdog satisfied.
    """
    check_format(log_format)
    directory = Path(directory)
    check_data_format(data_format)
    check_plan(unit, plan)
    for spec in plan:
        client.codec.encode_setup(spec)  # what the DBC cannot carry
    try:
        info = client.connect()
        check_rig(info, unit, expect)
        check_plan(unit, plan, rate_hz=info.rate_hz)  # the sample counts at the rig's rate
        make_folder(directory)
        with campaign_lock(directory):
            return _run_session(client, info, unit, plan, directory, fast=fast, log_format=log_format,
                                overwrite=overwrite, command=command, transport=transport, progress=progress,
                                data_format=data_format)
    finally:
        client.close()


def _run_session(client, info, unit, plan, directory, *, fast, log_format, overwrite, command, transport, progress,
                 data_format):
    rig_settings = dict(unit=unit, seed=info.seed, rate_hz=info.rate_hz, noise=info.noise, source=SOURCE,
                        extra={"thermal_model": info.thermal_model, "command": command}, directory=directory,
                        data_format=data_format)
    settings = {k: v for k, v in sidecar_for({}, **rig_settings).items() if k in SETTINGS}  # as the sidecars hold them
    campaign = open_campaign(directory, unit=unit, seed=info.seed, source=SOURCE, command=command, data_format=data_format)
    result = SessionResult(directory=directory)
    started = now_iso()
    result.kept = [s.stem for s in plan if not overwrite and keep_complete(directory, s, settings)]
    todo = [s for s in plan if s.stem not in result.kept]
    try:
        with tqdm(total=len(plan), initial=len(result.kept), desc="campaign", unit="run", disable=None if progress else True,
                  file=sys.stderr, position=0) as bar:
            for spec in todo:
                meta = sidecar_for(spec.conditions(), **rig_settings)
                aside = set_aside(directory, spec.stem, campaign, sidecar=meta)
                if aside:
                    relink_raw_log(directory, spec.stem, aside)
                    result.set_aside.append(aside)
                result.runs.append(_record_run(client, spec, directory, campaign, meta, info=info, fast=fast,
                                               log_format=log_format, transport=transport, progress=progress))
                bar.update(1)
    finally:
        for stem in result.kept:  # a folder written before campaign.json existed still gets listed
            if not any(r.get("stem") == stem for r in campaign["runs"]):
                record_run(directory, campaign, directory / f"{stem}.json")
        if result.runs:
            campaign.setdefault("can_sessions", []).append(
                {"started": started, "finished": now_iso(), "transport": transport, "pacing": _pacing(fast),
                 "command": command, "runs": len(result.runs), "kept": len(result.kept), **result.totals()})
            write_json(campaign_path(directory), campaign)
    return result


def _pacing(fast: bool) -> str:
    return "fast" if fast else "realtime"


RAW_LOG_SUFFIXES = tuple(f".{f}" for f in LOG_FORMATS)
# counted by the recording process as it goes: unknown for a run whose process was killed
UNCOUNTED = ("samples_sent", "samples_incomplete", "frames_expected", "frames_received", "frames_lost", "frames_duplicated",
             "frames_crc_failed", "frames_malformed", "frames_out_of_sequence", "frames_conflicting",
             "frames_unplaceable", "frames_beyond_run", "statuses_ignored", "wall_s", "frames_per_s")


def relink_raw_log(directory: Path, stem: str, aside: str) -> None:
    """Point a set-aside attempt's sidecar at its raw log, renamed with it, and finish a killed attempt's ``can`` block.

    A session writes the run's ``can`` block twice: its start (transport, pacing, raw log,
    run counter) in the sidecar it writes first, and the counts when the run closes. An
    attempt whose process was killed has the start only: its counts become null (nobody
    counted them) and ``samples_written`` what was recovered. An empty raw log (python-can's
    MF4 writer writes its file only when the run ends) holds nothing: it is removed, and the
    sidecar's ``raw_log_note`` says so.
    """
    path = directory / f"{aside}.json"
    meta = read_sidecar(path) if path.exists() else {}
    can = meta.get("can")
    for suffix in RAW_LOG_SUFFIXES:  # an empty log that no sidecar mentions (killed before the run began)
        log = directory / f"{aside}{suffix}"
        if not can and log.exists() and log.stat().st_size == 0:
            log.unlink()
    if not isinstance(can, dict):
        return
    old = str(can.get("raw_log") or "")
    suffix = old[len(stem):] if old.startswith(stem) else ""
    log = directory / f"{aside}{suffix}"
    if suffix in RAW_LOG_SUFFIXES and log.exists() and log.stat().st_size > 0:
        can["raw_log"] = log.name
    elif suffix in RAW_LOG_SUFFIXES and log.exists():
        log.unlink()
        can["raw_log"] = None
        can["raw_log_note"] = (f"{log.name} was empty and was removed: the process recording the run was killed before "
                               f"the log was written ({suffix[1:].upper()} logs are written when the run ends)")
    elif old:
        can["raw_log"] = None
        can["raw_log_note"] = f"{old}, the raw log of this attempt, was not found when it was set aside"
    if "frames_received" not in can:  # only the start: the recording process was killed
        can.update({key: None for key in UNCOUNTED})
        can["samples_written"] = int(meta.get("samples") or 0)
        can["interrupted"] = meta.get("interrupted") or "the process recording this run was killed"
    write_json(path, meta)


def _record_run(client: RigClient, spec: RunSpec, directory: Path, campaign: dict, sidecar: dict, *, info: RigInfo,
                fast: bool, log_format: str, transport: str, progress: bool) -> dict:
    """Command one run and record it; the run's summary (its sidecar's ``can`` section plus stem and complete)."""
    log_path = directory / f"{spec.stem}.{log_format}"
    raw_log = SampleTimeLog(open_writer(log_path), info.rate_hz)
    client.listener = raw_log
    malformed_before = client.frames_malformed
    try:
        run_counter = client.start(spec, fast=fast)
    except BaseException:
        client.listener = None
        raw_log.stop()
        log_path.unlink(missing_ok=True)  # nothing was recorded: a refused START leaves no run behind
        raise
    raw_log.start_stream()
    n_expected = len(sample_times(spec, info.rate_hz))
    can_start = {"transport": transport, "pacing": _pacing(fast), "raw_log": log_path.name, "log_time": "sample",
                 "rig_run_counter": run_counter, "samples_expected": n_expected}
    # the sidecar written first holds the start of the can block: a killed session's run keeps its link to the log
    writer = RunWriter(directory, spec.stem, CSV_COLUMNS[spec.program], {**sidecar, "can": can_start})
    recorder = RunRecorder(client.codec, spec.program, n_expected, info.rate_hz, writer, log=raw_log)
    bar = tqdm(total=n_expected, desc=spec.stem, unit="sample", leave=False, disable=None if progress else True,
               file=sys.stderr, position=1)
    started = time.perf_counter()
    outcome, error = None, None
    try:
        outcome = client.acquire(spec, run_counter, recorder, progress=lambda n: bar.update(n - bar.n))
    except BaseException as exc:  # KeyboardInterrupt included: the run is closed as incomplete below
        error = exc
        recorder.finish()
        if not isinstance(exc, RigLost):
            try:
                client.command("STOP")
            except IsuError:
                pass
    finally:
        client.listener = None
        raw_log.stop()
        bar.close()
    wall = time.perf_counter() - started
    summary = recorder.summary()
    summary["frames_malformed"] += client.frames_malformed - malformed_before  # status, fault, ... frames too
    complete = outcome is not None and outcome.done and summary["samples_written"] == n_expected
    meta = {**can_start, **summary, "wall_s": round(wall, 3),
            "frames_per_s": round(summary["frames_received"] / wall) if wall > 0 else None,
            "arrival": raw_log.arrival()}
    if not complete:
        meta["interrupted"] = (_describe(error) if error is not None else outcome.reason if not outcome.done
                               else f"{n_expected - summary['samples_written']} sample(s) missing (frames lost or corrupted)")
    if outcome is not None and outcome.fault:
        value = outcome.fault["Value"]
        meta["fault"] = {"code": outcome.fault["name"], "value": None if value != value else float(value)}
    record_run(directory, campaign, writer.close(complete=complete, extra={"can": meta}))
    if isinstance(error, RigLost):
        raise RigLost(f"{spec.stem}: {error}; the run is kept as incomplete with {summary['samples_written']} "
                      f"sample(s); run the same command again to resume") from None
    if error is not None:
        raise error
    if outcome.fault:
        raise client.fault_error(outcome.fault, f"{spec.stem} stopped after {summary['samples_written']} sample(s), "
                                                f"kept as incomplete")
    if not outcome.done:
        raise RigLost(f"{spec.stem}: {outcome.reason}; the run is kept as incomplete")
    return {"stem": spec.stem, "complete": complete, **meta}


def _describe(error: BaseException) -> str:
    """One line: why the run stopped (the sidecar's ``interrupted``)."""
    if isinstance(error, KeyboardInterrupt):
        return "interrupted by the user"
    return " ".join(str(error).split()) or type(error).__name__
