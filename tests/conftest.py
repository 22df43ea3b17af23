"""Test-suite settings shared by every folder."""

import sys
from pathlib import Path

from hypothesis import settings

# tests/fixtures/ holds the suite's helper modules (refusals.py, dyno.py, ...): importable by name
sys.path.insert(0, str(Path(__file__).resolve().parent / "fixtures"))

# deterministic property tests: the same examples on every run and machine (no flaky CI)
settings.register_profile("isu", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("isu")
