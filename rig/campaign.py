"""Offline campaigns: run a plan of test programs on the twin and write the run files.

A campaign folder keeps what it already holds: a run whose files are complete is not
simulated again (unless ``overwrite``), so an interrupted campaign resumes where it
stopped. Each run is written atomically and campaign.json is rewritten after each run.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from rig.model import Isu
from rig.programs import RunSpec, check_spec, simulate
from rig.runfiles import new_campaign, read_campaign, read_sidecar, record_run, sidecar_for, write_run


@dataclass(frozen=True)
class CampaignResult:
    directory: Path
    written: list
    kept: list
    simulated_seconds: float


def is_complete(directory: Path, stem: str) -> bool:
    """True when the run's CSV and sidecar exist and the sidecar says complete."""
    csv = Path(directory) / f"{stem}.csv"
    return csv.exists() and bool(read_sidecar(csv).get("complete"))


def run_campaign(isu: Isu, plan: list[RunSpec], directory: Path, *, rate_hz=1000.0, noise=1.0, seed=0,
                 thermal_model="controlled", overwrite=False, command=None, progress=None, workers=2) -> CampaignResult:
    """Simulate every run of ``plan`` into ``directory`` (see the module notes).

    Parameters
    ----------
    progress : callable, optional
        Called with each run's stem when its files are written.
    workers : int, keyword-only
        Threads that write CSV files while the next run is simulated (pyarrow releases the GIL).
    """
    directory = Path(directory)
    for spec in plan:  # refuse bad conditions before anything is written
        check_spec(isu, spec)
    campaign = read_campaign(directory) or new_campaign(unit=isu.unit, seed=seed, source="simulate", command=command)
    written, kept, simulated = [], [], 0.0

    def write(run):
        sidecar = sidecar_for(
            run.spec.conditions(), unit=isu.unit, seed=seed, rate_hz=rate_hz, noise=noise, source="simulate",
            extra={"thermal_model": thermal_model, "command": command},
        )
        return write_run(directory, run.spec.stem, run.columns, sidecar)

    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        futures = []
        for spec in plan:
            if not overwrite and is_complete(directory, spec.stem):
                kept.append(spec.stem)
                if progress:
                    progress(spec.stem)
                continue
            run = simulate(isu, spec, rate_hz=rate_hz, noise=noise, seed=seed, thermal_model=thermal_model)
            simulated += len(run.columns["time_s"]) / rate_hz
            futures.append(pool.submit(write, run))
        for future in futures:
            sidecar_path = future.result()
            campaign = record_run(directory, campaign, sidecar_path)
            written.append(sidecar_path.stem)
            if progress:
                progress(sidecar_path.stem)
    for stem in kept:  # a folder written before campaign.json existed still gets listed
        if not any(r.get("stem") == stem for r in campaign["runs"]):
            campaign = record_run(directory, campaign, directory / f"{stem}.json")
    return CampaignResult(directory=directory, written=written, kept=kept, simulated_seconds=simulated)
