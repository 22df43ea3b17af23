"""Tables from a fit.json: the paper's Tables 3, 4 and 9 beside ours, the stiffness table.

- :mod:`isu_bench.identify.tables.writer`: the tables' container and the one Markdown/CSV writer every
  table uses (:func:`~isu_bench.identify.tables.writer.markdown_table`,
  :func:`~isu_bench.identify.tables.writer.write_tables`);
- :mod:`isu_bench.identify.tables.paper`: Tables 3, 4 and 9 with the printed values beside ours;
- :mod:`isu_bench.identify.tables.stiffness`: the gas spring per pre-charge and frequency;
- :mod:`isu_bench.identify.tables.dyno`: the dyno sheet (peak forces, force-velocity, loop energy) and a
  generic damper model's parameters per setting and temperature;
- :mod:`isu_bench.identify.tables.build`: which tables a fit.json allows (:func:`build_tables`).

Tables are computed from fit.json (plain dicts) and the paper's printed tables; nothing is
refitted. May import: :mod:`isu_bench.rig.paper`, :mod:`isu_bench.rig.fileio` (atomic writes), numpy, pandas.
Not the models, the core or :mod:`isu_bench.identify.fit`.
"""

from isu_bench.identify.tables.build import build_tables
from isu_bench.identify.tables.writer import Tables, markdown_table, write_tables

__all__ = ["Tables", "build_tables", "markdown_table", "write_tables"]
