"""The bench's test programs: damping, stiffness and valve flow tests (Section 4.1 of [1]), each a registered object.

- :mod:`isu_bench.rig.programs.registry`: the programs by name (imported on first use), which
  program runs a file, what a plan holds;
- :mod:`isu_bench.rig.programs.base`: what a program is (:class:`~isu_bench.rig.programs.base.Program`:
  columns, sample frames, plan, stem, checks, samples, simulation, read-off, what its runs measure);
- :mod:`isu_bench.rig.programs.damping`, :mod:`~isu_bench.rig.programs.stiffness`,
  :mod:`~isu_bench.rig.programs.valve`: the programs, one module each;
- :mod:`isu_bench.rig.programs.simulation`: :func:`simulate` runs a program's run on the twin and
  returns what the bench's sensors record.

``simulate``, ``RunData`` and ``damping_signals`` are imported from here on first use (PEP 562),
so that the registry (the command line's choices, the CAN client) loads none of the twin's physics.
"""

from importlib import import_module

_EXPORTS = {"simulate": "isu_bench.rig.programs.simulation", "RunData": "isu_bench.rig.programs.simulation",
            "damping_signals": "isu_bench.rig.programs.simulation"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        value = getattr(import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'isu_bench.rig.programs' has no attribute {name!r}")
