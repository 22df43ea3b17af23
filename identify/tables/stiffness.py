"""The stiffness table (per main pre-charge and frequency) and the identified spring, from fit.json.

The paper prints no stiffness table (Fig. 22 shows loops only), so there is nothing to set
beside ours: the table gives, per condition, the gas spring's wheel force and its wheel
stiffness of Eq. (30) at the rebound end of the stroke, the static position and the bump
end, with standard errors; m and the seal friction F_c; the friction at the static position
(F_c tanh(v/v_s) at the peak speed) beside the measured loop's read-off there (the mean of
the compression and rebound passes is the spring, half their gap the friction); and where
the sub chamber joins. ``spring_parameters`` lists the shared gas volumes, the heights of
Eq. (12)/(16) and the law m(f) with their intervals. Nothing is refitted.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from isu_bench.identify.tables.writer import Tables, markdown_table

COLUMNS_SHOWN = {
    "precharge_main_MPa": "{:g}", "frequency_Hz": "{:g}", "m": "{:.5f}", "m_stderr": "{:.2g}", "F_c_kN": "{:.4f}",
    "force_rebound_kN": "{:.3f}", "force_static_kN": "{:.3f}", "force_static_kN_measured": "{:.3f}",
    "force_bump_kN": "{:.3f}", "stiffness_rebound_N_mm": "{:.3f}", "stiffness_static_N_mm": "{:.3f}",
    "stiffness_static_stderr_N_mm": "{:.2g}", "stiffness_bump_N_mm": "{:.3f}", "friction_static_kN": "{:.4f}",
    "friction_static_kN_measured": "{:.4f}", "transition_wheel_travel_mm": "{:.2f}",
}


def stiffness_tables(fit: dict, tables: Tables) -> None:
    """Add ``stiffness`` and ``spring_parameters`` (frames and Markdown) from fit.json's spring section."""
    spring = fit["spring"]
    frame = pd.DataFrame(spring["table"]).astype(float)
    tables.frames["stiffness"] = frame
    params = parameter_frame(fit)
    tables.frames["spring_parameters"] = params
    shown = frame[[c for c in COLUMNS_SHOWN if c in frame.columns]]
    unit = spring["unit"]
    law = spring["law"]
    text = [
        "# Stiffness table: the gas spring per main pre-charge and frequency (cf. Fig. 22)",
        "",
        "From the spring identified on the stiffness runs: the gas spring's wheel force [kN] and its wheel stiffness "
        "of Eq. (30) [N/mm] at the stroke's rebound end, the static position and its bump end "
        f"({_ends(frame)}), the polytropic index m and the seal friction F_c per condition. friction_static_kN is "
        "F_c tanh(v/v_s) at the peak speed, what separates compression from rebound at the static position; the "
        "_measured columns are read off the loops there (mean of the compression and rebound passes, half their "
        "gap). transition_wheel_travel_mm: where the sub chamber joins (s = 0 of Eq. (10)), empty where it lies "
        "beyond the stroke. The paper prints no such table; the standard errors of every cell are in stiffness.csv.",
        "",
        markdown_table(shown, COLUMNS_SHOWN),
        "",
        "## The identified spring",
        "",
        markdown_table(params, {"value": "{:.6g}", "stderr": "{:.2g}", "ci95_low": "{:.6g}", "ci95_high": "{:.6g}"}),
        "",
        f"Gas heights at pre-charge (Eq. (16)): h_main = {unit['h_main_mm']['value']:.5g} mm, "
        f"h_f0 = {unit['h_f0_mm']['value']:.5g} mm." + ("" if unit["sub_identifiable"] else f" {unit['note']}."),
        "",
        "## Where the sub chamber joins",
        "",
    ]
    for c in spring["conditions"]:
        t = c["transition"]
        if t["identifiable"]:
            se = "" if t["wheel_travel_stderr_mm"] is None else f" +/- {t['wheel_travel_stderr_mm']:.2g}"
            text.append(f"- {c['label']}: at {t['wheel_travel_mm']:.4g}{se} mm wheel "
                        f"travel (piston {t['piston_travel_mm']:.4g} mm), p_f0 = {t['p_f0_MPa']:.4g} MPa, "
                        f"h_zf0 = {t['h_zf0_mm']:.5g} mm (Eq. (12)), h_zf = {t['h_zf_mm']:.5g} mm (Eq. (16)).")
        else:
            text.append(f"- {c['label']}: {t['reason']}.")
    text += ["", "## The polytropic index against frequency", ""]
    if law.get("reason"):
        text.append(f"Not fitted: {law['reason']}.")
    else:
        p = "none: no degree of freedom left" if law["p_value"] is None else f"{law['p_value']:.3g}"
        chi2 = "none" if law["chi2"] is None else f"{law['chi2']:.4g}"
        text.append(f"{law['form']}, fitted to the m above by generalised least squares with their covariance: "
                    f"chi2 = {chi2} for {law['dof']} degrees of freedom (p = {p}); gamma and tau in the table above.")
    tables.markdown["stiffness"] = "\n".join(text) + "\n"


def parameter_frame(fit: dict) -> pd.DataFrame:
    """The shared gas volumes and the law's gamma and tau, with their intervals."""
    spring, params = fit["spring"], fit["parameters"]
    names = list(spring["unit"]["parameters"]) + list(spring["law"].get("parameters", []))
    rows = []
    for name in names:
        p = params[name]
        ci = p.get("ci95") or (None, None)
        rows.append({"parameter": name, "symbol": p["symbol"], "value": p["value"],
                     "stderr": np.nan if p["stderr"] is None else p["stderr"],
                     "ci95_low": np.nan if ci[0] is None else ci[0], "ci95_high": np.nan if ci[1] is None else ci[1],
                     "unit": p["unit"], "note": p.get("note") or ""})
    return pd.DataFrame(rows)


def _ends(frame: pd.DataFrame) -> str:
    amplitudes = sorted(set(frame.stroke_bump_mm.round(3)))
    return "+-" + ", ".join(f"{a:g}" for a in amplitudes) + " mm"
