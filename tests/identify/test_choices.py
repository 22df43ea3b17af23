"""The settings' choices are written once (identify/choices.py) and the command line offers them without numpy."""

import subprocess
import sys

import pytest

from identify import campaign, choices, damper
from isu.commands import identify as command


def test_the_command_line_and_the_fit_share_one_set_of_choices():
    assert command.CV_SOURCES is choices.CV_SOURCES and command.SPRING_SOURCES is choices.SPRING_SOURCES
    assert command.FRICTION_MODES is choices.FRICTION_MODES is damper.FRICTION_MODES
    with pytest.raises(ValueError, match="cv_source must be one of auto, valve-runs, unit, none"):
        campaign.FitSettings(cv_source="valve")


def test_help_loads_neither_numpy_nor_casadi():
    code = ("import sys\n"
            "from isu.cli import main\n"
            "try:\n    main(['identify', 'fit', '--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'casadi', 'pandas', 'identify.campaign') if m in sys.modules))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    *help_lines, loaded = result.stdout.strip().splitlines()
    assert loaded == "[]"
    assert "{auto,valve-runs,unit,none}" in "\n".join(help_lines) and "{fit,unit,none}" in "\n".join(help_lines)
