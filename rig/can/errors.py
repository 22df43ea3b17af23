"""Errors of the CAN layer: all :class:`isu_bench.rig.errors.IsuError`, so the CLI prints one line and exits 2."""

from isu_bench.rig.errors import IsuError


class CanLayerError(IsuError):
    """Base of the CAN layer's errors."""


class ProtocolError(CanLayerError):
    """A frame or a command that the protocol (isu_bench.dbc) cannot carry or does not allow."""


class TransportError(CanLayerError):
    """The bus cannot be opened or the server cannot be reached or started."""


class RigLost(CanLayerError):
    """The rig stopped answering (server killed, cable pulled, process gone)."""


class RigFault(CanLayerError):
    """The rig refused a command or stopped a run, and said why (a RigFault frame).

    Attributes
    ----------
    code : str
        The fault's name in the DBC (``"OVER_TRAVEL"``).
    value : float
        The offending value, in the unit of its cause (NaN when there is none).
    latched : bool
        True when the rig stopped excitation and stays in FAULT until reset.
    """

    def __init__(self, message: str, *, code: str, value: float, latched: bool):
        super().__init__(message)
        self.code = code
        self.value = value
        self.latched = latched
