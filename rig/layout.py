"""Where the project's data live and what its programs are called (no heavy imports: the CLI reads it at start-up)."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DATASETS = REPO_ROOT / "datasets"
DEFAULT_UNIT = DATASETS / "units" / "yang2016.toml"
BASE_UNIT = DATASETS / "units" / "yang2016-base.toml"
PROGRAMS = ("damping", "stiffness", "valve")
