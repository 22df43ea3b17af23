"""The project's exception tree.

Every error a user can cause (a bad file, a bad flag, a bad frame, a refused command) is an
:class:`IsuError`. Its message names the place (file, line, column, key or signal) and says
what would be valid. The command line turns an :class:`IsuError` into one line on stderr
and exit code 2; anything else is a bug and keeps its traceback.
"""


class IsuError(Exception):
    """Base class of every error a user can cause."""


class UnitFileError(IsuError):
    """A unit description (TOML) is missing, malformed or out of range."""


class UnitSpellingError(IsuError):
    """A unit's spelling that names no unit, or a unit of another dimension than the one asked for."""


class RunFileError(IsuError):
    """A run file (CSV, JSON sidecar or campaign.json) is missing or malformed."""


class ProgramError(IsuError):
    """A test program was asked for conditions it cannot run.

    ``condition`` names the refused condition by its :class:`isu_bench.rig.runspec.RunSpec` field
    (``"current_A"``, ``"openings_mm"``, ...), so that code (the rig node's fault codes)
    can tell the causes apart without reading the message.
    """

    def __init__(self, message: str, *, condition: str | None = None):
        super().__init__(message)
        self.condition = condition


class DataError(IsuError):
    """Measured data that cannot be used as asked (no motion, too few currents, ...)."""


class OutputError(IsuError):
    """An output (``--out``) that would replace an input, names nothing, or names a special file, or a file
    where a folder belongs (or the reverse)."""
