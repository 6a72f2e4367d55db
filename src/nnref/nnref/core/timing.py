"""The control period every part of the loop shares, and cycle-timing statistics (no ROS)."""

from nnref.core.schema import param

PERIOD = 0.005
"""Sampling time of the paper's simulation (Sec. V-A) [s]."""


def period_param():
    """Declare the control-period field of a configuration (one spec for every part)."""
    return param(PERIOD, 'control period (sampling time)', unit='s', low=1e-4, high=1.0)


class PeriodErrors:
    """Histogram of the period error |interval - period| of a loop's cycles.

    Keeps counts in bins of ``bin_width`` seconds up to ``limit`` (one more bin collects
    everything above), so a loop can run for days; percentiles are upper bin edges, i.e. at
    most ``bin_width`` pessimistic. The maximum is exact.
    """

    def __init__(self, bin_width=1e-5, limit=0.1):
        """Create an empty histogram (bin_width, limit in seconds)."""
        if not (bin_width > 0.0 and limit > bin_width):
            raise ValueError(f'need 0 < bin_width < limit: {bin_width}, {limit}')
        self.bin_width = bin_width
        self._counts = [0] * (int(round(limit / bin_width)) + 1)  # the last bin: overflow
        self.count = 0
        self.max = 0.0

    def add(self, error):
        """Record the period error of one cycle [s] (its absolute value)."""
        error = abs(error)
        self._counts[min(int(error / self.bin_width), len(self._counts) - 1)] += 1
        self.count += 1
        if error > self.max:
            self.max = error

    def percentile(self, q):
        """Return the q-th percentile [s] (q in [0, 100]); 0.0 before the first cycle."""
        if not 0.0 <= q <= 100.0:
            raise ValueError(f'percentile must be in [0, 100]: {q}')
        if self.count == 0:
            return 0.0
        needed = q / 100.0 * self.count
        seen = 0
        for i, n in enumerate(self._counts[:-1]):
            seen += n
            if n and seen >= needed:
                return min((i + 1) * self.bin_width, self.max)
        return self.max
