"""Errors of the identification, all :class:`isu_bench.rig.errors.IsuError` (one line on stderr, exit 2).

Each message names the place (file, line, column, flag, temperature or current) and says
what would be valid.
"""

from isu_bench.rig.errors import IsuError


class IdentifyError(IsuError):
    """Base class of the identification's errors."""


class InputError(IdentifyError):
    """A run file or a column mapping that cannot be used (bad values, units, ranges)."""


class ConditionError(IdentifyError):
    """A run's conditions are missing or contradict each other (sidecar, flags, columns)."""


class NoSteadyMotion(ConditionError):
    """A run (or a part of a file) without the steady cycles a fit or a table needs."""


class IdentifiabilityError(IdentifyError):
    """The data cannot determine the parameters asked for (nothing pins the scale, one current)."""


class FitFileError(IdentifyError):
    """A fit.json that is missing, malformed or of another schema version."""
