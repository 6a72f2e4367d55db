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
- drift, on runs of at least ``measures.DRIFT_MIN_DURATION_S``: ``drift_force``, ``drift_y``:
  the RMS error of the last 10 s above ``drift_ratio`` times that of seconds 10-20;
  ``health``: the law's health measure (a network's weight norm) above ``health`` at any
  time (not bounded).

A reference run that failed to run makes the verdict ``error`` (``reference_error``).
"""

from dataclasses import dataclass
import math

from nnref.core.schema import check, param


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
    drift_ratio: float = param(1.2, 'largest ratio of the RMS error of the last 10 s to that '
                               'of seconds 10-20 (long runs)', low=0.0, high=1e9)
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


def judge(run, uncompensated, exact, targets):
    """Return (verdict, failed criteria, force ratio, y ratio) of a method run.

    run, uncompensated, exact: measure dicts (``nnref.study.measures``) of the run and of its
    two reference runs; targets: ``Targets``. verdict is 'pass', 'fail' or 'error'.
    """
    if run['status'] != 'ok':
        return 'error', ['error'], None, None
    if uncompensated['status'] != 'ok' or exact['status'] != 'ok':
        return 'error', ['reference_error'], None, None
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
    if run['force_rms_10_20s_N'] is not None:  # a long run: drift
        for axis, unit in (('force', 'N'), ('y', 'm')):
            early, late = run[f'{axis}_rms_10_20s_{unit}'], run[f'{axis}_rms_last_10s_{unit}']
            if _above(late, targets.drift_ratio * early):
                failed.append(f'drift_{axis}')
        if _above(run['max_health'], targets.health):
            failed.append('health')
    return ('fail' if failed else 'pass'), failed, force_ratio, y_ratio
