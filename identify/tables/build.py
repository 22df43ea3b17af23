"""Which tables a fit.json allows: the paper's where its fits are there, the stiffness table where a spring is."""

from __future__ import annotations

from identify.tables import paper, stiffness
from identify.tables.writer import Tables


def build_tables(fit: dict) -> Tables:
    """Every table fit.json holds the fits for, and the reason for each one it does not."""
    tables = Tables()
    if fit["valve"]["source"] == "valve runs" or fit.get("damper"):
        paper.table3(fit, tables)
    else:
        tables.skipped["table3"] = "fit.json holds no valve or damper fit (only stiffness runs were fitted)"
    if fit.get("spring"):
        stiffness.stiffness_tables(fit, tables)
    else:
        tables.skipped["stiffness"] = "fit.json holds no spring fit (no stiffness runs were fitted)"
    if fit.get("damper"):
        paper.table9(fit, tables)
        paper.table4(fit, tables)
    else:
        for name in ("table9", "table4"):
            tables.skipped[name] = "fit.json holds no damper fit (no damping runs were fitted)"
    return tables
