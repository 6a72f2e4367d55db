"""The control period every part of the loop shares, and timing statistics (no ROS)."""

from nnref.core.schema import param

PERIOD = 0.005
"""Sampling time of the paper's simulation (Sec. V-A) [s]."""


def period_param():
    """Declare the control-period field of a configuration (one spec for every part)."""
    return param(PERIOD, 'control period (sampling time)', unit='s', low=1e-4, high=1.0)


class Histogram:
    """Histogram of magnitudes |x| (durations [s]) in bounded memory.

    Keeps counts in bins of ``bin_width`` up to ``limit`` (one more bin collects everything
    above), so a loop can run for days; percentiles are upper bin edges, i.e. at most
    ``bin_width`` pessimistic. The maximum is exact.
    """

    def __init__(self, bin_width=1e-5, limit=0.1):
        """Create an empty histogram (bin_width, limit in the unit of the values)."""
        if not (bin_width > 0.0 and limit > bin_width):
            raise ValueError(f'need 0 < bin_width < limit: {bin_width}, {limit}')
        self.bin_width = bin_width
        self._counts = [0] * (int(round(limit / bin_width)) + 1)  # the last bin: overflow
        self.count = 0
        self.max = 0.0

    def add(self, value):
        """Record one value (its absolute value)."""
        value = abs(value)
        self._counts[min(int(value / self.bin_width), len(self._counts) - 1)] += 1
        self.count += 1
        if value > self.max:
            self.max = value

    def percentile(self, q):
        """Return the q-th percentile (q in [0, 100]); 0.0 before the first value."""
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


class PeriodErrors(Histogram):
    """Histogram of the period error |interval - period| [s] of a loop's cycles."""


class ReferenceTiming:
    """How long a reference takes to reach the controller, and how old it is when used.

    Everything is measured on one steady clock, the controller's own, so the figures need no
    clock synchronisation between the hosts of a distributed graph. For the reference stamped
    step j:

    - latency: its arrival minus the arrival of the sensor data of step j (the loop
      plant -> trajectory -> compensator -> controller, across whatever network it crosses);
    - age: its first use for a control step minus the arrival of the sensor data of step j (in
      lockstep about the latency; in real time one period more whenever the reference came
      after the sensor data of the next step). A held reference (used again because no fresh
      one came) is not an age sample: the controller counts those.

    Only the sensor arrivals of the last ``keep`` steps are kept; a restarted plant (its
    steps jump back) starts over.
    """

    def __init__(self, keep=64, bin_width=1e-5, limit=0.1):
        """Keep ``keep`` steps of sensor arrivals; histograms ``bin_width``, ``limit`` [s]."""
        if keep < 1:
            raise ValueError(f'keep must be >= 1: {keep}')
        self.keep = keep
        self.latency = Histogram(bin_width, limit)
        self.age = Histogram(bin_width, limit)
        self._sensors = {}
        self._newest = None
        self._last_reference = None

    def sensors(self, k, t):
        """Note that the sensor data of step k arrived at time t [s] (a repeat is ignored)."""
        if self._newest is not None and k <= self._newest:
            if k == self._newest:
                return  # the plant re-published its step: the first arrival counts
            self._sensors.clear()  # the plant restarted from an earlier step
            self._last_reference = None
        self._sensors[k] = t
        self._newest = k
        if len(self._sensors) > self.keep:
            del self._sensors[min(self._sensors)]

    def reference(self, j, t):
        """Note that a valid reference stamped step j arrived at time t [s] (once per step)."""
        t0 = self._sensors.get(j)
        if j == self._last_reference:
            return  # the same reference again: an answer to a re-published step
        self._last_reference = j
        if t0 is not None:
            self.latency.add(t - t0)

    def used(self, j, t):
        """Note that a fresh reference stamped step j was first used at time t [s]."""
        t0 = self._sensors.get(j)
        if t0 is not None:
            self.age.add(t - t0)

    def measurements(self):
        """Return p50 / p99 / max of latency and age [ms] and the sample counts."""
        out = {}
        for name, hist in (('latency', self.latency), ('age', self.age)):
            out[f'reference_{name}_p50_ms'] = hist.percentile(50.0) * 1e3
            out[f'reference_{name}_p99_ms'] = hist.percentile(99.0) * 1e3
            out[f'reference_{name}_max_ms'] = hist.max * 1e3
            out[f'reference_{name}_samples'] = hist.count
        return out
