"""The dyno sheet without a model: peak forces, the binned force-velocity curve, the energy per cycle.

Computed from conditioned damping runs (:mod:`isu_bench.identify.io.conditioning`: the steady cycles, in
the tool's convention, compression positive) with no model at all, the characterisation every
damper engineer expects (``isu identify characterize``, and in fit.json and the report):

- **peak_force**: per file and direction, the peak velocity of the steady cycles and the force
  at it (:func:`cycle_peaks`): where the stroke passes its centre upwards (downwards), a
  parabola through the speed over :data:`PEAK_SPAN` of the period around the crossing puts the
  peak at its vertex (noise averaged over the span does
  not lift it, as it lifts the largest sample), and a parabola through the same samples' force
  gives the force at that instant; averaged over the half-cycles, with their spread. At peak
  velocity the stroke passes its centre, so a linear stiffness adds nothing there; the gas force
  is in it, as a dyno's load cell reads it;
- **force_velocity**: per setting, temperature bin (:mod:`isu_bench.identify.io.binning`, 5 K, the fit's
  bins; a heated file's cycles go to their own bins) and direction, the force averaged in
  velocity bins over every steady sample of the setting's files there (several speeds make one
  curve; a warm file and a cold one make two, not one blend);
- the **temperature** of a file is its cycles' median measured temperature, or the stated one
  (sidecar or ``--temperature-c``) when it has no temperature column;
- **loop_energy**: per cycle and file, the energy dissipated, the loop area of force against
  stroke, and the mean power; the cycle's start and end in the file's time.

:func:`characterize_runs` is the whole of ``isu identify characterize``: the files read and
conditioned as the fit reads them, the three tables made (it writes nothing).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pandas as pd

from isu_bench.identify.choices import TEMPERATURE_BIN_K
from isu_bench.identify.errors import IdentifiabilityError
from isu_bench.identify.io.binning import pieces_of
from isu_bench.identify.io.conditioning import ConditioningSettings, condition_records, crossings, cycle_energy
from isu_bench.identify.io.records import load_records, setting_label
from isu_bench.identify.models.generic import SMOOTHING_SPEED
from isu_bench.identify.tables.dyno import dyno_tables
from isu_bench.identify.tables.writer import Tables
from isu_bench.rig.programs import registry as programs

PEAK_SPAN = 0.2  # of the period: the samples around a half-cycle's middle its peak is read from
VELOCITY_BINS = 24  # per direction, setting and temperature bin
DIRECTIONS = ("compression", "rebound")


def _setting(record) -> str:
    return setting_label(record) or ""


def _temperature(record) -> float:
    T = record.data.get("temperature")
    if T is not None:
        return float(np.median(T))
    stated = record.conditions.get("temperature_C")
    return float(stated) if stated is not None else np.nan


def cycle_peaks(t, x, v, F, cycles) -> dict:
    """Per direction, each steady half-cycle's peak speed and the force at it: ``{direction: (speeds, forces)}``.

    ``F`` is one force series, or several stacked (series x samples), read at the same
    instants: then each entry of ``forces`` holds one value per series, and only the crossings
    where every series is known count, so that the series compare over the same half-cycles.

    The speed peaks where the stroke passes its centre, upwards in compression, downwards in
    rebound: those crossings are found on the stroke (:func:`isu_bench.identify.io.conditioning.crossings`,
    with its hysteresis), which noise moves far less than it moves the speed's zero crossings.
    Around each crossing inside the steady window, a parabola in time through the speed over
    :data:`PEAK_SPAN` of the period puts the peak at its vertex (noise averaged over the span,
    not picked by a band of the largest samples), and a parabola through the force over the same
    samples gives the force at that instant. A crossing too near the window's edge for the span,
    or whose force is not known (NaN) there, is left out.
    """
    per = {d: ([], []) for d in DIRECTIONS}
    a, b = int(cycles[0]), int(cycles[-1])
    t, x = np.asarray(t, float)[a:b], np.asarray(x, float)[a:b]
    several = np.ndim(F) == 2
    v, F = np.asarray(v, float)[a:b], np.atleast_2d(np.asarray(F, float))[:, a:b]
    if t.size < 8 or len(cycles) < 2:
        return per
    half = 0.5 * PEAK_SPAN * (t[-1] - t[0]) / (len(cycles) - 1)
    for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
        for tc in crossings(t, sign * x):
            if tc - half < t[0] or tc + half > t[-1]:
                continue
            near = np.flatnonzero(np.abs(t - tc) <= half)
            if near.size < 5 or not np.all(np.isfinite(F[:, near])):
                continue
            tt = t[near] - tc
            cu = np.polyfit(tt, sign * v[near], 2)
            tv = float(np.clip(-cu[1] / (2 * cu[0]), tt.min(), tt.max())) if cu[0] < 0 else 0.0
            at = tuple(float(np.polyval(np.polyfit(tt, f[near], 2), tv)) for f in F)
            per[direction][0].append(float(np.polyval(cu, tv)))
            per[direction][1].append(at if several else at[0])
    return per


def peak_forces(records) -> pd.DataFrame:
    """One row per file and direction (see the module notes)."""
    rows = []
    for rec in records:
        per = cycle_peaks(rec.data["time"], rec.data["stroke"], rec.speed.values, rec.data["force"], rec.cycles)
        for direction in DIRECTIONS:
            speeds, forces = per[direction]
            if not speeds:
                continue
            rows.append({
                "file": rec.path.name, "setting": _setting(rec),
                "temperature_C": _temperature(rec),
                "frequency_hz": float(rec.conditions["frequency_Hz"]), "direction": direction,
                "peak_velocity_m_s": float(np.mean(speeds)) * (1 if direction == "compression" else -1),
                "peak_force_n": float(np.mean(forces)),
                "peak_force_std_n": float(np.std(forces, ddof=1)) if len(forces) > 1 else 0.0,
                "cycles": len(forces),
            })
    return pd.DataFrame(rows, columns=["file", "setting", "temperature_C", "frequency_hz", "direction",
                                       "peak_velocity_m_s", "peak_force_n", "peak_force_std_n", "cycles"])


def force_velocity(records, *, bins: int = VELOCITY_BINS, temperature_bin: float = TEMPERATURE_BIN_K) -> pd.DataFrame:
    """The force averaged in velocity bins per setting, temperature bin and direction (see the module notes)."""
    pieces, _ = pieces_of(records, width=temperature_bin, min_samples=1)
    groups = {}
    for p in pieces:
        v, F = groups.setdefault((_setting(p.record), p.nominal), ([], []))
        v.append(p.record.speed.values[p.mask])
        F.append(p.record.data["force"][p.mask])
    rows = []
    for (setting, nominal), (vs, Fs) in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] is None, kv[0][1] or 0.0)):
        v, F = np.concatenate(vs), np.concatenate(Fs)
        for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
            u = sign * v
            top = float(np.max(u)) if u.size else 0.0
            if top <= 0:
                continue
            edges = np.linspace(0.0, top, bins + 1)
            k = np.clip(np.digitize(u, edges) - 1, 0, bins - 1)
            for b in range(bins):
                sel = (k == b) & (u > 0)
                if sel.sum() < 3:
                    continue
                rows.append({"setting": setting, "temperature_C": np.nan if nominal is None else float(nominal),
                             "direction": direction, "velocity_m_s": sign * float(np.mean(u[sel])),
                             "force_n": float(np.mean(F[sel])), "force_std_n": float(np.std(F[sel])),
                             "samples": int(sel.sum())})
    return pd.DataFrame(rows, columns=["setting", "temperature_C", "direction", "velocity_m_s", "force_n", "force_std_n",
                                       "samples"])


def loop_energy(records) -> pd.DataFrame:
    """The energy dissipated per cycle and file [J], and the cycle's mean power [W]."""
    rows = []
    for rec in records:
        t = rec.data["time"]
        energy = cycle_energy(rec.data["stroke"], rec.data["force"], rec.cycles)
        T = rec.data.get("temperature")
        for k, (a, b) in enumerate(zip(rec.cycles[:-1], rec.cycles[1:]), start=1):
            end = t[b] if b < t.size else t[-1] + (t[-1] - t[-2])
            duration = float(end - t[a])
            rows.append({"file": rec.path.name, "setting": _setting(rec), "cycle": k,
                         "start_s": float(t[a]), "end_s": float(end),
                         "temperature_C": float(T[a]) if T is not None else np.nan,
                         "energy_j": float(energy[k - 1]), "power_w": float(energy[k - 1] / duration)})
    frame = pd.DataFrame(rows, columns=["file", "setting", "cycle", "start_s", "end_s", "temperature_C", "energy_j",
                                        "power_w"])
    return frame


def damper_records(records) -> list:
    """The records whose program measures the damper (a damping test's runs): what a dyno sheet is made of."""
    return [r for r in records if programs.get(r.program).measures == "damper"]


def characterisation(records, *, temperature_bin: float = TEMPERATURE_BIN_K) -> dict:
    """The three tables of the conditioned damper runs among ``records`` as DataFrames."""
    damping = [r for r in damper_records(records) if r.cycles is not None]
    return {"peak_force": peak_forces(damping), "force_velocity": force_velocity(damping, temperature_bin=temperature_bin),
            "loop_energy": loop_energy(damping)}


def to_json(tables: dict) -> dict:
    """The tables as fit.json stores them: column lists of plain numbers (None for NaN)."""
    out = {}
    for name, frame in tables.items():
        cols = {}
        for c in frame.columns:
            values = frame[c].tolist()
            cols[c] = [None if isinstance(x, float) and not np.isfinite(x) else x for x in values]
        out[name] = cols
    return out


@dataclass(frozen=True)
class Characterised:
    """What :func:`characterize_runs` made: the dyno sheet's tables and what conditioning did to each file."""

    tables: Tables  # peak_force, force_velocity, loop_energy (frames and Markdown)
    conditioning: dict  # {settings, runs}: conditioning.json's content
    runs: int  # conditioned runs (parts of files count apart)

    @property
    def warnings(self) -> list[str]:
        return [w for r in self.conditioning["runs"] for w in r["warnings"]]


def characterize_runs(paths=None, *, unit=None, mapping=None, flags=None, conditioning=None,
                      temperature_bin: float = TEMPERATURE_BIN_K, plan=None) -> Characterised:
    """The dyno sheet of the damper runs in ``paths`` (``isu identify characterize``), read and conditioned as the fit does.

    Parameters are :func:`isu_bench.identify.fit.fit_runs`'s: the unit (None for a damper that is not
    an ISU), the column mapping, the conditions the files do not state, the conditioning settings,
    or the reading ``plan`` (a manifest's or the files' names': :mod:`isu_bench.identify.io.manifest`),
    whose flips join the conditioning's. Nothing is written: the caller writes :attr:`Characterised.tables` and ``conditioning``.
    """
    conditioning = conditioning or ConditioningSettings()
    if plan is not None and plan.flips:
        conditioning = dataclasses.replace(conditioning, flips=(*conditioning.flips, *plan.flips))
    records = damper_records(load_records(paths, unit=unit, mapping=mapping, flags=flags, plan=plan))
    if not records:
        raise IdentifiabilityError("nothing to characterise: no damping runs among the inputs")
    smoothing = unit.friction.smoothing_speed if unit is not None else SMOOTHING_SPEED
    conditioned, reports = condition_records(records, conditioning, smoothing_speed=smoothing,
                                             travel=None if unit is None else unit.travel_range)
    tables = Tables()
    dyno_tables({"characterisation": to_json(characterisation(conditioned, temperature_bin=temperature_bin))}, tables)
    reading = {} if plan is None else {"reading": plan.to_dict()}
    return Characterised(tables=tables, conditioning={"settings": conditioning.to_dict(), **reading, "runs": reports},
                         runs=len(conditioned))
