"""The tables' container and their one writer: CSV and Markdown, all files or none.

:func:`markdown_table` formats a DataFrame as a Markdown table (per-column formats, empty cells
for NaN, ``|`` escaped); :func:`write_tables` writes every table of a :class:`Tables` as CSV and
Markdown atomically, all of them or none.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from isu_bench.rig.errors import RunFileError
from isu_bench.rig.fileio import write_bytes


@dataclass
class Tables:
    """The tables as DataFrames and Markdown, and what could not be made (and why)."""

    frames: dict = field(default_factory=dict)  # name -> DataFrame
    markdown: dict = field(default_factory=dict)  # name -> str
    skipped: dict = field(default_factory=dict)  # name -> reason


def table_paths(tables: Tables, directory) -> list[Path]:
    """The files :func:`write_tables` writes for ``tables`` into ``directory``: NAME.csv per frame, NAME.md per text."""
    directory = Path(directory)
    return [*(directory / f"{name}.csv" for name in tables.frames), *(directory / f"{name}.md" for name in tables.markdown)]


def write_tables(tables: Tables, directory) -> list[Path]:
    """Write every table (CSV, and Markdown per table): all of the files, or none.

    Every file's bytes are made first; each is written (atomically) to a staging name beside
    its target, and only when all are there are they renamed into place. A file that cannot
    be written is a one-line :class:`~isu_bench.rig.errors.RunFileError`, and the staged files are
    removed: the folder keeps what it held (earlier tables are not half replaced). What is
    left to fail after that is a rename inside one folder onto a file, which only a failing
    file system does; a folder standing where a file goes is refused before anything.
    """
    contents = [*(frame.to_csv(index=False, float_format="%.6g").encode("utf-8") for frame in tables.frames.values()),
                *(text.encode("utf-8") for text in tables.markdown.values())]
    files = dict(zip(table_paths(tables, directory), contents))
    for path in files:
        if path.is_dir():
            raise RunFileError(f"{path}: cannot write there: it is a folder (give the tables another --out)")
    staged = []
    try:
        for path, data in files.items():
            stage = path.with_name(f".{path.name}.{os.getpid()}.staged")
            write_bytes(stage, data)
            staged.append((stage, path))
        for stage, path in staged:
            try:
                os.replace(stage, path)
            except OSError as exc:
                raise RunFileError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        for stage, _ in staged:
            stage.unlink(missing_ok=True)
    return list(files)


def nan_if_none(x):
    """NaN for None (a table cell fit.json leaves empty), else the float."""
    return np.nan if x is None else float(x)


def deviation_pct(ours, theirs):
    """100 (ours / theirs - 1), NaN where either is missing or theirs is 0."""
    if ours is None or theirs is None or not np.isfinite(ours) or not np.isfinite(theirs) or theirs == 0:
        return np.nan
    return float(100 * (ours / theirs - 1))


_NUMBER = re.compile(r"(\d+(?:\.\d+)?)")


def natural_key(text) -> tuple:
    """Sort key that reads the numbers in a label as numbers: ``0A``, ``0.75A``, ``1A``, ``10A``, ``soft``."""
    parts = _NUMBER.split("" if text is None else str(text))
    return tuple((0, float(p), "") if k % 2 else (1, 0.0, p.lower()) for k, p in enumerate(parts) if p)


# what a Markdown viewer would render in a cell's text: HTML, emphasis, code, links, table pipes, headings
_MARKDOWN = {"&": "&amp;", "<": "&lt;", ">": "&gt;", "\\": "\\\\", "`": "\\`", "*": "\\*", "_": "\\_",
             "[": "\\[", "]": "\\]", "|": "\\|", "#": "\\#", "!": "\\!", "~": "\\~"}
_MARKDOWN_RE = re.compile("|".join(re.escape(k) for k in _MARKDOWN))


def markdown_text(text) -> str:
    """Text shown literally by a Markdown viewer (CommonMark and GitHub's): one line, nothing rendered.

    HTML becomes entities; emphasis, code, link, image, heading and table characters are
    backslash-escaped; bare URLs are broken so that no viewer links them.
    """
    s = _MARKDOWN_RE.sub(lambda m: _MARKDOWN[m.group()], "" if text is None else str(text))
    s = s.replace("://", "&#58;//").replace("www.", "www&#46;")
    return " ".join(s.split())


# the words (and unit) a Markdown table's heading shows for a column; the CSV files keep the keys
HEADINGS = {
    # Table 3
    "opening_mm": "valve opening [mm]", "c_v": "c_v of Eq. (38) [m³/(s Pa^0.5)]", "c_v_stderr": "standard error of c_v",
    "c_v_printed_equivalent": "Q/dp equivalent [m³/(s Pa)]", "flow_l_min_at_7MPa": "flow at 7 MPa [l/min]",
    "paper_c_v_e9": "paper's c_v [1e-9]", "paper_flow_l_min": "paper's flow [l/min]",
    "deviation_printed_c_v_pct": "printed c_v against ours [%]", "deviation_from_pooled_pct": "against the pooled c_v [%]",
    "z": "difference in standard errors",
    # Table 9
    "temperature_C": "oil temperature [C]", "current_A": "control current [A]", "force_kN": "model force [kN]",
    "force_stderr_kN": "standard error of the model force [kN]", "force_kN_measured": "read off the cards [kN]",
    "paper_force_kN": "paper's force [kN]", "deviation_pct": "deviation from the paper [%]",
    "deviation_measured_pct": "cards' deviation from the paper [%]", "temperature_measured_C": "oil measured [C]",
    "model_pct": "model [%]", "measured_pct": "cards [%]", "paper_rederived_pct": "paper, re-derived [%]",
    "paper_printed_pct": "paper, printed [%]", "paper_pct": "paper [%]",
    # Table 4
    "source": "source", "c_w": "c_w [m³/(s Pa)]", "c_w_stderr": "standard error of c_w", "K_w": "K_w [m²]",
    "K_w_stderr": "standard error of K_w", "c_h": "c_h [m³/(s Pa^0.5)]", "c_h_stderr": "standard error of c_h",
    "paper_c_w1": "paper's c_w1", "paper_c_w2": "paper's c_w2", "paper_c_w3": "paper's c_w3", "paper_K_w": "paper's K_w",
    "paper_scale": "paper's row scale",
    # the stiffness table and the spring's parameters
    "precharge_main_MPa": "main pre-charge [MPa]", "frequency_Hz": "frequency [Hz]", "m": "polytropic index m",
    "m_stderr": "standard error of m", "stroke_rebound_mm": "rebound end [mm]", "stroke_bump_mm": "bump end [mm]",
    "force_rebound_kN": "force at the rebound end [kN]", "force_rebound_stderr_kN": "its standard error [kN]",
    "stiffness_rebound_N_mm": "stiffness at the rebound end [N/mm]", "stiffness_rebound_stderr_N_mm": "its standard error [N/mm]",
    "force_static_kN": "force at the static position [kN]", "force_static_stderr_kN": "its standard error [kN]",
    "stiffness_static_N_mm": "stiffness at the static position [N/mm]", "stiffness_static_stderr_N_mm": "its standard error [N/mm]",
    "force_bump_kN": "force at the bump end [kN]", "force_bump_stderr_kN": "its standard error [kN]",
    "stiffness_bump_N_mm": "stiffness at the bump end [N/mm]", "stiffness_bump_stderr_N_mm": "its standard error [N/mm]",
    "F_c_kN": "seal friction F_c [kN]", "F_c_stderr_kN": "standard error of F_c [kN]",
    "friction_static_kN": "friction at the static position [kN]", "force_static_kN_measured": "measured force there [kN]",
    "friction_static_kN_measured": "measured friction there [kN]", "transition_wheel_travel_mm": "sub chamber joins at [mm]",
    "parameter": "parameter", "symbol": "symbol", "value": "value (SI)", "stderr": "standard error", "ci95_low": "95 % interval from",
    "ci95_high": "95 % interval to", "unit": "unit", "note": "note",
    # the dyno sheet
    "file": "file", "setting": "setting", "frequency_hz": "frequency [Hz]", "direction": "direction",
    "peak_velocity_m_s": "peak velocity [m/s]", "peak_force_n": "force at peak velocity [N]",
    "peak_force_std_n": "its spread over the cycles [N]", "cycles": "cycles", "velocity_m_s": "velocity [m/s]",
    "force_n": "force [N]", "force_std_n": "spread [N]", "samples": "samples", "cycle": "cycle", "start_s": "start [s]",
    "end_s": "end [s]", "energy_j": "energy per cycle [J]", "power_w": "mean power [W]",
    "force_stderr_n": "standard error [N]", "loop_n": "loop's half-width [N]",
    "temperature_from_C": "oil from [C]", "temperature_to_C": "oil to [C]",
    "slope_n_per_k": "force change per kelvin [N/K]", "slope_stderr_n_per_k": "its standard error [N/K]",
    # a generic model's parameter table
    "runs": "runs", "r2": "R²",
}


def markdown_table(frame: pd.DataFrame, formats: dict | None = None, headings: dict | None = None) -> str:
    """A DataFrame as a Markdown table; ``formats`` maps a column to a format string (``\"{:.3f}\"``).

    ``headings`` maps a column to the words (with the unit) its heading shows, over
    :data:`HEADINGS`; a column in neither shows its key. Text cells are escaped (:func:`markdown_text`): a file name or a setting is shown,
    never rendered.
    """
    formats = formats or {}
    headings = {**HEADINGS, **(headings or {})}
    head = "| " + " | ".join(markdown_text(headings.get(c, c)) for c in frame.columns) + " |"
    rule = "| " + " | ".join("---" for _ in frame.columns) + " |"
    lines = [head, rule]
    for _, row in frame.iterrows():
        cells = []
        for c in frame.columns:
            v = row[c]
            if isinstance(v, (float, np.floating)) and not np.isfinite(v):
                cells.append("")
            elif c in formats and isinstance(v, (int, float, np.integer, np.floating)):
                cells.append(formats[c].format(v))
            elif isinstance(v, (float, np.floating)):
                cells.append(f"{v:g}")
            else:
                cells.append(markdown_text(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
