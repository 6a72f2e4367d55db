"""Force and position tracking metrics of a run (the numbers behind the paper's Figs. 4-11).

All times are on the run's time axis [s] (sim time). A settling time is the time from which the
force stays inside the band until the end of the run; None when it is outside at the end.
"""

import dataclasses

import numpy as np

from nnref.core.controller import ControllerConfig

CONTACT_THRESHOLD_N = ControllerConfig().contact_threshold  # the sealed controller's rule
BANDS = (0.05, 0.02)
Y_SETTLE_S = 0.5
LAST_WINDOW_S = 1.0


@dataclasses.dataclass(frozen=True)
class RunMetrics:
    """Metrics of one run; None where the data for a metric is missing or it never happens."""

    duration: float
    desired_force: float
    first_contact_time: float
    peak_force: float
    peak_time: float
    overshoot_percent: float
    band_entry_5: float
    settling_time_5: float
    stays_5: bool
    band_entry_2: float
    settling_time_2: float
    stays_2: bool
    force_rms_error_after_settling: float
    force_max_error_after_settling: float
    force_rms_error_last_second: float
    force_max_error_last_second: float
    y_rms_error: float
    y_max_error: float
    y_rms_error_after_0_5: float
    y_max_error_after_0_5: float
    phi_f_range: tuple
    phi_p_range: tuple
    contact_losses: int

    def to_dict(self):
        """Return the metrics as a JSON-ready dict (ranges as [min, max] lists)."""
        values = dataclasses.asdict(self)
        for key in ('phi_f_range', 'phi_p_range'):
            values[key] = None if values[key] is None else list(values[key])
        return values


def first_crossing(t, values, threshold):
    """Return the first time values exceed threshold (None if never) and its index."""
    above = np.flatnonzero(np.asarray(values) > threshold)
    if above.size == 0:
        return None, None
    return float(t[above[0]]), int(above[0])


def band_times(t, values, target, tolerance):
    """Return (first entry, settling time) into |values - target| <= tolerance * |target|.

    target may be a scalar or an array like values. The settling time is the first sample of
    the last run of in-band samples that reaches the end; None if the last sample is outside.
    """
    values = np.asarray(values, dtype=float)
    target = np.broadcast_to(np.asarray(target, dtype=float), values.shape)
    inside = np.abs(values - target) <= tolerance * np.abs(target)
    if not inside.any():
        return None, None
    entry = float(t[np.argmax(inside)])
    if not inside[-1]:
        return entry, None
    outside = np.flatnonzero(~inside)
    settle_index = 0 if outside.size == 0 else outside[-1] + 1
    return entry, float(t[settle_index])


def contact_losses(values, threshold, start_index):
    """Count drops of values back below threshold after the first contact at start_index."""
    if start_index is None:
        return 0
    above = np.asarray(values[start_index:]) > threshold
    return int(np.count_nonzero(above[:-1] & ~above[1:]))


def error_stats(errors):
    """Return (rms, max |e|) of errors, or (None, None) when there are none."""
    errors = np.asarray(errors, dtype=float)
    if errors.size == 0:
        return None, None
    return float(np.sqrt(np.mean(errors ** 2))), float(np.max(np.abs(errors)))


def sample_hold(t_source, values, t):
    """Return values of a step signal (held since its last sample) at times t."""
    index = np.searchsorted(t_source, t, side='right') - 1
    return np.asarray(values)[np.clip(index, 0, len(values) - 1)]


def _range(values):
    return None if values is None or len(values) == 0 else (float(np.min(values)),
                                                            float(np.max(values)))


def desired_force_series(run, desired_force=None):
    """Return F_d at the force samples of a run: ``desired_force`` if given, else the target.

    Raises ValueError when neither is there (a bag without /controller/target_wrench).
    """
    fx = run.force['fx']
    if desired_force is not None:
        return np.full_like(fx, float(desired_force))
    if run.target is not None and len(run.target):
        return sample_hold(run.target.t, run.target['fd'], run.force.t)
    raise ValueError('no desired force: the bag lacks /controller/target_wrench')


def y_tracking_error(run):
    """Return (t, desired y - tool y) where the task is known, or (None, None) without data.

    The desired y is interpolated at the tool samples inside the task's time span.
    """
    if run.tool is None or run.desired is None or not len(run.desired) or not len(run.tool):
        return None, None
    tq = run.tool.t
    within = (tq >= run.desired.t[0]) & (tq <= run.desired.t[-1])
    error = np.interp(tq[within], run.desired.t, run.desired['y']) - run.tool['y'][within]
    return tq[within], error


def compute_metrics(run, *, contact_threshold=CONTACT_THRESHOLD_N, desired_force=None,
                    y_settle=Y_SETTLE_S, last_window=LAST_WINDOW_S):
    """Compute the metrics of a run (nnref.analysis.signals.RunSignals).

    desired_force overrides /controller/target_wrench (needed when the bag lacks it).
    """
    t, fx = run.force.t, run.force['fx']
    fd = desired_force_series(run, desired_force)
    final_fd = float(fd[-1])
    contact_time, contact_index = first_crossing(t, fx, contact_threshold)
    peak_index = int(np.argmax(fx))
    peak = float(fx[peak_index])
    overshoot = None
    if final_fd != 0.0:
        overshoot = max(0.0, (peak - final_fd) / abs(final_fd) * 100.0)
    bands = {}
    for tolerance in BANDS:
        entry, settle = band_times(t, fx, fd, tolerance)
        bands[tolerance] = (entry, settle, settle is not None and settle == entry)
    error = fx - fd
    settle_5 = bands[0.05][1]
    after = error[t >= settle_5] if settle_5 is not None else np.array([])
    rms_after, max_after = error_stats(after)
    rms_last, max_last = error_stats(error[t >= t[-1] - last_window])
    y_all = y_late = (None, None)
    ty, y_error = y_tracking_error(run)
    if ty is not None:
        y_all = error_stats(y_error)
        y_late = error_stats(y_error[ty >= y_settle])
    correction = run.correction
    return RunMetrics(
        duration=float(t[-1] - t[0]),
        desired_force=final_fd,
        first_contact_time=contact_time,
        peak_force=peak,
        peak_time=float(t[peak_index]),
        overshoot_percent=overshoot,
        band_entry_5=bands[0.05][0], settling_time_5=bands[0.05][1], stays_5=bands[0.05][2],
        band_entry_2=bands[0.02][0], settling_time_2=bands[0.02][1], stays_2=bands[0.02][2],
        force_rms_error_after_settling=rms_after,
        force_max_error_after_settling=max_after,
        force_rms_error_last_second=rms_last,
        force_max_error_last_second=max_last,
        y_rms_error=y_all[0], y_max_error=y_all[1],
        y_rms_error_after_0_5=y_late[0], y_max_error_after_0_5=y_late[1],
        phi_f_range=None if correction is None else _range(correction['phi_f']),
        phi_p_range=None if correction is None else _range(correction['phi_p']),
        contact_losses=contact_losses(fx, contact_threshold, contact_index),
    )
