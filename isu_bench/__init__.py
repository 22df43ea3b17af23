"""isu-bench: a digital twin of a single-wheel suspension test bench and the toolkit that identifies a damper from its data.

One import package over the repository's folders:

- :mod:`isu_bench.rig` (``rig/``): the bench's twin, its test programs, run files and CAN bench;
- :mod:`isu_bench.identify` (``identify/``): least-squares identification of dampers, valves and springs;
- :mod:`isu_bench.reports` (``reports/``): the identification report;
- :mod:`isu_bench.cli` and :mod:`isu_bench.commands` (``isu_bench/``): the ``isu`` command line, which
  composes the three; no package imports it.

This module holds the version only, so importing any part of the package stays light.
"""

__version__ = "0.1.0"
