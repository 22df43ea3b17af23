"""Parts of a file: where a run's file is cut, at gaps in its time stamps or at given times.

A DAQ paused and resumed between settings (an MR damper's five currents in one file), or a file
the user cuts by time (``--split-at-s``), becomes parts, each read and conditioned as a file of its
own, named ``file.csv[part k]`` (k from 1), with its own setting and conditions (a manifest's
``part`` rows, or ``--setting`` once per part). A gap is a step between stamps longer than
:data:`GAP_PERIODS` sample periods (the period: the median step, or the stamps' resolution when
coarser); the conditioning (:mod:`isu_bench.identify.io.conditioning`) uses the same rule.
"""

from __future__ import annotations

import numpy as np

from isu_bench.identify.errors import InputError
from isu_bench.rig.runfiles.checks import stamp_resolution

GAP_PERIODS = 3.0  # a step between stamps longer than this many sample periods is a gap


def time_gaps(t) -> tuple[float, np.ndarray]:
    """The sample period [s] and the index of every step that is a gap (the sample before it)."""
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return 0.0, np.array([], dtype=np.int64)
    dt = np.diff(t)
    step = max(float(np.median(dt)), stamp_resolution(t))
    return step, np.flatnonzero(dt > GAP_PERIODS * step)


def cuts(t, *, split_at=(), gaps: bool = False) -> tuple[list[int], str]:
    """Sample indices where the parts start, with 0 first and the length last, and how they were found (for notes).

    ``split_at``: seconds from the first sample; a part starts at the first sample at or after
    each. ``gaps``: also at every gap in the stamps.
    """
    t = np.asarray(t, dtype=float)
    n = t.size
    starts, said = set(), []
    for s in split_at:
        if not np.isfinite(s) or s <= 0 or s >= t[-1] - t[0]:
            raise InputError(f"--split-at-s {s:g}: a time inside the file, above 0 and below its {t[-1] - t[0]:.6g} s "
                             f"(seconds from its first sample)")
        starts.add(int(np.searchsorted(t - t[0], s, side="left")))
    if split_at:
        said.append(f"cut at {', '.join(f'{s:g}' for s in split_at)} s")
    if gaps:
        _, found = time_gaps(t)
        starts.update(int(i) + 1 for i in found)
        said.append(f"{found.size} gap(s) in the time stamps" if found.size else "no gap in the time stamps")
    bounds = [0, *sorted(i for i in starts if 0 < i < n), n]
    return bounds, ", ".join(said) or "not cut"
