"""The dyno sheet without a model: peak forces, the binned force-velocity curve, the energy per cycle.

Computed from conditioned damping runs (:mod:`identify.io.conditioning`: the steady cycles, in
the tool's convention, compression positive) with no model at all, the characterisation every
damper engineer expects (``isu identify characterize``, and in fit.json and the report):

- **peak_force**: per file and direction, the peak velocity of the steady cycles and the force
  at it: in each cycle's compression (rebound) half, the samples whose speed is within
  :data:`PEAK_BAND` of that half's peak; their mean force, averaged over the cycles, with the
  spread over the cycles. At peak velocity the stroke passes its centre, so a linear stiffness
  adds nothing there; the gas force is in it, as a dyno's load cell reads it;
- **force_velocity**: per setting and direction, the force averaged in velocity bins over every
  steady sample of the setting's files (several speeds make one curve);
- **loop_energy**: per cycle and file, the energy dissipated, the loop area of force against
  stroke, and the mean power; the cycle's start and end in the file's time.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from identify.io.conditioning import cycle_energy

PEAK_BAND = 0.02  # samples within 2 % of a half-cycle's peak speed make its peak force
VELOCITY_BINS = 24  # per direction and setting
DIRECTIONS = ("compression", "rebound")


def _setting(record) -> str:
    s = record.conditions.get("setting")
    if s is None and record.conditions.get("current_A") is not None:
        return f"{record.conditions['current_A']:.2f} A"
    return "" if s is None else str(s)


def peak_forces(records) -> pd.DataFrame:
    """One row per file and direction (see the module notes)."""
    rows = []
    for rec in records:
        v, F = rec.speed.values, rec.data["force"]
        per = {d: ([], []) for d in DIRECTIONS}
        for a, b in zip(rec.cycles[:-1], rec.cycles[1:]):
            cv, cF = v[a:b], F[a:b]
            for direction, sign in (("compression", 1.0), ("rebound", -1.0)):
                u = sign * cv
                peak = float(np.max(u))
                if peak <= 0:
                    continue
                near = u >= (1 - PEAK_BAND) * peak
                per[direction][0].append(peak)
                per[direction][1].append(float(np.mean(cF[near])))
        T = rec.data.get("temperature")
        for direction in DIRECTIONS:
            speeds, forces = per[direction]
            if not speeds:
                continue
            rows.append({
                "file": rec.path.name, "setting": _setting(rec),
                "temperature_C": float(np.median(T)) if T is not None else np.nan,
                "frequency_hz": float(rec.conditions["frequency_Hz"]), "direction": direction,
                "peak_velocity_m_s": float(np.mean(speeds)) * (1 if direction == "compression" else -1),
                "peak_force_n": float(np.mean(forces)),
                "peak_force_std_n": float(np.std(forces, ddof=1)) if len(forces) > 1 else 0.0,
                "cycles": len(forces),
            })
    return pd.DataFrame(rows, columns=["file", "setting", "temperature_C", "frequency_hz", "direction",
                                       "peak_velocity_m_s", "peak_force_n", "peak_force_std_n", "cycles"])


def force_velocity(records, *, bins: int = VELOCITY_BINS) -> pd.DataFrame:
    """The force averaged in velocity bins per setting and direction (see the module notes)."""
    by_setting = {}
    for rec in records:
        v, F = by_setting.setdefault(_setting(rec), ([], []))
        v.append(rec.speed.values)
        F.append(rec.data["force"])
    rows = []
    for setting, (vs, Fs) in sorted(by_setting.items()):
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
                rows.append({"setting": setting, "direction": direction, "velocity_m_s": sign * float(np.mean(u[sel])),
                             "force_n": float(np.mean(F[sel])), "force_std_n": float(np.std(F[sel])),
                             "samples": int(sel.sum())})
    return pd.DataFrame(rows, columns=["setting", "direction", "velocity_m_s", "force_n", "force_std_n", "samples"])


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


def characterisation(records) -> dict:
    """The three tables of the conditioned damping runs among ``records`` as DataFrames."""
    damping = [r for r in records if r.program == "damping" and r.cycles is not None]
    return {"peak_force": peak_forces(damping), "force_velocity": force_velocity(damping),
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
