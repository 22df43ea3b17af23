"""The twin's sensor noise: Gaussian, of each channel's standard deviation, independent across samples and channels.

The draws are one block per run from the run's generator (rig/sensors.py); what is checked here is what a bench's noise must be, against numbers computed independently (scipy's
normal distribution, the variance of a rounding), not the values drawn.
"""

import numpy as np
import pytest
from scipy import stats

from isu_bench.rig.sensors import CHANNELS, measure, standard_normal

N = 200_000


def test_standard_draws_have_the_normals_mean_spread_shape_and_no_memory():
    z = standard_normal(np.random.default_rng(1), (3, N))
    bound = 5 / np.sqrt(N)  # five standard errors
    assert np.abs(z.mean(axis=1)).max() < bound
    assert np.abs(z.std(axis=1) - 1).max() < 5 * np.sqrt(2 / N) / 2  # the SD's standard error is 1/sqrt(2N)
    assert np.abs(stats.kurtosis(z, axis=1)).max() < 5 * np.sqrt(24 / N)
    for row in z:
        assert stats.kstest(row, "norm").pvalue > 1e-3
        assert abs(np.corrcoef(row[:-1], row[1:])[0, 1]) < bound  # no correlation from one sample to the next
    assert abs(np.corrcoef(z)[np.triu_indices(3, 1)]).max() < bound
    assert np.mean(np.abs(z) > 2) == pytest.approx(2 * stats.norm.sf(2), abs=5 * np.sqrt(0.0455 / N))


def test_the_recorded_noise_of_every_channel_has_its_sd_and_is_independent_of_the_others():
    names = ["time_s", "stroke_mm", "force_kN", "velocity_mm_s", "temperature_C", "current_A", "p_main_MPa", "p_sub_MPa"]
    truth = {name: np.full(N, 0.37) / CHANNELS[name].si_factor for name in names}  # 0.37 in each column's unit
    truth["time_s"] = np.arange(N) / 1000.0
    noise = 2.0
    recorded = measure(truth, noise=noise, rng=np.random.default_rng(7))
    errors = {}
    for name in names[1:]:
        channel = CHANNELS[name]
        e = recorded[name] - 0.37
        # Gaussian noise, then rounding to the resolution: variance sd^2 + resolution^2 / 12 (Sheppard)
        sd = np.sqrt((noise * channel.noise_sd) ** 2 + channel.resolution**2 / 12)
        assert abs(e.mean()) < 5 * sd / np.sqrt(N) + 1e-12, name
        assert e.std() == pytest.approx(sd, rel=0.01), name
        errors[name] = e
    r = np.corrcoef(np.array(list(errors.values())))
    assert np.abs(r[np.triu_indices(len(errors), 1)]).max() < 5 / np.sqrt(N)
    assert np.array_equal(recorded["time_s"], np.round(truth["time_s"], 6))


def test_a_block_draws_the_numbers_one_call_per_channel_draws():
    """The noise of a run is what it was when each channel had its own call: seeded runs keep their numbers."""
    block = standard_normal(np.random.default_rng(11), (3, 500))
    rng = np.random.default_rng(11)
    per_channel = [rng.normal(0.0, 0.02, size=500) for _ in range(3)]
    for row, draws in zip(block, per_channel):
        assert np.array_equal(0.02 * row, draws)


def test_ideal_sensors_record_the_truth_and_a_seed_its_own_noise():
    truth = {"time_s": np.arange(10) / 1000, "force_kN": np.linspace(-1e3, 1e3, 10)}
    ideal = measure(truth, noise=0.0, rng=np.random.default_rng(0))
    assert np.array_equal(ideal["force_kN"], truth["force_kN"] * 1e-3)
    a, b, c = (measure(truth, noise=1.0, rng=np.random.default_rng(s))["force_kN"] for s in (1, 1, 2))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
