"""LatencyHistogram: bounded-memory percentiles of the loop's round trip."""
import math

import numpy as np
import pytest

from tether_sim.latency import RELATIVE_WIDTH, LatencyHistogram


@pytest.mark.parametrize('scale_s', [2e-4, 5e-3, 0.3])
def test_percentiles_match_numpy_within_the_bin_width(scale_s):
    samples = np.random.default_rng(7).lognormal(math.log(scale_s), 0.8, 20_000)
    hist = LatencyHistogram()
    for x in samples:
        hist.add(float(x))
    assert hist.count == samples.size
    assert hist.max_s == samples.max()
    for q in (50, 90, 99):
        exact = np.percentile(samples, q, method='inverted_cdf')
        assert hist.percentile(q) == pytest.approx(exact, rel=RELATIVE_WIDTH)
    assert hist.percentile(100) == samples.max()


def test_memory_does_not_grow_with_samples():
    hist = LatencyHistogram()
    size = hist.counts.size
    for x in np.linspace(0.0, 5e3, 10_000):  # includes 0 and values past the last bin
        hist.add(float(x))
    assert hist.counts.size == size and hist.counts.sum() == 10_000
    assert hist.max_s == 5e3 and hist.percentile(100) == 5e3


def test_summary_before_any_sample_says_nan():
    summary = LatencyHistogram().summary_ms()
    assert summary['rtt_count'] == '0' and summary['rtt_p50_ms'] == 'nan'


@pytest.mark.parametrize('bad', [-1e-3, math.nan, math.inf])
def test_refuses_impossible_latencies(bad):
    with pytest.raises(ValueError, match='latency'):
        LatencyHistogram().add(bad)
