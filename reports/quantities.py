"""What the report shows of a damper fit: the quantities an engineer compares, and the raw SI parameters beside them.

From fit.json's ``damper.engineering`` (per group: the equivalent damping coefficient at the
group's peak speed, the forces at the stated reference speeds and at the peak speed, each with
its standard error) and its parameter records; nothing is recomputed. Rows are plain dicts for
the templates, sorted as a reader expects: by oil temperature, then by setting or current with
numbers compared as numbers (``0A``, ``0.75A``, ``1A``, ``10A``).
"""

from __future__ import annotations

import math

from isu_bench.identify.tables.writer import natural_key

ONE_SETTING = "one setting"
ONE_BIN = "one bin"  # no temperature column: every run in one bin, its temperature unknown


def unit_text(unit) -> str:
    """A parameter's unit for a reader: ``1`` (or nothing) is dimensionless, powers as superscripts."""
    if unit in (None, "", "1", "-"):
        return "dimensionless"
    text = str(unit)
    for plain, sup in (("^2", "²"), ("^3", "³"), ("^-1", "⁻¹")):
        text = text.replace(plain, sup)
    return text


def _pct(relative):
    return None if relative is None else 100.0 * relative


def _speed_key(speed: float) -> str:
    return f"{speed:.4g}"


def force_unit(fit: dict) -> tuple[str, float]:
    """kN for an ISU's forces (tens of kN), N for a road damper's (hundreds of N): the unit and its divisor."""
    forces = [abs(f["value"]) for g in fit["damper"]["engineering"]["groups"] for f in g["forces"]
              if f["value"] is not None and f["within_data"]]
    return ("kN", 1e3) if forces and max(forces) >= 5e3 else ("N", 1.0)


def engineering(fit: dict) -> dict:
    """The engineering table: per group c_eq, and the forces at each stated speed in compression and rebound.

    Returns ``{"speeds": [...], "unit": "kN"|"N", "rows": [...], "text": ..., "extrapolated": bool}``;
    each row has ``setting``, ``temperature_C``, ``current_A``, ``peak_speed_m_s``, ``c_eq`` (N s/m),
    ``c_eq_rel_pct``, ``cells`` (per stated speed, then the peak speed: compression and rebound,
    each ``{value, rel_pct, within_data}`` in the table's unit, or None) and ``force_rel_max_pct``.
    """
    damper = fit["damper"]
    eng = damper["engineering"]
    unit, scale = force_unit(fit)
    speeds = [float(s) for s in eng["reference_speeds_m_s"]]
    reference = {_speed_key(s) for s in speeds}
    rows, extrapolated = [], False
    for g in eng["groups"]:
        forces, peak = {}, {}
        for f in g["forces"]:
            cell = {"value": None if f["value"] is None else f["value"] / scale, "rel_pct": _pct(f["relative_stderr"]),
                    "within_data": bool(f["within_data"])}
            extrapolated |= not cell["within_data"]
            key = _speed_key(f["speed_m_s"])
            (forces.setdefault(key, {}) if key in reference else peak)[f["direction"]] = cell
        c = g["equivalent_damping"]
        cells = [forces.get(_speed_key(sp), {}).get(d) for sp in speeds for d in ("compression", "rebound")]
        cells += [peak.get(d) for d in ("compression", "rebound")]
        rels = [x["rel_pct"] for x in cells if x and x["rel_pct"] is not None]
        rows.append({
            "label": g["label"],
            "setting": g["setting"] if g["setting"] else ONE_SETTING,
            "temperature_C": g["temperature_C"],
            "current_A": g.get("current_A"),
            "peak_speed_m_s": g["peak_speed_m_s"],
            "c_eq": c["value"],
            "c_eq_rel_pct": _pct(c["relative_stderr"]),
            "cells": cells,
            "force_rel_max_pct": max(rels) if rels else None,
        })
    rows.sort(key=lambda r: (r["temperature_C"] is None, r["temperature_C"] or 0.0,
                             r["current_A"] if r["current_A"] is not None else -math.inf, natural_key(r["setting"])))
    return {"speeds": speeds, "unit": unit, "rows": rows, "text": eng["text"],
            "extrapolated": extrapolated, "per_current": any(r["current_A"] is not None for r in rows)}


def _descriptions(fit: dict) -> dict:
    """symbol -> (description, unit) from the models' definitions in fit.json's method."""
    out = {}
    for section in ("damper", "spring"):
        for p in (fit["method"].get(section) or {}).get("parameters", []):
            out.setdefault(p["symbol"], p.get("description") or "")
    return out


def parameter_rows(fit: dict, names) -> list[dict]:
    """The parameter records named, for the raw SI table: value, unit, standard error and relative standard error."""
    described = _descriptions(fit)
    rows = []
    for name in names:
        p = fit["parameters"][name]
        labels = p["labels"]
        rel = p.get("relative_stderr")
        rows.append({
            "name": name,
            "symbol": p["symbol"],
            "description": described.get(p["symbol"], ""),
            "setting": labels.get("setting") if isinstance(labels.get("setting"), str) else None,
            "current_A": labels.get("current_A") if _is_number(labels.get("current_A")) else None,
            "temperature_C": next((labels[k] for k in ("temperature_measured_C", "temperature_C") if _is_number(labels.get(k))),
                                  None),
            "value": p["value"],
            "unit": unit_text(p["unit"]),
            "stderr": p["stderr"],
            "ci95": p["ci95"],
            "rel_pct": _pct(rel),
            "at_bound": p["at_bound"],
            "vary": p["vary"],
            "note": p["note"],
            "remark": "; ".join(x for x in ("at its bound" if p["at_bound"] and "bound" not in p["note"] else "",
                                             "held fixed" if not p["vary"] and "fixed" not in p["note"] else "",
                                             p["note"]) if x),
        })
    return rows


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def damper_parameter_names(fit: dict, exclude=()) -> list[str]:
    """The damper's own parameters, in the order of the groups (generic) or of fit.json (vane)."""
    damper = fit["damper"]
    if damper["layout"] == "generic":
        seen = []
        groups = sorted(damper["groups"], key=lambda g: (natural_key(g["setting"] or ""), g["temperature_C"] is None,
                                                         g["temperature_C"] or 0.0))
        for g in groups:
            seen += [n for n in g["parameters"] if n not in seen]
        return seen
    symbols = {p["symbol"] for p in fit["method"]["damper"]["parameters"]}
    return [n for n, p in fit["parameters"].items() if p["symbol"] in symbols and n not in exclude]


def shorten(items: list[str], limit: int = 4) -> str:
    """``a, b, c, d and 2 more``: a list a tile has room for, saying how many it leaves out."""
    items = list(items)
    if len(items) <= limit:
        return ", ".join(items)
    return ", ".join(items[:limit]) + f" and {len(items) - limit} more"


