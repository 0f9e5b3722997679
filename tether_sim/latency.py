"""Round-trip latency statistics of the HIL loop in bounded memory (no ROS here).

The plant node records, for every command that answers the state it has just published,
the wall time from that publication to the command's arrival (state -> controller ->
command: one DDS round trip plus the law). A run of 10^6 steps must not grow memory, so the
samples go into a histogram with logarithmic bins of ``RELATIVE_WIDTH``: a percentile is
then known to within that relative error, the count and the maximum exactly.
"""
from __future__ import annotations

import math

import numpy as np
from tether_rig.errors import ConfigError

SMALLEST_S = 1e-6  # [s]: lower edge of the first bin; smaller samples count in it
LARGEST_S = 1e3  # [s]: samples above it count in the last bin
RELATIVE_WIDTH = 0.01  # each bin spans a factor 1.01: percentiles within 1 %
_LOG_STEP = math.log1p(RELATIVE_WIDTH)
_BINS = math.ceil(math.log(LARGEST_S / SMALLEST_S) / _LOG_STEP) + 1


class LatencyHistogram:
    """Counts of latencies [s] in log-spaced bins; percentiles, count and exact maximum."""

    def __init__(self) -> None:
        self.counts = np.zeros(_BINS, dtype=np.int64)
        self.count = 0
        self.max_s = 0.0

    def add(self, latency_s: float) -> None:
        """Record one latency [s]; ValueError if it is negative or not finite."""
        if not (math.isfinite(latency_s) and latency_s >= 0.0):
            raise ConfigError(f'latency = {latency_s!r} s: must be finite and >= 0')
        index = 0 if latency_s <= SMALLEST_S else min(
            _BINS - 1, int(math.log(latency_s / SMALLEST_S) / _LOG_STEP))
        self.counts[index] += 1
        self.count += 1
        self.max_s = max(self.max_s, latency_s)

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile [s] (0 < q <= 100): the geometric centre of its bin, never
        above the maximum, the maximum itself for q = 100. NaN before the first sample."""
        if not 0.0 < q <= 100.0:
            raise ConfigError(f'q = {q!r}: must be in (0, 100]')
        if self.count == 0:
            return math.nan
        rank = math.ceil(q / 100.0 * self.count)  # 1-based rank of the sample
        if rank == self.count:
            return self.max_s
        index = int(np.searchsorted(np.cumsum(self.counts), rank))
        centre = SMALLEST_S * math.exp((index + 0.5) * _LOG_STEP)
        return min(centre, self.max_s)

    def summary_ms(self) -> dict[str, str]:
        """``rtt_count`` and ``rtt_{p50,p90,p99,max}_ms`` as text (diagnostic values)."""
        values = {f'rtt_p{q}_ms': self.percentile(q) * 1e3 for q in (50, 90, 99)}
        values['rtt_max_ms'] = self.max_s * 1e3 if self.count else math.nan
        return {'rtt_count': str(self.count)} | {k: f'{v:.3f}' for k, v in values.items()}
