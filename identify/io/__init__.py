"""Data in and out of the identification: run files and a bench's own CSVs, checked, in SI; fit.json.

- :mod:`isu_bench.identify.io.columns`: a bench's column names and units mapped onto the run format's;
- :mod:`isu_bench.identify.io.records`: files, folders and campaign.json read into checked records with
  their conditions and where each came from;
- :mod:`isu_bench.identify.io.binning`: temperature bins (a drifting run cut into pieces);
- :mod:`isu_bench.identify.io.signals`: the wheel speed from stroke or a velocity column, its noise;
- :mod:`isu_bench.identify.io.quality`: the signal's quality (spikes, samples per cycle and per
  transition, the stroke against its sinusoid, the loop's stiffness, a clock in days);
- :mod:`isu_bench.identify.io.conditioning`: the one stage between reading and any model: signs and the
  dissipation check, the stroke's zero, the steady window, frequency and amplitude, the speed,
  one temperature per cycle, uniform time;
- :mod:`isu_bench.identify.io.fitfile`: fit.json's schema version, reading and checking.

May import: :mod:`isu_bench.rig` (run files, units, quantities), :mod:`isu_bench.identify.errors`, numpy, scipy,
pandas. Not the models, the core or the tables.
"""
