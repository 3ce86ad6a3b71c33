"""The engine's sensor noise (sitl.batch.noise): standard normal, reproducible, one stream a seed."""

from pathlib import Path

import numpy as np
import pytest
from numba import njit
from scipy import stats

from sitl.batch.noise import COUNT, STREAM_SIZE, normal, normals_into, start_stream, uniform


@njit
def _draws(n: int, seed: int, batch: int) -> tuple:
    stream = np.zeros(STREAM_SIZE)
    start_stream(stream, 0, seed)
    out = np.empty(n)
    for i in range(0, n, batch):
        if batch == 1:
            out[i] = normal(stream, 0)
        else:
            normals_into(stream, 0, out, i, min(batch, n - i))
    return out, stream[COUNT]


def test_the_draws_are_standard_normal_out_to_the_tails():
    x, words = _draws(400_000, 11, 9)
    assert abs(x.mean()) < 5.0 / np.sqrt(x.size)  # 5 standard errors
    assert abs(x.var() - 1.0) < 5.0 * np.sqrt(2.0 / x.size)
    assert stats.kstest(x, "norm").pvalue > 1e-3
    # the wedges and the tail beyond 3.44 (the ziggurat's slow paths) are drawn as often as they should be
    for edge in (2.0, 3.0, 3.44, 4.0):
        expected = 2.0 * stats.norm.sf(edge) * x.size
        assert abs(np.count_nonzero(np.abs(x) > edge) - expected) < 5.0 * np.sqrt(expected), edge
    assert 1.0 < words / x.size < 1.1  # about one 64-bit word a draw


def test_a_stream_is_its_seed_drawn_one_at_a_time_or_in_batches():
    one, words_one = _draws(1_000, 3, 1)
    nine, words_nine = _draws(1_000, 3, 9)
    assert np.array_equal(one, nine) and words_one == words_nine
    other, _ = _draws(1_000, 4, 9)
    assert not np.array_equal(one, other)
    many = np.array([_draws(2_000, seed, 9)[0] for seed in range(40)])
    correlations = np.corrcoef(many)[np.triu_indices(40, 1)]
    assert np.max(np.abs(correlations)) < 5.0 / np.sqrt(2_000)


def test_uniform_draws_cover_the_unit_interval():
    @njit
    def uniforms(n):
        stream = np.zeros(STREAM_SIZE)
        start_stream(stream, 0, 2**32 - 1)  # the largest seed a campaign draws
        return np.array([uniform(stream, 0) for _ in range(n)])

    u = uniforms(100_000)
    assert u.min() >= 0.0 and u.max() < 1.0
    assert stats.kstest(u, "uniform").pvalue > 1e-3


def test_the_engine_refuses_a_seed_its_streams_cannot_hold():
    from fc.model.vehicle import VehicleParams
    from groundstation.campaign.engine import fly
    from groundstation.scenario import load_scenario

    s = load_scenario(Path(__file__).resolve().parents[1] / "scenarios" / "roll-45-step.toml")
    v = VehicleParams()
    with pytest.raises(ValueError, match=r"noise_seeds must be 1 integers, one a vehicle, each in \[0, 2\^32\)"):
        fly(s, "proposed", v, [v], 250.0, profile="realistic", noise_seeds=[2**32], gains={"k2": 0.2})
