"""The paper's printed tables, text claims and test conditions, shipped in ``rig/data/paper``.

The files hold the numbers as printed, each with its source in a header line. Anything
derived from them (adjustment ranges, attenuation ratios, c_v under Eq. (38)) is computed
by the code that reports it, never stored here.
"""

from __future__ import annotations

import tomllib
from functools import lru_cache
from typing import TYPE_CHECKING

import numpy as np

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.layout import PAPER_DATA as PAPER

if TYPE_CHECKING:
    import pandas as pd

TABLE3_DP = 7e6  # Pa: "when the valve pressure difference is 7 MPa" (Table 3)


def _read(name: str):
    import pandas as pd  # here, so that the test conditions load without pandas (the CLI's start-up)

    path = PAPER / name
    try:
        with path.open("rb") as fh:
            return pd.read_csv(fh, comment="#")
    except (OSError, pd.errors.ParserError) as exc:
        raise RunFileError(f"{path}: cannot read the paper's table ({exc})") from None


@lru_cache(maxsize=None)
def table9() -> "pd.DataFrame":
    """Table 9: damping force [kN] against temperature [C] and control current [A], long format."""
    return _read("table9.csv")


def table9_grid() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Table 9 as (temperatures [C], currents [A], forces [kN] of shape (n_T, n_i))."""
    t = table9()
    grid = t.pivot(index="temperature_C", columns="current_A", values="force_kN")
    return grid.index.to_numpy(float), grid.columns.to_numpy(float), grid.to_numpy(float)


def table9_force(temperature_C: float, current_A: float) -> float:
    """Table 9's printed damping force at a test condition [kN]; NaN where the table prints none."""
    t = table9()
    match = t[np.isclose(t.temperature_C, temperature_C) & np.isclose(t.current_A, current_A)]
    return float(match.force_kN.iloc[0]) if len(match) else float("nan")


@lru_cache(maxsize=None)
def table9_adjustment_range() -> "pd.DataFrame":
    """Table 9's printed "adjustment range" column [%] (for comparison with the re-derived one)."""
    return _read("table9_adjustment_range.csv")


@lru_cache(maxsize=None)
def table3() -> "pd.DataFrame":
    """Table 3: opening [mm], printed c_v [1e-9, unit not printed], flow [l/min] at 7 MPa."""
    return _read("table3.csv")


@lru_cache(maxsize=None)
def table4() -> "pd.DataFrame":
    """Table 4 as printed: mantissas and the row's printed scale."""
    return _read("table4.csv")


@lru_cache(maxsize=None)
def test_conditions() -> dict:
    """Section 4.1's test conditions (``rig/data/paper/test_conditions.toml``)."""
    return tomllib.loads((PAPER / "test_conditions.toml").read_text(encoding="utf-8"))


@lru_cache(maxsize=None)
def text_claims() -> dict:
    """Claims the paper's text prints (``rig/data/paper/text_claims.toml``), with their place."""
    return tomllib.loads((PAPER / "text_claims.toml").read_text(encoding="utf-8"))


def adjustment_range(forces_by_current: np.ndarray, currents: np.ndarray, *, low=0.0, high=1.2) -> np.ndarray:
    """(F(high) - F(low)) / F(low) per row, the "adjustment range" of Table 9 [-]."""
    currents = np.asarray(currents, dtype=float)
    i_lo = int(np.flatnonzero(np.isclose(currents, low))[0])
    i_hi = int(np.flatnonzero(np.isclose(currents, high))[0])
    f = np.asarray(forces_by_current, dtype=float)
    return (f[:, i_hi] - f[:, i_lo]) / f[:, i_lo]


def attenuation_ratio(forces_cold: np.ndarray, forces_hot: np.ndarray) -> np.ndarray:
    """(F_cold - F_hot) / F_cold per current, the "temperature attenuation ratio" of Section 4.2 [-]."""
    cold = np.asarray(forces_cold, dtype=float)
    return (cold - np.asarray(forces_hot, dtype=float)) / cold


def largest_deviation(frame, column: str = "deviation_pct"):
    """The row of a comparison table with the largest |deviation| among the rows that have one, or None."""
    compared = frame.dropna(subset=[column])
    return compared.loc[compared[column].abs().idxmax()] if len(compared) else None

