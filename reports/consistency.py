"""The paper's printed tables checked against each other, by computation (the report's "paper consistency").

Every number here is computed from ``datasets/paper`` (the tables as printed); nothing is
typed in. Each :class:`Finding` says what was computed, what the paper prints or claims,
and whether they agree.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from isu_bench.rig import paper
from isu_bench.rig.physics import valve


@dataclass(frozen=True)
class Finding:
    """One consistency check of the paper's tables.

    Attributes
    ----------
    title : str
        What is checked.
    computed : str
        What the code computed from the printed numbers.
    printed : str
        What the paper prints or claims.
    agrees : bool or None
        Whether the two agree at the printed precision; None for a derived figure the paper
        does not print.
    """

    title: str
    computed: str
    printed: str
    agrees: bool | None

    def to_dict(self) -> dict:
        return asdict(self)


def _pct(x) -> str:
    return ", ".join(f"{v * 100:.2f} %" for v in np.atleast_1d(x))


def table3_findings() -> list[Finding]:
    t3 = paper.table3()
    opening = t3.opening_mm.to_numpy(float)
    flow = t3.flow_l_min.to_numpy(float)
    printed = t3.c_v_printed_e9.to_numpy(float)
    q = flow / 60e3
    eq38 = valve.coefficient_from_flow(q, paper.TABLE3_DP)
    as_linear = valve.printed_coefficient(q, paper.TABLE3_DP) * 1e9  # Q/dp in 1e-9 m^3/(s Pa)
    big = opening >= 1.0
    per_unit = flow[big] / printed[big]
    out = [
        Finding(
            "Table 3: the printed c_v column is Q/dp at 7 MPa (a linear law), not Eq. (38)'s coefficient",
            f"flow / printed c_v = {', '.join(f'{r:.1f}' for r in per_unit)} l/min per 1e-9 for 1-4 mm "
            f"(7 MPa x 1e-9 m^3/(s Pa) = {paper.TABLE3_DP * 1e-9 * 60e3:.1f} l/min)",
            "c_v 'fitted' for Eq. (38), Q_v = c_v sqrt(dp)",
            bool(np.allclose(per_unit, paper.TABLE3_DP * 1e-9 * 60e3, rtol=1e-9)),
        ),
        Finding(
            "Table 3: Eq. (38)'s coefficient for the printed flows",
            f"c_v = Q / sqrt(7 MPa) = {eq38[opening == 1.0][0]:.4g} m^3/(s Pa^0.5) at 1 mm, {eq38[opening == 4.0][0]:.4g} at 4 mm",
            f"{printed[opening == 1.0][0]:g}e-9 at 1 mm, {printed[opening == 4.0][0]:g}e-9 at 4 mm",
            bool(np.allclose(printed[big] * 1e-9, eq38[big], rtol=0.01)),
        ),
    ]
    small = (opening > 0) & (opening < 1.0)
    for o, lin, pr in zip(opening[small], as_linear[small], printed[small]):
        out.append(
            Finding(
                f"Table 3: rounding of the {o:g} mm column",
                f"printed flow / 7 MPa = {lin:.4f}e-9",
                f"{pr:g}e-9",
                bool(abs(lin - pr) < 0.0005),
            )
        )
    return out


def table9_findings() -> list[Finding]:
    temps, currents, forces = paper.table9_grid()
    tc = paper.test_conditions()["damping"]
    printed_range = paper.table9_adjustment_range().set_index("temperature_C").adjustment_range_pct
    ours = paper.adjustment_range(forces, currents)
    out = [
        Finding(
            "Table 9: adjustment range (F(1.2 A) - F(0 A)) / F(0 A)",
            _pct(ours),
            ", ".join(f"{printed_range.loc[t]:.1f} %" for t in temps),
            bool(np.allclose(ours * 100, printed_range.loc[temps].to_numpy(), atol=0.051)),
        )
    ]
    i50, i80 = int(np.flatnonzero(temps == 50)[0]), int(np.flatnonzero(temps == 80)[0])
    att = paper.attenuation_ratio(forces[i50], forces[i80])
    claim = paper.text_claims()["attenuation_50_80"]
    low, high = sorted(claim["values_pct"])
    limit = claim["design_limit_pct"]
    out.append(
        Finding(
            "Section 4.2: temperature attenuation ratio 50 -> 80 C, (F50 - F80) / F50 per current",
            f"{_pct(att)}; min {att.min() * 100:.1f} %, max {att.max() * 100:.1f} %",
            f"'{low:g} % and {high:g} %' (read as min and max); requirement < {limit:g} %",
            bool(np.isclose(att.min() * 100, low, atol=0.05) and np.isclose(att.max() * 100, high, atol=0.05)
                 and att.max() * 100 < limit),
        )
    )
    text = paper.text_claims()["adjustment_range"]
    at = [float(ours[int(np.flatnonzero(temps == T)[0])]) * 100 for T in text["temperatures_C"]]
    out.append(
        Finding(
            "Section 4.2: adjustment range quoted in the text",
            ", ".join(f"{v:.2f} % at {T:g} C" for v, T in zip(at, text["temperatures_C"])),
            ", ".join(f"{v:g} % at {T:g} C" for v, T in zip(text["values_pct"], text["temperatures_C"])),
            bool(np.allclose(at, text["values_pct"], atol=0.051)),
        )
    )
    rises = bool(np.all(np.diff(forces, axis=1) > 0))
    out.append(
        Finding(
            "Table 9: damping force rises with control current at every temperature (current closes the valve)",
            "rises in every row" if rises else "does not rise in every row",
            "Section 2.2: the current adjusts the valve opening",
            rises,
        )
    )
    missing_currents = sorted(set(tc["currents_A"]) - set(currents))
    t4_temps = paper.table4().temperature_C.to_numpy(float)
    missing_temps = sorted(set(t4_temps) - set(temps))
    out.append(
        Finding(
            "Table 9 against the test conditions and Table 4",
            f"no column for {', '.join(f'{i:g} A' for i in missing_currents)}; "
            f"no row for {', '.join(f'{t:g} C' for t in missing_temps)}",
            "Section 4.1 tests 0-1.5 A; Table 4 has 30-140 C including 110 C",
            not missing_currents and not missing_temps,
        )
    )
    v = 2 * np.pi * tc["frequency_Hz"] * tc["amplitude_mm"] * 1e-3
    out.append(
        Finding(
            "Damping test: peak stroke velocity 2 pi f A",
            f"{v:.3f} m/s at {tc['amplitude_mm']:g} mm, {tc['frequency_Hz']:g} Hz",
            "the velocity at which Table 9 is read (mid-stroke); not printed",
            None,
        )
    )
    return out


def table4_findings() -> list[Finding]:
    t4 = paper.table4()
    scales = t4.scale.to_numpy(float)
    values = t4[["c_w1", "c_w2", "c_w3", "K_w"]].to_numpy(float) * scales[:, None]
    monotone = [bool(np.all(np.diff(values[:, j]) > 0) or np.all(np.diff(values[:, j]) < 0)) for j in range(4)]
    return [
        Finding(
            "Table 4: the rows are printed with different scales",
            ", ".join(f"{t:g} C x{s:.0e}" for t, s in zip(t4.temperature_C, scales)),
            "one set of coefficients per temperature",
            bool(np.all(scales == scales[0])),
        ),
        Finding(
            "Table 4: coefficients against temperature (as printed, scales applied)",
            "; ".join(
                f"{name}: {'monotone' if m else 'not monotone'}" for name, m in zip(["c_w1", "c_w2", "c_w3", "K_w"], monotone)
            ),
            "text: c_c, K_c and c_h increase with temperature",
            all(monotone),
        ),
        Finding(
            "Table 4: its columns against Eq. (41)/(43)",
            "four columns c_w1, c_w2, c_w3, K_w; the model has c_w (c_c), K_w (K_c), c_h and c_v",
            "columns not defined in the text",
            None,
        ),
    ]


def findings() -> list[Finding]:
    """Every consistency check of the paper's tables, in the order of the report."""
    return [*table3_findings(), *table9_findings(), *table4_findings()]
