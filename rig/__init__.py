"""isu-bench rig: the single-wheel suspension test bench's digital twin.

The physics of the in-arm hydropneumatic suspension unit (ISU) of Yang et al. (2016) lives
in :mod:`rig.physics` as pure, vectorised functions; :mod:`rig.unit` loads a unit
description; :mod:`rig.model` composes the physics into the force the bench measures;
:mod:`rig.programs` runs the bench's test programs; :mod:`rig.runfiles` reads and writes
the run file format every other part of the project uses.
"""

__version__ = "0.1.0"
