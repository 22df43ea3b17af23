"""A batch's independent work as tasks: every file read and conditioned apart, every independent fit apart.

The fit and the dyno sheet of an archive start the same way: each file of the reading plan read,
checked and conditioned (:mod:`isu_bench.identify.io.records`, :mod:`isu_bench.identify.io.conditioning`).
Nothing of one file's reading depends on another's, so each file is one task of a
:class:`~isu_bench.rig.cluster.Runner` (in this process, or on a Dask cluster: ``--serial``,
``--workers``, ``--scheduler``), and the results are gathered in the plan's order: the records,
the conditioning reports and every message come out the same, and so do the bytes of every file
written from them, wherever the tasks ran. What depends on all files is done once, here: a
``--flip QUANTITY=PATH`` that reaches none of them is refused before any file is read.

A generic damper model's groups (a setting and a temperature bin each, sharing no parameter and
no sample: :mod:`isu_bench.identify.models.generic`) are fitted the same way, one task per group,
and joined into one solution (:func:`isu_bench.identify.core.least_squares.joined`). A fit whose
parameters are shared by all its runs (the ISU's vane damper, the gas spring, a dynamic model's
laws of the current) stays one task; its inner parallelism is casadi's.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from isu_bench.identify.io.conditioning import ConditioningSettings, base_path, check_flip_scopes, condition_records
from isu_bench.identify.io.records import FileReading, file_readings, read_file
from isu_bench.rig.cluster import Runner, Where
from isu_bench.rig.programs import registry as programs
from isu_bench.rig.unit import Unit


def serial_runner() -> Runner:
    """The runner of a caller that names none: this process, no Dask."""
    return Runner(Where(serial=True))


@dataclass(frozen=True)
class _FileTask:
    entry: FileReading
    unit: Unit | None
    settings: ConditioningSettings
    smoothing_speed: float
    travel: tuple | None
    dampers_only: bool  # the dyno sheet: only the damper's runs are kept, and the others not sent back
    per_file: object = None  # rows of the file's own tables made from its conditioned runs, in its task


@dataclass(frozen=True)
class _FileDone:
    raw: tuple  # the records as read (empty for the dyno sheet)
    dampers: int  # of them, the damper's runs
    conditioned: tuple
    reports: tuple
    rows: dict | None = None  # per_file's


def _read_and_condition(task: _FileTask) -> _FileDone:
    """One file: read, checked and conditioned (one task)."""
    raw = read_file(task.entry, unit=task.unit)
    dampers = [r for r in raw if programs.get(r.program).measures == "damper"]
    conditioned, reports = condition_records(dampers if task.dampers_only else raw, task.settings,
                                             smoothing_speed=task.smoothing_speed, travel=task.travel, check_scopes=False)
    if task.dampers_only:  # the dyno sheet's reports say what reading did too (a clock in days converted), per part
        read = {str(r.path): r.notes for r in dampers}
        for report in reports:
            report["notes"][:0] = read.get(str(base_path(Path(report["path"]))), ())
    rows = None if task.per_file is None else task.per_file(conditioned)
    return _FileDone(() if task.dampers_only else tuple(raw), len(dampers), tuple(conditioned), tuple(reports), rows)


def read_conditioned(paths=None, *, unit: Unit | None, settings: ConditioningSettings, smoothing_speed: float,
                     travel: tuple | None = None, mapping=None, flags=None, plan=None, runner: Runner | None = None,
                     dampers_only: bool = False, per_file=None):
    """Every file read and conditioned, one task per file: ``(records, damper_runs, conditioned, reports)`` in the plan's
    order, and with ``per_file`` (a function of a file's conditioned runs returning ``{table: rows}``, run in its task)
    a fifth item, each table's rows of every file in order.

    ``records`` are the runs as read (every program's; empty with ``dampers_only``, the dyno
    sheet's, which keeps only the damper's runs), ``damper_runs`` how many of them are the
    damper's; ``conditioned`` and ``reports`` are :func:`~isu_bench.identify.io.conditioning.condition_records`'s.
    """
    entries = file_readings(paths, mapping=mapping, flags=flags, plan=plan)
    check_flip_scopes(settings.flips, [e.path for e in entries])
    tasks = [_FileTask(e, unit, settings, smoothing_speed, travel, dampers_only, per_file) for e in entries]
    done = (runner or serial_runner()).map(_read_and_condition, tasks, what="files")
    records = [r for d in done for r in d.raw]
    conditioned = [r for d in done for r in d.conditioned]
    reports = [r for d in done for r in d.reports]
    out = (records, sum(d.dampers for d in done), conditioned, reports)
    if per_file is None:
        return out
    return (*out, {name: [row for d in done for row in d.rows[name]] for name in (done[0].rows if done else {})})


__all__ = ["read_conditioned", "serial_runner"]
