"""Which tables a fit.json allows: the paper's where its fits are there, the stiffness table where a spring is."""

from __future__ import annotations

from isu_bench.identify.tables import dyno, paper, stiffness, summary
from isu_bench.identify.tables.writer import Tables


def build_tables(fit: dict) -> Tables:
    """Every table fit.json holds the fits for, and the reason for each one it does not.

    The paper's Tables 3, 4 and 9 are made for an ISU's fits (a damper section of the ``vane``
    layout: coefficients per temperature with c_v per current, as the vane damper of Eq. (43) has
    them; the valve); a damper section of the ``generic`` layout gets its parameter table instead;
    the dyno sheet's tables come with every fit of damping runs.
    """
    tables = Tables()
    valve = fit.get("valve") or {}
    damper = fit.get("damper") or {}
    vane = damper.get("layout") == "vane"
    if valve.get("source") == "valve runs" or vane:
        paper.table3(fit, tables)
    else:
        tables.skipped["table3"] = "fit.json holds no valve or ISU damper fit"
    if fit.get("spring"):
        stiffness.stiffness_tables(fit, tables)
    else:
        tables.skipped["stiffness"] = "fit.json holds no spring fit (no stiffness runs were fitted)"
    at_paper = bool((fit.get("context") or {}).get("paper"))
    if vane and at_paper:
        paper.table9(fit, tables)
        paper.table4(fit, tables)
    else:
        why = (f"the damper was fitted with the {damper['model']} model, not the ISU's vane damper of Eq. (43)"
               if damper and not vane else
               "the damping runs are not the paper's damping test (+-80 mm at 0.955 Hz): nothing to set beside it"
               if damper else "fit.json holds no damper fit (no damping runs were fitted)")
        for name in ("table9", "table4"):
            tables.skipped[name] = why
    if damper.get("layout") == "generic":
        dyno.model_tables(fit, tables)
    summary.summary_tables(fit, tables)
    if "summary" in tables.frames:
        tables.parquet = ("summary",)
    if fit.get("characterisation"):
        dyno.dyno_tables(fit, tables)
    return tables
