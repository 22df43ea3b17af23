"""isu_bench.rig: the single-wheel suspension test bench's digital twin.

The physics of the in-arm hydropneumatic suspension unit (ISU) of Yang et al. (2016) lives
in :mod:`isu_bench.rig.physics` as pure, vectorised functions; :mod:`isu_bench.rig.unit` loads a unit
description; :mod:`isu_bench.rig.model` composes the physics into the force the bench measures;
:mod:`isu_bench.rig.programs` holds the bench's test programs (one module each, a registry every part asks) and
runs them on the twin; :mod:`isu_bench.rig.runfiles` reads and writes the run file format every other part of
the project uses, :mod:`isu_bench.rig.campaign` a folder of runs and its campaign.json;
:mod:`isu_bench.rig.fileio` writes every file atomically.
"""
