"""Where the project's data live and what its programs are called (no heavy imports: the CLI reads it at start-up)."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
DATASETS = REPO_ROOT / "datasets"
DEFAULT_UNIT = DATASETS / "units" / "yang2016.toml"
BASE_UNIT = DATASETS / "units" / "yang2016-base.toml"
PROGRAMS = ("damping", "stiffness", "valve")
PLANS = (*PROGRAMS, "paper")  # the programs, and every test of Section 4.1 together

# the bench's bus over socketcand (rig.can.socketcand and the CLI's defaults; loopback only by default)
SOCKETCAND_HOST = "127.0.0.1"
SOCKETCAND_PORT = 29536
SOCKETCAND_CHANNEL = "isu0"
SOCKETCAND_MAX_LINE_BYTES = 256  # longest input element accepted; a valid send line has up to 43 bytes
