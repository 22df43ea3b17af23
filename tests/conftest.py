"""Test-suite settings shared by every folder."""

from hypothesis import settings

# deterministic property tests: the same examples on every run and machine (no flaky CI)
settings.register_profile("isu", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("isu")
