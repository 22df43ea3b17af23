"""Tables 3, 4 and 9 of the paper from a fit.json, with the printed values beside ours.

The stiffness table of the spring fit is in :mod:`isu_bench.identify.tables.stiffness`.

Everything is computed from fit.json and the paper's printed tables (:mod:`isu_bench.rig.paper`);
nothing is refitted and nothing typed in.

- **Table 3**: c_v of Eq. (38) per opening, its flow at 7 MPa, and the printed column's
  meaning (Q/dp at 7 MPa, docs/paper-notes.md) beside the printed c_v and flow; the deviation is of the
  flow (the printed column that follows Eq. (38)), with the printed c_v's own deviation too.
- **Table 9**: the model's mid-stroke force at each test condition, the force read off the
  measured cards, the printed force, and both deviations; the adjustment range
  ``(F(1.2 A) - F(0 A)) / F(0 A)`` per temperature and the 50 to 80 C attenuation ratio
  ``(F50 - F80) / F50`` per current, re-derived for ours, for the measured read-off and for
  the printed forces, beside the printed adjustment range.
- **Table 4**: c_w, K_w, c_h with standard errors at 30, 50, 80, 110 and 140 C, the printed
  columns beside them, and the column mapping stated. The printed Table 4 cannot be
  compared number for number (its columns are undefined, its units unprinted, its rows
  scaled differently); the Markdown says so with facts computed from the printed values.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from isu_bench.rig import paper
from isu_bench.identify.tables.writer import Tables, deviation_pct, markdown_table, nan_if_none

DP_TABLE3 = paper.TABLE3_DP
MAPPING = {"c_w": "c_w1", "c_h": "c_w2", "K_w": "K_w"}  # ours -> printed column set beside it
MAPPING_TEXT = (
    "Column mapping: the paper's c_w1, c_w2, c_w3 and K_w are not defined in its text; Eq. (41)/(43) has four "
    "coefficients, c_w (c_c), K_w (K_c), c_h and c_v, in that order. We set ours beside them in that order: "
    "c_w (laminar gaps, Eq. (39), m^3/(s Pa)) beside c_w1, c_h (throttle orifices, Eq. (40), m^3/(s Pa^0.5)) beside "
    "c_w2, and K_w (shear flow, Eq. (39), m^2) beside K_w. The printed c_w3 would be c_v, which depends on the valve "
    "opening and not on temperature (Eq. (38), Table 3); it has no per-temperature counterpart of ours. All our "
    "coefficients are in the total-flow form of Eq. (43) (Eq. (41)'s per-chamber values are half)."
)


# --- Table 3 ---------------------------------------------------------------------------------
def table3(fit: dict, tables: Tables) -> None:
    valve = fit["valve"]
    params = fit["parameters"]
    if valve["source"] == "valve runs":
        rows = [(params[n]["labels"]["opening_mm"], params[n]["value"], params[n]["stderr"]) for n in valve["parameters"]]
        source = "fitted to the valve runs"
    else:
        rows = [(o, c, None) for o, c in zip(valve["openings_mm"], valve["c_v"])]
        source = "the unit's valve table (no valve runs were fitted; it was itself computed from Table 3's flows)"
    printed = paper.table3()
    out = []
    for opening, c_v, se in rows:
        match = printed[np.isclose(printed.opening_mm, opening, atol=1e-6)]
        flow = c_v * np.sqrt(DP_TABLE3) * 60e3  # l/min at 7 MPa, Eq. (38)
        equivalent = c_v * np.sqrt(DP_TABLE3) / DP_TABLE3  # Q/dp, what the printed c_v column holds
        p_cv = float(match.c_v_printed_e9.iloc[0]) if len(match) else np.nan
        p_flow = float(match.flow_l_min.iloc[0]) if len(match) else np.nan
        out.append({
            "opening_mm": opening,
            "c_v": c_v,
            "c_v_stderr": np.nan if se is None else se,
            "c_v_printed_equivalent": equivalent,
            "flow_l_min_at_7MPa": flow,
            "paper_c_v_e9": p_cv,
            "paper_flow_l_min": p_flow,
            "deviation_pct": deviation_pct(flow, p_flow),
            "deviation_printed_c_v_pct": deviation_pct(equivalent * 1e9, p_cv),
        })
    frame = pd.DataFrame(out)
    tables.frames["table3"] = frame
    worst = frame[frame.opening_mm >= 1.0 - 1e-9].deviation_pct.abs().max()
    text = [
        "# Table 3: valve flow coefficient c_v against opening, at 7 MPa",
        "",
        f"Source of our c_v: {source}. c_v is the coefficient of Eq. (38), Q = c_v sqrt(dp) [m^3/(s Pa^0.5)]; the "
        "paper's printed c_v column is Q/dp at 7 MPa [m^3/(s Pa), x 1e-9] (docs/paper-notes.md), so we print that equivalent "
        "beside it. The deviation from the paper compares the flows at 7 MPa; the printed c_v's deviation, the printed c_v column.",
        "",
        markdown_table(frame, {"c_v": "{:.5g}", "c_v_stderr": "{:.2g}", "c_v_printed_equivalent": "{:.5g}",
                          "flow_l_min_at_7MPa": "{:.4g}", "deviation_pct": "{:+.3f}", "deviation_printed_c_v_pct": "{:+.2f}"}),
        "",
        f"Largest |deviation| of the flow for openings from 1 mm up: {worst:.3g} %.",
    ]
    small = frame[(frame.opening_mm > 0) & (frame.opening_mm < 1.0) & frame.paper_c_v_e9.notna()]
    for _, r in small.iterrows():
        text.append(
            f"At {r.opening_mm:g} mm the printed c_v ({r.paper_c_v_e9:g}e-9) and the printed flow "
            f"({r.paper_flow_l_min:g} l/min, i.e. {r.paper_flow_l_min / 60e3 / DP_TABLE3 * 1e9:.3g}e-9 as Q/dp) disagree: "
            "the paper rounds these two columns inconsistently."
        )
    if fit["valve"].get("derating"):
        per_t = _table3_per_temperature(fit)
        tables.frames["table3_temperature"] = per_t
        text += [
            "",
            "## c_v per oil temperature (the paper: \"no temperature derating\")",
            "",
            f"Verdict: {fit['valve']['derating']['verdict']} ({fit['valve']['derating']['text']}).",
            "",
            markdown_table(per_t, {"c_v": "{:.6g}", "c_v_stderr": "{:.2g}", "deviation_from_pooled_pct": "{:+.4f}",
                              "z": "{:+.2f}"}),
        ]
    tables.markdown["table3"] = "\n".join(text) + "\n"


def _table3_per_temperature(fit: dict) -> pd.DataFrame:
    params = fit["parameters"]
    rows = []
    for name in fit["valve"]["parameters_per_temperature"]:
        p = params[name]
        opening = p["labels"]["opening_mm"]
        pooled = params[f"c_v[{opening:.3f}mm]"]
        rows.append({
            "opening_mm": opening, "temperature_C": p["labels"]["temperature_C"], "c_v": p["value"],
            "c_v_stderr": nan_if_none(p["stderr"]),
            # a closed valve's c_v is zero within its noise: no relative deviation to speak of
            "deviation_from_pooled_pct": (deviation_pct(p["value"], pooled["value"])
                                          if pooled["stderr"] and pooled["value"] > 3 * pooled["stderr"] else np.nan),
            "z": (p["value"] - pooled["value"]) / p["stderr"] if p["stderr"] else np.nan,
        })
    return pd.DataFrame(rows).sort_values(["opening_mm", "temperature_C"]).reset_index(drop=True)


# --- Table 9 ---------------------------------------------------------------------------------
def kN(newtons) -> float:
    """A force of fit.json [N] in kN, NaN where there is none."""
    return np.nan if newtons is None else float(newtons) / 1e3


def table9(fit: dict, tables: Tables) -> None:
    rows = []
    for c in fit["damper"]["cells"]:
        p = paper.table9_force(c["temperature_C"], c["current_A"])
        model, stderr, measured = (kN(c[key]) for key in ("force_N", "force_stderr_N", "force_N_measured"))
        rows.append({  # in kN, as the paper prints Table 9 (fit.json holds newtons)
            "temperature_C": c["temperature_C"],
            "current_A": c["current_A"],
            "force_kN": model,
            "force_stderr_kN": stderr,
            "force_kN_measured": measured,
            "paper_force_kN": p,
            "deviation_pct": deviation_pct(model, p),
            "deviation_measured_pct": deviation_pct(measured, p),
            "temperature_measured_C": c["temperature_measured_C"],
        })
    frame = pd.DataFrame(rows).sort_values(["temperature_C", "current_A"]).reset_index(drop=True)
    tables.frames["table9"] = frame
    adjustment, attenuation = _table9_derived(frame)
    tables.frames["table9_adjustment_range"] = adjustment
    tables.frames["table9_attenuation"] = attenuation
    compared = frame.dropna(subset=["paper_force_kN"])
    worst = paper.largest_deviation(compared)
    text = [
        "# Table 9: ISU damping force against control current and oil temperature (kN)",
        "",
        "Model force: the identified model's force at mid-stroke at the test condition (peak speed 2 pi f A, the bin's "
        "fitted coefficients at its measured oil temperature, damper plus seal friction plus the gas spring's loss part, "
        "as a card read at mid-stroke counts them); read off the cards: half the compression-rebound difference at "
        "mid-stroke read off the measured cards (cycles after the first); the paper's force: as printed.",
        "",
        markdown_table(frame, {"force_kN": "{:.3f}", "force_stderr_kN": "{:.2g}", "force_kN_measured": "{:.3f}",
                          "deviation_pct": "{:+.2f}", "deviation_measured_pct": "{:+.2f}",
                          "temperature_measured_C": "{:.2f}"}),
        "",
    ]
    if worst is not None:
        text.append(f"Largest |deviation| of the model from the printed table: {worst.deviation_pct:+.2f} % "
                    f"({worst.temperature_C:g} C, {worst.current_A:g} A) over {len(compared)} printed cell(s).")
    text += [
        "",
        "## Adjustment range (F(1.2 A) - F(0 A)) / F(0 A), re-derived",
        "",
        markdown_table(adjustment, {c: "{:.2f}" for c in adjustment.columns if c != "temperature_C"}),
        "",
        "## Temperature attenuation ratio from 50 C to 80 C, (F50 - F80) / F50, re-derived",
        "",
        markdown_table(attenuation, {c: "{:.2f}" for c in attenuation.columns if c != "current_A"}),
        "",
    ]
    printed_att = attenuation.paper_pct.dropna() if "paper_pct" in attenuation else pd.Series(dtype=float)
    if len(printed_att):
        claim = paper.text_claims()["attenuation_50_80"]
        low, high = sorted(claim["values_pct"])
        extremes = np.isclose(printed_att.min(), low, atol=0.05) and np.isclose(printed_att.max(), high, atol=0.05)
        text.append(
            f"From the printed forces the ratio runs from {printed_att.min():.1f} % to {printed_att.max():.1f} %: the "
            f"text's \"{low:g} % and {high:g} %\" {'are' if extremes else 'are not'} its extremes; the design limit is "
            f"{claim['design_limit_pct']:g} % ({'met' if printed_att.max() < claim['design_limit_pct'] else 'not met'} "
            "by the printed forces)."
        )
    tables.markdown["table9"] = "\n".join(text) + "\n"


def _table9_derived(frame: pd.DataFrame):
    printed_T, printed_i, printed_F = paper.table9_grid()
    printed_adj = paper.table9_adjustment_range()
    rows = []
    for T, g in frame.groupby("temperature_C"):
        currents = g.current_A.to_numpy()
        row = {"temperature_C": T}
        for column, key in (("force_kN", "model_pct"), ("force_kN_measured", "measured_pct")):
            row[key] = _adjust(g[column].to_numpy(), currents)
        k = np.flatnonzero(np.isclose(printed_T, T))
        row["paper_rederived_pct"] = float(100 * paper.adjustment_range(printed_F[k], printed_i)[0]) if k.size else np.nan
        p = printed_adj[np.isclose(printed_adj.temperature_C, T)]
        row["paper_printed_pct"] = float(p.adjustment_range_pct.iloc[0]) if len(p) else np.nan
        rows.append(row)
    adjustment = pd.DataFrame(rows)
    att_rows = []
    cold, hot = frame[np.isclose(frame.temperature_C, 50)], frame[np.isclose(frame.temperature_C, 80)]
    for i in sorted(set(cold.current_A) & set(hot.current_A)):
        a, b = cold[np.isclose(cold.current_A, i)].iloc[0], hot[np.isclose(hot.current_A, i)].iloc[0]
        row = {"current_A": i,
               "model_pct": float(100 * paper.attenuation_ratio(a.force_kN, b.force_kN)),
               "measured_pct": float(100 * paper.attenuation_ratio(a.force_kN_measured, b.force_kN_measured))}
        j = np.flatnonzero(np.isclose(printed_i, i))
        k50, k80 = np.flatnonzero(np.isclose(printed_T, 50)), np.flatnonzero(np.isclose(printed_T, 80))
        row["paper_pct"] = (float(100 * paper.attenuation_ratio(printed_F[k50[0], j[0]], printed_F[k80[0], j[0]]))
                            if j.size and k50.size and k80.size else np.nan)
        att_rows.append(row)
    columns = ["current_A", "model_pct", "measured_pct", "paper_pct"]
    return adjustment, pd.DataFrame(att_rows, columns=columns)


def _adjust(forces, currents):
    if not (np.any(np.isclose(currents, 0.0)) and np.any(np.isclose(currents, 1.2))) or np.any(np.isnan(forces)):
        return np.nan
    return float(100 * paper.adjustment_range(forces[None, :], currents)[0])


# --- Table 4 ---------------------------------------------------------------------------------
def table4(fit: dict, tables: Tables) -> None:
    printed = paper.table4()
    rows = []
    for row in fit["damper"]["table4"]:
        match = printed[np.isclose(printed.temperature_C, row["temperature_C"])]
        out = {"temperature_C": row["temperature_C"], "source": row["source"]}
        for symbol in ("c_w", "K_w", "c_h"):
            out[symbol] = nan_if_none(row.get(symbol))
            out[f"{symbol}_stderr"] = nan_if_none(row.get(f"{symbol}_stderr"))
        if len(match):
            m = match.iloc[0]
            for col in ("c_w1", "c_w2", "c_w3", "K_w"):
                out[f"paper_{col}"] = float(m[col] * m["scale"])
            out["paper_scale"] = float(m["scale"])
        rows.append(out)
    frame = pd.DataFrame(rows)
    tables.frames["table4"] = frame
    tables.markdown["table4"] = _table4markdown_table(fit, frame, printed)


def _table4markdown_table(fit: dict, frame: pd.DataFrame, printed: pd.DataFrame) -> str:
    values = printed[["c_w1", "c_w2", "c_w3", "K_w"]].to_numpy(float) * printed["scale"].to_numpy(float)[:, None]
    negative = {c: int(np.sum(values[:, k] < 0)) for k, c in enumerate(("c_w1", "c_w2", "c_w3", "K_w"))}
    facts = [
        f"- The printed rows carry different scales ({', '.join(f'x{s:g}' for s in printed['scale'].unique())}) and no "
        "units.",
        "- Negative printed values: " + ", ".join(f"{c} {n} of {len(values)}" for c, n in negative.items())
        + "; a flow coefficient of Eq. (39)-(40) cannot be negative in the sign convention of Eq. (43).",
    ]
    for k, col in enumerate(("c_w1", "c_w2", "c_w3", "K_w")):
        d = np.diff(values[:, k])
        if not (np.all(d > 0) or np.all(d < 0)):
            facts.append(f"- Printed {col} is not monotonic in temperature (the text says c_c, K_c and c_h increase with "
                         "temperature).")
    for ours, theirs in MAPPING.items():
        sub = frame.dropna(subset=[ours, f"paper_{theirs}"])
        sub = sub[(sub[ours] != 0) & (sub[f"paper_{theirs}"] != 0)]  # a coefficient at its bound of 0 has no ratio
        ratio = (sub[f"paper_{theirs}"] / sub[ours]).to_numpy(float)
        if ratio.size >= 2:
            mag = np.log10(np.abs(ratio))
            facts.append(
                f"- Printed {theirs} / our {ours} runs over {mag.max() - mag.min():.1f} decades across the rows "
                f"(from {ratio.min():.3g} to {ratio.max():.3g}); a difference of units alone would keep it constant."
            )
    cells = pd.DataFrame(fit["damper"]["cells"])
    dev = []
    t9 = paper.table9()
    for _, c in cells.iterrows():
        m = t9[np.isclose(t9.temperature_C, c.temperature_C) & np.isclose(t9.current_A, c.current_A)]
        if len(m):
            dev.append(abs(c.force_N / 1e3 / float(m.force_kN.iloc[0]) - 1))
    if dev:
        facts.append(f"- Our coefficients, through Eq. (43), reproduce the printed Table 9 within {100 * max(dev):.2f} % "
                     "in every printed cell (table9.md). docs/paper-notes.md records that no reading of the printed Table 4 tried "
                     "(column orders, unit scales, free area and velocity ratio) reproduces Table 9 closely; that search "
                     "is not repeated here. A model cannot honour both tables, and we keep Table 9, which was measured.")
    fmt = {c: "{:.4g}" for c in frame.columns if c not in ("temperature_C", "source")}
    return "\n".join([
        "# Table 4: vane damper parameters against oil temperature",
        "",
        "Ours: c_w [m^3/(s Pa)], K_w [m^2], c_h [m^3/(s Pa^0.5)] with their standard errors, fitted per temperature "
        "bin (at the bin's measured oil temperature), or, at a temperature without runs, from the viscosity law of "
        "rig/physics/oil.py fitted to the bins (the source column says which). Beside them: the paper's printed "
        "values, mantissa times the row's printed scale, units unknown.",
        "",
        MAPPING_TEXT,
        "",
        markdown_table(frame, fmt),
        "",
        "The printed values and ours cannot be compared number for number, and no deviation is given. Why, from "
        "facts computed from the printed table:",
        "",
        *facts,
        "",
    ])
