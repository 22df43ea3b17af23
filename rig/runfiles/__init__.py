"""The run file format: one data table per run (CSV or Parquet), a JSON sidecar with the same stem, and campaign.json.

Written by the offline test programs and by the CAN acquisition client, read by the
identification and the report. ``docs/formats.md`` documents every key; the JSON Schemas of
the sidecar and of campaign.json ship in ``rig/data/schemas``.

- ``STEM.csv`` or ``STEM.parquet`` (``data_format``): the run's samples, one column per
  channel, the unit spelled in each name (Parquet also keeps it in the schema's metadata);
  compression positive for stroke and force.
- ``STEM.json``: the run's conditions and provenance, what was written (``samples`` and the
  data file's SHA-256, checked on every read), and ``complete``: false when the run was cut
  short (its data file then holds every sample received before the cut).
- ``campaign.json``: the list of runs in the folder (:mod:`isu_bench.rig.campaign`).

The modules, one job each:

- :mod:`~isu_bench.rig.runfiles.schema`: the columns, their units, the Arrow schema;
- :mod:`~isu_bench.rig.runfiles.formats`: the run-table formats by suffix, one module each
  (:mod:`~isu_bench.rig.runfiles.csv`, :mod:`~isu_bench.rig.runfiles.parquet`);
- :mod:`~isu_bench.rig.runfiles.writer`: a run written whole or streamed as it records;
- :mod:`~isu_bench.rig.runfiles.reader`: a run or a bench's table read back;
- :mod:`~isu_bench.rig.runfiles.sidecar`: the sidecar's keys and the check of a data file against it;
- :mod:`~isu_bench.rig.runfiles.checks`: numbers, time, and where a row is in its file.

Atomic writes and hashing, which every part of the project uses, are :mod:`isu_bench.rig.fileio`'s.
"""
