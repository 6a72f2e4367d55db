"""What the study measures of one closed-loop run (runs on a Dask worker; ROS-free).

The tracking metrics are those of the bags (``nnref.analysis.metrics.compute_metrics``),
computed on the noise-free contact force (``SimulationResult.true_force``: what the wall feels;
the measured force's metric is kept as ``measured_force_rms_last_1s_N``). Added here, for the
study only: the first-contact force peak, the force error judged on the settled parts of a
changing F_d (``settled``: from ``FORCE_SETTLE_S`` after each change on), and, on runs of at
least ``WINDOW_MIN_DURATION_S``, the error per 10 s window (convergence).
"""

import dataclasses
import time

import numpy as np

from nnref.analysis.metrics import compute_metrics, error_stats, y_tracking_error
from nnref.analysis.signals import signals_from_simulation
from nnref.core.simulation import simulate

FIRST_CONTACT_WINDOW_S = 0.5
"""The first-contact peak is the largest true force within this time after first contact."""
FORCE_SETTLE_S = 0.5
"""After a change of F_d (steps, ramp) the force error counts from this much later on."""
WINDOW_S = 10.0
WINDOWS = 6
WINDOW_MIN_DURATION_S = 20.0
"""Runs at least this long report the RMS errors of each 10 s window, up to six (60 s)."""

COLUMNS = (
    'status', 'error',
    'first_contact_s', 'first_contact_peak_N', 'peak_force_N', 'settling_5pc_s',
    'force_rms_last_1s_N', 'force_max_last_1s_N', 'measured_force_rms_last_1s_N',
    'y_rms_after_0_5s_m', 'y_max_after_0_5s_m',
    *(f'force_rms_w{i}_N' for i in range(WINDOWS)),
    *(f'y_rms_w{i}_m' for i in range(WINDOWS)),
    'divergence_trips', 'first_divergence_s', 'divergence_reason', 'stopped_at_s',
    'stop_reason', 'contact_losses', 'references_held', 'reference_lost_events', 'rejections',
    'corrections_clamped', 'correction_rate_clamped', 'torque_saturations',
    'max_health', 'final_health',
)
"""Every measure of a run, in table order (None where it does not apply)."""


def failed_run(reason):
    """Return the measures of a run that could not run or raised: status 'error', reason."""
    row = dict.fromkeys(COLUMNS)
    row.update(status='error', error=reason)
    return row


def _window_rms(t, error, start, end):
    return error_stats(error[(t >= start) & (t < end)])[0]


def settled(t, desired_force):
    """Return the mask of the samples at least FORCE_SETTLE_S after every change of F_d."""
    changes = t[1:][np.diff(desired_force) != 0.0]
    mask = np.ones(len(t), dtype=bool)
    for change in changes:
        mask &= ~((t >= change) & (t < change + FORCE_SETTLE_S))
    return mask


def first_contact_peak(result):
    """Return the largest true contact force x within the window after first contact [N]."""
    first = result.outcome.first_contact
    if first is None:
        return None
    window = (result.t >= first) & (result.t <= first + FIRST_CONTACT_WINDOW_S)
    return float(np.max(result.true_force[window, 0]))


def measure(result, duration):
    """Return the measures (dict over ``COLUMNS``) of a SimulationResult of ``duration`` s."""
    true = signals_from_simulation(dataclasses.replace(result, force=result.true_force), False)
    metrics = compute_metrics(true)
    measured = compute_metrics(signals_from_simulation(result, False))
    t, f_d = result.t, result.desired_force
    force_error = result.true_force[:, 0] - f_d
    calm = settled(t, f_d)
    last = calm & (t >= t[-1] - 1.0)
    if not last.any():  # the whole last second follows a change: its settled end
        last = t >= t[-1] - 1.0 + FORCE_SETTLE_S
    row = failed_run('')
    row.update(
        status='ok',
        first_contact_s=result.outcome.first_contact,
        first_contact_peak_N=first_contact_peak(result),
        peak_force_N=metrics.peak_force,
        settling_5pc_s=metrics.settling_time_5,
        force_rms_last_1s_N=error_stats(force_error[last])[0],
        force_max_last_1s_N=error_stats(force_error[last])[1],
        measured_force_rms_last_1s_N=measured.force_rms_error_last_second,
        y_rms_after_0_5s_m=metrics.y_rms_error_after_0_5,
        y_max_after_0_5s_m=metrics.y_max_error_after_0_5,
    )
    if duration >= WINDOW_MIN_DURATION_S:
        ty, y_error = y_tracking_error(true)
        for i in range(min(WINDOWS, int(round(duration / WINDOW_S)))):
            start, end = i * WINDOW_S, (i + 1) * WINDOW_S
            row[f'force_rms_w{i}_N'] = _window_rms(t[calm], force_error[calm], start, end)
            row[f'y_rms_w{i}_m'] = _window_rms(ty, y_error, start, end)
    o = result.outcome
    row.update(
        divergence_trips=len(o.divergence_trips),
        first_divergence_s=o.divergence_trips[0] if o.divergence_trips else None,
        divergence_reason=o.divergence_reason,
        stopped_at_s=o.stopped_at, stop_reason=o.stop_reason,
        contact_losses=o.contact_losses, references_held=o.references_held,
        reference_lost_events=o.reference_lost_events,
        rejections=' '.join(f'{k}={v}' for k, v in sorted(o.rejections.items())),
        corrections_clamped=o.corrections_clamped,
        correction_rate_clamped=o.correction_rate_clamped,
        torque_saturations=o.torque_saturations,
        max_health=o.max_health, final_health=o.final_health,
    )
    return row


def run_simulation(task):
    """Simulate ``task`` = (scenario, duration) and return (measures, CPU seconds it took).

    The function a Dask worker runs. Whatever the run raises becomes an 'error' row with its
    reason: one run that breaks never stops the study.
    """
    scenario, duration = task
    start = time.process_time()
    try:
        with np.errstate(all='ignore'):
            row = measure(simulate(scenario, duration), duration)
    except Exception as exc:  # noqa: BLE001 - a failed run is a result of the study
        message = str(exc).strip().splitlines()
        row = failed_run(f"{type(exc).__name__}: {message[0] if message else ''}".strip(': '))
    return row, time.process_time() - start



def plot_series(task):
    """Simulate ``task`` = (scenario, duration) again; return what the figures plot of it.

    {t, force (true contact force x), desired_force, y_error (desired - tool y)} arrays [s, N,
    N, m]: a worker's job (small to send back, unlike the whole SimulationResult).
    """
    scenario, duration = task
    with np.errstate(all='ignore'):
        result = simulate(scenario, duration)
    return {'t': result.t, 'force': result.true_force[:, 0],
            'desired_force': result.desired_force,
            'y_error': result.desired[:, 1] - result.tool[:, 1]}
