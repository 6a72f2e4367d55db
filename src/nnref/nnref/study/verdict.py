"""The per-run verdict of the study (issue 13's targets), judged against reference runs.

Every run of a compared method is judged against two reference runs of the same condition
point and seed (``nnref.study.plan.REFERENCES``): the uncompensated controller and the
nominal controller (exact model, no joint friction), both without compensator. Criteria (a
failed one is named in the run's ``failed`` column):

- ``error``: the run raised (or could not be built);
- ``diverged``: the compensator's divergence guard tripped;
- ``stopped``: a protective stop the uncompensated run does not have;
- ``contact_lost``: more contact losses (true force) than the uncompensated run;
- ``force``: RMS true-force error over the last second above ``force_rms`` or above
  ``force_ratio`` times the uncompensated run's;
- ``y``: RMS y error after 0.5 s above ``y_rms`` or above ``y_ratio`` times the uncompensated
  run's;
- ``first_contact_peak``: the true-force peak after first contact above ``peak_ratio`` times
  the nominal run's (not judged when the nominal run never touches the wall); ``no_contact``:
  the run never touches the wall;
- convergence, on runs of at least ``measures.WINDOW_MIN_DURATION_S``: ``converge_force``,
  ``converge_y``: a 10 s window's RMS error above ``drift_ratio`` times the window before (a
  law that keeps learning never gets worse), unless it is below the floor ``force_floor`` /
  ``y_floor`` (the exact-model limit's level, where a window's figure is noise);
  ``health``: the law's health measure (a network's weight norm) above ``health`` at any time
  (not bounded).

The verdict is ``beyond`` (not a fail, reported apart from the pass rate) when the sealed
controller cannot do the task even with the exact model: its nominal run latched a protective
stop, never touched the wall, or lost contact. A reference run that failed to run makes the
verdict ``error`` (``reference_error``).
"""

from dataclasses import dataclass
import math

from nnref.core.schema import check, param
from nnref.study.measures import WINDOWS


@dataclass(frozen=True)
class Targets:
    """Thresholds of the verdict (defaults: issue 13's targets for the default compensator)."""

    force_rms: float = param(0.5, 'largest RMS true-force error over the last second', unit='N',
                             low=0.0, high=1e9)
    force_ratio: float = param(1.0, "largest ratio of that error to the uncompensated run's",
                               low=0.0, high=1e9)
    y_rms: float = param(0.0005, 'largest RMS y error after 0.5 s', unit='m', low=0.0, high=1e9)
    y_ratio: float = param(0.2, "largest ratio of that error to the uncompensated run's",
                           low=0.0, high=1e9)
    peak_ratio: float = param(1.0, "largest ratio of the first-contact force peak to the "
                              "nominal run's", low=0.0, high=1e9)
    drift_ratio: float = param(1.1, "largest ratio of a 10 s window's RMS error to the "
                               "window before's (long runs)", low=0.0, high=1e9)
    force_floor: float = param(0.005, 'window RMS force error below which convergence is not '
                               'judged', unit='N', low=0.0, high=1e9)
    y_floor: float = param(1e-5, 'window RMS y error below which convergence is not judged',
                           unit='m', low=0.0, high=1e9)
    health: float = param(10.0, "largest health measure of the law (a network's weight norm: "
                          "bounded weights; a tenth of the divergence guard's default bound)",
                          low=0.0, high=1e9)

    def __post_init__(self):
        """Validate the thresholds."""
        check(self)


def ratio(value, reference):
    """Return value / reference (0 when both are 0, inf for a positive value over 0)."""
    if value is None or reference is None:
        return None
    if reference == 0.0:
        return 0.0 if value == 0.0 else math.inf
    return value / reference


def _above(value, limit):
    """Return True when value exceeds limit or is not a number (None or NaN)."""
    return value is None or not value <= limit


def beyond(exact):
    """Return True when the nominal run (exact model) cannot do the task (module doc)."""
    return (exact['stopped_at_s'] is not None or exact['first_contact_s'] is None
            or exact['contact_losses'] > 0)


def judge(run, uncompensated, exact, targets):
    """Return (verdict, failed criteria, force ratio, y ratio) of a method run.

    run, uncompensated, exact: measure dicts (``nnref.study.measures``) of the run and of its
    two reference runs; targets: ``Targets``. verdict is 'pass', 'fail', 'beyond' (the failed
    criteria then say why the nominal run could not) or 'error'.
    """
    if run['status'] != 'ok':
        return 'error', ['error'], None, None
    if uncompensated['status'] != 'ok' or exact['status'] != 'ok':
        return 'error', ['reference_error'], None, None
    if beyond(exact):
        reasons = [reason for reason, why in (
            ('nominal_stopped', exact['stopped_at_s'] is not None),
            ('nominal_no_contact', exact['first_contact_s'] is None),
            ('nominal_contact_lost', exact['contact_losses'] > 0)) if why]
        return 'beyond', reasons, None, None
    failed = []
    if run['divergence_trips']:
        failed.append('diverged')
    if run['stopped_at_s'] is not None and uncompensated['stopped_at_s'] is None:
        failed.append('stopped')
    if run['contact_losses'] > uncompensated['contact_losses']:
        failed.append('contact_lost')
    force, force_ref = run['force_rms_last_1s_N'], uncompensated['force_rms_last_1s_N']
    force_ratio = ratio(force, force_ref)
    if _above(force, targets.force_rms) or _above(force_ratio, targets.force_ratio):
        failed.append('force')
    y, y_ref = run['y_rms_after_0_5s_m'], uncompensated['y_rms_after_0_5s_m']
    y_ratio = ratio(y, y_ref)
    if _above(y, targets.y_rms) or _above(y_ratio, targets.y_ratio):
        failed.append('y')
    if run['first_contact_s'] is None:
        failed.append('no_contact')
    elif exact['first_contact_peak_N'] is not None and _above(
            run['first_contact_peak_N'], targets.peak_ratio * exact['first_contact_peak_N']):
        failed.append('first_contact_peak')
    if run['force_rms_w1_N'] is not None:  # a long run: convergence per 10 s window
        for axis, unit, floor in (('force', 'N', targets.force_floor),
                                  ('y', 'm', targets.y_floor)):
            windows = [run[f'{axis}_rms_w{i}_{unit}'] for i in range(WINDOWS)]
            windows = [w for w in windows if w is not None]
            if any(_above(late, max(targets.drift_ratio * early, floor))
                   for early, late in zip(windows, windows[1:])):
                failed.append(f'converge_{axis}')
        if _above(run['max_health'], targets.health):
            failed.append('health')
    return ('fail' if failed else 'pass'), failed, force_ratio, y_ratio
