"""Counts and the noise scale are bounded in rig, with the limit in the message, for simulate and the CAN rig alike."""

import numpy as np
import pytest
from refusals import cli_refusal, refuses

from isu_bench.rig import runspec
from isu_bench.rig.errors import ProgramError
from isu_bench.rig.programs.damping import damping_plan
from isu_bench.rig.programs.valve import valve_plan
from isu_bench.rig.runspec import NOISE_MAX, RunSpec, max_samples, sample_count


@pytest.mark.parametrize("cycles", ["1000000000", "99999999999999999999", "1" + "0" * 400])
def test_a_run_longer_than_the_machine_holds_is_one_line_with_the_limit(tmp_path, isu_at, cycles):
    code, _, err = isu_at(tmp_path, "rig", "simulate", "--program", "damping", "--temperature-c", "30", "--current-a", "0",
                          "--cycles", cycles, "--out", "x")
    assert code == 2, err
    cli_refusal(code, err, f"{max_samples():,} samples", f"cycles = {cycles}", "0.955 Hz")
    assert not (tmp_path / "x").exists()  # refused before the folder was made


def test_the_limit_is_the_memory_share_over_the_bytes_per_sample(monkeypatch):
    monkeypatch.setattr(runspec, "_memory_bytes", lambda: 1 << 30)
    runspec.max_samples.cache_clear()
    try:
        assert max_samples() == 1_048_576  # 1 GiB x 0.5 / 512 bytes
        # 10 cycles at 0.955 Hz and 1 kHz: round(10471.2) + 1 samples (typed in)
        assert sample_count(damping_plan(temperatures=[30], currents=[0])[0], 1000.0) == 10472
        # 100 cycles at 1 Hz: 100,001 samples at 1 kHz fit, at 20 kHz (2,000,001) they do not
        spec = RunSpec("damping", 30.0, amplitude_mm=80.0, frequency_Hz=1.0, cycles=100)
        assert sample_count(spec, 1000.0) == 100_001
        with refuses(ProgramError, "2e+06 samples", "1,048,576 samples", "0.5 GiB", "1 GiB"):
            sample_count(spec, 20e3)
        with refuses(ProgramError, "hold_s = 1e+06 s", "10 opening(s)", "10 pressure difference(s)", "1000 Hz", "1e+11 samples"):
            sample_count(valve_plan(temperatures=[30], hold_s=1e6)[0], 1000.0)
    finally:
        runspec.max_samples.cache_clear()


def test_a_vanishing_frequency_is_refused_not_overflowed():
    spec = RunSpec("damping", 30.0, amplitude_mm=80.0, frequency_Hz=1e-300, cycles=10)
    with refuses(ProgramError, "1e-300 Hz", "--rate-hz"):
        sample_count(spec, 1000.0)


def test_the_noise_limit_is_the_one_the_rig_carries_over_can():
    import cantools

    from isu_bench.rig.can.codec import DBC_PATH

    db = cantools.database.load_file(str(DBC_PATH))
    (noise,) = [s for m in db.messages for s in m.signals if "noise" in s.name.lower()]  # the rig's noise setting
    assert NOISE_MAX == pytest.approx(noise.maximum) == pytest.approx((2**noise.length - 1) * noise.scale)


@pytest.mark.parametrize("noise, shown", [("1e308", "1e+308"), ("65.536", "65.536")])
def test_simulate_refuses_noise_beyond_the_limit(tmp_path, isu_at, noise, shown):
    code, _, err = isu_at(tmp_path, "rig", "simulate", "--program", "valve", "--temperature-c", "30", "--noise", noise,
                          "--out", "x")
    cli_refusal(code, err, "--noise", noise, "65.535")
    assert not (tmp_path / "x").exists()


def test_the_largest_noise_writes_finite_samples(tmp_path, cli):
    from isu_bench.rig.runfiles.reader import read_run

    assert cli("rig", "simulate", "--program", "valve", "--temperature-c", "30", "--noise", NOISE_MAX,
               "--out", tmp_path) == 0
    data = read_run(tmp_path / "valve_T030C.csv").data
    assert np.isfinite(data.to_numpy()).all()
    assert data.flow_l_min.std() > 1.0  # the noise is there (sd 0.05 l/min x 65.5)


def test_session_refuses_the_same_noise(tmp_path, isu_at):
    code, _, err = isu_at(tmp_path, "rig", "session", "--program", "valve", "--temperature-c", "30", "--fast", "--noise", "1e308",
                          "--out", "x")
    cli_refusal(code, err, "--noise", "1e308", "65.535")
    assert not (tmp_path / "x").exists()
