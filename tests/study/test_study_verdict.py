"""The per-run verdict: each of issue 13's criteria fails exactly when it should."""

import math

import pytest

from nnref.study.measures import COLUMNS, failed_run
from nnref.study.verdict import judge, ratio, Targets


def _measures(**values):
    row = dict.fromkeys(COLUMNS)
    row.update(status='ok', error='', first_contact_s=0.125, first_contact_peak_N=30.0,
               force_rms_last_1s_N=0.1, y_rms_after_0_5s_m=0.0002, divergence_trips=0,
               contact_losses=0, max_health=0.3)
    row.update(values)
    return row


UNCOMPENSATED = _measures(force_rms_last_1s_N=0.8, y_rms_after_0_5s_m=0.012,
                          max_health=0.0)
EXACT = _measures(first_contact_peak_N=45.0, force_rms_last_1s_N=0.002,
                  y_rms_after_0_5s_m=0.0001, max_health=0.0)


def _judge(targets=Targets(), uncompensated=UNCOMPENSATED, exact=EXACT, **values):
    return judge(_measures(**values), uncompensated, exact, targets)


def test_a_good_run_passes_with_its_ratios():
    verdict, failed, force_ratio, y_ratio = _judge()
    assert (verdict, failed) == ('pass', [])
    assert force_ratio == pytest.approx(0.1 / 0.8) and y_ratio == pytest.approx(0.0002 / 0.012)


@pytest.mark.parametrize('values, criterion', [
    ({'divergence_trips': 1}, 'diverged'),
    ({'stopped_at_s': 1.5, 'stop_reason': 'force'}, 'stopped'),
    ({'contact_losses': 1}, 'contact_lost'),
    ({'force_rms_last_1s_N': 0.51}, 'force'),
    ({'force_rms_last_1s_N': math.nan}, 'force'),
    ({'y_rms_after_0_5s_m': 0.00051}, 'y'),
    ({'first_contact_peak_N': 45.01}, 'first_contact_peak'),
    ({'first_contact_s': None, 'first_contact_peak_N': None}, 'no_contact'),
])
def test_each_criterion_fails_alone(values, criterion):
    verdict, failed, _, _ = _judge(**values)
    assert (verdict, failed) == ('fail', [criterion])


def test_the_limits_themselves_pass():
    """At most the limit passes: force 0.5 N, y 0.5 mm, the nominal run's peak."""
    assert _judge(force_rms_last_1s_N=0.5, y_rms_after_0_5s_m=0.0005,
                  first_contact_peak_N=45.0)[0] == 'pass'


def test_ratios_to_the_uncompensated_run():
    """Force at most the uncompensated run's, y at most 0.2 of it; the harsh 0.1 for force."""
    good = _measures(force_rms_last_1s_N=0.3, y_rms_after_0_5s_m=0.0009)
    assert _judge(uncompensated=good, force_rms_last_1s_N=0.31,
                  y_rms_after_0_5s_m=0.0001)[1] == ['force']
    assert _judge(uncompensated=good, y_rms_after_0_5s_m=0.00017)[0] == 'pass'
    assert _judge(uncompensated=good, y_rms_after_0_5s_m=0.00017)[3] == pytest.approx(0.17 / 0.9)
    assert _judge(uncompensated=good, y_rms_after_0_5s_m=0.00019)[1] == ['y']
    harsh = Targets(force_ratio=0.1)
    assert _judge(harsh, force_rms_last_1s_N=0.08)[0] == 'pass'
    assert _judge(harsh, force_rms_last_1s_N=0.081)[1] == ['force']


def test_what_the_uncompensated_run_also_has_is_not_held_against_the_method():
    """A stop or contact losses the uncompensated controller has too do not fail."""
    stopped = _measures(stopped_at_s=1.0, contact_losses=2, force_rms_last_1s_N=20.0,
                        y_rms_after_0_5s_m=0.01)
    verdict, failed, _, _ = _judge(uncompensated=stopped, stopped_at_s=2.0, contact_losses=2)
    assert (verdict, failed) == ('pass', [])
    assert _judge(uncompensated=stopped, contact_losses=3)[1] == ['contact_lost']


def test_convergence_and_health_only_on_long_runs():
    """Each 10 s window at most 1.1 x the one before (above the floors), health bounded."""
    long = {'force_rms_w0_N': 0.3, 'force_rms_w1_N': 0.1, 'force_rms_w2_N': 0.11,
            'y_rms_w0_m': 0.0004, 'y_rms_w1_m': 0.0002, 'y_rms_w2_m': 0.00022}
    assert _judge(**long)[0] == 'pass'
    assert _judge(**{**long, 'force_rms_w2_N': 0.111})[1] == ['converge_force']
    assert _judge(**{**long, 'y_rms_w2_m': 0.000221})[1] == ['converge_y']
    assert _judge(**{**long, 'max_health': 10.5})[1] == ['health']
    assert _judge(max_health=50.0)[0] == 'pass'  # a 5 s run: no windows judged
    # at the exact-model level a window may wobble: below the floors it is not judged
    floor = {**long, 'force_rms_w1_N': 0.002, 'force_rms_w2_N': 0.004, 'y_rms_w1_m': 5e-6,
             'y_rms_w2_m': 9e-6}
    assert _judge(**floor)[0] == 'pass'
    assert _judge(**{**floor, 'force_rms_w2_N': 0.006})[1] == ['converge_force']


def test_a_point_the_nominal_controller_cannot_do_is_beyond_not_a_fail():
    """The nominal run stops, never touches or loses contact: 'beyond', with the reason."""
    bad = _judge(exact=_measures(stopped_at_s=0.2, stop_reason='speed'),
                 force_rms_last_1s_N=5.0)
    assert bad[:2] == ('beyond', ['nominal_stopped'])
    assert _judge(exact=_measures(first_contact_s=None, first_contact_peak_N=None))[:2] == \
        ('beyond', ['nominal_no_contact'])
    assert _judge(exact=_measures(contact_losses=1))[:2] == ('beyond', ['nominal_contact_lost'])


def test_errors():
    assert judge(failed_run('ValueError: x'), UNCOMPENSATED, EXACT, Targets())[:2] == \
        ('error', ['error'])
    assert _judge(uncompensated=failed_run('boom'))[:2] == ('error', ['reference_error'])
    assert _judge(exact=failed_run('boom'))[:2] == ('error', ['reference_error'])


def test_ratio():
    assert ratio(1.0, 4.0) == 0.25 and ratio(0.0, 0.0) == 0.0 and ratio(1.0, 0.0) == math.inf
    assert ratio(None, 1.0) is None
